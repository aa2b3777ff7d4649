//! The full-frame detector that feeds cut-outs to the per-spot estimators.
//!
//! Stages, cheapest rejection first:
//!
//! 1. **Background mesh** — the frame is divided into cells of about
//!    [`DetectorParams::mesh_cell`] px; in each, a sub-sample of the pixels gives
//!    a σ-clipped median (histogram-based, exact for integer data; an exact
//!    sort-based reference is kept for the tests). The cell medians are
//!    interpolated bilinearly between cell centres (linearly extrapolated
//!    beyond the outer centres), so gradients and vignetting cancel.
//! 2. **Noise** — on a sparse grid (about 8 000 points) the background-
//!    subtracted frame and the smoothed frame are sampled; σ = 1.4826·MAD of
//!    each (σ-clipped once). The threshold uses the *measured* noise of the
//!    smoothed image, so spatially correlated noise (binned, demosaiced or
//!    compressed frames) is handled without assuming white noise. The raw σ
//!    reported (and handed to the estimators) is re-measured after detection
//!    without the samples inside the cut-outs; where the raw MAD is stuck on
//!    the integer lattice (σ < 2 quantisation steps) it is derived from the
//!    smoothed σ and the kernel's white-noise gain.
//! 3. **Matched smoothing** — a separable binomial kernel
//!    ([`DetectorParams::smoothing_taps`], default 7 taps, σ ≈ 1.22 px, close to
//!    the optimal matched filter for σ ≈ 1–2 px spots), in exact integer
//!    arithmetic, streamed row by row ([`Smoother`] in [`super::smooth`]: a
//!    vertical sum straight from the frame's rows in 16-bit lanes for 8-bit
//!    input, then a horizontal one; no full-frame smoothed copy). A plain 2-D
//!    reference ([`smooth_reference`]) is kept beside it and the tests hold
//!    them equal.
//! 4. **Threshold** — a pixel is foreground when its smoothed value exceeds the
//!    interpolated background by `T = max(k·σ_smoothed, min_threshold·q)` (q the
//!    quantisation step, e.g. 16 for 12-bit data left-shifted into 16 bits),
//!    plus the median of (smoothed − background), which is ≈ 0 for symmetric
//!    noise and corrects for skewed noise (a black level clipped at 0).
//!    Cheapest rejection first: per block of 32 columns × 16 rows the lowest
//!    threshold is found once; the smoother's bound (the block's largest
//!    vertical sum) proves most blocks below it before any horizontal sum is
//!    formed; only blocks that may hold a spot get the exact sums and the
//!    per-pixel threshold. The noise is sampled on at most 8192 grid points. Within
//!    `taps / 2` px of the frame's edge the replicated border raises the
//!    smoothed noise (σ × 1.48 on the outermost column for 7 taps), and `k·σ`
//!    is scaled by the same factor ([`border_noise_gain`]) so the false-alarm
//!    rate is uniform up to the border.
//!    The default `k = 6` follows from the expected number of noise excursions
//!    of a smoothed Gaussian field (the Euler characteristic density
//!    `N·λ/(2π)^{3/2}·k·e^{−k²/2}` with `λ = 1/(2σ_k²)`): for a 2432×2048 frame
//!    and σ_k = 1.22 px it is 0.01 components per frame at k = 6 (2 at k = 5),
//!    so a noise-only frame gives no detection on average; σ = 2 spots at 15 dB
//!    reach about 17 σ_smoothed and are all found.
//! 5. **Connected components** — 8-connected, over run-length encoded
//!    foreground rows with a union–find on the runs; area, bounding box, peak,
//!    flux above background and saturated count per component.
//! 6. **Rejection and flags** — minimum/maximum area; **hot pixels** (the
//!    component's brightest pixel stands more than
//!    [`DetectorParams::hot_pixel_ratio`] × above its brightest 8-neighbour; a
//!    real spot never has a PSF narrower than ~1 px, for which the ratio is
//!    ≤ 4.4); **blends** flagged `CROWDED` when the component holds two maxima
//!    separated by a dip (not split); a cut-out per component, grown by a
//!    margin that grows with the component, clipped at the frame border
//!    (`BORDER`).
//!
//! A [`Detector`] owns every buffer and is reused across frames: the steady
//! state allocates nothing (the candidate and run vectors keep their capacity).

use crate::detect::smooth::binomial;
pub use crate::detect::smooth::{Smoother, smooth_reference};
use crate::error::{Error, check};
use crate::geom::Rect;
use crate::image::{ImageView, Pixel};
use crate::spot::Flags;
use crate::trace::{Mask, Trace};

