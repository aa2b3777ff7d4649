//! Edge cases for paper 1's methods and the tracker: spots touching the
//! border, two spots closer than their diameter, an empty frame, a fully
//! saturated frame, a hot pixel, degenerate frame sizes. No panic anywhere;
//! each case's documented result is asserted.

use spot_core::image::{Frame, Image};
use spot_core::sim::model::SpotSpec;
use spot_core::sim::rng::Rng;
use spot_core::sim::scene::Scene;
use spot_core::sim::sensor::Sensor;
use spot_core::spot::Flags;
use spot_core::spot::MethodKind;
use spot_core::track::TrackerParams;
use spot_core::{Detections, Locator};

use crate::common::locator_preset as locator;

/// The four methods of paper 1's comparison, and the adaptive path as printed.
fn methods() -> Vec<(&'static str, Box<dyn Locator>)> {
    vec![
        ("adaptive", locator(MethodKind::Adaptive, false)),
        ("printed", locator(MethodKind::Adaptive, true)),
        ("zernike", locator(MethodKind::Zernike, false)),
        ("gauss", locator(MethodKind::Gauss, false)),
        ("centroid", locator(MethodKind::Centroid, false)),
    ]
}

/// 8-bit frame with over-exposed discs (plateau 2× full scale, σ_b = 0.6 px)
/// on the default sensor.
fn discs(w: usize, h: usize, centres: &[(f64, f64)], d: f64, seed: u64) -> Frame {
    let spots = centres
        .iter()
        .map(|&(x, y)| SpotSpec::disc(x, y, 510.0, d, 0.6))
        .collect();
    let scene = Scene::new(w, h).with_spots(spots);
    scene
        .render(&Sensor::bits(8), &mut Rng::new(seed))
        .unwrap()
        .0
}

