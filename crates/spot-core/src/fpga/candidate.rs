//! The candidate test (paper 2 eq. 1) and the frame background/noise estimate
//! behind the adaptive threshold.
//!
//! Eq. (1): the centre of a 3×3 window is a candidate when **all nine** pixels
//! are `>= T`. Two limitations (NOTES paper-2 item 5), kept visible:
//!
//! * a spot must cover a 3×3 block above `T`: spots under about 3 px across (and
//!   faint spots whose 3×3 core dips below `T` in noise) are missed;
//! * a single dead (dark) pixel inside the core vetoes every window that contains
//!   it — up to nine windows, i.e. the whole core of a small spot.
//!
//! [`CandidateParams::min_count`] relaxes it to "≥ n of 9" (default 6: dead
//! pixels do not defeat the test), and [`CandidateParams::peak_count`] to
//! "≥ 4 of 9" at a window whose centre is the largest of its nine: an
//! undersampled star (σ ≈ 0.5 px) never has six pixels above `T`.
//!
//! `T` is global as printed ([`Threshold::Global`], `paper_exact`). The default
//! is [`Threshold::Local`], a threshold per pixel, `k·σ` above the local
//! background of a mesh of tiles ([`crate::fpga::mesh`]) with a floor in input
//! grey values: a global `T` reports false spots on the bright side of a
//! gradient, and its floor, a fraction of the storage maximum, misses the faint
//! stars of 16-bit frames. [`Threshold::Adaptive`] is the frame-global rule
//! `T = b + max(⌈k·1.4826·MAD⌉, min_contrast)` from a per-frame histogram of a
//! lane-0 subsample of the stream (median `b`, median absolute deviation MAD),
//! whose floor is a fraction of the stream full scale. Everything is integer
//! arithmetic on stream values, so the f64 reference and the fixed-point model
//! share it.

use crate::error::{Error, check};
use crate::fpga::mesh::{Mesh, MeshParams};
use crate::fpga::scale::StreamScale;
use crate::image::{ImageView, Pixel};

/// A 3×3 window that passed the test: its centre and brightness.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WindowHit {
    /// Centre column (eq. 2, `X = N·g + Δi`).
    pub x: u32,
    /// Centre row (eq. 2, `Y`; see [`crate::fpga::stream`] for which row that is).
    pub y: u32,
    /// The NMS weight ω of eq. (5): the centre pixel's stream value (paper: the
    /// "normalised brightness"; the normalisation cancels in eq. 5).
    pub weight: u32,
}

/// Where the per-pixel `T` of a frame comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum ThresholdMap {
    /// One `T` for the whole frame, stream units.
    Flat(u32),
    /// A `T` per pixel, interpolated from the mesh.
    Mesh(Mesh),
}

/// The resolved per-frame test: threshold(s) in stream units and the pass count.
/// A pixel is "hot" when it is `>=` its own `T`; a window passes when at least
/// `min_count` of its nine pixels are hot.
#[derive(Clone, Debug, PartialEq)]
pub struct CandidateTest {
    /// `T` in stream units (eq. 1), per frame or per pixel.
    pub map: ThresholdMap,
    /// How many of the nine pixels must be `>= T` (9 = eq. 1 as printed).
    pub min_count: u8,
    /// How many suffice when the centre is the largest of the nine
    /// ([`CandidateParams::peak_count`]).
    pub peak_count: u8,
}

impl CandidateTest {
    /// One threshold for every pixel.
    pub fn flat(threshold: u32, min_count: u8) -> Self {
        CandidateTest {
            map: ThresholdMap::Flat(threshold),
            min_count,
            peak_count: min_count,
        }
    }

    /// Whether a window with `count` hot pixels passes; `is_peak` (whether its
    /// centre is `>=` each of its eight neighbours, in stream units) is asked
    /// only when the count alone does not decide.
    pub fn passes(&self, count: u32, is_peak: impl FnOnce() -> bool) -> bool {
        count >= u32::from(self.min_count) || (count >= u32::from(self.peak_count) && is_peak())
    }

