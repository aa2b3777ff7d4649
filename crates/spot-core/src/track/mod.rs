//! Multi-frame tracking: paper 1's ROI prediction, per-spot association with
//! gating, loss detection and re-acquisition in the same frame.
//!
//! Paper 1 (§3.1, eqs. 16–19) searches each frame only inside one box predicted
//! from the previous frames ([`crate::track::roi::RoiPredictor`]), and has
//! no answer when the box misses a spot: above 5 m/s² at 10 m it loses the
//! outer LEDs (its Fig. 10). [`Tracker`] keeps that predictor and adds what a
//! measurement system needs (`../shared/papers/NOTES.md`, paper 1 item 9):
//!
//! 1. **First frame**: a full-frame search; every spot starts a track
//!    ([`TrackedFrame::born`]) and initialises the box (eq. 19).
//! 2. **Search**: the locator runs inside the predicted ROI — the paper's box
//!    (eq. 17), grown to cover every track's own prediction
//!    ([`TrackerParams::cover_predictions`]).
//! 3. **Association** ([`assoc`]): the motion common to all tracks is
//!    estimated first (vote for a shift, then a least-squares shift or
//!    similarity), so a rigid target under a large unexpected acceleration
//!    keeps its identities; then gated one-to-one matching
//!    ([`TrackerParams::gate`]).
//! 4. **Loss detection and re-acquisition**: when a track found no detection
//!    in the ROI, or a spot's disc reaches an ROI edge that is not a frame
//!    edge (the ROI cut it), the locator runs again on the **whole frame, in
//!    the same frame**, and the association is redone on that result
//!    ([`TrackedFrame::reacquired`], [`crate::spot::Flags::REACQUIRED`] on the
//!    spots the ROI had missed or cut). No spot that the locator can find in the
//!    full frame is lost, at any acceleration.
//! 5. **Lifecycle**: matched tracks take the measurement (position, velocity =
//!    displacement per frame, radius); unmatched ones coast with the common
//!    motion and are dropped after [`TrackerParams::max_missed`] frames
//!    ([`TrackedFrame::lost`]); unmatched detections start new tracks.
//! 6. **Next box**: eq. (18) on the spots found updates the paper's state, and
//!    eq. (17) gives the next ROI ([`Tracker::predicted_roi`]).
//!
//! `reacquire = false` and `cover_predictions = false`
//! ([`TrackerParams::paper_exact`]) is the paper's bare predictor: what the
//! box misses is lost; a frame without spots resets the box, so the next
//! frame is a full-frame search (the paper leaves that case open).
//!
//! A method that tracks by itself, a [`SequenceLocator`] — paper 2's streaming
//! α-β tracker, full-frame detection every frame (the stream sees every pixel
//! anyway) and ROI fits at each track's prediction — is driven through
//! [`Tracker::with_sequence`]; `Spot::filtered` then holds the filtered position.
//! [`crate::registry::build_tracker`] picks the engine for a method
//! configuration, so every front end drives one type.
//!
//! `Spot::id` is the stable track id; `Spot::predicted` the track's own
//! prediction (before the common motion was applied). Spots keep the
//! locator's reading order.
//!
//! # Trace
//!
//! With a trace, the locator records its stages as usual (twice when the frame
//! was re-acquired), and the tracker sets `rois_predicted` to the ROI searched
//! first (empty for a full-frame frame) and `rois_measured` to the eq. (18) box
//! of the spots found, plus notes on re-acquisitions, births and losses.
//!
//! # Example
//!
//! ```
//! use spot_core::image::Image;
//! use spot_core::registry::{self, MethodConfig};
//! use spot_core::MethodKind;
//! use spot_core::track::TrackerParams;
//! use spot_core::FrameView;
//!
//! // Two over-exposed discs moving right by 3 px per frame, then jumping 141 px.
//! let frame = |dx: f64| {
//!     Image::<u8>::from_fn(320, 120, |x, y| {
//!         let disc = |cx: f64, cy: f64| {
//!             let r = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
//!             400.0 * 0.5 * (1.0 + ((5.0 - r) / 0.8).tanh())
//!         };
//!         (10.0 + disc(60.3 + dx, 40.2) + disc(90.7 + dx, 70.6)).min(255.0) as u8
//!     })
//! };
//! let config = MethodConfig::default_for(MethodKind::Adaptive);
//! let mut tracker = registry::build_tracker(&config, TrackerParams::default()).unwrap();
//! let first = tracker.update(FrameView::from(frame(0.0).view()), None).unwrap();
//! assert_eq!(first.born.len(), 2);
//! assert_eq!(first.roi, None); // full frame
//! for k in 1..4 {
//!     let f = tracker.update(FrameView::from(frame(3.0 * k as f64).view()), None).unwrap();
//!     assert!(f.roi.is_some() && !f.reacquired);
//!     assert_eq!(f.detections.spots.len(), 2);
//! }
//! // An unexpected jump out of the predicted box (the spots ± Δ = 100 px reach
//! // x ≈ 200): re-acquired in the same frame, same ids.
//! let f = tracker.update(FrameView::from(frame(150.0).view()), None).unwrap();
//! assert!(f.reacquired && f.lost.is_empty() && f.born.is_empty());
//! let ids: Vec<u32> = f.detections.spots.iter().map(|s| s.id).collect();
//! assert_eq!(ids, vec![0, 1]);
//! assert!((f.detections.spots[0].x - 210.3).abs() < 0.05);
//! ```

