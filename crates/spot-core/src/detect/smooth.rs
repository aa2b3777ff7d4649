//! The detector's matched filter: a separable binomial kernel in exact integer
//! arithmetic, streamed row by row, with a cheap upper bound that lets the
//! threshold reject background blocks before the exact sums are formed.
//!
//! For each output row the [`Smoother`] first sums the kernel's `T` rows
//! vertically (`v = Σ_b c_b I(x, y + b − r)`, straight from the frame's row
//! slices, no ring buffer) — for 8-bit input in 16-bit lanes
//! (`255·2^(T−1) ≤ 65280` for `T ≤ 9`), sixteen to a 256-bit vector. The
//! horizontal sum `S(x) = Σₐ cₐ v(x + a − r)` is a weighted mean of `v` times
//! `2^(T−1)`, so `S ≤ 2^(T−1)·max v` over the kernel's reach
//! ([`Smoother::block_bound`]). The vertical sums of background carry about
//! twice the smoothed noise (σ·0.47 against σ·0.23 for 7 taps), so at the
//! detector's `k = 6` the bound proves about nine in ten 32-column blocks of a
//! noise frame below the threshold with one max-reduction (91.5 % in the
//! tests, white noise, 7 taps); only the others,
//! and the blocks around spots, pay for the exact horizontal sums
//! ([`Smoother::exact_into`]).
//!
//! [`smooth_reference`] is the plain 2-D definition; the tests hold every path
//! equal to it.

use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// Parameters of the detector's matched filter (key `detector.smoothing`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct SmoothingParams {
    /// Taps of the binomial smoothing kernel, odd, 1..=9 (1 = no smoothing;
    /// 3, 5, 7, 9 have σ = 0.71, 1.0, 1.22, 1.41 px). Default 7, close to the
    /// optimal matched filter for spots of σ ≈ 1–2 px.
    pub taps: usize,
}

impl Default for SmoothingParams {
    fn default() -> Self {
        SmoothingParams { taps: 7 }
    }
}

impl SmoothingParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("smoothing.taps", self.taps, 1, 9)?;
        if self.taps.is_multiple_of(2) {
            return Err(Error::invalid(
                "smoothing.taps",
                self.taps,
                "an odd number of taps (1, 3, 5, 7, 9)",
            ));
        }
        Ok(())
    }
}

/// Binomial coefficients of `taps` taps (row `taps − 1` of Pascal's triangle).
pub(crate) fn binomial(taps: usize) -> [u32; 9] {
    let mut c = [0u32; 9];
    c[0] = 1;
    for n in 1..taps {
        for k in (1..=n).rev() {
            c[k] += c[k - 1];
        }
    }
    c
}

/// The plain 2-D reference of the detector's smoothing: `Σ cₐ c_b I(x+a−r, y+b−r)`
/// with replicated borders, unnormalised (multiply by `4^{−(taps−1)}` for DN).
/// The streamed implementation must agree with it exactly.
pub fn smooth_reference<P: Pixel>(view: ImageView<'_, P>, taps: usize) -> Vec<u64> {
    let c = binomial(taps);
    let r = (taps / 2) as i64;
    let (w, h) = (view.width() as i64, view.height() as i64);
    let mut out = vec![0u64; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0u64;
            for b in 0..taps as i64 {
                let yy = (y + b - r).clamp(0, h - 1) as usize;
                for a in 0..taps as i64 {
                    let xx = (x + a - r).clamp(0, w - 1) as usize;
                    s += c[a as usize] as u64
                        * c[b as usize] as u64
                        * view.get(xx, yy).to_u32() as u64;
                }
            }
            out[(y * w + x) as usize] = s;
        }
    }
    out
}

/// An accumulator lane: `u16` for the vertical sums of 8-bit input, `u32`
/// otherwise. All sums are bounded below the lane's range by construction, so
/// the wrapping operations never wrap.
trait Lane: Copy + Default + Into<u32> + Send + Sync + std::fmt::Debug + 'static {
    fn from_u32(v: u32) -> Self;
    fn add(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
}

impl Lane for u16 {
    #[inline(always)]
    fn from_u32(v: u32) -> Self {
        v as u16
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.wrapping_mul(o)
    }
}

impl Lane for u32 {
    #[inline(always)]
    fn from_u32(v: u32) -> Self {
        v
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.wrapping_mul(o)
    }
}

/// The kernel's coefficients as lanes.
#[inline(always)]
fn coefficients<L: Lane, const T: usize>() -> [L; T] {
    let c = binomial(T);
    std::array::from_fn(|i| L::from_u32(c[i]))
}

