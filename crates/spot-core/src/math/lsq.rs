//! The damped least-squares solver (Levenberg–Marquardt) behind every
//! iterative fit of the crate: the Gaussian fit
//! ([`crate::baselines::gauss`]), the disc-profile refinement
//! ([`crate::adaptive::disc_fit`]), the geometric circle fit and the Sampson
//! ellipse fit ([`crate::adaptive::circle_fit`]).
//!
//! # The iteration
//!
//! From the current point `p` with cost `C = Σ w·r²` (`r = data − model`) and
//! normal equations `JᵀWJ`, `JᵀW r`, one **trial**
//!
//! 1. damps the diagonal of `JᵀWJ` by `λ` ([`Damping`]),
//! 2. solves `(JᵀWJ + damping)·δ = JᵀW r` by Cholesky (a failed factorisation
//!    is a failed trial),
//! 3. moves to `p + δ`, projected by the model ([`LeastSquares::project`]),
//! 4. evaluates the model there; the trial is **accepted** when the point is
//!    feasible and the cost did not rise ([`Acceptance`]), and then `λ` falls
//!    ([`Schedule::decrease`], [`LambdaFloor`]); otherwise `λ` rises
//!    ([`Schedule::increase`]) and the next trial starts from the same `p`.
//!
//! The fit **converges** when an accepted step passes the model's test
//! ([`LeastSquares::converged`]), or when no step downhill is left
//! ([`Iteration::UntilAccepted`]: every trial of an iteration failed;
//! [`Schedule::small_rejected_step`]: a rejected step was already below the
//! tolerance). It stops unconverged after `max_iterations` or when `λ`
//! exceeds [`Schedule::max_lambda`].
//!
//! # Why a schedule
//!
//! The fits were tuned and validated separately, and their accuracy figures
//! (the Cramér–Rao comparisons, the paper tables) are pinned bit for bit. The
//! solver is one, the numbers each fit uses — start and steps of `λ`, the form
//! of the damping, what counts as an iteration, how a step is accepted — are
//! its [`Schedule`], a named constant next to the fit with the reason for each
//! value. The model supplies what only it knows: the cost and normal
//! equations, its feasible region and its convergence test.

use nalgebra::{SMatrix, SVector};

/// A parameter vector.
pub type Vector<const N: usize> = SVector<f64, N>;
/// An `N × N` matrix.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;

/// The normal equations of the linearised model at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalEquations<const N: usize> {
    /// `JᵀWJ` (symmetric).
    pub jtj: Matrix<N>,
    /// `JᵀW r` with `r = data − model`, so that `δ` solving
    /// `JᵀWJ·δ = JᵀW r` is the Gauss–Newton step.
    pub jtr: Vector<N>,
}

/// A model evaluated at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluated<const N: usize> {
    /// The cost `Σ w·r²`.
    pub cost: f64,
    /// The normal equations at the same point, when the model builds them in
    /// the same pass as the cost. `None` for a model whose Jacobian costs much
    /// more than its residuals (numerical differences): the solver then asks
    /// [`LeastSquares::normals`] only for points it accepts.
    pub normals: Option<NormalEquations<N>>,
}

/// One step of the solver, for the model's convergence test.
#[derive(Clone, Copy, Debug)]
pub struct Step<'a, const N: usize> {
    /// The solved step `δ`.
    pub delta: &'a Vector<N>,
    /// The point it starts from.
    pub from: &'a Vector<N>,
    /// The trial point, `from + δ` projected by the model.
    pub to: &'a Vector<N>,
}

/// What the solver needs of a model.
pub trait LeastSquares<const N: usize> {
    /// The cost at `p` (and the normal equations when they come from the same
    /// pass, see [`Evaluated::normals`]); `None` when `p` is outside the
    /// model's domain (a trial there is rejected; at the start, the fit fails).
    fn evaluate(&mut self, p: &Vector<N>) -> Option<Evaluated<N>>;

