//! A generic editor of a `serde` parameter tree: the core's `Params` structs are
//! edited through their JSON form, so every field of every method gets a
//! control without the viewer knowing the fields.
//!
//! * numbers: a drag value (integers stay integers);
//! * booleans: a checkbox;
//! * strings: a combo box of the enum's variants when the field is an enum
//!   (the variants are read from serde's "unknown variant, expected one of …"
//!   message), free text otherwise;
//! * `null` (an `Option` that is `None`): "auto" with a button to set a value
//!   of the type the field accepts; a set optional value has a button back to auto;
//! * nested structs: collapsible groups; arrays: JSON text.
//!
//! What a field accepts is learnt once per tree by probing the type with trial
//! values ([`Schema::probe`]): deserialisation says yes or no, validation is
//! left to the caller (the core's `validate`).

use std::collections::BTreeMap;

use serde_json::{Number, Value};

/// Deserialises a whole tree: `Ok` when it has the right shape and types.
pub type Probe<'a> = dyn Fn(&Value) -> Result<(), String> + 'a;

/// What one leaf accepts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FieldInfo {
    /// `null` deserialises (an `Option`).
    pub nullable: bool,
    /// The enum variants, when the field is a unit enum (strings).
    pub variants: Vec<String>,
    /// A first value to set when an `auto` (null) field is switched on.
    pub first_value: Option<Value>,
}

/// The field infos of a tree, by dotted path.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Schema {
    /// Dotted path → info.
    pub fields: BTreeMap<String, FieldInfo>,
}

impl Schema {
    /// Learns what each leaf of `tree` accepts by trying values through `probe`.
    pub fn probe(tree: &Value, probe: &Probe<'_>) -> Schema {
        let mut fields = BTreeMap::new();
        let mut paths = Vec::new();
        leaves(tree, String::new(), &mut paths);
        for path in paths {
            let current = get(tree, &path).cloned().unwrap_or(Value::Null);
            let with = |v: Value| {
                let mut t = tree.clone();
                if let Some(slot) = get_mut(&mut t, &path) {
                    *slot = v;
                }
                probe(&t)
            };
            let nullable = current.is_null() || with(Value::Null).is_ok();
            let mut info = FieldInfo {
                nullable,
                ..FieldInfo::default()
            };
            if current.is_string()
                && let Err(e) = with(Value::String("\u{1}?".into()))
            {
                info.variants = variants_from_error(&e);
            }
            if current.is_null() {
                // Floats first: an integer would also deserialise into an f64 field.
                let trials = [
                    Value::Number(Number::from_f64(0.5).expect("finite")),
                    Value::Number(Number::from(1)),
                    Value::Bool(false),
                ];
                info.first_value = trials.into_iter().find(|v| with(v.clone()).is_ok());
                if info.first_value.is_none()
                    && let Err(e) = with(Value::String("\u{1}?".into()))
                {
                    info.variants = variants_from_error(&e);
                    info.first_value = info.variants.first().cloned().map(Value::String);
                }
            }
            fields.insert(path, info);
        }
        Schema { fields }
    }
}

/// The backticked names after "expected" in a serde error
/// (`unknown variant `x`, expected one of `a`, `b``, or `expected `a` or `b``).
pub fn variants_from_error(message: &str) -> Vec<String> {
    let Some(pos) = message.find("expected") else {
        return Vec::new();
    };
    let tail = &message[pos..];
    let mut out = Vec::new();
    let mut parts = tail.split('`');
    parts.next();
    while let Some(name) = parts.next() {
        if !name.is_empty() && !name.contains(' ') {
            out.push(name.to_string());
        }
        if parts.next().is_none() {
            break;
        }
    }
    out
}

/// Every leaf path of a tree (objects are inner nodes, everything else a leaf).
pub fn leaves(v: &Value, prefix: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, child) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(child, p, out);
            }
        }
        _ if !prefix.is_empty() => out.push(prefix),
        _ => {}
    }
}

/// The node at a dotted path.
pub fn get<'a>(v: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.')
        .try_fold(v, |node, part| node.as_object()?.get(part))
}

/// The node at a dotted path, mutable.
pub fn get_mut<'a>(v: &'a mut Value, path: &str) -> Option<&'a mut Value> {
    path.split('.')
        .try_fold(v, |node, part| node.as_object_mut()?.get_mut(part))
}

