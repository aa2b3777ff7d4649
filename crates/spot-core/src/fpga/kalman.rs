//! The simplified Kalman filter (paper 2 §2.2, eqs. 8–10) and the track
//! bookkeeping the paper leaves out (NOTES paper-2 item 6).
//!
//! # The filter
//!
//! Per axis a constant-gain α-β filter with Δt = 1 frame:
//!
//! ```text
//! predict (eq. 9):  p⁻ = p + v,          v⁻ = v
//! update  (eq. 10): e = z − p⁻,  p = p⁻ + K_p·e,  v = v + K_v·e
//! ```
//!
//! with `K_p = 2^−kp_shift`, `K_v = 2^−kv_shift` (shifts instead of multipliers,
//! Fig. 4). Defaults K_p = 1/2, K_v = 1/4: stable (0 < K_p < 2, 0 < K_v < 4 − 2K_p)
//! and quick enough to follow the moving target; the steady-state noise gain of
//! an α-β filter, `σ_p²/σ_z² = (2α² + 2β − 3αβ) / (α(4 − 2α − β))`, is 0.455 for
//! these gains — a 32.6 % drop in the standard deviation of a static spot. The
//! paper's 63.3 % drop in peak-to-peak jitter needs about K_p = 1/8, K_v = 1/64
//! (noise gain 0.121), at the price of a slow response. The f64 reference runs
//! the filter in f64; the fixed-point model keeps `p` in `s(24,10)`, `v` in
//! `s(20,10)` and rounds each shift half up.
//!
//! # Tracks (what the paper does not define)
//!
//! * **Prediction → ROI.** Each track predicts `p⁻` for the next frame; the ROI
//!   of [`crate::fpga::roi_fifo`] is placed there (the prediction rounded to the
//!   8-fraction-bit seed format). The fit in that ROI is the measurement `z`.
//! * **Presence.** A track's ROI holds its spot when at least one 3×3 window
//!   wholly inside the ROI passes the candidate test (the detector's own rule).
//! * **Association.** The full-frame detector runs on every frame (it sits in the
//!   stream path and costs nothing extra in hardware). Its survivors are matched
//!   one-to-one to tracks by gated nearest neighbour: all (track, survivor) pairs
//!   within `gate` pixels of the track's prediction, taken in increasing distance
//!   (ties by track id, then survivor order). A track whose ROI missed its spot
//!   but that has a matched survivor is **re-acquired**: it is measured in an ROI
//!   at the survivor (flag `REACQUIRED`).
//! * **Birth.** Unmatched survivors start tracks (up to `max_tracks`), measured
//!   at once; position = the measurement, velocity 0. Beyond `max_tracks` a spot
//!   is still measured and reported, untracked (`id = u32::MAX`).
//! * **Death.** A track neither measured nor re-acquired coasts (`p ← p⁻`) and
//!   counts a miss; after `max_missed` consecutive misses it is deleted.
//! * **Duplicates.** Two tracks whose measurements lie within `min_separation`
//!   pixels measured the same spot: the younger (higher id) is deleted.

use crate::error::{Error, check};
use crate::fpga::datapath::audit::Audit;
use crate::fpga::datapath::q::Fx;
use crate::fpga::datapath::signals::{KalE, KalP, KalV};
use crate::geom::Point;

/// Parameters of the tracker.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct KalmanParams {
    /// `K_p = 2^−kp_shift` (eq. 10; default 1 → 1/2). 0..=8.
    pub kp_shift: u32,
    /// `K_v = 2^−kv_shift` (eq. 10; default 2 → 1/4). 0..=10.
    pub kv_shift: u32,
    /// Association gate, pixels.
    pub gate: f64,
    /// Consecutive misses before a track is deleted.
    pub max_missed: u32,
    /// Most tracks kept (the RTL's number of ROI capture units).
    pub max_tracks: usize,
    /// Tracks whose measurements are closer than this (pixels) are duplicates.
    pub min_separation: f64,
}

impl Default for KalmanParams {
    fn default() -> Self {
        KalmanParams {
            kp_shift: 1,
            kv_shift: 2,
            gate: 4.0,
            max_missed: 2,
            max_tracks: 64,
            min_separation: 1.5,
        }
    }
}

