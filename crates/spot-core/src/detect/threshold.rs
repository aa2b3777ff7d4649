//! Stage 4 of the detector: the `k·σ` threshold of the smoothed frame, streamed
//! row by row into runs of foreground pixels.
//!
//! A pixel is foreground when its smoothed value exceeds the interpolated
//! background by `T = max(k·σ_smoothed, floor_quanta·q)` (q the quantisation
//! step, e.g. 16 for 12-bit data left-shifted into 16 bits), plus the median of
//! (smoothed − background), which is ≈ 0 for symmetric noise and corrects for
//! skewed noise (a black level clipped at 0).
//!
//! Cheapest rejection first: per block of 32 columns × 16 rows the lowest
//! threshold is found once; the smoother's bound (the block's largest vertical
//! sum) proves most blocks below it before any horizontal sum is formed; only
//! blocks that may hold a spot get the exact sums and the per-pixel threshold.
//! Within `taps / 2` px of the frame's edge the replicated border raises the
//! smoothed noise (σ × 1.48 on the outermost column for 7 taps), and `k·σ` is
//! scaled by the same factor ([`border_noise_gain`]) so the false-alarm rate is
//! uniform up to the border.
//!
//! The default `k = 6` follows from the expected number of noise excursions of
//! a smoothed Gaussian field (the Euler characteristic density
//! `N·λ/(2π)^{3/2}·k·e^{−k²/2}` with `λ = 1/(2σ_k²)`): for a 2432×2048 frame and
//! σ_k = 1.22 px it is 0.01 components per frame at k = 6 (2 at k = 5), so a
//! noise-only frame gives no detection on average; σ = 2 spots at 15 dB reach
//! about 17 σ_smoothed and are all found.

use crate::detect::background::BackgroundMesh;
use crate::detect::smooth::{BLOCK, Smoother, binomial};
use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// Parameters of the threshold (key `detector.threshold`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct ThresholdParams {
    /// Detection threshold `k` in units of the smoothed image's noise σ.
    /// > 0, default 6 (see the [module docs](self) for why).
    pub sigma: f64,
    /// Floor of the threshold in quantisation steps of the data (1 DN for
    /// ordinary data, 16 DN for 12-bit data shifted left by 4), for frames
    /// without measurable noise, where `k·σ` would be 0. ≥ 0, default 2.
    pub floor_quanta: f64,
}

impl Default for ThresholdParams {
    fn default() -> Self {
        ThresholdParams {
            sigma: 6.0,
            floor_quanta: 2.0,
        }
    }
}

impl ThresholdParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::positive("threshold.sigma", self.sigma)?;
        check::non_negative("threshold.floor_quanta", self.floor_quanta)
    }

    /// The threshold above the local background, DN, for the smoothed frame's
    /// noise `smoothed_noise` (DN) and the data's quantisation step `quantum`.
    pub fn level(&self, smoothed_noise: f64, quantum: u32) -> f64 {
        (self.sigma * smoothed_noise).max(self.floor_quanta * quantum as f64)
    }
}

/// A run of foreground pixels in one row.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Run {
    pub(crate) y: u32,
    pub(crate) x0: u32,
    /// Inclusive.
    pub(crate) x1: u32,
}

/// The streamed threshold: the foreground runs of the last frame and the
/// per-row buffers that find them.
#[derive(Clone, Debug, Default)]
pub(crate) struct Thresholder {
    /// Per-column and per-row noise gain of the replicated-border smoothing
    /// ([`border_noise_gain`]); 1 in the interior.
    gain_cols: Vec<f64>,
    gain_rows: Vec<f64>,
    /// Per block, the lowest threshold of the current band (smoothed units).
    thr_row: Vec<u32>,
    /// Per block, the lowest background of the current band of rows.
    band_min: Vec<f64>,
    /// Exact smoothed values of the current row (where computed).
    smoothed: Vec<u32>,
    /// The mesh interpolated at the current row, one value per cell column.
    bg_cols: Vec<f64>,
    /// Per column, the mesh segment and fraction along x.
    col_seg: Vec<u32>,
    col_frac: Vec<f64>,
    /// Per block, the columns where the background can take its minimum
    /// (`crit_cols[crit_start[b]..crit_start[b + 1]]`).
    crit_cols: Vec<u32>,
    crit_start: Vec<u32>,
    runs: Vec<Run>,
}

