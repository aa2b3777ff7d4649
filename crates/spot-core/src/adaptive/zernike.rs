//! Ramp-model Zernike sub-pixel edges (paper 1 §2, eqs. 1–15; §3.2, eqs. 25, 27).
//!
//! # Moments (eqs. 1–3, NOTES item 5)
//!
//! An `N × N` window (N = 7) around a pixel-level edge point is mapped onto the
//! unit disc: sample `(i, j)` covers `[i − c ± ½] × [j − c ± ½]` samples with
//! `c = (N − 1)/2`, i.e. `2/N` units on a side. The masks hold the **integral of
//! `V*_nm` over each sample's overlap with the unit disc** (Ghosal–Mehrotra), so
//! they carry the pixel-area factor `(2/N)²` and a constant patch of value `h`
//! has `Z11 = 0`, `Z20 = 0`, and a step of height `k` has `|Z11| = (2/3)·k·(1 − l²)^{3/2}`
//! in grey levels. The integral is done exactly along `v` and by a 4000-point
//! midpoint rule along `u` for each sample column.
//!
//! # Orientation (eq. 6, NOTES item 4)
//!
//! We work in image coordinates (`u` = x to the right, `v` = y downwards) with
//! the two real first-order moments `M_u = Σ f·u`, `M_v = Σ f·v` (the real and
//! minus-imaginary parts of `Z11 = Σ f·(u − iv)`). The edge normal, pointing to
//! the bright side, is `φ = atan2(M_v, M_u)`; rotating by `−φ` makes the first
//! moment real and positive: `Z'11 = M_u cos φ + M_v sin φ = |Z11|`. The printed
//! `φ = arctan(Im/Re)` ([`AngleRule::PaperArctan`]) loses the quadrant: half the
//! edge points get `φ + π`, `Z'11 < 0`, a negative `k`, and the filter `k ≥ 0.5g`
//! silently drops half the circle.
//!
//! # Edge offset `l` and step `k` (eqs. 7–13, NOTES items 1–3)
//!
//! The intensity-ramp model (eq. 4, corrected: `h + k·(u′ − (l − w))/(2w)` on
//! the ramp) has, exactly,
//!
//! ```text
//! Z'11 = k/(24w) · [G(l + w) − G(l − w)],   G(t) = 3·asin t + (5t − 2t³)·√(1 − t²)   (eq. 7, corrected)
//! Z'20 = k/(15w) · [(1 − (l − w)²)^{5/2} − (1 − (l + w)²)^{5/2}]                    (eq. 8)
//! ```
//!
//! so the ratio `Z'20/Z'11 = ρ(l)` depends on `l` alone, is odd and increasing.
//! [`EdgeModel::RampExact`] (default) inverts it through a 4096-entry table
//! built at construction (linear interpolation, error < 1e-7 in `l`), and takes
//! `k = Z'11 / F11(l)` from the same model. [`EdgeModel::RampPaper`] uses the
//! printed approximation eq. (11) `ρ ≈ l·[1 − (1 + l/2)·w²]` inverted by eq. (13)
//! and `k` from eq. (12); eq. (11) is not odd in `l`, which biases edges with
//! `l < 0`. [`EdgeModel::Step`] is Ghosal–Mehrotra's step model `l = Z20/Z11`,
//! `k = 3·Z11 / (2(1 − l²)^{3/2})` (the traditional-Zernike baseline).
//!
//! # Filters and the sub-pixel point (eqs. 25, 15/27)
//!
//! A point is kept when `k ≥ 0.5·(g − background)` (default: `k` is a contrast,
//! so it is compared with the Otsu contrast; [`StepReference::PaperGrey`]
//! compares with `0.5·g` as printed) and `|l| ≤ √2 / N`. Its sub-pixel position
//! is `(u, v) + (N·l/2)·(cos φ, sin φ)` in samples of the (up-sampled) image.

// Negated comparisons (`!(x > 0.0)`) are deliberate here: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::adaptive::plane::Plane;
use crate::error::{Error, check};

/// Which edge model turns the moments into `l` and `k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum EdgeModel {
    /// Exact numerical inversion of the corrected eqs. (7)/(8).
    RampExact,
    /// The printed approximation eqs. (11)–(13).
    RampPaper,
    /// The step model `l = Z20/Z11` (Ghosal–Mehrotra).
    Step,
}

