//! ROI placement, the pixel-stitching module and the ROI FIFO (paper 2 §2.3, Fig. 6).
//!
//! The fit runs in a slower clock domain on a `size × size` ROI (paper: 6×6)
//! around the predicted seed. The fast domain writes a pixel into the ROI FIFO
//! only when it lies inside the predicted window. With N pixels per clock, one
//! ROI row of 6 pixels straddles two N-lane groups whenever its first column is
//! more than `N − 6` lanes into a group; the stitching module then joins the tail
//! of group `g` and the head of group `g + 1` into one row before the "write full"
//! test hands the row to the asynchronous FIFO.
//!
//! # Placement (what the paper leaves open)
//!
//! * [`RoiPlacement::Centred`] (default): an even window is centred on the
//!   half-integer nearest the seed — columns `⌊x_s⌋ − 2 ..= ⌊x_s⌋ + 3` for 6×6 — so
//!   the seed lies within ±0.5 px of the window centre; an odd window is centred on
//!   the nearest pixel. The LUT origin (u = v = 0) is the window centre.
//! * [`RoiPlacement::PaperSeed`]: the seed is rounded to a pixel `s` and the window
//!   is `s − 2 ..= s + 3` (6×6), LUT origin at `s`: the even window sits off-centre
//!   on the integer seed (NOTES paper-2 item 3).
//!
//! **Frame borders.** The window is clamped inside the frame (it keeps its size and
//! its LUT origin relative to the window) and flagged `BORDER`; the weight centre
//! stays at the seed. A frame narrower or shorter than the window gets no ROI.

use crate::error::{Error, check};
use crate::fpga::local_background::RoiBackground;
use crate::fpga::nms::SEED_FRAC_BITS;
use crate::fpga::scale::StreamScale;
use crate::fpga::stream::GroupBeat;
use crate::geom::Rect;
use crate::image::{ImageView, Pixel};

/// Where the window sits relative to the seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum RoiPlacement {
    /// Seed within ±0.5 px of the window centre; LUT origin at the window centre.
    Centred,
    /// Window around the rounded seed, LUT origin at the rounded seed (paper).
    PaperSeed,
}

/// Parameters of the ROI stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct FitRoiParams {
    /// Side of the square ROI in pixels (paper §2.3: 6). 5..=7 (the LUT and the
    /// datapath widths are declared for at most 7×7 = 49 pixels).
    pub size: usize,
    /// Placement rule.
    pub placement: RoiPlacement,
    /// The fit's background: the ring plane around the ROI (default) or the
    /// frame's histogram median (paper preset; see [`crate::fpga::local_background`]).
    pub background: RoiBackground,
    /// Distance `k` from the ROI's edge to the ring's inner edge, pixels
    /// (the ring's innermost pixels are the perimeter of the `(size + 2k)²`
    /// square). 1..=8; default 4.
    pub ring_margin: usize,
    /// Thickness of the ring, pixels: the ring is the outer `ring_width`
    /// rows and columns of the `(size + 2(k + ring_width − 1))²` square. 1..=3;
    /// default 2.
    pub ring_width: usize,
}

impl Default for FitRoiParams {
    fn default() -> Self {
        FitRoiParams {
            size: 6,
            placement: RoiPlacement::Centred,
            background: RoiBackground::RingPlane,
            ring_margin: 4,
            ring_width: 2,
        }
    }
}

impl FitRoiParams {
    /// The printed ROI: 6×6 around the integer seed; the frame background (the
    /// printed intensity fit needs none; its flux and fallback use the frame's).
    pub fn paper_exact() -> Self {
        FitRoiParams {
            size: 6,
            placement: RoiPlacement::PaperSeed,
            background: RoiBackground::Frame,
            ring_margin: 4,
            ring_width: 2,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("roi.size", self.size, 5, MAX_ROI)?;
        check::int_in_range("roi.ring_margin", self.ring_margin, 1, 8)?;
        check::int_in_range("roi.ring_width", self.ring_width, 1, 3)
    }
}

/// Largest supported ROI side.
pub const MAX_ROI: usize = 7;

/// A placed ROI.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RoiWindow {
    /// The pixels, inside the frame.
    pub rect: Rect,
    /// Twice the LUT origin's column offset from `rect.x` (half-pixel units, so
    /// the even window's centre is exact): u = (2i − ref2_x) / 2.
    pub ref2_x: u32,
    /// Same for rows.
    pub ref2_y: u32,
    /// The window had to be moved to stay inside the frame.
    pub clamped: bool,
}

impl RoiWindow {
    /// The LUT origin in frame coordinates.
    pub fn origin(&self) -> crate::geom::Point {
        crate::geom::Point::new(
            self.rect.x as f64 + self.ref2_x as f64 / 2.0,
            self.rect.y as f64 + self.ref2_y as f64 / 2.0,
        )
    }
}

