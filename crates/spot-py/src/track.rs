//! The multi-frame tracker (`spot_core::track`): stable ids, paper 1's
//! predicted ROI, same-frame re-acquisition; for `fpga`/`fpga-fixed` paper 2's
//! own α-β tracker.
//!
//! [`TrackerConfig`] carries the core's `TrackerParams` the way
//! [`crate::config::Config`] carries a method's parameters: Python's
//! `spot.TrackerParams` is generated from its tree at import time, and every
//! change goes back through the core (`config::apply_overrides` + `validate`).

use std::sync::Mutex;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use serde_json::Value;
use spot_core::Error;
use spot_core::config::{apply_overrides, param_keys};
use spot_core::image::FrameView;
use spot_core::locator::TrackState;
use spot_core::registry::{self, MethodConfig};
use spot_core::trace::Trace;
use spot_core::track::{TrackedFrame, Tracker, TrackerParams};

use crate::config::Config;
use crate::detect::{rect_tuple, result_tuple, with_frame};
use crate::errors::{IntoPyResult, guard};
use crate::frames::InputFrame;
use crate::values;

const CONTEXT: &str = "the tracker";

/// Validated tracker parameters (the core's `TrackerParams`).
#[pyclass(name = "TrackerConfig", module = "spot._native", frozen)]
#[derive(Clone, Debug)]
pub struct TrackerConfig {
    /// The parameters.
    pub params: TrackerParams,
}

/// `params` with dotted-key overrides applied (object values merged key by key
/// and checked for unknown keys by the core's `apply_overrides`) and validated.
pub fn tracker_with_overrides(
    params: &TrackerParams,
    overrides: &[(String, Value)],
) -> Result<TrackerParams, Error> {
    let out = if overrides.is_empty() {
        params.clone()
    } else {
        apply_overrides(params, overrides, CONTEXT)?
    };
    out.validate()?;
    Ok(out)
}

#[pymethods]
impl TrackerConfig {
    /// The core's defaults (`TrackerParams::default()`).
    #[staticmethod]
    fn default() -> TrackerConfig {
        TrackerConfig {
            params: TrackerParams::default(),
        }
    }

    /// Paper 1's bare predictor (`TrackerParams::paper_exact()`).
    #[staticmethod]
    fn paper_exact() -> TrackerConfig {
        TrackerConfig {
            params: TrackerParams::paper_exact(),
        }
    }

    /// A copy with `overrides` (pairs of dotted key and value) applied and validated.
    fn with_overrides(
        &self,
        py: Python<'_>,
        overrides: &Bound<'_, PyAny>,
    ) -> PyResult<TrackerConfig> {
        guard(py, || {
            let o = values::overrides(Some(overrides))?;
            Ok(TrackerConfig {
                params: tracker_with_overrides(&self.params, &o).py_err(py)?,
            })
        })
    }

    /// Checks every parameter (raises `spot.InvalidParameterError`).
    fn validate(&self, py: Python<'_>) -> PyResult<()> {
        guard(py, || self.params.validate().py_err(py))
    }

    /// The parameter tree as nested dicts, in declaration order.
    fn tree<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        values::to_py_ordered(py, &self.params)
    }

    /// The parameters as JSON (the tree, the format `spot detect --track-set` keys address).
    fn to_json(&self, py: Python<'_>, indent: bool) -> PyResult<String> {
        guard(py, || {
            let r = if indent {
                serde_json::to_string_pretty(&self.params)
            } else {
                serde_json::to_string(&self.params)
            };
            r.map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
        })
    }

    /// Every dotted key `with_overrides` accepts.
    fn keys(&self) -> Vec<String> {
        param_keys(&self.params)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<TrackerConfig>()
            .map(|o| o.get().params == self.params)
            .unwrap_or(false)
    }

    fn __repr__(&self) -> String {
        "<spot._native.TrackerConfig>".into()
    }
}

/// One tracked frame for Python: `(columns, info, trace, born, lost, frame)`;
/// the columns' `id` is the stable track id, `frame` the index in the sequence.
fn tracked_tuple<'py>(
    py: Python<'py>,
    f: &TrackedFrame,
    t: Option<&Trace>,
    frame: i64,
) -> PyResult<Bound<'py, PyTuple>> {
    let base = result_tuple(py, &f.detections, t, frame)?;
    let mut items: Vec<Bound<'py, PyAny>> = base.iter().collect();
    items.push(PyList::new(py, &f.born)?.into_any());
    items.push(PyList::new(py, &f.lost)?.into_any());
    items.push(frame.into_pyobject(py)?.into_any());
    PyTuple::new(py, items)
}

/// One frame's tracker output and, when asked for, its trace.
pub type Tracked = (TrackedFrame, Option<Trace>);

/// Runs a new tracker over `frames` in order (one sequence).
pub fn track_sequence(
    config: &MethodConfig,
    params: &TrackerParams,
    frames: &[FrameView<'_>],
    trace: bool,
) -> Result<Vec<Tracked>, (usize, Error)> {
    let mut tracker = registry::build_tracker(config, params.clone()).map_err(|e| (0, e))?;
    let mut out = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let mut t = trace.then(Trace::new);
        let r = tracker.update(*f, t.as_mut()).map_err(|e| (i, e))?;
        out.push((r, t));
    }
    Ok(out)
}

