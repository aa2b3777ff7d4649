//! `detect`: one frame, or a list of frames in parallel, with or without a trace.

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use spot_core::geom::Rect;
use spot_core::image::FrameView;
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::trace::Trace;
use spot_core::{Detections, Error, Point};

use crate::config::Config;
use crate::errors::{IntoPyResult, guard};
use crate::frames::InputFrame;

/// One frame's result: the detections and, when asked for, the trace.
pub type Located = (Detections, Option<Trace>);

/// Locates the spots of one frame (builds the locator, runs it once).
pub fn detect_one(
    config: &MethodConfig,
    frame: FrameView<'_>,
    trace: bool,
) -> Result<Located, Error> {
    let mut locator = registry::build(config)?;
    let mut t = trace.then(Trace::new);
    let d = locator.locate(frame, t.as_mut())?;
    Ok((d, t))
}

/// Locates the spots of every frame, in parallel across frames (rayon; each
/// worker task builds its own locator and reuses it for the frames it takes).
/// Results are in input order; the first failing frame's error is returned
/// with its index.
pub fn detect_many(
    config: &MethodConfig,
    frames: &[FrameView<'_>],
    trace: bool,
) -> Result<Vec<Located>, (usize, Error)> {
    config.validate().map_err(|e| (0, e))?;
    let results: Vec<Result<Located, Error>> = frames
        .par_iter()
        .map_init(
            || registry::build(config),
            |locator, frame| {
                let locator = locator
                    .as_mut()
                    .map_err(|e| Error::invalid("method", e, "a buildable configuration"))?;
                let mut t = trace.then(Trace::new);
                let d = locator.locate(*frame, t.as_mut())?;
                Ok((d, t))
            },
        )
        .collect();
    results
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.map_err(|e| (i, e)))
        .collect()
}

/// The spot table's columns, in the order of `spot.SPOT_DTYPE`.
pub fn spot_columns<'py>(
    py: Python<'py>,
    d: &Detections,
    frame: i64,
) -> PyResult<Bound<'py, PyDict>> {
    let n = d.spots.len();
    let f64s =
        |get: &dyn Fn(&spot_core::Spot) -> f64| -> Vec<f64> { d.spots.iter().map(get).collect() };
    let nan = f64::NAN;
    let cols = PyDict::new(py);
    cols.set_item("frame", PyArray1::from_vec(py, vec![frame; n]))?;
    cols.set_item(
        "id",
        PyArray1::from_vec(py, d.spots.iter().map(|s| s.id).collect::<Vec<u32>>()),
    )?;
    cols.set_item("x", PyArray1::from_vec(py, f64s(&|s| s.x)))?;
    cols.set_item("y", PyArray1::from_vec(py, f64s(&|s| s.y)))?;
    cols.set_item("radius", PyArray1::from_vec(py, f64s(&|s| s.radius)))?;
    cols.set_item("peak", PyArray1::from_vec(py, f64s(&|s| s.peak)))?;
    cols.set_item("flux", PyArray1::from_vec(py, f64s(&|s| s.flux)))?;
    cols.set_item(
        "flux_err",
        PyArray1::from_vec(py, f64s(&|s| s.flux_err.unwrap_or(nan))),
    )?;
    cols.set_item(
        "sigma_x",
        PyArray1::from_vec(py, f64s(&|s| s.sigma_x.unwrap_or(nan))),
    )?;
    cols.set_item(
        "sigma_y",
        PyArray1::from_vec(py, f64s(&|s| s.sigma_y.unwrap_or(nan))),
    )?;
    cols.set_item(
        "flags",
        PyArray1::from_vec(py, d.spots.iter().map(|s| s.flags.0).collect::<Vec<u32>>()),
    )?;
    cols.set_item(
        "method",
        PyList::new(py, d.spots.iter().map(|s| s.method.name()))?,
    )?;
    cols.set_item(
        "model",
        PyList::new(py, d.spots.iter().map(|s| s.model.name()))?,
    )?;
    cols.set_item(
        "predicted_x",
        PyArray1::from_vec(py, f64s(&|s| s.predicted.map_or(nan, |p| p.x))),
    )?;
    cols.set_item(
        "predicted_y",
        PyArray1::from_vec(py, f64s(&|s| s.predicted.map_or(nan, |p| p.y))),
    )?;
    cols.set_item(
        "filtered_x",
        PyArray1::from_vec(py, f64s(&|s| s.filtered.map_or(nan, |p| p.x))),
    )?;
    cols.set_item(
        "filtered_y",
        PyArray1::from_vec(py, f64s(&|s| s.filtered.map_or(nan, |p| p.y))),
    )?;
    Ok(cols)
}

