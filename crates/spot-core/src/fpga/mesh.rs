//! The local candidate threshold: a mesh of per-tile background and noise
//! statistics, bilinearly interpolated to a threshold per pixel (NOTES paper-2
//! item 5: eq. 1's `T` is global as printed).
//!
//! A global `T` reports false spots on the bright side of a gradient or under
//! vignetting, and a floor that scales with the storage maximum misses every
//! spot of a 16-bit frame whose contrast is below it. Here, per tile of
//! `tile × tile` pixels, the samples of a `step × step` sub-grid give
//!
//! ```text
//! mesh_level = the sample of rank ⌈n/2⌉                          (median)
//! mesh_noise = √(π/2)·mean(mesh_level − x | x < mesh_level)  in Q.4 (σ for Gaussian noise)
//!              (clipped black level: rank-⌈0.8413 n⌉ sample − mesh_level)
//! (both 3×3-median filtered over the mesh, odd reflection at its edges)
//! mesh_thr   = min(mesh_level + max(⌈k_q8·mesh_noise/4096⌉, floor), 2^17 − 1)
//! ```
//!
//! The one-sided spread below the median is used instead of the MAD: spots lie
//! above the median, and a mean is continuous where a rank difference of
//! 8-bit data is a whole DN; a clipped black level (a frame whose median is 0
//! has nothing below it) falls back to the upper half. `floor` is in input grey values
//! (converted to stream units), so it does not scale with the storage maximum.
//!
//! The threshold of pixel `(x, y)` interpolates `mesh_thr` bilinearly between
//! the tile centres (`c_i = i·tile + (tile − 1)/2`), extrapolating linearly in
//! the outer half tiles so that a linear gradient is followed up to the frame
//! edge. Weights are exact in Q.8 (`tile` ∈ {8, …, 128}):
//!
//! ```text
//! f_x = ((2x + 1 − tile) − 2·tile·i₀) · 128/tile   ∈ [−128, 384]  (Q.8), i₀ = clamp(⌊(2x+1−tile)/(2·tile)⌋, 0, n_x − 2)
//! thr_acc = Σ (256 − f_x or f_x)·(256 − f_y or f_y)·mesh_thr      (Q.16, exact; |·| ≤ 4·(2^17 − 1) < 2^19)
//! threshold(x, y) = clamp(rhu(thr_acc, 16), 1, 2^17 − 1)
//! ```
//!
//! In the RTL the statistics of a tile row are selected (rank counting over
//! the 64 samples of each tile, 64 comparators) while the next tile row
//! streams; the frame's mesh is latched at the end of the frame. A single frame
//! uses its own mesh (the model's convention for the frame histogram too); a
//! sequence uses the previous frame's, unless the scene changed
//! ([`Mesh::scene_changed`]).

use crate::error::{Error, check};
use crate::fpga::scale::StreamScale;
use crate::image::{ImageView, Pixel};

/// Parameters of the mesh.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct MeshParams {
    /// Tile side in pixels, a power of two in 8..=128 (default 32).
    pub tile: usize,
    /// Sub-grid step of the samples inside a tile (default 4: 64 samples per
    /// 32-px tile). A frame smaller than one tile uses every pixel.
    pub step: usize,
}

impl Default for MeshParams {
    fn default() -> Self {
        MeshParams { tile: 32, step: 4 }
    }
}

impl MeshParams {
    /// Checks the tile and the step.
    pub fn validate(&self) -> Result<(), Error> {
        if !self.tile.is_power_of_two() || !(8..=128).contains(&self.tile) {
            return Err(Error::invalid(
                "candidate.mesh.tile",
                self.tile,
                "a power of two in [8, 128]",
            ));
        }
        check::int_in_range("candidate.mesh.step", self.step, 1, self.tile)
    }
}

/// One tile's statistics and threshold, stream units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeshTile {
    /// Median of the samples (`mesh_level`).
    pub level: u32,
    /// The noise σ in Q.4 (`mesh_noise`, see `half_width_q4`).
    pub noise: u32,
    /// The tile-centre threshold (`mesh_thr`).
    pub threshold: u32,
}