pub mod assoc;
pub mod roi;

use crate::error::{Error, check};
use crate::geom::Point;
use crate::geom::Rect;
use crate::image::FrameView;
use crate::locator::{Locator, SequenceLocator, TrackState};
use crate::spot::{Detections, Flags};
use crate::trace::Trace;
use crate::track::roi::{RoiParams, RoiPredictor};
use assoc::{AssocParams, Associator, CommonMotion};

/// Parameters of the [`Tracker`].
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct TrackerParams {
    /// Paper 1's ROI model: the expansion Δ of eq. (18), px (paper §4: 100).
    pub roi: RoiParams,
    /// Association gate, px: a detection matches a track when it lies within
    /// this distance of the track's prediction moved by the common motion
    /// (ours; the paper has one box and no association). Default 4 px — less
    /// than half the spacing of paper 1's LEDs at 30 m (19 px), far more than
    /// the measurement noise.
    pub gate: f64,
    /// Largest common shift the association looks for, px. Default 4096 (any
    /// jump within a 4k sensor).
    pub max_shift: f64,
    /// Fit scale and rotation of the target as well as its shift (ours:
    /// a target moving along the optical axis grows or shrinks). Default true.
    pub similarity: bool,
    /// Frames a track may go without a measurement before it is dropped
    /// (reported in [`TrackedFrame::lost`]). Default 5.
    pub max_missed: u32,
    /// Re-acquire with a full-frame search in the same frame when a track was
    /// not found in the ROI or the ROI cut a spot (ours, NOTES paper 1 item 9).
    /// `false` = the paper's bare predictor. Default true.
    pub reacquire: bool,
    /// Grow the paper's box (eq. 17) to cover every track's own prediction
    /// (± radius + `coverage_margin` + `gate`). `false` = the paper's box only.
    /// Default true.
    pub cover_predictions: bool,
    /// A spot counts as inside an ROI when its disc grown by this margin, px,
    /// is (the edge blur and the locator's support reach beyond the radius).
    /// Default 2 px.
    pub coverage_margin: f64,
    /// Run a full-frame search every this many frames even when nothing was
    /// missed, to pick up spots that appear outside the ROI (0 = never).
    /// Default 0.
    pub full_frame_every: u32,
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            roi: RoiParams::default(),
            gate: 4.0,
            max_shift: 4096.0,
            similarity: true,
            max_missed: 5,
            reacquire: true,
            cover_predictions: true,
            coverage_margin: 2.0,
            full_frame_every: 0,
        }
    }
}

