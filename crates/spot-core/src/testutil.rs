//! Test helpers shared by the tests of the detector (`detect`) and of the
//! estimators (`baselines`), a leaf so that both can use it: a tiny seeded RNG,
//! pixel-integrated Gaussian rendering and the numerical Cramér–Rao bound. (The
//! simulator proper lives in `sim`; these tests must not depend on it.) And
//! [`real_data`], the one way a unit test finds the real camera frames.

use crate::image::{Image, Pixel};
use crate::math::gauss_pixel_fraction;
use nalgebra::SMatrix;

/// xorshift64* with a Box–Muller normal generator. Deterministic for a seed.
pub struct TestRng {
    state: u64,
    spare: Option<f64>,
}

impl TestRng {
    pub fn new(seed: u64) -> Self {
        // SplitMix64 scramble so that small seeds give unrelated streams.
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        TestRng {
            state: z | 1,
            spare: None,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.state = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }

    /// Poisson by inversion for small means, normal approximation above 50
    /// (only used for a realistic-looking noise texture, not for statistics).
    pub fn poisson(&mut self, lambda: f64) -> f64 {
        if lambda <= 0.0 {
            return 0.0;
        }
        if lambda > 50.0 {
            return (lambda + lambda.sqrt() * self.normal()).round().max(0.0);
        }
        let l = (-lambda).exp();
        let mut k = 0.0;
        let mut p = 1.0;
        loop {
            p *= self.uniform();
            if p <= l {
                return k;
            }
            k += 1.0;
        }
    }
}

/// A circular pixel-integrated Gaussian spot: mean value of pixel (i, j).
#[derive(Clone, Copy, Debug)]
pub struct GaussSpot {
    pub x: f64,
    pub y: f64,
    pub amplitude: f64,
    pub sigma: f64,
}

impl GaussSpot {
    /// Mean DN above background of pixel `(i, j)`: A·2πσ²·ΔΦx·ΔΦy.
    pub fn pixel(&self, i: f64, j: f64) -> f64 {
        self.amplitude
            * 2.0
            * std::f64::consts::PI
            * self.sigma
            * self.sigma
            * gauss_pixel_fraction(i, self.x, self.sigma)
            * gauss_pixel_fraction(j, self.y, self.sigma)
    }
}

/// Renders `background + Σ spots + noise·N(0,1)` into a `w × h` float buffer.
pub fn render_f64(
    w: usize,
    h: usize,
    background: f64,
    spots: &[GaussSpot],
    noise: f64,
    rng: &mut TestRng,
) -> Vec<f64> {
    let mut out = vec![background; w * h];
    for s in spots {
        let r = (6.0 * s.sigma).ceil() as i64 + 1;
        let (cx, cy) = (s.x.round() as i64, s.y.round() as i64);
        for j in (cy - r).max(0)..(cy + r + 1).min(h as i64) {
            for i in (cx - r).max(0)..(cx + r + 1).min(w as i64) {
                out[j as usize * w + i as usize] += s.pixel(i as f64, j as f64);
            }
        }
    }
    if noise > 0.0 {
        for v in &mut out {
            *v += noise * rng.normal();
        }
    }
    out
}

/// Quantises a float buffer into pixels (round, clamp at 0 and at `full_scale`).
pub fn quantize<P: Pixel>(w: usize, h: usize, data: &[f64], full_scale: u32) -> Image<P> {
    let fs = full_scale.min(P::MAX_VALUE) as f64;
    Image::from_vec(
        w,
        h,
        data.iter()
            .map(|&v| P::from_f64_clamped(v.min(fs)))
            .collect(),
    )
    .expect("non-empty test image")
}

/// Numerical Cramér–Rao bound (σ_x, σ_y) for a circular pixel-integrated Gaussian
/// in a `w × h` window with additive white noise `s`, nuisance parameters
/// (A, b, σ) free: the inverse of the 5×5 Fisher matrix Σ ∂μ/∂θᵢ ∂μ/∂θⱼ / s².
/// Derivatives by central differences of the model itself (independent of the
/// fitter's analytic Jacobian).
pub fn crlb_circular(w: usize, h: usize, spot: &GaussSpot, s: f64) -> (f64, f64) {
    let model = |t: &[f64; 5], i: f64, j: f64| {
        GaussSpot {
            x: t[0],
            y: t[1],
            amplitude: t[2],
            sigma: t[4],
        }
        .pixel(i, j)
            + t[3]
    };
    let theta = [spot.x, spot.y, spot.amplitude, 0.0, spot.sigma];
    let steps = [1e-5, 1e-5, 1e-5 * spot.amplitude.abs().max(1.0), 1e-5, 1e-6];
    let mut fisher = SMatrix::<f64, 5, 5>::zeros();
    for j in 0..h {
        for i in 0..w {
            let mut d = [0.0; 5];
            for k in 0..5 {
                let mut tp = theta;
                let mut tm = theta;
                tp[k] += steps[k];
                tm[k] -= steps[k];
                d[k] = (model(&tp, i as f64, j as f64) - model(&tm, i as f64, j as f64))
                    / (2.0 * steps[k]);
            }
            for a in 0..5 {
                for b in 0..5 {
                    fisher[(a, b)] += d[a] * d[b] / (s * s);
                }
            }
        }
    }
    let cov = fisher.try_inverse().expect("Fisher matrix invertible");
    (cov[(0, 0)].sqrt(), cov[(1, 1)].sqrt())
}

/// Summary statistics of a set of errors.
#[derive(Clone, Copy, Debug)]
pub struct ErrStats {
    pub n: usize,
    pub bias: f64,
    pub std: f64,
    pub rmse: f64,
}

impl ErrStats {
    pub fn of(errors: &[f64]) -> Self {
        let n = errors.len();
        let nf = n.max(1) as f64;
        let bias = errors.iter().sum::<f64>() / nf;
        let var = errors.iter().map(|e| (e - bias) * (e - bias)).sum::<f64>() / (nf - 1.0).max(1.0);
        let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / nf).sqrt();
        ErrStats {
            n,
            bias,
            std: var.sqrt(),
            rmse,
        }
    }

    /// Standard error of the bias.
    pub fn bias_se(&self) -> f64 {
        self.std / (self.n.max(1) as f64).sqrt()
    }
}

/// `../shared/data/real/<name>` beside the repository, if it is there.
///
/// When it is not, the test is skipped visibly: a `SKIPPED (reason)` line goes
/// straight to stderr (past the test harness's capture) and `None` is returned,
/// so the caller returns early. With `SPOT_REQUIRE_REAL_DATA=1` (CI, `.ci/run`)
/// a missing folder panics instead: there the data must be present and the
/// test must run.
pub fn real_data(name: &str) -> Option<std::path::PathBuf> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/real");
    let dir = root.join(name);
    if dir.is_dir() {
        return Some(dir);
    }
    let reason = format!("real-data folder {} not found", dir.display());
    if real_data_required() {
        panic!("{reason}, and SPOT_REQUIRE_REAL_DATA=1 requires it");
    }
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED ({reason})");
    None
}

/// Whether `SPOT_REQUIRE_REAL_DATA` is set to anything but empty or `0`.
pub fn real_data_required() -> bool {
    std::env::var("SPOT_REQUIRE_REAL_DATA").is_ok_and(|v| !v.is_empty() && v != "0")
}
