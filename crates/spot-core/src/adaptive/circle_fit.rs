//! Robust circle fit of the sub-pixel edge points (paper 1 §3.3, eqs. 27–28),
//! and an ellipse fit for oblique targets.
//!
//! The paper's steps: (1) an ordinary least-squares circle as the start;
//! (2) the mean residual `Ē`; (3) reject points with `e > λ·Ē` (λ = 4/3);
//! (4) Gauss–Newton on the geometric distances from the start. Its eq. (27)
//! lacks the square: the objective is `Σ (‖p_j − c‖ − r)²` (NOTES item 8), the
//! sum of squared **geometric** distances; the printed algebraic form
//! `Σ (‖p_j − c‖² − r²)` is the Kåsa fit, which is biased towards small circles
//! on partial or noisy arcs, so we use it only as a start (or Taubin's, the
//! default start: nearly unbiased, as cheap).
//!
//! The geometric fit is Gauss–Newton with a Levenberg fallback (the damping is
//! raised only when a step would increase the cost), both through the crate's
//! one solver, [`crate::math::lsq`]. Its covariance
//! `s²·(JᵀJ)⁻¹`, `s² = Σe² / (n − 3)`, gives the per-axis centre uncertainty; it
//! assumes independent points, which edge points taken every 1/R pixel from an
//! up-sampled image are not — the pipeline corrects for that (see
//! [`super::pipeline`]).
//!
//! The ellipse fit is Halíř–Flusser's numerically stable form of Fitzgibbon's
//! direct least squares, refined by Levenberg–Marquardt on the Sampson distance
//! (the first-order geometric distance to the conic) — a documented alternative
//! to the full orthogonal-distance fit, with the same minimiser to first order in
//! the noise.

// Negated comparisons (`!(x > 0.0)`) are deliberate here: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::error::{Error, check};
use crate::geom::{Circle, Ellipse, Point};
use crate::math::lsq::{
    Acceptance, Damping, Evaluated, Iteration, LambdaFloor, LeastSquares, NormalEquations,
    Schedule, Step, minimize,
};
use nalgebra::{Matrix3, Vector3, Vector5};

/// The algebraic fit used as the start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AlgebraicFit {
    /// Kåsa (the printed eq. 27 without the square): biased on short arcs.
    Kasa,
    /// Taubin: nearly unbiased, the default start.
    Taubin,
}

/// Parameters of the circle-fit stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct CircleFitParams {
    /// Algebraic start (paper: "traditional least squares").
    pub algebraic: AlgebraicFit,
    /// Rejection weight λ: drop points with `|e| > λ · mean|e|` (paper §4: 4/3);
    /// `None` keeps every point.
    pub rejection_lambda: Option<f64>,
    /// How many rejection rounds (paper: one).
    pub rejection_rounds: usize,
    /// Run the geometric Gauss–Newton refinement (paper: yes).
    pub geometric: bool,
    /// Iteration limit of the geometric fit.
    pub max_iterations: usize,
    /// Convergence: stop when the step is below this many pixels.
    pub tolerance: f64,
    /// Fewest points for a fit (at least 3).
    pub min_points: usize,
}

impl Default for CircleFitParams {
    fn default() -> Self {
        CircleFitParams {
            algebraic: AlgebraicFit::Taubin,
            rejection_lambda: Some(4.0 / 3.0),
            rejection_rounds: 1,
            geometric: true,
            max_iterations: 50,
            tolerance: 1e-9,
            min_points: 8,
        }
    }
}

impl CircleFitParams {
    /// The printed procedure: Kåsa start, one λ = 4/3 rejection, Gauss–Newton.
    pub fn paper_exact() -> Self {
        CircleFitParams {
            algebraic: AlgebraicFit::Kasa,
            ..CircleFitParams::default()
        }
    }

