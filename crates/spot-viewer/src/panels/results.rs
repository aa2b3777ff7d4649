//! The right panel: the spot table above the track plot.

use crate::ViewerApp;

/// Draws the panel.
pub fn show(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::right("results").resizable(true).default_size(430.0).min_size(260.0).show(ui, |ui| {
        let both = app.settings.show_table && app.settings.show_plot;
        let table_height = if both { ui.available_height() * 0.45 } else { ui.available_height() };
        if app.settings.show_table {
            ui.allocate_ui(egui::vec2(ui.available_width(), table_height), |ui| {
                super::table::show(app, ui);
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
