//! Shared helpers of the integration tests: run a method over a simulated
//! scenario and score it with `eval::metrics` against the truth's Cramér–Rao bounds.

use spot_core::eval::metrics::{Evaluation, FoundPoint, TruthPoint, evaluate};
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::sim::scenarios::{Scenario, ScenarioParams};
use spot_core::sim::truth::TruthRow;
use spot_core::spot::MethodKind;
use spot_core::{Detections, Locator, Point};

/// The truth rows as evaluation inputs (with their whole-support CRLB).
pub fn truth_points(rows: &[TruthRow]) -> Vec<TruthPoint> {
    rows.iter()
        .map(|t| TruthPoint {
            frame: t.frame,
            id: t.id,
            position: Point::new(t.x, t.y),
            crlb: Some((t.crlb_x, t.crlb_y)),
        })
        .collect()
}

/// One frame's detections as evaluation inputs.
pub fn found_points(frame: usize, d: &Detections) -> Vec<FoundPoint> {
    d.spots
        .iter()
        .map(|s| FoundPoint {
            frame,
            position: s.center(),
        })
        .collect()
}

/// Runs `locator` over frames `0..frames` of a scenario and evaluates it
/// (one-to-one matching within `gate` px).
pub fn score(
    scenario: &Scenario,
    frames: usize,
    locator: &mut dyn Locator,
    gate: f64,
) -> Evaluation {
    let mut truth = Vec::new();
    let mut found = Vec::new();
    for i in 0..frames {
        let (frame, rows) = scenario.frame(i).expect("scenario frame");
        let d = locator.locate(frame.view(), None).expect("locate");
        truth.extend(truth_points(&rows));
        found.extend(found_points(i, &d));
    }
    evaluate(&truth, &found, gate)
}

/// A scenario by name (panics with the error on bad parameters: a test bug).
pub fn scenario(name: &str, params: ScenarioParams) -> Scenario {
    Scenario::by_name(name, params).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A method's default locator.
pub fn locator(kind: MethodKind) -> Box<dyn Locator> {
    registry::build(&MethodConfig::default_for(kind)).expect("default configuration builds")
}

/// A method's paper-as-printed preset (`paper_exact = true`) or its defaults.
pub fn locator_preset(kind: MethodKind, paper_exact: bool) -> Box<dyn Locator> {
    let c = if paper_exact {
        MethodConfig::paper_exact(kind)
    } else {
        MethodConfig::default_for(kind)
    };
    registry::build(&c).expect("method builds")
}

/// Renders frames `frames` of `scenario` once and runs every locator on each;
/// returns one evaluation per locator (matching gate `gate` px).
pub fn score_many(
    scenario: &Scenario,
    frames: std::ops::Range<usize>,
    locators: &mut [&mut dyn Locator],
    gate: f64,
) -> Vec<Evaluation> {
    let mut truth = Vec::new();
    let mut found: Vec<Vec<FoundPoint>> = vec![Vec::new(); locators.len()];
    for i in frames {
        let (frame, rows) = scenario.frame(i).expect("frame renders");
        truth.extend(truth_points(&rows));
        for (k, loc) in locators.iter_mut().enumerate() {
            let det = loc.locate(frame.view(), None).expect("locate");
            found[k].extend(found_points(i, &det));
        }
    }
    found.iter().map(|f| evaluate(&truth, f, gate)).collect()
}

/// `../shared/data/real/<name>` relative to the repository root, or `None`
/// when the data are not there: the test is then skipped visibly (a
/// `SKIPPED (reason)` line straight to stderr, past the harness's capture), and
/// with `SPOT_REQUIRE_REAL_DATA=1` (CI, `.ci/run`) it fails instead. The same
/// rule as spot-core's `testutil::real_data`.
pub fn data_dir(name: &str) -> Option<std::path::PathBuf> {
    let p = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/real"))
        .join(name);
    if p.is_dir() {
        return Some(p);
    }
    let reason = format!("real-data folder {} not found", p.display());
    let required = std::env::var("SPOT_REQUIRE_REAL_DATA").is_ok_and(|v| !v.is_empty() && v != "0");
    if required {
        panic!("{reason}, and SPOT_REQUIRE_REAL_DATA=1 requires it");
    }
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED ({reason})");
    None
}
