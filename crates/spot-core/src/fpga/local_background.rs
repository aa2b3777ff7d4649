//! The local background of a ROI: a plane fitted to a square ring of pixels
//! around it, as a capture unit can accumulate it on the fly.
//!
//! The printed intensity fit (eq. 13) needs no background — a constant offset
//! only moves a₀. The log-intensity fit (`ln(I − b)`, NOTES paper-2 item 3)
//! does: an error δ in `b` bends the log profile and locks the centre to the
//! pixel grid, and a background *gradient* tilts it. The frame median (one
//! number per frame) is biased upwards in crowded frames and wrong on any
//! gradient, so by default each ROI gets its own background:
//!
//! * **The ring.** The outer `t` rows and columns of an `m × m` square around
//!   the `n × n` ROI whose inner edge is `k` pixels from the ROI,
//!   `m = n + 2(k + t − 1)` (default `k = 4`, `t = 2`: for the 6×6 ROI the ring
//!   runs 6.5 and 7.5 px from the window centre, beyond 3.25σ of a σ = 2 spot,
//!   where the spot is below 0.5 % of its peak; `N = 4t(m − t)` = 112 pixels, so
//!   the mean carries 1/10.6 of the pixel noise). The ring is clamped inside the
//!   frame like the ROI (same size, shifted); a frame smaller than the ring uses
//!   the frame background instead.
//! * **The plane.** Least squares `b(u, v) = b₀ + b_u·u + b_v·v` over the ring,
//!   with `u, v` measured from the ring's centre. The ring is symmetric about
//!   its centre, so `Σu = Σv = Σuv = 0` and the normal equations are diagonal:
//!   `b₀ = ΣI / N`, `b_u = ΣI·u / Σu²`, `b_v = ΣI·v / Σv²` (`Σv² = Σu²`). Three
//!   accumulators and two constant reciprocals — no divider. A linear gradient is
//!   removed exactly; a neighbour's wing or a hot pixel on the ring leaks into
//!   `b` by its share of the ring (1/N).
//! * **Per pixel.** The plane evaluated at each ROI pixel and rounded to an
//!   integer grey value (`bg_pix`, signed: an extrapolated plane may dip below
//!   zero and nothing is clamped), then `diff = pix − bg_pix` for the fit.
//!
//! # Fixed point (the shared integer stage; `docs/fpga-datapath.md` § 4b)
//!
//! Offsets are kept in half pixels, `u₂ = 2i − (m − 1)` for ring column `i`, so
//! they are integers for every side (and `Σu₂ = Σv₂ = Σu₂v₂ = 0` by symmetry). With `R₀ = round(2^24/N)` and
//! `R₁ = round(2^24/Σu₂²)` (registers set once per geometry):
//!
//! ```text
//! ring_s0 = Σ pix                     over the ring          u(24,0)  exact
//! ring_su = Σ pix·u₂,  ring_sv = Σ pix·v₂                    s(30,0)  exact
//! bg_plane = ring_s0·R₀ + (ring_su·u₂ + ring_sv·v₂)·R₁        s(46,24) exact
//! bg_pix   = rhu(bg_plane, 24)                                s(18,0)
//! ```
//!
//! The reciprocals' rounding changes `b` by at most `2^−24·(ΣI·u₂ terms)` —
//! below 10⁻³ DN for any 16-bit ring. The f64 reference uses the same integers
//! (this stage is shared, like the frame histogram).

use crate::fpga::datapath::audit::Audit;
use crate::fpga::datapath::q::Fx;
use crate::fpga::datapath::signals::{BgPix, BgPlane, RingS0, RingSu};
use crate::fpga::scale::StreamScale;
use crate::geom::Rect;
use crate::image::{ImageView, Pixel};

/// Where the fit's background comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum RoiBackground {
    /// The frame's histogram median (`bg_level`), one value for every ROI (the
    /// printed method needs no background; this is what its flux and fallback use).
    Frame,
    /// A plane fitted to the ring around the ROI (default).
    RingPlane,
}

