//! Paper 2's FPGA path on the simulator's own paper-2 scenarios, scored against
//! `eval::crlb` (6×6 window, amplitude, background and σ free): a cross-check of
//! the in-crate accuracy tests, which render their scenes themselves.

use spot_core::Locator;
use spot_core::eval::crlb::crlb_for_spot;
use spot_core::fpga::{FpgaFixed, FpgaParams, FpgaReference};
use spot_core::geom::Point;
use spot_core::image::Rect;
use spot_core::sim::scenarios::{Scenario, ScenarioParams};

struct Score {
    errors: Vec<f64>,
    /// Amplitudes of the truths with no spot within 1.5 px.
    missed: Vec<f64>,
    truths: usize,
    crlb2: f64,
    crlb_n: usize,
}

fn stats(e: &[f64]) -> (f64, f64, f64) {
    let n = e.len() as f64;
    let mean = e.iter().sum::<f64>() / n;
    let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (mean, sd, (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt())
}

/// Runs `loc` on `frames` frames of the scenario; pools x and y errors of the
/// truths matched within 1.5 px; averages the CRLB² of the first 256 spots.
fn score(name: &str, params: ScenarioParams, frames: usize, loc: &mut dyn Locator) -> Score {
    let scenario = Scenario::by_name(name, params).expect("scenario");
    let mut s = Score {
        errors: Vec::new(),
        missed: Vec::new(),
        truths: 0,
        crlb2: 0.0,
        crlb_n: 0,
    };
    for i in 0..frames {
        let (frame, truth) = scenario.frame(i).expect("frame");
        let det = loc.locate(frame.view(), None).expect("locate");
        let scene = scenario.scene(i);
        for (t, spec) in truth.iter().zip(&scene.spots) {
            s.truths += 1;
            if s.crlb_n < 256 {
                let w = Rect::new(t.x.floor() as usize - 2, t.y.floor() as usize - 2, 6, 6);
                let c = crlb_for_spot(spec, scenario.sensor(), Some(w)).sigma_x;
                s.crlb2 += c * c;
                s.crlb_n += 1;
            }
            let p = Point::new(t.x, t.y);
            match det.spots.iter().find(|sp| sp.center().distance(p) < 1.5) {
                Some(sp) => {
                    s.errors.push(sp.x - t.x);
                    s.errors.push(sp.y - t.y);
                }
                None => s.missed.push(t.amplitude),
            }
        }
    }
    s
}

#[test]
fn fpga_on_simulator_paper2_snr_and_flicker() {
    for scen in ["paper2-snr", "paper2-flicker"] {
        for (k, snr) in [15.0, 17.5, 20.0, 22.5, 25.0].into_iter().enumerate() {
            let params = ScenarioParams {
                seed: 40 + k as u64,
                snr_db: Some(snr),
                spots_per_frame: Some(16),
                ..ScenarioParams::default()
            };
            let mut r = FpgaReference::new(FpgaParams::default()).unwrap();
            let mut f = FpgaFixed::new(FpgaParams::default()).unwrap();
            let mut p = FpgaReference::new(FpgaParams::paper_exact()).unwrap();
            for (label, loc) in [
                ("default", &mut r as &mut dyn Locator),
                ("fixed", &mut f),
                ("paper_exact", &mut p),
            ] {
                let s = score(scen, params.clone(), 200, loc);
                let (bias, sd, rmse) = stats(&s.errors);
                let crlb = (s.crlb2 / s.crlb_n as f64).sqrt();
                println!(
                    "{scen} {snr:4.1} dB {label:<11} bias {bias:+.4} std {sd:.4} RMSE {rmse:.4} CRLB6x6 {crlb:.4} ratio {:.3} found {}/{} (missed A: {:?})",
                    rmse / crlb,
                    s.errors.len() / 2,
                    s.truths,
                    s.missed
                        .iter()
                        .take(8)
                        .map(|a| a.round())
                        .collect::<Vec<_>>()
                );
                if label != "paper_exact" {
                    // paper2-snr: every spot at A/s ≥ 15 dB is found (≥ 99.9 %). The
                    // flicker spots go down to A = 120 DN (A/s 1.6 dB below the
                    // nominal SNR): only those faint ones may fall below the 3×3
                    // detector's limit.
                    if scen == "paper2-snr" {
                        assert!(
                            s.missed.len() * 1000 <= s.truths,
                            "{scen} {snr} {label}: {} lost",
                            s.missed.len()
                        );
                    } else {
                        let noise = 145.0 / 10f64.powf(snr / 20.0);
                        for a in &s.missed {
                            assert!(
                                20.0 * (a / noise).log10() < 14.0,
                                "{scen} {snr} {label}: lost a spot of A = {a}"
                            );
                        }
                    }
                    assert!(bias.abs() <= 0.005, "{scen} {snr} {label}: bias {bias}");
                    assert!(rmse / crlb <= 1.3, "{scen} {snr} {label}: {}", rmse / crlb);
                }
            }
        }
    }
}
