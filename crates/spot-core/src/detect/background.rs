//! Stage 1 of the detector: the background mesh.
//!
//! The frame is divided into cells of about [`BackgroundMeshParams::mesh_cell`]
//! px; in each, a sub-sample of the pixels gives a σ-clipped median
//! (histogram-based, exact for integer data; an exact sort-based reference,
//! [`clipped_stats_reference`], is kept for the tests). The cell medians are
//! interpolated bilinearly between cell centres (linearly extrapolated beyond
//! the outer centres), so gradients and vignetting cancel. Every later stage
//! reads the background from this mesh.

use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// Parameters of the background mesh (key `detector.background`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct BackgroundMeshParams {
    /// Target size of a background mesh cell, px (the frame is divided into
    /// `round(W / mesh_cell) × round(H / mesh_cell)` equal cells, at least one).
    /// Larger than the largest spot, smaller than the background's structure.
    /// 4..=4096, default 64.
    pub mesh_cell: usize,
    /// Sub-sampling step inside a mesh cell, px (every `mesh_step`-th pixel of
    /// every `mesh_step`-th row enters the cell statistics): the median of a
    /// quarter of the pixels is as good as that of all of them, at a quarter of
    /// the cost. 1..=64, default 2.
    pub mesh_step: usize,
    /// σ-clipping of the cell statistics, in units of the cell's σ: samples
    /// beyond `median ± clip_sigma·σ` are dropped (two passes), so the spots
    /// inside a cell do not lift its background. 1..=100, default 3.
    pub clip_sigma: f64,
}

impl Default for BackgroundMeshParams {
    fn default() -> Self {
        BackgroundMeshParams {
            mesh_cell: 64,
            mesh_step: 2,
            clip_sigma: 3.0,
        }
    }
}

impl BackgroundMeshParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("background.mesh_cell", self.mesh_cell, 4, 4096)?;
        check::int_in_range("background.mesh_step", self.mesh_step, 1, 64)?;
        check::in_range("background.clip_sigma", self.clip_sigma, 1.0, 100.0)
    }
}

/// The background mesh of the last frame and the buffers that build it.
#[derive(Clone, Debug, Default)]
pub(crate) struct BackgroundMesh {
    /// Cell medians, row-major, `nx × ny`.
    values: Vec<f64>,
    /// Scratch copy of `values` for their median.
    sorted: Vec<f64>,
    nx: usize,
    ny: usize,
    /// Cell centre coordinates along x and y.
    centres_x: Vec<f64>,
    centres_y: Vec<f64>,
    samples: Vec<u32>,
    pilot: Vec<u32>,
    hist: Vec<u32>,
    /// Four interleaved sub-histograms of a cell (summed into `hist`).
    hist4: Vec<[u32; 4]>,
}