impl KalmanParams {
    /// The paper gives no values; the defaults are the suggested 1/2 and 1/4.
    pub fn paper_exact() -> Self {
        KalmanParams::default()
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("kalman.kp_shift", self.kp_shift as usize, 0, 8)?;
        check::int_in_range("kalman.kv_shift", self.kv_shift as usize, 0, 10)?;
        check::in_range("kalman.gate", self.gate, 0.5, 1000.0)?;
        check::int_in_range("kalman.max_missed", self.max_missed as usize, 0, 1000)?;
        check::int_in_range("kalman.max_tracks", self.max_tracks, 1, 4096)?;
        check::in_range("kalman.min_separation", self.min_separation, 0.0, 100.0)?;
        Ok(())
    }

    /// The steady-state variance ratio σ_p²/σ_z² of the filtered position for a
    /// static target under white measurement noise (the α-β filter formula).
    pub fn noise_gain(&self) -> f64 {
        let a = (-(self.kp_shift as f64)).exp2();
        let b = (-(self.kv_shift as f64)).exp2();
        (2.0 * a * a + 2.0 * b - 3.0 * a * b) / (a * (4.0 - 2.0 * a - b))
    }
}

/// A 2-axis α-β filter in some arithmetic.
pub trait Filter2: Clone + std::fmt::Debug + Send {
    /// A filter at `z` with zero velocity.
    fn init(z: Point, params: &KalmanParams, audit: &mut Audit) -> Self;
    /// The prediction `p⁻ = p + v` for the next frame (eq. 9).
    fn predict(&self) -> Point;
    /// Eq. (9) then eq. (10) with the measurement `z`.
    fn update(&mut self, z: Point, params: &KalmanParams, audit: &mut Audit);
    /// Eq. (9) only (no measurement): `p ← p⁻`.
    fn coast(&mut self, audit: &mut Audit);
    /// The filtered position `p`.
    fn position(&self) -> Point;
    /// The velocity, pixels per frame.
    fn velocity(&self) -> Point;
    /// The raw fixed-point state `[px, py, vx, vy]`, for golden vectors (`None`
    /// for the f64 filter).
    fn raw_state(&self) -> Option<[i64; 4]> {
        None
    }
}

/// The f64 α-β filter (reference).
#[derive(Clone, Debug, PartialEq)]
pub struct AlphaBeta {
    p: Point,
    v: Point,
}

impl Filter2 for AlphaBeta {
    fn init(z: Point, _: &KalmanParams, _: &mut Audit) -> Self {
        AlphaBeta {
            p: z,
            v: Point::default(),
        }
    }
    fn predict(&self) -> Point {
        self.p + self.v
    }
    fn update(&mut self, z: Point, params: &KalmanParams, _: &mut Audit) {
        let kp = (-(params.kp_shift as f64)).exp2();
        let kv = (-(params.kv_shift as f64)).exp2();
        let pred = self.predict();
        let e = z - pred;
        self.p = Point::new(pred.x + kp * e.x, pred.y + kp * e.y);
        self.v = Point::new(self.v.x + kv * e.x, self.v.y + kv * e.y);
    }
    fn coast(&mut self, _: &mut Audit) {
        self.p = self.predict();
    }
    fn position(&self) -> Point {
        self.p
    }
    fn velocity(&self) -> Point {
        self.v
    }
}

/// Fraction bits of the fixed filter's position and velocity.
pub const KAL_FRAC: u32 = 10;

/// The fixed-point α-β filter: `p` in `kal_p`, `v` in `kal_v`, shifts rounded half up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AlphaBetaFixed {
    p: [Fx<KalP>; 2],
    v: [Fx<KalV>; 2],
}

impl AlphaBetaFixed {
    fn to_raw(v: f64) -> i128 {
        // Measurements come from the fixed fit in Q.10 (exact); other inputs round.
        (v * (KAL_FRAC as f64).exp2()).round() as i128
    }

    /// Raw state `[px, py, vx, vy]` (golden vectors).
    pub fn raw(&self) -> [i64; 4] {
        [
            self.p[0].raw(),
            self.p[1].raw(),
            self.v[0].raw(),
            self.v[1].raw(),
        ]
    }
}

