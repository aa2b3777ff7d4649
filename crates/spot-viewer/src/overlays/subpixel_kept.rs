//! Sub-pixel edge points that passed the filters and the robust fit (paper 1
//! eq. 25): green dots.

use egui::Color32;

use crate::overlays::prim::{MarkerShape, OverlayInput, Prim, markers};

/// Green.
pub const COLOR: Color32 = Color32::from_rgb(60, 230, 60);

/// `Trace::subpixel_kept` as dots.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    markers(
        &input.result.trace.subpixel_kept,
        MarkerShape::Dot,
        COLOR,
        2.0,
        out,
    );
}
