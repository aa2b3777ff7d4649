//! Cheap rejection before the paper's stages (our addition, for speed and for
//! robustness on frames the paper never saw).
//!
//! Paper 1 runs Otsu, morphology, blur and Canny over the whole ROI (the whole
//! frame on the first frame, eq. 19) — about 80 ms for a 2432×2048 frame in its
//! Table 1. Nearly all of that frame is background. This stage finds the parts
//! worth processing:
//!
//! 1. **Tiles**: the search area is cut into `tile × tile` tiles aligned to the
//!    **frame** grid (so an ROI and the full frame see the same tiles around a
//!    spot). Which tiles are active depends on [`ScreenMode`]:
//!    * [`ScreenMode::MatchedFilter`] (default): the full-frame detector of
//!      [`crate::detect::detector`] runs on the search area — background
//!      mesh, noise measured on the smoothed image, a binomial matched filter
//!      (σ ≈ 1.2 px), threshold `k·σ_smoothed` — and every tile a candidate's
//!      foreground touches is active. The smoothing gains about 3× in SNR for
//!      σ ≈ 1–2 px spots, so faint unsaturated spots (paper 2's 15 dB Gaussians,
//!      stars) are found, and the detector's own rejections (hot pixels,
//!      extended structures, noise excursions at `k = 6`: 0.01 per 5 MP frame)
//!      carry over. Only blobs of the paper's Otsu mask that overlap a
//!      candidate become spots ([`Prescreen::area_candidates`]).
//!    * [`ScreenMode::Contrast`] (round 1): a tile is active when its raw
//!      `max − min ≥ t`, `t = max(noise_factor·σ, min_contrast·saturation)`,
//!      with the noise from the median absolute difference of horizontal
//!      neighbours on every `noise_row_step`-th row (`σ = 1.4826·median|d|/√2`).
//!      Cheap, but blind to spots below about 10σ (nothing at 15 dB, 41 % at
//!      25 dB on paper 2's spots).
//! 2. **Work areas**: 8-connected groups of active tiles, each bounding box grown
//!    by `margin` pixels, clipped to the search area, overlapping boxes merged.
//!
//! The pipeline then runs every paper stage on each work area independently —
//! Otsu's `g` per work area rather than per ROI. Within a work area the stages
//! are exactly the paper's; a spot gives the same result whether the search
//! area is the full frame or any ROI that contains its work area (in the
//! matched-filter mode as long as the detector marks the same tiles, which it
//! does unless a faint spot sits right at its threshold). Compared with
//! the paper's single `g` over the whole ROI, a per-area `g` adapts to spots of
//! different brightness and to background gradients, and it is not swamped by
//! millions of background pixels (on a full frame with 0.02 % spot pixels,
//! Otsu's between-class variance can prefer splitting the background noise).
//! `paper_exact()` disables this stage and processes the ROI as one area.

use crate::detect::detector::{Detector, DetectorParams};
use crate::error::{Error, check};
use crate::geom::Rect;
use crate::image::{ImageView, Pixel};

/// How the prescreen decides which tiles hold a spot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ScreenMode {
    /// Tiles touched by a candidate of the matched-filter detector (default).
    MatchedFilter,
    /// Tiles whose raw range reaches the contrast threshold (faster, blind to
    /// spots below about 10σ).
    Contrast,
}

/// Parameters of the rejection stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct PrescreenParams {
    /// Run the stage (default); `false` processes the whole search area as the
    /// paper does.
    pub enabled: bool,
    /// Which tiles are active. Default [`ScreenMode::MatchedFilter`].
    pub mode: ScreenMode,
    /// The detector of [`ScreenMode::MatchedFilter`] (its defaults: 7-tap
    /// binomial, `k = 6`, hot-pixel rejection).
    pub detector: DetectorParams,
    /// Tile side in pixels.
    pub tile: usize,
    /// [`ScreenMode::Contrast`]: a tile is active when its range reaches
    /// `noise_factor · σ_noise` … ([`ScreenMode::MatchedFilter`]: blobs and Otsu
    /// splits weaker than `noise_factor / 5 · σ_noise`, i.e. 2σ, are dropped.)
    pub noise_factor: f64,
    /// … and `min_contrast × saturation level` (a floor for noise-free data;
    /// 0.03 × 255 ≈ 8 DN for 8-bit). Blobs and Otsu splits weaker than the same
    /// contrast are not spots. Not used by [`ScreenMode::MatchedFilter`].
    pub min_contrast: f64,
    /// Pixels added around each group of active tiles; must cover the region
    /// margin, the blur radius and the Canny window.
    pub margin: usize,
    /// Every how many rows the noise is sampled.
    pub noise_row_step: usize,
    /// When more than this fraction of the tiles is active, the whole search
    /// area becomes one work area (tiling would not save anything).
    pub max_active_fraction: f64,
}

