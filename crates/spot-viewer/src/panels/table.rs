//! The sortable table of the shown frame's spots (click a header to sort, a row
//! to select the spot, double-click to zoom to it), with CSV export.

use egui_extras::{Column, TableBuilder};
use spot_core::Spot;

use crate::app::TableSort;
use crate::app::ViewerApp;
use crate::engine::FrameResult;

/// The column titles; the last three only when the truth is known.
pub const COLUMNS: [&str; 12] = [
    "id", "x", "y", "radius", "peak", "flux", "σx", "σy", "flags", "dx", "dy", "CRLB x",
];

/// The value of column `c` of spot `i` (for sorting and display).
pub fn cell(r: &FrameResult, i: usize, c: usize) -> f64 {
    let s: &Spot = &r.detections.spots[i];
    let truth = r.truth_of(i);
    match c {
        0 => s.id as f64,
        1 => s.x,
        2 => s.y,
        3 => s.radius,
        4 => s.peak,
        5 => s.flux,
        6 => s.sigma_x.unwrap_or(f64::NAN),
        7 => s.sigma_y.unwrap_or(f64::NAN),
        8 => s.flags.0 as f64,
        9 => truth.map(|t| s.x - t.x).unwrap_or(f64::NAN),
        10 => truth.map(|t| s.y - t.y).unwrap_or(f64::NAN),
        11 => truth.map(|t| t.crlb_x).unwrap_or(f64::NAN),
        _ => f64::NAN,
    }
}

/// Row order for a sort (NaN last in either direction).
pub fn order(r: &FrameResult, sort: TableSort) -> Vec<usize> {
    let mut rows: Vec<usize> = (0..r.detections.spots.len()).collect();
    rows.sort_by(|&a, &b| {
        let (va, vb) = (cell(r, a, sort.column), cell(r, b, sort.column));
        match (va.is_nan(), vb.is_nan()) {
            (true, true) => a.cmp(&b),
            (true, false) => std::cmp::Ordering::Greater,
            (false, true) => std::cmp::Ordering::Less,
            _ => {
                let o = va.total_cmp(&vb).then(a.cmp(&b));
                if sort.ascending { o } else { o.reverse() }
            }
        }
    });
    rows
}

fn fmt(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "—".to_string()
    }
}

/// Draws the table.
pub fn show(app: &mut ViewerApp, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.strong("Spots");
        if ui
            .button("Export CSV…")
            .on_hover_text("this frame's spots, `spot detect` columns")
            .clicked()
        {
            app.status = match super::menu::current_csv(app) {
                Some(text) => crate::platform::save_text("spots.csv", &text),
                None => "nothing to export".to_string(),
            };
        }
    });
    let Some(r) = &app.result else {
        ui.weak("no result");
        return;
    };
    let with_truth = r.matching.is_some();
    let ncols = if with_truth { COLUMNS.len() } else { 9 };
    let rows = order(r, app.table_sort);
    let mut clicked: Option<(usize, bool)> = None;
    let mut sort = app.table_sort;
    let selected = app.selected;
    TableBuilder::new(ui)
        .id_salt("spots")
        .striped(true)
        .resizable(true)
        .sense(egui::Sense::click())
        .cell_layout(egui::Layout::right_to_left(egui::Align::Center))
        .column(Column::auto().at_least(28.0))
        .columns(Column::auto().at_least(52.0).clip(true), ncols - 1)
        .header(20.0, |mut header| {
            for (c, title) in COLUMNS.iter().take(ncols).enumerate() {
                header.col(|ui| {
                    let arrow = if sort.column == c {
                        if sort.ascending { " ^" } else { " v" }
                    } else {
                        ""
                    };
                    if ui.button(format!("{title}{arrow}")).clicked() {
                        sort = if sort.column == c {
                            TableSort {
                                column: c,
                                ascending: !sort.ascending,
                            }
                        } else {
                            TableSort {
                                column: c,
                                ascending: true,
                            }
                        };
                    }
                });
            }
        })
        .body(|body| {
            body.rows(18.0, rows.len(), |mut row| {
                let i = rows[row.index()];
                row.set_selected(selected == Some(i));
                let s = &r.detections.spots[i];
                for c in 0..ncols {
                    row.col(|ui| {
                        let text = match c {
                            0 => s.id.to_string(),
                            1 | 2 => fmt(cell(r, i, c), 3),
                            3..=5 => fmt(cell(r, i, c), 2),
                            6 | 7 | 9 | 10 | 11 => fmt(cell(r, i, c), 4),
                            8 => s.flags.to_string(),
                            _ => String::new(),
                        };
                        ui.add(
                            egui::Label::new(egui::RichText::new(text).monospace())
                                .selectable(false),
                        );
                    });
                }
                let resp = row.response();
                if resp.double_clicked() {
                    clicked = Some((i, true));
                } else if resp.clicked() {
                    clicked = Some((i, false));
                }
            });
        });
    app.table_sort = sort;
    if let Some((i, zoom)) = clicked {
        app.select(Some(i));
        if zoom {
            app.zoom_to_spot(i, 24.0);
        }
    }
}
