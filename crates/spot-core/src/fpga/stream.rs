//! The pixel stream (paper 2 §2.1, Fig. 3): unpacking into N-lane groups, the
//! two-line buffer, N 3×3 windows per clock and the window-centre coordinates of
//! eq. (2).
//!
//! # Timing convention (what eq. 2 leaves open)
//!
//! The camera delivers row `M` as `G = ceil(W / N)` groups of `N` lanes, one group
//! per clock; lane `Δi` of group `g` is column `x = N·g + Δi`. When the width is not
//! a multiple of `N` the last group carries `W − N·(G − 1)` valid lanes and the rest
//! are marked invalid (the RTL sees a lane-valid mask; invalid lanes never enter a
//! window).
//!
//! The two-line buffer holds rows `M − 2` and `M − 1` while row `M` arrives, so the
//! windows evaluated while row `M` streams are **centred on row `M − 1`**. A window
//! centred on column `x` also needs column `x + 1`, which for the last lane of a
//! group arrives with the next group, so the N windows of group `g` are evaluated
//! on the clock that delivers group `g + 1` (the windows of the last group of a row
//! on one extra flush clock, inside line blanking). Eq. (2) therefore reads, in
//! our model,
//!
//! ```text
//! X = N·g + Δi,   Y = M − 1      (g = the group whose windows are evaluated,
//!                                  M = the row currently arriving)
//! ```
//!
//! **Frame edges.** A window is only evaluated when all nine pixels exist: centre
//! columns `1 ..= W − 2`, centre rows `1 ..= H − 2`. The detector never reports a
//! candidate on the outermost pixel ring (no padding is invented; a spot centred
//! there could not be fitted in a 6×6 ROI anyway).
//!
//! # Two implementations, one answer
//!
//! [`clocked_candidates`] is the cycle-by-cycle model: it pushes every group
//! through the line buffer and evaluates every window, exactly what the RTL does,
//! and reports the clocks it took. [`scan_candidates`] is the software fast path:
//! it computes the same window counts with whole-row passes the compiler turns
//! into packed instructions (hot flags, horizontal 3-sums, vertical sums), skips
//! every centre row whose three rows are not all hot and every 64-pixel block
//! whose largest count is below the test, and touches single pixels only where
//! a candidate is. Both return the same candidates in the same (raster) order;
//! the tests hold them equal on random and adversarial frames.

use crate::error::{Error, check};
use crate::fpga::candidate::{CandidateTest, WindowHit};
use crate::fpga::scale::StreamScale;
use crate::image::{ImageView, Pixel, SignalDepth, check_saturation};

/// Parameters of the stream stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct StreamParams {
    /// Pixels per clock N (paper §2.1: 8). 1..=64.
    pub lanes: usize,
    /// Significant bits of the input samples; `None` = the frame's
    /// [`SignalDepth::input_bits`] (declared by the file, else inferred from
    /// the data: 12 for a 12-bit camera delivering unshifted `u16`, 16 when it
    /// shifts its samples left by 4; follows `saturation` when that is set).
    pub input_bits: Option<u32>,
    /// Stream pixel width B (1..=16); `None` = the input bits. Input is shifted to
    /// it (right: LSBs dropped; left: zeros appended).
    pub stream_bits: Option<u32>,
    /// Saturation level in input grey values, 1..=65535 (clamped to an 8-bit
    /// frame's 255); `None` = the frame's own level ([`SignalDepth`]), at most
    /// `2^input_bits − 1`.
    pub saturation: Option<u32>,
}

impl Default for StreamParams {
    fn default() -> Self {
        StreamParams {
            lanes: 8,
            input_bits: None,
            stream_bits: None,
            saturation: None,
        }
    }
}

impl StreamParams {
    /// The paper's stream: 8 pixels per clock of the camera's own width (8-bit
    /// in the paper's experiments).
    pub fn paper_exact() -> Self {
        StreamParams::default()
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("stream.lanes", self.lanes, 1, 64)?;
        if let Some(b) = self.input_bits {
            check::int_in_range("stream.input_bits", b as usize, 1, 16)?;
        }
        if let Some(b) = self.stream_bits {
            check::int_in_range("stream.stream_bits", b as usize, 1, 16)?;
        }
        check_saturation("stream.saturation", self.saturation)
    }

    /// The scale for input stored in `storage_bits`-bit pixels of the storage
    /// type's full range (no depth declared or inferred).
    pub fn scale(&self, storage_bits: u32) -> Result<StreamScale, Error> {
        self.scale_for(&SignalDepth::storage(storage_bits))
    }

