//! The joint fit of `K` pixel-integrated Gaussians on a plane background: the
//! estimator of `auto` for every spot that is not a saturated disc.
//!
//! # Model
//! Parameters `p = (b₀, b_x, b_y, s, x₁, y₁, F₁, …, x_K, y_K, F_K)`; the mean of
//! pixel `(i, j)` of the window is
//!
//! ```text
//! μ(i, j) = b₀ + b_x·(i − c_x) + b_y·(j − c_y) + Σ_k F_k·ΔΦ(i; x_k, s)·ΔΦ(j; y_k, s)
//! ```
//!
//! with `ΔΦ(i; x, s) = Φ((i + ½ − x)/s) − Φ((i − ½ − x)/s)`, the Gaussian of
//! total flux `F_k` integrated exactly over the pixel, `(c_x, c_y)` the window
//! centre. One width `s` for every component of a group (the point-spread
//! function of one optical system; two free widths make close pairs degenerate),
//! and the background a plane, so a gradient or vignetting neither pulls the
//! centre nor biases the flux.
//!
//! # Likelihood
//! The noise is Gaussian with the variance of a shot + read noise camera,
//! `var = v₀ + κ·max(μ − plane, 0)` ([`NoiseModel`]); the weights are computed
//! from the model of the previous pass (model-based weights do not bias the
//! flux as data-based ones do). A **saturated** pixel (value `≥` the saturation
//! level `S`) only says `μ + noise ≥ S`: it enters as a censored observation
//! with cost `−2·ln Q((S − μ)/√var)`, `Q` the upper normal tail, written as a
//! pseudo-residual `ρ = √(−2 ln Q)` so the Gauss–Newton machinery of
//! [`crate::math::lsq`] applies unchanged. Masked pixels (hot pixels, cosmic
//! rays) are left out.
//!
//! # Uncertainty
//! `cov = (JᵀWJ)⁻¹ · max(1, χ²/(n − p))`: the Fisher information of the noise
//! model (which is what makes the reported σ calibrated), inflated when the
//! residuals show that the model does not describe the data.

use crate::math::lsq::{Evaluated, LeastSquares, NormalEquations, Schedule, Step, minimize};
use crate::math::{erfc, norm_interval, norm_pdf};
use nalgebra::{SMatrix, SVector};
use std::f64::consts::FRAC_1_SQRT_2;

/// Most components fitted jointly in one window.
pub const MAX_COMPONENTS: usize = 8;

/// Parameters before the components: `b₀, b_x, b_y, s`.
const HEAD: usize = 4;

/// The per-pixel variance model `var = v₀ + κ·max(μ − plane, 0)`, DN².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    /// Variance of a background pixel (read noise + background shot noise), DN².
    pub background_var: f64,
    /// Variance added per DN of spot signal (the inverse gain in DN/e⁻; 0 for
    /// purely additive noise).
    pub kappa: f64,
}

impl NoiseModel {
    /// The variance of a pixel whose spot signal (model above the plane) is `signal`.
    #[inline]
    pub fn var(&self, signal: f64) -> f64 {
        (self.background_var + self.kappa * signal.max(0.0)).max(1e-6)
    }
}

/// One fit window: the pixels, which of them count and which are saturated.
#[derive(Clone, Debug, Default)]
pub struct Window {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Grey values, row-major, DN.
    pub values: Vec<f64>,
    /// `false` for a pixel left out of the fit (hot pixel, cosmic ray).
    pub used: Vec<bool>,
    /// Saturation level `S`, DN: a pixel `≥ S` is censored.
    pub saturation: f64,
}

impl Window {
    fn centre(&self) -> (f64, f64) {
        (
            0.5 * (self.width as f64 - 1.0),
            0.5 * (self.height as f64 - 1.0),
        )
    }
}

/// One component of a fitted group, in window coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Component {
    /// Centre column.
    pub x: f64,
    /// Centre row.
    pub y: f64,
    /// Total flux above the background, DN.
    pub flux: f64,
    /// 1σ of `x`, px.
    pub std_x: f64,
    /// 1σ of `y`, px.
    pub std_y: f64,
    /// 1σ of `flux`, DN.
    pub std_flux: f64,
}