/// Parameters of the full-frame detector. Neither paper specifies a
/// full-frame detector for its baselines; the defaults work on frames never
/// seen (8/12/16-bit, any background, gradients, vignetting, hot pixels, noise
/// 1–1000 DN).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct DetectorParams {
    /// Target size of a background mesh cell, px (the frame is divided into
    /// `round(W / mesh_cell) × round(H / mesh_cell)` equal cells, at least one).
    /// Larger than the largest spot, smaller than the background's structure.
    /// 4..=4096, default 64.
    pub mesh_cell: usize,
    /// Sub-sampling step inside a mesh cell (every `mesh_step`-th pixel of every
    /// `mesh_step`-th row enters the cell statistics). 1..=64, default 2.
    pub mesh_step: usize,
    /// σ-clipping of the cell statistics: samples beyond `median ± mesh_clip_sigma·σ`
    /// are dropped (two passes). ≥ 1, default 3.
    pub mesh_clip_sigma: f64,
    /// Taps of the binomial smoothing kernel, odd, 1..=9 (1 = no smoothing;
    /// 3, 5, 7, 9 have σ = 0.71, 1.0, 1.22, 1.41 px). Default 7.
    pub smoothing_taps: usize,
    /// Detection threshold `k` in units of the smoothed image's noise σ. Default 6
    /// (see the [module docs](self) for why).
    pub threshold_sigma: f64,
    /// Floor of the threshold in units of the data's quantisation step (1 DN for
    /// ordinary data, 16 DN for 12-bit data shifted left by 4), for frames
    /// without measurable noise. ≥ 0, default 2.
    pub min_threshold: f64,
    /// Smallest component kept, in foreground pixels of the smoothed image.
    /// ≥ 1, default 3.
    pub min_area: usize,
    /// Largest component kept, foreground pixels (larger ones are extended
    /// structures, not spots; they are reported in the trace notes). Default 65536.
    pub max_area: usize,
    /// Hot-pixel rejection: a component whose brightest pixel stands more than
    /// this many times higher above the background than its brightest
    /// 8-neighbour is an isolated hot pixel and is dropped. 0 disables the test.
    /// Default 5 (a Gaussian PSF of σ = 0.5 px centred on a pixel gives 4.4).
    pub hot_pixel_ratio: f64,
    /// The cut-out is the component's bounding box grown on every side by
    /// `max(cutout_min_margin, cutout_scale · max(width, height) / 2)` px, at most
    /// `cutout_max_margin`. Default scale 1.0 (a σ = 2 spot at 15–25 dB gets a
    /// window of about ±3.5σ).
    pub cutout_scale: f64,
    /// Smallest margin around the bounding box, px. Default 3.
    pub cutout_min_margin: usize,
    /// Largest margin around the bounding box, px. Default 32.
    pub cutout_max_margin: usize,
    /// Blend test: two maxima of a component are separate spots when the
    /// smoothed profile between them dips below the lower one by more than
    /// this fraction of its height above the background (and by more than
    /// 5σ of the noise of a 3×3 binomial mean). 0..=1, default 0.25. 1 disables the test.
    pub crowding_dip: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            mesh_cell: 64,
            mesh_step: 2,
            mesh_clip_sigma: 3.0,
            smoothing_taps: 7,
            threshold_sigma: 6.0,
            min_threshold: 2.0,
            min_area: 3,
            max_area: 65536,
            hot_pixel_ratio: 5.0,
            cutout_scale: 1.0,
            cutout_min_margin: 3,
            cutout_max_margin: 32,
            crowding_dip: 0.25,
        }
    }
}

impl DetectorParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("mesh_cell", self.mesh_cell, 4, 4096)?;
        check::int_in_range("mesh_step", self.mesh_step, 1, 64)?;
        check::in_range("mesh_clip_sigma", self.mesh_clip_sigma, 1.0, 100.0)?;
        check::int_in_range("smoothing_taps", self.smoothing_taps, 1, 9)?;
        if self.smoothing_taps.is_multiple_of(2) {
            return Err(Error::invalid(
                "smoothing_taps",
                self.smoothing_taps,
                "an odd number of taps (1, 3, 5, 7, 9)",
            ));
        }
        check::positive("threshold_sigma", self.threshold_sigma)?;
        check::non_negative("min_threshold", self.min_threshold)?;
        check::int_in_range("min_area", self.min_area, 1, usize::MAX)?;
        check::int_in_range("max_area", self.max_area, self.min_area, usize::MAX)?;
        check::non_negative("hot_pixel_ratio", self.hot_pixel_ratio)?;
        check::in_range("cutout_scale", self.cutout_scale, 0.0, 100.0)?;
        check::int_in_range("cutout_min_margin", self.cutout_min_margin, 0, 1024)?;
        check::int_in_range(
            "cutout_max_margin",
            self.cutout_max_margin,
            self.cutout_min_margin,
            4096,
        )?;
        check::in_range("crowding_dip", self.crowding_dip, 0.0, 1.0)?;
        Ok(())
    }
}

/// One detected component, ready for an estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Bounding box of the component's foreground pixels (smoothed image).
    pub bbox: Rect,
    /// The cut-out to hand to an estimator (bbox plus margin, clipped to the frame).
    pub cutout: Rect,
    /// Foreground pixels.
    pub area: usize,
    /// Brightest raw pixel value of the component, DN.
    pub peak: u32,
    /// Column of the brightest pixel (first in reading order).
    pub peak_x: usize,
    /// Row of the brightest pixel.
    pub peak_y: usize,
    /// Σ (raw − background) over the foreground pixels, DN.
    pub flux: f64,
    /// Interpolated background at the cut-out's centre, DN.
    pub background: f64,
    /// Slope of the interpolated background across the cut-out along x, DN/px.
    pub gradient_x: f64,
    /// Slope along y, DN/px.
    pub gradient_y: f64,
    /// Pixels at or above the saturation level.
    pub saturated: usize,
    /// Separate maxima found by the blend test (1 for an isolated spot).
    pub maxima: usize,
    /// `SATURATED`, `BORDER`, `CROWDED`.
    pub flags: Flags,
}

