//! What the viewer remembers between runs (eframe storage, serialised with serde):
//! the method, every method's parameters, the overlay toggles, display options
//! and the simulator's choices.
//!
//! Parameters are stored as the JSON tree of the core's `Params` (the same format
//! `spot params` prints), one tree per method, so switching methods keeps what
//! was tuned for each. A stored tree that no longer deserialises (the core's
//! parameters changed between versions) is dropped for that method's defaults
//! rather than failing the start.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use spot_core::MethodKind;
use spot_core::registry::MethodConfig;
use spot_core::sim::scenarios::ScenarioParams;

use crate::overlays::OverlayKind;

/// The key under which the settings are stored (eframe storage: a file on
/// native, `localStorage` on the web).
pub const STORAGE_KEY: &str = "spot-viewer-settings";

/// How grey values map to screen brightness.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ContrastMode {
    /// Percentile stretch recomputed for every frame (`low`/`high` percent of the pixels clip).
    #[default]
    Auto,
    /// The frame's minimum to maximum.
    MinMax,
    /// The whole storage range (0 … 255 or 0 … 65535).
    Full,
    /// The fixed grey levels `manual_lo … manual_hi`.
    Manual,
}

/// Display and contrast options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Display {
    /// Contrast mode.
    pub contrast: ContrastMode,
    /// Auto mode: percentage of pixels shown black.
    pub auto_low_percent: f64,
    /// Auto mode: percentage of pixels shown white (default 0.01 %: a few small
    /// bright spots on a large frame still reach white, the noise stays dark).
    pub auto_high_percent: f64,
    /// Manual mode: grey level shown black.
    pub manual_lo: u32,
    /// Manual mode: grey level shown white.
    pub manual_hi: u32,
    /// Gamma of the display curve (1 = linear).
    pub gamma: f64,
    /// Draw the pixel grid when zoomed in far enough.
    pub pixel_grid: bool,
    /// Print the grey value inside each pixel when zoomed in very far.
    pub pixel_values: bool,
    /// Magnification of error vectors and 1σ ellipses (they are hundredths of a pixel).
    pub magnification: f64,
    /// Dark theme (otherwise light).
    pub dark: bool,
}

impl Default for Display {
    fn default() -> Self {
        Display {
            contrast: ContrastMode::Auto,
            auto_low_percent: 0.5,
            auto_high_percent: 0.01,
            manual_lo: 0,
            manual_hi: 255,
            gamma: 1.0,
            pixel_grid: true,
            pixel_values: true,
            magnification: 100.0,
            dark: true,
        }
    }
}

/// Everything that persists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// The chosen method's name (`MethodKind::name`).
    pub method: String,
    /// Each method's parameter tree (the `params` of `MethodConfig`'s JSON form).
    pub params: BTreeMap<String, serde_json::Value>,
    /// Overlay toggles by overlay name.
    pub overlays: BTreeMap<String, bool>,
    /// Display options.
    pub display: Display,
    /// Playback rate, frames per second.
    pub fps: f64,
    /// Track across frames while playing (and stepping forward).
    pub tracking: bool,
    /// The simulator scenario last chosen.
    pub scenario: String,
    /// The simulator's parameters.
    pub scenario_params: ScenarioParams,
    /// Show the track plot.
    pub show_plot: bool,
    /// Show the spot table.
    pub show_table: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            method: MethodKind::Auto.name().to_string(),
            params: BTreeMap::new(),
            overlays: BTreeMap::new(),
            display: Display::default(),
            fps: 10.0,
            tracking: true,
            scenario: "paper1-discs".to_string(),
            scenario_params: ScenarioParams::default(),
            show_plot: true,
            show_table: true,
        }
    }
}

impl Settings {
    /// The chosen method (auto when the stored name is unknown).
    pub fn method_kind(&self) -> MethodKind {
        self.method.parse().unwrap_or(MethodKind::Auto)
    }

    /// The parameter tree of `kind`: the stored one, else the defaults.
    pub fn params_of(&self, kind: MethodKind) -> serde_json::Value {
        self.params
            .get(kind.name())
            .cloned()
            .filter(|tree| config_from_tree(kind, tree).is_ok())
            .unwrap_or_else(|| params_tree(&MethodConfig::default_for(kind)))
    }

    /// Whether an overlay is on (its default when never toggled).
    pub fn overlay_on(&self, kind: OverlayKind) -> bool {
        self.overlays
            .get(kind.key())
            .copied()
            .unwrap_or(kind.default_on())
    }

    /// Turns an overlay on or off.
    pub fn set_overlay(&mut self, kind: OverlayKind, on: bool) {
        self.overlays.insert(kind.key().to_string(), on);
    }
}

/// The `params` subtree of a configuration's JSON form.
pub fn params_tree(config: &MethodConfig) -> serde_json::Value {
    match serde_json::to_value(config) {
        Ok(serde_json::Value::Object(mut m)) => {
            m.remove("params").unwrap_or(serde_json::Value::Null)
        }
        _ => serde_json::Value::Null,
    }
}

/// The configuration of `kind` with parameters `tree`; the error is serde's
/// message (a wrong type, an unknown variant), validation is separate.
pub fn config_from_tree(
    kind: MethodKind,
    tree: &serde_json::Value,
) -> Result<MethodConfig, String> {
    let whole = serde_json::json!({ "method": kind.name(), "params": tree });
    serde_json::from_value(whole).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_tree_round_trips_for_every_method() {
        for kind in MethodKind::ALL {
            for c in [
                MethodConfig::default_for(kind),
                MethodConfig::paper_exact(kind),
            ] {
                let tree = params_tree(&c);
                assert!(tree.is_object(), "{kind}");
                assert_eq!(config_from_tree(kind, &tree).unwrap(), c, "{kind}");
            }
        }
    }

    #[test]
    fn a_stale_stored_tree_falls_back_to_defaults() {
        let mut s = Settings::default();
        s.params.insert(
            "gauss".into(),
            serde_json::json!({"max_iterations": "many"}),
        );
        let tree = s.params_of(MethodKind::Gauss);
        assert_eq!(
            tree,
            params_tree(&MethodConfig::default_for(MethodKind::Gauss))
        );
    }

    #[test]
    fn settings_round_trip_through_json() {
        let mut s = Settings::default();
        s.set_overlay(OverlayKind::CannyEdges, false);
        s.display.magnification = 250.0;
        let text = serde_json::to_string(&s).unwrap();
        let back: Settings = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        assert!(!back.overlay_on(OverlayKind::CannyEdges));
    }
}
