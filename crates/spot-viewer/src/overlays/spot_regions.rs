//! Per-spot sub-image rectangles (paper 1's set S with its offsets; the
//! detector's cut-outs): thin grey outlines.

use egui::Color32;

use crate::overlays::prim::{OverlayInput, Prim, rects};

/// Light grey.
pub const COLOR: Color32 = Color32::from_rgb(190, 190, 190);

/// `Trace::spot_regions` as thin rectangles.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    rects(&input.result.trace.spot_regions, COLOR, 1.0, false, out);
}
