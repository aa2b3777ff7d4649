//! Our own Canny edge detector with the paper's adaptive thresholds (§3.1:
//! "the adaptive Canny uses 1.5g as the high and g as the low threshold").
//!
//! Steps: 3×3 Sobel gradient (replicate border) → non-maximum suppression along
//! the gradient direction quantised to 0°/45°/90°/135° → double threshold →
//! hysteresis through 8-neighbours.
//!
//! # Threshold units (NOTES item 7)
//!
//! The printed thresholds compare a **gradient** with a **grey level** `g`. In
//! OpenCV's `Canny(img, g, 1.5g)` — what the paper evidently ran — the gradient
//! is the raw Sobel response `|Gx| + |Gy|`, 8× the derivative in grey levels per
//! pixel on each axis, so "1.5g" depends on the Sobel gain and on the absolute
//! grey level (an offset of the background moves it). That is
//! [`CannyScale::PaperRaw`], kept for `paper_exact()`.
//!
//! The default, [`CannyScale::Contrast`], measures the gradient in grey levels per
//! pixel (Sobel / 8, Euclidean norm — exact on a linear ramp in any direction) and
//! compares it with the Otsu **contrast** `g − background` spread over a length
//! `L` (pixels): high = 1.5·(g − b)/L, low = (g − b)/L. With `L = 4` px the
//! thresholds sit at about 20 % and 13 % of the steepest slope of a saturated
//! disc edge blurred to σ ≈ 1.3 px, far above the gradient noise, and they do
//! not move with a background offset. The ratio 1.5 is the paper's.

use crate::adaptive::plane::Plane;
use crate::adaptive::threshold::OtsuResult;
use crate::error::{Error, check};

/// How the gradient and the thresholds are scaled.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum CannyScale {
    /// Gradient in grey levels per pixel (Euclidean norm of Sobel / 8) against
    /// `factor · (g − background) / length_px`.
    Contrast {
        /// The length `L` in pixels over which the contrast `g − b` is spread.
        length_px: f64,
    },
    /// The printed rule as OpenCV runs it: raw Sobel `|Gx| + |Gy|` against
    /// `factor · g`.
    PaperRaw,
}

/// Parameters of the Canny stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct CannyParams {
    /// High threshold factor (paper: 1.5, §3.1).
    pub high_factor: f64,
    /// Low threshold factor (paper: 1.0, §3.1).
    pub low_factor: f64,
    /// Units of gradient and thresholds (see the [module docs](self)).
    pub scale: CannyScale,
}

impl Default for CannyParams {
    fn default() -> Self {
        CannyParams {
            high_factor: 1.5,
            low_factor: 1.0,
            scale: CannyScale::Contrast { length_px: 4.0 },
        }
    }
}

impl CannyParams {
    /// The printed thresholds 1.5g / g on the raw Sobel response.
    pub fn paper_exact() -> Self {
        CannyParams {
            scale: CannyScale::PaperRaw,
            ..CannyParams::default()
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        check::positive("canny.high_factor", self.high_factor)?;
        check::positive("canny.low_factor", self.low_factor)?;
        if self.low_factor > self.high_factor {
            return Err(Error::invalid(
                "canny.low_factor",
                self.low_factor,
                "at most canny.high_factor",
            ));
        }
        if let CannyScale::Contrast { length_px } = self.scale {
            check::in_range("canny.scale.length_px", length_px, 1e-3, 1e3)?;
        }
        Ok(())
    }

    /// The thresholds for a region with Otsu result `otsu`, in the units of the
    /// gradient that [`Canny::run`] computes with this scale.
    pub fn thresholds(&self, otsu: &OtsuResult) -> CannyThresholds {
        let base = match self.scale {
            CannyScale::Contrast { length_px } => otsu.contrast().max(0.0) / length_px,
            CannyScale::PaperRaw => otsu.threshold,
        };
        CannyThresholds {
            low: (self.low_factor * base) as f32,
            high: (self.high_factor * base) as f32,
        }
    }
}

/// The two hysteresis thresholds, in gradient units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CannyThresholds {
    /// Pixels above it may continue an edge.
    pub low: f32,
    /// Pixels above it start an edge.
    pub high: f32,
}

/// A Canny detector with scratch buffers reused across calls.
#[derive(Clone, Debug, Default)]
pub struct Canny {
    pad: Plane<f32>,
    gx: Plane<f32>,
    gy: Plane<f32>,
    mag: Plane<f32>,
    stack: Vec<u32>,
}

