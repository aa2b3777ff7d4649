//! The look-up tables of the fit (paper 2 §2.3) and of the σ-dependent weights
//! (NOTES paper-2 item 8).
//!
//! # u, v, u², uv, v² (as printed)
//!
//! The ROI is read out in a fixed pixel order and its LUT origin is fixed relative
//! to the window ([`crate::fpga::roi_fifo::RoiWindow`]), so u and v of pixel
//! `(i, j)` are constants: the paper addresses a LUT with the pixel's row/column
//! index and reads `[u, v, u², v², uv]`. Coordinates are half-integers (even
//! window centred on its middle) or integers (paper placement, odd windows), so
//! every entry is **exact** with 2 fraction bits, and the degree-3/4 products the
//! normal equations need (u³, u²v, …, v⁴, up to 3⁴ = 81) are exact with 4. The
//! table here holds, per pixel, the six basis values φ = [1, u, v, u², uv, v²]
//! (signed, 2 fraction bits) and the fifteen monomials u^p v^q, p + q ≤ 4 (signed,
//! 4 fraction bits); an RTL would store the first and form the rest in the MAC
//! array — the values are identical either way.
//!
//! # The weights depend on σ
//!
//! `w = exp(−d²/2σ²)` (eq. 18) changes with σ (eq. 19) and, when the fit is
//! re-centred, with the sub-pixel weight centre, so it cannot live in a static
//! per-pixel LUT. Two hardware options:
//!
//! 1. a **σ-indexed LUT bank**: 1-D weight rows `exp(−(u_i − c)²/σ²)` for, say,
//!    64 σ values × 16 sub-pixel centre phases × 7 taps × 17 bits ≈ 122 kbit
//!    (four 36-kbit BRAMs), the 2-D weight the product of two rows — cheap, but σ
//!    and the centre are quantised to the bank's grid;
//! 2. **exp via a small LUT and a shift** (what the model implements): the
//!    separable exponent `z = (u_i − c)²·κ·log₂e` is formed in fixed point, and
//!    `2^−z = 2^−⌊z⌋ · 2^−frac(z)` is a 256-entry table of `2^−k/256` followed by a
//!    right shift by `⌊z⌋`. 7 + 7 evaluations per pass, no quantisation of σ or
//!    of the centre beyond the exponent's LSB.
//!
//! # ln for the log-intensity fit
//!
//! `ln x = e·ln 2 + ln(1 + m)`: a leading-zero count gives the exponent `e`, the
//! next [`LN_LUT_BITS`] bits of the normalised mantissa address a 1025-entry table
//! of `ln(1 + k/1024)` (16 fraction bits) and the remaining 6 bits interpolate
//! linearly between entries `k` and `k + 1` (one small multiplier): the table error
//! is below 2⁻²² — far under the 2⁻¹³ step of the fit sample `y`.

use crate::fpga::roi_fifo::{MAX_ROI, RoiWindow};

/// Address bits of the `2^−f` table.
pub const EXP_LUT_BITS: u32 = 8;
/// Fraction bits of the `2^−f` table entries (and of the weights).
pub const EXP_FRAC_BITS: u32 = 16;
/// Address bits of the `ln(1 + m)` table.
pub const LN_LUT_BITS: u32 = 10;
/// Fraction bits of the `ln` table entries.
pub const LN_FRAC_BITS: u32 = 16;

/// Fraction bits of the basis LUT values φ (u, v, u², uv, v²).
pub const PHI_FRAC_BITS: u32 = 2;
/// Fraction bits of the monomials u^p v^q (p + q ≤ 4).
pub const MONO_FRAC_BITS: u32 = 4;

/// The 15 monomials u^p v^q of the normal matrix, in this order.
pub const MONOMIALS: [(u32, u32); 15] = [
    (0, 0),
    (1, 0),
    (0, 1),
    (2, 0),
    (1, 1),
    (0, 2),
    (3, 0),
    (2, 1),
    (1, 2),
    (0, 3),
    (4, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 4),
];

/// Powers (p, q) of the basis φ = [1, u, v, u², uv, v²].
pub const BASIS: [(u32, u32); 6] = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)];

/// Index into [`MONOMIALS`] of u^p v^q.
pub const fn mono_index(p: u32, q: u32) -> usize {
    let mut i = 0;
    while i < MONOMIALS.len() {
        if MONOMIALS[i].0 == p && MONOMIALS[i].1 == q {
            return i;
        }
        i += 1;
    }
    usize::MAX
}

/// For each entry (a, b) of the symmetric 6×6 normal matrix, which monomial it sums.
pub const fn normal_monomial(a: usize, b: usize) -> usize {
    mono_index(BASIS[a].0 + BASIS[b].0, BASIS[a].1 + BASIS[b].1)
}

/// The per-pixel coordinate LUT of one window geometry.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CoordLut {
    /// Window side.
    pub size: usize,
    /// Doubled LUT-origin offsets (see [`RoiWindow`]).
    pub ref2: (u32, u32),
    /// Per pixel (row-major, `size²` used): φ raw values, 2 fraction bits.
    pub phi: [[i32; 6]; MAX_ROI * MAX_ROI],
    /// Per pixel: the 15 monomials, 4 fraction bits.
    pub mono: [[i32; 15]; MAX_ROI * MAX_ROI],
}

