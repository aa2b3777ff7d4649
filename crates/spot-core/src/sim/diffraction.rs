//! Coherent defocus ringing: paper 1's eq. (31), made physical.
//!
//! Paper 1 adds "Fraunhofer diffraction noise" by `f″ = |F⁻¹(F(f′) · e^{jπ(u²+v²)/(λd)})|²`
//! with λ = 850 nm and d = 30 m. Read literally on the sensor grid the quadratic
//! phase is meaningless (with `u, v` in cycles per metre it reaches ~10⁶ rad at
//! the Nyquist frequency and aliases into speckle; NOTES.md paper-1 item 10: the
//! equation mixes units). What it describes is Fresnel propagation of the optical
//! **field** over a short distance. We apply it as follows:
//!
//! 1. field `E = √I` of the noise-free spot image (flat phase: an in-focus image);
//! 2. angular-spectrum / Fresnel transfer function
//!    `H(f) = exp(−iπ λ Δz |f|²)`, `f` in cycles per metre on the sensor;
//! 3. `I′ = |F⁻¹(F(E) · H)|²`. `|H| = 1`, so the energy (flux) is preserved
//!    exactly (Parseval).
//!
//! `Δz` is the **image-side defocus**: the distance between the image of a target
//! at `distance_m` and the sensor plane, which sits where the lens of focal length
//! `focal_m` images `focus_distance_m` (∞ by default): `Δz = v(Z) − v(Z_focus)`,
//! `v(Z) = fZ/(Z − f)`. For the paper's 50 mm lens focused at infinity this is
//! 83 µm at 30 m and 250 µm at 10 m. The ringing it produces at a disc edge spreads
//! over about `λΔz/(2p²)` pixels (3 px at 30 m, 9 px at 10 m for p = 3.45 µm).
//! Measured on the `led-target` discs (σ_b = 0.6 px; test
//! `effect_size_at_paper_distances`):
//!
//! | Z | D | Δz | reach | overshoot above the plateau | largest pixel change | centroid shift | CRLB σ_x, 8-bit clipped, s = 2 DN |
//! |---|---|---|---|---|---|---|---|
//! | 30 m | 8 px | 83 µm | 3.0 px | 9.8 % | 11 % of H | 1e-9 px | 0.0025 → 0.0029 px |
//! | 20 m | 9.75 px | 125 µm | 4.5 px | 16.6 % | 18 % of H | 3e-9 px | 0.0024 → 0.0028 px |
//! | 10 m | 15 px | 251 µm | 9.0 px | 28.1 % | 33 % of H | 3e-7 px | 0.0018 → 0.0028 px |
//!
//! The centroid of the intensity does not move (exactly so in the continuum for a
//! flat-phase field; the residue is the periodic discrete transform): ringing
//! biases only methods that read the edge shape, such as edge-point fits with a
//! ramp model, and it costs information (the bound rises 15–55 %).
//!
//! It is a qualitative model: an LED is spatially incoherent and a real lens's
//! aperture low-passes the field, both of which wash the fringes out. Use it as a
//! stress test of edge-based methods, as paper 1 does.
//!
//! ```
//! use spot_core::sim::diffraction::Diffraction;
//! let d = Diffraction::default();
//! assert!((d.defocus_m() - 83.47e-6).abs() < 0.1e-6);
//! let mut patch = vec![0.0; 32 * 32];
//! for y in 10..22 { for x in 10..22 { patch[y * 32 + x] = 100.0; } }
//! let before: f64 = patch.iter().sum();
//! d.apply(&mut patch, 32, 32).unwrap();
//! let after: f64 = patch.iter().sum();
//! assert!((after / before - 1.0).abs() < 1e-12);
//! ```

use crate::error::{Error, check};
use crate::sim::model::SpotModel;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// Parameters of the defocus-ringing model (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct Diffraction {
    /// Wavelength, m (paper 1 §4.1: 850 nm).
    pub wavelength_m: f64,
    /// Distance from the camera to the target, m (paper 1 §4.1: 30 m).
    pub distance_m: f64,
    /// Pixel pitch, m (MV-CH050-10CM: 3.45 µm).
    pub pixel_pitch_m: f64,
    /// Focal length of the lens, m (paper 1 §4.2: 50 mm).
    pub focal_m: f64,
    /// Distance the lens is focused at, m; `None` = infinity.
    pub focus_distance_m: Option<f64>,
}

impl Default for Diffraction {
    /// Paper 1's values: 850 nm, 30 m, 3.45 µm, 50 mm lens focused at infinity.
    fn default() -> Self {
        Diffraction {
            wavelength_m: 850e-9,
            distance_m: 30.0,
            pixel_pitch_m: 3.45e-6,
            focal_m: 0.05,
            focus_distance_m: None,
        }
    }
}