    /// Plain least squares (Kåsa, no rejection, no refinement): the traditional
    /// Zernike baseline's fit.
    pub fn least_squares() -> Self {
        CircleFitParams {
            algebraic: AlgebraicFit::Kasa,
            rejection_lambda: None,
            rejection_rounds: 0,
            geometric: false,
            ..CircleFitParams::default()
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        if let Some(l) = self.rejection_lambda {
            check::in_range("circle.rejection_lambda", l, 1.0, 100.0)?;
        }
        check::int_in_range("circle.rejection_rounds", self.rejection_rounds, 0, 10)?;
        check::int_in_range("circle.max_iterations", self.max_iterations, 1, 10_000)?;
        check::positive("circle.tolerance", self.tolerance)?;
        check::int_in_range("circle.min_points", self.min_points, 3, 1 << 20)
    }
}

/// A fitted circle with its quality figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CircleFit {
    /// The circle (in the coordinates of the points).
    pub circle: Circle,
    /// RMS geometric residual of the points used.
    pub rms: f64,
    /// 1σ uncertainty of the centre's x from the fit covariance (independent points).
    pub sigma_x: f64,
    /// 1σ uncertainty of the centre's y.
    pub sigma_y: f64,
    /// 1σ uncertainty of the radius.
    pub sigma_r: f64,
    /// Points used in the final fit.
    pub used: usize,
    /// Points rejected as outliers.
    pub rejected: usize,
    /// Geometric iterations run.
    pub iterations: usize,
    /// Whether the geometric fit converged (true when it was not run).
    pub converged: bool,
}

fn mean(points: &[Point]) -> (f64, f64) {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.x, a.1 + p.y));
    (sx / n, sy / n)
}

/// Kåsa's algebraic fit (minimises `Σ (‖p − c‖² − r²)²`), on centred data.
pub fn fit_kasa(points: &[Point]) -> Option<Circle> {
    if points.len() < 3 {
        return None;
    }
    let (mx, my) = mean(points);
    let (mut sxx, mut syy, mut sxy, mut sxz, mut syz, mut sz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let (x, y) = (p.x - mx, p.y - my);
        let z = x * x + y * y;
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
        sxz += x * z;
        syz += y * z;
        sz += z;
    }
    let det = sxx * syy - sxy * sxy;
    if !(det.abs() > 1e-12 * (sxx * syy).max(1e-300)) {
        return None;
    }
    // Centre (a, b) solves [sxx sxy; sxy syy]·(a, b) = ½(sxz, syz).
    let a = 0.5 * (sxz * syy - syz * sxy) / det;
    let b = 0.5 * (syz * sxx - sxz * sxy) / det;
    let r2 = a * a + b * b + sz / points.len() as f64;
    let c = Circle {
        center: Point::new(a + mx, b + my),
        radius: r2.sqrt(),
    };
    (c.center.is_finite() && c.radius.is_finite() && c.radius > 0.0).then_some(c)
}

/// Taubin's algebraic fit (Chernov's Newton solution of the characteristic
/// polynomial), on centred data.
pub fn fit_taubin(points: &[Point]) -> Option<Circle> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = mean(points);
    let (mut mxx, mut myy, mut mxy, mut mxz, mut myz, mut mzz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let (x, y) = (p.x - mx, p.y - my);
        let z = x * x + y * y;
        mxx += x * x;
        myy += y * y;
        mxy += x * y;
        mxz += x * z;
        myz += y * z;
        mzz += z * z;
    }
    let (mxx, myy, mxy, mxz, myz, mzz) = (mxx / n, myy / n, mxy / n, mxz / n, myz / n, mzz / n);
    let mz = mxx + myy;
    let cov_xy = mxx * myy - mxy * mxy;
    let var_z = mzz - mz * mz;
    let a3 = 4.0 * mz;
    let a2 = -3.0 * mz * mz - mzz;
    let a1 = var_z * mz + 4.0 * cov_xy * mz - mxz * mxz - myz * myz;
    let a0 = mxz * (mxz * myy - myz * mxy) + myz * (myz * mxx - mxz * mxy) - var_z * cov_xy;
    let (a22, a33) = (a2 + a2, a3 + a3 + a3);
    let (mut x, mut y) = (0.0f64, a0);
    for _ in 0..99 {
        let dy = a1 + x * (a22 + a33 * x);
        let xn = x - y / dy;
        if xn == x || !xn.is_finite() {
            break;
        }
        let yn = a0 + xn * (a1 + xn * (a2 + xn * a3));
        if yn.abs() >= y.abs() {
            break;
        }
        x = xn;
        y = yn;
    }
    let det = x * x - x * mz + cov_xy;
    if !(det.abs() > 0.0) {
        return None;
    }
    let a = (mxz * (myy - x) - myz * mxy) / det / 2.0;
    let b = (myz * (mxx - x) - mxz * mxy) / det / 2.0;
    let c = Circle {
        center: Point::new(a + mx, b + my),
        radius: (a * a + b * b + mz).sqrt(),
    };
    (c.center.is_finite() && c.radius.is_finite() && c.radius > 0.0).then_some(c)
}

