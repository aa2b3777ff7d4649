//! Running a method over a batch of frames: parallel across frames for
//! stateless methods, in order with read-ahead for trackers; results written in
//! frame order as soon as each frame is done; bad frames reported and skipped.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Condvar, Mutex};

use spot_core::io::{ColourPolicy, load_frame_with};
use spot_core::{Detections, Error, FrameView};

use crate::output::Sink;

/// Something that turns frames into detections; may keep state across frames.
pub trait FrameProcessor: Send {
    /// Processes the next frame.
    fn process(&mut self, frame: FrameView<'_>) -> Result<Detections, Error>;
}

impl FrameProcessor for Box<dyn spot_core::Locator> {
    fn process(&mut self, frame: FrameView<'_>) -> Result<Detections, Error> {
        self.locate(frame, None)
    }
}

/// `--track`: the detections carry the stable track ids, the predictions, the
/// ROI searched and whether the frame was re-acquired.
impl FrameProcessor for spot_core::track::Tracker {
    fn process(&mut self, frame: FrameView<'_>) -> Result<Detections, Error> {
        self.update(frame, None).map(|t| t.detections)
    }
}

/// Totals of a run.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Outcome {
    /// Frames processed successfully.
    pub frames_ok: usize,
    /// Frames that could not be read or processed (reported on stderr).
    pub frames_failed: usize,
    /// Spots written.
    pub spots: usize,
}

/// What to run on.
pub struct Batch {
    /// Frames, in the order they are numbered.
    pub paths: Vec<PathBuf>,
    /// How colour input becomes grey.
    pub colour: ColourPolicy,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
}

type FrameResult = Result<Detections, String>;

fn progress_bar(batch: &Batch) -> indicatif::ProgressBar {
    if !batch.progress {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(batch.paths.len() as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} frames {per_sec} eta {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    pb
}

/// Writes results that are next in order; reports failures.
struct Writer<'a> {
    sink: &'a mut Sink,
    batch: &'a Batch,
    pending: BTreeMap<usize, FrameResult>,
    next: usize,
    outcome: Outcome,
    bar: indicatif::ProgressBar,
}

impl<'a> Writer<'a> {
    /// A writer that puts results into `sink` in the frame order of `batch`.
    fn new(sink: &'a mut Sink, batch: &'a Batch) -> Self {
        Writer {
            sink,
            batch,
            pending: BTreeMap::new(),
            next: 0,
            outcome: Outcome::default(),
            bar: progress_bar(batch),
        }
    }

    fn accept(&mut self, index: usize, result: FrameResult) -> std::io::Result<()> {
        self.pending.insert(index, result);
        while let Some(result) = self.pending.remove(&self.next) {
            let path = &self.batch.paths[self.next];
            match result {
                Ok(d) => {
                    self.sink.frame(self.next, &path.to_string_lossy(), &d)?;
                    self.outcome.frames_ok += 1;
                    self.outcome.spots += d.spots.len();
                }
                Err(msg) => {
                    self.bar.suspend(|| {
                        eprintln!(
                            "spot: skipped frame {} ({}): {msg}",
                            self.next,
                            path.display()
                        )
                    });
                    self.outcome.frames_failed += 1;
                }
            }
            self.next += 1;
            self.bar.inc(1);
        }
        Ok(())
    }
}

/// Runs a stateless method on `threads` workers, each with its own processor
/// from `make`. Results are written in frame order.
pub fn run_parallel(
    batch: &Batch,
    threads: usize,
    make: &(dyn Fn() -> Result<Box<dyn FrameProcessor>, Error> + Sync),
    sink: &mut Sink,
) -> Result<Outcome, String> {
    let n = batch.paths.len();
    let threads = threads.clamp(1, n.max(1));
    // Workers never run more than `window` frames ahead of the writer, so a
    // slow frame cannot make the reorder buffer grow without bound.
    let window = 4 * threads;
    let next_index = AtomicUsize::new(0);
    let written = (Mutex::new(0usize), Condvar::new());
    let (tx, rx) = mpsc::channel::<(usize, FrameResult)>();
    let mut processors = Vec::with_capacity(threads);
    for _ in 0..threads {
        processors.push(make().map_err(|e| e.to_string())?);
    }
    let mut writer = Writer::new(sink, batch);
    let io_result = std::thread::scope(|scope| {
        for mut processor in processors {
            let tx = tx.clone();
            let (next_index, written) = (&next_index, &written);
            scope.spawn(move || {
                loop {
                    let i = next_index.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    {
                        let (lock, cv) = written;
                        let mut done = lock.lock().expect("writer lock");
                        while i >= *done + window {
                            done = cv.wait(done).expect("writer lock");
                        }
                    }
                    let result = process_one(&batch.paths[i], batch.colour, processor.as_mut());
                    if tx.send((i, result)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut io_result = Ok(());
        for (i, result) in rx {
            if io_result.is_ok() {
                io_result = writer.accept(i, result);
            }
            let (lock, cv) = &written;
            *lock.lock().expect("writer lock") = writer.next;
            cv.notify_all();
            if io_result.is_err() {
                // Stop handing out work; let the workers drain.
                next_index.store(n, Ordering::Relaxed);
            }
        }
        io_result
    });
    writer.bar.finish_and_clear();
    io_result.map_err(|e| format!("cannot write results: {e}"))?;
    Ok(writer.outcome)
}

/// Runs a stateful processor (a tracker) over the frames in order, decoding
/// ahead on a second thread.
pub fn run_sequential(
    batch: &Batch,
    processor: &mut dyn FrameProcessor,
    sink: &mut Sink,
) -> Result<Outcome, String> {
    let mut writer = Writer::new(sink, batch);
    let (tx, rx) = mpsc::sync_channel(4);
    let io_result = std::thread::scope(|scope| {
        scope.spawn(move || {
            for path in &batch.paths {
                let frame = load_frame_with(path, batch.colour).map_err(|e| e.to_string());
                if tx.send(frame).is_err() {
                    break;
                }
            }
        });
        for (i, frame) in rx.into_iter().enumerate() {
            let result = frame.and_then(|f| process_guarded(f.view(), processor));
            writer.accept(i, result)?;
        }
        Ok::<(), std::io::Error>(())
    });
    writer.bar.finish_and_clear();
    io_result.map_err(|e| format!("cannot write results: {e}"))?;
    Ok(writer.outcome)
}

fn process_one(
    path: &std::path::Path,
    colour: ColourPolicy,
    p: &mut dyn FrameProcessor,
) -> FrameResult {
    let frame = load_frame_with(path, colour).map_err(|e| e.to_string())?;
    process_guarded(frame.view(), p)
}

/// Processes one frame. A panic inside a method is a bug, but it must cost one
/// frame, not the batch.
fn process_guarded(frame: FrameView<'_>, p: &mut dyn FrameProcessor) -> FrameResult {
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| p.process(frame)));
    match outcome {
        Ok(r) => r.map_err(|e| e.to_string()),
        Err(_) => {
            Err("internal error (panic) while processing this frame; please report it".into())
        }
    }
}