    /// The scale for a frame of signal depth `depth` (the frame's
    /// [`crate::image::FrameView::depth_with`] this stage's `saturation`):
    /// `input_bits` or the depth's input width, never wider than the storage.
    /// With `stream_bits` unset a stream value is the input grey value.
    pub fn scale_for(&self, depth: &SignalDepth) -> Result<StreamScale, Error> {
        let input = self
            .input_bits
            .unwrap_or(depth.input_bits())
            .min(depth.storage_bits);
        StreamScale::new(input, self.stream_bits.unwrap_or(input))
    }

    /// The saturation level in stream units: the depth's level (which holds
    /// this stage's `saturation` when set), clamped to the input range.
    pub fn stream_saturation(&self, scale: StreamScale, depth: &SignalDepth) -> u32 {
        scale.to_stream(depth.saturation)
    }
}

/// The geometry of the stream: `W × H` pixels in groups of `lanes`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StreamGeometry {
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in rows.
    pub height: usize,
    /// Pixels per clock (paper: 8).
    pub lanes: usize,
}

impl StreamGeometry {
    /// Groups (clocks) per row, `ceil(W / lanes)`.
    pub fn groups_per_row(&self) -> usize {
        self.width.div_ceil(self.lanes.max(1))
    }

    /// Clocks to stream the frame's pixels, `H · ceil(W / lanes)`, without blanking.
    pub fn pixel_clocks(&self) -> u64 {
        self.height as u64 * self.groups_per_row() as u64
    }

    /// Valid lanes of group `g` (the last group of a row may be partial).
    pub fn valid_lanes(&self, g: usize) -> usize {
        let start = g * self.lanes;
        self.width.saturating_sub(start).min(self.lanes)
    }
}

/// One clock of the input stream: the lanes of group `group` of row `row`.
#[derive(Clone, Copy, Debug)]
pub struct GroupBeat<'a> {
    /// Row `M` being delivered.
    pub row: usize,
    /// Group index `g` within the row.
    pub group: usize,
    /// Stream values of the valid lanes (`len() <= lanes`; the rest are invalid).
    pub lanes: &'a [u32],
}

/// Statistics of one pass of the clocked model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StreamStats {
    /// Clocks that carried pixels.
    pub pixel_clocks: u64,
    /// Flush clocks (one per row, spent in line blanking).
    pub flush_clocks: u64,
    /// 3×3 windows evaluated (all lanes of all window slots, valid or not).
    pub windows_evaluated: u64,
}

