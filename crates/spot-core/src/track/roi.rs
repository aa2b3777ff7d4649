//! The inter-frame ROI prediction model of paper 1 §3.1 (eqs. 16–19).
//!
//! One rectangle encloses every spot of the cooperative target. Its state is
//! `para_i = [P_l,p,i, P_r,p,i, V_p,i, P_l,t,i, P_r,t,i, V_t,i]` (eq. 16): the
//! predicted top-left / bottom-right corners and velocity, and the measured
//! ("true") ones, all 2-vectors in frame pixels.
//!
//! * **Prediction** (eq. 17): `P_l,p,i = P_l,t,i−1 + V_p,i−1`, `P_r,p,i = P_r,t,i−1 + V_p,i−1`.
//! * **Update** (eq. 18) from the centroids `P_j` found in frame `i`:
//!   `P_l,t,i = min_j P_j − Δ`, `P_r,t,i = max_j P_j + Δ`,
//!   `V_t,i = ((P_l,t,i − P_l,t,i−1) + (P_r,t,i − P_r,t,i−1)) / 2`,
//!   `V_p,i = 2·V_t,i − V_t,i−1` (constant-acceleration extrapolation).
//! * **Initialisation** (eq. 19) from a full-frame first frame:
//!   `P_l,p,0 = P_l,t,0`, `P_r,p,0 = P_r,t,0`, `V_p,0 = V_t,0 = 0`.
//!
//! This is a pure state machine, exactly as printed (NOTES item 9). What the
//! paper leaves undefined is decided here and documented: before
//! initialisation, and after an update with no spot, [`RoiPredictor::predict`]
//! returns the whole frame (the state is reset, so the next update initialises
//! again by eq. 19); a predicted rectangle is rounded outwards to whole pixels
//! and clipped to the frame, and if it falls entirely outside the frame the
//! whole frame is returned. Per-spot association, gating and re-acquisition
//! belong to the tracker built on top of this model.

use crate::error::{Error, check};
use crate::geom::Point;
use crate::geom::Rect;
use crate::spot::Spot;

/// Parameters of the ROI model.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct RoiParams {
    /// Expansion `Δ` in pixels around the spot centroids (paper §4: 100).
    pub expansion: f64,
}

impl Default for RoiParams {
    fn default() -> Self {
        RoiParams { expansion: 100.0 }
    }
}

impl RoiParams {
    /// The paper's value (the same as the default).
    pub fn paper_exact() -> Self {
        RoiParams::default()
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("roi.expansion", self.expansion, 0.0, 1e6)
    }
}

/// The state `para_i` of eq. (16).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RoiState {
    /// Predicted top-left corner `P_l,p,i`.
    pub predicted_tl: Point,
    /// Predicted bottom-right corner `P_r,p,i`.
    pub predicted_br: Point,
    /// Predicted velocity `V_p,i` (pixels per frame).
    pub predicted_v: Point,
    /// Measured top-left corner `P_l,t,i`.
    pub true_tl: Point,
    /// Measured bottom-right corner `P_r,t,i`.
    pub true_br: Point,
    /// Measured velocity `V_t,i`.
    pub true_v: Point,
}

/// The ROI predictor of eqs. (16)–(19).
#[derive(Clone, Debug, PartialEq)]
pub struct RoiPredictor {
    params: RoiParams,
    state: Option<RoiState>,
    frame: u64,
}

fn scale_add(a: Point, b: Point, s: f64) -> Point {
    Point::new(a.x + s * b.x, a.y + s * b.y)
}

impl RoiPredictor {
    /// A predictor with validated parameters, not yet initialised.
    pub fn new(params: RoiParams) -> Result<Self, Error> {
        params.validate()?;
        Ok(RoiPredictor {
            params,
            state: None,
            frame: 0,
        })
    }

    /// The current state `para_i`, `None` before initialisation.
    pub fn state(&self) -> Option<&RoiState> {
        self.state.as_ref()
    }