/// The per-tile statistics of one frame and the interpolation geometry.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Tile side.
    pub tile: usize,
    /// Tiles per row and per column.
    pub nx: usize,
    /// Tile rows.
    pub ny: usize,
    /// Frame size the mesh was made for.
    pub width: usize,
    /// Frame height.
    pub height: usize,
    /// Row-major tiles.
    pub tiles: Vec<MeshTile>,
    /// Per column: the left tile `i₀` and the weight `f_x` (Q.8) of tile `i₀ + 1`.
    cols: Vec<(u32, i32)>,
}

/// Largest value of `mesh_thr` / `threshold` (`u(17,0)`): no candidate.
pub const THRESHOLD_MAX: u32 = (1 << 17) - 1;

/// Tiles along an axis of `len` pixels: `max(1, ⌊len/tile⌋)`; the last one
/// takes the remainder (it is `tile ..= 2·tile − 1` wide), so that no tile has
/// few samples and no two centres are closer than a tile.
pub fn tiles_along(len: usize, tile: usize) -> usize {
    (len / tile).max(1)
}

/// Twice the centre of tile `i` of `n` on an axis of `len` pixels (the middle
/// of [`tile_span`]): `2i·tile + tile − 1`, the last `(n − 1)·tile + len − 1`.
fn centre2(i: usize, tile: usize, n: usize, len: usize) -> i64 {
    let (s, e) = tile_span(i, tile, n, len);
    (s + e) as i64 - 1
}

/// The pixels `[start, end)` of tile `i` of `n` on an axis of `len` pixels.
fn tile_span(i: usize, tile: usize, n: usize, len: usize) -> (usize, usize) {
    if i + 1 == n {
        (i * tile, len)
    } else {
        (i * tile, (i + 1) * tile)
    }
}

/// `(i₀, f)` of coordinate `x` on a mesh of `n` tiles of side `tile` along an
/// axis of `len` pixels: `f = ⌊(2x − c₂(i₀))·256 / (c₂(i₀+1) − c₂(i₀))⌋` (Q.8;
/// exact, `(2x − c₂)·128/tile`, between full tiles). A static per-column (and
/// per-row) table in the RTL.
fn axis_weight(x: usize, tile: usize, n: usize, len: usize) -> (u32, i32) {
    if n < 2 {
        return (0, 0);
    }
    let t = tile as i64;
    let x2 = 2 * x as i64;
    let i0 = ((x2 - (t - 1)).div_euclid(2 * t)).clamp(0, n as i64 - 2) as usize;
    let (c0, c1) = (centre2(i0, tile, n, len), centre2(i0 + 1, tile, n, len));
    let f = ((x2 - c0) * 256).div_euclid((c1 - c0).max(1));
    (i0 as u32, f as i32)
}

/// Rank-`r` (1-based) element of `v` (reorders `v`).
fn rank(v: &mut [u32], r: usize) -> u32 {
    let (_, x, _) = v.select_nth_unstable(r.clamp(1, v.len()) - 1);
    *x
}

