//! Association of detections with tracks: common motion first, then gated
//! one-to-one matching.
//!
//! The spots of a cooperative target (paper 1's 12 LEDs) move together. Under
//! an unexpected acceleration every track's own prediction is off by nearly
//! the same vector, often by more than the spacing of the spots, so matching
//! each prediction to its nearest detection would swap identities. The
//! [`Associator`] therefore
//!
//! 1. tests the predictions as they are (zero common shift): if every track
//!    (or every detection) finds a partner within the gate, that is the answer;
//! 2. otherwise votes for a common shift: each detection near one of a few
//!    seed tracks proposes `d − p`; a proposal scores the number of tracks that
//!    then have a detection within the gate; the best score wins, ties going
//!    to the smaller shift (a regular grid also scores well one pitch off, but
//!    never better than the true shift when the spots are all found);
//! 3. refines the motion by least squares over the inlier pairs — a shift, or
//!    with [`AssocParams::similarity`] and at least three pairs a similarity
//!    (scale and rotation about the predictions' centroid, which absorbs the
//!    looming of a target moving along the optical axis);
//! 4. matches the moved predictions to the detections one to one, nearest
//!    pairs first, within the gate.
//!
//! Everything is deterministic (fixed tie-breaks) and allocation-free once
//! the scratch vectors have grown.

use crate::geom::Point;

/// Parameters of the association (part of [`super::TrackerParams`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssocParams {
    /// A detection and a moved prediction match within this distance, px.
    pub gate: f64,
    /// Largest common shift considered, px.
    pub max_shift: f64,
    /// Fit scale and rotation as well as the shift (≥ 3 inlier pairs).
    pub similarity: bool,
}

/// The motion common to all tracks, from predictions to measurements:
/// `q = center + scale·R(rotation)·(p − center) + shift`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommonMotion {
    /// Translation, px.
    pub shift: Point,
    /// Scale factor (1 for a pure shift).
    pub scale: f64,
    /// Rotation, radians (0 for a pure shift).
    pub rotation: f64,
    /// Centre of the scale and rotation (the predictions' centroid), px.
    pub center: Point,
    /// Pairs that supported the motion.
    pub inliers: usize,
}

impl Default for CommonMotion {
    fn default() -> Self {
        CommonMotion {
            shift: Point::default(),
            scale: 1.0,
            rotation: 0.0,
            center: Point::default(),
            inliers: 0,
        }
    }
}

impl CommonMotion {
    /// Moves a prediction.
    pub fn apply(&self, p: Point) -> Point {
        let (s, c) = self.rotation.sin_cos();
        let d = p - self.center;
        Point::new(
            self.center.x + self.scale * (c * d.x - s * d.y) + self.shift.x,
            self.center.y + self.scale * (s * d.x + c * d.y) + self.shift.y,
        )
    }
}

/// At most this many tracks seed shift proposals.
const MAX_SEEDS: usize = 8;
/// At most this many detections per seed propose a shift.
const MAX_PER_SEED: usize = 32;
/// Shift proposals refined per association.
const TOP_SHIFTS: usize = 4;
/// Below this many track × detection pairs, searches are brute force.
const BRUTE_FORCE_PAIRS: usize = 4096;

/// The association stage with its scratch buffers.
#[derive(Clone, Debug, Default)]
pub struct Associator {
    /// Detection indices sorted by x, and their x values.
    order: Vec<u32>,
    xs: Vec<f64>,
    near: Vec<(f64, u32)>,
    moved: Vec<Point>,
    pairs: Vec<(f64, u32, u32)>,
    taken: Vec<bool>,
}

impl Associator {
    /// A stage with empty buffers.
    pub fn new() -> Self {
        Associator::default()
    }

    fn index(&mut self, dets: &[Point]) {
        self.order.clear();
        self.order.extend(0..dets.len() as u32);
        self.order
            .sort_by(|&a, &b| dets[a as usize].x.total_cmp(&dets[b as usize].x).then(a.cmp(&b)));
        self.xs.clear();
        self.xs.extend(self.order.iter().map(|&i| dets[i as usize].x));
    }

