//! Single-pixel outliers inside a fit window: hot and dead pixels, one-pixel
//! cosmic-ray hits. They are not spots (the detector's components already drop
//! a lone hot pixel) but, sitting in a spot's window, they pull its fit; this
//! stage marks them so estimators leave them out (or patch them).
//!
//! The test is the one a point-spread function cannot pass: a spot is wider
//! than one pixel at its detection scale. Even a spot of σ = 0.6 px centred on
//! a pixel puts 33 % of its peak pixel's excess into each 4-neighbour and 11 %
//! into each diagonal one (more when it is not centred), so its peak rises
//! above the mean of its eight neighbours by at most 3.5× their excess over
//! the background. A pixel that rises more than
//! [`OutlierParams::laplacian_ratio`] (default 4) times above them — on the
//! background or on a spot's wing — is hot. A dead pixel
//! is the mirror image: far below every 4-neighbour, by more than half their
//! height above the background.

use crate::error::{Error, check};

/// Parameters of the outlier test (key `outliers`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct OutlierParams {
    /// Run the test (default true).
    pub enabled: bool,
    /// A pixel is tested only when it deviates from the background (hot) or
    /// from its neighbours (dead) by more than this many noise σ. Default 5.
    pub sigma: f64,
    /// A hot pixel rises above the mean of its 8-neighbours by more than this
    /// many times their excess over the background (floored at one noise σ).
    /// A Gaussian spot of σ ≥ 0.6 px stays below 3.5. Default 4.
    pub laplacian_ratio: f64,
    /// An unsaturated candidate with a flat top (five pixels within 10 % of its
    /// peak) whose profile falls by more than this share of its peak between
    /// two adjacent pixels is not an optical spot (a cosmic-ray track, a block
    /// of hot pixels) and is dropped; a spot with so flat a top has a soft
    /// edge. 0..=1, 1 = never. Default 0.8.
    pub max_step: f64,
}

impl Default for OutlierParams {
    fn default() -> Self {
        OutlierParams {
            enabled: true,
            sigma: 5.0,
            laplacian_ratio: 4.0,
            max_step: 0.8,
        }
    }
}

impl OutlierParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("outliers.sigma", self.sigma, 0.0, 1e6)?;
        check::in_range("outliers.laplacian_ratio", self.laplacian_ratio, 1.0, 1e6)?;
        check::in_range("outliers.max_step", self.max_step, 0.0, 1.0)
    }
}

/// Marks the outliers of a `w × h` window of `values` (row-major, DN) by
/// clearing their entry of `used`; `background(i, j)` is the background at
/// window pixel `(i, j)`, `noise` the per-pixel noise σ. Pixels already unused
/// are neither tested nor used as neighbours. Returns how many were marked.
pub fn mark_outliers(
    values: &[f64],
    w: usize,
    h: usize,
    background: impl Fn(usize, usize) -> f64,
    noise: f64,
    params: &OutlierParams,
    used: &mut [bool],
) -> usize {
    if !params.enabled || w < 2 || h < 2 {
        return 0;
    }
    let level = params.sigma * noise.max(f64::MIN_POSITIVE);
    // Dead pixels first, so that a hot test does not see a dead neighbour
    // (a spot's core next to a dead pixel would otherwise look like a peak).
    let mut marked = 0;
    for dead_pass in [true, false] {
        for j in 0..h {
            for i in 0..w {
                let idx = j * w + i;
                if !used[idx] {
                    continue;
                }
                let n = Neighbours::of(values, used, w, h, i, j, background(i, j));
                let outlier = if dead_pass {
                    n.is_dead(values[idx], level)
                } else {
                    n.is_hot(values[idx], level, noise, params.laplacian_ratio)
                };
                if outlier {
                    used[idx] = false;
                    marked += 1;
                }
            }
        }
    }
    marked
}

/// What the 8-neighbours of one pixel (those still used) say about it: their
/// mean, and the lowest of the 4-neighbours.
struct Neighbours {
    bg: f64,
    mean: f64,
    lowest: f64,
    count: usize,
}

impl Neighbours {
    fn of(values: &[f64], used: &[bool], w: usize, h: usize, i: usize, j: usize, bg: f64) -> Self {
        let (mut sum, mut count, mut lowest) = (0.0, 0, f64::INFINITY);
        for dj in -1i64..=1 {
            for di in -1i64..=1 {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if (di, dj) == (0, 0) || ni < 0 || nj < 0 || ni >= w as i64 || nj >= h as i64 {
                    continue;
                }
                let k = nj as usize * w + ni as usize;
                if !used[k] {
                    continue;
                }
                (sum, count) = (sum + values[k], count + 1);
                if di == 0 || dj == 0 {
                    lowest = lowest.min(values[k]);
                }
            }
        }
        Neighbours {
            bg,
            mean: sum / count.max(1) as f64,
            lowest,
            count,
        }
    }

    /// Rises above the neighbours' mean by more than `ratio` times their excess.
    fn is_hot(&self, v: f64, level: f64, noise: f64, ratio: f64) -> bool {
        let rise = v - self.mean;
        self.count > 0 && rise > level && rise > ratio * (self.mean - self.bg).max(noise)
    }

    /// Far below every neighbour, by more than half their height above the background.
    fn is_dead(&self, v: f64, level: f64) -> bool {
        let (excess, lo_excess) = (v - self.bg, self.lowest - self.bg);
        let dip = self.lowest - v;
        self.count > 0
            && dip > level
            && dip > 0.5 * lo_excess.max(0.0) + 0.5 * excess.max(0.0)
            && excess < 0.5 * lo_excess
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::gauss_pixel_fraction;

    fn spot(w: usize, h: usize, x: f64, y: f64, s: f64, flux: f64, bg: f64) -> Vec<f64> {
        (0..w * h)
            .map(|k| {
                let (i, j) = ((k % w) as f64, (k / w) as f64);
                bg + flux * gauss_pixel_fraction(i, x, s) * gauss_pixel_fraction(j, y, s)
            })
            .collect()
    }

    #[test]
    fn hot_and_dead_pixels_are_marked_narrow_spots_are_not() {
        let (w, h) = (24, 16);
        let mut v = spot(w, h, 6.0, 8.0, 0.6, 2000.0, 10.0);
        let narrow = spot(w, h, 16.3, 7.6, 0.6, 2000.0, 0.0);
        for (a, b) in v.iter_mut().zip(&narrow) {
            *a += b;
        }
        v[3 * w + 20] = 255.0; // hot, on the background
        v[8 * w + 7] = 0.0; // dead, in the first spot's wing
        v[5 * w + 16] = 255.0; // hot, 2.6 px from the second spot (on its faint wing)
        let mut used = vec![true; w * h];
        let n = mark_outliers(
            &v,
            w,
            h,
            |_, _| 10.0,
            1.0,
            &OutlierParams::default(),
            &mut used,
        );
        assert!(!used[3 * w + 20] && !used[8 * w + 7] && !used[5 * w + 16]);
        let marked: Vec<(usize, usize)> = (0..w * h)
            .filter(|&k| !used[k])
            .map(|k| (k % w, k / w))
            .collect();
        assert_eq!(n, 3, "only the three planted outliers: {marked:?}");
    }

    #[test]
    fn disabled_marks_nothing() {
        let mut v = vec![10.0; 64];
        v[27] = 255.0;
        let mut used = vec![true; 64];
        let p = OutlierParams {
            enabled: false,
            ..OutlierParams::default()
        };
        assert_eq!(mark_outliers(&v, 8, 8, |_, _| 10.0, 1.0, &p, &mut used), 0);
        assert!(used.iter().all(|&u| u));
    }
}