    /// The normal equations at `p`, asked when [`LeastSquares::evaluate`] gave
    /// none. The default evaluates again.
    fn normals(&mut self, p: &Vector<N>) -> Option<NormalEquations<N>> {
        self.evaluate(p).and_then(|e| e.normals)
    }

    /// Maps a trial point onto the feasible set (a box, say) before it is
    /// evaluated; also applied to the start. Default: unchanged.
    fn project(&self, p: Vector<N>) -> Vector<N> {
        p
    }

    /// Whether a (projected) trial point may be evaluated at all; an infeasible
    /// one is rejected like a step uphill. Not asked of the start. Default: all
    /// points are.
    fn feasible(&self, _p: &Vector<N>) -> bool {
        true
    }

    /// Whether `step` is small enough to stop: tested on accepted steps, and
    /// on rejected ones under [`Schedule::small_rejected_step`].
    fn converged(&self, step: &Step<'_, N>) -> bool;
}

/// How `λ` enters the damped normal matrix `A = JᵀWJ + damping`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// `A_kk += λ·max(JᵀWJ_kk, floor)`: Marquardt's scaling (each parameter
    /// damped relative to its own curvature), with an absolute floor so that
    /// a parameter without curvature is damped too.
    Additive {
        /// Smallest diagonal entry the damping scales with.
        floor: f64,
    },
    /// `A_kk += λ·max(JᵀWJ_kk, floor·max_j JᵀWJ_jj) + tiny`: Marquardt's
    /// scaling with the floor relative to the largest curvature, so it does
    /// not depend on the units of the data; `tiny` keeps an all-zero diagonal
    /// from a zero pivot.
    AdditiveRelative {
        /// The floor as a fraction of the largest diagonal entry.
        floor: f64,
        /// Added to every diagonal entry.
        tiny: f64,
    },
    /// `A_kk *= 1 + λ`: the classic form; at `λ = 0` the undamped
    /// Gauss–Newton step.
    Multiplicative,
}

impl Damping {
    fn apply<const N: usize>(&self, jtj: &Matrix<N>, lambda: f64) -> Matrix<N> {
        let mut a = *jtj;
        match *self {
            Damping::Additive { floor } => {
                for k in 0..N {
                    a[(k, k)] += lambda * jtj[(k, k)].max(floor);
                }
            }
            Damping::AdditiveRelative { floor, tiny } => {
                let dmax = (0..N).map(|k| jtj[(k, k)]).fold(0.0f64, f64::max);
                for k in 0..N {
                    a[(k, k)] += lambda * jtj[(k, k)].max(floor * dmax) + tiny;
                }
            }
            Damping::Multiplicative => {
                for k in 0..N {
                    a[(k, k)] *= 1.0 + lambda;
                }
            }
        }
        a
    }
}

/// Where `λ` stops when it falls.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LambdaFloor {
    /// `λ` never falls below this value.
    Clamp(f64),
    /// Below `threshold`, `λ` becomes 0 (undamped Gauss–Newton); a failed
    /// trial at `λ = 0` restarts the damping at `restart` (the factor
    /// [`Schedule::increase`] cannot raise 0).
    ZeroBelow {
        /// `λ` below this becomes 0.
        threshold: f64,
        /// `λ` after a failed trial at 0.
        restart: f64,
    },
}

/// What the iteration count (and its limit) counts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Iteration {
    /// Every trial, a rejected one or a failed factorisation included; a
    /// rejected trial does not end the fit.
    EachTrial,
    /// One accepted step, taken within at most `max_trials` trials; when
    /// they all fail, no step downhill is left at any damping tried and the
    /// fit ends as converged (a minimum to machine precision).
    UntilAccepted {
        /// Trials per iteration.
        max_trials: usize,
    },
}

/// When a trial's cost counts as not higher than the current one:
/// `cost ≤ current·(1 + relative) + absolute`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Acceptance {
    /// Reject a trial whose cost is infinite or NaN.
    pub finite_only: bool,
    /// Relative slack on the current cost.
    pub relative: f64,
    /// Absolute slack on the current cost.
    pub absolute: f64,
}