/// Fraction bits of the ring reciprocals and of `bg_plane`.
pub const RING_FRAC: u32 = 24;

/// The constants of one ring: pixel count, `Σu₂²` and the two reciprocals.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RingGeometry {
    /// Side `m` of the ring square, pixels.
    pub side: usize,
    /// Thickness `t` of the ring, pixels (the outer `t` rows and columns).
    pub width: usize,
    /// Ring pixels `N = 4t(m − t)`.
    pub count: u32,
    /// `Σ u₂²` over the ring (half-pixel offsets; the same for `v₂`).
    pub sum_sq: u64,
    /// `R₀ = round(2^24 / N)`.
    pub recip_count: i64,
    /// `R₁ = round(2^24 / Σu₂²)`.
    pub recip_sq: i64,
}

impl RingGeometry {
    /// The constants for a ring of side `side` and thickness `width`
    /// (`side ≥ 2·width + 1`, so that an inside remains).
    pub fn new(side: usize, width: usize) -> Self {
        let t = width.max(1);
        let m = side.max(2 * t + 1);
        let mut g = RingGeometry {
            side: m,
            width: t,
            count: 0,
            sum_sq: 0,
            recip_count: 0,
            recip_sq: 0,
        };
        let (mut count, mut sum_sq) = (0u64, 0u64);
        for j in 0..m {
            for i in 0..m {
                if g.on_ring(i, j) {
                    count += 1;
                    sum_sq += (g.offset2(i) * g.offset2(i)) as u64;
                }
            }
        }
        let recip = |d: u64| (((1u64 << RING_FRAC) + d / 2) / d) as i64;
        g.count = count as u32;
        g.sum_sq = sum_sq;
        g.recip_count = recip(count);
        g.recip_sq = recip(sum_sq);
        g
    }

    /// Half-pixel offset of ring column (or row) `i` from the ring centre.
    #[inline]
    pub fn offset2(&self, i: usize) -> i64 {
        2 * i as i64 - (self.side as i64 - 1)
    }

    /// Whether ring-relative pixel `(i, j)` lies on the ring.
    #[inline]
    pub fn on_ring(&self, i: usize, j: usize) -> bool {
        let (t, m) = (self.width, self.side);
        i < t || j < t || i >= m - t || j >= m - t
    }

    /// The largest and the most negative value the plane can reach anywhere in
    /// the ring square (a ROI clamped at a frame border may overlap the ring)
    /// for ring values in `[0, 1]`: the bounds the `bg_pix` and `diff` widths
    /// are declared for.
    pub fn extrapolation_bounds(&self) -> (f64, f64) {
        let m = self.side;
        let (mut hi, mut lo) = (0.0f64, 0.0f64);
        for y in 0..m {
            for x in 0..m {
                let (ux, vx) = (self.offset2(x) as f64, self.offset2(y) as f64);
                let (mut p, mut n) = (0.0, 0.0);
                for j in 0..m {
                    for i in 0..m {
                        if !self.on_ring(i, j) {
                            continue;
                        }
                        let c = 1.0 / self.count as f64
                            + (ux * self.offset2(i) as f64 + vx * self.offset2(j) as f64)
                                / self.sum_sq as f64;
                        if c > 0.0 {
                            p += c;
                        } else {
                            n += c;
                        }
                    }
                }
                hi = hi.max(p);
                lo = lo.min(n);
            }
        }
        (hi, lo)
    }
}

/// The ring accumulators of one ROI (also written to the golden vectors).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RingSums {
    /// The ring square, frame pixels.
    pub rect: Rect,
    /// `ring_s0 = Σ pix`.
    pub s0: i64,
    /// `ring_su = Σ pix·u₂`.
    pub su: i64,
    /// `ring_sv = Σ pix·v₂`.
    pub sv: i64,
}

