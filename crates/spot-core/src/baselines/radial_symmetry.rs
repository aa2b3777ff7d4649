//! Radial-symmetry centre (R. Parthasarathy, "Rapid, accurate particle tracking
//! by calculation of radial symmetry centers", Nat. Methods 9, 724–726, 2012).
//!
//! For a radially symmetric spot every intensity gradient points at the centre.
//! The gradient is taken at the `(w−1) × (h−1)` pixel corners from the 2×2
//! neighbourhood (the paper's Roberts cross, written in x/y form), optionally
//! smoothed by a 3×3 box (the paper does), and the centre is the point
//! closest, in weighted least squares, to all the gradient lines. Weights:
//! `|∇I|² / d`, with `d` the corner's distance to the centroid of `|∇I|²` (the
//! paper's choice: strong gradients near the centre count most). The solve is a
//! closed-form 2×2 system: no iteration, no model, no background estimate
//! (additive constants have no gradient), and saturated plateaus drop out by
//! themselves (zero gradient).
//!
//! This implementation writes each line through its normal vector
//! `n = (−g_y, g_x)` instead of the paper's slope–intercept form, so vertical
//! gradients need no special case.
//!
//! Accuracy: close to the Cramér–Rao bound for Gaussian spots at moderate SNR,
//! with a small position-dependent bias for strongly undersampled spots (the
//! tests print it).

use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// Parameters of the radial-symmetry estimator (Parthasarathy 2012).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct RadialSymmetryParams {
    /// Smooth the gradient field with a 3×3 box before the solve (the paper's
    /// `filter2(ones(3)/9, ·)`). Default true.
    pub smooth_gradients: bool,
    /// Solves: the first uses distances to the gradient centroid (the paper);
    /// each further one re-weights with distances to the previous estimate.
    /// 1..=10, default 1.
    pub passes: usize,
}

impl Default for RadialSymmetryParams {
    fn default() -> Self {
        RadialSymmetryParams {
            smooth_gradients: true,
            passes: 1,
        }
    }
}

impl RadialSymmetryParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("passes", self.passes, 1, 10)
    }
}

/// The result of [`radial_symmetry()`], in the cut-out's local coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadialSymmetryEstimate {
    /// Centre column (local).
    pub x: f64,
    /// Centre row (local).
    pub y: f64,
    /// Σ|∇I|² over the corners (DN²): 0 for a flat cut-out.
    pub gradient_energy: f64,
}

/// Radial-symmetry centre of `view`. `None` for cut-outs smaller than 3×3, flat
/// cut-outs, and gradient fields without a unique closest point (all parallel).
pub fn radial_symmetry<P: Pixel>(
    view: ImageView<'_, P>,
    params: &RadialSymmetryParams,
) -> Option<RadialSymmetryEstimate> {
    let (w, h) = (view.width(), view.height());
    if w < 3 || h < 3 {
        return None;
    }
    let (gw, gh) = (w - 1, h - 1);
    let mut gx = vec![0.0f64; gw * gh];
    let mut gy = vec![0.0f64; gw * gh];
    for j in 0..gh {
        let (r0, r1) = (view.row(j), view.row(j + 1));
        for i in 0..gw {
            let (a, b) = (r0[i].to_f64(), r0[i + 1].to_f64());
            let (c, d) = (r1[i].to_f64(), r1[i + 1].to_f64());
            gx[j * gw + i] = 0.5 * ((b + d) - (a + c));
            gy[j * gw + i] = 0.5 * ((c + d) - (a + b));
        }
    }
    if params.smooth_gradients {
        gx = box3(&gx, gw, gh);
        gy = box3(&gy, gw, gh);
    }
    // Centroid of |∇I|² (corner (i, j) sits at (i + ½, j + ½)).
    let (mut e, mut ex, mut ey) = (0.0, 0.0, 0.0);
    for j in 0..gh {
        for i in 0..gw {
            let k = j * gw + i;
            let m = gx[k] * gx[k] + gy[k] * gy[k];
            e += m;
            ex += m * (i as f64 + 0.5);
            ey += m * (j as f64 + 0.5);
        }
    }
    if !(e > 0.0 && e.is_finite()) {
        return None;
    }
    let (mut cx, mut cy) = (ex / e, ey / e);
    for _ in 0..params.passes.max(1) {
        // Minimise Σ (1/d)·(n·(c − p))² with n = (−g_y, g_x) (|n|² = |∇I|²
        // carries the paper's |∇I|² weight).
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for j in 0..gh {
            let py = j as f64 + 0.5;
            for i in 0..gw {
                let k = j * gw + i;
                let (nx, ny) = (-gy[k], gx[k]);
                if nx == 0.0 && ny == 0.0 {
                    continue;
                }
                let px = i as f64 + 0.5;
                // A floor on d keeps a corner at the centroid from taking all weight.
                let d = ((px - cx).powi(2) + (py - cy).powi(2)).sqrt().max(1e-3);
                let inv = 1.0 / d;
                let (wxx, wxy, wyy) = (inv * nx * nx, inv * nx * ny, inv * ny * ny);
                a11 += wxx;
                a12 += wxy;
                a22 += wyy;
                let np = nx * px + ny * py;
                b1 += inv * nx * np;
                b2 += inv * ny * np;
            }
        }
        let det = a11 * a22 - a12 * a12;
        let well_posed = det.abs() > 1e-12 * (a11 * a22).abs().max(f64::MIN_POSITIVE);
        if !well_posed {
            return None;
        }
        let x = (a22 * b1 - a12 * b2) / det;
        let y = (a11 * b2 - a12 * b1) / det;
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        cx = x;
        cy = y;
    }
    Some(RadialSymmetryEstimate {
        x: cx,
        y: cy,
        gradient_energy: e,
    })
}

