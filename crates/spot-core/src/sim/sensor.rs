//! The camera sensor: gain, shot and read noise, background, quantisation,
//! saturation, hot pixels — and the noise model the Cramér–Rao bound uses.
//!
//! A pixel whose noise-free mean is `μ` DN records
//!
//! ```text
//! v = clip( round( g · Poisson(μ / g) + s_r · N(0, 1) ), 0, full_scale )
//! ```
//!
//! with `g` = [`Sensor::gain`] (DN per photo-electron) and `s_r` =
//! [`Sensor::read_noise`] (DN). The whole mean, background included, is treated as
//! photo-generated (ambient light and dark current are shot-noise limited too).
//! `g = 0` turns shot noise off and leaves pure additive Gaussian noise — what
//! paper 2's SNR experiment needs. Its variance ([`Sensor::variance`]) is
//! `g·μ + s_r² (+ 1/12 if quantised)`.
//!
//! ```
//! use spot_core::sim::sensor::{Sensor, Storage};
//! let s = Sensor::default();
//! assert_eq!((s.full_scale, s.storage), (255, Storage::U8));
//! let twelve = Sensor::bits(12);
//! assert_eq!(twelve.full_scale, 4095);
//! assert_eq!(twelve.storage, Storage::U16);
//! // Shot noise + read noise + quantisation at 100 DN:
//! let v = s.variance(100.0);
//! assert!((v - (s.gain * 100.0 + s.read_noise.powi(2) + 1.0 / 12.0)).abs() < 1e-12);
//! ```

use crate::error::{Error, check};
use crate::sim::rng::Rng;

/// The integer pixel type a rendered frame is stored in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Storage {
    /// 8-bit pixels (`full_scale ≤ 255`).
    U8,
    /// 16-bit pixels (10-, 12-, 14- and 16-bit cameras).
    U16,
}

impl Storage {
    /// Largest value the type holds.
    pub const fn max_value(self) -> u32 {
        match self {
            Storage::U8 => u8::MAX as u32,
            Storage::U16 => u16::MAX as u32,
        }
    }
}

/// Full well the default sensor maps onto its full scale, e⁻ (a 3.45 µm Sony
/// Pregius pixel, as in paper 1's HIKROBOT MV-CH050-10CM, holds about 10 ke⁻).
pub const FULL_WELL_E: f64 = 10_000.0;
/// Read noise of that pixel, e⁻ rms.
pub const READ_NOISE_E: f64 = 2.5;
/// Floor on the temporal dark noise of a quantised output, DN rms: ADC and
/// read-out electronics of real 8-bit cameras show 0.3–0.6 DN even when the
/// sensor's own read noise maps to less.
pub const DARK_NOISE_FLOOR_DN: f64 = 0.5;

/// A camera sensor. See the [module docs](self) for the noise model.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct Sensor {
    /// Saturation level, DN: 255, 4095, 65535 … Values clip here.
    pub full_scale: u32,
    /// The pixel type written: [`Storage::U8`] or [`Storage::U16`].
    pub storage: Storage,
    /// DN per photo-electron; shot-noise variance = gain · mean (0 = no shot noise).
    pub gain: f64,
    /// Gaussian read (dark temporal) noise std, DN.
    pub read_noise: f64,
    /// Background level, DN, at the frame centre.
    pub background: f64,
    /// Background slope, DN per px in x and y, about the frame centre.
    pub gradient: (f64, f64),
    /// Radial fall-off of the background (vignetting): the background at
    /// distance `r` from the frame centre is multiplied by `1 − v·(r/r_c)²`,
    /// `r_c` the centre-to-corner distance, so `v` is the relative loss in the
    /// corners (0 = none; 0 ..< 1).
    pub vignetting: f64,
    /// Number of hot pixels at random positions (value = `full_scale`).
    pub hot_pixels: usize,
    /// Round to integers (true by default); adds the 1/12 DN² term to the noise
    /// model. Integer frames are always rounded; `false` only affects the f64
    /// output of [`crate::sim::scene::Scene::render_f64`] and the bound.
    pub quantize: bool,
}

impl Default for Sensor {
    /// An 8-bit machine-vision camera at 0 dB analogue gain:
    ///
    /// * `full_scale` 255, `storage` U8;
    /// * `gain` = 255 DN / 10 000 e⁻ = 0.0255 DN/e⁻ (full well of a 3.45 µm pixel
    ///   mapped onto the 8-bit range): at 200 DN the shot noise is 2.3 DN rms;
    /// * `read_noise` 0.5 DN — the sensor's 2.5 e⁻ is only 0.06 DN here, but ADC
    ///   and read-out add a few tenths of a DN in real 8-bit cameras;
    /// * `background` 10 DN (black-level offset plus ambient light), no gradient,
    ///   no hot pixels, quantised.
    fn default() -> Self {
        Sensor::bits(8)
    }
}