/// Sum of squared geometric residuals, and the normal equations `JᵀJ`, `Jᵀe`
/// (the six distinct entries of the symmetric `JᵀJ` accumulated by hand).
fn normal_equations(points: &[Point], c: &Circle) -> (f64, Matrix3<f64>, Vector3<f64>) {
    let (mut sxx, mut sxy, mut syy, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut ex, mut ey, mut e1) = (0.0, 0.0, 0.0);
    let mut cost = 0.0;
    for p in points {
        let (dx, dy) = (p.x - c.center.x, p.y - c.center.y);
        let d = (dx * dx + dy * dy).sqrt();
        let e = d - c.radius;
        cost += e * e;
        // J = (−dx/d, −dy/d, −1); at the centre itself the direction is undefined.
        let (jx, jy) = if d > 0.0 {
            (-dx / d, -dy / d)
        } else {
            (0.0, 0.0)
        };
        sxx += jx * jx;
        sxy += jx * jy;
        syy += jy * jy;
        sx += jx;
        sy += jy;
        ex += jx * e;
        ey += jy * e;
        e1 += e;
    }
    let n = points.len() as f64;
    let jtj = Matrix3::new(sxx, sxy, -sx, sxy, syy, -sy, -sx, -sy, n);
    (cost, jtj, Vector3::new(ex, ey, -e1))
}

/// The geometric fit's iteration (see [`crate::math::lsq`]).
///
/// * Gauss–Newton first (`λ = 0`): the start is an algebraic fit, already
///   close, and the geometric cost is nearly quadratic there. Damping is
///   raised only when a step fails — from 1e-6, then ×10 — and falls ×0.1
///   after each accepted step, back to 0 below 1e-12 (the Levenberg fallback
///   of the module docs).
/// * Multiplicative damping `A_kk·(1 + λ)`: the three curvatures (two centre
///   coordinates, the radius) are of the same order, the number of points.
/// * An iteration is one accepted step within at most 30 trials; none
///   accepted means the minimum to machine precision.
/// * A trial is accepted when its cost is finite and at most `1e-15`
///   (relative) plus `1e-300` above the current one, so that near an exact
///   fit (noise-free points, a cost at the rounding level) a step is not
///   rejected for rounding alone.
const GEOMETRIC: Schedule = Schedule {
    accept: Acceptance {
        finite_only: true,
        relative: 1e-15,
        absolute: 1e-300,
    },
    ..Schedule::GAUSS_NEWTON
};

/// The geometric circle model `p = [cx, cy, r]` over a set of points.
struct Geometric<'a> {
    points: &'a [Point],
    tolerance: f64,
}

fn circle_of(p: &Vector3<f64>) -> Circle {
    Circle {
        center: Point::new(p[0], p[1]),
        radius: p[2],
    }
}

impl LeastSquares<3> for Geometric<'_> {
    fn evaluate(&mut self, p: &Vector3<f64>) -> Option<Evaluated<3>> {
        let (cost, jtj, jte) = normal_equations(self.points, &circle_of(p));
        // `normal_equations` linearises the residual `model − data`.
        Some(Evaluated {
            cost,
            normals: Some(NormalEquations { jtj, jtr: -jte }),
        })
    }

    fn converged(&self, step: &Step<'_, 3>) -> bool {
        step.delta.norm() < self.tolerance
    }
}

