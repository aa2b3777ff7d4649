//! 2-D Gaussian least-squares fit with a **pixel-integrated** model
//! (Levenberg–Marquardt), the estimator that reaches the Cramér–Rao bound.
//!
//! # Models
//! * [`GaussModel::Circular`] (default), parameters `(x, y, A, b, σ)`: the mean of
//!   pixel `(i, j)` is `b + A·2πσ²·ΔΦx(i)·ΔΦy(j)` with
//!   `ΔΦx(i) = Φ((i + ½ − x)/σ) − Φ((i − ½ − x)/σ)`, i.e. the continuous Gaussian
//!   of peak `A` integrated exactly over the pixel's area. The model is separable,
//!   so one iteration costs `w + h` erf/exp evaluations plus one multiply-add
//!   pass over the pixels; the Jacobian is analytic.
//! * [`GaussModel::Elliptical`], parameters `(x, y, A, b, a, β, c)` with the
//!   exponent `−½(a·dx² + 2β·dx·dy + c·dy²)`: not separable, so each pixel is
//!   integrated numerically by an `n × n` **Gauss–Legendre** rule
//!   ([`GaussFitParams::quadrature_order`], default 4: relative error < 1e-7 of
//!   the pixel value for σ ≥ 1 px, ~1e-4 at σ = 0.5 px). The Jacobian is the
//!   analytic derivative of that quadrature. The inverse-covariance
//!   parameterisation has no degeneracy at circularity (an angle would be
//!   undetermined there); the result is reported as σ_major, σ_minor, angle. It
//!   starts from the circular fit.
//!
//! # Fit
//! Levenberg–Marquardt ([`crate::math::lsq`]) with Marquardt's diagonal
//! scaling, a start from moments (background from the caller, peak,
//! half-maximum centroid, σ from the half-maximum area), bounded iterations,
//! and convergence when an accepted step moves the centre and width by less
//! than [`GaussFitParams::tolerance`].
//! A fit that runs out of iterations is returned with `converged = false`
//! (the locator flags it `NOT_CONVERGED`); one that leaves the cut-out or turns
//! non-finite is an error ([`FitFailure`]) and the caller falls back.
//!
//! **Saturated pixels** (value `>=` [`SpotContext::saturation`]) are excluded
//! (censored) from the fit: their true value is unknown, only a lower bound.
//! (Dropping them is a selection on the observed value; near the clip level
//! it slightly biases A and σ, not the centre of a symmetric spot.)
//!
//! **Weights.** [`Weighting::Uniform`] is the maximum-likelihood estimate for
//! additive white Gaussian noise. [`Weighting::Poisson`] uses weights
//! `1 / (read² + max(μ − bias, 0)/gain)` from the current model (iteratively
//! re-weighted, model-based weights avoid the bias of data-based ones), the
//! Gaussian-noise MLE for shot + read noise. [`GaussFitter::fit_weighted`] takes
//! caller-supplied per-pixel weights (1/variance).
//!
//! **Uncertainty.** `cov = (JᵀWJ)⁻¹ · s²` with `s²` the residual variance
//! `χ²/(n − p)` ([`Uncertainty::Residual`], default) or the known noise
//! ([`Uncertainty::KnownNoise`]: `s² = noise²` for uniform weights, `1` for
//! absolute weights).
//!
//! # Speed
//! A [`GaussFitter`] owns its buffers: after the first spot of the largest size
//! nothing is allocated. The normal equations are accumulated directly
//! (`JᵀWJ` in a fixed-size `SMatrix<f64, 5, 5>`), never forming `J`.

use crate::baselines::context::{SpotContext, background_or_ring};
use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};
use crate::math::lsq::{
    Evaluated, LeastSquares, NormalEquations, Schedule, Solution, Step, minimize,
};
use crate::math::{norm_interval, norm_pdf};
use crate::spot::Flags;
use nalgebra::{SMatrix, SVector};
use std::f64::consts::{LN_2, PI};

/// Which Gaussian surface to fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum GaussModel {
    /// `(x, y, A, b, σ)`, separable, exact pixel integration by erf differences.
    #[default]
    Circular,
    /// `(x, y, A, b)` plus a full 2×2 shape (σ_major, σ_minor, angle), pixel
    /// integration by Gauss–Legendre quadrature.
    Elliptical,
}

/// Per-pixel weights of the least-squares cost.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Weighting {
    /// All pixels weigh 1 (MLE for additive white Gaussian noise).
    #[default]
    Uniform,
    /// `1 / variance` with `variance = read_noise² + max(μ − bias, 0) / gain`,
    /// `μ` the current model value (Gaussian MLE for shot + read noise).
    Poisson {
        /// Camera gain in electrons per DN (> 0).
        gain: f64,
        /// Read noise in DN (> 0).
        read_noise: f64,
        /// Black level (offset without shot noise) in DN.
        bias: f64,
    },
}

/// How the covariance is scaled (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Uncertainty {
    /// `s² = χ² / (n − p)`, the residual variance (weighted: the reduced χ²).
    #[default]
    Residual,
    /// `s² = noise²` from [`SpotContext::noise`] with uniform weights, `1` with
    /// absolute (1/variance) weights; falls back to `Residual` when the noise is unknown.
    KnownNoise,
}

