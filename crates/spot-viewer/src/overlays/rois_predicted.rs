//! ROIs predicted from previous frames (paper 1 eq. 17; the trackers' and the
//! FPGA path's predicted windows): dashed orange, on pixel boundaries.

use egui::Color32;

use crate::overlays::prim::{OverlayInput, Prim, rects};

/// Orange: every prediction (ROIs, Kalman) is orange, every measurement is not.
pub const COLOR: Color32 = Color32::from_rgb(255, 160, 40);

/// `Trace::rois_predicted` as dashed rectangles.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    rects(&input.result.trace.rois_predicted, COLOR, 1.5, true, out);
}
