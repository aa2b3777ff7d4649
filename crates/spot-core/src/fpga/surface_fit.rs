//! The distance-weighted quadratic surface fit (paper 2 eqs. 11–19), in f64.
//!
//! # The algorithm, step by step (the fixed-point model mirrors every step)
//!
//! On the `n × n` ROI with LUT coordinates `(u_i, v_j)` (origin per
//! [`crate::fpga::roi_fifo::RoiPlacement`]) and the per-pixel background `b`:
//!
//! 1. **Samples.** `y = I` for [`FitModel::Intensity`] (eq. 13 as printed) or
//!    `y = ln(I − b)` for [`FitModel::LogIntensity`] (Caruana / Guo: the log of a
//!    Gaussian is exactly the quadratic of eq. 13, so the fit has no model bias).
//!    The log fit uses only pixels with `I − b ≥ log_floor`; saturated pixels are
//!    left out when `exclude_saturated` (a clipped top is not the model).
//! 2. **Weights.** Eq. (18) `w = exp(−d²/2σ²)` with `d` the distance to the weight
//!    centre `c`. Eq. (17) multiplies *both* the design matrix and `b` by `w` and
//!    solves ordinary least squares, so the weight each residual² really gets is
//!    `W = w² = exp(−d²/σ²)` (NOTES paper-2 item 2) — written explicitly here:
//!    `W_ij = exp(−(u_i − c_x)²·κ_x) · exp(−(v_j − c_y)²·κ_y)` with `κ = 1/σ²`.
//!    For the log fit, Guo's inverse-variance weights are `(I − b)² ∝
//!    exp(−d²/σ_spot²)`, i.e. exactly this `W` with σ = the spot's σ and `c` = its
//!    centre: the paper's distance weighting *is* the optimal weighting of the log
//!    fit once σ and `c` track the spot.
//! 3. **Normal equations.** `M = Σ W φφᵀ`, `r = Σ W φ y`, φ = [1, u, v, u², uv, v²]
//!    (6×6, the paper's `A₁ᵀA₁` and `A₁ᵀb`), solved by LDLᵀ without pivoting
//!    (M is symmetric positive definite whenever six or more non-degenerate
//!    pixels carry weight).
//! 4. **Centre.** Eq. (15): `u* = (a₄a₂ − 2a₅a₁)/Δ`, `v* = (a₄a₁ − 2a₃a₂)/Δ`,
//!    `Δ = 4a₃a₅ − a₄²`; eq. (16): centre = origin + (u*, v*).
//! 5. **Validity** (NOTES item 4): `Δ > 0`, `a₃ < 0` (a maximum, not a saddle or a
//!    minimum), and the centre within `max_offset` of the seed on each axis
//!    (eq. 16's u, v from the initial estimate). Otherwise — or when the system is
//!    singular — the spot falls back to the background-subtracted centroid of
//!    the ROI (the seed when nothing is above the background or every pixel is
//!    saturated: an over-exposed disc larger than the ROI) and is flagged
//!    [`Flags::FALLBACK`].
//! 6. **Iteration** (NOTES item 3): with `recenter`, the next pass centres the
//!    weights on `(u*, v*)`; with `sigma_from_fit` (log model) it takes
//!    `κ_x = −2a₃`, `κ_y = −2a₅` from the fitted curvature. A fixed number of
//!    passes (fixed latency in hardware); the last pass is reported.
//! 7. **Uncertainty** (not in the paper): the per-axis 1σ of the centre from
//!    the last pass's covariance and weighted residuals ([`centre_std`]), so
//!    each spot carries `Spot::sigma_x`, `Spot::sigma_y`.
//!
//! The background `b` is per pixel (the ROI's ring plane by default, see
//! [`crate::fpga::local_background`]).
//!
//! σ of the first pass: [`SigmaSource::GreyStd`] is eq. (19) as printed — the
//! grey-level standard deviation of the previous frame's ROI, a grey value used
//! as a length (NOTES item 1; it makes every weight ≈ 1);
//! [`SigmaSource::SecondMoment`] (default) is the intensity-weighted second
//! moment `σ² = Σ(I−b)₊d² / (2Σ(I−b)₊)` of the current ROI about the seed.

use crate::error::{Error, check};
use crate::fpga::lut::CoordLut;
use crate::fpga::roi_fifo::RoiWindow;
use crate::geom::Point;
use crate::spot::Flags;

