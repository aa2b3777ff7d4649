//! Canny edge pixels (paper 1's adaptive 1.5g / g hysteresis): each edge pixel
//! filled translucent blue, exactly its [i − ½, i + ½]² square.

use egui::Color32;

use crate::overlays::prim::{OverlayInput, Prim};

/// Translucent blue.
pub const COLOR: Color32 = Color32::from_rgba_unmultiplied_const(60, 120, 255, 110);

/// `Trace::canny_edges` as whole-pixel squares.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    out.extend(
        input
            .result
            .trace
            .canny_edges
            .iter()
            .filter(|p| p.is_finite())
            .map(|&at| Prim::Square {
                at,
                size: 1.0,
                color: COLOR,
            }),
    );
}
