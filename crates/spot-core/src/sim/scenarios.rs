//! The named scenarios: the papers' experiments and the "must find nothing"
//! frames, generated lazily and reproducibly frame by frame.
//!
//! Frame `i` of a scenario is drawn from [`Rng::stream`]`(seed, i)`, so any frame
//! can be generated on its own, in any order or in parallel, and is bit-identical
//! across platforms. Within a frame, the layout (positions, brightness) comes
//! from a child generator seeded by the frame stream's first word and the noise
//! from the rest of the stream, so changing the noise settings does not move the
//! spots. `static_position` layouts use a fixed stream (`u64::MAX`) instead, so
//! every frame has the same true positions and only the noise differs.
//!
//! | name | what | defaults |
//! |---|---|---|
//! | `paper1-discs` | 9 over-exposed discs of one diameter per image on a jittered 3×3 layout (paper 1 §4.1) | 192×192, D = 12 px, σ_b = 0.6 px, plateau 2× full scale, noise `mid`, 100 frames |
//! | `paper2-snr` | Gaussian spots of "radius 6 px" = 3σ, σ = 2 px, additive noise at a given SNR (paper 2 §3.1.1) | 1 spot in 32×32, A = 90, B = 82 DN, 20 dB, 200 frames |
//! | `paper2-flicker` | as `paper2-snr`, centre grey uniform in 180–230 per spot per frame (paper 2 §3.1.1, Fig. 9) | B = 60 DN, s from A_ref = 145 DN |
//! | `paper2-small` | 12 Gaussian spots of Ø 4–7 px = 6σ (paper 2 §3.1.2), default sensor at 8 or 12 bit | 96×72, peak 60 % of full scale, 100 frames |
//! | `led-target` | the 12-LED target on paper 1's rail ([`crate::sim::motion`]) | 2432×2048, transverse, 10 m, 200 fps, whole profile |
//! | `noise-only` | background and sensor noise, no spot | 256×256, default sensor, 10 frames |
//! | `saturated` | every pixel at full scale | 256×256, 10 frames |
//! | `empty` | flat background, no noise | 256×256, 10 frames |
//! | `pairs` | [`pairs`](#the-stranger-families) of σ = 1.2 px Gaussians, `separation_fwhm` apart, flux ratio `flux_ratio` | 16 pairs in 128×128, 2 FWHM, 1:1, peak 50 % fs, 8 bit, 50 frames |
//! | `hot-pixels` | paper-1-like discs and small Gaussians with hot, dead and cosmic-ray pixels (not in the truth) | 256×256, 16 spots, 300 hot / 100 dead / 20 tracks, noise `mid`, 20 frames |
//! | `gradient` | small Gaussians and discs on a linear background (random direction) and/or radial vignetting | 256×256, 16 spots, B = 40 DN, 0.15 DN/px, vignetting 0, 20 frames |
//! | `structured` | 9 spots between faint rings, a streak and the wings of a beam (not in the truth) | 256×256, 20 frames |
//! | `depth12` | 12-bit Gaussians in 16-bit words, optionally shifted by `shift_bits`, optionally with a PNG `sBIT` | 128×128, 16 spots, unshifted, no sBIT, 20 frames |
//! | `saturated-small` | 12-bit Gaussians of Ø 4–7 px (σ = Ø/6), peaks 1.5–4× full scale (clipped cores) | 96×72, 12 spots, 50 frames |
//! | `borders` | spots centred 0–3 px inside the frame edges and corners | 128×96, 16 spots, 50 frames |
//! | `star-field` | 200 σ = 1.5 px stars in groups of 2–5, neighbours 4–16 px apart, log-uniform peaks | 1024², 16 bit, 5 frames |
//!
//! # Noise levels of `paper1-discs`
//!
//! Paper 1's eq. (30) cannot be reproduced as printed (`max{255, …}` means a clip,
//! and its "noise" term `255·e^{−r²/2σ²}` is deterministic; NOTES.md paper-1 item
//! 10). Ours: 8-bit sensor, background 10 DN, plateau `H` = 2 × full scale above
//! it (so the disc top clips, as over-exposed LEDs do), Gaussian edge blur σ_b,
//! Poisson shot noise plus Gaussian read noise, rounding, clipping at 255:
//!
//! | level | gain DN/e⁻ | read noise DN | noise at 10 / 128 / 250 DN | meaning |
//! |---|---|---|---|---|
//! | `low` | 0.0255 | 0.5 | 0.75 / 1.9 / 2.6 | default sensor at 0 dB analogue gain, long exposure |
//! | `mid` | 0.1 | 2.0 | 2.2 / 4.1 / 5.4 | +12 dB gain (¼ the exposure), noisier read-out |
//! | `high` | 0.4 | 5.0 | 5.4 / 8.6 / 11.2 | +24 dB gain (1/16 the exposure), noisy read-out |
//!
//! Each step quarters the photon count behind a DN (shot noise ×2) and raises the
//! electronic noise, spanning an edge-step-to-background-noise ratio (245 DN /
//! noise at 10 DN) of about 330, 110 and 45. Optional diffraction
//! ([`ScenarioParams::diffraction`]) adds paper 1's eq. (31) ringing
//! ([`crate::sim::diffraction`]) at `distance_m` (30 m by default, as in the paper).
//!
//! # SNR of `paper2-snr`
//!
//! SNR = 20·log10(A/s), A the peak amplitude above background, s the total noise
//! std (pure additive Gaussian noise of std `√(s² − 1/12)` plus rounding, so the
//! definition holds exactly; no shot noise). A = 90 DN on B = 82 DN keeps every
//! pixel 5 s inside 0 … 255 at 15 dB (s = 16.0 DN), so nothing clips. The paper's
//! levels are [`PAPER2_SNR_DB`]. "Radius 6 px" is read as 3σ: σ = 2 px.
//!
//! `paper2-flicker` keeps the SNR definition with the noise set from the mean
//! amplitude A_ref = 145 DN (centre grey 205 on B = 60); at 15 dB (s = 25.8 DN)
//! about 1 % of background pixels clip at 0 and the brightest peaks at 255 — the
//! truth's Cramér–Rao bound accounts for that (censored pixels).
//!
//! # The stranger families
//!
//! The scenes a new user's camera gives and today's methods find hard
//! (issue 12). Each uses the default sensor of its bit depth (shot + read noise,
//! [`Sensor::bits`]; `hot-pixels` the `paper1-discs` noise level), draws every
//! position uniformly over sub-pixel phases per frame, and bounds spots whose
//! supports overlap **jointly** (every position, amplitude and width of the
//! group and one background free, [`crate::sim::crlb::crlb_for_group`]); other
//! spots get their isolated bound. Brightness is given at 8 bits and scales
//! with the full scale.
//!
//! * `pairs`: two σ = 1.2 px Gaussians per 32 px cell (larger for wide
//!   separations), the pair's midpoint uniform over a pixel, its orientation
//!   uniform; the brighter peak 50 % of full scale, the other `1/flux_ratio` of
//!   it. `separation_fwhm` (default 2; FWHM = 2.355 σ), `flux_ratio` (≥ 1,
//!   default 1), `pairs` (default 16).
//! * `hot-pixels`: discs (D 10–14 px, plateau 2× full scale) and Gaussians
//!   (σ 1–1.5 px, 60 %) alternating on a jittered 4 × 4 grid; `hot_pixels`
//!   (default 300) full-scale single pixels, a quarter of them 3–10 px from a
//!   spot centre, `dead_pixels` (100) zeros, `cosmic_rays` (20) tracks 2–6 px
//!   long, 1–3 px wide, adding 50–100 % of full scale. None is in the truth.
//! * `gradient`: Gaussians (σ 1–2 px, 50 %) and discs (D 8–12 px) on a jittered
//!   4 × 4 grid, background 40 DN at the centre with a slope of `gradient` DN/px
//!   (default 0.15) in a direction drawn per frame, times `1 − vignetting·(r/r_c)²`
//!   (`vignetting` default 0; the spots are dimmed by the same factor). The
//!   bounds know the background.
//! * `structured`: 8 Gaussians (σ 1.2–2 px, 50 %) and a central disc on a 3 × 3
//!   grid; two rings about the disc (8 DN, 1 px wide, at a quarter and 0.42 of
//!   the 85 px cell), a streak along a gap (σ 15 × 0.8 px, 16 DN), and the wings
//!   of a beam (σ 25 px, 1.5× full scale) centred 30 px outside a random corner.
//! * `depth12`: 16 Gaussians (σ 1–2 px, peaks 30–80 % of full scale), 12 bits
//!   stored in 16-bit words; `shift_bits` = 4 multiplies every value by 16 (the
//!   MSB-aligned container); `sbit` asks `spot simulate` to write a PNG `sBIT`
//!   chunk of 12 ([`Scenario::significant_bits`]). Positions and bounds do not
//!   change with the shift.
//! * `saturated-small`: 12 bits, Gaussians of Ø 4–7 px per spot per frame with
//!   peaks 1.5–4× full scale: the bound treats clipped pixels as censored.
//! * `borders`: four corner spots and three along each edge, centred 0–3 px
//!   inside the outer edge of the frame (pixel 0 spans −½ … ½); Gaussians
//!   (σ 1.2–2 px) and discs (D 6–10 px) alternate. Bounds use the pixels inside.
//! * `star-field`: 1024 × 1024, 16 bits, 200 stars of σ = 1.5 px in groups of
//!   2–5 (one per cell of a 10 × 10 grid; each member 4–16 px from another,
//!   ≥ 4 px from all), peaks log-uniform from 15× the background noise to half
//!   full scale.
//!
//! ```
//! use spot_core::sim::scenarios::{Scenario, ScenarioParams};
//! let s = Scenario::by_name("paper2-snr", ScenarioParams { snr_db: Some(25.0), ..ScenarioParams::default() }).unwrap();
//! let (frame, truth) = s.frame(3).unwrap();
//! assert_eq!((frame.width(), frame.height()), (32, 32));
//! assert_eq!(truth[0].frame, 3);
//! assert_eq!(truth[0].sigma, 2.0);
//! assert!(Scenario::by_name("paper3", ScenarioParams::default()).is_err());
//! ```

