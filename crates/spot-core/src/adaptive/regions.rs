//! Per-spot region extraction: the spot set `S = {s_i}` and the top-left offsets
//! `P_b` (paper 1 §3.1, eqs. 20–21).
//!
//! The paper regroups "the spot regions found by the adaptive Canny" into
//! separate sub-images. We build them as follows:
//!
//! 1. 8-connected components of the opened Otsu mask are the spot **blobs**
//!    (components smaller than [`RegionParams::min_area`] pixels are dropped —
//!    noise, hot pixels that survived the opening);
//! 2. every blob **owns** the pixels within [`RegionParams::margin`] pixels of it
//!    (chessboard distance, grown breadth-first so that two neighbouring blobs
//!    split the space between them);
//! 3. each Canny edge pixel joins the blob that owns it (an edge contour of a
//!    spot surrounds its blob), extending the blob's bounding box; edge pixels
//!    owned by no blob (background clutter) are ignored;
//! 4. the sub-image of a spot is its bounding box padded by `margin` and
//!    clipped to the search bounds (the frame or the ROI); its top-left corner is
//!    `P_b`. A clipped sub-image is flagged (the spot gets `BORDER`).
//!
//! Building blobs from the mask rather than from the edge contours keeps two
//! close spots apart even when their Canny contours touch, and the ownership map
//! lets later stages drop edge points that belong to a neighbour.

use crate::adaptive::plane::Plane;
use crate::error::{Error, check};
use crate::geom::Rect;

/// Parameters of the region stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct RegionParams {
    /// Smallest blob kept, in foreground pixels of the opened mask. Not in the
    /// paper (its spots are ≥ 8 px across).
    pub min_area: usize,
    /// Padding around each blob, in pixels of the original frame: the blurred
    /// edge extends about 2σ beyond the Otsu contour, and after ×3 up-sampling
    /// the 7×7 Zernike window needs `ceil(3.5 / 3) = 2` more pixels. 4 covers
    /// edge blur σ ≤ 1 px.
    pub margin: usize,
    /// Largest blob side in pixels; larger blobs (a saturated half frame, a
    /// light leak) are skipped with a trace note instead of being up-sampled.
    pub max_size: usize,
    /// Most regions per search area; beyond it the largest blobs are kept.
    pub max_regions: usize,
}

impl Default for RegionParams {
    fn default() -> Self {
        RegionParams {
            min_area: 5,
            margin: 4,
            max_size: 400,
            max_regions: 4096,
        }
    }
}

impl RegionParams {
    /// The paper's stage as we read it (the same as the default).
    pub fn paper_exact() -> Self {
        RegionParams::default()
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("regions.min_area", self.min_area, 1, 1 << 20)?;
        check::int_in_range("regions.margin", self.margin, 2, 64)?;
        check::int_in_range("regions.max_size", self.max_size, 3, 1 << 14)?;
        check::int_in_range("regions.max_regions", self.max_regions, 1, 1 << 20)
    }
}

/// One spot region: an element `s_i` of the set `S` with its offset `P_b`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// Label of the blob in [`RegionExtractor::owner`] (1-based).
    pub label: u32,
    /// Bounding box of the blob and its edge contour, frame coordinates.
    pub bbox: Rect,
    /// The padded sub-image, frame coordinates; `(rect.x, rect.y)` is `P_b`.
    pub rect: Rect,
    /// Foreground pixels of the blob.
    pub area: usize,
    /// Canny edge pixels attached to the blob.
    pub edge_pixels: usize,
    /// Whether the padding was cut by the search bounds.
    pub clipped: bool,
}

/// Why a blob did not become a region.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Skipped {
    /// Larger than [`RegionParams::max_size`].
    TooLarge(Rect),
    /// Beyond [`RegionParams::max_regions`].
    TooMany(Rect),
}

#[derive(Clone, Copy, Debug, Default)]
struct Comp {
    area: usize,
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
    edges: usize,
    keep: bool,
}

/// Connected components and ownership, with buffers reused across calls.
#[derive(Clone, Debug, Default)]
pub struct RegionExtractor {
    labels: Plane<u32>,
    owner: Plane<u32>,
    queue: Vec<u32>,
    next: Vec<u32>,
    comps: Vec<Comp>,
    order: Vec<usize>,
    /// Blobs skipped in the last call.
    pub skipped: Vec<Skipped>,
}

impl RegionExtractor {
    /// An extractor with empty buffers.
    pub fn new() -> Self {
        RegionExtractor::default()
    }

    /// The ownership map of the last call, in the planes' local coordinates:
    /// the label of the blob owning each pixel, 0 for none.
    pub fn owner(&self) -> &Plane<u32> {
        &self.owner
    }