/// Geometric fit minimising `Σ (‖p − c‖ − r)²` from `start`. Returns the
/// circle, the iterations run and whether the step fell below `tolerance`.
pub fn fit_geometric(
    points: &[Point],
    start: Circle,
    max_iterations: usize,
    tolerance: f64,
) -> Option<(Circle, usize, bool)> {
    if points.len() < 3 {
        return None;
    }
    let mut model = Geometric { points, tolerance };
    let p0 = Vector3::new(start.center.x, start.center.y, start.radius);
    let fit = minimize(&mut model, p0, &GEOMETRIC, max_iterations)?;
    Some((circle_of(&fit.p), fit.iterations, fit.converged))
}

/// The robust fitter of §3.3 with its scratch buffers.
#[derive(Clone, Debug, Default)]
pub struct RobustCircleFitter {
    kept: Vec<Point>,
    /// For each input point of the last fit, whether it was kept.
    pub keep: Vec<bool>,
}

impl RobustCircleFitter {
    /// A fitter with empty buffers.
    pub fn new() -> Self {
        RobustCircleFitter::default()
    }

    /// Fits a circle to `points`; `None` with fewer than `min_points` points or a
    /// degenerate configuration (all points on a line).
    pub fn fit(&mut self, points: &[Point], params: &CircleFitParams) -> Option<CircleFit> {
        self.keep.clear();
        self.keep.resize(points.len(), true);
        if points.len() < params.min_points.max(3) {
            return None;
        }
        let algebraic = |p: &[Point]| match params.algebraic {
            AlgebraicFit::Kasa => fit_kasa(p),
            AlgebraicFit::Taubin => fit_taubin(p),
        };
        let start = algebraic(points)?;
        let mut rejected = 0;
        if let Some(lambda) = params.rejection_lambda {
            for _ in 0..params.rejection_rounds {
                let (mut sum, mut n) = (0.0, 0usize);
                for (p, &k) in points.iter().zip(&self.keep) {
                    if k {
                        sum += (p.distance_sq(start.center).sqrt() - start.radius).abs();
                        n += 1;
                    }
                }
                let limit = lambda * sum / n.max(1) as f64;
                let mut changed = false;
                for (p, k) in points.iter().zip(self.keep.iter_mut()) {
                    if *k && (p.distance_sq(start.center).sqrt() - start.radius).abs() > limit {
                        *k = false;
                        rejected += 1;
                        changed = true;
                    }
                }
                if !changed {
                    break;
                }
            }
        }
        self.kept.clear();
        self.kept.extend(
            points
                .iter()
                .zip(&self.keep)
                .filter(|(_, k)| **k)
                .map(|(p, _)| *p),
        );
        if self.kept.len() < params.min_points.max(3) {
            return None;
        }
        let (circle, iterations, converged) = if params.geometric {
            fit_geometric(&self.kept, start, params.max_iterations, params.tolerance)?
        } else if params.rejection_lambda.is_some() && rejected > 0 {
            (algebraic(&self.kept)?, 0, true)
        } else {
            (start, 0, true)
        };
        let (cost, jtj, _) = normal_equations(&self.kept, &circle);
        let n = self.kept.len();
        let s2 = cost / (n as f64 - 3.0).max(1.0);
        let cov = jtj.try_inverse().map(|m| m * s2);
        let (sx, sy, sr) = match cov {
            Some(m) => (
                m[(0, 0)].max(0.0).sqrt(),
                m[(1, 1)].max(0.0).sqrt(),
                m[(2, 2)].max(0.0).sqrt(),
            ),
            None => (f64::INFINITY, f64::INFINITY, f64::INFINITY),
        };
        Some(CircleFit {
            circle,
            rms: (cost / n as f64).sqrt(),
            sigma_x: sx,
            sigma_y: sy,
            sigma_r: sr,
            used: n,
            rejected,
            iterations,
            converged,
        })
    }
}

/// A fitted ellipse with its quality figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipseFit {
    /// The ellipse.
    pub ellipse: Ellipse,
    /// RMS Sampson distance of the points.
    pub rms: f64,
    /// Whether the refinement converged.
    pub converged: bool,
}

