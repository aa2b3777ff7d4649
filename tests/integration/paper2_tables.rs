//! Paper 2, Tables 1–3, reproduced on the simulator's `paper2-snr` and
//! `paper2-flicker` scenarios (fixed seeds) and scored with `eval::metrics`.
//!
//! For each SNR of the paper (15–25 dB, SNR = 20·log10(A/s)) and each method —
//! the FPGA path with the corrected defaults (`fpga`), as printed
//! (`fpga paper_exact`), the fixed-point model (`fpga-fixed`), and the baselines
//! `gauss` and `centroid` built from `MethodConfig::default_for` — the tables
//! give the std per axis (the paper's only metric) next to the paper's value,
//! and alongside it the bias, the RMSE over uniformly random sub-pixel positions,
//! and RMSE/CRLB against two bounds:
//!
//! * **CRLB 6×6**: the bound of the 6×6 window the FPGA path fits (amplitude,
//!   background and σ free), the RMS over the first 256 spots of each run (the
//!   bound depends mildly on the sub-pixel phase); the target of the issue.
//! * **CRLB full**: the truth's own bound over the spot's whole support
//!   (`TruthRow::crlb_x/y`, per spot), what a method free to use every pixel
//!   could reach.
//!
//! Then the repeatability set-up (`static_position`: the same positions in
//! every frame, std over frames — what Table 1 measured), which hides the bias.

use spot_core::eval::matching::match_points;
use spot_core::eval::metrics::{ErrorAccumulator, ErrorStats, FoundPoint, TruthPoint, evaluate};
use spot_core::eval::report::Table;
use spot_core::fpga::{FpgaParams, FpgaReference};
use spot_core::geom::Point;
use spot_core::geom::Rect;
use spot_core::locator::{Locator, SequenceLocator};
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::sim::crlb::crlb_for_spot;
use spot_core::sim::scenarios::{PAPER2_SNR_DB, Scenario, ScenarioParams};
use spot_core::spot::MethodKind;

/// Paper 2 Table 1: std x, y of the proposed method (px).
const TABLE1: [(f64, f64); 5] = [
    (0.143, 0.141),
    (0.107, 0.113),
    (0.086, 0.085),
    (0.038, 0.035),
    (0.017, 0.017),
];
/// Table 2: mean std of the Gaussian fit and of the grey centroid.
const TABLE2: [(f64, f64); 5] = [
    (0.279, 0.228),
    (0.197, 0.195),
    (0.121, 0.168),
    (0.092, 0.146),
    (0.074, 0.131),
];
/// Table 3 (flicker): mean std of the proposed method, Gaussian fit, centroid.
const TABLE3: [(f64, f64, f64); 5] = [
    (0.153, 0.301, 0.262),
    (0.119, 0.214, 0.224),
    (0.092, 0.132, 0.193),
    (0.039, 0.099, 0.168),
    (0.018, 0.080, 0.151),
];

/// Spots per frame (one per 32×32 cell: 128×128 frames).
const SPOTS: usize = 16;
/// Frames of the methods whose bias and bound are asserted (6400 spots,
/// 12 800 pooled errors per SNR: the standard error of the bias is
/// ≤ 0.0017 px even at 15 dB).
const FRAMES_ASSERTED: usize = 400;
/// Frames of the methods only reported (1600 spots: std to ±2 %).
const FRAMES_REPORTED: usize = 100;

struct Method {
    label: &'static str,
    locator: Box<dyn Locator>,
    frames: usize,
}

fn methods() -> Vec<Method> {
    let build = |c: MethodConfig| registry::build(&c).expect("registry configs build");
    vec![
        Method {
            label: "fpga",
            locator: build(MethodConfig::default_for(MethodKind::Fpga)),
            frames: FRAMES_ASSERTED,
        },
        Method {
            label: "fpga-fixed",
            locator: build(MethodConfig::default_for(MethodKind::FpgaFixed)),
            frames: FRAMES_ASSERTED,
        },
        Method {
            label: "fpga paper_exact",
            locator: build(MethodConfig::paper_exact(MethodKind::Fpga)),
            frames: FRAMES_REPORTED,
        },
        Method {
            label: "gauss",
            locator: build(MethodConfig::default_for(MethodKind::Gauss)),
            frames: FRAMES_REPORTED,
        },
        Method {
            label: "centroid",
            locator: build(MethodConfig::default_for(MethodKind::Centroid)),
            frames: FRAMES_REPORTED,
        },
    ]
}