/// The 3×3 median of the tile levels and noises. The levels are extended past
/// the mesh edges by odd reflection (`v(−1) = 2v(0) − v(1)`), so that a plane
/// is kept exactly; the noises by replication (`v(−1) = v(0)`): a noise is no
/// plane, and a reflected one can fall far below every tile's own at a corner
/// (a false spot in the corner of a 100 × 80 frame of pure noise). The median
/// is kept within the range of the real tiles of its window: next to a
/// saturated blob the reflection of a 20-DN tile is −215, and a level of 0
/// would put the whole background of the corner above `T`. A bright
/// object covering fewer than half of a 3×3 block of tiles (a large beam, a
/// saturated blob) does not raise the background under it.
fn median_filter(tiles: &mut [MeshTile], nx: usize, ny: usize) {
    let get = |f: &dyn Fn(&MeshTile) -> u32, reflect: bool, i: i64, j: i64| -> i64 {
        let v = |i: i64, j: i64| {
            let (i, j) = (i.clamp(0, nx as i64 - 1), j.clamp(0, ny as i64 - 1));
            i64::from(f(&tiles[j as usize * nx + i as usize]))
        };
        if !reflect {
            return v(i, j);
        }
        let refl = |c: i64, n: usize| -> (i64, i64) {
            if c < 0 {
                (0, -c)
            } else if c >= n as i64 {
                (n as i64 - 1, c - (n as i64 - 1))
            } else {
                (c, 0)
            }
        };
        let ((ci, di), (cj, dj)) = (refl(i, nx), refl(j, ny));
        let inward = |c: i64, d: i64, n: usize| {
            if c == 0 {
                (c + d).min(n as i64 - 1)
            } else {
                (c - d).max(0)
            }
        };
        let base = v(ci, cj);
        let ex = if di > 0 {
            base - v(inward(ci, di, nx), cj)
        } else {
            0
        };
        let ey = if dj > 0 {
            base - v(ci, inward(cj, dj, ny))
        } else {
            0
        };
        base + ex + ey
    };
    let mut out = tiles.to_vec();
    let mut win = [0i64; 9];
    for j in 0..ny as i64 {
        for i in 0..nx as i64 {
            for (field, set) in [
                (&(|t: &MeshTile| t.level) as &dyn Fn(&MeshTile) -> u32, 0),
                (&(|t: &MeshTile| t.noise) as &dyn Fn(&MeshTile) -> u32, 1),
            ] {
                let mut k = 0;
                // The range of the real (not reflected) tiles of the window.
                let (mut lo, mut hi) = (i64::MAX, i64::MIN);
                for dj in -1..=1 {
                    for di in -1..=1 {
                        let (ii, jj) = (i + di, j + dj);
                        win[k] = get(field, set == 0, ii, jj);
                        if (0..nx as i64).contains(&ii) && (0..ny as i64).contains(&jj) {
                            lo = lo.min(win[k]);
                            hi = hi.max(win[k]);
                        }
                        k += 1;
                    }
                }
                win.sort_unstable();
                let m = win[4].clamp(lo, hi).clamp(0, (1 << 20) - 1) as u32;
                let t = &mut out[j as usize * nx + i as usize];
                if set == 0 {
                    t.level = m;
                } else {
                    t.noise = m;
                }
            }
        }
    }
    tiles.copy_from_slice(&out);
}

/// The noise σ of a tile in Q.4 from the samples below its median `level`:
/// `σ = √(π/2) · mean(level − x)` over `x < level` (the half-normal mean),
/// in Q.4: `(Σ(level − x)·20053 + 500·n_below) / (1000·n_below)` (1.2533·16 = 20.053) —
/// continuous in the data (a rank difference is an integer and quantises σ of a
/// low-noise 8-bit frame to 1 DN) and blind to spots, which lie above the
/// median. A clipped black level leaves only the upper half: the
/// rank-⌈0.8413 n⌉ sample minus the median. The black level is clipped when
/// fewer than a sixth of the samples lie below the median, or when at least an
/// eighth of them share the lowest value (a pile-up at the clip: Gaussian noise
/// of σ ≥ 1 value puts one or two of 64 samples there; the real 8-bit frames of
/// `openstartracker-sky` put 38 % at 0, and the lower half then reads σ ≈ 1.2
/// where the upper tail is ≈ 3).
fn half_width_q4(samples: &[u32], level: u32) -> u32 {
    let (mut sum, mut below) = (0u64, 0u64);
    let lowest = samples.iter().copied().min().unwrap_or(0);
    let mut at_lowest = 0u64;
    for &x in samples {
        if x < level {
            sum += u64::from(level - x);
            below += 1;
        }
        at_lowest += u64::from(x == lowest);
    }
    let n = samples.len() as u64;
    if 6 * below >= n && below > 0 && 8 * at_lowest < n {
        // 20 = round(16·√(π/2)) would lose 0.3 %; 1.2533·16 = 20.053 as 20053/1000.
        ((sum * 20053 + below * 500) / (below * 1000)).min((1 << 20) - 1) as u32
    } else {
        let mut v = samples.to_vec();
        let r = (v.len() * 1723).div_ceil(2048);
        let upper = rank(&mut v, r);
        (upper.saturating_sub(level) << 4).min((1 << 20) - 1)
    }
}

/// Reusable sample buffer of [`estimate_mesh`].
#[derive(Clone, Debug, Default)]
pub struct MeshScratch {
    samples: Vec<u32>,
}

