//! Helpers shared by the benches: the paper-1 scene (12-LED target), paper 2's
//! full frame, answer checks, and a plain median timer and memory-read pass for
//! the ratio tables. Each bench uses a subset.

#![allow(dead_code)]

use std::time::Instant;

use spot_core::geom::Point;
use spot_core::image::Frame;
use spot_core::sim::model::SpotSpec;
use spot_core::sim::motion::RailMode;
use spot_core::sim::rng::Rng;
use spot_core::sim::scenarios::{Scenario, ScenarioParams};
use spot_core::sim::scene::Scene;
use spot_core::sim::sensor::Sensor;
use spot_core::sim::truth::TruthRow;
use spot_core::spot::Detections;

/// Paper 1's scene: the 12-LED target at 10 m on the 2432×2048 8-bit sensor
/// (discs of 15 px, plateau 2× full scale, default sensor noise), frames
/// `first..=last` of the transverse rail run at 200 fps.
pub fn led_frames(first: usize, last: usize) -> Vec<(Frame, Vec<TruthRow>)> {
    let s = Scenario::by_name(
        "led-target",
        ScenarioParams {
            seed: 12,
            mode: RailMode::Transverse,
            distance_m: Some(10.0),
            fps: Some(200.0),
            ..ScenarioParams::default()
        },
    )
    .expect("scenario");
    (first..=last).map(|i| s.frame(i).expect("frame")).collect()
}

/// Largest distance from a true centre to the nearest detection, and how many
/// truths have a detection within `gate` px.
pub fn check(d: &Detections, truth: &[TruthRow], gate: f64) -> (usize, f64) {
    let mut found = 0;
    let mut worst: f64 = 0.0;
    for t in truth {
        let p = Point::new(t.x, t.y);
        let best = d
            .spots
            .iter()
            .map(|s| s.center().distance(p))
            .fold(f64::INFINITY, f64::min);
        if best < gate {
            found += 1;
            worst = worst.max(best);
        }
    }
    (found, worst)
}

/// Median wall time of `f` over `n` runs after one warm-up, ms.
pub fn median_ms(n: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..n)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[n / 2]
}

/// A plain read of every pixel (sum of the bytes, row by row): the memory
/// bandwidth floor of any full-frame method.
pub fn memory_read(frame: &Frame) -> u64 {
    match frame {
        Frame::U8(img) => img
            .view()
            .rows()
            .map(|r| r.iter().map(|&v| v as u32).sum::<u32>() as u64)
            .sum(),
        Frame::U16(img) => img
            .view()
            .rows()
            .map(|r| r.iter().map(|&v| v as u64).sum::<u64>())
            .sum(),
    }
}

/// A full 2432×2048 8-bit frame (paper 2's camera) with 12 Gaussian spots of
/// σ = 2 px, peak 150 DN on a 20 DN background, 3 DN additive noise, at random
/// sub-pixel positions on a 4×3 grid. Fixed seed.
pub fn paper2_full_frame() -> (Frame, Vec<TruthRow>) {
    let (w, h) = (2432, 2048);
    let mut layout = Rng::new(2025);
    let spots = (0..12)
        .map(|k| {
            let x = 300.0 + 600.0 * (k % 4) as f64 + layout.uniform_in(0.0, 1.0);
            let y = 400.0 + 600.0 * (k / 4) as f64 + layout.uniform_in(0.0, 1.0);
            SpotSpec::gaussian(x, y, 150.0, 2.0)
        })
        .collect();
    let sensor = Sensor::additive(255, 20.0, 3.0);
    Scene::new(w, h)
        .with_spots(spots)
        .render(&sensor, &mut Rng::new(7))
        .expect("the benchmark scene renders")
}

/// Panics unless every truth has exactly one detection within `tol` px and
/// there is nothing else: benchmarks time right answers only.
pub fn check_answers(label: &str, found: &[(f64, f64)], truth: &[TruthRow], tol: f64) {
    assert_eq!(
        found.len(),
        truth.len(),
        "{label}: {} spots for {} truths",
        found.len(),
        truth.len()
    );
    for t in truth {
        let n = found
            .iter()
            .filter(|(x, y)| (x - t.x).hypot(y - t.y) < tol)
            .count();
        assert_eq!(
            n, 1,
            "{label}: truth ({:.3}, {:.3}) matched {n} times",
            t.x, t.y
        );
    }
}