/// How the edge normal's angle is computed (eq. 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AngleRule {
    /// `atan2`: the normal points to the bright side, `Z'11 > 0`.
    Atan2,
    /// The printed `arctan(Im/Re)`, quadrant lost.
    PaperArctan,
}

/// What the step height `k` is compared with (eq. 25).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum StepReference {
    /// `factor · (g − background)`: a contrast against a contrast.
    Contrast,
    /// `factor · g` as printed.
    PaperGrey,
}

/// Parameters of the Zernike stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct ZernikeParams {
    /// Mask size `N` (odd, paper §3.2: 7).
    pub mask_size: usize,
    /// Half-width `w` of the intensity ramp in unit-disc units (paper §4: 0.332).
    pub ramp_width: f64,
    /// Edge model.
    pub model: EdgeModel,
    /// Angle rule of eq. (6).
    pub angle: AngleRule,
    /// The factor of the step filter `k ≥ factor · reference` (paper: 0.5, eq. 25).
    pub min_step_factor: f64,
    /// The reference of the step filter.
    pub step_reference: StepReference,
    /// Offset filter `|l| ≤ offset_limit / N` (paper: √2, eq. 25).
    pub offset_limit: f64,
}

impl Default for ZernikeParams {
    fn default() -> Self {
        ZernikeParams {
            mask_size: 7,
            ramp_width: 0.332,
            model: EdgeModel::RampExact,
            angle: AngleRule::Atan2,
            min_step_factor: 0.5,
            step_reference: StepReference::Contrast,
            offset_limit: std::f64::consts::SQRT_2,
        }
    }
}

impl ZernikeParams {
    /// The printed stage: eqs. (11)–(13), `arctan`, `k ≥ 0.5g`.
    pub fn paper_exact() -> Self {
        ZernikeParams {
            model: EdgeModel::RampPaper,
            angle: AngleRule::PaperArctan,
            step_reference: StepReference::PaperGrey,
            ..ZernikeParams::default()
        }
    }

    /// The traditional Zernike operator (step model, atan2).
    pub fn step_model() -> Self {
        ZernikeParams {
            model: EdgeModel::Step,
            ..ZernikeParams::default()
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        if self.mask_size < 3 || self.mask_size > 15 || self.mask_size.is_multiple_of(2) {
            return Err(Error::invalid(
                "zernike.mask_size",
                self.mask_size,
                "an odd integer in [3, 15]",
            ));
        }
        check::in_range("zernike.ramp_width", self.ramp_width, 1e-3, 0.6)?;
        check::non_negative("zernike.min_step_factor", self.min_step_factor)?;
        check::in_range(
            "zernike.offset_limit",
            self.offset_limit,
            0.0,
            self.mask_size as f64,
        )
    }

    /// The step threshold for Otsu grey level `g` and background `b`.
    pub fn min_step(&self, g: f64, background: f64) -> f64 {
        match self.step_reference {
            StepReference::Contrast => self.min_step_factor * (g - background).max(0.0),
            StepReference::PaperGrey => self.min_step_factor * g,
        }
    }
}

/// `G(t) = 3·asin t + (5t − 2t³)·√(1 − t²)` (corrected eq. 7), `t` clamped to ±1.
pub fn ramp_g(t: f64) -> f64 {
    let t = t.clamp(-1.0, 1.0);
    3.0 * t.asin() + (5.0 * t - 2.0 * t * t * t) * (1.0 - t * t).max(0.0).sqrt()
}

/// `Z'11 / k` of the ramp model (corrected eq. 7).
pub fn ramp_z11(l: f64, w: f64) -> f64 {
    (ramp_g(l + w) - ramp_g(l - w)) / (24.0 * w)
}

/// `Z'20 / k` of the ramp model (eq. 8).
pub fn ramp_z20(l: f64, w: f64) -> f64 {
    let p = |t: f64| (1.0 - t * t).max(0.0).powf(2.5);
    (p(l - w) - p(l + w)) / (15.0 * w)
}

/// The printed inversion eq. (13) of eq. (11); `None` when its discriminant is negative.
pub fn paper_offset(ratio: f64, w: f64) -> Option<f64> {
    let w2 = w * w;
    let disc = (w2 - 1.0) * (w2 - 1.0) - 2.0 * w2 * ratio;
    (disc >= 0.0).then(|| (1.0 - w2 - disc.sqrt()) / w2)
}

/// The three moments of one window: `M_u = Re Z11`, `M_v = −Im Z11`, `Z20`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments {
    /// `Σ f·u` over the unit disc.
    pub mu: f64,
    /// `Σ f·v` over the unit disc (v downwards).
    pub mv: f64,
    /// `Σ f·(2u² + 2v² − 1)` over the unit disc.
    pub z20: f64,
}

