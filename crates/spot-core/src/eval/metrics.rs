//! Accuracy metrics: bias, std and RMSE per axis and radially, RMSE over the
//! Cramér–Rao bound, recall and precision, and the papers' own metrics.
//!
//! Every accuracy figure `spot` reports is a bias, a std **and** an RMSE against
//! ground truth over random sub-pixel positions, and the ratio RMSE / CRLB —
//! never a std alone (a biased estimator can have a tiny std; paper 2's Table 1
//! is an example, see `../shared/papers/NOTES.md`).
//!
//! Conventions: std is the population standard deviation (divide by n), so that
//! `rmse² = bias² + std²` holds exactly. The bound of a set of spots is the RMS
//! of the per-spot bounds, `sqrt(mean(crlb²))`, so `rmse / crlb` compares mean
//! squared error with mean minimum variance.
//!
//! **Calibration of the reported uncertainty.** Where a method reports a
//! per-spot σ (`sigma_x`, `sigma_y` of `spot detect`), the *pull*
//! `(x − x_true) / σ_x` of a well-calibrated method has std 1: [`Pulls`] gives
//! its std per axis over the matched estimates that carry a finite σ > 0
//! (below 1: the method over-states its error; above 1: it claims more than it
//! achieves — e.g. σ below the Cramér–Rao bound).

use crate::eval::matching::match_points;
use crate::geom::Point;
use crate::spot::Flags;

/// Bias, standard deviation and RMSE of one coordinate's errors.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AxisStats {
    /// Mean signed error (estimate − truth), px.
    pub bias: f64,
    /// Population standard deviation of the error, px.
    pub std: f64,
    /// Root-mean-square error, px (`rmse² = bias² + std²`).
    pub rmse: f64,
}

/// Error statistics of a set of matched estimates.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ErrorStats {
    /// Number of matched estimates.
    pub n: usize,
    /// x-axis statistics.
    pub x: AxisStats,
    /// y-axis statistics.
    pub y: AxisStats,
    /// Radial RMSE `sqrt(mean(dx² + dy²))`, px.
    pub rmse_r: f64,
    /// RMS of the per-spot Cramér–Rao bounds on x (NaN if unknown), px.
    pub crlb_x: f64,
    /// RMS of the per-spot Cramér–Rao bounds on y (NaN if unknown), px.
    pub crlb_y: f64,
    /// Paper 1 eq. (32) generalised to n spots: `|Σ (dx + dy)| / (2n)` — a bias
    /// metric in which errors of opposite sign cancel (NOTES paper 1 item 10).
    pub paper1_eq32: f64,
}

impl ErrorStats {
    /// RMSE / CRLB on x.
    pub fn ratio_x(&self) -> f64 {
        self.x.rmse / self.crlb_x
    }

    /// RMSE / CRLB on y.
    pub fn ratio_y(&self) -> f64 {
        self.y.rmse / self.crlb_y
    }

    /// Radial RMSE over the radial bound `sqrt(crlb_x² + crlb_y²)`.
    pub fn ratio(&self) -> f64 {
        self.rmse_r / self.crlb_x.hypot(self.crlb_y)
    }
}

/// Accumulates signed errors (and optional per-spot bounds) into [`ErrorStats`].
///
/// ```
/// use spot_core::eval::metrics::ErrorAccumulator;
/// let mut acc = ErrorAccumulator::default();
/// acc.push(0.1, -0.2, Some((0.1, 0.1)));
/// acc.push(-0.1, 0.2, Some((0.1, 0.1)));
/// let s = acc.stats();
/// assert_eq!(s.n, 2);
/// assert!(s.x.bias.abs() < 1e-15 && (s.x.rmse - 0.1).abs() < 1e-15);
/// assert!((s.ratio_y() - 2.0).abs() < 1e-12);
/// ```
#[derive(Clone, Debug, Default)]
pub struct ErrorAccumulator {
    dx: Vec<f64>,
    dy: Vec<f64>,
    crlb_sq_x: f64,
    crlb_sq_y: f64,
    crlb_n: usize,
    crlb_missing: bool,
}