impl Sensor {
    /// The default sensor digitised to `n` bits (clamped to `1 ..= 16`): the same
    /// full well mapped onto `2ⁿ − 1` DN, read noise `max(2.5 e⁻ · gain, 0.5 DN)`,
    /// background 10 DN scaled like the full scale.
    pub fn bits(n: u32) -> Sensor {
        let n = n.clamp(1, 16);
        let full_scale = (1u32 << n) - 1;
        let gain = full_scale as f64 / FULL_WELL_E;
        Sensor {
            full_scale,
            storage: if n <= 8 { Storage::U8 } else { Storage::U16 },
            gain,
            read_noise: (READ_NOISE_E * gain).max(DARK_NOISE_FLOOR_DN),
            background: 10.0 * full_scale as f64 / 255.0,
            gradient: (0.0, 0.0),
            vignetting: 0.0,
            hot_pixels: 0,
            quantize: true,
        }
    }

    /// A sensor with pure additive Gaussian noise of **total** std `noise` DN
    /// (quantisation included: the Gaussian part is `√(noise² − 1/12)`), no shot
    /// noise: the reading of SNR = 20·log10(A/s) that paper 2's experiment needs.
    pub fn additive(full_scale: u32, background: f64, noise: f64) -> Sensor {
        let storage = if full_scale <= 255 {
            Storage::U8
        } else {
            Storage::U16
        };
        Sensor {
            full_scale,
            storage,
            gain: 0.0,
            read_noise: (noise * noise - 1.0 / 12.0).max(0.0).sqrt(),
            background,
            gradient: (0.0, 0.0),
            vignetting: 0.0,
            hot_pixels: 0,
            quantize: true,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        if self.full_scale == 0 || self.full_scale > self.storage.max_value() {
            return Err(Error::invalid(
                "full_scale",
                self.full_scale,
                &format!(
                    "1 ..= {} for {:?} storage",
                    self.storage.max_value(),
                    self.storage
                ),
            ));
        }
        check::in_range("gain", self.gain, 0.0, 1e6)?;
        check::in_range("read_noise", self.read_noise, 0.0, 1e6)?;
        check::in_range("background", self.background, -1e7, 1e7)?;
        check::in_range("gradient.0", self.gradient.0, -1e4, 1e4)?;
        check::in_range("gradient.1", self.gradient.1, -1e4, 1e4)?;
        check::in_range("vignetting", self.vignetting, 0.0, 0.99)?;
        Ok(())
    }

    /// The noise model the Cramér–Rao bound uses: variance, DN², of a pixel of
    /// mean `mean_dn` (before clipping): `gain·max(mean, 0) + read² (+ 1/12)`.
    pub fn variance(&self, mean_dn: f64) -> f64 {
        let q = if self.quantize { 1.0 / 12.0 } else { 0.0 };
        self.gain * mean_dn.max(0.0) + self.read_noise * self.read_noise + q
    }

    /// The censoring thresholds `(lo, hi)` of the recorded value, DN, in the units
    /// of the unclipped continuous value: with rounding, a pixel reads 0 for any
    /// value below ½ and `full_scale` for any value from `full_scale − ½` up.
    pub fn clip_levels(&self) -> (f64, f64) {
        let fs = self.full_scale as f64;
        if self.quantize {
            (0.5, fs - 0.5)
        } else {
            (0.0, fs)
        }
    }

    /// The noise-free background at pixel `(x, y)` of a `width × height` frame.
    #[inline]
    pub fn background_at(&self, x: f64, y: f64, width: usize, height: usize) -> f64 {
        let cx = 0.5 * (width as f64 - 1.0);
        let cy = 0.5 * (height as f64 - 1.0);
        let flat = self.background + self.gradient.0 * (x - cx) + self.gradient.1 * (y - cy);
        if self.vignetting == 0.0 {
            flat
        } else {
            flat * vignetting_factor(self.vignetting, x, y, width, height)
        }
    }

    /// One noisy, unclipped, unquantised reading of a pixel of mean `mean_dn`.
    #[inline]
    pub fn sample(&self, mean_dn: f64, rng: &mut Rng) -> f64 {
        let shot = if self.gain > 0.0 {
            self.gain * rng.poisson(mean_dn.max(0.0) / self.gain) as f64
        } else {
            mean_dn
        };
        if self.read_noise > 0.0 {
            shot + self.read_noise * rng.normal()
        } else {
            shot
        }
    }

    /// The recorded value: rounded (if [`Sensor::quantize`]) and clipped to
    /// `0 ..= full_scale`; NaN becomes 0.
    #[inline]
    pub fn digitize(&self, value: f64) -> f64 {
        let v = if self.quantize { value.round() } else { value };
        if v.is_nan() {
            0.0
        } else {
            v.clamp(0.0, self.full_scale as f64)
        }
    }
}

/// The relative illumination `1 − v·(r/r_c)²` at `(x, y)` of a `width × height`
/// frame (`r` from the frame centre, `r_c` the centre-to-corner distance): what
/// [`Sensor::vignetting`] multiplies the background by, and what a scenario
/// multiplies a spot's amplitude by at its centre.
pub fn vignetting_factor(v: f64, x: f64, y: f64, width: usize, height: usize) -> f64 {
    let cx = 0.5 * (width as f64 - 1.0);
    let cy = 0.5 * (height as f64 - 1.0);
    let rc2 = (cx * cx + cy * cy).max(1.0);
    1.0 - v * ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / rc2
}

/// The exact distribution of the **recorded** value of a pixel of mean `μ`:
/// `clip(round(g·Poisson(μ/g) + s_r·N(0, 1)), 0, full_scale)`, tabulated once so
/// that each further pixel of the same mean costs one uniform deviate and a
/// guide-table lookup instead of a Poisson and a normal deviate.
///
/// The scene renderer uses it for the flat background, which is most of a frame.
/// Probabilities are computed to ~1e-15 (Poisson terms within λ ± 12√λ, read
/// noise within ±9 s_r), so sampling from it is statistically the same as
/// [`Sensor::sample`] followed by rounding and clipping; the random stream is
/// consumed differently, so the two give different (equally valid) frames.
///
/// ```
/// use spot_core::sim::{rng::Rng, sensor::{RecordedDistribution, Sensor}};
/// let s = Sensor::default();
/// let d = RecordedDistribution::new(&s, 10.0).unwrap();
/// let total: f64 = (0..=255).map(|v| d.pmf(v)).sum();
/// assert!((total - 1.0).abs() < 1e-12);
/// let v = d.sample(&mut Rng::new(1));
/// assert!((5.0..=15.0).contains(&v));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedDistribution {
    mean: f64,
    /// Recorded value of bin 0.
    lo: u32,
    /// Cumulative probabilities; the last is exactly 1.
    cdf: Vec<f64>,
    /// `guide[g]` = first bin whose cumulative probability exceeds `g / guide.len()`.
    guide: Vec<u32>,
}

