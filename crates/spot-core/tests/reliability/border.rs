//! The frame-border and ROI contract of `Locator` (see its documentation),
//! method by method.

use spot_core::registry::{self, MethodConfig};
use spot_core::spot::MethodKind;
use spot_core::{Detections, Error, Flags, Frame, Rect};

use crate::frames::blob_frame;

fn locate(kind: MethodKind, frame: &Frame) -> Detections {
    let mut loc = registry::build(&MethodConfig::default_for(kind)).unwrap();
    loc.locate(frame.view(), None).unwrap()
}

fn inside(d: &Detections, area: Rect) -> bool {
    d.spots
        .iter()
        .all(|s| s.x.is_finite() && s.y.is_finite() && area.contains_point(s.x, s.y))
}

#[test]
fn a_spot_centred_outside_the_frame_is_not_reported() {
    let (w, h) = (64, 48);
    // Two spots centred just outside (left, bottom-right), one inside as a control.
    let outside = [(-1.2, 20.0), (w as f64 + 0.8, h as f64 + 0.6), (-1.0, -1.0)];
    for sixteen in [false, true] {
        for &o in &outside {
            let frame = blob_frame(w, h, &[o, (36.0, 22.0)], 2.5, sixteen);
            for kind in MethodKind::ALL {
                let d = locate(kind, &frame);
                assert!(
                    inside(&d, Rect::full(w, h)),
                    "{kind} (16-bit {sixteen}) reported a spot outside the {w}x{h} frame for a blob at {o:?}: {:?}",
                    d.spots
                );
                assert!(
                    d.spots
                        .iter()
                        .any(|s| (s.x - 36.0).abs() < 1.0 && (s.y - 22.0).abs() < 1.0),
                    "{kind}: the spot inside was lost: {:?}",
                    d.spots
                );
            }
        }
    }
}

#[test]
fn a_spot_cut_by_the_frame_edge_is_reported_and_flagged_border() {
    let (w, h) = (64, 48);
    for sixteen in [false, true] {
        let frame = blob_frame(w, h, &[(1.5, 24.0), (36.0, 22.0)], 2.5, sixteen);
        for kind in MethodKind::ALL {
            let d = locate(kind, &frame);
            let edge = d
                .spots
                .iter()
                .find(|s| (s.x - 1.5).abs() < 1.5 && (s.y - 24.0).abs() < 1.5)
                .unwrap_or_else(|| panic!("{kind}: the spot at the edge was lost: {:?}", d.spots));
            assert!(edge.flags.contains(Flags::BORDER), "{kind}: {edge:?}");
            let inner = d
                .spots
                .iter()
                .find(|s| (s.x - 36.0).abs() < 1.0)
                .unwrap_or_else(|| panic!("{kind}: {:?}", d.spots));
            assert!(!inner.flags.contains(Flags::BORDER), "{kind}: {inner:?}");
        }
    }
}

#[test]
fn an_roi_crossing_the_frame_edge_is_clipped() {
    let (w, h) = (64, 48);
    let frame = blob_frame(w, h, &[(50.0, 30.0), (12.0, 10.0)], 2.5, false);
    let crossing = Rect::new(32, 16, 200, 100);
    let clipped = Rect::new(32, 16, w - 32, h - 16);
    for kind in MethodKind::ALL {
        let mut loc = registry::build(&MethodConfig::default_for(kind)).unwrap();
        let a = loc
            .locate_in(frame.view(), crossing, None)
            .unwrap_or_else(|e| panic!("{kind}: {e}"));
        let b = loc.locate_in(frame.view(), clipped, None).unwrap();
        assert_eq!(a, b, "{kind}: an ROI crossing the edge is its clipped part");
        assert_eq!(a.roi, Some(clipped), "{kind}");
        assert_eq!((a.width, a.height), (w, h), "{kind}");
        assert_eq!(a.spots.len(), 1, "{kind}: {:?}", a.spots);
        assert!(inside(&a, clipped), "{kind}: {:?}", a.spots);
    }
}

#[test]
fn an_roi_without_a_pixel_in_the_frame_is_an_error() {
    let (w, h) = (64, 48);
    let frame = blob_frame(w, h, &[(50.0, 30.0)], 2.5, false);
    for kind in MethodKind::ALL {
        let mut loc = registry::build(&MethodConfig::default_for(kind)).unwrap();
        for roi in [
            Rect::new(64, 0, 10, 10),
            Rect::new(0, 48, 5, 5),
            Rect::new(10, 10, 0, 5),
        ] {
            let e = loc.locate_in(frame.view(), roi, None).unwrap_err();
            assert!(
                matches!(e, Error::RectOutOfBounds { rect, .. } if rect == roi),
                "{kind} {roi}: {e}"
            );
            assert!(e.to_string().contains(&roi.to_string()), "{kind}: {e}");
        }
    }
}

#[test]
fn locate_in_reports_only_spots_centred_in_the_roi() {
    let (w, h) = (80, 48);
    // The second spot is centred 1 px left of the ROI: its tail is inside.
    let frame = blob_frame(w, h, &[(50.0, 24.0), (29.0, 24.0)], 2.5, false);
    let roi = Rect::new(30, 8, 40, 32);
    for kind in MethodKind::ALL {
        let mut loc = registry::build(&MethodConfig::default_for(kind)).unwrap();
        let d = loc.locate_in(frame.view(), roi, None).unwrap();
        assert!(inside(&d, roi), "{kind}: {:?}", d.spots);
        assert!(
            d.spots.iter().any(|s| (s.x - 50.0).abs() < 1.0),
            "{kind}: {:?}",
            d.spots
        );
    }
}