/// One sub-pixel edge point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgePoint {
    /// Sub-pixel column, in samples of the image the moments were taken on.
    pub x: f64,
    /// Sub-pixel row.
    pub y: f64,
    /// Signed edge offset `l` in unit-disc units.
    pub l: f64,
    /// Step height `k` in grey levels.
    pub k: f64,
    /// Unit normal `(cos φ, sin φ)` towards the bright side (image
    /// coordinates); the angle itself is [`EdgePoint::phi`].
    pub normal: (f64, f64),
}

impl EdgePoint {
    /// Normal angle `φ`, radians, towards the bright side (image coordinates).
    /// Computed on request: the pipeline needs only the unit normal.
    pub fn phi(&self) -> f64 {
        self.normal.1.atan2(self.normal.0)
    }
}

/// Why a candidate did not become an edge point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// No gradient in the window, or the model cannot be inverted.
    Degenerate,
    /// `k` below the step threshold.
    Step,
    /// `|l|` beyond the offset limit.
    Offset,
    /// The window does not fit inside the image.
    Border,
}

/// Uniform-in-ratio inversion table of the exact ramp model.
#[derive(Clone, Debug, PartialEq)]
struct RampTable {
    r0: f64,
    inv_dr: f64,
    l: Vec<f64>,
    z11: Vec<f64>,
}

impl RampTable {
    fn new(w: f64) -> RampTable {
        const N: usize = 4096;
        // Far beyond the offset filter, inside the model's domain |l| + w ≤ 1.
        let lmax = (1.0 - w - 1e-6).min(0.75);
        let ratio = |l: f64| ramp_z20(l, w) / ramp_z11(l, w);
        let (r0, r1) = (ratio(-lmax), ratio(lmax));
        let dr = (r1 - r0) / (N - 1) as f64;
        let mut l = Vec::with_capacity(N);
        let mut z11 = Vec::with_capacity(N);
        let mut guess = -lmax;
        for i in 0..N {
            let target = r0 + i as f64 * dr;
            // Safeguarded Newton from the previous entry (ρ is increasing on
            // [−lmax, lmax]): a bisection step whenever Newton leaves the bracket.
            let (mut a, mut b) = (-lmax, lmax);
            let mut x = guess.clamp(a, b);
            for _ in 0..60 {
                let f = ratio(x) - target;
                if f < 0.0 {
                    a = x;
                } else {
                    b = x;
                }
                let h = 1e-7;
                let d = (ratio((x + h).min(lmax)) - ratio((x - h).max(-lmax))) / (2.0 * h);
                let mut xn = x - f / d;
                if !(xn > a && xn < b) {
                    xn = 0.5 * (a + b);
                }
                let done = (xn - x).abs() < 1e-14 || b - a < 1e-14;
                x = xn;
                if done {
                    break;
                }
            }
            guess = x;
            l.push(x);
            z11.push(ramp_z11(x, w));
        }
        RampTable {
            r0,
            inv_dr: 1.0 / dr,
            l,
            z11,
        }
    }

    /// `(l, Z'11/k)` for a ratio, `None` outside the table.
    #[inline]
    fn lookup(&self, ratio: f64) -> Option<(f64, f64)> {
        let t = (ratio - self.r0) * self.inv_dr;
        if !(t >= 0.0) || t > (self.l.len() - 1) as f64 {
            return None;
        }
        let i = (t as usize).min(self.l.len() - 2);
        let f = t - i as f64;
        Some((
            self.l[i] + f * (self.l[i + 1] - self.l[i]),
            self.z11[i] + f * (self.z11[i + 1] - self.z11[i]),
        ))
    }
}

/// One quadrant of mask weights, `[dy][dx]` for offsets `0..=3` from the centre.
type Quadrant = [[f32; 4]; 4];