#[derive(Default)]
struct Score {
    /// Errors with the 6×6 bound.
    win: ErrorAccumulator,
    /// The same errors with the whole-support bound.
    full: ErrorAccumulator,
    truths: usize,
    spurious: usize,
    /// Amplitudes of the truths with no detection within the gate.
    missed: Vec<f64>,
}

impl Score {
    fn stats(&self) -> (ErrorStats, ErrorStats) {
        (self.win.stats(), self.full.stats())
    }

    /// Pooled x/y bias and its standard error.
    fn bias(&self) -> (f64, f64) {
        let s = self.win.stats();
        let bias = 0.5 * (s.x.bias + s.y.bias);
        let var = 0.5 * (s.x.std * s.x.std + s.y.std * s.y.std);
        (bias, (var / (2 * s.n) as f64).sqrt())
    }

    /// RMSE over both axes.
    fn rmse(&self) -> f64 {
        self.win.stats().rmse_r / std::f64::consts::SQRT_2
    }
}

fn scenario(name: &str, snr: f64, seed: u64, static_position: bool, frames: usize) -> Scenario {
    Scenario::by_name(
        name,
        ScenarioParams {
            seed,
            snr_db: Some(snr),
            spots_per_frame: Some(SPOTS),
            frames: Some(frames),
            static_position,
            ..ScenarioParams::default()
        },
    )
    .expect("paper-2 scenario")
}

/// The RMS 6×6-window bound over the first 256 spots of the scenario.
fn crlb_6x6(s: &Scenario) -> f64 {
    let mut sum = 0.0;
    let mut n = 0;
    'frames: for i in 0..s.len() {
        for spec in &s.scene(i).spots {
            let w = Rect::new(
                spec.x.floor() as usize - 2,
                spec.y.floor() as usize - 2,
                6,
                6,
            );
            let c = crlb_for_spot(spec, s.sensor(), Some(w));
            sum += c.sigma_x * c.sigma_x + c.sigma_y * c.sigma_y;
            n += 2;
            if n >= 512 {
                break 'frames;
            }
        }
    }
    (sum / n as f64).sqrt()
}

/// Runs every method over the scenario's frames (each over its first
/// `m.frames` frames) and scores them.
fn run(s: &Scenario, methods: &mut [Method], crlb6: f64) -> Vec<Score> {
    let mut scores: Vec<Score> = methods.iter().map(|_| Score::default()).collect();
    for i in 0..s.len() {
        let (frame, truth) = s.frame(i).expect("frame");
        let tp: Vec<Point> = truth.iter().map(|t| Point::new(t.x, t.y)).collect();
        for (m, sc) in methods.iter_mut().zip(scores.iter_mut()) {
            if i >= m.frames {
                continue;
            }
            let det = m.locator.locate(frame.view(), None).expect("locate");
            let found: Vec<Point> = det.spots.iter().map(|sp| sp.center()).collect();
            let matching = match_points(&tp, &found, 1.5);
            sc.truths += truth.len();
            sc.spurious += matching.spurious.len();
            sc.missed
                .extend(matching.missed.iter().map(|&t| truth[t].amplitude));
            for (t, f) in matching.pairs {
                let d = found[f] - tp[t];
                sc.win.push(d.x, d.y, Some((crlb6, crlb6)));
                sc.full
                    .push(d.x, d.y, Some((truth[t].crlb_x, truth[t].crlb_y)));
            }
        }
    }
    scores
}

fn f4(v: f64) -> String {
    format!("{v:.4}")
}

fn f3(v: f64) -> String {
    format!("{v:.3}")
}

