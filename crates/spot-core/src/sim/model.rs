//! Spot intensity models, integrated exactly over each pixel's area.
//!
//! A [`SpotSpec`] is a position, an amplitude and a [`Profile`]. Its
//! [`SpotSpec::pixel_mean`] is the profile **integrated over the pixel's area**
//! `[px − ½, px + ½] × [py − ½, py + ½]` (pixel centres at integers, see
//! [`crate::geom`]), in DN above background — what an ideal sensor with 100 % fill
//! factor records before noise.
//!
//! | profile | `amplitude` means | pixel integral |
//! |---|---|---|
//! | [`Profile::Gaussian`] | peak of the continuous profile | separable erf differences (exact) |
//! | [`Profile::EllipticalGaussian`] | peak of the continuous profile | erf in x (exact), Gauss–Legendre in y |
//! | [`Profile::Disc`] | plateau height above background (may exceed full scale and clip) | Gauss–Legendre sub-pixel quadrature of the exact blurred disc |
//!
//! # The blurred disc
//!
//! An over-exposed LED images as a top-hat disc of radius `R = D/2` and height `H`
//! convolved with an isotropic Gaussian edge blur of std `σ_b` (the optics' PSF).
//! Its radial profile is exact, with no Bessel function needed:
//!
//! ```text
//! P(r) = ∫ φ_σb(t) [ Φ((√(R² − t²) − r)/σ_b) − Φ((−√(R² − t²) − r)/σ_b) ] dt ,  |t| < R
//! ```
//!
//! (the blur's component `t` along the tangent sees a chord of half-length
//! `√(R² − t²)`, the normal component is then a 1-D Gaussian through it). For
//! `R ≥ 8σ_b` it is evaluated by 28-point Gauss–Hermite quadrature in `t`, for
//! smaller discs by composite Gauss–Legendre in `θ` after `t = R sin θ`, which
//! removes the square-root end point. `P` and `P′` are tabulated once per spec on
//! a grid of step `σ_b/16` covering `R ± 9σ_b` and interpolated by cubic Hermite
//! quintic Hermite polynomials from `P`, `P′`, `P″` (C², error < 10⁻¹¹ of `H`); see [`SpotModel`]. The pixel integral is
//! then an `n × n` Gauss–Legendre rule over the pixel (`n = ⌈2.4/σ_b⌉ + 3`,
//! error < 10⁻¹¹ of `H` against a 48 × 48 rule), skipped for
//! pixels entirely on the plateau (value `H`) or entirely outside (value 0). The
//! result is a smooth function of `(x, y, D)`, as the finite-difference
//! Cramér–Rao bounds in [`crate::sim::crlb`] require.
//!
//! ```
//! use spot_core::sim::model::{Profile, SpotSpec};
//! let g = SpotSpec::gaussian(10.3, 7.8, 200.0, 1.5);
//! // Pixel integrals sum to the analytic flux 2πσ²A.
//! let sum: f64 = (-10..30).flat_map(|y| (-10..30).map(move |x| (x, y)))
//!     .map(|(x, y)| g.pixel_mean(x, y)).sum();
//! assert!((sum / g.flux() - 1.0).abs() < 1e-9);
//!
//! let d = SpotSpec::disc(20.0, 20.0, 400.0, 12.0, 0.6);
//! let m = d.model().unwrap();
//! assert!((m.pixel_mean(20, 20) - 400.0).abs() < 1e-9);   // on the plateau
//! assert!(m.pixel_mean(20, 40) < 1e-9);                    // far outside
//! ```

use crate::error::{Error, check};
use crate::geom::Rect;
use crate::math::{gauss_pixel_fraction, norm_cdf, norm_interval};
use crate::sim::quad::Rule;
use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// Level, relative to the amplitude, beyond which a profile is considered zero
/// ([`SpotSpec::support_radius`]).
pub const SUPPORT_LEVEL: f64 = 1e-6;
/// `√(2 ln 10⁶)`: a Gaussian falls to [`SUPPORT_LEVEL`] of its peak at this many σ.
const GAUSS_SUPPORT_SIGMAS: f64 = 5.256_521_769_756_932;
/// `Φ⁻¹(1 − 10⁻⁶)`: a blurred disc edge falls below [`SUPPORT_LEVEL`] of its
/// plateau at most this many σ_b outside the radius (the disc lies inside the
/// half-plane tangent to it, so `P(R + u) ≤ Φ(−u/σ_b)`).
const DISC_SUPPORT_SIGMAS: f64 = 4.753_424_308_822_899;
/// Half-width, in σ_b, of the tabulated part of the disc edge; beyond it
/// `1 − P` or `P` is below Φ(−9) ≈ 1.1·10⁻¹⁹.
const DISC_TABLE_SIGMAS: f64 = 9.0;
/// Table steps per σ_b. With quintic Hermite interpolation the error is about
/// `h⁶ max|P⁽⁶⁾| / 46080` ≈ 3·10⁻¹² at `h = σ_b/16` (tested below).
const DISC_TABLE_STEPS_PER_SIGMA: f64 = 16.0;
/// The largest support radius accepted, px: bounds memory and time of a render.
pub const MAX_SUPPORT_RADIUS: f64 = 4096.0;

/// The shape of a spot. Widths are in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case", tag = "kind"))]
pub enum Profile {
    /// Circular Gaussian, σ in px. `amplitude` = peak of the continuous profile.
    Gaussian {
        /// Standard deviation, px (≥ 0.05).
        sigma: f64,
    },
    /// Elliptical Gaussian σx, σy, rotation θ (rad). `amplitude` = peak.
    EllipticalGaussian {
        /// Standard deviation along the rotated x axis, px (≥ 0.1).
        sigma_x: f64,
        /// Standard deviation along the rotated y axis, px (≥ 0.1).
        sigma_y: f64,
        /// Angle of the σx axis from +x towards +y, rad.
        theta: f64,
    },
    /// Over-exposed LED disc: top-hat of diameter D convolved with a Gaussian edge blur σ_b.
    /// `amplitude` = plateau height above background (may exceed full scale so it clips).
    Disc {
        /// Diameter of the top-hat, px (> 0).
        diameter: f64,
        /// Standard deviation of the Gaussian edge blur, px (≥ 0.1; sharper edges are
        /// not produced by real optics and would need the exact circle–square
        /// area formula instead of quadrature).
        edge_sigma: f64,
    },
}

