//! Disc-profile refinement of the centre (our addition after §3.3; not in the
//! paper).
//!
//! # Why
//!
//! The paper's chain — bilinear ×3 up-sampling, then 7×7 Zernike windows that
//! span only 7/3 ≈ 2.3 original pixels — has a **position-dependent** edge error:
//! the piecewise-linear interpolant of a sampled, blurred (and clipped) edge
//! changes shape with the edge's sub-pixel phase, and the small window does not
//! average it out. On simulated over-exposed discs (D = 8–15 px, σ_b = 0.7 px)
//! this leaves a noise-independent floor of ≈ 0.018 px RMS in the centre — 10–15×
//! the Cramér–Rao bound at low noise (measured in the pipeline tests; ×1 or
//! wider masks lower it, ×5 raises it, see `docs/paper-map.md`).
//!
//! # What
//!
//! Starting from the paper's robust circle, a Levenberg–Marquardt least-squares
//! fit ([`crate::math::lsq`]) of a **clipped, blurred disc** to the raw pixels
//! of the spot:
//!
//! ```text
//! m(x, y) = min(S, b + gx·(x − x₀) + gy·(y − y₀) + H·Φ((R − ‖(x, y) − c‖) / σ))
//! ```
//!
//! with centre `c`, radius `R`, edge width `σ` (the optical blur and the pixel
//! integration together, `σ² ≈ σ_b² + 1/12`), a background plane of level `b`
//! at the starting centre `(x₀, y₀)` and slopes `gx`, `gy` (a gradient or
//! vignetting under a spot would otherwise pull the centre up the slope),
//! plateau `H` and the saturation level `S`. Only pixels owned by the spot and within an annulus
//! `|r − R| ≤ k·σ + 1` px carry information about the centre and are used.
//! This is the maximum-likelihood estimate under white Gaussian noise, so it
//! reaches the bound; a profile that is not exactly `Φ` but still radially
//! symmetric (diffraction rings, a different blur kernel) changes `R` and `σ`,
//! not the centre. The centre uncertainty is the sandwich (HC3) covariance of
//! the fit, which stays calibrated under the non-uniform shot noise of a
//! bright edge (see `DiscFitter::sandwich`).
//!
//! If the fit fails, moves the centre by more than `max_shift` px from the
//! circle, or changes the radius by more than 50 %, the circle is kept and the
//! spot is flagged `FALLBACK`.

use crate::error::{Error, check};
use crate::geom::Rect;
use crate::geom::{Circle, Point};
use crate::image::{ImageView, Pixel};
use crate::math::lsq::{
    Acceptance, Damping, Evaluated, Iteration, LambdaFloor, LeastSquares, NormalEquations,
    Schedule, Step, minimize,
};
use nalgebra::{SMatrix, SVector};

/// Parameters of the refinement.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct DiscFitParams {
    /// Run the refinement (default). `paper_exact()` turns it off.
    pub enabled: bool,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Convergence: centre step below this many pixels.
    pub tolerance: f64,
    /// Starting edge width σ in pixels.
    pub initial_edge_sigma: f64,
    /// Half-width of the annulus of pixels used, in units of σ (plus 1 px).
    pub annulus_sigmas: f64,
    /// Largest accepted move of the centre from the circle fit, pixels.
    pub max_shift: f64,
    /// Outlier rejection: after the fit, a pixel whose residual exceeds this
    /// share of the disc's visible contrast (`min(H, S − b)`) and six robust
    /// σ of the residuals (1.4826 × their median absolute value) is left out
    /// and the disc refitted once — a hot pixel or a cosmic-ray track on the
    /// edge ramp, which the single-pixel test cannot tell from the ramp, pulls
    /// the centre by tens of its σ. 0 = no rejection. Default 0.2.
    pub reject_share: f64,
}

impl Default for DiscFitParams {
    fn default() -> Self {
        DiscFitParams {
            enabled: true,
            max_iterations: 30,
            tolerance: 1e-4,
            initial_edge_sigma: 0.8,
            annulus_sigmas: 3.0,
            max_shift: 1.0,
            reject_share: 0.2,
        }
    }
}

