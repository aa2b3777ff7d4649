//! Foreground masks (Otsu binarisation of each ROI, the detector's threshold
//! mask) as a translucent tint over the set pixels, with the thresholds the
//! stage derived printed at the corner of their region.

use egui::Color32;
use spot_core::Point;

use super::{OverlayInput, Prim};

/// Translucent magenta.
pub const COLOR: Color32 = Color32::from_rgba_unmultiplied_const(255, 40, 200, 90);

/// Opaque magenta for the threshold labels.
const LABEL: Color32 = Color32::from_rgb(255, 120, 230);

/// `Trace::masks` as tinted textures and `Trace::thresholds` as labels.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    let t = &input.result.trace;
    for (index, m) in t.masks.iter().enumerate() {
        out.push(Prim::Mask { index, rect: m.rect, color: COLOR });
    }
    for r in &t.thresholds {
        out.push(Prim::Label {
            at: Point::new(r.rect.x as f64 - 0.5, r.rect.y as f64 - 0.5),
            text: format!("{} {:.1}", r.name, r.value),
            color: LABEL,
        });
    }
}
