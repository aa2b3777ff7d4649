//! How many spots a window holds: the seeds of a joint fit, and the tests
//! that remove a component the data do not need and add one where they
//! support one more.
//!
//! 1. **Seeds**: local maxima of the 3×3-binomial-smoothed window above the
//!    background, higher than [`DeblendParams::seed_sigma`] times the smoothed
//!    noise, merged when closer than [`DeblendParams::merge_distance`]. The
//!    candidate's seeds are its components; every other seed of the window is
//!    a nuisance component (a neighbour's light, fitted so that it neither
//!    pulls the candidate nor inflates its residuals).
//! 2. **Prune**: the weakest of the candidate's components goes when the fit
//!    without it is not significantly worse — the cost falls, from the fit
//!    without to the fit with, by less than the information criterion below,
//!    measured in units of the fuller fit's reduced χ² when that exceeds 1
//!    (an F-test: on a spot the model does not describe, every component
//!    lowers the cost, but by little against the misfit left) — or when it is
//!    no spot of its own (see below).
//! 3. **Split test**: after a fit with `K` components, the largest peak of the
//!    smoothed residual inside the candidate is a new component's start. The
//!    `K + 1` fit replaces the `K` fit when the likelihood says so — the cost
//!    (−2 ln L up to a constant) falls by more than the Bayesian information
//!    criterion's `3·ln n` for three more parameters times
//!    [`DeblendParams::penalty`] and by at least
//!    [`DeblendParams::min_explained`] of the `K` fit's excess cost over its
//!    degrees of freedom —, the fit converged, and every component of the
//!    candidate is a spot of its own, not a patch on a model that does not
//!    fit: it carries at least [`DeblendParams::min_flux_fraction`] of the
//!    group's flux and lies at least [`DeblendParams::min_separation`] widths
//!    from every other component. Splits repeat while they pass; the last fit
//!    must describe the data ([`DeblendParams::max_reduced_chi2`]), else every
//!    split is undone (a crowded group fits badly until its last member is
//!    in, a beam that is simply not Gaussian never does). No fixed distance
//!    decides: two equal spots 1 FWHM apart are split when the photons show
//!    two.

use crate::auto::psf_fit::{GroupFit, MAX_COMPONENTS, Window};
use crate::error::{Error, check};
use crate::geom::Rect;

/// Parameters of seeding and splitting (key `deblend`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct DeblendParams {
    /// Most components in one joint fit (the candidate's own and its
    /// neighbours'), 1..=8. Default 8: a star tracker's groups hold up to five
    /// stars, and each neighbour left out of the model pulls the fit.
    pub max_components: usize,
    /// A seed rises this many σ of the smoothed noise above the background. Default 5.
    pub seed_sigma: f64,
    /// Seeds closer than this merge, px. Default 1.5.
    pub merge_distance: f64,
    /// Run the split test. Default true.
    pub split: bool,
    /// Factor on the information criterion's `3·ln n`. Default 1.
    pub penalty: f64,
    /// Smallest share of the group's flux in a new component. Default 0.03.
    pub min_flux_fraction: f64,
    /// Smallest distance of a new component from the others, in Gaussian widths. Default 0.8.
    pub min_separation: f64,
    /// Smallest share of the excess cost (cost − degrees of freedom) the new
    /// component explains. Default 0.3.
    pub min_explained: f64,
    /// A split must leave a model that describes the data: reduced χ² of the
    /// `K + 1` fit at most this. A bright spot that is simply not Gaussian (a
    /// laser beam, an aberrated star) is improved by a second component but
    /// stays far from χ²/dof ≈ 1; two real spots fit to it. Default 3.
    pub max_reduced_chi2: f64,
}

impl Default for DeblendParams {
    fn default() -> Self {
        DeblendParams {
            max_components: MAX_COMPONENTS,
            seed_sigma: 5.0,
            merge_distance: 1.5,
            split: true,
            penalty: 1.0,
            min_flux_fraction: 0.03,
            min_separation: 0.8,
            min_explained: 0.3,
            max_reduced_chi2: 3.0,
        }
    }
}