impl DiscFitParams {
    /// The paper has no such stage.
    pub fn paper_exact() -> Self {
        DiscFitParams {
            enabled: false,
            ..DiscFitParams::default()
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("disc_fit.max_iterations", self.max_iterations, 1, 1000)?;
        check::positive("disc_fit.tolerance", self.tolerance)?;
        check::in_range(
            "disc_fit.initial_edge_sigma",
            self.initial_edge_sigma,
            0.1,
            10.0,
        )?;
        check::in_range("disc_fit.annulus_sigmas", self.annulus_sigmas, 1.0, 20.0)?;
        check::positive("disc_fit.max_shift", self.max_shift)?;
        check::in_range("disc_fit.reject_share", self.reject_share, 0.0, 1.0)
    }
}

/// The refined disc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscFit {
    /// Centre, frame coordinates.
    pub center: Point,
    /// Radius `R` of the top-hat, pixels.
    pub radius: f64,
    /// Edge width σ, pixels.
    pub edge_sigma: f64,
    /// Background `b`, grey levels.
    pub background: f64,
    /// Plateau height `H` above the background (may exceed the saturation level).
    pub amplitude: f64,
    /// 1σ uncertainty of the centre's x from the fit covariance.
    pub sigma_x: f64,
    /// 1σ uncertainty of the centre's y.
    pub sigma_y: f64,
    /// RMS residual, grey levels.
    pub rms: f64,
    /// Pixels used.
    pub pixels: usize,
    /// Iterations run.
    pub iterations: usize,
    /// Whether the centre step fell below the tolerance.
    pub converged: bool,
}

/// The largest share of its pixels the refinement's outlier rejection drops.
const REJECT_MOST: f64 = 0.1;

const Z_MAX: f64 = 8.0;
const TABLE_STEPS: f64 = 256.0;

/// The refinement with its tables and scratch buffers.
#[derive(Clone, Debug)]
pub struct DiscFitter {
    /// `(Φ(z), φ(z))` on the grid: one cache line per look-up.
    table: Vec<[f64; 2]>,
    pix: Vec<(f64, f64, f64)>,
    /// The reference point of the background plane: the starting centre.
    origin: Point,
}

impl Default for DiscFitter {
    fn default() -> Self {
        DiscFitter::new()
    }
}

/// Parameters of the model: centre, radius, edge width, background, plateau
/// and the background's slopes.
const P: usize = 8;
type Vec8 = SVector<f64, P>;
type Mat8 = SMatrix<f64, P, P>;

impl DiscFitter {
    /// A fitter with Φ and φ tabulated on [−8, 8] in steps of 1/256 (linear
    /// interpolation error below 1e-6).
    pub fn new() -> Self {
        let n = (2.0 * Z_MAX * TABLE_STEPS) as usize + 2;
        let z = |i: usize| -Z_MAX + i as f64 / TABLE_STEPS;
        DiscFitter {
            table: (0..n)
                .map(|i| [crate::math::norm_cdf(z(i)), crate::math::norm_pdf(z(i))])
                .collect(),
            pix: Vec::new(),
            origin: Point::new(0.0, 0.0),
        }
    }

    /// `(Φ(z), φ(z))` by table look-up.
    #[inline]
    fn phi(&self, z: f64) -> (f64, f64) {
        let t = ((z.clamp(-Z_MAX, Z_MAX) + Z_MAX) * TABLE_STEPS).min((self.table.len() - 2) as f64);
        let i = t as usize;
        let f = t - i as f64;
        let ([c0, p0], [c1, p1]) = (self.table[i], self.table[i + 1]);
        (c0 + f * (c1 - c0), p0 + f * (p1 - p0))
    }

    /// The model at pixel `(x, y)` for `q = [cx, cy, R, σ, b, H, gx, gy]` and
    /// its gradient in `q`, `None` where the model is clipped at `sat` (flat,
    /// no derivative). The background is the plane `b + gx·(x − x₀) + gy·(y − y₀)`
    /// about the starting centre `(x₀, y₀)`, so `b` is the level under the spot.
    /// Without `plane` the slopes are held at their values (zero gradient).
    #[inline]
    fn model(&self, q: &Vec8, x: f64, y: f64, sat: f64, plane: bool) -> (f64, Option<Vec8>) {
        let inv_s = 1.0 / q[3];
        let (dx, dy) = (x - q[0], y - q[1]);
        let r = (dx * dx + dy * dy).sqrt().max(1e-9);
        let z = (q[2] - r) * inv_s;
        let (cdf, pdf) = self.phi(z);
        let (px, py) = (x - self.origin.x, y - self.origin.y);
        let mu = q[4] + q[6] * px + q[7] * py + q[5] * cdf;
        if mu >= sat {
            return (sat, None);
        }
        let g = q[5] * pdf * inv_s;
        let g_r = g / r;
        let (jx, jy) = if plane { (px, py) } else { (0.0, 0.0) };
        let j = Vec8::from([g_r * dx, g_r * dy, g, -g * z, 1.0, cdf, jx, jy]);
        (mu, Some(j))
    }