impl Thresholder {
    /// The foreground runs of the last frame, in reading order.
    pub(crate) fn runs(&self) -> &[Run] {
        &self.runs
    }

    /// Streams the frame through the smoothing and the threshold `thr` (DN
    /// above the background, plus `offset`), collecting foreground runs.
    /// Cheapest rejection first: per block of 32 columns the smoothed row is
    /// compared with the block's *lowest* threshold (one vectorised compare
    /// against a constant); only blocks with a pixel above it get the exact
    /// per-pixel threshold.
    pub(crate) fn stream<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        mesh: &BackgroundMesh,
        smoother: &mut Smoother,
        taps: usize,
        thr: f64,
        offset: f64,
    ) {
        const BAND: usize = 16;
        let (w, h) = (view.width(), view.height());
        let scale = (1u64 << (2 * (taps - 1))) as f64;
        let nblocks = w.div_ceil(BLOCK);
        self.bg_cols.resize(mesh.columns(), 0.0);
        self.thr_row.resize(nblocks, 0);
        self.prepare_columns(mesh, w, BLOCK);
        self.runs.clear();
        // The block test uses the interior threshold, a lower bound everywhere
        // (the border gains are ≥ 1); the exact test scales it near the border.
        let t = thr + offset;
        if self.gain_cols.len() != w {
            self.gain_cols = border_noise_gain(taps, w);
        }
        if self.gain_rows.len() != h {
            self.gain_rows = border_noise_gain(taps, h);
        }
        smoother.start(w, taps);
        self.smoothed.resize(w, 0);
        for y in 0..h {
            if y % BAND == 0 {
                self.band_thresholds(mesh, y, (y + BAND).min(h), t, scale);
            }
            let thr_y = thr * self.gain_rows[y];
            mesh.row_into(y, &mut self.bg_cols);
            smoother.load_row(view, y);
            let mut open: Option<usize> = None;
            for b in 0..nblocks {
                let (x0, x1) = (b * BLOCK, ((b + 1) * BLOCK).min(w));
                let tb = self.thr_row[b];
                // Cheapest rejection first: one max of the vertical sums proves
                // most background blocks below the threshold.
                let any = smoother.block_bound(b) > tb as u64 && {
                    smoother.exact_into(x0, &mut self.smoothed[x0..x1]);
                    self.smoothed[x0..x1].iter().any(|&v| v > tb)
                };
                if !any {
                    if let Some(start) = open.take() {
                        self.runs.push(Run {
                            y: y as u32,
                            x0: start as u32,
                            x1: (x0 - 1) as u32,
                        });
                    }
                    continue;
                }
                for (x, &v) in self.smoothed.iter().enumerate().take(x1).skip(x0) {
                    // v > ⌊u⌋ ⟺ v > u for an integer v: no floor needed.
                    let bg = bg_at(&self.col_seg, &self.col_frac, &self.bg_cols, x);
                    let fg = v as f64 > (bg + offset + thr_y * self.gain_cols[x]) * scale;
                    match (fg, open) {
                        (true, None) => open = Some(x),
                        (false, Some(start)) => {
                            self.runs.push(Run {
                                y: y as u32,
                                x0: start as u32,
                                x1: (x - 1) as u32,
                            });
                            open = None;
                        }
                        _ => {}
                    }
                }
            }
            if let Some(start) = open {
                self.runs.push(Run {
                    y: y as u32,
                    x0: start as u32,
                    x1: (w - 1) as u32,
                });
            }
        }
    }

    /// Per-column segment index and interpolation fraction along x (linear
    /// between cell centres, extrapolated beyond the outer ones).
    ///
    /// Also lists, per block of `block` columns, the columns where the
    /// piecewise-linear background can take its minimum over the block: the
    /// block's ends and the columns either side of each cell centre inside.
    fn prepare_columns(&mut self, mesh: &BackgroundMesh, w: usize, block: usize) {
        self.col_seg.clear();
        self.col_frac.clear();
        for x in 0..w {
            let (i, f) = mesh.locate_x(x as f64);
            self.col_seg.push(i as u32);
            self.col_frac.push(f);
        }
        self.crit_cols.clear();
        self.crit_start.clear();
        for b in 0..w.div_ceil(block) {
            let (x0, x1) = (b * block, ((b + 1) * block).min(w) - 1);
            self.crit_start.push(self.crit_cols.len() as u32);
            self.crit_cols.push(x0 as u32);
            self.crit_cols.push(x1 as u32);
            for &c in mesh.centres_x() {
                if c > x0 as f64 && c < x1 as f64 {
                    self.crit_cols.push(c.floor() as u32);
                    self.crit_cols.push(c.ceil() as u32);
                }
            }
        }
        self.crit_start.push(self.crit_cols.len() as u32);
    }

    /// Per block of columns, the lowest threshold (in smoothed units, minus 1)
    /// over rows `y0 .. y1`: the background is bilinear between cell centres,
    /// so its minimum over a block × band rectangle of pixels lies on a
    /// critical column (block ends, either side of a cell centre) of a
    /// critical row (band ends, either side of a cell centre row). Computed
    /// once per band rather than per row.
    fn band_thresholds(&mut self, mesh: &BackgroundMesh, y0: usize, y1: usize, t: f64, scale: f64) {
        let nblocks = self.thr_row.len();
        self.band_min.clear();
        self.band_min.resize(nblocks, f64::INFINITY);
        let mut rows = [y0, y1 - 1, 0, 0, 0, 0];
        let mut n = 2;
        for &c in mesh.centres_y() {
            if c > y0 as f64 && c < (y1 - 1) as f64 && n + 2 <= rows.len() {
                rows[n] = c.floor() as usize;
                rows[n + 1] = c.ceil() as usize;
                n += 2;
            }
        }
        for &yy in &rows[..n] {
            mesh.row_into(yy, &mut self.bg_cols);
            for b in 0..nblocks {
                let (lo, hi) = (self.crit_start[b] as usize, self.crit_start[b + 1] as usize);
                let m = self.crit_cols[lo..hi]
                    .iter()
                    .map(|&x| bg_at(&self.col_seg, &self.col_frac, &self.bg_cols, x as usize))
                    .fold(self.band_min[b], f64::min);
                self.band_min[b] = m;
            }
        }
        for (tr, &m) in self.thr_row.iter_mut().zip(&self.band_min) {
            *tr = thr_units(m, t, scale).saturating_sub(1);
        }
    }
}