/// The per-tile level and noise of a frame (thresholds not yet resolved).
pub fn estimate_mesh<P: Pixel>(
    view: &ImageView<'_, P>,
    scale: StreamScale,
    params: &MeshParams,
    scratch: &mut MeshScratch,
) -> Mesh {
    let (w, h) = (view.width(), view.height());
    let t = params.tile;
    let step = if w < t || h < t {
        1
    } else {
        params.step.max(1)
    };
    let (nx, ny) = (tiles_along(w, t), tiles_along(h, t));
    let mut tiles = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            scratch.samples.clear();
            let (y0, y1) = tile_span(j, t, ny, h);
            let (x0, x1) = tile_span(i, t, nx, w);
            for y in (y0..y1).step_by(step) {
                let row = view.row(y);
                for p in row[x0..x1].iter().step_by(step) {
                    scratch.samples.push(scale.to_stream(p.to_u32()));
                }
            }
            let n = scratch.samples.len();
            let level = rank(&mut scratch.samples, n.div_ceil(2));
            let noise = half_width_q4(&scratch.samples, level);
            tiles.push(MeshTile {
                level,
                noise,
                threshold: 0,
            });
        }
    }
    median_filter(&mut tiles, nx, ny);
    let cols = (0..w).map(|x| axis_weight(x, t, nx, w)).collect();
    Mesh {
        tile: t,
        nx,
        ny,
        width: w,
        height: h,
        tiles,
        cols,
    }
}

impl Mesh {
    /// A mesh of given tiles (row-major, [`tiles_along`] W × H of them) for a
    /// `width × height` frame, e.g. read back from golden vectors.
    pub fn from_tiles(
        tile: usize,
        width: usize,
        height: usize,
        tiles: Vec<MeshTile>,
    ) -> Result<Mesh, Error> {
        MeshParams { tile, step: 1 }.validate()?;
        let (nx, ny) = (tiles_along(width, tile), tiles_along(height, tile));
        if width == 0 || height == 0 || tiles.len() != nx * ny {
            return Err(Error::invalid(
                "mesh tiles",
                tiles.len(),
                "one tile per mesh cell of a non-empty frame",
            ));
        }
        Ok(Mesh {
            tile,
            nx,
            ny,
            width,
            height,
            tiles,
            cols: (0..width)
                .map(|x| axis_weight(x, tile, nx, width))
                .collect(),
        })
    }

    /// Fills every tile's threshold:
    /// `min(level + max(⌈k_q8·noise/256⌉, floor), ceiling)`. `ceiling` is the
    /// stream saturation level: a saturated pixel is above any background, so
    /// a saturated region is hot as a whole (and dropped as not compact by the
    /// NMS when it is large) instead of only along the rim where its own tiles
    /// do not yet raise the threshold past the saturation level.
    pub fn resolve(&mut self, k_q8: u32, floor: u32, ceiling: u32) {
        let ceiling = u64::from(ceiling.clamp(1, THRESHOLD_MAX));
        for t in &mut self.tiles {
            let excess = (u64::from(k_q8) * u64::from(t.noise)).div_ceil(256 << 4);
            let thr = u64::from(t.level) + excess.max(u64::from(floor));
            t.threshold = thr.min(ceiling) as u32;
        }
    }

    fn thr(&self, i: usize, j: usize) -> i64 {
        i64::from(self.tiles[j.min(self.ny - 1) * self.nx + i.min(self.nx - 1)].threshold)
    }

    /// The stream threshold of every pixel of row `y` into `out` (`width` values).
    pub fn fill_row(&self, y: usize, out: &mut Vec<u32>) {
        out.clear();
        let (j0, fy) = axis_weight(y, self.tile, self.ny, self.height);
        let (j0, fy) = (j0 as usize, i64::from(fy));
        // The vertically interpolated mesh_thr of each tile column (Q.8).
        let col = |i: usize| (256 - fy) * self.thr(i, j0) + fy * self.thr(i, j0 + 1);
        let mut cache = (usize::MAX, 0i64, 0i64, 0i64);
        for &(i0, fx) in &self.cols {
            let i0 = i0 as usize;
            if cache.0 != i0 {
                cache = (i0, col(i0), col(i0 + 1), self.cell_floor(i0, j0));
            }
            let fx = i64::from(fx);
            let acc = (256 - fx) * cache.1 + fx * cache.2;
            let v = (acc + (1 << 15)) >> 16;
            out.push(v.max(cache.3).clamp(1, i64::from(THRESHOLD_MAX)) as u32);
        }
    }