/// Scalar reference of the gradient at `(x, y)` with replicate borders: raw
/// Sobel `(Gx, Gy)`. The fast path in [`Canny::run`] is tested against it.
pub fn sobel_at(src: &Plane<f32>, x: usize, y: usize) -> (f32, f32) {
    let (w, h) = (src.width, src.height);
    let xm = x.saturating_sub(1);
    let xp = (x + 1).min(w - 1);
    let ym = y.saturating_sub(1);
    let yp = (y + 1).min(h - 1);
    let r0 = src.row(ym);
    let r1 = src.row(y);
    let r2 = src.row(yp);
    let gx = (r0[xp] - r0[xm]) + 2.0 * (r1[xp] - r1[xm]) + (r2[xp] - r2[xm]);
    let gy = (r2[xm] - r0[xm]) + 2.0 * (r2[x] - r0[x]) + (r2[xp] - r0[xp]);
    (gx, gy)
}

impl Canny {
    /// A detector with empty buffers.
    pub fn new() -> Self {
        Canny::default()
    }

    /// The gradient magnitude of the last run (in the units of its scale).
    pub fn magnitude(&self) -> &Plane<f32> {
        &self.mag
    }

    /// The raw Sobel components `(Gx, Gy)` of the last run.
    pub fn gradient(&self) -> (&Plane<f32>, &Plane<f32>) {
        (&self.gx, &self.gy)
    }