/// Frame-level facts of a result: size, searched ROI, background, noise and
/// signal depth.
pub fn frame_info<'py>(py: Python<'py>, d: &Detections) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    info.set_item("width", d.width)?;
    info.set_item("height", d.height)?;
    info.set_item("roi", d.roi.map(rect_tuple))?;
    info.set_item("reacquired", d.reacquired)?;
    info.set_item("background", d.background)?;
    info.set_item("noise", d.noise)?;
    // The signal depth the method used (declared by the file, else inferred
    // from the data, or the configured saturation): the same rule as the CLI.
    info.set_item("bit_depth", d.depth.map(|x| x.bits))?;
    info.set_item("bit_shift", d.depth.map(|x| x.shift))?;
    info.set_item("saturation", d.depth.map(|x| x.saturation))?;
    info.set_item("depth_source", d.depth.map(|x| x.source.name()))?;
    Ok(info)
}

/// `(x, y, width, height)` of a rectangle.
pub fn rect_tuple(r: Rect) -> (usize, usize, usize, usize) {
    (r.x, r.y, r.width, r.height)
}

fn rects<'py>(py: Python<'py>, v: &[Rect]) -> PyResult<Bound<'py, PyArray2<i64>>> {
    let flat: Vec<i64> = v
        .iter()
        .flat_map(|r| [r.x as i64, r.y as i64, r.width as i64, r.height as i64])
        .collect();
    PyArray1::from_vec(py, flat).reshape([v.len(), 4])
}

fn points<'py>(py: Python<'py>, v: &[Point]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = v.iter().flat_map(|p| [p.x, p.y]).collect();
    PyArray1::from_vec(py, flat).reshape([v.len(), 2])
}

/// The trace as a dict of arrays (positions in frame pixels; rectangles as
/// `(x, y, width, height)` rows).
pub fn trace_dict<'py>(py: Python<'py>, t: &Trace) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rois_predicted", rects(py, &t.rois_predicted)?)?;
    d.set_item("rois_measured", rects(py, &t.rois_measured)?)?;
    let th = PyDict::new(py);
    th.set_item(
        "rect",
        rects(py, &t.thresholds.iter().map(|r| r.rect).collect::<Vec<_>>())?,
    )?;
    th.set_item(
        "name",
        PyList::new(py, t.thresholds.iter().map(|r| r.name.as_str()))?,
    )?;
    th.set_item(
        "value",
        PyArray1::from_vec(
            py,
            t.thresholds.iter().map(|r| r.value).collect::<Vec<f64>>(),
        ),
    )?;
    d.set_item("thresholds", th)?;
    let masks = PyList::empty(py);
    for m in &t.masks {
        let bits = PyArray1::from_vec(py, m.bits.clone()).reshape([m.rect.height, m.rect.width])?;
        masks.append((rect_tuple(m.rect), bits))?;
    }
    d.set_item("masks", masks)?;
    d.set_item("spot_regions", rects(py, &t.spot_regions)?)?;
    d.set_item("canny_edges", points(py, &t.canny_edges)?)?;
    d.set_item("sobel_edges", points(py, &t.sobel_edges)?)?;
    d.set_item("subpixel_kept", points(py, &t.subpixel_kept)?)?;
    d.set_item("subpixel_rejected", points(py, &t.subpixel_rejected)?)?;
    let circles: Vec<f64> = t
        .circles
        .iter()
        .flat_map(|c| [c.center.x, c.center.y, c.radius])
        .collect();
    d.set_item(
        "circles",
        PyArray1::from_vec(py, circles).reshape([t.circles.len(), 3])?,
    )?;
    let ellipses: Vec<f64> = t
        .ellipses
        .iter()
        .flat_map(|e| [e.center.x, e.center.y, e.semi_major, e.semi_minor, e.angle])
        .collect();
    d.set_item(
        "ellipses",
        PyArray1::from_vec(py, ellipses).reshape([t.ellipses.len(), 5])?,
    )?;
    d.set_item("fpga_candidates", points(py, &t.fpga_candidates)?)?;
    d.set_item("nms_survivors", points(py, &t.nms_survivors)?)?;
    d.set_item("fpga_rois", rects(py, &t.fpga_rois)?)?;
    d.set_item("kalman_predictions", points(py, &t.kalman_predictions)?)?;
    d.set_item("notes", PyList::new(py, &t.notes)?)?;
    Ok(d)
}