    /// The lowest threshold of the cell whose left-top tile is `(i0, j0)`:
    /// `min mesh_thr` over its four tiles. Inside the mesh the bilinear value
    /// never falls below it; in the outer half tiles it stops the linear
    /// extrapolation from going down (up it may). Downward extrapolation
    /// follows no data: two edge tiles that differ by the mesh's own scatter
    /// (a grey value of an 8-bit level) would put a flat corner's `T` into its
    /// noise (false spots in the corners of pure-noise frames), and beside a
    /// saturated blob, whose tiles' thresholds are at the saturation level, a
    /// 20-DN corner would extrapolate to `T` = 1. On a real gradient the cost
    /// is sensitivity: `T` at a dim corner stays at its edge tile's value.
    fn cell_floor(&self, i0: usize, j0: usize) -> i64 {
        let thr = |i: usize, j: usize| {
            i64::from(self.tiles[j.min(self.ny - 1) * self.nx + i.min(self.nx - 1)].threshold)
        };
        thr(i0, j0)
            .min(thr(i0 + 1, j0))
            .min(thr(i0, j0 + 1))
            .min(thr(i0 + 1, j0 + 1))
    }

    /// `thr_acc` of pixel `(x, y)`: the bilinear sum in Q.16.
    pub fn acc_at(&self, x: usize, y: usize) -> i64 {
        let (i0, fx) = axis_weight(x, self.tile, self.nx, self.width);
        let (j0, fy) = axis_weight(y, self.tile, self.ny, self.height);
        let (i0, j0, fx, fy) = (i0 as usize, j0 as usize, i64::from(fx), i64::from(fy));
        let c = |i: usize| (256 - fy) * self.thr(i, j0) + fy * self.thr(i, j0 + 1);
        (256 - fx) * c(i0) + fx * c(i0 + 1)
    }

    /// The stream threshold of pixel `(x, y)` (the value [`Mesh::fill_row`] gives).
    pub fn threshold_at(&self, x: usize, y: usize) -> u32 {
        let (i0, _) = axis_weight(x, self.tile, self.nx, self.width);
        let (j0, _) = axis_weight(y, self.tile, self.ny, self.height);
        ((self.acc_at(x, y) + (1 << 15)) >> 16)
            .max(self.cell_floor(i0 as usize, j0 as usize))
            .clamp(1, i64::from(THRESHOLD_MAX)) as u32
    }

    /// The pixels where `thr_acc` takes its extremes: a bilinear function is
    /// extreme at the corners of its cells, whose edges are the frame edges
    /// and the tile centres (the two pixels either side of each).
    pub fn extreme_points(&self) -> Vec<(usize, usize)> {
        let axis = |len: usize, n: usize| {
            let mut v = vec![0, len - 1];
            for i in 0..n {
                let c = (centre2(i, self.tile, n, len).max(1) as usize).div_ceil(2);
                v.extend([c.saturating_sub(1), c].into_iter().filter(|&p| p < len));
            }
            v
        };
        let (xs, ys) = (axis(self.width, self.nx), axis(self.height, self.ny));
        ys.iter()
            .flat_map(|&y| xs.iter().map(move |&x| (x, y)))
            .collect()
    }

    /// The smallest tile threshold (the frame-level figure reported in stats).
    pub fn min_threshold(&self) -> u32 {
        self.tiles.iter().map(|t| t.threshold).min().unwrap_or(0)
    }