/// Dotted paths whose values differ between two trees.
pub fn differences(a: &Value, b: &Value) -> Vec<String> {
    let mut paths = Vec::new();
    leaves(a, String::new(), &mut paths);
    paths
        .into_iter()
        .filter(|p| get(a, p) != get(b, p))
        .collect()
}

/// Draws the editor for `tree`; `defaults` marks changed fields (and offers a
/// reset per field). Returns whether anything changed.
pub fn edit(
    ui: &mut egui::Ui,
    id: &str,
    tree: &mut Value,
    defaults: &Value,
    schema: &Schema,
) -> bool {
    let mut changed = false;
    edit_node(ui, id, "", tree, defaults, schema, &mut changed);
    changed
}

fn edit_node(
    ui: &mut egui::Ui,
    id: &str,
    prefix: &str,
    node: &mut Value,
    defaults: &Value,
    schema: &Schema,
    changed: &mut bool,
) {
    let Value::Object(map) = node else { return };
    let keys: Vec<String> = map.keys().cloned().collect();
    // Leaves first, then groups, so a struct's own knobs sit above its sub-stages.
    let (groups, fields): (Vec<_>, Vec<_>) = keys
        .into_iter()
        .partition(|k| matches!(map.get(k), Some(Value::Object(m)) if !m.is_empty()));
    egui::Grid::new((id, prefix))
        .num_columns(3)
        .striped(true)
        .spacing([8.0, 3.0])
        .show(ui, |ui| {
            for k in &fields {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                let default = get(defaults, &path).cloned();
                let Some(value) = map.get_mut(k) else {
                    continue;
                };
                let is_default = default.as_ref() == Some(value);
                let label = if is_default {
                    egui::RichText::new(k.as_str())
                } else {
                    egui::RichText::new(k.as_str())
                        .strong()
                        .color(ui.visuals().warn_fg_color)
                };
                let hint = match &default {
                    Some(d) => format!("{path}\ndefault: {d}"),
                    None => path.clone(),
                };
                ui.label(label).on_hover_text(hint);
                let info = schema.fields.get(&path).cloned().unwrap_or_default();
                if leaf(ui, &path, value, &info) {
                    *changed = true;
                }
                if !is_default {
                    if let Some(d) = default
                        && ui
                            .small_button("reset")
                            .on_hover_text("back to the default")
                            .clicked()
                    {
                        *value = d;
                        *changed = true;
                    }
                } else {
                    ui.label("");
                }
                ui.end_row();
            }
        });
    for k in &groups {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        let Some(child) = map.get_mut(k) else {
            continue;
        };
        let differs = get(defaults, &path).is_some_and(|d| d != child);
        let title = if differs {
            format!("{k} •")
        } else {
            k.clone()
        };
        egui::CollapsingHeader::new(title)
            .id_salt((id, &path))
            .show(ui, |ui| {
                edit_node(ui, id, &path, child, defaults, schema, changed);
            });
    }
}

