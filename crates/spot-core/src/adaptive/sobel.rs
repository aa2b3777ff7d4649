//! Multi-direction Sobel on the up-sampled sub-images: pixel-level edge points
//! `SE` (paper 1 §3.2, eqs. 23–24).
//!
//! The paper adds 45°, 135°, 225° and 315° kernels to the usual 0° and 90° and
//! "takes the average of the six responses as the mean gradient magnitude",
//! then keeps pixels above `0.5g`.
//!
//! # What is actually computed (NOTES item 7)
//!
//! The 225° and 315° kernels are the negatives of the 45° and 135° ones, so the
//! six kernels measure only **four** directional derivatives `D₀, D₄₅, D₉₀, D₁₃₅`.
//! Averaging the signed responses cancels the diagonals; averaging magnitudes
//! ([`SobelCombine::PaperMean6`], kept for `paper_exact()`) counts each diagonal
//! twice, with the diagonal kernels' gain (6√2 ≈ 8.49) unlike the axial one (8).
//!
//! The default, [`SobelCombine::Isotropic4`], normalises each kernel to a
//! derivative in grey levels per sample (axial / 8, diagonal / (6√2)) and
//! combines them as `|∇I| = sqrt((D₀² + D₄₅² + D₉₀² + D₁₃₅²) / 2)`, which is the
//! exact gradient magnitude of a linear ramp in **every** direction (the four
//! directions are equally spaced over 180°, so `Σ cos² = 2`).
//!
//! # Threshold (NOTES item 7)
//!
//! "0.5g" compares a gradient with a grey level and ignores the ×R up-sampling
//! (which divides every gradient by R). The default,
//! [`SobelThreshold::RelativeToMax`], keeps the samples whose gradient is at
//! least `0.5 ×` the strongest gradient in the spot's sub-image — unit-free, the
//! same for 8- and 16-bit data, any R and any edge blur. No thinning is done:
//! the whole band around the edge is wanted, and the Zernike filter
//! `|l| ≤ √2/N` (eq. 25) then keeps the samples nearest the edge.
//! [`SobelThreshold::PaperGrey`] compares the raw six-kernel mean with `factor·g`.

use crate::adaptive::plane::Plane;
use crate::error::{Error, check};

/// How the directional responses are combined into one magnitude.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SobelCombine {
    /// `sqrt(Σ D_θ² / 2)` over 0°, 45°, 90°, 135° with gain-normalised kernels:
    /// the exact, isotropic gradient magnitude of a ramp (grey levels per sample).
    Isotropic4,
    /// The printed average of the six raw absolute responses.
    PaperMean6,
}

/// Which samples become edge points.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SobelThreshold {
    /// Magnitude ≥ `fraction ×` the largest magnitude in the sub-image.
    RelativeToMax(f64),
    /// Magnitude ≥ `factor · g` (the Otsu grey level), as printed (`0.5g`).
    PaperGrey(f64),
}

/// Parameters of the multi-direction Sobel stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct SobelParams {
    /// How the directions are combined.
    pub combine: SobelCombine,
    /// The edge-point threshold (paper: 0.5g, §3.2).
    pub threshold: SobelThreshold,
}

impl Default for SobelParams {
    fn default() -> Self {
        SobelParams {
            combine: SobelCombine::Isotropic4,
            threshold: SobelThreshold::RelativeToMax(0.5),
        }
    }
}