use crate::error::{Error, check};
use crate::image::Frame;
use crate::sim::diffraction::Diffraction;
use crate::sim::families::{FWHM_PER_SIGMA, Family};
use crate::sim::model::SpotSpec;
use crate::sim::motion::{RailMode, RailSetup};
use crate::sim::rng::Rng;
use crate::sim::scene::Scene;
use crate::sim::sensor::Sensor;
use crate::sim::truth::TruthRow;

/// Every scenario name, in the order the CLI lists them.
pub const NAMES: [&str; 16] = {
    let mut names = [""; 16];
    let mut i = 0;
    while i < names.len() {
        names[i] = ScenarioName::ALL[i].as_str();
        i += 1;
    }
    names
};

/// One variant per scenario: every `match` on it names them all, so a new
/// scenario cannot fall silently into another's branch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ScenarioName {
    Paper1Discs,
    Paper2Snr,
    Paper2Flicker,
    Paper2Small,
    LedTarget,
    NoiseOnly,
    Saturated,
    Empty,
    Pairs,
    HotPixels,
    Gradient,
    Structured,
    Depth12,
    SaturatedSmall,
    Borders,
    StarField,
}

impl ScenarioName {
    /// Every scenario, in the order of [`NAMES`].
    const ALL: [ScenarioName; 16] = [
        ScenarioName::Paper1Discs,
        ScenarioName::Paper2Snr,
        ScenarioName::Paper2Flicker,
        ScenarioName::Paper2Small,
        ScenarioName::LedTarget,
        ScenarioName::NoiseOnly,
        ScenarioName::Saturated,
        ScenarioName::Empty,
        ScenarioName::Pairs,
        ScenarioName::HotPixels,
        ScenarioName::Gradient,
        ScenarioName::Structured,
        ScenarioName::Depth12,
        ScenarioName::SaturatedSmall,
        ScenarioName::Borders,
        ScenarioName::StarField,
    ];

    const fn as_str(self) -> &'static str {
        match self {
            ScenarioName::Paper1Discs => "paper1-discs",
            ScenarioName::Paper2Snr => "paper2-snr",
            ScenarioName::Paper2Flicker => "paper2-flicker",
            ScenarioName::Paper2Small => "paper2-small",
            ScenarioName::LedTarget => "led-target",
            ScenarioName::NoiseOnly => "noise-only",
            ScenarioName::Saturated => "saturated",
            ScenarioName::Empty => "empty",
            ScenarioName::Pairs => "pairs",
            ScenarioName::HotPixels => "hot-pixels",
            ScenarioName::Gradient => "gradient",
            ScenarioName::Structured => "structured",
            ScenarioName::Depth12 => "depth12",
            ScenarioName::SaturatedSmall => "saturated-small",
            ScenarioName::Borders => "borders",
            ScenarioName::StarField => "star-field",
        }
    }

    /// The scenario called `name`; [`Error::UnknownScenario`] lists the valid names.
    fn parse(name: &str) -> Result<ScenarioName, Error> {
        ScenarioName::ALL
            .into_iter()
            .find(|n| n.as_str() == name)
            .ok_or_else(|| Error::UnknownScenario {
                name: name.to_string(),
                valid: NAMES.iter().map(|n| n.to_string()).collect(),
            })
    }
}

/// Paper 2's SNR levels, dB (Tables 1–3).
pub const PAPER2_SNR_DB: [f64; 5] = [15.0, 17.5, 20.0, 22.5, 25.0];

/// Noise level of `paper1-discs` (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum NoiseLevel {
    /// 0.0255 DN/e⁻, 0.5 DN read noise.
    Low,
    /// 0.1 DN/e⁻, 2 DN read noise.
    #[default]
    Mid,
    /// 0.4 DN/e⁻, 5 DN read noise.
    High,
}

impl NoiseLevel {
    /// `(gain DN/e⁻, read noise DN)` at 8 bits.
    pub const fn gain_and_read_noise(self) -> (f64, f64) {
        match self {
            NoiseLevel::Low => (0.0255, 0.5),
            NoiseLevel::Mid => (0.1, 2.0),
            NoiseLevel::High => (0.4, 5.0),
        }
    }
}

impl std::str::FromStr for NoiseLevel {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "low" => Ok(NoiseLevel::Low),
            "mid" => Ok(NoiseLevel::Mid),
            "high" => Ok(NoiseLevel::High),
            _ => Err(Error::invalid("noise", s, "`low`, `mid` or `high`")),
        }
    }
}

/// Parameters of every scenario; `None` = the scenario's default (module docs).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct ScenarioParams {
    /// Seed of the whole sequence.
    pub seed: u64,
    /// Number of frames.
    pub frames: Option<usize>,
    /// Frame width, px (for the layouts with cells: derived from the cells).
    pub width: Option<usize>,
    /// Frame height, px.
    pub height: Option<usize>,
    /// Bit depth 1 ..= 16 (8 by default). Brightness and noise scale with the full scale.
    pub bits: Option<u32>,
    /// Override of the sensor gain, DN/e⁻ (applied last, in DN of the chosen bit depth).
    pub gain: Option<f64>,
    /// Override of the read noise, DN.
    pub read_noise: Option<f64>,
    /// Override of the background, DN.
    pub background: Option<f64>,
    /// Override of the number of hot pixels per frame.
    pub hot_pixels: Option<usize>,
    /// `paper1-discs`: disc diameter, px (paper 1: 8 … 15). Default 12.
    pub diameter: Option<f64>,
    /// `paper1-discs`: noise level. Default `mid`.
    pub noise: NoiseLevel,
    /// `paper1-discs`, `led-target`: edge blur σ_b, px. Default 0.6.
    pub edge_sigma: Option<f64>,
    /// `paper1-discs`, `led-target`: apply paper 1 eq. (31) ringing. Default false.
    pub diffraction: bool,
    /// `paper2-*`: SNR, dB. Default 20.
    pub snr_db: Option<f64>,
    /// `paper2-*`: spots per frame, each in its own cell. Default 1 (12 for `paper2-small`).
    pub spots_per_frame: Option<usize>,
    /// `paper1-discs`, `paper2-*`: the same true positions in every frame (the
    /// paper's repeatability set-up). Default false: uniformly random sub-pixel
    /// positions per frame.
    pub static_position: bool,
    /// `led-target`: rail placement. Default transverse.
    pub mode: RailMode,
    /// `led-target`: test distance, m (10, 20, 30 in the paper; default 10);
    /// `paper1-discs` with diffraction: target distance (default 30).
    pub distance_m: Option<f64>,
    /// `led-target`: frame rate, frames per second. Default 200.
    pub fps: Option<f64>,
    /// `pairs`: separation of the two spots, in FWHM (2.355 σ). Default 2.
    pub separation_fwhm: Option<f64>,
    /// `pairs`: flux ratio brighter : fainter, ≥ 1. Default 1.
    pub flux_ratio: Option<f64>,
    /// `pairs`: number of pairs per frame. Default 16.
    pub pairs: Option<usize>,
    /// `hot-pixels`: dead (zero) pixels per frame. Default 100.
    pub dead_pixels: Option<usize>,
    /// `hot-pixels`: cosmic-ray tracks per frame. Default 20.
    pub cosmic_rays: Option<usize>,
    /// `gradient`: background slope, DN/px at 8 bits (scaled with the full
    /// scale), direction drawn per frame. Default 0.15.
    pub gradient: Option<f64>,
    /// `gradient`: relative background loss in the corners (radial fall-off
    /// `1 − v·(r/r_c)²`). Default 0.
    pub vignetting: Option<f64>,
    /// `depth12`: left shift of the stored values (0 or up to 16 − bits). Default 0.
    pub shift_bits: Option<u32>,
    /// `depth12`: write a PNG `sBIT` chunk with the significant bits. Default false.
    pub sbit: bool,
}