impl Acceptance {
    /// Accept when the cost is finite and not higher.
    pub const NOT_HIGHER: Acceptance = Acceptance {
        finite_only: true,
        relative: 0.0,
        absolute: 0.0,
    };

    fn accepts(&self, cost: f64, current: f64) -> bool {
        (!self.finite_only || cost.is_finite())
            && cost <= current * (1.0 + self.relative) + self.absolute
    }
}

/// The numbers of one fit's iteration (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedule {
    /// `λ` at the start.
    pub initial_lambda: f64,
    /// Factor on `λ` after a failed trial.
    pub increase: f64,
    /// Factor on `λ` after an accepted one.
    pub decrease: f64,
    /// Where `λ` stops falling.
    pub floor: LambdaFloor,
    /// How `λ` damps the normal matrix.
    pub damping: Damping,
    /// What an iteration is.
    pub iteration: Iteration,
    /// Give up (not converged) when `λ` rises above this; `None`: never.
    pub max_lambda: Option<f64>,
    /// Which trial costs are accepted.
    pub accept: Acceptance,
    /// When set, a rejected step that already passes the convergence test,
    /// taken at `λ` at most this value, ends the fit as converged: the step
    /// was small and nearly undamped, so the cost cannot fall further beyond
    /// rounding.
    pub small_rejected_step: Option<f64>,
}

impl Schedule {
    /// Marquardt's scaling (damp each parameter relative to its own curvature,
    /// floored at `1e-12` of the largest so a parameter without curvature cannot
    /// make the damped matrix singular), λ from `1e-3` down ×0.1 to `1e-12` and up
    /// ×10 to a cap of `1e16`, every trial an iteration, and a rejected step below
    /// the model's tolerance at `λ ≤ 1e-2` taken as the minimum. The textbook
    /// schedule; the Gaussian fits use it.
    pub const MARQUARDT: Schedule = Schedule {
        initial_lambda: 1e-3,
        increase: 10.0,
        decrease: 0.1,
        floor: LambdaFloor::Clamp(1e-12),
        damping: Damping::AdditiveRelative {
            floor: 1e-12,
            tiny: 1e-300,
        },
        iteration: Iteration::EachTrial,
        max_lambda: Some(1e16),
        accept: Acceptance::NOT_HIGHER,
        small_rejected_step: Some(1e-2),
    };

    /// Gauss–Newton first (λ = 0), damped only after a failed trial — from 1e-6,
    /// then ×10 — and back ×0.1 to 0 below 1e-12; multiplicative damping
    /// `A_kk·(1 + λ)`; an iteration is one accepted step within at most 30
    /// trials. For a start that is already close (the geometric circle fit).
    pub const GAUSS_NEWTON: Schedule = Schedule {
        initial_lambda: 0.0,
        increase: 10.0,
        decrease: 0.1,
        floor: LambdaFloor::ZeroBelow {
            threshold: 1e-12,
            restart: 1e-6,
        },
        damping: Damping::Multiplicative,
        iteration: Iteration::UntilAccepted { max_trials: 30 },
        max_lambda: None,
        accept: Acceptance::NOT_HIGHER,
        small_rejected_step: None,
    };

    fn raised(&self, lambda: f64) -> f64 {
        match self.floor {
            LambdaFloor::ZeroBelow { restart, .. } if lambda == 0.0 => restart,
            _ => lambda * self.increase,
        }
    }

    fn lowered(&self, lambda: f64) -> f64 {
        let l = lambda * self.decrease;
        match self.floor {
            LambdaFloor::Clamp(min) => l.max(min),
            LambdaFloor::ZeroBelow { threshold, .. } => {
                if l < threshold {
                    0.0
                } else {
                    l
                }
            }
        }
    }

    fn too_damped(&self, lambda: f64) -> bool {
        self.max_lambda.is_some_and(|m| lambda > m)
    }
}