impl Default for PrescreenParams {
    fn default() -> Self {
        PrescreenParams {
            enabled: true,
            mode: ScreenMode::MatchedFilter,
            detector: DetectorParams::default(),
            tile: 8,
            noise_factor: 10.0,
            min_contrast: 0.03,
            margin: 7,
            noise_row_step: 16,
            max_active_fraction: 0.5,
        }
    }
}

impl PrescreenParams {
    /// The paper's behaviour: no rejection stage.
    pub fn paper_exact() -> Self {
        PrescreenParams {
            enabled: false,
            ..PrescreenParams::default()
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        self.detector.validate().map_err(|e| match e {
            Error::InvalidParameter {
                name,
                value,
                expected,
            } => Error::InvalidParameter {
                name: format!("prescreen.detector.{name}"),
                value,
                expected,
            },
            other => other,
        })?;
        check::int_in_range("prescreen.tile", self.tile, 4, 4096)?;
        check::non_negative("prescreen.noise_factor", self.noise_factor)?;
        check::in_range("prescreen.min_contrast", self.min_contrast, 0.0, 1.0)?;
        check::int_in_range("prescreen.margin", self.margin, 0, 1024)?;
        check::int_in_range("prescreen.noise_row_step", self.noise_row_step, 1, 1 << 16)?;
        check::in_range(
            "prescreen.max_active_fraction",
            self.max_active_fraction,
            0.0,
            1.0,
        )
    }
}

/// What the rejection stage found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Screen {
    /// Robust noise estimate, grey levels.
    pub noise: f64,
    /// The contrast a tile (and a spot) must reach, grey levels.
    pub min_contrast: f64,
    /// Active tiles.
    pub active_tiles: usize,
    /// All tiles of the search area.
    pub tiles: usize,
    /// Whether [`Prescreen::area_candidates`] applies (matched-filter mode).
    pub matched: bool,
}

/// The rejection stage with its scratch buffers.
#[derive(Clone, Debug, Default)]
pub struct Prescreen {
    detector: Option<Detector>,
    /// Foreground boxes of the detector's candidates, frame coordinates
    /// (matched-filter mode).
    candidates: Vec<Rect>,
    /// Per candidate: the detector's count of separate maxima (blend test).
    cand_maxima: Vec<u32>,
    /// `cand_maxima` in the order of `grouped`.
    grouped_maxima: Vec<u32>,
    /// Per tile: its group (work area) index.
    tile_group: Vec<u32>,
    /// Per candidate: its group.
    cand_group: Vec<u32>,
    /// Candidates sorted by group; group `g` is `grouped[group_start[g]..group_start[g + 1]]`.
    grouped: Vec<Rect>,
    group_start: Vec<usize>,
    fill: Vec<usize>,
    diff_hist: Vec<u64>,
    tmin: Vec<u32>,
    tmax: Vec<u32>,
    colmax: Vec<u16>,
    colmin: Vec<u16>,
    active: Vec<u8>,
    stack: Vec<u32>,
}

const DIFF_BINS: usize = 1024;

impl Prescreen {
    /// A stage with empty buffers (contrast mode until [`Prescreen::with_params`]).
    pub fn new() -> Self {
        Prescreen::default()
    }

