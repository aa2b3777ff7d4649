//! `spot detect`, `spot methods`, `spot params`.

use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::sync::{Arc, Mutex};

use spot_core::io::ColourPolicy;
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::spot::MethodKind;
use spot_core::track::TrackerParams;
use spot_core::{Detections, FrameView};

use crate::args::{DetectArgs, MethodArgs, ParamsArgs, parse_sets};
use crate::output::{Format, FrameTable, Sink};
use crate::run::{Batch, Ended, FrameProcessor, Outcome, run_parallel, run_sequential};
use crate::signals::Interrupt;
use crate::status::Status;

/// The validated method configuration the arguments describe.
pub fn method_config(a: &MethodArgs) -> Result<MethodConfig, String> {
    let kind: MethodKind = a
        .method
        .parse()
        .map_err(|e: spot_core::Error| e.to_string())?;
    let mut config = if a.paper_exact {
        MethodConfig::paper_exact(kind)
    } else {
        MethodConfig::default_for(kind)
    };
    if let Some(path) = &a.params {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| format!("{} is not valid JSON: {e}", path.display()))?;
        config = config
            .with_patch(&value)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let mut overrides = Vec::new();
    overrides.extend(parse_sets(&a.set)?);
    if !overrides.is_empty() {
        config = config
            .with_overrides(&overrides)
            .map_err(|e| e.to_string())?;
    }
    if let Some(sat) = a.saturation {
        config.set_saturation(Some(sat));
    }
    config.validate().map_err(|e| e.to_string())?;
    Ok(config)
}

pub fn run(a: DetectArgs) -> Result<Status, String> {
    // First, so that a Ctrl-C at any point closes the output properly.
    let interrupt = Interrupt::install().map_err(|e| format!("cannot handle signals: {e}"))?;
    let config = method_config(&a.method)?;
    let colour: ColourPolicy = a
        .colour
        .parse()
        .map_err(|e: spot_core::Error| e.to_string())?;
    let inputs = crate::inputs::expand(&a.inputs).map_err(|e| e.to_string())?;
    for (dropped, kept) in &inputs.duplicates {
        eprintln!(
            "spot: {} given more than once (the same file as {}): read once",
            dropped.display(),
            kept.display()
        );
    }
    let threads = a.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if threads == 0 {
        return Err("--threads must be at least 1".into());
    }
    let tracker_params = if a.track {
        Some(
            spot_core::config::apply_overrides(
                &TrackerParams::default(),
                &parse_sets(&a.track_set)?,
                "tracker",
            )
            .map_err(|e| e.to_string())?,
        )
    } else {
        None
    };
    let table = frame_table(&a)?;
    let sink = match &a.out {
        None => Sink::to_stdout(Format::Csv),
        Some(p) if p.as_os_str() == "-" => Sink::to_stdout(Format::Csv),
        Some(p) => {
            let format = Format::for_path(p)?;
            let file = std::fs::File::create(p)
                .map_err(|e| format!("cannot create {}: {e}", p.display()))?;
            Sink::to_file(file, format)
        }
    };
    let sink = sink.map(|sink| match table {
        None => sink,
        Some(t) => sink.with_table(t),
    });
    let mut sink = match sink {
        Ok(sink) => sink,
        // `spot detect … | head -c0`: the reader left before the header.
        Err(e) if e.kind() == ErrorKind::BrokenPipe => return Ok(Status::Ok),
        Err(e) => return Err(format!("cannot write results: {e}")),
    };
    let batch = Batch {
        paths: inputs.paths,
        colour,
        progress: !a.no_progress,
    };
    let depths = DepthTally::default();
    let outcome = if let Some(params) = tracker_params {
        // A tracker needs the frames in order: one worker, decoding ahead.
        let tracker = registry::build_tracker(&config, params).map_err(|e| e.to_string())?;
        let mut tally = depths.counting(Box::new(tracker));
        run_sequential(&batch, &mut tally, &mut sink, &interrupt)?
    } else {
        let make = || -> Result<Box<dyn FrameProcessor>, spot_core::Error> {
            Ok(Box::new(
                depths.counting(Box::new(registry::build(&config)?)),
            ))
        };
        run_parallel(&batch, threads, &make, &mut sink, &interrupt)?
    };
    depths.report(config.saturation());
    conclude(outcome, sink, batch.paths.len())
}

/// The `--frames` table, created now so that a bad path is refused before any
/// frame is read.
fn frame_table(a: &DetectArgs) -> Result<Option<FrameTable>, String> {
    let Some(p) = &a.frames else {
        return Ok(None);
    };
    if a.out.as_deref() == Some(p.as_path()) {
        return Err(format!(
            "--frames and --out are the same file ({}): give the table its own name",
            p.display()
        ));
    }
    let table = std::fs::File::create(p).and_then(FrameTable::to_file);
    table
        .map(Some)
        .map_err(|e| format!("cannot create {}: {e}", p.display()))
}

