//! Paper 2's FPGA path: the f64 reference and the bit-accurate fixed-point
//! model as stateful objects, the bit-width audit, the cycle report and the
//! golden vectors.

use std::any::Any;
use std::sync::Mutex;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;
use spot_core::Error;
use spot_core::Point;
use spot_core::config::apply_overrides;
use spot_core::fpga::backend::Backend;
use spot_core::fpga::cycles::{CycleParams, CycleReport, report};
use spot_core::fpga::datapath::audit::AuditReport;
use spot_core::fpga::vectors::{self, VectorSet};
use spot_core::fpga::{Fpga, FpgaFixed, FpgaParams, FpgaReference, PipelineStats};
use spot_core::image::{Frame, FrameView};
use spot_core::locator::{Locator, SequenceLocator};
use spot_core::registry::MethodConfig;
use spot_core::trace::Trace;

use crate::config::Config;
use crate::detect::result_tuple;
use crate::errors::{IntoPyResult, guard};
use crate::frames::InputFrame;
use crate::values;

/// What a Python model drives: either FPGA pipeline (`Fpga<B>` for any
/// arithmetic backend), through the core's two traits and the methods the
/// generic pipeline has.
trait FpgaEngine: Locator + SequenceLocator + std::fmt::Debug {
    /// Counters of the last frame.
    fn stats(&self) -> PipelineStats;
    /// Where each live track is predicted next frame.
    fn predictions(&self) -> Vec<(u32, Point)>;
    /// The fixed-point model, if this is it (the one with a bit-width audit).
    fn fixed(&mut self) -> Option<&mut FpgaFixed>;
}

impl<B: Backend + 'static> FpgaEngine for Fpga<B> {
    fn stats(&self) -> PipelineStats {
        Fpga::stats(self)
    }
    fn predictions(&self) -> Vec<(u32, Point)> {
        Fpga::predictions(self)
    }
    fn fixed(&mut self) -> Option<&mut FpgaFixed> {
        (self as &mut dyn Any).downcast_mut::<FpgaFixed>()
    }
}

/// The pipeline a configuration of method `fpga` or `fpga-fixed` describes.
fn engine(config: &MethodConfig) -> Result<Box<dyn FpgaEngine>, Error> {
    match config {
        MethodConfig::Fpga(p) => Ok(Box::new(FpgaReference::new(p.clone())?)),
        MethodConfig::FpgaFixed(p) => Ok(Box::new(FpgaFixed::new(p.clone())?)),
        other => Err(Error::invalid(
            "method",
            other.kind(),
            "`fpga` (f64 reference) or `fpga-fixed` (fixed-point model)",
        )),
    }
}

/// A stateful FPGA pipeline (`spot.fpga.Model`). Calls from several Python
/// threads are serialised by a lock (the model is a sequential machine).
#[pyclass(name = "FpgaModel", module = "spot._native", frozen)]
#[derive(Debug)]
pub struct FpgaModel {
    engine: Mutex<Box<dyn FpgaEngine>>,
    method: &'static str,
}

impl FpgaModel {
    fn with<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut dyn FpgaEngine) -> T + Send) -> T {
        py.detach(|| {
            let mut g = self.engine.lock().unwrap_or_else(|p| p.into_inner());
            f(g.as_mut())
        })
    }
}

fn audit_rows<'py>(py: Python<'py>, r: &AuditReport) -> PyResult<Bound<'py, PyList>> {
    let rows = PyList::empty(py);
    for row in &r.rows {
        let d = PyDict::new(py);
        d.set_item("signal", row.signal)?;
        d.set_item("format", row.format.to_string())?;
        d.set_item("signed", row.format.signed)?;
        d.set_item("width", row.format.width)?;
        d.set_item("frac", row.format.frac)?;
        d.set_item("events", row.events)?;
        d.set_item("min_raw", row.min_raw)?;
        d.set_item("max_raw", row.max_raw)?;
        d.set_item("max_abs", row.max_abs)?;
        d.set_item("needed_bits", row.needed_bits)?;
        d.set_item("headroom_bits", row.headroom_bits)?;
        d.set_item("overflows", row.overflows)?;
        rows.append(d)?;
    }
    Ok(rows)
}

