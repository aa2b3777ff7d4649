//! Ground truth of simulated frames: a yellow diamond on each true centre, and
//! for each matched detection the error vector (detection − truth) drawn from
//! the truth, magnified by the display's magnification. Missed truth spots are
//! drawn as a red diamond; spurious detections get a red ring.

use egui::Color32;
use spot_core::Point;

use crate::overlays::prim::{MarkerShape, OverlayInput, Prim};

/// Yellow.
pub const COLOR: Color32 = Color32::from_rgb(255, 230, 0);

/// Red, for misses and false detections.
const MISS: Color32 = Color32::from_rgb(255, 40, 40);

/// Truth markers, magnified error vectors, misses and spurious detections.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    let r = input.result;
    let Some(matching) = &r.matching else { return };
    let m = input.magnification;
    for &(ti, si) in &matching.pairs {
        let (Some(t), Some(s)) = (r.truth.get(ti), r.detections.spots.get(si)) else {
            continue;
        };
        let from = Point::new(t.x, t.y);
        let to = Point::new(t.x + m * (s.x - t.x), t.y + m * (s.y - t.y));
        out.push(Prim::Marker {
            at: from,
            shape: MarkerShape::Diamond,
            color: COLOR,
            size: 5.0,
        });
        if to.is_finite() {
            out.push(Prim::Segment {
                from,
                to,
                color: COLOR,
                width: 2.0,
            });
            out.push(Prim::Marker {
                at: to,
                shape: MarkerShape::Dot,
                color: COLOR,
                size: 2.0,
            });
        }
    }
    for &ti in &matching.missed {
        if let Some(t) = r.truth.get(ti) {
            out.push(Prim::Marker {
                at: Point::new(t.x, t.y),
                shape: MarkerShape::Diamond,
                color: MISS,
                size: 7.0,
            });
        }
    }
    for &si in &matching.spurious {
        if let Some(s) = r.detections.spots.get(si) {
            out.push(Prim::Circle {
                center: s.center(),
                radius: if s.radius.is_finite() {
                    s.radius.clamp(2.0, 50.0)
                } else {
                    2.0
                },
                color: MISS,
                width: 2.0,
            });
        }
    }
}