impl BackgroundMesh {
    /// Fills the mesh from `view`. Returns the data's power-of-two
    /// quantisation step and the median of the cell values.
    pub(crate) fn fill<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        params: &BackgroundMeshParams,
    ) -> (u32, f64) {
        let (w, h) = (view.width(), view.height());
        let cell = params.mesh_cell;
        let nx = ((w as f64 / cell as f64).round() as usize).max(1);
        let ny = ((h as f64 / cell as f64).round() as usize).max(1);
        self.nx = nx;
        self.ny = ny;
        self.values.clear();
        self.centres_x.clear();
        self.centres_y.clear();
        let bx = |i: usize| i * w / nx;
        let by = |j: usize| j * h / ny;
        for i in 0..nx {
            self.centres_x.push(0.5 * (bx(i) + bx(i + 1)) as f64 - 0.5);
        }
        for j in 0..ny {
            self.centres_y.push(0.5 * (by(j) + by(j + 1)) as f64 - 0.5);
        }
        let step = params.mesh_step;
        let mut or_all = 0u32;
        for j in 0..ny {
            for i in 0..nx {
                let (x0, x1, y0, y1) = (bx(i), bx(i + 1), by(j), by(j + 1));
                self.samples.clear();
                // Offset the sampling grid into the cell so that a step of 2
                // does not always sample even columns.
                let mut y = y0 + (y1 - y0 - 1) % step / 2;
                while y < y1 {
                    let row = &view.row(y)[x0..x1];
                    let start = (x1 - x0 - 1) % step / 2;
                    self.samples
                        .extend(row[start..].iter().step_by(step).map(|p| p.to_u32()));
                    y += step;
                }
                // Work in units of the cell's quantisation step (12-bit data
                // shifted into 16 bits has a step of 16): the statistics of
                // shifted data are then exactly the shifted statistics.
                let or_cell = self.samples.iter().fold(0u32, |a, &s| a | s);
                or_all |= or_cell;
                let tz = if or_cell == 0 {
                    0
                } else {
                    or_cell.trailing_zeros()
                };
                if tz > 0 {
                    for s in self.samples.iter_mut() {
                        *s >>= tz;
                    }
                }
                let (m, _) = self.cell_stats(params.clip_sigma);
                self.values.push(m * (1u64 << tz) as f64);
            }
        }
        self.sorted.clear();
        self.sorted.extend_from_slice(&self.values);
        let median = crate::math::median_in_place(&mut self.sorted).unwrap_or(0.0);
        let quantum = if or_all == 0 {
            1
        } else {
            1 << or_all.trailing_zeros()
        };
        (quantum, median)
    }

    /// σ-clipped median of `self.samples` by histogram (exact for integer
    /// data up to the within-bin interpolation; bins of width 1 when the noise
    /// is below 8 DN).
    fn cell_stats(&mut self, clip: f64) -> (f64, f64) {
        let n = self.samples.len();
        if n == 0 {
            return (0.0, 0.0);
        }
        // Pilot estimate from ≤ 63 evenly spread samples: sets the bins.
        self.pilot.clear();
        let stride = n.div_ceil(63).max(1);
        self.pilot.extend(self.samples.iter().step_by(stride));
        let mid = self.pilot.len() / 2;
        let m0 = *self.pilot.select_nth_unstable(mid).1;
        for p in self.pilot.iter_mut() {
            *p = p.abs_diff(m0);
        }
        let mad0 = *self.pilot.select_nth_unstable(mid).1;
        let s0 = 1.4826 * mad0 as f64;
        let mut shift = 0u32;
        while ((1u64 << (shift + 1)) as f64) <= s0 / 4.0 && shift < 24 {
            shift += 1;
        }
        let bw = 1u64 << shift;
        let half_range = (10.0 * s0) as u64 + 16 * bw;
        let mut lo = (m0 as u64).saturating_sub(half_range);
        lo -= lo % bw;
        let mut nb = ((m0 as u64 + half_range - lo) >> shift) as usize + 1;
        while nb > 4096 {
            shift += 1;
            nb = ((m0 as u64 + half_range - lo) >> (shift)) as usize + 1;
        }
        let bw = 1u64 << shift;
        lo -= lo % bw;
        let (under, over) = self.histogram(lo as u32, shift, nb);
        if (under + over) as usize * 4 > n {
            // The pilot missed the bulk (a very skewed cell): exact fallback.
            return clipped_stats_reference(&self.samples, clip).unwrap_or((m0 as f64, s0));
        }
        let (lof, bwf) = (lo as f64, bw as f64);
        let total = n as u32;
        let mut m = hist_quantile(&self.hist, 0, nb, lof, bwf, under, total, 0.5);
        let q1 = hist_quantile(&self.hist, 0, nb, lof, bwf, under, total, 0.25);
        let q3 = hist_quantile(&self.hist, 0, nb, lof, bwf, under, total, 0.75);
        let mut s = (q3 - q1) / 1.349;
        for _ in 0..2 {
            // Clip to m ± clip·s (whole bins), recompute on what is left.
            let a = m - clip * s;
            let b = m + clip * s;
            let b0 = (((a + 0.5 - lof) / bwf).floor().max(0.0) as usize).min(nb);
            let b1 = ((((b + 0.5 - lof) / bwf).floor() + 1.0).max(0.0) as usize).clamp(b0, nb);
            let kept: u32 = self.hist[b0..b1].iter().sum();
            if kept == 0 {
                break;
            }
            m = hist_quantile(&self.hist, b0, b1, lof, bwf, 0, kept, 0.5);
            let q1 = hist_quantile(&self.hist, b0, b1, lof, bwf, 0, kept, 0.25);
            let q3 = hist_quantile(&self.hist, b0, b1, lof, bwf, 0, kept, 0.75);
            s = (q3 - q1) / 1.349;
        }
        // Noise-free data: one value holds ≥ 90 % of the samples (a Gaussian
        // needs σ < 0.3 DN for that). The within-bin interpolation would then
        // move the median by the share of the few other values (spots); the
        // value itself is the exact answer.
        if bw == 1 {
            let total_kept: u32 = self.hist.iter().sum();
            if let Some((b, &c)) = self.hist.iter().enumerate().max_by_key(|(_, c)| **c)
                && c as f64 >= 0.9 * (total_kept + under + over) as f64
            {
                return (lof + b as f64, 0.0);
            }
        }
        (m, s)
    }

    /// Histogram of `self.samples` into `nb` bins of `2^shift` values from
    /// `lo` (into `self.hist`); returns the counts below and above it.
    fn histogram(&mut self, lo32: u32, shift: u32, nb: usize) -> (u32, u32) {
        // Four interleaved sub-histograms: consecutive samples of a quiet
        // background fall into the same bin, and a single counter would
        // serialise them through memory.
        self.hist4.clear();
        self.hist4.resize(nb, [0; 4]);
        let (mut under, mut over) = (0u32, 0u32);
        let mut count = |v: u32, k: usize, hist4: &mut [[u32; 4]]| {
            if v < lo32 {
                under += 1;
            } else {
                let b = ((v - lo32) >> shift) as usize;
                match hist4.get_mut(b) {
                    Some(c) => c[k] += 1,
                    None => over += 1,
                }
            }
        };
        let mut quads = self.samples.chunks_exact(4);
        for q in &mut quads {
            for (k, &v) in q.iter().enumerate() {
                count(v, k, &mut self.hist4);
            }
        }
        for &v in quads.remainder() {
            count(v, 0, &mut self.hist4);
        }
        self.hist.clear();
        self.hist
            .extend(self.hist4.iter().map(|c| c.iter().sum::<u32>()));
        (under, over)
    }

    /// The interpolated background at `(x, y)` (frame pixel coordinates), DN.
    /// NaN before the first frame.
    pub(crate) fn at(&self, x: f64, y: f64) -> f64 {
        if self.values.is_empty() {
            return f64::NAN;
        }
        self.bilinear(self.locate_x(x), self.locate_y(y))
    }

    /// The mesh interpolated at a located column `(ix, fx)` and row `(iy, fy)`
    /// ([`BackgroundMesh::locate_x`], [`BackgroundMesh::locate_y`]).
    #[inline]
    pub(crate) fn bilinear(&self, (ix, fx): (usize, f64), (iy, fy): (usize, f64)) -> f64 {
        let nx = self.nx;
        let m = |i: usize, j: usize| self.values[j * nx + i];
        let (ix1, iy1) = ((ix + 1).min(nx - 1), (iy + 1).min(self.ny - 1));
        let top = m(ix, iy) * (1.0 - fx) + m(ix1, iy) * fx;
        let bot = m(ix, iy1) * (1.0 - fx) + m(ix1, iy1) * fx;
        top * (1.0 - fy) + bot * fy
    }

    /// Segment and fraction of column `x` between the cell centres.
    pub(crate) fn locate_x(&self, x: f64) -> (usize, f64) {
        locate(&self.centres_x, x)
    }

    /// Segment and fraction of row `y` between the cell centres.
    pub(crate) fn locate_y(&self, y: f64) -> (usize, f64) {
        locate(&self.centres_y, y)
    }

    /// Cell centre coordinates along x.
    pub(crate) fn centres_x(&self) -> &[f64] {
        &self.centres_x
    }

    /// Cell centre coordinates along y.
    pub(crate) fn centres_y(&self) -> &[f64] {
        &self.centres_y
    }

    /// Number of cell columns.
    pub(crate) fn columns(&self) -> usize {
        self.nx
    }

    /// The mesh interpolated in y at row `y`, one value per cell column, into
    /// `out[..columns()]`.
    pub(crate) fn row_into(&self, y: usize, out: &mut [f64]) {
        let nx = self.nx;
        let (iy, fy) = self.locate_y(y as f64);
        let iy1 = (iy + 1).min(self.ny - 1);
        for i in 0..nx {
            let a = self.values[iy * nx + i];
            let b = self.values[iy1 * nx + i];
            out[i] = a * (1.0 - fy) + b * fy;
        }
    }
}