/// What the detector measured on the last frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FrameStats {
    /// Median of the background mesh, DN.
    pub background: f64,
    /// Robust per-pixel noise σ of the background-subtracted frame, DN.
    pub noise: f64,
    /// Robust noise σ of the smoothed frame, DN.
    pub smoothed_noise: f64,
    /// Median of (smoothed frame − mesh background), DN: ≈ 0 for symmetric
    /// noise, positive for skewed noise (clipped black level). Added to the
    /// threshold.
    pub smoothed_offset: f64,
    /// Threshold above the local background applied to the smoothed frame, DN.
    pub threshold: f64,
    /// Quantisation step of the data (a power of two), DN.
    pub quantum: u32,
    /// Components before any rejection.
    pub components: usize,
    /// Components dropped as hot pixels.
    pub hot_pixels: usize,
    /// Components dropped for their area (too small or too large).
    pub area_rejected: usize,
}

#[derive(Clone, Copy, Debug)]
struct Run {
    y: u32,
    x0: u32,
    /// Inclusive.
    x1: u32,
}

#[derive(Clone, Copy, Debug)]
struct CompAcc {
    area: usize,
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
    peak: u32,
    peak_x: usize,
    peak_y: usize,
    flux: f64,
    saturated: usize,
}

/// The full-frame detector (see the [module docs](self)). Reuse one object
/// across frames: it owns every buffer.
#[derive(Clone, Debug)]
pub struct Detector {
    params: DetectorParams,
    // Background mesh.
    mesh: Vec<f64>,
    mesh_sorted: Vec<f64>,
    mesh_nx: usize,
    mesh_ny: usize,
    /// Cell centre coordinates along x and y.
    centres_x: Vec<f64>,
    centres_y: Vec<f64>,
    samples: Vec<u32>,
    pilot: Vec<u32>,
    hist: Vec<u32>,
    /// Four interleaved sub-histograms of a cell (summed into `hist`).
    hist4: Vec<[u32; 4]>,
    // Streaming smoothing.
    smoother: Smoother,
    /// Per-column and per-row noise gain of the replicated-border smoothing
    /// ([`border_noise_gain`]); 1 in the interior.
    gain_cols: Vec<f64>,
    gain_rows: Vec<f64>,
    thr_row: Vec<u32>,
    /// Per block, the lowest background of the current band of rows.
    band_min: Vec<f64>,
    /// Exact smoothed values of the current row (where computed).
    smoothed: Vec<u32>,
    bg_cols: Vec<f64>,
    col_seg: Vec<u32>,
    col_frac: Vec<f64>,
    crit_cols: Vec<u32>,
    crit_start: Vec<u32>,
    noise_a: Vec<f32>,
    noise_b: Vec<f32>,
    noise_c: Vec<f32>,
    noise_scratch: SelectScratch,
    noise_mask: Vec<bool>,
    /// Sampled columns of the noise grid with their mesh segment.
    noise_xloc: Vec<(usize, (usize, f64))>,
    noise_step: usize,
    /// Noise gain of the smoothing kernel for white noise.
    white_gain: f64,
    noise_cols: usize,
    // Components.
    runs: Vec<Run>,
    parent: Vec<u32>,
    comp_of_root: Vec<u32>,
    comps: Vec<CompAcc>,
    /// Component index of each run.
    run_comp: Vec<u32>,
    maxima: Vec<(f64, usize, usize)>,
    kept: Vec<(f64, usize, usize)>,
    candidates: Vec<Candidate>,
    local: Vec<f64>,
    stats: FrameStats,
    width: usize,
    height: usize,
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

impl Detector {
    /// A detector with validated parameters.
    pub fn new(params: DetectorParams) -> Result<Self, Error> {
        params.validate()?;
        Ok(Detector {
            params,
            mesh: Vec::new(),
            mesh_sorted: Vec::new(),
            mesh_nx: 0,
            mesh_ny: 0,
            centres_x: Vec::new(),
            centres_y: Vec::new(),
            samples: Vec::new(),
            pilot: Vec::new(),
            hist: Vec::new(),
            hist4: Vec::new(),
            smoother: Smoother::default(),
            gain_cols: Vec::new(),
            gain_rows: Vec::new(),
            thr_row: Vec::new(),
            band_min: Vec::new(),
            smoothed: Vec::new(),
            bg_cols: Vec::new(),
            col_seg: Vec::new(),
            col_frac: Vec::new(),
            crit_cols: Vec::new(),
            crit_start: Vec::new(),
            noise_a: Vec::new(),
            noise_b: Vec::new(),
            noise_c: Vec::new(),
            noise_scratch: SelectScratch::default(),
            noise_mask: Vec::new(),
            noise_xloc: Vec::new(),
            noise_step: 1,
            white_gain: 1.0,
            noise_cols: 1,
            runs: Vec::new(),
            parent: Vec::new(),
            comp_of_root: Vec::new(),
            comps: Vec::new(),
            run_comp: Vec::new(),
            maxima: Vec::new(),
            kept: Vec::new(),
            candidates: Vec::new(),
            local: Vec::new(),
            stats: FrameStats::default(),
            width: 0,
            height: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// What was measured on the last frame.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// The candidates of the last frame.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates
    }

    /// The interpolated background of the last frame at `(x, y)` (frame pixel
    /// coordinates), DN. NaN before the first frame.
    pub fn background_at(&self, x: f64, y: f64) -> f64 {
        if self.mesh.is_empty() {
            return f64::NAN;
        }
        self.bilinear(
            Self::locate(&self.centres_x, x),
            Self::locate(&self.centres_y, y),
        )
    }

    /// The mesh interpolated at a located column `(ix, fx)` and row `(iy, fy)`
    /// ([`Detector::locate`]).
    #[inline]
    fn bilinear(&self, (ix, fx): (usize, f64), (iy, fy): (usize, f64)) -> f64 {
        let nx = self.mesh_nx;
        let m = |i: usize, j: usize| self.mesh[j * nx + i];
        let (ix1, iy1) = ((ix + 1).min(nx - 1), (iy + 1).min(self.mesh_ny - 1));
        let top = m(ix, iy) * (1.0 - fx) + m(ix1, iy) * fx;
        let bot = m(ix, iy1) * (1.0 - fx) + m(ix1, iy1) * fx;
        top * (1.0 - fy) + bot * fy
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

    /// Detects the spots of `view` (saturation level `saturation`, DN) and
    /// returns the candidates, sorted in reading order of their bounding boxes.
    pub fn detect<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        saturation: u32,
        mut trace: Option<&mut Trace>,
    ) -> &[Candidate] {
        self.width = view.width();
        self.height = view.height();
        self.candidates.clear();
        self.stats = FrameStats::default();
        let quantum = self.background_mesh(view);
        self.stats.quantum = quantum;
        self.measure_noise(view);
        let t = (self.params.threshold_sigma * self.stats.smoothed_noise)
            .max(self.params.min_threshold * quantum as f64);
        self.stats.threshold = t;
        if let Some(tr) = trace.as_deref_mut() {
            let full = view.rect();
            tr.threshold(full, "detect", t);
            tr.threshold(full, "background", self.stats.background);
            tr.threshold(full, "noise", self.stats.noise);
            tr.threshold(full, "noise_smoothed", self.stats.smoothed_noise);
        }
        self.stream_threshold(view);
        self.label();
        self.components(view, saturation);
        self.finish(view, trace);
        if !self.candidates.is_empty() {
            let cands = std::mem::take(&mut self.candidates);
            self.stats.noise = self.raw_noise(Some(&cands));
            self.candidates = cands;
        }
        &self.candidates
    }

    /// Fills the mesh; returns the data's power-of-two quantisation step.
    fn background_mesh<P: Pixel>(&mut self, view: ImageView<'_, P>) -> u32 {
        let (w, h) = (view.width(), view.height());
        let cell = self.params.mesh_cell;
        let nx = ((w as f64 / cell as f64).round() as usize).max(1);
        let ny = ((h as f64 / cell as f64).round() as usize).max(1);
        self.mesh_nx = nx;
        self.mesh_ny = ny;
        self.mesh.clear();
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
        let step = self.params.mesh_step;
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
                let (m, _) = self.cell_stats();
                self.mesh.push(m * (1u64 << tz) as f64);
            }
        }
        self.mesh_sorted.clear();
        self.mesh_sorted.extend_from_slice(&self.mesh);
        self.stats.background = crate::math::median_in_place(&mut self.mesh_sorted).unwrap_or(0.0);
        if or_all == 0 {
            1
        } else {
            1 << or_all.trailing_zeros()
        }
    }

