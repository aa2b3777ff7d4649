//! Pixel-level edge points of the multi-direction Sobel on the ×R up-sampled
//! sub-images, mapped back to the frame by the core: small khaki squares one
//! up-sampled pixel (1/3 frame px at R = 3) wide.

use egui::Color32;

use crate::overlays::prim::{OverlayInput, Prim};

/// Khaki.
pub const COLOR: Color32 = Color32::from_rgba_unmultiplied_const(210, 210, 90, 200);

/// Side of one up-sampled pixel at paper 1's ×3, frame px.
const SIDE: f64 = 1.0 / 3.0;

/// `Trace::sobel_edges` as small squares.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    out.extend(
        input
            .result
            .trace
            .sobel_edges
            .iter()
            .filter(|p| p.is_finite())
            .map(|&at| Prim::Square {
                at,
                size: SIDE,
                color: COLOR,
            }),
    );
}