    /// A stage for `params` (builds the matched-filter detector).
    pub fn with_params(params: &PrescreenParams) -> Result<Self, Error> {
        let detector = match params.mode {
            ScreenMode::MatchedFilter => Some(Detector::new(params.detector.clone())?),
            ScreenMode::Contrast => None,
        };
        Ok(Prescreen {
            detector,
            ..Prescreen::default()
        })
    }

    /// The detector candidates' foreground boxes of the last matched-filter
    /// run, frame coordinates, in the detector's order.
    pub fn candidates(&self) -> &[Rect] {
        &self.candidates
    }

    /// The candidates of the `i`-th work area pushed by the last matched-filter
    /// run (in reading order of their boxes); empty in contrast mode.
    pub fn area_candidates(&self, i: usize) -> &[Rect] {
        match (self.group_start.get(i), self.group_start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.grouped[a..b],
            _ => &[],
        }
    }

    /// The detector's count of separate maxima for each of
    /// [`Prescreen::area_candidates`]`(i)` (≥ 2: it saw a blend of spots).
    pub fn area_candidate_maxima(&self, i: usize) -> &[u32] {
        match (self.group_start.get(i), self.group_start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.grouped_maxima[a..b],
            _ => &[],
        }
    }

    /// Robust noise estimate of `view` restricted to `area`.
    pub fn noise<P: Pixel>(&mut self, view: &ImageView<'_, P>, area: Rect, row_step: usize) -> f64 {
        self.diff_hist.clear();
        self.diff_hist.resize(DIFF_BINS, 0);
        if area.width < 2 {
            return 0.0;
        }
        let mut n = 0u64;
        let step = row_step.max(1);
        // Start half a step in, so a one-step area still samples a row.
        let mut y = area.y + (step / 2).min(area.height - 1);
        while y < area.bottom() {
            let row = &view.row(y)[area.x..area.right()];
            for pair in row.windows(2) {
                let d = pair[0].to_u32().abs_diff(pair[1].to_u32()) as usize;
                self.diff_hist[d.min(DIFF_BINS - 1)] += 1;
            }
            n += (row.len() - 1) as u64;
            y += step;
        }
        if n == 0 {
            return 0.0;
        }
        // Continuous median: bin 0 covers [0, ½], bin b ≥ 1 covers [b − ½, b + ½].
        let half = n as f64 * 0.5;
        let mut cum = 0.0;
        let mut med = 0.0;
        for (b, &c) in self.diff_hist.iter().enumerate() {
            let c = c as f64;
            if cum + c >= half && c > 0.0 {
                let (lo, width) = if b == 0 {
                    (0.0, 0.5)
                } else {
                    (b as f64 - 0.5, 1.0)
                };
                med = lo + width * (half - cum) / c;
                break;
            }
            cum += c;
        }
        1.482_602_218_505_602 * med / std::f64::consts::SQRT_2
    }

