//! Neighbourhood suppression with brightness-weighted merge (paper 2 eqs. 3–5).
//!
//! # What is printed, and why it is not the default
//!
//! Eqs. (3)–(5) walk the candidates in arrival (raster) order; a candidate within
//! the `(2r+1)²` neighbourhood (r = 2, 5×5) of an already confirmed point is merged
//! into it by `p_j ← (ω_old·p_j + ω_new·p_i)/(ω_old + ω_new)`, otherwise it becomes
//! a new point. The confirmed point moves as it absorbs candidates, so which later
//! candidates fall inside its 5×5 depends on the order, and a spot whose
//! candidate blob is wider than 5×5 (radius-6 spots, NOTES paper-2 item 5) leaves
//! candidates that no confirmed point reaches: duplicates. [`NmsMerge::PaperGreedy`]
//! reproduces this (ω_old is the confirmed point's own brightness, as printed).
//!
//! # The default: clusters
//!
//! [`NmsMerge::Cluster`] links two candidates when they lie within each other's
//! 5×5 neighbourhood (`|dx| ≤ r` and `|dy| ≤ r`) and takes the **transitive
//! closure**: every connected group of candidates is one spot, whatever its size,
//! and its position is eq. (5) applied to all members at once — the
//! brightness-weighted mean `Σωp / Σω`. A connected-components labelling depends
//! only on the *set* of candidates, so the result is independent of raster (or any)
//! order; an RTL implements it as streaming connected-component labelling with a
//! two-row label buffer and per-label accumulators (Σω, Σωx, Σωy, count, bbox).
//! The price: two spots whose candidate blobs come within `r` of each other merge —
//! paper 2 assumes sparse, non-touching spots ("无粘连"), and a cluster wider than
//! [`NmsParams::max_extent`] (an over-exposed region, not a compact spot) is dropped.
//!
//! Positions come out in the shared seed format: unsigned, 8 fraction bits
//! ([`SEED_FRAC_BITS`]), rounded half up — integer logic shared by the f64
//! reference and the fixed-point model.

use crate::error::{Error, check};
use crate::fpga::candidate::WindowHit;
use crate::geom::Rect;

/// Fraction bits of seed positions (NMS output, ROI placement input).
pub const SEED_FRAC_BITS: u32 = 8;

/// How candidates are merged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum NmsMerge {
    /// Transitive clusters, order independent (default).
    Cluster,
    /// Eqs. (3)–(5) in raster order as printed (order dependent, duplicates on
    /// spots wider than the neighbourhood).
    PaperGreedy,
}

/// Parameters of the NMS stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct NmsParams {
    /// Neighbourhood radius `r` of eq. (3), pixels (paper: 2, a 5×5 neighbourhood).
    pub radius: u32,
    /// Merge rule.
    pub merge: NmsMerge,
    /// Clusters whose candidate bounding box is wider or taller than this (pixels)
    /// are dropped as not compact (saturated regions). `None` keeps everything.
    pub max_extent: Option<u32>,
    /// Capacity of the candidate FIFO. A frame with more candidates yields no
    /// survivors (and a trace note) rather than an unbounded list.
    pub max_candidates: usize,
    /// Clusters whose brightness-weighted positions lie within this many pixels
    /// of each other on both axes are merged (transitively) into one spot: the
    /// candidate blob of a faint spot fragments in noise, and two seeds closer
    /// than the ROI half-width cannot be two separately fitted spots anyway.
    /// `None` (paper) keeps every cluster.
    pub merge_distance: Option<u32>,
}

impl Default for NmsParams {
    fn default() -> Self {
        NmsParams {
            radius: 2,
            merge: NmsMerge::Cluster,
            max_extent: Some(32),
            max_candidates: 1 << 18,
            merge_distance: Some(3),
        }
    }
}

