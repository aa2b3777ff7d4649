//! The adaptive path on data it was not designed for: faint unsaturated
//! Gaussian spots (paper 2's scenario), noise-only frames, real star fields.
//! A user who points `--method adaptive` at such frames expects every spot
//! found and nothing invented.

use spot_core::eval::report::Table;
use spot_core::sim::scenarios::{PAPER2_SNR_DB, Scenario, ScenarioParams};
use spot_core::spot::MethodKind;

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
        // Asserted for the adaptive path; the traditional Zernike baseline
        // (the paper's comparison method, step-model edges and a plain
        // least-squares circle) is printed: its edge fit on faint Gaussian
        // spots lands beyond the 2 px gate for a third of them at 15–17.5 dB.
        worst.0 = worst.0.min(ev[0].recall);
        worst.1 = worst.1.min(ev[0].precision);
        // No accuracy lost against the Gaussian fit on the same spots.
        let rmse = |e: &spot_core::eval::metrics::Evaluation| {
            (e.errors.x.rmse.powi(2) + e.errors.y.rmse.powi(2)).sqrt()
        };
        assert!(
            rmse(&ev[0]) <= 1.05 * rmse(&ev[2]),
            "{snr} dB: adaptive {} vs gauss {}",
            rmse(&ev[0]),
            rmse(&ev[2])
        );
    }
    println!("{t}");
    assert!(worst.0 >= 0.99, "adaptive recall {:.4}", worst.0);
    assert!(worst.1 >= 0.99, "adaptive precision {:.4}", worst.1);
}

/// Real star fields: the adaptive path should find every star the Gaussian
/// baseline (the full-frame detector + Gaussian fit) finds, at the same place
/// (target 99 %), and report little the baseline does not. tetra3: 8 TIFFs, 12-bit data shifted left by 4; cedar:
/// one 5 MP 8-bit scene at 10–100 ms exposure (bright stars saturate).
#[test]
fn adaptive_finds_the_stars_of_real_frames() {
    use spot_core::registry;
    use spot_core::registry::MethodConfig;
    let mut files = Vec::new();
    if let Some(dir) = crate::common::data_dir("tetra3-starfield") {
        let mut v: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "tiff"))
            .collect();
        v.sort();
        files.extend(v.into_iter().map(|p| (p, Some(4095u32 << 4))));
    }
    if let Some(dir) = crate::common::data_dir("cedar-exposure-series") {
        for ms in [10, 20, 50, 100] {
            files.push((dir.join(format!("test_5mp_g100_e{ms}ms.bmp")), None));
        }
    }
    let (mut base_total, mut both_total, mut extra_total, mut far_total) = (0, 0, 0, 0);
    for (path, sat) in &files {
        let frame = spot_core::io::load_frame(path).expect("real frame loads");
        let mut ca = MethodConfig::default_for(MethodKind::Adaptive);
        let mut cg = MethodConfig::default_for(MethodKind::Gauss);
        ca.set_saturation(*sat);
        cg.set_saturation(*sat);
        let da = registry::build(&ca)
            .unwrap()
            .locate(frame.view(), None)
            .unwrap();
        let dg = registry::build(&cg)
            .unwrap()
            .locate(frame.view(), None)
            .unwrap();
        // Each baseline star: the nearest adaptive spot within 2 px.
        let mut offsets = Vec::new();
        for g in &dg.spots {
            let best = da
                .spots
                .iter()
                .map(|a| a.center().distance(g.center()))
                .fold(f64::INFINITY, f64::min);
            if best < 2.0 {
                offsets.push(best);
            }
        }
        let extra = da
            .spots
            .iter()
            .filter(|a| {
                !dg.spots
                    .iter()
                    .any(|g| g.center().distance(a.center()) < 2.0)
            })
            .count();
        offsets.sort_by(f64::total_cmp);
        let median = offsets.get(offsets.len() / 2).copied().unwrap_or(f64::NAN);
        println!(
            "{}: gauss {} stars, adaptive {} spots; {} of gauss's found by adaptive (median offset {median:.3} px), {extra} adaptive-only",
            path.file_name().unwrap().to_string_lossy(),
            dg.len(),
            da.len(),
            offsets.len()
        );
        far_total += dg
            .spots
            .iter()
            .filter(|g| {
                !da.spots
                    .iter()
                    .any(|a| a.center().distance(g.center()) < 5.0)
            })
            .count();
        base_total += dg.len();
        both_total += offsets.len();
        extra_total += extra;
    }
    if files.is_empty() {
        return;
    }
    let frac = both_total as f64 / base_total as f64;
    println!(
        "real frames: adaptive finds {both_total} of the baseline's {base_total} stars within 2 px ({:.1} %; target 99 %{}), {extra_total} adaptive-only spots; {far_total} baseline stars without an adaptive spot within 5 px",
        100.0 * frac,
        if frac >= 0.99 { ", met" } else { ", NOT met" }
    );
    // Measured: 1225 / 1233 = 99.4 % within 2 px, 9 adaptive-only spots, 3
    // baseline stars with no adaptive spot within 5 px. (Before a spot had
    // to lie on its matched-filter candidate: 94.5 %, 48 and 52 — faint
    // stars' Otsu blobs were noise patches beside them.)
    assert!(frac >= 0.99, "{both_total} of {base_total}");
    assert!(
        extra_total as f64 <= 0.01 * base_total as f64,
        "{extra_total} adaptive-only spots"
    );
    assert!(
        far_total as f64 <= 0.005 * base_total as f64,
        "{far_total} baseline stars far from any adaptive spot"
    );
}
