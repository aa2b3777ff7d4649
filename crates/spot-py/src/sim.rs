//! The simulator: named scenarios as numpy stacks and truth columns.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use serde_json::Value;
use spot_core::Error;
use spot_core::config::apply_overrides;
use spot_core::image::Frame;
use spot_core::sim::scenarios::{NAMES, Scenario as CoreScenario, ScenarioParams};
use spot_core::sim::truth::TruthRow;

use crate::errors::{IntoPyResult, guard};
use crate::values;

/// Builds a scenario from its name, seed and `key = value` parameters
/// (the keys of `ScenarioParams`, as `spot simulate --set` takes them).
pub fn build(name: &str, seed: u64, overrides: &[(String, Value)]) -> Result<CoreScenario, Error> {
    let base = ScenarioParams {
        seed,
        ..ScenarioParams::default()
    };
    let params = if overrides.is_empty() {
        base
    } else {
        apply_overrides(&base, overrides, &format!("scenario `{name}`"))?
    };
    CoreScenario::by_name(name, params)
}

/// Renders frames `start..stop` in parallel, in order.
pub fn render(
    s: &CoreScenario,
    start: usize,
    stop: usize,
) -> Result<Vec<(Frame, Vec<TruthRow>)>, Error> {
    (start..stop).into_par_iter().map(|i| s.frame(i)).collect()
}

/// Frames stacked into one `(n, height, width)` array (uint8 or uint16 by the
/// sensor's storage).
fn stack<'py>(
    py: Python<'py>,
    frames: &[(Frame, Vec<TruthRow>)],
    w: usize,
    h: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let n = frames.len();
    let wide = frames.iter().any(|(f, _)| matches!(f, Frame::U16(_)));
    if wide {
        let mut data: Vec<u16> = Vec::with_capacity(n * w * h);
        for (f, _) in frames {
            match f {
                Frame::U16(img) => data.extend_from_slice(img.as_slice()),
                Frame::U8(img) => data.extend(img.as_slice().iter().map(|&v| v as u16)),
            }
        }
        Ok(PyArray1::from_vec(py, data).reshape([n, h, w])?.into_any())
    } else {
        let mut data: Vec<u8> = Vec::with_capacity(n * w * h);
        for (f, _) in frames {
            if let Frame::U8(img) = f {
                data.extend_from_slice(img.as_slice());
            }
        }
        Ok(PyArray1::from_vec(py, data).reshape([n, h, w])?.into_any())
    }
}

/// Truth rows as columns (the `truth.csv` header's names).
pub fn truth_columns<'py>(py: Python<'py>, rows: &[&TruthRow]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let f = |get: &dyn Fn(&TruthRow) -> f64| -> Vec<f64> { rows.iter().map(|r| get(r)).collect() };
    d.set_item(
        "frame",
        PyArray1::from_vec(
            py,
            rows.iter().map(|r| r.frame as i64).collect::<Vec<i64>>(),
        ),
    )?;
    d.set_item(
        "id",
        PyArray1::from_vec(py, rows.iter().map(|r| r.id).collect::<Vec<u32>>()),
    )?;
    d.set_item("x", PyArray1::from_vec(py, f(&|r| r.x)))?;
    d.set_item("y", PyArray1::from_vec(py, f(&|r| r.y)))?;
    d.set_item("amplitude", PyArray1::from_vec(py, f(&|r| r.amplitude)))?;
    d.set_item("profile", PyList::new(py, rows.iter().map(|r| r.profile))?)?;
    d.set_item("sigma", PyArray1::from_vec(py, f(&|r| r.sigma)))?;
    d.set_item("diameter", PyArray1::from_vec(py, f(&|r| r.diameter)))?;
    d.set_item("edge_sigma", PyArray1::from_vec(py, f(&|r| r.edge_sigma)))?;
    d.set_item("flux", PyArray1::from_vec(py, f(&|r| r.flux)))?;
    d.set_item(
        "saturated",
        PyArray1::from_vec(py, rows.iter().map(|r| r.saturated).collect::<Vec<bool>>()),
    )?;
    d.set_item("crlb_x", PyArray1::from_vec(py, f(&|r| r.crlb_x)))?;
    d.set_item("crlb_y", PyArray1::from_vec(py, f(&|r| r.crlb_y)))?;
    Ok(d)
}

/// A named, seeded, lazily generated scenario (the core's `Scenario`).
#[pyclass(name = "Scenario", module = "spot._native", frozen)]
#[derive(Debug)]
pub struct Scenario {
    inner: CoreScenario,
}

#[pymethods]
impl Scenario {
    /// `Scenario(name, seed, overrides)`: overrides are `(key, value)` pairs of
    /// `ScenarioParams` fields.
    #[new]
    #[pyo3(signature = (name, seed=0, overrides=None))]
    fn new(
        py: Python<'_>,
        name: &str,
        seed: u64,
        overrides: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Scenario> {
        guard(py, || {
            let o = values::overrides(overrides)?;
            Ok(Scenario {
                inner: build(name, seed, &o).py_err(py)?,
            })
        })
    }

    /// Scenario name.
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// Number of frames.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Frame width, px.
    #[getter]
    fn width(&self) -> usize {
        self.inner.width()
    }

    /// Frame height, px.
    #[getter]
    fn height(&self) -> usize {
        self.inner.height()
    }

    /// The parameters as a dict (`ScenarioParams`).
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        values::to_py_ordered(py, self.inner.params())
    }

    /// The sensor model as a dict.
    fn sensor<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        values::to_py_ordered(py, self.inner.sensor())
    }

    /// Time of frame `i`, s.
    fn time(&self, i: usize) -> f64 {
        self.inner.time(i)
    }

    /// Frames `start..stop` (clamped to the sequence) as `(stack, truth
    /// columns)`, rendered in parallel with the GIL released.
    #[pyo3(signature = (start=0, stop=None))]
    fn frames<'py>(
        &self,
        py: Python<'py>,
        start: usize,
        stop: Option<usize>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        guard(py, || {
            let n = self.inner.len();
            let stop = stop.unwrap_or(n).min(n);
            let start = start.min(stop);
            let s = &self.inner;
            let frames = py.detach(|| render(s, start, stop)).py_err(py)?;
            let rows: Vec<&TruthRow> = frames.iter().flat_map(|(_, t)| t.iter()).collect();
            let stackv = stack(py, &frames, self.inner.width(), self.inner.height())?;
            Ok((stackv, truth_columns(py, &rows)?))
        })
    }
}

/// Every scenario name, in the CLI's order.
#[pyfunction]
fn scenario_names() -> Vec<&'static str> {
    NAMES.to_vec()
}

/// The default `ScenarioParams` as a dict.
#[pyfunction]
fn scenario_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    values::to_py_ordered(py, &ScenarioParams::default())
}

/// Reads a truth CSV (the `truth.csv` of `spot simulate`) into columns.
#[pyfunction]
fn read_truth_csv<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyDict>> {
    guard(py, || {
        let rows = spot_core::sim::truth::read_csv(text).py_err(py)?;
        let refs: Vec<&TruthRow> = rows.iter().collect();
        truth_columns(py, &refs)
    })
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add_function(wrap_pyfunction!(scenario_names, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(read_truth_csv, m)?)?;
    Ok(())
}