impl NmsParams {
    /// Eqs. (3)–(5) as printed.
    pub fn paper_exact() -> Self {
        NmsParams {
            radius: 2,
            merge: NmsMerge::PaperGreedy,
            max_extent: None,
            max_candidates: 1 << 18,
            merge_distance: None,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("nms.radius", self.radius as usize, 1, 16)?;
        check::int_in_range("nms.max_candidates", self.max_candidates, 1, 1 << 26)?;
        if let Some(e) = self.max_extent {
            check::int_in_range("nms.max_extent", e as usize, 1, 1 << 16)?;
        }
        if let Some(d) = self.merge_distance {
            check::int_in_range("nms.merge_distance", d as usize, 1, 64)?;
        }
        Ok(())
    }
}

/// One spot after suppression.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Survivor {
    /// Column, unsigned with [`SEED_FRAC_BITS`] fraction bits.
    pub x_q: i64,
    /// Row, same format.
    pub y_q: i64,
    /// Σω of the merged candidates (PaperGreedy: the confirmed point's own ω).
    pub weight: u64,
    /// Σω·x of the merged candidates (PaperGreedy: ω·x of the current point).
    pub wx: u64,
    /// Σω·y.
    pub wy: u64,
    /// How many candidates were merged.
    pub members: u32,
    /// Bounding box of the merged candidate centres.
    pub bbox: Rect,
}

impl Survivor {
    /// The position in pixels.
    pub fn position(&self) -> crate::geom::Point {
        let s = (1u64 << SEED_FRAC_BITS) as f64;
        crate::geom::Point::new(self.x_q as f64 / s, self.y_q as f64 / s)
    }
}

/// Reusable buffers of [`suppress`].
#[derive(Clone, Debug, Default)]
pub struct NmsScratch {
    sorted: Vec<WindowHit>,
    parent: Vec<u32>,
    acc: Vec<Acc>,
    acc_spare: Vec<Acc>,
    roots: Vec<usize>,
}

