//! The Cramér–Rao lower bound on spot position, computed numerically from the
//! exact simulated model.
//!
//! For pixels `k` with means `μ_k(θ)` the Fisher information is
//!
//! ```text
//! I_ij = Σ_k w_k · ∂μ_k/∂θ_i · ∂μ_k/∂θ_j ,   w_k = 1 / var_k        (unclipped pixel)
//! ```
//!
//! with `var_k = Sensor::variance(μ_k)` = gain·μ + read² (+ 1/12): the standard
//! Poisson–Gaussian approximation, which treats each pixel as Gaussian with that
//! variance and ignores the (small, and for Poisson data spurious) information in
//! the dependence of the variance on θ. For pure shot noise it is exact: the
//! Poisson Fisher information is `(∂μ)²/μ`.
//!
//! **Saturation.** A pixel records `clamp(X, lo, hi)` (the sensor's
//! [`Sensor::clip_levels`]): a censored (Tobit) normal observation. Its information
//! about its mean is
//!
//! ```text
//! w_k = [ Φ(b) − Φ(a) − (bφ(b) − aφ(a)) + φ(a)²/Φ(a) + φ(b)²/(1 − Φ(b)) ] / var_k ,
//! a = (lo − μ_k)/s_k ,  b = (hi − μ_k)/s_k ,  s_k = √var_k
//! ```
//!
//! so a pixel far above full scale contributes nothing, and pixels in the
//! transition contribute what a clipped reading really tells. (Without read
//! noise the lower level is not a censoring point: photon counts are never
//! negative.)
//!
//! **Parameters.** θ = (x, y, amplitude, background, width), the nuisance
//! parameters free by default ([`CrlbParams`]); the width is σ for a Gaussian (both
//! σ scaled together for an ellipse) and the diameter of a disc (the edge blur
//! is known). Derivatives are central differences of the pixel model (steps in
//! [`CrlbParams`]; the model is smooth to ~1e-12, see [`crate::sim::model`]).
//! The matrix is equilibrated (`D I D`, `D = diag(I_ii^{-½})`) and inverted by
//! Cholesky; `σ_x = √(I⁻¹)_xx`. A singular information matrix (no signal, a
//! window that misses the spot) gives `σ = ∞`.
//!
//! The generic entry point [`crlb_from_model`] takes any closure that renders the
//! expected pixel values of a window for a parameter vector — so diffracted
//! scenes, crowded spots or other models get a bound by the same code.
//!
//! ```
//! use spot_core::sim::crlb::crlb_for_spot;
//! use spot_core::sim::{model::SpotSpec, sensor::Sensor};
//! // Gaussian σ = 2 px, peak 100 DN, additive noise 5 DN: σ_x ≈ 0.815 · s/A.
//! let spot = SpotSpec::gaussian(20.3, 19.8, 100.0, 2.0);
//! let sensor = Sensor::additive(65535, 1000.0, 5.0);
//! let b = crlb_for_spot(&spot, &sensor, None);
//! assert!((b.sigma_x / (5.0 / 100.0) - 0.815).abs() < 0.005);
//! ```

use crate::error::{Error, check};
use crate::geom::Rect;
use crate::math::norm_cdf;
use crate::sim::diffraction::{Diffraction, diffracted_window};
use crate::sim::model::{SpotModel, SpotSpec};
use crate::sim::sensor::Sensor;
use nalgebra::DMatrix;

/// How [`crlb_for_spot_with`] sets up the bound.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct CrlbParams {
    /// Pixels used, in frame coordinates; `None` = the spot's whole support
    /// ([`SpotSpec::support_bounds`]), clipped to the frame when `frame` is given.
    /// A 6×6 window is paper 2's ROI.
    pub window: Option<Rect>,
    /// Frame size `(width, height)`: clips the window, and places the sensor's
    /// background gradient (about the frame centre). `None`: no clipping, flat
    /// background `Sensor::background`.
    pub frame: Option<(usize, usize)>,
    /// Amplitude unknown (estimated jointly). Default true.
    pub free_amplitude: bool,
    /// Background level unknown. Default true.
    pub free_background: bool,
    /// Width (σ or diameter) unknown. Default true.
    pub free_width: bool,
    /// Treat clipped pixels as censored observations (Tobit). Default true;
    /// `false` ignores clipping (the bound of an ideal, unclipped sensor).
    pub censoring: bool,
    /// Central-difference step in x and y, px. Default 1e-3 (truncation error
    /// ~ (h/σ)²/6 < 1e-5 relative for σ ≥ 0.3 px, rounding ~1e-13).
    pub position_step: f64,
    /// Central-difference step of the width, relative. Default 1e-3.
    pub width_step: f64,
    /// Defocus ringing applied to the spot before sampling (differentiated by the
    /// same finite differences). Default `None`.
    pub diffraction: Option<Diffraction>,
}

impl Default for CrlbParams {
    fn default() -> Self {
        CrlbParams {
            window: None,
            frame: None,
            free_amplitude: true,
            free_background: true,
            free_width: true,
            censoring: true,
            position_step: 1e-3,
            width_step: 1e-3,
            diffraction: None,
        }
    }
}

impl CrlbParams {
    /// Checks the steps, the window and the diffraction model.
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("position_step", self.position_step, 1e-7, 0.1)?;
        check::in_range("width_step", self.width_step, 1e-7, 0.1)?;
        if let Some(w) = self.window {
            // Coordinates must stay far from overflow (Rect::right adds them).
            const LIMIT: usize = usize::MAX / 4;
            if w.x > LIMIT || w.y > LIMIT || w.width > LIMIT || w.height > LIMIT {
                return Err(Error::invalid(
                    "window",
                    w,
                    "a rectangle with coordinates below usize::MAX / 4",
                ));
            }
            if w.is_empty() {
                return Err(Error::invalid("window", w, "a non-empty rectangle"));
            }
            if let Some((fw, fh)) = self.frame
                && !w.fits_in(fw, fh)
            {
                return Err(Error::RectOutOfBounds {
                    rect: w,
                    width: fw,
                    height: fh,
                });
            }
        }
        if let Some(d) = &self.diffraction {
            d.validate()?;
        }
        Ok(())
    }
}