#[test]
fn paper2_tables_1_to_3() {
    let mut all = Vec::new();
    for (scen, table) in [("paper2-snr", "Tables 1-2"), ("paper2-flicker", "Table 3")] {
        let mut t = Table::new([
            "SNR dB", "method", "paper std", "std_x", "std_y", "bias_x", "bias_y", "RMSE",
            "CRLB6x6", "/CRLB6x6", "CRLBfull", "/CRLBfull", "found %",
        ])
        .with_title(format!(
            "paper 2 {table} on `{scen}` ({SPOTS} spots/frame; {FRAMES_ASSERTED} frames for fpga and fpga-fixed, \
             {FRAMES_REPORTED} for the others; errors over uniformly random sub-pixel positions)"
        ));
        for (k, &snr) in PAPER2_SNR_DB.iter().enumerate() {
            let s = scenario(scen, snr, 400 + k as u64, false, FRAMES_ASSERTED);
            let crlb6 = crlb_6x6(&s);
            let mut ms = methods();
            let scores = run(&s, &mut ms, crlb6);
            for (m, sc) in ms.iter().zip(&scores) {
                let (w, f) = sc.stats();
                let paper = match (scen, m.label) {
                    ("paper2-snr", "gauss") => format!("{:.3}", TABLE2[k].0),
                    ("paper2-snr", "centroid") => format!("{:.3}", TABLE2[k].1),
                    ("paper2-snr", _) => format!("{:.3}/{:.3}", TABLE1[k].0, TABLE1[k].1),
                    (_, "gauss") => format!("{:.3}", TABLE3[k].1),
                    (_, "centroid") => format!("{:.3}", TABLE3[k].2),
                    _ => format!("{:.3}", TABLE3[k].0),
                };
                t.row([
                    format!("{snr:.1}"),
                    m.label.to_string(),
                    paper,
                    f4(w.x.std),
                    f4(w.y.std),
                    format!("{:+.4}", w.x.bias),
                    format!("{:+.4}", w.y.bias),
                    f4(sc.rmse()),
                    f4(crlb6),
                    f3(sc.rmse() / crlb6),
                    f4(f.crlb_x.hypot(f.crlb_y) / std::f64::consts::SQRT_2),
                    f3(f.ratio()),
                    format!("{:.2}", 100.0 * w.n as f64 / sc.truths as f64),
                ]);
            }
            all.push((
                scen,
                snr,
                ms.iter().map(|m| m.label).collect::<Vec<_>>(),
                scores,
                crlb6,
            ));
        }
        println!("{t}");
    }

    // The claims of issue 4 for the corrected default (and its fixed-point model).
    for (scen, snr, labels, scores, crlb6) in &all {
        for (label, sc) in labels.iter().zip(scores) {
            if !label.starts_with("fpga") || label.contains("paper") {
                continue;
            }
            let (bias, se) = sc.bias();
            // The test can see a 0.005 px bias: its standard error is well below.
            assert!(
                se * 2.5 <= 0.005,
                "{scen} {snr} {label}: too few spots (se {se})"
            );
            assert!(
                bias.abs() <= 0.005,
                "{scen} {snr} dB {label}: |bias| {bias:+.4} (se {se:.4}) > 0.005 px"
            );
            let ratio = sc.rmse() / crlb6;
            assert!(
                ratio <= 1.3,
                "{scen} {snr} dB {label}: RMSE/CRLB6x6 {ratio:.3} > 1.3"
            );
            if *scen == "paper2-snr" {
                // Every spot at A/s ≥ 15 dB is found (≥ 99.9 %), nothing spurious.
                assert!(
                    sc.missed.len() * 1000 <= sc.truths,
                    "{scen} {snr} {label}: {} of {} lost",
                    sc.missed.len(),
                    sc.truths
                );
            } else {
                // Flicker amplitudes go down to 120 DN (A/s 1.6 dB under the
                // nominal SNR). At 15 dB `paper2-snr` (A = 145 DN) loses no spot, so
                // a lost flicker spot must be fainter than that: A/s < 15 dB, i.e.
                // below the floor of the paper's tables (measured: 10 of 6400 at
                // 15 dB, A = 121…137 DN = 13.4…14.5 dB; none at ≥ 17.5 dB).
                let noise = 145.0 / 10f64.powf(snr / 20.0);
                let db: Vec<f64> = sc
                    .missed
                    .iter()
                    .map(|a| 20.0 * (a / noise).log10())
                    .collect();
                if !db.is_empty() {
                    println!(
                        "{scen} {snr} dB {label}: lost {} of {}, A/s {:?} dB",
                        db.len(),
                        sc.truths,
                        db.iter().map(|d| format!("{d:.1}")).collect::<Vec<_>>()
                    );
                }
                for d in &db {
                    assert!(
                        *d < 15.0,
                        "{scen} {snr} {label}: lost a spot of A/s = {d:.1} dB"
                    );
                }
                assert!(
                    sc.missed.len() * 200 <= sc.truths,
                    "{scen} {snr} {label}: {} of {} lost (> 0.5 %)",
                    sc.missed.len(),
                    sc.truths
                );
            }
            assert!(
                sc.spurious * 1000 <= sc.truths,
                "{scen} {snr} {label}: {} spurious",
                sc.spurious
            );
        }
        // Where the printed method lands: above the bound, worse than the default.
        let rmse = |l: &str| scores[labels.iter().position(|x| *x == l).expect("label")].rmse();
        assert!(
            rmse("fpga paper_exact") > rmse("fpga"),
            "{scen} {snr}: paper_exact {} vs default {}",
            rmse("fpga paper_exact"),
            rmse("fpga")
        );
    }
}

