//! The detections: a red crosshair on each centre (a gap in the middle keeps the
//! centre pixel visible) and, where the method estimates it, the 1σ
//! uncertainty ellipse (σx, σy) magnified by the display's magnification —
//! hundredths of a pixel would be invisible at true scale. The selected spot is
//! drawn larger.

use egui::Color32;

use crate::overlays::prim::{MarkerShape, OverlayInput, Prim};

/// Red.
pub const COLOR: Color32 = Color32::from_rgb(255, 50, 50);

/// Crosshairs and magnified 1σ ellipses of `Detections::spots`.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    let m = input.magnification;
    for (i, s) in input.result.detections.spots.iter().enumerate() {
        let at = s.center();
        if !at.is_finite() {
            continue;
        }
        let size = if input.selected == Some(i) { 14.0 } else { 9.0 };
        out.push(Prim::Marker {
            at,
            shape: MarkerShape::Crosshair,
            color: COLOR,
            size,
        });
        if let (Some(sx), Some(sy)) = (s.sigma_x, s.sigma_y)
            && sx.is_finite()
            && sy.is_finite()
        {
            out.push(Prim::Ellipse {
                center: at,
                semi_major: sx * m,
                semi_minor: sy * m,
                angle: 0.0,
                color: COLOR,
                width: 1.0,
            });
        }
    }
}