impl Profile {
    /// The name used in truth tables: `"gaussian"`, `"elliptical"` or `"disc"`.
    pub fn name(&self) -> &'static str {
        match self {
            Profile::Gaussian { .. } => "gaussian",
            Profile::EllipticalGaussian { .. } => "elliptical",
            Profile::Disc { .. } => "disc",
        }
    }

    /// The profile's one width parameter, which the Cramér–Rao bound treats as a
    /// free nuisance: σ (Gaussian), `√(σx σy)` (elliptical), the diameter (disc).
    pub fn width(&self) -> f64 {
        match *self {
            Profile::Gaussian { sigma } => sigma,
            Profile::EllipticalGaussian {
                sigma_x, sigma_y, ..
            } => (sigma_x * sigma_y).sqrt(),
            Profile::Disc { diameter, .. } => diameter,
        }
    }

    /// The same profile with its width parameter scaled by `factor` (both σ of an
    /// ellipse; the diameter but not the edge blur of a disc).
    pub fn scaled_width(&self, factor: f64) -> Profile {
        match *self {
            Profile::Gaussian { sigma } => Profile::Gaussian {
                sigma: sigma * factor,
            },
            Profile::EllipticalGaussian {
                sigma_x,
                sigma_y,
                theta,
            } => Profile::EllipticalGaussian {
                sigma_x: sigma_x * factor,
                sigma_y: sigma_y * factor,
                theta,
            },
            Profile::Disc {
                diameter,
                edge_sigma,
            } => Profile::Disc {
                diameter: diameter * factor,
                edge_sigma,
            },
        }
    }

    /// Checks the widths (finite, in range, support radius ≤ [`MAX_SUPPORT_RADIUS`]).
    pub fn validate(&self) -> Result<(), Error> {
        match *self {
            Profile::Gaussian { sigma } => check::in_range("sigma", sigma, 0.05, 500.0),
            Profile::EllipticalGaussian {
                sigma_x,
                sigma_y,
                theta,
            } => {
                check::in_range("sigma_x", sigma_x, 0.1, 500.0)?;
                check::in_range("sigma_y", sigma_y, 0.1, 500.0)?;
                check::finite("theta", theta)
            }
            Profile::Disc {
                diameter,
                edge_sigma,
            } => {
                check::in_range("diameter", diameter, 1e-3, 4000.0)?;
                check::in_range("edge_sigma", edge_sigma, 0.1, 10.0)
            }
        }
    }
}

/// One spot: centre `(x, y)` in frame pixel coordinates, amplitude in DN, profile.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SpotSpec {
    /// Centre column, px (pixel centres at integers).
    pub x: f64,
    /// Centre row, px.
    pub y: f64,
    /// DN above background: the Gaussian peak or the disc plateau (see [`Profile`]).
    pub amplitude: f64,
    /// Shape.
    pub profile: Profile,
}

impl SpotSpec {
    /// A circular Gaussian spot.
    pub const fn gaussian(x: f64, y: f64, amplitude: f64, sigma: f64) -> Self {
        SpotSpec {
            x,
            y,
            amplitude,
            profile: Profile::Gaussian { sigma },
        }
    }

    /// A blurred disc (over-exposed LED) of plateau `amplitude`.
    pub const fn disc(x: f64, y: f64, amplitude: f64, diameter: f64, edge_sigma: f64) -> Self {
        SpotSpec {
            x,
            y,
            amplitude,
            profile: Profile::Disc {
                diameter,
                edge_sigma,
            },
        }
    }

    /// Checks position, amplitude (finite, ≥ 0) and profile.
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("x", self.x, -1e7, 1e7)?;
        check::in_range("y", self.y, -1e7, 1e7)?;
        check::in_range("amplitude", self.amplitude, 0.0, 1e12)?;
        self.profile.validate()
    }

    /// The prepared model (tables and quadrature rules) for evaluating many pixels.
    pub fn model(&self) -> Result<SpotModel, Error> {
        SpotModel::new(self)
    }

    /// The profile integrated over pixel `(px, py)`, DN above background.
    ///
    /// Prepares the model on every call: cheap for Gaussians, about a millisecond
    /// for a disc (its radial table) — use [`SpotSpec::model`] for many pixels.
    /// NaN for an invalid spec.
    pub fn pixel_mean(&self, px: i64, py: i64) -> f64 {
        match self.model() {
            Ok(m) => m.pixel_mean(px, py),
            Err(_) => f64::NAN,
        }
    }

    /// Radius beyond which the continuous profile is below [`SUPPORT_LEVEL`] of the
    /// amplitude, px (NaN for an invalid profile width).
    pub fn support_radius(&self) -> f64 {
        match self.profile {
            Profile::Gaussian { sigma } => GAUSS_SUPPORT_SIGMAS * sigma,
            Profile::EllipticalGaussian {
                sigma_x, sigma_y, ..
            } => GAUSS_SUPPORT_SIGMAS * sigma_x.max(sigma_y),
            Profile::Disc {
                diameter,
                edge_sigma,
            } => 0.5 * diameter + DISC_SUPPORT_SIGMAS * edge_sigma,
        }
    }

    /// Inclusive pixel bounds `(x0, y0, x1, y1)` of every pixel whose area meets the
    /// support disc, not clipped to any image. `None` for a non-finite spec.
    pub fn support_bounds(&self) -> Option<(i64, i64, i64, i64)> {
        let r = self.support_radius();
        if !(r.is_finite() && self.x.is_finite() && self.y.is_finite()) || r > MAX_SUPPORT_RADIUS {
            return None;
        }
        // Pixel i covers [i − ½, i + ½]; it meets [c − r, c + r] iff
        // i > c − r − ½ and i < c + r + ½.
        let lo = |c: f64| (c - r - 0.5).floor() as i64 + 1;
        let hi = |c: f64| (c + r + 0.5).ceil() as i64 - 1;
        Some((lo(self.x), lo(self.y), hi(self.x), hi(self.y)))
    }

    /// The pixels of the support inside a `width × height` image; `None` if the
    /// support misses the image.
    pub fn bounding_rect(&self, width: usize, height: usize) -> Option<Rect> {
        let (x0, y0, x1, y1) = self.support_bounds()?;
        Rect::from_corners_clamped(x0, y0, x1, y1, width, height)
    }

    /// Adds the spot's pixel means into a row-major `width × height` buffer, over
    /// the support only.
    pub fn render_add(&self, buf: &mut [f64], width: usize, height: usize) -> Result<(), Error> {
        self.model()?.render_add(buf, width, height)
    }

    /// Total integrated signal, DN·px²: `2πσ²A`, `2πσxσyA` or `πR²H`.
    pub fn flux(&self) -> f64 {
        match self.profile {
            Profile::Gaussian { sigma } => 2.0 * PI * sigma * sigma * self.amplitude,
            Profile::EllipticalGaussian {
                sigma_x, sigma_y, ..
            } => 2.0 * PI * sigma_x * sigma_y * self.amplitude,
            Profile::Disc { diameter, .. } => 0.25 * PI * diameter * diameter * self.amplitude,
        }
    }
}

