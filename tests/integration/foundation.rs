//! Issue 2's integration tests: the Gaussian LSQ estimator at the Cramér–Rao
//! bound on paper 2's SNR scenes, the grey centroid's measured degradation, the
//! full-frame detector's recall, and silence on frames without spots — all on the
//! simulator, scored by `eval` against the truth's numerical CRLB.

use spot_core::MethodKind;
use spot_core::eval::report::Table;
use spot_core::sim::scenarios::{NoiseLevel, PAPER2_SNR_DB, ScenarioParams};

use crate::common::{locator, scenario, score};

/// Paper-2 spots, σ = 2 px, 64 per 256×256 frame, random sub-pixel positions.
fn paper2(snr_db: f64, seed: u64) -> ScenarioParams {
    ScenarioParams {
        seed,
        snr_db: Some(snr_db),
        spots_per_frame: Some(64),
        ..ScenarioParams::default()
    }
}

#[test]
fn gauss_reaches_the_crlb_and_the_centroid_does_not() {
    let mut gauss = locator(MethodKind::Gauss);
    let mut centroid = locator(MethodKind::Centroid);
    let mut table = Table::accuracy_header("method @ SNR").with_title(
        "paper2-snr, σ = 2 px, random sub-pixel positions (errors in px; CRLB = whole-support bound of each spot)",
    );
    for (k, &snr) in PAPER2_SNR_DB.iter().enumerate() {
        let s = scenario("paper2-snr", paper2(snr, 100 + k as u64));
        // Enough spots that a 0.005 px bias limit sits 3.5 standard errors above
        // an unbiased estimator at the bound: n ≥ (3.5 · CRLB / 0.005)².
        let crlb = s.frame(0).unwrap().1[0].crlb_x;
        let frames = ((3.5 * crlb / 0.005).powi(2) / 64.0).ceil() as usize;
        let g = score(&s, frames, gauss.as_mut(), 2.0);
        let c = score(&s, frames, centroid.as_mut(), 2.0);
        table.accuracy_row(&format!("gauss @ {snr} dB"), &g.errors);
        table.accuracy_row(&format!("centroid @ {snr} dB"), &c.errors);
        let e = &g.errors;
        let se = e.x.rmse.max(e.y.rmse) / (e.n as f64).sqrt();
        assert!(
            g.recall >= 0.999 && g.precision >= 0.999,
            "{snr} dB: recall {} precision {}",
            g.recall,
            g.precision
        );
        assert!(
            3.0 * se < 0.005,
            "{snr} dB: too few samples to test the bias (SE {se})"
        );
        assert!(
            e.x.bias.abs() <= 0.005 && e.y.bias.abs() <= 0.005,
            "{snr} dB: bias {} {}",
            e.x.bias,
            e.y.bias
        );
        assert!(
            e.ratio_x() <= 1.10 && e.ratio_y() <= 1.10,
            "{snr} dB: RMSE/CRLB {} {}",
            e.ratio_x(),
            e.ratio_y()
        );
        // The centroid's degradation is measured and shown, not asserted away;
        // only that it is no better than the bound allows.
        assert!(c.errors.ratio_x() >= 1.0 && c.errors.ratio_y() >= 1.0);
    }
    println!("{table}");
}

#[test]
fn detector_finds_paper2_spots_at_15_db_and_every_disc() {
    for kind in [MethodKind::Gauss, MethodKind::Centroid] {
        let mut loc = locator(kind);
        let s = scenario("paper2-snr", paper2(15.0, 7));
        let ev = score(&s, 40, loc.as_mut(), 2.0);
        println!(
            "{kind} at 15 dB: recall {:.4}, precision {:.4} over {} spots",
            ev.recall, ev.precision, ev.n_truth
        );
        assert!(ev.recall >= 0.99, "{kind}: recall {} at 15 dB", ev.recall);
        assert!(
            ev.precision >= 0.99,
            "{kind}: precision {} at 15 dB",
            ev.precision
        );
        for d in [8.0, 11.0, 15.0] {
            for noise in [NoiseLevel::Low, NoiseLevel::Mid, NoiseLevel::High] {
                let p = ScenarioParams {
                    seed: 3,
                    diameter: Some(d),
                    noise,
                    ..ScenarioParams::default()
                };
                let ev = score(&scenario("paper1-discs", p), 4, loc.as_mut(), 2.0);
                assert_eq!(
                    ev.n_matched, ev.n_truth,
                    "{kind}: D = {d}, {noise:?}: {ev:?}"
                );
                assert_eq!(
                    ev.n_found, ev.n_truth,
                    "{kind}: D = {d}, {noise:?}: spurious detections"
                );
            }
        }
    }
}

#[test]
fn no_method_reports_anything_on_frames_without_spots() {
    for name in ["noise-only", "saturated", "empty"] {
        for bits in [8, 12, 16] {
            let s = scenario(
                name,
                ScenarioParams {
                    seed: 11,
                    bits: Some(bits),
                    ..ScenarioParams::default()
                },
            );
            for kind in MethodKind::ALL {
                let mut loc = locator(kind);
                for i in 0..3 {
                    let (frame, truth) = s.frame(i).unwrap();
                    assert!(truth.is_empty());
                    let d = loc
                        .locate(frame.view(), None)
                        .unwrap_or_else(|e| panic!("{kind} on {name}: {e}"));
                    assert!(
                        d.spots.is_empty(),
                        "{kind} on {name} ({bits} bit) frame {i}: {:?}",
                        &d.spots[..d.spots.len().min(3)]
                    );
                }
            }
        }
    }
}

#[test]
fn paper1_discs_table_for_both_estimators() {
    // Measured and printed for the record (issue 2's closing note); the adaptive
    // path's claims on these scenes are asserted in the paper-1 tests.
    let mut table = Table::accuracy_header("method, D, noise")
        .with_title("paper1-discs: over-exposed discs, random sub-pixel positions (CRLB of the clipped-disc model)");
    for kind in [MethodKind::Gauss, MethodKind::Centroid] {
        let mut loc = locator(kind);
        for d in [8.0, 12.0, 15.0] {
            for noise in [NoiseLevel::Low, NoiseLevel::Mid, NoiseLevel::High] {
                let p = ScenarioParams {
                    seed: 5,
                    diameter: Some(d),
                    noise,
                    ..ScenarioParams::default()
                };
                let ev = score(&scenario("paper1-discs", p), 10, loc.as_mut(), 2.0);
                assert_eq!(ev.n_matched, ev.n_truth);
                assert!(
                    ev.errors.x.rmse < 0.1 && ev.errors.y.rmse < 0.1,
                    "{kind} D={d} {noise:?}: {:?}",
                    ev.errors
                );
                table.accuracy_row(&format!("{kind}, {d}, {noise:?}"), &ev.errors);
            }
        }
    }
    println!("{table}");
}