/// A Cramér–Rao bound.
#[derive(Clone, Debug, PartialEq)]
pub struct Crlb {
    /// Lower bound on the std of an unbiased x estimate, px (∞ if not identifiable,
    /// NaN if the inputs were invalid).
    pub sigma_x: f64,
    /// Same for y.
    pub sigma_y: f64,
    /// Parameter names, in the order of the matrices (`"x"`, `"y"`, `"amplitude"`,
    /// `"background"`, `"width"` for spots).
    pub params: Vec<&'static str>,
    /// The Fisher information matrix.
    pub fisher: DMatrix<f64>,
    /// Its inverse, the bound on the covariance; `None` when singular.
    pub covariance: Option<DMatrix<f64>>,
    /// Number of pixels summed.
    pub pixels: usize,
}

impl Crlb {
    /// A bound that could not be computed (NaN everywhere).
    pub fn undefined() -> Crlb {
        Crlb {
            sigma_x: f64::NAN,
            sigma_y: f64::NAN,
            params: Vec::new(),
            fisher: DMatrix::zeros(0, 0),
            covariance: None,
            pixels: 0,
        }
    }

    /// The bound on the std of parameter `name` (NaN if absent, ∞ if singular).
    pub fn std_of(&self, name: &str) -> f64 {
        let Some(i) = self.params.iter().position(|p| *p == name) else {
            return f64::NAN;
        };
        match &self.covariance {
            Some(c) => c[(i, i)].max(0.0).sqrt(),
            None => f64::INFINITY,
        }
    }
}

/// Standard normal density via `libm` (bit-identical on every platform).
#[inline]
fn norm_pdf(x: f64) -> f64 {
    libm::exp(-0.5 * x * x)
        * (0.5 * std::f64::consts::FRAC_2_SQRT_PI * std::f64::consts::FRAC_1_SQRT_2)
}

/// Information about its mean carried by one clipped normal reading, times its
/// variance: 1 for an unclipped pixel, → 0 deep in saturation. `lo`, `hi`: the
/// clip levels, `mean`, `sd`: of the unclipped value.
pub fn censored_information_factor(mean: f64, sd: f64, lo: f64, hi: f64) -> f64 {
    let a = (lo - mean) / sd;
    let b = (hi - mean) / sd;
    if a.is_nan() || b.is_nan() {
        return 0.0;
    }
    let (pa, pb) = (norm_pdf(a), norm_pdf(b));
    let (ca, qb) = (norm_cdf(a), norm_cdf(-b));
    // ∫_a^b t² φ(t) dt = Φ(b) − Φ(a) − (bφ(b) − aφ(a)), computed as
    // 1 − Φ(a) − Q(b) for accuracy when both tails are small.
    let (ta, tb) = (
        if a.is_finite() { a * pa } else { 0.0 },
        if b.is_finite() { b * pb } else { 0.0 },
    );
    let mut f = (1.0 - ca - qb) - (tb - ta);
    if ca > 0.0 {
        f += pa * pa / ca;
    }
    if qb > 0.0 {
        f += pb * pb / qb;
    }
    f.clamp(0.0, 1.0)
}

/// Per-pixel Fisher weights `w_k` for means `mu` under `sensor` (see the
/// [module docs](self)).
fn pixel_weights(mu: &[f64], sensor: &Sensor, censoring: bool) -> Result<Vec<f64>, Error> {
    let (lo, hi) = sensor.clip_levels();
    // With pure shot noise a reading is a count, never below 0: the Gaussian
    // approximation's mass below zero is not a clipped reading, so only read
    // noise makes the lower clip level a censoring point.
    let lo = if sensor.read_noise > 0.0 {
        lo
    } else {
        f64::NEG_INFINITY
    };
    mu.iter()
        .map(|&m| {
            let var = sensor.variance(m);
            if var == 0.0 && m <= 0.0 {
                // A pure-shot-noise pixel with no light carries no information
                // (its derivatives vanish too).
                return Ok(0.0);
            }
            if !(var.is_finite() && var > 0.0) {
                return Err(Error::invalid(
                    "sensor noise",
                    var,
                    "a positive pixel variance (a noise-free sensor has a zero bound)",
                ));
            }
            if var < 1e-250 {
                // Only a pure-shot-noise pixel can be this dark; its information
                // (∂μ)²/μ is ~μ, and 1/var would overflow.
                return Ok(0.0);
            }
            let f = if censoring {
                censored_information_factor(m, var.sqrt(), lo, hi)
            } else {
                1.0
            };
            Ok(f / var)
        })
        .collect()
}

/// Central-difference Jacobian `d[i][k] = ∂μ_k/∂θ_i` and the base means.
pub(crate) fn jacobian<F>(
    theta: &[f64],
    steps: &[f64],
    n_pixels: usize,
    model: &mut F,
) -> Result<(Vec<f64>, Vec<Vec<f64>>), Error>
where
    F: FnMut(&[f64], &mut [f64]) -> Result<(), Error>,
{
    let mut base = vec![0.0; n_pixels];
    model(theta, &mut base)?;
    let mut plus = vec![0.0; n_pixels];
    let mut minus = vec![0.0; n_pixels];
    let mut jac = Vec::with_capacity(theta.len());
    let mut t = theta.to_vec();
    for i in 0..theta.len() {
        let h = steps[i];
        t[i] = theta[i] + h;
        model(&t, &mut plus)?;
        t[i] = theta[i] - h;
        model(&t, &mut minus)?;
        t[i] = theta[i];
        let inv = 0.5 / h;
        jac.push(
            plus.iter()
                .zip(&minus)
                .map(|(p, m)| (p - m) * inv)
                .collect(),
        );
    }
    Ok((base, jac))
}