    /// Cost, `JᵀJ`, `Jᵀr` at `q` (without `plane`, the slopes' rows are the
    /// identity's: they never move and the covariance block of the other six
    /// is theirs alone).
    fn normal(&self, q: &Vec8, sat: f64, plane: bool) -> (f64, Mat8, Vec8) {
        // The distinct entries of the symmetric JᵀJ, accumulated by hand.
        let mut acc = [0.0f64; P * (P + 1) / 2];
        let mut jr = Vec8::zeros();
        let mut cost = 0.0;
        for &(x, y, v) in &self.pix {
            let (mu, j) = self.model(q, x, y, sat, plane);
            let e = v - mu;
            cost += e * e;
            let Some(j) = j else { continue };
            jr += j * e;
            let mut k = 0;
            for a in 0..P {
                for b in a..P {
                    acc[k] += j[a] * j[b];
                    k += 1;
                }
            }
        }
        let mut jtj = Mat8::zeros();
        let mut k = 0;
        for a in 0..P {
            for b in a..P {
                jtj[(a, b)] = acc[k];
                jtj[(b, a)] = acc[k];
                k += 1;
            }
        }
        if !plane {
            jtj[(6, 6)] = 1.0;
            jtj[(7, 7)] = 1.0;
        }
        (cost, jtj, jr)
    }

    /// The heteroscedasticity-consistent ("sandwich", HC3) covariance of the
    /// least-squares estimate at `q`: `A⁻¹ (Σ (eᵢ/(1 − hᵢ))² jᵢ jᵢᵀ) A⁻¹` with
    /// `A = JᵀJ` and `hᵢ = jᵢᵀA⁻¹jᵢ` the pixel's leverage (MacKinnon & White
    /// 1985; HC3 is the variant that stays calibrated when a few pixels — here
    /// the edge ring — carry most of the information).
    ///
    /// Why not `s²·A⁻¹`: the fit is unweighted, but the noise is not uniform —
    /// shot noise is largest on the bright edge ring that carries the position,
    /// and clipped or dark pixels carry almost none — so the pooled residual
    /// variance `s²` understates the noise where it matters (the reported σ
    /// was 1.8× too small on paper 1's discs). The sandwich uses each pixel's
    /// own residual and needs no noise model. Clipped pixels have no
    /// derivative and add nothing.
    fn sandwich(&self, q: &Vec8, sat: f64, plane: bool, a_inv: &Mat8) -> Mat8 {
        let mut meat = Mat8::zeros();
        for &(x, y, v) in &self.pix {
            let (mu, Some(j)) = self.model(q, x, y, sat, plane) else {
                continue;
            };
            // HC3: a pixel's residual, shrunk by its own pull on the fit
            // (leverage h = jᵀA⁻¹j), is scaled back up.
            let h = (j.transpose() * a_inv * j)[(0, 0)].clamp(0.0, 0.99);
            let e = (v - mu) / (1.0 - h);
            meat += (e * e) * j * j.transpose();
        }
        a_inv * meat * a_inv
    }

    /// Drops the pixels whose residual under `q` exceeds `share` of the
    /// visible contrast and six robust σ (see [`DiscFitParams::reject_share`]);
    /// returns how many. Nothing is dropped when more than [`REJECT_MOST`] of
    /// the pixels or all but 12 would go.
    fn reject_outliers(&mut self, q: &Vec8, sat: f64, plane: bool, share: f64) -> usize {
        if share <= 0.0 {
            return 0;
        }
        let residual = |&(x, y, v): &(f64, f64, f64)| v - self.model(q, x, y, sat, plane).0;
        let mut abs: Vec<f64> = self.pix.iter().map(|p| residual(p).abs()).collect();
        let robust = 1.4826 * crate::math::median_in_place(&mut abs).unwrap_or(0.0);
        let contrast = q[5].min(sat - q[4]).max(0.0);
        let limit = (share * contrast).max(6.0 * robust);
        let keep: Vec<bool> = self
            .pix
            .iter()
            .map(|p| residual(p).abs() <= limit)
            .collect();
        let dropped = keep.iter().filter(|k| !**k).count();
        // Many such pixels mean the model is wrong (two spots fitted as one
        // disc), not a few outliers: the fit stands as it is and fails or
        // falls back on its own terms.
        let most = (REJECT_MOST * self.pix.len() as f64).max(1.0) as usize;
        if dropped == 0 || dropped > most || self.pix.len() - dropped < 12 {
            return 0;
        }
        let mut k = keep.iter();
        self.pix.retain(|_| *k.next().unwrap_or(&true));
        dropped
    }