    /// Extracts the regions of one search area.
    ///
    /// `mask` (opened Otsu mask) and `edges` (Canny) are 0/1 planes of the same
    /// size whose pixel `(0, 0)` is frame pixel `origin`; `bounds` (frame
    /// coordinates) is where sub-images may extend. Regions are appended to
    /// `out` in raster order of their blobs.
    pub fn extract(
        &mut self,
        mask: &Plane<u8>,
        edges: &Plane<u8>,
        origin: (usize, usize),
        bounds: Rect,
        params: &RegionParams,
        out: &mut Vec<Region>,
    ) {
        let (w, h) = (mask.width, mask.height);
        self.labels.reset(w, h);
        self.owner.reset(w, h);
        self.comps.clear();
        self.skipped.clear();
        if w == 0 || h == 0 {
            return;
        }
        self.label_components(mask, params);
        self.apply_limits(origin, params);
        self.grow_ownership(w, h, params.margin);
        self.attach_edges(edges);
        self.push_regions(origin, bounds, params, out);
    }

    /// Rect of a component in frame coordinates.
    fn comp_rect(c: &Comp, origin: (usize, usize)) -> Rect {
        Rect::new(
            c.x0 + origin.0,
            c.y0 + origin.1,
            c.x1 - c.x0 + 1,
            c.y1 - c.y0 + 1,
        )
    }

