//! `spot eval`: detections against ground truth.

use std::collections::BTreeMap;

use spot_core::Point;
use spot_core::eval::metrics::{FoundPoint, TruthPoint, evaluate};
use spot_core::eval::report::Table;
use spot_core::sim::truth::read_csv_file;

use crate::args::EvalArgs;
use crate::output::split_csv_line;
use crate::status::Status;

/// Reads the `frame`, `x`, `y`, `method` columns of a results CSV, grouped by method.
fn read_results(path: &std::path::Path) -> Result<BTreeMap<String, Vec<FoundPoint>>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines().enumerate();
    let (_, header) = lines
        .next()
        .ok_or_else(|| format!("{} is empty", path.display()))?;
    let cols = split_csv_line(header);
    let col = |name: &str| {
        cols.iter().position(|c| c.trim() == name).ok_or_else(|| {
            format!(
                "{} has no `{name}` column (is it a `spot detect` CSV?)",
                path.display()
            )
        })
    };
    let (cf, cx, cy) = (col("frame")?, col("x")?, col("y")?);
    let cm = cols.iter().position(|c| c.trim() == "method");
    let mut out: BTreeMap<String, Vec<FoundPoint>> = BTreeMap::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f = split_csv_line(line);
        let get = |c: usize| f.get(c).map(|s| s.trim()).unwrap_or("");
        let bad = |what: &str| format!("{}, line {}: bad {what}", path.display(), i + 1);
        let frame: usize = get(cf).parse().map_err(|_| bad("frame"))?;
        let x: f64 = get(cx).parse().map_err(|_| bad("x"))?;
        let y: f64 = get(cy).parse().map_err(|_| bad("y"))?;
        let method = cm
            .map(|c| get(c).to_string())
            .unwrap_or_else(|| "results".into());
        out.entry(method).or_default().push(FoundPoint {
            frame,
            position: Point::new(x, y),
        });
    }
    Ok(out)
}

pub fn run(a: EvalArgs) -> Result<Status, String> {
    if !(a.gate.is_finite() && a.gate > 0.0) {
        return Err(format!(
            "--gate must be a positive number of pixels, not {}",
            a.gate
        ));
    }
    let truth_rows = read_csv_file(&a.truth).map_err(|e| e.to_string())?;
    let truth: Vec<TruthPoint> = truth_rows
        .iter()
        .map(|t| TruthPoint {
            frame: t.frame,
            id: t.id,
            position: Point::new(t.x, t.y),
            crlb: Some((t.crlb_x, t.crlb_y)),
        })
        .collect();
    let mut results: BTreeMap<String, Vec<FoundPoint>> = BTreeMap::new();
    for path in &a.results {
        for (method, found) in read_results(path)? {
            if results.contains_key(&method) {
                return Err(format!(
                    "method `{method}` appears in more than one results file ({}); evaluate them separately",
                    path.display()
                ));
            }
            results.insert(method, found);
        }
    }
    let mut evaluations = Vec::new();
    if results.is_empty() {
        evaluations.push(("(no detections)".to_string(), evaluate(&truth, &[], a.gate)));
    }
    for (method, found) in &results {
        evaluations.push((method.clone(), evaluate(&truth, found, a.gate)));
    }
    if a.json {
        let v: Vec<_> = evaluations
            .iter()
            .map(|(m, e)| serde_json::json!({ "method": m, "evaluation": e }))
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&v).expect("serialisable")
        );
    } else {
        let mut t = Table::evaluation_header("method").with_title(format!(
            "{} vs {} (gate {} px; errors = estimate − truth, px; CRLB = RMS of per-spot bounds)",
            a.results
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            a.truth.display(),
            a.gate
        ));
        for (m, e) in &evaluations {
            t.evaluation_row(m, e);
        }
        print!("{t}");
        let mut b = Table::new(["method", "crlb_x", "crlb_y", "rmse_r", "rmse_r/crlb_r"]);
        for (m, e) in &evaluations {
            let s = &e.errors;
            b.row([
                m.clone(),
                spot_core::eval::report::fmt_px(s.crlb_x),
                spot_core::eval::report::fmt_px(s.crlb_y),
                spot_core::eval::report::fmt_px(s.rmse_r),
                spot_core::eval::report::fmt_ratio(s.ratio()),
            ]);
        }
        println!();
        print!("{b}");
    }
    Ok(Status::Ok)
}