impl Default for ScenarioParams {
    fn default() -> Self {
        ScenarioParams {
            seed: 0,
            frames: None,
            width: None,
            height: None,
            bits: None,
            gain: None,
            read_noise: None,
            background: None,
            hot_pixels: None,
            diameter: None,
            noise: NoiseLevel::Mid,
            edge_sigma: None,
            diffraction: false,
            snr_db: None,
            spots_per_frame: None,
            static_position: false,
            mode: RailMode::Transverse,
            distance_m: None,
            fps: None,
            separation_fwhm: None,
            flux_ratio: None,
            pairs: None,
            dead_pixels: None,
            cosmic_rays: None,
            gradient: None,
            vignetting: None,
            shift_bits: None,
            sbit: false,
        }
    }
}

impl ScenarioParams {
    /// Checks the values that are set (ranges are scenario-independent).
    pub fn validate(&self) -> Result<(), Error> {
        if let Some(f) = self.frames
            && !(1..=10_000_000).contains(&f)
        {
            return Err(Error::invalid("frames", f, "1 ..= 10 000 000"));
        }
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if let Some(v) = v
                && !(1..=8192).contains(&v)
            {
                return Err(Error::invalid(name, v, "1 ..= 8192 px"));
            }
        }
        if let Some(b) = self.bits
            && !(1..=16).contains(&b)
        {
            return Err(Error::invalid("bits", b, "1 ..= 16"));
        }
        if let Some(g) = self.gain {
            check::in_range("gain", g, 0.0, 1e6)?;
        }
        if let Some(r) = self.read_noise {
            check::in_range("read_noise", r, 0.0, 1e6)?;
        }
        if let Some(b) = self.background {
            check::in_range("background", b, -1e6, 1e7)?;
        }
        if let Some(d) = self.diameter {
            check::in_range("diameter", d, 2.0, 40.0)?;
        }
        if let Some(s) = self.edge_sigma {
            check::in_range("edge_sigma", s, 0.1, 5.0)?;
        }
        if let Some(s) = self.snr_db {
            check::in_range("snr_db", s, -10.0, 80.0)?;
        }
        if let Some(n) = self.spots_per_frame
            && !(1..=4096).contains(&n)
        {
            return Err(Error::invalid("spots_per_frame", n, "1 ..= 4096"));
        }
        if let Some(z) = self.distance_m {
            check::in_range("distance_m", z, 0.5, 1e4)?;
        }
        if let Some(f) = self.fps {
            check::in_range("fps", f, 0.1, 1e6)?;
        }
        if let Some(d) = self.separation_fwhm {
            check::in_range("separation_fwhm", d, 0.25, 10.0)?;
        }
        if let Some(r) = self.flux_ratio {
            check::in_range("flux_ratio", r, 1.0, 100.0)?;
        }
        for (name, v) in [
            ("pairs", self.pairs),
            ("dead_pixels", self.dead_pixels),
            ("cosmic_rays", self.cosmic_rays),
        ] {
            if let Some(v) = v
                && v > 1_000_000
            {
                return Err(Error::invalid(name, v, "0 ..= 1 000 000"));
            }
        }
        if self.pairs == Some(0) {
            return Err(Error::invalid("pairs", 0, "1 ..= 1 000 000"));
        }
        if let Some(g) = self.gradient {
            check::in_range("gradient", g, 0.0, 10.0)?;
        }
        if let Some(v) = self.vignetting {
            check::in_range("vignetting", v, 0.0, 0.9)?;
        }
        if let Some(s) = self.shift_bits {
            let bits = self.bits.unwrap_or(12);
            if bits + s > 16 {
                return Err(Error::invalid(
                    "shift_bits",
                    s,
                    &format!("0 ..= {} (16 − bits)", 16u32.saturating_sub(bits)),
                ));
            }
        }
        Ok(())
    }
}

/// Which generator.
#[derive(Clone, Debug, PartialEq)]
enum Generator {
    Paper1Discs {
        diameter: f64,
        edge_sigma: f64,
        plateau: f64,
        cell: usize,
        jitter: f64,
    },
    Paper2 {
        sigma: f64,
        cell: usize,
        cols: usize,
        count: usize,
        /// Fixed amplitude (`snr`) or the centre-grey range above background (`flicker`).
        amplitude: Amplitude,
        /// Per-spot σ range (Ø/6) for `paper2-small`; `None`: fixed σ.
        sigma_range: Option<(f64, f64)>,
    },
    Led {
        setup: Box<RailSetup>,
        fps: f64,
        edge_sigma: f64,
        plateau: f64,
    },
    Flat,
    /// A stranger family; `gradient`: slope magnitude, DN/px (direction per frame).
    Family {
        family: Family,
        gradient: f64,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Amplitude {
    Fixed(f64),
    Uniform(f64, f64),
}

/// A named, parameterised, lazily generated frame sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    name: &'static str,
    params: ScenarioParams,
    generator: Generator,
    sensor: Sensor,
    frames: usize,
    width: usize,
    height: usize,
    diffraction: Option<Diffraction>,
}

fn apply_overrides(mut sensor: Sensor, p: &ScenarioParams) -> Sensor {
    if let Some(g) = p.gain {
        sensor.gain = g;
    }
    if let Some(r) = p.read_noise {
        sensor.read_noise = r;
    }
    if let Some(b) = p.background {
        sensor.background = b;
    }
    if let Some(h) = p.hot_pixels {
        sensor.hot_pixels = h;
    }
    sensor
}

/// What a scenario's builder fixes before the parameter overrides of the
/// sensor ([`apply_overrides`]) are applied.
struct Setup {
    generator: Generator,
    sensor: Sensor,
    frames: usize,
    width: usize,
    height: usize,
    diffraction: Option<Diffraction>,
}

impl Setup {
    /// `paper1-discs`: 9 discs on a jittered 3×3 grid of cells large enough for
    /// the disc, its blur and its ringing.
    fn paper1_discs(p: &ScenarioParams, base: Sensor) -> Setup {
        let fs = base.full_scale as f64;
        let scale = fs / 255.0;
        let diameter = p.diameter.unwrap_or(12.0);
        let edge_sigma = p.edge_sigma.unwrap_or(0.6);
        let (gain, read) = p.noise.gain_and_read_noise();
        let sensor = Sensor {
            gain: gain * scale,
            read_noise: read * scale,
            ..base
        };
        let diffraction = p
            .diffraction
            .then(|| Diffraction::default().at_distance(p.distance_m.unwrap_or(30.0)));
        let support = diameter + 2.0 * 4.8 * edge_sigma;
        let pad = diffraction.as_ref().map_or(0, |d| d.padding_px()) as f64;
        let cell = ((support + 2.0 * pad + 16.0).max(64.0) / 8.0).ceil() as usize * 8;
        let jitter = 4.0;
        let side = 3 * cell;
        Setup {
            generator: Generator::Paper1Discs {
                diameter,
                edge_sigma,
                plateau: 2.0 * fs,
                cell,
                jitter,
            },
            sensor,
            frames: p.frames.unwrap_or(100),
            width: p.width.unwrap_or(side).max(side),
            height: p.height.unwrap_or(side).max(side),
            diffraction,
        }
    }

    /// `paper2-snr` and `paper2-flicker`: σ = 2 px spots of `amplitude` on
    /// `background` (DN), the additive noise set by the SNR relative to the
    /// amplitude `a_ref` (DN).
    fn paper2(
        p: &ScenarioParams,
        base: &Sensor,
        amplitude: Amplitude,
        background: f64,
        a_ref: f64,
    ) -> Setup {
        let snr = p.snr_db.unwrap_or(20.0);
        let count = p.spots_per_frame.unwrap_or(1);
        let noise = a_ref / libm::pow(10.0, snr / 20.0);
        let sensor = Sensor::additive(base.full_scale, background, noise);
        let cell = 32;
        let cols = (count as f64).sqrt().ceil() as usize;
        let rows = count.div_ceil(cols);
        Setup {
            generator: Generator::Paper2 {
                sigma: 2.0,
                cell,
                cols,
                count,
                amplitude,
                sigma_range: None,
            },
            sensor,
            frames: p.frames.unwrap_or(200),
            width: cols * cell,
            height: rows * cell,
            diffraction: None,
        }
    }

