//! Running a method over a batch of frames: parallel across frames for
//! stateless methods, in order with read-ahead for trackers; results written in
//! frame order as soon as each frame is done; bad frames reported and skipped.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use spot_core::io::{ColourPolicy, load_frame_with};
use spot_core::{Detections, Error, FrameView};

use crate::output::Sink;
use crate::signals::Interrupt;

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

/// How a run ended.
#[derive(Debug, Default)]
pub enum Ended {
    /// Every frame was processed and its results written.
    #[default]
    Complete,
    /// SIGINT or SIGTERM: no new frames were started; the frames written are
    /// the first ones, in order, none missing.
    Interrupted,
    /// The reader of the output went away (`| head`): nothing more can be
    /// written, and nothing is wrong.
    BrokenPipe,
    /// Writing failed (a full disk, a file-size limit …): the run stopped;
    /// the records written before it are whole.
    WriteFailed(std::io::Error),
}

/// Totals of a run.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Frames processed successfully (and written).
    pub frames_ok: usize,
    /// Frames that could not be read or processed (reported on stderr).
    pub frames_failed: usize,
    /// Spots written.
    pub spots: usize,
    /// Why the run stopped.
    pub ended: Ended,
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

/// Writes results in frame order, holding the ones that arrive early in a
/// reorder buffer; reports failed frames.
struct Writer<'a> {
    sink: &'a mut Sink,
    batch: &'a Batch,
    /// Results that arrived before an earlier frame's (the reorder buffer).
    pending: BTreeMap<usize, FrameResult>,
    /// The next frame to write: every frame before it has been written or
    /// reported.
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

    /// Takes frame `index`'s result and writes every result that is now next
    /// in order. On a write error the frame that failed is not counted as
    /// written (the sink has cut it back off).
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
                    self.sink.failed(self.next, &path.to_string_lossy(), &msg)?;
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

    /// Records why the run stops.
    fn stop(&mut self, ended: Ended) {
        self.outcome.ended = ended;
    }

    fn finish(self) -> Outcome {
        self.bar.finish_and_clear();
        self.outcome
    }
}

/// A write error, sorted into a broken pipe (a quiet end) or a failure.
fn write_error(e: std::io::Error) -> Ended {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        Ended::BrokenPipe
    } else {
        Ended::WriteFailed(e)
    }
}

/// How often the writer looks at the interrupt flag while it waits for a frame.
const POLL: Duration = Duration::from_millis(50);

/// Runs a stateless method on `threads` workers, each with its own processor
/// from `make`. Results are written in frame order.
///
/// The writer (this thread) hands out frame indices through a channel and
/// never has more than `window` frames handed out and not yet written, so the
/// reorder buffer, the work channel and the result channel each hold at most
/// `window` entries (memory stays flat however long the batch). Workers only
/// wait for work; they never wait on the writer. Why it terminates:
/// * a worker blocks only in `recv` on the work channel, which returns once
///   the writer has sent an index or dropped its sender, and in processing one
///   frame (finite; a panic is caught and becomes that frame's error);
/// * every index handed out yields exactly one result unless `stop` is set,
///   so the writer's wait for frame `next` ends, or (interrupt, write error)
///   the writer sets `stop`, drops the work sender, and drains results until
///   every worker has finished its current frame and exited.
pub fn run_parallel(
    batch: &Batch,
    threads: usize,
    make: &(dyn Fn() -> Result<Box<dyn FrameProcessor>, Error> + Sync),
    sink: &mut Sink,
    interrupt: &Interrupt,
) -> Result<Outcome, String> {
    let n = batch.paths.len();
    let threads = threads.clamp(1, n.max(1));
    let window = 4 * threads;
    let mut processors = Vec::with_capacity(threads);
    for _ in 0..threads {
        processors.push(make().map_err(|e| e.to_string())?);
    }
    let (work_tx, work_rx) = mpsc::sync_channel::<usize>(window);
    let work_rx = Mutex::new(work_rx);
    let (result_tx, result_rx) = mpsc::channel::<(usize, FrameResult)>();
    let stop = AtomicBool::new(false);
    let mut writer = Writer::new(sink, batch);
    let ended = std::thread::scope(|scope| {
        for processor in processors {
            let result_tx = result_tx.clone();
            let (work_rx, stop) = (&work_rx, &stop);
            scope.spawn(move || work(batch, processor, work_rx, result_tx, stop));
        }
        drop(result_tx);
        let ended = writer.drive(work_tx, &result_rx, window, interrupt);
        stop.store(true, Ordering::Relaxed);
        // The work sender is gone: workers finish the frame in hand and exit,
        // which closes the result channel and ends this loop.
        for (i, result) in result_rx {
            // Interrupted: frames in flight are still written if they are next
            // in order. After a write error nothing more is written.
            if matches!(ended, Ok(Ended::Interrupted))
                && let Err(e) = writer.accept(i, result)
            {
                return Ok(write_error(e));
            }
        }
        ended
    })?;
    writer.stop(ended);
    Ok(writer.finish())
}