/// 3×3 box mean with the window clipped at the borders (mean over the pixels inside).
fn box3(v: &[f64], w: usize, h: usize) -> Vec<f64> {
    let mut out = vec![0.0; w * h];
    for j in 0..h {
        for i in 0..w {
            let (mut s, mut n) = (0.0, 0.0);
            for jj in j.saturating_sub(1)..(j + 2).min(h) {
                for ii in i.saturating_sub(1)..(i + 2).min(w) {
                    s += v[jj * w + ii];
                    n += 1.0;
                }
            }
            out[j * w + i] = s / n;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;
    use crate::testutil::*;

    #[test]
    fn symmetric_spots_are_exact() {
        for (x, y) in [(7.0, 7.0), (7.5, 6.5), (7.0, 7.5)] {
            let spot = GaussSpot {
                x,
                y,
                amplitude: 5000.0,
                sigma: 2.0,
            };
            let data = render_f64(15, 15, 100.0, &[spot], 0.0, &mut TestRng::new(0));
            let img = quantize::<u16>(15, 15, &data, 65535);
            // Symmetric about the window centre only when the spot is at 7.0;
            // for 7.5 the window is not symmetric, so allow the window truncation.
            let r = radial_symmetry(img.view(), &RadialSymmetryParams::default()).unwrap();
            let tol = if x == 7.0 && y == 7.0 { 1e-9 } else { 0.02 };
            assert!(
                (r.x - x).abs() < tol && (r.y - y).abs() < tol,
                "({x},{y}): {r:?}"
            );
        }
    }

    #[test]
    fn degenerate_inputs_are_none() {
        let flat = Image::<u8>::filled(6, 6, 10);
        assert!(radial_symmetry(flat.view(), &Default::default()).is_none());
        let tiny = Image::<u8>::filled(2, 5, 10);
        assert!(radial_symmetry(tiny.view(), &Default::default()).is_none());
        // A pure ramp: all gradients parallel → no unique centre.
        let ramp = Image::<u8>::from_fn(8, 8, |x, _| (10 * x) as u8);
        assert!(radial_symmetry(ramp.view(), &Default::default()).is_none());
    }

    #[test]
    fn radial_symmetry_accuracy_table() {
        let (w, s) = (15usize, 20.0);
        let c0 = 7.0;
        println!("radial symmetry, σ = 2, {w}×{w}, random sub-pixel centres");
        println!(" SNR  passes  bias_x    std_x    rmse_x   CRLB     ratio");
        for passes in [1, 3] {
            let params = RadialSymmetryParams {
                passes,
                ..Default::default()
            };
            for snr in [15.0, 20.0, 25.0] {
                let a = s * 10f64.powf(snr / 20.0);
                let crlb = crlb_circular(
                    w,
                    w,
                    &GaussSpot {
                        x: c0,
                        y: c0,
                        amplitude: a,
                        sigma: 2.0,
                    },
                    s,
                )
                .0;
                let mut rng = TestRng::new(500 + snr as u64);
                let mut ex = Vec::new();
                for _ in 0..2000 {
                    let t = GaussSpot {
                        x: c0 + rng.uniform_in(-0.5, 0.5),
                        y: c0 + rng.uniform_in(-0.5, 0.5),
                        amplitude: a,
                        sigma: 2.0,
                    };
                    let img =
                        quantize::<u16>(w, w, &render_f64(w, w, 1000.0, &[t], s, &mut rng), 65535);
                    if let Some(r) = radial_symmetry(img.view(), &params) {
                        ex.push(r.x - t.x);
                    }
                }
                let st = ErrStats::of(&ex);
                println!(
                    "{snr:4.1}  {passes}      {:+.5}  {:.5}  {:.5}  {:.5}  {:.2}",
                    st.bias,
                    st.std,
                    st.rmse,
                    crlb,
                    st.rmse / crlb
                );
                assert_eq!(ex.len(), 2000);
                // Not a CRLB-reaching estimator, but within a small factor of it.
                assert!(st.rmse < 2.0 * crlb, "{snr} dB: rmse {}", st.rmse);
            }
        }
    }
}
