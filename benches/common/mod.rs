//! Frames and checks shared by the benchmarks.

use spot_core::image::Frame;
use spot_core::sim::model::SpotSpec;
use spot_core::sim::rng::Rng;
use spot_core::sim::scene::Scene;
use spot_core::sim::sensor::Sensor;
use spot_core::sim::truth::TruthRow;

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
