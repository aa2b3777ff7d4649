use super::*;
use crate::adaptive::pipeline::{AdaptiveParams, AdaptivePipeline};
use crate::baselines::locators::{CentroidLocator, CentroidParams, GaussLocator, GaussParams};
use crate::fpga::params::FpgaParams;
use crate::fpga::reference::FpgaReference;
use crate::image::Image;
use proptest::prelude::*;

/// An 8-bit frame with over-exposed discs (radius 5, tanh edge) on background 10.
fn frame(w: usize, h: usize, centres: &[(f64, f64)]) -> Image<u8> {
    Image::from_fn(w, h, |x, y| {
        let mut v = 10.0;
        for &(cx, cy) in centres {
            let r = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
            v += 400.0 * 0.5 * (1.0 + ((5.0 - r) / 0.8).tanh());
        }
        v.min(255.0) as u8
    })
}

/// A rigid 3×2 target of discs 30 px apart, top-left disc at `(x, y)`.
fn target(x: f64, y: f64) -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    for r in 0..2 {
        for c in 0..3 {
            v.push((x + 30.0 * c as f64, y + 30.0 * r as f64));
        }
    }
    v
}

fn adaptive(params: TrackerParams) -> Tracker {
    let locator = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    Tracker::new(Box::new(locator), params).unwrap()
}

fn gauss() -> Box<dyn Locator> {
    Box::new(GaussLocator::new(GaussParams::default()).unwrap())
}

fn ids_by_x(f: &TrackedFrame) -> Vec<(u32, f64, f64)> {
    f.detections
        .spots
        .iter()
        .map(|s| (s.id, s.x, s.y))
        .collect()
}

#[test]
fn tracker_is_send_and_debug() {
    fn send<T: Send>() {}
    send::<Tracker>();
    let t = adaptive(TrackerParams::default());
    assert!(format!("{t:?}").contains("adaptive"));
}

#[test]
fn steady_motion_uses_the_roi_and_keeps_ids() {
    let mut t = adaptive(TrackerParams::default());
    // The box (spots ± Δ = 100 px) must leave most of the frame out.
    let (w, h) = (640, 400);
    let mut first_ids = Vec::new();
    for k in 0..8 {
        let pts = target(40.3 + 4.0 * k as f64, 60.6 + 1.5 * k as f64);
        let img = frame(w, h, &pts);
        let mut trace = Trace::new();
        let f = t
            .update(FrameView::from(img.view()), Some(&mut trace))
            .unwrap();
        assert_eq!(f.detections.spots.len(), 6, "frame {k}");
        assert!(!f.reacquired, "frame {k}");
        for (s, p) in f.detections.spots.iter().zip(&pts) {
            assert!(
                (s.x - p.0).abs() < 0.05 && (s.y - p.1).abs() < 0.05,
                "frame {k}: {s:?} vs {p:?}"
            );
        }
        if k == 0 {
            assert_eq!(f.roi, None);
            assert_eq!(f.born, vec![0, 1, 2, 3, 4, 5]);
            assert!(trace.rois_predicted.is_empty());
            first_ids = f.detections.spots.iter().map(|s| s.id).collect();
        } else {
            let r = f.roi.expect("an ROI after the first frame");
            assert!(r.area() < w * h / 2, "{r}");
            assert_eq!(trace.rois_predicted, vec![r]);
            assert!(f.born.is_empty() && f.lost.is_empty());
            let ids: Vec<u32> = f.detections.spots.iter().map(|s| s.id).collect();
            assert_eq!(ids, first_ids, "frame {k}");
            assert!(f.detections.spots.iter().all(|s| s.predicted.is_some()));
        }
        assert_eq!(trace.rois_measured.len(), 1);
        assert_eq!(f.detections.roi, f.roi);
        // The next ROI covers every track's prediction.
        let next = t.predicted_roi().unwrap();
        for tr in t.tracks() {
            let p = tr.predict();
            assert!(next.contains_point(p.x, p.y));
        }
    }
    // After steady motion the velocity is the per-frame displacement.
    for tr in t.tracks() {
        assert!(
            (tr.velocity.x - 4.0).abs() < 0.05 && (tr.velocity.y - 1.5).abs() < 0.05,
            "{tr:?}"
        );
        assert_eq!(tr.age, 7);
    }
}

#[test]
fn sudden_jump_is_reacquired_in_the_same_frame_with_the_same_ids() {
    let mut t = adaptive(TrackerParams::default());
    let mut before = Vec::new();
    for k in 0..3 {
        let img = frame(400, 200, &target(40.0 + 3.0 * k as f64, 50.0));
        before = ids_by_x(&t.update(FrameView::from(img.view()), None).unwrap());
    }
    assert_eq!(before.len(), 6);
    // Jump by 170 px right and 60 px down: far outside the box (Δ = 100), and
    // more than five pitches, so a nearest-neighbour match would swap ids.
    let pts = target(46.0 + 170.0, 110.0);
    let img = frame(400, 200, &pts);
    let f = t.update(FrameView::from(img.view()), None).unwrap();
    assert!(f.reacquired);
    assert!(f.roi.is_some());
    assert!(f.born.is_empty() && f.lost.is_empty(), "{f:?}");
    // Every id is where its spot of the previous frame went (ids follow the
    // locator's detection order of the first frame, not the test's order).
    let got = ids_by_x(&f);
    assert_eq!(got.len(), 6);
    for &(id, x, y) in &got {
        let &(_, x0, y0) = before
            .iter()
            .find(|b| b.0 == id)
            .expect("an id of the previous frame");
        assert!(
            (x - x0 - 170.0).abs() < 0.05 && (y - y0 - 60.0).abs() < 0.05,
            "{got:?} vs {before:?}"
        );
    }
    assert!(
        f.detections
            .spots
            .iter()
            .all(|s| s.flags.contains(Flags::REACQUIRED))
    );
    assert!(f.detections.reacquired);
}

