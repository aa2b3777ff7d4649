//! Runs the chosen method on a frame with a [`Trace`], and keeps what it found.
//!
//! No algorithm lives here: detection is [`spot_core::registry::build`] +
//! [`Locator::locate`]; tracking is the core's sequence API. Independent frames
//! (stepping back, jumping, changing parameters) are measured on their own; a
//! forward step with tracking on continues the sequence, so predicted ROIs and
//! Kalman predictions appear in the trace.
//!
//! Tracking is the core's [`Tracker`] for every method (paper 1's ROI predictor
//! with association and same-frame re-acquisition; for `fpga` and `fpga-fixed`
//! paper 2's streaming α-β tracker): stable ids, predicted ROIs, predictions.

use spot_core::eval::matching::{Matching, match_points};
use spot_core::locator::Locator;
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::sim::truth::TruthRow;
use spot_core::track::{Tracker, TrackerParams};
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
    /// Whether this frame went through the tracker (continuing or starting a sequence).
    pub tracked: bool,
    /// Tracker: the whole frame was searched again because the ROI missed or cut a spot.
    pub reacquired: bool,
    /// Tracker: ids of the tracks started in this frame.
    pub born: Vec<u32>,
    /// Tracker: ids of the tracks dropped in this frame.
    pub lost: Vec<u32>,
    /// Generation counter: changes whenever the result is replaced, so caches
    /// (mask textures, overlay primitives) know when to rebuild.
    pub generation: u64,
}

impl FrameResult {
    /// For spot `i`, the truth row it was matched to.
    pub fn truth_of(&self, spot: usize) -> Option<&TruthRow> {
        let m = self.matching.as_ref()?;
        m.pairs
            .iter()
            .find(|(_, s)| *s == spot)
            .map(|(t, _)| &self.truth[*t])
    }
}

/// How far (px) a detection may lie from the truth and still count as that spot.
///
/// Generous next to sub-pixel errors, smaller than half the spacing of any
/// scenario's spots; grown with the spot size for large discs.
pub fn match_gate(truth: &[TruthRow]) -> f64 {
    let size = truth
        .iter()
        .map(|t| {
            if t.diameter.is_finite() && t.diameter > 0.0 {
                t.diameter / 2.0
            } else {
                3.0 * t.sigma
            }
        })
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    size.clamp(3.0, 20.0)
}

/// The method, its locator and the tracking state.
pub struct Engine {
    config: MethodConfig,
    locator: Box<dyn Locator>,
    /// The live sequence (`None` until a tracked frame starts one).
    tracker: Option<Tracker>,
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
        let locator = registry::build(&config).map_err(|e| e.to_string())?;
        Ok(Engine {
            config,
            locator,
            tracker: None,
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

    /// Whether this method can carry tracks across frames (every method can,
    /// through the core's tracker).
    pub fn can_track(&self) -> bool {
        true
    }

    /// Forgets any tracks (the next tracked frame starts a new sequence).
    pub fn reset_tracking(&mut self) {
        self.tracker = None;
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
        let tracked = track;
        let (mut reacquired, mut born, mut lost) = (false, Vec::new(), Vec::new());
        let outcome = if tracked {
            if self.last_tracked.map(|l| l + 1) != Some(index) || self.tracker.is_none() {
                self.start_sequence();
            }
            self.last_tracked = Some(index);
            match &mut self.tracker {
                Some(t) => t.update(frame, Some(&mut trace)).map(|tf| {
                    reacquired = tf.reacquired;
                    born = tf.born;
                    lost = tf.lost;
                    tf.detections
                }),
                None => self.locator.locate(frame, Some(&mut trace)),
            }
        } else {
            self.last_tracked = None;
            self.locator.locate(frame, Some(&mut trace))
        };
        let elapsed_ms = start.elapsed().as_secs_f64() * 1e3;
        let (detections, error) = match outcome {
            Ok(d) => (d, None),
            Err(e) => (
                Detections::empty(frame.width(), frame.height()),
                Some(e.to_string()),
            ),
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
            reacquired,
            born,
            lost,
            generation: self.generation,
        }
    }

    fn start_sequence(&mut self) {
        // The configuration was validated when the engine was built, so this only
        // fails on tracker parameters; then the frame is measured on its own.
        self.tracker = registry::build_tracker(&self.config, TrackerParams::default()).ok();
    }
}