    /// `paper2-small`: 12 spots of Ø 4–7 px (σ = Ø/6) at 60 % of full scale.
    fn paper2_small(p: &ScenarioParams, base: Sensor) -> Setup {
        let fs = base.full_scale as f64;
        let count = p.spots_per_frame.unwrap_or(12);
        let cell = 24;
        let cols = if count == 12 {
            4
        } else {
            (count as f64).sqrt().ceil() as usize
        };
        let rows = count.div_ceil(cols);
        Setup {
            generator: Generator::Paper2 {
                sigma: 1.0,
                cell,
                cols,
                count,
                amplitude: Amplitude::Fixed(0.6 * fs),
                sigma_range: Some((4.0 / 6.0, 7.0 / 6.0)),
            },
            sensor: base,
            frames: p.frames.unwrap_or(100),
            width: cols * cell,
            height: rows * cell,
            diffraction: None,
        }
    }

    /// `led-target`: the 12-LED target moved along paper 1's rail profile.
    fn led_target(p: &ScenarioParams, base: Sensor) -> Setup {
        let fs = base.full_scale as f64;
        let z = p.distance_m.unwrap_or(10.0);
        let fps = p.fps.unwrap_or(200.0);
        let mut setup = RailSetup::paper1(p.mode, z);
        setup.camera.width = p.width.unwrap_or(setup.camera.width);
        setup.camera.height = p.height.unwrap_or(setup.camera.height);
        let diffraction = p.diffraction.then(|| Diffraction::default().at_distance(z));
        let frames = p
            .frames
            .unwrap_or((setup.profile.duration() * fps).floor() as usize + 1);
        let (width, height) = (setup.camera.width, setup.camera.height);
        Setup {
            generator: Generator::Led {
                setup: Box::new(setup),
                fps,
                edge_sigma: p.edge_sigma.unwrap_or(0.6),
                plateau: 2.0 * fs,
            },
            sensor: base,
            frames,
            width,
            height,
            diffraction,
        }
    }

    /// `noise-only`, `saturated`, `empty`: no spot, `sensor` alone; 256×256
    /// unless the parameters set the size.
    fn flat(p: &ScenarioParams, sensor: Sensor) -> Setup {
        Setup {
            generator: Generator::Flat,
            sensor,
            frames: p.frames.unwrap_or(10),
            width: p.width.unwrap_or(256),
            height: p.height.unwrap_or(256),
            diffraction: None,
        }
    }

    /// A stranger family of `width × height` (the parameters' size wins when
    /// set), `frames` by default.
    fn family(
        p: &ScenarioParams,
        family: Family,
        sensor: Sensor,
        frames: usize,
        (width, height): (usize, usize),
        gradient: f64,
    ) -> Setup {
        Setup {
            generator: Generator::Family { family, gradient },
            sensor,
            frames: p.frames.unwrap_or(frames),
            width: p.width.unwrap_or(width),
            height: p.height.unwrap_or(height),
            diffraction: None,
        }
    }

    /// The stranger families (module docs, [the stranger families](self#the-stranger-families)).
    fn stranger(name: ScenarioName, p: &ScenarioParams, base: Sensor) -> Setup {
        let fs = base.full_scale as f64;
        let scale = fs / 255.0;
        match name {
            ScenarioName::Pairs => {
                let sigma = 1.2;
                let separation = p.separation_fwhm.unwrap_or(2.0) * FWHM_PER_SIGMA * sigma;
                let reach = 0.5 * separation + 5.3 * sigma;
                let cell = ((2.0 * reach + 10.0).max(32.0) / 8.0).ceil() as usize * 8;
                let count = p.pairs.unwrap_or(16);
                let cols = (count as f64).sqrt().ceil() as usize;
                let family = Family::Pairs {
                    sigma,
                    separation,
                    bright: 0.5 * fs,
                    ratio: p.flux_ratio.unwrap_or(1.0),
                    cell,
                    cols,
                    count,
                };
                let size = (cols * cell, count.div_ceil(cols) * cell);
                Setup::family(p, family, base, 50, size, 0.0)
            }
            ScenarioName::HotPixels => {
                let (gain, read) = p.noise.gain_and_read_noise();
                let sensor = Sensor {
                    gain: gain * scale,
                    read_noise: read * scale,
                    ..base
                };
                let family = Family::HotPixels {
                    full_scale: fs,
                    cell: 64,
                    hot: p.hot_pixels.unwrap_or(300),
                    dead: p.dead_pixels.unwrap_or(100),
                    cosmic: p.cosmic_rays.unwrap_or(20),
                };
                Setup::family(p, family, sensor, 20, (256, 256), 0.0)
            }
            ScenarioName::Gradient => {
                let sensor = Sensor {
                    background: 40.0 * scale,
                    vignetting: p.vignetting.unwrap_or(0.0),
                    ..base
                };
                let family = Family::Gradient {
                    full_scale: fs,
                    cell: 64,
                    vignetting: sensor.vignetting,
                };
                let g = p.gradient.unwrap_or(0.15) * scale;
                Setup::family(p, family, sensor, 20, (256, 256), g)
            }
            ScenarioName::Structured => {
                let family = Family::Structured {
                    full_scale: fs,
                    cell: 85,
                };
                Setup::family(p, family, base, 20, (256, 256), 0.0)
            }
            ScenarioName::Depth12 => {
                let family = Family::Depth {
                    full_scale: fs,
                    cell: 32,
                    shift: p.shift_bits.unwrap_or(0),
                };
                Setup::family(p, family, base, 20, (128, 128), 0.0)
            }
            ScenarioName::SaturatedSmall => {
                let family = Family::SaturatedSmall {
                    full_scale: fs,
                    cell: 24,
                };
                Setup::family(p, family, base, 50, (96, 72), 0.0)
            }
            ScenarioName::Borders => {
                let family = Family::Borders { full_scale: fs };
                Setup::family(p, family, base, 50, (128, 96), 0.0)
            }
            ScenarioName::StarField => {
                let noise = base.variance(base.background).sqrt();
                let family = Family::StarField {
                    sigma: 1.5,
                    stars: 200,
                    peak: (15.0 * noise, 0.5 * fs),
                };
                Setup::family(p, family, base, 5, (1024, 1024), 0.0)
            }
            _ => unreachable!("not a stranger family: {name:?}"),
        }
    }
}

impl Scenario {
    /// Every scenario name.
    pub fn names() -> &'static [&'static str] {
        &NAMES
    }

    /// The scenario `name` with `params`; [`Error::UnknownScenario`] lists the valid names.
    pub fn by_name(name: &str, params: ScenarioParams) -> Result<Scenario, Error> {
        params.validate()?;
        let name = ScenarioName::parse(name)?;
        let p = &params;
        let default_bits = match name {
            ScenarioName::Depth12 | ScenarioName::SaturatedSmall => 12,
            ScenarioName::StarField => 16,
            _ => 8,
        };
        let base = Sensor::bits(p.bits.unwrap_or(default_bits));
        let fs = base.full_scale as f64;
        // DN at 8 bits → DN at this bit depth.
        let scale = fs / 255.0;
        let setup = match name {
            ScenarioName::Paper1Discs => Setup::paper1_discs(p, base),
            ScenarioName::Paper2Snr => Setup::paper2(
                p,
                &base,
                Amplitude::Fixed(90.0 * scale),
                82.0 * scale,
                90.0 * scale,
            ),
            ScenarioName::Paper2Flicker => {
                let b = 60.0 * scale;
                let amplitude = Amplitude::Uniform(180.0 * scale - b, 230.0 * scale - b);
                Setup::paper2(p, &base, amplitude, b, 145.0 * scale)
            }
            ScenarioName::Paper2Small => Setup::paper2_small(p, base),
            ScenarioName::LedTarget => Setup::led_target(p, base),
            ScenarioName::NoiseOnly => Setup::flat(p, base),
            ScenarioName::Saturated => Setup::flat(
                p,
                Sensor {
                    gain: 0.0,
                    read_noise: 0.0,
                    background: fs,
                    ..base
                },
            ),
            ScenarioName::Empty => Setup::flat(
                p,
                Sensor {
                    gain: 0.0,
                    read_noise: 0.0,
                    ..base
                },
            ),
            ScenarioName::Pairs
            | ScenarioName::HotPixels
            | ScenarioName::Gradient
            | ScenarioName::Structured
            | ScenarioName::Depth12
            | ScenarioName::SaturatedSmall
            | ScenarioName::Borders
            | ScenarioName::StarField => Setup::stranger(name, p, base),
        };
        let mut sensor = apply_overrides(setup.sensor, p);
        if name == ScenarioName::HotPixels {
            // The family places its own outliers (`hot_pixels` is their count).
            sensor.hot_pixels = 0;
        }
        sensor.validate()?;
        let s = Scenario {
            name: name.as_str(),
            params,
            generator: setup.generator,
            sensor,
            frames: setup.frames,
            width: setup.width,
            height: setup.height,
            diffraction: setup.diffraction,
        };
        // Building frame 0's scene validates the generated specs once.
        s.scene(0).validate()?;
        Ok(s)
    }