/// The Fisher information matrix of a model: `model(θ, out)` writes the expected
/// values (DN, background included) of `n_pixels` pixels; derivatives are central
/// differences with `steps`.
pub fn fisher_information<F>(
    theta: &[f64],
    steps: &[f64],
    n_pixels: usize,
    sensor: &Sensor,
    censoring: bool,
    mut model: F,
) -> Result<DMatrix<f64>, Error>
where
    F: FnMut(&[f64], &mut [f64]) -> Result<(), Error>,
{
    if theta.len() != steps.len() || theta.is_empty() {
        return Err(Error::invalid(
            "steps",
            steps.len(),
            &format!("one positive step per parameter ({})", theta.len()),
        ));
    }
    for (i, (&t, &h)) in theta.iter().zip(steps).enumerate() {
        check::finite(&format!("theta[{i}]"), t)?;
        check::positive(&format!("steps[{i}]"), h)?;
    }
    check_pixels(n_pixels)?;
    sensor.validate()?;
    let (base, jac) = jacobian(theta, steps, n_pixels, &mut model)?;
    fisher_from_jacobian(&base, &jac, sensor, censoring)
}

/// `I_ij = Σ_k w_k J_ik J_jk` for means `base` and Jacobian rows `jac`.
fn fisher_from_jacobian(
    base: &[f64],
    jac: &[Vec<f64>],
    sensor: &Sensor,
    censoring: bool,
) -> Result<DMatrix<f64>, Error> {
    let w = pixel_weights(base, sensor, censoring)?;
    let n = jac.len();
    let mut fisher = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        for j in 0..=i {
            let v: f64 = jac[i]
                .iter()
                .zip(&jac[j])
                .zip(&w)
                .map(|((a, b), w)| a * b * w)
                .sum();
            fisher[(i, j)] = v;
            fisher[(j, i)] = v;
        }
    }
    Ok(fisher)
}

/// The bound from a Fisher matrix and parameter names.
fn crlb_from_fisher(names: &[&'static str], fisher: DMatrix<f64>, pixels: usize) -> Crlb {
    let covariance = invert_fisher(&fisher);
    let mut b = Crlb {
        sigma_x: f64::NAN,
        sigma_y: f64::NAN,
        params: names.to_vec(),
        fisher,
        covariance,
        pixels,
    };
    b.sigma_x = b.std_of("x");
    b.sigma_y = b.std_of("y");
    b
}

/// Largest number of pixels a bound is summed over (8192²): bounds memory.
pub const MAX_WINDOW_PIXELS: usize = 1 << 26;

fn check_pixels(n: usize) -> Result<(), Error> {
    if n > MAX_WINDOW_PIXELS {
        return Err(Error::invalid(
            "window",
            format!("{n} pixels"),
            &format!("at most {MAX_WINDOW_PIXELS} pixels"),
        ));
    }
    Ok(())
}

/// Inverts a Fisher matrix after equilibration; `None` when singular.
pub fn invert_fisher(fisher: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = fisher.nrows();
    if n == 0 || fisher.ncols() != n || fisher.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let d: Vec<f64> = (0..n).map(|i| fisher[(i, i)]).collect();
    if d.iter().any(|&v| v <= 0.0) {
        return None;
    }
    let s: Vec<f64> = d.iter().map(|v| 1.0 / v.sqrt()).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| fisher[(i, j)] * s[i] * s[j]);
    let chol = scaled.cholesky()?;
    let inv = chol.inverse();
    // A numerically singular matrix passes Cholesky with a tiny pivot; reject
    // condition numbers beyond what f64 can invert meaningfully.
    if inv.iter().any(|v| !v.is_finite() || v.abs() > 1e13) {
        return None;
    }
    Some(DMatrix::from_fn(n, n, |i, j| inv[(i, j)] * s[i] * s[j]))
}