#[inline]
fn shift_half_up(e: i128, s: u32) -> i128 {
    if s == 0 {
        e
    } else {
        (e + (1i128 << (s - 1))) >> s
    }
}

impl Filter2 for AlphaBetaFixed {
    fn init(z: Point, _: &KalmanParams, audit: &mut Audit) -> Self {
        AlphaBetaFixed {
            p: [
                Fx::narrow(Self::to_raw(z.x), KAL_FRAC, audit),
                Fx::narrow(Self::to_raw(z.y), KAL_FRAC, audit),
            ],
            v: [Fx::ZERO, Fx::ZERO],
        }
    }
    fn predict(&self) -> Point {
        let s = (KAL_FRAC as f64).exp2();
        Point::new(
            (self.p[0].wide() + self.v[0].wide()) as f64 / s,
            (self.p[1].wide() + self.v[1].wide()) as f64 / s,
        )
    }
    fn update(&mut self, z: Point, params: &KalmanParams, audit: &mut Audit) {
        let zr = [Self::to_raw(z.x), Self::to_raw(z.y)];
        for ax in 0..2 {
            let pred = Fx::<KalP>::exact(self.p[ax].wide() + self.v[ax].wide(), audit);
            let e = Fx::<KalE>::exact(zr[ax] - pred.wide(), audit);
            self.p[ax] = Fx::exact(
                pred.wide() + shift_half_up(e.wide(), params.kp_shift),
                audit,
            );
            self.v[ax] = Fx::exact(
                self.v[ax].wide() + shift_half_up(e.wide(), params.kv_shift),
                audit,
            );
        }
    }
    fn coast(&mut self, audit: &mut Audit) {
        for ax in 0..2 {
            self.p[ax] = Fx::exact(self.p[ax].wide() + self.v[ax].wide(), audit);
        }
    }
    fn position(&self) -> Point {
        let s = (KAL_FRAC as f64).exp2();
        Point::new(self.p[0].raw() as f64 / s, self.p[1].raw() as f64 / s)
    }
    fn velocity(&self) -> Point {
        let s = (KAL_FRAC as f64).exp2();
        Point::new(self.v[0].raw() as f64 / s, self.v[1].raw() as f64 / s)
    }
    fn raw_state(&self) -> Option<[i64; 4]> {
        Some(self.raw())
    }
}

/// One track of the streaming path: its α-β filter and the bookkeeping around it.
#[derive(Clone, Debug)]
pub struct FilterTrack<F> {
    /// Stable id (never reused within a sequence).
    pub id: u32,
    /// The filter.
    pub filter: F,
    /// Consecutive frames without a measurement.
    pub missed: u32,
    /// Frames since birth.
    pub age: u32,
    /// Eq. (19)'s σ input for the next frame: the raw κ (fixed) or grey std (f64).
    pub grey: Option<f64>,
    /// Radius of the spot measured in the last frame, pixels (NaN after a coast).
    pub radius: f64,
}

