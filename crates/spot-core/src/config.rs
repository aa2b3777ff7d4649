//! Parameter overrides by dotted key, shared by the CLI (`--set key=value`),
//! Python (`**overrides`) and the viewer. Behind the `serde` feature.
//!
//! Any `Params` struct that derives `Serialize` + `Deserialize` can be
//! overridden: the struct is turned into a JSON tree, each `key = value` replaces
//! one leaf (`detector.threshold.sigma`), and the tree is turned back. An unknown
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
//! // A partial object, as read from a parameter file:
//! let r: P = spot_core::config::apply_patch(&p, &serde_json::json!({"inner": {"k": 4.0}}), "example").unwrap();
//! assert_eq!(r, P { r: 3, inner: Inner { k: 4.0 } });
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
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                collect_keys(child, key, out);
            }
        }
        _ if !prefix.is_empty() => out.push(prefix),
        _ => {}
    }
}

/// Returns `base` with each `(dotted key, value)` applied in order.
///
/// A key names a leaf (`detector.threshold.sigma`) or a whole sub-struct
/// (`detector`). An object value is merged key by key into the current value
/// there, exactly as [`apply_patch`] merges a parameter file: keys it leaves out
/// keep `base`'s values (so `{}` changes nothing), and a key it misspells is an
/// [`Error::UnknownParameter`] naming the full dotted key and listing the valid
/// ones. `context` names the method or stage in error messages.
pub fn apply_overrides<T: Serialize + DeserializeOwned>(
    base: &T,
    overrides: &[(String, Value)],
    context: &str,
) -> Result<T, Error> {
    if let Some((key, _)) = overrides.iter().find(|(k, _)| k.is_empty()) {
        return Err(unknown(key.clone(), context, &|| param_keys(base)));
    }
    merged(base, overrides, context, |e| Error::InvalidParameter {
        name: overrides
            .iter()
            .map(|(k, _)| k.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        value: overrides
            .iter()
            .map(|(_, v)| v.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        expected: format!("values of the right type for {context}: {e}"),
    })
}

/// Returns `base` with a partial JSON object merged in: keys of `patch` replace
/// the matching leaves of `base`, nested objects merge recursively, and keys
/// absent from `patch` keep `base`'s values. A single-key object replacing a
/// different single-key object is an enum switching variant (serde's external
/// tagging, e.g. `{"relative_to_max": 0.5}` → `{"paper_grey": 0.5}`) and
/// replaces it whole. Unknown keys are an [`Error::UnknownParameter`].
///
/// This is how `spot detect --params FILE` reads a file written by `spot params`;
/// [`apply_overrides`] is the same merge at a dotted key.
pub fn apply_patch<T: Serialize + DeserializeOwned>(
    base: &T,
    patch: &Value,
    context: &str,
) -> Result<T, Error> {
    merged(base, &[(String::new(), patch.clone())], context, |e| {
        Error::InvalidParameter {
            name: context.to_string(),
            value: patch.to_string(),
            expected: format!("values of the right type: {e}"),
        }
    })
}

/// The one merge behind [`apply_overrides`] and [`apply_patch`]: each value is
/// merged at its dotted key (the empty key is the root), the tree is turned back
/// into `T` (`bad_type` wraps serde's complaint), and every key given is checked
/// to have survived.
fn merged<T: Serialize + DeserializeOwned>(
    base: &T,
    patches: &[(String, Value)],
    context: &str,
    bad_type: impl FnOnce(serde_json::Error) -> Error,
) -> Result<T, Error> {
    let valid = || param_keys(base);
    let mut tree = serde_json::to_value(base)
        .map_err(|e| Error::invalid(context, e, "serialisable parameters"))?;
    for (key, value) in patches {
        let slot = node_mut(&mut tree, key).ok_or_else(|| unknown(key.clone(), context, &valid))?;
        merge(slot, value, key, &valid, context)?;
    }
    let out: T = serde_json::from_value(tree).map_err(bad_type)?;
    // A variant switch replaces a one-key object whole, so a misspelt key inside a
    // one-field struct would pass the merge and vanish in serde: every key given
    // must still be there after the round trip. (A key whose place a later patch
    // replaced is not checked against the result.)
    let kept = serde_json::to_value(&out)
        .map_err(|e| Error::invalid(context, e, "serialisable parameters"))?;
    for (key, value) in patches {
        if let Some(slot) = node(&kept, key) {
            check_kept(value, slot, key, &valid, context)?;
        }
    }
    Ok(out)
}

/// The node at a dotted key (the root for the empty key).
fn node<'v>(tree: &'v Value, key: &str) -> Option<&'v Value> {
    if key.is_empty() {
        return Some(tree);
    }
    key.split('.')
        .try_fold(tree, |n, part| n.as_object()?.get(part))
}