/// Parameters of the Gaussian fit. Neither paper defines its Gaussian-fit
/// baseline precisely; these are the corrected choices of `papers/NOTES.md`
/// (pixel-integrated model, all of x, y, A, b, σ free).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct GaussFitParams {
    /// The surface model. Default [`GaussModel::Circular`].
    pub model: GaussModel,
    /// Largest number of Levenberg–Marquardt iterations (each is one model
    /// evaluation) per model. Default 100: a well-started fit needs 4–10; a
    /// heavily censored star with a halo (cedar 50 ms frame) needed 56.
    pub max_iterations: usize,
    /// Convergence: an accepted step that moves x, y and σ by less than this,
    /// in px. Default 1e-6.
    pub tolerance: f64,
    /// Pixel weights. Default [`Weighting::Uniform`].
    pub weighting: Weighting,
    /// Covariance scaling. Default [`Uncertainty::Residual`].
    pub uncertainty: Uncertainty,
    /// Exclude pixels at or above the saturation level. Default true.
    pub censor_saturated: bool,
    /// Smallest width σ the fit may take, px. Default 0.3 (below that a pixel
    /// holds > 90 % of the flux and the position is undetermined within it).
    pub min_sigma: f64,
    /// Largest width σ the fit may take, px. Default 50.
    pub max_sigma: f64,
    /// Gauss–Legendre nodes per axis and pixel for [`GaussModel::Elliptical`]
    /// (1..=12). Default 4.
    pub quadrature_order: usize,
    /// With [`Weighting::Poisson`]: how many times the weights are recomputed
    /// from the fitted model (each time followed by a fit). Default 2.
    pub reweight_passes: usize,
}

impl Default for GaussFitParams {
    fn default() -> Self {
        GaussFitParams {
            model: GaussModel::Circular,
            max_iterations: 100,
            tolerance: 1e-6,
            weighting: Weighting::Uniform,
            uncertainty: Uncertainty::Residual,
            censor_saturated: true,
            min_sigma: 0.3,
            max_sigma: 50.0,
            quadrature_order: 4,
            reweight_passes: 2,
        }
    }
}

impl GaussFitParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("max_iterations", self.max_iterations, 1, 100_000)?;
        check::positive("tolerance", self.tolerance)?;
        check::positive("min_sigma", self.min_sigma)?;
        check::positive("max_sigma", self.max_sigma)?;
        if self.max_sigma <= self.min_sigma {
            return Err(Error::invalid(
                "max_sigma",
                self.max_sigma,
                &format!("a width larger than min_sigma = {}", self.min_sigma),
            ));
        }
        check::int_in_range("quadrature_order", self.quadrature_order, 1, 12)?;
        check::int_in_range("reweight_passes", self.reweight_passes, 0, 100)?;
        if let Weighting::Poisson {
            gain,
            read_noise,
            bias,
        } = self.weighting
        {
            check::positive("weighting.gain", gain)?;
            check::positive("weighting.read_noise", read_noise)?;
            check::finite("weighting.bias", bias)?;
        }
        Ok(())
    }
}

/// An explicit starting point for the fit (local coordinates of the cut-out).
/// Fields left `None` come from the moments.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct InitialGuess {
    /// Centre column.
    pub x: f64,
    /// Centre row.
    pub y: f64,
    /// Peak amplitude above background, DN.
    pub amplitude: Option<f64>,
    /// Background, DN.
    pub background: Option<f64>,
    /// Width σ, px.
    pub sigma: Option<f64>,
}

/// Why a fit gave no result (the caller should fall back, e.g. to the centroid).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitFailure {
    /// Fewer usable (unsaturated, non-zero weight) pixels than the fit needs.
    #[error("too few usable pixels: {used}, the fit needs at least {needed}")]
    TooFewPixels {
        /// Usable pixels.
        used: usize,
        /// Needed.
        needed: usize,
    },
    /// The normal equations were singular at every damping tried.
    #[error("singular normal equations")]
    Singular,
    /// The centre left the cut-out, or the amplitude is not positive.
    #[error("fit diverged: centre ({x:.3}, {y:.3}), amplitude {amplitude:.3}")]
    Diverged {
        /// Last centre column.
        x: f64,
        /// Last centre row.
        y: f64,
        /// Last amplitude.
        amplitude: f64,
    },
    /// Per-pixel weights of the wrong length or with negative/non-finite values.
    #[error("bad weights: {0}")]
    BadWeights(String),
    /// The parameters failed validation.
    #[error("invalid parameters: {0}")]
    InvalidParams(String),
}

/// The result of a Gaussian fit, in the cut-out's local coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussFit {
    /// Centre column (local).
    pub x: f64,
    /// Centre row (local).
    pub y: f64,
    /// Peak amplitude of the continuous profile above background, DN (may exceed
    /// the saturation level for a censored spot).
    pub amplitude: f64,
    /// Fitted background, DN.
    pub background: f64,
    /// Width σ, px (elliptical: the geometric mean √(σ_major σ_minor)).
    pub sigma: f64,
    /// Width along the major axis, px (= σ for the circular model).
    pub sigma_major: f64,
    /// Width along the minor axis, px (= σ for the circular model).
    pub sigma_minor: f64,
    /// Angle of the major axis from +x towards +y, rad, in (−π/2, π/2] (0 for circular).
    pub angle: f64,
    /// Integral of the model above background, `A·2π·σ_major·σ_minor`, DN.
    pub flux: f64,
    /// 1σ uncertainty of `x`, px.
    pub std_x: Option<f64>,
    /// 1σ uncertainty of `y`, px.
    pub std_y: Option<f64>,
    /// 1σ uncertainty of the amplitude, DN.
    pub std_amplitude: Option<f64>,
    /// Levenberg–Marquardt iterations used (all passes and models).
    pub iterations: usize,
    /// Whether the last pass met the convergence test.
    pub converged: bool,
    /// Pixels that entered the fit.
    pub pixels_used: usize,
    /// Saturated pixels excluded.
    pub censored: usize,
    /// Weighted sum of squared residuals.
    pub chi2: f64,
    /// `NOT_CONVERGED`, `SATURATED` (pixels censored), `FEW_SAMPLES` (fewer
    /// than 3 pixels per parameter).
    pub flags: Flags,
}

