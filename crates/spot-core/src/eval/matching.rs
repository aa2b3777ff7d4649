//! One-to-one matching of detections to ground truth.
//!
//! Pairs are formed greedily in order of increasing distance among all pairs
//! closer than the gate, so each truth point and each detection is used at most
//! once. For sparse spots (separations much larger than the gate) this is the
//! optimal assignment; it is deterministic for any input order.

use crate::geom::Point;

/// The outcome of matching one frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Matching {
    /// `(truth index, detection index)` pairs, sorted by truth index.
    pub pairs: Vec<(usize, usize)>,
    /// Truth points with no detection within the gate.
    pub missed: Vec<usize>,
    /// Detections with no truth point within the gate.
    pub spurious: Vec<usize>,
}

impl Matching {
    /// Number of matched pairs.
    pub fn matched(&self) -> usize {
        self.pairs.len()
    }
}

/// Matches `found` to `truth` one-to-one, nearest first, pairs farther apart than
/// `gate` pixels are never formed.
///
/// ```
/// use spot_core::eval::matching::match_points;
/// use spot_core::geom::Point;
/// let truth = [Point::new(10.0, 10.0), Point::new(20.0, 10.0)];
/// let found = [Point::new(20.2, 10.1), Point::new(50.0, 50.0), Point::new(10.1, 9.9)];
/// let m = match_points(&truth, &found, 2.0);
/// assert_eq!(m.pairs, vec![(0, 2), (1, 0)]);
/// assert_eq!(m.spurious, vec![1]);
/// assert!(m.missed.is_empty());
/// ```
pub fn match_points(truth: &[Point], found: &[Point], gate: f64) -> Matching {
    let gate_sq = gate * gate;
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (ti, t) in truth.iter().enumerate() {
        for (fi, f) in found.iter().enumerate() {
            let d = t.distance_sq(*f);
            // NaN distances (non-finite detections) never match.
            if d <= gate_sq {
                candidates.push((d, ti, fi));
            }
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut truth_used = vec![false; truth.len()];
    let mut found_used = vec![false; found.len()];
    let mut pairs = Vec::new();
    for (_, ti, fi) in candidates {
        if !truth_used[ti] && !found_used[fi] {
            truth_used[ti] = true;
            found_used[fi] = true;
            pairs.push((ti, fi));
        }
    }
    pairs.sort_unstable();
    Matching {
        pairs,
        missed: (0..truth.len()).filter(|&i| !truth_used[i]).collect(),
        spurious: (0..found.len()).filter(|&i| !found_used[i]).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_pair_wins_a_contested_detection() {
        // Two truths compete for one detection; the nearer one gets it.
        let truth = [Point::new(0.0, 0.0), Point::new(1.0, 0.0)];
        let found = [Point::new(0.8, 0.0)];
        let m = match_points(&truth, &found, 2.0);
        assert_eq!(m.pairs, vec![(1, 0)]);
        assert_eq!(m.missed, vec![0]);
    }

    #[test]
    fn gate_and_nan_are_respected() {
        let truth = [Point::new(0.0, 0.0)];
        let found = [Point::new(f64::NAN, 0.0), Point::new(3.0, 0.0)];
        let m = match_points(&truth, &found, 2.5);
        assert!(m.pairs.is_empty());
        assert_eq!(m.spurious, vec![0, 1]);
        assert!(match_points(&[], &[], 1.0).pairs.is_empty());
    }

    #[test]
    fn order_independent() {
        let truth: Vec<Point> = (0..20).map(|i| Point::new(i as f64 * 3.0, 1.0)).collect();
        let found: Vec<Point> = (0..20)
            .map(|i| Point::new(i as f64 * 3.0 + 1.2, 1.0))
            .collect();
        let m1 = match_points(&truth, &found, 1.6);
        let rev: Vec<Point> = found.iter().rev().copied().collect();
        let m2 = match_points(&truth, &rev, 1.6);
        let back: Vec<(usize, usize)> = m2.pairs.iter().map(|&(t, f)| (t, 19 - f)).collect();
        assert_eq!(m1.pairs, back);
    }
}
