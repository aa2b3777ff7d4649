//! NMS survivors after paper 2's 5×5 non-maximum suppression and
//! brightness-weighted merge (eqs. 3–5): magenta +.

use egui::Color32;

use crate::overlays::prim::{MarkerShape, OverlayInput, Prim, markers};

/// Magenta.
pub const COLOR: Color32 = Color32::from_rgb(255, 60, 255);

/// `Trace::nms_survivors` as plus signs.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    markers(
        &input.result.trace.nms_survivors,
        MarkerShape::Plus,
        COLOR,
        6.0,
        out,
    );
}