/// One result for Python: `(columns, frame info, trace or None)`.
pub fn result_tuple<'py>(
    py: Python<'py>,
    d: &Detections,
    t: Option<&Trace>,
    frame: i64,
) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
    let trace = match t {
        Some(t) => trace_dict(py, t)?.into_any(),
        None => py.None().into_bound(py),
    };
    pyo3::types::PyTuple::new(
        py,
        [
            spot_columns(py, d, frame)?.into_any(),
            frame_info(py, d)?.into_any(),
            trace,
        ],
    )
}

/// Detects in one 2-D array. Returns `(columns, info, trace)`.
#[pyfunction]
#[pyo3(signature = (image, config, trace=false))]
fn detect_frame<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    config: &Config,
    trace: bool,
) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
    guard(py, || {
        let input = InputFrame::extract(image)?;
        let view = input.view().py_err(py)?;
        let cfg = &config.config;
        let (d, t) = py.detach(|| detect_one(cfg, view, trace)).py_err(py)?;
        result_tuple(py, &d, t.as_ref(), 0)
    })
}

/// Detects in every array of a list, in parallel. Returns a list of
/// `(columns, info, trace)`; `frame` in the columns is the list index.
#[pyfunction]
#[pyo3(signature = (images, config, trace=false))]
fn detect_frames<'py>(
    py: Python<'py>,
    images: &Bound<'py, PyAny>,
    config: &Config,
    trace: bool,
) -> PyResult<Bound<'py, PyList>> {
    guard(py, || {
        let mut inputs = Vec::new();
        for (i, item) in images.try_iter()?.enumerate() {
            let item = item?;
            inputs.push(InputFrame::extract(&item).map_err(|e| with_frame(py, e, i))?);
        }
        let mut views = Vec::with_capacity(inputs.len());
        for (i, f) in inputs.iter().enumerate() {
            views.push(f.view().py_err(py).map_err(|e| with_frame(py, e, i))?);
        }
        let cfg = &config.config;
        let results = py
            .detach(|| detect_many(cfg, &views, trace))
            .map_err(|(i, e)| with_frame(py, crate::errors::to_py(py, &e), i))?;
        let out = PyList::empty(py);
        for (i, (d, t)) in results.iter().enumerate() {
            out.append(result_tuple(py, d, t.as_ref(), i as i64)?)?;
        }
        Ok(out)
    })
}

/// The signal depth the methods infer for one 2-D array (the data-only rule
/// of `spot_core::image::SignalDepth::infer`): a dict of `bit_depth`,
/// `bit_shift`, `saturation`, `storage_bits`, `depth_source`.
#[pyfunction]
fn signal_depth<'py>(py: Python<'py>, image: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    guard(py, || {
        let input = InputFrame::extract(image)?;
        let d = input.view().py_err(py)?.signal_depth();
        let out = PyDict::new(py);
        out.set_item("bit_depth", d.bits)?;
        out.set_item("bit_shift", d.shift)?;
        out.set_item("saturation", d.saturation)?;
        out.set_item("storage_bits", d.storage_bits)?;
        out.set_item("depth_source", d.source.name())?;
        Ok(out)
    })
}

/// Adds the frame index to an error (attribute `frame` and a message prefix).
pub fn with_frame(py: Python<'_>, e: PyErr, index: usize) -> PyErr {
    let value = e.value(py);
    let _ = value.setattr("frame", index);
    let msg = value.str().map(|s| s.to_string()).unwrap_or_default();
    if let Ok(args) = pyo3::types::PyTuple::new(py, [format!("frame {index}: {msg}")]) {
        let _ = value.setattr("args", args);
    }
    e
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(detect_frame, m)?)?;
    m.add_function(wrap_pyfunction!(detect_frames, m)?)?;
    m.add_function(wrap_pyfunction!(signal_depth, m)?)?;
    crate::frames::register(m)?;
    Ok(())
}
