//! `spot eval`: detections against ground truth.

use std::collections::BTreeMap;

use spot_core::Point;
use spot_core::eval::metrics::{Estimate, TruthPoint, evaluate_estimates};
use spot_core::eval::report::Table;
use spot_core::sim::truth::read_csv_file;
use spot_core::spot::Flags;

use crate::args::EvalArgs;
use crate::output::split_csv_line;
use crate::status::Status;

/// Reads the `frame`, `x`, `y` columns of a results CSV and, when present, the
/// `sigma_x`, `sigma_y` (empty = not reported), `flags` and `method` columns,
/// grouped by method.
fn read_results(path: &std::path::Path) -> Result<BTreeMap<String, Vec<Estimate>>, String> {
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
    let optional = |name: &str| cols.iter().position(|c| c.trim() == name);
    let cm = optional("method");
    let (csx, csy, cfl) = (optional("sigma_x"), optional("sigma_y"), optional("flags"));
    let mut out: BTreeMap<String, Vec<Estimate>> = BTreeMap::new();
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
        let sigma_of = |c: Option<usize>, what: &str| -> Result<Option<f64>, String> {
            match c.map(get).filter(|v| !v.is_empty()) {
                None => Ok(None),
                Some(v) => v.parse().map(Some).map_err(|_| bad(what)),
            }
        };
        let sigma = match (sigma_of(csx, "sigma_x")?, sigma_of(csy, "sigma_y")?) {
            (Some(sx), Some(sy)) => Some((sx, sy)),
            _ => None,
        };
        let flags: Flags = match cfl {
            Some(c) => get(c)
                .parse()
                .map_err(|e: spot_core::Error| format!("{}: {e}", bad("flags")))?,
            None => Flags::NONE,
        };
        out.entry(method).or_default().push(Estimate {
            frame,
            position: Point::new(x, y),
            sigma,
            flags,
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
    let mut results: BTreeMap<String, Vec<Estimate>> = BTreeMap::new();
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
        evaluations.push((
            "(no detections)".to_string(),
            evaluate_estimates(&truth, &[], a.gate),
        ));
    }
    for (method, found) in &results {
        evaluations.push((method.clone(), evaluate_estimates(&truth, found, a.gate)));
    }
    if a.markdown {
        println!("{MARKDOWN_HEADER}");
        for (m, e) in &evaluations {
            println!("{}", markdown_row(m, e));
        }
    } else if a.json {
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
        let mut b = Table::new([
            "method",
            "crlb_x",
            "crlb_y",
            "rmse_r",
            "rmse_r/crlb_r",
            "with_sigma",
            "pull_std_x",
            "pull_std_y",
            "crowded",
            "fallback",
        ]);
        use spot_core::eval::report::{fmt_px, fmt_ratio};
        for (m, e) in &evaluations {
            let s = &e.errors;
            b.row([
                m.clone(),
                fmt_px(s.crlb_x),
                fmt_px(s.crlb_y),
                fmt_px(s.rmse_r),
                fmt_ratio(s.ratio()),
                e.pulls.n.to_string(),
                fmt_ratio(e.pulls.std_x),
                fmt_ratio(e.pulls.std_y),
                fmt_percent(e.flags.crowded),
                fmt_percent(e.flags.fallback),
            ]);
        }
        println!();
        print!("{b}");
    }
    Ok(Status::Ok)
}

/// The columns of `--markdown` (and of docs/accuracy.md).
pub const MARKDOWN_HEADER: &str = "| method | found / truth | recall | precision | bias x, y (px) | RMSE x, y (px) | CRLB x, y (px) | RMSE/CRLB x, y | pull std x, y | crowded | fallback |\n|---|---|---|---|---|---|---|---|---|---|---|";

/// One Markdown row of [`MARKDOWN_HEADER`].
fn markdown_row(method: &str, e: &spot_core::eval::metrics::Evaluation) -> String {
    use spot_core::eval::report::{fmt_px, fmt_ratio};
    let s = &e.errors;
    let pair = |a: String, b: String| format!("{a}, {b}");
    format!(
        "| {method} | {} / {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        e.n_found,
        e.n_truth,
        fmt_percent(e.recall),
        fmt_percent(e.precision),
        pair(fmt_px(s.x.bias), fmt_px(s.y.bias)),
        pair(fmt_px(s.x.rmse), fmt_px(s.y.rmse)),
        pair(fmt_px(s.crlb_x), fmt_px(s.crlb_y)),
        pair(fmt_ratio(s.ratio_x()), fmt_ratio(s.ratio_y())),
        pair(fmt_ratio(e.pulls.std_x), fmt_ratio(e.pulls.std_y)),
        fmt_percent(e.flags.crowded),
        fmt_percent(e.flags.fallback),
    )
}

/// A fraction as a percentage with one decimal (`-` for NaN).
fn fmt_percent(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}%", 100.0 * v)
    } else {
        "-".into()
    }
}