/// Quintic-Hermite table of the radial profile `P(r)` of a blurred unit disc,
/// built from values, first and second derivatives at each knot (so the
/// interpolant is C²), stored as the six polynomial coefficients of each interval
/// for a branch-free Horner evaluation.
#[derive(Clone, Debug)]
struct RadialTable {
    r0: f64,
    inv_h: f64,
    /// Per interval, `p(s) = Σ c_k s^k`, `s ∈ [0, 1]`.
    coef: Vec<[f64; 6]>,
    r_end: f64,
}

impl RadialTable {
    fn new(radius: f64, sigma: f64) -> Self {
        let r0 = (radius - DISC_TABLE_SIGMAS * sigma).max(0.0);
        let r_end = radius + DISC_TABLE_SIGMAS * sigma;
        let h = sigma / DISC_TABLE_STEPS_PER_SIGMA;
        let n = ((r_end - r0) / h).ceil() as usize + 1;
        let h = (r_end - r0) / (n - 1) as f64;
        let exact = DiscProfile::new(radius, sigma);
        let mut knots: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let (v, d, dd) = exact.eval(r0 + i as f64 * h);
                [v, h * d, h * h * dd]
            })
            .collect();
        if r0 == 0.0 {
            // P is even in r: its slope at the centre is exactly zero, which keeps
            // P(|p − c|) smooth through the centre.
            knots[0][1] = 0.0;
        }
        let coef = knots
            .windows(2)
            .map(|w| {
                let ([p0, d0, c0], [p1, d1, c1]) = (w[0], w[1]);
                let dp = p1 - p0;
                [
                    p0,
                    d0,
                    0.5 * c0,
                    10.0 * dp - 6.0 * d0 - 4.0 * d1 - 1.5 * c0 + 0.5 * c1,
                    -15.0 * dp + 8.0 * d0 + 7.0 * d1 + 1.5 * c0 - c1,
                    6.0 * dp - 3.0 * d0 - 3.0 * d1 - 0.5 * c0 + 0.5 * c1,
                ]
            })
            .collect();
        RadialTable {
            r0,
            inv_h: 1.0 / h,
            coef,
            r_end,
        }
    }

    /// `P` at the first knot: the plateau value (1 up to Φ(−9) for large discs).
    #[inline]
    fn inner(&self) -> f64 {
        self.coef[0][0]
    }

    /// `P(r)`; `P(r0)` below the table, the last knot's value (< 10⁻¹⁹) above.
    #[inline]
    fn eval(&self, r: f64) -> f64 {
        let t = ((r - self.r0) * self.inv_h).max(0.0);
        let i = (t as usize).min(self.coef.len() - 1);
        let s = (t - i as f64).min(1.0);
        let c = &self.coef[i];
        c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
    }
}

/// Exact evaluation of the blurred-disc radial profile and its slope.
struct DiscProfile {
    radius: f64,
    sigma: f64,
    /// Quadrature nodes `t` and weights (already including the φ_σ(t) factor and
    /// the Jacobian), `t ≥ 0` only — the integrand is even in `t`.
    nodes: Vec<(f64, f64)>,
}

impl DiscProfile {
    fn new(radius: f64, sigma: f64) -> Self {
        DiscProfile::build(radius, sigma, radius >= 8.0 * sigma)
    }

    fn build(radius: f64, sigma: f64, hermite: bool) -> Self {
        let mut nodes = Vec::new();
        if hermite {
            // Gauss–Hermite in τ = t/σ: ∫ φ(τ) g(στ) dτ. The end points t = ±R, where
            // g has a square-root kink, sit at ≥ 8σ where φ < 5e-15.
            let gh = Rule::hermite(28);
            for (&tau, &w) in gh.nodes.iter().zip(&gh.weights) {
                if tau >= 0.0 {
                    let w = if tau == 0.0 { w } else { 2.0 * w };
                    let t = sigma * tau;
                    if t < radius {
                        nodes.push((t, w));
                    }
                }
            }
        } else {
            // t = R sin θ, θ ∈ [0, θm]: the integrand φ_σ(R sin θ) R cos θ g(R sin θ)
            // is smooth up to θ = π/2. Panels of at most ~σ in t.
            let theta_max = libm::asin((DISC_TABLE_SIGMAS * sigma / radius).min(1.0));
            let panels = ((radius * theta_max / sigma).ceil() as usize).clamp(2, 64);
            let gl = Rule::legendre(12);
            let step = theta_max / panels as f64;
            for k in 0..panels {
                let (th, w) = gl.mapped(k as f64 * step, (k + 1) as f64 * step);
                for (&theta, &wq) in th.iter().zip(&w) {
                    let t = radius * libm::sin(theta);
                    let jac = radius * libm::cos(theta);
                    let phi =
                        libm::exp(-0.5 * (t / sigma) * (t / sigma)) / (sigma * (2.0 * PI).sqrt());
                    // ×2 for the mirror half θ < 0.
                    nodes.push((t, 2.0 * wq * jac * phi));
                }
            }
        }
        DiscProfile {
            radius,
            sigma,
            nodes,
        }
    }

