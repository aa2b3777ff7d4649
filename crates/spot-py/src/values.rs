//! Python values ↔ `serde_json::Value`, the currency of parameter trees.
//!
//! Parameters cross the boundary as JSON-shaped values because the core's
//! registry ([`spot_core::registry::MethodConfig`], [`spot_core::config`]) already
//! speaks serde: defaults, presets, dotted-key overrides and their error
//! messages come from the core, never from a second copy in Python.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyModule, PyString, PyTuple};
use serde_json::{Map, Number, Value};

use crate::errors;

/// Converts a Python value (None, bool, int, float, str, list/tuple, dict with
/// str keys, numpy scalars) to JSON. `key` names the parameter in errors.
///
/// A NaN or infinite float has no JSON form; it is reported as
/// `spot.InvalidParameterError` for `key` ("a finite number"), which is what the
/// core would say about it.
pub fn to_json(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Value> {
    let py = obj.py();
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract::<bool>()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return int_to_json(obj, key);
    }
    if obj.is_instance_of::<PyFloat>() {
        return float_to_json(py, obj.extract::<f64>()?, key);
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract::<String>()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = Map::new();
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "parameter `{key}`: dictionary keys must be strings"
                ))
            })?;
            let child = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            map.insert(k, to_json(&v, &child)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            items.push(to_json(&v?, &format!("{key}[{i}]"))?);
        }
        return Ok(Value::Array(items));
    }
    // numpy scalars and other number-likes: booleans, then integers
    // (`__index__`), then floats.
    let type_name = obj.get_type().name()?.to_string();
    if type_name == "bool" || type_name == "bool_" {
        return Ok(Value::Bool(obj.is_truthy()?));
    }
    if obj.hasattr("__index__")? {
        return int_to_json(&obj.call_method0("__index__")?, key);
    }
    if obj.hasattr("__float__")? {
        let f: f64 = obj.call_method0("__float__")?.extract()?;
        return float_to_json(py, f, key);
    }
    Err(PyTypeError::new_err(format!(
        "parameter `{key}`: cannot use a value of type {} (expected None, bool, int, float, str, list or dict)",
        obj.get_type().name()?
    )))
}

fn int_to_json(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Value> {
    if let Ok(v) = obj.extract::<i64>() {
        return Ok(Value::Number(v.into()));
    }
    if let Ok(v) = obj.extract::<u64>() {
        return Ok(Value::Number(v.into()));
    }
    Err(errors::make(
        obj.py(),
        "InvalidParameterError",
        format!(
            "invalid parameter `{key}` = {}: an integer that fits 64 bits",
            obj.repr()?
        ),
        &[
            ("name", key.into_pyobject(obj.py())?.into_any().unbind()),
            ("value", obj.repr()?.into_any().unbind()),
            (
                "expected",
                "an integer that fits 64 bits"
                    .into_pyobject(obj.py())?
                    .into_any()
                    .unbind(),
            ),
        ],
    ))
}

fn float_to_json(py: Python<'_>, f: f64, key: &str) -> PyResult<Value> {
    match Number::from_f64(f) {
        Some(n) => Ok(Value::Number(n)),
        None => Err(errors::to_py(
            py,
            &spot_core::Error::invalid(key, f, "a finite number"),
        )),
    }
}

/// Converts JSON to Python (dicts, lists, int, float, str, bool, None).
pub fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let l = PyList::empty(py);
            for i in items {
                l.append(to_py(py, i)?)?;
            }
            l.into_any()
        }
        Value::Object(map) => {
            let d = PyDict::new(py);
            for (k, child) in map {
                d.set_item(k, to_py(py, child)?)?;
            }
            d.into_any()
        }
    })
}

/// A serialisable value as Python objects **in declaration order**: serialised
/// to JSON text (struct fields in the order they are declared; serde_json's
/// `Value` map would sort them) and read back by Python's `json` module. serde
/// writes each f64 in its shortest round-trip form and Python parses decimals
/// correctly rounded, so every float keeps its bits.
pub fn to_py_ordered<'py, T: serde::Serialize>(
    py: Python<'py>,
    v: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    PyModule::import(py, "json")?.call_method1("loads", (text,))
}

/// Reads `[(key, value), …]` (a list of pairs or a dict) into override pairs.
pub fn overrides(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<(String, Value)>> {
    let Some(obj) = obj else {
        return Ok(Vec::new());
    };
    if obj.is_none() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    if let Ok(d) = obj.cast::<PyDict>() {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let value = to_json(&v, &k)?;
            out.push((k, value));
        }
        return Ok(out);
    }
    for item in obj.try_iter()? {
        let (k, v): (String, Bound<'_, PyAny>) = item?.extract()?;
        let value = to_json(&v, &k)?;
        out.push((k, value));
    }
    Ok(out)
}
