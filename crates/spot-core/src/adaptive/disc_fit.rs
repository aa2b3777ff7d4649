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
//! m(x, y) = min(S, b + H·Φ((R − ‖(x, y) − c‖) / σ))
//! ```
//!
//! with centre `c`, radius `R`, edge width `σ` (the optical blur and the pixel
//! integration together, `σ² ≈ σ_b² + 1/12`), background `b`, plateau `H` and the
//! saturation level `S`. Only pixels owned by the spot and within an annulus
//! `|r − R| ≤ k·σ + 1` px carry information about the centre and are used.
//! This is the maximum-likelihood estimate under white Gaussian noise, so it
//! reaches the bound; a profile that is not exactly `Φ` but still radially
//! symmetric (diffraction rings, a different blur kernel) changes `R` and `σ`,
//! not the centre. The centre uncertainty is the fit covariance `s²(JᵀJ)⁻¹`.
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
        check::positive("disc_fit.max_shift", self.max_shift)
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

const Z_MAX: f64 = 8.0;
const TABLE_STEPS: f64 = 256.0;

/// The refinement with its tables and scratch buffers.
#[derive(Clone, Debug)]
pub struct DiscFitter {
    /// `(Φ(z), φ(z))` on the grid: one cache line per look-up.
    table: Vec<[f64; 2]>,
    pix: Vec<(f64, f64, f64)>,
}

impl Default for DiscFitter {
    fn default() -> Self {
        DiscFitter::new()
    }
}

type Vec6 = SVector<f64, 6>;
type Mat6 = SMatrix<f64, 6, 6>;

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

    /// Cost, `JᵀJ`, `Jᵀr` at `q = [cx, cy, R, σ, b, H]`.
    fn normal(&self, q: &Vec6, sat: f64) -> (f64, Mat6, Vec6) {
        // The 21 distinct entries of the symmetric JᵀJ, accumulated by hand.
        let mut acc = [0.0f64; 21];
        let mut jr = [0.0f64; 6];
        let mut cost = 0.0;
        let inv_s = 1.0 / q[3];
        for &(x, y, v) in &self.pix {
            let (dx, dy) = (x - q[0], y - q[1]);
            let r = (dx * dx + dy * dy).sqrt().max(1e-9);
            let z = (q[2] - r) * inv_s;
            let (cdf, pdf) = self.phi(z);
            let mu = q[4] + q[5] * cdf;
            if mu >= sat {
                // Clipped: the model is flat at S, no derivative.
                let e = v - sat;
                cost += e * e;
                continue;
            }
            let e = v - mu;
            cost += e * e;
            let g = q[5] * pdf * inv_s;
            let g_r = g / r;
            let j = [g_r * dx, g_r * dy, g, -g * z, 1.0, cdf];
            let mut k = 0;
            for a in 0..6 {
                jr[a] += j[a] * e;
                for b in a..6 {
                    acc[k] += j[a] * j[b];
                    k += 1;
                }
            }
        }
        let mut jtj = Mat6::zeros();
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                jtj[(a, b)] = acc[k];
                jtj[(b, a)] = acc[k];
                k += 1;
            }
        }
        (cost, jtj, Vec6::from_column_slice(&jr))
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
        let q = Vec6::new(
            init.center.x,
            init.center.y,
            r0.max(0.5),
            s0,
            background,
            h0,
        );
        let mut model = DiscModel {
            fitter: self,
            sat,
            tolerance: params.tolerance,
        };
        let fit = minimize(&mut model, q, &SCHEDULE, params.max_iterations)?;
        let (q, cost, jtj) = (fit.p, fit.cost, fit.normals.jtj);
        let (iterations, converged) = (fit.iterations, fit.converged);
        let n = self.pix.len();
        let s2 = cost / (n as f64 - 6.0).max(1.0);
        let cov = jtj.try_inverse()?;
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
            sigma_x: (cov[(0, 0)] * s2).max(0.0).sqrt(),
            sigma_y: (cov[(1, 1)] * s2).max(0.0).sqrt(),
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

/// The clipped-disc model `q = [cx, cy, R, σ, b, H]` over the fitter's pixels.
struct DiscModel<'a> {
    fitter: &'a DiscFitter,
    sat: f64,
    /// Convergence: centre step below this, px.
    tolerance: f64,
}

impl LeastSquares<6> for DiscModel<'_> {
    fn evaluate(&mut self, q: &Vec6) -> Option<Evaluated<6>> {
        let (cost, jtj, jtr) = self.fitter.normal(q, self.sat);
        Some(Evaluated {
            cost,
            normals: Some(NormalEquations { jtj, jtr }),
        })
    }

    fn feasible(&self, t: &Vec6) -> bool {
        t[3] > 0.05 && t[3] < 20.0 && t[5] > 0.0 && t[2] > 0.0 && t.iter().all(|v| v.is_finite())
    }

    fn converged(&self, step: &Step<'_, 6>) -> bool {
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
}
