//! Floating windows: the simulator's scene settings (the core's `ScenarioParams`
//! through the same generic editor as the method parameters) and the key help.

use serde_json::Value;
use spot_core::sim::scenarios::{NAMES, ScenarioParams};

use crate::app::ViewerApp;
use crate::app::scenario_schema;
use crate::param_tree;

/// Draws the open windows.
pub fn show(app: &mut ViewerApp, ctx: &egui::Context) {
    let mut open = app.show_scenario_window;
    if open {
        let schema = scenario_schema(app);
        egui::Window::new("Scene settings")
            .open(&mut open)
            .default_width(340.0)
            .show(ctx, |ui| {
                let mut name = app.settings.scenario.clone();
                egui::ComboBox::from_id_salt("scenario")
                    .selected_text(name.as_str())
                    .show_ui(ui, |ui| {
                        for n in NAMES {
                            ui.selectable_value(&mut name, n.to_string(), n)
                                .on_hover_text(super::menu::scenario_hint(n));
                        }
                    })
                    .response
                    .accessible_name("scenario");
                ui.weak(super::menu::scenario_hint(&name));
                app.settings.scenario = name.clone();
                let defaults =
                    serde_json::to_value(ScenarioParams::default()).unwrap_or(Value::Null);
                let mut tree =
                    serde_json::to_value(&app.settings.scenario_params).unwrap_or(Value::Null);
                egui::ScrollArea::vertical()
                    .max_height(360.0)
                    .show(ui, |ui| {
                        if param_tree::edit(ui, "scenario", &mut tree, &defaults, &schema)
                            && let Ok(p) = serde_json::from_value::<ScenarioParams>(tree)
                        {
                            app.settings.scenario_params = p;
                        }
                    });
                if let Err(e) = app.settings.scenario_params.validate() {
                    ui.colored_label(ui.visuals().error_fg_color, e.to_string());
                }
                ui.horizontal(|ui| {
                    if ui.button("Simulate").clicked() {
                        app.simulate(&name);
                    }
                    if ui.button("Defaults").clicked() {
                        app.settings.scenario_params = ScenarioParams::default();
                    }
                });
            });
    }
    app.show_scenario_window = open;

    let mut help = app.show_help;
    egui::Window::new("Keys and mouse").open(&mut help).show(ctx, |ui| {
        egui::Grid::new("keys").num_columns(2).show(ui, |ui| {
            for (k, what) in [
                ("← / →", "previous / next frame"),
                ("Home / End", "first / last frame"),
                ("Space", "play / pause"),
                ("wheel, pinch", "zoom about the cursor"),
                ("drag", "pan"),
                ("double-click", "fit the frame"),
                ("F", "fit the frame"),
                ("+ / −", "zoom in / out ×2"),
                ("click a spot", "select it (table, plot)"),
                ("Z", "zoom to the selected spot"),
                ("drop files", "open them (frames, and truth.csv)"),
            ] {
                ui.monospace(k);
                ui.label(what);
                ui.end_row();
            }
        });
        ui.separator();
        ui.label("Coordinates: pixel centres at integers; pixel (i, j) covers [i−½, i+½]×[j−½, j+½].");
        ui.label("Error vectors and 1σ ellipses are drawn magnified (see Overlays).");
    });
    app.show_help = help;
}