/// A tracker (`spot.Tracker`'s engine). Calls from several Python threads are
/// serialised by a lock: a sequence is processed in order.
#[pyclass(name = "Tracker", module = "spot._native", frozen)]
#[derive(Debug)]
pub struct PyTracker {
    inner: Mutex<TrackerState>,
    method: &'static str,
}

#[derive(Debug)]
struct TrackerState {
    tracker: Tracker,
    frame: i64,
}

impl PyTracker {
    fn with<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut TrackerState) -> T + Send) -> T {
        py.detach(|| {
            // A panic inside `update` (turned into spot.InternalError by
            // `guard`) poisons the lock; the tracker is still a valid value, so
            // keep using it rather than failing every later call.
            let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
            f(&mut g)
        })
    }
}

#[pymethods]
impl PyTracker {
    /// A tracker driving the method `config` with tracker parameters `params`.
    #[new]
    fn new(py: Python<'_>, config: &Config, params: &TrackerConfig) -> PyResult<PyTracker> {
        guard(py, || {
            let tracker =
                registry::build_tracker(&config.config, params.params.clone()).py_err(py)?;
            Ok(PyTracker {
                inner: Mutex::new(TrackerState { tracker, frame: 0 }),
                method: config.config.kind().name(),
            })
        })
    }

    /// The method name.
    #[getter]
    fn method(&self) -> &'static str {
        self.method
    }

    /// Processes the next frame; returns `(columns, info, trace, born, lost, frame)`.
    #[pyo3(signature = (image, trace=false))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        trace: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(py, || {
            let input = InputFrame::extract(image)?;
            let view = input.view().py_err(py)?;
            let (r, t, index) = self
                .with(py, |s| {
                    let mut t = trace.then(Trace::new);
                    let r = s.tracker.update(view, t.as_mut())?;
                    let index = s.frame;
                    s.frame += 1;
                    Ok::<_, Error>((r, t, index))
                })
                .py_err(py)?;
            tracked_tuple(py, &r, t.as_ref(), index)
        })
    }

    /// The ROI the next update will search, `(x, y, width, height)`, or None
    /// for the whole frame.
    fn predicted_roi(&self, py: Python<'_>) -> Option<(usize, usize, usize, usize)> {
        self.with(py, |s| s.tracker.predicted_roi()).map(rect_tuple)
    }

    /// The live tracks: a dict of columns `id, x, y, vx, vy, radius, missed, age`.
    fn tracks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let tracks = self.with(py, |s| s.tracker.tracks().to_vec());
        let d = PyDict::new(py);
        let col = |f: &dyn Fn(&TrackState) -> f64| -> Vec<f64> { tracks.iter().map(f).collect() };
        d.set_item("id", tracks.iter().map(|t| t.id).collect::<Vec<u32>>())?;
        d.set_item("x", col(&|t| t.position.x))?;
        d.set_item("y", col(&|t| t.position.y))?;
        d.set_item("vx", col(&|t| t.velocity.x))?;
        d.set_item("vy", col(&|t| t.velocity.y))?;
        d.set_item("radius", col(&|t| t.radius))?;
        d.set_item(
            "missed",
            tracks.iter().map(|t| t.missed).collect::<Vec<u32>>(),
        )?;
        d.set_item("age", tracks.iter().map(|t| t.age).collect::<Vec<u32>>())?;
        Ok(d)
    }

    /// Frames processed since the tracker was made or reset.
    #[getter]
    fn frames(&self, py: Python<'_>) -> i64 {
        self.with(py, |s| s.frame)
    }

    /// Forgets every track and the ROI state (a new sequence; ids restart at 0).
    fn reset(&self, py: Python<'_>) {
        self.with(py, |s| {
            s.tracker.reset();
            s.frame = 0;
        })
    }
}

/// Tracks a whole sequence in one call (the GIL released throughout).
/// Returns a list of `(columns, info, trace, born, lost, frame)`.
#[pyfunction]
#[pyo3(signature = (images, config, params, trace=false))]
fn track_frames<'py>(
    py: Python<'py>,
    images: &Bound<'py, PyAny>,
    config: &Config,
    params: &TrackerConfig,
    trace: bool,
) -> PyResult<Bound<'py, PyList>> {
    guard(py, || {
        let mut inputs = Vec::new();
        for (i, item) in images.try_iter()?.enumerate() {
            inputs.push(InputFrame::extract(&item?).map_err(|e| with_frame(py, e, i))?);
        }
        let mut views = Vec::with_capacity(inputs.len());
        for (i, f) in inputs.iter().enumerate() {
            views.push(f.view().py_err(py).map_err(|e| with_frame(py, e, i))?);
        }
        let (cfg, p) = (&config.config, &params.params);
        let results = py
            .detach(|| track_sequence(cfg, p, &views, trace))
            .map_err(|(i, e)| with_frame(py, crate::errors::to_py(py, &e), i))?;
        let out = PyList::empty(py);
        for (i, (r, t)) in results.iter().enumerate() {
            out.append(tracked_tuple(py, r, t.as_ref(), i as i64)?)?;
        }
        Ok(out)
    })
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<TrackerConfig>()?;
    m.add_class::<PyTracker>()?;
    m.add_function(wrap_pyfunction!(track_frames, m)?)?;
    Ok(())
}