/// The ring square around `roi`: its inner edge `margin` pixels from the ROI,
/// `ring_width` pixels thick, shifted inside a `width × height` frame; `None`
/// when the frame is smaller than the ring.
pub fn ring_rect(
    roi: Rect,
    margin: usize,
    ring_width: usize,
    width: usize,
    height: usize,
) -> Option<Rect> {
    let margin = margin + ring_width.max(1) - 1;
    let side = roi.width.max(roi.height) + 2 * margin;
    if width < side || height < side {
        return None;
    }
    let place = |start: usize, len: usize| {
        (start as i64 - margin as i64).clamp(0, (len - side) as i64) as usize
    };
    Some(Rect::new(
        place(roi.x, width),
        place(roi.y, height),
        side,
        side,
    ))
}

/// Accumulates the ring of `rect` (stream values, as the capture unit sees them).
pub fn ring_sums<P: Pixel>(
    view: &ImageView<'_, P>,
    scale: StreamScale,
    geom: &RingGeometry,
    rect: Rect,
    audit: &mut Audit,
) -> RingSums {
    let (mut s0, mut su, mut sv) = (0i128, 0i128, 0i128);
    let (m, t) = (geom.side, geom.width);
    for j in 0..m {
        let row = &view.row(rect.y + j)[rect.x..rect.x + m];
        let v2 = i128::from(geom.offset2(j));
        // The top and bottom t rows contribute every pixel, the rows in between
        // their first and last t pixels.
        let full = j < t || j >= m - t;
        for i in (0..m).filter(|&i| full || i < t || i >= m - t) {
            let p = i128::from(scale.to_stream(row[i].to_u32()));
            s0 = Fx::<RingS0>::exact(s0 + p, audit).wide();
            su = Fx::<RingSu>::exact(su + p * i128::from(geom.offset2(i)), audit).wide();
            sv = Fx::<RingSu>::exact(sv + p * v2, audit).wide();
        }
    }
    RingSums {
        rect,
        s0: s0 as i64,
        su: su as i64,
        sv: sv as i64,
    }
}

/// The plane of `sums` evaluated (and rounded) at every pixel of `roi`,
/// row-major into `out` (`roi.area()` values).
pub fn plane_background(
    sums: &RingSums,
    geom: &RingGeometry,
    roi: Rect,
    audit: &mut Audit,
    out: &mut Vec<i32>,
) {
    out.clear();
    let (s0, su, sv) = (
        i128::from(sums.s0),
        i128::from(sums.su),
        i128::from(sums.sv),
    );
    let base = s0 * i128::from(geom.recip_count);
    for y in roi.y..roi.bottom() {
        let v2 = i128::from(geom.offset2(y - sums.rect.y));
        for x in roi.x..roi.right() {
            let u2 = i128::from(geom.offset2(x - sums.rect.x));
            let plane = Fx::<BgPlane>::exact(
                base + (su * u2 + sv * v2) * i128::from(geom.recip_sq),
                audit,
            );
            out.push(Fx::<BgPix>::narrow(plane.wide(), RING_FRAC, audit).raw() as i32);
        }
    }
}