    /// Whether `now` (this frame's own mesh) shows a different scene from
    /// `self` (the latched one): another size, or a quarter of the tiles whose
    /// level moved by more than `4·max(σ, floor)` or whose noise grew by more
    /// than half (and more than `floor`). A latched mesh of a
    /// black frame would put every pixel of the next lit frame above `T`.
    pub fn scene_changed(&self, now: &Mesh, floor: u32) -> bool {
        if (self.width, self.height, self.tile) != (now.width, now.height, now.tile) {
            return true;
        }
        let moved = self
            .tiles
            .iter()
            .zip(&now.tiles)
            .filter(|(a, b)| {
                let tol = 4 * a.noise.max(b.noise).div_ceil(16).max(floor).max(1);
                // A noise that grew by half (and by more than the floor) puts
                // the latched `T` into the noise: a flood of candidates.
                let noisier = 2 * b.noise > 3 * a.noise && b.noise > a.noise + 16 * floor;
                a.level.abs_diff(b.level) > tol || noisier
            })
            .count();
        4 * moved >= self.tiles.len().max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;

    fn scale8() -> StreamScale {
        StreamScale::new(8, 8).unwrap()
    }

    #[test]
    fn weights_are_exact_and_extrapolate_in_the_outer_half_tiles() {
        // Tile 32: centres at 15.5, 47.5, …; x = 15 → f = −0.5/32 of a tile.
        assert_eq!(axis_weight(15, 32, 4, 128), (0, -4));
        assert_eq!(axis_weight(16, 32, 4, 128), (0, 4));
        assert_eq!(axis_weight(47, 32, 4, 128), (0, 252));
        assert_eq!(axis_weight(0, 32, 4, 128), (0, -124));
        assert_eq!(axis_weight(127, 32, 4, 128), (2, 380));
        assert_eq!(axis_weight(5, 32, 1, 20), (0, 0));
        // 100 px: three tiles, the last covers 64..100 (centre 81.5, 34 px from
        // tile 1's 47.5); x = 99 extrapolates 17.5 px beyond it.
        assert_eq!(tiles_along(100, 32), 3);
        assert_eq!(tile_span(2, 32, 3, 100), (64, 100));
        assert_eq!(axis_weight(81, 32, 3, 100), (1, 252));
        assert_eq!(axis_weight(99, 32, 3, 100), (1, 387));
    }

    #[test]
    fn a_linear_gradient_is_followed_to_the_edges() {
        // Noise-free ramp 0.25 DN/px along x on a 16-bit stream: the tile levels
        // are the ramp at the tile's sample median, and the interpolated
        // threshold tracks the ramp + floor within a couple of DN everywhere,
        // including the outer half tiles.
        let img = Image::<u16>::from_fn(256, 64, |x, _| (1000.0 + 0.25 * x as f64) as u16);
        let s = StreamScale::new(16, 16).unwrap();
        let mut m = estimate_mesh(
            &img.view(),
            s,
            &MeshParams::default(),
            &mut Default::default(),
        );
        m.resolve(512, 10, THRESHOLD_MAX);
        // (noise-free: noise 0, the floor decides)
        let mut row = Vec::new();
        m.fill_row(30, &mut row);
        for (x, t) in row.iter().enumerate() {
            let want = 1000.0 + 0.25 * x as f64 + 10.0;
            assert!((*t as f64 - want).abs() <= 3.0, "x {x}: {t} vs {want}");
            assert_eq!(*t, m.threshold_at(x, 30));
        }
    }

    #[test]
    fn clipped_black_level_keeps_a_noise_estimate() {
        // Half of the pixels at 0 (clipped), the rest 1..=8: the MAD is 0, the
        // upper spread is not.
        let img = Image::<u8>::from_fn(64, 64, |x, y| {
            let v = (x * 7 + y * 13) % 16;
            if v < 8 { 0 } else { (v - 7) as u8 }
        });
        let m = estimate_mesh(
            &img.view(),
            scale8(),
            &MeshParams::default(),
            &mut Default::default(),
        );
        assert!(
            m.tiles.iter().all(|t| t.level <= 1 && t.noise >= 3 << 4),
            "{m:?}"
        );
    }

    #[test]
    fn a_black_frame_then_a_lit_one_is_a_scene_change() {
        let black = Image::<u8>::filled(96, 64, 0);
        let lit = Image::<u8>::from_fn(96, 64, |x, y| 40 + ((x + y) % 3) as u8);
        let p = MeshParams::default();
        let a = estimate_mesh(&black.view(), scale8(), &p, &mut Default::default());
        let b = estimate_mesh(&lit.view(), scale8(), &p, &mut Default::default());
        assert!(a.scene_changed(&b, 2));
        assert!(!b.scene_changed(&b.clone(), 2));
    }

    #[test]
    fn validation() {
        assert!(MeshParams::default().validate().is_ok());
        for (tile, step) in [(24, 4), (4, 1), (256, 4), (32, 0), (32, 33)] {
            assert!(
                MeshParams { tile, step }.validate().is_err(),
                "{tile} {step}"
            );
        }
    }
}