/// What the quadratic of eq. (13) is fitted to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum FitModel {
    /// The grey values themselves (paper 2 as printed): a quadratic is a good
    /// model of a Gaussian only within about ±1σ, which biases the centre towards
    /// the window centre ("pixel locking").
    Intensity,
    /// `ln(I − b)` (Caruana; Guo's weighting): exact for a Gaussian spot.
    LogIntensity,
}

/// Where σ of the first pass comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum SigmaSource {
    /// Always `sigma_init`.
    Fixed,
    /// Eq. (19): the grey-level standard deviation of the previous frame's ROI
    /// (`sigma_init` when there is none).
    GreyStd,
    /// The intensity-weighted second moment of the current ROI about the seed.
    SecondMoment,
}

/// Parameters of the surface fit.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct SurfaceFitParams {
    /// Intensity (eq. 13 as printed) or log-intensity (default).
    pub model: FitModel,
    /// Number of weighted solves (1 = the paper's single pass). 1..=8.
    pub passes: u32,
    /// Re-centre the weights on the previous pass's centre.
    pub recenter: bool,
    /// σ of the first pass.
    pub sigma_source: SigmaSource,
    /// σ in pixels for [`SigmaSource::Fixed`] and eq. (19)'s first frame.
    pub sigma_init: f64,
    /// Smallest weight σ, pixels (the clamp keeps the system well-posed).
    pub sigma_min: f64,
    /// Largest weight σ, pixels.
    pub sigma_max: f64,
    /// Log model: take the next pass's σ from the fitted curvature.
    pub sigma_from_fit: bool,
    /// Enforce NOTES item 4's checks (maximum, |u|,|v| ≤ max_offset).
    pub validity_checks: bool,
    /// Largest accepted distance of the centre from the seed, per axis, pixels
    /// (NOTES item 4: |u|, |v| ≤ 1 from the initial estimate).
    pub max_offset: f64,
    /// Log model: smallest `I − b` used, stream DN (≥ 1: the log needs a positive
    /// argument).
    pub log_floor: u32,
    /// Leave saturated pixels out of the fit.
    pub exclude_saturated: bool,
}

impl Default for SurfaceFitParams {
    fn default() -> Self {
        SurfaceFitParams {
            model: FitModel::LogIntensity,
            passes: 3,
            recenter: true,
            sigma_source: SigmaSource::SecondMoment,
            sigma_init: 2.0,
            sigma_min: 0.75,
            sigma_max: 6.0,
            sigma_from_fit: true,
            validity_checks: true,
            max_offset: 1.0,
            log_floor: 1,
            exclude_saturated: true,
        }
    }
}

impl SurfaceFitParams {
    /// Eqs. (11)–(19) as printed: intensity quadratic, one pass centred on the
    /// integer seed, σ from eq. (19), no validity checks, saturated pixels kept.
    pub fn paper_exact() -> Self {
        SurfaceFitParams {
            model: FitModel::Intensity,
            passes: 1,
            recenter: false,
            sigma_source: SigmaSource::GreyStd,
            sigma_init: 2.0,
            sigma_min: 0.75,
            sigma_max: 1024.0,
            sigma_from_fit: false,
            validity_checks: false,
            max_offset: 1.0,
            log_floor: 1,
            exclude_saturated: false,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("fit.passes", self.passes as usize, 1, 8)?;
        check::in_range("fit.sigma_min", self.sigma_min, 0.5, 1024.0)?;
        check::in_range("fit.sigma_max", self.sigma_max, self.sigma_min, 1024.0)?;
        check::in_range("fit.sigma_init", self.sigma_init, 0.5, 1024.0)?;
        check::in_range("fit.max_offset", self.max_offset, 0.0, 4.0)?;
        check::int_in_range("fit.log_floor", self.log_floor as usize, 1, 1 << 15)?;
        Ok(())
    }
}

/// What a fit needs besides its parameters.
#[derive(Clone, Copy, Debug)]
pub struct FitInput<'a> {
    /// The ROI's stream values, row-major, `n × n`.
    pub pixels: &'a [u32],
    /// Where the ROI is.
    pub window: RoiWindow,
    /// The seed (weight centre of the first pass), frame coordinates, as the
    /// shared seed format delivers it (a multiple of 1/256).
    pub seed: Point,
    /// Background of each ROI pixel (row-major, `n²` values), stream units: the
    /// ring plane of [`crate::fpga::local_background`] or the frame level.
    pub background: &'a [i32],
    /// Saturation level, stream units.
    pub saturation: u32,
    /// Eq. (19)'s grey-level standard deviation of this spot's previous ROI.
    pub prev_grey_std: Option<f64>,
}