    /// `(P(r), P′(r), P″(r))`.
    fn eval(&self, r: f64) -> (f64, f64, f64) {
        let inv_s = 1.0 / self.sigma;
        let r2 = self.radius * self.radius;
        let mut p = 0.0;
        let mut dp = 0.0;
        let mut ddp = 0.0;
        let pdf = |z: f64| {
            if z.abs() > 38.0 {
                0.0
            } else {
                libm::exp(-0.5 * z * z)
            }
        };
        for &(t, w) in &self.nodes {
            let half_chord = (r2 - t * t).max(0.0).sqrt();
            let a = (half_chord - r) * inv_s;
            let b = (-half_chord - r) * inv_s;
            // d/dr Φ(a) = −φ(a)/σ, d/dr φ(a) = a φ(a)/σ. The far side of the
            // chord (b) matters only for discs not much larger than the blur.
            let (pa, pb) = if b < -38.0 {
                p += w * norm_cdf(a);
                (pdf(a), 0.0)
            } else {
                p += w * norm_interval(b, a);
                (pdf(a), pdf(b))
            };
            dp -= w * (pa - pb);
            ddp -= w * (a * pa - b * pb);
        }
        let k = FRAC_1_SQRT_2 / PI.sqrt();
        (p, dp * inv_s * k, ddp * inv_s * inv_s * k)
    }
}

/// A [`Profile`] with the constants and quadrature rules of its pixel integral
/// computed once.
#[derive(Clone, Debug)]
enum PreparedProfile {
    Gauss {
        sigma: f64,
        /// `A · 2πσ²`: the peak times the area of the unit-peak Gaussian.
        scale: f64,
    },
    Elliptical {
        /// `√P₀₀`, P the precision matrix.
        sqrt_p00: f64,
        /// `P₀₁ / P₀₀`: the x-shift of the conditional Gaussian per unit dy.
        shear: f64,
        /// `1 / (2 Σ₁₁)`.
        half_inv_s11: f64,
        /// `A √(2π / P₀₀)`.
        scale: f64,
        /// Gauss–Legendre nodes and weights on `[−½, ½]`.
        rule: Vec<(f64, f64)>,
    },
    Disc {
        table: RadialTable,
        /// Radius below which a whole pixel lies on the plateau (value `table.inner()`).
        r_in: f64,
        /// Radius beyond which the profile is taken as zero.
        r_out: f64,
        /// Tensor Gauss–Legendre nodes `(dx, dy, w)` on `[−½, ½]²`.
        rule: Vec<(f64, f64, f64)>,
    },
}

/// A [`SpotSpec`] prepared for fast evaluation: the disc's radial table and the
/// quadrature rules are built once.
#[derive(Clone, Debug)]
pub struct SpotModel {
    spec: SpotSpec,
    kind: PreparedProfile,
}

impl SpotModel {
    /// Validates `spec` and prepares it.
    pub fn new(spec: &SpotSpec) -> Result<Self, Error> {
        spec.validate()?;
        let kind = match spec.profile {
            Profile::Gaussian { sigma } => PreparedProfile::Gauss {
                sigma,
                scale: spec.amplitude * 2.0 * PI * sigma * sigma,
            },
            Profile::EllipticalGaussian {
                sigma_x,
                sigma_y,
                theta,
            } => {
                let (s, c) = (libm::sin(theta), libm::cos(theta));
                let (ix, iy) = (1.0 / (sigma_x * sigma_x), 1.0 / (sigma_y * sigma_y));
                let p00 = c * c * ix + s * s * iy;
                let p01 = c * s * (ix - iy);
                let s11 = s * s * sigma_x * sigma_x + c * c * sigma_y * sigma_y;
                // The y-integrand varies on the scale of the marginal σ in y and of
                // the conditional σ in x times the shear; 6 nodes per σ suffice.
                let scale_y = s11
                    .sqrt()
                    .min((1.0 / p00).sqrt() / (p01 / p00).abs().max(1e-12));
                let n = ((6.0 / scale_y).ceil() as usize + 6).clamp(8, 64);
                let gl = Rule::legendre(n);
                let (nodes, weights) = gl.mapped(-0.5, 0.5);
                PreparedProfile::Elliptical {
                    sqrt_p00: p00.sqrt(),
                    shear: p01 / p00,
                    half_inv_s11: 0.5 / s11,
                    scale: spec.amplitude * (2.0 * PI / p00).sqrt(),
                    rule: nodes.into_iter().zip(weights).collect(),
                }
            }
            Profile::Disc {
                diameter,
                edge_sigma,
            } => {
                let radius = 0.5 * diameter;
                let table = RadialTable::new(radius, edge_sigma);
                let n = ((2.4 / edge_sigma).ceil() as usize + 3).clamp(6, 40);
                let gl = Rule::legendre(n);
                let (nodes, weights) = gl.mapped(-0.5, 0.5);
                let mut rule = Vec::with_capacity(n * n);
                for (&dy, &wy) in nodes.iter().zip(&weights) {
                    for (&dx, &wx) in nodes.iter().zip(&weights) {
                        rule.push((dx, dy, wx * wy));
                    }
                }
                PreparedProfile::Disc {
                    r_in: table.r0,
                    r_out: table.r_end,
                    table,
                    rule,
                }
            }
        };
        Ok(SpotModel { spec: *spec, kind })
    }