impl TrackerParams {
    /// Paper 1's bare predictor: the printed box, no re-acquisition.
    pub fn paper_exact() -> Self {
        TrackerParams {
            roi: RoiParams::paper_exact(),
            reacquire: false,
            cover_predictions: false,
            ..TrackerParams::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        self.roi.validate()?;
        check::in_range("gate", self.gate, 1e-3, 1e4)?;
        check::in_range("max_shift", self.max_shift, 0.0, 1e6)?;
        check::in_range("coverage_margin", self.coverage_margin, 0.0, 1e4)?;
        if self.max_missed > 1_000_000 {
            return Err(Error::invalid(
                "max_missed",
                self.max_missed,
                "at most 1 000 000 frames",
            ));
        }
        Ok(())
    }

    fn assoc(&self) -> AssocParams {
        AssocParams {
            gate: self.gate,
            max_shift: self.max_shift,
            similarity: self.similarity,
        }
    }
}

/// What [`Tracker::update`] reports for one frame.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TrackedFrame {
    /// The spots, `Spot::id` = track id, `Spot::predicted` = the track's
    /// prediction (None for a newborn track). `roi` and `reacquired` mirror the
    /// fields below.
    pub detections: Detections,
    /// The ROI searched first; `None` = the whole frame (first frame, after a
    /// reset, a periodic full search, or an ROI covering the frame).
    pub roi: Option<Rect>,
    /// Whether the ROI missed or cut a spot and the whole frame was searched
    /// again in this frame.
    pub reacquired: bool,
    /// Ids of the tracks dropped in this frame.
    pub lost: Vec<u32>,
    /// Ids of the tracks started in this frame.
    pub born: Vec<u32>,
}

enum TrackerEngine {
    /// A locator run in the predicted ROI by the tracker's own association.
    Roi(Box<dyn Locator>),
    /// A method with its own tracks.
    Sequence(Box<dyn SequenceLocator>),
}

/// The tracker (see the [module docs](self)). `Send`; owns its scratch buffers.
pub struct Tracker {
    engine: TrackerEngine,
    state: State,
}

/// Everything but the engine, so that the engine and the state borrow apart.
struct State {
    params: TrackerParams,
    predictor: RoiPredictor,
    tracks: Vec<TrackState>,
    next_id: u32,
    frame_size: Option<(usize, usize)>,
    next_roi: Option<Rect>,
    since_full: u32,
    assoc: Associator,
    preds: Vec<Point>,
    dets: Vec<Point>,
    matches: Vec<Option<usize>>,
    first_pass: Vec<bool>,
    centres: Vec<Point>,
    keep: Vec<bool>,
    /// Ids of a [`SequenceLocator`]'s tracks after the previous frame.
    sequence_ids: Vec<u32>,
}

impl std::fmt::Debug for Tracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let engine = match &self.engine {
            TrackerEngine::Roi(l) => l.kind().name().to_string(),
            TrackerEngine::Sequence(s) => format!("{} (own tracks)", s.kind().name()),
        };
        f.debug_struct("Tracker")
            .field("engine", &engine)
            .field("params", &self.state.params)
            .field("tracks", &self.state.tracks)
            .field("next_roi", &self.state.next_roi)
            .finish_non_exhaustive()
    }
}

/// Whether the disc of `radius` around `c`, clipped to the frame, lies inside `roi`.
fn disc_inside(roi: Rect, c: Point, radius: f64, w: usize, h: usize) -> bool {
    if !c.is_finite() {
        return false;
    }
    let r = if radius.is_finite() {
        radius.max(0.0)
    } else {
        0.0
    };
    let lo_x = (c.x - r).max(-0.5);
    let lo_y = (c.y - r).max(-0.5);
    let hi_x = (c.x + r).min(w as f64 - 0.5);
    let hi_y = (c.y + r).min(h as f64 - 0.5);
    lo_x >= roi.x as f64 - 0.5
        && lo_y >= roi.y as f64 - 0.5
        && hi_x <= roi.right() as f64 - 0.5
        && hi_y <= roi.bottom() as f64 - 0.5
}