    /// The fewest hot pixels with which any window can pass.
    pub fn least_count(&self) -> u8 {
        self.min_count.min(self.peak_count)
    }

    /// The flat threshold, if the map is flat.
    pub fn flat_threshold(&self) -> Option<u32> {
        match &self.map {
            ThresholdMap::Flat(t) => Some(*t),
            ThresholdMap::Mesh(_) => None,
        }
    }

    /// `T` of pixel `(x, y)`.
    pub fn threshold_at(&self, x: usize, y: usize) -> u32 {
        match &self.map {
            ThresholdMap::Flat(t) => *t,
            ThresholdMap::Mesh(m) => m.threshold_at(x, y),
        }
    }

    /// `T` of every pixel of row `y` (`width` values) into `out`.
    pub fn fill_row(&self, y: usize, width: usize, out: &mut Vec<u32>) {
        match &self.map {
            ThresholdMap::Flat(t) => {
                out.clear();
                out.resize(width, *t);
            }
            ThresholdMap::Mesh(m) => m.fill_row(y, out),
        }
    }

    /// The frame-level figure of the threshold: the flat `T`, or the lowest
    /// tile threshold of the mesh (stats, trace, vectors).
    pub fn summary(&self) -> u32 {
        match &self.map {
            ThresholdMap::Flat(t) => *t,
            ThresholdMap::Mesh(m) => m.min_threshold(),
        }
    }
}

/// How `T` is chosen.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Threshold {
    /// A fixed global threshold in stream units (paper 2 eq. 1, "全局亮度阈值").
    Global(u32),
    /// `T = b + max(⌈k·σ̂⌉, min_contrast)` with `b` the frame median and
    /// `σ̂ = 1.4826·MAD`, both from [`BackgroundEstimate`].
    Adaptive {
        /// Multiple of the noise estimate (dimensionless). Quantised to 1/256 of
        /// `k·1.4826` when the pipeline is built. Nine pixels must pass, so even
        /// k = 2 gives a per-window false-alarm rate of ≈ 0.023⁹ ≈ 2·10⁻¹⁵ on
        /// Gaussian noise.
        k: f64,
        /// Lowest contrast above the median, as a fraction of the stream full
        /// scale (guards noise-free frames where the MAD is 0).
        min_contrast: f64,
    },
    /// A threshold per pixel: `k·σ` above the local background of the mesh
    /// ([`crate::fpga::mesh`], tiles of [`CandidateParams::mesh`]), at least
    /// `floor` above it.
    Local {
        /// Multiple of the tile's noise `σ` (84.13 % quantile − median).
        /// Quantised to 1/256 when the pipeline is built (`k_q8 = round(256·k)`).
        k: f64,
        /// Lowest contrast above the local background, in **input grey values**
        /// (not a fraction of the storage maximum; guards noise-free tiles).
        floor: f64,
    },
}

impl Default for Threshold {
    /// The local threshold ([`Threshold::local`]): a global `T` reports false
    /// spots on the bright side of gradients and under vignetting, and its
    /// floor (a fraction of the storage maximum) misses faint spots of 16-bit
    /// frames.
    fn default() -> Self {
        Threshold::local()
    }
}

impl Threshold {
    /// The local threshold with its tested settings: `k = 2.75` σ above the
    /// mesh background, at least 2 input grey values.
    pub fn local() -> Self {
        Threshold::Local {
            k: 2.75,
            floor: 2.0,
        }
    }
}

/// Where the frame background and noise come from.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct BackgroundParams {
    /// Sample every `row_step`-th row (rows `0, s, 2s, …`).
    pub row_step: usize,
    /// Sample every `col_step`-th column (with `col_step = lanes`: lane 0 of each group).
    pub col_step: usize,
    /// When the subsample would hold fewer pixels, every pixel is used (small frames).
    pub min_samples: usize,
    /// A fixed background in stream units instead of the estimate (`None` = estimate).
    pub fixed_level: Option<u32>,
}