    /// Refines `init` on the pixels of `rect` (frame coordinates) for which
    /// `include(x, y)` holds. `None` when too few pixels or the fit diverges.
    #[allow(clippy::too_many_arguments)]
    pub fn fit<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        rect: Rect,
        include: impl Fn(usize, usize) -> bool,
        init: Circle,
        background: f64,
        saturation: u32,
        params: &DiscFitParams,
    ) -> Option<DiscFit> {
        let sat = saturation as f64;
        let s0 = params.initial_edge_sigma;
        let band = params.annulus_sigmas * s0 + 1.0;
        self.pix.clear();
        let mut peak = f64::NEG_INFINITY;
        let mut any_sat = false;
        for y in rect.y..rect.bottom() {
            let row = view.row(y);
            for x in rect.x..rect.right() {
                let (dx, dy) = (x as f64 - init.center.x, y as f64 - init.center.y);
                let r = (dx * dx + dy * dy).sqrt();
                if (r - init.radius).abs() > band || !include(x, y) {
                    continue;
                }
                let v = row[x].to_u32() as f64;
                peak = peak.max(v);
                any_sat |= v >= sat;
                // Saturated pixels well inside the edge stay clipped under the
                // model too: zero residual, zero gradient — no information.
                if v >= sat && r < init.radius - band * 0.5 {
                    continue;
                }
                self.pix.push((x as f64, y as f64, v));
            }
        }
        if self.pix.len() < 12 {
            return None;
        }
        // Starting plateau: twice the visible contrast when clipped. A clipped
        // edge is found by the Zernike ramp half-way up its visible part, i.e.
        // about 0.67σ outside the top-hat radius for a plateau of 2× the clip.
        let (h0, r0) = if any_sat {
            (2.0 * (sat - background).max(1.0), init.radius - 0.67 * s0)
        } else {
            ((peak - background).max(1.0), init.radius)
        };
        self.origin = init.center;
        let q = Vec8::from([
            init.center.x,
            init.center.y,
            r0.max(0.5),
            s0,
            background,
            h0,
            0.0,
            0.0,
        ]);
        let solve = |q: Vec8, plane: bool| {
            let mut model = DiscModel {
                fitter: self,
                sat,
                plane,
                tolerance: params.tolerance,
            };
            minimize(&mut model, q, &SCHEDULE, params.max_iterations)
        };
        // A flat background first; the plane only when the data ask for it
        // (BIC: n·ln(RSS_flat / RSS_plane) > 2·ln n for the two slopes), since
        // two more free parameters cost ≈ 7 % in the centre's RMSE on a flat
        // background (paper 1's discs: 1.06 → 1.13× CRLB with the plane always).
        let flat = solve(q, false)?;
        let n = self.pix.len();
        let ln_n = (n as f64).ln();
        let (fit, plane) = match solve(flat.p, true) {
            Some(t) if n as f64 * (flat.cost / t.cost).ln() > 2.0 * ln_n => (t, true),
            _ => (flat, false),
        };
        let fit = if self.reject_outliers(&fit.p, sat, plane, params.reject_share) > 0 {
            let mut model = DiscModel {
                fitter: self,
                sat,
                plane,
                tolerance: params.tolerance,
            };
            minimize(&mut model, fit.p, &SCHEDULE, params.max_iterations)?
        } else {
            fit
        };
        let n = self.pix.len();
        let (q, cost, jtj) = (fit.p, fit.cost, fit.normals.jtj);
        let (iterations, converged) = (fit.iterations, fit.converged);
        let cov = self.sandwich(&q, sat, plane, &jtj.try_inverse()?);
        let center = Point::new(q[0], q[1]);
        if center.distance(init.center) > params.max_shift
            || !(q[2] > 0.5 * r0 && q[2] < 1.5 * init.radius + 1.0)
        {
            return None;
        }
        Some(DiscFit {
            center,
            radius: q[2],
            edge_sigma: q[3],
            background: q[4],
            amplitude: q[5],
            sigma_x: cov[(0, 0)].max(0.0).sqrt(),
            sigma_y: cov[(1, 1)].max(0.0).sqrt(),
            rms: (cost / n as f64).sqrt(),
            pixels: n,
            iterations,
            converged,
        })
    }
}

