//! Evaluation against ground truth, and the Cramér–Rao bound of one spot.

use nalgebra::DMatrix;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;
use spot_core::Error;
use spot_core::config::apply_overrides;
use spot_core::eval::metrics::{AxisStats, Evaluation, FoundPoint, TruthPoint, evaluate};
use spot_core::geom::Point;
use spot_core::geom::Rect;
use spot_core::sim::crlb::{Crlb, CrlbParams, crlb_for_spot_with};
use spot_core::sim::model::{Profile, SpotSpec};
use spot_core::sim::sensor::Sensor;

use crate::errors::{IntoPyResult, guard};
use crate::values;

/// Scores `found` against `truth` (see `spot_core::eval::metrics::evaluate`);
/// the gate must be a positive number of pixels.
pub fn evaluate_points(
    truth: &[TruthPoint],
    found: &[FoundPoint],
    gate: f64,
) -> Result<Evaluation, Error> {
    if !(gate.is_finite() && gate > 0.0) {
        return Err(Error::invalid(
            "gate",
            gate,
            "a finite number of pixels > 0",
        ));
    }
    Ok(evaluate(truth, found, gate))
}

fn frames_of(v: &[i64], what: &str) -> Result<Vec<usize>, Error> {
    v.iter()
        .map(|&f| usize::try_from(f).map_err(|_| Error::invalid(what, f, "a frame index >= 0")))
        .collect()
}

fn axis_dict<'py>(py: Python<'py>, a: &AxisStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("bias", a.bias)?;
    d.set_item("std", a.std)?;
    d.set_item("rmse", a.rmse)?;
    Ok(d)
}

/// The evaluation as nested dicts, with the ratios RMSE / CRLB computed by the core.
pub fn evaluation_dict<'py>(py: Python<'py>, e: &Evaluation) -> PyResult<Bound<'py, PyDict>> {
    let s = &e.errors;
    let errors = PyDict::new(py);
    errors.set_item("n", s.n)?;
    errors.set_item("x", axis_dict(py, &s.x)?)?;
    errors.set_item("y", axis_dict(py, &s.y)?)?;
    errors.set_item("rmse_r", s.rmse_r)?;
    errors.set_item("crlb_x", s.crlb_x)?;
    errors.set_item("crlb_y", s.crlb_y)?;
    errors.set_item("paper1_eq32", s.paper1_eq32)?;
    errors.set_item("ratio_x", s.ratio_x())?;
    errors.set_item("ratio_y", s.ratio_y())?;
    errors.set_item("ratio", s.ratio())?;
    let d = PyDict::new(py);
    d.set_item("n_truth", e.n_truth)?;
    d.set_item("n_found", e.n_found)?;
    d.set_item("n_matched", e.n_matched)?;
    d.set_item("recall", e.recall)?;
    d.set_item("precision", e.precision)?;
    d.set_item("errors", errors)?;
    d.set_item("repeatability_eq34", e.repeatability_eq34)?;
    Ok(d)
}

/// `evaluate(truth_frame, truth_id, truth_x, truth_y, crlb_x, crlb_y,
/// found_frame, found_x, found_y, gate)` → nested dict.
#[pyfunction]
#[pyo3(signature = (truth_frame, truth_id, truth_x, truth_y, crlb_x, crlb_y, found_frame, found_x, found_y, gate))]
fn evaluate_columns<'py>(
    py: Python<'py>,
    truth_frame: PyReadonlyArray1<'py, i64>,
    truth_id: PyReadonlyArray1<'py, i64>,
    truth_x: PyReadonlyArray1<'py, f64>,
    truth_y: PyReadonlyArray1<'py, f64>,
    crlb_x: Option<PyReadonlyArray1<'py, f64>>,
    crlb_y: Option<PyReadonlyArray1<'py, f64>>,
    found_frame: PyReadonlyArray1<'py, i64>,
    found_x: PyReadonlyArray1<'py, f64>,
    found_y: PyReadonlyArray1<'py, f64>,
    gate: f64,
) -> PyResult<Bound<'py, PyAny>> {
    guard(py, || {
        let tf = frames_of(truth_frame.as_slice()?, "truth frame").py_err(py)?;
        let ids = truth_id.as_slice()?;
        let (tx, ty) = (truth_x.as_slice()?, truth_y.as_slice()?);
        let cx = crlb_x.as_ref().map(|a| a.as_slice()).transpose()?;
        let cy = crlb_y.as_ref().map(|a| a.as_slice()).transpose()?;
        let mut truth = Vec::with_capacity(tf.len());
        for i in 0..tf.len() {
            let id = u32::try_from(ids[i])
                .map_err(|_| Error::invalid("truth id", ids[i], "an id in 0 ..= 2^32 - 1"))
                .py_err(py)?;
            truth.push(TruthPoint {
                frame: tf[i],
                id,
                position: Point::new(tx[i], ty[i]),
                crlb: match (cx, cy) {
                    (Some(a), Some(b)) => Some((a[i], b[i])),
                    _ => None,
                },
            });
        }
        let ff = frames_of(found_frame.as_slice()?, "result frame").py_err(py)?;
        let (fx, fy) = (found_x.as_slice()?, found_y.as_slice()?);
        let found: Vec<FoundPoint> = (0..ff.len())
            .map(|i| FoundPoint {
                frame: ff[i],
                position: Point::new(fx[i], fy[i]),
            })
            .collect();
        let e = py
            .detach(|| evaluate_points(&truth, &found, gate))
            .py_err(py)?;
        Ok(evaluation_dict(py, &e)?.into_any())
    })
}

