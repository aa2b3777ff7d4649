//! The track plot (egui_plot) of the selected spot: x and y over the measured
//! frames (with the truth when known), and its error against the truth with the
//! ±1σ Cramér–Rao band.

use egui_plot::{Legend, Line, Plot, PlotPoints, Points};

use crate::app::ViewerApp;

/// Draws the plot.
pub fn show(app: &mut ViewerApp, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.strong("Track of the selected spot");
        ui.weak(format!("({} frame(s) measured)", app.history.len()));
    });
    let Some(identity) = app.identity else {
        ui.weak("select a spot (click it on the image or in the table); \"measure all frames\" fills the plot");
        return;
    };
    let track = app.history.track(identity);
    if track.is_empty() {
        ui.weak("no measurement of this spot yet");
        return;
    }
    let has_truth = track.iter().any(|p| p.truth_x.is_some());
    let h = ui.available_height();
    let rows = if has_truth { 3.0 } else { 2.0 };
    let height = ((h - 8.0 * rows) / rows).max(60.0);
    let link = egui::Id::unique("track-plot-x");
    let current = app.index as f64;
    let series = |f: &dyn Fn(&crate::history::TrackPoint) -> Option<f64>| -> Vec<[f64; 2]> {
        track
            .iter()
            .filter_map(|p| f(p).map(|v| [p.frame as f64, v]))
            .collect()
    };
    for (axis, label) in [(0, "x (px)"), (1, "y (px)")] {
        let measured = series(&|p| Some(if axis == 0 { p.x } else { p.y }));
        let truth = series(&|p| if axis == 0 { p.truth_x } else { p.truth_y });
        Plot::new(("track", axis))
            .height(height)
            .link_axis(link, [true, false])
            .link_cursor(link, [true, false])
            .y_axis_label(label)
            .legend(Legend::default())
            .show(ui, |plot| {
                if !truth.is_empty() {
                    plot.line(
                        Line::new("truth", PlotPoints::from(truth))
                            .color(crate::overlays::truth::COLOR),
                    );
                }
                plot.line(
                    Line::new("measured", PlotPoints::from(measured.clone()))
                        .color(crate::overlays::centroids::COLOR),
                );
                plot.points(
                    Points::new("", PlotPoints::from(measured))
                        .radius(2.0)
                        .color(crate::overlays::centroids::COLOR),
                );
                plot.vline(egui_plot::VLine::new("frame", current).color(egui::Color32::GRAY));
            });
    }
    if has_truth {
        let dx = series(&|p| p.truth_x.map(|t| p.x - t));
        let dy = series(&|p| p.truth_y.map(|t| p.y - t));
        let crlb = series(&|p| p.crlb_x.zip(p.crlb_y).map(|(a, b)| a.max(b)));
        let rms = |v: &[[f64; 2]]| {
            (v.iter().map(|p| p[1] * p[1]).sum::<f64>() / v.len().max(1) as f64).sqrt()
        };
        ui.weak(format!(
            "RMSE x {:.4} px, y {:.4} px over {} frame(s); CRLB (max of x, y) {:.4} px",
            rms(&dx),
            rms(&dy),
            dx.len(),
            crlb.iter().map(|p| p[1]).sum::<f64>() / crlb.len().max(1) as f64
        ));
        Plot::new("track-error")
            .height(height)
            .link_axis(link, [true, false])
            .link_cursor(link, [true, false])
            .y_axis_label("error (px)")
            .legend(Legend::default())
            .show(ui, |plot| {
                if !crlb.is_empty() {
                    let up: Vec<[f64; 2]> = crlb.clone();
                    let down: Vec<[f64; 2]> = crlb.iter().map(|p| [p[0], -p[1]]).collect();
                    plot.line(
                        Line::new("±1σ CRLB", PlotPoints::from(up))
                            .color(egui::Color32::GRAY)
                            .style(egui_plot::LineStyle::dashed_dense()),
                    );
                    plot.line(
                        Line::new("±1σ CRLB", PlotPoints::from(down))
                            .color(egui::Color32::GRAY)
                            .style(egui_plot::LineStyle::dashed_dense()),
                    );
                }
                plot.line(
                    Line::new("dx", PlotPoints::from(dx))
                        .color(egui::Color32::from_rgb(255, 120, 80)),
                );
                plot.line(
                    Line::new("dy", PlotPoints::from(dy))
                        .color(egui::Color32::from_rgb(80, 170, 255)),
                );
                plot.vline(egui_plot::VLine::new("frame", current).color(egui::Color32::GRAY));
            });
    }
}
