//! Foreground masks (Otsu binarisation of each ROI, the detector's threshold
//! mask) as a translucent tint over the set pixels, with the thresholds the
//! stage derived printed at the corner of their region.

use egui::Color32;
use spot_core::Point;

use crate::overlays::prim::{OverlayInput, Prim};

/// Translucent magenta.
pub const COLOR: Color32 = Color32::from_rgba_unmultiplied_const(255, 40, 200, 90);

/// Opaque magenta for the threshold labels.
const LABEL: Color32 = Color32::from_rgb(255, 120, 230);

/// `Trace::masks` as tinted textures and `Trace::thresholds` as labels.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    let t = &input.result.trace;
    for (index, m) in t.masks.iter().enumerate() {
        out.push(Prim::Mask {
            index,
            rect: m.rect,
            color: COLOR,
        });
    }
    // Several stages derive thresholds on the same region (Otsu, Canny low/high,
    // Sobel): one label per region, one line per threshold, so they never overlap.
    let mut by_rect: Vec<(spot_core::Rect, String)> = Vec::new();
    for r in &t.thresholds {
        let line = format!("{} {:.1}", r.name, r.value);
        match by_rect.iter_mut().find(|(rect, _)| *rect == r.rect) {
            Some((_, text)) => {
                text.push('\n');
                text.push_str(&line);
            }
            None => by_rect.push((r.rect, line)),
        }
    }
    for (rect, text) in by_rect {
        out.push(Prim::Label {
            at: Point::new(rect.x as f64 - 0.5, rect.y as f64 - 0.5),
            text,
            color: LABEL,
        });
    }
}
