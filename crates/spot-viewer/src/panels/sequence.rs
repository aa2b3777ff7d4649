//! The bottom panel: step through the sequence (buttons, slider, keys), play at a
//! chosen frame rate with tracking, measure every frame for the plot, and the
//! status line (cursor position and grey value, zoom, timings).

use crate::app::ViewerApp;

/// Draws the panel.
pub fn show(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::bottom("sequence").show(ui, |ui| {
        ui.add_space(2.0);
        controls(app, ui);
        ui.separator();
        status(app, ui);
        ui.add_space(2.0);
    });
}

fn controls(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let n = app.source.len();
    ui.horizontal(|ui| {
        ui.add_enabled_ui(n > 0, |ui| {
            if ui.button("|<").on_hover_text("first frame (Home)").clicked() {
                app.playing = false;
                app.go_to(0);
            }
            if ui.button("<").on_hover_text("previous frame (←)").clicked() {
                app.playing = false;
                app.step(-1);
            }
            let play = if app.playing { "pause" } else { "play" };
            if ui.button(play).on_hover_text("play / pause (space)").clicked() {
                app.toggle_play(ui.ctx());
            }
            if ui.button(">").on_hover_text("next frame (→)").clicked() {
                app.playing = false;
                app.step(1);
            }
            if ui.button(">|").on_hover_text("last frame (End)").clicked() {
                app.playing = false;
                app.go_to(n.saturating_sub(1));
            }
            let mut i = app.index;
            let slider = egui::Slider::new(&mut i, 0..=n.saturating_sub(1)).text(format!("/ {}", n.saturating_sub(1)));
            if ui.add(slider).accessible_name("frame").changed() && i != app.index {
                app.playing = false;
                app.go_to(i);
            }
            ui.label("fps");
            ui.add(egui::DragValue::new(&mut app.settings.fps).range(0.1..=500.0).speed(0.5)).accessible_name("fps");
            let mut tracking = app.settings.tracking;
            let hint = "the core's tracker: stepping forward or playing continues the tracks (predicted ROIs, \
                        stable ids, re-acquisition); any other jump starts a new sequence there";
            if ui.checkbox(&mut tracking, "tracking").on_hover_text(hint).changed() {
                app.settings.tracking = tracking;
                if let Some(e) = &mut app.engine {
                    e.reset_tracking();
                }
            }
            match &app.sweep {
                Some((next, _)) => {
                    ui.add(egui::ProgressBar::new(*next as f32 / n.max(1) as f32).desired_width(120.0).text(format!("{next}/{n}")));
                    if ui.button("stop").clicked() {
                        app.sweep = None;
                    }
                }
                None => {
                    if ui.button("measure all frames").on_hover_text("run the method on every frame for the plot and the export").clicked() {
                        app.run_all();
                    }
                }
            }
        });
    });
}

fn status(app: &mut ViewerApp, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        match app.canvas.hover {
            Some(h) => {
                let value = h
                    .value
                    .map(|v| v.to_string())
                    .unwrap_or_else(|| "—".to_string());
                ui.monospace(format!(
                    "x {:9.3}  y {:9.3}  pixel ({}, {}) = {value}",
                    h.at.x, h.at.y, h.pixel.0, h.pixel.1
                ));
            }
            None => {
                ui.monospace("x —  y —");
            }
        }
        ui.separator();
        if let Some(v) = app.canvas.view() {
            ui.monospace(format!("zoom {:.2}×", v.zoom));
        }
        if let Some(f) = &app.frame {
            ui.separator();
            ui.monospace(format!(
                "{} {}×{} {}-bit",
                f.name,
                f.frame.width(),
                f.frame.height(),
                f.frame.view().storage_bits()
            ));
        }
        if let Some(r) = &app.result {
            ui.separator();
            ui.monospace(format!("detect {:.2} ms", r.elapsed_ms));
        }
        ui.separator();
        ui.monospace(format!("ui {:.2} ms", app.summary().ui_ms));
        if !app.status.is_empty() {
            ui.separator();
            ui.label(app.status.clone());
        }
    });
}
