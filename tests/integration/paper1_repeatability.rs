//! Paper 1 §4.2.2 analogue: repeatability (eq. 34) over 200 static frames per
//! distance. The paper measured its LED target at 10, 20 and 30 m (spot
//! diameters 15, 9.75 and 8 px with our camera model) and reports 0.016,
//! 0.024 and 0.040 px for its method, better than the Gaussian fit, the grey
//! centroid and the traditional Zernike method (its Fig. 11). Real frames carry
//! air turbulence and vibration; ours carry only sensor noise (`paper1-discs`,
//! noise `mid`, 9 discs fixed at random sub-pixel positions, only the noise
//! changes between frames), so our figures are the sensor-limited floor, to be
//! compared with the Cramér–Rao bound.

use spot_core::eval::report::{Table, fmt_px, fmt_ratio};
use spot_core::sim::motion::{Camera, Target};
use spot_core::sim::scenarios::{NoiseLevel, Scenario, ScenarioParams};
use spot_core::spot::MethodKind;

use crate::common::{locator_preset as locator, score_many as score};

const FRAMES: usize = 200;

#[test]
fn repeatability_eq34_at_three_distances() {
    let kinds = [
        MethodKind::Adaptive,
        MethodKind::Zernike,
        MethodKind::Gauss,
        MethodKind::Centroid,
    ];
    let mut locs: Vec<_> = kinds.iter().map(|&k| locator(k, false)).collect();
    let mut t = Table::new([
        "Z m", "D px", "crlb", "adaptive", "zernike", "gauss", "centroid", "adaptive/crlb", "paper (real data)",
        "adaptive |bias| rms",
    ])
    .with_title("Repeatability, eq. (34): mean per-spot std over 200 static frames, px (simulated, sensor noise only)");
    let mut failures = Vec::new();
    for (k, (z, paper)) in [(10.0, 0.016), (20.0, 0.024), (30.0, 0.040)]
        .into_iter()
        .enumerate()
    {
        let d = Target::paper1().spot_diameter(&Camera::paper1(), z);
        let s = Scenario::by_name(
            "paper1-discs",
            ScenarioParams {
                seed: 3400 + k as u64,
                diameter: Some(d),
                noise: NoiseLevel::Mid,
                static_position: true,
                frames: Some(FRAMES),
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        let mut refs: Vec<&mut dyn spot_core::Locator> = locs
            .iter_mut()
            .map(|l| l.as_mut() as &mut dyn spot_core::Locator)
            .collect();
        let ev = score(&s, 0..FRAMES, &mut refs, 2.0);
        let crlb = ((ev[0].errors.crlb_x.powi(2) + ev[0].errors.crlb_y.powi(2)) / 2.0).sqrt();
        let rep: Vec<f64> = ev.iter().map(|e| e.repeatability_eq34).collect();
        // The fixed part of the error at fixed positions (pixel locking):
        // |bias| RMS over both axes = sqrt(rmse² − std²) pooled.
        let e = &ev[0].errors;
        let bias = ((e.x.rmse.powi(2) - e.x.std.powi(2)).max(0.0)
            + (e.y.rmse.powi(2) - e.y.std.powi(2)).max(0.0))
        .sqrt()
            / 2f64.sqrt();
        t.row([
            format!("{z}"),
            format!("{d:.2}"),
            fmt_px(crlb),
            fmt_px(rep[0]),
            fmt_px(rep[1]),
            fmt_px(rep[2]),
            fmt_px(rep[3]),
            fmt_ratio(rep[0] / crlb),
            format!("{paper}"),
            fmt_px(bias),
        ]);
        for (i, e) in ev.iter().enumerate() {
            if e.recall < 1.0 {
                failures.push(format!("{z} m {:?}: recall {}", kinds[i], e.recall));
            }
        }
        // The paper's ordering: its method repeats best of the four.
        for i in 1..4 {
            if rep[0] > rep[i] {
                failures.push(format!(
                    "{z} m: adaptive {:.5} worse than {:?} {:.5}",
                    rep[0], kinds[i], rep[i]
                ));
            }
        }
        // A std over 200 frames is known to ±5 %; the per-frame std of an
        // efficient estimator is the CRLB.
        if rep[0] > 1.5 * crlb {
            failures.push(format!(
                "{z} m: adaptive repeatability {:.5} > 1.5 × CRLB {crlb:.5}",
                rep[0]
            ));
        }
    }
    println!("{t}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