/// A fitted group.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupFit {
    /// The components, in the order of the start.
    pub components: Vec<Component>,
    /// The common Gaussian width, px.
    pub sigma: f64,
    /// The background plane at the window centre, DN.
    pub background: f64,
    /// The cost (weighted χ² plus the censored terms) at the solution.
    pub cost: f64,
    /// Pixels that entered the fit.
    pub pixels: usize,
    /// Whether the solver converged.
    pub converged: bool,
    /// `(Σ (r²/(1 − h) − v₀), Σ s)` over the measured pixels whose spot signal
    /// `s` exceeds 3 background σ (`r` the residual, `h` the pixel's leverage):
    /// the evidence for the shot-noise term `κ` of [`NoiseModel`], which has
    /// `E[r²/(1 − h)] = v₀ + κ·s`.
    pub excess: (f64, f64),
    /// The solution vector (for restarting a fit).
    pub(crate) p: Vec<f64>,
}

impl GroupFit {
    /// Free parameters of the fit.
    pub fn parameters(&self) -> usize {
        HEAD + 3 * self.components.len()
    }

    /// The model mean at window pixel `(i, j)`.
    pub fn model_at(&self, window: &Window, i: usize, j: usize) -> f64 {
        let (cx, cy) = window.centre();
        let mut mu = self.p[0] + self.p[1] * (i as f64 - cx) + self.p[2] * (j as f64 - cy);
        for c in &self.components {
            mu += c.flux
                * pixel_fraction(i as f64, c.x, self.sigma)
                * pixel_fraction(j as f64, c.y, self.sigma);
        }
        mu
    }

    /// The background plane at window pixel `(i, j)`.
    pub fn plane_at(&self, window: &Window, i: usize, j: usize) -> f64 {
        let (cx, cy) = window.centre();
        self.p[0] + self.p[1] * (i as f64 - cx) + self.p[2] * (j as f64 - cy)
    }
}

/// Limits of the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitLimits {
    /// Largest number of solver iterations per pass.
    pub max_iterations: usize,
    /// Convergence: every centre moves less than this, px.
    pub tolerance: f64,
    /// Smallest Gaussian width, px (narrower is a single-pixel outlier, not a spot).
    pub min_sigma: f64,
    /// Largest Gaussian width, px.
    pub max_sigma: f64,
}

/// The start of a fit: background plane, width and the components' `(x, y, F)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    /// `(b₀, b_x, b_y)` at the window centre, DN and DN/px.
    pub plane: (f64, f64, f64),
    /// Width, px.
    pub sigma: f64,
    /// `(x, y, F)` per component, window coordinates and DN.
    pub components: Vec<(f64, f64, f64)>,
}

/// Fits `start` to `window` under `noise`, two passes of model-based weights.
/// `None` when the group has no or too many components or the fit fails.
pub fn fit(
    window: &Window,
    start: &Start,
    noise: NoiseModel,
    limits: &FitLimits,
) -> Option<GroupFit> {
    match start.components.len() {
        1 => fit_n::<7>(window, start, noise, limits),
        2 => fit_n::<10>(window, start, noise, limits),
        3 => fit_n::<13>(window, start, noise, limits),
        4 => fit_n::<16>(window, start, noise, limits),
        5 => fit_n::<19>(window, start, noise, limits),
        6 => fit_n::<22>(window, start, noise, limits),
        7 => fit_n::<25>(window, start, noise, limits),
        8 => fit_n::<28>(window, start, noise, limits),
        _ => None,
    }
}

fn fit_n<const N: usize>(
    window: &Window,
    start: &Start,
    noise: NoiseModel,
    limits: &FitLimits,
) -> Option<GroupFit> {
    let k = (N - HEAD) / 3;
    let mut p = SVector::<f64, N>::zeros();
    (p[0], p[1], p[2], p[3]) = (start.plane.0, start.plane.1, start.plane.2, start.sigma);
    for (c, &(x, y, f)) in start.components.iter().enumerate() {
        (p[HEAD + 3 * c], p[HEAD + 3 * c + 1], p[HEAD + 3 * c + 2]) = (x, y, f);
    }
    let mut model = GroupModel::<N> {
        window,
        noise,
        limits,
        k,
        var: vec![noise.background_var; window.values.len()],
        scratch: Separable::default(),
    };
    let mut solution = None;
    // Pass 1 weights from the start, pass 2 from pass 1's model.
    for _ in 0..2 {
        model.set_weights(&p);
        let s = minimize(&mut model, p, &Schedule::MARQUARDT, limits.max_iterations)?;
        p = s.p;
        solution = Some(s);
    }
    let s = solution?;
    let pixels = window.used.iter().filter(|&&u| u).count();
    let dof = pixels.saturating_sub(N).max(1) as f64;
    let scale = (s.cost / dof).max(1.0);
    let cov = covariance(&s.normals.jtj, &p)?;
    let excess = model.excess_variance(&p, &cov);
    let mut components = Vec::with_capacity(k);
    for c in 0..k {
        let b = HEAD + 3 * c;
        let sd = |i: usize| {
            if idle(&p, i) {
                f64::INFINITY
            } else {
                (cov[(i, i)] * scale).max(0.0).sqrt()
            }
        };
        components.push(Component {
            x: p[b],
            y: p[b + 1],
            flux: p[b + 2],
            std_x: sd(b),
            std_y: sd(b + 1),
            std_flux: sd(b + 2),
        });
    }
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(GroupFit {
        components,
        sigma: p[3],
        background: p[0],
        cost: s.cost,
        pixels,
        converged: s.converged,
        excess,
        p: p.iter().copied().collect(),
    })
}