/// Image distance `v = fZ/(Z − f)` of an object at `z` (∞ → `f`).
fn image_distance(focal: f64, z: Option<f64>) -> f64 {
    match z {
        Some(z) if z.is_finite() => focal * z / (z - focal),
        _ => focal,
    }
}

impl Diffraction {
    /// The same model for a target at `distance_m`.
    pub fn at_distance(&self, distance_m: f64) -> Diffraction {
        Diffraction {
            distance_m,
            ..self.clone()
        }
    }

    /// Checks every field (distances beyond the focal length, positive sizes).
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("wavelength_m", self.wavelength_m, 1e-8, 1e-4)?;
        check::in_range("pixel_pitch_m", self.pixel_pitch_m, 1e-7, 1e-3)?;
        check::in_range("focal_m", self.focal_m, 1e-4, 10.0)?;
        check::in_range("distance_m", self.distance_m, 1.01 * self.focal_m, 1e9)?;
        if let Some(z) = self.focus_distance_m {
            check::in_range("focus_distance_m", z, 1.01 * self.focal_m, 1e12)?;
        }
        Ok(())
    }

    /// Image-side defocus `Δz`, m: where the target's image forms relative to the sensor.
    pub fn defocus_m(&self) -> f64 {
        image_distance(self.focal_m, Some(self.distance_m))
            - image_distance(self.focal_m, self.focus_distance_m)
    }

    /// Lateral reach of the ringing, px: `λ|Δz| / (2p²)`, the walk-off of the
    /// Nyquist-frequency component.
    pub fn spread_px(&self) -> f64 {
        self.wavelength_m * self.defocus_m().abs() / (2.0 * self.pixel_pitch_m * self.pixel_pitch_m)
    }

    /// Zero padding, px, a patch needs on each side so that the periodic FFT does
    /// not wrap ringing around.
    pub fn padding_px(&self) -> usize {
        let s = self.spread_px();
        if s.is_finite() {
            s.ceil().min(4096.0) as usize + 4
        } else {
            4
        }
    }

    /// Applies the model in place to a row-major `w × h` patch of intensities
    /// (DN above background; negative values are treated as 0).
    pub fn apply(&self, patch: &mut [f64], w: usize, h: usize) -> Result<(), Error> {
        self.validate()?;
        if w == 0 || h == 0 {
            return Err(Error::EmptyImage {
                width: w,
                height: h,
            });
        }
        if w.checked_mul(h).is_none_or(|n| patch.len() < n) {
            return Err(Error::BufferSize {
                width: w,
                height: h,
                stride: w,
                len: patch.len(),
            });
        }
        let mut field: Vec<Complex64> = patch[..w * h]
            .iter()
            .map(|&v| Complex64::new(v.max(0.0).sqrt(), 0.0))
            .collect();
        let mut planner = FftPlanner::<f64>::new();
        fft_2d(&mut planner, &mut field, w, h, false);
        let p = self.pixel_pitch_m;
        let k = -PI * self.wavelength_m * self.defocus_m();
        let freq = |i: usize, n: usize| {
            let i = i as f64;
            let n_f = n as f64;
            let signed = if i < n_f / 2.0 { i } else { i - n_f };
            signed / (n_f * p)
        };
        let fx: Vec<f64> = (0..w).map(|i| freq(i, w)).collect();
        for j in 0..h {
            let fy = freq(j, h);
            for (i, c) in field[j * w..(j + 1) * w].iter_mut().enumerate() {
                let phase = k * (fx[i] * fx[i] + fy * fy);
                *c *= Complex64::new(libm::cos(phase), libm::sin(phase));
            }
        }
        fft_2d(&mut planner, &mut field, w, h, true);
        let norm = 1.0 / (w * h) as f64;
        for (o, c) in patch.iter_mut().zip(&field) {
            *o = c.norm_sqr() * norm * norm;
        }
        Ok(())
    }
}

/// In-place 2-D FFT (unnormalised) of a row-major `w × h` array.
fn fft_2d(
    planner: &mut FftPlanner<f64>,
    data: &mut [Complex64],
    w: usize,
    h: usize,
    inverse: bool,
) {
    let row_fft = if inverse {
        planner.plan_fft_inverse(w)
    } else {
        planner.plan_fft_forward(w)
    };
    for row in data.chunks_exact_mut(w) {
        row_fft.process(row);
    }
    let col_fft = if inverse {
        planner.plan_fft_inverse(h)
    } else {
        planner.plan_fft_forward(h)
    };
    let mut col = vec![Complex64::new(0.0, 0.0); h];
    for i in 0..w {
        for j in 0..h {
            col[j] = data[j * w + i];
        }
        col_fft.process(&mut col);
        for j in 0..h {
            data[j * w + i] = col[j];
        }
    }
}