/// A worker: takes frame indices until the writer stops handing them out.
fn work(
    batch: &Batch,
    mut processor: Box<dyn FrameProcessor>,
    indices: &Mutex<mpsc::Receiver<usize>>,
    results: mpsc::Sender<(usize, FrameResult)>,
    stop: &AtomicBool,
) {
    loop {
        // A poisoned lock only means another worker panicked while it held
        // it (it cannot: `recv` does not panic); the receiver is still sound.
        let next = indices
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .recv();
        let Ok(i) = next else { break };
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let result = process_one(&batch.paths[i], batch.colour, processor.as_mut());
        if results.send((i, result)).is_err() {
            break;
        }
    }
}

impl Writer<'_> {
    /// Hands out frame indices (at most `window` ahead of the last frame
    /// written) and writes results in order until the batch is done, the run
    /// is interrupted or a write fails. Drops `work` on return. An error is an
    /// internal one (the workers died).
    fn drive(
        &mut self,
        work: mpsc::SyncSender<usize>,
        results: &mpsc::Receiver<(usize, FrameResult)>,
        window: usize,
        interrupt: &Interrupt,
    ) -> Result<Ended, String> {
        let n = self.batch.paths.len();
        let mut handed_out = 0;
        while self.next < n {
            if interrupt.is_set() {
                return Ok(Ended::Interrupted);
            }
            // `handed_out - next <= window` frames are in the channel, in a
            // worker or in the reorder buffer, so the channel (capacity
            // `window`) always has room: `try_send` never fails here.
            while handed_out < n && handed_out < self.next + window {
                if work.try_send(handed_out).is_err() {
                    break;
                }
                handed_out += 1;
            }
            match results.recv_timeout(POLL) {
                Ok((i, result)) => {
                    if let Err(e) = self.accept(i, result) {
                        return Ok(write_error(e));
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    // Every worker is gone with frames outstanding: only a
                    // bug can do this (panics are caught per frame).
                    return Err(format!(
                        "internal error: the workers stopped before frame {} of {n}",
                        self.next
                    ));
                }
            }
        }
        Ok(Ended::Complete)
    }
}

/// Runs a stateful processor (a tracker) over the frames in order, decoding
/// ahead on a second thread.
pub fn run_sequential(
    batch: &Batch,
    processor: &mut dyn FrameProcessor,
    sink: &mut Sink,
    interrupt: &Interrupt,
) -> Result<Outcome, String> {
    let mut writer = Writer::new(sink, batch);
    let (tx, rx) = mpsc::sync_channel(4);
    let ended = std::thread::scope(|scope| {
        // The reader stops when the receiver is dropped (its `send` fails,
        // also while blocked on a full channel).
        scope.spawn(move || {
            for path in &batch.paths {
                if tx.send(load_one(path, batch.colour)).is_err() {
                    break;
                }
            }
        });
        for (i, frame) in rx.into_iter().enumerate() {
            if interrupt.is_set() {
                return Ended::Interrupted;
            }
            let result = frame.and_then(|f| process_guarded(f.view(), processor));
            if let Err(e) = writer.accept(i, result) {
                return write_error(e);
            }
        }
        Ended::Complete
    });
    writer.stop(ended);
    Ok(writer.finish())
}

/// Reads one frame; an empty file is named as such (the decoder would only
/// say that it cannot tell the format).
fn load_one(path: &std::path::Path, colour: ColourPolicy) -> Result<spot_core::Frame, String> {
    if std::fs::metadata(path).is_ok_and(|m| m.len() == 0) {
        return Err("empty file (0 bytes)".into());
    }
    load_frame_with(path, colour).map_err(|e| e.to_string())
}