    /// σ-clipped median of `self.samples` by histogram (exact for integer
    /// data up to the within-bin interpolation; bins of width 1 when the noise
    /// is below 8 DN).
    fn cell_stats(&mut self) -> (f64, f64) {
        let clip = self.params.mesh_clip_sigma;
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
        // Four interleaved sub-histograms: consecutive samples of a quiet
        // background fall into the same bin, and a single counter would
        // serialise them through memory.
        self.hist4.clear();
        self.hist4.resize(nb, [0; 4]);
        let (mut under, mut over) = (0u32, 0u32);
        let lo32 = lo as u32;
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

    /// Robust noise of the background-subtracted and of the smoothed frame on a
    /// sparse grid of about 8 000 points.
    fn measure_noise<P: Pixel>(&mut self, view: ImageView<'_, P>) {
        let (w, h) = (view.width(), view.height());
        let taps = self.params.smoothing_taps;
        let c = binomial(taps);
        let norm = 1.0 / (1u64 << (2 * (taps - 1))) as f64;
        // At most 8192 points (a small ROI is sampled densely, never more).
        let step = (((w * h) as f64 / 8192.0).sqrt().ceil() as usize).max(1);
        self.noise_step = step;
        self.noise_a.clear();
        self.noise_b.clear();
        let mut xloc = std::mem::take(&mut self.noise_xloc);
        xloc.clear();
        xloc.extend(
            (step / 2..w)
                .step_by(step)
                .map(|x| (x, Self::locate(&self.centres_x, x as f64))),
        );
        // The smoothed samples come from the same exact sums as the threshold
        // (one vertical pass per sampled row, then one column each).
        self.smoother.start(w, taps);
        let mut one = [0u32; 1];
        for y in (step / 2..h).step_by(step) {
            self.smoother.load_row(view, y);
            let row = view.row(y);
            let yloc = Self::locate(&self.centres_y, y as f64);
            for &(x, loc) in &xloc {
                let bg = self.bilinear(loc, yloc);
                self.noise_a.push((row[x].to_f64() - bg) as f32);
                self.smoother.exact_into(x, &mut one);
                self.noise_b.push((one[0] as f64 * norm - bg) as f32);
            }
        }
        self.noise_xloc = xloc;
        self.noise_cols = w.saturating_sub(step / 2).div_ceil(step);
        let (offset, sn) = median_sigma(&mut self.noise_b, 3.0, &mut self.noise_scratch);
        self.stats.smoothed_noise = sn;
        // For symmetric noise the smoothed frame's median sits on the mesh
        // background (offset ≈ 0). For skewed noise — a black level clipped
        // at 0, where half the pixels read 0 — the median of the raw pixels
        // (the mesh) lies below their mean, which is what smoothing converges
        // to; the threshold is taken from the smoothed frame's own median.
        self.stats.smoothed_offset = offset;
        // The smoothing kernel's gain for white noise: √Σcₐ²c_b² / Σcₐc_b.
        let c2: f64 = c[..taps].iter().map(|&v| (v as f64) * (v as f64)).sum();
        self.white_gain = c2 / (1u64 << (2 * (taps - 1))) as f64;
        self.stats.noise = self.raw_noise(None);
    }

    /// σ of the background-subtracted frame from the raw samples, leaving out
    /// samples inside `exclude` rectangles (the spots' cut-outs once they are
    /// known), σ-clipped at 3σ. When that σ is below two quantisation steps the
    /// MAD is stuck on the integer lattice (it jumps between multiples of ½ DN
    /// for σ ≈ 1 DN); then the smoothed image's σ divided by the kernel's
    /// white-noise gain is used instead (it is fine-grained, and it is 0 for a
    /// noise-free frame).
    fn raw_noise(&mut self, exclude: Option<&[Candidate]>) -> f64 {
        let step = self.noise_step.max(1);
        let cols = self.noise_cols.max(1);
        let n = self.noise_a.len();
        self.noise_mask.clear();
        self.noise_mask.resize(n, false);
        if let Some(cands) = exclude {
            // Grid points inside each cut-out: index ranges, no per-sample search.
            let first = |a: usize| (a + step - step / 2 - 1).checked_div(step).unwrap_or(0);
            for c in cands {
                let r = c.cutout;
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
                        if let Some(m) = self.noise_mask.get_mut(j * cols + i) {
                            *m = true;
                        }
                    }
                }
            }
        }
        self.noise_c.clear();
        for (v, &m) in self.noise_a.iter().zip(&self.noise_mask) {
            if !m {
                self.noise_c.push(*v);
            }
        }
        if self.noise_c.len() < 16 {
            return self.stats.noise;
        }
        let q = self.stats.quantum.max(1) as f64;
        let s = mad_sigma(&mut self.noise_c, 3.0, &mut self.noise_scratch);
        if s >= 2.0 * q {
            s
        } else {
            self.stats.smoothed_noise / self.white_gain
        }
    }