impl DeblendParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range(
            "deblend.max_components",
            self.max_components,
            1,
            MAX_COMPONENTS,
        )?;
        check::in_range("deblend.seed_sigma", self.seed_sigma, 0.0, 1e6)?;
        check::in_range("deblend.merge_distance", self.merge_distance, 0.0, 1e3)?;
        check::in_range("deblend.penalty", self.penalty, 0.0, 1e6)?;
        check::in_range(
            "deblend.min_flux_fraction",
            self.min_flux_fraction,
            0.0,
            1.0,
        )?;
        check::in_range("deblend.min_separation", self.min_separation, 0.0, 100.0)?;
        check::in_range("deblend.min_explained", self.min_explained, 0.0, 1.0)?;
        check::in_range("deblend.max_reduced_chi2", self.max_reduced_chi2, 1.0, 1e12)
    }

    /// Whether the fit `grown` (after one or more splits) describes the data
    /// (see [`DeblendParams::max_reduced_chi2`]); asked of a split, not of a prune.
    pub(crate) fn adequate(&self, grown: &GroupFit) -> bool {
        let dof = grown.pixels.saturating_sub(grown.parameters()).max(1) as f64;
        grown.cost / dof <= self.max_reduced_chi2
    }

    /// Whether the fit `more`, one component more than `base`, describes the
    /// data significantly better: its cost is lower by the information
    /// criterion's penalty and by [`DeblendParams::min_explained`] of `base`'s
    /// excess cost. Asked of a split.
    pub(crate) fn significant(&self, base: &GroupFit, more: &GroupFit) -> bool {
        self.significant_in(base, more, 1.0)
    }

    /// Whether the data need the component that `current` has and `fewer`
    /// lacks: [`Self::significant`], with the fall held to the penalty in
    /// units of `current`'s reduced χ² when that exceeds 1 (an F-test). On a spot the
    /// model does not describe (a laser beam with fringes, a cosmic-ray
    /// track, the rings of a structured background) every extra component
    /// lowers the cost, but by little against the misfit that is left.
    /// Asked of a prune; a split is not held to it, because a crowded group
    /// fits badly until its last member is in.
    pub(crate) fn needed(&self, fewer: &GroupFit, current: &GroupFit) -> bool {
        let dof = current.pixels.saturating_sub(current.parameters()).max(1) as f64;
        self.significant_in(fewer, current, (current.cost / dof).max(1.0))
    }

    /// The penalty is met by the fall in units of `unit`; the share of the
    /// excess it explains is a ratio of costs, whatever their unit (dividing
    /// only the fall by the misfit's χ² asked a 70σ star 10 px from its
    /// neighbour, whose loss raised the cost sixfold, to explain four times
    /// its share).
    fn significant_in(&self, base: &GroupFit, more: &GroupFit, unit: f64) -> bool {
        let n = base.pixels.max(2) as f64;
        let fall = base.cost - more.cost;
        let excess = base.cost - (base.pixels.saturating_sub(base.parameters())) as f64;
        // `fall` is NaN for a failed fit: significant only when both comparisons hold.
        fall / unit > self.penalty * 3.0 * n.ln() && fall >= self.min_explained * excess
    }

    /// Whether component `a` of `fit` is a spot of its own, not a patch on a
    /// neighbour: at least [`DeblendParams::min_flux_fraction`] of the group's
    /// flux and [`DeblendParams::min_separation`] widths from every other
    /// component.
    pub(crate) fn distinct(&self, fit: &GroupFit, a: usize) -> bool {
        let total: f64 = fit.components.iter().map(|c| c.flux).sum();
        let min_d = self.min_separation * fit.sigma;
        let ca = &fit.components[a];
        ca.flux >= self.min_flux_fraction * total
            && fit
                .components
                .iter()
                .enumerate()
                .all(|(b, cb)| b == a || (ca.x - cb.x).hypot(ca.y - cb.y) >= min_d)
    }
}

/// A seed: a local maximum of the smoothed window, window coordinates, its
/// height above the background (smoothed, DN).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Seed {
    pub x: f64,
    pub y: f64,
    pub height: f64,
}

/// The 3×3-binomial smoothing of `values − background` over the window (edge
/// pixels use the available neighbours, renormalised).
pub(crate) fn smoothed_excess(
    win: &Window,
    values: &[f64],
    background: impl Fn(usize, usize) -> f64,
    out: &mut Vec<f64>,
) {
    let (w, h) = (win.width, win.height);
    out.clear();
    out.resize(w * h, 0.0);
    for j in 0..h {
        for i in 0..w {
            let (mut sum, mut weight) = (0.0, 0.0);
            for dj in -1i64..=1 {
                for di in -1i64..=1 {
                    let (ni, nj) = (i as i64 + di, j as i64 + dj);
                    if ni < 0 || nj < 0 || ni >= w as i64 || nj >= h as i64 {
                        continue;
                    }
                    let idx = nj as usize * w + ni as usize;
                    if !win.used[idx] {
                        continue;
                    }
                    let k = [1.0, 2.0, 1.0][(di + 1) as usize] * [1.0, 2.0, 1.0][(dj + 1) as usize];
                    sum += k * (values[idx] - background(ni as usize, nj as usize));
                    weight += k;
                }
            }
            out[j * w + i] = if weight > 0.0 { sum / weight } else { 0.0 };
        }
    }
}