/// Segment index and fraction for linear interpolation between centres,
/// extrapolating linearly beyond the outer ones (fraction outside [0, 1]).
fn locate(centres: &[f64], v: f64) -> (usize, f64) {
    let n = centres.len();
    if n < 2 {
        return (0, 0.0);
    }
    // The segment [centres[i], centres[i + 1]] holding v, the first or
    // last one outside.
    let i = centres
        .partition_point(|&c| c <= v)
        .saturating_sub(1)
        .min(n - 2);
    let f = (v - centres[i]) / (centres[i + 1] - centres[i]);
    (i, f)
}

/// σ-clipped median and σ of integer samples, exact reference by sorting.
/// Returns `(median, σ)`; the median of an even count is the mean of the two
/// middle values, σ = 1.4826·MAD.
pub fn clipped_stats_reference(samples: &[u32], clip: f64) -> Option<(f64, f64)> {
    if samples.is_empty() {
        return None;
    }
    let mut v: Vec<f64> = samples.iter().map(|&s| s as f64).collect();
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut m, mut s) = (0.0, 0.0);
    for _ in 0..3 {
        let mut kept: Vec<f64> = v.iter().copied().filter(|x| *x >= lo && *x <= hi).collect();
        if kept.is_empty() {
            break;
        }
        m = crate::math::median_in_place(&mut kept)?;
        let mut dev: Vec<f64> = kept.iter().map(|x| (x - m).abs()).collect();
        s = 1.4826 * crate::math::median_in_place(&mut dev)?;
        lo = m - clip * s;
        hi = m + clip * s;
    }
    v.clear();
    Some((m, s))
}

