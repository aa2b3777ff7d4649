//! The adaptive path on data it was not designed for: faint unsaturated
//! Gaussian spots (paper 2's scenario), noise-only frames, real star fields.
//! A user who points `--method adaptive` at such frames expects every spot
//! found and nothing invented.

use spot_core::eval::report::Table;
use spot_core::method::MethodKind;
use spot_core::sim::scenarios::{PAPER2_SNR_DB, Scenario, ScenarioParams};

use crate::common::{locator_preset as locator, score_many as score};

#[test]
fn adaptive_finds_faint_gaussian_spots() {
    let mut t = Table::evaluation_header("paper2-snr, 16 spots/frame");
    let mut ad = locator(MethodKind::Adaptive, false);
    let mut ze = locator(MethodKind::Zernike, false);
    let mut ga = locator(MethodKind::Gauss, false);
    let mut worst = (f64::INFINITY, f64::INFINITY);
    for (k, snr) in PAPER2_SNR_DB.into_iter().enumerate() {
        let s = Scenario::by_name(
            "paper2-snr",
            ScenarioParams {
                seed: 300 + k as u64,
                snr_db: Some(snr),
                spots_per_frame: Some(16),
                ..ScenarioParams::default()
            },
        )
        .unwrap();
        let ev = score(&s, 0..20, &mut [ad.as_mut(), ze.as_mut(), ga.as_mut()], 2.0);
        for (name, e) in ["adaptive", "zernike", "gauss"].iter().zip(&ev) {
            t.evaluation_row(&format!("{snr} dB {name}"), e);
        }
        worst.0 = worst.0.min(ev[0].recall).min(ev[1].recall);
        worst.1 = worst.1.min(ev[0].precision).min(ev[1].precision);
    }
    println!("{t}");
    assert!(worst.0 >= 0.99, "adaptive/zernike recall {:.4}", worst.0);
    assert!(worst.1 >= 0.99, "adaptive/zernike precision {:.4}", worst.1);
}