/// The outcome of one fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOutput {
    /// Centre column, frame coordinates (the fit's or the fallback's).
    pub x: f64,
    /// Centre row.
    pub y: f64,
    /// Spot σ along x, pixels (log fit: from the curvature; otherwise the weight σ).
    pub sigma_x: f64,
    /// Spot σ along y.
    pub sigma_y: f64,
    /// Estimated 1σ uncertainty of `x`, pixels ([`centre_std`]; `None` for a
    /// fallback or when fewer than seven pixels were fitted).
    pub std_x: Option<f64>,
    /// Estimated 1σ uncertainty of `y`, pixels.
    pub std_y: Option<f64>,
    /// Amplitude above the background at the centre, stream units.
    pub peak: f64,
    /// Σ (I − b)₊ over the ROI, stream units.
    pub flux: f64,
    /// SATURATED / BORDER / FALLBACK as applicable.
    pub flags: Flags,
    /// The grey-level standard deviation of this ROI (eq. 19, for the next frame).
    pub grey_std: f64,
    /// Coefficients a₀..a₅ of the last pass (NaN after a singular solve).
    pub coeffs: [f64; 6],
    /// Why the fallback was taken, when it was.
    pub fallback_reason: Option<FallbackReason>,
}

/// Why a fit fell back to the centroid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FallbackReason {
    /// Fewer than six usable pixels.
    FewPixels,
    /// The normal matrix was singular: a pivot at or below [`DEGENERATE`] times
    /// the largest diagonal entry.
    Singular,
    /// Not a maximum: Δ = 4a₃a₅ − a₄² at rounding level (no isolated extremum),
    /// or, with validity checks, Δ ≤ 0 or a₃ ≥ 0.
    NotAMaximum,
    /// |u*| or |v*| > max_offset.
    OutOfRange,
    /// Fixed-point model only: a solver signal saturated.
    Clipped,
}

/// LDLᵀ solve of the symmetric 6×6 system (lower triangle of `m` used); `None`
/// when a pivot is not positive. The fixed-point model runs the same recurrences.
pub fn ldlt_solve(m: &[[f64; 6]; 6], r: &[f64; 6]) -> Option<[f64; 6]> {
    let mut e = [[0.0f64; 6]; 6];
    let mut l = [[0.0f64; 6]; 6];
    let mut rd = [0.0f64; 6];
    let scale = (0..6).map(|i| m[i][i].abs()).fold(0.0, f64::max);
    for j in 0..6 {
        for i in j..6 {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * e[j][k];
            }
            e[i][j] = s;
        }
        let d = e[j][j];
        // `d <= …` would let a NaN pivot through; this form rejects it.
        if d.is_nan() || d <= DEGENERATE * scale {
            return None;
        }
        rd[j] = 1.0 / d;
        for i in j + 1..6 {
            l[i][j] = e[i][j] * rd[j];
        }
    }
    let mut z = [0.0f64; 6];
    for i in 0..6 {
        let mut s = r[i];
        for k in 0..i {
            s -= l[i][k] * z[k];
        }
        z[i] = s;
    }
    let mut a = [0.0f64; 6];
    for i in (0..6).rev() {
        let mut s = z[i] * rd[i];
        for k in i + 1..6 {
            s -= l[k][i] * a[k];
        }
        a[i] = s;
    }
    Some(a)
}

/// Relative size of a pivot (against the largest diagonal entry) and of
/// Δ = 4a₃a₅ − a₄² (against max(1, a₀²)) at or below which the system, or eq. (15),
/// is treated as singular, even without validity checks.
pub const DEGENERATE: f64 = 9.313_225_746_154_785e-10; // 2^−30, as the fixed model's shift

/// The extremum of eq. (13) by eq. (15): `(u*, v*, Δ)`.
pub fn quadratic_centre(a: &[f64; 6]) -> (f64, f64, f64) {
    let det = 4.0 * a[3] * a[5] - a[4] * a[4];
    let u = (a[4] * a[2] - 2.0 * a[5] * a[1]) / det;
    let v = (a[4] * a[1] - 2.0 * a[3] * a[2]) / det;
    (u, v, det)
}

/// `max(I − b, 0)` of one pixel.
#[inline]
pub fn above(p: u32, b: i32) -> u64 {
    (i64::from(p) - i64::from(b)).max(0) as u64
}