/// Largest side of a diffracted patch, px: bounds memory (a complex 2048² patch
/// is 64 MB) for huge spots.
const MAX_FFT_SIDE: usize = 2048;

/// Refuses a patch wider or taller than [`MAX_FFT_SIDE`].
pub(crate) fn check_fft_size(w: usize, h: usize) -> Result<(), Error> {
    if w > MAX_FFT_SIDE || h > MAX_FFT_SIDE {
        return Err(Error::invalid(
            "spot size with diffraction",
            format!("{w}×{h} px patch"),
            &format!("a support plus ringing of at most {MAX_FFT_SIDE} px"),
        ));
    }
    Ok(())
}

/// The diffracted signal of `model` on the window `(x0, y0, w, h)`: the model is
/// rendered on its support padded by the ringing's reach, diffracted, and the
/// window cut out (zero where the padded patch does not reach).
pub(crate) fn diffracted_window(
    model: &SpotModel,
    d: &Diffraction,
    x0: i64,
    y0: i64,
    w: usize,
    h: usize,
    out: &mut [f64],
) -> Result<(), Error> {
    let spec = model.spec();
    let (sx0, sy0, sx1, sy1) = spec
        .support_bounds()
        .ok_or_else(|| Error::invalid("spot", format!("{spec:?}"), "a finite spot"))?;
    let pad = d.padding_px() as i64;
    let (px0, py0) = (sx0 - pad, sy0 - pad);
    let (pw, ph) = (
        (sx1 - sx0 + 1 + 2 * pad) as usize,
        (sy1 - sy0 + 1 + 2 * pad) as usize,
    );
    check_fft_size(pw, ph)?;
    let mut patch = vec![0.0; pw * ph];
    model.render_window(px0, py0, pw, ph, &mut patch)?;
    d.apply(&mut patch, pw, ph)?;
    for j in 0..h {
        for i in 0..w {
            let (px, py) = (x0 + i as i64 - px0, y0 + j as i64 - py0);
            out[j * w + i] = if px >= 0 && py >= 0 && (px as usize) < pw && (py as usize) < ph {
                patch[py as usize * pw + px as usize]
            } else {
                0.0
            };
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::model::SpotSpec;

    #[test]
    fn defocus_and_spread_at_paper_distances() {
        let d = Diffraction::default();
        // v(30 m) − f = f²/(Z − f) = 0.0025 / 29.95.
        assert!((d.defocus_m() - 0.0025 / 29.95).abs() < 1e-12);
        assert!((d.spread_px() - 2.98).abs() < 0.01, "{}", d.spread_px());
        let near = d.at_distance(10.0);
        assert!((near.defocus_m() - 0.0025 / 9.95).abs() < 1e-12);
        assert!((near.spread_px() - 8.97).abs() < 0.01);
        // Focused at the target: no defocus, identity transform.
        let focused = Diffraction {
            focus_distance_m: Some(30.0),
            ..Diffraction::default()
        };
        assert_eq!(focused.defocus_m(), 0.0);
        let mut p: Vec<f64> = (0..64).map(|i| (i % 7) as f64).collect();
        let q = p.clone();
        focused.apply(&mut p, 8, 8).unwrap();
        for (a, b) in p.iter().zip(&q) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn disc_rings_conserves_energy_and_keeps_its_centre() {
        let d = Diffraction::default();
        let spec = SpotSpec::disc(31.5, 31.5, 300.0, 12.0, 0.6);
        let m = spec.model().unwrap();
        let n = 64;
        let mut patch = vec![0.0; n * n];
        m.render_window(0, 0, n, n, &mut patch).unwrap();
        let before = patch.clone();
        d.apply(&mut patch, n, n).unwrap();
        let (e0, e1): (f64, f64) = (before.iter().sum(), patch.iter().sum());
        assert!((e1 / e0 - 1.0).abs() < 1e-12);
        // Centroid unchanged (point symmetry about (31.5, 31.5)).
        let cx: f64 = patch
            .iter()
            .enumerate()
            .map(|(k, v)| (k % n) as f64 * v)
            .sum::<f64>()
            / e1;
        assert!((cx - 31.5).abs() < 1e-9);
        // Ringing: the field overshoots the plateau near the edge by a few per cent.
        let max = patch.iter().cloned().fold(0.0, f64::max);
        assert!(max > 300.0 * 1.01 && max < 300.0 * 1.5, "peak {max}");
        // And it is visible as a change of the edge profile.
        let diff: f64 = patch
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff > 5.0, "max change {diff}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let d = Diffraction::default();
        let mut p = vec![0.0; 4];
        assert!(d.apply(&mut p, 3, 2).is_err());
        assert!(d.apply(&mut p, 0, 2).is_err());
        let bad = Diffraction {
            distance_m: 0.01,
            ..Diffraction::default()
        };
        assert!(bad.apply(&mut p, 2, 2).is_err());
    }
}