impl ErrorAccumulator {
    /// Adds one estimate's signed error `(estimate − truth)` and its bound.
    pub fn push(&mut self, dx: f64, dy: f64, crlb: Option<(f64, f64)>) {
        self.dx.push(dx);
        self.dy.push(dy);
        match crlb {
            Some((cx, cy)) if cx.is_finite() && cy.is_finite() => {
                self.crlb_sq_x += cx * cx;
                self.crlb_sq_y += cy * cy;
                self.crlb_n += 1;
            }
            _ => self.crlb_missing = true,
        }
    }

    /// Merges another accumulator into this one.
    pub fn extend(&mut self, other: &ErrorAccumulator) {
        self.dx.extend_from_slice(&other.dx);
        self.dy.extend_from_slice(&other.dy);
        self.crlb_sq_x += other.crlb_sq_x;
        self.crlb_sq_y += other.crlb_sq_y;
        self.crlb_n += other.crlb_n;
        self.crlb_missing |= other.crlb_missing;
    }

    /// Number of errors accumulated.
    pub fn len(&self) -> usize {
        self.dx.len()
    }

    /// Whether nothing was accumulated.
    pub fn is_empty(&self) -> bool {
        self.dx.is_empty()
    }

    /// The statistics. NaN fields when empty; CRLB fields NaN unless every
    /// estimate came with a finite bound.
    pub fn stats(&self) -> ErrorStats {
        let n = self.dx.len();
        let (crlb_x, crlb_y) = if self.crlb_missing || self.crlb_n == 0 {
            (f64::NAN, f64::NAN)
        } else {
            (
                (self.crlb_sq_x / self.crlb_n as f64).sqrt(),
                (self.crlb_sq_y / self.crlb_n as f64).sqrt(),
            )
        };
        let sum_r2: f64 = self
            .dx
            .iter()
            .zip(&self.dy)
            .map(|(a, b)| a * a + b * b)
            .sum();
        let signed: f64 = self.dx.iter().chain(&self.dy).sum();
        ErrorStats {
            n,
            x: axis_stats(&self.dx),
            y: axis_stats(&self.dy),
            rmse_r: (sum_r2 / n as f64).sqrt(),
            crlb_x,
            crlb_y,
            paper1_eq32: signed.abs() / (2 * n) as f64,
        }
    }
}

/// Bias, std and RMSE of a list of signed errors (NaN for an empty list).
pub fn axis_stats(errors: &[f64]) -> AxisStats {
    let n = errors.len() as f64;
    let bias = errors.iter().sum::<f64>() / n;
    let var = errors.iter().map(|e| (e - bias) * (e - bias)).sum::<f64>() / n;
    let ms = errors.iter().map(|e| e * e).sum::<f64>() / n;
    AxisStats {
        bias,
        std: var.sqrt(),
        rmse: ms.sqrt(),
    }
}

/// Population standard deviation of a list (NaN when empty).
pub fn std_dev(values: &[f64]) -> f64 {
    axis_stats(values).std
}

/// Paper 1 eq. (34), the repeatability metric: for each spot, the standard
/// deviations of its `u` and `v` coordinates over a static sequence, averaged
/// over both axes and all spots: `Σ_i (σ_u,i + σ_v,i) / (2 · n_spots)`.
///
/// `tracks[i]` holds spot `i`'s positions over the frames.
pub fn repeatability_eq34(tracks: &[Vec<Point>]) -> f64 {
    let mut total = 0.0;
    for t in tracks {
        let xs: Vec<f64> = t.iter().map(|p| p.x).collect();
        let ys: Vec<f64> = t.iter().map(|p| p.y).collect();
        total += std_dev(&xs) + std_dev(&ys);
    }
    total / (2 * tracks.len()) as f64
}

/// Peak-to-peak range of a sequence (paper 2 §2.2 compares it before and after
/// the Kalman filter). NaN when empty.
pub fn peak_to_peak(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    hi - lo
}

/// One ground-truth spot for [`evaluate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthPoint {
    /// Frame index.
    pub frame: usize,
    /// Spot identity, stable across frames (used for the repeatability metric).
    pub id: u32,
    /// True centre.
    pub position: Point,
    /// Per-spot Cramér–Rao bound `(σ_x, σ_y)`, if known.
    pub crlb: Option<(f64, f64)>,
}