    /// Step 1: the 8-connected components of the mask into `labels` and
    /// `comps`, those smaller than `min_area` marked as dropped.
    fn label_components(&mut self, mask: &Plane<u8>, params: &RegionParams) {
        let (w, h) = (mask.width, mask.height);
        for start in 0..w * h {
            if mask.data[start] == 0 || self.labels.data[start] != 0 {
                continue;
            }
            let label = self.comps.len() as u32 + 1;
            let mut c = Comp {
                x0: usize::MAX,
                y0: usize::MAX,
                ..Comp::default()
            };
            self.labels.data[start] = label;
            self.queue.clear();
            self.queue.push(start as u32);
            while let Some(i) = self.queue.pop() {
                let (x, y) = (i as usize % w, i as usize / w);
                c.area += 1;
                c.x0 = c.x0.min(x);
                c.y0 = c.y0.min(y);
                c.x1 = c.x1.max(x);
                c.y1 = c.y1.max(y);
                for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                    for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                        let j = ny * w + nx;
                        if mask.data[j] != 0 && self.labels.data[j] == 0 {
                            self.labels.data[j] = label;
                            self.queue.push(j as u32);
                        }
                    }
                }
            }
            c.keep = c.area >= params.min_area;
            self.comps.push(c);
        }
    }

    /// The size and count limits: components beyond them are dropped and
    /// recorded in `skipped`.
    fn apply_limits(&mut self, origin: (usize, usize), params: &RegionParams) {
        for c in self.comps.iter_mut() {
            if c.keep && (c.x1 - c.x0 + 1 > params.max_size || c.y1 - c.y0 + 1 > params.max_size) {
                c.keep = false;
                self.skipped
                    .push(Skipped::TooLarge(Self::comp_rect(c, origin)));
            }
        }
        let kept = self.comps.iter().filter(|c| c.keep).count();
        if kept > params.max_regions {
            self.order.clear();
            self.order
                .extend((0..self.comps.len()).filter(|&i| self.comps[i].keep));
            let comps = &self.comps;
            self.order
                .sort_by(|&a, &b| comps[b].area.cmp(&comps[a].area).then(a.cmp(&b)));
            for &i in &self.order[params.max_regions..] {
                let c = &mut self.comps[i];
                c.keep = false;
                self.skipped
                    .push(Skipped::TooMany(Self::comp_rect(c, origin)));
            }
        }
    }

    /// Step 2, ownership: every kept blob owns its pixels and, by a
    /// multi-source breadth-first growth, those within `margin` layers.
    fn grow_ownership(&mut self, w: usize, h: usize, margin: usize) {
        self.queue.clear();
        for i in 0..w * h {
            let l = self.labels.data[i];
            if l != 0 && self.comps[l as usize - 1].keep {
                self.owner.data[i] = l;
            }
        }
        // Only blob pixels with a non-blob 8-neighbour can grow.
        for y in 0..h {
            for x in 0..w {
                let l = self.owner.data[y * w + x];
                if l == 0 {
                    continue;
                }
                let mut edge = false;
                for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                    for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                        edge |= self.owner.data[ny * w + nx] != l;
                    }
                }
                if edge {
                    self.queue.push((y * w + x) as u32);
                }
            }
        }
        for _ in 0..margin {
            self.next.clear();
            for &i in &self.queue {
                let l = self.owner.data[i as usize];
                let (x, y) = (i as usize % w, i as usize / w);
                for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                    for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                        let j = ny * w + nx;
                        if self.owner.data[j] == 0 {
                            self.owner.data[j] = l;
                            self.next.push(j as u32);
                        }
                    }
                }
            }
            std::mem::swap(&mut self.queue, &mut self.next);
            if self.queue.is_empty() {
                break;
            }
        }
    }

    /// Step 3: edge pixels join their owner, extending its bounding box.
    fn attach_edges(&mut self, edges: &Plane<u8>) {
        let (w, h) = (self.owner.width, self.owner.height);
        for y in 0..h {
            let er = edges.row(y);
            let orow = self.owner.row(y);
            for x in 0..w {
                if er[x] != 0 && orow[x] != 0 {
                    let c = &mut self.comps[orow[x] as usize - 1];
                    c.edges += 1;
                    c.x0 = c.x0.min(x);
                    c.y0 = c.y0.min(y);
                    c.x1 = c.x1.max(x);
                    c.y1 = c.y1.max(y);
                }
            }
        }
    }

    /// Step 4: each kept blob's padded sub-image, clipped to `bounds`, into `out`.
    fn push_regions(
        &self,
        origin: (usize, usize),
        bounds: Rect,
        params: &RegionParams,
        out: &mut Vec<Region>,
    ) {
        let m = params.margin as i64;
        for (i, c) in self.comps.iter().enumerate() {
            if !c.keep {
                continue;
            }
            let bbox = Self::comp_rect(c, origin);
            let (bx0, by0) = (bbox.x as i64 - m, bbox.y as i64 - m);
            let (bx1, by1) = (bbox.right() as i64 - 1 + m, bbox.bottom() as i64 - 1 + m);
            let clipped = bx0 < bounds.x as i64
                || by0 < bounds.y as i64
                || bx1 >= bounds.right() as i64
                || by1 >= bounds.bottom() as i64;
            let x0 = bx0.max(bounds.x as i64);
            let y0 = by0.max(bounds.y as i64);
            let x1 = bx1.min(bounds.right() as i64 - 1);
            let y1 = by1.min(bounds.bottom() as i64 - 1);
            if x1 < x0 || y1 < y0 {
                continue;
            }
            out.push(Region {
                label: i as u32 + 1,
                bbox,
                rect: Rect::new(
                    x0 as usize,
                    y0 as usize,
                    (x1 - x0 + 1) as usize,
                    (y1 - y0 + 1) as usize,
                ),
                area: c.area,
                edge_pixels: c.edges,
                clipped,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(rows: &[&str], on: u8) -> Plane<u8> {
        let h = rows.len();
        let w = rows[0].len();
        let mut p = Plane::with_size(w, h);
        for (y, r) in rows.iter().enumerate() {
            for (x, c) in r.bytes().enumerate() {
                p.set(x, y, (c == on) as u8);
            }
        }
        p
    }

    #[test]
    fn two_blobs_with_contours_and_offsets() {
        let rows = [
            "..............",
            ".eeee.....eee.",
            ".e##e.....e#e.",
            ".e##e.....eee.",
            ".eeee.........",
            "..............",
            "...........e..",
        ];
        let mask = plane(&rows, b'#');
        let edges = plane(&rows, b'e');
        let mut ex = RegionExtractor::new();
        let mut out = Vec::new();
        let params = RegionParams {
            min_area: 1,
            margin: 2,
            ..RegionParams::default()
        };
        // The planes sit at frame pixel (100, 50) of a large frame.
        let bounds = Rect::new(0, 0, 1000, 1000);
        ex.extract(&mask, &edges, (100, 50), bounds, &params, &mut out);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].bbox, Rect::new(101, 51, 4, 4));
        assert_eq!(out[0].rect, Rect::new(99, 49, 8, 8));
        assert_eq!(out[0].area, 4);
        assert_eq!(out[0].edge_pixels, 12);
        assert_eq!(out[1].bbox, Rect::new(110, 51, 3, 3));
        assert_eq!(out[1].edge_pixels, 8);
        assert!(!out[0].clipped);
        // The stray edge pixel at the bottom is 3 px from the second blob: owned by none.
        assert_eq!(ex.owner().get(11, 6), 0);
        assert_eq!(ex.owner().get(12, 4), out[1].label);
    }

    #[test]
    fn clipping_at_bounds_and_min_area() {
        let rows = ["##....", "##....", "......", ".....#"];
        let mask = plane(&rows, b'#');
        let edges = Plane::with_size(6, 4);
        let mut ex = RegionExtractor::new();
        let mut out = Vec::new();
        let params = RegionParams {
            min_area: 2,
            margin: 2,
            ..RegionParams::default()
        };
        ex.extract(
            &mask,
            &edges,
            (0, 0),
            Rect::new(0, 0, 6, 4),
            &params,
            &mut out,
        );
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].rect, Rect::new(0, 0, 4, 4));
        assert!(out[0].clipped);
    }

    #[test]
    fn too_large_blobs_are_skipped() {
        let mask = {
            let mut p = Plane::with_size(20, 20);
            p.data.fill(1);
            p
        };
        let edges = Plane::with_size(20, 20);
        let mut ex = RegionExtractor::new();
        let mut out = Vec::new();
        let params = RegionParams {
            max_size: 10,
            ..RegionParams::default()
        };
        ex.extract(
            &mask,
            &edges,
            (0, 0),
            Rect::new(0, 0, 20, 20),
            &params,
            &mut out,
        );
        assert!(out.is_empty());
        assert_eq!(ex.skipped, vec![Skipped::TooLarge(Rect::new(0, 0, 20, 20))]);
    }
}
