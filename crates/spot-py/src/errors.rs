//! Core errors → the Python exception hierarchy of `spot.errors`, and the panic
//! guard every entry point runs in.
//!
//! The exception classes are defined in Python (`python/spot/errors.py`) so that
//! they can inherit from both `spot.SpotError` and the matching built-in
//! (`ValueError`, `TypeError`, `OSError` …) and carry docstrings. The native
//! module looks them up by name when it raises; each exception gets the
//! variant's fields as attributes (`err.name`, `err.valid`, …) besides its
//! message.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyModule};
use spot_core::Error;

static ERRORS_MODULE: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// The Python class `spot.errors.<name>`, or `None` when the package is not
/// importable (the native module used on its own).
fn class<'py>(py: Python<'py>, name: &str) -> Option<Bound<'py, PyAny>> {
    let module = ERRORS_MODULE
        .get_or_try_init(py, || {
            PyModule::import(py, "spot.errors").map(Bound::unbind)
        })
        .ok()?;
    module.bind(py).getattr(name).ok()
}

/// Builds `spot.errors.<class_name>(message)` with `attrs` set on it; a
/// `RuntimeError` when the class cannot be found.
pub fn make(
    py: Python<'_>,
    class_name: &str,
    message: String,
    attrs: &[(&str, Py<PyAny>)],
) -> PyErr {
    let Some(cls) = class(py, class_name) else {
        return PyRuntimeError::new_err(format!("{class_name}: {message}"));
    };
    match cls.call1((message.clone(),)) {
        Ok(exc) => {
            for (k, v) in attrs {
                // An attribute that cannot be set only loses detail, not the error.
                let _ = exc.setattr(*k, v.bind(py));
            }
            PyErr::from_value(exc)
        }
        Err(e) => e,
    }
}

fn obj<'py, T: IntoPyObject<'py>>(py: Python<'py>, v: T) -> Py<PyAny> {
    use pyo3::IntoPyObjectExt;
    v.into_py_any(py).unwrap_or_else(|_| py.None())
}

/// An exception class of the `spot.SpotError` hierarchy and its attributes.
type PyErrorSpec = (&'static str, Vec<(&'static str, Py<PyAny>)>);

/// The Python exception for a core error: its class in the `spot.SpotError`
/// hierarchy, with every field of the variant as an attribute.
pub fn to_py(py: Python<'_>, e: &Error) -> PyErr {
    if let Error::Io { path, source } = e {
        return io_error(py, path, source);
    }
    let (class, fields) = argument_error(py, e)
        .or_else(|| data_error(py, e))
        // `Error` is non-exhaustive: a variant added later still arrives as a
        // SpotError with its message.
        .unwrap_or(("SpotError", Vec::new()));
    make(py, class, e.to_string(), &fields)
}

/// Errors in what the caller passed: image sizes, rectangles, parameters, names.
fn argument_error(py: Python<'_>, e: &Error) -> Option<PyErrorSpec> {
    Some(match e {
        Error::EmptyImage { width, height } => (
            "EmptyImageError",
            vec![("width", obj(py, *width)), ("height", obj(py, *height))],
        ),
        Error::BufferSize {
            width,
            height,
            stride,
            len,
        } => (
            "BufferSizeError",
            vec![
                ("width", obj(py, *width)),
                ("height", obj(py, *height)),
                ("stride", obj(py, *stride)),
                ("len", obj(py, *len)),
            ],
        ),
        Error::RectOutOfBounds {
            rect,
            width,
            height,
        } => (
            "RectOutOfBoundsError",
            vec![
                ("rect", obj(py, (rect.x, rect.y, rect.width, rect.height))),
                ("width", obj(py, *width)),
                ("height", obj(py, *height)),
            ],
        ),
        Error::InvalidParameter {
            name,
            value,
            expected,
        } => (
            "InvalidParameterError",
            vec![
                ("name", obj(py, name.as_str())),
                ("value", obj(py, value.as_str())),
                ("expected", obj(py, expected.as_str())),
            ],
        ),
        Error::UnknownParameter {
            name,
            context,
            valid,
        } => (
            "UnknownParameterError",
            vec![
                ("name", obj(py, name.as_str())),
                ("context", obj(py, context.as_str())),
                ("valid", obj(py, valid.clone())),
            ],
        ),
        Error::UnknownMethod { name, valid } => (
            "UnknownMethodError",
            vec![
                ("name", obj(py, name.as_str())),
                ("valid", obj(py, valid.clone())),
            ],
        ),
        Error::UnknownScenario { name, valid } => (
            "UnknownScenarioError",
            vec![
                ("name", obj(py, name.as_str())),
                ("valid", obj(py, valid.clone())),
            ],
        ),
        _ => return None,
    })
}