/// One detection for [`evaluate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FoundPoint {
    /// Frame index.
    pub frame: usize,
    /// Estimated centre.
    pub position: Point,
}

/// One detection with what the method says about it, for [`evaluate_estimates`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Frame index.
    pub frame: usize,
    /// Estimated centre.
    pub position: Point,
    /// The method's own 1σ uncertainty `(σ_x, σ_y)`, px, if it reports one.
    pub sigma: Option<(f64, f64)>,
    /// The method's flags.
    pub flags: Flags,
}

impl From<FoundPoint> for Estimate {
    fn from(f: FoundPoint) -> Self {
        Estimate {
            frame: f.frame,
            position: f.position,
            sigma: None,
            flags: Flags::NONE,
        }
    }
}

/// Calibration of the reported uncertainty: the pulls `(x − x_true)/σ_x` and
/// `(y − y_true)/σ_y` of the matched estimates that report a finite σ > 0.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pulls {
    /// Number of matched estimates with a reported σ.
    pub n: usize,
    /// Mean pull on x (0 for an unbiased method).
    pub mean_x: f64,
    /// Mean pull on y.
    pub mean_y: f64,
    /// Population std of the x pulls (1 = calibrated; NaN when `n = 0`).
    pub std_x: f64,
    /// Population std of the y pulls.
    pub std_y: f64,
}

/// How often a method raised each flag, as fractions of its detections.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FlagStats {
    /// Flagged `crowded`.
    pub crowded: f64,
    /// Flagged `fallback`.
    pub fallback: f64,
    /// Flagged `not_converged`.
    pub not_converged: f64,
    /// Flagged `saturated`.
    pub saturated: f64,
    /// Flagged `border`.
    pub border: f64,
}

impl FlagStats {
    /// The fractions over `found` (NaN when empty).
    pub fn of(found: &[Estimate]) -> FlagStats {
        let n = found.len() as f64;
        let frac = |f: Flags| found.iter().filter(|e| e.flags.contains(f)).count() as f64 / n;
        FlagStats {
            crowded: frac(Flags::CROWDED),
            fallback: frac(Flags::FALLBACK),
            not_converged: frac(Flags::NOT_CONVERGED),
            saturated: frac(Flags::SATURATED),
            border: frac(Flags::BORDER),
        }
    }
}

/// The result of scoring detections against ground truth.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Evaluation {
    /// Number of truth spots.
    pub n_truth: usize,
    /// Number of detections.
    pub n_found: usize,
    /// Number of one-to-one matches within the gate.
    pub n_matched: usize,
    /// Matched / truth.
    pub recall: f64,
    /// Matched / detections.
    pub precision: f64,
    /// Error statistics of the matched pairs.
    pub errors: ErrorStats,
    /// Paper 1 eq. (34) over the spots' error sequences: for each truth id seen
    /// in at least two frames, the std over frames of its x and y errors,
    /// averaged over axes and spots. For a static scene (the papers' set-up) this
    /// is the std of the estimates themselves. NaN when no id repeats.
    pub repeatability_eq34: f64,
    /// Calibration of the reported σ over the matched estimates.
    #[cfg_attr(feature = "serde", serde(default))]
    pub pulls: Pulls,
    /// Fractions of the detections carrying each flag.
    #[cfg_attr(feature = "serde", serde(default))]
    pub flags: FlagStats,
}

/// Matches detections to truth frame by frame (one-to-one, nearest first, within
/// `gate` px) and computes recall, precision and the error statistics (no σ,
/// no flags: see [`evaluate_estimates`]).
pub fn evaluate(truth: &[TruthPoint], found: &[FoundPoint], gate: f64) -> Evaluation {
    let estimates: Vec<Estimate> = found.iter().map(|&f| f.into()).collect();
    evaluate_estimates(truth, &estimates, gate)
}

