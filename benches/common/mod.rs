//! Helpers shared by the benches: the paper-1 scene, answer checks and a
//! plain median timer for the ratio tables.

#![allow(dead_code)]

use std::time::Instant;

use spot_core::geom::Point;
use spot_core::image::Frame;
use spot_core::sim::motion::RailMode;
use spot_core::sim::scenarios::{Scenario, ScenarioParams};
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
        let best = d.spots.iter().map(|s| s.center().distance(p)).fold(f64::INFINITY, f64::min);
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
        Frame::U8(img) => img.view().rows().map(|r| r.iter().map(|&v| v as u32).sum::<u32>() as u64).sum(),
        Frame::U16(img) => img.view().rows().map(|r| r.iter().map(|&v| v as u64).sum::<u64>()).sum(),
    }
}