fn node_mut<'v>(tree: &'v mut Value, key: &str) -> Option<&'v mut Value> {
    if key.is_empty() {
        return Some(tree);
    }
    key.split('.')
        .try_fold(tree, |n, part| n.as_object_mut()?.get_mut(part))
}

/// Fails with [`Error::UnknownParameter`] on the first key of `given` that `kept`
/// does not have at the same place.
fn check_kept(
    given: &Value,
    kept: &Value,
    path: &str,
    valid: &dyn Fn() -> Vec<String>,
    context: &str,
) -> Result<(), Error> {
    let Value::Object(g) = given else {
        return Ok(());
    };
    for (k, v) in g {
        let key = dotted(path, k);
        match kept.get(k) {
            Some(slot) => check_kept(v, slot, &key, valid, context)?,
            None => return Err(unknown(key, context, valid)),
        }
    }
    Ok(())
}

/// `path.key`, or `key` at the root.
fn dotted(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn unknown(name: String, context: &str, valid: &dyn Fn() -> Vec<String>) -> Error {
    Error::UnknownParameter {
        name,
        context: context.to_string(),
        valid: valid(),
    }
}

fn merge(
    base: &mut Value,
    patch: &Value,
    path: &str,
    valid: &dyn Fn() -> Vec<String>,
    context: &str,
) -> Result<(), Error> {
    match (base, patch) {
        (Value::Object(b), Value::Object(p)) => {
            let switches_variant =
                b.len() == 1 && p.len() == 1 && p.keys().next().is_some_and(|k| !b.contains_key(k));
            if switches_variant {
                *b = p.clone();
                return Ok(());
            }
            for (k, v) in p {
                let key = dotted(path, k);
                match b.get_mut(k) {
                    Some(slot) => merge(slot, v, &key, valid, context)?,
                    None => return Err(unknown(key, context, valid)),
                }
            }
            Ok(())
        }
        (slot, v) => {
            *slot = coerce(slot, v.clone());
            Ok(())
        }
    }
}

/// Lets `5` stand for `5.0` where a float is expected and numbers given as
/// strings (`"2.5"`) count as numbers; everything else is left to serde.
fn coerce(old: &Value, new: Value) -> Value {
    match (old, &new) {
        (Value::Number(_), Value::String(s)) | (Value::Null, Value::String(s)) => s
            .parse::<f64>()
            .ok()
            .and_then(serde_json::Number::from_f64)
            .map(Value::Number)
            .unwrap_or(new),
        _ => new,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq, Clone)]
    #[serde(rename_all = "snake_case")]
    enum TestThreshold {
        RelativeToMax(f64),
        PaperGrey(f64),
        Fixed,
    }

    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq, Clone)]
    struct Stage {
        threshold: TestThreshold,
        size: u32,
        scale: f64,
    }

    #[test]
    fn patch_merges_switches_enum_variants_and_rejects_unknown_keys() {
        let base = Stage {
            threshold: TestThreshold::RelativeToMax(0.5),
            size: 3,
            scale: 1.0,
        };
        let p: Stage = apply_patch(
            &base,
            &serde_json::json!({"threshold": {"paper_grey": 0.25}, "scale": 2}),
            "t",
        )
        .unwrap();
        assert_eq!(
            p,
            Stage {
                threshold: TestThreshold::PaperGrey(0.25),
                size: 3,
                scale: 2.0
            }
        );
        let p: Stage = apply_patch(&base, &serde_json::json!({"threshold": "fixed"}), "t").unwrap();
        assert_eq!(p.threshold, TestThreshold::Fixed);
        let e = apply_patch(&base, &serde_json::json!({"sise": 4}), "t").unwrap_err();
        assert!(
            matches!(e, Error::UnknownParameter { .. }) && e.to_string().contains("size"),
            "{e}"
        );
        let e = apply_patch(&base, &serde_json::json!({"size": "big"}), "t").unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
    }

    #[test]
    fn patch_rejects_a_misspelt_key_inside_a_one_field_struct() {
        #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq, Clone, Default)]
        #[serde(default)]
        struct One {
            taps: u32,
        }
        #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq, Clone, Default)]
        #[serde(default)]
        struct Outer {
            smoothing: One,
            size: u32,
        }
        let base = Outer::default();
        let ok: Outer =
            apply_patch(&base, &serde_json::json!({"smoothing": {"taps": 9}}), "t").unwrap();
        assert_eq!(ok.smoothing.taps, 9);
        let e =
            apply_patch(&base, &serde_json::json!({"smoothing": {"tapps": 9}}), "t").unwrap_err();
        assert!(
            matches!(&e, Error::UnknownParameter { name, .. } if name == "smoothing.tapps"),
            "{e}"
        );
    }

    #[test]
    fn overrides_accept_numbers_as_text_and_whole_subtrees() {
        let base = Stage {
            threshold: TestThreshold::RelativeToMax(0.5),
            size: 3,
            scale: 1.0,
        };
        let o = [
            ("scale".to_string(), parse_value("2.5")),
            (
                "threshold".to_string(),
                parse_value(r#"{"paper_grey": 0.1}"#),
            ),
        ];
        let p: Stage = apply_overrides(&base, &o, "t").unwrap();
        assert_eq!(
            p,
            Stage {
                threshold: TestThreshold::PaperGrey(0.1),
                size: 3,
                scale: 2.5
            }
        );
        assert_eq!(
            param_keys(&base),
            ["scale", "size", "threshold.relative_to_max"]
        );
    }

    #[test]
    fn an_object_override_merges_key_by_key() {
        let base = Stage {
            threshold: TestThreshold::RelativeToMax(0.5),
            size: 3,
            scale: 1.0,
        };
        #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq, Clone)]
        struct Outer {
            stage: Stage,
            gain: f64,
        }
        let outer = Outer {
            stage: base.clone(),
            gain: 2.0,
        };
        // Only `size` changes: `threshold` and `scale` keep the base's values
        // (not serde's defaults, not an error for the keys left out).
        let o = [("stage".to_string(), parse_value(r#"{"size": 7}"#))];
        let p: Outer = apply_overrides(&outer, &o, "t").unwrap();
        assert_eq!(
            p.stage,
            Stage {
                size: 7,
                ..base.clone()
            }
        );
        assert_eq!(p.gain, 2.0);
        // An empty object changes nothing.
        let o = [("stage".to_string(), parse_value("{}"))];
        assert_eq!(apply_overrides(&outer, &o, "t").unwrap(), outer);
        // A misspelt key inside the object is named, with the valid keys.
        let o = [("stage".to_string(), parse_value(r#"{"sise": 7}"#))];
        let e = apply_overrides(&outer, &o, "t").unwrap_err();
        assert!(
            matches!(&e, Error::UnknownParameter { name, valid, .. }
                if name == "stage.sise" && valid.iter().any(|k| k == "stage.size")),
            "{e}"
        );
    }

    #[test]
    fn an_object_override_rejects_a_misspelt_key_of_a_one_field_struct() {
        #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq, Clone, Default)]
        #[serde(default)]
        struct One {
            taps: u32,
        }
        #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq, Clone, Default)]
        #[serde(default)]
        struct Outer {
            smoothing: One,
        }
        let base = Outer {
            smoothing: One { taps: 5 },
        };
        for (key, value) in [("smoothing", r#"{"tapps": 9}"#), ("smoothing.tapps", "9")] {
            let o = [(key.to_string(), parse_value(value))];
            let e = apply_overrides(&base, &o, "t").unwrap_err();
            assert!(
                matches!(&e, Error::UnknownParameter { name, .. } if name == "smoothing.tapps"),
                "{key}={value}: {e}"
            );
        }
    }
}
