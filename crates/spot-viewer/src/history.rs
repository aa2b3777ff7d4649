//! The results of every frame visited with the current method and parameters:
//! what the track plot draws and what "export all frames" writes.
//!
//! Changing the method or a parameter clears it (old results would mix two
//! configurations). Following "the same spot" across frames is presentation,
//! not measurement: by truth id when the truth is known, by the core's track id
//! when a tracker numbered the spots, otherwise by nearest position to the spot
//! in the neighbouring frame.

use std::collections::BTreeMap;

use spot_core::sim::truth::TruthRow;
use spot_core::{Point, Spot};

use crate::engine::{FrameResult, match_gate};

/// The part of a [`FrameResult`] kept per frame.
#[derive(Clone, Debug, Default)]
pub struct FrameRecord {
    /// The spots.
    pub spots: Vec<Spot>,
    /// The truth rows (empty when unknown).
    pub truth: Vec<TruthRow>,
    /// `(truth index, spot index)` pairs.
    pub pairs: Vec<(usize, usize)>,
    /// Whether the spot ids are a tracker's (stable across frames).
    pub tracked: bool,
    /// The file or scenario name of the frame.
    pub name: String,
}

/// How the chosen spot is identified from frame to frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Identity {
    /// The truth id of the spot.
    Truth(u32),
    /// A tracker's stable id.
    Track(u32),
    /// Nearest neighbour, starting from this position in frame `frame`.
    Position {
        /// Frame the spot was picked in.
        frame: usize,
        /// Its position there.
        at: Point,
    },
}

/// One point of the chosen spot's track.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackPoint {
    /// Frame index.
    pub frame: usize,
    /// Measured x, px.
    pub x: f64,
    /// Measured y, px.
    pub y: f64,
    /// True x, px, when known.
    pub truth_x: Option<f64>,
    /// True y, px, when known.
    pub truth_y: Option<f64>,
    /// Cramér–Rao bound of x (1σ, px), when known.
    pub crlb_x: Option<f64>,
    /// Cramér–Rao bound of y (1σ, px), when known.
    pub crlb_y: Option<f64>,
}

/// Per-frame records, keyed by frame index.
#[derive(Clone, Debug, Default)]
pub struct History {
    frames: BTreeMap<usize, FrameRecord>,
}

impl History {
    /// Forgets everything.
    pub fn clear(&mut self) {
        self.frames.clear();
    }

    /// Number of frames recorded.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether nothing is recorded.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Whether frame `i` is recorded.
    pub fn contains(&self, i: usize) -> bool {
        self.frames.contains_key(&i)
    }

    /// Records (or replaces) a frame's result.
    pub fn record(&mut self, result: &FrameResult, name: &str) {
        self.frames.insert(
            result.index,
            FrameRecord {
                spots: result.detections.spots.clone(),
                truth: result.truth.clone(),
                pairs: result
                    .matching
                    .as_ref()
                    .map(|m| m.pairs.clone())
                    .unwrap_or_default(),
                tracked: result.tracked,
                name: name.to_string(),
            },
        );
    }

    /// The recorded frames in order.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &FrameRecord)> {
        self.frames.iter().map(|(i, r)| (*i, r))
    }

    /// How to follow spot `spot` of `result` through the other frames.
    pub fn identity_of(result: &FrameResult, spot: usize) -> Option<Identity> {
        let s = result.detections.spots.get(spot)?;
        if let Some(t) = result.truth_of(spot) {
            return Some(Identity::Truth(t.id));
        }
        if result.tracked {
            return Some(Identity::Track(s.id));
        }
        Some(Identity::Position {
            frame: result.index,
            at: s.center(),
        })
    }

    /// The track of the spot `identity` names, over every recorded frame.
    pub fn track(&self, identity: Identity) -> Vec<TrackPoint> {
        match identity {
            Identity::Truth(id) => self
                .frames
                .iter()
                .filter_map(|(i, r)| {
                    let (ti, t) = r.truth.iter().enumerate().find(|(_, t)| t.id == id)?;
                    let si = r.pairs.iter().find(|(a, _)| *a == ti)?.1;
                    let s = r.spots.get(si)?;
                    Some(TrackPoint {
                        frame: *i,
                        x: s.x,
                        y: s.y,
                        truth_x: Some(t.x),
                        truth_y: Some(t.y),
                        crlb_x: t.crlb_x.is_finite().then_some(t.crlb_x),
                        crlb_y: t.crlb_y.is_finite().then_some(t.crlb_y),
                    })
                })
                .collect(),
            Identity::Track(id) => self
                .frames
                .iter()
                .filter(|(_, r)| r.tracked)
                .filter_map(|(i, r)| r.spots.iter().find(|s| s.id == id).map(|s| plain(*i, s)))
                .collect(),
            Identity::Position { frame, at } => self.follow_by_position(frame, at),
        }
    }

    /// Nearest-neighbour chaining outwards from `frame`, both directions.
    fn follow_by_position(&self, frame: usize, at: Point) -> Vec<TrackPoint> {
        let gate = |r: &FrameRecord| {
            let radius = r
                .spots
                .iter()
                .map(|s| s.radius)
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            match_gate(&r.truth).max(radius).max(3.0)
        };
        let mut out = Vec::new();
        let step = |records: &mut dyn Iterator<Item = (&usize, &FrameRecord)>,
                    out: &mut Vec<TrackPoint>| {
            let mut last = at;
            for (i, r) in records {
                let g = gate(r);
                let best = r
                    .spots
                    .iter()
                    .map(|s| (s.center().distance(last), s))
                    .filter(|(d, _)| *d <= g)
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((_, s)) = best {
                    last = s.center();
                    out.push(plain(*i, s));
                }
            }
        };
        step(&mut self.frames.range(frame..), &mut out);
        let mut back = Vec::new();
        step(&mut self.frames.range(..frame).rev(), &mut back);
        back.reverse();
        back.extend(out);
        back
    }
}

fn plain(frame: usize, s: &Spot) -> TrackPoint {
    TrackPoint {
        frame,
        x: s.x,
        y: s.y,
        truth_x: None,
        truth_y: None,
        crlb_x: None,
        crlb_y: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spot_core::{Detections, MethodKind};

    fn result(index: usize, pts: &[(f64, f64)]) -> FrameResult {
        let mut d = Detections::empty(100, 100);
        d.spots = pts
            .iter()
            .map(|&(x, y)| Spot::new(x, y, MethodKind::Centroid))
            .collect();
        d.sort();
        FrameResult {
            index,
            detections: d,
            ..FrameResult::default()
        }
    }

    #[test]
    fn position_identity_follows_a_moving_spot_both_ways() {
        let mut h = History::default();
        // Two spots; the first drifts right by 1 px per frame.
        for i in 0..5 {
            let r = result(i, &[(10.0 + i as f64, 10.0), (60.0, 60.0)]);
            h.record(&r, "x");
        }
        let id = History::identity_of(&result(2, &[(12.0, 10.0), (60.0, 60.0)]), 0).unwrap();
        let track = h.track(id);
        assert_eq!(
            track.iter().map(|p| p.frame).collect::<Vec<_>>(),
            vec![0, 1, 2, 3, 4]
        );
        assert_eq!(
            track.iter().map(|p| p.x).collect::<Vec<_>>(),
            vec![10.0, 11.0, 12.0, 13.0, 14.0]
        );
    }
}
