//! FPGA 3×3 candidate windows (paper 2 eqs. 1–2: every pixel of the window ≥ T):
//! a thin pale-yellow outline of the 3×3 pixels around each window centre.

use egui::Color32;
use spot_core::Rect;

use crate::overlays::prim::{OverlayInput, Prim};

/// Pale yellow.
pub const COLOR: Color32 = Color32::from_rgb(255, 255, 140);

/// `Trace::fpga_candidates` as 3×3 windows.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    for p in input
        .result
        .trace
        .fpga_candidates
        .iter()
        .filter(|p| p.is_finite())
    {
        let (cx, cy) = p.nearest_pixel();
        if cx >= 1 && cy >= 1 {
            let rect = Rect::new(cx as usize - 1, cy as usize - 1, 3, 3);
            out.push(Prim::Rect {
                rect,
                color: COLOR,
                width: 1.0,
                dashed: false,
            });
        }
    }
}