impl RecordedDistribution {
    /// Largest number of (shot value, read-noise bin) terms evaluated; beyond it
    /// (very large λ with large read noise) tabulating is not worth it: `None`.
    const MAX_TERMS: usize = 400_000;

    /// The table for `sensor` at mean `mean_dn`; `None` if the sensor does not
    /// quantise (the recorded value is then continuous), if the mean is not
    /// finite, or if the table would be too large.
    pub fn new(sensor: &Sensor, mean_dn: f64) -> Option<Self> {
        if !sensor.quantize || !mean_dn.is_finite() || sensor.validate().is_err() {
            return None;
        }
        let fs = sensor.full_scale as f64;
        let s = sensor.read_noise;
        // The shot-noise lattice: values g·k with their Poisson probabilities.
        let mut shots: Vec<(f64, f64)> = Vec::new();
        if sensor.gain > 0.0 {
            let lambda = mean_dn.max(0.0) / sensor.gain;
            let spread = 12.0 * lambda.sqrt() + 10.0;
            let k0 = (lambda - spread).floor().max(0.0);
            let k1 = (lambda + spread).ceil();
            if k1 - k0 > 50_000.0 {
                return None;
            }
            let ln_l = if lambda > 0.0 { libm::log(lambda) } else { 0.0 };
            let mut k = k0;
            while k <= k1 {
                let p = if lambda > 0.0 {
                    libm::exp(-lambda + k * ln_l - libm::lgamma(k + 1.0))
                } else if k == 0.0 {
                    1.0
                } else {
                    0.0
                };
                if p > 0.0 {
                    shots.push((sensor.gain * k, p));
                }
                k += 1.0;
            }
        } else {
            shots.push((mean_dn, 1.0));
        }
        let reach = if s > 0.0 { 9.0 * s + 1.0 } else { 0.5 };
        let v_min = (shots.first()?.0 - reach).floor().clamp(0.0, fs);
        let v_max = (shots.last()?.0 + reach).ceil().clamp(0.0, fs);
        let bins = (v_max - v_min) as usize + 1;
        let per_shot = (2.0 * reach).ceil() as usize + 2;
        if bins > 200_000 || shots.len().saturating_mul(per_shot) > Self::MAX_TERMS {
            return None;
        }
        let mut pmf = vec![0.0; bins];
        for &(x, p) in &shots {
            if s == 0.0 {
                let j = x.round().clamp(0.0, fs);
                pmf[(j - v_min) as usize] += p;
                continue;
            }
            // P(round(x + sN) = j) = Φ((j + ½ − x)/s) − Φ((j − ½ − x)/s); values
            // beyond the clip levels pile up at 0 and at full scale.
            let j0 = (x - reach).floor().clamp(0.0, fs);
            let j1 = (x + reach).ceil().clamp(0.0, fs);
            let mut j = j0;
            while j <= j1 {
                let lower = if j <= 0.0 {
                    f64::NEG_INFINITY
                } else {
                    (j - 0.5 - x) / s
                };
                let upper = if j >= fs {
                    f64::INFINITY
                } else {
                    (j + 0.5 - x) / s
                };
                pmf[(j - v_min) as usize] += p * crate::math::norm_interval(lower, upper);
                j += 1.0;
            }
        }
        let mut cdf = Vec::with_capacity(bins);
        let mut acc = 0.0;
        for p in &pmf {
            acc += p;
            cdf.push(acc);
        }
        if acc.is_nan() || acc <= 0.0 {
            return None;
        }
        for c in &mut cdf {
            *c /= acc;
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        let g = bins;
        let mut guide = Vec::with_capacity(g);
        let mut i = 0usize;
        for k in 0..g {
            let level = k as f64 / g as f64;
            while cdf[i] <= level {
                i += 1;
            }
            guide.push(i as u32);
        }
        Some(RecordedDistribution {
            mean: mean_dn,
            lo: v_min as u32,
            cdf,
            guide,
        })
    }

    /// The mean this table was built for.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Probability that the recorded value is `v`.
    pub fn pmf(&self, v: u32) -> f64 {
        if v < self.lo {
            return 0.0;
        }
        let i = (v - self.lo) as usize;
        match i {
            0 => self.cdf.first().copied().unwrap_or(0.0),
            _ if i < self.cdf.len() => self.cdf[i] - self.cdf[i - 1],
            _ => 0.0,
        }
    }

    /// One recorded value.
    #[inline]
    pub fn sample(&self, rng: &mut Rng) -> f64 {
        let u = rng.uniform();
        let g = ((u * self.guide.len() as f64) as usize).min(self.guide.len() - 1);
        let mut i = self.guide[g] as usize;
        while self.cdf[i] <= u {
            i += 1;
        }
        (self.lo as usize + i) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_scale_with_bit_depth() {
        let s8 = Sensor::default();
        assert_eq!(s8, Sensor::bits(8));
        assert!((s8.gain - 0.0255).abs() < 1e-12);
        assert_eq!(s8.read_noise, 0.5);
        assert_eq!(s8.background, 10.0);
        let s12 = Sensor::bits(12);
        assert!((s12.gain - 0.4095).abs() < 1e-12);
        assert!((s12.read_noise - 1.02375).abs() < 1e-12);
        let s16 = Sensor::bits(16);
        assert_eq!((s16.full_scale, s16.storage), (65535, Storage::U16));
        assert_eq!(Sensor::bits(40).full_scale, 65535);
        assert_eq!(Sensor::bits(0).full_scale, 1);
        for s in [s8, s12, s16] {
            s.validate().unwrap();
        }
    }

    #[test]
    fn validation_rejects_bad_fields() {
        let mut s = Sensor {
            full_scale: 300,
            ..Sensor::default()
        };
        assert!(s.validate().is_err());
        s.storage = Storage::U16;
        assert!(s.validate().is_ok());
        s.gain = f64::NAN;
        assert!(s.validate().is_err());
        let mut s = Sensor {
            read_noise: -1.0,
            ..Sensor::default()
        };
        assert!(s.validate().is_err());
        s.read_noise = 1.0;
        s.full_scale = 0;
        assert!(s.validate().is_err());
    }

    #[test]
    fn sampled_noise_matches_the_variance_model() {
        // The empirical variance of rendered pixels at several means equals
        // Sensor::variance (shot + read + quantisation), away from the clip levels.
        let sensor = Sensor {
            gain: 0.2,
            read_noise: 1.5,
            ..Sensor::default()
        };
        let mut rng = Rng::new(5);
        for mean in [8.0, 40.0, 180.0] {
            let n = 100_000;
            let (mut s1, mut s2) = (0.0, 0.0);
            for _ in 0..n {
                let v = sensor.digitize(sensor.sample(mean, &mut rng));
                s1 += v;
                s2 += v * v;
            }
            let m = s1 / n as f64;
            let var = s2 / n as f64 - m * m;
            let expected = sensor.variance(mean);
            assert!(
                (m - mean).abs() < 5.0 * (expected / n as f64).sqrt(),
                "mean {m} vs {mean}"
            );
            // var of the sample variance ≈ 2σ⁴/n for near-Gaussian data.
            let se = expected * (2.0 / n as f64).sqrt();
            assert!(
                (var - expected).abs() < 5.0 * se,
                "μ={mean}: var {var} vs {expected}"
            );
        }
    }

    #[test]
    fn additive_sensor_has_exact_total_noise() {
        let s = Sensor::additive(255, 80.0, 6.0);
        assert_eq!(s.gain, 0.0);
        assert!((s.variance(123.0) - 36.0).abs() < 1e-12);
        assert_eq!(s.storage, Storage::U8);
        assert_eq!(Sensor::additive(4095, 80.0, 6.0).storage, Storage::U16);
    }

    #[test]
    fn digitize_clips_rounds_and_maps_background() {
        let s = Sensor::default();
        assert_eq!(s.digitize(254.6), 255.0);
        assert_eq!(s.digitize(1e9), 255.0);
        assert_eq!(s.digitize(-3.0), 0.0);
        assert_eq!(s.digitize(f64::NAN), 0.0);
        assert_eq!(s.digitize(17.49), 17.0);
        assert_eq!(s.clip_levels(), (0.5, 254.5));
        let g = Sensor {
            gradient: (0.5, -1.0),
            ..Sensor::default()
        };
        // Frame 11 × 5: centre (5, 2).
        assert_eq!(g.background_at(5.0, 2.0, 11, 5), 10.0);
        assert_eq!(g.background_at(7.0, 0.0, 11, 5), 10.0 + 1.0 + 2.0);
    }

    #[test]
    fn recorded_distribution_matches_direct_sampling() {
        // The tabulated law equals the histogram of sample → round → clip.
        for sensor in [
            Sensor::default(),
            Sensor {
                gain: 0.3,
                read_noise: 1.2,
                ..Sensor::default()
            },
            Sensor {
                gain: 0.0,
                read_noise: 4.0,
                ..Sensor::default()
            },
            Sensor {
                gain: 1.0,
                read_noise: 0.0,
                ..Sensor::default()
            },
        ] {
            for mean in [0.7, 10.0, 252.0] {
                let d = RecordedDistribution::new(&sensor, mean).unwrap();
                let n = 200_000;
                let mut hist = vec![0u32; 256];
                let mut rng = Rng::new(3);
                for _ in 0..n {
                    hist[sensor.digitize(sensor.sample(mean, &mut rng)) as usize] += 1;
                }
                let mut table_hist = vec![0u32; 256];
                for _ in 0..n {
                    table_hist[d.sample(&mut rng) as usize] += 1;
                }
                let total: f64 = (0..=255).map(|v| d.pmf(v)).sum();
                assert!((total - 1.0).abs() < 1e-12);
                for v in 0..256u32 {
                    let p = d.pmf(v);
                    let e = p * n as f64;
                    let tol = 5.0 * e.sqrt() + 3.0;
                    assert!(
                        (hist[v as usize] as f64 - e).abs() < tol
                            && (table_hist[v as usize] as f64 - e).abs() < tol,
                        "{sensor:?} μ={mean} v={v}: direct {} table {} expected {e}",
                        hist[v as usize],
                        table_hist[v as usize]
                    );
                }
            }
        }
        let unq = Sensor {
            quantize: false,
            ..Sensor::default()
        };
        assert!(RecordedDistribution::new(&unq, 10.0).is_none());
        assert!(RecordedDistribution::new(&Sensor::default(), f64::NAN).is_none());
        // Noise-free: a single value.
        let quiet = Sensor {
            gain: 0.0,
            read_noise: 0.0,
            ..Sensor::default()
        };
        let d = RecordedDistribution::new(&quiet, 17.4).unwrap();
        assert_eq!(d.pmf(17), 1.0);
        assert_eq!(d.sample(&mut Rng::new(0)), 17.0);
    }
}