    /// The scenario's name.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &ScenarioParams {
        &self.params
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames
    }

    /// Whether the sequence has no frame (never: at least one is required).
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// Frame width, px.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height, px.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The sensor every frame is rendered with.
    pub fn sensor(&self) -> &Sensor {
        &self.sensor
    }

    /// Time of frame `i`, s (`led-target`: `i / fps`; others: 0).
    pub fn time(&self, i: usize) -> f64 {
        match &self.generator {
            Generator::Led { fps, .. } => i as f64 / fps,
            Generator::Paper1Discs { .. }
            | Generator::Paper2 { .. }
            | Generator::Flat
            | Generator::Family { .. } => 0.0,
        }
    }

    /// The noise-free scene of frame `i` (true positions, amplitudes before flicker).
    pub fn scene(&self, i: usize) -> Scene {
        let mut frame_rng = Rng::stream(self.params.seed, i as u64);
        let layout_seed = if self.params.static_position {
            Rng::stream(self.params.seed, u64::MAX).next_u64()
        } else {
            frame_rng.next_u64()
        };
        self.scene_with(i, &mut Rng::new(layout_seed))
    }

    fn scene_with(&self, i: usize, layout: &mut Rng) -> Scene {
        let mut scene = Scene::new(self.width, self.height);
        scene.diffraction = self.diffraction.clone();
        match &self.generator {
            Generator::Paper1Discs {
                diameter,
                edge_sigma,
                plateau,
                cell,
                jitter,
            } => {
                for k in 0..9 {
                    let (cx, cy) = cell_centre(k % 3, k / 3, *cell);
                    let x = cx + layout.uniform_in(-jitter, *jitter);
                    let y = cy + layout.uniform_in(-jitter, *jitter);
                    scene
                        .spots
                        .push(SpotSpec::disc(x, y, *plateau, *diameter, *edge_sigma));
                }
            }
            Generator::Paper2 {
                sigma,
                cell,
                cols,
                count,
                amplitude,
                sigma_range,
            } => {
                // Per-spot widths are a property of the marker: drawn once per
                // scenario, not per frame.
                let mut widths = Rng::stream(self.params.seed, u64::MAX - 1);
                for k in 0..*count {
                    let s = match sigma_range {
                        Some((lo, hi)) => widths.uniform_in(*lo, *hi),
                        None => *sigma,
                    };
                    let (cx, cy) = cell_centre(k % cols, k / cols, *cell);
                    let x = cx + layout.uniform_in(-0.5, 0.5);
                    let y = cy + layout.uniform_in(-0.5, 0.5);
                    let a = match *amplitude {
                        Amplitude::Fixed(a) => a,
                        // Brightness flicker is per frame even for static positions.
                        Amplitude::Uniform(lo, hi) => {
                            let mut b = Rng::stream(
                                self.params.seed ^ 0xF11C_4E55,
                                i as u64 * 4096 + k as u64,
                            );
                            b.uniform_in(lo, hi)
                        }
                    };
                    scene.spots.push(SpotSpec::gaussian(x, y, a, s));
                }
            }
            Generator::Led {
                setup,
                fps,
                edge_sigma,
                plateau,
            } => {
                let t = i as f64 / fps;
                if let Some(d) = &mut scene.diffraction {
                    d.distance_m = setup.target_center(t).2;
                }
                for led in setup.leds(t) {
                    scene.spots.push(SpotSpec::disc(
                        led.center.x,
                        led.center.y,
                        *plateau,
                        led.diameter,
                        *edge_sigma,
                    ));
                }
            }
            Generator::Flat => {}
            Generator::Family { family, .. } => {
                let (spots, clutter) = family.layout(layout, self.width, self.height);
                scene.spots = spots;
                scene.clutter = clutter;
                scene.joint_bounds = true;
            }
        }
        scene
    }

    /// The sensor frame `i` is rendered with: the scenario's, with `gradient`'s
    /// slope turned to the frame's direction.
    pub fn sensor_for(&self, i: usize) -> Sensor {
        match &self.generator {
            Generator::Family { gradient, .. } if *gradient > 0.0 => {
                let mut d = Rng::stream(self.params.seed ^ 0x6AD1_E470, i as u64);
                let t = d.uniform_in(0.0, std::f64::consts::TAU);
                Sensor {
                    gradient: (gradient * t.cos(), gradient * t.sin()),
                    ..self.sensor.clone()
                }
            }
            _ => self.sensor.clone(),
        }
    }

    /// The significant bits a file of this scenario should declare (a PNG
    /// `sBIT` chunk): `Some(bits)` for `depth12` with `sbit` set, else `None`.
    pub fn significant_bits(&self) -> Option<u8> {
        match &self.generator {
            Generator::Family {
                family: Family::Depth { .. },
                ..
            } if self.params.sbit => Some(self.sensor.full_scale.trailing_ones() as u8),
            _ => None,
        }
    }

    /// Frame `i` and its truth (rows carry `frame = i`; ids are the spot indices,
    /// the LED numbers for `led-target`).
    pub fn frame(&self, i: usize) -> Result<(Frame, Vec<TruthRow>), Error> {
        let mut rng = Rng::stream(self.params.seed, i as u64);
        let first = rng.next_u64();
        let layout_seed = if self.params.static_position {
            Rng::stream(self.params.seed, u64::MAX).next_u64()
        } else {
            first
        };
        let scene = self.scene_with(i, &mut Rng::new(layout_seed));
        let (mut frame, mut truth) = scene.render(&self.sensor_for(i), &mut rng)?;
        if let Generator::Family { family, .. } = &self.generator {
            let mut outliers = Rng::stream(self.params.seed ^ 0x0071_1E25, i as u64);
            family.post_process(&mut frame, &scene.spots, &mut outliers);
        }
        for t in &mut truth {
            t.frame = i;
        }
        Ok((frame, truth))
    }

    /// The frames in order.
    pub fn iter(&self) -> impl Iterator<Item = Result<(Frame, Vec<TruthRow>), Error>> + '_ {
        (0..self.frames).map(move |i| self.frame(i))
    }
}