fn stats_dict<'py>(py: Python<'py>, s: &PipelineStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("candidates", s.candidates)?;
    d.set_item("survivors", s.survivors)?;
    d.set_item("fits", s.fits)?;
    d.set_item("fallbacks", s.fallbacks)?;
    d.set_item("reacquired", s.reacquired)?;
    d.set_item("births", s.births)?;
    d.set_item("deaths", s.deaths)?;
    d.set_item("tracks", s.tracks)?;
    d.set_item("candidate_overflow", s.candidate_overflow)?;
    d.set_item("background_level", s.background.level)?;
    d.set_item("background_mad", s.background.mad)?;
    d.set_item("background_samples", s.background.samples)?;
    d.set_item("threshold", s.threshold)?;
    Ok(d)
}

#[pymethods]
impl FpgaModel {
    /// A pipeline for a configuration of method `fpga` or `fpga-fixed`.
    #[new]
    fn new(py: Python<'_>, config: &Config) -> PyResult<FpgaModel> {
        guard(py, || {
            let engine = engine(&config.config).py_err(py)?;
            Ok(FpgaModel {
                engine: Mutex::new(engine),
                method: config.config.kind().name(),
            })
        })
    }

    /// `fpga` or `fpga-fixed`.
    #[getter]
    fn method(&self) -> &'static str {
        self.method
    }

    /// Single-frame detection; returns `(columns, info, trace)`.
    #[pyo3(signature = (image, trace=false))]
    fn locate<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        trace: bool,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        guard(py, || {
            let input = InputFrame::extract(image)?;
            let view = input.view().py_err(py)?;
            let (d, t) = self
                .with(py, |e| {
                    let mut t = trace.then(Trace::new);
                    e.locate(view, t.as_mut()).map(|d| (d, t))
                })
                .py_err(py)?;
            result_tuple(py, &d, t.as_ref(), 0)
        })
    }

    /// One frame of a sequence (tracks, predictions, α-β); returns
    /// `(columns, info, trace)` with `id` the stable track id.
    #[pyo3(signature = (image, trace=false, frame=0))]
    fn process_frame<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        trace: bool,
        frame: i64,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        guard(py, || {
            let input = InputFrame::extract(image)?;
            let view = input.view().py_err(py)?;
            let (d, t) = self
                .with(py, |e| {
                    let mut t = trace.then(Trace::new);
                    e.process_frame(view, t.as_mut()).map(|d| (d, t))
                })
                .py_err(py)?;
            result_tuple(py, &d, t.as_ref(), frame)
        })
    }

    /// Forgets every track (a new sequence); the audit is kept.
    fn reset(&self, py: Python<'_>) {
        self.with(py, |e| e.reset())
    }

    /// Counters of the last frame.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.with(py, |e| e.stats());
        stats_dict(py, &s)
    }

    /// `[(track id, x, y), …]`: where each live track is predicted next frame.
    fn predictions(&self, py: Python<'_>) -> Vec<(u32, f64, f64)> {
        self.with(py, |e| e.predictions())
            .into_iter()
            .map(|(id, p)| (id, p.x, p.y))
            .collect()
    }

    /// The running bit-width audit: `(rows, text)`; `fpga-fixed` only.
    fn audit<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyList>, String)> {
        guard(py, || {
            let r = self.with(py, |e| e.fixed().map(|f| f.audit_report()));
            match r {
                Some(r) => Ok((audit_rows(py, &r)?, r.to_string())),
                None => Err(crate::errors::to_py(
                    py,
                    &Error::invalid(
                        "method",
                        "fpga",
                        "`fpga-fixed`: only the fixed-point model has a bit-width audit",
                    ),
                )),
            }
        })
    }

    /// Starts a new audit (`fpga-fixed`).
    fn clear_audit(&self, py: Python<'_>) {
        self.with(py, |e| {
            if let Some(f) = e.fixed() {
                f.clear_audit()
            }
        })
    }
}