/// Conic `A x² + B xy + C y² + D x + E y + F = 0` → geometric ellipse.
fn conic_to_ellipse(q: [f64; 6]) -> Option<Ellipse> {
    let [a, b, c, d, e, f] = q;
    let den = b * b - 4.0 * a * c;
    if !(den < 0.0) {
        return None;
    }
    let x0 = (2.0 * c * d - b * e) / den;
    let y0 = (2.0 * a * e - b * d) / den;
    let fc = a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + d * x0 + e * y0 + f;
    // Eigen-decomposition of the quadratic form [a h; h c], h = b/2: the
    // semi-axis along the eigenvector of λ is sqrt(−fc/λ).
    let h = 0.5 * b;
    let tr = a + c;
    let diff = ((a - c) * (a - c) + b * b).sqrt();
    let lams = [0.5 * (tr - diff), 0.5 * (tr + diff)];
    let s = [-fc / lams[0], -fc / lams[1]];
    if !(s[0] > 0.0 && s[1] > 0.0) {
        return None;
    }
    let (imaj, imin) = if s[0] >= s[1] { (0, 1) } else { (1, 0) };
    let lam = lams[imaj];
    let (v1, v2) = ((h, lam - a), (lam - c, h));
    let v = if v1.0.hypot(v1.1) >= v2.0.hypot(v2.1) {
        v1
    } else {
        v2
    };
    let angle = if v.0 == 0.0 && v.1 == 0.0 {
        if (lam - a).abs() <= (lam - c).abs() {
            0.0
        } else {
            std::f64::consts::FRAC_PI_2
        }
    } else {
        v.1.atan2(v.0)
    }
    .rem_euclid(std::f64::consts::PI);
    let el = Ellipse {
        center: Point::new(x0, y0),
        semi_major: s[imaj].sqrt(),
        semi_minor: s[imin].sqrt(),
        angle,
    };
    (el.center.is_finite() && el.semi_major.is_finite() && el.semi_minor > 0.0).then_some(el)
}

/// Halíř–Flusser direct least-squares ellipse fit (on centred, scaled data).
pub fn fit_ellipse_direct(points: &[Point]) -> Option<Ellipse> {
    if points.len() < 6 {
        return None;
    }
    let (mx, my) = mean(points);
    let scale = {
        let s: f64 = points
            .iter()
            .map(|p| (p.x - mx).hypot(p.y - my))
            .sum::<f64>()
            / points.len() as f64;
        if s > 0.0 { s } else { return None }
    };
    let mut s1 = Matrix3::<f64>::zeros();
    let mut s2 = Matrix3::<f64>::zeros();
    let mut s3 = Matrix3::<f64>::zeros();
    for p in points {
        let (x, y) = ((p.x - mx) / scale, (p.y - my) / scale);
        let d1 = Vector3::new(x * x, x * y, y * y);
        let d2 = Vector3::new(x, y, 1.0);
        s1 += d1 * d1.transpose();
        s2 += d1 * d2.transpose();
        s3 += d2 * d2.transpose();
    }
    let s3i = s3.try_inverse()?;
    let t = -(s3i * s2.transpose());
    let m = s1 + s2 * t;
    // Premultiply by C1⁻¹ = [[0, 0, ½], [0, −1, 0], [½, 0, 0]].
    let m = Matrix3::from_rows(&[
        (m.row(2) * 0.5).into_owned(),
        (-m.row(1)).into_owned(),
        (m.row(0) * 0.5).into_owned(),
    ]);
    let eig = m.eigenvalues().or_else(|| {
        // Fall back to the complex solver's real parts.
        let c = m.complex_eigenvalues();
        Some(Vector3::new(c[0].re, c[1].re, c[2].re))
    })?;
    let mut best: Option<Vector3<f64>> = None;
    for k in 0..3 {
        let lam = eig[k];
        let a = m - Matrix3::identity() * lam;
        // Null vector: the largest cross product of two rows.
        let rows = [
            a.row(0).transpose(),
            a.row(1).transpose(),
            a.row(2).transpose(),
        ];
        let cands = [
            rows[0].cross(&rows[1]),
            rows[0].cross(&rows[2]),
            rows[1].cross(&rows[2]),
        ];
        let v = cands.iter().max_by(|p, q| p.norm().total_cmp(&q.norm()))?;
        if v.norm() == 0.0 {
            continue;
        }
        let v = v / v.norm();
        if 4.0 * v[0] * v[2] - v[1] * v[1] > 0.0 {
            best = Some(v);
        }
    }
    let a1 = best?;
    let a2 = t * a1;
    // Undo the scaling: x = (X − mx)/s.
    let (a, b, c) = (
        a1[0] / (scale * scale),
        a1[1] / (scale * scale),
        a1[2] / (scale * scale),
    );
    let (d, e, f) = (a2[0] / scale, a2[1] / scale, a2[2]);
    // Undo the centring.
    let d2 = d - 2.0 * a * mx - b * my;
    let e2 = e - 2.0 * c * my - b * mx;
    let f2 = f + a * mx * mx + b * mx * my + c * my * my - d * mx - e * my;
    conic_to_ellipse([a, b, c, d2, e2, f2])
}