    /// The same model moved to `(x, y)` with amplitude `amplitude`, reusing the
    /// tables (which depend only on the profile's shape).
    pub fn with_params(&self, x: f64, y: f64, amplitude: f64) -> SpotModel {
        let mut m = self.clone();
        m.spec.x = x;
        m.spec.y = y;
        m.spec.amplitude = amplitude;
        match &mut m.kind {
            PreparedProfile::Gauss { sigma, scale } => {
                *scale = amplitude * 2.0 * PI * *sigma * *sigma
            }
            PreparedProfile::Elliptical {
                sqrt_p00, scale, ..
            } => *scale = amplitude * (2.0 * PI).sqrt() / *sqrt_p00,
            PreparedProfile::Disc { .. } => {}
        }
        m
    }

    /// The spec this model was prepared from.
    pub fn spec(&self) -> &SpotSpec {
        &self.spec
    }

    /// The profile integrated over pixel `(px, py)`, DN above background,
    /// evaluated everywhere (no support cut-off).
    pub fn pixel_mean(&self, px: i64, py: i64) -> f64 {
        let dx = px as f64 - self.spec.x;
        let dy = py as f64 - self.spec.y;
        match &self.kind {
            PreparedProfile::Gauss { sigma, scale } => {
                scale
                    * gauss_pixel_fraction(dx, 0.0, *sigma)
                    * gauss_pixel_fraction(dy, 0.0, *sigma)
            }
            PreparedProfile::Elliptical {
                sqrt_p00,
                shear,
                half_inv_s11,
                scale,
                rule,
            } => {
                let mut acc = 0.0;
                for &(t, w) in rule {
                    let v = dy + t;
                    let m = shear * v;
                    let inner = norm_interval((dx - 0.5 + m) * sqrt_p00, (dx + 0.5 + m) * sqrt_p00);
                    acc += w * libm::exp(-half_inv_s11 * v * v) * inner;
                }
                scale * acc
            }
            PreparedProfile::Disc {
                table,
                r_in,
                r_out,
                rule,
            } => {
                // Plain sqrt rather than hypot: the arguments are small, and
                // hypot's overflow guards cost 10× in this hot loop.
                let (ax, ay) = (dx.abs(), dy.abs());
                let (fx, fy) = (ax + 0.5, ay + 0.5);
                if fx * fx + fy * fy <= r_in * r_in {
                    return self.spec.amplitude * table.inner();
                }
                let (nx, ny) = ((ax - 0.5).max(0.0), (ay - 0.5).max(0.0));
                if nx * nx + ny * ny >= r_out * r_out {
                    return 0.0;
                }
                let mut acc = 0.0;
                for &(u, v, w) in rule {
                    let (px, py) = (dx + u, dy + v);
                    acc += w * table.eval((px * px + py * py).sqrt());
                }
                self.spec.amplitude * acc
            }
        }
    }

    /// Fills `out` (row-major `w × h`) with the pixel means of the window whose
    /// top-left pixel is `(x0, y0)` — every pixel, no support cut-off, so the
    /// result is smooth in the spot's parameters.
    pub fn render_window(
        &self,
        x0: i64,
        y0: i64,
        w: usize,
        h: usize,
        out: &mut [f64],
    ) -> Result<(), Error> {
        if out.len() < w * h {
            return Err(Error::BufferSize {
                width: w,
                height: h,
                stride: w,
                len: out.len(),
            });
        }
        if let PreparedProfile::Gauss { sigma, scale } = self.kind {
            let fx: Vec<f64> = (0..w)
                .map(|i| gauss_pixel_fraction((x0 + i as i64) as f64, self.spec.x, sigma))
                .collect();
            for j in 0..h {
                let fy = scale * gauss_pixel_fraction((y0 + j as i64) as f64, self.spec.y, sigma);
                for (o, f) in out[j * w..(j + 1) * w].iter_mut().zip(&fx) {
                    *o = fy * f;
                }
            }
        } else {
            for j in 0..h {
                for i in 0..w {
                    out[j * w + i] = self.pixel_mean(x0 + i as i64, y0 + j as i64);
                }
            }
        }
        Ok(())
    }

    /// Adds the pixel means into a row-major `width × height` buffer over the
    /// support (the part inside the image).
    pub fn render_add(&self, buf: &mut [f64], width: usize, height: usize) -> Result<(), Error> {
        if width == 0 || height == 0 {
            return Err(Error::EmptyImage { width, height });
        }
        if width.checked_mul(height).is_none_or(|n| buf.len() < n) {
            return Err(Error::BufferSize {
                width,
                height,
                stride: width,
                len: buf.len(),
            });
        }
        let Some(rect) = self.spec.bounding_rect(width, height) else {
            return Ok(());
        };
        let r = self.spec.support_radius();
        let r_pix = r + FRAC_1_SQRT_2;
        match self.kind {
            PreparedProfile::Gauss { sigma, scale } => {
                let fx: Vec<f64> = (rect.x..rect.right())
                    .map(|i| gauss_pixel_fraction(i as f64, self.spec.x, sigma))
                    .collect();
                for j in rect.y..rect.bottom() {
                    let fy = scale * gauss_pixel_fraction(j as f64, self.spec.y, sigma);
                    let row = &mut buf[j * width + rect.x..j * width + rect.right()];
                    for (o, f) in row.iter_mut().zip(&fx) {
                        *o += fy * f;
                    }
                }
            }
            _ => {
                for j in rect.y..rect.bottom() {
                    let dy = j as f64 - self.spec.y;
                    for i in rect.x..rect.right() {
                        let dx = i as f64 - self.spec.x;
                        // Skip corners of the bounding box that lie outside the
                        // support circle (by more than a pixel half-diagonal).
                        if dx * dx + dy * dy > r_pix * r_pix {
                            continue;
                        }
                        buf[j * width + i] += self.pixel_mean(i as i64, j as i64);
                    }
                }
            }
        }
        Ok(())
    }