/// The Zernike edge operator: masks, inversion table and filters.
#[derive(Clone, Debug, PartialEq)]
pub struct ZernikeDetector {
    params: ZernikeParams,
    n: usize,
    mu: Vec<f32>,
    mv: Vec<f32>,
    m20: Vec<f32>,
    /// Quadrant weights for the N = 7 fast path, indexed `[dy][dx]` for
    /// `dx, dy ∈ 0..=3` (offsets from the window centre): `M_u` (its mirror images
    /// give `M_v`) and `M_20`.
    m7: Option<(Quadrant, Quadrant)>,
    table: Option<RampTable>,
}

impl ZernikeDetector {
    /// Builds the masks (and the inversion table for [`EdgeModel::RampExact`]).
    pub fn new(params: &ZernikeParams) -> Result<Self, Error> {
        params.validate()?;
        let n = params.mask_size;
        let (mu, mv, m20) = masks(n);
        let table =
            (params.model == EdgeModel::RampExact).then(|| RampTable::new(params.ramp_width));
        let m7 = (n == 7).then(|| {
            let q = |m: &[f64], dx: usize, dy: usize| m[(dy + 3) * 7 + dx + 3] as f32;
            (
                std::array::from_fn(|dy| std::array::from_fn(|dx| q(&mu, dx, dy))),
                std::array::from_fn(|dy| std::array::from_fn(|dx| q(&m20, dx, dy))),
            )
        });
        Ok(ZernikeDetector {
            params: params.clone(),
            n,
            mu: mu.iter().map(|&v| v as f32).collect(),
            mv: mv.iter().map(|&v| v as f32).collect(),
            m20: m20.iter().map(|&v| v as f32).collect(),
            m7,
            table,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ZernikeParams {
        &self.params
    }

    /// Half the mask size, `(N − 1)/2`: the distance an edge point must keep
    /// from the image border.
    pub fn half(&self) -> usize {
        self.n / 2
    }

    /// The masks `(M_u, M_v, M_20)`, row-major `N × N`.
    pub fn masks(&self) -> (&[f32], &[f32], &[f32]) {
        (&self.mu, &self.mv, &self.m20)
    }

    /// The moments of the window centred on sample `(u, v)`; `None` if the
    /// window leaves the image.
    #[inline]
    pub fn moments(&self, img: &Plane<f32>, u: usize, v: usize) -> Option<Moments> {
        let c = self.n / 2;
        if u < c || v < c || u + c >= img.width || v + c >= img.height {
            return None;
        }
        if self.m7.is_some() {
            return Some(self.moments7(img, u, v));
        }
        let n = self.n;
        let (mut a, mut b, mut z) = (0.0f32, 0.0f32, 0.0f32);
        for j in 0..n {
            let row = &img.row(v + j - c)[u - c..u - c + n];
            let (ku, kv, kz) = (
                &self.mu[j * n..(j + 1) * n],
                &self.mv[j * n..(j + 1) * n],
                &self.m20[j * n..(j + 1) * n],
            );
            for i in 0..n {
                let f = row[i];
                a += ku[i] * f;
                b += kv[i] * f;
                z += kz[i] * f;
            }
        }
        Some(Moments {
            mu: a as f64,
            mv: b as f64,
            z20: z as f64,
        })
    }

    /// The N = 7 fast path of [`ZernikeDetector::moments`], folding the window
    /// by the masks' symmetries (`M_u` odd in x and even in y, `M_v` its
    /// transpose, `M_20` even in both): 34 products instead of 147. The window is
    /// known to fit.
    #[inline]
    fn moments7(&self, img: &Plane<f32>, u: usize, v: usize) -> Moments {
        let (wu, w20) = self.m7.as_ref().expect("N = 7");
        let w = img.width;
        let base = (v - 3) * w + (u - 3);
        // The seven rows as fixed-size arrays: after unrolling every index below
        // is a constant, so there is no per-sample bounds or overflow check.
        let rows: [&[f32; 7]; 7] = std::array::from_fn(|j| {
            let s = base + j * w;
            img.data[s..s + 7].try_into().expect("7 samples")
        });
        // f(dx, dy) with dx, dy ∈ −3..=3 is rows[3 + dy][3 + dx].
        let (mut a, mut b) = (0f32, 0f32);
        let mut z = w20[0][0] * rows[3][3];
        for k in 1..4 {
            // On the axes.
            let (px, nx, py, ny) = (
                rows[3][3 + k],
                rows[3][3 - k],
                rows[3 + k][3],
                rows[3 - k][3],
            );
            a += wu[0][k] * (px - nx);
            b += wu[0][k] * (py - ny);
            z += w20[0][k] * (px + nx) + w20[k][0] * (py + ny);
        }
        for dy in 1..4 {
            for dx in 1..4 {
                let (p, q) = (rows[3 + dy][3 + dx], rows[3 + dy][3 - dx]);
                let (r, s) = (rows[3 - dy][3 + dx], rows[3 - dy][3 - dx]);
                a += wu[dy][dx] * ((p - q) + (r - s));
                // M_v(dx, dy) = M_u(dy, dx).
                b += wu[dx][dy] * ((p - r) + (q - s));
                z += w20[dy][dx] * ((p + q) + (r + s));
            }
        }
        Moments {
            mu: a as f64,
            mv: b as f64,
            z20: z as f64,
        }
    }

    /// Turns the moments of the window at sample `(u, v)` into an edge point,
    /// applying the filters of eq. (25) with step threshold `min_step`.
    pub fn edge(&self, m: Moments, u: f64, v: f64, min_step: f64) -> Result<EdgePoint, Rejection> {
        // (cos φ, sin φ) without trigonometry for atan2; φ itself only on
        // request (`EdgePoint::phi`).
        let (c, s, z11) = match self.params.angle {
            AngleRule::Atan2 => {
                let r = (m.mu * m.mu + m.mv * m.mv).sqrt();
                (m.mu / r, m.mv / r, r)
            }
            AngleRule::PaperArctan => {
                let phi = if m.mu == 0.0 {
                    std::f64::consts::FRAC_PI_2.copysign(m.mv)
                } else {
                    (m.mv / m.mu).atan()
                };
                let (s, c) = phi.sin_cos();
                (c, s, m.mu * c + m.mv * s)
            }
        };
        if !(z11.abs() > 0.0) || !z11.is_finite() || !m.z20.is_finite() {
            return Err(Rejection::Degenerate);
        }
        let ratio = m.z20 / z11;
        let w = self.params.ramp_width;
        let (l, k) = match self.params.model {
            EdgeModel::RampExact => {
                let table = self.table.as_ref().ok_or(Rejection::Degenerate)?;
                // A negative Z'11 (printed arctan) flips l and makes k < 0: the
                // step filter below rejects it, as in the printed pipeline.
                let (l, f11) = table.lookup(ratio).ok_or(Rejection::Offset)?;
                (l, z11 / f11)
            }
            EdgeModel::RampPaper => {
                let l = paper_offset(ratio, w).ok_or(Rejection::Degenerate)?;
                if l.abs() >= 1.0 {
                    return Err(Rejection::Offset);
                }
                (l, 3.0 * z11 / (2.0 * (1.0 - l * l).powf(1.5)))
            }
            EdgeModel::Step => {
                let l = ratio;
                if l.abs() >= 1.0 {
                    return Err(Rejection::Offset);
                }
                (l, 3.0 * z11 / (2.0 * (1.0 - l * l).powf(1.5)))
            }
        };
        if !(k >= min_step) {
            return Err(Rejection::Step);
        }
        if l.abs() > self.params.offset_limit / self.n as f64 {
            return Err(Rejection::Offset);
        }
        let scale = self.n as f64 * l * 0.5;
        Ok(EdgePoint {
            x: u + scale * c,
            y: v + scale * s,
            l,
            k,
            normal: (c, s),
        })
    }

    /// Moments and edge in one call, at integer sample `(u, v)`.
    pub fn detect(
        &self,
        img: &Plane<f32>,
        u: usize,
        v: usize,
        min_step: f64,
    ) -> Result<EdgePoint, Rejection> {
        let m = self.moments(img, u, v).ok_or(Rejection::Border)?;
        self.edge(m, u as f64, v as f64, min_step)
    }
}

/// The `N × N` masks of `M_u = ∫u`, `M_v = ∫v`, `M_20 = ∫(2u² + 2v² − 1)` over
/// each sample's overlap with the unit disc (unit-disc area units).
pub fn masks(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    const STEPS: usize = 4000;
    let c = (n as f64 - 1.0) * 0.5;
    let s = 2.0 / n as f64;
    let mut mu = vec![0.0; n * n];
    let mut mv = vec![0.0; n * n];
    let mut m20 = vec![0.0; n * n];
    for i in 0..n {
        let u0 = (i as f64 - c - 0.5) * s;
        let du = s / STEPS as f64;
        for step in 0..STEPS {
            let u = u0 + (step as f64 + 0.5) * du;
            if u.abs() >= 1.0 {
                continue;
            }
            let half = (1.0 - u * u).sqrt();
            for j in 0..n {
                let v0 = (j as f64 - c - 0.5) * s;
                let lo = v0.max(-half);
                let hi = (v0 + s).min(half);
                if hi <= lo {
                    continue;
                }
                let idx = j * n + i;
                mu[idx] += u * (hi - lo) * du;
                mv[idx] += 0.5 * (hi * hi - lo * lo) * du;
                m20[idx] += ((2.0 * u * u - 1.0) * (hi - lo)
                    + 2.0 / 3.0 * (hi * hi * hi - lo * lo * lo))
                    * du;
            }
        }
    }
    // Impose the exact symmetries (the quadrature breaks them at the 1e-7 level):
    // M_u odd in x, even in y; M_v = M_uᵀ; M_20 even in x and y and symmetric.
    let at = |m: &[f64], i: usize, j: usize| m[j * n + i];
    let r = n - 1;
    let mut su = vec![0.0; n * n];
    let mut s20 = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            let odd = (at(&mu, i, j) - at(&mu, r - i, j) + at(&mu, i, r - j)
                - at(&mu, r - i, r - j)
                + at(&mv, j, i)
                - at(&mv, j, r - i)
                + at(&mv, r - j, i)
                - at(&mv, r - j, r - i))
                / 8.0;
            su[j * n + i] = odd;
            s20[j * n + i] = (at(&m20, i, j)
                + at(&m20, r - i, j)
                + at(&m20, i, r - j)
                + at(&m20, r - i, r - j)
                + at(&m20, j, i)
                + at(&m20, r - j, i)
                + at(&m20, j, r - i)
                + at(&m20, r - j, r - i))
                / 8.0;
        }
    }
    let sv = (0..n * n).map(|k| su[(k % n) * n + k / n]).collect();
    (su, sv, s20)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight ramp edge (eq. 4) of step `k` over background `h`, with normal
    /// angle `phi` and signed offset `l` (unit-disc units) from the window
    /// centre at sample (cx, cy), pixel-integrated by `ss × ss` supersampling.
    fn ramp_image(
        size: usize,
        cx: f64,
        cy: f64,
        phi: f64,
        l_px: f64,
        half_w_px: f64,
    ) -> Plane<f32> {
        let (s, c) = phi.sin_cos();
        let mut p = Plane::with_size(size, size);
        let ss = 16;
        for y in 0..size {
            for x in 0..size {
                let mut acc = 0.0;
                for sy in 0..ss {
                    for sx in 0..ss {
                        let px = x as f64 - 0.5 + (sx as f64 + 0.5) / ss as f64;
                        let py = y as f64 - 0.5 + (sy as f64 + 0.5) / ss as f64;
                        let d = (px - cx) * c + (py - cy) * s - l_px;
                        let t = if half_w_px > 0.0 {
                            ((d + half_w_px) / (2.0 * half_w_px)).clamp(0.0, 1.0)
                        } else if d > 0.0 {
                            1.0
                        } else {
                            0.0
                        };
                        acc += t;
                    }
                }
                p.set(x, y, (20.0 + 200.0 * acc / (ss * ss) as f64) as f32);
            }
        }
        p
    }

    #[test]
    fn masks_integrate_the_unit_disc() {
        let (mu, mv, m20) = masks(7);
        // ∫(2ρ² − 1) and ∫u, ∫v over the disc vanish.
        let s20: f64 = m20.iter().sum();
        assert!(s20.abs() < 1e-6, "Σ M20 = {s20}");
        assert!(mu.iter().sum::<f64>().abs() < 1e-9 && mv.iter().sum::<f64>().abs() < 1e-9);
        // Columns 4..7 cover u > 1/7: ∫∫ u = (2/3)(1 − 1/49)^{3/2} (the (2/N)² area factor is in).
        let right: f64 = (0..7)
            .flat_map(|j| (4..7).map(move |i| j * 7 + i))
            .map(|k| mu[k])
            .sum();
        let expect = 2.0 / 3.0 * (1.0f64 - 1.0 / 49.0).powf(1.5);
        assert!((right - expect).abs() < 1e-6, "{right} vs {expect}");
        // ∫(2ρ² − 1) over u > 1/7 is the step-model Z20 at l = 1/7: (2/3)·l·(1 − l²)^{3/2}.
        let right20: f64 = (0..7)
            .flat_map(|j| (4..7).map(move |i| j * 7 + i))
            .map(|k| m20[k])
            .sum();
        assert!((right20 - expect / 7.0).abs() < 1e-6, "{right20}");
        // Symmetry: M_v is M_u transposed (imposed after the quadrature).
        for j in 0..7 {
            for i in 0..7 {
                assert!(
                    (mu[j * 7 + i] - mv[i * 7 + j]).abs() < 3e-7,
                    "{}",
                    mu[j * 7 + i] - mv[i * 7 + j]
                );
            }
        }
    }

    #[test]
    fn model_limits_and_oddness() {
        // w → 0 reproduces eqs. (9)/(10).
        for l in [-0.5, -0.1, 0.0, 0.2, 0.6] {
            let a = ramp_z11(l, 1e-5);
            let b = ramp_z20(l, 1e-5);
            let e = 2.0 / 3.0 * (1.0f64 - l * l).powf(1.5);
            assert!((a - e).abs() < 1e-8, "{l}");
            assert!((b - l * e).abs() < 1e-8, "{l}");
        }
        // The exact ratio is odd, the printed eq. (11) is not.
        let w = 0.332;
        let r = |l: f64| ramp_z20(l, w) / ramp_z11(l, w);
        assert!((r(0.2) + r(-0.2)).abs() < 1e-12);
        let p = |l: f64| l * (1.0 - (1.0 + l / 2.0) * w * w);
        assert!((p(0.2) + p(-0.2)).abs() > 1e-3);
        // Eq. (13) inverts eq. (11).
        for l in [-0.3, -0.05, 0.1, 0.25] {
            assert!((paper_offset(p(l), w).unwrap() - l).abs() < 1e-12);
        }
        // The table inverts the exact ratio.
        let t = RampTable::new(w);
        for l in [-0.4, -0.2, -0.01, 0.0, 0.13, 0.3] {
            let (li, f11) = t.lookup(r(l)).unwrap();
            assert!((li - l).abs() < 1e-7, "{l}: {li}");
            assert!((f11 - ramp_z11(l, w)).abs() < 1e-7);
        }
    }

    /// Edge recovery on a ramp edge rendered with the model's own ramp width.
    /// Returns (offset error in samples, k estimate) for each model.
    fn recover(model: EdgeModel, phi: f64, l_unit: f64) -> (f64, f64) {
        let n = 7usize;
        let w = 0.332;
        let half_w_px = w * n as f64 / 2.0;
        let size = 15;
        let (cx, cy) = (7.0, 7.0);
        let l_px = l_unit * n as f64 / 2.0;
        let img = ramp_image(size, cx, cy, phi, l_px, half_w_px);
        let det = ZernikeDetector::new(&ZernikeParams {
            model,
            offset_limit: 7.0,
            ..ZernikeParams::default()
        })
        .unwrap();
        let e = det.detect(&img, 7, 7, 0.0).unwrap();
        // Distance of the found point from the true edge line, along the normal.
        let (s, c) = phi.sin_cos();
        let d = (e.x - cx) * c + (e.y - cy) * s - l_px;
        let dphi = (e.phi() - phi + 3.0 * std::f64::consts::PI)
            .rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        assert!(dphi.abs() < 0.01, "phi {} vs {phi}", e.phi());
        (d, e.k)
    }

    #[test]
    fn straight_ramp_edge_bias_table() {
        // Offsets across the filter band |l| ≤ √2/7 = 0.202 and beyond, at 0° and 30°.
        println!(
            "edge-offset bias (samples of the up-sampled image), ramp edge w = 0.332, k = 200"
        );
        println!(
            "{:>6} {:>7} {:>10} {:>10} {:>10}",
            "phi", "l", "exact", "printed", "step"
        );
        let mut worst = [0.0f64; 3];
        let mut asym = [0.0f64; 3];
        for phi_deg in [0.0f64, 30.0, 135.0] {
            let phi = phi_deg.to_radians();
            for l in [-0.4, -0.2, -0.1, 0.0, 0.1, 0.2, 0.4] {
                let e = recover(EdgeModel::RampExact, phi, l);
                let p = recover(EdgeModel::RampPaper, phi, l);
                let s = recover(EdgeModel::Step, phi, l);
                println!(
                    "{phi_deg:>6.0} {l:>7.2} {:>10.4} {:>10.4} {:>10.4}   k: {:.1} {:.1} {:.1}",
                    e.0, p.0, s.0, e.1, p.1, s.1
                );
                if l.abs() <= 0.21 {
                    worst[0] = worst[0].max(e.0.abs());
                    worst[1] = worst[1].max(p.0.abs());
                    worst[2] = worst[2].max(s.0.abs());
                }
                if l > 0.0 {
                    let (em, pm, sm) = (
                        recover(EdgeModel::RampExact, phi, -l),
                        recover(EdgeModel::RampPaper, phi, -l),
                        recover(EdgeModel::Step, phi, -l),
                    );
                    asym[0] = asym[0].max((e.0 + em.0).abs());
                    asym[1] = asym[1].max((p.0 + pm.0).abs());
                    asym[2] = asym[2].max((s.0 + sm.0).abs());
                }
                // Within the band, k of the ramp model is within 3 % of the rendered step
                // (mask discretisation).
                if l.abs() <= 0.21 {
                    assert!((e.1 - 200.0).abs() < 6.0, "k = {}", e.1);
                }
            }
        }
        println!(
            "worst |bias| within the filter band |l| ≤ √2/7: exact {:.4}, printed {:.4}, step {:.4}",
            worst[0], worst[1], worst[2]
        );
        println!(
            "worst |e(l) + e(−l)| (oddness): exact {:.5}, printed {:.5}, step {:.5}",
            asym[0], asym[1], asym[2]
        );
        // The exact inversion is odd in l (the printed eq. 11 is not), and beats the
        // printed and the step model; what remains (≈ 5 % of the offset) is the
        // discretisation of the 7×7 masks on pixel-integrated data.
        assert!(worst[0] < 0.045, "{worst:?}");
        assert!(
            worst[0] < worst[1] && worst[0] < worst[2] / 2.0,
            "{worst:?}"
        );
        assert!(asym[0] < 1e-3 && asym[1] > 0.01, "{asym:?}");
    }

    #[test]
    fn fast_path_matches_general_loop() {
        let img = ramp_image(15, 7.0, 7.0, 0.7, 0.4, 1.1);
        let det = ZernikeDetector::new(&ZernikeParams::default()).unwrap();
        let fast = det.moments(&img, 6, 8).unwrap();
        // The general loop, by hand.
        let (mu, mv, m20) = det.masks();
        let (mut a, mut b, mut z) = (0.0f64, 0.0f64, 0.0f64);
        for j in 0..7 {
            for i in 0..7 {
                let f = img.get(6 + i - 3, 8 + j - 3) as f64;
                a += mu[j * 7 + i] as f64 * f;
                b += mv[j * 7 + i] as f64 * f;
                z += m20[j * 7 + i] as f64 * f;
            }
        }
        assert!(
            (fast.mu - a).abs() < 1e-3 && (fast.mv - b).abs() < 1e-3 && (fast.z20 - z).abs() < 1e-3
        );
        assert!(det.moments(&img, 2, 8).is_none() && det.moments(&img, 12, 8).is_none());
    }

    #[test]
    fn paper_arctan_rejects_half_the_directions() {
        let det = ZernikeDetector::new(&ZernikeParams {
            angle: AngleRule::PaperArctan,
            ..ZernikeParams::default()
        })
        .unwrap();
        let ok = ZernikeDetector::new(&ZernikeParams::default()).unwrap();
        let mut kept = (0, 0);
        for deg in (0..360).step_by(15) {
            let img = ramp_image(15, 7.0, 7.0, (deg as f64).to_radians(), 0.3, 1.162);
            kept.0 += det.detect(&img, 7, 7, 50.0).is_ok() as usize;
            kept.1 += ok.detect(&img, 7, 7, 50.0).is_ok() as usize;
        }
        assert_eq!(kept.1, 24);
        assert!(kept.0 <= 13, "arctan kept {}", kept.0);
    }
}
