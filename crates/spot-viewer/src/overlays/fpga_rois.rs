//! The 6×6 ROIs read out for paper 2's weighted quadratic surface fit: teal,
//! on pixel boundaries.

use egui::Color32;

use crate::overlays::prim::{OverlayInput, Prim, rects};

/// Teal.
pub const COLOR: Color32 = Color32::from_rgb(0, 255, 190);

/// `Trace::fpga_rois` as rectangles.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    rects(&input.result.trace.fpga_rois, COLOR, 1.5, false, out);
}
