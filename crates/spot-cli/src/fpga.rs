//! `spot fpga`: the cycle / latency / frame-rate report, golden vectors of one
//! frame, and the bit-width audit of the fixed-point model over a scenario.

use spot_core::eval::report::Table;
use spot_core::fpga::cycles::{CycleParams, report};
use spot_core::fpga::datapath::audit::AuditReport;
use spot_core::fpga::{FpgaFixed, FpgaParams, vectors};
use spot_core::io::{ColourPolicy, load_frame_with};
use spot_core::locator::{Locator, SequenceLocator};
use spot_core::sim::scenarios::Scenario;

use crate::args::{FpgaArgs, FpgaAuditArgs, FpgaCommand, FpgaReportArgs, FpgaVectorsArgs};
use crate::simulate::scenario_params;
use crate::status::Status;

pub fn run(a: FpgaArgs) -> Result<Status, String> {
    match a.command {
        FpgaCommand::Report(r) => run_report(r),
        FpgaCommand::Vectors(v) => run_vectors(v),
        FpgaCommand::Audit(au) => run_audit(au),
    }
}

fn preset(paper_exact: bool) -> FpgaParams {
    if paper_exact {
        FpgaParams::paper_exact()
    } else {
        FpgaParams::default()
    }
}

fn run_report(a: FpgaReportArgs) -> Result<Status, String> {
    if a.width == 0 || a.height == 0 {
        return Err("--width and --height must be at least 1".into());
    }
    let params = CycleParams {
        clock_hz: a.clock_mhz * 1e6,
        lanes: a.lanes,
        h_blank: a.h_blank,
        v_blank: a.v_blank,
        fit_clock_hz: a.fit_clock_mhz * 1e6,
        fit_engines: a.fit_engines,
        ..CycleParams::default()
    };
    params.validate().map_err(|e| e.to_string())?;
    // The fit's shape (ROI side, passes) is the method's.
    let method = preset(a.paper_exact);
    let n = method.roi.size as u64;
    let passes = u64::from(method.fit.passes);
    let r = report(&params, a.width, a.height, a.spots, n, passes).map_err(|e| e.to_string())?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?
        );
        return Ok(Status::Ok);
    }
    let mut t = Table::new(["quantity", "value", "note"]).with_title(format!(
        "FPGA cycle model: {}x{} frame, {} MHz pixel clock, {} px/clk; fit {n}x{n} ROI, {passes} pass(es), {} MHz fit clock, {} engine(s)",
        a.width, a.height, a.clock_mhz, a.lanes, a.fit_clock_mhz, a.fit_engines
    ));
    t.row([
        "eq. (20) stream bound".to_string(),
        format!(
            "{:.2} ms / {:.0} fps",
            r.stream_bound_ms,
            r.stream_bound_fps.floor()
        ),
        format!(
            "W·H/(f·N); {:.1} frames/s, {} complete",
            r.stream_bound_fps,
            r.stream_bound_fps.floor()
        ),
    ]);
    t.row([
        "clocks per frame".to_string(),
        r.clocks_per_frame.to_string(),
        format!(
            "(⌈W/N⌉ + {}) · (H + {}) = {:.3} ms",
            a.h_blank, a.v_blank, r.frame_time_ms
        ),
    ]);
    t.row([
        "detector latency".to_string(),
        format!("{} clocks", r.detector_latency_clocks),
        format!(
            "one row + 2 groups + compare tree = {:.2} us",
            r.detector_latency_clocks as f64 / params.clock_hz * 1e6
        ),
    ]);
    t.row([
        "fit, one ROI".to_string(),
        format!("{} clocks", r.fit.total_clocks),
        format!(
            "{} samples + {} sigma + {} x {} per pass = {:.1} us",
            r.fit.samples_clocks,
            r.fit.sigma_clocks,
            r.fit.passes,
            r.fit.per_pass_clocks,
            r.fit_time_us
        ),
    ]);
    t.row([
        "ROI -> result".to_string(),
        format!("{:.1} us", r.roi_to_result_us),
        "clock-domain crossing + one fit".to_string(),
    ]);
    t.row([
        "fit capacity".to_string(),
        format!("{} spots/frame", r.fits_per_frame),
        "fits the engines finish in one frame time".to_string(),
    ]);
    t.row([
        format!("frame rate, {} spots", r.spots),
        format!("{:.1} fps", r.fps),
        if r.fit_limited {
            "fit-limited".to_string()
        } else {
            "stream-limited".to_string()
        },
    ]);
    print!("{t}");
    Ok(Status::Ok)
}