/// Gated nearest-neighbour one-to-one association: returns, for each track, the
/// index of its survivor, if any. Deterministic: pairs in increasing squared
/// distance, ties broken by track index then survivor index.
pub fn associate(
    predictions: &[Point],
    survivors: &[Point],
    gate: f64,
    pairs: &mut Vec<(f64, usize, usize)>,
    out: &mut Vec<Option<usize>>,
) {
    out.clear();
    out.resize(predictions.len(), None);
    let g2 = gate * gate;
    pairs.clear();
    for (t, p) in predictions.iter().enumerate() {
        for (s, q) in survivors.iter().enumerate() {
            let d = p.distance_sq(*q);
            if d <= g2 {
                pairs.push((d, t, s));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for &(_, t, s) in pairs.iter() {
        if out[t].is_none() && !out.contains(&Some(s)) {
            out[t] = Some(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fpga::surface_fit::tests::SplitMixRng;

    fn run_static<F: Filter2>(
        gains: &KalmanParams,
        frames: usize,
        noise: f64,
    ) -> (f64, f64, f64, f64) {
        let mut rng = SplitMixRng::new(99);
        let mut audit = Audit::new();
        let truth = Point::new(100.37, 50.81);
        let z0 = Point::new(
            truth.x + noise * rng.normal(),
            truth.y + noise * rng.normal(),
        );
        let mut f = F::init(z0, gains, &mut audit);
        let (mut raw, mut filt) = (Vec::new(), Vec::new());
        for _ in 0..frames {
            let z = Point::new(
                truth.x + noise * rng.normal(),
                truth.y + noise * rng.normal(),
            );
            f.update(z, gains, &mut audit);
            raw.push(z.x);
            filt.push(f.position().x);
        }
        // Skip the settling frames.
        let s = 20;
        let pp = |v: &[f64]| {
            v[s..].iter().cloned().fold(f64::MIN, f64::max)
                - v[s..].iter().cloned().fold(f64::MAX, f64::min)
        };
        let sd = |v: &[f64]| {
            let m = v[s..].iter().sum::<f64>() / (v.len() - s) as f64;
            (v[s..].iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - s - 1) as f64).sqrt()
        };
        assert_eq!(audit.total_overflows(), 0);
        (pp(&raw), pp(&filt), sd(&raw), sd(&filt))
    }

    #[test]
    fn static_spot_jitter_matches_alpha_beta_theory() {
        for (kp, kv) in [(1u32, 2u32), (3, 6)] {
            let gains = KalmanParams {
                kp_shift: kp,
                kv_shift: kv,
                ..KalmanParams::default()
            };
            let (pp_raw, pp_f, sd_raw, sd_f) = run_static::<AlphaBeta>(&gains, 2000, 0.05);
            let ratio = sd_f / sd_raw;
            let theory = gains.noise_gain().sqrt();
            println!(
                "K_p=1/{} K_v=1/{}: std ratio {ratio:.3} (theory {theory:.3}), peak-to-peak {:+.1} %",
                1 << kp,
                1 << kv,
                100.0 * (pp_f / pp_raw - 1.0)
            );
            assert!((ratio - theory).abs() < 0.05, "{ratio} vs {theory}");
            // The fixed filter follows the f64 one to its LSB.
            let (_, _, _, sd_fx) = run_static::<AlphaBetaFixed>(&gains, 2000, 0.05);
            assert!((sd_fx - sd_f).abs() < 2e-3, "{sd_fx} vs {sd_f}");
        }
    }

    #[test]
    fn tracks_a_constant_velocity_without_lag() {
        let gains = KalmanParams::default();
        let mut audit = Audit::new();
        let mut f = AlphaBetaFixed::init(Point::new(10.0, 20.0), &gains, &mut audit);
        let mut g = AlphaBeta::init(Point::new(10.0, 20.0), &gains, &mut audit);
        for k in 1..60 {
            let z = Point::new(10.0 + 1.5 * k as f64, 20.0 - 0.75 * k as f64);
            f.update(z, &gains, &mut audit);
            g.update(z, &gains, &mut audit);
        }
        // After settling, the prediction equals the next measurement.
        let next = Point::new(10.0 + 1.5 * 60.0, 20.0 - 0.75 * 60.0);
        assert!(g.predict().distance(next) < 1e-6);
        assert!(
            f.predict().distance(next) < 4.0 / 1024.0,
            "{:?}",
            f.predict()
        );
        assert!((f.velocity().x - 1.5).abs() < 4.0 / 1024.0);
    }

    #[test]
    fn association_is_one_to_one_and_gated() {
        let preds = [
            Point::new(0.0, 0.0),
            Point::new(3.0, 0.0),
            Point::new(50.0, 50.0),
        ];
        let surv = [
            Point::new(2.0, 0.0),
            Point::new(0.5, 0.0),
            Point::new(80.0, 0.0),
        ];
        let mut out = Vec::new();
        associate(&preds, &surv, 4.0, &mut Vec::new(), &mut out);
        assert_eq!(out, vec![Some(1), Some(0), None]);
        // Both tracks want survivor 0 — the nearer wins.
        let surv = [Point::new(1.6, 0.0), Point::new(5.0, 0.0)];
        associate(&preds[..2], &surv, 4.0, &mut Vec::new(), &mut out);
        // (t1, s0) is the closest pair; t0's only candidate is then taken.
        assert_eq!(out, vec![None, Some(0)]);
    }
}