/// Table 1's own set-up: the same positions in every frame, std over frames
/// (eq. 34-style repeatability), single-frame and sequence mode.
#[test]
fn paper2_table1_repeatability_setup() {
    let mut t = Table::new([
        "SNR dB", "method", "mode", "Table 1 x/y", "repeat std", "RMSE", "CRLB6x6", "repeat/CRLB", "RMSE/CRLB",
    ])
    .with_title(
        "paper 2 Table 1 set-up: 16 static positions, 200 frames; `repeat std` = mean over spots and axes of the \
         std over frames (the paper's metric), `RMSE` includes each position's bias",
    );
    for (k, &snr) in PAPER2_SNR_DB.iter().enumerate() {
        let s = scenario("paper2-snr", snr, 900 + k as u64, true, 200);
        let crlb6 = crlb_6x6(&s);
        for (label, params) in [
            ("fpga", FpgaParams::default()),
            ("fpga paper_exact", FpgaParams::paper_exact()),
        ] {
            for sequence in [false, true] {
                let mut m = FpgaReference::new(params.clone()).expect("valid");
                let (mut truth, mut found) = (Vec::new(), Vec::new());
                for i in 0..s.len() {
                    let (frame, rows) = s.frame(i).expect("frame");
                    let det = if sequence {
                        m.process_frame(frame.view(), None)
                    } else {
                        m.locate(frame.view(), None)
                    }
                    .expect("fpga");
                    truth.extend(rows.iter().map(|r| TruthPoint {
                        frame: i,
                        id: r.id,
                        position: Point::new(r.x, r.y),
                        crlb: Some((crlb6, crlb6)),
                    }));
                    found.extend(det.spots.iter().map(|sp| FoundPoint {
                        frame: i,
                        position: sp.center(),
                    }));
                }
                let ev = evaluate(&truth, &found, 1.5);
                let rmse = ev.errors.rmse_r / std::f64::consts::SQRT_2;
                t.row([
                    format!("{snr:.1}"),
                    label.to_string(),
                    if sequence { "sequence" } else { "single" }.to_string(),
                    format!("{:.3}/{:.3}", TABLE1[k].0, TABLE1[k].1),
                    f4(ev.repeatability_eq34),
                    f4(rmse),
                    f4(crlb6),
                    f3(ev.repeatability_eq34 / crlb6),
                    f3(rmse / crlb6),
                ]);
                assert!(
                    ev.recall > 0.99 || label.contains("paper"),
                    "{label} {snr}: recall {}",
                    ev.recall
                );
                if label == "fpga" {
                    // No unbiased estimator beats the bound; 200 frames pin the std to ±5 %.
                    assert!(
                        ev.repeatability_eq34 / crlb6 > 0.85,
                        "{snr} dB {label}: repeatability {} below the bound {crlb6}",
                        ev.repeatability_eq34
                    );
                }
            }
        }
    }
    println!("{t}");
}