/// Fits one cut-out with a temporary [`GaussFitter`] (allocates; reuse a
/// `GaussFitter` for many spots).
pub fn gauss<P: Pixel>(
    view: ImageView<'_, P>,
    ctx: &SpotContext,
    params: &GaussFitParams,
) -> Result<GaussFit, FitFailure> {
    let mut f =
        GaussFitter::new(params.clone()).map_err(|e| FitFailure::InvalidParams(e.to_string()))?;
    f.fit(view, ctx, None)
}

/// A reusable Gaussian fitter: owns every buffer, so fitting many spots
/// allocates only when a cut-out larger than all before arrives.
#[derive(Clone, Debug)]
pub struct GaussFitter {
    params: GaussFitParams,
    w: usize,
    h: usize,
    values: Vec<f64>,
    /// Base weights: 0 for censored pixels, 1 or the caller's weight otherwise.
    base: Vec<f64>,
    /// Weights in use (base × model-based 1/variance for Poisson weighting).
    weights: Vec<f64>,
    /// Per-column and per-row ΔΦ, ∂ΔΦ/∂centre, ∂ΔΦ/∂σ.
    ax: Axis,
    ay: Axis,
    /// Gauss–Legendre nodes on [−½, ½] with weights summing to 1.
    nodes: Vec<(f64, f64)>,
    saturated: usize,
    absolute_weights: bool,
    /// The context of the spot being fitted (its background plane).
    slope: SpotContext,
}

#[derive(Clone, Debug, Default)]
struct Axis {
    f: Vec<f64>,
    dc: Vec<f64>,
    ds: Vec<f64>,
    t: Vec<f64>,
    phi: Vec<f64>,
}

impl Axis {
    /// Fills the pixel fractions of a unit 1-D Gaussian (centre `c`, width `s`)
    /// for pixels `0..n` and their derivatives.
    fn fill(&mut self, n: usize, c: f64, s: f64) {
        self.f.resize(n, 0.0);
        self.dc.resize(n, 0.0);
        self.ds.resize(n, 0.0);
        self.t.resize(n + 1, 0.0);
        self.phi.resize(n + 1, 0.0);
        let inv = 1.0 / s;
        for k in 0..=n {
            let t = (k as f64 - 0.5 - c) * inv;
            self.t[k] = t;
            self.phi[k] = norm_pdf(t);
        }
        for i in 0..n {
            let (t0, t1) = (self.t[i], self.t[i + 1]);
            let (p0, p1) = (self.phi[i], self.phi[i + 1]);
            self.f[i] = norm_interval(t0, t1);
            self.dc[i] = -(p1 - p0) * inv;
            self.ds[i] = -(t1 * p1 - t0 * p0) * inv;
        }
    }
}

type V5 = SVector<f64, 5>;
type V7 = SVector<f64, 7>;

/// The Gaussian fits' iteration (see [`crate::math::lsq`]).
///
/// * `λ` starts at 1e-3, falls ×0.1 to at least 1e-12 and rises ×10: the fit
///   usually starts from the moments close enough for near-Gauss–Newton steps.
/// * Marquardt's scaling with a floor **relative** to the largest curvature
///   (1e-12) plus 1e-300: the curvatures of x, y, A, b and σ differ by orders
///   of magnitude with the spot's brightness and size, and a parameter with
///   zero curvature must not make the damped matrix singular.
/// * Every trial is an iteration ([`GaussFitParams::max_iterations`] counts
///   model evaluations); the fit gives up unconverged when `λ` passes 1e16
///   (steps then vanish against the parameters), and a rejected step already
///   below the tolerance at `λ ≤ 1e-2` is the minimum to machine precision.
/// * Trial points are projected onto the width bounds
///   ([`GaussFitParams::min_sigma`] … [`GaussFitParams::max_sigma`]) rather than
///   rejected, so a spot at the bound still converges.
const SCHEDULE: Schedule = Schedule::MARQUARDT;

/// Runs the solver on one model; the start outside the model's domain is
/// [`FitFailure::Singular`] (no normal equations to start from).
fn levenberg_marquardt<const N: usize, M: LeastSquares<N>>(
    m: &mut M,
    p0: SVector<f64, N>,
    max_iter: usize,
) -> Result<Solution<N>, FitFailure> {
    minimize(m, p0, &SCHEDULE, max_iter).ok_or(FitFailure::Singular)
}

/// The circular separable model over the fitter's buffers.
struct Circular<'a> {
    w: usize,
    h: usize,
    values: &'a [f64],
    weights: &'a [f64],
    ax: &'a mut Axis,
    ay: &'a mut Axis,
    min_sigma: f64,
    max_sigma: f64,
    tol: f64,
}