/// The cycle report for a frame geometry and fit load; `overrides` set
/// `CycleParams` fields. Returns `(dict, text)`.
pub fn cycle_report(
    overrides: &[(String, Value)],
    width: usize,
    height: usize,
    spots: u64,
    n: u64,
    passes: u64,
) -> Result<CycleReport, Error> {
    let params = if overrides.is_empty() {
        CycleParams::default()
    } else {
        apply_overrides(&CycleParams::default(), overrides, "the cycle model")?
    };
    params.validate()?;
    if width == 0 || height == 0 {
        return Err(Error::EmptyImage { width, height });
    }
    if !(2..=64).contains(&n) {
        return Err(Error::invalid("roi", n, "an ROI side of 2 ..= 64 px"));
    }
    if !(1..=64).contains(&passes) {
        return Err(Error::invalid("passes", passes, "1 ..= 64 fit passes"));
    }
    report(&params, width, height, spots, n, passes)
}

#[pyfunction]
#[pyo3(name = "cycle_report", signature = (width, height, spots, roi, passes, overrides=None))]
fn cycle_report_py<'py>(
    py: Python<'py>,
    width: usize,
    height: usize,
    spots: u64,
    roi: u64,
    passes: u64,
    overrides: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyDict>, String)> {
    guard(py, || {
        let o = values::overrides(overrides)?;
        let r = cycle_report(&o, width, height, spots, roi, passes).py_err(py)?;
        // The report's own serde form: the keys of `spot fpga report --json`.
        let d = values::to_py_ordered(py, &r)?.cast_into::<PyDict>()?;
        Ok((d, r.to_string()))
    })
}

/// Default `CycleParams` as a dict.
#[pyfunction]
fn cycle_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    values::to_py_ordered(py, &CycleParams::default())
}

/// The parameters of a golden-vector preset (`default`, `paper`).
#[pyfunction]
fn vector_preset(py: Python<'_>, name: &str) -> PyResult<Config> {
    guard(py, || {
        let p: FpgaParams = vectors::preset(name).py_err(py)?;
        Ok(Config {
            config: MethodConfig::FpgaFixed(p),
        })
    })
}

/// Runs the fixed-point model of preset `preset` over `images` and returns the
/// golden-vector text.
#[pyfunction]
#[pyo3(signature = (images, preset="default", sequence=false))]
fn record_vectors(
    py: Python<'_>,
    images: &Bound<'_, PyAny>,
    preset: &str,
    sequence: bool,
) -> PyResult<String> {
    guard(py, || {
        let mut inputs = Vec::new();
        for item in images.try_iter()? {
            inputs.push(InputFrame::extract(&item?)?);
        }
        let views: Vec<FrameView<'_>> = inputs
            .iter()
            .map(|f| f.view())
            .collect::<Result<_, _>>()
            .py_err(py)?;
        if views.is_empty() {
            return Err(crate::errors::to_py(
                py,
                &Error::invalid("frames", 0, "at least one frame"),
            ));
        }
        let set = py
            .detach(|| vectors::record(preset, &views, sequence))
            .py_err(py)?;
        Ok(vectors::write(&set))
    })
}