fn process_one(
    path: &std::path::Path,
    colour: ColourPolicy,
    p: &mut dyn FrameProcessor,
) -> FrameResult {
    // Decoding is guarded too: a decoder panic costs this frame, and a worker
    // never dies with frames outstanding.
    let frame = std::panic::catch_unwind(|| load_one(path, colour)).unwrap_or_else(|_| {
        Err("internal error (panic) while decoding this frame; please report it".into())
    })?;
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

#[cfg(test)]
mod tests {
    use std::io::{self, Write};
    use std::sync::Arc;
    use std::sync::atomic::AtomicUsize;

    use super::*;
    use crate::output::Format;

    /// Accepts `room` bytes, then fails every write with `kind`.
    struct Failing {
        room: Arc<AtomicUsize>,
        kind: io::ErrorKind,
    }

    impl Write for Failing {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            let room = self.room.load(Ordering::Relaxed);
            if room == 0 {
                return Err(io::Error::from(self.kind));
            }
            let n = buf.len().min(room);
            self.room.store(room - n, Ordering::Relaxed);
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    /// A processor that finds nothing, slowly for some frames (so results
    /// arrive out of order and workers hold frames when a write fails).
    struct Slow(usize);

    impl FrameProcessor for Slow {
        fn process(&mut self, frame: FrameView<'_>) -> Result<Detections, Error> {
            self.0 += 1;
            if self.0.is_multiple_of(3) {
                std::thread::sleep(Duration::from_millis(2));
            }
            Ok(Detections::empty(frame.width(), frame.height()))
        }
    }

    fn batch(n: usize) -> Batch {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("spot-run-{}-{k}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.pgm");
        std::fs::write(&path, b"P5\n2 2\n255\n\x01\x02\x03\x04").unwrap();
        Batch {
            paths: vec![path; n],
            colour: ColourPolicy::default(),
            progress: false,
        }
    }

    fn run(
        n: usize,
        threads: usize,
        room: usize,
        kind: io::ErrorKind,
        interrupt: &Interrupt,
    ) -> Outcome {
        let out = Failing {
            room: Arc::new(AtomicUsize::new(room)),
            kind,
        };
        let mut sink = Sink::to_writer(Box::new(out), Format::JsonLines).unwrap();
        let make = || -> Result<Box<dyn FrameProcessor>, Error> { Ok(Box::new(Slow(0))) };
        run_parallel(&batch(n), threads, &make, &mut sink, interrupt).unwrap()
    }

    #[test]
    fn every_frame_is_written_in_order_when_nothing_fails() {
        for threads in [1, 2, 5] {
            let o = run(
                200,
                threads,
                usize::MAX,
                io::ErrorKind::Other,
                &Interrupt::never(),
            );
            assert!(matches!(o.ended, Ended::Complete), "{o:?}");
            assert_eq!(o.frames_ok, 200);
        }
    }

    #[test]
    fn a_failed_write_ends_the_run_whatever_the_workers_hold() {
        // Room for a few records only; the old design deadlocked here when a
        // worker held a frame beyond the window as the write failed.
        for threads in [1, 2, 3, 8] {
            for room in [0, 150, 1000] {
                let o = run(
                    300,
                    threads,
                    room,
                    io::ErrorKind::StorageFull,
                    &Interrupt::never(),
                );
                assert!(
                    matches!(o.ended, Ended::WriteFailed(_)),
                    "-j {threads}: {o:?}"
                );
                assert!(o.frames_ok < 300, "{o:?}");
                let o = run(
                    300,
                    threads,
                    room,
                    io::ErrorKind::BrokenPipe,
                    &Interrupt::never(),
                );
                assert!(matches!(o.ended, Ended::BrokenPipe), "-j {threads}: {o:?}");
            }
        }
    }

    #[test]
    fn an_interrupt_stops_handing_out_frames() {
        let interrupt = Interrupt::never();
        interrupt.set();
        let o = run(300, 2, usize::MAX, io::ErrorKind::Other, &interrupt);
        assert!(matches!(o.ended, Ended::Interrupted), "{o:?}");
        assert!(o.frames_ok < 300, "{o:?}");
    }
}
