//! The left panel: method choice, live parameters (bound to the core's `Params`
//! through their serde tree), overlay toggles with colour swatches and counts,
//! contrast and display options, and the trace's notes.

use spot_core::MethodKind;
use spot_core::registry::MethodConfig;

use crate::app::ViewerApp;
use crate::app::method_schema;
use crate::overlays::OverlayKind;
use crate::param_tree;
use crate::settings::{ContrastMode, params_tree};

/// Draws the panel.
pub fn show(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::left("controls")
        .resizable(true)
        .default_size(300.0)
        .min_size(220.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical()
                .auto_shrink([false, false])
                .show(ui, |ui| {
                    method_section(app, ui);
                    ui.separator();
                    overlay_section(app, ui);
                    ui.separator();
                    display_section(app, ui);
                    notes_section(app, ui);
                });
        });
}

fn method_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    ui.heading("Method");
    let current = app.settings.method_kind();
    let mut chosen = current;
    egui::ComboBox::from_id_salt("method")
        .selected_text(current.name())
        .width(180.0)
        .show_ui(ui, |ui| {
            for kind in MethodKind::ALL {
                ui.selectable_value(&mut chosen, kind, kind.name())
                    .on_hover_text(kind.description());
            }
        })
        .response
        .accessible_name("method");
    ui.label(egui::RichText::new(current.description()).small().weak());
    if chosen != current {
        app.set_method(chosen);
    }

    let defaults = params_tree(&MethodConfig::default_for(current));
    let paper = params_tree(&MethodConfig::paper_exact(current));
    ui.horizontal(|ui| {
        if ui
            .button("Defaults")
            .on_hover_text("the corrected defaults (NOTES.md)")
            .clicked()
        {
            app.reset_params();
        }
        if ui
            .button("Paper preset")
            .on_hover_text("the paper as printed (Params::paper_exact)")
            .clicked()
        {
            app.paper_preset();
        }
        let tag = if app.tree == defaults {
            "= defaults"
        } else if app.tree == paper {
            "= paper preset"
        } else {
            "custom"
        };
        ui.weak(tag);
    });

    let schema = method_schema(app);
    egui::CollapsingHeader::new("Parameters")
        .default_open(true)
        .show(ui, |ui| {
            let mut tree = app.tree.clone();
            if param_tree::edit(ui, current.name(), &mut tree, &defaults, &schema) {
                app.tree = tree;
                app.params_changed();
            }
        });
    if let Some(e) = &app.param_error {
        ui.colored_label(ui.visuals().error_fg_color, format!("not applied: {e}"));
    }
    if let Some(r) = &app.result {
        let spots = r.detections.spots.len();
        let mut line = format!("{spots} spot(s) in {:.2} ms", r.elapsed_ms);
        if let Some(m) = &r.matching {
            line.push_str(&format!(
                " · truth {} · matched {} · missed {} · false {}",
                r.truth.len(),
                m.matched(),
                m.missed.len(),
                m.spurious.len()
            ));
        }
        ui.label(line);
        if let Some(e) = &r.error {
            ui.colored_label(ui.visuals().error_fg_color, e);
        }
    }
}

fn overlay_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    ui.heading("Overlays");
    ui.horizontal(|ui| {
        if ui.small_button("all").clicked() {
            for k in OverlayKind::ALL {
                app.settings.set_overlay(k, true);
            }
        }
        if ui.small_button("none").clicked() {
            for k in OverlayKind::ALL {
                app.settings.set_overlay(k, false);
            }
        }
        if ui.small_button("defaults").clicked() {
            app.settings.overlays.clear();
        }
    });
    // Listed in a reading order (areas, edges, fits, centres, FPGA, truth), not drawing order.
    const ORDER: [OverlayKind; 15] = [
        OverlayKind::RoisPredicted,
        OverlayKind::RoisMeasured,
        OverlayKind::SpotRegions,
        OverlayKind::ThresholdMask,
        OverlayKind::CannyEdges,
        OverlayKind::SobelEdges,
        OverlayKind::SubpixelKept,
        OverlayKind::SubpixelRejected,
        OverlayKind::Fits,
        OverlayKind::Centroids,
        OverlayKind::FpgaCandidates,
        OverlayKind::NmsSurvivors,
        OverlayKind::FpgaRois,
        OverlayKind::KalmanPredictions,
        OverlayKind::Truth,
    ];
    for kind in ORDER {
        let count = app.result.as_ref().map(|r| kind.count(r)).unwrap_or(0);
        ui.horizontal(|ui| {
            let (rect, _) = ui.allocate_exact_size(egui::vec2(12.0, 12.0), egui::Sense::hover());
            ui.painter()
                .rect_filled(rect, 2.0, kind.color().to_opaque());
            let mut on = app.settings.overlay_on(kind);
            let text = egui::RichText::new(format!("{} ({count})", kind.label()));
            let text = if count == 0 { text.weak() } else { text };
            if ui.checkbox(&mut on, text).changed() {
                app.settings.set_overlay(kind, on);
            }
        });
    }
    ui.horizontal(|ui| {
        ui.label("error / 1σ magnification ×");
        ui.add(
            egui::DragValue::new(&mut app.settings.display.magnification)
                .range(1.0..=10_000.0)
                .speed(1.0),
        )
        .accessible_name("magnification");
    });
}