    /// Calls `f(index, distance²)` for every detection within `r` of `p`.
    fn for_each_near(&self, dets: &[Point], p: Point, r: f64, mut f: impl FnMut(usize, f64)) {
        let r2 = r * r;
        if dets.len() * 8 <= BRUTE_FORCE_PAIRS {
            for (i, d) in dets.iter().enumerate() {
                let e = d.distance_sq(p);
                if e <= r2 {
                    f(i, e);
                }
            }
            return;
        }
        let lo = self.xs.partition_point(|&x| x < p.x - r);
        for k in lo..self.xs.len() {
            if self.xs[k] > p.x + r {
                break;
            }
            let i = self.order[k] as usize;
            let e = dets[i].distance_sq(p);
            if e <= r2 {
                f(i, e);
            }
        }
    }

    /// Number of predictions, moved by `shift`, with a detection within the gate.
    fn score(&self, preds: &[Point], dets: &[Point], shift: Point, gate: f64) -> usize {
        let mut n = 0;
        for &p in preds {
            let mut hit = false;
            self.for_each_near(dets, p + shift, gate, |_, _| hit = true);
            n += hit as usize;
        }
        n
    }

    /// Associates `dets` with `preds`: `out[t]` is the detection of track `t`,
    /// if any. Returns the common motion used. Non-finite points never match.
    pub fn associate(
        &mut self,
        preds: &[Point],
        dets: &[Point],
        params: &AssocParams,
        out: &mut Vec<Option<usize>>,
    ) -> CommonMotion {
        out.clear();
        out.resize(preds.len(), None);
        if preds.is_empty() || dets.is_empty() {
            return CommonMotion::default();
        }
        self.index(dets);
        let gate = params.gate;
        let want = preds.len().min(dets.len());
        // 1. The predictions as they are.
        let zero = (self.score(preds, dets, Point::default(), gate), Point::default());
        let mut top = [zero; TOP_SHIFTS];
        let mut ntop = 1;
        // 2. Vote for a common shift, keeping the best few distinct proposals.
        if zero.0 < want {
            let seeds = preds.len().min(MAX_SEEDS);
            for k in 0..seeds {
                // Seeds spread over the track list (deterministic).
                let p = preds[k * preds.len() / seeds];
                if !p.is_finite() {
                    continue;
                }
                self.near.clear();
                let mut near = std::mem::take(&mut self.near);
                self.for_each_near(dets, p, params.max_shift, |i, e| near.push((e, i as u32)));
                near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                near.truncate(MAX_PER_SEED);
                for &(_, i) in &near {
                    let s = dets[i as usize] - p;
                    let n = self.score(preds, dets, s, gate);
                    insert_top(&mut top, &mut ntop, (n, s), gate);
                }
                self.near = near;
            }
        }
        // 3. Least-squares refinement over the inlier pairs (nearest detection),
        // twice (the second round collects its pairs with the refined motion).
        // With several proposals (a looming target: the shift alone leaves the
        // outer spots outside the gate, and a shift one pitch off can score
        // more), each is refined and the motion matching most tracks wins.
        let mut motion = CommonMotion {
            shift: top[0].1,
            ..CommonMotion::default()
        };
        let mut best_score = 0;
        for &(n, shift) in &top[..ntop] {
            if n == 0 {
                continue;
            }
            let mut m = CommonMotion {
                shift,
                ..CommonMotion::default()
            };
            for _ in 0..2 {
                self.pairs.clear();
                for (t, &p) in preds.iter().enumerate() {
                    let mut nearest: Option<(f64, usize)> = None;
                    self.for_each_near(dets, m.apply(p), gate, |i, e| {
                        if nearest.is_none_or(|(be, bi)| e < be || (e == be && i < bi)) {
                            nearest = Some((e, i));
                        }
                    });
                    if let Some((e, i)) = nearest {
                        self.pairs.push((e, t as u32, i as u32));
                    }
                }
                if self.pairs.is_empty() {
                    break;
                }
                m = fit_motion(preds, dets, &self.pairs, params.similarity);
            }
            let mut score = 0;
            for &p in preds {
                let mut hit = false;
                self.for_each_near(dets, m.apply(p), gate, |_, _| hit = true);
                score += hit as usize;
            }
            // Strictly better only: ties keep the earlier (higher-voted,
            // smaller) proposal.
            if score > best_score {
                best_score = score;
                motion = m;
            }
            if score >= want {
                break;
            }
        }
        // 4. Gated one-to-one matching of the moved predictions.
        self.moved.clear();
        self.moved.extend(preds.iter().map(|&p| motion.apply(p)));
        self.pairs.clear();
        let moved = std::mem::take(&mut self.moved);
        let mut pairs = std::mem::take(&mut self.pairs);
        for (t, &p) in moved.iter().enumerate() {
            self.for_each_near(dets, p, gate, |i, e| pairs.push((e, t as u32, i as u32)));
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.taken.clear();
        self.taken.resize(dets.len(), false);
        for &(_, t, i) in &pairs {
            if out[t as usize].is_none() && !self.taken[i as usize] {
                out[t as usize] = Some(i as usize);
                self.taken[i as usize] = true;
            }
        }
        self.moved = moved;
        self.pairs = pairs;
        motion
    }
}

/// Keeps `top[..*n]` the best distinct proposals, best first: more tracks
/// matched, then the smaller shift. Proposals within `gate` of a kept one are
/// the same hypothesis (the better of the two is kept).
fn insert_top(top: &mut [(usize, Point); TOP_SHIFTS], n: &mut usize, cand: (usize, Point), gate: f64) {
    let better = |a: &(usize, Point), b: &(usize, Point)| {
        a.0 > b.0 || (a.0 == b.0 && a.1.x * a.1.x + a.1.y * a.1.y < b.1.x * b.1.x + b.1.y * b.1.y)
    };
    if let Some(k) = top[..*n].iter().position(|t| t.1.distance(cand.1) <= gate) {
        if better(&cand, &top[k]) {
            top[k] = cand;
        } else {
            return;
        }
    } else if *n < TOP_SHIFTS {
        top[*n] = cand;
        *n += 1;
    } else if better(&cand, &top[*n - 1]) {
        top[*n - 1] = cand;
    } else {
        return;
    }
    // Restore the order (insertion sort of a handful).
    let mut i = top[..*n].iter().position(|t| *t == cand).unwrap_or(0);
    while i > 0 && better(&top[i], &top[i - 1]) {
        top.swap(i, i - 1);
        i -= 1;
    }
    while i + 1 < *n && better(&top[i + 1], &top[i]) {
        top.swap(i, i + 1);
        i += 1;
    }
}

/// Least-squares shift (or similarity) mapping `preds[t]` onto `dets[i]` for the
/// given pairs.
fn fit_motion(
    preds: &[Point],
    dets: &[Point],
    pairs: &[(f64, u32, u32)],
    similarity: bool,
) -> CommonMotion {
    let n = pairs.len() as f64;
    let (mut pc, mut dc) = (Point::default(), Point::default());
    for &(_, t, i) in pairs {
        pc = pc + preds[t as usize];
        dc = dc + dets[i as usize];
    }
    pc = Point::new(pc.x / n, pc.y / n);
    dc = Point::new(dc.x / n, dc.y / n);
    let mut m = CommonMotion {
        shift: dc - pc,
        scale: 1.0,
        rotation: 0.0,
        center: pc,
        inliers: pairs.len(),
    };
    if similarity && pairs.len() >= 3 {
        // q − dc = a·(p − pc) with complex a = s·e^{iθ}: a = Σ conj(p')·q' / Σ |p'|².
        let (mut re, mut im, mut norm) = (0.0, 0.0, 0.0);
        for &(_, t, i) in pairs {
            let p = preds[t as usize] - pc;
            let q = dets[i as usize] - dc;
            re += p.x * q.x + p.y * q.y;
            im += p.x * q.y - p.y * q.x;
            norm += p.x * p.x + p.y * p.y;
        }
        // A spread of less than a pixel cannot tell scale from noise.
        if norm > n {
            let scale = re.hypot(im) / norm;
            let rotation = im.atan2(re);
            // Plausible frame-to-frame changes only (a bad vote must not fold the target).
            if (0.5..=2.0).contains(&scale) && rotation.abs() <= 0.5 {
                m.scale = scale;
                m.rotation = rotation;
            }
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(dx: f64, dy: f64) -> Vec<Point> {
        let mut v = Vec::new();
        for r in 0..3 {
            for c in 0..4 {
                v.push(Point::new(100.0 + 20.0 * c as f64 + dx, 50.0 + 20.0 * r as f64 + dy));
            }
        }
        v
    }

    fn params() -> AssocParams {
        AssocParams {
            gate: 4.0,
            max_shift: 1000.0,
            similarity: true,
        }
    }

    #[test]
    fn large_common_shift_keeps_identities() {
        // The target jumped 47 px right and 13 px up: more than two pitches.
        let preds = grid(0.0, 0.0);
        let mut dets = grid(47.0, -13.0);
        dets.reverse();
        let mut a = Associator::new();
        let mut out = Vec::new();
        let m = a.associate(&preds, &dets, &params(), &mut out);
        assert!((m.shift.x - 47.0).abs() < 1e-9 && (m.shift.y + 13.0).abs() < 1e-9, "{m:?}");
        for (t, o) in out.iter().enumerate() {
            assert_eq!(*o, Some(11 - t), "track {t}");
        }
    }

    #[test]
    fn shift_of_one_pitch_with_missing_spots() {
        // Shifted by exactly one pitch, two spots of the leading column lost:
        // the zero-shift hypothesis matches 9 tracks (to the wrong spots), the
        // true shift 10, so the vote still finds it.
        let preds = grid(0.0, 0.0);
        let all = grid(20.0, 0.0);
        let dets: Vec<Point> = all.iter().enumerate().filter(|(i, _)| *i != 3 && *i != 7).map(|(_, p)| *p).collect();
        let mut a = Associator::new();
        let mut out = Vec::new();
        let m = a.associate(&preds, &dets, &params(), &mut out);
        assert!((m.shift.x - 20.0).abs() < 1e-9, "{m:?}");
        assert_eq!(out.iter().filter(|o| o.is_some()).count(), 10);
        assert_eq!(out[3], None);
        assert_eq!(out[7], None);
        assert_eq!(out[0].map(|i| dets[i]), Some(all[0]));
    }

    #[test]
    fn similarity_absorbs_looming() {
        // The target grows by 8 % about its centre and drifts: the outer spots
        // move 5 px relative to the centre ones, more than the gate.
        let preds = grid(0.0, 0.0);
        let c = Point::new(130.0, 70.0);
        let dets: Vec<Point> = preds
            .iter()
            .map(|p| Point::new(c.x + 1.08 * (p.x - c.x) + 30.0, c.y + 1.08 * (p.y - c.y) + 2.0))
            .collect();
        let mut a = Associator::new();
        let mut out = Vec::new();
        let p = AssocParams { gate: 3.0, ..params() };
        let m = a.associate(&preds, &dets, &p, &mut out);
        assert!((m.scale - 1.08).abs() < 1e-9, "{m:?}");
        assert!(out.iter().enumerate().all(|(t, o)| *o == Some(t)), "{out:?}");
        let without = AssocParams { similarity: false, ..p };
        a.associate(&preds, &dets, &without, &mut out);
        assert!(out.iter().filter(|o| o.is_some()).count() < 12);
    }

    #[test]
    fn empty_and_non_finite_inputs() {
        let mut a = Associator::new();
        let mut out = Vec::new();
        a.associate(&[], &[Point::new(1.0, 1.0)], &params(), &mut out);
        assert!(out.is_empty());
        a.associate(&[Point::new(1.0, 1.0)], &[], &params(), &mut out);
        assert_eq!(out, vec![None]);
        let nan = Point::new(f64::NAN, 0.0);
        a.associate(&[nan, Point::new(5.0, 5.0)], &[nan, Point::new(5.5, 5.0)], &params(), &mut out);
        assert_eq!(out, vec![None, Some(1)]);
    }

    #[test]
    fn many_spots_use_the_sorted_index() {
        // 400 stars on a jittered grid, shifted by (3.3, −2.1): the indexed
        // search must give the same answer as the brute-force one would.
        let mut preds = Vec::new();
        let mut s = 7u64;
        let mut u = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in 0..400 {
            preds.push(Point::new((k % 20) as f64 * 25.0 + 5.0 * u(), (k / 20) as f64 * 25.0 + 5.0 * u()));
        }
        let dets: Vec<Point> = preds.iter().rev().map(|p| *p + Point::new(3.3, -2.1)).collect();
        let mut a = Associator::new();
        let mut out = Vec::new();
        let m = a.associate(&preds, &dets, &params(), &mut out);
        assert!((m.shift.x - 3.3).abs() < 1e-9);
        assert!(out.iter().enumerate().all(|(t, o)| *o == Some(399 - t)));
    }
}
