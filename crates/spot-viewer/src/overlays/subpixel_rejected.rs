//! Sub-pixel edge points rejected by the filters or the robust fit: orange ×.

use egui::Color32;

use crate::overlays::prim::{MarkerShape, OverlayInput, Prim, markers};

/// Orange.
pub const COLOR: Color32 = Color32::from_rgb(255, 140, 0);

/// `Trace::subpixel_rejected` as crosses.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    markers(
        &input.result.trace.subpixel_rejected,
        MarkerShape::Saltire,
        COLOR,
        2.5,
        out,
    );
}