fn display_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    ui.heading("Display");
    let d = &mut app.settings.display;
    ui.horizontal(|ui| {
        ui.label("contrast");
        egui::ComboBox::from_id_salt("contrast")
            .selected_text(match d.contrast {
                ContrastMode::Auto => "auto (percentiles)",
                ContrastMode::MinMax => "min … max",
                ContrastMode::Full => "full range",
                ContrastMode::Manual => "manual",
            })
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut d.contrast, ContrastMode::Auto, "auto (percentiles)");
                ui.selectable_value(&mut d.contrast, ContrastMode::MinMax, "min … max");
                ui.selectable_value(&mut d.contrast, ContrastMode::Full, "full range");
                ui.selectable_value(&mut d.contrast, ContrastMode::Manual, "manual");
            })
            .response
            .accessible_name("contrast");
    });
    let storage_max = app
        .frame
        .as_ref()
        .map(|f| f.frame.view().storage_max())
        .unwrap_or(255);
    match d.contrast {
        ContrastMode::Auto => {
            ui.horizontal(|ui| {
                ui.label("black %");
                ui.add(
                    egui::DragValue::new(&mut d.auto_low_percent)
                        .range(0.0..=50.0)
                        .speed(0.05),
                )
                .accessible_name("black %");
                ui.label("white %");
                ui.add(
                    egui::DragValue::new(&mut d.auto_high_percent)
                        .range(0.0..=50.0)
                        .speed(0.05),
                )
                .accessible_name("white %");
            });
        }
        ContrastMode::Manual => {
            ui.horizontal(|ui| {
                ui.label("black");
                ui.add(egui::DragValue::new(&mut d.manual_lo).range(0..=storage_max))
                    .accessible_name("black level");
                ui.label("white");
                ui.add(egui::DragValue::new(&mut d.manual_hi).range(0..=storage_max))
                    .accessible_name("white level");
            });
        }
        _ => {}
    }
    ui.horizontal(|ui| {
        ui.label("gamma");
        ui.add(
            egui::DragValue::new(&mut d.gamma)
                .range(0.1..=5.0)
                .speed(0.01),
        )
        .accessible_name("gamma");
    });
    ui.checkbox(&mut d.pixel_grid, "pixel grid (when zoomed in)");
    ui.checkbox(&mut d.pixel_values, "grey values in pixels (zoomed in far)");
    if let (Some(f), Some(_)) = (&app.frame, app.canvas.view()) {
        let fr = f.frame.clone();
        let generation = app.frame_generation;
        let stats = app.canvas.histogram(&fr, generation);
        let s = stats.stretch(&app.settings.display);
        ui.weak(format!(
            "{}-bit storage, grey {} … {}; shown {} … {}",
            fr.view().storage_bits(),
            stats.min,
            stats.max,
            s.lo,
            s.hi
        ));
    }
}

fn notes_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let Some(r) = &app.result else { return };
    if r.trace.notes.is_empty() && r.trace.thresholds.is_empty() {
        return;
    }
    ui.separator();
    egui::CollapsingHeader::new(format!(
        "Trace notes ({})",
        r.trace.notes.len() + r.trace.thresholds.len()
    ))
    .show(ui, |ui| {
        for t in r.trace.thresholds.iter().take(200) {
            ui.label(format!("{} = {:.2} on {}", t.name, t.value, t.rect));
        }
        for n in r.trace.notes.iter().take(200) {
            ui.label(n);
        }
    });
}