/// Closes the output as the run's ending requires, prints the summary and
/// picks the exit status.
fn conclude(outcome: Outcome, sink: Sink, total: usize) -> Result<Status, String> {
    let written = sink.frames_written();
    let closed = match outcome.ended {
        // The reader left: say nothing, as `grep`, `rg` … do under `| head`.
        Ended::BrokenPipe => return Ok(Status::Ok),
        Ended::WriteFailed(e) => {
            sink.finish_after_error();
            return Err(format!(
                "cannot write results: {e}; stopped after {written} of {total} frame(s), \
                 the results written before the error are whole"
            ));
        }
        Ended::Complete | Ended::Interrupted => sink.finish(),
    };
    match closed {
        Err(e) if e.kind() == ErrorKind::BrokenPipe => return Ok(Status::Ok),
        Err(e) => return Err(format!("cannot write results: {e}")),
        Ok(()) => {}
    }
    if matches!(outcome.ended, Ended::Interrupted) {
        eprintln!(
            "spot: interrupted: the first {} of {total} frame(s) done and written ({} spot(s), {} frame(s) failed); output closed",
            outcome.frames_ok + outcome.frames_failed,
            outcome.spots,
            outcome.frames_failed
        );
        return Ok(Status::Interrupted);
    }
    eprintln!(
        "spot: {} frame(s) processed, {} spot(s) found, {} frame(s) failed",
        outcome.frames_ok, outcome.spots, outcome.frames_failed
    );
    Ok(if outcome.frames_failed > 0 {
        Status::Partial
    } else {
        Status::Ok
    })
}

pub fn list_methods() -> Result<Status, String> {
    for kind in MethodKind::ALL {
        println!("{:<11} {}", kind.name(), kind.description());
    }
    Ok(Status::Ok)
}

pub fn print_params(a: ParamsArgs) -> Result<Status, String> {
    let kind: MethodKind = a
        .method
        .parse()
        .map_err(|e: spot_core::Error| e.to_string())?;
    let config = if a.paper_exact {
        MethodConfig::paper_exact(kind)
    } else {
        MethodConfig::default_for(kind)
    };
    if a.keys {
        for k in config.keys() {
            println!("{k}");
        }
    } else {
        let text = serde_json::to_string_pretty(&config).map_err(|e| e.to_string())?;
        println!("{text}");
    }
    Ok(Status::Ok)
}

/// The signal depths the frames of a run were processed at (each frame's
/// [`spot_core::Detections::depth`], by its text), with the storage maximum of
/// those frames; reported once on stderr.
#[derive(Default)]
struct DepthTally(Arc<Mutex<BTreeMap<String, (usize, u32)>>>);

impl DepthTally {
    /// `inner`, counting the depth of every frame it processes.
    fn counting(&self, inner: Box<dyn FrameProcessor>) -> Counting {
        Counting {
            inner,
            seen: Arc::clone(&self.0),
        }
    }

    /// One line: the run's depth, or each depth with its frame count when the
    /// frames disagree; a warning when `--saturation` was clamped.
    fn report(&self, saturation: Option<u32>) {
        let seen = self.0.lock().map(|m| m.clone()).unwrap_or_default();
        match seen.len() {
            0 => {}
            1 => eprintln!("spot: signal depth {}", seen.keys().next().expect("one")),
            _ => {
                let parts: Vec<String> = seen
                    .iter()
                    .map(|(k, (n, _))| format!("{k} on {n} frame(s)"))
                    .collect();
                eprintln!(
                    "spot: the frames disagree on the signal depth: {}",
                    parts.join("; ")
                );
            }
        }
        let clamped = seen
            .values()
            .map(|&(_, max)| max)
            .filter(|&m| saturation.is_some_and(|s| m < s))
            .min();
        if let (Some(s), Some(max)) = (saturation, clamped) {
            eprintln!(
                "spot: warning: --saturation {s} is above the storage maximum {max} of some frames; clamped to {max} on them"
            );
        }
    }
}

/// A processor that records each frame's signal depth.
struct Counting {
    inner: Box<dyn FrameProcessor>,
    seen: Arc<Mutex<BTreeMap<String, (usize, u32)>>>,
}

impl FrameProcessor for Counting {
    fn process(&mut self, frame: FrameView<'_>) -> Result<Detections, spot_core::Error> {
        let d = self.inner.process(frame)?;
        if let (Some(depth), Ok(mut seen)) = (d.depth, self.seen.lock()) {
            seen.entry(depth.to_string())
                .or_insert((0, depth.storage_max()))
                .0 += 1;
        }
        Ok(d)
    }
}