fn leaf(ui: &mut egui::Ui, path: &str, value: &mut Value, info: &FieldInfo) -> bool {
    let mut changed = false;
    ui.horizontal(|ui| {
        match value {
            Value::Bool(b) => changed |= ui.checkbox(b, "").accessible_name(path).changed(),
            Value::Number(n) => {
                if let Some(i) = n.as_i64() {
                    let mut v = i;
                    let speed = (v.unsigned_abs() as f64 * 0.01).max(0.1);
                    if ui
                        .add(egui::DragValue::new(&mut v).speed(speed))
                        .accessible_name(path)
                        .changed()
                    {
                        *value = Value::Number(Number::from(v));
                        changed = true;
                    }
                } else if let Some(f) = n.as_f64() {
                    let mut v = f;
                    let speed = (v.abs() * 0.005).max(1e-4);
                    let r = ui
                        .add(egui::DragValue::new(&mut v).speed(speed).max_decimals(6))
                        .accessible_name(path);
                    if r.changed()
                        && let Some(num) = Number::from_f64(v)
                    {
                        *value = Value::Number(num);
                        changed = true;
                    }
                }
            }
            Value::String(s) if !info.variants.is_empty() => {
                let mut choice = s.clone();
                egui::ComboBox::from_id_salt(path)
                    .selected_text(choice.as_str())
                    .show_ui(ui, |ui| {
                        for v in &info.variants {
                            ui.selectable_value(&mut choice, v.clone(), v.as_str());
                        }
                    })
                    .response
                    .accessible_name(path);
                if choice != *s {
                    *s = choice;
                    changed = true;
                }
            }
            Value::String(s) => {
                changed |= ui
                    .text_edit_singleline(s)
                    .accessible_name(path)
                    .lost_focus()
            }
            Value::Null => {
                ui.weak("auto");
                if let Some(first) = &info.first_value
                    && ui
                        .small_button("set")
                        .on_hover_text("give this optional parameter a value")
                        .clicked()
                {
                    *value = first.clone();
                    changed = true;
                }
            }
            Value::Array(_) | Value::Object(_) => {
                let id = egui::Id::unique(("json-leaf", path));
                let mut text = ui
                    .data_mut(|d| d.get_temp::<String>(id))
                    .unwrap_or_else(|| value.to_string());
                let r = ui
                    .add(egui::TextEdit::singleline(&mut text).desired_width(160.0))
                    .accessible_name(path);
                if r.lost_focus() {
                    if let Ok(v) = serde_json::from_str::<Value>(&text)
                        && v != *value
                    {
                        *value = v;
                        changed = true;
                    }
                    ui.data_mut(|d| d.remove::<String>(id));
                } else if r.has_focus() {
                    ui.data_mut(|d| d.insert_temp(id, text));
                }
            }
        }
        if info.nullable
            && !value.is_null()
            && ui
                .small_button("auto")
                .on_hover_text("unset this optional parameter (None)")
                .clicked()
        {
            *value = Value::Null;
            changed = true;
        }
    });
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use spot_core::MethodKind;
    use spot_core::registry::MethodConfig;

    use crate::settings::{config_from_tree, params_tree};

    #[test]
    fn variants_are_read_from_serde_messages() {
        assert_eq!(
            variants_from_error(
                "unknown variant `\u{1}?`, expected one of `low`, `mid`, `high` at line 1"
            ),
            vec!["low", "mid", "high"]
        );
        assert_eq!(
            variants_from_error("unknown variant `x`, expected `a` or `b`"),
            vec!["a", "b"]
        );
        assert!(variants_from_error("invalid type: string, expected f64").is_empty());
    }

    #[test]
    fn every_method_schema_is_learnt_and_saturation_is_optional() {
        for kind in MethodKind::ALL {
            let tree = params_tree(&MethodConfig::default_for(kind));
            let probe = |t: &Value| config_from_tree(kind, t).map(|_| ());
            let schema = Schema::probe(&tree, &probe);
            assert_eq!(
                schema.fields.len(),
                MethodConfig::default_for(kind).keys().len(),
                "{kind}"
            );
            let sat = schema
                .fields
                .iter()
                .find(|(k, _)| k.ends_with("saturation"))
                .unwrap_or_else(|| panic!("{kind}: no saturation key"));
            assert!(sat.1.nullable, "{kind}");
            // Setting the first value an `auto` field offers must deserialise.
            for (path, info) in &schema.fields {
                if let Some(v) = &info.first_value {
                    let mut t = tree.clone();
                    *get_mut(&mut t, path).unwrap() = v.clone();
                    assert!(config_from_tree(kind, &t).is_ok(), "{kind} {path} = {v}");
                }
            }
        }
    }

    #[test]
    fn string_enums_get_their_variants() {
        // Every string leaf of every method is an enum (no free text in the core's params).
        for kind in MethodKind::ALL {
            let tree = params_tree(&MethodConfig::paper_exact(kind));
            let probe = |t: &Value| config_from_tree(kind, t).map(|_| ());
            let schema = Schema::probe(&tree, &probe);
            for (path, info) in &schema.fields {
                if let Some(Value::String(s)) = get(&tree, path) {
                    assert!(
                        info.variants.contains(s),
                        "{kind} {path}: {s} not in {:?}",
                        info.variants
                    );
                }
            }
        }
    }

    #[test]
    fn differences_name_changed_leaves() {
        let a = serde_json::json!({"a": 1, "b": {"c": true, "d": 2.5}});
        let b = serde_json::json!({"a": 1, "b": {"c": false, "d": 2.5}});
        assert_eq!(differences(&a, &b), vec!["b.c"]);
    }
}