impl LeastSquares<5> for Circular<'_> {
    fn evaluate(&mut self, p: &V5) -> Option<Evaluated<5>> {
        let (x, y, a, b, s) = (p[0], p[1], p[2], p[3], p[4]);
        if !(s > 0.0 && p.iter().all(|v| v.is_finite())) {
            return None;
        }
        self.ax.fill(self.w, x, s);
        self.ay.fill(self.h, y, s);
        let norm = 2.0 * PI * s * s;
        let k = a * norm;
        let two_over_s = 2.0 / s;
        // Upper triangle of JᵀWJ in a flat array (the compiler keeps it in
        // registers), then JᵀWr and χ².
        let mut n = [0.0f64; 15];
        let mut g = [0.0f64; 5];
        let mut chi2 = 0.0;
        let (fx, dfx, sfx) = (
            &self.ax.f[..self.w],
            &self.ax.dc[..self.w],
            &self.ax.ds[..self.w],
        );
        for j in 0..self.h {
            let (fy, dfy, sfy) = (self.ay.f[j], self.ay.dc[j], self.ay.ds[j]);
            let vrow = &self.values[j * self.w..(j + 1) * self.w];
            let wrow = &self.weights[j * self.w..(j + 1) * self.w];
            for i in 0..self.w {
                let wt = wrow[i];
                let gx = fx[i] * fy;
                let r = vrow[i] - (b + k * gx);
                let j0 = k * dfx[i] * fy;
                let j1 = k * fx[i] * dfy;
                let j2 = norm * gx;
                let j4 = k * (two_over_s * gx + sfx[i] * fy + fx[i] * sfy);
                let jv = [j0, j1, j2, 1.0, j4];
                let mut idx = 0;
                for u in 0..5 {
                    let wu = wt * jv[u];
                    g[u] += wu * r;
                    for v in u..5 {
                        n[idx] += wu * jv[v];
                        idx += 1;
                    }
                }
                chi2 += wt * r * r;
            }
        }
        Some(evaluation(unpack::<5>(&n), V5::from_column_slice(&g), chi2))
    }

    fn project(&self, mut p: V5) -> V5 {
        p[4] = p[4].clamp(self.min_sigma, self.max_sigma);
        p
    }

    fn converged(&self, step: &Step<'_, 5>) -> bool {
        let (d, p) = (step.to - step.from, step.from);
        d[0].abs() < self.tol
            && d[1].abs() < self.tol
            && d[4].abs() < self.tol
            && d[2].abs() <= self.tol * p[2].abs().max(1.0)
            && d[3].abs() <= self.tol * p[3].abs().max(1.0)
    }
}

/// The elliptical model `b + A·∫∫ exp(−½(a dx² + 2β dx dy + c dy²))`, pixel
/// integrals by Gauss–Legendre quadrature. Parameters `(x, y, A, b, a, β, c)`.
struct Elliptical<'a> {
    w: usize,
    h: usize,
    values: &'a [f64],
    weights: &'a [f64],
    nodes: &'a [(f64, f64)],
    /// Bounds on the eigenvalues of the inverse covariance: 1/max_σ², 1/min_σ².
    min_eig: f64,
    max_eig: f64,
    tol: f64,
}

impl Elliptical<'_> {
    fn eigen(a: f64, b: f64, c: f64) -> (f64, f64) {
        let m = 0.5 * (a + c);
        let d = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        (m - d, m + d)
    }
}

impl LeastSquares<7> for Elliptical<'_> {
    fn evaluate(&mut self, p: &V7) -> Option<Evaluated<7>> {
        let (x, y, amp, bg, a, b, c) = (p[0], p[1], p[2], p[3], p[4], p[5], p[6]);
        if !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (e_lo, e_hi) = Self::eigen(a, b, c);
        // Outside the feasible shapes: reported as a failed trial (LM damps more).
        if !(e_lo >= self.min_eig * 0.999_999 && e_hi <= self.max_eig * 1.000_001) {
            return None;
        }
        let mut n = [0.0f64; 28];
        let mut g = [0.0f64; 7];
        let mut chi2 = 0.0;
        for j in 0..self.h {
            for i in 0..self.w {
                let idx = j * self.w + i;
                let wt = self.weights[idx];
                if wt == 0.0 {
                    continue;
                }
                let (mut s0, mut sx, mut sy, mut sa, mut sb, mut sc) =
                    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
                for &(oy, wy) in self.nodes {
                    let dy = j as f64 + oy - y;
                    for &(ox, wx) in self.nodes {
                        let dx = i as f64 + ox - x;
                        let q = a * dx * dx + 2.0 * b * dx * dy + c * dy * dy;
                        let e = wx * wy * (-0.5 * q).exp();
                        s0 += e;
                        sx += e * (a * dx + b * dy);
                        sy += e * (b * dx + c * dy);
                        sa += e * dx * dx;
                        sb += e * dx * dy;
                        sc += e * dy * dy;
                    }
                }
                let r = self.values[idx] - (bg + amp * s0);
                let jv = [
                    amp * sx,
                    amp * sy,
                    s0,
                    1.0,
                    -0.5 * amp * sa,
                    -amp * sb,
                    -0.5 * amp * sc,
                ];
                let mut k = 0;
                for u in 0..7 {
                    let wu = wt * jv[u];
                    g[u] += wu * r;
                    for v in u..7 {
                        n[k] += wu * jv[v];
                        k += 1;
                    }
                }
                chi2 += wt * r * r;
            }
        }
        Some(evaluation(unpack::<7>(&n), V7::from_column_slice(&g), chi2))
    }

    fn converged(&self, step: &Step<'_, 7>) -> bool {
        let (d, p) = (step.to - step.from, step.from);
        let shape = |k: usize| d[k].abs() <= self.tol * (p[4].abs() + p[6].abs());
        d[0].abs() < self.tol
            && d[1].abs() < self.tol
            && d[2].abs() <= self.tol * p[2].abs().max(1.0)
            && d[3].abs() <= self.tol * p[3].abs().max(1.0)
            && shape(4)
            && shape(5)
            && shape(6)
    }
}