/// The end point of a fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solution<const N: usize> {
    /// The parameters.
    pub p: Vector<N>,
    /// The cost there.
    pub cost: f64,
    /// The normal equations there (their inverse is the covariance up to the
    /// residual scale).
    pub normals: NormalEquations<N>,
    /// Iterations run, as [`Schedule::iteration`] counts them.
    pub iterations: usize,
    /// Whether the fit converged (see the [module docs](self)).
    pub converged: bool,
}

/// The outcome of one trial.
enum Trial<const N: usize> {
    /// The damped matrix was not positive definite.
    Singular,
    /// Infeasible, outside the domain or uphill; `small`: the step passed the
    /// convergence test.
    Rejected { small: bool },
    /// Accepted: the new point.
    Accepted {
        p: Vector<N>,
        cost: f64,
        normals: NormalEquations<N>,
        small: bool,
    },
}

fn trial<const N: usize, M: LeastSquares<N>>(
    model: &mut M,
    schedule: &Schedule,
    p: &Vector<N>,
    cost: f64,
    normals: &NormalEquations<N>,
    lambda: f64,
) -> Trial<N> {
    let a = schedule.damping.apply(&normals.jtj, lambda);
    let Some(delta) = a.cholesky().map(|c| c.solve(&normals.jtr)) else {
        return Trial::Singular;
    };
    let to = model.project(p + delta);
    let small = model.converged(&Step {
        delta: &delta,
        from: p,
        to: &to,
    });
    if !model.feasible(&to) {
        return Trial::Rejected { small };
    }
    match model.evaluate(&to) {
        Some(e) if schedule.accept.accepts(e.cost, cost) => {
            match e.normals.or_else(|| model.normals(&to)) {
                Some(normals) => Trial::Accepted {
                    p: to,
                    cost: e.cost,
                    normals,
                    small,
                },
                None => Trial::Rejected { small },
            }
        }
        _ => Trial::Rejected { small },
    }
}

