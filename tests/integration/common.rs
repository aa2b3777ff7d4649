//! Helpers shared by the integration tests: real-data lookup, scoring a set of
//! locators on a simulated scenario against its truth and numerical CRLB.

#![allow(dead_code)]

use std::path::PathBuf;

use spot_core::Locator;
use spot_core::eval::metrics::{Evaluation, FoundPoint, TruthPoint, evaluate};
use spot_core::method::{self, MethodConfig, MethodKind};
use spot_core::sim::scenarios::Scenario;
use spot_core::sim::truth::TruthRow;

/// `../shared/data/real/<name>` relative to the repository root, or `None`
/// (with a printed message) when the data are not there.
pub fn data_dir(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/real")).join(name);
    if p.is_dir() {
        Some(p)
    } else {
        println!("SKIPPED: real-data folder {} not found", p.display());
        None
    }
}

/// The truth row as an evaluation point with its CRLB.
pub fn truth_point(t: &TruthRow) -> TruthPoint {
    TruthPoint {
        frame: t.frame,
        id: t.id,
        position: spot_core::geom::Point::new(t.x, t.y),
        crlb: Some((t.crlb_x, t.crlb_y)),
    }
}

/// A locator by name with the corrected defaults, or the paper preset.
pub fn locator(kind: MethodKind, paper_exact: bool) -> Box<dyn Locator> {
    let c = if paper_exact { MethodConfig::paper_exact(kind) } else { MethodConfig::default_for(kind) };
    method::build(&c).expect("method builds")
}

/// Renders `frames` frames of `scenario` once and runs every locator on each;
/// returns one evaluation per locator (matching gate `gate` px).
pub fn score(scenario: &Scenario, frames: std::ops::Range<usize>, locators: &mut [&mut dyn Locator], gate: f64) -> Vec<Evaluation> {
    let mut truth = Vec::new();
    let mut found: Vec<Vec<FoundPoint>> = vec![Vec::new(); locators.len()];
    for i in frames {
        let (frame, rows) = scenario.frame(i).expect("frame renders");
        truth.extend(rows.iter().map(truth_point));
        for (k, loc) in locators.iter_mut().enumerate() {
            let det = loc.locate(frame.view(), None).expect("locate");
            found[k].extend(det.spots.iter().map(|s| FoundPoint { frame: i, position: s.center() }));
        }
    }
    found.iter().map(|f| evaluate(&truth, f, gate)).collect()
}