fn summary(d: &Detections) -> String {
    d.spots
        .iter()
        .map(|s| format!("({:.2}, {:.2}) r {:.2} [{}]", s.x, s.y, s.radius, s.flags))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Every reported centre is finite and within `reach` px of the frame (a disc
/// whose centre lies just outside the frame is still partly visible, and an
/// edge fit may put its centre where it truly is).
fn finite_and_inside(name: &str, d: &Detections, w: usize, h: usize, reach: f64) {
    for s in &d.spots {
        assert!(s.x.is_finite() && s.y.is_finite(), "{name}: {s:?}");
        let (x0, y0, x1, y1) = (
            -reach,
            -reach,
            w as f64 - 1.0 + reach,
            h as f64 - 1.0 + reach,
        );
        assert!(
            s.x >= x0 && s.y >= y0 && s.x <= x1 && s.y <= y1,
            "{name}: {s:?} outside {w}x{h} ± {reach}"
        );
    }
}

#[test]
fn spots_touching_the_border() {
    // D = 12 discs whose centres sit 1.5 px outside, on, and 3 px inside the
    // left/top/right/bottom edges, and one well inside.
    let (w, h) = (160, 120);
    let centres = [
        (-1.5, 60.0),
        (80.0, 0.0),
        (w as f64 - 4.0, 60.0),
        (80.0, h as f64 + 1.0),
        (70.0, 55.0),
    ];
    let frame = discs(w, h, &centres, 12.0, 1);
    for (name, mut m) in methods() {
        let d = m.locate(frame.view(), None).unwrap();
        println!("border, {name}: {}", summary(&d));
        // Centres up to 2 px beyond the frame (the truth lies 1.5 and 1 px
        // beyond the left and bottom edges; the printed pipeline puts the
        // bottom disc at y ≈ 120.7 for a true 121).
        finite_and_inside(name, &d, w, h, 2.5);
        // The inner disc is always found, unflagged by the border.
        let inner = d
            .spots
            .iter()
            .find(|s| (s.x - 70.0).abs() < 0.5 && (s.y - 55.0).abs() < 0.5);
        let inner = inner.unwrap_or_else(|| panic!("{name}: inner disc missing"));
        assert!(!inner.flags.contains(Flags::BORDER), "{name}: {inner:?}");
        // Documented result for the edge path: what it reports of a disc cut
        // by the frame carries BORDER (a cut disc's centre is biased).
        if name == "adaptive" || name == "zernike" {
            for s in &d.spots {
                let near = s.x < 8.0 || s.y < 8.0 || s.x > w as f64 - 9.0 || s.y > h as f64 - 9.0;
                assert!(!near || s.flags.contains(Flags::BORDER), "{name}: {s:?}");
            }
        }
    }
}

#[test]
fn two_spots_closer_than_their_diameter() {
    // D = 12 discs 9 px apart: they overlap in one saturated blob.
    let frame = discs(96, 64, &[(40.3, 32.2), (49.3, 32.6)], 12.0, 2);
    for (name, mut m) in methods() {
        let d = m.locate(frame.view(), None).unwrap();
        println!("blend, {name}: {}", summary(&d));
        finite_and_inside(name, &d, 96, 64, 0.0);
        assert!(!d.spots.is_empty(), "{name}: the blend vanished");
        // Everything reported lies within the blend (both discs' extent).
        for s in &d.spots {
            assert!(
                s.x > 34.0 && s.x < 56.0 && s.y > 26.0 && s.y < 39.0,
                "{name}: {s:?} outside the blend"
            );
        }
        // Documented result for the edge paths: either both are separated, or
        // what is reported for the blend is flagged CROWDED (an edge fit to
        // two arcs). The detector-based baselines (gauss, centroid) see one
        // peak and report one spot without a flag (measured: gauss at the
        // left disc's centre, (40.31, 32.19)).
        if d.spots.len() < 2 && matches!(name, "adaptive" | "printed" | "zernike") {
            assert!(
                d.spots.iter().all(|s| s.flags.contains(Flags::CROWDED)),
                "{name}: unflagged blend"
            );
        }
    }
}

#[test]
fn empty_saturated_and_tiny_frames_give_nothing() {
    let cases: Vec<(&str, Frame)> = vec![
        ("zeros", Frame::U8(Image::filled(64, 48, 0))),
        ("flat 10", Frame::U8(Image::filled(64, 48, 10))),
        ("saturated u8", Frame::U8(Image::filled(64, 48, 255))),
        ("saturated u16", Frame::U16(Image::filled(64, 48, 65535))),
        ("1x1", Frame::U8(Image::filled(1, 1, 200))),
        (
            "2x3",
            Frame::U16(Image::from_fn(2, 3, |x, y| (x * 1000 + y * 7000) as u16)),
        ),
        (
            "1x64 ramp",
            Frame::U8(Image::from_fn(1, 64, |_, y| (y * 4) as u8)),
        ),
    ];
    for (case, frame) in &cases {
        for (name, mut m) in methods() {
            let d = m.locate(frame.view(), None).unwrap();
            println!("{case}, {name}: [{}]", summary(&d));
            if *case == "1x64 ramp" && name == "printed" {
                // Documented result: the printed pipeline has no rejection
                // stage; Otsu splits the ramp and the bright end becomes a blob
                // with no usable edge, reported as the centroid fallback
                // (measured (0.00, 49.10), FEW_SAMPLES | FALLBACK | BORDER).
                assert!(
                    d.spots
                        .iter()
                        .all(|s| s.flags.contains(Flags::FALLBACK | Flags::BORDER)),
                    "{case}, {name}: {}",
                    summary(&d)
                );
                continue;
            }
            assert!(d.spots.is_empty(), "{case}, {name}: {}", summary(&d));
        }
    }
    // And the tracker over them as one sequence (sizes change: each change
    // starts a new sequence).
    let mut tr = spot_core::registry::build_tracker(
        &spot_core::registry::MethodConfig::default_for(MethodKind::Adaptive),
        TrackerParams::default(),
    )
    .unwrap();
    for (case, frame) in &cases {
        let f = tr.update(frame.view(), None).unwrap();
        assert!(
            f.detections.spots.is_empty() && f.born.is_empty(),
            "tracker, {case}"
        );
    }
}

#[test]
fn a_hot_pixel_is_not_a_spot() {
    // One disc and one isolated full-scale pixel on the default noisy sensor.
    let mut frame = discs(128, 96, &[(40.4, 50.7)], 10.0, 3);
    if let Frame::U8(img) = &mut frame {
        img.set(100, 30, 255);
    }
    for (name, mut m) in methods() {
        let d = m.locate(frame.view(), None).unwrap();
        println!("hot pixel, {name}: {}", summary(&d));
        assert!(
            !d.spots
                .iter()
                .any(|s| (s.x - 100.0).abs() < 2.0 && (s.y - 30.0).abs() < 2.0),
            "{name}: hot pixel reported"
        );
        if name != "printed" {
            assert_eq!(d.spots.len(), 1, "{name}");
        }
        assert!(
            d.spots
                .iter()
                .any(|s| (s.x - 40.4).abs() < 0.2 && (s.y - 50.7).abs() < 0.2),
            "{name}"
        );
    }
}
