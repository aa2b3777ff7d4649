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
pub trait Locator: Send {
    /// Which method this is.
    fn kind(&self) -> MethodKind;

    /// Finds every spot in the frame. Positions are in frame coordinates; the
    /// result is sorted ([`Detections::sort`]). A frame without spots gives an
    /// empty result, not an error.
    fn locate(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error>;

    /// Finds the spots inside `roi` only (trackers call this with a predicted
    /// region). Positions are still in frame coordinates. Spots whose support
    /// touches an ROI edge that is not a frame edge are flagged
    /// [`Flags::BORDER`].
    ///
    /// The default runs [`Locator::locate`] on the sub-view and maps back.
    fn locate_in(
        &mut self,
        frame: FrameView<'_>,
        roi: Rect,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let sub = frame.sub_view(roi)?;
        let mut local_trace = trace.as_ref().map(|_| Trace::new());
        let mut found = self.locate(sub, local_trace.as_mut())?;
        let to_frame = Transform::crop(roi.x, roi.y);
        for s in &mut found.spots {
            let p = to_frame.apply(s.center());
            s.x = p.x;
            s.y = p.y;
            let margin = if s.radius.is_finite() {
                s.radius.max(1.0)
            } else {
                1.0
            };
            let inner_left = roi.x > 0 && p.x - margin < roi.x as f64;
            let inner_top = roi.y > 0 && p.y - margin < roi.y as f64;
            let inner_right =
                roi.right() < frame.width() && p.x + margin > roi.right() as f64 - 1.0;
            let inner_bottom =
                roi.bottom() < frame.height() && p.y + margin > roi.bottom() as f64 - 1.0;
            s.flags.set_if(
                Flags::BORDER,
                inner_left || inner_top || inner_right || inner_bottom,
            );
        }
        found.width = frame.width();
        found.height = frame.height();
        found.roi = Some(roi);
        if let (Some(t), Some(local)) = (trace, local_trace) {
            t.merge_offset(local, roi.x, roi.y);
        }
        found.sort();
        Ok(found)
    }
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
