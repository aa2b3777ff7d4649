//! ROIs measured in this frame (paper 1 eq. 18: the spots' box grown by Δ):
//! solid light blue, on pixel boundaries.

use egui::Color32;

use crate::overlays::prim::{OverlayInput, Prim, rects};

/// Light blue.
pub const COLOR: Color32 = Color32::from_rgb(100, 180, 255);

/// `Trace::rois_measured` as solid rectangles.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    rects(&input.result.trace.rois_measured, COLOR, 1.5, false, out);
}