/// The bound from a generic model (see [`fisher_information`]); `names` labels
/// the parameters, and `σ_x`, `σ_y` are read at the ones named `"x"` and `"y"`
/// (NaN if absent).
///
/// Example: a spot (σ = 2 px) crowded by a neighbour 1.5 px away, both positions
/// unknown — the bound on the first spot's x rises above the isolated one (the
/// derivative patterns of the two correlate with ρ ≈ 0.6).
///
/// ```
/// use spot_core::sim::crlb::{crlb_for_spot, crlb_from_model};
/// use spot_core::sim::{model::SpotSpec, sensor::Sensor};
/// let sensor = Sensor::additive(65535, 100.0, 5.0);
/// let (w, h) = (40usize, 30usize);
/// let model = |t: &[f64], out: &mut [f64]| {
///     let a = SpotSpec::gaussian(t[0], t[1], 100.0, 2.0).model()?;
///     let b = SpotSpec::gaussian(t[2], 15.0, 100.0, 2.0).model()?;
///     let mut tmp = vec![0.0; w * h];
///     a.render_window(0, 0, w, h, out)?;
///     b.render_window(0, 0, w, h, &mut tmp)?;
///     for (o, v) in out.iter_mut().zip(&tmp) {
///         *o += v + 100.0;
///     }
///     Ok(())
/// };
/// let crowded = crlb_from_model(&["x", "y", "x2"], &[18.2, 15.1, 19.7], &[1e-3; 3], w * h, &sensor, true, model).unwrap();
/// let alone = crlb_for_spot(&SpotSpec::gaussian(18.2, 15.1, 100.0, 2.0), &sensor, None);
/// assert!(crowded.sigma_x > 1.2 * alone.sigma_x);
/// ```
pub fn crlb_from_model<F>(
    names: &[&'static str],
    theta: &[f64],
    steps: &[f64],
    n_pixels: usize,
    sensor: &Sensor,
    censoring: bool,
    model: F,
) -> Result<Crlb, Error>
where
    F: FnMut(&[f64], &mut [f64]) -> Result<(), Error>,
{
    if names.len() != theta.len() {
        return Err(Error::invalid(
            "names",
            names.len(),
            &format!("one name per parameter ({})", theta.len()),
        ));
    }
    let fisher = fisher_information(theta, steps, n_pixels, sensor, censoring, model)?;
    Ok(crlb_from_fisher(names, fisher, n_pixels))
}

/// The bound for one spot with all nuisance parameters free over `window`
/// (`None` = whole support). NaN sigmas for an invalid spec or sensor; use
/// [`crlb_for_spot_with`] for the error and for the other options.
pub fn crlb_for_spot(spot: &SpotSpec, sensor: &Sensor, window: Option<Rect>) -> Crlb {
    let params = CrlbParams {
        window,
        ..CrlbParams::default()
    };
    crlb_for_spot_with(spot, sensor, &params).unwrap_or_else(|_| Crlb::undefined())
}

/// The window `(x0, y0, w, h)` in frame pixels a spot's bound is summed over;
/// `None` when it does not overlap the frame.
pub(crate) fn spot_window(
    spot: &SpotSpec,
    params: &CrlbParams,
) -> Result<Option<(i64, i64, usize, usize)>, Error> {
    let (x0, y0, x1, y1) = match params.window {
        Some(r) => (
            r.x as i64,
            r.y as i64,
            r.right() as i64 - 1,
            r.bottom() as i64 - 1,
        ),
        None => spot
            .support_bounds()
            .ok_or_else(|| Error::invalid("spot", format!("{spot:?}"), "a finite spot"))?,
    };
    let (x0, y0, x1, y1) = match params.frame {
        Some((w, h)) => match Rect::from_corners_clamped(x0, y0, x1, y1, w, h) {
            Some(r) => (
                r.x as i64,
                r.y as i64,
                r.right() as i64 - 1,
                r.bottom() as i64 - 1,
            ),
            None => return Ok(None),
        },
        None => (x0, y0, x1, y1),
    };
    let (w, h) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
    check_pixels(w.saturating_mul(h))?;
    Ok(Some((x0, y0, w, h)))
}

/// The bound for one spot, with the options of [`CrlbParams`].
pub fn crlb_for_spot_with(
    spot: &SpotSpec,
    sensor: &Sensor,
    params: &CrlbParams,
) -> Result<Crlb, Error> {
    crlb_for_model(&SpotModel::new(spot)?, sensor, params)
}

/// [`crlb_for_spot_with`] for an already prepared model (saves rebuilding a
/// disc's radial table when the caller has one).
///
/// Position and width derivatives are central differences of the rendered
/// window; the model is linear in the amplitude and the background offset, so
/// those two columns are exact (`μ_signal / A` and 1) — with or without
/// diffraction, which is homogeneous of degree one in the intensity.
pub fn crlb_for_model(
    model: &SpotModel,
    sensor: &Sensor,
    params: &CrlbParams,
) -> Result<Crlb, Error> {
    params.validate()?;
    sensor.validate()?;
    let spot = model.spec();
    let Some((x0, y0, w, h)) = spot_window(spot, params)? else {
        // No pixel of the spot in the frame: nothing can be measured.
        return Ok(Crlb {
            sigma_x: f64::INFINITY,
            sigma_y: f64::INFINITY,
            ..Crlb::undefined()
        });
    };
    let n = w * h;
    let render = |m: &SpotModel, out: &mut [f64]| -> Result<(), Error> {
        match &params.diffraction {
            Some(d) => diffracted_window(m, d, x0, y0, w, h, out),
            None => m.render_window(x0, y0, w, h, out),
        }
    };
    // Known background per pixel (level and gradient); the free parameter is an
    // offset on top of it.
    let mut base = vec![0.0; n];
    render(model, &mut base)?;
    let signal = base.clone();
    for (k, b) in base.iter_mut().enumerate() {
        let (px, py) = ((x0 + (k % w) as i64) as f64, (y0 + (k / w) as i64) as f64);
        *b += match params.frame {
            Some((fw, fh)) => sensor.background_at(px, py, fw, fh),
            None => sensor.background,
        };
    }
    let mut names = vec!["x", "y"];
    let mut jac: Vec<Vec<f64>> = Vec::with_capacity(5);
    let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
    let mut central = |mp: &SpotModel, mm: &SpotModel, h: f64| -> Result<Vec<f64>, Error> {
        render(mp, &mut plus)?;
        render(mm, &mut minus)?;
        Ok(plus
            .iter()
            .zip(&minus)
            .map(|(p, m)| (p - m) * (0.5 / h))
            .collect())
    };
    let (x, y, a) = (spot.x, spot.y, spot.amplitude);
    let hp = params.position_step;
    jac.push(central(
        &model.with_params(x + hp, y, a),
        &model.with_params(x - hp, y, a),
        hp,
    )?);
    jac.push(central(
        &model.with_params(x, y + hp, a),
        &model.with_params(x, y - hp, a),
        hp,
    )?);
    if params.free_amplitude {
        names.push("amplitude");
        jac.push(if a > 0.0 {
            signal.iter().map(|s| s / a).collect()
        } else {
            let mut unit = vec![0.0; n];
            render(&model.with_params(x, y, 1.0), &mut unit)?;
            unit
        });
    }
    if params.free_background {
        names.push("background");
        jac.push(vec![1.0; n]);
    }
    if params.free_width {
        names.push("width");
        let w0 = spot.profile.width();
        let hw = w0 * params.width_step;
        let scaled = |f: f64| {
            SpotModel::new(&SpotSpec {
                profile: spot.profile.scaled_width(f),
                ..*spot
            })
        };
        let (mp, mm) = (
            scaled(1.0 + params.width_step)?,
            scaled(1.0 - params.width_step)?,
        );
        jac.push(central(&mp, &mm, hw)?);
    }
    let fisher = fisher_from_jacobian(&base, &jac, sensor, params.censoring)?;
    Ok(crlb_from_fisher(&names, fisher, n))
}

/// The joint bound of a group of spots that share pixels: θ = (x, y,
/// amplitude, width) of **every** spot and one background offset, over the
/// union of their supports clipped to the `frame` (with the sensor's known
/// background, gradient and vignetting under them). Returns `(σ_x, σ_y)` per
/// spot, in the order given; `∞` when a spot cannot be told apart from the
/// others (e.g. two spots at the same place), `∞` for all when the group misses
/// the frame.
///
/// The nuisance parameters are those of [`crlb_for_spot`] for each spot, so for
/// spots far apart the bound of each tends to its isolated bound, and for close
/// spots it is what any estimator that must also find the neighbour can reach.
///
/// ```
/// use spot_core::sim::crlb::{crlb_for_group, crlb_for_spot_with, CrlbParams};
/// use spot_core::sim::{model::SpotSpec, sensor::Sensor};
/// let sensor = Sensor::bits(12);
/// let a = SpotSpec::gaussian(30.2, 30.6, 2000.0, 1.2);
/// let near = SpotSpec::gaussian(33.0, 30.6, 2000.0, 1.2); // 1 FWHM apart
/// let alone = crlb_for_spot_with(&a, &sensor, &CrlbParams { frame: Some((64, 64)), ..CrlbParams::default() }).unwrap();
/// let pair = crlb_for_group(&[a, near], &sensor, (64, 64), true).unwrap();
/// assert!(pair[0].0 > 2.0 * alone.sigma_x);
/// ```
pub fn crlb_for_group(
    specs: &[SpotSpec],
    sensor: &Sensor,
    frame: (usize, usize),
    censoring: bool,
) -> Result<Vec<(f64, f64)>, Error> {
    sensor.validate()?;
    let inf = vec![(f64::INFINITY, f64::INFINITY); specs.len()];
    let mut b = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    for s in specs {
        s.validate()?;
        let (x0, y0, x1, y1) = s
            .support_bounds()
            .ok_or_else(|| Error::invalid("spot", format!("{s:?}"), "a finite spot"))?;
        b = (b.0.min(x0), b.1.min(y0), b.2.max(x1), b.3.max(y1));
    }
    if specs.is_empty() {
        return Ok(inf);
    }
    let (fw, fh) = frame;
    let Some(r) = Rect::from_corners_clamped(b.0, b.1, b.2, b.3, fw, fh) else {
        return Ok(inf);
    };
    let (x0, y0, w, h) = (r.x as i64, r.y as i64, r.width, r.height);
    let n = w * h;
    check_pixels(n)?;
    let mut base: Vec<f64> = (0..n)
        .map(|k| {
            let (px, py) = ((x0 + (k % w) as i64) as f64, (y0 + (k / w) as i64) as f64);
            sensor.background_at(px, py, fw, fh)
        })
        .collect();
    let (mut plus, mut minus, mut signal) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut jac: Vec<Vec<f64>> = Vec::with_capacity(4 * specs.len() + 1);
    let hp = CrlbParams::default().position_step;
    let hw_rel = CrlbParams::default().width_step;
    for spot in specs {
        let model = SpotModel::new(spot)?;
        model.render_window(x0, y0, w, h, &mut signal)?;
        for (b, s) in base.iter_mut().zip(&signal) {
            *b += s;
        }
        let mut central = |mp: &SpotModel, mm: &SpotModel, h_: f64| -> Result<Vec<f64>, Error> {
            mp.render_window(x0, y0, w, h, &mut plus)?;
            mm.render_window(x0, y0, w, h, &mut minus)?;
            Ok(plus
                .iter()
                .zip(&minus)
                .map(|(p, m)| (p - m) * (0.5 / h_))
                .collect())
        };
        let (x, y, a) = (spot.x, spot.y, spot.amplitude);
        jac.push(central(
            &model.with_params(x + hp, y, a),
            &model.with_params(x - hp, y, a),
            hp,
        )?);
        jac.push(central(
            &model.with_params(x, y + hp, a),
            &model.with_params(x, y - hp, a),
            hp,
        )?);
        let scaled = |f: f64| {
            SpotModel::new(&SpotSpec {
                profile: spot.profile.scaled_width(f),
                ..*spot
            })
        };
        let hw = spot.profile.width() * hw_rel;
        let (mp, mm) = (scaled(1.0 + hw_rel)?, scaled(1.0 - hw_rel)?);
        let width_column = central(&mp, &mm, hw)?;
        jac.push(if a > 0.0 {
            signal.iter().map(|s| s / a).collect()
        } else {
            let mut unit = vec![0.0; n];
            model
                .with_params(x, y, 1.0)
                .render_window(x0, y0, w, h, &mut unit)?;
            unit
        });
        jac.push(width_column);
    }
    jac.push(vec![1.0; n]);
    let fisher = fisher_from_jacobian(&base, &jac, sensor, censoring)?;
    let Some(cov) = invert_fisher(&fisher) else {
        return Ok(inf);
    };
    Ok((0..specs.len())
        .map(|i| {
            (
                cov[(4 * i, 4 * i)].max(0.0).sqrt(),
                cov[(4 * i + 1, 4 * i + 1)].max(0.0).sqrt(),
            )
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::gauss_pixel_fraction;
    use crate::sim::model::Profile;
    use std::f64::consts::PI;

    fn unclipped(noise: f64) -> Sensor {
        Sensor::additive(65535, 1000.0, noise)
    }

    #[test]
    fn jacobian_matches_analytic_gaussian_derivatives() {
        let (x, y, a, s) = (5.37, 4.81, 150.0, 1.3);
        let (w, h) = (11usize, 11usize);
        let mut model = |t: &[f64], out: &mut [f64]| {
            let m = SpotSpec::gaussian(t[0], t[1], t[2], t[3]).model()?;
            m.render_window(0, 0, w, h, out)
        };
        let (_, jac) = jacobian(
            &[x, y, a, s],
            &[1e-3, 1e-3, 0.15, 1.3e-3],
            w * h,
            &mut model,
        )
        .unwrap();
        // μ = A·2πσ²·fx·fy, fx = Φ((p+½−x)/σ) − Φ((p−½−x)/σ).
        let f = |p: f64, c: f64, s: f64| gauss_pixel_fraction(p, c, s);
        let df_dc = |p: f64, c: f64, s: f64| {
            (norm_pdf((p - 0.5 - c) / s) - norm_pdf((p + 0.5 - c) / s)) / s
        };
        let df_ds = |p: f64, c: f64, s: f64| {
            let (u1, u0) = ((p + 0.5 - c) / s, (p - 0.5 - c) / s);
            -(u1 * norm_pdf(u1) - u0 * norm_pdf(u0)) / s
        };
        let mut worst = [0.0f64; 4];
        let scale = [a, a, 1.0, a];
        for k in 0..w * h {
            let (px, py) = ((k % w) as f64, (k / w) as f64);
            let c = a * 2.0 * PI * s * s;
            let (fx, fy) = (f(px, x, s), f(py, y, s));
            let analytic = [
                c * df_dc(px, x, s) * fy,
                c * fx * df_dc(py, y, s),
                2.0 * PI * s * s * fx * fy,
                a * 2.0
                    * PI
                    * (2.0 * s * fx * fy + s * s * (df_ds(px, x, s) * fy + fx * df_ds(py, y, s))),
            ];
            for i in 0..4 {
                worst[i] = worst[i].max((jac[i][k] - analytic[i]).abs() / scale[i]);
            }
        }
        // Central differences at h = 1e-3 σ-relative: error ≈ h²/6 · |μ'''| ~ 1e-7.
        assert!(
            worst.iter().all(|&e| e < 1e-6),
            "relative Jacobian errors {worst:?}"
        );
    }

    #[test]
    fn gaussian_additive_noise_matches_closed_form() {
        // NOTES.md: σ_x ≥ 0.798·s/A untruncated; pixel-integrated ≈ 0.815 at σ = 2;
        // σ_a²/σ² = 1 + 1/(12σ²) is the pixel-integration factor.
        let (a, s) = (100.0, 5.0);
        let sensor = unclipped(s);
        for (sigma, expected) in [(2.0, 0.8146), (4.0, 0.8021), (1.0, 0.8644)] {
            let mut ratios = Vec::new();
            for (dx, dy) in [(0.0, 0.0), (0.5, 0.5), (0.23, -0.41), (-0.37, 0.12)] {
                let spot = SpotSpec::gaussian(30.0 + dx, 30.0 + dy, a, sigma);
                let b = crlb_for_spot(&spot, &sensor, None);
                ratios.push(b.sigma_x / (s / a));
                assert!((b.sigma_x - b.sigma_y).abs() < 0.02 * b.sigma_x || dx != dy);
            }
            let closed = (2.0 / PI).sqrt() * (1.0 + 1.0 / (12.0 * sigma * sigma));
            println!("σ = {sigma}: σ_x·A/s = {ratios:.4?}, (2/π)^½·σ_a²/σ² = {closed:.4}");
            for r in &ratios {
                assert!(
                    (r - expected).abs() < 0.005 * expected,
                    "σ={sigma}: {r} vs {expected}"
                );
                assert!(
                    (r - closed).abs() < 0.005 * closed,
                    "σ={sigma}: {r} vs {closed}"
                );
            }
        }
    }

    #[test]
    fn six_by_six_window_raises_the_bound() {
        // NOTES.md: a 6×6 ROI raises the bound ≈1.2× at σ = 2 and ≈1.8× at σ = 3.
        // Those figures hold for a spot on a pixel centre — paper 2's integer seed,
        // where the even window sits half a pixel off-centre (pixels 20..25 around
        // x = 22). Centred in the window (x = 22.5) the penalty is smaller. All
        // nuisances free; by symmetry the x bound does not depend on whether the
        // background is known when the window is centred.
        let (a, s) = (100.0, 5.0);
        let sensor = unclipped(s);
        let window = Some(Rect::new(20, 20, 6, 6));
        for (sigma, factor, centred_factor) in [(2.0, 1.2, 1.144), (3.0, 1.8, 1.672)] {
            let on_pixel = SpotSpec::gaussian(22.0, 22.0, a, sigma);
            let got = crlb_for_spot(&on_pixel, &sensor, window).sigma_x
                / crlb_for_spot(&on_pixel, &sensor, None).sigma_x;
            let centred = SpotSpec::gaussian(22.5, 22.5, a, sigma);
            let got_c = crlb_for_spot(&centred, &sensor, window).sigma_x
                / crlb_for_spot(&centred, &sensor, None).sigma_x;
            let known_bg = CrlbParams {
                window,
                free_background: false,
                ..CrlbParams::default()
            };
            let got_kb = crlb_for_spot_with(&centred, &sensor, &known_bg)
                .unwrap()
                .sigma_x
                / crlb_for_spot(&centred, &sensor, None).sigma_x;
            println!(
                "σ = {sigma}: 6×6 / full = {got:.3} on a pixel centre (NOTES ≈ {factor}), {got_c:.3} centred, {got_kb:.3} centred with known background"
            );
            assert!((got - factor).abs() < 0.03 * factor, "σ={sigma}: {got}");
            assert!((got_c - centred_factor).abs() < 0.005, "σ={sigma}: {got_c}");
            assert!((got_kb - got_c).abs() < 1e-6);
        }
    }

    #[test]
    fn photon_limited_matches_thompson() {
        // Pure shot noise (gain 1 DN/e⁻, no read noise, no quantisation), no
        // background, N = 10⁵ photons. Known σ and background, free x, y, amplitude
        // (the amplitude is orthogonal to x for Poisson data). Thompson et al. 2002:
        // var = σ_a²/N, σ_a² = σ² + 1/12.
        let sensor = Sensor {
            gain: 1.0,
            read_noise: 0.0,
            background: 0.0,
            quantize: false,
            full_scale: 65535,
            storage: crate::sim::sensor::Storage::U16,
            ..Sensor::default()
        };
        let params = CrlbParams {
            free_background: false,
            free_width: false,
            ..CrlbParams::default()
        };
        for sigma in [1.0, 1.5, 2.0, 3.0] {
            let n_photons = 1e5;
            let amp = n_photons / (2.0 * PI * sigma * sigma);
            let spot = SpotSpec::gaussian(40.3, 40.1, amp, sigma);
            let b = crlb_for_spot_with(&spot, &sensor, &params).unwrap();
            let thompson = ((sigma * sigma + 1.0 / 12.0) / n_photons).sqrt();
            let ratio = b.sigma_x / thompson;
            println!(
                "σ = {sigma}: σ_x = {:.6e}, Thompson {thompson:.6e}, ratio {ratio:.6}",
                b.sigma_x
            );
            // Measured agreement is better than 1e-5 for σ ≥ 1 px.
            assert!((ratio - 1.0).abs() < 1e-3, "σ={sigma}: ratio {ratio}");
        }
    }

    #[test]
    fn saturated_disc_edge_bound() {
        // NOTES.md: var(x̂) ≥ 2σ_b s²/(√π R H²) for an unclipped disc. The pixel
        // box widens the edge: σ_eff² = σ_b² + 1/12 makes it 2σ_eff s²/(√π R H²).
        let (h, s) = (200.0, 4.0);
        let sensor = unclipped(s);
        for (d, sb) in [(12.0, 0.8), (15.0, 1.0), (8.0, 0.6), (10.0, 0.5)] {
            let r = 0.5 * d;
            let spot = SpotSpec::disc(30.31, 29.87, h, d, sb);
            let b = crlb_for_spot(&spot, &sensor, None);
            let closed = (2.0 * sb * s * s / (PI.sqrt() * r * h * h)).sqrt();
            let eff = (sb * sb + 1.0 / 12.0).sqrt();
            let closed_eff = (2.0 * eff * s * s / (PI.sqrt() * r * h * h)).sqrt();
            println!(
                "D={d} σ_b={sb}: σ_x = {:.5}, closed {closed:.5} (×{:.3}), pixel-widened {closed_eff:.5} (×{:.3})",
                b.sigma_x,
                b.sigma_x / closed,
                b.sigma_x / closed_eff
            );
            assert!(
                (b.sigma_x / closed_eff - 1.0).abs() < 0.03,
                "D={d}: {} vs {closed_eff}",
                b.sigma_x
            );
        }
    }

    #[test]
    fn clipping_raises_the_disc_bound_and_tobit_behaves() {
        // An 8-bit sensor: plateau 10 + 500 DN clips at 255. With censoring the bound
        // rises above the unclipped one; information comes from the transition.
        let spot = SpotSpec::disc(30.4, 30.2, 500.0, 12.0, 0.7);
        let clipped = Sensor::additive(255, 10.0, 3.0);
        let ideal = Sensor::additive(65535, 10.0, 3.0);
        let b_clip = crlb_for_spot(&spot, &clipped, None);
        let b_ideal = crlb_for_spot(&spot, &ideal, None);
        let no_censor = crlb_for_spot_with(
            &spot,
            &clipped,
            &CrlbParams {
                censoring: false,
                ..CrlbParams::default()
            },
        )
        .unwrap();
        println!(
            "clipped σ_x = {:.5}, unclipped {:.5} (×{:.2}); clipping ignored {:.5}",
            b_clip.sigma_x,
            b_ideal.sigma_x,
            b_clip.sigma_x / b_ideal.sigma_x,
            no_censor.sigma_x
        );
        assert!(b_clip.sigma_x > 1.2 * b_ideal.sigma_x);
        // Ignoring the clip gives the ideal sensor's bound (up to the 0.08 % of
        // background readings that clip at 0 on the ideal sensor too).
        assert!((no_censor.sigma_x / b_ideal.sigma_x - 1.0).abs() < 1e-4);
        // The censored information factor: 1 unclipped, 0 deep in saturation, ½-ish
        // at the clip level, monotone in between.
        assert!((censored_information_factor(100.0, 2.0, 0.5, 254.5) - 1.0).abs() < 1e-15);
        assert!(censored_information_factor(400.0, 2.0, 0.5, 254.5) < 1e-15);
        let mid = censored_information_factor(254.5, 2.0, 0.5, 254.5);
        assert!(mid > 0.4 && mid < 0.9, "{mid}");
        let mut prev = 1.0;
        for k in 0..100 {
            let f = censored_information_factor(245.0 + k as f64 * 0.2, 2.0, 0.5, 254.5);
            assert!(f <= prev + 1e-15);
            prev = f;
        }
    }

    #[test]
    fn elliptical_and_degenerate_cases() {
        let sensor = unclipped(5.0);
        // An ellipse elongated along x has a worse x bound than y.
        let e = SpotSpec {
            x: 20.2,
            y: 20.6,
            amplitude: 100.0,
            profile: Profile::EllipticalGaussian {
                sigma_x: 3.0,
                sigma_y: 1.5,
                theta: 0.0,
            },
        };
        let b = crlb_for_spot(&e, &sensor, None);
        assert!(b.sigma_x > 1.2 * b.sigma_y, "{} {}", b.sigma_x, b.sigma_y);
        // Zero amplitude: not identifiable.
        let z = crlb_for_spot(&SpotSpec::gaussian(10.0, 10.0, 0.0, 2.0), &sensor, None);
        assert_eq!(z.sigma_x, f64::INFINITY);
        // A window away from the spot: nothing to measure.
        let far = crlb_for_spot(
            &SpotSpec::gaussian(10.0, 10.0, 100.0, 1.0),
            &sensor,
            Some(Rect::new(40, 40, 5, 5)),
        );
        assert_eq!(far.sigma_x, f64::INFINITY);
        // Invalid inputs: NaN, not a panic.
        assert!(
            crlb_for_spot(&SpotSpec::gaussian(f64::NAN, 0.0, 1.0, 1.0), &sensor, None)
                .sigma_x
                .is_nan()
        );
        let noiseless = Sensor {
            gain: 0.0,
            read_noise: 0.0,
            quantize: false,
            ..Sensor::default()
        };
        assert!(
            crlb_for_spot_with(
                &SpotSpec::gaussian(10.0, 10.0, 100.0, 1.0),
                &noiseless,
                &CrlbParams::default()
            )
            .is_err()
        );
        // Gigantic windows are errors, not aborts or overflows.
        for huge in [
            Rect::new(0, 0, 1 << 30, 1 << 30),
            Rect::new(usize::MAX, 0, 1, 1),
        ] {
            let p = CrlbParams {
                window: Some(huge),
                ..CrlbParams::default()
            };
            assert!(
                crlb_for_spot_with(&SpotSpec::gaussian(10.0, 10.0, 100.0, 1.0), &sensor, &p)
                    .is_err()
            );
        }
        // Generic entry point: mismatched lengths are errors.
        let r = crlb_from_model(
            &["x"],
            &[1.0, 2.0],
            &[1e-3, 1e-3],
            4,
            &sensor,
            true,
            |_, _| Ok(()),
        );
        assert!(r.is_err());
    }

    #[test]
    fn frame_clipping_and_gradient() {
        // A spot cut by the frame border has a larger bound than a whole one.
        let sensor = unclipped(5.0);
        let spot = SpotSpec::gaussian(1.0, 30.0, 100.0, 2.0);
        let whole = crlb_for_spot(&spot, &sensor, None);
        let cut = crlb_for_spot_with(
            &spot,
            &sensor,
            &CrlbParams {
                frame: Some((64, 64)),
                ..CrlbParams::default()
            },
        )
        .unwrap();
        assert!(cut.sigma_x > 1.1 * whole.sigma_x);
        assert!((cut.sigma_y / whole.sigma_y - 1.0).abs() < 0.3);
    }

    #[test]
    fn censored_factor_matches_brute_force_fisher_information() {
        // I(μ)·s² = E[(∂_μ log f(Y; μ))²] for Y = clamp(X, lo, hi), X ~ N(μ, s²):
        // the continuous part by quadrature of the squared score, the two point
        // masses by finite differences of their log-probabilities.
        use crate::sim::quad::Rule;
        let (lo, hi, s): (f64, f64, f64) = (0.5, 254.5, 3.0);
        let cdf = |z: f64| norm_cdf(z);
        for mu in [-4.0, 1.0, 100.0, 250.0, 254.5, 257.0, 262.0] {
            let (nodes, weights) = Rule::legendre(40).mapped(0.0, 1.0);
            let mut cont = 0.0;
            // ∫_lo^hi ((y − μ)/s²)² φ((y − μ)/s)/s dy over panels of width s.
            let panels = ((hi - lo) / s).ceil() as usize;
            let step = (hi - lo) / panels as f64;
            for k in 0..panels {
                for (&t, &w) in nodes.iter().zip(&weights) {
                    let y = lo + (k as f64 + t) * step;
                    let z = (y - mu) / s;
                    cont += w * step * (z / s) * (z / s) * norm_pdf(z) / s;
                }
            }
            let h = 1e-5;
            // Point masses P(Y = lo) = Φ((lo − μ)/s), P(Y = hi) = Φ((μ − hi)/s).
            let mass = |m: f64, upper: bool| {
                if upper {
                    cdf((m - hi) / s)
                } else {
                    cdf((lo - m) / s)
                }
            };
            let mut point = 0.0;
            for upper in [false, true] {
                let p = mass(mu, upper);
                if p > 1e-300 {
                    let d = (mass(mu + h, upper).ln() - mass(mu - h, upper).ln()) / (2.0 * h);
                    point += p * d * d;
                }
            }
            let brute = (cont + point) * s * s;
            let f = censored_information_factor(mu, s, lo, hi);
            assert!((f - brute).abs() < 1e-6, "μ={mu}: {f} vs {brute}");
        }
    }

    #[test]
    fn diffraction_effect_size_at_paper_distances() {
        // How big is the ringing? Discs of the led-target sizes at 10, 20, 30 m
        // (plateau H, σ_b = 0.6 px, focus at ∞): peak overshoot above the plateau,
        // largest change of any pixel, shift of the intensity centroid, and the
        // Cramér–Rao bound on an 8-bit clipped sensor with and without ringing.
        let h = 200.0;
        for (z, d) in [(10.0, 15.0), (20.0, 9.75), (30.0, 8.0)] {
            let diff = Diffraction::default().at_distance(z);
            let spec = SpotSpec::disc(31.37, 31.81, h, d, 0.6);
            let n = 64;
            let mut patch = vec![0.0; n * n];
            spec.model()
                .unwrap()
                .render_window(0, 0, n, n, &mut patch)
                .unwrap();
            let before = patch.clone();
            diff.apply(&mut patch, n, n).unwrap();
            let overshoot = patch.iter().cloned().fold(0.0, f64::max) / h - 1.0;
            let max_change = patch
                .iter()
                .zip(&before)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / h;
            let centroid = |p: &[f64]| {
                let t: f64 = p.iter().sum();
                let cx: f64 = p
                    .iter()
                    .enumerate()
                    .map(|(k, v)| (k % n) as f64 * v)
                    .sum::<f64>()
                    / t;
                let cy: f64 = p
                    .iter()
                    .enumerate()
                    .map(|(k, v)| (k / n) as f64 * v)
                    .sum::<f64>()
                    / t;
                (cx, cy)
            };
            let (c0, c1) = (centroid(&before), centroid(&patch));
            let shift = (c1.0 - c0.0).hypot(c1.1 - c0.1);
            let sensor = Sensor::additive(255, 10.0, 2.0);
            let bright = SpotSpec::disc(31.37, 31.81, 490.0, d, 0.6);
            let plain = crlb_for_spot_with(&bright, &sensor, &CrlbParams::default())
                .unwrap()
                .sigma_x;
            let rung = crlb_for_spot_with(
                &bright,
                &sensor,
                &CrlbParams {
                    diffraction: Some(diff.clone()),
                    ..CrlbParams::default()
                },
            )
            .unwrap()
            .sigma_x;
            println!(
                "Z = {z} m, D = {d} px: Δz = {:.0} µm, reach {:.1} px, overshoot {:.1} % of H, max pixel change {:.1} % of H, centroid shift {shift:.1e} px, CRLB x {plain:.4} → {rung:.4} px",
                diff.defocus_m() * 1e6,
                diff.spread_px(),
                overshoot * 100.0,
                max_change * 100.0
            );
            assert!(overshoot > 0.0 && overshoot < 0.6);
            assert!(max_change > 0.01);
            // Exact in the continuum for a real (flat-phase) field; the periodic
            // discrete transform leaves a residue far below any measurable level.
            assert!(shift < 1e-5, "the centre must not move: {shift}");
            assert!(rung.is_finite() && rung > 0.0);
        }
    }
}
