//! Paper 1 Fig. 8: centre error against disc diameter (8–15 px) at three noise
//! levels, for the adaptive path, its printed form, the paper's stages without
//! our disc refinement, the traditional Zernike baseline, the Gaussian fit and
//! the grey centroid — on the simulator's `paper1-discs` (9 over-exposed discs
//! per frame at uniformly random sub-pixel positions) against the truth's
//! numerical Cramér–Rao bound of the clipped disc model.

use spot_core::Locator;
use spot_core::adaptive::AdaptiveParams;
use spot_core::adaptive::disc_fit::DiscFitParams;
use spot_core::eval::report::{Table, fmt_px, fmt_ratio};
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::sim::scenarios::{NoiseLevel, Scenario, ScenarioParams};
use spot_core::spot::MethodKind;

use crate::common::score_many as score;

/// Frames per (diameter, noise) cell: 9 discs each, x and y errors, n = 72
/// per axis and cell (3 standard errors of the bias stay below 0.005 px up to
/// a std of 0.0144 px; the worst cell has 0.0116). Measured: worst axis
/// RMSE/CRLB 1.39, mean of the cells 1.10; with 16 frames (twice the runtime)
/// 1.245 and 1.089 — the worst axis is the one most subject to sampling noise
/// (an RMSE from n = 72 is known to about ±8 %).
const FRAMES: usize = 8;

#[test]
fn fig8_error_against_diameter() {
    let stages = AdaptiveParams {
        refine: DiscFitParams::paper_exact(),
        ..AdaptiveParams::default()
    };
    let mut methods: Vec<(&str, Box<dyn Locator>)> = vec![
        (
            "adaptive",
            registry::build(&MethodConfig::default_for(MethodKind::Adaptive)).unwrap(),
        ),
        (
            "stages",
            registry::build(&MethodConfig::Adaptive(stages)).unwrap(),
        ),
        (
            "printed",
            registry::build(&MethodConfig::paper_exact(MethodKind::Adaptive)).unwrap(),
        ),
        (
            "zernike",
            registry::build(&MethodConfig::default_for(MethodKind::Zernike)).unwrap(),
        ),
        (
            "gauss",
            registry::build(&MethodConfig::default_for(MethodKind::Gauss)).unwrap(),
        ),
        (
            "centroid",
            registry::build(&MethodConfig::default_for(MethodKind::Centroid)).unwrap(),
        ),
    ];
    let mut summary = Table::new([
        "noise", "D", "crlb", "adaptive", "ratio", "stages", "printed", "zernike", "gauss", "centroid",
    ])
    .with_title("Fig. 8 summary: radial-axis RMSE per method (px), pooled x/y; ratio = adaptive RMSE / CRLB");
    let mut failures = Vec::new();
    let mut worst_ratio: f64 = 0.0;
    let mut sum_ratio = 0.0;
    let mut cells = 0;
    for (ni, noise) in [NoiseLevel::Low, NoiseLevel::Mid, NoiseLevel::High]
        .into_iter()
        .enumerate()
    {
        let mut table =
            Table::accuracy_header("D / method").with_title(format!("Fig. 8, noise {noise:?}"));
        for d in 8..=15 {
            let scenario = Scenario::by_name(
                "paper1-discs",
                ScenarioParams {
                    seed: 800 + 10 * ni as u64 + d,
                    diameter: Some(d as f64),
                    noise,
                    ..ScenarioParams::default()
                },
            )
            .unwrap();
            let mut locs: Vec<&mut dyn Locator> = methods
                .iter_mut()
                .map(|(_, l)| l.as_mut() as &mut dyn Locator)
                .collect();
            let ev = score(&scenario, 0..FRAMES, &mut locs, 2.0);
            for ((name, _), e) in methods.iter().zip(&ev) {
                table.accuracy_row(&format!("{d} {name}"), &e.errors);
            }
            let rms = |e: &spot_core::eval::metrics::Evaluation| {
                ((e.errors.x.rmse.powi(2) + e.errors.y.rmse.powi(2)) / 2.0).sqrt()
            };
            let a = &ev[0];
            let crlb = ((a.errors.crlb_x.powi(2) + a.errors.crlb_y.powi(2)) / 2.0).sqrt();
            let ratio = rms(a) / crlb;
            worst_ratio = worst_ratio.max(a.errors.ratio_x()).max(a.errors.ratio_y());
            sum_ratio += ratio;
            cells += 1;
            summary.row([
                format!("{noise:?}"),
                d.to_string(),
                fmt_px(crlb),
                fmt_px(rms(a)),
                fmt_ratio(ratio),
                fmt_px(rms(&ev[1])),
                fmt_px(rms(&ev[2])),
                fmt_px(rms(&ev[3])),
                fmt_px(rms(&ev[4])),
                fmt_px(rms(&ev[5])),
            ]);
            // What issue 3 asserts, per cell.
            let n = a.errors.n as f64;
            let cell = format!("{noise:?} D={d}");
            if a.recall < 1.0 || a.precision < 1.0 {
                failures.push(format!(
                    "{cell}: adaptive recall {} precision {}",
                    a.recall, a.precision
                ));
            }
            for (axis, s, r) in [
                ("x", a.errors.x, a.errors.ratio_x()),
                ("y", a.errors.y, a.errors.ratio_y()),
            ] {
                if r > 2.0 {
                    failures.push(format!("{cell}: adaptive RMSE/CRLB {axis} = {r:.3} > 2"));
                }
                // The bias test has power: three standard errors fit well inside 0.005 px.
                let se = s.std / n.sqrt();
                assert!(
                    3.0 * se < 0.005,
                    "{cell}: too few samples for the bias test (SE {se:.5})"
                );
                if s.bias.abs() > 0.005 {
                    failures.push(format!(
                        "{cell}: adaptive bias {axis} = {:+.5} px (SE {se:.5})",
                        s.bias
                    ));
                }
            }
            if rms(a) >= rms(&ev[3]) {
                failures.push(format!(
                    "{cell}: adaptive RMSE {:.5} not below zernike {:.5}",
                    rms(a),
                    rms(&ev[3])
                ));
            }
        }
        println!("{table}");
    }
    println!("{summary}");
    println!(
        "adaptive RMSE/CRLB: worst axis {worst_ratio:.3}, mean over the 24 cells {:.3} (goal 1.3, bound asserted 2.0)",
        sum_ratio / cells as f64
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
