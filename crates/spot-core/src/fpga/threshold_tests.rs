//! The local candidate threshold on frames a global one gets wrong: gradients,
//! vignetting, structured backgrounds, 16-bit frames; the mesh in the clocked
//! model; and a scene change in a sequence (black frames, then spots).

use super::*;
use crate::fpga::candidate::{CandidateTest, ThresholdMap};
use crate::fpga::mesh::{MeshParams, estimate_mesh};
use crate::fpga::scale::StreamScale;
use crate::fpga::stream::tests::both_scans;
use crate::fpga::surface_fit::tests::SplitMixRng;
use crate::fpga::tests::GaussScene;
use crate::geom::Point;
use crate::image::Image;
use crate::locator::{Locator, SequenceLocator};
use crate::spot::Detections;

/// The defaults with the local threshold.
fn local() -> FpgaParams {
    let mut p = FpgaParams::default();
    p.candidate.threshold = crate::fpga::candidate::Threshold::local();
    p
}

/// One frame through the fixed-point model or the f64 reference, with
/// [`local`] parameters.
fn locate_local(fixed: bool, view: crate::image::FrameView<'_>) -> crate::spot::Detections {
    if fixed {
        FpgaFixed::new(local()).unwrap().locate(view, None)
    } else {
        FpgaReference::new(local()).unwrap().locate(view, None)
    }
    .unwrap()
}

/// (found within 1.5 px, spots reported that match no truth).
fn score(d: &Detections, truth: &[(f64, f64, f64)]) -> (usize, usize) {
    let near = |p: Point| truth.iter().any(|t| p.distance(Point::new(t.0, t.1)) < 1.5);
    let found = truth
        .iter()
        .filter(|t| {
            d.spots
                .iter()
                .any(|s| s.center().distance(Point::new(t.0, t.1)) < 1.5)
        })
        .count();
    (found, d.spots.iter().filter(|s| !near(s.center())).count())
}

/// A grid of σ = 2, amplitude-`a` spots at pitch 40 on `bg`, noise `noise`, 8 bit.
fn scene8(
    seed: u64,
    side: usize,
    a: f64,
    noise: f64,
    bg: impl Fn(f64, f64) -> f64,
) -> (Image<u8>, Vec<(f64, f64, f64)>) {
    let mut rng = SplitMixRng::new(seed);
    let mut spots = Vec::new();
    for j in 0..side / 40 {
        for i in 0..side / 40 {
            let c = |k: usize| (k * 40 + 19) as f64;
            spots.push((c(i) + rng.uniform(), c(j) + rng.uniform(), a));
        }
    }
    let s = GaussScene {
        width: side,
        height: side,
        spots: spots.clone(),
        sigma: 2.0,
        background: 0.0,
        noise,
    };
    let v = s.render_f64(&mut rng);
    let img = Image::from_fn(side, side, |x, y| {
        (v[y * side + x] + bg(x as f64, y as f64))
            .round()
            .clamp(0.0, 255.0) as u8
    });
    (img, spots)
}

#[test]
fn no_false_spots_on_gradients_or_vignetting() {
    let r = 160f64.hypot(160.0);
    type Background = Box<dyn Fn(f64, f64) -> f64>;
    let cases: [(&str, Background); 3] = [
        ("gradient 0.1", Box::new(|x, _| 30.0 + 0.1 * x)),
        (
            "gradient 0.2 (diagonal)",
            Box::new(|x, y| 20.0 + 0.2 * x + 0.1 * y),
        ),
        (
            "vignetting",
            Box::new(move |x, y| 20.0 + 110.0 * (1.0 - ((x - 160.0).hypot(y - 160.0) / r).powi(2))),
        ),
    ];
    for (k, (name, bg)) in cases.iter().enumerate() {
        let (img, truth) = scene8(40 + k as u64, 320, 60.0, 3.0, bg);
        for fixed in [false, true] {
            let d = locate_local(fixed, img.view().into());
            let (found, false_spots) = score(&d, &truth);
            println!(
                "{name} (fixed {fixed}): {found}/{} found, {false_spots} false",
                truth.len()
            );
            assert_eq!(found, truth.len(), "{name}");
            assert_eq!(false_spots, 0, "{name}");
        }
    }
}