/// The spot a `crlb` call describes.
pub fn spot_spec(
    x: f64,
    y: f64,
    amplitude: f64,
    profile: &str,
    a: f64,
    b: f64,
    theta: f64,
) -> Result<SpotSpec, Error> {
    let profile = match profile {
        "gaussian" => Profile::Gaussian { sigma: a },
        "elliptical" => Profile::EllipticalGaussian {
            sigma_x: a,
            sigma_y: b,
            theta,
        },
        "disc" => Profile::Disc {
            diameter: a,
            edge_sigma: b,
        },
        other => {
            return Err(Error::invalid(
                "profile",
                other,
                "`gaussian`, `elliptical` or `disc`",
            ));
        }
    };
    let spec = SpotSpec {
        x,
        y,
        amplitude,
        profile,
    };
    spec.validate()?;
    Ok(spec)
}

/// The sensor: `Sensor::additive(full_scale, background, noise)` when `noise`
/// is given, else `Sensor::bits(bits)`; then field overrides.
pub fn sensor(
    bits: u32,
    noise: Option<f64>,
    full_scale: Option<u32>,
    background: Option<f64>,
    overrides: &[(String, Value)],
) -> Result<Sensor, Error> {
    if !(1..=16).contains(&bits) {
        return Err(Error::invalid("bits", bits, "1 ..= 16"));
    }
    let base = Sensor::bits(bits);
    let mut s = match noise {
        Some(n) => {
            if !(n.is_finite() && n >= 0.0) {
                return Err(Error::invalid(
                    "noise",
                    n,
                    "a finite total noise std >= 0 DN",
                ));
            }
            Sensor::additive(
                full_scale.unwrap_or(base.full_scale),
                background.unwrap_or(base.background),
                n,
            )
        }
        None => {
            let mut s = base;
            if let Some(fs) = full_scale {
                s.full_scale = fs;
            }
            if let Some(b) = background {
                s.background = b;
            }
            s
        }
    };
    if !overrides.is_empty() {
        s = apply_overrides(&s, overrides, "the sensor")?;
    }
    s.validate()?;
    Ok(s)
}

fn crlb_dict<'py>(py: Python<'py>, c: &Crlb) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("sigma_x", c.sigma_x)?;
    d.set_item("sigma_y", c.sigma_y)?;
    d.set_item("params", c.params.to_vec())?;
    let n = c.fisher.nrows();
    // nalgebra is column-major; the matrices are symmetric, but transpose anyway
    // so that element (i, j) means row i, column j.
    let rows = |m: &DMatrix<f64>| -> Vec<f64> {
        (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| m[(i, j)])
            .collect()
    };
    d.set_item(
        "fisher",
        PyArray1::from_vec(py, rows(&c.fisher)).reshape([n, n])?,
    )?;
    match &c.covariance {
        Some(cov) => d.set_item(
            "covariance",
            PyArray1::from_vec(py, rows(cov)).reshape([n, n])?,
        )?,
        None => d.set_item("covariance", py.None())?,
    }
    d.set_item("pixels", c.pixels)?;
    Ok(d)
}

/// The bound of one spot; see `spot.crlb` for the arguments.
#[pyfunction]
#[pyo3(signature = (x, y, amplitude, profile, a, b, theta, bits, noise, full_scale, background, sensor_overrides, window, frame, free_amplitude, free_background, free_width, censoring))]
fn crlb<'py>(
    py: Python<'py>,
    x: f64,
    y: f64,
    amplitude: f64,
    profile: &str,
    a: f64,
    b: f64,
    theta: f64,
    bits: u32,
    noise: Option<f64>,
    full_scale: Option<u32>,
    background: Option<f64>,
    sensor_overrides: Option<&Bound<'py, PyAny>>,
    window: Option<(usize, usize, usize, usize)>,
    frame: Option<(usize, usize)>,
    free_amplitude: bool,
    free_background: bool,
    free_width: bool,
    censoring: bool,
) -> PyResult<Bound<'py, PyDict>> {
    guard(py, || {
        let spec = spot_spec(x, y, amplitude, profile, a, b, theta).py_err(py)?;
        let o = values::overrides(sensor_overrides)?;
        let s = sensor(bits, noise, full_scale, background, &o).py_err(py)?;
        let params = CrlbParams {
            window: window.map(|(x, y, w, h)| Rect::new(x, y, w, h)),
            frame,
            free_amplitude,
            free_background,
            free_width,
            censoring,
            ..CrlbParams::default()
        };
        let c = py
            .detach(|| crlb_for_spot_with(&spec, &s, &params))
            .py_err(py)?;
        crlb_dict(py, &c)
    })
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(evaluate_columns, m)?)?;
    m.add_function(wrap_pyfunction!(crlb, m)?)?;
    Ok(())
}