impl Default for BackgroundParams {
    fn default() -> Self {
        BackgroundParams {
            row_step: 16,
            col_step: 8,
            min_samples: 4096,
            fixed_level: None,
        }
    }
}

impl BackgroundParams {
    /// Checks the steps.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("background.row_step", self.row_step, 1, 4096)?;
        check::int_in_range("background.col_step", self.col_step, 1, 4096)?;
        Ok(())
    }
}

/// Parameters of the candidate stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct CandidateParams {
    /// The threshold rule (eq. 1's `T`). Default local (the mesh);
    /// `paper_exact` global.
    pub threshold: Threshold,
    /// Pixels of the 3×3 window that must be `>= T`: 9 as printed (eq. 1); the
    /// default 6 tolerates dead pixels and finds faint spots whose 3×3 core
    /// dips below T in noise. Fewer lets thin bridges of hot pixels between
    /// neighbours pass (two spots 3 FWHM apart: recall 44 % with 5, 87 % with
    /// 6, 100 % with 7 or 8); more breaks faint streaks and diffraction
    /// structure into compact false spots (precision on `structured` 96 % with
    /// 6, 73 % with 7). Range 1..=9.
    pub min_count: u8,
    /// Pixels that suffice when the window's centre is the largest of its nine
    /// (a peak): default 4, so that an undersampled star (σ ≈ 0.5 px, its
    /// four corner pixels at a tenth of the peak) passes, and the faintest
    /// spots of paper 2's 15 dB scene (5 lost 8 of 6400 of them). Only at a
    /// peak: with so few everywhere, the thin bridge of hot pixels between
    /// two spots 3 FWHM apart passes too and the NMS merges them. 9 = off.
    /// Range 1..=9.
    pub peak_count: u8,
    /// The background / noise estimate (adaptive threshold, log fit).
    pub background: BackgroundParams,
    /// The tiles of the local threshold ([`Threshold::Local`]).
    pub mesh: MeshParams,
}

impl Default for CandidateParams {
    fn default() -> Self {
        CandidateParams {
            threshold: Threshold::default(),
            min_count: 6,
            peak_count: 4,
            background: BackgroundParams::default(),
            mesh: MeshParams::default(),
        }
    }
}

impl CandidateParams {
    /// The printed detector: a global `T` (128 on an 8-bit stream — the paper gives
    /// no value), all nine pixels.
    pub fn paper_exact() -> Self {
        CandidateParams {
            threshold: Threshold::Global(128),
            min_count: 9,
            peak_count: 9,
            background: BackgroundParams::default(),
            mesh: MeshParams::default(),
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        if !(1..=9).contains(&self.min_count) {
            return Err(Error::invalid(
                "candidate.min_count",
                self.min_count,
                "an integer in [1, 9]",
            ));
        }
        if !(1..=9).contains(&self.peak_count) {
            return Err(Error::invalid(
                "candidate.peak_count",
                self.peak_count,
                "an integer in [1, 9]",
            ));
        }
        match &self.threshold {
            Threshold::Global(t) => {
                if *t > u16::MAX as u32 {
                    return Err(Error::invalid(
                        "candidate.threshold",
                        t,
                        "a stream value <= 65535",
                    ));
                }
            }
            Threshold::Adaptive { k, min_contrast } => {
                check::in_range("candidate.threshold.k", *k, 0.0, 100.0)?;
                check::in_range("candidate.threshold.min_contrast", *min_contrast, 0.0, 1.0)?;
            }
            Threshold::Local { k, floor } => {
                check::in_range("candidate.threshold.k", *k, 0.0, 100.0)?;
                check::in_range("candidate.threshold.floor", *floor, 0.0, 65535.0)?;
            }
        }
        self.mesh.validate()?;
        self.background.validate()
    }
}

/// The frame's background level and spread, in stream units (integer logic).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BackgroundEstimate {
    /// Median of the sampled stream values.
    pub level: u32,
    /// Median absolute deviation from `level`.
    pub mad: u32,
    /// Number of samples.
    pub samples: u64,
}