/// The clocked detector: streams the frame group by group through a two-line
/// buffer and evaluates `lanes` windows per clock, reporting candidates in the
/// order the RTL emits them (centre row, then group, then lane = raster order).
///
/// `on_beat` sees every input clock (used by [`crate::fpga::vectors`] to record
/// the stream). Returns the clock statistics.
pub fn clocked_candidates<P: Pixel>(
    view: &ImageView<'_, P>,
    scale: StreamScale,
    lanes: usize,
    test: &CandidateTest,
    out: &mut Vec<WindowHit>,
    mut on_beat: Option<&mut dyn FnMut(&GroupBeat<'_>)>,
) -> StreamStats {
    out.clear();
    let geom = StreamGeometry {
        width: view.width(),
        height: view.height(),
        lanes: lanes.max(1),
    };
    let w = geom.width;
    let groups = geom.groups_per_row();
    let mut stats = StreamStats::default();
    // The two line-buffer FIFOs (rows M−2, M−1) and the row being written (M),
    // each with the hot flag `pix ≥ T(x, M)` computed as the pixel enters.
    let mut older = vec![0u32; w];
    let mut newer = vec![0u32; w];
    let mut current = vec![0u32; w];
    let mut hot = [vec![false; w], vec![false; w], vec![false; w]];
    let mut thr = Vec::with_capacity(w);
    let mut beat_buf = vec![0u32; geom.lanes];
    for m in 0..geom.height {
        let row = view.row(m);
        test.fill_row(m, w, &mut thr);
        for g in 0..=groups {
            if g < groups {
                // A pixel clock: unpack the group into lanes and write the line buffer.
                let n = geom.valid_lanes(g);
                let x0 = g * geom.lanes;
                for (l, slot) in beat_buf.iter_mut().take(n).enumerate() {
                    *slot = scale.to_stream(row[x0 + l].to_u32());
                }
                current[x0..x0 + n].copy_from_slice(&beat_buf[..n]);
                for l in 0..n {
                    hot[2][x0 + l] = beat_buf[l] >= thr[x0 + l];
                }
                stats.pixel_clocks += 1;
                if let Some(f) = on_beat.as_deref_mut() {
                    f(&GroupBeat {
                        row: m,
                        group: g,
                        lanes: &beat_buf[..n],
                    });
                }
            } else {
                stats.flush_clocks += 1;
            }
            // Windows of group g − 1, centred on row m − 1.
            if g == 0 || m < 2 {
                continue;
            }
            let wg = g - 1;
            stats.windows_evaluated += geom.lanes as u64;
            let y = m - 1;
            for l in 0..geom.lanes {
                let x = wg * geom.lanes + l;
                if x == 0 || x + 1 >= w {
                    continue;
                }
                let mut count = 0u32;
                for r in &hot {
                    for v in &r[x - 1..=x + 1] {
                        count += u32::from(*v);
                    }
                }
                let peak = || {
                    let c = newer[x];
                    [&older, &newer, &current]
                        .iter()
                        .all(|r| r[x - 1..=x + 1].iter().all(|&v| v <= c))
                };
                if test.passes(count, peak) {
                    out.push(WindowHit {
                        x: x as u32,
                        y: y as u32,
                        weight: newer[x],
                    });
                }
            }
        }
        // Row m moves into the line buffer.
        std::mem::swap(&mut older, &mut newer);
        std::mem::swap(&mut newer, &mut current);
        hot.rotate_left(1);
    }
    let _ = older;
    stats
}

/// Reusable scratch of [`scan_candidates`]: the rolling horizontal 3-sums of the
/// last three rows and the window counts of the centre row.
#[derive(Clone, Debug, Default)]
pub struct ScanScratch {
    sums: [Vec<u8>; 3],
    count: Vec<u8>,
    top: [u8; 3],
    thr: Vec<u32>,
    thr_in: Vec<u32>,
}

/// [`horizontal_sums`] with a threshold per pixel (input units; `u32::MAX`
/// where no input value reaches the stream threshold).
fn horizontal_sums_map<P: Pixel>(row: &[P], t: &[u32], sum: &mut [u8]) -> u8 {
    let w = row.len();
    sum[0] = 0;
    sum[w - 1] = 0;
    let mut top = 0u8;
    let mut prev = u8::from(row[0].to_u32() >= t[0]);
    let mut cur = u8::from(row[1].to_u32() >= t[1]);
    for x in 1..w - 1 {
        let next = u8::from(row[x + 1].to_u32() >= t[x + 1]);
        let s = prev.wrapping_add(cur).wrapping_add(next);
        sum[x] = s;
        top = top.max(s);
        prev = cur;
        cur = next;
    }
    top
}

/// `sum[x] = [I(x−1) ≥ T] + [I(x) ≥ T] + [I(x+1) ≥ T]` for the interior (0 at both
/// ends); returns the largest sum. One pass of compares over the row slice that
/// the compiler vectorises — and the cheapest rejection: a window needs at least
/// `min_count − 6` hot pixels in each of its rows, so a row whose largest sum is
/// lower excludes the three windows rows around it (no exclusion when
/// `min_count ≤ 6`: a window can then have a cold row).
#[inline]
fn horizontal_sums<P: Pixel>(row: &[P], t: P, sum: &mut [u8]) -> u8 {
    let w = row.len();
    sum[0] = 0;
    sum[w - 1] = 0;
    let mut top = 0u8;
    for ((s, a), (b, c)) in sum[1..w - 1]
        .iter_mut()
        .zip(&row[..w - 2])
        .zip(row[1..w - 1].iter().zip(&row[2..]))
    {
        // Sums of three flags never overflow; wrapping adds keep the loop free of
        // overflow checks (which would stop vectorisation in checked builds).
        *s = u8::from(*a >= t)
            .wrapping_add(u8::from(*b >= t))
            .wrapping_add(u8::from(*c >= t));
        top = top.max(*s);
    }
    top
}

/// Blocks of the vertical sum scanned at once (one max per block decides
/// whether the block holds a candidate).
const BLOCK: usize = 64;

/// The fast candidate scan: the same candidates as [`clocked_candidates`], in the
/// same (raster) order, computed with row-slice passes the compiler vectorises:
/// per row the hot flags `I ≥ T` (rows with none stop there), their horizontal
/// 3-sums, and for each centre row the vertical sum of three rows' 3-sums — the
/// count of hot pixels in every 3×3 window — tested block by block with one max
/// before the exact per-pixel pass.
pub fn scan_candidates<P: Pixel>(
    view: &ImageView<'_, P>,
    scale: StreamScale,
    test: &CandidateTest,
    scratch: &mut ScanScratch,
    out: &mut Vec<WindowHit>,
) {
    out.clear();
    let (w, h) = (view.width(), view.height());
    if w < 3 || h < 3 {
        return;
    }
    // A flat threshold compares with one input value; a map with one per pixel.
    let flat = match test.flat_threshold() {
        Some(t) => match scale.input_threshold(t) {
            Some(t_in) if t_in <= P::MAX_VALUE => Some(P::from_u32_saturating(t_in)),
            _ => return,
        },
        None => None,
    };
    let min = test.least_count();
    for s in scratch.sums.iter_mut() {
        s.clear();
        s.resize(w, 0);
    }
    scratch.top = [0; 3];
    scratch.count.clear();
    scratch.count.resize(w, 0);
    for y in 0..h {
        let slot = y % 3;
        scratch.top[slot] = match flat {
            Some(t) => horizontal_sums(view.row(y), t, &mut scratch.sums[slot]),
            None => {
                test.fill_row(y, w, &mut scratch.thr);
                scratch.thr_in.clear();
                scratch.thr_in.extend(
                    scratch
                        .thr
                        .iter()
                        .map(|&t| scale.input_threshold(t).unwrap_or(u32::MAX)),
                );
                horizontal_sums_map(view.row(y), &scratch.thr_in, &mut scratch.sums[slot])
            }
        };
        let need = min.saturating_sub(6);
        if y < 2 || scratch.top.iter().any(|&m| m < need) {
            continue;
        }
        // Centre row y − 1: rows (y − 2, y − 1, y) are slots ((y+1)%3, (y+2)%3, y%3).
        let yc = y - 1;
        let (a, b, c) = (
            &scratch.sums[(y + 1) % 3],
            &scratch.sums[(y + 2) % 3],
            &scratch.sums[slot],
        );
        let centre = view.row(yc);
        // The count of hot pixels of every window centred on row yc, one block at a
        // time, with the block's largest count (a packed max) deciding whether
        // any pixel of it needs looking at.
        let blocks = scratch
            .count
            .chunks_mut(BLOCK)
            .zip(a.chunks(BLOCK))
            .zip(b.chunks(BLOCK).zip(c.chunks(BLOCK)));
        for (bi, ((blk, pa), (pb, pc))) in blocks.enumerate() {
            let mut top = 0u8;
            for ((o, p), (q, r)) in blk.iter_mut().zip(pa).zip(pb.iter().zip(pc)) {
                *o = p.wrapping_add(*q).wrapping_add(*r);
                top = top.max(*o);
            }
            if top < min {
                continue;
            }
            for (k, &cnt) in blk.iter().enumerate() {
                let x = bi * BLOCK + k;
                // Whether the centre is the largest of the nine, in stream
                // units (a shift can make two input values equal), asked
                // only of the rare windows the count alone does not decide.
                let peak = || {
                    let c = scale.to_stream(centre[x].to_u32());
                    (yc - 1..=yc + 1).all(|r| {
                        view.row(r)[x - 1..=x + 1]
                            .iter()
                            .all(|v| scale.to_stream(v.to_u32()) <= c)
                    })
                };
                if cnt >= min && test.passes(u32::from(cnt), peak) {
                    out.push(WindowHit {
                        x: x as u32,
                        y: yc as u32,
                        weight: scale.to_stream(centre[x].to_u32()),
                    });
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::image::Image;
    use proptest::prelude::*;

    fn test9(t: u32) -> CandidateTest {
        CandidateTest::flat(t, 9)
    }

    #[test]
    fn geometry_partial_last_group() {
        let g = StreamGeometry {
            width: 21,
            height: 3,
            lanes: 8,
        };
        assert_eq!(g.groups_per_row(), 3);
        assert_eq!((g.valid_lanes(0), g.valid_lanes(2)), (8, 5));
        assert_eq!(g.pixel_clocks(), 9);
    }

    #[test]
    fn eq2_coordinates_and_centre_row() {
        // One bright 3×3 block centred on (13, 4): lane 5 of group 1, row 4.
        let mut img = Image::<u8>::filled(24, 8, 10);
        for y in 3..=5 {
            for x in 12..=14 {
                img.set(x, y, 200);
            }
        }
        let mut out = Vec::new();
        let mut beats = Vec::new();
        let mut hook = |b: &GroupBeat<'_>| beats.push((b.row, b.group, b.lanes.len()));
        let stats = clocked_candidates(
            &img.view(),
            StreamScale::new(8, 8).unwrap(),
            8,
            &test9(100),
            &mut out,
            Some(&mut hook),
        );
        assert_eq!(
            out,
            vec![WindowHit {
                x: 13,
                y: 4,
                weight: 200
            }]
        );
        assert_eq!(stats.pixel_clocks, 8 * 3);
        assert_eq!(stats.flush_clocks, 8);
        assert_eq!(beats[0], (0, 0, 8));
        assert_eq!(beats.len(), 24);
    }

    #[test]
    fn border_windows_are_never_candidates() {
        let img = Image::<u8>::filled(10, 5, 255);
        let mut out = Vec::new();
        clocked_candidates(
            &img.view(),
            StreamScale::new(8, 8).unwrap(),
            8,
            &test9(1),
            &mut out,
            None,
        );
        assert_eq!(out.len(), 8 * 3);
        assert!(
            out.iter()
                .all(|c| (1..=8).contains(&c.x) && (1..=3).contains(&c.y))
        );
        let mut fast = Vec::new();
        scan_candidates(
            &img.view(),
            StreamScale::new(8, 8).unwrap(),
            &test9(1),
            &mut ScanScratch::default(),
            &mut fast,
        );
        assert_eq!(fast, out);
    }

    fn random_image(seed: u64, w: usize, h: usize, density: f64) -> Image<u16> {
        let mut s = seed | 1;
        Image::from_fn(w, h, |_, _| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            if u < density {
                3000 + (s % 1000) as u16
            } else {
                (s % 2000) as u16
            }
        })
    }

    /// The candidates of the fast scan and of the clocked model (`lanes` per
    /// clock) of one image: `(fast, slow)`.
    pub(crate) fn both_scans<P: Pixel>(
        view: &ImageView<'_, P>,
        scale: StreamScale,
        lanes: usize,
        test: &CandidateTest,
    ) -> (Vec<WindowHit>, Vec<WindowHit>) {
        let (mut fast, mut slow) = (Vec::new(), Vec::new());
        clocked_candidates(view, scale, lanes, test, &mut slow, None);
        scan_candidates(view, scale, test, &mut ScanScratch::default(), &mut fast);
        (fast, slow)
    }

    #[test]
    fn fast_scan_equals_clocked_model() {
        for (seed, w, h) in [
            (1u64, 37, 19),
            (2, 200, 40),
            (3, 3, 3),
            (4, 64, 5),
            (5, 130, 33),
            (6, 4100, 4),
        ] {
            for density in [0.02, 0.3, 0.9] {
                let img = random_image(seed, w, h, density);
                let scale = StreamScale::new(12, 12).unwrap();
                for (min_count, peak_count) in [(7u8, 7u8), (8, 8), (9, 9), (6, 5), (8, 3)] {
                    let test = CandidateTest {
                        peak_count,
                        ..CandidateTest::flat(2500, min_count)
                    };
                    for lanes in [1usize, 3, 8] {
                        let (fast, slow) = both_scans(&img.view(), scale, lanes, &test);
                        assert_eq!(
                            fast, slow,
                            "seed {seed} {w}x{h} density {density} min {min_count} lanes {lanes}"
                        );
                    }
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]
        #[test]
        fn fast_and_clocked_agree_on_any_small_image(
            w in 1usize..40, h in 1usize..12, t in 0u32..300, lanes in 1usize..10,
            min_count in 1u8..=9, peak_count in 1u8..=9,
            px in proptest::collection::vec(0u8..=255, 480)
        ) {
            let img = Image::from_fn(w, h, |x, y| px[(y * w + x) % px.len()]);
            let scale = StreamScale::new(8, 8).unwrap();
            let test = CandidateTest { peak_count, ..CandidateTest::flat(t, min_count) };
            let (fast, slow) = both_scans(&img.view(), scale, lanes, &test);
            prop_assert_eq!(fast, slow);
        }
    }

    /// Five hot pixels pass at a peak and nowhere else: a plus whose centre is
    /// the largest is a candidate, the same plus with a brighter arm is not
    /// (with `min_count` 6), in the clocked model and the fast scan alike.
    #[test]
    fn five_of_nine_pass_only_at_a_peak() {
        for (centre, arm, expect) in [(200u8, 150u8, true), (150, 200, false)] {
            let img = Image::from_fn(9, 9, |x, y| match (x, y) {
                (4, 4) => centre,
                (3, 4) | (5, 4) | (4, 3) | (4, 5) => arm,
                _ => 10,
            });
            let scale = StreamScale::new(8, 8).unwrap();
            let test = CandidateTest {
                peak_count: 5,
                ..CandidateTest::flat(100, 6)
            };
            let (fast, slow) = both_scans(&img.view(), scale, 8, &test);
            assert_eq!(fast, slow);
            let at_centre = slow.iter().any(|h| (h.x, h.y) == (4, 4));
            assert_eq!(at_centre, expect, "centre {centre}, arms {arm}: {slow:?}");
        }
    }
}