/// Quantile `q` of a histogram whose bin `b` holds the integers
/// `lo + b·w .. lo + b·w + w − 1`, each value spread uniformly over ±½ (so a
/// constant sample gives exactly its value). `under`/`over` count samples
/// below/above the histogram and take the ranks at the ends.
fn hist_quantile(
    hist: &[u32],
    b0: usize,
    b1: usize,
    lo: f64,
    w: f64,
    under: u32,
    total: u32,
    q: f64,
) -> f64 {
    let target = q * total as f64;
    let mut cum = under as f64;
    if target <= cum {
        return lo + b0 as f64 * w - 0.5;
    }
    for b in b0..b1 {
        let c = hist[b] as f64;
        if c > 0.0 && cum + c >= target {
            let frac = (target - cum) / c;
            return lo + b as f64 * w - 0.5 + frac * w;
        }
        cum += c;
    }
    lo + b1 as f64 * w - 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TestRng;

    #[test]
    fn histogram_cell_stats_match_the_exact_reference() {
        let mut mesh = BackgroundMesh::default();
        let clip = BackgroundMeshParams::default().clip_sigma;
        let mut rng = TestRng::new(2);
        for &(mean, s, shift, outliers) in &[
            (100.0f64, 0.0f64, 0u32, 0usize),
            (100.0, 0.0, 0u32, 0usize),
            (50.0, 1.0, 0, 0),
            (30.0, 3.0, 0, 20),
            (2000.0, 40.0, 0, 50),
            (300.0, 30.0, 4, 30),
            (20000.0, 1000.0, 0, 100),
            (3.0, 2.0, 0, 0),
        ] {
            mesh.samples.clear();
            for k in 0..1024 {
                let v = if k < outliers {
                    mean + 50.0 * s.max(1.0)
                } else {
                    mean + s * rng.normal()
                };
                let q = ((v.max(0.0) as u32) >> shift) << shift;
                mesh.samples.push(q);
            }
            let (m, sg) = mesh.cell_stats(clip);
            let (mr, sr) = clipped_stats_reference(&mesh.samples, 3.0).unwrap();
            // Both estimate the same thing; the histogram interpolates inside bins,
            // the reference returns order statistics: they agree to a fraction of σ.
            let step = (1u32 << shift) as f64;
            let tol = 0.05 * sr.max(step) + 0.5 * step;
            assert!(
                (m - mr).abs() <= tol,
                "mean {mean} s {s}: hist {m} vs exact {mr}"
            );
            assert!(
                (sg - sr).abs() <= 0.15 * sr + step,
                "σ: hist {sg} vs exact {sr}"
            );
            if s == 0.0 {
                assert_eq!(m, mean, "a constant cell gives its value exactly");
            }
        }
    }
}