/// [`evaluate`] for detections that carry the method's σ and flags: adds the
/// calibration of σ ([`Pulls`]) and the flag fractions ([`FlagStats`]).
///
/// ```
/// use spot_core::eval::metrics::{evaluate_estimates, Estimate, TruthPoint};
/// use spot_core::{geom::Point, spot::Flags};
/// let truth: Vec<TruthPoint> = (0..4)
///     .map(|i| TruthPoint { frame: i, id: 0, position: Point::new(10.0, 10.0), crlb: Some((0.1, 0.1)) })
///     .collect();
/// // Errors ±0.1 px with a claimed σ of 0.05 px: pulls ±2, std 2 (σ too small).
/// let found: Vec<Estimate> = (0..4)
///     .map(|i| Estimate {
///         frame: i,
///         position: Point::new(10.0 + if i % 2 == 0 { 0.1 } else { -0.1 }, 10.0),
///         sigma: Some((0.05, 0.05)),
///         flags: if i == 0 { Flags::CROWDED } else { Flags::NONE },
///     })
///     .collect();
/// let e = evaluate_estimates(&truth, &found, 1.0);
/// assert!((e.pulls.std_x - 2.0).abs() < 1e-9 && e.pulls.std_y.abs() < 1e-9);
/// assert_eq!(e.flags.crowded, 0.25);
/// ```
pub fn evaluate_estimates(truth: &[TruthPoint], found: &[Estimate], gate: f64) -> Evaluation {
    let mut frames: Vec<usize> = truth
        .iter()
        .map(|t| t.frame)
        .chain(found.iter().map(|f| f.frame))
        .collect();
    frames.sort_unstable();
    frames.dedup();
    let mut acc = ErrorAccumulator::default();
    let mut n_matched = 0;
    let mut per_id: std::collections::BTreeMap<u32, Vec<Point>> = std::collections::BTreeMap::new();
    let (mut pulls_x, mut pulls_y) = (Vec::new(), Vec::new());
    for frame in frames {
        let t: Vec<&TruthPoint> = truth.iter().filter(|t| t.frame == frame).collect();
        let here: Vec<&Estimate> = found.iter().filter(|f| f.frame == frame).collect();
        let f: Vec<Point> = here.iter().map(|f| f.position).collect();
        let sigmas: Vec<Option<(f64, f64)>> = here.iter().map(|f| f.sigma).collect();
        let tp: Vec<Point> = t.iter().map(|t| t.position).collect();
        let m = match_points(&tp, &f, gate);
        n_matched += m.matched();
        for (ti, fi) in m.pairs {
            let d = f[fi] - tp[ti];
            acc.push(d.x, d.y, t[ti].crlb);
            per_id.entry(t[ti].id).or_default().push(d);
            if let Some((sx, sy)) = sigmas[fi]
                && sx.is_finite()
                && sy.is_finite()
                && sx > 0.0
                && sy > 0.0
            {
                pulls_x.push(d.x / sx);
                pulls_y.push(d.y / sy);
            }
        }
    }
    let repeated: Vec<Vec<Point>> = per_id.into_values().filter(|v| v.len() >= 2).collect();
    Evaluation {
        n_truth: truth.len(),
        n_found: found.len(),
        n_matched,
        recall: n_matched as f64 / truth.len() as f64,
        precision: n_matched as f64 / found.len() as f64,
        errors: acc.stats(),
        repeatability_eq34: if repeated.is_empty() {
            f64::NAN
        } else {
            repeatability_eq34(&repeated)
        },
        pulls: {
            let (px, py) = (axis_stats(&pulls_x), axis_stats(&pulls_y));
            Pulls {
                n: pulls_x.len(),
                mean_x: px.bias,
                mean_y: py.bias,
                std_x: px.std,
                std_y: py.std,
            }
        },
        flags: FlagStats::of(found),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_decomposes_into_bias_and_std() {
        let e = [0.3, 0.1, 0.2, 0.4, -0.1];
        let s = axis_stats(&e);
        assert!((s.rmse * s.rmse - (s.bias * s.bias + s.std * s.std)).abs() < 1e-15);
        assert!((s.bias - 0.18).abs() < 1e-15);
    }

    #[test]
    fn eq32_is_a_bias_metric() {
        // Errors of opposite sign cancel in eq. (32) but not in the RMSE.
        let mut acc = ErrorAccumulator::default();
        acc.push(0.5, -0.5, None);
        acc.push(-0.5, 0.5, None);
        let s = acc.stats();
        assert_eq!(s.paper1_eq32, 0.0);
        assert!((s.rmse_r - 0.5f64.hypot(0.5)).abs() < 1e-15);
        assert!(s.crlb_x.is_nan(), "no bound given, no ratio");
    }

    #[test]
    fn repeatability_and_peak_to_peak() {
        let a = vec![Point::new(1.0, 5.0), Point::new(3.0, 5.0)];
        let b = vec![Point::new(0.0, 0.0), Point::new(0.0, 2.0)];
        // std of {1,3} = 1, std of {5,5} = 0; second spot 0 and 1.
        assert!((repeatability_eq34(&[a, b]) - 0.5).abs() < 1e-15);
        assert_eq!(peak_to_peak(&[1.0, -2.0, 0.5]), 3.0);
    }

    #[test]
    fn evaluate_counts_and_errors() {
        let truth = vec![
            TruthPoint {
                frame: 0,
                id: 0,
                position: Point::new(10.0, 10.0),
                crlb: Some((0.1, 0.1)),
            },
            TruthPoint {
                frame: 0,
                id: 1,
                position: Point::new(30.0, 10.0),
                crlb: Some((0.1, 0.1)),
            },
            TruthPoint {
                frame: 1,
                id: 0,
                position: Point::new(10.0, 10.0),
                crlb: Some((0.1, 0.1)),
            },
        ];
        let found = vec![
            FoundPoint {
                frame: 0,
                position: Point::new(10.1, 10.0),
            },
            FoundPoint {
                frame: 1,
                position: Point::new(9.9, 10.0),
            },
            FoundPoint {
                frame: 1,
                position: Point::new(60.0, 10.0),
            },
        ];
        let ev = evaluate(&truth, &found, 1.0);
        assert_eq!(ev.n_matched, 2);
        assert!((ev.recall - 2.0 / 3.0).abs() < 1e-15);
        assert!((ev.precision - 2.0 / 3.0).abs() < 1e-15);
        assert!(ev.errors.x.bias.abs() < 1e-12);
        assert!((ev.errors.ratio_x() - 1.0).abs() < 1e-9);
        // Spot 0 has x errors +0.1 and −0.1 (std 0.1) and y errors 0, 0.
        assert!((ev.repeatability_eq34 - 0.05).abs() < 1e-12);
        // No σ reported: no pulls; no flags.
        assert_eq!(ev.pulls.n, 0);
        assert!(ev.pulls.std_x.is_nan());
        assert_eq!(ev.flags.crowded, 0.0);
    }

    #[test]
    fn pulls_use_only_matched_estimates_with_a_sigma() {
        let truth: Vec<TruthPoint> = (0..3)
            .map(|i| TruthPoint {
                frame: 0,
                id: i,
                position: Point::new(10.0 + 20.0 * i as f64, 10.0),
                crlb: None,
            })
            .collect();
        let est = |x: f64, sigma: Option<(f64, f64)>, flags: Flags| Estimate {
            frame: 0,
            position: Point::new(x, 10.3),
            sigma,
            flags,
        };
        let found = vec![
            est(10.2, Some((0.1, 0.3)), Flags::FALLBACK),
            est(29.8, Some((0.1, 0.3)), Flags::NONE),
            // No σ, and a NaN σ: matched but not in the pulls.
            est(50.0, None, Flags::CROWDED | Flags::FALLBACK),
            // Spurious, with a σ: not in the pulls, but in the flag fractions.
            est(90.0, Some((f64::NAN, 1.0)), Flags::CROWDED),
        ];
        let e = evaluate_estimates(&truth, &found, 1.0);
        assert_eq!((e.n_matched, e.pulls.n), (3, 2));
        // x pulls +2 and −2: mean 0, std 2; y pulls +1, +1: mean 1, std 0.
        assert!(e.pulls.mean_x.abs() < 1e-9 && (e.pulls.std_x - 2.0).abs() < 1e-9);
        assert!((e.pulls.mean_y - 1.0).abs() < 1e-9 && e.pulls.std_y.abs() < 1e-9);
        assert_eq!((e.flags.crowded, e.flags.fallback), (0.5, 0.5));
    }
}