/// Sampson residual of `p` for the ellipse with parameters `[x0, y0, a, b, θ]`.
fn sampson(p: &Point, q: &[f64; 5]) -> f64 {
    let (s, c) = q[4].sin_cos();
    let (dx, dy) = (p.x - q[0], p.y - q[1]);
    let (u, v) = (dx * c + dy * s, -dx * s + dy * c);
    let (ia, ib) = (1.0 / (q[2] * q[2]), 1.0 / (q[3] * q[3]));
    let val = u * u * ia + v * v * ib - 1.0;
    let g = 2.0 * ((u * ia).powi(2) + (v * ib).powi(2)).sqrt();
    if g > 0.0 { val / g } else { val }
}

/// The ellipse refinement's iteration (see [`crate::math::lsq`]).
///
/// * `λ` starts at 1e-4, falls ×0.1 to at least 1e-12 and rises ×10; the
///   start is the direct fit, close to the answer.
/// * Multiplicative damping `A_kk·(1 + λ)`.
/// * An iteration is one accepted step within at most 20 trials; none
///   accepted means the minimum to machine precision.
/// * Semi-axes must stay positive (infeasible trials are rejected); a trial
///   is accepted when its cost is finite and not higher.
const SAMPSON: Schedule = Schedule {
    initial_lambda: 1e-4,
    increase: 10.0,
    decrease: 0.1,
    floor: LambdaFloor::Clamp(1e-12),
    damping: Damping::Multiplicative,
    iteration: Iteration::UntilAccepted { max_trials: 20 },
    max_lambda: None,
    accept: Acceptance::NOT_HIGHER,
    small_rejected_step: None,
};

/// The Sampson-distance ellipse model `q = [x0, y0, a, b, θ]`, with a
/// numerical Jacobian: five more residual passes per linearisation, so the
/// cost of a trial point is evaluated alone and the normal equations are
/// built only at accepted points.
struct SampsonModel<'a> {
    points: &'a [Point],
}

fn array5(q: &Vector5<f64>) -> [f64; 5] {
    [q[0], q[1], q[2], q[3], q[4]]
}

impl LeastSquares<5> for SampsonModel<'_> {
    fn evaluate(&mut self, q: &Vector5<f64>) -> Option<Evaluated<5>> {
        let q = array5(q);
        let cost = self
            .points
            .iter()
            .map(|p| sampson(p, &q).powi(2))
            .sum::<f64>();
        Some(Evaluated {
            cost,
            normals: None,
        })
    }

    fn normals(&mut self, q: &Vector5<f64>) -> Option<NormalEquations<5>> {
        let q = array5(q);
        let mut jtj = nalgebra::Matrix5::<f64>::zeros();
        let mut jte = Vector5::<f64>::zeros();
        for p in self.points {
            let r = sampson(p, &q);
            let mut j = Vector5::<f64>::zeros();
            for k in 0..5 {
                let h = 1e-6 * q[k].abs().max(1.0);
                let mut qh = q;
                qh[k] += h;
                j[k] = (sampson(p, &qh) - r) / h;
            }
            jtj += j * j.transpose();
            jte += j * r;
        }
        // `j` is the derivative of the residual itself, not of `data − model`.
        Some(NormalEquations { jtj, jtr: -jte })
    }

    fn feasible(&self, q: &Vector5<f64>) -> bool {
        q[2] > 0.0 && q[3] > 0.0
    }

    fn converged(&self, step: &Step<'_, 5>) -> bool {
        step.delta.norm() < 1e-10
    }
}