    /// Index `i` of the last frame that updated the state.
    pub fn frame_index(&self) -> u64 {
        self.frame
    }

    /// Whether the state is initialised.
    pub fn is_initialised(&self) -> bool {
        self.state.is_some()
    }

    /// `(min_j P_j − Δ, max_j P_j + Δ)`: the measured corners of eq. (18).
    fn corners(&self, points: &[Point]) -> Option<(Point, Point)> {
        let finite = points.iter().filter(|p| p.is_finite());
        let mut lo = Point::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut any = false;
        for p in finite {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
            any = true;
        }
        let d = self.params.expansion;
        any.then(|| {
            (
                Point::new(lo.x - d, lo.y - d),
                Point::new(hi.x + d, hi.y + d),
            )
        })
    }

    /// Initialises from the spots of a full-frame first frame (eq. 19).
    /// Without spots the predictor stays uninitialised.
    pub fn init_points(&mut self, points: &[Point]) {
        self.frame = 0;
        self.state = self.corners(points).map(|(tl, br)| RoiState {
            predicted_tl: tl,
            predicted_br: br,
            predicted_v: Point::default(),
            true_tl: tl,
            true_br: br,
            true_v: Point::default(),
        });
    }

    /// [`RoiPredictor::init_points`] with the spots' centres.
    pub fn init(&mut self, spots: &[Spot]) {
        let pts: Vec<Point> = spots.iter().map(Spot::center).collect();
        self.init_points(&pts);
    }

    /// The predicted corners of the next frame (eq. 17), `None` before
    /// initialisation. Also stores them as the predicted part of the state.
    pub fn predict_corners(&mut self) -> Option<(Point, Point)> {
        let s = self.state.as_mut()?;
        let tl = scale_add(s.true_tl, s.predicted_v, 1.0);
        let br = scale_add(s.true_br, s.predicted_v, 1.0);
        s.predicted_tl = tl;
        s.predicted_br = br;
        Some((tl, br))
    }

    /// The ROI to search in the next frame: the predicted corners rounded
    /// outwards to whole pixels and clipped to the `frame_w × frame_h` frame; the
    /// whole frame before initialisation or when the prediction leaves the frame.
    pub fn predict(&mut self, frame_w: usize, frame_h: usize) -> Rect {
        let full = Rect::full(frame_w, frame_h);
        let Some((tl, br)) = self.predict_corners() else {
            return full;
        };
        let clamp = |v: f64| v.clamp(-1e12, 1e12) as i64;
        Rect::from_corners_clamped(
            clamp(tl.x.floor()),
            clamp(tl.y.floor()),
            clamp(br.x.ceil()),
            clamp(br.y.ceil()),
            frame_w,
            frame_h,
        )
        .unwrap_or(full)
    }

    /// Updates the state from the centroids found in the current frame (eq. 18).
    /// The first update after construction (or after a reset) initialises by
    /// eq. (19). An update without spots resets the predictor.
    pub fn update_points(&mut self, points: &[Point]) {
        let Some(prev) = self.state else {
            self.init_points(points);
            return;
        };
        let Some((tl, br)) = self.corners(points) else {
            self.state = None;
            return;
        };
        let vt = Point::new(
            0.5 * ((tl.x - prev.true_tl.x) + (br.x - prev.true_br.x)),
            0.5 * ((tl.y - prev.true_tl.y) + (br.y - prev.true_br.y)),
        );
        let vp = Point::new(2.0 * vt.x - prev.true_v.x, 2.0 * vt.y - prev.true_v.y);
        self.frame += 1;
        self.state = Some(RoiState {
            predicted_tl: prev.predicted_tl,
            predicted_br: prev.predicted_br,
            predicted_v: vp,
            true_tl: tl,
            true_br: br,
            true_v: vt,
        });
    }