    /// The continuous profile's value at offset `(dx, dy)` from the centre, DN above
    /// background (not pixel-integrated).
    pub fn point_value(&self, dx: f64, dy: f64) -> f64 {
        let a = self.spec.amplitude;
        match &self.kind {
            PreparedProfile::Gauss { sigma, .. } => {
                a * libm::exp(-0.5 * (dx * dx + dy * dy) / (sigma * sigma))
            }
            PreparedProfile::Elliptical {
                sqrt_p00,
                shear,
                half_inv_s11,
                ..
            } => {
                let u = (dx + shear * dy) * sqrt_p00;
                a * libm::exp(-0.5 * u * u - half_inv_s11 * dy * dy)
            }
            PreparedProfile::Disc { table, .. } => a * table.eval((dx * dx + dy * dy).sqrt()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Σ of the pixel means over a square of half-width `half` around the centre.
    fn sum_over(m: &SpotModel, half: i64) -> f64 {
        let (cx, cy) = (m.spec().x.round() as i64, m.spec().y.round() as i64);
        let mut s = 0.0;
        for y in cy - half..=cy + half {
            for x in cx - half..=cx + half {
                s += m.pixel_mean(x, y);
            }
        }
        s
    }

    #[test]
    fn integrated_flux_matches_analytic_total() {
        for spec in [
            SpotSpec::gaussian(10.37, -4.21, 180.0, 0.7),
            SpotSpec::gaussian(0.5, 0.5, 1.0, 3.0),
            SpotSpec {
                x: 3.3,
                y: 1.9,
                amplitude: 50.0,
                profile: Profile::EllipticalGaussian {
                    sigma_x: 2.5,
                    sigma_y: 1.1,
                    theta: 0.6,
                },
            },
            SpotSpec::disc(5.25, 7.6, 400.0, 12.0, 0.6),
            SpotSpec::disc(-2.1, 0.3, 300.0, 8.0, 1.0),
            SpotSpec::disc(0.2, 0.4, 10.0, 1.5, 0.8),
            SpotSpec::disc(0.0, 0.0, 10.0, 30.0, 0.25),
        ] {
            let m = spec.model().unwrap();
            let total = sum_over(&m, 40);
            let rel = total / spec.flux() - 1.0;
            assert!(rel.abs() < 1e-12, "{spec:?}: relative flux error {rel:e}");
        }
    }

    #[test]
    fn gaussian_values_at_known_points() {
        // At the centre of a pixel-centred Gaussian the pixel integral is
        // A·2πσ²·(Φ(½σ⁻¹) − Φ(−½σ⁻¹))².
        let s = SpotSpec::gaussian(4.0, 4.0, 100.0, 1.0);
        let f = libm::erf(0.5 * FRAC_1_SQRT_2);
        let expected = 100.0 * 2.0 * PI * f * f;
        assert!((s.pixel_mean(4, 4) - expected).abs() < 1e-12);
        // Symmetric about the centre, and in x ↔ y.
        assert_eq!(s.pixel_mean(3, 4), s.pixel_mean(5, 4));
        assert_eq!(s.pixel_mean(4, 2), s.pixel_mean(2, 4));
    }

    #[test]
    fn elliptical_matches_separable_and_rotates() {
        // θ = 0: the semi-analytic quadrature must agree with the separable erfs.
        let (sx, sy) = (2.3, 0.9);
        let e = SpotSpec {
            x: 1.3,
            y: -0.4,
            amplitude: 7.0,
            profile: Profile::EllipticalGaussian {
                sigma_x: sx,
                sigma_y: sy,
                theta: 0.0,
            },
        }
        .model()
        .unwrap();
        for (px, py) in [(0, 0), (1, 0), (3, -1), (-2, 2), (5, 1)] {
            let sep = 7.0
                * 2.0
                * PI
                * sx
                * sy
                * gauss_pixel_fraction(px as f64, 1.3, sx)
                * gauss_pixel_fraction(py as f64, -0.4, sy);
            let got = e.pixel_mean(px, py);
            assert!(
                (got - sep).abs() < 1e-13 * 7.0 * 2.0 * PI * sx * sy,
                "({px},{py}) {got} vs {sep}"
            );
        }
        // θ = 90°: σx now lies along y.
        let r = SpotSpec {
            x: 0.0,
            y: 0.0,
            amplitude: 7.0,
            profile: Profile::EllipticalGaussian {
                sigma_x: sx,
                sigma_y: sy,
                theta: std::f64::consts::FRAC_PI_2,
            },
        }
        .model()
        .unwrap();
        for (px, py) in [(0, 0), (1, 2), (-1, 3)] {
            let sep = 7.0
                * 2.0
                * PI
                * sx
                * sy
                * gauss_pixel_fraction(px as f64, 0.0, sy)
                * gauss_pixel_fraction(py as f64, 0.0, sx);
            assert!((r.pixel_mean(px, py) - sep).abs() < 1e-12);
        }
        // θ = 45°: symmetric under (x, y) → (y, x).
        let d = SpotSpec {
            x: 0.0,
            y: 0.0,
            amplitude: 1.0,
            profile: Profile::EllipticalGaussian {
                sigma_x: sx,
                sigma_y: sy,
                theta: std::f64::consts::FRAC_PI_4,
            },
        }
        .model()
        .unwrap();
        assert!((d.pixel_mean(2, 1) - d.pixel_mean(1, 2)).abs() < 1e-14);
        assert!((d.pixel_mean(2, -1) - d.pixel_mean(-1, 2)).abs() < 1e-14);
        assert!(d.pixel_mean(2, 2) > d.pixel_mean(2, -2));
    }

    #[test]
    fn disc_profile_known_values() {
        // Large disc: the edge is close to Φ((R − r)/σ) with a curvature term
        // −σ²/(2R)·φ: at r = R the value is ½ − σ/(2R)·φ(0)·... ≈ 0.5 − 0.0125·0.3989.
        let (r, s) = (20.0, 0.5);
        let exact = DiscProfile::new(r, s);
        let (p_edge, dp_edge, _) = exact.eval(r);
        let curv = s / (2.0 * r) * (1.0 / (2.0 * PI).sqrt());
        assert!((p_edge - (0.5 - curv)).abs() < 2e-4, "P(R) = {p_edge}");
        assert!(
            (dp_edge + 1.0 / (s * (2.0 * PI).sqrt())).abs() < 0.02,
            "P'(R) = {dp_edge}"
        );
        assert!((exact.eval(0.0).0 - 1.0).abs() < 1e-15);
        assert!(exact.eval(r + 10.0 * s).0 < 1e-18);
        // Small disc: P(0) = 1 − exp(−R²/(2σ²)) exactly (Rayleigh distribution).
        for (r, s) in [(1.0, 0.8), (3.0, 1.0), (0.4, 0.2), (3.9, 0.5)] {
            let p0 = DiscProfile::new(r, s).eval(0.0).0;
            let expected = -libm::expm1(-r * r / (2.0 * s * s));
            assert!(
                (p0 - expected).abs() < 1e-13,
                "R={r} σ={s}: {p0} vs {expected}"
            );
        }
        // Both branches (Hermite for R ≥ 8σ, θ-Legendre below) agree where they
        // meet and above, to rounding.
        for radius in [8.0, 10.0, 16.0] {
            let a = DiscProfile::build(radius, 1.0, true);
            let b = DiscProfile::build(radius, 1.0, false);
            for r in [
                radius - 9.0,
                radius - 3.0,
                radius - 0.5,
                radius,
                radius + 0.7,
                radius + 3.0,
            ] {
                let (pa, da, ca) = a.eval(r.max(0.0));
                let (pb, db, cb) = b.eval(r.max(0.0));
                assert!((pa - pb).abs() < 5e-14, "R={radius} r={r}: {pa} vs {pb}");
                assert!((da - db).abs() < 5e-14, "R={radius} r={r}: {da} vs {db}");
                assert!((ca - cb).abs() < 5e-13, "R={radius} r={r}: {ca} vs {cb}");
            }
        }
    }

    #[test]
    fn disc_slope_is_the_derivative_of_the_profile() {
        for (r, s) in [(7.5, 0.6), (2.0, 0.9), (12.0, 0.4)] {
            let e = DiscProfile::new(r, s);
            for x in [0.3, r - 1.0, r, r + 0.7] {
                let h = 1e-5;
                let fd = (e.eval(x + h).0 - e.eval(x - h).0) / (2.0 * h);
                let fd2 = (e.eval(x + h).1 - e.eval(x - h).1) / (2.0 * h);
                let (_, d, dd) = e.eval(x);
                assert!((fd - d).abs() < 1e-8, "R={r} r={x}: {fd} vs {d}");
                assert!((fd2 - dd).abs() < 1e-7, "R={r} r={x}: {fd2} vs {dd}");
            }
        }
    }

    #[test]
    fn disc_table_interpolation_is_accurate() {
        for (r, s) in [(6.0, 0.4), (0.75, 0.8), (20.0, 1.5), (3.0, 0.1)] {
            let t = RadialTable::new(r, s);
            let e = DiscProfile::new(r, s);
            let mut worst: f64 = 0.0;
            let n = 3000;
            for k in 0..=n {
                let x = (r + 10.0 * s) * k as f64 / n as f64;
                worst = worst.max((t.eval(x) - e.eval(x).0).abs());
            }
            assert!(worst < 1e-11, "R={r} σ={s}: table error {worst:e}");
        }
    }

    #[test]
    fn disc_pixel_quadrature_converges() {
        // The adaptive n×n rule against a 48×48 reference, on edge pixels.
        for (d, s) in [(10.0, 0.6), (15.0, 0.3), (8.0, 1.2), (3.0, 0.5)] {
            let spec = SpotSpec::disc(0.31, -0.17, 1.0, d, s);
            let m = spec.model().unwrap();
            let PreparedProfile::Disc { table, .. } = &m.kind else {
                unreachable!()
            };
            let (nodes, weights) = Rule::legendre(48).mapped(-0.5, 0.5);
            let r = 0.5 * d;
            for (px, py) in [
                (r.round() as i64, 0),
                (0, -(r.round() as i64)),
                (3, 3),
                (1, 0),
            ] {
                let mut reference = 0.0;
                for (&v, &wy) in nodes.iter().zip(&weights) {
                    for (&u, &wx) in nodes.iter().zip(&weights) {
                        reference += wx
                            * wy
                            * table.eval((px as f64 - 0.31 + u).hypot(py as f64 + 0.17 + v));
                    }
                }
                let got = m.pixel_mean(px, py);
                assert!(
                    (got - reference).abs() < 5e-12,
                    "D={d} σ={s} ({px},{py}): {got} vs {reference}"
                );
            }
        }
    }

    #[test]
    fn symmetry_of_all_profiles() {
        let specs = [
            SpotSpec::gaussian(0.0, 0.0, 10.0, 1.3),
            SpotSpec::disc(0.0, 0.0, 10.0, 9.0, 0.7),
            SpotSpec {
                x: 0.0,
                y: 0.0,
                amplitude: 10.0,
                profile: Profile::EllipticalGaussian {
                    sigma_x: 2.0,
                    sigma_y: 1.0,
                    theta: 0.3,
                },
            },
        ];
        for spec in specs {
            let m = spec.model().unwrap();
            for (x, y) in [(1, 2), (4, 0), (3, 3), (5, -2)] {
                // Point symmetry holds for every profile.
                let a = m.pixel_mean(x, y);
                let b = m.pixel_mean(-x, -y);
                assert!((a - b).abs() < 1e-12 * (1.0 + a), "{spec:?} ({x},{y})");
                if !matches!(spec.profile, Profile::EllipticalGaussian { .. }) {
                    // Mirror and transpose symmetry for the circular ones.
                    assert!((a - m.pixel_mean(-x, y)).abs() < 1e-12 * (1.0 + a));
                    assert!((a - m.pixel_mean(y, x)).abs() < 1e-12 * (1.0 + a));
                }
            }
        }
    }

    #[test]
    fn disc_is_smooth_in_position_and_diameter() {
        // The finite-difference x-derivative of the tabulated model against that of
        // the exact profile (no table) with the same step and a 24×24 pixel rule:
        // any table artefact (jitter, kinks) would show up as a mismatch.
        let (d, s, amp) = (11.0, 0.5, 500.0);
        let base = SpotSpec::disc(10.2, 9.7, amp, d, s);
        let exact = DiscProfile::new(0.5 * d, s);
        let (nodes, weights) = Rule::legendre(24).mapped(-0.5, 0.5);
        let exact_pixel = |cx: f64, px: i64, py: i64| {
            let mut acc = 0.0;
            for (&v, &wy) in nodes.iter().zip(&weights) {
                for (&u, &wx) in nodes.iter().zip(&weights) {
                    acc += wx
                        * wy
                        * exact
                            .eval((px as f64 - cx + u).hypot(py as f64 - 9.7 + v))
                            .0;
                }
            }
            amp * acc
        };
        let h = 1e-3;
        let shifted = |dx: f64| {
            let mut sp = base;
            sp.x += dx;
            sp.model().unwrap()
        };
        let (mp, mm) = (shifted(h), shifted(-h));
        // Slope scale: H·φ(0)/σ_b ≈ 400 DN/px at the edge.
        let scale = amp / (s * (2.0 * PI).sqrt());
        for (px, py) in [
            (15i64, 10i64),
            (16, 10),
            (14, 13),
            (10, 15),
            (5, 9),
            (12, 14),
        ] {
            let fd_table = (mp.pixel_mean(px, py) - mm.pixel_mean(px, py)) / (2.0 * h);
            let fd_exact =
                (exact_pixel(10.2 + h, px, py) - exact_pixel(10.2 - h, px, py)) / (2.0 * h);
            println!(
                "({px},{py}): FD slope {fd_table:.6} DN/px, table − exact {:.2e} of H/σ_b",
                (fd_table - fd_exact) / scale
            );
            // The brief's smoothness target: ~1e-9 relative (measured ≤ 4e-11).
            assert!(
                (fd_table - fd_exact).abs() < 1e-9 * scale,
                "({px},{py}): {fd_table} vs {fd_exact}"
            );
        }
        // The diameter derivative of the total flux is πDH/2 (blur conserves flux).
        let f = |dd: f64| {
            let mut sp = base;
            sp.profile = base.profile.scaled_width(1.0 + dd / d);
            sum_over(&sp.model().unwrap(), 20)
        };
        let dflux = (f(h) - f(-h)) / (2.0 * h);
        let expected = PI * d * amp / 2.0;
        assert!(
            (dflux / expected - 1.0).abs() < 1e-7,
            "dflux/dD = {dflux} vs {expected}"
        );
    }

    #[test]
    fn support_and_rendering() {
        let s = SpotSpec::gaussian(1.2, 3.0, 100.0, 1.0);
        assert!((s.support_radius() - 5.2565).abs() < 1e-3);
        // At the support radius the continuous profile is 1e-6 of the peak.
        let v = s.model().unwrap().point_value(s.support_radius(), 0.0);
        assert!((v / 100.0 - 1e-6).abs() < 1e-12);
        let rect = s.bounding_rect(20, 20).unwrap();
        assert_eq!((rect.x, rect.y), (0, 0));
        assert_eq!(rect.right(), 7); // pixel 6 covers [5.5, 6.5], 1.2 + 5.26 = 6.46
        assert_eq!(rect.bottom(), 9);
        let mut buf = vec![0.0; 400];
        s.render_add(&mut buf, 20, 20).unwrap();
        let sum: f64 = buf.iter().sum();
        // Clipped by the left and top borders at −0.5: the parts beyond are lost.
        let expected = s.flux()
            * 0.5
            * libm::erfc(-1.7 * FRAC_1_SQRT_2)
            * 0.5
            * libm::erfc(-3.5 * FRAC_1_SQRT_2);
        assert!((sum / expected - 1.0).abs() < 1e-5, "{sum} vs {expected}");
        assert!(s.bounding_rect(20, 20).is_some());
        assert!(
            SpotSpec::gaussian(-30.0, 3.0, 1.0, 1.0)
                .bounding_rect(20, 20)
                .is_none()
        );
        assert!(s.render_add(&mut buf, 21, 20).is_err());
        assert!(s.render_add(&mut buf, 0, 20).is_err());
        // Disc rendering equals pixel_mean inside the support.
        let d = SpotSpec::disc(8.4, 9.1, 300.0, 7.0, 0.6);
        let mut buf = vec![0.0; 400];
        d.render_add(&mut buf, 20, 20).unwrap();
        let m = d.model().unwrap();
        assert_eq!(buf[9 * 20 + 12], m.pixel_mean(12, 9));
        // Outside the support (8.4 + 3.5 + 4.75·0.6 = 14.75) nothing is added.
        assert_eq!(buf[9 * 20 + 16], 0.0);
        let sum: f64 = buf.iter().sum();
        assert!((sum / d.flux() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn invalid_specs_are_errors() {
        assert!(SpotSpec::gaussian(f64::NAN, 0.0, 1.0, 1.0).model().is_err());
        assert!(SpotSpec::gaussian(0.0, 0.0, 1.0, 0.0).model().is_err());
        assert!(SpotSpec::gaussian(0.0, 0.0, -1.0, 1.0).model().is_err());
        assert!(SpotSpec::disc(0.0, 0.0, 1.0, 5.0, 0.01).model().is_err());
        assert!(
            SpotSpec::gaussian(0.0, 0.0, 1.0, f64::INFINITY)
                .pixel_mean(0, 0)
                .is_nan()
        );
        let mut buf = vec![0.0; 4];
        assert!(
            SpotSpec::disc(0.0, 0.0, 1.0, -5.0, 0.5)
                .render_add(&mut buf, 2, 2)
                .is_err()
        );
    }
}
