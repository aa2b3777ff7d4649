//! The contracts every method plugs into.
//!
//! A [`Locator`] turns one frame into [`Detections`]: every method — the adaptive
//! edge path (paper 1), the streaming path (paper 2) in f64 and fixed point, the
//! traditional Zernike baseline, the Gaussian fit and the grey centroid — is one.
//! [`crate::registry::build`] makes any of them from a configuration.
//!
//! A [`SequenceLocator`] follows spots through a sequence by itself (frames in
//! order), reporting its live tracks as [`TrackState`]s: the streaming path of
//! paper 2, whose α-β tracker is part of the pipeline. [`crate::track::Tracker`]
//! drives either kind.

use crate::error::Error;
use crate::geom::{Point, Rect, Transform};
use crate::image::FrameView;
use crate::spot::{Detections, Flags, MethodKind};
use crate::trace::Trace;

/// Something that finds and locates spots in a frame.
///
/// Implementations own their scratch buffers, so a `Locator` reused across
/// frames allocates nothing in the steady state.
///
/// # The frame border and ROIs
///
/// One contract for every method (each implementation ends with
/// [`apply_border_contract`], and `tests/reliability` checks every registered
/// method against it):
///
/// * Coordinates are pixel-centre coordinates: pixel `(i, j)` covers
///   `[i − ½, i + ½) × [j − ½, j + ½)`, so a `W × H` frame covers
///   `[−½, W − ½) × [−½, H − ½)`.
/// * **Every reported spot has a finite centre inside the searched area** (the
///   frame for [`Locator::locate`], the clipped ROI for [`Locator::locate_in`]).
///   A spot whose located centre lies outside it — a blob centred beyond the
///   edge of which only a tail is seen, or a fit that ran off — is not reported:
///   its position would be an extrapolation from a one-sided profile. With a
///   trace, a note records each spot dropped so.
/// * **A reported spot whose support reaches the edge of the searched area**
///   (its centre within `radius + 1` px of the edge, or a method's own test
///   that its window was clipped) **is flagged [`Flags::BORDER`]**: it was
///   measured from a truncated profile and may be biased towards the inside.
/// * **An ROI is clipped to the frame.** [`Detections::roi`] is the clipped
///   ROI; an ROI with no pixel in the frame (or an empty one) is
///   [`Error::RectOutOfBounds`], naming the ROI and the frame size.
pub trait Locator: Send {
    /// Which method this is.
    fn kind(&self) -> MethodKind;

    /// Finds every spot in the frame. Positions are in frame coordinates; the
    /// result is sorted ([`Detections::sort`]). A frame without spots gives an
    /// empty result, not an error. Spots follow the border contract above.
    fn locate(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error>;

    /// Finds the spots centred inside `roi` only (trackers call this with a
    /// predicted region), `roi` clipped to the frame. Positions are still in
    /// frame coordinates; spots whose support reaches an ROI edge are flagged
    /// [`Flags::BORDER`] (see the border contract above).
    ///
    /// The default runs [`Locator::locate`] on the sub-view and maps back.
    fn locate_in(
        &mut self,
        frame: FrameView<'_>,
        roi: Rect,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let roi = clip_roi(roi, frame.width(), frame.height())?;
        let sub = frame.sub_view(roi)?;
        let mut local_trace = trace.as_ref().map(|_| Trace::new());
        let mut found = self.locate(sub, local_trace.as_mut())?;
        let to_frame = Transform::crop(roi.x, roi.y);
        for s in &mut found.spots {
            let p = to_frame.apply(s.center());
            s.x = p.x;
            s.y = p.y;
        }
        found.width = frame.width();
        found.height = frame.height();
        found.roi = Some(roi);
        if let (Some(t), Some(local)) = (trace.as_deref_mut(), local_trace) {
            t.merge_offset(local, roi.x, roi.y);
        }
        apply_border_contract(&mut found, roi, trace);
        Ok(found)
    }
}

/// `roi` clipped to a `width × height` frame; [`Error::RectOutOfBounds`] if no
/// pixel of it is in the frame (an empty ROI included).
pub fn clip_roi(roi: Rect, width: usize, height: usize) -> Result<Rect, Error> {
    roi.intersect(&Rect::full(width, height))
        .ok_or(Error::RectOutOfBounds {
            rect: roi,
            width,
            height,
        })
}

/// The border contract of [`Locator`] applied to a method's result over the
/// searched `area` (frame coordinates): drops every spot whose centre is not
/// finite or lies outside `area` (noting each in the trace), flags
/// [`Flags::BORDER`] on those whose support reaches an edge of `area`, and
/// sorts the result again. Every `Locator` ends with it.
pub fn apply_border_contract(det: &mut Detections, area: Rect, trace: Option<&mut Trace>) {
    let mut notes = Vec::new();
    det.spots.retain(|s| {
        let keep = s.x.is_finite() && s.y.is_finite() && area.contains_point(s.x, s.y);
        if !keep && trace.is_some() {
            notes.push(format!(
                "spot at ({:.2}, {:.2}) dropped: its centre lies outside the searched area {area}",
                s.x, s.y
            ));
        }
        keep
    });
    for s in &mut det.spots {
        // The spot's radius plus a pixel of edge blur: how far its support
        // reaches from the centre, at the least.
        let margin = if s.radius.is_finite() && s.radius > 0.0 {
            s.radius + 1.0
        } else {
            1.0
        };
        let reaches = s.x - margin < area.x as f64
            || s.y - margin < area.y as f64
            || s.x + margin > area.right() as f64 - 1.0
            || s.y + margin > area.bottom() as f64 - 1.0;
        s.flags.set_if(Flags::BORDER, reaches);
    }
    if let Some(t) = trace {
        t.notes.extend(notes);
    }
    det.sort();
}

/// One live track of a sequence, as a tracker reports it.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TrackState {
    /// Stable id, never reused within a sequence (until a reset).
    pub id: u32,
    /// Where the track is, frame px: its last measurement (ROI tracker) or its
    /// filtered position (a [`SequenceLocator`]'s filter); while missed, the
    /// position carried on by the motion.
    pub position: Point,
    /// Displacement per frame, px.
    pub velocity: Point,
    /// Radius of the spot, px (NaN if the method gave none; see each tracker
    /// for when a missed track keeps its last one).
    pub radius: f64,
    /// Consecutive frames without a measurement.
    pub missed: u32,
    /// Frames since the track was born.
    pub age: u32,
}

impl TrackState {
    /// Where the track expects its spot in the next frame: `position + velocity`.
    pub fn predict(&self) -> Point {
        self.position + self.velocity
    }
}

/// A method that tracks by itself: it sees the frames of a sequence in order,
/// keeps its own tracks, and reports them after each frame.
pub trait SequenceLocator: Send {
    /// Which method this is.
    fn kind(&self) -> MethodKind;

    /// Processes the next frame of the sequence. `Spot::id` is the stable track
    /// id of each spot.
    fn process_frame(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error>;

    /// Forgets every track (a new sequence); ids restart.
    fn reset(&mut self);

    /// The live tracks after the last frame.
    fn tracks(&self) -> Vec<TrackState>;
}