/// Whether parameter `i` is the centre of a component that ended at zero
/// flux: the data say nothing about where a spot of no light is.
fn idle<const N: usize>(p: &SVector<f64, N>, i: usize) -> bool {
    i >= HEAD && (i - HEAD) % 3 != 2 && p[HEAD + 3 * ((i - HEAD) / 3) + 2] <= 0.0
}

/// `(JᵀWJ)⁻¹` at `p`. The centres of components at zero flux have no
/// information (their rows of `JᵀWJ` are zero), so they are left out of the
/// inverse and get zero rows: the rest of the group keeps its covariance
/// instead of the whole fit failing on a singular matrix.
fn covariance<const N: usize>(
    jtj: &SMatrix<f64, N, N>,
    p: &SVector<f64, N>,
) -> Option<SMatrix<f64, N, N>> {
    if !(0..N).any(|i| idle(p, i)) {
        return jtj.try_inverse();
    }
    let active: Vec<usize> = (0..N).filter(|&i| !idle(p, i)).collect();
    let n = active.len();
    let inv = nalgebra::DMatrix::from_fn(n, n, |a, b| jtj[(active[a], active[b])]).try_inverse()?;
    let mut cov = SMatrix::<f64, N, N>::zeros();
    for (a, &i) in active.iter().enumerate() {
        for (b, &j) in active.iter().enumerate() {
            cov[(i, j)] = inv[(a, b)];
        }
    }
    Some(cov)
}

/// `ΔΦ` of one axis for every component, with its derivatives by the centre and the width.
#[derive(Clone, Debug, Default)]
struct Separable {
    /// `[k][i]` pixel fractions along x, then their ∂/∂x_k and ∂/∂s.
    fx: Vec<f64>,
    dfx: Vec<f64>,
    sfx: Vec<f64>,
    fy: Vec<f64>,
    dfy: Vec<f64>,
    sfy: Vec<f64>,
}

impl Separable {
    fn fill(&mut self, w: usize, h: usize, centres: &[(f64, f64)], s: f64) {
        let k = centres.len();
        for v in [&mut self.fx, &mut self.dfx, &mut self.sfx] {
            v.resize(k * w, 0.0);
        }
        for v in [&mut self.fy, &mut self.dfy, &mut self.sfy] {
            v.resize(k * h, 0.0);
        }
        for (c, &(x, y)) in centres.iter().enumerate() {
            axis(
                &mut self.fx[c * w..][..w],
                &mut self.dfx[c * w..][..w],
                &mut self.sfx[c * w..][..w],
                x,
                s,
            );
            axis(
                &mut self.fy[c * h..][..h],
                &mut self.dfy[c * h..][..h],
                &mut self.sfy[c * h..][..h],
                y,
                s,
            );
        }
    }
}

/// Pixel fractions of a unit Gaussian at `c` of width `s` and their
/// derivatives by `c` and by `s`, for pixels `0..f.len()`.
fn axis(f: &mut [f64], dc: &mut [f64], ds: &mut [f64], c: f64, s: f64) {
    let inv = 1.0 / s;
    for i in 0..f.len() {
        let (a, b) = ((i as f64 - 0.5 - c) * inv, (i as f64 + 0.5 - c) * inv);
        let (pa, pb) = (norm_pdf(a), norm_pdf(b));
        f[i] = norm_interval(a, b);
        dc[i] = -(pb - pa) * inv;
        ds[i] = -(b * pb - a * pa) * inv;
    }
}

