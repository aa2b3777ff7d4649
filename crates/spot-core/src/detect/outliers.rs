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
//!
//! Several outlying pixels together — a cosmic-ray track, a cluster of hot
//! pixels — pass that test (each has bright neighbours). They fail another
//! one no optical spot fails: they are *binary*, bright pixels with no wing
//! between them and the background ([`mark_binary_structures`]).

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

/// A window of pixel values, row-major, DN.
#[derive(Clone, Copy, Debug)]
pub struct Grid<'a> {
    /// `width × height` values.
    pub values: &'a [f64],
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

/// Marks the outliers of a window by clearing their entry of `used`;
/// `background(i, j)` is the background at window pixel `(i, j)`, `noise` the
/// per-pixel noise σ. Pixels already unused are neither tested nor used as
/// neighbours. Returns how many were marked.
pub fn mark_outliers(
    grid: Grid<'_>,
    background: impl Fn(usize, usize) -> f64,
    noise: f64,
    params: &OutlierParams,
    used: &mut [bool],
) -> usize {
    let Grid {
        values,
        width: w,
        height: h,
    } = grid;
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

/// Marks the *binary structures* of a `w × h` window by clearing `used`: a
/// cosmic-ray track or a cluster of hot pixels — several bright pixels and no
/// wing. Returns how many pixels were marked.
///
/// A structure is an 8-connected set of pixels more than `sigma` noise σ above
/// `background`. It is binary when its peak excess `P` is at least
/// [`BINARY_MIN_PEAK_SIGMA`] noise σ (so that a wing would stand out of the
/// noise), at least [`BINARY_MIN_TOP`] of its pixels reach half of `P` or the
/// `saturation` level, at most one pixel of it or of its 1-pixel rim lies
/// between 5 % and 50 % of `P`, and a top of three or four pixels does not fit
/// in a 2 × 2 box. No optical spot looks like that: for a Gaussian the ring
/// between two contour levels has the area `2πσ² ln(ratio)` whatever its
/// amplitude (≈ 14σ² between 5 % and 50 %), so a saturated star keeps a wing;
/// a star narrower than a pixel (σ ≤ 0.5 px) centred near a pixel corner
/// lights a 2 × 2 block and nothing around it, and is spared; centred on an
/// edge between two pixels it still puts ≥ 5 % of their light into the pixels
/// beside them for σ ≥ 0.3 px (narrower optics are outside the envelope). A
/// track deposited into whole pixels falls from its top straight to the
/// background. Pixels already unused are left out. The rim of
/// a marked structure is marked too (a track's end pixels carry part of a
/// deposit).
pub fn mark_binary_structures(
    grid: Grid<'_>,
    background: impl Fn(usize, usize) -> f64,
    noise: f64,
    saturation: f64,
    params: &OutlierParams,
    used: &mut [bool],
) -> usize {
    let Grid {
        values,
        width: w,
        height: h,
    } = grid;
    if !params.enabled || w < 2 || h < 2 {
        return 0;
    }
    let noise = noise.max(f64::MIN_POSITIVE);
    let excess: Vec<f64> = (0..w * h)
        .map(|k| values[k] - background(k % w, k / w))
        .collect();
    let lit = |k: usize| used[k] && excess[k] > params.sigma * noise;
    let mut seen = vec![false; w * h];
    let mut marked = Vec::new();
    for start in 0..w * h {
        if seen[start] || !lit(start) {
            continue;
        }
        let members = flood(start, w, h, &lit, &mut seen);
        let peak = members.iter().map(|&k| excess[k]).fold(0.0, f64::max);
        if peak < BINARY_MIN_PEAK_SIGMA * noise {
            continue;
        }
        let top: Vec<usize> = members
            .iter()
            .copied()
            .filter(|&k| excess[k] >= 0.5 * peak || values[k] >= saturation)
            .collect();
        if top.len() < BINARY_MIN_TOP || top.len() > 2 && fits_in_2x2(&top, w) {
            continue;
        }
        let rim = rim_of(&members, w, h, &lit);
        let wing = members
            .iter()
            .chain(&rim)
            .filter(|&&k| used[k] && values[k] < saturation)
            .filter(|&&k| excess[k] > 0.05 * peak && excess[k] < 0.5 * peak)
            .count();
        if wing <= 1 {
            marked.extend(members);
            marked.extend(rim);
        }
    }
    let mut n = 0;
    for k in marked {
        if used[k] {
            used[k] = false;
            n += 1;
        }
    }
    n
}

/// A binary structure's peak is at least this many noise σ above the
/// background: below it a wing at 5 % of the peak would drown in the noise.
pub const BINARY_MIN_PEAK_SIGMA: f64 = 60.0;

/// A binary structure has at least this many pixels at its top (a single
/// pixel is the single-pixel test's).
pub const BINARY_MIN_TOP: usize = 2;

/// Whether the pixels `members` lie within a 2 × 2 box: a star narrower
/// than a pixel (σ ≤ 0.5 px) centred on a pixel corner lights four pixels and
/// nothing around them, as a block of hot pixels does.
fn fits_in_2x2(members: &[usize], w: usize) -> bool {
    let (xs, ys) = (members.iter().map(|k| k % w), members.iter().map(|k| k / w));
    let span = |it: &mut dyn Iterator<Item = usize>| {
        let (lo, hi) = it.fold((usize::MAX, 0), |(lo, hi), v| (lo.min(v), hi.max(v)));
        hi - lo + 1
    };
    span(&mut xs.into_iter()) <= 2 && span(&mut ys.into_iter()) <= 2
}

/// The 8-connected set of `lit` pixels that holds `start`, marking them `seen`.
fn flood(
    start: usize,
    w: usize,
    h: usize,
    lit: &impl Fn(usize) -> bool,
    seen: &mut [bool],
) -> Vec<usize> {
    let (mut members, mut stack) = (Vec::new(), vec![start]);
    seen[start] = true;
    while let Some(k) = stack.pop() {
        members.push(k);
        for n in neighbours8(k, w, h) {
            if !seen[n] && lit(n) {
                seen[n] = true;
                stack.push(n);
            }
        }
    }
    members
}

/// The pixels 8-adjacent to the 8-connected `lit` set `members` and not in it
/// (every lit neighbour of a member is a member).
fn rim_of(members: &[usize], w: usize, h: usize, lit: &impl Fn(usize) -> bool) -> Vec<usize> {
    let mut rim: Vec<usize> = members
        .iter()
        .flat_map(|&k| neighbours8(k, w, h))
        .filter(|&n| !lit(n))
        .collect();
    rim.sort_unstable();
    rim.dedup();
    rim
}

fn neighbours8(k: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (i, j) = ((k % w) as i64, (k / w) as i64);
    (-1i64..=1)
        .flat_map(move |dj| (-1i64..=1).map(move |di| (i + di, j + dj)))
        .filter(move |&(ni, nj)| {
            (ni, nj) != (i, j) && ni >= 0 && nj >= 0 && ni < w as i64 && nj < h as i64
        })
        .map(move |(ni, nj)| nj as usize * w + ni as usize)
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
        let grid = Grid {
            values: &v,
            width: w,
            height: h,
        };
        let n = mark_outliers(grid, |_, _| 10.0, 1.0, &OutlierParams::default(), &mut used);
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
        let grid = Grid {
            values: &v,
            width: 8,
            height: 8,
        };
        assert_eq!(mark_outliers(grid, |_, _| 10.0, 1.0, &p, &mut used), 0);
        assert!(used.iter().all(|&u| u));
    }

    /// A cosmic-ray track (whole pixels at one or two deposit levels, nothing
    /// between) is a binary structure; stars are not, whether undersampled
    /// (σ = 0.4 px at the centre, edge and corner phases) or saturated 20×.
    #[test]
    fn a_track_is_binary_and_stars_of_any_width_are_not() {
        let (w, h) = (64, 24);
        let mut v = spot(w, h, 10.0, 10.0, 0.4, 3000.0, 20.0);
        for (x, y) in [(22.5, 10.0), (34.5, 10.5)] {
            let s = spot(w, h, x, y, 0.4, 3000.0, 0.0);
            v.iter_mut().zip(&s).for_each(|(a, b)| *a += b);
        }
        // Saturated σ = 1 star: its true peak 20× the clip.
        let bright = spot(w, h, 46.3, 11.6, 1.0, 20.0 * 4095.0 * 6.3, 0.0);
        v.iter_mut()
            .zip(&bright)
            .for_each(|(a, b)| *a = (*a + b).min(4095.0));
        // The track: 5 px along a diagonal, 2 px thick.
        let mut track = Vec::new();
        for k in 0..5 {
            for (x, y) in [(56 + k, 18 - k), (57 + k, 18 - k)] {
                v[y * w + x] = if (x + y) % 3 == 0 { 4095.0 } else { 2600.0 };
                track.push(y * w + x);
            }
        }
        let mut used = vec![true; w * h];
        let grid = Grid {
            values: &v,
            width: w,
            height: h,
        };
        let p = OutlierParams::default();
        let n = mark_binary_structures(grid, |_, _| 20.0, 1.0, 4095.0, &p, &mut used);
        assert!(track.iter().all(|&k| !used[k]), "track not marked");
        let stars_hit = (0..w * h).filter(|&k| !used[k] && k % w < 52).count();
        assert_eq!(
            stars_hit, 0,
            "{n} pixels marked, {stars_hit} of them on stars"
        );
    }
}
