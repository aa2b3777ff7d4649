//! The method registry for Python: defaults, presets, keys, overrides.
//!
//! Python's parameter classes (`spot.AdaptiveParams` …) are generated at import
//! time from [`Config::default`]'s tree, so their defaults are the core's
//! `Default` values bit for bit. Every change goes back through
//! [`MethodConfig::with_overrides`] and [`MethodConfig::validate`], so unknown
//! keys, wrong types and invalid values are reported by the core, with the core's
//! messages.

use pyo3::prelude::*;
use pyo3::types::PyList;
use serde_json::Value;
use spot_core::Error;
use spot_core::registry::MethodConfig;
use spot_core::spot::MethodKind;

use crate::errors::{IntoPyResult, guard};
use crate::values;

/// A validated method configuration (the core's `MethodConfig`).
#[pyclass(name = "Config", module = "spot._native", frozen)]
#[derive(Clone, Debug)]
pub struct Config {
    /// The configuration.
    pub config: MethodConfig,
}

/// Parses a method name (`"fpga_fixed"` and `"FPGA-Fixed"` are accepted too).
pub fn parse_kind(name: &str) -> Result<MethodKind, Error> {
    name.parse()
}

/// Builds a configuration of `kind` from a full or partial parameter tree:
/// the tree is merged key by key into the defaults by the core's one merge
/// ([`MethodConfig::with_patch`]), so keys left out keep the defaults and an
/// unknown key is an [`Error::UnknownParameter`] listing the valid keys.
pub fn from_tree(kind: MethodKind, tree: Value) -> Result<MethodConfig, Error> {
    let config = MethodConfig::default_for(kind).with_patch(&tree)?;
    config.validate()?;
    Ok(config)
}

/// `config` with dotted-key overrides applied (object values merged key by key
/// and checked for unknown keys by the core) and validated.
pub fn with_overrides(
    config: &MethodConfig,
    overrides: &[(String, Value)],
) -> Result<MethodConfig, Error> {
    if overrides.is_empty() {
        config.validate()?;
        return Ok(config.clone());
    }
    let out = config.with_overrides(overrides)?;
    out.validate()?;
    Ok(out)
}

#[pymethods]
impl Config {
    /// The corrected defaults of `method`.
    #[staticmethod]
    fn default(py: Python<'_>, method: &str) -> PyResult<Config> {
        guard(py, || {
            let kind = parse_kind(method).py_err(py)?;
            Ok(Config {
                config: MethodConfig::default_for(kind),
            })
        })
    }

    /// The paper-as-printed preset of `method` (the defaults for methods not
    /// taken from a paper).
    #[staticmethod]
    fn paper_exact(py: Python<'_>, method: &str) -> PyResult<Config> {
        guard(py, || {
            let kind = parse_kind(method).py_err(py)?;
            Ok(Config {
                config: MethodConfig::paper_exact(kind),
            })
        })
    }

    /// A configuration from a (partial) parameter tree; keys left out keep the
    /// defaults, unknown keys are an error.
    #[staticmethod]
    fn from_tree(py: Python<'_>, method: &str, tree: &Bound<'_, PyAny>) -> PyResult<Config> {
        guard(py, || {
            let kind = parse_kind(method).py_err(py)?;
            let tree = values::to_json(tree, "")?;
            Ok(Config {
                config: from_tree(kind, tree).py_err(py)?,
            })
        })
    }

    /// A copy with `overrides` (pairs of dotted key and value) applied and validated.
    fn with_overrides(&self, py: Python<'_>, overrides: &Bound<'_, PyAny>) -> PyResult<Config> {
        guard(py, || {
            let o = values::overrides(Some(overrides))?;
            Ok(Config {
                config: with_overrides(&self.config, &o).py_err(py)?,
            })
        })
    }

    /// A copy with the saturation level set (None = the storage maximum).
    fn with_saturation(&self, saturation: Option<u32>) -> Config {
        let mut config = self.config.clone();
        config.set_saturation(saturation);
        Config { config }
    }

    /// Checks every parameter (raises `spot.InvalidParameterError`).
    fn validate(&self, py: Python<'_>) -> PyResult<()> {
        guard(py, || self.config.validate().py_err(py))
    }

    /// The parameter tree as nested dicts.
    fn tree<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        values::to_py_ordered(py, &self.config)?.get_item("params")
    }

    /// `{"method": …, "params": {…}}`, the format of `spot params` and
    /// `spot detect --params`.
    fn to_json(&self, py: Python<'_>, indent: bool) -> PyResult<String> {
        guard(py, || {
            let r = if indent {
                serde_json::to_string_pretty(&self.config)
            } else {
                serde_json::to_string(&self.config)
            };
            r.map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
        })
    }

    /// Every dotted key `with_overrides` accepts.
    fn keys(&self) -> Vec<String> {
        self.config.keys()
    }

    /// The method name.
    #[getter]
    fn method(&self) -> &'static str {
        self.config.kind().name()
    }

    /// The saturation level (None = the storage maximum).
    #[getter]
    fn saturation(&self) -> Option<u32> {
        self.config.saturation()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Config>()
            .map(|o| o.get().config == self.config)
            .unwrap_or(false)
    }

    fn __repr__(&self) -> String {
        format!("<spot._native.Config method={}>", self.config.kind())
    }
}

/// `[(name, description), …]` for every method, in the CLI's order.
#[pyfunction]
fn methods(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let items: Vec<(&str, &str)> = MethodKind::ALL
        .iter()
        .map(|k| (k.name(), k.description()))
        .collect();
    PyList::new(py, items)
}

/// `[(bit, name), …]`: the core's flag bits and their names.
#[pyfunction]
fn flag_names() -> Vec<(u32, String)> {
    (0..32)
        .map(|i| (1u32 << i, spot_core::Flags(1 << i).to_string()))
        .filter(|(_, n)| !n.is_empty())
        .collect()
}

/// The canonical name of a method (`"fpga_fixed"` → `"fpga-fixed"`).
#[pyfunction]
fn method_name(py: Python<'_>, method: &str) -> PyResult<&'static str> {
    guard(py, || Ok(parse_kind(method).py_err(py)?.name()))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Config>()?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(flag_names, m)?)?;
    m.add_function(wrap_pyfunction!(method_name, m)?)?;
    Ok(())
}