    /// [`RoiPredictor::update_points`] with the spots' centres.
    pub fn update(&mut self, spots: &[Spot]) {
        let pts: Vec<Point> = spots.iter().map(Spot::center).collect();
        self.update_points(&pts);
    }

    /// Forgets the state (the next update initialises again).
    pub fn reset(&mut self) {
        self.state = None;
        self.frame = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    #[test]
    fn hand_computed_sequence() {
        let mut r = RoiPredictor::new(RoiParams { expansion: 10.0 }).unwrap();
        assert_eq!(r.predict(640, 480), Rect::full(640, 480));
        // Frame 0 (full frame): spots at (100, 50) and (140, 80).
        r.init_points(&[p(100.0, 50.0), p(140.0, 80.0)]);
        let s = *r.state().unwrap();
        assert_eq!((s.true_tl, s.true_br), (p(90.0, 40.0), p(150.0, 90.0)));
        assert_eq!(
            (s.predicted_tl, s.predicted_v, s.true_v),
            (p(90.0, 40.0), p(0.0, 0.0), p(0.0, 0.0))
        );
        // Frame 1: predicted = true + V_p,0 = true.
        assert_eq!(r.predict(640, 480), Rect::new(90, 40, 61, 51));
        // The target moved by (+4, −2).
        r.update_points(&[p(104.0, 48.0), p(144.0, 78.0)]);
        let s = *r.state().unwrap();
        assert_eq!(s.true_tl, p(94.0, 38.0));
        assert_eq!(s.true_v, p(4.0, -2.0));
        // V_p,1 = 2·V_t,1 − V_t,0 = (8, −4).
        assert_eq!(s.predicted_v, p(8.0, -4.0));
        // Frame 2 prediction: P_l,t,1 + V_p,1 = (102, 34), P_r = (162, 84).
        assert_eq!(r.predict(640, 480), Rect::new(102, 34, 61, 51));
        assert_eq!(r.state().unwrap().predicted_tl, p(102.0, 34.0));
        // It moved by (+6, −2) (accelerating): V_t,2 = (6, −2), V_p,2 = (8, −2).
        r.update_points(&[p(110.0, 46.0), p(150.0, 76.0)]);
        let s = *r.state().unwrap();
        assert_eq!((s.true_v, s.predicted_v), (p(6.0, -2.0), p(8.0, -2.0)));
        // Frame 3: tl = (100, 36) + (8, −2) = (108, 34); br = (160, 86) + (8, −2) = (168, 84).
        assert_eq!(r.predict(640, 480), Rect::new(108, 34, 61, 51));
        assert_eq!(r.frame_index(), 2);
    }

    #[test]
    fn fractional_corners_round_outwards_and_clip() {
        let mut r = RoiPredictor::new(RoiParams { expansion: 2.5 }).unwrap();
        r.init_points(&[p(1.2, 3.7)]);
        // tl = (−1.3, 1.2) → floor (−2, 1) → clipped to 0; br = (3.7, 6.2) → ceil (4, 7).
        assert_eq!(r.predict(100, 100), Rect::new(0, 1, 5, 7));
        // A prediction wholly outside the frame gives the whole frame.
        r.init_points(&[p(500.0, 500.0)]);
        assert_eq!(r.predict(100, 100), Rect::full(100, 100));
    }

    #[test]
    fn no_spots_resets_and_reinitialises() {
        let mut r = RoiPredictor::new(RoiParams::default()).unwrap();
        r.update_points(&[p(300.0, 300.0)]);
        assert!(r.is_initialised());
        r.update_points(&[]);
        assert!(!r.is_initialised());
        assert_eq!(r.predict(1000, 800), Rect::full(1000, 800));
        r.update_points(&[p(f64::NAN, 1.0), p(400.0, 410.0)]);
        assert_eq!(r.state().unwrap().true_tl, p(300.0, 310.0));
        assert!(
            RoiPredictor::new(RoiParams {
                expansion: f64::NAN
            })
            .is_err()
        );
    }
}