/// A model evaluation with its normal equations (the models build both in one pass).
fn evaluation<const N: usize>(
    jtj: SMatrix<f64, N, N>,
    jtr: SVector<f64, N>,
    chi2: f64,
) -> Evaluated<N> {
    Evaluated {
        cost: chi2,
        normals: Some(NormalEquations { jtj, jtr }),
    }
}

/// Expands a packed upper triangle into a symmetric matrix.
fn unpack<const N: usize>(packed: &[f64]) -> SMatrix<f64, N, N> {
    let mut m = SMatrix::<f64, N, N>::zeros();
    let mut k = 0;
    for u in 0..N {
        for v in u..N {
            m[(u, v)] = packed[k];
            m[(v, u)] = packed[k];
            k += 1;
        }
    }
    m
}

/// Gauss–Legendre nodes and weights on [−½, ½] (weights sum to 1), by Newton
/// iteration on the Legendre polynomial.
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut z = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p1, mut p2) = (1.0f64, 0.0f64);
            for j in 0..n {
                let p3 = p2;
                p2 = p1;
                p1 = ((2 * j + 1) as f64 * z * p2 - j as f64 * p3) / (j + 1) as f64;
            }
            dp = n as f64 * (z * p1 - p2) / (z * z - 1.0);
            let z1 = z;
            z = z1 - p1 / dp;
            if (z - z1).abs() < 1e-15 {
                break;
            }
        }
        if n == 1 {
            z = 0.0;
            dp = 1.0;
        }
        let w = 2.0 / ((1.0 - z * z) * dp * dp);
        out.push((0.5 * z, 0.5 * w));
    }
    out
}

impl GaussFitter {
    /// A fitter with validated parameters.
    pub fn new(params: GaussFitParams) -> Result<Self, Error> {
        params.validate()?;
        let nodes = gauss_legendre(params.quadrature_order);
        Ok(GaussFitter {
            params,
            w: 0,
            h: 0,
            values: Vec::new(),
            base: Vec::new(),
            weights: Vec::new(),
            ax: Axis::default(),
            ay: Axis::default(),
            nodes,
            saturated: 0,
            absolute_weights: false,
            slope: SpotContext {
                background: 0.0,
                gradient_x: 0.0,
                gradient_y: 0.0,
                noise: 0.0,
                saturation: u32::MAX,
            },
        })
    }

    /// The parameters.
    pub fn params(&self) -> &GaussFitParams {
        &self.params
    }

    fn load<P: Pixel>(&mut self, view: ImageView<'_, P>, ctx: &SpotContext) {
        self.w = view.width();
        self.h = view.height();
        let n = self.w * self.h;
        self.values.clear();
        self.base.clear();
        self.saturated = 0;
        for row in view.rows() {
            for p in row {
                let v = p.to_u32();
                let sat = v >= ctx.saturation;
                self.saturated += sat as usize;
                self.values.push(v as f64);
                self.base.push(if sat && self.params.censor_saturated {
                    0.0
                } else {
                    1.0
                });
            }
        }
        self.weights.clear();
        self.weights.extend_from_slice(&self.base[..n]);
        self.absolute_weights = false;
        self.subtract_slope(ctx);
    }

    /// Removes the known background slope (the plane minus its centre value),
    /// so the model's constant `b` is the background at the cut-out's centre.
    fn subtract_slope(&mut self, ctx: &SpotContext) {
        self.slope = *ctx;
        if ctx.has_slope() {
            for j in 0..self.h {
                for i in 0..self.w {
                    self.values[j * self.w + i] -= ctx.slope_at(i as f64, j as f64, self.w, self.h);
                }
            }
        }
    }

    /// Fits a floating-point cut-out (row-major, `width × height`): for
    /// calibrated (dark-subtracted, flat-fielded) data. Values `>=
    /// ctx.saturation` are censored like saturated pixels; NaN values are
    /// excluded. An empty or mis-sized buffer is [`FitFailure::TooFewPixels`].
    pub fn fit_f64(
        &mut self,
        data: &[f64],
        width: usize,
        height: usize,
        ctx: &SpotContext,
        start: Option<&InitialGuess>,
    ) -> Result<GaussFit, FitFailure> {
        let n_px = width.checked_mul(height).unwrap_or(0);
        if n_px == 0 || data.len() != n_px {
            return Err(FitFailure::TooFewPixels { used: 0, needed: 7 });
        }
        self.w = width;
        self.h = height;
        self.values.clear();
        self.base.clear();
        self.saturated = 0;
        let sat = ctx.saturation as f64;
        for &v in data {
            let is_sat = v >= sat;
            self.saturated += is_sat as usize;
            let ok = v.is_finite() && !(is_sat && self.params.censor_saturated);
            self.values.push(if v.is_finite() { v } else { 0.0 });
            self.base.push(if ok { 1.0 } else { 0.0 });
        }
        self.weights.clear();
        self.weights.extend_from_slice(&self.base);
        self.absolute_weights = false;
        self.subtract_slope(ctx);
        let b0 = if ctx.background.is_finite() {
            ctx.background
        } else {
            let mut ring: Vec<f64> = (0..n_px)
                .filter(|&k| {
                    let (i, j) = (k % width, k / width);
                    (i == 0 || j == 0 || i + 1 == width || j + 1 == height) && data[k].is_finite()
                })
                .map(|k| data[k])
                .collect();
            crate::math::median_in_place(&mut ring).unwrap_or(0.0)
        };
        self.fit_loaded(ctx, b0, start)
    }