/// Centre of grid cell `(col, row)` of side `cell`: the cell's middle, which for
/// an even side lies on a pixel boundary (so the sub-pixel offset added to it is
/// uniform about no preferred phase).
fn cell_centre(col: usize, row: usize, cell: usize) -> (f64, f64) {
    let c = |k: usize| (k * cell) as f64 + 0.5 * (cell as f64 - 1.0);
    (c(col), c(row))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::FrameView;

    fn all_defaults() -> Vec<Scenario> {
        NAMES
            .iter()
            .map(|n| {
                Scenario::by_name(
                    n,
                    ScenarioParams {
                        frames: Some(3),
                        ..ScenarioParams::default()
                    },
                )
                .unwrap()
            })
            .collect()
    }

    #[test]
    fn unknown_names_list_the_valid_ones() {
        match Scenario::by_name("paper3", ScenarioParams::default()) {
            Err(Error::UnknownScenario { name, valid }) => {
                assert_eq!(name, "paper3");
                for n in NAMES {
                    assert!(valid.iter().any(|v| v == n));
                }
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(Scenario::names().len(), 16);
    }

    #[test]
    fn frames_are_reproducible_in_any_order() {
        for s in all_defaults() {
            let a = s.frame(2).unwrap();
            let _ = s.frame(0).unwrap();
            let b = s.frame(2).unwrap();
            assert_eq!(a.0, b.0, "{}", s.name());
            assert_eq!(a.1.len(), b.1.len());
            for (x, y) in a.1.iter().zip(&b.1) {
                assert_eq!(x.x.to_bits(), y.x.to_bits());
                assert_eq!(x.frame, 2);
            }
        }
    }

    #[test]
    fn spot_counts_and_sizes() {
        let counts: Vec<(&str, usize, (usize, usize))> = all_defaults()
            .iter()
            .map(|s| {
                (
                    s.name(),
                    s.frame(0).unwrap().1.len(),
                    (s.width(), s.height()),
                )
            })
            .collect();
        assert_eq!(
            counts,
            vec![
                ("paper1-discs", 9, (192, 192)),
                ("paper2-snr", 1, (32, 32)),
                ("paper2-flicker", 1, (32, 32)),
                ("paper2-small", 12, (96, 72)),
                ("led-target", 12, (2432, 2048)),
                ("noise-only", 0, (256, 256)),
                ("saturated", 0, (256, 256)),
                ("empty", 0, (256, 256)),
                ("pairs", 32, (128, 128)),
                ("hot-pixels", 16, (256, 256)),
                ("gradient", 16, (256, 256)),
                ("structured", 9, (256, 256)),
                ("depth12", 16, (128, 128)),
                ("saturated-small", 12, (96, 72)),
                ("borders", 16, (128, 96)),
                ("star-field", 200, (1024, 1024)),
            ]
        );
        let led = Scenario::by_name("led-target", ScenarioParams::default()).unwrap();
        assert_eq!(led.len(), 630);
    }

    #[test]
    fn paper2_snr_noise_is_as_defined() {
        // SNR = 20 log10(A/s) with s the measured total noise of the background.
        for snr in PAPER2_SNR_DB {
            let s = Scenario::by_name(
                "paper2-snr",
                ScenarioParams {
                    snr_db: Some(snr),
                    spots_per_frame: Some(4),
                    ..ScenarioParams::default()
                },
            )
            .unwrap();
            let (frame, truth) = s.frame(0).unwrap();
            let FrameView::U8(v) = frame.view() else {
                unreachable!()
            };
            // Corner pixels of each 32×32 cell are > 10σ from the spot centre.
            let mut samples = Vec::new();
            for (cx, cy) in [
                (0usize, 0usize),
                (31, 0),
                (0, 31),
                (31, 31),
                (32, 32),
                (63, 63),
                (63, 32),
                (32, 63),
            ] {
                for dy in 0..4 {
                    for dx in 0..4 {
                        let x = if cx % 32 == 0 { cx + dx } else { cx - dx };
                        let y = if cy % 32 == 0 { cy + dy } else { cy - dy };
                        samples.push(v.get(x, y) as f64);
                    }
                }
            }
            let n = samples.len() as f64;
            let m = samples.iter().sum::<f64>() / n;
            let sd = (samples.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt();
            let expected = 90.0 / 10f64.powf(snr / 20.0);
            assert!((s.sensor().variance(82.0).sqrt() - expected).abs() < 1e-12);
            // 128 samples: the sample std is within ~4·σ/√(2n) = 25 %.
            assert!(
                (sd / expected - 1.0).abs() < 0.25,
                "{snr} dB: sd {sd} vs {expected}"
            );
            assert!((m - 82.0).abs() < 4.0 * expected / n.sqrt());
            // Nothing clips at 5 s.
            assert!(82.0 + 90.0 + 5.0 * expected <= 255.0 && 82.0 - 5.0 * expected >= 0.0);
            assert!(truth.iter().all(|t| !t.saturated && t.amplitude == 90.0));
            // Truth CRLB ≈ 0.815·s/A (σ = 2, whole support).
            println!(
                "{snr} dB: s = {expected:.3} DN, CRLB σ_x = {:.4} px",
                truth[0].crlb_x
            );
            for t in &truth {
                assert!(
                    (t.crlb_x / (0.8146 * expected / 90.0) - 1.0).abs() < 0.01,
                    "{}",
                    t.crlb_x
                );
            }
        }
    }

    #[test]
    fn static_variant_fixes_positions_random_variant_covers_sub_pixel_phases() {
        let st = Scenario::by_name(
            "paper2-snr",
            ScenarioParams {
                static_position: true,
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        let a = st.frame(0).unwrap();
        let b = st.frame(7).unwrap();
        assert_eq!(a.1[0].x, b.1[0].x);
        assert_ne!(a.0, b.0, "noise differs");
        let rnd = Scenario::by_name(
            "paper2-snr",
            ScenarioParams {
                frames: Some(400),
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        // Sub-pixel phases uniform: 4 bins of 100 ± 5·√75.
        let mut bins = [0usize; 4];
        for i in 0..400 {
            let t = &rnd.scene(i).spots[0];
            let phase = t.x - t.x.floor();
            bins[(phase * 4.0) as usize] += 1;
        }
        for b in bins {
            assert!((b as f64 - 100.0).abs() < 45.0, "{bins:?}");
        }
    }

    #[test]
    fn flicker_and_small_spots() {
        let f = Scenario::by_name(
            "paper2-flicker",
            ScenarioParams {
                spots_per_frame: Some(9),
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        let mut peaks = Vec::new();
        for i in 0..20 {
            for s in f.scene(i).spots {
                peaks.push(s.amplitude + 60.0);
            }
        }
        assert!(peaks.iter().all(|p| (180.0..230.0).contains(p)));
        let spread = peaks.iter().cloned().fold(0.0, f64::max)
            - peaks.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread > 40.0);
        for bits in [8, 12] {
            let s = Scenario::by_name(
                "paper2-small",
                ScenarioParams {
                    bits: Some(bits),
                    ..ScenarioParams::default()
                },
            )
            .unwrap();
            let (frame, truth) = s.frame(1).unwrap();
            assert_eq!(frame.view().storage_bits(), if bits == 8 { 8 } else { 16 });
            for t in &truth {
                let d = 6.0 * t.sigma;
                assert!((4.0..7.0).contains(&d), "Ø {d}");
                assert!(!t.saturated);
            }
            // Widths belong to the markers: the same in every frame.
            assert_eq!(s.frame(5).unwrap().1[3].sigma, truth[3].sigma);
        }
    }

    #[test]
    fn paper1_discs_are_over_exposed_and_separated() {
        for noise in [NoiseLevel::Low, NoiseLevel::Mid, NoiseLevel::High] {
            let s = Scenario::by_name(
                "paper1-discs",
                ScenarioParams {
                    noise,
                    diameter: Some(15.0),
                    ..ScenarioParams::default()
                },
            )
            .unwrap();
            let (frame, truth) = s.frame(0).unwrap();
            let FrameView::U8(v) = frame.view() else {
                unreachable!()
            };
            for t in &truth {
                assert!(t.saturated);
                assert_eq!(v.get(t.x.round() as usize, t.y.round() as usize), 255);
                assert!(t.crlb_x.is_finite() && t.crlb_x < 0.02);
            }
            // Spots are at least a cell apart minus the jitter.
            for a in &truth {
                for b in &truth {
                    if a.id != b.id {
                        assert!((a.x - b.x).hypot(a.y - b.y) > 64.0 - 8.0 * 1.5);
                    }
                }
            }
        }
        assert_eq!("high".parse::<NoiseLevel>().unwrap(), NoiseLevel::High);
        assert!("loud".parse::<NoiseLevel>().is_err());
        let d = Scenario::by_name(
            "paper1-discs",
            ScenarioParams {
                diffraction: true,
                frames: Some(1),
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        assert!(d.frame(0).unwrap().1.iter().all(|t| t.crlb_x.is_finite()));
    }

    #[test]
    fn must_find_nothing_frames() {
        let get = |n: &str| {
            Scenario::by_name(n, ScenarioParams::default())
                .unwrap()
                .frame(0)
                .unwrap()
                .0
        };
        let Frame::U8(sat) = get("saturated") else {
            unreachable!()
        };
        assert!(sat.as_slice().iter().all(|&v| v == 255));
        let Frame::U8(empty) = get("empty") else {
            unreachable!()
        };
        assert!(empty.as_slice().iter().all(|&v| v == 10));
        let Frame::U8(noise) = get("noise-only") else {
            unreachable!()
        };
        let max = *noise.as_slice().iter().max().unwrap();
        assert!(max > 10 && max < 20, "max {max}");
    }

    #[test]
    fn led_target_truth_tracks_the_rail() {
        let s = Scenario::by_name(
            "led-target",
            ScenarioParams {
                mode: RailMode::AlongAxis,
                distance_m: Some(20.0),
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        // Frame 200 = 1.0 s: cruising away at 2 m/s since 0.8 s, after 0.4 m of
        // acceleration: Z = 20 + 0.4 + 2·0.2 = 20.8 m.
        let scene = s.scene(200);
        let z = 20.0 + 0.4 + 2.0 * 0.2;
        let expected_d = 105.0 / z + 4.5;
        assert!((scene.spots[0].profile.width() - expected_d).abs() < 1e-9);
        assert!((s.time(200) - 1.0).abs() < 1e-15);
        let bad = ScenarioParams {
            frames: Some(0),
            ..ScenarioParams::default()
        };
        assert!(Scenario::by_name("led-target", bad).is_err());
    }

    #[test]
    fn overrides_apply_and_validate() {
        let s = Scenario::by_name(
            "noise-only",
            ScenarioParams {
                read_noise: Some(3.0),
                gain: Some(0.0),
                background: Some(50.0),
                hot_pixels: Some(4),
                width: Some(64),
                height: Some(32),
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        assert_eq!((s.width(), s.height()), (64, 32));
        assert_eq!(s.sensor().read_noise, 3.0);
        assert_eq!(s.sensor().hot_pixels, 4);
        let bad = |p: ScenarioParams| Scenario::by_name("paper2-snr", p).is_err();
        assert!(bad(ScenarioParams {
            snr_db: Some(f64::NAN),
            ..ScenarioParams::default()
        }));
        assert!(bad(ScenarioParams {
            bits: Some(17),
            ..ScenarioParams::default()
        }));
        assert!(bad(ScenarioParams {
            spots_per_frame: Some(0),
            ..ScenarioParams::default()
        }));
    }

    #[test]
    fn full_frame_render_time() {
        // A 2432 × 2048 frame with 12 over-exposed discs (led-target at 10 m, D = 15 px),
        // truth and Cramér–Rao bounds included, must render in well under 0.5 s.
        let s = Scenario::by_name("led-target", ScenarioParams::default()).unwrap();
        let _ = s.frame(0).unwrap();
        // Best of up to 6 frames: the test shares 2 cores with the rest of the
        // test binary, so a single timing can be several times the quiet one.
        let mut best = f64::MAX;
        for i in [100, 300, 200, 400, 500, 600] {
            let t0 = std::time::Instant::now();
            let (frame, truth) = s.frame(i).unwrap();
            best = best.min(t0.elapsed().as_secs_f64());
            assert_eq!(
                (frame.width(), frame.height(), truth.len()),
                (2432, 2048, 12)
            );
            if best < 0.2 {
                break;
            }
        }
        let scene = s.scene(100);
        let t0 = std::time::Instant::now();
        let truth = scene.truth(s.sensor(), 1.0).unwrap();
        let t_truth = t0.elapsed().as_secs_f64();
        println!(
            "2432×2048, 12 discs: {:.1} ms per frame (of which truth + CRLB {:.1} ms)",
            best * 1e3,
            t_truth * 1e3
        );
        // Timing is reported, not asserted: speed targets live in the criterion
        // benches, where the machine's noise is handled by ratios.
        assert!(truth.iter().all(|t| t.saturated && t.crlb_x.is_finite()));
    }

    /// FNV-1a over the pixel bytes (little-endian for u16).
    fn checksum(frame: &Frame) -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        let mut eat = |b: u8| {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        };
        match frame {
            Frame::U8(i) => i.as_slice().iter().for_each(|&b| eat(b)),
            Frame::U16(i) => i
                .as_slice()
                .iter()
                .for_each(|&v| v.to_le_bytes().into_iter().for_each(&mut eat)),
        }
        h
    }

    #[test]
    fn pinned_frames_guard_reproducibility() {
        // A seed must give the same frame on every platform and in every later
        // version: these checksums change only when the generator, a model or the
        // noise law changes on purpose (then update them and say so).
        let cases: [(&str, ScenarioParams, usize, u64); 5] = [
            (
                "paper1-discs",
                ScenarioParams {
                    seed: 1,
                    ..ScenarioParams::default()
                },
                5,
                0x014a_fb68_7248_819d,
            ),
            (
                "paper2-snr",
                ScenarioParams {
                    seed: 2,
                    snr_db: Some(15.0),
                    ..ScenarioParams::default()
                },
                5,
                0xe79d_9c5f_ca6f_7aa4,
            ),
            (
                "paper2-small",
                ScenarioParams {
                    seed: 3,
                    bits: Some(12),
                    ..ScenarioParams::default()
                },
                5,
                0x1130_139a_539b_15ee,
            ),
            (
                "noise-only",
                ScenarioParams {
                    seed: 4,
                    ..ScenarioParams::default()
                },
                5,
                0x3c32_3036_4750_026e,
            ),
            (
                "led-target",
                ScenarioParams {
                    seed: 5,
                    ..ScenarioParams::default()
                },
                150,
                0xbe61_c4d5_cf4f_2388,
            ),
        ];
        for (name, params, i, expected) in cases {
            let s = Scenario::by_name(name, params).unwrap();
            let (frame, _) = s.frame(i).unwrap();
            let got = checksum(&frame);
            println!("{name} frame {i}: {got:#018x}");
            assert_eq!(got, expected, "{name} frame {i}: {got:#018x}");
        }
    }

    fn family(name: &str, set: impl FnOnce(&mut ScenarioParams)) -> Scenario {
        let mut p = ScenarioParams {
            seed: 3,
            frames: Some(4),
            ..ScenarioParams::default()
        };
        set(&mut p);
        Scenario::by_name(name, p).unwrap()
    }

    /// Every truth centre inside the frame (pixel centres 0 … w − 1, edges at ±½)
    /// and every bound finite and positive.
    fn check_truth(s: &Scenario, truth: &[TruthRow]) {
        let (w, h) = (s.width() as f64, s.height() as f64);
        for t in truth {
            assert!(
                t.x >= -0.5 && t.x <= w - 0.5 && t.y >= -0.5 && t.y <= h - 0.5,
                "{t:?}"
            );
            assert!(t.crlb_x.is_finite() && t.crlb_x > 0.0, "{} {t:?}", s.name());
            assert!(t.crlb_y.is_finite() && t.crlb_y > 0.0, "{} {t:?}", s.name());
        }
    }

    fn single_bound(s: &Scenario, i: usize, t: &TruthRow) -> f64 {
        let spec = t.spec().unwrap();
        let params = crate::sim::crlb::CrlbParams {
            frame: Some((s.width(), s.height())),
            ..Default::default()
        };
        crate::sim::crlb::crlb_for_spot_with(&spec, &s.sensor_for(i), &params)
            .unwrap()
            .sigma_x
    }

    #[test]
    fn pairs_are_bounded_jointly() {
        let mut ratios = Vec::new();
        for (sep, flux) in [(1.0, 1.0), (2.0, 1.0), (3.0, 1.0), (2.0, 10.0)] {
            let s = family("pairs", |p| {
                p.separation_fwhm = Some(sep);
                p.flux_ratio = Some(flux);
            });
            let (_, truth) = s.frame(1).unwrap();
            assert_eq!(truth.len(), 32);
            check_truth(&s, &truth);
            let mut worst: f64 = 0.0;
            for pair in truth.chunks(2) {
                let d = (pair[0].x - pair[1].x).hypot(pair[0].y - pair[1].y);
                assert!((d - sep * 2.354_820_045 * 1.2).abs() < 1e-6, "{d}");
                assert!((pair[0].amplitude / pair[1].amplitude - flux).abs() < 1e-9);
                for t in pair {
                    let alone = single_bound(&s, 1, t);
                    // The joint bound is not below the isolated one (up to the
                    // extra background pixels of the union window, which pin the
                    // shared background a little better).
                    assert!(t.crlb_x >= 0.97 * alone, "{sep}: {} < {alone}", t.crlb_x);
                    worst = worst.max(t.crlb_x / alone);
                }
            }
            println!("pairs {sep} FWHM 1:{flux}: worst joint / isolated bound {worst:.3}");
            ratios.push(worst);
        }
        // 1 FWHM: the pair is hard to tell apart; 3 FWHM: nearly isolated.
        assert!(ratios[0] > 2.0, "{ratios:?}");
        assert!(ratios[2] < 1.1, "{ratios:?}");
        assert!(ratios[0] > ratios[1] && ratios[1] > ratios[2]);
        // The faint member of a 1:10 pair is bounded ~10× worse than the bright one.
        let s = family("pairs", |p| p.flux_ratio = Some(10.0));
        let (_, t) = s.frame(0).unwrap();
        assert!(
            t[1].crlb_x > 3.0 * t[0].crlb_x,
            "{} {}",
            t[1].crlb_x,
            t[0].crlb_x
        );
    }

    #[test]
    fn hot_pixels_are_outliers_not_truth() {
        let s = family("hot-pixels", |_| {});
        let (frame, truth) = s.frame(0).unwrap();
        assert_eq!(truth.len(), 16);
        check_truth(&s, &truth);
        assert_eq!(s.sensor().hot_pixels, 0, "the family places its own");
        let Frame::U8(img) = frame else {
            unreachable!()
        };
        // Full-scale pixels far from every spot are outliers: hot pixels and tracks.
        let far = |x: usize, y: usize| {
            truth
                .iter()
                .all(|t| (t.x - x as f64).hypot(t.y - y as f64) > 12.0)
        };
        let (mut hot, mut dead) = (0, 0);
        for y in 0..img.height() {
            for x in 0..img.width() {
                match img.get(x, y) {
                    255 if far(x, y) => hot += 1,
                    0 => dead += 1,
                    _ => {}
                }
            }
        }
        println!("hot-pixels: {hot} full-scale pixels away from spots, {dead} zeros");
        // 300 hot (¾ uniform, most far from spots) + tracks; 100 dead (some
        // overwritten by tracks) and the odd noise zero.
        assert!(hot > 150 && hot < 500, "{hot}");
        assert!((80..=105).contains(&dead), "{dead}");
        // A clean frame of the same layout has none of them.
        let clean = family("hot-pixels", |p| {
            p.hot_pixels = Some(0);
            p.dead_pixels = Some(0);
            p.cosmic_rays = Some(0);
        });
        let Frame::U8(c) = clean.frame(0).unwrap().0 else {
            unreachable!()
        };
        // Noise alone reads 0 about once a frame (4.3 σ below 10 DN).
        assert!(c.as_slice().iter().filter(|&&v| v == 0).count() <= 5);
        assert_eq!(
            clean.frame(0).unwrap().1[5].x,
            truth[5].x,
            "outliers do not move spots"
        );
    }

    #[test]
    fn gradient_and_vignetting_shape_the_background() {
        let s = family("gradient", |_| {});
        let (frame, truth) = s.frame(2).unwrap();
        assert_eq!(truth.len(), 16);
        check_truth(&s, &truth);
        let g = s.sensor_for(2).gradient;
        assert!((g.0.hypot(g.1) - 0.15).abs() < 1e-12, "{g:?}");
        assert_ne!(s.sensor_for(3).gradient, g, "direction per frame");
        let FrameView::U8(v) = frame.view() else {
            unreachable!()
        };
        // Mean of a background patch between spots follows the plane.
        let patch = |x0: usize, y0: usize| {
            let mut sum = 0.0;
            for y in y0..y0 + 8 {
                for x in x0..x0 + 8 {
                    sum += v.get(x, y) as f64;
                }
            }
            sum / 64.0
        };
        for (x0, y0) in [(0usize, 0usize), (124, 124), (248, 0), (0, 248)] {
            let m = patch(x0, y0);
            let e = s
                .sensor_for(2)
                .background_at(x0 as f64 + 3.5, y0 as f64 + 3.5, 256, 256);
            assert!((m - e).abs() < 1.0, "patch ({x0},{y0}): {m} vs {e}");
        }
        let v = family("gradient", |p| {
            p.gradient = Some(0.0);
            p.vignetting = Some(0.4);
        });
        let sen = v.sensor_for(0);
        assert_eq!(sen.gradient, (0.0, 0.0));
        let (corner, centre) = (
            sen.background_at(0.0, 0.0, 256, 256),
            sen.background_at(127.5, 127.5, 256, 256),
        );
        assert!((corner / centre - 0.6).abs() < 1e-9, "{corner} {centre}");
        // Spots are dimmed like the background.
        let (_, t) = v.frame(0).unwrap();
        check_truth(&v, &t);
        let gauss: Vec<&TruthRow> = t.iter().filter(|t| t.profile == "gaussian").collect();
        assert!(gauss.iter().all(|t| t.amplitude < 0.5 * 255.0 + 1e-9));
        assert!(gauss.iter().any(|t| t.amplitude < 0.5 * 255.0 * 0.8));
    }

    #[test]
    fn structured_clutter_is_light_but_not_truth() {
        let s = family("structured", |_| {});
        let scene = s.scene(1);
        assert_eq!(scene.spots.len(), 9);
        assert_eq!(scene.clutter.len(), 4);
        let with = scene.expected_image(s.sensor()).unwrap();
        let mut bare = scene.clone();
        bare.clutter.clear();
        let without = bare.expected_image(s.sensor()).unwrap();
        let extra: Vec<f64> = with.iter().zip(&without).map(|(a, b)| a - b).collect();
        // Rings of 8 DN, a 16 DN streak, a beam whose wings exceed 50 DN in a corner.
        let max = extra.iter().cloned().fold(0.0, f64::max);
        assert!(max > 50.0, "{max}");
        let lit = extra.iter().filter(|&&e| e > 4.0).count();
        assert!(lit > 1000, "{lit} clutter pixels above 4 DN");
        let (_, truth) = s.frame(1).unwrap();
        assert_eq!(truth.len(), 9);
        check_truth(&s, &truth);
    }

    #[test]
    fn depth12_shift_and_sbit() {
        let plain = family("depth12", |_| {});
        let shifted = family("depth12", |p| {
            p.shift_bits = Some(4);
            p.sbit = true;
        });
        assert_eq!(plain.significant_bits(), None);
        assert_eq!(shifted.significant_bits(), Some(12));
        let (a, ta) = plain.frame(0).unwrap();
        let (b, tb) = shifted.frame(0).unwrap();
        for (x, y) in ta.iter().zip(&tb) {
            assert_eq!(
                (x.x, x.y, x.crlb_x),
                (y.x, y.y, y.crlb_x),
                "the shift moves no spot"
            );
        }
        check_truth(&plain, &ta);
        let (Frame::U16(a), Frame::U16(b)) = (a, b) else {
            panic!("12-bit data is stored in 16-bit words")
        };
        assert!(a.as_slice().iter().all(|&v| v <= 4095));
        assert!(*a.as_slice().iter().max().unwrap() > 2000);
        assert!(
            a.as_slice()
                .iter()
                .zip(b.as_slice())
                .all(|(&x, &y)| y == x << 4)
        );
        assert!(*b.as_slice().iter().max().unwrap() > 4095);
        let bad = ScenarioParams {
            shift_bits: Some(5),
            ..ScenarioParams::default()
        };
        assert!(Scenario::by_name("depth12", bad).is_err());
    }

    #[test]
    fn saturated_small_spots_clip_and_are_bounded_censored() {
        let s = family("saturated-small", |_| {});
        let (frame, truth) = s.frame(0).unwrap();
        assert_eq!(truth.len(), 12);
        check_truth(&s, &truth);
        let FrameView::U16(v) = frame.view() else {
            unreachable!()
        };
        // A Ø 4 px spot of peak 1.5× centred on a pixel corner spreads over four
        // pixels of 0.8× full scale: nearly all, not all, clip.
        let clipped = truth.iter().filter(|t| t.saturated).count();
        assert!(clipped >= 9, "{clipped} of 12 saturated");
        for t in truth.iter().filter(|t| t.saturated) {
            let d = 6.0 * t.sigma;
            assert!((4.0..7.0).contains(&d), "Ø {d}");
            assert!((1.5 * 4095.0..4.0 * 4095.0).contains(&t.amplitude));
            assert!(v.get(t.x.round() as usize, t.y.round() as usize) > 3000);
            // Censoring: the clipped core carries less than an ideal sensor's.
            let ideal = crate::sim::crlb::crlb_for_spot_with(
                &t.spec().unwrap(),
                s.sensor(),
                &crate::sim::crlb::CrlbParams {
                    frame: Some((96, 72)),
                    censoring: false,
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(
                t.crlb_x > 1.01 * ideal.sigma_x,
                "{} vs {}",
                t.crlb_x,
                ideal.sigma_x
            );
        }
    }

    #[test]
    fn borders_put_spots_at_the_edges_and_corners() {
        let s = family("borders", |_| {});
        let (_, truth) = s.frame(2).unwrap();
        assert_eq!(truth.len(), 16);
        check_truth(&s, &truth);
        let (w, h) = (s.width() as f64, s.height() as f64);
        let edge = |t: &TruthRow| {
            let dx = (t.x + 0.5).min(w - 0.5 - t.x);
            let dy = (t.y + 0.5).min(h - 0.5 - t.y);
            (dx, dy)
        };
        let corners = truth
            .iter()
            .filter(|t| {
                let (dx, dy) = edge(t);
                dx <= 3.0 && dy <= 3.0
            })
            .count();
        assert_eq!(corners, 4);
        let mut much_worse = 0;
        for t in &truth {
            let (dx, dy) = edge(t);
            assert!(dx.min(dy) >= 0.0 && dx.min(dy) <= 3.0, "{t:?}");
            // Cut by the edge: never better than the same spot (same sub-pixel
            // phase) in the open.
            let open = SpotSpec {
                x: 60.0 + t.x.rem_euclid(1.0),
                y: 50.0 + t.y.rem_euclid(1.0),
                ..t.spec().unwrap()
            };
            let b = crate::sim::crlb::crlb_for_spot(&open, s.sensor(), None);
            let cut = t.crlb_x.max(t.crlb_y);
            assert!(
                cut >= b.sigma_x.min(b.sigma_y) * (1.0 - 1e-6),
                "{t:?}: {cut} vs {b:?}"
            );
            if cut > 1.2 * b.sigma_x.max(b.sigma_y) {
                much_worse += 1;
            }
        }
        println!("borders: {much_worse} of 16 bounds > 1.2× the open-field bound");
        assert!(much_worse >= 3, "{much_worse}");
    }

    #[test]
    fn star_field_is_crowded_as_documented() {
        let s = family("star-field", |p| p.frames = Some(1));
        let (_, truth) = s.frame(0).unwrap();
        assert_eq!(truth.len(), 200);
        check_truth(&s, &truth);
        let mut joint_above = 0;
        for (i, a) in truth.iter().enumerate() {
            let nearest = truth
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, b)| (a.x - b.x).hypot(a.y - b.y))
                .fold(f64::INFINITY, f64::min);
            assert!(
                (4.0..=16.0 + 1e-9).contains(&nearest),
                "star {i}: nearest {nearest}"
            );
            let alone = single_bound(&s, 0, a);
            assert!(
                a.crlb_x >= 0.97 * alone,
                "star {i}: {} vs {alone}",
                a.crlb_x
            );
            if a.crlb_x > 1.05 * alone {
                joint_above += 1;
            }
        }
        println!("star-field: {joint_above} of 200 stars bounded > 5 % above their isolated bound");
        assert!(joint_above > 20, "{joint_above}");
        let peaks: Vec<f64> = truth.iter().map(|t| t.amplitude).collect();
        let (lo, hi) = (
            peaks.iter().cloned().fold(f64::MAX, f64::min),
            peaks.iter().cloned().fold(0.0, f64::max),
        );
        assert!(hi / lo > 5.0 && hi <= 0.5 * 65535.0, "{lo} … {hi}");
    }
}