/// A lower maximum is a separate seed when the path to a higher one dips
/// below it by this share of its height (the detector's blend test uses the
/// same 0.25); ripples on a bright beam dip by a few per cent.
const SEED_DIP: f64 = 0.25;

/// Local maxima of `smoothed` above `level` inside `inside` (window
/// coordinates), highest first, merged closer than `merge`; a lower maximum
/// is kept only when the straight path to every higher one dips below it by
/// more than `level` and [`SEED_DIP`] of its height (a separate spot, not a
/// bump on a wing or a ripple on a beam).
pub(crate) fn seeds(
    smoothed: &[f64],
    w: usize,
    h: usize,
    inside: Rect,
    level: f64,
    merge: f64,
) -> Vec<Seed> {
    let mut found = Vec::new();
    for j in inside.y..inside.bottom().min(h) {
        for i in inside.x..inside.right().min(w) {
            let v = smoothed[j * w + i];
            if v.is_nan() || v <= level {
                continue;
            }
            let mut is_max = true;
            for dj in -1i64..=1 {
                for di in -1i64..=1 {
                    let (ni, nj) = (i as i64 + di, j as i64 + dj);
                    if (di, dj) == (0, 0) || ni < 0 || nj < 0 || ni >= w as i64 || nj >= h as i64 {
                        continue;
                    }
                    let n = smoothed[nj as usize * w + ni as usize];
                    // Ties go to the first pixel in reading order.
                    let before = (dj, di) < (0, 0);
                    if n > v || (n == v && before) {
                        is_max = false;
                    }
                }
            }
            if is_max {
                found.push(Seed {
                    x: i as f64,
                    y: j as f64,
                    height: v,
                });
            }
        }
    }
    found.sort_by(|a, b| b.height.total_cmp(&a.height));
    let mut kept: Vec<Seed> = Vec::with_capacity(found.len());
    for s in found {
        let separate = |k: &Seed| {
            let dip = level.max(SEED_DIP * s.height);
            (k.x - s.x).hypot(k.y - s.y) >= merge && path_min(smoothed, w, k, &s) < s.height - dip
        };
        if kept.iter().all(separate) {
            kept.push(s);
        }
    }
    kept
}

/// The lowest value of `smoothed` on the straight path between two seeds
/// (nearest pixels at half-pixel steps).
fn path_min(smoothed: &[f64], w: usize, a: &Seed, b: &Seed) -> f64 {
    let steps = (2.0 * (a.x - b.x).abs().max((a.y - b.y).abs()))
        .ceil()
        .max(1.0) as usize;
    (0..=steps)
        .map(|t| {
            let f = t as f64 / steps as f64;
            let (x, y) = (a.x + f * (b.x - a.x), a.y + f * (b.y - a.y));
            smoothed[y.round() as usize * w + x.round() as usize]
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_maxima_highest_first_and_merged() {
        let (w, h) = (9, 5);
        let mut s = vec![0.0; w * h];
        s[2 * w + 2] = 10.0;
        s[2 * w + 3] = 9.0; // next to the first: not a maximum
        s[2 * w + 7] = 20.0;
        s[0] = 3.0; // below the level
        let bump = {
            // A lower maximum on a ridge that never dips: not a seed.
            let mut r = vec![0.0; w * h];
            for (i, v) in [12.0, 11.0, 10.0, 9.5, 9.6, 9.0].into_iter().enumerate() {
                r[2 * w + 1 + i] = v;
            }
            r
        };
        assert_eq!(seeds(&bump, w, h, Rect::new(0, 0, w, h), 5.0, 1.5).len(), 1);
        let found = seeds(&s, w, h, Rect::new(0, 0, w, h), 5.0, 1.5);
        assert_eq!(found.len(), 2);
        assert_eq!((found[0].x, found[0].y, found[0].height), (7.0, 2.0, 20.0));
        assert_eq!((found[1].x, found[1].y), (2.0, 2.0));
        let merged = seeds(&s, w, h, Rect::new(0, 0, w, h), 5.0, 6.0);
        assert_eq!(merged.len(), 1);
        let inside = seeds(&s, w, h, Rect::new(0, 0, 4, h), 5.0, 1.5);
        assert_eq!(inside.len(), 1);
    }
}
