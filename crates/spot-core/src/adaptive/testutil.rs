//! Test-only scene helpers for the adaptive path: a tiny seeded RNG, an
//! over-exposed disc renderer and the disc's numerical Cramér–Rao bound.
//! (The full simulator lives in `sim`; these keep the stage tests self-contained.)

use crate::image::{Image, Pixel};
use crate::math::norm_cdf;

/// xorshift64* with Box–Muller normals.
#[derive(Clone, Debug)]
pub struct DiscRng(u64, Option<f64>);

impl DiscRng {
    pub fn new(seed: u64) -> Self {
        // SplitMix64 scrambles small seeds.
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        DiscRng((z ^ (z >> 31)) | 1, None)
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.1.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let t = 2.0 * std::f64::consts::PI * self.uniform();
        self.1 = Some(r * t.sin());
        r * t.cos()
    }
}

/// An over-exposed LED disc: top-hat of `diameter` blurred by a Gaussian edge
/// of `edge_sigma`, `plateau` DN above the background (may exceed full scale).
#[derive(Clone, Copy, Debug)]
pub struct Disc {
    pub x: f64,
    pub y: f64,
    pub diameter: f64,
    pub edge_sigma: f64,
    pub plateau: f64,
}

/// Supersampling per pixel axis.
const SS: usize = 8;

impl Disc {
    /// Mean signal of pixel `(px, py)` above the background: the profile
    /// `plateau·Φ((R − r)/σ_b)` averaged over the pixel by 8×8 midpoint sampling.
    pub fn pixel(&self, px: i64, py: i64) -> f64 {
        let r = self.diameter * 0.5;
        let inv = 1.0 / self.edge_sigma;
        let mut acc = 0.0;
        for sy in 0..SS {
            let y = py as f64 - 0.5 + (sy as f64 + 0.5) / SS as f64 - self.y;
            for sx in 0..SS {
                let x = px as f64 - 0.5 + (sx as f64 + 0.5) / SS as f64 - self.x;
                acc += norm_cdf((r - (x * x + y * y).sqrt()) * inv);
            }
        }
        self.plateau * acc / (SS * SS) as f64
    }

    /// Half-side of the square of pixels the disc touches.
    pub fn reach(&self) -> i64 {
        (self.diameter * 0.5 + 6.0 * self.edge_sigma + 2.0).ceil() as i64
    }
}

/// Noise-free mean image (background + discs), before clipping.
pub fn mean_image(w: usize, h: usize, discs: &[Disc], background: f64) -> Vec<f64> {
    let mut m = vec![background; w * h];
    for d in discs {
        let (cx, cy, k) = (d.x.round() as i64, d.y.round() as i64, d.reach());
        for py in (cy - k).max(0)..=(cy + k).min(h as i64 - 1) {
            for px in (cx - k).max(0)..=(cx + k).min(w as i64 - 1) {
                m[py as usize * w + px as usize] += d.pixel(px, py);
            }
        }
    }
    m
}

/// Renders discs with additive Gaussian noise of std `noise`, rounding and
/// clipping at `saturation`.
pub fn render<P: Pixel>(
    w: usize,
    h: usize,
    discs: &[Disc],
    background: f64,
    noise: f64,
    saturation: u32,
    rng: &mut DiscRng,
) -> Image<P> {
    let m = mean_image(w, h, discs, background);
    let data: Vec<P> = m
        .iter()
        .map(|&v| {
            let v = v + noise * rng.normal();
            P::from_f64_clamped(v.min(saturation as f64))
        })
        .collect();
    Image::from_vec(w, h, data).expect("non-empty")
}

/// Numerical CRLB (std, px) of the x position of one disc with additive noise
/// `noise` (plus the 1/12 DN² of rounding) and clipping at `saturation` above
/// a background `background`: Fisher information `Σ (∂μ_p/∂x)² / s²` with the
/// derivative of the clipped mean (zero on clipped pixels). Ignores the
/// censoring information of pixels whose mean is just below saturation.
pub fn crlb_x(d: &Disc, background: f64, noise: f64, saturation: f64) -> f64 {
    let h = 1e-4;
    let (cx, cy, k) = (d.x.round() as i64, d.y.round() as i64, d.reach());
    let var = noise * noise + 1.0 / 12.0;
    let (mut plus, mut minus) = (*d, *d);
    plus.x += h;
    minus.x -= h;
    let mut fisher = 0.0;
    for py in cy - k..=cy + k {
        for px in cx - k..=cx + k {
            let a = (background + plus.pixel(px, py)).min(saturation);
            let b = (background + minus.pixel(px, py)).min(saturation);
            let g = (a - b) / (2.0 * h);
            fisher += g * g / var;
        }
    }
    1.0 / fisher.sqrt()
}

/// Summary statistics of errors.
#[derive(Clone, Copy, Debug)]
pub struct Stats {
    pub bias: f64,
    pub std: f64,
    pub rmse: f64,
    pub n: usize,
}

pub fn stats(errors: &[f64]) -> Stats {
    let n = errors.len();
    let m = errors.iter().sum::<f64>() / n as f64;
    let var = errors.iter().map(|e| (e - m).powi(2)).sum::<f64>() / (n as f64 - 1.0).max(1.0);
    let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
    Stats {
        bias: m,
        std: var.sqrt(),
        rmse,
        n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unclipped_crlb_matches_formula() {
        // NOTES: var ≥ 2σ_b s² / (√π R H²) for an unclipped disc.
        let d = Disc {
            x: 20.3,
            y: 19.8,
            diameter: 12.0,
            edge_sigma: 0.8,
            plateau: 200.0,
        };
        let s = 3.0;
        let num = crlb_x(&d, 10.0, s, f64::INFINITY);
        let var_s = s * s + 1.0 / 12.0;
        // Pixel integration widens the edge: σ_eff² = σ_b² + 1/12.
        let se = (0.64f64 + 1.0 / 12.0).sqrt();
        let ana = (2.0 * se * var_s / (std::f64::consts::PI.sqrt() * 6.0 * 200.0 * 200.0)).sqrt();
        assert!(
            (num / ana - 1.0).abs() < 0.03,
            "numeric {num} analytic {ana}"
        );
    }
}