/// Columns per step of the fused loops: two 128-bit vectors of 16-bit lanes,
/// kept in registers across the kernel's taps.
const CHUNK: usize = 16;

/// Vertical sums of row `y` into `out[r .. r + w]` (`r = T / 2`), with the
/// frame's top and bottom rows replicated, then the row ends replicated into
/// `out[..r]` and `out[r + w ..]`. The kernel is symmetric, so the `T` rows are
/// added in mirrored pairs before the multiplication: `⌈T/2⌉` products per
/// pixel, accumulated in registers over [`CHUNK`] columns at a time.
#[inline(always)]
fn vertical<P: Pixel, L: Lane, const T: usize>(view: ImageView<'_, P>, y: usize, out: &mut [L]) {
    let (w, h) = (view.width(), view.height());
    let r = T / 2;
    let c = coefficients::<L, T>();
    let rows: [&[P]; T] = std::array::from_fn(|b| {
        let yy = (y as i64 + b as i64 - r as i64).clamp(0, h as i64 - 1) as usize;
        &view.row(yy)[..w]
    });
    let body = &mut out[r..r + w];
    let full = w / CHUNK * CHUNK;
    for x in (0..full).step_by(CHUNK) {
        let mid = chunk(rows[r], x);
        let mut acc = [L::default(); CHUNK];
        for j in 0..CHUNK {
            acc[j] = c[r].mul(L::from_u32(mid[j].to_u32()));
        }
        for b in 0..r {
            let (top, bottom) = (chunk(rows[b], x), chunk(rows[T - 1 - b], x));
            for j in 0..CHUNK {
                let pair = top[j].to_u32() + bottom[j].to_u32();
                acc[j] = acc[j].add(c[b].mul(L::from_u32(pair)));
            }
        }
        body[x..x + CHUNK].copy_from_slice(&acc);
    }
    for x in full..w {
        let mut s = c[r].mul(L::from_u32(rows[r][x].to_u32()));
        for b in 0..r {
            let pair = rows[b][x].to_u32() + rows[T - 1 - b][x].to_u32();
            s = s.add(c[b].mul(L::from_u32(pair)));
        }
        body[x] = s;
    }
    let (first, last) = (out[r], out[r + w - 1]);
    out[..r].fill(first);
    out[r + w..].fill(last);
}

/// `s[x .. x + CHUNK]` as an array: the fused loops index it without bounds
/// checks, so they vectorise.
#[inline(always)]
fn chunk<V>(s: &[V], x: usize) -> &[V; CHUNK] {
    s[x..x + CHUNK].try_into().expect("a full chunk")
}

/// Horizontal sums of a padded row: `out[i] = Σₐ cₐ·padded[i + a]`, for
/// `out.len()` outputs, in 32-bit lanes, [`CHUNK`] outputs at a time in
/// registers.
#[inline(always)]
fn horizontal<L: Lane, const T: usize>(padded: &[L], out: &mut [u32]) {
    let n = out.len();
    let r = T / 2;
    let c = coefficients::<u32, T>();
    let padded = &padded[..n + T - 1];
    let at = |v: L| -> u32 { v.into() };
    let full = n / CHUNK * CHUNK;
    for i in (0..full).step_by(CHUNK) {
        let mid = chunk(padded, i + r);
        let mut acc = [0u32; CHUNK];
        for j in 0..CHUNK {
            acc[j] = c[r] * at(mid[j]);
        }
        for t in 0..r {
            let (left, right) = (chunk(padded, i + t), chunk(padded, i + T - 1 - t));
            for j in 0..CHUNK {
                acc[j] += c[t] * (at(left[j]) + at(right[j]));
            }
        }
        out[i..i + CHUNK].copy_from_slice(&acc);
    }
    for i in full..n {
        let mut s = c[r] * at(padded[i + r]);
        for t in 0..r {
            s += c[t] * (at(padded[i + t]) + at(padded[i + T - 1 - t]));
        }
        out[i] = s;
    }
}

/// Columns per block of [`Smoother::block_bound`].
pub const BLOCK: usize = 32;

/// `out[b]` = the largest of `padded[b·BLOCK .. min((b + 1)·BLOCK, width) + taps − 1]`.
#[inline(always)]
fn block_maxima<L: Lane>(padded: &[L], width: usize, taps: usize, out: &mut [u32]) {
    for (b, m) in out.iter_mut().enumerate() {
        let lo = b * BLOCK;
        let hi = (lo + BLOCK).min(width) + taps - 1;
        *m = padded[lo..hi].iter().fold(0, |m, &v| m.max(v.into()));
    }
}