/// Minimises `model` from `start` (projected) with `schedule`, running at most
/// `max_iterations` iterations. `None` when the start is outside the model's
/// domain.
pub fn minimize<const N: usize, M: LeastSquares<N>>(
    model: &mut M,
    start: Vector<N>,
    schedule: &Schedule,
    max_iterations: usize,
) -> Option<Solution<N>> {
    let mut p = model.project(start);
    let first = model.evaluate(&p)?;
    let mut cost = first.cost;
    let mut normals = match first.normals {
        Some(n) => n,
        None => model.normals(&p)?,
    };
    let mut lambda = schedule.initial_lambda;
    let mut iterations = 0;
    let mut converged = false;
    'fit: while iterations < max_iterations {
        iterations += 1;
        let mut trials = 0;
        loop {
            trials += 1;
            match trial(model, schedule, &p, cost, &normals, lambda) {
                Trial::Accepted {
                    p: to,
                    cost: c,
                    normals: n,
                    small,
                } => {
                    p = to;
                    cost = c;
                    normals = n;
                    lambda = schedule.lowered(lambda);
                    if small {
                        converged = true;
                        break 'fit;
                    }
                    continue 'fit;
                }
                Trial::Rejected { small }
                    if small && schedule.small_rejected_step.is_some_and(|l| lambda <= l) =>
                {
                    converged = true;
                    break 'fit;
                }
                Trial::Rejected { .. } | Trial::Singular => {
                    lambda = schedule.raised(lambda);
                    if schedule.too_damped(lambda) {
                        break 'fit;
                    }
                }
            }
            match schedule.iteration {
                Iteration::EachTrial => continue 'fit,
                Iteration::UntilAccepted { max_trials } if trials >= max_trials => {
                    converged = true;
                    break 'fit;
                }
                Iteration::UntilAccepted { .. } => {}
            }
        }
    }
    Some(Solution {
        p,
        cost,
        normals,
        iterations,
        converged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAUSS_NEWTON: Schedule = Schedule::GAUSS_NEWTON;

    const MARQUARDT: Schedule = Schedule::MARQUARDT;

    /// Least squares of `y_i ≈ f(x_i, p)` with the analytic gradient `∂f/∂p`.
    struct Curve<F: Fn(f64, &Vector<3>) -> (f64, Vector<3>)> {
        xs: Vec<f64>,
        ys: Vec<f64>,
        f: F,
        tol: f64,
        /// Parameter 0 must stay above this (a feasibility bound).
        min_p0: f64,
        /// Parameter 0 is projected to at most this.
        max_p0: f64,
        /// Build the normal equations only when asked (counted).
        lazy: bool,
        normals_calls: usize,
    }

    impl<F: Fn(f64, &Vector<3>) -> (f64, Vector<3>)> Curve<F> {
        fn new(xs: Vec<f64>, p: &Vector<3>, f: F) -> Self {
            let ys = xs.iter().map(|&x| f(x, p).0).collect();
            Curve {
                xs,
                ys,
                f,
                tol: 1e-12,
                min_p0: f64::NEG_INFINITY,
                max_p0: f64::INFINITY,
                lazy: false,
                normals_calls: 0,
            }
        }

        fn pass(&self, p: &Vector<3>) -> (f64, NormalEquations<3>) {
            let mut ne = NormalEquations {
                jtj: Matrix::<3>::zeros(),
                jtr: Vector::<3>::zeros(),
            };
            let mut cost = 0.0;
            for (&x, &y) in self.xs.iter().zip(&self.ys) {
                let (v, g) = (self.f)(x, p);
                let r = y - v;
                cost += r * r;
                ne.jtj += g * g.transpose();
                ne.jtr += g * r;
            }
            (cost, ne)
        }
    }

    impl<F: Fn(f64, &Vector<3>) -> (f64, Vector<3>)> LeastSquares<3> for Curve<F> {
        fn evaluate(&mut self, p: &Vector<3>) -> Option<Evaluated<3>> {
            let (cost, ne) = self.pass(p);
            Some(Evaluated {
                cost,
                normals: (!self.lazy).then_some(ne),
            })
        }
        fn normals(&mut self, p: &Vector<3>) -> Option<NormalEquations<3>> {
            self.normals_calls += 1;
            Some(self.pass(p).1)
        }
        fn project(&self, mut p: Vector<3>) -> Vector<3> {
            p[0] = p[0].min(self.max_p0);
            p
        }
        fn feasible(&self, p: &Vector<3>) -> bool {
            p[0] > self.min_p0
        }
        fn converged(&self, step: &Step<'_, 3>) -> bool {
            step.delta.norm() < self.tol
        }
    }

    fn quadratic(x: f64, p: &Vector<3>) -> (f64, Vector<3>) {
        (
            p[0] + p[1] * x + p[2] * x * x,
            Vector::<3>::new(1.0, x, x * x),
        )
    }

    fn decay(x: f64, p: &Vector<3>) -> (f64, Vector<3>) {
        let e = (-p[1] * x).exp();
        (p[0] * e + p[2], Vector::<3>::new(e, -p[0] * x * e, 1.0))
    }

    fn grid(n: usize, step: f64) -> Vec<f64> {
        (0..n).map(|i| i as f64 * step).collect()
    }

    #[test]
    fn linear_model_is_solved_exactly() {
        let truth = Vector::<3>::new(1.5, -0.25, 0.03);
        let mut m = Curve::new(grid(21, 1.0), &truth, quadratic);
        // Gauss–Newton: the first step solves the (exact) normal equations.
        let s = minimize(&mut m, Vector::<3>::new(10.0, 3.0, -1.0), &GAUSS_NEWTON, 50).unwrap();
        assert!((s.p - truth).norm() < 1e-10, "{:?}", s.p);
        assert!(s.cost < 1e-20 && s.converged);
        assert!(s.iterations <= 3, "{} iterations", s.iterations);
        // With noise on the data the minimum is the normal equations' solution.
        for (k, y) in m.ys.iter_mut().enumerate() {
            *y += 0.1 * ((k * 7919 % 13) as f64 - 6.0);
        }
        let (_, ne) = m.pass(&Vector::<3>::zeros());
        let direct = ne.jtj.cholesky().unwrap().solve(&ne.jtr);
        let s = minimize(&mut m, Vector::<3>::zeros(), &MARQUARDT, 100).unwrap();
        assert!(s.converged);
        assert!(
            (s.p - direct).norm() < 1e-9 * direct.norm(),
            "{:?} vs {direct:?}",
            s.p
        );
    }

    #[test]
    fn nonlinear_curve_fit_has_the_known_answer() {
        let truth = Vector::<3>::new(5.0, 0.3, 1.0);
        for schedule in [&GAUSS_NEWTON, &MARQUARDT] {
            let mut m = Curve::new(grid(40, 0.5), &truth, decay);
            let s = minimize(&mut m, Vector::<3>::new(1.0, 1.0, 0.0), schedule, 200).unwrap();
            assert!(s.converged, "{schedule:?}");
            assert!((s.p - truth).norm() < 1e-8, "{:?}", s.p);
            assert!(s.iterations > 2 && s.iterations < 100, "{}", s.iterations);
        }
        // Too few iterations: a point on the way, not converged.
        let mut m = Curve::new(grid(40, 0.5), &truth, decay);
        let s = minimize(&mut m, Vector::<3>::new(1.0, 1.0, 0.0), &MARQUARDT, 2).unwrap();
        assert_eq!(s.iterations, 2);
        assert!(!s.converged);
    }

    #[test]
    fn lazy_normals_are_built_at_the_start_and_accepted_points_only() {
        let truth = Vector::<3>::new(5.0, 0.3, 1.0);
        let mut eager = Curve::new(grid(40, 0.5), &truth, decay);
        let mut lazy = Curve::new(grid(40, 0.5), &truth, decay);
        lazy.lazy = true;
        let start = Vector::<3>::new(1.0, 1.0, 0.0);
        let a = minimize(&mut eager, start, &GAUSS_NEWTON, 200).unwrap();
        let b = minimize(&mut lazy, start, &GAUSS_NEWTON, 200).unwrap();
        assert_eq!(a, b);
        assert_eq!(eager.normals_calls, 0);
        // One per accepted step plus the start; the last iteration may end
        // on rejected trials.
        assert!(lazy.normals_calls >= 2 && lazy.normals_calls <= b.iterations + 1);
    }

    #[test]
    fn start_outside_the_domain_fails() {
        struct Nowhere;
        impl LeastSquares<3> for Nowhere {
            fn evaluate(&mut self, _: &Vector<3>) -> Option<Evaluated<3>> {
                None
            }
            fn converged(&self, _: &Step<'_, 3>) -> bool {
                true
            }
        }
        assert!(minimize(&mut Nowhere, Vector::<3>::zeros(), &MARQUARDT, 10).is_none());
    }

    #[test]
    fn singular_normal_matrix() {
        // Parameter 2 does not enter the model: a zero row and column.
        let flat = |x: f64, p: &Vector<3>| {
            let (v, g) = quadratic(x, &Vector::<3>::new(p[0], p[1], 0.0));
            (v, Vector::<3>::new(g[0], g[1], 0.0))
        };
        let truth = Vector::<3>::new(2.0, 0.5, 0.0);
        let start = Vector::<3>::new(0.0, 0.0, 7.0);
        // Marquardt's floor damps the free parameter: the others are found,
        // it stays where it started.
        let mut m = Curve::new(grid(10, 1.0), &truth, flat);
        let s = minimize(&mut m, start, &MARQUARDT, 100).unwrap();
        assert!(s.converged);
        assert!((s.p[0] - 2.0).abs() < 1e-9 && (s.p[1] - 0.5).abs() < 1e-9);
        assert_eq!(s.p[2], 7.0);
        // Multiplicative damping leaves the zero pivot: every factorisation
        // fails, the iteration's trials run out and the start is returned.
        let mut m = Curve::new(grid(10, 1.0), &truth, flat);
        let s = minimize(&mut m, start, &GAUSS_NEWTON, 100).unwrap();
        assert_eq!(s.p, start);
        assert_eq!(s.iterations, 1);
        assert!(s.converged);
    }

    #[test]
    fn infeasible_trials_are_rejected_and_projection_holds_the_box() {
        // The minimum has p0 = −1; points with p0 ≤ −0.5 are infeasible.
        let truth = Vector::<3>::new(-1.0, 0.5, 0.1);
        let mut m = Curve::new(grid(10, 1.0), &truth, quadratic);
        m.min_p0 = -0.5;
        let s = minimize(&mut m, Vector::<3>::zeros(), &GAUSS_NEWTON, 200).unwrap();
        assert!(s.p[0] > -0.5, "{:?}", s.p);
        assert!(s.converged);
        // Projected onto p0 ≤ 0.25 with the minimum at 2: the fit ends on the bound.
        let truth = Vector::<3>::new(2.0, 0.5, 0.1);
        let mut m = Curve::new(grid(10, 1.0), &truth, quadratic);
        m.max_p0 = 0.25;
        let s = minimize(&mut m, Vector::<3>::new(5.0, 0.0, 0.0), &MARQUARDT, 200).unwrap();
        assert_eq!(s.p[0], 0.25);
    }

    /// A model whose every trial is uphill.
    struct Uphill {
        small: bool,
    }
    impl LeastSquares<3> for Uphill {
        fn evaluate(&mut self, p: &Vector<3>) -> Option<Evaluated<3>> {
            Some(Evaluated {
                cost: if p == &Vector::<3>::zeros() { 1.0 } else { 2.0 },
                normals: Some(NormalEquations {
                    jtj: Matrix::<3>::identity(),
                    jtr: Vector::<3>::repeat(1.0),
                }),
            })
        }
        fn converged(&self, _: &Step<'_, 3>) -> bool {
            self.small
        }
    }

    #[test]
    fn iteration_counts_and_stopping_rules() {
        let start = Vector::<3>::zeros();
        let uphill = |small| Uphill { small };
        // Each trial an iteration: λ = 1e-3 rises ×10 past the cap 1e16 after
        // 20 rejected trials; not converged.
        let s = minimize(&mut uphill(false), start, &MARQUARDT, 1000).unwrap();
        assert_eq!((s.iterations, s.converged, s.p), (20, false, start));
        // ... or the iteration limit comes first.
        let s = minimize(&mut uphill(false), start, &MARQUARDT, 7).unwrap();
        assert_eq!((s.iterations, s.converged), (7, false));
        // A rejected step that is already small, at λ ≤ 1e-2: converged.
        let s = minimize(&mut uphill(true), start, &MARQUARDT, 1000).unwrap();
        assert_eq!((s.iterations, s.converged), (1, true));
        // An iteration of up to 30 trials: all rejected, converged at once.
        let s = minimize(&mut uphill(false), start, &GAUSS_NEWTON, 1000).unwrap();
        assert_eq!((s.iterations, s.converged, s.p), (1, true, start));
    }

    #[test]
    fn lambda_steps() {
        assert_eq!(GAUSS_NEWTON.raised(0.0), 1e-6);
        assert_eq!(GAUSS_NEWTON.raised(2.0), 20.0);
        assert_eq!(GAUSS_NEWTON.lowered(5e-12), 0.0);
        assert_eq!(MARQUARDT.lowered(1e-12), 1e-12);
        assert!(MARQUARDT.too_damped(1e17) && !MARQUARDT.too_damped(1e16));
        let a = Acceptance {
            finite_only: false,
            relative: 0.0,
            absolute: 0.0,
        };
        assert!(a.accepts(f64::INFINITY, f64::INFINITY));
        assert!(!Acceptance::NOT_HIGHER.accepts(f64::INFINITY, f64::INFINITY));
    }
}