impl CoordLut {
    /// The table for a window of side `size` with the given doubled origin.
    pub fn new(size: usize, ref2_x: u32, ref2_y: u32) -> Self {
        let size = size.min(MAX_ROI);
        // Fixed arrays: a fit builds its table without touching the heap.
        let mut phi = [[0; 6]; MAX_ROI * MAX_ROI];
        let mut mono = [[0; 15]; MAX_ROI * MAX_ROI];
        for j in 0..size {
            for i in 0..size {
                // Doubled coordinates are integers: u = u2 / 2.
                let u2 = 2 * i as i32 - ref2_x as i32;
                let v2 = 2 * j as i32 - ref2_y as i32;
                let pw = |p: u32, q: u32, frac: u32| -> i32 {
                    // u^p v^q · 2^frac = u2^p v2^q · 2^(frac − p − q)
                    u2.pow(p) * v2.pow(q) * (1 << (frac - p - q))
                };
                let mut f = [0; 6];
                for (k, &(p, q)) in BASIS.iter().enumerate() {
                    f[k] = pw(p, q, PHI_FRAC_BITS);
                }
                let mut m = [0; 15];
                for (k, &(p, q)) in MONOMIALS.iter().enumerate() {
                    m[k] = pw(p, q, MONO_FRAC_BITS);
                }
                phi[j * size + i] = f;
                mono[j * size + i] = m;
            }
        }
        CoordLut {
            size,
            ref2: (ref2_x, ref2_y),
            phi,
            mono,
        }
    }

    /// The table for a placed window.
    pub fn for_window(w: &RoiWindow) -> Self {
        CoordLut::new(w.rect.width, w.ref2_x, w.ref2_y)
    }

    /// u of column `i` in pixels (exact).
    pub fn u(&self, i: usize) -> f64 {
        (2.0 * i as f64 - self.ref2.0 as f64) / 2.0
    }

    /// v of row `j` in pixels (exact).
    pub fn v(&self, j: usize) -> f64 {
        (2.0 * j as f64 - self.ref2.1 as f64) / 2.0
    }
}

/// `2^(−k/256)` for `k = 0..256`, unsigned with 16 fraction bits (entry 0 is 1.0,
/// which needs the one integer bit: u(17,16)). Rounded to nearest.
pub fn exp2_neg_table() -> [u32; 1 << EXP_LUT_BITS] {
    let mut t = [0u32; 1 << EXP_LUT_BITS];
    for (k, e) in t.iter_mut().enumerate() {
        let v = (-(k as f64) / (1 << EXP_LUT_BITS) as f64).exp2();
        *e = (v * (1u64 << EXP_FRAC_BITS) as f64).round() as u32;
    }
    t
}

/// `ln(1 + k/1024)` for `k = 0..=1024`, unsigned with 16 fraction bits. Rounded.
pub fn ln_mantissa_table() -> [u32; (1 << LN_LUT_BITS) + 1] {
    let mut t = [0u32; (1 << LN_LUT_BITS) + 1];
    for (k, e) in t.iter_mut().enumerate() {
        let v = (1.0 + k as f64 / (1 << LN_LUT_BITS) as f64).ln();
        *e = (v * (1u64 << LN_FRAC_BITS) as f64).round() as u32;
    }
    t
}

/// ln 2 with 16 fraction bits (45426 = round(0.693147·2¹⁶)).
pub const LN2_Q16: u32 = 45426;

/// The tables of the fixed-point model, built once per pipeline.
#[derive(Clone, Debug)]
pub struct Tables {
    /// `2^−k/256`.
    pub exp2: [u32; 1 << EXP_LUT_BITS],
    /// `ln(1 + k/1024)`, `k = 0..=1024`.
    pub ln: [u32; (1 << LN_LUT_BITS) + 1],
}

impl Default for Tables {
    fn default() -> Self {
        Tables {
            exp2: exp2_neg_table(),
            ln: ln_mantissa_table(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinate_lut_is_exact() {
        // 6×6 centred: u ∈ {−2.5, …, 2.5}; the corner pixel's u⁴ = 39.0625 exactly.
        let lut = CoordLut::new(6, 5, 5);
        assert_eq!(lut.u(0), -2.5);
        assert_eq!(lut.phi[0], [4, -10, -10, 25, 25, 25]);
        assert_eq!(lut.mono[0][mono_index(4, 0)], 625); // 39.0625 · 16
        assert_eq!(lut.mono[35][mono_index(3, 1)], 625);
        // Paper placement: u ∈ {−2, …, 3}.
        let lut = CoordLut::new(6, 4, 4);
        assert_eq!((lut.u(0), lut.u(5)), (-2.0, 3.0));
        assert_eq!(lut.mono[35][mono_index(2, 2)], 81 * 16);
        for a in 0..6 {
            for b in 0..6 {
                let m = normal_monomial(a, b);
                assert_eq!(MONOMIALS[m].0, BASIS[a].0 + BASIS[b].0);
                assert_eq!(normal_monomial(b, a), m);
            }
        }
    }

    #[test]
    fn exp_and_ln_tables() {
        let e = exp2_neg_table();
        assert_eq!(e[0], 65536);
        assert_eq!(e[128], 46341); // 2^−0.5 · 65536 = 46340.95
        assert!(e.windows(2).all(|w| w[1] < w[0]));
        let l = ln_mantissa_table();
        assert_eq!(l[0], 0);
        assert_eq!(
            l[1023],
            ((2.0f64 - 1.0 / 1024.0).ln() * 65536.0).round() as u32
        );
        assert_eq!(l[1024], LN2_Q16);
        assert_eq!(LN2_Q16, (std::f64::consts::LN_2 * 65536.0).round() as u32);
    }
}