/// Places the ROI for a seed given in the seed format (signed, [`SEED_FRAC_BITS`]
/// fraction bits; predictions may leave the frame). `None` when the frame is
/// smaller than the window.
pub fn place(
    seed_x_q: i64,
    seed_y_q: i64,
    params: &FitRoiParams,
    width: usize,
    height: usize,
) -> Option<RoiWindow> {
    let n = params.size;
    if width < n || height < n {
        return None;
    }
    let half = 1i64 << (SEED_FRAC_BITS - 1);
    let axis = |s: i64, len: usize| -> (usize, u32, bool) {
        let (start, ref2) = match (params.placement, n % 2) {
            // Even, centred: ⌊s⌋ − (n/2 − 1); origin at the window centre.
            (RoiPlacement::Centred, 0) => {
                ((s >> SEED_FRAC_BITS) - (n as i64 / 2 - 1), (n - 1) as u32)
            }
            // Odd (either rule): round(s) − (n − 1)/2; origin at the centre pixel.
            (_, 1) => (
                ((s + half) >> SEED_FRAC_BITS) - (n as i64 - 1) / 2,
                (n - 1) as u32,
            ),
            // Even, paper: round(s) − (n/2 − 1); origin at the rounded seed.
            _ => (
                ((s + half) >> SEED_FRAC_BITS) - (n as i64 / 2 - 1),
                (n - 2) as u32,
            ),
        };
        let max = (len - n) as i64;
        let clamped = start.clamp(0, max);
        (clamped as usize, ref2, clamped != start)
    };
    let (x0, rx, cx) = axis(seed_x_q, width);
    let (y0, ry, cy) = axis(seed_y_q, height);
    Some(RoiWindow {
        rect: Rect::new(x0, y0, n, n),
        ref2_x: rx,
        ref2_y: ry,
        clamped: cx || cy,
    })
}

/// The stitching module and FIFO write side for one ROI: fed every stream beat,
/// it keeps the lanes inside the window, joins rows that straddle two groups and
/// reports when the whole ROI has been written.
#[derive(Clone, Debug)]
pub struct RoiCapture {
    rect: Rect,
    lanes: usize,
    buf: Vec<u32>,
    row_fill: Vec<usize>,
    rows_done: usize,
    /// Rows that needed two (or more) groups joined.
    pub stitched_rows: usize,
}

impl RoiCapture {
    /// A capture unit for `rect` on a stream of `lanes` pixels per clock.
    pub fn new(rect: Rect, lanes: usize) -> Self {
        RoiCapture {
            rect,
            lanes: lanes.max(1),
            buf: vec![0; rect.area()],
            row_fill: vec![0; rect.height],
            rows_done: 0,
            stitched_rows: 0,
        }
    }

    /// Consumes one beat; returns `true` on the beat that completes the ROI.
    pub fn feed(&mut self, beat: &GroupBeat<'_>) -> bool {
        let r = self.rect;
        if beat.row < r.y || beat.row >= r.bottom() || self.is_full() {
            return false;
        }
        let g0 = beat.group * self.lanes;
        let g1 = g0 + beat.lanes.len();
        let (a, b) = (g0.max(r.x), g1.min(r.right()));
        if a >= b {
            return false;
        }
        let ry = beat.row - r.y;
        let dst = &mut self.buf[ry * r.width..(ry + 1) * r.width];
        dst[a - r.x..b - r.x].copy_from_slice(&beat.lanes[a - g0..b - g0]);
        if self.row_fill[ry] > 0 {
            // The second segment of a row that straddles a group boundary.
            self.stitched_rows += 1;
        }
        self.row_fill[ry] += b - a;
        if self.row_fill[ry] == r.width {
            // "Write full": the row goes to the FIFO.
            self.rows_done += 1;
            return self.is_full();
        }
        false
    }

    /// Whether every row has been written.
    pub fn is_full(&self) -> bool {
        self.rows_done == self.rect.height
    }

    /// The ROI's stream values, row-major (valid once [`RoiCapture::is_full`]).
    pub fn pixels(&self) -> &[u32] {
        &self.buf
    }

    /// The rectangle captured.
    pub fn rect(&self) -> Rect {
        self.rect
    }
}