/// Errors in the data: formats, decoding, parsing, fixed-point overflow, I/O.
fn data_error(py: Python<'_>, e: &Error) -> Option<PyErrorSpec> {
    Some(match e {
        Error::UnsupportedFormat { path, what } => (
            "UnsupportedFormatError",
            vec![
                (
                    "path",
                    obj(py, path.as_ref().map(|p| p.display().to_string())),
                ),
                ("what", obj(py, what.as_str())),
            ],
        ),
        Error::Decode { path, message } => (
            "DecodeError",
            vec![
                (
                    "path",
                    obj(py, path.as_ref().map(|p| p.display().to_string())),
                ),
                ("detail", obj(py, message.as_str())),
            ],
        ),
        Error::Parse {
            what,
            line,
            message,
        } => (
            "ParseError",
            vec![
                ("what", obj(py, what.as_str())),
                ("line", obj(py, *line)),
                ("detail", obj(py, message.as_str())),
            ],
        ),
        Error::Overflow {
            signal,
            value,
            format,
        } => (
            "FixedPointOverflowError",
            vec![
                ("signal", obj(py, signal.as_str())),
                ("value", obj(py, *value)),
                ("format", obj(py, format.as_str())),
            ],
        ),
        _ => return None,
    })
}

/// `spot.errors.SpotIOError(errno, strerror, filename)`, built the way Python
/// builds an `OSError`, so that `errno`, `strerror` and `filename` are set and
/// `str()` reads `[Errno 2] No such file or directory: '<path>'` (an error
/// without an OS number reads `<what>: '<path>'`).
fn io_error(py: Python<'_>, path: &std::path::Path, source: &std::io::Error) -> PyErr {
    let errno = source.raw_os_error();
    let text = source.to_string();
    // Rust appends " (os error N)" to the OS's description; Python's strerror is
    // the description alone.
    let strerror = match errno {
        Some(n) => text
            .strip_suffix(&format!(" (os error {n})"))
            .unwrap_or(&text)
            .to_string(),
        None => text,
    };
    let filename = path.display().to_string();
    let Some(cls) = class(py, "SpotIOError") else {
        return PyRuntimeError::new_err(format!("SpotIOError: {strerror}: {filename}"));
    };
    match cls.call1((errno, strerror, filename)) {
        Ok(exc) => PyErr::from_value(exc),
        Err(e) => e,
    }
}

/// Converts a core result into a Python result.
pub trait IntoPyResult<T> {
    /// The value, or the core error as its Python exception.
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, Error> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, &e))
    }
}

/// `spot.errors.ShapeError`: an array of the wrong dimensionality or layout.
pub fn shape_error(py: Python<'_>, message: String) -> PyErr {
    make(py, "ShapeError", message, &[])
}

/// `spot.errors.DtypeError` (a `TypeError`): an array of a pixel type the
/// pipelines cannot take.
pub fn dtype_error(py: Python<'_>, message: String) -> PyErr {
    let e = make(py, "DtypeError", message.clone(), &[]);
    if e.is_instance_of::<PyTypeError>(py) {
        e
    } else {
        PyTypeError::new_err(message)
    }
}