/// The f64 plane of `sums` at frame pixel `(x, y)` (tests and documentation).
pub fn plane_at(sums: &RingSums, geom: &RingGeometry, x: usize, y: usize) -> f64 {
    let u2 = geom.offset2(x - sums.rect.x) as f64;
    let v2 = geom.offset2(y - sums.rect.y) as f64;
    sums.s0 as f64 / geom.count as f64
        + (sums.su as f64 * u2 + sums.sv as f64 * v2) / geom.sum_sq as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;

    #[test]
    fn geometry_constants() {
        // Side 14, one pixel thick (6×6 ROI, margin 4): 52 pixels;
        // Σu₂² = 2·Σ_{odd ±1..±13} + 2·12·13².
        let g = RingGeometry::new(14, 1);
        assert_eq!(g.count, 52);
        let rows: u64 = (0..14).map(|i| (2 * i as i64 - 13).pow(2) as u64).sum();
        assert_eq!(rows, 910);
        assert_eq!(g.sum_sq, 2 * 910 + 2 * 12 * 169);
        assert_eq!(g.recip_count, ((1u64 << 24) as f64 / 52.0).round() as i64);
        // The default: side 16, two thick: 4·2·(16 − 2) = 112 pixels.
        let g = RingGeometry::new(16, 2);
        assert_eq!(g.count, 112);
        let rows: u64 = (0..16).map(|i| (2 * i as i64 - 15).pow(2) as u64).sum();
        assert_eq!(g.sum_sq, 4 * rows + 2 * 12 * (15 * 15 + 13 * 13));
        assert_eq!((g.recip_count, g.recip_sq), (149797, 1126));
        // Odd side: offsets are even.
        let g = RingGeometry::new(13, 1);
        assert_eq!((g.offset2(0), g.offset2(6), g.offset2(12)), (-12, 0, 12));
    }

    #[test]
    fn a_linear_gradient_is_removed_exactly() {
        // I = 37 + 0.5x − 0.25y (integer-valued at even x, y multiples of 4 → use
        // exact multiples): the plane reproduces it to the rounding of bg_pix.
        let img = Image::<u16>::from_fn(40, 30, |x, y| (1000 + 6 * x - 4 * y) as u16);
        let roi = Rect::new(12, 9, 6, 6);
        let rect = ring_rect(roi, 4, 2, 40, 30).unwrap();
        assert_eq!(rect, Rect::new(7, 4, 16, 16));
        let g = RingGeometry::new(16, 2);
        let scale = StreamScale::new(16, 16).unwrap();
        let mut audit = Audit::new();
        let sums = ring_sums(&img.view(), scale, &g, rect, &mut audit);
        let mut out = Vec::new();
        plane_background(&sums, &g, roi, &mut audit, &mut out);
        for (k, &b) in out.iter().enumerate() {
            let (x, y) = (roi.x + k % 6, roi.y + k / 6);
            assert_eq!(b, (1000 + 6 * x - 4 * y) as i32, "pixel ({x}, {y})");
            assert!((plane_at(&sums, &g, x, y) - b as f64).abs() < 1e-9);
        }
        assert_eq!(audit.total_overflows(), 0);
    }

    #[test]
    fn ring_is_clamped_inside_the_frame_or_absent() {
        assert_eq!(
            ring_rect(Rect::new(0, 1, 6, 6), 4, 1, 40, 30),
            Some(Rect::new(0, 0, 14, 14))
        );
        assert_eq!(
            ring_rect(Rect::new(34, 24, 6, 6), 4, 2, 40, 30),
            Some(Rect::new(24, 14, 16, 16))
        );
        assert_eq!(ring_rect(Rect::new(0, 0, 6, 6), 4, 1, 13, 30), None);
    }

    #[test]
    fn extrapolation_stays_within_the_declared_widths() {
        // Worst ring contents (each ring pixel 0 or full scale, chosen against
        // the pixel) give the plane's extreme values in the ring square,
        // [−0.441, 1.441] × full scale: the `bg_pix` s(18,0) and `diff` s(18,0)
        // formats hold them for a 16-bit stream and every supported ROI size,
        // margin and ring width, and `m0` u(23,0) holds 49 such differences.
        let mut worst: (f64, f64) = (0.0, 0.0);
        for n in 5..=7 {
            for k in 1..=8 {
                for t in 1..=3 {
                    let g = RingGeometry::new(n + 2 * (k + t - 1), t);
                    let (hi, lo) = g.extrapolation_bounds();
                    worst = (worst.0.max(hi), worst.1.min(lo));
                }
            }
        }
        println!(
            "plane / full scale in the ring square: [{:.3}, {:.3}]",
            worst.1, worst.0
        );
        assert!(worst.0 < 1.45 && worst.1 > -0.45, "{worst:?}");
        let fs = 65535.0;
        assert!(worst.0 * fs < (1 << 17) as f64 && worst.1 * fs > -((1 << 17) as f64));
        assert!((1.0 - worst.1) * fs < (1 << 17) as f64, "diff = pix − bg");
        assert!(49.0 * (1.0 - worst.1) * fs < (1 << 23) as f64, "m0");
    }
}