/// The 1σ uncertainty of the centre `(u*, v*)` of eq. (15), from the last pass.
///
/// The weighted least-squares coefficients have covariance `s²·M⁻¹` with
/// `M = Σ W φφᵀ` and `s² = Σ W r² / (n − 6)` the weighted residual variance (for
/// the log fit the weights are, once σ and the centre track the spot, inverse
/// variances up to a constant, which `s²` absorbs). The centre is the zero of the
/// gradient `g = (a₁ + 2a₃u + a₄v, a₂ + a₄u + 2a₅v)`, so `δ(u*, v*) = −H⁻¹·δg`
/// with the Hessian `H = [[2a₃, a₄], [a₄, 2a₅]]` and `δg = G·δa`,
/// `G = [[0, 1, 0, 2u, v, 0], [0, 0, 1, 0, u, 2v]]`:
/// `Cov(u*, v*) = s²·H⁻¹ (G M⁻¹ Gᵀ) H⁻ᵀ`. `m` needs its lower triangle only;
/// `None` when `dof` is 0 or the system is singular.
pub fn centre_std(
    m: &[[f64; 6]; 6],
    a: &[f64; 6],
    u: f64,
    v: f64,
    chi2: f64,
    dof: usize,
) -> Option<(f64, f64)> {
    if dof == 0 || !chi2.is_finite() || chi2 < 0.0 {
        return None;
    }
    let s2 = chi2 / dof as f64;
    let g = [
        [0.0, 1.0, 0.0, 2.0 * u, v, 0.0],
        [0.0, 0.0, 1.0, 0.0, u, 2.0 * v],
    ];
    let x0 = ldlt_solve(m, &g[0])?;
    let x1 = ldlt_solve(m, &g[1])?;
    let dot = |p: &[f64; 6], q: &[f64; 6]| p.iter().zip(q).map(|(a, b)| a * b).sum::<f64>();
    let (c00, c01, c11) = (
        s2 * dot(&g[0], &x0),
        s2 * dot(&g[0], &x1),
        s2 * dot(&g[1], &x1),
    );
    let (h00, h01, h11) = (2.0 * a[3], a[4], 2.0 * a[5]);
    let det = h00 * h11 - h01 * h01;
    // A singular (or NaN) Hessian has no finite centre covariance.
    if det == 0.0 || det.is_nan() {
        return None;
    }
    // H⁻¹ = [[h11, −h01], [−h01, h00]] / det; Σ = H⁻¹ C H⁻¹ (H symmetric).
    let (i00, i01, i11) = (h11 / det, -h01 / det, h00 / det);
    let vx = i00 * i00 * c00 + 2.0 * i00 * i01 * c01 + i01 * i01 * c11;
    let vy = i01 * i01 * c00 + 2.0 * i01 * i11 * c01 + i11 * i11 * c11;
    (vx.is_finite() && vy.is_finite() && vx >= 0.0 && vy >= 0.0).then(|| (vx.sqrt(), vy.sqrt()))
}

/// The weighted centroid of `(I − b)₊` over the ROI in frame coordinates (the
/// fallback), or the seed when the ROI holds nothing above the background.
pub fn roi_centroid(pixels: &[u32], window: &RoiWindow, background: &[i32], seed: Point) -> Point {
    let n = window.rect.width;
    let (mut s, mut sx, mut sy) = (0u64, 0u64, 0u64);
    for (k, (&p, &b)) in pixels.iter().zip(background).enumerate() {
        let d = above(p, b);
        s += d;
        sx += d * (k % n) as u64;
        sy += d * (k / n) as u64;
    }
    if s == 0 {
        return seed;
    }
    Point::new(
        window.rect.x as f64 + sx as f64 / s as f64,
        window.rect.y as f64 + sy as f64 / s as f64,
    )
}

/// Eq. (19): the grey-level standard deviation of the ROI, `√(ΣI²/n − μ²)`.
pub fn grey_std(pixels: &[u32]) -> f64 {
    let n = pixels.len().max(1) as f64;
    let s: f64 = pixels.iter().map(|&p| p as f64).sum();
    let s2: f64 = pixels.iter().map(|&p| (p as f64) * (p as f64)).sum();
    (s2 / n - (s / n) * (s / n)).max(0.0).sqrt()
}

/// Step 1's products: the fit samples (`I`, or `ln(I − b)` for the log model)
/// and which pixels the fit uses.
struct FitSamples {
    y: [f64; 49],
    usable: [bool; 49],
    count: usize,
}