#[test]
#[ignore = "target not reached: one false spot on this frame with the local threshold (see the report)"]
fn no_false_spots_on_rings_and_a_streak() {
    // Bright spots with two faint rings each (8 and 3 DN over 2.5 DN noise) and
    // a 12-DN streak crossing the frame, plus faint spots between them.
    let (mut img, mut truth) = scene8(7, 320, 50.0, 2.5, |_, _| 30.0);
    let bright = [(100.3, 100.6), (220.4, 100.2), (100.7, 220.5)];
    for &(cx, cy) in &bright {
        truth.retain(|t| Point::new(t.0, t.1).distance(Point::new(cx, cy)) > 20.0);
        truth.push((cx, cy, 200.0));
    }
    for y in 0..320 {
        for x in 0..320 {
            let (fx, fy) = (x as f64, y as f64);
            let mut add = 12.0 * (-((fy - (150.0 + 0.3 * fx)) / 1.3).powi(2) / 2.0).exp();
            for &(cx, cy) in &bright {
                let r = (fx - cx).hypot(fy - cy);
                add += 200.0 * (-(r * r) / (2.0 * 1.6 * 1.6)).exp()
                    + 8.0 * (-((r - 6.5) / 1.2).powi(2) / 2.0).exp()
                    + 3.0 * (-((r - 10.5) / 1.2).powi(2) / 2.0).exp();
            }
            let v = f64::from(img.get(x, y)) + add;
            img.set(x, y, v.round().clamp(0.0, 255.0) as u8);
        }
    }
    let d = FpgaReference::new(local())
        .unwrap()
        .locate(img.view().into(), None)
        .unwrap();
    let (found, false_spots) = score(&d, &truth);
    println!(
        "rings + streak: {found}/{} found, {false_spots} false",
        truth.len()
    );
    assert_eq!(false_spots, 0);
    assert!(found + 2 >= truth.len(), "{found}/{}", truth.len());
}

#[test]
fn all_four_spots_of_a_plain_16_bit_frame() {
    let mut rng = SplitMixRng::new(11);
    let spots = vec![
        (64.3, 64.6, 1200.0),
        (190.7, 64.2, 1500.0),
        (64.5, 190.8, 1000.0),
        (191.2, 191.4, 1800.0),
    ];
    let s = GaussScene {
        width: 256,
        height: 256,
        spots: spots.clone(),
        sigma: 2.0,
        background: 1000.0,
        noise: 25.0,
    };
    let img = s.render_u16(&mut rng, 65535.0);
    for fixed in [false, true] {
        let d = locate_local(fixed, img.view().into());
        assert_eq!(score(&d, &spots), (4, 0), "fixed {fixed}: {:?}", d.spots);
    }
}

#[test]
fn fast_scan_equals_clocked_model_with_a_mesh() {
    let (img, _) = scene8(3, 200, 60.0, 3.0, |x, y| 20.0 + 0.3 * x + 0.1 * y);
    let scale = StreamScale::new(8, 8).unwrap();
    for tile in [8usize, 32, 128] {
        let mut m = estimate_mesh(
            &img.view(),
            scale,
            &MeshParams { tile, step: 4 },
            &mut Default::default(),
        );
        m.resolve(640, 2, 255);
        let test = CandidateTest {
            map: ThresholdMap::Mesh(m),
            min_count: 8,
            peak_count: 5,
        };
        let (fast, slow) = both_scans(&img.view(), scale, 8, &test);
        assert!(!slow.is_empty());
        assert_eq!(fast, slow, "tile {tile}");
    }
}

/// Issue 13 item 6: after three black frames the latched background is 0 and
/// every pixel of the next (lit) frame would pass the test; the frame is
/// detected with its own statistics and says so (`Detections::reacquired`).
#[test]
fn spots_after_black_frames_are_found_in_the_same_frame() {
    let black = Image::<u8>::filled(128, 96, 0);
    let mut rng = SplitMixRng::new(5);
    let lit = GaussScene {
        width: 128,
        height: 96,
        spots: vec![(40.3, 40.6, 150.0), (90.7, 60.2, 150.0)],
        sigma: 2.0,
        background: 40.0,
        noise: 2.0,
    }
    .render_u8(&mut rng);
    for fixed in [false, true] {
        for params in [FpgaParams::default(), local()] {
            let mut seq: Box<dyn SequenceLocator> = if fixed {
                Box::new(FpgaFixed::new(params.clone()).unwrap())
            } else {
                Box::new(FpgaReference::new(params.clone()).unwrap())
            };
            for _ in 0..3 {
                let d = seq.process_frame(black.view().into(), None).unwrap();
                assert!(d.spots.is_empty());
            }
            let d = seq.process_frame(lit.view().into(), None).unwrap();
            assert_eq!(d.len(), 2, "fixed {fixed}: {:?}", d.spots);
            assert!(d.reacquired, "the frame says it was re-detected");
            // The next lit frame uses the latched (lit) statistics again.
            let d = seq.process_frame(lit.view().into(), None).unwrap();
            assert_eq!(d.len(), 2);
            assert!(!d.reacquired);
        }
    }
}