/// The eq. (18) box `[min P − Δ, max P + Δ]` of `points`, clipped to the frame.
fn measured_box(points: &[Point], delta: f64, w: usize, h: usize) -> Option<Rect> {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for p in points.iter().filter(|p| p.is_finite()) {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    if !x0.is_finite() {
        return None;
    }
    let c = |v: f64| v.clamp(-1e12, 1e12) as i64;
    Rect::from_corners_clamped(
        c((x0 - delta).floor()),
        c((y0 - delta).floor()),
        c((x1 + delta).ceil()),
        c((y1 + delta).ceil()),
        w,
        h,
    )
}

impl Tracker {
    /// A tracker driving `locator` (any method; ROIs through
    /// [`Locator::locate_in`]).
    pub fn new(locator: Box<dyn Locator>, params: TrackerParams) -> Result<Self, Error> {
        Self::with_engine(TrackerEngine::Roi(locator), params)
    }

    /// A tracker reporting the tracks of a method that tracks by itself (every
    /// frame goes to [`SequenceLocator::process_frame`]); the ROI parameters
    /// then do not apply.
    pub fn with_sequence(
        method: Box<dyn SequenceLocator>,
        params: TrackerParams,
    ) -> Result<Self, Error> {
        Self::with_engine(TrackerEngine::Sequence(method), params)
    }

    fn with_engine(engine: TrackerEngine, params: TrackerParams) -> Result<Self, Error> {
        params.validate()?;
        Ok(Tracker {
            engine,
            state: State {
                predictor: RoiPredictor::new(params.roi.clone())?,
                params,
                tracks: Vec::new(),
                next_id: 0,
                frame_size: None,
                next_roi: None,
                since_full: 0,
                assoc: Associator::new(),
                preds: Vec::new(),
                dets: Vec::new(),
                matches: Vec::new(),
                first_pass: Vec::new(),
                centres: Vec::new(),
                keep: Vec::new(),
                sequence_ids: Vec::new(),
            },
        })
    }

    /// The parameters.
    pub fn params(&self) -> &TrackerParams {
        &self.state.params
    }

    /// The ROI the next [`Tracker::update`] will search (`None` = the whole frame).
    pub fn predicted_roi(&self) -> Option<Rect> {
        self.state.next_roi
    }

    /// The live tracks after the last update.
    pub fn tracks(&self) -> &[TrackState] {
        &self.state.tracks
    }

    /// Forgets every track and the ROI state (a new sequence); ids restart at 0.
    pub fn reset(&mut self) {
        self.state.reset();
        if let TrackerEngine::Sequence(s) = &mut self.engine {
            s.reset();
        }
    }

    /// Processes the next frame of the sequence. A frame of a different size
    /// than the previous one starts a new sequence.
    pub fn update(
        &mut self,
        frame: FrameView<'_>,
        mut trace: Option<&mut Trace>,
    ) -> Result<TrackedFrame, Error> {
        let (w, h) = (frame.width(), frame.height());
        if self.state.frame_size != Some((w, h)) {
            self.reset();
            self.state.frame_size = Some((w, h));
        }
        let lens = trace
            .as_deref()
            .map(|t| (t.rois_predicted.len(), t.rois_measured.len()));
        let st = &mut self.state;
        let mut out = match &mut self.engine {
            TrackerEngine::Roi(l) => st.update_roi(l.as_mut(), frame, trace.as_deref_mut())?,
            TrackerEngine::Sequence(s) => {
                let det = s.process_frame(frame, trace.as_deref_mut())?;
                st.update_sequence(det, s.tracks())
            }
        };
        out.detections.roi = out.roi;
        out.detections.reacquired = out.reacquired;
        if let (Some(t), Some((np, nm))) = (trace, lens) {
            t.rois_predicted.truncate(np);
            t.rois_measured.truncate(nm);
            if let Some(r) = out.roi {
                t.rois_predicted.push(r);
            }
            st.centres.clear();
            st.centres
                .extend(out.detections.spots.iter().map(|s| s.center()));
            if let Some(r) = measured_box(&st.centres, st.params.roi.expansion, w, h) {
                t.rois_measured.push(r);
            }
            if out.reacquired {
                t.notes.push(
                    "tracker: the ROI missed or cut a spot; whole frame searched again".into(),
                );
            }
            if !out.born.is_empty() {
                t.notes.push(format!("tracker: tracks born {:?}", out.born));
            }
            if !out.lost.is_empty() {
                t.notes.push(format!("tracker: tracks lost {:?}", out.lost));
            }
        }
        Ok(out)
    }
}

impl State {
    fn reset(&mut self) {
        self.tracks.clear();
        self.next_id = 0;
        self.predictor.reset();
        self.frame_size = None;
        self.next_roi = None;
        self.since_full = 0;
        self.sequence_ids.clear();
    }

    fn update_roi(
        &mut self,
        locator: &mut dyn Locator,
        frame: FrameView<'_>,
        mut trace: Option<&mut Trace>,
    ) -> Result<TrackedFrame, Error> {
        let (w, h) = (frame.width(), frame.height());
        let p = &self.params;
        self.preds.clear();
        self.preds
            .extend(self.tracks.iter().map(TrackState::predict));
        let periodic = p.full_frame_every > 0 && self.since_full + 1 >= p.full_frame_every;
        let roi = if self.tracks.is_empty() || periodic {
            None
        } else {
            self.next_roi
        };
        let mut det = match roi {
            None => locator.locate(frame, trace.as_deref_mut())?,
            Some(r) => locator.locate_in(frame, r, trace.as_deref_mut())?,
        };
        self.dets.clear();
        self.dets.extend(det.spots.iter().map(|s| s.center()));
        let mut motion =
            self.assoc
                .associate(&self.preds, &self.dets, &p.assoc(), &mut self.matches);
        let mut reacquired = false;
        if let (Some(r), true) = (roi, p.reacquire) {
            let missing = self.matches.iter().any(Option::is_none);
            let margin = p.coverage_margin;
            let cut = det
                .spots
                .iter()
                .any(|s| !disc_inside(r, s.center(), s.radius + margin, w, h));
            if missing || cut {
                // Which tracks the ROI served well: found, and not cut.
                self.first_pass.clear();
                for m in &self.matches {
                    self.first_pass.push(m.is_some_and(|i| {
                        disc_inside(r, det.spots[i].center(), det.spots[i].radius + margin, w, h)
                    }));
                }
                det = locator.locate(frame, trace)?;
                self.dets.clear();
                self.dets.extend(det.spots.iter().map(|s| s.center()));
                motion =
                    self.assoc
                        .associate(&self.preds, &self.dets, &p.assoc(), &mut self.matches);
                reacquired = true;
            }
        }
        self.since_full = if roi.is_none() || reacquired {
            0
        } else {
            self.since_full + 1
        };
        let mut out = TrackedFrame {
            roi,
            reacquired,
            ..TrackedFrame::default()
        };
        self.lifecycle(&mut det, &motion, roi.filter(|_| reacquired), &mut out);
        // Eq. (18) from the spots found, then eq. (17) for the next frame.
        self.centres.clear();
        self.centres.extend(det.spots.iter().map(|s| s.center()));
        self.predictor.update_points(&self.centres);
        let mut next = self.predictor.predict(w, h);
        if self.params.cover_predictions && self.predictor.is_initialised() {
            let m = self.params.coverage_margin + self.params.gate;
            for t in &self.tracks {
                let c = t.predict();
                let r = if t.radius.is_finite() { t.radius } else { 0.0 } + m;
                if !(c.is_finite() && r.is_finite()) {
                    continue;
                }
                let cl = |v: f64| v.clamp(-1e12, 1e12) as i64;
                if let Some(b) = Rect::from_corners_clamped(
                    cl((c.x - r).floor()),
                    cl((c.y - r).floor()),
                    cl((c.x + r).ceil()),
                    cl((c.y + r).ceil()),
                    w,
                    h,
                ) {
                    next = next.union(&b);
                }
            }
        }
        self.next_roi = (next != Rect::full(w, h) && !self.tracks.is_empty()).then_some(next);
        out.detections = det;
        Ok(out)
    }

    /// Track bookkeeping after the association in `self.matches`.
    /// `reacquired_from`: the ROI of the first pass when the frame was re-acquired.
    fn lifecycle(
        &mut self,
        det: &mut Detections,
        motion: &CommonMotion,
        reacquired_from: Option<Rect>,
        out: &mut TrackedFrame,
    ) {
        let n = det.spots.len();
        let mut claimed = std::mem::take(&mut self.keep);
        claimed.clear();
        claimed.resize(n, false);
        let max_missed = self.params.max_missed;
        let mut k = 0;
        while k < self.tracks.len() {
            let t = &mut self.tracks[k];
            let pred = self.preds[k];
            match self.matches[k] {
                Some(i) => {
                    claimed[i] = true;
                    let s = &mut det.spots[i];
                    let c = s.center();
                    t.velocity = c - t.position;
                    t.position = c;
                    if s.radius.is_finite() {
                        t.radius = s.radius;
                    }
                    t.missed = 0;
                    t.age += 1;
                    s.id = t.id;
                    s.predicted = Some(pred);
                    if reacquired_from.is_some()
                        && !self.first_pass.get(k).copied().unwrap_or(false)
                    {
                        s.flags.insert(Flags::REACQUIRED);
                    }
                }
                None => {
                    t.missed += 1;
                    t.age += 1;
                    t.position = motion.apply(pred);
                    if t.missed > max_missed {
                        out.lost.push(t.id);
                        self.tracks.remove(k);
                        self.preds.remove(k);
                        self.matches.remove(k);
                        if k < self.first_pass.len() {
                            self.first_pass.remove(k);
                        }
                        continue;
                    }
                }
            }
            k += 1;
        }
        for (i, s) in det.spots.iter_mut().enumerate() {
            if claimed[i] {
                continue;
            }
            let id = self.next_id;
            self.next_id = self.next_id.wrapping_add(1);
            s.id = id;
            s.predicted = None;
            if let Some(r) = reacquired_from
                && !r.contains_point(s.x, s.y)
            {
                s.flags.insert(Flags::REACQUIRED);
            }
            self.tracks.push(TrackState {
                id,
                position: s.center(),
                velocity: Point::default(),
                radius: s.radius,
                missed: 0,
                age: 0,
            });
            out.born.push(id);
        }
        self.keep = claimed;
    }

    /// Bookkeeping for a [`SequenceLocator`], which tracks by itself: its tracks
    /// become the tracker's, births and losses are the changes of its ids.
    fn update_sequence(&mut self, det: Detections, states: Vec<TrackState>) -> TrackedFrame {
        let mut out = TrackedFrame::default();
        // Born: ids not live before; lost: live before, not now.
        for s in &states {
            if !self.sequence_ids.contains(&s.id) {
                out.born.push(s.id);
            }
        }
        for &id in &self.sequence_ids {
            if !states.iter().any(|s| s.id == id) {
                out.lost.push(id);
            }
        }
        self.sequence_ids.clear();
        self.sequence_ids.extend(states.iter().map(|s| s.id));
        self.tracks = states;
        self.next_roi = None;
        out.detections = det;
        out
    }
}

#[cfg(test)]
mod tests;