fn pixel_fraction(i: f64, c: f64, s: f64) -> f64 {
    norm_interval((i - 0.5 - c) / s, (i + 0.5 - c) / s)
}

/// `−ln Q(z)` and the inverse Mills ratio `φ(z)/Q(z)`, accurate in both tails.
fn censored_terms(z: f64) -> (f64, f64) {
    if z > 8.0 {
        // Q(z) ≈ φ(z)/z·(1 − 1/z²): −ln Q = z²/2 + ln(z√(2π)) − ln(1 − 1/z²).
        let nlq = 0.5 * z * z + (z * (2.0 * std::f64::consts::PI).sqrt()).ln()
            - (1.0 - 1.0 / (z * z)).ln();
        (nlq, z + 1.0 / z)
    } else {
        let q = 0.5 * erfc(z * FRAC_1_SQRT_2);
        (-q.ln(), norm_pdf(z) / q)
    }
}

struct GroupModel<'a, const N: usize> {
    window: &'a Window,
    noise: NoiseModel,
    limits: &'a FitLimits,
    k: usize,
    /// Per-pixel variance of this pass, DN².
    var: Vec<f64>,
    scratch: Separable,
}

impl<const N: usize> GroupModel<'_, N> {
    fn centres(&self, p: &SVector<f64, N>) -> Vec<(f64, f64)> {
        (0..self.k)
            .map(|c| (p[HEAD + 3 * c], p[HEAD + 3 * c + 1]))
            .collect()
    }

    /// The variances of the next pass, from the model at `p`.
    fn set_weights(&mut self, p: &SVector<f64, N>) {
        let (w, h) = (self.window.width, self.window.height);
        let centres = self.centres(p);
        self.scratch.fill(w, h, &centres, p[3]);
        for j in 0..h {
            for i in 0..w {
                let signal: f64 = (0..self.k)
                    .map(|c| {
                        p[HEAD + 3 * c + 2]
                            * self.scratch.fx[c * w + i]
                            * self.scratch.fy[c * h + j]
                    })
                    .sum();
                self.var[j * w + i] = self.noise.var(signal);
            }
        }
    }
}

impl<const N: usize> GroupModel<'_, N> {
    /// Visits every used pixel with its index, value, model mean, spot signal
    /// (mean above the plane) and the model's gradient; `fill` must have run
    /// for `p`.
    fn for_each_pixel(
        &self,
        p: &SVector<f64, N>,
        mut visit: impl FnMut(usize, f64, f64, f64, &SVector<f64, N>),
    ) {
        let win = self.window;
        let (w, h) = (win.width, win.height);
        let (cx, cy) = win.centre();
        let sep = &self.scratch;
        let mut g = SVector::<f64, N>::zeros();
        for j in 0..h {
            for i in 0..w {
                let idx = j * w + i;
                if !win.used[idx] {
                    continue;
                }
                g[0] = 1.0;
                g[1] = i as f64 - cx;
                g[2] = j as f64 - cy;
                let mut signal = 0.0;
                let mut ds = 0.0;
                for c in 0..self.k {
                    let f = p[HEAD + 3 * c + 2];
                    let (ex, ey) = (sep.fx[c * w + i], sep.fy[c * h + j]);
                    signal += f * ex * ey;
                    g[HEAD + 3 * c] = f * sep.dfx[c * w + i] * ey;
                    g[HEAD + 3 * c + 1] = f * ex * sep.dfy[c * h + j];
                    g[HEAD + 3 * c + 2] = ex * ey;
                    ds += f * (sep.sfx[c * w + i] * ey + ex * sep.sfy[c * h + j]);
                }
                g[3] = ds;
                let mu = p[0] + p[1] * g[1] + p[2] * g[2] + signal;
                visit(idx, win.values[idx], mu, signal, &g);
            }
        }
    }

    /// See [`GroupFit::excess`]; `cov` is `(JᵀWJ)⁻¹` at `p` under this pass's weights.
    fn excess_variance(&mut self, p: &SVector<f64, N>, cov: &SMatrix<f64, N, N>) -> (f64, f64) {
        let centres = self.centres(p);
        self.scratch
            .fill(self.window.width, self.window.height, &centres, p[3]);
        let v0 = self.noise.background_var;
        let s_min = 3.0 * v0.sqrt();
        let (mut excess, mut signal_sum) = (0.0, 0.0);
        self.for_each_pixel(p, |idx, v, mu, signal, g| {
            if v >= self.window.saturation || signal < s_min {
                return;
            }
            let h = (g.transpose() * cov * g)[(0, 0)] / self.var[idx];
            if h < 0.9 {
                excess += (v - mu).powi(2) / (1.0 - h) - v0;
                signal_sum += signal;
            }
        });
        (excess, signal_sum)
    }

    /// The pseudo-residual and the factor on the gradient of pixel `idx`
    /// (value `v`, mean `mu`): `((v − μ)/sd, 1/sd)` for a measured pixel, the
    /// censored term for a saturated one; `None` for a censored pixel far
    /// above the level (no information left).
    fn residual(&self, idx: usize, v: f64, mu: f64) -> Option<(f64, f64)> {
        let sd = self.var[idx].sqrt();
        let sat = self.window.saturation;
        if v < sat {
            return Some(((v - mu) / sd, 1.0 / sd));
        }
        let z = (sat - mu) / sd;
        let (nlq, mills) = censored_terms(z);
        let rho = (2.0 * nlq).max(0.0).sqrt();
        (rho >= 1e-12).then(|| (rho, mills / (rho * sd)))
    }
}