/// Step 1: samples.
fn sample(input: &FitInput<'_>, params: &SurfaceFitParams) -> FitSamples {
    let mut s = FitSamples {
        y: [0.0; 49],
        usable: [false; 49],
        count: 0,
    };
    for (k, &p) in input.pixels.iter().enumerate() {
        let sat_ok = !params.exclude_saturated || p < input.saturation;
        let (ok, v) = match params.model {
            FitModel::Intensity => (sat_ok, p as f64),
            FitModel::LogIntensity => {
                let d = i64::from(p) - i64::from(input.background[k]);
                let ok = sat_ok && d >= i64::from(params.log_floor);
                (ok, if ok { (d as f64).ln() } else { 0.0 })
            }
        };
        s.usable[k] = ok;
        s.y[k] = v;
        s.count += usize::from(ok);
    }
    s
}

/// κ = 1/σ² clamped to `[1/σ_max², 1/σ_min²]`.
fn clamp_kappa(params: &SurfaceFitParams, k: f64) -> f64 {
    k.clamp(
        1.0 / (params.sigma_max * params.sigma_max),
        1.0 / (params.sigma_min * params.sigma_min),
    )
}

/// κ of the first pass (before the clamp), from the configured σ source; `c`
/// is the weight centre relative to the LUT origin.
fn initial_kappa(
    input: &FitInput<'_>,
    params: &SurfaceFitParams,
    lut: &CoordLut,
    c: (f64, f64),
) -> f64 {
    match params.sigma_source {
        SigmaSource::Fixed => 1.0 / (params.sigma_init * params.sigma_init),
        SigmaSource::GreyStd => {
            let s = input.prev_grey_std.unwrap_or(params.sigma_init);
            1.0 / (s * s)
        }
        SigmaSource::SecondMoment => {
            let n = input.window.rect.width;
            let (mut m0, mut m2) = (0.0, 0.0);
            for (k, &p) in input.pixels.iter().enumerate() {
                let d = above(p, input.background[k]) as f64;
                let du = lut.u(k % n) - c.0;
                let dv = lut.v(k / n) - c.1;
                m0 += d;
                m2 += d * (du * du + dv * dv);
            }
            if m2 > 0.0 {
                2.0 * m0 / m2
            } else {
                1.0 / (params.sigma_init * params.sigma_init)
            }
        }
    }
}

/// What every outcome of a fit reports: flags, flux and eq. (19)'s grey std.
struct RoiSummary<'a> {
    input: &'a FitInput<'a>,
    flags: Flags,
    flux: f64,
    gstd: f64,
}

impl RoiSummary<'_> {
    /// The fallback: the centroid of `(I − b)₊`; a ROI saturated on every pixel
    /// carries no position, so its fallback is the seed.
    fn fallback(&self, reason: FallbackReason, coeffs: [f64; 6], kappa: (f64, f64)) -> FitOutput {
        let input = self.input;
        let (pixels, bg) = (input.pixels, input.background);
        let all_saturated = pixels.iter().all(|&p| p >= input.saturation);
        let p = if all_saturated {
            input.seed
        } else {
            roi_centroid(pixels, &input.window, bg, input.seed)
        };
        FitOutput {
            x: p.x,
            y: p.y,
            sigma_x: 1.0 / kappa.0.sqrt(),
            sigma_y: 1.0 / kappa.1.sqrt(),
            std_x: None,
            std_y: None,
            peak: pixels
                .iter()
                .zip(bg)
                .map(|(&p, &b)| above(p, b))
                .max()
                .unwrap_or(0) as f64,
            flux: self.flux,
            flags: self.flags | Flags::FALLBACK,
            grey_std: self.gstd,
            coeffs,
            fallback_reason: Some(reason),
        }
    }
}

/// One pass's separable weights `W = w(u)·w(v)` and normal equations `M a = r`
/// (the lower triangle of `M`).
struct WeightedNormals {
    wx: [f64; 7],
    wy: [f64; 7],
    m: [[f64; 6]; 6],
    r: [f64; 6],
}

impl WeightedNormals {
    fn zero() -> Self {
        WeightedNormals {
            wx: [0.0; 7],
            wy: [0.0; 7],
            m: [[0.0; 6]; 6],
            r: [0.0; 6],
        }
    }
}