/// Calls `$f::<…, T>` with `T` the run-time tap count (1, 3, 5, 7 or 9).
macro_rules! with_taps {
    ($taps:expr, $f:ident :: <$($g:ty),*> ($($arg:expr),*)) => {
        match $taps {
            1 => $f::<$($g,)* 1>($($arg),*),
            3 => $f::<$($g,)* 3>($($arg),*),
            5 => $f::<$($g,)* 5>($($arg),*),
            7 => $f::<$($g,)* 7>($($arg),*),
            _ => $f::<$($g,)* 9>($($arg),*),
        }
    };
}

/// The streamed smoothing (see the [module docs](self); [`smooth_reference`]
/// for what it computes).
///
/// Call [`Smoother::start`] once per frame, then for any row `y`
/// [`Smoother::load_row`]; after it [`Smoother::block_bound`] bounds and
/// [`Smoother::exact_into`] gives the exact smoothed values of any column
/// range. [`Smoother::next_row`] gives a whole exact row.
#[derive(Clone, Debug, Default)]
pub struct Smoother {
    taps: usize,
    width: usize,
    /// Vertical sums of the loaded row, padded by `taps / 2` replicated values
    /// on each side: 16-bit lanes for 8-bit input …
    v16: Vec<u16>,
    /// … 32-bit otherwise.
    v32: Vec<u32>,
    /// Per block of [`BLOCK`] columns of the loaded row, the largest vertical
    /// sum within the kernel's reach.
    block_max: Vec<u32>,
    /// Whether the loaded row came from 8-bit input.
    narrow: bool,
    /// The result of [`Smoother::next_row`].
    row: Vec<u32>,
}

impl Smoother {
    /// Prepares for a frame of `width` columns and a kernel of `taps` (odd, 1..=9).
    pub fn start(&mut self, width: usize, taps: usize) {
        let taps = taps.clamp(1, 9) | 1;
        self.taps = taps;
        self.width = width;
        let padded = width + taps - 1;
        self.v16.resize(padded, 0);
        self.v32.resize(padded, 0);
        self.row.resize(width, 0);
        self.block_max.resize(width.div_ceil(BLOCK), 0);
    }

    /// Computes the vertical sums of row `y` (rows in any order).
    ///
    /// On x86-64 CPUs with AVX2 (detected at run time, so portable builds
    /// use it too) the same code is compiled a second time for 256-bit vectors.
    pub fn load_row<P: Pixel>(&mut self, view: ImageView<'_, P>, y: usize) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // The crate's only `unsafe`: calling code compiled for a CPU
            // feature requires that the CPU has it.
            // SAFETY: the CPU has AVX2, checked on the line above.
            #[allow(unsafe_code)]
            unsafe {
                self.load_row_avx2(view, y)
            };
            return;
        }
        self.load_row_portable(view, y);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn load_row_avx2<P: Pixel>(&mut self, view: ImageView<'_, P>, y: usize) {
        self.load_row_portable(view, y);
    }

    #[inline(always)]
    fn load_row_portable<P: Pixel>(&mut self, view: ImageView<'_, P>, y: usize) {
        debug_assert_eq!(view.width(), self.width);
        self.narrow = P::BITS <= 8;
        if self.width == 0 {
            return;
        }
        if self.narrow {
            with_taps!(self.taps, vertical::<P, u16>(view, y, &mut self.v16));
            block_maxima(&self.v16, self.width, self.taps, &mut self.block_max);
        } else {
            with_taps!(self.taps, vertical::<P, u32>(view, y, &mut self.v32));
            block_maxima(&self.v32, self.width, self.taps, &mut self.block_max);
        }
    }

    /// An upper bound of the exact smoothed values of the loaded row over
    /// block `b` (columns `b·BLOCK .. (b + 1)·BLOCK`, unnormalised units):
    /// `2^(T−1)` times the largest vertical sum within the kernel's reach.
    #[inline]
    pub fn block_bound(&self, b: usize) -> u64 {
        (self.block_max[b] as u64) << (self.taps - 1)
    }

    /// Exact smoothed values of the loaded row, columns `x0 .. x0 + out.len()`
    /// (unnormalised: multiply by `4^{−(taps−1)}` for DN).
    pub fn exact_into(&self, x0: usize, out: &mut [u32]) {
        let n = out.len();
        debug_assert!(x0 + n <= self.width);
        let span = x0..x0 + n + self.taps - 1;
        if self.narrow {
            with_taps!(self.taps, horizontal::<u16>(&self.v16[span], out));
        } else {
            with_taps!(self.taps, horizontal::<u32>(&self.v32[span], out));
        }
    }