/// The refinement's iteration (see [`crate::math::lsq`]).
///
/// * `λ` starts at 1e-4, falls ×0.3 to at least 1e-9 and rises ×10: the start
///   is the circle fit, close to the answer, so the steps are nearly
///   Gauss–Newton from the first; the gentler decrease (the Gaussian fit uses
///   ×0.1) is the tuning the refinement was validated with — the paper-1
///   accuracy tables are measured with it.
/// * Marquardt's scaling with an absolute floor of 1e-12 (the curvatures, in
///   grey levels², are far above it): a plateau hidden under the clip level
///   has no curvature and must still be damped.
/// * An iteration is one accepted step within at most 12 trials: twelve ×10
///   rises of `λ` without a step downhill mean the minimum to machine
///   precision.
/// * Trial points with an edge width outside (0.05, 20) px, a non-positive
///   radius or plateau, or a non-finite value are rejected (see
///   [`DiscModel`]'s `feasible`), not projected: the bounds are far from any
///   real disc, a trial there is a step too long.
/// * A trial is accepted when its cost is not higher, without a separate
///   finiteness test: a feasible point is finite, and so are its pixel sums.
const SCHEDULE: Schedule = Schedule {
    initial_lambda: 1e-4,
    increase: 10.0,
    decrease: 0.3,
    floor: LambdaFloor::Clamp(1e-9),
    damping: Damping::Additive { floor: 1e-12 },
    iteration: Iteration::UntilAccepted { max_trials: 12 },
    max_lambda: None,
    accept: Acceptance {
        finite_only: false,
        relative: 0.0,
        absolute: 0.0,
    },
    small_rejected_step: None,
};

/// The clipped-disc model `q = [cx, cy, R, σ, b, H, gx, gy]` over the fitter's pixels.
struct DiscModel<'a> {
    fitter: &'a DiscFitter,
    sat: f64,
    /// Whether the background's slopes are free.
    plane: bool,
    /// Convergence: centre step below this, px.
    tolerance: f64,
}

