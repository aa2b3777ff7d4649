//! Fitted circles (cyan) and ellipses (violet), at their fitted size.

use egui::Color32;

use crate::overlays::prim::{OverlayInput, Prim};

/// Cyan (circles).
pub const COLOR: Color32 = Color32::from_rgb(0, 210, 255);

/// Violet (ellipses).
pub const ELLIPSE_COLOR: Color32 = Color32::from_rgb(190, 120, 255);

/// `Trace::circles` and `Trace::ellipses`.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    let t = &input.result.trace;
    for c in t
        .circles
        .iter()
        .filter(|c| c.center.is_finite() && c.radius.is_finite())
    {
        out.push(Prim::Circle {
            center: c.center,
            radius: c.radius,
            color: COLOR,
            width: 1.5,
        });
    }
    for e in t
        .ellipses
        .iter()
        .filter(|e| e.center.is_finite() && e.semi_major.is_finite() && e.semi_minor.is_finite())
    {
        out.push(Prim::Ellipse {
            center: e.center,
            semi_major: e.semi_major,
            semi_minor: e.semi_minor,
            angle: if e.angle.is_finite() { e.angle } else { 0.0 },
            color: ELLIPSE_COLOR,
            width: 1.5,
        });
    }
}
