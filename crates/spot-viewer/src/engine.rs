//! Runs the chosen method on a frame with a [`Trace`], and keeps what it found.
//!
//! No algorithm lives here: detection is [`spot_core::method::build`] +
//! [`Locator::locate`]; tracking is the core's sequence API. Independent frames
//! (stepping back, jumping, changing parameters) are measured on their own; a
//! forward step with tracking on continues the sequence, so predicted ROIs and
//! Kalman predictions appear in the trace.
//!
//! Tracking backends, in order of preference: the paper 2 methods (`fpga`,
//! `fpga-fixed`) use their own streaming sequence API (α-β/Kalman tracks, stable
//! ids); the other methods fall back to per-frame detection, said in the trace's
//! notes, until the core's general tracker is merged.

use spot_core::eval::matching::{Matching, match_points};
use spot_core::fpga::{FpgaFixed, FpgaReference};
use spot_core::method::{self, Locator, MethodConfig};
use spot_core::sim::truth::TruthRow;
use spot_core::{Detections, FrameView, MethodKind, Point, Trace};
use web_time::Instant;

/// The result of one frame, everything the overlays, the table and the plot show.
#[derive(Clone, Debug, Default)]
pub struct FrameResult {
    /// Index of the frame in its sequence.
    pub index: usize,
    /// What the method found (empty on error).
    pub detections: Detections,
    /// What it recorded on the way.
    pub trace: Trace,
    /// The method's error, if it failed on this frame.
    pub error: Option<String>,
    /// Ground truth of the frame (empty when unknown).
    pub truth: Vec<TruthRow>,
    /// Truth ↔ detection pairs (`(truth index, spot index)`), when truth is known.
    pub matching: Option<Matching>,
    /// Wall time of the method, milliseconds.
    pub elapsed_ms: f64,
    /// Whether this frame continued a tracked sequence.
    pub tracked: bool,
    /// Generation counter: changes whenever the result is replaced, so caches
    /// (mask textures, overlay primitives) know when to rebuild.
    pub generation: u64,
}

impl FrameResult {
    /// For spot `i`, the truth row it was matched to.
    pub fn truth_of(&self, spot: usize) -> Option<&TruthRow> {
        let m = self.matching.as_ref()?;
        m.pairs.iter().find(|(_, s)| *s == spot).map(|(t, _)| &self.truth[*t])
    }
}

/// How far (px) a detection may lie from the truth and still count as that spot.
///
/// Generous next to sub-pixel errors, smaller than half the spacing of any
/// scenario's spots; grown with the spot size for large discs.
pub fn match_gate(truth: &[TruthRow]) -> f64 {
    let size = truth
        .iter()
        .map(|t| if t.diameter.is_finite() && t.diameter > 0.0 { t.diameter / 2.0 } else { 3.0 * t.sigma })
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    size.clamp(3.0, 20.0)
}

/// Which sequence API carries the tracks.
enum Sequence {
    None,
    Reference(Box<FpgaReference>),
    Fixed(Box<FpgaFixed>),
}

/// The method, its locator and the tracking state.
pub struct Engine {
    config: MethodConfig,
    locator: Box<dyn Locator>,
    sequence: Sequence,
    /// Index of the last frame fed to the sequence API, if the sequence is live.
    last_tracked: Option<usize>,
    generation: u64,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("method", &self.config.kind())
            .field("last_tracked", &self.last_tracked)
            .finish()
    }
}

impl Engine {
    /// An engine for `config` (validated by the core).
    pub fn new(config: MethodConfig) -> Result<Engine, String> {
        let locator = method::build(&config).map_err(|e| e.to_string())?;
        Ok(Engine {
            config,
            locator,
            sequence: Sequence::None,
            last_tracked: None,
            generation: 0,
        })
    }

    /// The configuration it runs.
    pub fn config(&self) -> &MethodConfig {
        &self.config
    }

    /// The method.
    pub fn kind(&self) -> MethodKind {
        self.config.kind()
    }

    /// Whether this method can carry tracks across frames in this build.
    pub fn can_track(&self) -> bool {
        matches!(self.kind(), MethodKind::Fpga | MethodKind::FpgaFixed)
    }

    /// Forgets any tracks (the next tracked frame starts a new sequence).
    pub fn reset_tracking(&mut self) {
        self.sequence = Sequence::None;
        self.last_tracked = None;
    }

    /// Runs the method on frame `index`. With `track` and `index` following the
    /// last tracked frame, the sequence continues; with `track` otherwise, a new
    /// one starts here; without `track`, the frame is measured on its own.
    /// `truth` is `None` when the source does not know it (then no matching).
    pub fn run(
        &mut self,
        frame: FrameView<'_>,
        index: usize,
        truth: Option<&[TruthRow]>,
        track: bool,
    ) -> FrameResult {
        self.generation += 1;
        let mut trace = Trace::new();
        let start = Instant::now();
        let tracked = track && self.can_track();
        let outcome = if tracked {
            if self.last_tracked.map(|l| l + 1) != Some(index) {
                self.start_sequence();
            }
            self.last_tracked = Some(index);
            match &mut self.sequence {
                Sequence::Reference(p) => p.process_frame(frame, Some(&mut trace)),
                Sequence::Fixed(p) => p.process_frame(frame, Some(&mut trace)),
                Sequence::None => self.locator.locate(frame, Some(&mut trace)),
            }
        } else {
            if track {
                trace.notes.push(format!(
                    "tracking is not available for `{}` in this build: frame measured on its own",
                    self.kind()
                ));
            }
            self.last_tracked = None;
            self.locator.locate(frame, Some(&mut trace))
        };
        let elapsed_ms = start.elapsed().as_secs_f64() * 1e3;
        let (detections, error) = match outcome {
            Ok(d) => (d, None),
            Err(e) => (Detections::empty(frame.width(), frame.height()), Some(e.to_string())),
        };
        let matching = truth.map(|truth| {
            let t: Vec<Point> = truth.iter().map(|r| Point::new(r.x, r.y)).collect();
            let f: Vec<Point> = detections.spots.iter().map(|s| s.center()).collect();
            match_points(&t, &f, match_gate(truth))
        });
        FrameResult {
            index,
            detections,
            trace,
            error,
            truth: truth.map(<[TruthRow]>::to_vec).unwrap_or_default(),
            matching,
            elapsed_ms,
            tracked,
            generation: self.generation,
        }
    }

    fn start_sequence(&mut self) {
        self.sequence = match &self.config {
            MethodConfig::Fpga(p) => FpgaReference::new(p.clone())
                .map(|r| Sequence::Reference(Box::new(r)))
                .unwrap_or(Sequence::None),
            MethodConfig::FpgaFixed(p) => FpgaFixed::new(p.clone())
                .map(|r| Sequence::Fixed(Box::new(r)))
                .unwrap_or(Sequence::None),
            _ => Sequence::None,
        };
    }
}
