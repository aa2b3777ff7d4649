//! Parameter overrides by dotted key, shared by the CLI (`--set key=value`),
//! Python (`**overrides`) and the viewer. Behind the `serde` feature.
//!
//! Any `Params` struct that derives `Serialize` + `Deserialize` can be
//! overridden: the struct is turned into a JSON tree, each `key = value` replaces
//! one leaf (`detector.threshold_sigma`), and the tree is turned back. An unknown
//! key is an [`Error::UnknownParameter`] that lists every valid key; a value of the
//! wrong type is an [`Error::InvalidParameter`].
//!
//! ```
//! # #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
//! # struct Inner { k: f64 }
//! # #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
//! # struct P { r: u32, inner: Inner }
//! use spot_core::config::{apply_overrides, parse_value};
//! let p = P { r: 3, inner: Inner { k: 1.5 } };
//! let q: P = apply_overrides(&p, &[("inner.k".into(), parse_value("2.5"))], "example").unwrap();
//! assert_eq!(q, P { r: 3, inner: Inner { k: 2.5 } });
//! let err = apply_overrides(&p, &[("inner.x".into(), parse_value("1"))], "example").unwrap_err();
//! assert!(err.to_string().contains("inner.k"));
//! ```

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::error::Error;

/// Parses a command-line value: JSON if it is valid JSON (`3`, `2.5`, `true`,
/// `null`, `[1,2]`, `"text"`), otherwise the text itself as a string.
pub fn parse_value(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()))
}

/// Every dotted leaf key of a serialisable value, sorted.
pub fn param_keys<T: Serialize>(params: &T) -> Vec<String> {
    let tree = serde_json::to_value(params).unwrap_or(Value::Null);
    let mut keys = Vec::new();
    collect_keys(&tree, String::new(), &mut keys);
    keys.sort();
    keys
}

fn collect_keys(v: &Value, prefix: String, out: &mut Vec<String>) {
    match v {
        Value::Object(map) if !map.is_empty() => {
            for (k, child) in map {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                collect_keys(child, key, out);
            }
        }
        _ if !prefix.is_empty() => out.push(prefix),
        _ => {}
    }
}

/// Returns `base` with each `(dotted key, value)` applied in order.
///
/// Keys may also name a whole sub-struct (`detector`) with an object value.
/// `context` names the method or stage in error messages.
pub fn apply_overrides<T: Serialize + DeserializeOwned>(
    base: &T,
    overrides: &[(String, Value)],
    context: &str,
) -> Result<T, Error> {
    let mut tree = serde_json::to_value(base).map_err(|e| Error::invalid(context, e, "serialisable parameters"))?;
    for (key, value) in overrides {
        let slot = key
            .split('.')
            .try_fold(&mut tree, |node, part| node.as_object_mut().and_then(|m| m.get_mut(part)));
        match slot {
            Some(slot) => *slot = coerce(slot, value.clone()),
            None => {
                return Err(Error::UnknownParameter {
                    name: key.clone(),
                    context: context.to_string(),
                    valid: param_keys(base).join(", "),
                });
            }
        }
    }
    serde_json::from_value(tree).map_err(|e| Error::InvalidParameter {
        name: overrides.iter().map(|(k, _)| k.as_str()).collect::<Vec<_>>().join(", "),
        value: overrides.iter().map(|(_, v)| v.to_string()).collect::<Vec<_>>().join(", "),
        expected: format!("values of the right type for {context}: {e}"),
    })
}

/// Lets `5` stand for `5.0` where a float is expected and numbers given as
/// strings (`"2.5"`) count as numbers; everything else is left to serde.
fn coerce(old: &Value, new: Value) -> Value {
    match (old, &new) {
        (Value::Number(_), Value::String(s)) | (Value::Null, Value::String(s)) => {
            s.parse::<f64>().ok().and_then(serde_json::Number::from_f64).map(Value::Number).unwrap_or(new)
        }
        _ => new,
    }
}