    /// Runs Canny on `src`, writing 0/1 edge flags into `edges`.
    pub fn run(
        &mut self,
        src: &Plane<f32>,
        scale: CannyScale,
        th: CannyThresholds,
        edges: &mut Plane<u8>,
    ) {
        let (w, h) = (src.width, src.height);
        edges.reset(w, h);
        self.gx.reset(w, h);
        self.gy.reset(w, h);
        self.mag.reset(w, h);
        if w == 0 || h == 0 {
            return;
        }
        // Replicate-padded copy, so the gradient loop has no border cases.
        let pw = w + 2;
        self.pad.reset(pw, h + 2);
        for y in 0..h + 2 {
            let sy = y.saturating_sub(1).min(h - 1);
            let srow = src.row(sy);
            let drow = self.pad.row_mut(y);
            drow[0] = srow[0];
            drow[1..=w].copy_from_slice(srow);
            drow[w + 1] = srow[w - 1];
        }
        let normalised = matches!(scale, CannyScale::Contrast { .. });
        for y in 0..h {
            let r0 = &self.pad.data[y * pw..(y + 1) * pw];
            let r1 = &self.pad.data[(y + 1) * pw..(y + 2) * pw];
            let r2 = &self.pad.data[(y + 2) * pw..(y + 3) * pw];
            let (a0, b0, c0) = (&r0[..w], &r0[1..w + 1], &r0[2..w + 2]);
            let (a1, c1) = (&r1[..w], &r1[2..w + 2]);
            let (a2, b2, c2) = (&r2[..w], &r2[1..w + 1], &r2[2..w + 2]);
            let gxr = &mut self.gx.data[y * w..(y + 1) * w];
            let gyr = &mut self.gy.data[y * w..(y + 1) * w];
            let mr = &mut self.mag.data[y * w..(y + 1) * w];
            for x in 0..w {
                let gx = (c0[x] - a0[x]) + 2.0 * (c1[x] - a1[x]) + (c2[x] - a2[x]);
                let gy = (a2[x] + 2.0 * b2[x] + c2[x]) - (a0[x] + 2.0 * b0[x] + c0[x]);
                gxr[x] = gx;
                gyr[x] = gy;
                mr[x] = if normalised {
                    (gx * gx + gy * gy).sqrt() * 0.125
                } else {
                    gx.abs() + gy.abs()
                };
            }
        }
        // tan(22.5°) and tan(67.5°) split the four direction sectors.
        const T1: f32 = 0.414_213_56;
        const T2: f32 = 2.414_213_6;
        // Non-maximum suppression and the high threshold seed the stack; the
        // surviving candidates above `low` are marked 2 ("weak").
        self.stack.clear();
        let mag = &self.mag;
        let at = |x: i64, y: i64| -> f32 {
            if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                0.0
            } else {
                mag.data[y as usize * w + x as usize]
            }
        };
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let m = mag.data[i];
                if m <= th.low {
                    continue;
                }
                let (gx, gy) = (self.gx.data[i], self.gy.data[i]);
                let (ax, ay) = (gx.abs(), gy.abs());
                let (xi, yi) = (x as i64, y as i64);
                // Horizontal gradient: compare left/right; vertical: up/down;
                // otherwise the diagonal along the gradient (y grows down).
                let (a, b) = if ay <= T1 * ax {
                    (at(xi - 1, yi), at(xi + 1, yi))
                } else if ay >= T2 * ax {
                    (at(xi, yi - 1), at(xi, yi + 1))
                } else if (gx > 0.0) == (gy > 0.0) {
                    (at(xi - 1, yi - 1), at(xi + 1, yi + 1))
                } else {
                    (at(xi + 1, yi - 1), at(xi - 1, yi + 1))
                };
                // Ties: keep the pixel if it is larger than one side and not
                // smaller than the other (thin plateaus, OpenCV's rule).
                if !(m > a && m >= b) {
                    continue;
                }
                if m > th.high {
                    edges.data[i] = 1;
                    self.stack.push(i as u32);
                } else {
                    edges.data[i] = 2;
                }
            }
        }
        // Hysteresis: grow from the strong pixels through weak 8-neighbours.
        while let Some(i) = self.stack.pop() {
            let (x, y) = ((i as usize) % w, (i as usize) / w);
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let j = ny * w + nx;
                    if edges.data[j] == 2 {
                        edges.data[j] = 1;
                        self.stack.push(j as u32);
                    }
                }
            }
        }
        for e in &mut edges.data {
            if *e == 2 {
                *e = 0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn otsu_like(g: f64, b: f64) -> OtsuResult {
        OtsuResult {
            threshold: g,
            background: b,
            foreground: 2.0 * g - b,
            foreground_fraction: 0.1,
            between_variance: 1.0,
            total_variance: 1.0,
        }
    }

    #[test]
    fn thresholds_in_both_scales() {
        let o = otsu_like(130.0, 10.0);
        let t = CannyParams::default().thresholds(&o);
        assert_eq!((t.low, t.high), (30.0, 45.0));
        let t = CannyParams::paper_exact().thresholds(&o);
        assert_eq!((t.low, t.high), (130.0, 195.0));
    }

    #[test]
    fn vertical_step_gives_one_thin_line() {
        // A blurred vertical step between columns 7 and 8 (contrast 200).
        let w = 16;
        let h = 12;
        let mut p = Plane::with_size(w, h);
        for y in 0..h {
            for x in 0..w {
                let t = (x as f32 - 7.5) / 1.2;
                p.set(x, y, 10.0 + 200.0 / (1.0 + (-1.7 * t).exp()));
            }
        }
        let mut c = Canny::new();
        let mut e = Plane::new();
        let params = CannyParams::default();
        let th = params.thresholds(&otsu_like(110.0, 10.0));
        c.run(&p, params.scale, th, &mut e);
        for y in 0..h {
            let cols: Vec<usize> = (0..w).filter(|&x| e.get(x, y) == 1).collect();
            assert_eq!(cols.len(), 1, "row {y}: {cols:?}");
            assert!(cols[0] == 7 || cols[0] == 8);
        }
    }

    #[test]
    fn hysteresis_follows_weak_pixels_only_from_strong() {
        // Row 2 holds a ridge of gradient: a horizontal step whose contrast fades
        // from left to right. The weak right part survives because it connects to
        // the strong left part; an isolated weak step elsewhere does not.
        let (w, h) = (20, 14);
        let mut p = Plane::with_size(w, h);
        for y in 0..h {
            for x in 0..w {
                let contrast = if x < 10 { 160.0 } else { 70.0 };
                let v = if (3..6).contains(&y) { contrast } else { 0.0 };
                // A second, weak and isolated feature at the bottom right.
                let v2 = if y >= 11 && x >= 15 { 70.0 } else { 0.0 };
                p.set(x, y, v + v2);
            }
        }
        // Normalised gradients: 80 on the strong part, 35 on the weak ones.
        let th = CannyThresholds {
            low: 30.0,
            high: 60.0,
        };
        let mut c = Canny::new();
        let mut e = Plane::new();
        c.run(&p, CannyScale::Contrast { length_px: 1.0 }, th, &mut e);
        let top: usize = (0..w)
            .filter(|&x| e.get(x, 2) == 1 || e.get(x, 3) == 1)
            .count();
        assert!(top >= 18, "connected weak part kept: {top}");
        let isolated: usize = (15..w)
            .filter(|&x| e.get(x, 10) == 1 || e.get(x, 11) == 1)
            .count();
        assert_eq!(isolated, 0);
    }

    #[test]
    fn fast_gradient_matches_scalar_reference() {
        let (w, h) = (13, 9);
        let mut p = Plane::with_size(w, h);
        for (i, v) in p.data.iter_mut().enumerate() {
            *v = ((i * 37) % 101) as f32 * 1.5;
        }
        let mut c = Canny::new();
        let mut e = Plane::new();
        c.run(
            &p,
            CannyScale::PaperRaw,
            CannyThresholds {
                low: 1e9,
                high: 1e9,
            },
            &mut e,
        );
        let (gx, gy) = c.gradient();
        for y in 0..h {
            for x in 0..w {
                let (rx, ry) = sobel_at(&p, x, y);
                assert_eq!((gx.get(x, y), gy.get(x, y)), (rx, ry), "({x},{y})");
                assert_eq!(c.magnitude().get(x, y), rx.abs() + ry.abs());
            }
        }
    }

    #[test]
    fn validation() {
        let mut p = CannyParams::default();
        assert!(p.validate().is_ok());
        p.low_factor = 2.0;
        assert!(p.validate().is_err());
        p = CannyParams {
            scale: CannyScale::Contrast {
                length_px: f64::NAN,
            },
            ..p
        };
        assert!(p.validate().is_err());
    }
}