    /// [`ScreenMode::Contrast`]: `self.active[i] = 1` for the tiles whose raw
    /// range reaches `t`.
    fn contrast_tiles<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        area: Rect,
        t: f64,
        ts: usize,
        (tx0, ty0, ntx, nty): (usize, usize, usize, usize),
    ) {
        self.tmin.clear();
        self.tmin.resize(ntx * nty, u32::MAX);
        self.tmax.clear();
        self.tmax.resize(ntx * nty, 0);
        // Per tile row: running column-wise max / min over its rows (element-wise
        // over whole row slices, which the compiler vectorises), then one
        // reduction per tile. Pixels are at most 16 bits, so u16 holds them.
        let w = area.width;
        let mut y = area.y;
        while y < area.bottom() {
            let yend = ((y / ts + 1) * ts).min(area.bottom());
            let first = &view.row(y)[area.x..area.right()];
            self.colmax.clear();
            self.colmax.extend(first.iter().map(|p| p.to_u32() as u16));
            self.colmin.clear();
            self.colmin.extend_from_slice(&self.colmax);
            let (cmax, cmin) = (&mut self.colmax[..w], &mut self.colmin[..w]);
            for yy in y + 1..yend {
                let row = &view.row(yy)[area.x..area.right()];
                for x in 0..w {
                    let v = row[x].to_u32() as u16;
                    cmax[x] = cmax[x].max(v);
                    cmin[x] = cmin[x].min(v);
                }
            }
            let trow = (y / ts - ty0) * ntx;
            let mut x = area.x;
            while x < area.right() {
                let end = ((x / ts + 1) * ts).min(area.right());
                let (a, b) = (x - area.x, end - area.x);
                let mx = cmax[a..b].iter().copied().fold(0, u16::max);
                let mn = cmin[a..b].iter().copied().fold(u16::MAX, u16::min);
                let ti = trow + (x / ts - tx0);
                self.tmax[ti] = mx as u32;
                self.tmin[ti] = mn as u32;
                x = end;
            }
            y = yend;
        }
        self.active.clear();
        self.active.extend(
            self.tmax
                .iter()
                .zip(&self.tmin)
                .map(|(&mx, &mn)| (mx.saturating_sub(mn) as f64 >= t && mx > mn) as u8),
        );
    }

    /// Screens `area` of `view`: pushes the work areas into `out` (frame
    /// coordinates) and returns the statistics.
    pub fn run<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        area: Rect,
        saturation: u32,
        params: &PrescreenParams,
        out: &mut Vec<Rect>,
    ) -> Screen {
        let ts = params.tile;
        let (tx0, ty0) = (area.x / ts, area.y / ts);
        let (tx1, ty1) = ((area.right() - 1) / ts, (area.bottom() - 1) / ts);
        let grid = TileGrid {
            size: ts,
            x0: tx0,
            y0: ty0,
            nx: tx1 - tx0 + 1,
            ny: ty1 - ty0 + 1,
        };
        self.candidates.clear();
        self.cand_maxima.clear();
        self.group_start.clear();
        let matched = self.detector.is_some() && params.mode == ScreenMode::MatchedFilter;
        let (noise, t) = match self.matched_tiles(view, area, saturation, params, &grid) {
            Some(screened) => screened,
            None => {
                let noise = self.noise(view, area, params.noise_row_step);
                let t = (params.noise_factor * noise).max(params.min_contrast * saturation as f64);
                self.contrast_tiles(view, area, t, ts, (grid.x0, grid.y0, grid.nx, grid.ny));
                (noise, t)
            }
        };
        let tiles = grid.nx * grid.ny;
        let active_tiles = self.active.iter().filter(|&&a| a != 0).count();
        let screen = Screen {
            noise,
            min_contrast: t,
            active_tiles,
            tiles,
            matched,
        };
        if active_tiles == 0 {
            return screen;
        }
        // (Matched-filter mode never collapses: one Otsu over many faint spots
        // and their background splits the noise, not the spots.)
        if !matched && active_tiles as f64 > params.max_active_fraction * tiles as f64 {
            out.push(area);
            return screen;
        }
        let first = out.len();
        let groups = self.group_tiles(area, &grid, params.margin, out);
        if matched {
            // Each work area keeps the candidates of its own tile group, and
            // areas are not merged: a spot's blob is reported by the area of
            // its candidate only, never a second time from a neighbour's margin.
            self.group_candidates(&grid, groups);
        } else {
            merge_touching(out, first);
        }
        screen
    }

    /// [`ScreenMode::MatchedFilter`]: runs the detector on `area`, keeps its
    /// candidates' boxes and marks the tiles they touch; the noise and the
    /// contrast floor. `None` in contrast mode (no detector).
    fn matched_tiles<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        area: Rect,
        saturation: u32,
        params: &PrescreenParams,
        grid: &TileGrid,
    ) -> Option<(f64, f64)> {
        let det = self
            .detector
            .as_mut()
            .filter(|_| params.mode == ScreenMode::MatchedFilter)?;
        let ts = grid.size;
        self.active.clear();
        self.active.resize(grid.nx * grid.ny, 0);
        let noise = match view.sub_view(area) {
            Ok(sub) => {
                det.detect(sub, saturation, None);
                det.stats().noise
            }
            Err(_) => 0.0,
        };
        for c in det.candidates() {
            let b = Rect::new(
                c.bbox.x + area.x,
                c.bbox.y + area.y,
                c.bbox.width,
                c.bbox.height,
            );
            self.candidates.push(b);
            self.cand_maxima
                .push(c.maxima.min(u32::MAX as usize) as u32);
            for ty in b.y / ts..=(b.bottom() - 1) / ts {
                for tx in b.x / ts..=(b.right() - 1) / ts {
                    self.active[(ty - grid.y0) * grid.nx + (tx - grid.x0)] = 1;
                }
            }
        }
        // Blobs and Otsu splits must stand 2σ clear of the background.
        Some((noise, 0.2 * params.noise_factor * noise))
    }

    /// Groups of 8-connected active tiles → pixel boxes grown by `margin`,
    /// clipped to `area`, pushed to `out`; `tile_group` records each tile's
    /// group. Returns the number of groups.
    fn group_tiles(
        &mut self,
        area: Rect,
        grid: &TileGrid,
        margin: usize,
        out: &mut Vec<Rect>,
    ) -> u32 {
        let (ts, tx0, ty0, ntx, nty) = (grid.size, grid.x0, grid.y0, grid.nx, grid.ny);
        self.tile_group.clear();
        self.tile_group.resize(ntx * nty, u32::MAX);
        let mut groups = 0u32;
        for start in 0..ntx * nty {
            if self.active[start] != 1 {
                continue;
            }
            self.active[start] = 2;
            self.stack.clear();
            self.stack.push(start as u32);
            self.tile_group[start] = groups;
            let (mut gx0, mut gy0, mut gx1, mut gy1) = (usize::MAX, usize::MAX, 0, 0);
            while let Some(i) = self.stack.pop() {
                let (tx, ty) = (i as usize % ntx, i as usize / ntx);
                gx0 = gx0.min(tx);
                gy0 = gy0.min(ty);
                gx1 = gx1.max(tx);
                gy1 = gy1.max(ty);
                for ny in ty.saturating_sub(1)..=(ty + 1).min(nty - 1) {
                    for nx in tx.saturating_sub(1)..=(tx + 1).min(ntx - 1) {
                        let j = ny * ntx + nx;
                        if self.active[j] == 1 {
                            self.active[j] = 2;
                            self.tile_group[j] = groups;
                            self.stack.push(j as u32);
                        }
                    }
                }
            }
            let m = margin as i64;
            let x0 = ((tx0 + gx0) * ts) as i64 - m;
            let y0 = ((ty0 + gy0) * ts) as i64 - m;
            let x1 = ((tx0 + gx1 + 1) * ts) as i64 - 1 + m;
            let y1 = ((ty0 + gy1 + 1) * ts) as i64 - 1 + m;
            // The group's tiles lie inside the area, so the box always meets it.
            let r = Rect::from_corners_clamped(x0, y0, x1, y1, usize::MAX >> 2, usize::MAX >> 2)
                .and_then(|r| r.intersect(&area))
                .unwrap_or(area);
            out.push(r);
            groups += 1;
        }
        groups
    }

    /// Matched-filter mode: sorts the candidates (and their maxima counts) by
    /// the tile group of their top-left corner into `grouped`, group `g` at
    /// `group_start[g]..group_start[g + 1]`.
    fn group_candidates(&mut self, grid: &TileGrid, groups: u32) {
        let (ts, tx0, ty0, ntx) = (grid.size, grid.x0, grid.y0, grid.nx);
        self.group_start.clear();
        self.group_start.resize(groups as usize + 1, 0);
        self.cand_group.clear();
        for c in &self.candidates {
            let g = self.tile_group[(c.y / ts - ty0) * ntx + (c.x / ts - tx0)];
            self.cand_group.push(g);
            self.group_start[g as usize + 1] += 1;
        }
        for g in 0..groups as usize {
            self.group_start[g + 1] += self.group_start[g];
        }
        self.grouped.clear();
        self.grouped.resize(self.candidates.len(), Rect::default());
        self.fill.clear();
        self.fill
            .extend_from_slice(&self.group_start[..groups as usize]);
        self.grouped_maxima.clear();
        self.grouped_maxima.resize(self.candidates.len(), 1);
        for ((c, &m), &g) in self
            .candidates
            .iter()
            .zip(&self.cand_maxima)
            .zip(&self.cand_group)
        {
            self.grouped[self.fill[g as usize]] = *c;
            self.grouped_maxima[self.fill[g as usize]] = m;
            self.fill[g as usize] += 1;
        }
    }
}