/// How much the replicated-border binomial smoothing of `taps` raises the σ of
/// white noise at each of `n` positions along one axis, relative to the
/// interior: `√(Σⱼ wⱼ² / Σₖ cₖ²)` where `wⱼ` sums the taps that the clamp folds
/// onto pixel `j`. It is 1 in the interior and ≥ 1 everywhere (folding only adds
/// weights: `(a + b)² ≥ a² + b²`); 1.48 on the outermost column for 7 taps. The
/// threshold is scaled by it (per axis, the kernel being separable), or a frame's
/// outermost rows and columns would be thresholded at about 4σ instead of 6σ and
/// yield false spots along the border of noisy frames.
pub fn border_noise_gain(taps: usize, n: usize) -> Vec<f64> {
    let taps = taps.clamp(1, 9) | 1;
    let c = binomial(taps);
    let r = taps / 2;
    let interior: f64 = c[..taps].iter().map(|&v| (v as f64).powi(2)).sum();
    let mut gain = vec![1.0; n];
    for (i, g) in gain.iter_mut().enumerate() {
        if i >= r && i + r < n {
            continue;
        }
        // Weight per offset j − i + r of the pixels actually read (≤ taps of them).
        let mut w = [0.0f64; 9];
        for (k, &ck) in c[..taps].iter().enumerate() {
            let j = (i as i64 + k as i64 - r as i64).clamp(0, n as i64 - 1);
            w[(j - i as i64 + r as i64) as usize] += ck as f64;
        }
        *g = (w.iter().map(|v| v * v).sum::<f64>() / interior).sqrt();
    }
    gain
}

/// Linear interpolation of the row's per-cell-column backgrounds at column `x`.
#[inline]
fn bg_at(seg: &[u32], frac: &[f64], cols: &[f64], x: usize) -> f64 {
    let i = seg[x] as usize;
    let a = cols[i];
    let b = cols[(i + 1).min(cols.len() - 1)];
    a + frac[x] * (b - a)
}

/// `⌊(background + t)·scale⌋` in the smoothed image's integer units, saturating.
#[inline]
fn thr_units(bg: f64, t: f64, scale: f64) -> u32 {
    ((bg + t) * scale).floor().clamp(0.0, u32::MAX as f64) as u32
}