impl SobelParams {
    /// The printed stage: mean of six absolute responses against 0.5g.
    pub fn paper_exact() -> Self {
        SobelParams {
            combine: SobelCombine::PaperMean6,
            threshold: SobelThreshold::PaperGrey(0.5),
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        match self.threshold {
            SobelThreshold::RelativeToMax(f) => check::in_range("sobel.threshold", f, 0.0, 1.0),
            SobelThreshold::PaperGrey(f) => check::non_negative("sobel.threshold", f),
        }
    }

    /// The absolute threshold for a sub-image whose largest magnitude is
    /// `max_mag`, with Otsu grey level `g`.
    pub fn absolute_threshold(&self, max_mag: f32, g: f64) -> f32 {
        match self.threshold {
            SobelThreshold::RelativeToMax(f) => (f * max_mag as f64) as f32,
            SobelThreshold::PaperGrey(f) => (f * g) as f32,
        }
    }
}

const INV_AXIAL: f32 = 1.0 / 8.0;
/// 1 / (6·√2): the diagonal kernel's gain on a unit ramp along its direction.
const INV_DIAG: f32 = 0.117_851_13;

/// Multi-direction gradient magnitude of `src` into `mag` (same size; samples
/// within one of the border use replicated neighbours; with `skip ≥ 1` the
/// border samples are left at 0, since the caller does not look at them).
/// Returns the largest magnitude over the samples at least `skip` away from
/// the border.
///
/// Interior rows run over shifted row slices (vectorisable); the border
/// samples go through the scalar reference [`magnitude_at`].
pub fn gradient_magnitude(
    src: &Plane<f32>,
    combine: SobelCombine,
    mag: &mut Plane<f32>,
    skip: usize,
) -> f32 {
    let (w, h) = (src.width, src.height);
    mag.reset(w, h);
    if w == 0 || h == 0 {
        return 0.0;
    }
    if w >= 3 && h >= 3 {
        for y in 1..h - 1 {
            let (r0, r1, r2) = (src.row(y - 1), src.row(y), src.row(y + 1));
            let n = w - 2;
            let (a, b, c) = (&r0[..n], &r0[1..n + 1], &r0[2..n + 2]);
            let (d, f) = (&r1[..n], &r1[2..n + 2]);
            let (g, hh, i) = (&r2[..n], &r2[1..n + 1], &r2[2..n + 2]);
            let out = &mut mag.data[y * w + 1..y * w + 1 + n];
            // One loop per combination, so the match is not in the hot loop.
            match combine {
                SobelCombine::Isotropic4 => {
                    for x in 0..n {
                        out[x] = combine_at(
                            SobelCombine::Isotropic4,
                            a[x],
                            b[x],
                            c[x],
                            d[x],
                            f[x],
                            g[x],
                            hh[x],
                            i[x],
                        );
                    }
                }
                SobelCombine::PaperMean6 => {
                    for x in 0..n {
                        out[x] = combine_at(
                            SobelCombine::PaperMean6,
                            a[x],
                            b[x],
                            c[x],
                            d[x],
                            f[x],
                            g[x],
                            hh[x],
                            i[x],
                        );
                    }
                }
            }
        }
    }
    // Border samples (replicate), only when the caller uses them.
    for y in 0..if skip == 0 { h } else { 0 } {
        let interior_row = y >= 1 && y + 1 < h && w >= 3 && h >= 3;
        if interior_row {
            mag.data[y * w] = magnitude_at(src, combine, 0, y);
            mag.data[y * w + w - 1] = magnitude_at(src, combine, w - 1, y);
        } else {
            for x in 0..w {
                mag.data[y * w + x] = magnitude_at(src, combine, x, y);
            }
        }
    }
    let mut max = 0.0f32;
    for y in skip..h.saturating_sub(skip) {
        let row = &mag.data[y * w..(y + 1) * w];
        for &m in &row[skip.min(w)..w.saturating_sub(skip).max(skip.min(w))] {
            max = max.max(m);
        }
    }
    max
}

#[inline(always)]
#[allow(clippy::many_single_char_names)]
fn combine_at(
    combine: SobelCombine,
    a: f32,
    b: f32,
    c: f32,
    d: f32,
    f: f32,
    g: f32,
    hh: f32,
    i: f32,
) -> f32 {
    // Axial Sobel (0°: +x, 90°: +y, y downwards).
    let d0 = (c + 2.0 * f + i) - (a + 2.0 * d + g);
    let d90 = (g + 2.0 * hh + i) - (a + 2.0 * b + c);
    // Diagonal Sobel: 45° along (+x, −y), 135° along (+x, +y).
    let d45 = (b + 2.0 * c + f) - (d + 2.0 * g + hh);
    let d135 = (f + 2.0 * i + hh) - (b + 2.0 * a + d);
    match combine {
        SobelCombine::Isotropic4 => {
            let (p, q) = (d0 * INV_AXIAL, d90 * INV_AXIAL);
            let (r, s) = (d45 * INV_DIAG, d135 * INV_DIAG);
            ((p * p + q * q + r * r + s * s) * 0.5).sqrt()
        }
        // |D45| and |D135| each appear twice (225° = −45°, 315° = −135°).
        SobelCombine::PaperMean6 => {
            (d0.abs() + d90.abs() + 2.0 * d45.abs() + 2.0 * d135.abs()) / 6.0
        }
    }
}

/// Scalar reference: the magnitude at `(x, y)` with replicated neighbours.
pub fn magnitude_at(src: &Plane<f32>, combine: SobelCombine, x: usize, y: usize) -> f32 {
    let (w, h) = (src.width, src.height);
    let (xm, xp) = (x.saturating_sub(1), (x + 1).min(w - 1));
    let (ym, yp) = (y.saturating_sub(1), (y + 1).min(h - 1));
    let (r0, r1, r2) = (src.row(ym), src.row(y), src.row(yp));
    combine_at(
        combine, r0[xm], r0[x], r0[xp], r1[xm], r1[xp], r2[xm], r2[x], r2[xp],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize, gx: f32, gy: f32) -> Plane<f32> {
        let mut p = Plane::with_size(w, h);
        for y in 0..h {
            for x in 0..w {
                p.set(x, y, 100.0 + gx * x as f32 + gy * y as f32);
            }
        }
        p
    }

    #[test]
    fn isotropic_magnitude_is_exact_on_ramps() {
        let mut mag = Plane::new();
        for deg in [0.0f32, 10.0, 30.0, 45.0, 77.0, 90.0, 135.0, 200.0] {
            let (s, c) = deg.to_radians().sin_cos();
            let p = ramp(7, 7, 3.0 * c, 3.0 * s);
            let max = gradient_magnitude(&p, SobelCombine::Isotropic4, &mut mag, 1);
            assert!(
                (mag.get(3, 3) - 3.0).abs() < 1e-4,
                "{deg}°: {}",
                mag.get(3, 3)
            );
            assert!((max - 3.0).abs() < 1e-4);
        }
    }

    #[test]
    fn paper_mean_is_anisotropic() {
        // The printed combination reads a 0° ramp and a 45° ramp of the same slope differently.
        let mut mag = Plane::new();
        let p = ramp(5, 5, 1.0, 0.0);
        gradient_magnitude(&p, SobelCombine::PaperMean6, &mut mag, 1);
        let m0 = mag.get(2, 2);
        let (s, c) = 45f32.to_radians().sin_cos();
        let p = ramp(5, 5, c, s);
        gradient_magnitude(&p, SobelCombine::PaperMean6, &mut mag, 1);
        let m45 = mag.get(2, 2);
        // 0°: (8 + 0 + 2·6 + 2·6)/6 = 5.33; 45°: (8c + 8s + 2·0 + 2·6√2)/6 ≈ 4.71.
        assert!((m0 - 32.0 / 6.0).abs() < 1e-4, "{m0}");
        assert!(
            (m45 - (16.0 * c + 12.0 * 2f32.sqrt()) / 6.0).abs() < 1e-4,
            "{m45}"
        );
    }

    #[test]
    fn fast_path_matches_scalar_reference() {
        let mut p = Plane::with_size(11, 8);
        for (i, v) in p.data.iter_mut().enumerate() {
            *v = ((i * 53) % 97) as f32;
        }
        let mut mag = Plane::new();
        for combine in [SobelCombine::Isotropic4, SobelCombine::PaperMean6] {
            gradient_magnitude(&p, combine, &mut mag, 0);
            for y in 0..8 {
                for x in 0..11 {
                    assert_eq!(mag.get(x, y), magnitude_at(&p, combine, x, y), "({x},{y})");
                }
            }
        }
        let one = Plane {
            data: vec![3.0],
            width: 1,
            height: 1,
        };
        assert_eq!(
            gradient_magnitude(&one, SobelCombine::Isotropic4, &mut mag, 0),
            0.0
        );
    }

    #[test]
    fn thresholds() {
        let p = SobelParams::default();
        assert_eq!(p.absolute_threshold(10.0, 100.0), 5.0);
        assert_eq!(
            SobelParams::paper_exact().absolute_threshold(10.0, 100.0),
            50.0
        );
        assert!(
            SobelParams {
                threshold: SobelThreshold::RelativeToMax(1.5),
                ..p
            }
            .validate()
            .is_err()
        );
    }
}