fn run_vectors(a: FpgaVectorsArgs) -> Result<Status, String> {
    let colour: ColourPolicy = a
        .colour
        .parse()
        .map_err(|e: spot_core::Error| e.to_string())?;
    let frame =
        load_frame_with(&a.frame, colour).map_err(|e| format!("{}: {e}", a.frame.display()))?;
    let name = if a.paper_exact { "paper" } else { "default" };
    let set = vectors::record(name, &[frame.view()], false).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
    let stem = a
        .frame
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("frame");
    let path = a.out.join(format!("{stem}.txt"));
    std::fs::write(&path, vectors::write(&set))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let f = &set.frames[0];
    eprintln!(
        "spot: wrote {} ({} preset): {} clocks, {} candidates, {} NMS survivors, {} fits, {} spots",
        path.display(),
        name,
        f.beats.len(),
        f.candidates.len(),
        f.survivors.len(),
        f.fits.len(),
        f.spots.len()
    );
    Ok(Status::Ok)
}

fn run_audit(a: FpgaAuditArgs) -> Result<Status, String> {
    let params = scenario_params(&a.options)?;
    let name = a.scenario.clone();
    let scenario = Scenario::by_name(&name, params).map_err(|e| e.to_string())?;
    let method = preset(a.paper_exact);
    // Single-frame detection and the sequence mode (tracks, predicted ROIs):
    // both drive the same datapath, through different ROIs.
    let mut single = FpgaFixed::new(method.clone()).map_err(|e| e.to_string())?;
    let mut sequence = FpgaFixed::new(method).map_err(|e| e.to_string())?;
    let (mut spots, mut fits) = (0usize, 0usize);
    for i in 0..scenario.len() {
        let (frame, _) = scenario.frame(i).map_err(|e| format!("frame {i}: {e}"))?;
        if !a.sequence_only {
            spots += single
                .locate(frame.view(), None)
                .map_err(|e| format!("frame {i}: {e}"))?
                .len();
            fits += single.stats().fits;
        }
        if !a.single_only {
            spots += sequence
                .process_frame(frame.view(), None)
                .map_err(|e| format!("frame {i}: {e}"))?
                .len();
            fits += sequence.stats().fits;
        }
    }
    let mut audit = single.audit().clone();
    audit.merge(sequence.audit());
    let r = audit.report();
    let overflowed = overflowed_signals(&r);
    if a.json {
        let rows: Vec<serde_json::Value> = r
            .rows
            .iter()
            .map(|row| {
                serde_json::json!({
                    "signal": row.signal,
                    "format": row.format.to_string(),
                    "values": row.events,
                    "max_abs": row.max_abs,
                    "bits": row.needed_bits,
                    "headroom": row.headroom_bits,
                    "overflows": row.overflows,
                })
            })
            .collect();
        let v = serde_json::json!({
            "scenario": name,
            "frames": scenario.len(),
            "fits": fits,
            "spots": spots,
            "overflowed": overflowed,
            "signals": rows,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "bit-width audit of the fixed-point model ({} preset) over {name}: {} frame(s), {fits} fits, {spots} spots",
            if a.paper_exact { "paper" } else { "default" },
            scenario.len()
        );
        print!("{r}");
    }
    if overflowed.is_empty() {
        eprintln!("spot: no signal overflowed its declared width");
    } else {
        eprintln!(
            "spot: {} signal(s) overflowed: {}",
            overflowed.len(),
            overflowed.join(", ")
        );
    }
    Ok(audit_status(&overflowed))
}

/// The signals that did not fit their declared format at least once.
fn overflowed_signals(r: &AuditReport) -> Vec<&'static str> {
    r.rows
        .iter()
        .filter(|row| row.overflows > 0)
        .map(|row| row.signal)
        .collect()
}

/// Exit status of an audit: a failed check (exit 1) when anything overflowed.
fn audit_status(overflowed: &[&str]) -> Status {
    if overflowed.is_empty() {
        Status::Ok
    } else {
        Status::Failed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spot_core::fpga::datapath::audit::Audit;
    use spot_core::fpga::datapath::signals::SIGNALS;

    #[test]
    fn an_overflow_fails_the_audit() {
        let mut audit = Audit::new();
        let pix = SIGNALS.iter().position(|s| s.name == "pix").unwrap();
        audit.record(pix, 100, false);
        assert_eq!(
            audit_status(&overflowed_signals(&audit.report())),
            Status::Ok
        );
        audit.record(pix, 70_000, true);
        let over = overflowed_signals(&audit.report());
        assert_eq!(over, vec!["pix"]);
        assert_eq!(audit_status(&over), Status::Failed);
    }
}