fn set_summary<'py>(py: Python<'py>, set: &VectorSet) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("preset", set.preset.as_str())?;
    d.set_item("storage", set.storage)?;
    d.set_item("lanes", set.lanes)?;
    d.set_item("position_frac_bits", FpgaFixed::POSITION_FRAC_BITS)?;
    let frames = PyList::empty(py);
    let scale = (FpgaFixed::POSITION_FRAC_BITS as f64).exp2();
    for f in &set.frames {
        let fd = PyDict::new(py);
        fd.set_item("index", f.index)?;
        fd.set_item("width", f.width)?;
        fd.set_item("height", f.height)?;
        fd.set_item("sequence", f.sequence)?;
        fd.set_item("threshold", f.threshold)?;
        fd.set_item("background_level", f.background.level)?;
        fd.set_item("background_mad", f.background.mad)?;
        fd.set_item("candidates", f.candidates.len())?;
        fd.set_item("survivors", f.survivors.len())?;
        fd.set_item("fits", f.fits.len())?;
        fd.set_item("beats", f.beats.len())?;
        let spots = PyDict::new(py);
        spots.set_item(
            "id",
            PyArray1::from_vec(py, f.spots.iter().map(|s| s.0).collect::<Vec<u32>>()),
        )?;
        spots.set_item(
            "x_q",
            PyArray1::from_vec(py, f.spots.iter().map(|s| s.1).collect::<Vec<i64>>()),
        )?;
        spots.set_item(
            "y_q",
            PyArray1::from_vec(py, f.spots.iter().map(|s| s.2).collect::<Vec<i64>>()),
        )?;
        spots.set_item(
            "x",
            PyArray1::from_vec(
                py,
                f.spots
                    .iter()
                    .map(|s| s.1 as f64 / scale)
                    .collect::<Vec<f64>>(),
            ),
        )?;
        spots.set_item(
            "y",
            PyArray1::from_vec(
                py,
                f.spots
                    .iter()
                    .map(|s| s.2 as f64 / scale)
                    .collect::<Vec<f64>>(),
            ),
        )?;
        spots.set_item(
            "flags",
            PyArray1::from_vec(py, f.spots.iter().map(|s| s.3).collect::<Vec<u32>>()),
        )?;
        fd.set_item("spots", spots)?;
        frames.append(fd)?;
    }
    d.set_item("frames", frames)?;
    Ok(d)
}

/// Parses golden-vector text: `(summary, input frames)`.
#[pyfunction]
fn parse_vectors<'py>(
    py: Python<'py>,
    text: &str,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
    guard(py, || {
        let set = vectors::parse(text).py_err(py)?;
        let frames = vectors::frames_of(&set).py_err(py)?;
        let list = PyList::empty(py);
        for f in &frames {
            list.append(crate::frames::frame_to_array(py, f)?)?;
        }
        Ok((set_summary(py, &set)?, list))
    })
}

/// A differing line: `(1-based line, stored text, produced text)`.
pub type Mismatch = (usize, String, String);

/// The outcome of replaying a golden-vector file.
#[derive(Debug, PartialEq)]
pub struct Replay {
    /// Lines compared (of the canonical text).
    pub lines: usize,
    /// The first line that differs: `(1-based line, expected, produced)`.
    pub mismatch: Option<Mismatch>,
}

/// Re-runs the model on the inputs stored in `text` with its preset and mode,
/// and compares the produced vectors with the stored ones, line by line (in
/// canonical form, so comments and blank lines do not matter).
pub fn replay(text: &str) -> Result<Replay, Error> {
    let stored = vectors::parse(text)?;
    let frames = vectors::frames_of(&stored)?;
    let views: Vec<FrameView<'_>> = frames.iter().map(Frame::view).collect();
    let sequence = stored.frames.first().is_some_and(|f| f.sequence);
    let produced = vectors::record(&stored.preset, &views, sequence)?;
    let (a, b) = (vectors::write(&stored), vectors::write(&produced));
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    let mismatch = (0..la.len().max(lb.len()))
        .find(|&i| la.get(i) != lb.get(i))
        .map(|i| {
            (
                i + 1,
                la.get(i).unwrap_or(&"<end>").to_string(),
                lb.get(i).unwrap_or(&"<end>").to_string(),
            )
        });
    Ok(Replay {
        lines: la.len(),
        mismatch,
    })
}

/// `replay_vectors(text) -> (lines, mismatch or None)`.
#[pyfunction]
fn replay_vectors(py: Python<'_>, text: &str) -> PyResult<(usize, Option<Mismatch>)> {
    guard(py, || {
        let r = py.detach(|| replay(text)).py_err(py)?;
        Ok((r.lines, r.mismatch))
    })
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<FpgaModel>()?;
    m.add("FPGA_POSITION_FRAC_BITS", FpgaFixed::POSITION_FRAC_BITS)?;
    m.add_function(wrap_pyfunction!(cycle_report_py, m)?)?;
    m.add_function(wrap_pyfunction!(cycle_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(vector_preset, m)?)?;
    m.add_function(wrap_pyfunction!(record_vectors, m)?)?;
    m.add_function(wrap_pyfunction!(parse_vectors, m)?)?;
    m.add_function(wrap_pyfunction!(replay_vectors, m)?)?;
    Ok(())
}