    /// Smoothed row `y` (unnormalised), equal to [`smooth_reference`]. Rows may
    /// be requested in any order after [`Smoother::start`].
    pub fn next_row<P: Pixel>(&mut self, view: ImageView<'_, P>, y: usize) -> &[u32] {
        self.load_row(view, y);
        let mut row = std::mem::take(&mut self.row);
        self.exact_into(0, &mut row[..self.width]);
        self.row = row;
        &self.row[..self.width]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;
    use crate::testutil::TestRng;

    #[test]
    fn every_path_equals_the_reference() {
        let mut rng = TestRng::new(1);
        for &(w, h) in &[
            (1usize, 1usize),
            (2, 7),
            (9, 3),
            (13, 11),
            (40, 23),
            (71, 9),
        ] {
            let img16 = Image::<u16>::from_fn(w, h, |_, _| (rng.next_u64() % 65536) as u16);
            // 8-bit: uniform noise and the all-255 worst case of the lanes.
            let img8 = Image::<u8>::from_fn(w, h, |_, _| (rng.next_u64() % 256) as u8);
            let max8 = Image::<u8>::from_fn(w, h, |_, _| 255);
            for taps in [1, 3, 5, 7, 9] {
                check_rows(img16.view(), taps);
                check_rows(img8.view(), taps);
                check_rows(max8.view(), taps);
            }
        }
    }

    /// Rows in reverse order (any order is allowed), exact values of every
    /// column range, and the block bound over every block.
    fn check_rows<P: Pixel>(view: ImageView<'_, P>, taps: usize) {
        let (w, h) = (view.width(), view.height());
        let reference = smooth_reference(view, taps);
        let mut sm = Smoother::default();
        sm.start(w, taps);
        for y in (0..h).rev() {
            let row = sm.next_row(view, y).to_vec();
            for x in 0..w {
                let want = reference[y * w + x];
                assert_eq!(row[x] as u64, want, "{w}x{h}, taps {taps}, ({x}, {y})");
            }
            for x0 in 0..w {
                let mut part = vec![0u32; w - x0];
                sm.exact_into(x0, &mut part);
                assert_eq!(&part[..], &row[x0..]);
            }
            for b in 0..w.div_ceil(BLOCK) {
                let bound = sm.block_bound(b);
                let block = &row[b * BLOCK..((b + 1) * BLOCK).min(w)];
                let max = block.iter().copied().max().unwrap() as u64;
                assert!(max <= bound, "bound {bound} < {max} in block {b}");
            }
        }
    }

    /// The claim of the module docs: on white noise, at the detector's
    /// `k = 6` of the smoothed noise, the block bound alone proves most blocks
    /// (about nine in ten) below the threshold.
    #[test]
    fn the_bound_rejects_most_background_blocks() {
        let (w, h) = (512usize, 256usize);
        let mut rng = TestRng::new(3);
        let img = Image::<u8>::from_fn(w, h, |_, _| {
            (100.0 + 4.0 * rng.normal()).round().clamp(0.0, 255.0) as u8
        });
        let mut sm = Smoother::default();
        sm.start(w, 7);
        let mut exact = Vec::new();
        for y in 0..h {
            exact.extend_from_slice(sm.next_row(img.view(), y));
        }
        let n = exact.len() as f64;
        let mean = exact.iter().map(|&v| v as f64).sum::<f64>() / n;
        let sd = (exact
            .iter()
            .map(|&v| (v as f64 - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let t = (mean + 6.0 * sd) as u64;
        let (mut proven, mut blocks) = (0, 0);
        for y in 0..h {
            sm.load_row(img.view(), y);
            for b in 0..w / BLOCK {
                blocks += 1;
                proven += (sm.block_bound(b) <= t) as usize;
            }
        }
        let share = proven as f64 / blocks as f64;
        println!(
            "block bound proves {:.1} % of {blocks} noise blocks",
            100.0 * share
        );
        assert!(share > 0.8, "{share}");
    }

    #[test]
    fn the_bound_is_tight_on_a_flat_frame() {
        let img = Image::<u8>::from_fn(20, 9, |_, _| 77);
        let mut sm = Smoother::default();
        sm.start(20, 7);
        sm.load_row(img.view(), 4);
        // Flat: every exact value is 77·4⁶, and so is the bound.
        assert_eq!(sm.block_bound(0), 77 << 12);
        let mut out = [0u32; 8];
        sm.exact_into(3, &mut out);
        assert!(out.iter().all(|&v| v == 77 << 12));
    }
}