#[derive(Clone, Copy, Debug, Default)]
struct Acc {
    w: u64,
    wx: u64,
    wy: u64,
    n: u32,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Rounded `num · 2^8 / den` (round half up), the seed division.
#[inline]
pub fn seed_div(num: u64, den: u64) -> i64 {
    let n = u128::from(num) << SEED_FRAC_BITS;
    let d = u128::from(den.max(1));
    ((n + d / 2) / d) as i64
}

/// Runs the NMS on `cands` and writes the survivors to `out`, sorted by
/// (row, column). Returns `false` when the candidate FIFO overflowed (then `out`
/// is empty).
pub fn suppress(
    cands: &[WindowHit],
    params: &NmsParams,
    scratch: &mut NmsScratch,
    out: &mut Vec<Survivor>,
) -> bool {
    out.clear();
    if cands.len() > params.max_candidates {
        return false;
    }
    match params.merge {
        NmsMerge::Cluster => cluster(cands, params, scratch, out),
        NmsMerge::PaperGreedy => greedy(cands, params, out),
    }
    out.sort_by_key(|s| (s.y_q, s.x_q, s.weight));
    true
}

fn cluster(
    cands: &[WindowHit],
    params: &NmsParams,
    scratch: &mut NmsScratch,
    out: &mut Vec<Survivor>,
) {
    let r = params.radius;
    let s = &mut scratch.sorted;
    s.clear();
    s.extend_from_slice(cands);
    s.sort_by_key(|c| (c.y, c.x));
    s.dedup_by_key(|c| (c.y, c.x));
    let n = s.len();
    scratch.parent.clear();
    scratch.parent.extend(0..n as u32);
    for i in 0..n {
        let c = s[i];
        // Link to every earlier candidate within the neighbourhood: rows y−r ..= y.
        let y_lo = c.y.saturating_sub(r);
        let start = s[..i].partition_point(|o| o.y < y_lo);
        for j in start..i {
            let o = s[j];
            if o.x.abs_diff(c.x) <= r {
                let (a, b) = (
                    find(&mut scratch.parent, i as u32),
                    find(&mut scratch.parent, j as u32),
                );
                if a != b {
                    // The lower index becomes the root: deterministic labels.
                    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                    scratch.parent[hi as usize] = lo;
                }
            }
        }
    }
    scratch.acc.clear();
    scratch.acc.resize(n, Acc::default());
    for i in 0..n {
        let root = find(&mut scratch.parent, i as u32) as usize;
        let c = s[i];
        let a = &mut scratch.acc[root];
        let w = u64::from(c.weight.max(1));
        if a.n == 0 {
            (a.x0, a.y0, a.x1, a.y1) = (c.x, c.y, c.x, c.y);
        }
        a.w += w;
        a.wx += w * u64::from(c.x);
        a.wy += w * u64::from(c.y);
        a.n += 1;
        a.x0 = a.x0.min(c.x);
        a.x1 = a.x1.max(c.x);
        a.y0 = a.y0.min(c.y);
        a.y1 = a.y1.max(c.y);
    }
    // Second level: merge clusters whose positions are within merge_distance.
    // Roots in candidate order are sorted by row, so the scan stops early.
    if let Some(d) = params.merge_distance {
        let lim = u128::from(d) << SEED_FRAC_BITS;
        let mut roots = std::mem::take(&mut scratch.roots);
        roots.clear();
        roots.extend((0..n).filter(|&i| scratch.acc[i].n > 0));
        let pos = |a: &Acc| (seed_div(a.wx, a.w) as u128, seed_div(a.wy, a.w) as u128);
        for (k, &i) in roots.iter().enumerate() {
            for &j in &roots[k + 1..] {
                let (pi, pj) = (pos(&scratch.acc[i]), pos(&scratch.acc[j]));
                // Roots come in raster order of their first candidate: once a
                // cluster starts more than d rows below this one ends, none of the
                // rest can be within d.
                if scratch.acc[j].y0.saturating_sub(scratch.acc[i].y1) > d {
                    break;
                }
                if pi.0.abs_diff(pj.0) <= lim && pi.1.abs_diff(pj.1) <= lim {
                    let (a, b) = (
                        find(&mut scratch.parent, i as u32),
                        find(&mut scratch.parent, j as u32),
                    );
                    if a != b {
                        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                        scratch.parent[hi as usize] = lo;
                    }
                }
            }
        }
        // Re-accumulate over the merged roots (positions of the unmerged clusters
        // are compared, never the merged ones: the result is order independent).
        std::mem::swap(&mut scratch.acc, &mut scratch.acc_spare);
        scratch.acc.clear();
        scratch.acc.resize(n, Acc::default());
        let old = &scratch.acc_spare;
        for &i in &roots {
            let root = find(&mut scratch.parent, i as u32) as usize;
            let (o, a) = (old[i], &mut scratch.acc[root]);
            if a.n == 0 {
                (a.x0, a.y0, a.x1, a.y1) = (o.x0, o.y0, o.x1, o.y1);
            }
            a.w += o.w;
            a.wx += o.wx;
            a.wy += o.wy;
            a.n += o.n;
            a.x0 = a.x0.min(o.x0);
            a.x1 = a.x1.max(o.x1);
            a.y0 = a.y0.min(o.y0);
            a.y1 = a.y1.max(o.y1);
        }
        scratch.roots = roots;
    }
    for a in scratch.acc.iter().filter(|a| a.n > 0) {
        let bbox = Rect::new(
            a.x0 as usize,
            a.y0 as usize,
            (a.x1 - a.x0 + 1) as usize,
            (a.y1 - a.y0 + 1) as usize,
        );
        if let Some(e) = params.max_extent
            && (bbox.width > e as usize || bbox.height > e as usize)
        {
            continue;
        }
        out.push(Survivor {
            x_q: seed_div(a.wx, a.w),
            y_q: seed_div(a.wy, a.w),
            weight: a.w,
            wx: a.wx,
            wy: a.wy,
            members: a.n,
            bbox,
        });
    }
}

fn greedy(cands: &[WindowHit], params: &NmsParams, out: &mut Vec<Survivor>) {
    let one = 1i64 << SEED_FRAC_BITS;
    let reach = i64::from(params.radius) * one;
    for c in cands {
        let (cx, cy) = (i64::from(c.x) * one, i64::from(c.y) * one);
        let w_new = u64::from(c.weight.max(1));
        match out
            .iter_mut()
            .find(|p| (p.x_q - cx).abs() <= reach && (p.y_q - cy).abs() <= reach)
        {
            Some(p) => {
                // Eq. (5) with ω_old the confirmed point's own brightness.
                let w_old = p.weight;
                let den = u128::from(w_old + w_new);
                let mix = |old: i64, new: i64| {
                    let num = u128::from(w_old) * old as u128 + u128::from(w_new) * new as u128;
                    ((num + den / 2) / den) as i64
                };
                p.x_q = mix(p.x_q, cx);
                p.y_q = mix(p.y_q, cy);
                p.wx = ((u128::from(w_old) * p.x_q as u128) >> SEED_FRAC_BITS) as u64;
                p.wy = ((u128::from(w_old) * p.y_q as u128) >> SEED_FRAC_BITS) as u64;
                p.members += 1;
                p.bbox = p.bbox.union(&Rect::new(c.x as usize, c.y as usize, 1, 1));
            }
            None => out.push(Survivor {
                x_q: cx,
                y_q: cy,
                weight: w_new,
                wx: w_new * u64::from(c.x),
                wy: w_new * u64::from(c.y),
                members: 1,
                bbox: Rect::new(c.x as usize, c.y as usize, 1, 1),
            }),
        }
    }
    if let Some(e) = params.max_extent {
        out.retain(|s| s.bbox.width <= e as usize && s.bbox.height <= e as usize);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blob(cx: u32, cy: u32, half: u32, peak: u32) -> Vec<WindowHit> {
        let mut v = Vec::new();
        for y in cy - half..=cy + half {
            for x in cx - half..=cx + half {
                let d = x.abs_diff(cx) + y.abs_diff(cy);
                v.push(WindowHit {
                    x,
                    y,
                    weight: peak - 10 * d,
                });
            }
        }
        v
    }

    /// Components by brute force (O(n²) flood fill), for checking the union-find.
    fn brute(c: &[WindowHit], r: u32) -> Vec<Vec<usize>> {
        let mut label = vec![usize::MAX; c.len()];
        let mut groups = Vec::new();
        for s in 0..c.len() {
            if label[s] != usize::MAX {
                continue;
            }
            let g = groups.len();
            let mut stack = vec![s];
            label[s] = g;
            let mut members = vec![];
            while let Some(i) = stack.pop() {
                members.push(i);
                for j in 0..c.len() {
                    if label[j] == usize::MAX
                        && c[i].x.abs_diff(c[j].x) <= r
                        && c[i].y.abs_diff(c[j].y) <= r
                    {
                        label[j] = g;
                        stack.push(j);
                    }
                }
            }
            groups.push(members);
        }
        groups
    }

    fn shuffle<T>(v: &mut [T], seed: u64) {
        let mut s = seed | 1;
        for i in (1..v.len()).rev() {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            v.swap(i, (s % (i as u64 + 1)) as usize);
        }
    }

    #[test]
    fn cluster_is_eq5_over_all_members_and_order_independent() {
        let mut c = blob(20, 20, 1, 200);
        c.extend(blob(60, 30, 4, 250)); // a 9×9 blob: wider than 5×5
        c.push(WindowHit {
            x: 100,
            y: 5,
            weight: 50,
        });
        let p = NmsParams::default();
        let mut reference = Vec::new();
        assert!(suppress(&c, &p, &mut NmsScratch::default(), &mut reference));
        assert_eq!(reference.len(), 3, "one survivor per blob, no duplicates");
        // Eq. (5) over all members: a symmetric blob sits on its centre exactly.
        let big = reference.iter().find(|s| s.members == 81).unwrap();
        assert_eq!((big.x_q, big.y_q), (60 << 8, 30 << 8));
        for seed in 1..20 {
            let mut shuffled = c.clone();
            shuffle(&mut shuffled, seed);
            let mut out = Vec::new();
            suppress(&shuffled, &p, &mut NmsScratch::default(), &mut out);
            assert_eq!(out, reference, "order {seed}");
        }
    }

    #[test]
    fn union_find_matches_brute_force_components() {
        let mut s = 7u64;
        for trial in 0..30 {
            let mut c = Vec::new();
            for _ in 0..60 {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                c.push(WindowHit {
                    x: (s % 40) as u32,
                    y: ((s >> 20) % 30) as u32,
                    weight: 1 + (s >> 40) as u32 % 255,
                });
            }
            c.sort_by_key(|k| (k.y, k.x));
            c.dedup_by_key(|k| (k.y, k.x));
            let p = NmsParams {
                max_extent: None,
                merge_distance: None,
                ..NmsParams::default()
            };
            let mut out = Vec::new();
            suppress(&c, &p, &mut NmsScratch::default(), &mut out);
            let groups = brute(&c, 2);
            assert_eq!(out.len(), groups.len(), "trial {trial}");
            let mut expect: Vec<(i64, i64)> = groups
                .iter()
                .map(|g| {
                    let w: u64 = g.iter().map(|&i| c[i].weight as u64).sum();
                    let wx: u64 = g.iter().map(|&i| c[i].weight as u64 * c[i].x as u64).sum();
                    let wy: u64 = g.iter().map(|&i| c[i].weight as u64 * c[i].y as u64).sum();
                    (seed_div(wy, w), seed_div(wx, w))
                })
                .collect();
            expect.sort();
            let mut got: Vec<(i64, i64)> = out.iter().map(|s| (s.y_q, s.x_q)).collect();
            got.sort();
            assert_eq!(got, expect);
        }
    }

    #[test]
    fn paper_greedy_duplicates_wide_spots_and_depends_on_order() {
        let c = blob(60, 30, 4, 250);
        let p = NmsParams::paper_exact();
        let mut raster = Vec::new();
        suppress(&c, &p, &mut NmsScratch::default(), &mut raster);
        assert!(
            raster.len() > 1,
            "a 9×9 candidate blob is split into {} points",
            raster.len()
        );
        let mut reversed = c.clone();
        reversed.reverse();
        let mut rev = Vec::new();
        suppress(&reversed, &p, &mut NmsScratch::default(), &mut rev);
        assert_ne!(
            rev, raster,
            "the printed merge depends on the processing order"
        );
        // A 3×3 blob fits the 5×5 neighbourhood: one point, as the paper intends.
        let mut small = Vec::new();
        suppress(
            &blob(20, 20, 1, 200),
            &p,
            &mut NmsScratch::default(),
            &mut small,
        );
        assert_eq!(small.len(), 1);
    }

    #[test]
    fn overflow_and_extent_limits() {
        let c = blob(50, 50, 20, 1000);
        let mut out = Vec::new();
        let p = NmsParams::default();
        assert!(suppress(&c, &p, &mut NmsScratch::default(), &mut out));
        assert!(out.is_empty(), "a 41×41 cluster is not a compact spot");
        let tiny = NmsParams {
            max_candidates: 10,
            ..NmsParams::default()
        };
        assert!(!suppress(&c, &tiny, &mut NmsScratch::default(), &mut out));
        assert!(out.is_empty());
        assert!(suppress(&[], &p, &mut NmsScratch::default(), &mut out) && out.is_empty());
    }
}
