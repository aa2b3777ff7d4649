//! Overrides merge key by key into the current configuration, with unknown
//! keys rejected, the same way for `--set` (dotted keys), `--params` (a patch)
//! and Python (both).

use serde_json::json;
use spot_core::Error;
use spot_core::registry::MethodConfig;
use spot_core::spot::MethodKind;

fn set(key: &str, value: serde_json::Value) -> Vec<(String, serde_json::Value)> {
    vec![(key.to_string(), value)]
}

#[test]
fn a_typo_inside_an_object_override_is_rejected_by_every_method() {
    for kind in MethodKind::ALL {
        let config = MethodConfig::default_for(kind);
        let keys = config.keys();
        // The first sub-struct of the method with two keys or more (a one-key
        // object may be an enum, where a new key is a variant switch).
        let prefix = |k: &String| k.split_once('.').map(|(a, _)| a.to_string());
        let sub = keys
            .iter()
            .filter_map(prefix)
            .find(|p| {
                keys.iter()
                    .filter(|k| prefix(k).as_ref() == Some(p))
                    .count()
                    >= 2
            })
            .unwrap_or_else(|| panic!("{kind}: no nested parameter in {keys:?}"));
        let e = config
            .with_overrides(&set(&sub, json!({"treshold_sigma": 1e6})))
            .unwrap_err();
        let want = format!("{sub}.treshold_sigma");
        assert!(
            matches!(&e, Error::UnknownParameter { name, valid, .. } if *name == want && *valid == keys),
            "{kind}: {e}"
        );
        // The same typo in a parameter file.
        let e = config
            .with_patch(&json!({ sub.clone(): {"treshold_sigma": 1e6} }))
            .unwrap_err();
        assert!(
            matches!(&e, Error::UnknownParameter { name, .. } if *name == want),
            "{kind}: {e}"
        );
    }
}

#[test]
fn an_object_override_keeps_the_preset_values_it_does_not_name() {
    for kind in MethodKind::ALL {
        let preset = MethodConfig::paper_exact(kind);
        let keys = preset.keys();
        let mut subs: Vec<&str> = keys
            .iter()
            .filter_map(|k| k.split_once('.').map(|(a, _)| a))
            .collect();
        subs.dedup();
        for sub in subs {
            // `--paper-exact --set 'canny={}'`: nothing changes.
            let same = preset.with_overrides(&set(sub, json!({}))).unwrap();
            assert_eq!(same, preset, "{kind}: {sub}={{}}");
        }
    }
    // One named key changes, its siblings keep the preset's values.
    let preset = MethodConfig::paper_exact(MethodKind::Gauss);
    let tree = serde_json::to_value(&preset).unwrap();
    let sigma = &tree["params"]["detector"]["threshold"]["sigma"];
    let changed = preset
        .with_overrides(&set("detector", json!({"threshold": {"sigma": 11.5}})))
        .unwrap();
    let by_leaf = preset
        .with_overrides(&set("detector.threshold.sigma", json!(11.5)))
        .unwrap();
    assert_eq!(changed, by_leaf);
    assert_ne!(sigma, &json!(11.5));
}

#[test]
fn adaptive_canny_object_under_paper_exact_is_a_merge() {
    let preset = MethodConfig::paper_exact(MethodKind::Adaptive);
    assert!(
        preset.keys().iter().any(|k| k.starts_with("canny.")),
        "{:?}",
        preset.keys()
    );
    assert_eq!(
        preset.with_overrides(&set("canny", json!({}))).unwrap(),
        preset
    );
    let e = preset
        .with_overrides(&set("canny", json!({"hihg": 1})))
        .unwrap_err();
    assert!(e.to_string().contains("canny.hihg"), "{e}");
}