impl<const N: usize> LeastSquares<N> for GroupModel<'_, N> {
    fn evaluate(&mut self, p: &SVector<f64, N>) -> Option<Evaluated<N>> {
        if !p.iter().all(|v| v.is_finite()) || p[3] <= 0.0 {
            return None;
        }
        let centres = self.centres(p);
        self.scratch
            .fill(self.window.width, self.window.height, &centres, p[3]);
        let mut jtj = SMatrix::<f64, N, N>::zeros();
        let mut jtr = SVector::<f64, N>::zeros();
        let mut cost = 0.0;
        self.for_each_pixel(p, |idx, v, mu, _, g| {
            if let Some((r, gain)) = self.residual(idx, v, mu) {
                let gw = g * gain;
                cost += r * r;
                jtr += gw * r;
                jtj += gw * gw.transpose();
            }
        });
        cost.is_finite().then_some(Evaluated {
            cost,
            normals: Some(NormalEquations { jtj, jtr }),
        })
    }

    fn project(&self, mut p: SVector<f64, N>) -> SVector<f64, N> {
        p[3] = p[3].clamp(self.limits.min_sigma, self.limits.max_sigma);
        let (w, h) = (self.window.width as f64, self.window.height as f64);
        for c in 0..self.k {
            let b = HEAD + 3 * c;
            p[b] = p[b].clamp(-0.5, w - 0.5);
            p[b + 1] = p[b + 1].clamp(-0.5, h - 0.5);
            p[b + 2] = p[b + 2].max(0.0);
        }
        p
    }

    fn converged(&self, step: &Step<'_, N>) -> bool {
        let tol = self.limits.tolerance;
        (0..self.k).all(|c| {
            let b = HEAD + 3 * c;
            step.delta[b].abs() < tol && step.delta[b + 1].abs() < tol
        }) && step.delta[3].abs() < tol
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TestRng;

    fn render(w: usize, h: usize, spots: &[(f64, f64, f64)], s: f64, bg: f64) -> Vec<f64> {
        let mut v = vec![bg; w * h];
        for j in 0..h {
            for i in 0..w {
                for &(x, y, f) in spots {
                    v[j * w + i] +=
                        f * pixel_fraction(i as f64, x, s) * pixel_fraction(j as f64, y, s);
                }
            }
        }
        v
    }

    fn limits() -> FitLimits {
        FitLimits {
            max_iterations: 100,
            tolerance: 1e-5,
            min_sigma: 0.3,
            max_sigma: 10.0,
        }
    }

    #[test]
    fn noise_free_pair_is_recovered_exactly() {
        let truth = [(8.3, 9.1, 3000.0), (12.6, 10.4, 1500.0)];
        let values = render(21, 19, &truth, 1.2, 20.0);
        let win = Window {
            width: 21,
            height: 19,
            used: vec![true; values.len()],
            values,
            saturation: f64::INFINITY,
        };
        let start = Start {
            plane: (18.0, 0.0, 0.0),
            sigma: 1.5,
            components: vec![(8.0, 9.0, 2000.0), (13.0, 10.0, 2000.0)],
        };
        let noise = NoiseModel {
            background_var: 1.0,
            kappa: 0.0,
        };
        let f = fit(&win, &start, noise, &limits()).unwrap();
        for (c, t) in f.components.iter().zip(truth) {
            assert!(
                (c.x - t.0).abs() < 1e-6 && (c.y - t.1).abs() < 1e-6,
                "{c:?} vs {t:?}"
            );
            assert!((c.flux - t.2).abs() < 1e-3);
        }
        assert!((f.sigma - 1.2).abs() < 1e-7 && (f.background - 20.0).abs() < 1e-6);
    }

    #[test]
    fn censored_core_keeps_the_centre_and_flux() {
        // A spot whose core is clipped at 200 DN: the censored likelihood still
        // recovers flux and width (a fit without the saturated pixels cannot
        // tell the flux from the width as well).
        let truth = (10.4, 9.7, 8000.0);
        let clean = render(21, 21, &[truth], 1.1, 10.0);
        let values: Vec<f64> = clean.iter().map(|&v| v.min(200.0)).collect();
        assert!(values.iter().filter(|&&v| v >= 200.0).count() >= 5);
        let win = Window {
            width: 21,
            height: 21,
            used: vec![true; values.len()],
            values,
            saturation: 200.0,
        };
        let start = Start {
            plane: (10.0, 0.0, 0.0),
            sigma: 1.5,
            components: vec![(10.0, 10.0, 4000.0)],
        };
        let noise = NoiseModel {
            background_var: 1.0,
            kappa: 0.0,
        };
        let f = fit(&win, &start, noise, &limits()).unwrap();
        let c = f.components[0];
        assert!(
            (c.x - truth.0).abs() < 1e-3 && (c.y - truth.1).abs() < 1e-3,
            "{c:?}"
        );
        assert!((c.flux / truth.2 - 1.0).abs() < 0.02, "{c:?}");
    }

    #[test]
    fn reported_sigma_matches_the_scatter() {
        // Shot + read noise, the variance model known: the std of the pulls is ≈ 1.
        let mut rng = TestRng::new(7);
        let noise = NoiseModel {
            background_var: 4.0,
            kappa: 0.5,
        };
        let mut pulls = Vec::new();
        for _ in 0..300 {
            let (x, y) = (7.0 + rng.uniform(), 7.0 + rng.uniform());
            let clean = render(15, 15, &[(x, y, 2500.0)], 1.3, 30.0);
            let values: Vec<f64> = clean
                .iter()
                .map(|&m| m + rng.normal() * noise.var(m - 30.0).sqrt())
                .collect();
            let win = Window {
                width: 15,
                height: 15,
                used: vec![true; values.len()],
                values,
                saturation: f64::INFINITY,
            };
            let start = Start {
                plane: (30.0, 0.0, 0.0),
                sigma: 1.5,
                components: vec![(7.5, 7.5, 2000.0)],
            };
            let f = fit(&win, &start, noise, &limits()).unwrap();
            pulls.push((f.components[0].x - x) / f.components[0].std_x);
        }
        let n = pulls.len() as f64;
        let mean = pulls.iter().sum::<f64>() / n;
        let sd = (pulls.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!((0.9..1.1).contains(&sd), "pull std {sd}");
    }

    #[test]
    fn a_component_at_zero_flux_leaves_the_rest_of_the_group() {
        // One real spot and a seed on empty background: the fit empties the
        // seed, whose centre then has no information. The group keeps its
        // covariance instead of failing on a singular matrix.
        let values = render(25, 21, &[(9.3, 10.2, 4000.0)], 1.3, 20.0);
        let win = Window {
            width: 25,
            height: 21,
            used: vec![true; values.len()],
            values,
            saturation: f64::INFINITY,
        };
        let start = Start {
            plane: (20.0, 0.0, 0.0),
            sigma: 1.5,
            components: vec![(9.0, 10.0, 3000.0), (20.0, 10.0, 500.0)],
        };
        let noise = NoiseModel {
            background_var: 1.0,
            kappa: 0.0,
        };
        let f = fit(&win, &start, noise, &limits()).expect("the group survives");
        let (spot, empty) = (f.components[0], f.components[1]);
        assert!(
            (spot.x - 9.3).abs() < 1e-4 && (spot.y - 10.2).abs() < 1e-4,
            "{spot:?}"
        );
        assert!(spot.std_x.is_finite() && spot.std_x > 0.0, "{spot:?}");
        assert_eq!(empty.flux, 0.0, "{empty:?}");
        assert!(empty.std_x.is_infinite() && empty.std_y.is_infinite());
    }
}