    /// Fits `view` (see the [module docs](self)). `start`: an explicit starting
    /// point, or `None` for the moments.
    pub fn fit<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        ctx: &SpotContext,
        start: Option<&InitialGuess>,
    ) -> Result<GaussFit, FitFailure> {
        self.load(view, ctx);
        let b0 = background_or_ring(view, ctx);
        self.fit_loaded(ctx, b0, start)
    }

    /// Fits with caller-supplied per-pixel weights (row-major, `width × height`,
    /// 1/variance in 1/DN²; 0 excludes a pixel). Saturated pixels are still
    /// censored when [`GaussFitParams::censor_saturated`] is set. The
    /// [`GaussFitParams::weighting`] rule is not applied on top.
    pub fn fit_weighted<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        ctx: &SpotContext,
        weights: &[f64],
        start: Option<&InitialGuess>,
    ) -> Result<GaussFit, FitFailure> {
        let n = view.width() * view.height();
        if weights.len() != n {
            return Err(FitFailure::BadWeights(format!(
                "{} weights for a {}x{} cut-out",
                weights.len(),
                view.width(),
                view.height()
            )));
        }
        if let Some(bad) = weights.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
            return Err(FitFailure::BadWeights(format!(
                "weight {bad} is not finite and >= 0"
            )));
        }
        self.load(view, ctx);
        for (b, w) in self.base.iter_mut().zip(weights) {
            *b *= w;
        }
        self.weights.clear();
        self.weights.extend_from_slice(&self.base);
        self.absolute_weights = true;
        let b0 = background_or_ring(view, ctx);
        // Caller weights are final: no model-based re-weighting.
        let saved = self.params.weighting;
        self.params.weighting = Weighting::Uniform;
        let out = self.fit_loaded(ctx, b0, start);
        self.params.weighting = saved;
        out
    }

    /// Starting point from moments: peak, half-maximum centroid and area.
    fn moments(&self, b0: f64) -> V5 {
        let (w, h) = (self.w, self.h);
        let (mut vmax, mut imax) = (f64::NEG_INFINITY, 0);
        for (k, &v) in self.values.iter().enumerate() {
            if v > vmax {
                vmax = v;
                imax = k;
            }
        }
        let amp = (vmax - b0).max(1e-9);
        let half = b0 + 0.5 * amp;
        let (mut s0, mut sx, mut sy, mut count) = (0.0, 0.0, 0.0, 0usize);
        for j in 0..h {
            for i in 0..w {
                let d = self.values[j * w + i] - b0;
                if self.values[j * w + i] >= half {
                    s0 += d;
                    sx += d * i as f64;
                    sy += d * j as f64;
                    count += 1;
                }
            }
        }
        let (x0, y0) = if s0 > 0.0 {
            (sx / s0, sy / s0)
        } else {
            ((imax % w) as f64, (imax / w) as f64)
        };
        // The half-maximum contour of a Gaussian encloses π·2ln2·σ².
        let sigma = (count as f64 / (2.0 * PI * LN_2)).sqrt();
        let sigma = sigma.clamp(
            self.params.min_sigma.max(0.5),
            self.params
                .max_sigma
                .min(0.5 * w.max(h) as f64)
                .max(self.params.min_sigma.max(0.5)),
        );
        V5::new(x0, y0, amp, b0, sigma)
    }

    fn circular<'a>(
        w: usize,
        h: usize,
        values: &'a [f64],
        weights: &'a [f64],
        ax: &'a mut Axis,
        ay: &'a mut Axis,
        params: &GaussFitParams,
    ) -> Circular<'a> {
        Circular {
            w,
            h,
            values,
            weights,
            ax,
            ay,
            min_sigma: params.min_sigma,
            max_sigma: params.max_sigma,
            tol: params.tolerance,
        }
    }

    /// Recomputes `weights = base / variance(model)` for Poisson weighting.
    fn reweight(&mut self, model: impl Fn(usize, usize) -> f64) {
        if let Weighting::Poisson {
            gain,
            read_noise,
            bias,
        } = self.params.weighting
        {
            let r2 = read_noise * read_noise;
            for j in 0..self.h {
                for i in 0..self.w {
                    let k = j * self.w + i;
                    let mu = model(i, j) + self.slope.slope_at(i as f64, j as f64, self.w, self.h);
                    let var = r2 + (mu - bias).max(0.0) / gain;
                    self.weights[k] = self.base[k] / var;
                }
            }
            self.absolute_weights = true;
        }
    }

    /// Fits the loaded cut-out: the circular model (with its re-weighting
    /// passes), then the elliptical one from it when asked for.
    fn fit_loaded(
        &mut self,
        ctx: &SpotContext,
        b0: f64,
        start: Option<&InitialGuess>,
    ) -> Result<GaussFit, FitFailure> {
        let n_par = match self.params.model {
            GaussModel::Circular => 5,
            GaussModel::Elliptical => 7,
        };
        let used = self.weights.iter().filter(|w| **w > 0.0).count();
        let needed = n_par + 2;
        if used < needed {
            return Err(FitFailure::TooFewPixels { used, needed });
        }
        let p0 = self.start_point(b0, start);
        let (circ, iterations) = self.fit_circular(p0)?;
        self.check_inside(&circ.p)?;
        let fit = Fitted {
            ctx,
            used,
            n_par,
            iterations,
        };
        let mut fit = match self.params.model {
            GaussModel::Circular => self.circular_result(&circ, &fit)?,
            GaussModel::Elliptical => self.fit_elliptical(&circ.p, &fit)?,
        };
        fit.flags.set_if(Flags::NOT_CONVERGED, !fit.converged);
        fit.flags.set_if(Flags::SATURATED, self.saturated > 0);
        fit.flags.set_if(Flags::FEW_SAMPLES, used < 3 * n_par);
        Ok(fit)
    }

    /// The moments' start, with the caller's explicit values over them.
    fn start_point(&self, b0: f64, start: Option<&InitialGuess>) -> V5 {
        let mut p0 = self.moments(b0);
        if let Some(s) = start {
            p0[0] = s.x;
            p0[1] = s.y;
            if let Some(a) = s.amplitude {
                p0[2] = a;
            }
            if let Some(b) = s.background {
                p0[3] = b;
            }
            if let Some(sg) = s.sigma {
                p0[4] = sg;
            }
        }
        p0
    }

    /// The circular fit from `p0`, re-weighted and re-fitted
    /// [`GaussFitParams::reweight_passes`] times with Poisson weights; the
    /// iterations of all passes.
    fn fit_circular(&mut self, p0: V5) -> Result<(Solution<5>, usize), FitFailure> {
        let max_iter = self.params.max_iterations;
        let (w, h) = (self.w, self.h);
        let mut circ = {
            let mut m = Self::circular(
                w,
                h,
                &self.values,
                &self.weights,
                &mut self.ax,
                &mut self.ay,
                &self.params,
            );
            levenberg_marquardt(&mut m, p0, max_iter)?
        };
        let mut iterations = circ.iterations;
        let passes = match self.params.weighting {
            Weighting::Uniform => 0,
            Weighting::Poisson { .. } => self.params.reweight_passes,
        };
        for _ in 0..passes {
            let p = circ.p;
            let (two_pi_s2, amp, bg) = (2.0 * PI * p[4] * p[4], p[2], p[3]);
            let s = p[4];
            self.reweight(|i, j| {
                bg + amp
                    * two_pi_s2
                    * crate::math::gauss_pixel_fraction(i as f64, p[0], s)
                    * crate::math::gauss_pixel_fraction(j as f64, p[1], s)
            });
            let mut m = Self::circular(
                w,
                h,
                &self.values,
                &self.weights,
                &mut self.ax,
                &mut self.ay,
                &self.params,
            );
            circ = levenberg_marquardt(&mut m, p, max_iter)?;
            iterations += circ.iterations;
        }
        Ok((circ, iterations))
    }

    /// [`FitFailure::Diverged`] unless the centre `(p[0], p[1])` lies within a
    /// pixel of the cut-out and the amplitude `p[2]` is positive.
    fn check_inside<const N: usize>(&self, p: &SVector<f64, N>) -> Result<(), FitFailure> {
        let (w, h) = (self.w as f64, self.h as f64);
        let (x, y) = (p[0], p[1]);
        if x > -1.0 && y > -1.0 && x < w && y < h && p[2] > 0.0 {
            Ok(())
        } else {
            Err(FitFailure::Diverged {
                x,
                y,
                amplitude: p[2],
            })
        }
    }

    /// The result of the circular model.
    fn circular_result(&self, circ: &Solution<5>, f: &Fitted<'_>) -> Result<GaussFit, FitFailure> {
        let p = circ.p;
        let scale = self.cov_scale(f.ctx, circ.cost, f.used, f.n_par);
        let cov = circ.normals.jtj.try_inverse().ok_or(FitFailure::Singular)?;
        let s = p[4];
        Ok(GaussFit {
            x: p[0],
            y: p[1],
            amplitude: p[2],
            background: p[3],
            sigma: s,
            sigma_major: s,
            sigma_minor: s,
            angle: 0.0,
            flux: p[2] * 2.0 * PI * s * s,
            std_x: std_of(cov[(0, 0)], scale),
            std_y: std_of(cov[(1, 1)], scale),
            std_amplitude: std_of(cov[(2, 2)], scale),
            iterations: f.iterations,
            converged: circ.converged,
            pixels_used: f.used,
            censored: self.censored(),
            chi2: circ.cost,
            flags: Flags::NONE,
        })
    }

    /// The elliptical start from the circular fit `p`: the shape of the
    /// second moments, or the circle's width (clamped to the bounds) when
    /// that shape is outside them.
    fn elliptical_start(&self, p: &V5) -> V7 {
        let s2 = p[4] * p[4];
        let inv = 1.0 / s2;
        let mut q0 = V7::from_column_slice(&[p[0], p[1], p[2], p[3], inv, 0.0, inv]);
        let bounds = |x: f64| x.clamp(self.params.min_sigma, self.params.max_sigma);
        // Start from the shape of the second moments (this
        // parameterisation has no degeneracy at circularity).
        let (ma, mb, mc) = self.moment_shape(p);
        if ma.is_finite() {
            q0[4] = ma;
            q0[5] = mb;
            q0[6] = mc;
        }
        let (e_lo, e_hi) = Elliptical::eigen(q0[4], q0[5], q0[6]);
        let (lo, hi) = self.eigen_bounds();
        if !(e_lo >= lo && e_hi <= hi) {
            let b = 1.0 / (bounds(p[4]) * bounds(p[4]));
            q0[4] = b;
            q0[5] = 0.0;
            q0[6] = b;
        }
        q0
    }

    /// Bounds on the eigenvalues of the inverse covariance: `1/max_σ²`, `1/min_σ²`.
    fn eigen_bounds(&self) -> (f64, f64) {
        (
            1.0 / (self.params.max_sigma * self.params.max_sigma),
            1.0 / (self.params.min_sigma * self.params.min_sigma),
        )
    }

    /// The elliptical fit from the circular one at `p`, and its result.
    fn fit_elliptical(&self, p: &V5, f: &Fitted<'_>) -> Result<GaussFit, FitFailure> {
        let q0 = self.elliptical_start(p);
        let (lo, hi) = self.eigen_bounds();
        let ell = {
            let mut m = Elliptical {
                w: self.w,
                h: self.h,
                values: &self.values,
                weights: &self.weights,
                nodes: &self.nodes,
                min_eig: lo,
                max_eig: hi,
                tol: self.params.tolerance,
            };
            levenberg_marquardt(&mut m, q0, self.params.max_iterations)?
        };
        let q = ell.p;
        self.check_inside(&q)?;
        let cov = ell.normals.jtj.try_inverse().ok_or(FitFailure::Singular)?;
        let scale = self.cov_scale(f.ctx, ell.cost, f.used, f.n_par);
        let (e_lo, e_hi) = Elliptical::eigen(q[4], q[5], q[6]);
        let major = 1.0 / e_lo.sqrt();
        let minor = 1.0 / e_hi.sqrt();
        // The major axis is the eigenvector of the smallest eigenvalue
        // of the inverse covariance [[a, β], [β, c]].
        let mut angle = 0.5 * (-2.0 * q[5]).atan2(q[6] - q[4]);
        if (major - minor).abs() <= 1e-12 * major {
            angle = 0.0;
        }
        if angle <= -PI / 2.0 {
            angle += PI;
        }
        Ok(GaussFit {
            x: q[0],
            y: q[1],
            amplitude: q[2],
            background: q[3],
            sigma: (major * minor).sqrt(),
            sigma_major: major,
            sigma_minor: minor,
            angle,
            flux: q[2] * 2.0 * PI * major * minor,
            std_x: std_of(cov[(0, 0)], scale),
            std_y: std_of(cov[(1, 1)], scale),
            std_amplitude: std_of(cov[(2, 2)], scale),
            iterations: f.iterations + ell.iterations,
            converged: ell.converged,
            pixels_used: f.used,
            censored: self.censored(),
            chi2: ell.cost,
            flags: Flags::NONE,
        })
    }

    /// Inverse covariance `(a, β, c)` of the positive residual above the
    /// circular fit's background, near the spot (inside ~2σ): a starting shape.
    fn moment_shape(&self, p: &V5) -> (f64, f64, f64) {
        let (x0, y0, bg, s) = (p[0], p[1], p[3], p[4]);
        let r2max = 4.0 * s * s;
        let (mut m0, mut mxx, mut mxy, mut myy) = (0.0, 0.0, 0.0, 0.0);
        for j in 0..self.h {
            for i in 0..self.w {
                let k = j * self.w + i;
                let (dx, dy) = (i as f64 - x0, j as f64 - y0);
                if dx * dx + dy * dy > r2max {
                    continue;
                }
                let d = (self.values[k] - bg).max(0.0);
                m0 += d;
                mxx += d * dx * dx;
                mxy += d * dx * dy;
                myy += d * dy * dy;
            }
        }
        if m0 <= 0.0 {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        // A circular window of radius 2σ keeps ~0.59 of the second moment of a
        // Gaussian (1 − (1 + 2)·e^{−2}): rescale so a circular spot starts at σ,
        // and keep the measured anisotropy. Minus the pixel's own 1/12.
        let k = 1.0 / (1.0 - 3.0 * (-2.0f64).exp());
        let (cxx, cxy, cyy) = (
            (k * mxx / m0 - 1.0 / 12.0).max(0.25 * s * s),
            k * mxy / m0,
            (k * myy / m0 - 1.0 / 12.0).max(0.25 * s * s),
        );
        let det = cxx * cyy - cxy * cxy;
        if det.is_nan() || det <= 0.0 {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        (cyy / det, -cxy / det, cxx / det)
    }

    fn censored(&self) -> usize {
        if self.params.censor_saturated {
            self.saturated
        } else {
            0
        }
    }

    fn cov_scale(&self, ctx: &SpotContext, chi2: f64, used: usize, n_par: usize) -> f64 {
        let residual = chi2 / (used.saturating_sub(n_par)).max(1) as f64;
        match self.params.uncertainty {
            Uncertainty::Residual => residual,
            Uncertainty::KnownNoise => {
                if self.absolute_weights {
                    1.0
                } else {
                    ctx.known_noise().map(|s| s * s).unwrap_or(residual)
                }
            }
        }
    }
}

/// What the result of either model needs from the fit so far.
struct Fitted<'a> {
    ctx: &'a SpotContext,
    /// Pixels with a positive weight.
    used: usize,
    /// Parameters of the requested model.
    n_par: usize,
    /// Iterations of the circular fit (all passes).
    iterations: usize,
}

fn std_of(var: f64, scale: f64) -> Option<f64> {
    let v = var * scale;
    (v.is_finite() && v >= 0.0).then(|| v.sqrt())
}

#[cfg(test)]
#[path = "gauss_tests.rs"]
mod tests;