/// Runs `f`, turning a Rust panic into `spot.InternalError` (a `SpotError`).
///
/// PyO3 would turn an escaping panic into `pyo3_runtime.PanicException`, a
/// `BaseException` that `except Exception` does not catch; users must never see
/// one. The payload's message is kept so that the bug can be reported.
pub fn guard<T>(py: Python<'_>, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic payload".to_string());
            Err(make(
                py,
                "InternalError",
                format!(
                    "internal error in spot's native code (a bug; please report it with the input that caused it): {what}"
                ),
                &[],
            ))
        }
    }
}

/// Panics on purpose, for the test that no panic escapes [`guard`].
#[pyfunction]
fn _panic_for_test(py: Python<'_>, message: &str) -> PyResult<()> {
    guard(py, || panic!("{message}"))
}

/// Every `Error` variant name the native module maps, with the Python class it
/// raises (for the test that the hierarchy mirrors the core enum).
#[pyfunction]
fn _error_classes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (variant, class) in [
        ("EmptyImage", "EmptyImageError"),
        ("BufferSize", "BufferSizeError"),
        ("RectOutOfBounds", "RectOutOfBoundsError"),
        ("InvalidParameter", "InvalidParameterError"),
        ("UnknownParameter", "UnknownParameterError"),
        ("UnknownMethod", "UnknownMethodError"),
        ("UnknownScenario", "UnknownScenarioError"),
        ("UnsupportedFormat", "UnsupportedFormatError"),
        ("Decode", "DecodeError"),
        ("Parse", "ParseError"),
        ("Overflow", "FixedPointOverflowError"),
        ("Io", "SpotIOError"),
    ] {
        d.set_item(variant, class)?;
    }
    Ok(d)
}

/// Raises a sample of core error `variant` (for the test that every variant
/// maps to its class with its fields).
#[pyfunction]
fn _raise_for_test(py: Python<'_>, variant: &str) -> PyResult<()> {
    use spot_core::geom::Rect;
    let e = match variant {
        "EmptyImage" => Error::EmptyImage {
            width: 0,
            height: 3,
        },
        "BufferSize" => Error::BufferSize {
            width: 4,
            height: 4,
            stride: 4,
            len: 3,
        },
        "RectOutOfBounds" => Error::RectOutOfBounds {
            rect: Rect::new(1, 2, 30, 40),
            width: 8,
            height: 8,
        },
        "InvalidParameter" => Error::invalid("blur.sigma", f64::NAN, "a finite number > 0"),
        "UnknownParameter" => Error::UnknownParameter {
            name: "bogus".into(),
            context: "method `gauss`".into(),
            valid: vec!["a".into(), "b.c".into()],
        },
        "UnknownMethod" => {
            "bogus"
                .parse::<spot_core::MethodKind>()
                .err()
                .unwrap_or(Error::UnknownMethod {
                    name: "bogus".into(),
                    valid: Vec::new(),
                })
        }
        "UnknownScenario" => Error::UnknownScenario {
            name: "bogus".into(),
            valid: vec!["a".into(), "b".into()],
        },
        "UnsupportedFormat" => Error::UnsupportedFormat {
            path: Some("x.png".into()),
            what: "float pixels".into(),
        },
        "Decode" => Error::Decode {
            path: None,
            message: "truncated".into(),
        },
        "Parse" => Error::Parse {
            what: "truth".into(),
            line: 7,
            message: "bad x".into(),
        },
        "Overflow" => Error::Overflow {
            signal: "m_acc".into(),
            value: -(1i128 << 70),
            format: "s(48,12)".into(),
        },
        "Io" => Error::Io {
            path: "/no/such/file".into(),
            source: std::io::Error::from_raw_os_error(2),
        },
        other => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "no sample of `{other}`"
            )));
        }
    };
    Err(to_py(py, &e))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_raise_for_test, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add_function(wrap_pyfunction!(_error_classes, m)?)?;
    Ok(())
}