/// The tiles of a search area: side `size`, the first tile's index
/// `(x0, y0)` on the frame grid, `nx × ny` of them.
struct TileGrid {
    size: usize,
    x0: usize,
    y0: usize,
    nx: usize,
    ny: usize,
}

/// Merges the boxes of `out[first..]` that overlap or touch, so no pixel is
/// processed twice, and sorts them in reading order.
fn merge_touching(out: &mut Vec<Rect>, first: usize) {
    loop {
        let mut merged = false;
        'outer: for i in first..out.len() {
            for j in i + 1..out.len() {
                let (a, b) = (out[i], out[j]);
                let touch =
                    a.x <= b.right() && b.x <= a.right() && a.y <= b.bottom() && b.y <= a.bottom();
                if touch {
                    out[i] = a.union(&b);
                    out.swap_remove(j);
                    merged = true;
                    break 'outer;
                }
            }
        }
        if !merged {
            break;
        }
    }
    out[first..].sort_by_key(|r| (r.y, r.x));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;

    #[test]
    fn noise_estimate_of_gaussian_noise() {
        // Deterministic pseudo-normal noise of σ = 6 around 100.
        let mut s = 99u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let img = Image::from_fn(400, 200, |_, _| {
            let z = (-2.0 * next().ln()).sqrt() * (2.0 * std::f64::consts::PI * next()).cos();
            (100.0 + 6.0 * z).round() as u8
        });
        let mut p = Prescreen::new();
        let n = p.noise(&img.view(), img.view().rect(), 4);
        assert!((n - 6.0).abs() < 0.3, "noise {n}");
        // A smooth gradient alone reads at most the rounding floor: the continuous
        // median puts |d| = 0 on [0, ½], so a noise-free image reads ≈ 0.26–0.3.
        let grad = Image::from_fn(400, 50, |x, _| (x / 8) as u16);
        assert!(p.noise(&grad.view(), grad.view().rect(), 1) < 0.35);
    }

    #[test]
    fn tiles_find_spots_and_merge() {
        let mut img = Image::filled(300, 200, 10u8);
        // Two bright squares close together (one group) and one far away.
        for y in 40..50 {
            for x in 60..70 {
                img.set(x, y, 250);
                img.set(x + 40, y, 250);
            }
        }
        for y in 150..155 {
            for x in 250..255 {
                img.set(x, y, 250);
            }
        }
        let mut p = Prescreen::new();
        let mut out = Vec::new();
        let params = PrescreenParams {
            mode: ScreenMode::Contrast,
            tile: 16,
            margin: 8,
            ..PrescreenParams::default()
        };
        let s = p.run(&img.view(), img.view().rect(), 255, &params, &mut out);
        assert!(s.noise < 0.3, "{}", s.noise);
        assert_eq!(out.len(), 2, "{out:?}");
        // Tiles of 16: the squares cover tile columns 3–4 and 6, rows 2–3; the two
        // groups' boxes ±8 (40..88 and 88..120) touch and are merged.
        assert_eq!(out[0], Rect::new(40, 24, 80, 48));
        assert!(out[1].contains(250, 150) && out[1].contains(254, 154));
        // An ROI containing only the far spot sees the same work area.
        let mut out2 = Vec::new();
        p.run(
            &img.view(),
            Rect::new(200, 100, 100, 100),
            255,
            &params,
            &mut out2,
        );
        assert_eq!(out2, vec![out[1]]);
        // A flat frame has no work area.
        let flat = Image::filled(64, 64, 255u8);
        let mut out3 = Vec::new();
        p.run(&flat.view(), flat.view().rect(), 255, &params, &mut out3);
        assert!(out3.is_empty());
    }
}