    /// Streams the frame through the smoothing and the threshold, collecting
    /// foreground runs. Cheapest rejection first: per block of 32 columns the
    /// smoothed row is compared with the block's *lowest* threshold (one
    /// vectorised compare against a constant); only blocks with a pixel above
    /// it get the exact per-pixel threshold.
    fn stream_threshold<P: Pixel>(&mut self, view: ImageView<'_, P>) {
        use crate::detect::smooth::BLOCK;
        const BAND: usize = 16;
        let (w, h) = (view.width(), view.height());
        let taps = self.params.smoothing_taps;
        let scale = (1u64 << (2 * (taps - 1))) as f64;
        let nblocks = w.div_ceil(BLOCK);
        self.bg_cols.resize(self.mesh_nx, 0.0);
        self.thr_row.resize(nblocks, 0);
        self.prepare_columns(w, BLOCK);
        self.runs.clear();
        // The block test uses the interior threshold, a lower bound everywhere
        // (the border gains are ≥ 1); the exact test scales it near the border.
        let (thr, offset) = (self.stats.threshold, self.stats.smoothed_offset);
        let t = thr + offset;
        if self.gain_cols.len() != w {
            self.gain_cols = border_noise_gain(taps, w);
        }
        if self.gain_rows.len() != h {
            self.gain_rows = border_noise_gain(taps, h);
        }
        self.smoother.start(w, taps);
        self.smoothed.resize(w, 0);
        for y in 0..h {
            if y % BAND == 0 {
                self.band_thresholds(y, (y + BAND).min(h), t, scale);
            }
            let thr_y = thr * self.gain_rows[y];
            self.row_background(y);
            self.smoother.load_row(view, y);
            let mut open: Option<usize> = None;
            for b in 0..nblocks {
                let (x0, x1) = (b * BLOCK, ((b + 1) * BLOCK).min(w));
                let tb = self.thr_row[b];
                // Cheapest rejection first: one max of the vertical sums proves
                // most background blocks below the threshold.
                let any = self.smoother.block_bound(b) > tb as u64 && {
                    self.smoother.exact_into(x0, &mut self.smoothed[x0..x1]);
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
    fn prepare_columns(&mut self, w: usize, block: usize) {
        self.col_seg.clear();
        self.col_frac.clear();
        for x in 0..w {
            let (i, f) = Self::locate(&self.centres_x, x as f64);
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
            for &c in &self.centres_x {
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
    fn band_thresholds(&mut self, y0: usize, y1: usize, t: f64, scale: f64) {
        let nblocks = self.thr_row.len();
        self.band_min.clear();
        self.band_min.resize(nblocks, f64::INFINITY);
        let mut rows = [y0, y1 - 1, 0, 0, 0, 0];
        let mut n = 2;
        for &c in &self.centres_y {
            if c > y0 as f64 && c < (y1 - 1) as f64 && n + 2 <= rows.len() {
                rows[n] = c.floor() as usize;
                rows[n + 1] = c.ceil() as usize;
                n += 2;
            }
        }
        for &yy in &rows[..n] {
            self.row_background(yy);
            for b in 0..nblocks {
                let (lo, hi) = (self.crit_start[b] as usize, self.crit_start[b + 1] as usize);
                let m = self.crit_cols[lo..hi]
                    .iter()
                    .map(|&x| self.bg_col(x as usize))
                    .fold(self.band_min[b], f64::min);
                self.band_min[b] = m;
            }
        }
        for (tr, &m) in self.thr_row.iter_mut().zip(&self.band_min) {
            *tr = thr_units(m, t, scale).saturating_sub(1);
        }
    }

    /// The mesh interpolated in y at row `y`, one value per cell column.
    fn row_background(&mut self, y: usize) {
        let nx = self.mesh_nx;
        let (iy, fy) = Self::locate(&self.centres_y, y as f64);
        let iy1 = (iy + 1).min(self.mesh_ny - 1);
        for i in 0..nx {
            let a = self.mesh[iy * nx + i];
            let b = self.mesh[iy1 * nx + i];
            self.bg_cols[i] = a * (1.0 - fy) + b * fy;
        }
    }

    /// Background at column `x` of the current row.
    #[inline]
    fn bg_col(&self, x: usize) -> f64 {
        bg_at(&self.col_seg, &self.col_frac, &self.bg_cols, x)
    }

    fn find(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            let p = parent[i as usize];
            parent[i as usize] = parent[p as usize];
            i = p;
        }
        i
    }

    /// Union–find over the runs: runs in consecutive rows that overlap or touch
    /// diagonally are one component (8-connectivity).
    fn label(&mut self) {
        let n = self.runs.len();
        self.parent.clear();
        self.parent.extend(0..n as u32);
        let mut prev_start = 0usize;
        let mut cur_start = 0usize;
        while cur_start < n {
            let y = self.runs[cur_start].y;
            let mut cur_end = cur_start;
            while cur_end < n && self.runs[cur_end].y == y {
                cur_end += 1;
            }
            let prev_valid = cur_start > 0 && self.runs[cur_start - 1].y + 1 == y;
            if prev_valid {
                let mut p = prev_start;
                for c in cur_start..cur_end {
                    let rc = self.runs[c];
                    while p < cur_start && self.runs[p].x1 + 1 < rc.x0 {
                        p += 1;
                    }
                    let mut q = p;
                    while q < cur_start && self.runs[q].x0 <= rc.x1 + 1 {
                        let a = Self::find(&mut self.parent, c as u32);
                        let b = Self::find(&mut self.parent, q as u32);
                        if a != b {
                            // Keep the smaller index as root: deterministic.
                            let (lo, hi) = (a.min(b), a.max(b));
                            self.parent[hi as usize] = lo;
                        }
                        q += 1;
                    }
                }
            }
            prev_start = cur_start;
            cur_start = cur_end;
        }
    }

    /// Accumulates per-component statistics from the runs and the raw pixels.
    fn components<P: Pixel>(&mut self, view: ImageView<'_, P>, saturation: u32) {
        let n = self.runs.len();
        self.comp_of_root.clear();
        self.comp_of_root.resize(n, u32::MAX);
        self.comps.clear();
        self.run_comp.clear();
        for k in 0..n {
            let root = Self::find(&mut self.parent, k as u32) as usize;
            let id = if self.comp_of_root[root] == u32::MAX {
                self.comp_of_root[root] = self.comps.len() as u32;
                let r = self.runs[k];
                self.comps.push(CompAcc {
                    area: 0,
                    x0: r.x0 as usize,
                    y0: r.y as usize,
                    x1: r.x1 as usize,
                    y1: r.y as usize,
                    peak: 0,
                    peak_x: r.x0 as usize,
                    peak_y: r.y as usize,
                    flux: 0.0,
                    saturated: 0,
                });
                self.comps.len() - 1
            } else {
                self.comp_of_root[root] as usize
            };
            self.run_comp.push(id as u32);
            let r = self.runs[k];
            let bg = self.background_at(0.5 * (r.x0 + r.x1) as f64, r.y as f64);
            let row = &view.row(r.y as usize)[r.x0 as usize..=r.x1 as usize];
            let c = &mut self.comps[id];
            let len = row.len();
            c.area += len;
            c.x0 = c.x0.min(r.x0 as usize);
            c.x1 = c.x1.max(r.x1 as usize);
            c.y1 = c.y1.max(r.y as usize);
            let mut sum = 0u64;
            for (i, p) in row.iter().enumerate() {
                let v = p.to_u32();
                sum += v as u64;
                c.saturated += (v >= saturation) as usize;
                if v > c.peak {
                    c.peak = v;
                    c.peak_x = r.x0 as usize + i;
                    c.peak_y = r.y as usize;
                }
            }
            c.flux += sum as f64 - bg * len as f64;
        }
        self.stats.components = self.comps.len();
    }

    /// Rejection, flags and cut-outs.
    fn finish<P: Pixel>(&mut self, view: ImageView<'_, P>, mut trace: Option<&mut Trace>) {
        let (w, h) = (self.width, self.height);
        let p = self.params.clone();
        for ci in 0..self.comps.len() {
            let c = self.comps[ci];
            if c.area < p.min_area || c.area > p.max_area {
                self.stats.area_rejected += 1;
                if c.area > p.max_area
                    && let Some(t) = trace.as_deref_mut()
                {
                    t.notes.push(format!(
                        "detector: component at ({}, {})–({}, {}) of {} px exceeds max_area {}",
                        c.x0, c.y0, c.x1, c.y1, c.area, p.max_area
                    ));
                }
                continue;
            }
            let bg_peak = self.background_at(c.peak_x as f64, c.peak_y as f64);
            if p.hot_pixel_ratio > 0.0 && self.is_hot(view, &c, bg_peak, p.hot_pixel_ratio) {
                self.stats.hot_pixels += 1;
                if let Some(t) = trace.as_deref_mut() {
                    t.notes.push(format!(
                        "detector: hot pixel at ({}, {}) rejected: {} DN over a background of {:.1}",
                        c.peak_x, c.peak_y, c.peak, bg_peak
                    ));
                }
                continue;
            }
            let bbox = Rect::new(c.x0, c.y0, c.x1 - c.x0 + 1, c.y1 - c.y0 + 1);
            let half = 0.5 * bbox.width.max(bbox.height) as f64;
            let margin = ((p.cutout_scale * half).round() as usize)
                .clamp(p.cutout_min_margin, p.cutout_max_margin);
            let cutout = bbox.expand_clamped(margin, w, h);
            let clipped = bbox.x < margin
                || bbox.y < margin
                || bbox.right() + margin > w
                || bbox.bottom() + margin > h;
            // Background plane over the cut-out: the value at its centre and
            // the mean slopes between its edges.
            let (xc, yc) = (
                cutout.x as f64 + 0.5 * (cutout.width as f64 - 1.0),
                cutout.y as f64 + 0.5 * (cutout.height as f64 - 1.0),
            );
            let background = self.background_at(xc, yc);
            let (x0, x1) = (cutout.x as f64, (cutout.right() - 1) as f64);
            let (y0, y1) = (cutout.y as f64, (cutout.bottom() - 1) as f64);
            let gradient_x = if x1 > x0 {
                (self.background_at(x1, yc) - self.background_at(x0, yc)) / (x1 - x0)
            } else {
                0.0
            };
            let gradient_y = if y1 > y0 {
                (self.background_at(xc, y1) - self.background_at(xc, y0)) / (y1 - y0)
            } else {
                0.0
            };
            let mut flags = Flags::NONE;
            flags.set_if(Flags::SATURATED, c.saturated > 0);
            flags.set_if(Flags::BORDER, clipped);
            let maxima = if p.crowding_dip < 1.0 {
                self.count_maxima(view, bbox.expand_clamped(1, w, h), bbox, background)
            } else {
                1
            };
            flags.set_if(Flags::CROWDED, maxima > 1);
            if let Some(t) = trace.as_deref_mut() {
                t.spot_regions.push(cutout);
                let mut bits = vec![false; bbox.area()];
                for (r, &comp) in self.runs.iter().zip(&self.run_comp) {
                    if comp as usize == ci {
                        for x in r.x0..=r.x1 {
                            bits[(r.y as usize - bbox.y) * bbox.width + (x as usize - bbox.x)] =
                                true;
                        }
                    }
                }
                t.masks.push(Mask { rect: bbox, bits });
            }
            self.candidates.push(Candidate {
                bbox,
                cutout,
                area: c.area,
                peak: c.peak,
                peak_x: c.peak_x,
                peak_y: c.peak_y,
                flux: c.flux,
                background,
                gradient_x,
                gradient_y,
                saturated: c.saturated,
                maxima,
                flags,
            });
        }
        self.candidates.sort_by_key(|c| (c.bbox.y, c.bbox.x));
        // A neighbour's pixels inside the cut-out disturb every estimator:
        // flag both. Sweep in bbox order; cut-outs reach at most
        // `cutout_max_margin` beyond their box.
        let n = self.candidates.len();
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (self.candidates[i], self.candidates[j]);
                if b.bbox.y >= a.bbox.bottom() + p.cutout_max_margin {
                    break;
                }
                if a.cutout.intersect(&b.bbox).is_some() {
                    self.candidates[i].flags.insert(Flags::CROWDED);
                }
                if b.cutout.intersect(&a.bbox).is_some() {
                    self.candidates[j].flags.insert(Flags::CROWDED);
                }
            }
        }
    }

    fn is_hot<P: Pixel>(&self, view: ImageView<'_, P>, c: &CompAcc, bg: f64, ratio: f64) -> bool {
        let (px, py) = (c.peak_x as i64, c.peak_y as i64);
        let mut nmax = f64::NEG_INFINITY;
        for dy in -1..=1 {
            for dx in -1..=1 {
                if dx == 0 && dy == 0 {
                    continue;
                }
                if let Some(v) = view.get_checked(px + dx, py + dy) {
                    nmax = nmax.max(v.to_f64());
                }
            }
        }
        if !nmax.is_finite() {
            return false; // a 1×1 frame: nothing to compare with
        }
        let peak = c.peak as f64 - bg;
        // The neighbour's excess is floored at one noise σ so that a faint
        // spot whose neighbours sit in the noise is not called hot by chance.
        let neigh = (nmax - bg).max(self.stats.noise).max(0.0);
        peak > ratio * neigh
    }

    /// Number of separate maxima in the cut-out (blend test): local maxima of
    /// the 3×3-binomial-smoothed cut-out above the detection level, merged when
    /// the straight path between them does not dip by the configured amount.
    fn count_maxima<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        cut: Rect,
        bbox: Rect,
        bg: f64,
    ) -> usize {
        let (cw, ch) = (cut.width, cut.height);
        if cw < 3 || ch < 3 {
            return 1;
        }
        // 3×3 binomial smoothing of the cut-out, minus the background, in DN.
        self.local.clear();
        self.local.resize(cw * ch, 0.0);
        let at = |x: i64, y: i64| {
            let xx = x.clamp(0, cw as i64 - 1) as usize + cut.x;
            let yy = y.clamp(0, ch as i64 - 1) as usize + cut.y;
            view.get(xx, yy).to_f64()
        };
        for y in 0..ch as i64 {
            for x in 0..cw as i64 {
                let mut s = 0.0;
                for (dy, wy) in [(-1, 1.0), (0, 2.0), (1, 1.0)] {
                    for (dx, wx) in [(-1, 1.0), (0, 2.0), (1, 1.0)] {
                        s += wx * wy * at(x + dx, y + dy);
                    }
                }
                self.local[y as usize * cw + x as usize] = s / 16.0 - bg;
            }
        }
        let t = self.stats.threshold + self.stats.smoothed_offset;
        // A dip must also be significant: 5σ of the 3×3 binomial mean of white
        // noise (gain 0.375), or noise bumps in a bright spot's wings split it.
        let noise3 = 5.0 * (self.stats.noise * 0.375);
        let mut maxima = std::mem::take(&mut self.maxima);
        maxima.clear();
        // Maxima inside the component's box only: a blend is one component.
        let (bx0, by0) = ((bbox.x - cut.x).max(1), (bbox.y - cut.y).max(1));
        let (bx1, by1) = (
            (bbox.right() - cut.x).min(cw - 1),
            (bbox.bottom() - cut.y).min(ch - 1),
        );
        for y in by0..by1 {
            for x in bx0..bx1 {
                let v = self.local[y * cw + x];
                if v <= t {
                    continue;
                }
                let mut is_max = true;
                'n: for dy in 0..3 {
                    for dx in 0..3 {
                        if (dx, dy) != (1, 1) && self.local[(y + dy - 1) * cw + x + dx - 1] > v {
                            is_max = false;
                            break 'n;
                        }
                    }
                }
                if is_max {
                    maxima.push((v, x, y));
                }
            }
        }
        if maxima.len() < 2 {
            self.maxima = maxima;
            return 1;
        }
        maxima.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.2.cmp(&b.2)).then(a.1.cmp(&b.1)));
        maxima.truncate(16);
        let mut kept = std::mem::take(&mut self.kept);
        kept.clear();
        for &(v, x, y) in &maxima {
            let separate = kept.iter().all(|&(_, kx, ky)| {
                // Minimum along the straight path (sampled every ½ px).
                let (dx, dy) = (kx as f64 - x as f64, ky as f64 - y as f64);
                let steps = (2.0 * dx.abs().max(dy.abs())).ceil() as usize;
                let mut low = v;
                for s in 1..steps {
                    let f = s as f64 / steps as f64;
                    let sx = (x as f64 + f * dx).round() as usize;
                    let sy = (y as f64 + f * dy).round() as usize;
                    low = low.min(self.local[sy * cw + sx]);
                }
                // Below the background is no deeper than the background.
                let dip = v - low.max(0.0);
                dip > self.params.crowding_dip * v && dip > noise3
            });
            if separate {
                kept.push((v, x, y));
            }
        }
        let n = kept.len().max(1);
        self.maxima = maxima;
        self.kept = kept;
        n
    }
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

#[cfg(test)]
#[path = "detector_tests.rs"]
pub(crate) mod tests;