impl BackgroundEstimate {
    /// The Gaussian-equivalent noise, `1.4826 · MAD` (reporting only).
    pub fn noise(&self) -> f64 {
        1.4826 * self.mad as f64
    }
}

/// Bins of the background histogram: the stream value with its low bits dropped
/// down to 12 bits (4096 bins = three 36-kbit BRAMs of 20-bit counters).
pub const HIST_BITS: u32 = 12;

/// Reusable histogram of [`estimate_background`].
#[derive(Clone, Debug, Default)]
pub struct BackgroundScratch {
    hist: Vec<u32>,
}

/// The median and MAD of a lane-0 / every-`row_step`-row subsample of the stream.
pub fn estimate_background<P: Pixel>(
    view: &ImageView<'_, P>,
    scale: StreamScale,
    params: &BackgroundParams,
    scratch: &mut BackgroundScratch,
) -> BackgroundEstimate {
    let shift = scale.stream_bits.saturating_sub(HIST_BITS);
    let bins = 1usize << (scale.stream_bits - shift);
    scratch.hist.clear();
    scratch.hist.resize(bins, 0);
    let (w, h) = (view.width(), view.height());
    let (mut rs, mut cs) = (params.row_step.max(1), params.col_step.max(1));
    if w.div_ceil(cs) * h.div_ceil(rs) < params.min_samples {
        rs = 1;
        cs = 1;
    }
    // Four interleaved histograms break the store-to-load dependency of
    // consecutive samples falling into the same (background) bin.
    scratch.hist.resize(4 * bins, 0);
    let mut n = 0u64;
    for y in (0..h).step_by(rs) {
        let row = view.row(y);
        for (k, p) in row.iter().step_by(cs).enumerate() {
            let v = (scale.to_stream(p.to_u32()) >> shift) as usize;
            let slot = &mut scratch.hist[(k & 3) * bins + v];
            *slot = slot.wrapping_add(1);
            n += 1;
        }
    }
    for b in 0..bins {
        let s = scratch.hist[b]
            + scratch.hist[bins + b]
            + scratch.hist[2 * bins + b]
            + scratch.hist[3 * bins + b];
        scratch.hist[b] = s;
    }
    scratch.hist.truncate(bins);
    let hist = &scratch.hist;
    // Median: the first bin where the cumulative count reaches ceil(n / 2).
    let half = n.div_ceil(2);
    let mut acc = 0u64;
    let mut med = 0usize;
    for (i, c) in hist.iter().enumerate() {
        acc += u64::from(*c);
        if acc >= half {
            med = i;
            break;
        }
    }
    // MAD: the smallest d with at least half of the samples in [med − d, med + d].
    let mut d = 0usize;
    let mut inside = u64::from(hist[med]);
    while inside < half && d < bins {
        d += 1;
        if med >= d {
            inside += u64::from(hist[med - d]);
        }
        if med + d < bins {
            inside += u64::from(hist[med + d]);
        }
    }
    let half_bin = if shift > 0 { 1u32 << (shift - 1) } else { 0 };
    BackgroundEstimate {
        level: ((med as u32) << shift) + half_bin,
        mad: (d as u32) << shift,
        samples: n,
    }
}

/// `k · 1.4826` as an unsigned Q.8 constant (the RTL register value).
pub fn k_q8(k: f64) -> u32 {
    (k * 1.4826 * 256.0).round().clamp(0.0, u32::MAX as f64) as u32
}

/// Resolves the threshold of one frame (the frame-global rules; the local one
/// is resolved on its mesh): integer logic shared by both pipelines. For
/// [`Threshold::Local`] this is the frame-level equivalent (frame median +
/// floor), used only where no mesh exists.
pub fn resolve_threshold(
    threshold: &Threshold,
    bg: &BackgroundEstimate,
    scale: StreamScale,
) -> u32 {
    match threshold {
        Threshold::Global(t) => *t,
        Threshold::Adaptive { k, min_contrast } => {
            let excess = (u64::from(k_q8(*k)) * u64::from(bg.mad)).div_ceil(256);
            let floor = (min_contrast * scale.full_scale() as f64).ceil() as u64;
            (u64::from(bg.level) + excess.max(floor).max(1)).min(u64::from(u32::MAX)) as u32
        }
        Threshold::Local { floor, .. } => bg.level + stream_floor(*floor, scale),
    }
}