#[test]
fn the_bare_predictor_loses_what_its_box_misses() {
    let mut t = adaptive(TrackerParams::paper_exact());
    for k in 0..3 {
        let img = frame(400, 200, &target(40.0 + 3.0 * k as f64, 50.0));
        t.update(FrameView::from(img.view()), None).unwrap();
    }
    // Δ = 100 around x 46..106: a jump to x ≥ 256 leaves the box.
    let img = frame(400, 200, &target(256.0, 50.0));
    let f = t.update(FrameView::from(img.view()), None).unwrap();
    assert!(!f.reacquired);
    assert!(f.detections.spots.is_empty(), "{:?}", f.detections.spots);
    // No spot found: the paper's state resets, the next frame is a full-frame
    // search, which finds the target again (same ids: the tracks coasted).
    assert_eq!(t.predicted_roi(), None);
    let f = t.update(FrameView::from(img.view()), None).unwrap();
    assert_eq!(f.roi, None);
    assert_eq!(f.detections.spots.len(), 6);
    assert!(f.born.is_empty(), "{:?}", f.born);
}

#[test]
fn a_vanished_spot_is_searched_for_then_dropped() {
    let params = TrackerParams {
        max_missed: 2,
        ..TrackerParams::default()
    };
    let mut t = adaptive(params);
    let pts = target(60.0, 60.0);
    let img = frame(300, 200, &pts);
    t.update(FrameView::from(img.view()), None).unwrap();
    // Spot 5 disappears (occluded).
    let img5 = frame(300, 200, &pts[..5]);
    for k in 0..3 {
        let f = t.update(FrameView::from(img5.view()), None).unwrap();
        assert_eq!(f.detections.spots.len(), 5);
        assert!(
            f.reacquired,
            "frame {k}: a missing track triggers a full search"
        );
        if k < 2 {
            assert!(f.lost.is_empty());
            assert_eq!(t.tracks().len(), 6);
        } else {
            assert_eq!(f.lost, vec![5]);
            assert_eq!(t.tracks().len(), 5);
        }
    }
    // Without the missing track, the ROI path is quiet again.
    let f = t.update(FrameView::from(img5.view()), None).unwrap();
    assert!(!f.reacquired && f.roi.is_some());
    // A new spot outside the ROI is found by the periodic full search only.
    let mut t = adaptive(TrackerParams {
        full_frame_every: 3,
        ..TrackerParams::default()
    });
    let img = frame(300, 200, &pts[..5]);
    t.update(FrameView::from(img.view()), None).unwrap();
    let mut extra = pts[..5].to_vec();
    extra.push((280.0, 180.0));
    let img = frame(300, 200, &extra);
    let rois: Vec<Option<Rect>> = (0..3)
        .map(|_| {
            let f = t.update(FrameView::from(img.view()), None).unwrap();
            f.roi
        })
        .collect();
    assert!(
        rois[0].is_some() && rois[1].is_some() && rois[2].is_none(),
        "{rois:?}"
    );
    assert_eq!(t.tracks().len(), 6);
}

#[test]
fn params_validate_and_round_trip() {
    assert!(TrackerParams::default().validate().is_ok());
    let bad = TrackerParams {
        gate: f64::NAN,
        ..TrackerParams::default()
    };
    assert!(bad.validate().is_err());
    assert!(Tracker::new(gauss(), bad).is_err());
    #[cfg(feature = "serde")]
    {
        let p = TrackerParams::paper_exact();
        let back: TrackerParams =
            serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        let partial: TrackerParams = serde_json::from_str(r#"{"gate": 6.0}"#).unwrap();
        assert_eq!(partial.gate, 6.0);
        assert!(partial.reacquire);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 48,
        rng_seed: proptest::test_runner::RngSeed::Fixed(31),
        ..ProptestConfig::default()
    })]
    /// Arbitrary short sequences of small frames (sizes changing, spots
    /// appearing anywhere, saturated and empty frames) never panic, with any
    /// method behind the tracker.
    #[test]
    fn arbitrary_sequences_never_panic(
        seq in proptest::collection::vec(
            (1usize..48, 1usize..40, proptest::collection::vec((-4.0f64..52.0, -4.0f64..44.0), 0..4), 0u8..3),
            1..6,
        ),
        method in 0usize..4,
        reacquire in any::<bool>(),
    ) {
        let params = TrackerParams { reacquire, ..TrackerParams::default() };
        let mut t = match method {
            0 => adaptive(params),
            1 => Tracker::new(gauss(), params).unwrap(),
            2 => Tracker::new(Box::new(CentroidLocator::new(CentroidParams::default()).unwrap()), params).unwrap(),
            _ => Tracker::with_sequence(Box::new(FpgaReference::new(FpgaParams::default()).unwrap()), params).unwrap(),
        };
        for (w, h, pts, fill) in seq {
            let img = match fill {
                0 => frame(w, h, &pts),
                1 => Image::filled(w, h, 255),
                _ => Image::filled(w, h, 0),
            };
            let mut trace = Trace::new();
            let f = t.update(FrameView::from(img.view()), Some(&mut trace)).unwrap();
            for s in &f.detections.spots {
                prop_assert!(s.x.is_finite() && s.y.is_finite());
            }
            if let Some(r) = t.predicted_roi() {
                prop_assert!(r.fits_in(w, h) && !r.is_empty());
            }
        }
    }
}