impl LeastSquares<P> for DiscModel<'_> {
    fn evaluate(&mut self, q: &Vec8) -> Option<Evaluated<P>> {
        let (cost, jtj, jtr) = self.fitter.normal(q, self.sat, self.plane);
        Some(Evaluated {
            cost,
            normals: Some(NormalEquations { jtj, jtr }),
        })
    }

    fn feasible(&self, t: &Vec8) -> bool {
        t[3] > 0.05 && t[3] < 20.0 && t[5] > 0.0 && t[2] > 0.0 && t.iter().all(|v| v.is_finite())
    }

    fn converged(&self, step: &Step<'_, P>) -> bool {
        step.delta[0].hypot(step.delta[1]) < self.tolerance
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptive::testutil::{Disc, DiscRng, render};
    use crate::image::Image;

    #[test]
    fn noise_free_disc_is_recovered_exactly() {
        for &(x, y, d) in &[
            (20.37, 19.81, 10.0),
            (18.9, 21.45, 8.0),
            (20.02, 20.5, 15.0),
        ] {
            let disc = Disc {
                x,
                y,
                diameter: d,
                edge_sigma: 0.7,
                plateau: 470.0 * 256.0,
            };
            let mut rng = DiscRng::new(3);
            let img: Image<u16> = render(40, 40, &[disc], 5120.0, 0.0, 65280, &mut rng);
            let mut f = DiscFitter::new();
            let init = Circle {
                center: Point::new(x + 0.1, y - 0.08),
                radius: d / 2.0 + 0.5,
            };
            let fit = f
                .fit(
                    &img.view(),
                    img.view().rect(),
                    |_, _| true,
                    init,
                    5120.0,
                    65280,
                    &DiscFitParams::default(),
                )
                .unwrap();
            let e = fit.center.distance(Point::new(x, y));
            // The model's σ absorbs the pixel integration (σ² ≈ σ_b² + 1/12): the
            // centre is exact to the approximation's residual asymmetry.
            assert!(e < 2e-4, "({x}, {y}, {d}): error {e}, {fit:?}");
            assert!(
                (fit.edge_sigma - (0.49f64 + 1.0 / 12.0).sqrt()).abs() < 0.05,
                "{fit:?}"
            );
        }
    }

    /// A disc on a steep background plane (2 DN/px, 8-bit-like levels): the
    /// BIC admits the plane and the centre is not pulled up the slope; with
    /// noise, the sandwich σ matches the scatter of the centres.
    #[test]
    fn a_background_slope_is_fitted_and_the_reported_sigma_is_the_scatter() {
        let truth = Point::new(20.3, 19.7);
        let disc = Disc {
            x: truth.x,
            y: truth.y,
            diameter: 12.0,
            edge_sigma: 0.7,
            plateau: 400.0,
        };
        let (mut errors, mut sigmas) = (Vec::new(), Vec::new());
        for seed in 0..40u64 {
            let mut rng = DiscRng::new(seed + 1);
            let noise = if seed == 0 { 0.0 } else { 3.0 };
            let flat: Image<u16> = render(40, 40, &[disc], 20.0, noise, 255, &mut rng);
            let img = Image::<u16>::from_fn(40, 40, |x, y| {
                let v = flat.view().get(x, y) as f64 + 2.0 * (x as f64 - 20.0) + 40.0;
                v.round().clamp(0.0, 255.0) as u16
            });
            let init = Circle {
                center: Point::new(truth.x + 0.2, truth.y - 0.1),
                radius: 6.3,
            };
            let fit = DiscFitter::new()
                .fit(
                    &img.view(),
                    img.view().rect(),
                    |_, _| true,
                    init,
                    60.0,
                    255,
                    &DiscFitParams::default(),
                )
                .unwrap();
            if seed == 0 {
                let e = fit.center.distance(truth);
                assert!(e < 0.01, "noise-free disc on a slope: error {e}, {fit:?}");
                continue;
            }
            errors.push(fit.center.x - truth.x);
            sigmas.push(fit.sigma_x);
        }
        let n = errors.len() as f64;
        let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        let sigma = (sigmas.iter().map(|s| s * s).sum::<f64>() / n).sqrt();
        // 39 samples: the ratio's own scatter is about 1/√(2·39) ≈ 0.11.
        assert!(
            (0.7..1.4).contains(&(rmse / sigma)),
            "RMSE {rmse}, reported σ {sigma}"
        );
    }

    /// Hot pixels on the edge ramp of a clipped disc (the single-pixel test
    /// cannot tell them from the ramp): with the residual rejection the
    /// centre stays within a few hundredths of the clean fit; without it, they
    /// pull it several times further.
    #[test]
    fn hot_pixels_on_the_edge_are_rejected() {
        let truth = Point::new(20.3, 19.7);
        let disc = Disc {
            x: truth.x,
            y: truth.y,
            diameter: 12.0,
            edge_sigma: 0.7,
            plateau: 500.0,
        };
        let mut rng = DiscRng::new(7);
        let mut img: Image<u16> = render(40, 40, &[disc], 10.0, 2.0, 255, &mut rng);
        // Three full-scale pixels on the ramp's outer half, all on the right.
        for (x, y) in [(27, 19), (26, 23), (26, 16)] {
            img.row_mut(y)[x] = 255;
        }
        let init = Circle {
            center: Point::new(truth.x + 0.1, truth.y),
            radius: 6.2,
        };
        let error = |share: f64| {
            let params = DiscFitParams {
                reject_share: share,
                ..DiscFitParams::default()
            };
            let fit = DiscFitter::new()
                .fit(
                    &img.view(),
                    img.view().rect(),
                    |_, _| true,
                    init,
                    10.0,
                    255,
                    &params,
                )
                .unwrap();
            fit.center.distance(truth)
        };
        let (robust, plain) = (error(0.2), error(0.0));
        assert!(robust < 0.02, "with rejection: error {robust:.4} px");
        assert!(
            plain > 3.0 * robust,
            "without rejection {plain:.4} px, with {robust:.4} px"
        );
    }
}