/// Steps 2–3 of one pass: the weights at centre `c` with widths `kappa`, and
/// the weighted normal equations of the quadratic.
fn normal_equations(
    lut: &CoordLut,
    n: usize,
    s: &FitSamples,
    c: (f64, f64),
    kappa: (f64, f64),
) -> WeightedNormals {
    let mut q = WeightedNormals::zero();
    for i in 0..n {
        q.wx[i] = (-(lut.u(i) - c.0).powi(2) * kappa.0).exp();
        q.wy[i] = (-(lut.v(i) - c.1).powi(2) * kappa.1).exp();
    }
    for k in 0..n * n {
        if !s.usable[k] {
            continue;
        }
        let wk = q.wx[k % n] * q.wy[k / n];
        let u = lut.u(k % n);
        let v = lut.v(k / n);
        let phi = [1.0, u, v, u * u, u * v, v * v];
        for a in 0..6 {
            let wa = wk * phi[a];
            q.r[a] += wa * s.y[k];
            for bb in 0..=a {
                q.m[a][bb] += wa * phi[bb];
            }
        }
    }
    q
}

/// Step 7: the reported spot from the last pass's coefficients `a` and centre
/// `(u, v)`: amplitude, σ, and the uncertainty from the weighted residuals.
fn finish(
    summary: &RoiSummary<'_>,
    params: &SurfaceFitParams,
    lut: &CoordLut,
    s: &FitSamples,
    last: &WeightedNormals,
    a: [f64; 6],
    (u, v): (f64, f64),
    kappa: (f64, f64),
) -> FitOutput {
    let input = summary.input;
    let (n, origin, bg) = (
        input.window.rect.width,
        input.window.origin(),
        input.background,
    );
    let quad =
        |u: f64, v: f64| a[0] + a[1] * u + a[2] * v + a[3] * u * u + a[4] * u * v + a[5] * v * v;
    let poly = quad(u, v);
    let (peak, sx, sy) = match params.model {
        FitModel::LogIntensity => (poly.exp(), (-0.5 / a[3]).sqrt(), (-0.5 / a[5]).sqrt()),
        FitModel::Intensity => {
            let b_mean = bg.iter().map(|&b| f64::from(b)).sum::<f64>() / bg.len().max(1) as f64;
            (poly - b_mean, 1.0 / kappa.0.sqrt(), 1.0 / kappa.1.sqrt())
        }
    };
    let mut chi2 = 0.0;
    for k in 0..n * n {
        if s.usable[k] {
            let r = s.y[k] - quad(lut.u(k % n), lut.v(k / n));
            chi2 += last.wx[k % n] * last.wy[k / n] * r * r;
        }
    }
    let std = centre_std(&last.m, &a, u, v, chi2, s.count.saturating_sub(6));
    FitOutput {
        x: origin.x + u,
        y: origin.y + v,
        sigma_x: sx,
        sigma_y: sy,
        std_x: std.map(|s| s.0),
        std_y: std.map(|s| s.1),
        peak,
        flux: summary.flux,
        flags: summary.flags,
        grey_std: summary.gstd,
        coeffs: a,
        fallback_reason: None,
    }
}