/// Captures one ROI by streaming only the groups that overlap it (rows
/// `rect.y ..`, groups `⌊x0/N⌋ ..= ⌊(x1−1)/N⌋`) through a [`RoiCapture`]. Returns
/// the number of stitched rows. `out` receives `rect.area()` stream values.
pub fn capture<P: Pixel>(
    view: &ImageView<'_, P>,
    scale: StreamScale,
    lanes: usize,
    rect: Rect,
    out: &mut Vec<u32>,
) -> usize {
    let lanes = lanes.max(1);
    let mut unit = RoiCapture::new(rect, lanes);
    let mut beat = vec![0u32; lanes];
    let w = view.width();
    for y in rect.y..rect.bottom() {
        let row = view.row(y);
        for g in rect.x / lanes..=(rect.right() - 1) / lanes {
            let x0 = g * lanes;
            let n = (w - x0).min(lanes);
            for (l, slot) in beat.iter_mut().take(n).enumerate() {
                *slot = scale.to_stream(row[x0 + l].to_u32());
            }
            unit.feed(&GroupBeat {
                row: y,
                group: g,
                lanes: &beat[..n],
            });
        }
    }
    out.clear();
    out.extend_from_slice(unit.pixels());
    unit.stitched_rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fpga::candidate::CandidateTest;
    use crate::fpga::stream::clocked_candidates;
    use crate::image::Image;

    fn crop(img: &Image<u16>, r: Rect) -> Vec<u32> {
        let mut v = Vec::new();
        for y in r.y..r.bottom() {
            for x in r.x..r.right() {
                v.push(u32::from(img.get(x, y)));
            }
        }
        v
    }

    #[test]
    fn capture_equals_crop_at_every_lane_offset_and_border() {
        let img = Image::<u16>::from_fn(45, 20, |x, y| (x * 100 + y) as u16);
        let scale = StreamScale::new(16, 16).unwrap();
        for lanes in [1usize, 4, 8, 16] {
            for size in 5..=7 {
                for x0 in 0..=45 - size {
                    for y0 in [0usize, 3, 20 - size] {
                        let r = Rect::new(x0, y0, size, size);
                        let mut got = Vec::new();
                        let stitched = capture(&img.view(), scale, lanes, r, &mut got);
                        assert_eq!(got, crop(&img, r), "lanes {lanes} size {size} at {x0},{y0}");
                        let straddles = x0 / lanes != (x0 + size - 1) / lanes;
                        assert_eq!(stitched > 0, straddles, "lanes {lanes} x0 {x0}");
                    }
                }
            }
        }
    }

    #[test]
    fn capture_from_the_full_clocked_stream() {
        // Many capture units listen to one stream, as in the RTL.
        let img = Image::<u16>::from_fn(37, 15, |x, y| (x * 37 + y * 11) as u16);
        let scale = StreamScale::new(16, 16).unwrap();
        let rects: Vec<Rect> = (0..=31).map(|x| Rect::new(x, x % 9, 6, 6)).collect();
        let mut units: Vec<RoiCapture> = rects.iter().map(|r| RoiCapture::new(*r, 8)).collect();
        let mut completed = 0;
        let mut hook = |b: &GroupBeat<'_>| {
            for u in units.iter_mut() {
                completed += usize::from(u.feed(b));
            }
        };
        let mut sink = Vec::new();
        let test = CandidateTest::flat(u32::MAX, 9);
        clocked_candidates(&img.view(), scale, 8, &test, &mut sink, Some(&mut hook));
        assert_eq!(completed, rects.len());
        for u in &units {
            assert_eq!(u.pixels(), crop(&img, u.rect()).as_slice());
        }
    }

    #[test]
    fn placement_rules() {
        let q = |v: f64| (v * 256.0).round() as i64;
        let p = FitRoiParams::default();
        // Seed 10.3 → columns 8..=13, origin 10.5.
        let w = place(q(10.3), q(7.9), &p, 100, 100).unwrap();
        assert_eq!(w.rect, Rect::new(8, 5, 6, 6));
        assert_eq!(w.origin(), crate::geom::Point::new(10.5, 7.5));
        assert!(!w.clamped);
        // Paper: seed rounds to 10 → columns 8..=13, origin 10 (off-centre).
        let w = place(q(10.3), q(7.9), &FitRoiParams::paper_exact(), 100, 100).unwrap();
        assert_eq!(w.rect, Rect::new(8, 6, 6, 6));
        assert_eq!(w.origin(), crate::geom::Point::new(10.0, 8.0));
        // Odd window on the nearest pixel.
        let w = place(
            q(10.6),
            q(3.2),
            &FitRoiParams {
                size: 7,
                ..p.clone()
            },
            100,
            100,
        )
        .unwrap();
        assert_eq!((w.rect.x, w.rect.y, w.origin().x), (8, 0, 11.0));
        // Borders: clamped and flagged; negative predictions too.
        let w = place(q(-3.0), q(98.7), &p, 100, 100).unwrap();
        assert_eq!((w.rect.x, w.rect.y, w.clamped), (0, 94, true));
        assert!(place(0, 0, &p, 5, 100).is_none());
    }
}
