//! Stage 2 of the detector: the noise of the frame.
//!
//! On a sparse grid (at most 8192 points) the background-subtracted frame and
//! the smoothed frame are sampled; σ = 1.4826·MAD of each (σ-clipped once). The
//! threshold uses the *measured* noise of the smoothed image, so spatially
//! correlated noise (binned, demosaiced or compressed frames) is handled without
//! assuming white noise. The raw σ reported (and handed to the estimators) is
//! re-measured after detection without the samples inside the cut-outs; where
//! the raw MAD is lumpy on the integer lattice (σ < 6 quantisation steps) it is
//! derived from the smoothed σ and the kernel's white-noise gain — the smoothed
//! σ measured then from second differences along the rows (blind to the
//! background: the mesh's interpolation error under vignetting, ~1 DN, is three
//! times the smoothed noise of a 1 DN frame, and about the mesh it would pass
//! for noise).

use crate::detect::background::BackgroundMesh;
use crate::detect::smooth::{Smoother, binomial};
use crate::geom::Rect;
use crate::image::{ImageView, Pixel};

/// The noise samples of the last frame and the buffers of their statistics.
#[derive(Clone, Debug)]
pub(crate) struct NoiseSampler {
    /// Background-subtracted raw pixels on the grid, DN.
    raw: Vec<f32>,
    /// Background-subtracted smoothed pixels on the grid, DN.
    smoothed: Vec<f32>,
    /// Per grid point: the second difference `s(x) − 2s(x + L) + s(x + 2L)`
    /// of the smoothed frame along its row, `L` the first multiple of the grid
    /// step no shorter than the kernel (NaN where `x + 2L` is off the grid).
    curvature: Vec<f32>,
    /// The raw samples left after excluding the cut-outs.
    kept: Vec<f32>,
    scratch: SelectScratch,
    /// Per grid point: inside a cut-out.
    excluded: Vec<bool>,
    /// Sampled columns of the grid with their mesh segment.
    xloc: Vec<(usize, (usize, f64))>,
    /// Grid spacing, px.
    step: usize,
    /// Grid points per row.
    cols: usize,
    /// Noise gain of the smoothing kernel for white noise.
    white_gain: f64,
}

impl Default for NoiseSampler {
    fn default() -> Self {
        NoiseSampler {
            raw: Vec::new(),
            smoothed: Vec::new(),
            curvature: Vec::new(),
            kept: Vec::new(),
            scratch: SelectScratch::default(),
            excluded: Vec::new(),
            xloc: Vec::new(),
            step: 1,
            cols: 1,
            white_gain: 1.0,
        }
    }
}

impl NoiseSampler {
    /// Samples the background-subtracted and the smoothed frame on a sparse
    /// grid of about 8 000 points. Returns the median of (smoothed −
    /// background) and the robust σ of the smoothed frame, DN.
    pub(crate) fn sample<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        mesh: &BackgroundMesh,
        smoother: &mut Smoother,
        taps: usize,
    ) -> (f64, f64) {
        let (w, h) = (view.width(), view.height());
        let c = binomial(taps);
        let norm = 1.0 / (1u64 << (2 * (taps - 1))) as f64;
        // At most 8192 points (a small ROI is sampled densely, never more).
        let step = (((w * h) as f64 / 8192.0).sqrt().ceil() as usize).max(1);
        self.step = step;
        self.raw.clear();
        self.smoothed.clear();
        let mut xloc = std::mem::take(&mut self.xloc);
        xloc.clear();
        xloc.extend(
            (step / 2..w)
                .step_by(step)
                .map(|x| (x, mesh.locate_x(x as f64))),
        );
        // The smoothed samples come from the same exact sums as the threshold
        // (one vertical pass per sampled row, then one column each).
        smoother.start(w, taps);
        let mut one = [0u32; 1];
        for y in (step / 2..h).step_by(step) {
            smoother.load_row(view, y);
            let row = view.row(y);
            let yloc = mesh.locate_y(y as f64);
            for &(x, loc) in &xloc {
                let bg = mesh.bilinear(loc, yloc);
                self.raw.push((row[x].to_f64() - bg) as f32);
                smoother.exact_into(x, &mut one);
                self.smoothed.push((one[0] as f64 * norm - bg) as f32);
            }
        }
        self.xloc = xloc;
        self.cols = w.saturating_sub(step / 2).div_ceil(step);
        self.fill_curvature(taps.div_ceil(step));
        // For symmetric noise the smoothed frame's median sits on the mesh
        // background (offset ≈ 0). For skewed noise — a black level clipped
        // at 0, where half the pixels read 0 — the median of the raw pixels
        // (the mesh) lies below their mean, which is what smoothing converges
        // to; the threshold is taken from the smoothed frame's own median.
        let (offset, smoothed_noise) = median_sigma(&mut self.smoothed, 3.0, &mut self.scratch);
        // The smoothing kernel's gain for white noise: √Σcₐ²c_b² / Σcₐc_b.
        let c2: f64 = c[..taps].iter().map(|&v| (v as f64) * (v as f64)).sum();
        self.white_gain = c2 / (1u64 << (2 * (taps - 1))) as f64;
        (offset, smoothed_noise)
    }

    /// [`Self::curvature`] from the smoothed samples, `lag` grid points apart
    /// (before their statistics reorder them).
    fn fill_curvature(&mut self, lag: usize) {
        let cols = self.cols.max(1);
        self.curvature.clear();
        for row in self.smoothed.chunks(cols) {
            self.curvature
                .extend((0..row.len()).map(|i| match row.get(i + 2 * lag) {
                    Some(&far) => row[i] - 2.0 * row[i + lag] + far,
                    None => f32::NAN,
                }));
        }
    }

    /// σ of the background-subtracted frame from the raw samples, leaving out
    /// samples inside the `exclude` rectangles (the spots' cut-outs once they
    /// are known), σ-clipped at 3σ. When that σ is below six quantisation steps
    /// (`quantum`) the MAD is lumpy on the integer lattice (it jumps between
    /// multiples of ½ DN for σ ≈ 1 DN; on a vignetted 2.32 DN frame it reads
    /// 2.50, the second differences 2.31); then the smoothed frame's σ from its
    /// second differences (`σ_s = σ(Δ²)/√6`: three samples a kernel apart are
    /// independent) divided by the kernel's white-noise gain is used instead
    /// (it is fine-grained, 0 for a noise-free frame, and on correlated noise it
    /// is the white noise that spreads a spot-sized sum as much, the σ a fit
    /// over a spot's pixels needs). Hot pixels lift it: the kernel spreads each
    /// over 49 samples (300 per 256² frame: +20 %). `fallback` when fewer than
    /// 16 samples are left.
    pub(crate) fn raw_sigma(
        &mut self,
        exclude: impl IntoIterator<Item = Rect>,
        quantum: u32,
        fallback: f64,
    ) -> f64 {
        let step = self.step.max(1);
        let cols = self.cols.max(1);
        let n = self.raw.len();
        self.excluded.clear();
        self.excluded.resize(n, false);
        // Grid points inside each cut-out: index ranges, no per-sample search.
        let first = |a: usize| (a + step - step / 2 - 1).checked_div(step).unwrap_or(0);
        for r in exclude {
            let (i0, i1) = (
                if r.x <= step / 2 { 0 } else { first(r.x) },
                first(r.right()),
            );
            let (j0, j1) = (
                if r.y <= step / 2 { 0 } else { first(r.y) },
                first(r.bottom()),
            );
            for j in j0..j1 {
                for i in i0..i1.min(cols) {
                    if let Some(m) = self.excluded.get_mut(j * cols + i) {
                        *m = true;
                    }
                }
            }
        }
        self.kept.clear();
        for (v, &m) in self.raw.iter().zip(&self.excluded) {
            if !m {
                self.kept.push(*v);
            }
        }
        if self.kept.len() < 16 {
            return fallback;
        }
        let q = quantum.max(1) as f64;
        let s = mad_sigma(&mut self.kept, 3.0, &mut self.scratch);
        if s >= 6.0 * q {
            return s;
        }
        self.kept.clear();
        for (d, &m) in self.curvature.iter().zip(&self.excluded) {
            if !m && d.is_finite() {
                self.kept.push(*d);
            }
        }
        if self.kept.len() < 16 {
            return s;
        }
        mad_sigma(&mut self.kept, 3.0, &mut self.scratch) / 6f64.sqrt() / self.white_gain
    }
}

