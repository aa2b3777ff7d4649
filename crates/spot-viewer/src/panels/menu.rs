//! The menu bar: open frames, export the spots, simulate a scene, view options.

use spot_core::sim::scenarios::NAMES;

use crate::app::ViewerApp;
use crate::export;
use crate::platform;

/// What each built-in scene is, for the Simulate menu.
pub fn scenario_hint(name: &str) -> &'static str {
    match name {
        "paper1-discs" => "paper 1 §4.1: 9 over-exposed discs (D = 12 px) per 192×192 frame",
        "paper2-snr" => "paper 2 §3.1.1: one Gaussian spot (σ = 2 px) at 20 dB SNR, 32×32",
        "paper2-flicker" => "paper 2 Fig. 9: as paper2-snr with a flickering centre grey",
        "paper2-small" => "paper 2 §3.1.2: 12 small Gaussian spots (Ø 4–7 px), 96×72",
        "led-target" => "paper 1: the moving 12-LED target on the rail, 2432×2048",
        "noise-only" => "background and sensor noise, no spot (must find nothing)",
        "saturated" => "every pixel at full scale (must find nothing)",
        "empty" => "flat background (must find nothing)",
        _ => "",
    }
}

/// Draws the menu bar.
pub fn show(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::top("menu").show(ui, |ui| {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open files…").clicked() {
                    platform::open_files(&app.inbox, ui.ctx());
                    ui.close();
                }
                if platform::NATIVE && ui.button("Open folder as sequence…").clicked() {
                    platform::open_folder(&app.inbox);
                    ui.close();
                }
                ui.separator();
                if ui.button("Export spots of this frame (CSV)…").clicked() {
                    app.status = export_current(app);
                    ui.close();
                }
                if ui
                    .button("Export spots of all measured frames (CSV)…")
                    .clicked()
                {
                    app.status = export_history(app);
                    ui.close();
                }
            });
            ui.menu_button("Simulate", |ui| {
                for name in NAMES {
                    if ui.button(name).on_hover_text(scenario_hint(name)).clicked() {
                        app.simulate(name);
                        ui.close();
                    }
                }
                ui.separator();
                if ui.button("Scene settings…").clicked() {
                    app.show_scenario_window = true;
                    ui.close();
                }
            });
            ui.menu_button("View", |ui| {
                if ui.button("Fit frame (F)").clicked() {
                    app.canvas.fit();
                    ui.close();
                }
                if let Some(i) = app.selected
                    && ui.button("Zoom to selected spot (Z)").clicked()
                {
                    app.zoom_to_spot(i, 24.0);
                    ui.close();
                }
                ui.checkbox(&mut app.settings.show_table, "Spot table");
                ui.checkbox(&mut app.settings.show_plot, "Track plot");
                ui.checkbox(&mut app.settings.display.dark, "Dark theme");
            });
            ui.menu_button("Help", |ui| {
                if ui.button("Keys and mouse…").clicked() {
                    app.show_help = true;
                    ui.close();
                }
            });
            ui.separator();
            ui.label(app.source.describe());
        });
    });
}

/// The CSV text of the shown frame's spots.
pub fn current_csv(app: &ViewerApp) -> Option<String> {
    let r = app.result.as_ref()?;
    let name = app.frame.as_ref().map(|f| f.name.as_str()).unwrap_or("");
    let mut out = export::header();
    export::push_rows(&mut out, r.index, name, &r.detections.spots);
    Some(out)
}

fn export_current(app: &ViewerApp) -> String {
    match current_csv(app) {
        Some(text) => platform::save_text("spots.csv", &text),
        None => "nothing to export".to_string(),
    }
}

fn export_history(app: &ViewerApp) -> String {
    if app.history.is_empty() {
        return "nothing to export".to_string();
    }
    let mut out = export::header();
    for (i, rec) in app.history.iter() {
        export::push_rows(&mut out, i, &rec.name, &rec.spots);
    }
    platform::save_text("spots-all-frames.csv", &out)
}