/// Runs the fit in f64.
pub fn fit(input: &FitInput<'_>, params: &SurfaceFitParams) -> FitOutput {
    let w = input.window;
    let n = w.rect.width;
    let lut = CoordLut::for_window(&w);
    let origin = w.origin();
    let pixels = input.pixels;
    let mut flags = Flags::NONE;
    flags.set_if(Flags::BORDER, w.clamped);
    flags.set_if(
        Flags::SATURATED,
        pixels.iter().any(|&p| p >= input.saturation),
    );
    let summary = RoiSummary {
        input,
        flags,
        flux: pixels
            .iter()
            .zip(input.background)
            .map(|(&p, &b)| above(p, b) as f64)
            .sum(),
        gstd: grey_std(pixels),
    };
    let s = sample(input, params);
    let mut c = (input.seed.x - origin.x, input.seed.y - origin.y);
    let c0 = c;
    let k0 = initial_kappa(input, params, &lut, c);
    let mut kappa = (clamp_kappa(params, k0), clamp_kappa(params, k0));
    if s.count < 6 {
        return summary.fallback(FallbackReason::FewPixels, [f64::NAN; 6], kappa);
    }

    let mut result = (0.0, 0.0);
    let mut coeffs = [f64::NAN; 6];
    let mut last = WeightedNormals::zero();
    for pass in 0..params.passes {
        let q = normal_equations(&lut, n, &s, c, kappa);
        let Some(a) = ldlt_solve(&q.m, &q.r) else {
            return summary.fallback(FallbackReason::Singular, coeffs, kappa);
        };
        coeffs = a;
        // Step 4: centre.
        let (u, v, det) = quadratic_centre(&a);
        // Eq. (15) needs Δ ≠ 0; a Δ at rounding level (a flat ROI) is no answer either.
        if det.abs() <= DEGENERATE * a[0].abs().max(1.0).powi(2) || !u.is_finite() || !v.is_finite()
        {
            return summary.fallback(FallbackReason::NotAMaximum, coeffs, kappa);
        }
        // Step 5: validity.
        if params.validity_checks {
            if !(det > 0.0 && a[3] < 0.0) {
                return summary.fallback(FallbackReason::NotAMaximum, coeffs, kappa);
            }
            if (u - c0.0).abs() > params.max_offset || (v - c0.1).abs() > params.max_offset {
                return summary.fallback(FallbackReason::OutOfRange, coeffs, kappa);
            }
        }
        result = (u, v);
        last = q;
        // Step 6: next pass.
        if pass + 1 < params.passes {
            if params.recenter {
                c = (u, v);
            }
            if params.model == FitModel::LogIntensity
                && params.sigma_from_fit
                && a[3] < 0.0
                && a[5] < 0.0
            {
                kappa = (
                    clamp_kappa(params, -2.0 * a[3]),
                    clamp_kappa(params, -2.0 * a[5]),
                );
            }
        }
    }
    finish(&summary, params, &lut, &s, &last, coeffs, result, kappa)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::fpga::roi_fifo::{FitRoiParams, place};
    use crate::math::gauss_pixel_fraction;

    /// A tiny deterministic RNG for the test scenes (SplitMix64 + Box–Muller,
    /// both normals of a pair used).
    #[derive(Clone, Debug)]
    pub struct SplitMixRng {
        state: u64,
        spare: Option<f64>,
    }
    impl SplitMixRng {
        pub fn new(seed: u64) -> Self {
            SplitMixRng {
                state: seed,
                spare: None,
            }
        }
        pub fn next_u64(&mut self) -> u64 {
            self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        pub fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        pub fn normal(&mut self) -> f64 {
            if let Some(v) = self.spare.take() {
                return v;
            }
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            let r = (-2.0 * u1.ln()).sqrt();
            let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
            self.spare = Some(r * s);
            r * c
        }
    }

    /// Pixel-integrated Gaussian with peak `a` (of the continuous profile) on `b`.
    pub fn gauss_value(px: f64, py: f64, x: f64, y: f64, a: f64, b: f64, s: f64) -> f64 {
        b + a
            * std::f64::consts::TAU
            * s
            * s
            * gauss_pixel_fraction(px, x, s)
            * gauss_pixel_fraction(py, y, s)
    }

    fn roi_of(
        x: f64,
        y: f64,
        a: f64,
        b: f64,
        s: f64,
        params: &FitRoiParams,
        seed: Point,
    ) -> (Vec<u32>, RoiWindow) {
        let q = |v: f64| (v * 256.0).round() as i64;
        let w = place(q(seed.x), q(seed.y), params, 64, 64).unwrap();
        let mut px = Vec::new();
        for j in 0..w.rect.height {
            for i in 0..w.rect.width {
                let v = gauss_value((w.rect.x + i) as f64, (w.rect.y + j) as f64, x, y, a, b, s);
                px.push(v.round() as u32);
            }
        }
        (px, w)
    }

    #[test]
    fn ldlt_solves_a_known_system() {
        let mut m = [[0.0; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                m[i][j] = 1.0 / (1.0 + i as f64 + j as f64) + if i == j { 1.0 } else { 0.0 };
            }
        }
        let x = [1.0, -2.0, 0.5, 3.0, -1.0, 0.25];
        let mut r = [0.0; 6];
        for i in 0..6 {
            r[i] = (0..6).map(|j| m[i][j] * x[j]).sum();
        }
        let got = ldlt_solve(&m, &r).unwrap();
        for i in 0..6 {
            assert!((got[i] - x[i]).abs() < 1e-12);
        }
        assert!(ldlt_solve(&[[0.0; 6]; 6], &r).is_none());
    }

    #[test]
    fn exact_quadratic_is_recovered() {
        // I = 200 − 3(u − 0.3)² − 2(v + 0.2)² + 0.5(u−0.3)(v+0.2): centre (0.3, −0.2).
        let w = place(10 << 8, 10 << 8, &FitRoiParams::default(), 64, 64).unwrap();
        let lut = CoordLut::for_window(&w);
        let px: Vec<u32> = (0..36)
            .map(|k| {
                let (u, v) = (lut.u(k % 6) - 0.3, lut.v(k / 6) + 0.2);
                (1000.0 - 30.0 * u * u - 20.0 * v * v + 5.0 * u * v) as u32
            })
            .collect();
        // Integer truncation of I makes it only approximately quadratic: ±0.02 px.
        let zero = [0i32; 36];
        let input = FitInput {
            pixels: &px,
            window: w,
            seed: w.origin(),
            background: &zero,
            saturation: u32::MAX,
            prev_grey_std: None,
        };
        let p = SurfaceFitParams {
            model: FitModel::Intensity,
            ..SurfaceFitParams::default()
        };
        let out = fit(&input, &p);
        assert!(out.fallback_reason.is_none());
        assert!((out.x - (w.origin().x + 0.3)).abs() < 0.02, "{}", out.x);
        assert!((out.y - (w.origin().y - 0.2)).abs() < 0.02, "{}", out.y);
    }

    #[test]
    fn log_fit_has_no_pixel_locking_on_noise_free_gaussians() {
        // The intensity quadratic is pulled towards the window centre by up to
        // ≈ 0.04 px (σ = 2, 6×6); the log fit is exact to the 8-bit rounding.
        let (a, b, s) = (150.0, 20.0, 2.0);
        let mut worst_log: f64 = 0.0;
        let mut worst_int: f64 = 0.0;
        for k in 0..21 {
            let x = 20.0 + k as f64 / 20.0;
            let y = 21.3;
            let seed = Point::new(x + 0.2, y - 0.1);
            let (px, w) = roi_of(x, y, a, b, s, &FitRoiParams::default(), seed);
            let mk = |model| SurfaceFitParams {
                model,
                ..SurfaceFitParams::default()
            };
            let bgs = [b as i32; 36];
            let input = FitInput {
                pixels: &px,
                window: w,
                seed,
                background: &bgs,
                saturation: 255,
                prev_grey_std: None,
            };
            let log = fit(&input, &mk(FitModel::LogIntensity));
            let int = fit(
                &input,
                &SurfaceFitParams {
                    sigma_from_fit: false,
                    ..mk(FitModel::Intensity)
                },
            );
            assert!(log.fallback_reason.is_none() && int.fallback_reason.is_none());
            worst_log = worst_log.max((log.x - x).abs()).max((log.y - y).abs());
            worst_int = worst_int.max((int.x - x).abs());
            assert!(
                (log.sigma_x - s).abs() < 0.1,
                "σ from the curvature: {}",
                log.sigma_x
            );
        }
        println!("noise-free worst |error|: log {worst_log:.4} px, intensity {worst_int:.4} px");
        assert!(worst_log < 0.006, "log fit: {worst_log}");
        assert!(
            worst_int > 0.02,
            "intensity fit locks to the window: {worst_int}"
        );
    }

    #[test]
    fn flat_and_saturated_rois_fall_back() {
        let w = place(10 << 8, 10 << 8, &FitRoiParams::default(), 64, 64).unwrap();
        let flat = vec![255u32; 36];
        let ten = [10i32; 36];
        let mut input = FitInput {
            pixels: &flat,
            window: w,
            seed: Point::new(10.0, 10.0),
            background: &ten,
            saturation: 255,
            prev_grey_std: None,
        };
        let out = fit(&input, &SurfaceFitParams::default());
        assert_eq!(out.fallback_reason, Some(FallbackReason::FewPixels));
        assert!(out.flags.contains(Flags::FALLBACK | Flags::SATURATED));
        assert_eq!(
            (out.x, out.y),
            (10.0, 10.0),
            "a ROI saturated everywhere carries no position: the seed"
        );
        // Flat but not saturated (and no checks to pass): the centroid, i.e. the
        // window centre.
        let flat200 = vec![200u32; 36];
        let out = fit(
            &FitInput {
                pixels: &flat200,
                ..input
            },
            &SurfaceFitParams::default(),
        );
        assert!(out.flags.contains(Flags::FALLBACK));
        assert_eq!(
            (out.x, out.y),
            (w.origin().x, w.origin().y),
            "centroid of a flat ROI"
        );
        // The printed fit keeps saturated pixels and has no checks: Δ = 0 is singular
        // for eq. (15), so even the paper's fit must fall back here.
        let out = fit(&input, &SurfaceFitParams::paper_exact());
        assert!(out.flags.contains(Flags::FALLBACK));
        let zero = vec![0u32; 36];
        input.pixels = &zero;
        let out = fit(&input, &SurfaceFitParams::paper_exact());
        assert!(out.flags.contains(Flags::FALLBACK));
        assert_eq!(
            (out.x, out.y),
            (10.0, 10.0),
            "nothing above the background: the seed"
        );
    }
}