/// The `k`-th smallest of `v` in the order of [`f32::total_cmp`], selected
/// on integer keys that sort the same way (cheaper to compare).
fn select_f32(v: &[f32], k: usize, keys: &mut Vec<u32>) -> f32 {
    // Flip every bit of negatives and the sign bit of positives: the keys
    // then order as unsigned integers exactly as `total_cmp` orders the floats.
    let key = |x: f32| {
        let b = x.to_bits();
        if b >> 31 == 1 { !b } else { b | 1 << 31 }
    };
    keys.clear();
    keys.extend(v.iter().map(|&x| key(x)));
    let kth = *keys.select_nth_unstable(k).1;
    f32::from_bits(if kth >> 31 == 1 {
        kth & !(1 << 31)
    } else {
        !kth
    })
}

/// Buffers of the robust statistics.
#[derive(Clone, Debug, Default)]
struct SelectScratch {
    deviations: Vec<f32>,
    keys: Vec<u32>,
}

/// 1.4826 · median(|v − median(v)|) of `v`, using `scratch`.
fn mad_once(v: &[f32], scratch: &mut SelectScratch) -> (f64, f64) {
    let mid = v.len() / 2;
    let m = select_f32(v, mid, &mut scratch.keys);
    scratch.deviations.clear();
    scratch.deviations.extend(v.iter().map(|x| (x - m).abs()));
    let d = select_f32(&scratch.deviations, mid, &mut scratch.keys);
    (m as f64, 1.4826 * d as f64)
}

/// Robust σ: the MAD estimate, then once more over the values within `clip` σ
/// of the median (a Gaussian clipped at ±3σ has a MAD 0.2 % smaller:
/// negligible). 0 for an empty slice. Reorders `v`.
fn mad_sigma(v: &mut [f32], clip: f64, scratch: &mut SelectScratch) -> f64 {
    median_sigma(v, clip, scratch).1
}

/// The σ-clipped median and robust σ of `v` (see [`mad_sigma`]); `(0, 0)` for
/// an empty slice.
fn median_sigma(v: &mut [f32], clip: f64, scratch: &mut SelectScratch) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let (m, s) = mad_once(v, scratch);
    if s.is_nan() || s <= 0.0 {
        return (m, s);
    }
    let (lo, hi) = (m - clip * s, m + clip * s);
    let mut kept = 0;
    for i in 0..v.len() {
        let x = v[i] as f64;
        if x >= lo && x <= hi {
            v.swap(kept, i);
            kept += 1;
        }
    }
    if kept == 0 {
        return (m, s);
    }
    mad_once(&v[..kept], scratch)
}
