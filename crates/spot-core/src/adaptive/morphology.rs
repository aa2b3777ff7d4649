//! Binary morphology on the Otsu mask (paper 1 §3.1: "morphological processing").
//!
//! The paper does not say which operation or structuring element; we use an
//! **opening** (erosion then dilation) with a `size × size` square, 3×3 by
//! default: it removes isolated foreground pixels (hot pixels, noise spikes
//! above `g`) and thin spurs, and leaves compact blobs of diameter ≥ `size`
//! unchanged. The square element is separable, so each pass is a 1-D running
//! min/max along rows, then along columns.
//!
//! Masks are `u8` planes holding 0 or 1. Pixels outside the plane are treated
//! as copies of the nearest border pixel (replicate), so a spot cut by the
//! image border is not eroded away by the border itself.

use crate::adaptive::plane::Plane;
use crate::error::Error;

/// Parameters of the morphology stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct MorphologyParams {
    /// Side of the square structuring element in pixels (odd; 1 disables the
    /// opening). The paper gives no value; 3 is the smallest useful element.
    pub size: usize,
}

impl Default for MorphologyParams {
    fn default() -> Self {
        MorphologyParams { size: 3 }
    }
}

impl MorphologyParams {
    /// The paper's stage as we read it (the same as the default).
    pub fn paper_exact() -> Self {
        MorphologyParams::default()
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        if self.size == 0 || self.size.is_multiple_of(2) || self.size > 31 {
            return Err(Error::invalid(
                "morphology.size",
                self.size,
                "an odd integer in [1, 31]",
            ));
        }
        Ok(())
    }
}

/// One separable pass of a square min/max filter of radius `r`: rows into
/// `tmp`, then columns back into `mask`. Each step combines the plane with a
/// shifted copy of itself (whole-slice operations the compiler vectorises);
/// replicate borders come for free because the clamped neighbour is already
/// inside the window.
fn square_filter(
    mask: &mut Plane<u8>,
    tmp: &mut Plane<u8>,
    r: usize,
    op: impl Fn(u8, u8) -> u8 + Copy,
) {
    let (w, h) = (mask.width, mask.height);
    tmp.reset(w, h);
    for y in 0..h {
        let src = mask.row(y);
        let dst = &mut tmp.data[y * w..(y + 1) * w];
        dst.copy_from_slice(src);
        for k in 1..=r.min(w.saturating_sub(1)) {
            for (d, &s) in dst[k..].iter_mut().zip(&src[..w - k]) {
                *d = op(*d, s);
            }
            for (d, &s) in dst[..w - k].iter_mut().zip(&src[k..]) {
                *d = op(*d, s);
            }
        }
    }
    // Columns: combine whole rows.
    for y in 0..h {
        let y0 = y.saturating_sub(r);
        let y1 = (y + r).min(h - 1);
        let out = &mut mask.data[y * w..(y + 1) * w];
        out.copy_from_slice(&tmp.data[y0 * w..(y0 + 1) * w]);
        for yy in y0 + 1..=y1 {
            let src = &tmp.data[yy * w..(yy + 1) * w];
            for (o, &s) in out.iter_mut().zip(src) {
                *o = op(*o, s);
            }
        }
    }
}

/// Erodes `mask` in place with a `size × size` square (replicate border).
pub fn erode(mask: &mut Plane<u8>, size: usize, tmp: &mut Plane<u8>) {
    if size > 1 && !mask.is_empty() {
        square_filter(mask, tmp, size / 2, |a, b| a.min(b));
    }
}

/// Dilates `mask` in place with a `size × size` square (replicate border).
pub fn dilate(mask: &mut Plane<u8>, size: usize, tmp: &mut Plane<u8>) {
    if size > 1 && !mask.is_empty() {
        square_filter(mask, tmp, size / 2, |a, b| a.max(b));
    }
}

/// Opens `mask` in place (erosion, then dilation) with a `size × size` square.
pub fn open(mask: &mut Plane<u8>, params: &MorphologyParams, tmp: &mut Plane<u8>) {
    erode(mask, params.size, tmp);
    dilate(mask, params.size, tmp);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(rows: &[&str]) -> Plane<u8> {
        let h = rows.len();
        let w = rows[0].len();
        let mut p = Plane::with_size(w, h);
        for (y, r) in rows.iter().enumerate() {
            for (x, c) in r.bytes().enumerate() {
                p.set(x, y, (c == b'#') as u8);
            }
        }
        p
    }

    #[test]
    fn opening_removes_specks_keeps_blobs() {
        let mut m = plane(&[
            "#.........",
            "....###...",
            "..#.###...",
            "....###..#",
            "..........",
            "#####.....",
        ]);
        let expect = plane(&[
            "..........",
            "....###...",
            "....###...",
            "....###...",
            "..........",
            "..........",
        ]);
        let mut tmp = Plane::new();
        open(&mut m, &MorphologyParams::default(), &mut tmp);
        assert_eq!(m, expect);
    }

    #[test]
    fn border_blobs_survive() {
        // A 2-pixel-wide blob on the left border survives a 3×3 opening because the
        // border replicates.
        let mut m = plane(&["##...", "##...", "##...", "....."]);
        let before = m.clone();
        let mut tmp = Plane::new();
        open(&mut m, &MorphologyParams::default(), &mut tmp);
        // Rows 0..3 survive (top border replicates too); nothing else appears.
        assert_eq!(m, before);
    }

    #[test]
    fn size_one_is_identity_and_validation() {
        let mut m = plane(&["#.#", ".#.", "#.#"]);
        let before = m.clone();
        let mut tmp = Plane::new();
        open(&mut m, &MorphologyParams { size: 1 }, &mut tmp);
        assert_eq!(m, before);
        assert!(MorphologyParams { size: 2 }.validate().is_err());
        assert!(MorphologyParams { size: 0 }.validate().is_err());
        assert!(MorphologyParams { size: 5 }.validate().is_ok());
    }
}