/// `k` as the mesh's Q.8 register, `round(256·k)` (no 1.4826: the mesh's
/// noise is already σ).
pub fn k_sigma_q8(k: f64) -> u32 {
    (k * 256.0).round().clamp(0.0, u32::MAX as f64) as u32
}

/// A floor in input grey values as stream units, at least 1:
/// `max(1, ⌈floor · 2^(B − input_bits)⌉)`.
pub fn stream_floor(floor: f64, scale: StreamScale) -> u32 {
    let f = floor * (scale.stream_bits as f64 - scale.input_bits as f64).exp2();
    (f.ceil().clamp(1.0, 65535.0)) as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;

    #[test]
    fn background_of_a_flat_frame_with_a_spot() {
        let mut img = Image::<u8>::filled(64, 64, 40);
        for y in 0..64 {
            for x in 0..64 {
                // A deterministic ripple over 38..=42 (evenly): median 40, MAD 1.
                img.set(x, y, 38 + ((x * 7 + y * 3) % 5) as u8);
            }
        }
        for y in 30..34 {
            for x in 30..34 {
                img.set(x, y, 250);
            }
        }
        let scale = StreamScale::new(8, 8).unwrap();
        let bg = estimate_background(
            &img.view(),
            scale,
            &BackgroundParams::default(),
            &mut Default::default(),
        );
        assert_eq!(bg.level, 40);
        assert_eq!(bg.mad, 1);
        assert_eq!(bg.samples, 4096, "small frame: every pixel");
        // T = 40 + max(ceil(2·1.4826·1), ceil(0.03·255)) = 40 + max(3, 8) = 48.
        let adaptive = Threshold::Adaptive {
            k: 2.0,
            min_contrast: 0.03,
        };
        let t = resolve_threshold(&adaptive, &bg, scale);
        assert_eq!(t, 48);
    }

    #[test]
    fn sixteen_bit_input_scaled_to_the_stream_width() {
        // The same scene in 16-bit (value << 8) on an 8-bit stream gives the same T.
        let a = Image::<u8>::from_fn(80, 80, |x, y| (30 + (x * 13 + y * 7) % 9) as u8);
        let b = Image::<u16>::from_fn(80, 80, |x, y| (a.get(x, y) as u16) << 8 | 0x7f);
        let s8 = StreamScale::new(8, 8).unwrap();
        let s16 = StreamScale::new(16, 8).unwrap();
        let p = BackgroundParams::default();
        let ea = estimate_background(&a.view(), s8, &p, &mut Default::default());
        let eb = estimate_background(&b.view(), s16, &p, &mut Default::default());
        assert_eq!(ea, eb);
        // A 16-bit stream: 4096 bins of 16 values each, level at a bin centre.
        let s1616 = StreamScale::new(16, 16).unwrap();
        let ec = estimate_background(&b.view(), s1616, &p, &mut Default::default());
        assert_eq!(ec.level >> 8, ea.level);
        assert_eq!(ec.level % 16, 8);
    }

    #[test]
    fn validation() {
        assert!(CandidateParams::default().validate().is_ok());
        assert!(CandidateParams::paper_exact().validate().is_ok());
        let bad = CandidateParams {
            min_count: 0,
            ..CandidateParams::default()
        };
        assert!(bad.validate().is_err());
        let nan = CandidateParams {
            threshold: Threshold::Adaptive {
                k: f64::NAN,
                min_contrast: 0.0,
            },
            ..CandidateParams::default()
        };
        assert!(nan.validate().is_err());
    }
}
