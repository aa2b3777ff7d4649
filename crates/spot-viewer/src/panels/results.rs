//! The right panel: the spot table above the track plot.

use crate::app::ViewerApp;

/// Draws the panel.
pub fn show(app: &mut ViewerApp, ui: &mut egui::Ui) {
    // At most half the window: the image stays the main thing on screen, and a
    // wide table scrolls sideways instead of pushing the canvas out.
    let max = (ui.available_width() * 0.5).max(280.0);
    egui::Panel::right("results")
        .resizable(true)
        .default_size(430.0)
        .size_range(260.0..=max)
        .show(ui, |ui| {
            let both = app.settings.show_table && app.settings.show_plot;
            let table_height = if both {
                ui.available_height() * 0.45
            } else {
                ui.available_height()
            };
            if app.settings.show_table {
                ui.allocate_ui(egui::vec2(ui.available_width(), table_height), |ui| {
                    egui::ScrollArea::horizontal()
                        .id_salt("table-h")
                        .show(ui, |ui| {
                            super::table::show(app, ui);
                        });
                });
            }
            if both {
                ui.separator();
            }
            if app.settings.show_plot {
                super::plot::show(app, ui);
            }
        });
}