/// Direct fit refined by Levenberg–Marquardt on the Sampson distance.
pub fn fit_ellipse(points: &[Point], max_iterations: usize) -> Option<EllipseFit> {
    let e0 = fit_ellipse_direct(points)?;
    let q0 = Vector5::new(
        e0.center.x,
        e0.center.y,
        e0.semi_major,
        e0.semi_minor,
        e0.angle,
    );
    let fit = minimize(&mut SampsonModel { points }, q0, &SAMPSON, max_iterations)?;
    let (q, c0, converged) = (array5(&fit.p), fit.cost, fit.converged);
    // Canonical form: semi_major ≥ semi_minor, angle in [0, π).
    let (mut a, mut b, mut th) = (q[2].abs(), q[3].abs(), q[4]);
    if b > a {
        std::mem::swap(&mut a, &mut b);
        th += std::f64::consts::FRAC_PI_2;
    }
    th = th.rem_euclid(std::f64::consts::PI);
    Some(EllipseFit {
        ellipse: Ellipse {
            center: Point::new(q[0], q[1]),
            semi_major: a,
            semi_minor: b,
            angle: th,
        },
        rms: (c0 / points.len() as f64).sqrt(),
        converged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny deterministic normal generator for tests.
    fn normals(seed: u64, n: usize) -> Vec<f64> {
        let mut s = seed;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos())
            .collect()
    }

    fn arc(
        cx: f64,
        cy: f64,
        r: f64,
        a0: f64,
        a1: f64,
        n: usize,
        noise: &[f64],
        s: f64,
    ) -> Vec<Point> {
        (0..n)
            .map(|i| {
                let t = a0 + (a1 - a0) * i as f64 / (n - 1) as f64;
                let rr = r + s * noise[i % noise.len()];
                Point::new(cx + rr * t.cos(), cy + rr * t.sin())
            })
            .collect()
    }

    #[test]
    fn exact_circle_every_fit() {
        let pts = arc(12.3, -4.7, 7.25, 0.0, 6.0, 40, &[0.0], 0.0);
        for c in [fit_kasa(&pts).unwrap(), fit_taubin(&pts).unwrap()] {
            assert!((c.center.x - 12.3).abs() < 1e-9 && (c.center.y + 4.7).abs() < 1e-9);
            assert!((c.radius - 7.25).abs() < 1e-9);
        }
        let mut f = RobustCircleFitter::new();
        let fit = f.fit(&pts, &CircleFitParams::default()).unwrap();
        assert!((fit.circle.center.x - 12.3).abs() < 1e-9);
        assert!(fit.rms < 1e-9 && fit.converged);
    }

    #[test]
    fn noisy_partial_arc_geometric_beats_kasa() {
        // A 90° arc with noise 0.1: Kåsa shrinks the circle, the geometric fit does not.
        let trials = 400;
        let (mut kasa, mut geo) = (Vec::new(), Vec::new());
        for t in 0..trials {
            let nz = normals(1000 + t, 60);
            let pts = arc(
                0.0,
                0.0,
                10.0,
                0.3,
                0.3 + std::f64::consts::FRAC_PI_2,
                60,
                &nz,
                0.1,
            );
            kasa.push(fit_kasa(&pts).unwrap().radius - 10.0);
            let (g, _, conv) = fit_geometric(&pts, fit_taubin(&pts).unwrap(), 50, 1e-12).unwrap();
            assert!(conv);
            geo.push(g.radius - 10.0);
        }
        let ms = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
            (m, sd / (v.len() as f64).sqrt())
        };
        let ((bk, sk), (bg, sg)) = (ms(&kasa), ms(&geo));
        assert!(bk < -4.0 * sk, "Kåsa radius bias {bk} ± {sk}");
        assert!(bg.abs() < 3.0 * sg, "geometric radius bias {bg} ± {sg}");
    }

    #[test]
    fn outliers_are_rejected() {
        let nz = normals(7, 100);
        let mut pts = arc(
            50.0,
            40.0,
            9.0,
            0.0,
            2.0 * std::f64::consts::PI,
            100,
            &nz,
            0.02,
        );
        // Eight gross outliers on one side (a neighbour's edge, a burr).
        for i in 0..8 {
            pts.push(Point::new(61.0 + 0.2 * i as f64, 40.0 + 0.5 * i as f64));
        }
        let plain = fit_kasa(&pts).unwrap();
        let mut f = RobustCircleFitter::new();
        let fit = f.fit(&pts, &CircleFitParams::default()).unwrap();
        let err = fit.circle.center.distance(Point::new(50.0, 40.0));
        assert!(err < 0.01, "robust centre error {err}");
        assert!(plain.center.distance(Point::new(50.0, 40.0)) > 0.1);
        assert!(f.keep[100..].iter().all(|k| !k), "outliers kept");
        assert!(fit.sigma_x > 0.0 && fit.sigma_x < 0.01);
    }

    #[test]
    fn covariance_matches_scatter() {
        // Independent noise: the covariance sigma must match the empirical std.
        let trials = 300;
        let mut xs = Vec::new();
        let mut sig = 0.0;
        let params = CircleFitParams {
            rejection_lambda: None,
            ..CircleFitParams::default()
        };
        let mut f = RobustCircleFitter::new();
        for t in 0..trials {
            let nz = normals(50 + t, 80);
            let pts = arc(
                3.0,
                3.0,
                6.0,
                0.0,
                2.0 * std::f64::consts::PI * 79.0 / 80.0,
                80,
                &nz,
                0.1,
            );
            let fit = f.fit(&pts, &params).unwrap();
            xs.push(fit.circle.center.x - 3.0);
            sig += fit.sigma_x;
        }
        let m = xs.iter().sum::<f64>() / trials as f64;
        let sd = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (trials as f64 - 1.0)).sqrt();
        let sig = sig / trials as f64;
        // Expected 0.1·sqrt(2/80) = 0.0158.
        assert!(
            (sd / sig - 1.0).abs() < 0.15,
            "empirical {sd} vs covariance {sig}"
        );
    }

    #[test]
    fn ellipse_recovered() {
        let (cx, cy, a, b, th) = (20.0, 15.0, 8.0, 5.0, 0.6f64);
        let nz = normals(3, 90);
        let pts: Vec<Point> = (0..90)
            .map(|i| {
                let t = i as f64 / 90.0 * 2.0 * std::f64::consts::PI;
                let (u, v) = (a * t.cos(), b * t.sin());
                let (s, c) = th.sin_cos();
                let e = 0.01 * nz[i];
                Point::new(cx + u * c - v * s + e, cy + u * s + v * c - e)
            })
            .collect();
        let d = fit_ellipse_direct(&pts).unwrap();
        assert!(
            (d.center.x - cx).abs() < 0.02 && (d.center.y - cy).abs() < 0.02,
            "{d:?}"
        );
        let f = fit_ellipse(&pts, 50).unwrap();
        let e = f.ellipse;
        assert!(
            (e.center.x - cx).abs() < 0.005 && (e.center.y - cy).abs() < 0.005,
            "{e:?}"
        );
        assert!(
            (e.semi_major - a).abs() < 0.01 && (e.semi_minor - b).abs() < 0.01,
            "{e:?}"
        );
        assert!((e.angle - th).abs() < 0.01, "{e:?}");
        // Degenerate input.
        assert!(fit_ellipse_direct(&pts[..4]).is_none());
        let line: Vec<Point> = (0..10)
            .map(|i| Point::new(i as f64, 2.0 * i as f64))
            .collect();
        assert!(fit_kasa(&line).is_none() || fit_kasa(&line).unwrap().radius > 1e6);
    }
}
