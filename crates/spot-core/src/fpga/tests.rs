//! Scene-level tests of the FPGA path: accuracy against the Cramér–Rao bound,
//! f64 vs fixed-point agreement, the bit-width audit, tracking. (Speed is
//! measured by the criterion bench `benches/paper2.rs`, never asserted here.)
//!
//! Scenes are rendered here (pixel-integrated Gaussians via
//! [`crate::math::gauss_pixel_fraction`], seeded noise from a tiny test RNG),
//! so these tests do not depend on the simulator (`crate::sim`). Accuracy is always bias, std and RMSE
//! over uniformly random sub-pixel positions, x and y errors pooled, and RMSE
//! against the CRLB of the 6×6 window (amplitude, background and σ free).

use super::*;
use crate::fpga::datapath::audit::Audit;
use crate::fpga::fixed::fit::{FixedFitConfig, FixedFitInput, fit_fixed};
use crate::fpga::lut::Tables;
use crate::fpga::surface_fit::tests::{SplitMixRng, gauss_value};
use crate::geom::Point;
use crate::geom::Rect;
use crate::image::Image;
use crate::locator::{Locator, SequenceLocator};
use crate::spot::{Detections, Flags};
use crate::trace::Trace;

/// A frame of Gaussian spots on a flat background with additive Gaussian noise.
pub(crate) struct GaussScene {
    pub width: usize,
    pub height: usize,
    /// x, y, peak amplitude above the background.
    pub spots: Vec<(f64, f64, f64)>,
    pub sigma: f64,
    pub background: f64,
    pub noise: f64,
}

impl GaussScene {
    fn values(&self, rng: &mut SplitMixRng) -> Vec<f64> {
        let (w, h) = (self.width, self.height);
        let mut v = vec![self.background; w * h];
        if self.noise > 0.0 {
            for p in v.iter_mut() {
                *p += self.noise * rng.normal();
            }
        }
        let r = (6.0 * self.sigma).ceil() as i64;
        for &(x, y, a) in &self.spots {
            let (cx, cy) = (x.round() as i64, y.round() as i64);
            for py in (cy - r).max(0)..=(cy + r).min(h as i64 - 1) {
                for px in (cx - r).max(0)..=(cx + r).min(w as i64 - 1) {
                    v[py as usize * w + px as usize] +=
                        gauss_value(px as f64, py as f64, x, y, a, 0.0, self.sigma);
                }
            }
        }
        v
    }

    /// The noisy values before rounding and clipping, row-major.
    pub fn render_f64(&self, rng: &mut SplitMixRng) -> Vec<f64> {
        self.values(rng)
    }

    /// Rounded and clipped to 8 bits.
    pub fn render_u8(&self, rng: &mut SplitMixRng) -> Image<u8> {
        let v = self.values(rng);
        Image::from_vec(
            self.width,
            self.height,
            v.iter()
                .map(|&p| p.round().clamp(0.0, 255.0) as u8)
                .collect(),
        )
        .expect("non-empty scene")
    }

    /// Rounded and clipped to `[0, max]` in 16-bit storage.
    pub fn render_u16(&self, rng: &mut SplitMixRng, max: f64) -> Image<u16> {
        let v = self.values(rng);
        Image::from_vec(
            self.width,
            self.height,
            v.iter()
                .map(|&p| p.round().clamp(0.0, max) as u16)
                .collect(),
        )
        .expect("non-empty scene")
    }
}

/// The CRLB σ_x of a pixel-integrated Gaussian (peak `a`, width `sigma`) in the
/// `n × n` window with top-left pixel `(x0, y0)`, additive noise `s` plus the
/// 1/12 DN² of rounding; x, y, amplitude, background and σ free.
pub(crate) fn crlb_window(
    x: f64,
    y: f64,
    a: f64,
    sigma: f64,
    s: f64,
    x0: i64,
    y0: i64,
    n: i64,
) -> f64 {
    let var = s * s + 1.0 / 12.0;
    let th = [x, y, a, 0.0, sigma];
    let h = [1e-5, 1e-5, 1e-4 * a.max(1.0), 1e-4, 1e-5];
    let mut f = nalgebra::Matrix5::<f64>::zeros();
    for j in 0..n {
        for i in 0..n {
            let (px, py) = ((x0 + i) as f64, (y0 + j) as f64);
            let mut d = [0.0; 5];
            for k in 0..5 {
                let (mut tp, mut tm) = (th, th);
                tp[k] += h[k];
                tm[k] -= h[k];
                let fp = gauss_value(px, py, tp[0], tp[1], tp[2], tp[3], tp[4]);
                let fm = gauss_value(px, py, tm[0], tm[1], tm[2], tm[3], tm[4]);
                d[k] = (fp - fm) / (2.0 * h[k]);
            }
            for p in 0..5 {
                for q in 0..5 {
                    f[(p, q)] += d[p] * d[q] / var;
                }
            }
        }
    }
    f.try_inverse()
        .map(|c| c[(0, 0)].sqrt())
        .unwrap_or(f64::NAN)
}

/// The CRLB of the 6×6 window centred on the spot (columns ⌊x⌋ − 2 ..= ⌊x⌋ + 3).
fn crlb6(x: f64, y: f64, a: f64, sigma: f64, s: f64) -> f64 {
    crlb_window(
        x,
        y,
        a,
        sigma,
        s,
        x.floor() as i64 - 2,
        y.floor() as i64 - 2,
        6,
    )
}

/// (bias, std, RMSE).
pub(crate) fn stats(e: &[f64]) -> (f64, f64, f64) {
    let n = e.len() as f64;
    let mean = e.iter().sum::<f64>() / n;
    let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let rmse = (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    (mean, sd, rmse)
}

/// Errors and counts of one method over one scenario.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tally {
    pub errors: Vec<f64>,
    pub truths: usize,
    pub found: usize,
    pub fallbacks: usize,
    pub extra: usize,
    /// Σ CRLB² over the spots it was computed for, and their number.
    pub crlb2: f64,
    pub crlb_n: usize,
}

impl Tally {
    /// Matches every truth to the nearest spot within 1.5 px.
    fn add(&mut self, det: &Detections, truths: &[(f64, f64, f64)]) {
        let mut used = vec![false; det.spots.len()];
        for &(x, y, _) in truths {
            self.truths += 1;
            let t = Point::new(x, y);
            let best = det
                .spots
                .iter()
                .enumerate()
                .filter(|(i, s)| !used[*i] && s.center().distance(t) < 1.5)
                .min_by(|a, b| {
                    a.1.center()
                        .distance(t)
                        .total_cmp(&b.1.center().distance(t))
                });
            if let Some((i, s)) = best {
                used[i] = true;
                self.found += 1;
                self.fallbacks += usize::from(s.flags.contains(Flags::FALLBACK));
                self.errors.push(s.x - x);
                self.errors.push(s.y - y);
            }
        }
        self.extra += used.iter().filter(|u| !**u).count();
    }

    fn crlb(&self) -> f64 {
        (self.crlb2 / self.crlb_n.max(1) as f64).sqrt()
    }

    fn row(&self, label: &str) -> String {
        let (b, s, r) = stats(&self.errors);
        let c = self.crlb();
        format!(
            "{label:<24} bias {b:+.4}  std {s:.4}  RMSE {r:.4}  CRLB6x6 {c:.4}  RMSE/CRLB {:.3}  found {}/{}  fallback {:.2}%  extra {}",
            r / c,
            self.found,
            self.truths,
            100.0 * self.fallbacks as f64 / self.found.max(1) as f64,
            self.extra
        )
    }
}

/// The paper-2 SNR scene: `grid²` σ = 2 spots of peak 100 on 80 (8-bit), one per
/// 32×32 cell (sparse, as paper 2 assumes: the frame median is the background) at uniformly random sub-pixel positions; SNR = 20·log10(A/s).
fn snr_frame(
    rng: &mut SplitMixRng,
    snr: f64,
    grid: usize,
) -> (Image<u8>, Vec<(f64, f64, f64)>, f64) {
    let (a, b) = (100.0, 80.0);
    let noise = a / 10f64.powf(snr / 20.0);
    let spots: Vec<(f64, f64, f64)> = (0..grid * grid)
        .map(|k| {
            (
                ((k % grid) * 32 + 15) as f64 + rng.uniform(),
                ((k / grid) * 32 + 15) as f64 + rng.uniform(),
                a,
            )
        })
        .collect();
    let scene = GaussScene {
        width: grid * 32,
        height: grid * 32,
        spots: spots.clone(),
        sigma: 2.0,
        background: b,
        noise,
    };
    (scene.render_u8(rng), spots, noise)
}

const SNRS: [f64; 5] = [15.0, 17.5, 20.0, 22.5, 25.0];

/// Runs several locators over the same frames of the SNR scene.
fn snr_sweep(locs: &mut [&mut dyn Locator], snr: f64, frames: usize, seed: u64) -> Vec<Tally> {
    let mut rng = SplitMixRng::new(seed);
    let mut tallies = vec![Tally::default(); locs.len()];
    for _ in 0..frames {
        let (img, truths, noise) = snr_frame(&mut rng, snr, 4);
        let crlbs: Vec<f64> = if tallies[0].crlb_n < 320 {
            truths
                .iter()
                .map(|&(x, y, a)| crlb6(x, y, a, 2.0, noise))
                .collect()
        } else {
            Vec::new()
        };
        for (loc, t) in locs.iter_mut().zip(tallies.iter_mut()) {
            let det = loc.locate(img.view().into(), None).expect("locate");
            t.add(&det, &truths);
            for c in &crlbs {
                t.crlb2 += c * c;
                t.crlb_n += 1;
            }
        }
    }
    tallies
}

#[test]
fn default_is_unbiased_and_within_1_3_crlb_at_every_snr() {
    // 480 frames × 16 spots × 2 axes = 15 360 errors per SNR: the standard error of
    // the bias is ≤ 0.0016 px even at 15 dB, so |bias| ≤ 0.005 is a real test.
    let mut r = FpgaReference::new(FpgaParams::default()).unwrap();
    let mut f = FpgaFixed::new(FpgaParams::default()).unwrap();
    for (k, &snr) in SNRS.iter().enumerate() {
        let t = snr_sweep(&mut [&mut r, &mut f], snr, 480, 100 + k as u64);
        for (name, tally) in ["reference", "fixed"].iter().zip(&t) {
            println!("{}", tally.row(&format!("{name} {snr:4.1} dB")));
            let (bias, _, rmse) = stats(&tally.errors);
            // At 15 dB (A/s = 5.6) one spot in 10⁴ comes out as a > 1.5 px fallback.
            assert!(
                tally.found * 1000 >= tally.truths * 999,
                "{name} {snr} dB: found {}/{}",
                tally.found,
                tally.truths
            );
            assert!(
                tally.extra * 1000 <= tally.truths,
                "{name} {snr} dB: {} extra spots",
                tally.extra
            );
            assert!(bias.abs() <= 0.005, "{name} {snr} dB: bias {bias}");
            assert!(
                rmse / tally.crlb() <= 1.3,
                "{name} {snr} dB: RMSE/CRLB {}",
                rmse / tally.crlb()
            );
        }
    }
}

#[test]
fn paper_exact_lands_above_the_bound() {
    let mut paper = FpgaReference::new(FpgaParams::paper_exact()).unwrap();
    let mut default = FpgaReference::new(FpgaParams::default()).unwrap();
    for (k, &snr) in SNRS.iter().enumerate() {
        let t = snr_sweep(&mut [&mut paper, &mut default], snr, 160, 200 + k as u64);
        println!("{}", t[0].row(&format!("paper_exact {snr:4.1} dB")));
        println!("{}", t[1].row(&format!("default     {snr:4.1} dB")));
        let (_, _, rp) = stats(&t[0].errors);
        let (_, _, rd) = stats(&t[1].errors);
        assert!(
            rp > rd,
            "{snr} dB: the printed fit is worse than the corrected one ({rp} vs {rd})"
        );
    }
    // Table 1's metric: the std of repeated measurements of one fixed position,
    // in a sequence (eq. 19 makes the weights flat after the first frame). The
    // paper's 0.037 / 0.017 px at 22.5 / 25 dB lie below the CRLB; this literal
    // reading of the printed method does not get there (printed, not asserted).
    let (a, b, x, y) = (100.0, 80.0, 40.4, 40.3);
    for &snr in &[20.0, 25.0] {
        let noise = a / 10f64.powf(snr / 20.0);
        let crlb = crlb6(x, y, a, 2.0, noise);
        for (name, params) in [
            ("paper_exact", FpgaParams::paper_exact()),
            ("default", FpgaParams::default()),
        ] {
            let mut m = FpgaReference::new(params).unwrap();
            let mut rng = SplitMixRng::new(7);
            let mut xs = Vec::new();
            for _ in 0..200 {
                let img = GaussScene {
                    width: 80,
                    height: 80,
                    spots: vec![(x, y, a)],
                    sigma: 2.0,
                    background: b,
                    noise,
                }
                .render_u8(&mut rng);
                let d = m.process_frame(img.view().into(), None).unwrap();
                if let Some(s) = d
                    .spots
                    .iter()
                    .find(|s| s.center().distance(Point::new(x, y)) < 1.5)
                {
                    xs.push(s.x - x);
                }
            }
            let (bias, sd, _) = stats(&xs);
            println!(
                "static {name:<11} {snr:4.1} dB: std {sd:.4} (CRLB {crlb:.4}, ratio {:.2}), bias {bias:+.4}, n {}",
                sd / crlb,
                xs.len()
            );
            if name == "default" {
                assert!(
                    sd / crlb > 0.85,
                    "an unbiased estimator cannot beat the bound: {sd} vs {crlb}"
                );
            }
        }
    }
}

/// Matches two detections spot by spot (nearest within 0.5 px) and returns the
/// largest coordinate difference; panics when a spot has no partner.
fn max_difference(a: &Detections, b: &Detections) -> f64 {
    assert_eq!(a.len(), b.len(), "same number of spots");
    let mut worst: f64 = 0.0;
    for p in &a.spots {
        let q = b
            .spots
            .iter()
            .min_by(|u, v| {
                u.center()
                    .distance(p.center())
                    .total_cmp(&v.center().distance(p.center()))
            })
            .expect("non-empty");
        assert!(
            q.center().distance(p.center()) < 0.5,
            "{:?} has no partner",
            p.center()
        );
        assert_eq!(
            p.flags.contains(Flags::FALLBACK),
            q.flags.contains(Flags::FALLBACK)
        );
        worst = worst.max((p.x - q.x).abs()).max((p.y - q.y).abs());
    }
    worst
}

/// The stated fixed-vs-f64 tolerance: 2 LSB of the `pos` output (2 · 2⁻¹⁰ px).
/// ½ LSB is the final round-half-up to 10 fraction bits; the rest covers what
/// the upstream quantisation moves the centre: the sample `y` (13 fraction
/// bits, ±2⁻¹⁴ on ln values whose noise is ≥ 0.05), the 1-D weights (8-bit
/// exponent table, ≤ 0.3 % relative — weights change the estimator, not its
/// mean) and the 22-fraction-bit solver — measured at ≤ 1 LSB.
const FIXED_TOL: f64 = 2.0 / 1024.0;

#[test]
fn fixed_agrees_with_reference_on_every_spot() {
    let mut r = FpgaReference::new(FpgaParams::default()).unwrap();
    let mut f = FpgaFixed::new(FpgaParams::default()).unwrap();
    let mut worst: f64 = 0.0;
    let mut n = 0;
    let mut rng = SplitMixRng::new(31);
    // Single frames of the SNR scene.
    for k in 0..100 {
        let (img, _, _) = snr_frame(&mut rng, SNRS[k % 5], 4);
        let (a, b) = (
            r.locate(img.view().into(), None).unwrap(),
            f.locate(img.view().into(), None).unwrap(),
        );
        worst = worst.max(max_difference(&a, &b));
        n += a.len();
    }
    // 12-bit small spots in u16 storage and the flicker scene.
    let mut p12 = FpgaParams::default();
    p12.stream.input_bits = Some(12);
    let mut r12 = FpgaReference::new(p12.clone()).unwrap();
    let mut f12 = FpgaFixed::new(p12).unwrap();
    for k in 0..40 {
        let spots = (0..9)
            .map(|j| {
                (
                    ((j % 3) * 24 + 12) as f64 + rng.uniform(),
                    ((j / 3) * 24 + 12) as f64 + rng.uniform(),
                    2900.0,
                )
            })
            .collect();
        let sigma = 1.0 + 0.25 * (k % 4) as f64;
        let img = GaussScene {
            width: 72,
            height: 72,
            spots,
            sigma,
            background: 240.0,
            noise: 30.0,
        }
        .render_u16(&mut rng, 4095.0);
        let (a, b) = (
            r12.locate(img.view().into(), None).unwrap(),
            f12.locate(img.view().into(), None).unwrap(),
        );
        worst = worst.max(max_difference(&a, &b));
        n += a.len();
    }
    for _ in 0..40 {
        let (img, _) = flicker_frame(&mut rng, 20.0);
        let (a, b) = (
            r.locate(img.view().into(), None).unwrap(),
            f.locate(img.view().into(), None).unwrap(),
        );
        worst = worst.max(max_difference(&a, &b));
        n += a.len();
    }
    // A sequence with moving spots: the predictions must agree too (same ROIs).
    let (mut rs, mut fs) = (
        FpgaReference::new(FpgaParams::default()).unwrap(),
        FpgaFixed::new(FpgaParams::default()).unwrap(),
    );
    for k in 0..40 {
        let t = k as f64;
        let spots = vec![
            (20.0 + 0.7 * t, 30.0 + 0.3 * t, 100.0),
            (60.0 - 0.4 * t, 70.0 + 0.02 * t * t, 100.0),
        ];
        let img = GaussScene {
            width: 96,
            height: 96,
            spots,
            sigma: 2.0,
            background: 80.0,
            noise: 8.0,
        }
        .render_u8(&mut rng);
        let (a, b) = (
            rs.process_frame(img.view().into(), None).unwrap(),
            fs.process_frame(img.view().into(), None).unwrap(),
        );
        worst = worst.max(max_difference(&a, &b));
        n += a.len();
        for (p, q) in a.spots.iter().zip(&b.spots) {
            if let (Some(pp), Some(qp)) = (p.predicted, q.predicted) {
                assert!(pp.distance(qp) < 0.01, "predictions {pp:?} vs {qp:?}");
            }
        }
    }
    println!(
        "fixed vs f64 over {n} spots: worst {worst:.5} px = {:.2} LSB (tolerance {FIXED_TOL})",
        worst * 1024.0
    );
    assert!(worst <= FIXED_TOL, "{worst}");
    assert_eq!(f.audit().total_overflows(), 0);
}

#[test]
fn paper_preset_fixed_vs_f64_distribution() {
    // Without validity checks and with nearly flat weights, an ill-conditioned
    // fit (Δ → 0) amplifies every rounding; report the distribution.
    let mut r = FpgaReference::new(FpgaParams::paper_exact()).unwrap();
    let mut f = FpgaFixed::new(FpgaParams::paper_exact()).unwrap();
    let mut rng = SplitMixRng::new(41);
    let mut d = Vec::new();
    for k in 0..100 {
        let (img, _, _) = snr_frame(&mut rng, SNRS[k % 5], 4);
        let (a, b) = (
            r.locate(img.view().into(), None).unwrap(),
            f.locate(img.view().into(), None).unwrap(),
        );
        for p in &a.spots {
            if let Some(q) = b
                .spots
                .iter()
                .find(|q| q.center().distance(p.center()) < 0.5)
            {
                d.push((p.x - q.x).abs().max((p.y - q.y).abs()));
            }
        }
    }
    d.sort_by(f64::total_cmp);
    let within = d.iter().filter(|v| **v <= FIXED_TOL).count() as f64 / d.len() as f64;
    println!(
        "paper preset: {} spots, median {:.5} px, 99th percentile {:.5} px, max {:.5} px, within tolerance {:.2}%",
        d.len(),
        d[d.len() / 2],
        d[d.len() * 99 / 100],
        d[d.len() - 1],
        100.0 * within
    );
    assert!(within >= 0.99, "{within}");
}

/// The flicker scene (paper 2 Fig. 9 / Table 3): centre grey value uniform in
/// 180..230 per spot on a background of 60, σ = 2; noise set from the mean
/// amplitude (145) and the SNR.
fn flicker_frame(rng: &mut SplitMixRng, snr: f64) -> (Image<u8>, Vec<(f64, f64, f64)>) {
    let b = 60.0;
    let noise = 145.0 / 10f64.powf(snr / 20.0);
    let spots: Vec<(f64, f64, f64)> = (0..16)
        .map(|k| {
            let centre = 180.0 + 50.0 * rng.uniform();
            // Peak of the continuous profile such that the centre pixel (spot at
            // the pixel centre) reads `centre`: the pixel-integrated peak is
            // 0.9405 of the continuous one at σ = 2.
            (
                ((k % 4) * 32 + 15) as f64 + rng.uniform(),
                ((k / 4) * 32 + 15) as f64 + rng.uniform(),
                (centre - b) / 0.9405,
            )
        })
        .collect();
    let img = GaussScene {
        width: 128,
        height: 128,
        spots: spots.clone(),
        sigma: 2.0,
        background: b,
        noise,
    }
    .render_u8(rng);
    (img, spots)
}

#[test]
fn flicker_scene_centre_grey_180_to_230() {
    let mut r = FpgaReference::new(FpgaParams::default()).unwrap();
    let mut paper = FpgaReference::new(FpgaParams::paper_exact()).unwrap();
    for (k, &snr) in SNRS.iter().enumerate() {
        let mut rng = SplitMixRng::new(300 + k as u64);
        let (mut td, mut tp) = (Tally::default(), Tally::default());
        let noise = 145.0 / 10f64.powf(snr / 20.0);
        for _ in 0..400 {
            let (img, truths) = flicker_frame(&mut rng, snr);
            if td.crlb_n < 320 {
                for &(x, y, a) in &truths {
                    let c = crlb6(x, y, a, 2.0, noise);
                    td.crlb2 += c * c;
                    td.crlb_n += 1;
                }
                tp.crlb2 = td.crlb2;
                tp.crlb_n = td.crlb_n;
            }
            td.add(&r.locate(img.view().into(), None).unwrap(), &truths);
            tp.add(&paper.locate(img.view().into(), None).unwrap(), &truths);
        }
        println!("{}", td.row(&format!("flicker default {snr:4.1}")));
        println!("{}", tp.row(&format!("flicker paper   {snr:4.1}")));
        let (bias, _, rmse) = stats(&td.errors);
        assert!(
            td.found * 1000 >= td.truths * 999,
            "{snr}: found {}/{}",
            td.found,
            td.truths
        );
        // The peak pixels clip at 255 in noise at low SNR; they are left out of the
        // log fit, which costs efficiency (not bias).
        assert!(bias.abs() <= 0.005, "{snr}: bias {bias}");
        assert!(rmse / td.crlb() <= 1.3, "{snr}: {}", rmse / td.crlb());
    }
}

/// Runs the reference over frames of 16 small spots (σ, peak `a` on `b`, noise
/// `s`; 12-bit data in u16 storage when `bits == 12`).
fn small_spot_tally(bits: u32, sigma: f64, seed: u64) -> Tally {
    small_spot_tally_with(FpgaParams::default(), bits, sigma, seed)
}

fn small_spot_tally_with(mut params: FpgaParams, bits: u32, sigma: f64, seed: u64) -> Tally {
    params.stream.input_bits = Some(bits);
    let mut r = FpgaReference::new(params).unwrap();
    let (a, b, s, max) = if bits == 8 {
        (180.0, 15.0, 3.0, 255.0)
    } else {
        (2900.0, 240.0, 30.0, 4095.0)
    };
    let mut rng = SplitMixRng::new(seed);
    let mut t = Tally::default();
    for _ in 0..60 {
        let spots: Vec<(f64, f64, f64)> = (0..16)
            .map(|j| {
                (
                    ((j % 4) * 24 + 12) as f64 + rng.uniform(),
                    ((j / 4) * 24 + 12) as f64 + rng.uniform(),
                    a,
                )
            })
            .collect();
        let scene = GaussScene {
            width: 96,
            height: 96,
            spots: spots.clone(),
            sigma,
            background: b,
            noise: s,
        };
        let det = if bits == 8 {
            r.locate(scene.render_u8(&mut rng).view().into(), None)
                .unwrap()
        } else {
            r.locate(scene.render_u16(&mut rng, max).view().into(), None)
                .unwrap()
        };
        if t.crlb_n < 160 {
            for &(x, y, a) in &spots {
                let c = crlb6(x, y, a, sigma, s);
                t.crlb2 += c * c;
                t.crlb_n += 1;
            }
        }
        t.add(&det, &spots);
    }
    t
}

#[test]
fn small_spots_4_to_7_px_at_8_and_12_bit() {
    // Paper 2 §3.1.2: real spots of Ø 4–7 px. Two readings of "diameter": the 1/e²
    // diameter 4σ (σ = 1 … 1.75), and 6σ as for the simulated "radius 6" spots
    // (σ = 0.67 … 1.17). 8-bit: peak 180 on 15, noise 3 DN (SNR 35.6 dB); 12-bit:
    // peak 2900 on 240, noise 30 DN (39.7 dB).
    for bits in [8u32, 12] {
        for (k, dia) in [4.0f64, 5.0, 6.0, 7.0].into_iter().enumerate() {
            for (conv, sigma) in [("4σ", dia / 4.0), ("6σ", dia / 6.0)] {
                let t = small_spot_tally(bits, sigma, 500 + k as u64 + 10 * bits as u64);
                println!(
                    "{}",
                    t.row(&format!("{bits}-bit Ø{dia} = {conv} (σ {sigma:.2})"))
                );
                let (bias, _, rmse) = stats(&t.errors);
                assert!(
                    t.found * 100 >= t.truths * 95,
                    "{bits}-bit Ø{dia} {conv}: found {}/{}",
                    t.found,
                    t.truths
                );
                assert!(bias.abs() <= 0.005, "{bits}-bit Ø{dia} {conv}: bias {bias}");
                assert!(
                    rmse <= 0.05,
                    "{bits}-bit Ø{dia} {conv}: RMSE {rmse} (paper: ≤ 0.05 px)"
                );
                assert!(
                    rmse / t.crlb() <= 1.3,
                    "{bits}-bit Ø{dia} {conv}: RMSE/CRLB {}",
                    rmse / t.crlb()
                );
            }
        }
    }
    // NOTES item 5: eq. (1)'s all-nine test misses spots under ~3 px. σ = 0.5
    // (Ø 3 px at 6σ): the corner pixels of the core are at 0.1 of the peak, so
    // no window has nine (or six) pixels above T; the default's four of nine at
    // a peak finds most of them (and the real undersampled stars of
    // tetra3-starfield).
    let t = small_spot_tally(8, 0.5, 599);
    println!("{}", t.row("8-bit σ 0.50 (former detector limit)"));
    assert!(
        t.found * 10 >= t.truths * 8,
        "σ 0.5 spots with four of nine pixels above T at a peak: {}/{}",
        t.found,
        t.truths
    );
    let mut strict = FpgaParams::default();
    strict.candidate.min_count = 9;
    strict.candidate.peak_count = 9;
    let t = small_spot_tally_with(strict, 8, 0.5, 599);
    println!("{}", t.row("8-bit σ 0.50, all nine (eq. 1)"));
    assert!(
        t.found * 2 < t.truths,
        "eq. (1)'s limit stays visible with min_count = 9: {}/{}",
        t.found,
        t.truths
    );
}

#[test]
fn static_spot_200_frames_kalman_jitter() {
    // Paper 2 Fig. 5: 200 frames of one fixed spot; peak-to-peak of the filtered
    // position vs the raw (fit) one. Paper: −63.3 %.
    let (a, b, x, y) = (100.0, 80.0, 50.3, 40.7);
    for (kp, kv) in [(1u32, 2u32), (3, 6)] {
        let mut params = FpgaParams::default();
        params.kalman.kp_shift = kp;
        params.kalman.kv_shift = kv;
        let theory = params.kalman.noise_gain().sqrt();
        let mut m = FpgaFixed::new(params).unwrap();
        let mut rng = SplitMixRng::new(77);
        let (mut raw, mut filt) = (Vec::new(), Vec::new());
        for _ in 0..200 {
            let img = GaussScene {
                width: 100,
                height: 80,
                spots: vec![(x, y, a)],
                sigma: 2.0,
                background: b,
                noise: 10.0,
            }
            .render_u8(&mut rng);
            let d = m.process_frame(img.view().into(), None).unwrap();
            assert_eq!(d.len(), 1);
            let s = &d.spots[0];
            assert_eq!(s.id, 0, "one track for the whole sequence");
            raw.push(Point::new(s.x, s.y));
            filt.push(s.filtered.unwrap());
        }
        let settle = 20;
        let pp = |v: &[Point], f: fn(&Point) -> f64| {
            let it = || v[settle..].iter().map(f);
            it().fold(f64::MIN, f64::max) - it().fold(f64::MAX, f64::min)
        };
        let sd = |v: &[Point], f: fn(&Point) -> f64| {
            let e: Vec<f64> = v[settle..].iter().map(f).collect();
            stats(&e).1
        };
        for (axis, f) in [
            ("x", (|p: &Point| p.x) as fn(&Point) -> f64),
            ("y", |p: &Point| p.y),
        ] {
            let (ppr, ppf) = (pp(&raw, f), pp(&filt, f));
            let ratio = sd(&filt, f) / sd(&raw, f);
            println!(
                "K_p=1/{} K_v=1/{} {axis}: peak-to-peak {ppr:.4} -> {ppf:.4} px ({:+.1} %), std ratio {ratio:.3} (alpha-beta theory {theory:.3})",
                1 << kp,
                1 << kv,
                100.0 * (ppf / ppr - 1.0)
            );
            // 180 settled frames pin the std ratio to ±0.12 for the quick default
            // gains; the slow 1/8, 1/64 filter has a correlation time of tens of
            // frames, so 200 frames only show that it smooths more.
            if kp == 1 {
                assert!((ratio - theory).abs() < 0.12, "{ratio} vs {theory}");
            } else {
                assert!(ratio < 0.6, "{ratio}");
            }
            assert!(ppf < ppr);
        }
    }
}

#[test]
fn moving_target_keeps_its_track_and_is_never_lost() {
    // Three spots accelerating across the frame, 25 dB, 80 frames.
    let mut m = FpgaReference::new(FpgaParams::default()).unwrap();
    let mut rng = SplitMixRng::new(88);
    let mut errs = Vec::new();
    let mut pred_err: f64 = 0.0;
    for k in 0..80 {
        let t = k as f64;
        let truths = vec![
            (20.0 + 1.2 * t + 0.005 * t * t, 30.0 + 0.5 * t, 100.0),
            (150.0 - 0.8 * t, 40.0 + 0.9 * t, 100.0),
            (90.0 + 3.0 * (t / 10.0).sin(), 120.0 - 0.6 * t, 100.0),
        ];
        let img = GaussScene {
            width: 200,
            height: 160,
            spots: truths.clone(),
            sigma: 2.0,
            background: 80.0,
            noise: 5.6,
        }
        .render_u8(&mut rng);
        let d = m.process_frame(img.view().into(), None).unwrap();
        assert_eq!(
            d.len(),
            3,
            "frame {k}: {:?}",
            d.spots.iter().map(|s| s.center()).collect::<Vec<_>>()
        );
        for (i, &(x, y, _)) in truths.iter().enumerate() {
            let s = d
                .spots
                .iter()
                .find(|s| s.center().distance(Point::new(x, y)) < 1.0)
                .unwrap_or_else(|| {
                    panic!("frame {k}: no spot near ({x:.2}, {y:.2}) in {:?}", d.spots)
                });
            assert_eq!(s.id, i as u32, "frame {k}: stable id");
            errs.push(s.x - x);
            errs.push(s.y - y);
            if k > 5 {
                let p = s.predicted.expect("tracked spots carry their prediction");
                pred_err = pred_err.max(p.distance(Point::new(x, y)));
                assert!(
                    !s.flags.contains(Flags::REACQUIRED),
                    "frame {k}: the prediction held"
                );
            }
        }
    }
    let (bias, sd, rmse) = stats(&errs);
    println!(
        "moving target: bias {bias:+.4} std {sd:.4} RMSE {rmse:.4}, worst prediction error {pred_err:.3} px"
    );
    assert!(rmse < 0.08 && pred_err < 1.0);
}

#[test]
fn jumps_are_reacquired_and_tracks_die() {
    let mut m = FpgaFixed::new(FpgaParams::default()).unwrap();
    let mut rng = SplitMixRng::new(5);
    let frame = |rng: &mut SplitMixRng, spots: Vec<(f64, f64, f64)>| {
        GaussScene {
            width: 120,
            height: 100,
            spots,
            sigma: 2.0,
            background: 80.0,
            noise: 5.0,
        }
        .render_u8(rng)
    };
    for _ in 0..3 {
        m.process_frame(
            frame(&mut rng, vec![(30.2, 40.6, 100.0)]).view().into(),
            None,
        )
        .unwrap();
    }
    // A 3-px jump: outside the 6×6 ROI, inside the gate → re-acquired, same id.
    let d = m
        .process_frame(
            frame(&mut rng, vec![(33.2, 40.6, 100.0)]).view().into(),
            None,
        )
        .unwrap();
    assert_eq!(d.len(), 1);
    assert_eq!(d.spots[0].id, 0);
    assert!(d.spots[0].flags.contains(Flags::REACQUIRED));
    assert!((d.spots[0].x - 33.2).abs() < 0.1);
    // The spot vanishes: the track coasts for max_missed frames, then dies; a new
    // spot elsewhere is a new track.
    for k in 0..3 {
        let d = m
            .process_frame(frame(&mut rng, vec![]).view().into(), None)
            .unwrap();
        assert!(d.is_empty());
        assert_eq!(m.stats().tracks, usize::from(k < 2));
    }
    let d = m
        .process_frame(
            frame(&mut rng, vec![(80.5, 60.5, 100.0)]).view().into(),
            None,
        )
        .unwrap();
    assert_eq!((d.len(), d.spots[0].id), (1, 1));
}

#[test]
fn a_full_track_table_never_drops_a_spot() {
    let mut p = FpgaParams::default();
    p.kalman.max_tracks = 2;
    let mut m = FpgaReference::new(p).unwrap();
    let mut rng = SplitMixRng::new(12);
    let spots = vec![
        (20.3, 20.6, 120.0),
        (60.1, 20.2, 120.0),
        (40.7, 50.4, 120.0),
    ];
    for k in 0..3 {
        let img = GaussScene {
            width: 80,
            height: 70,
            spots: spots.clone(),
            sigma: 2.0,
            background: 30.0,
            noise: 3.0,
        }
        .render_u8(&mut rng);
        let d = m.process_frame(img.view().into(), None).unwrap();
        assert_eq!(d.len(), 3, "frame {k}");
        assert_eq!(
            d.spots.iter().filter(|s| s.id == u32::MAX).count(),
            1,
            "frame {k}: one untracked spot"
        );
        assert_eq!(m.stats().tracks, 2);
    }
}

#[test]
fn one_dead_pixel_defeats_the_printed_test_not_the_relaxed_one() {
    // A small spot (σ = 1) whose centre pixel is dead (0).
    let mut rng = SplitMixRng::new(1);
    let mut img = GaussScene {
        width: 40,
        height: 40,
        spots: vec![(20.0, 20.0, 200.0)],
        sigma: 1.0,
        background: 20.0,
        noise: 2.0,
    }
    .render_u8(&mut rng);
    img.set(20, 20, 0);
    let mut strict = FpgaParams::default();
    strict.candidate.min_count = 9;
    strict.candidate.peak_count = 9;
    let found_strict = FpgaReference::new(strict)
        .unwrap()
        .locate(img.view().into(), None)
        .unwrap();
    let found_relaxed = FpgaReference::new(FpgaParams::default())
        .unwrap()
        .locate(img.view().into(), None)
        .unwrap();
    assert!(
        found_strict.is_empty(),
        "every 3×3 window of the core contains the dead pixel"
    );
    assert_eq!(found_relaxed.len(), 1);
}

#[test]
fn frames_without_spots_give_empty_results() {
    let mut r = FpgaReference::new(FpgaParams::default()).unwrap();
    let mut f = FpgaFixed::new(FpgaParams::default()).unwrap();
    let mut rng = SplitMixRng::new(2);
    let noise = GaussScene {
        width: 256,
        height: 256,
        spots: vec![],
        sigma: 2.0,
        background: 80.0,
        noise: 12.0,
    }
    .render_u8(&mut rng);
    let cases: Vec<Image<u8>> = vec![
        Image::filled(64, 64, 255),
        Image::filled(64, 64, 30),
        Image::filled(1, 1, 200),
        Image::filled(2, 50, 200),
        noise,
    ];
    for img in &cases {
        for loc in [&mut r as &mut dyn Locator, &mut f] {
            let d = loc.locate(img.view().into(), None).unwrap();
            assert!(
                d.is_empty(),
                "{}x{}: {:?}",
                img.width(),
                img.height(),
                d.spots
            );
        }
        let d = r.process_frame(img.view().into(), None).unwrap();
        assert!(d.is_empty());
    }
    // A saturated blob larger than max_extent is not a spot.
    let mut img = Image::<u8>::filled(128, 128, 20);
    for y in 20..80 {
        for x in 20..80 {
            img.set(x, y, 255);
        }
    }
    assert!(r.locate(img.view().into(), None).unwrap().is_empty());
}

#[test]
fn border_spots_are_flagged_not_lost() {
    let mut rng = SplitMixRng::new(4);
    let img = GaussScene {
        width: 48,
        height: 40,
        spots: vec![(1.6, 20.3, 150.0), (30.2, 38.4, 150.0)],
        sigma: 1.5,
        background: 20.0,
        noise: 3.0,
    }
    .render_u8(&mut rng);
    for loc in [
        &mut FpgaReference::new(FpgaParams::default()).unwrap() as &mut dyn Locator,
        &mut FpgaFixed::new(FpgaParams::default()).unwrap(),
    ] {
        let d = loc.locate(img.view().into(), None).unwrap();
        assert_eq!(d.len(), 2, "{:?}", d.spots);
        for s in &d.spots {
            assert!(s.flags.contains(Flags::BORDER), "{:?}", s);
            assert!(s.x.is_finite() && s.y.is_finite());
        }
    }
}

#[test]
fn trace_records_every_fpga_overlay() {
    let mut m = FpgaReference::new(FpgaParams::default()).unwrap();
    let mut rng = SplitMixRng::new(6);
    let scene = GaussScene {
        width: 64,
        height: 64,
        spots: vec![(30.3, 30.6, 120.0)],
        sigma: 2.0,
        background: 40.0,
        noise: 4.0,
    };
    let mut t = Trace::new();
    m.process_frame(scene.render_u8(&mut rng).view().into(), Some(&mut t))
        .unwrap();
    assert!(!t.fpga_candidates.is_empty());
    assert_eq!(t.nms_survivors.len(), 1);
    assert_eq!(t.fpga_rois, vec![Rect::new(28, 28, 6, 6)]);
    assert_eq!(t.kalman_predictions.len(), 1);
    assert!(t.find_threshold("fpga_threshold").is_some());
    let mut t2 = Trace::new();
    m.process_frame(scene.render_u8(&mut rng).view().into(), Some(&mut t2))
        .unwrap();
    assert_eq!(
        t2.rois_predicted.len(),
        1,
        "the second frame's ROI came from the prediction"
    );
}

#[test]
fn audit_no_overflow_on_paper2_scenes_and_worst_cases() {
    let mut total = Audit::new();
    // Paper-2 SNR scenes, single frames and sequences, both presets.
    for params in [FpgaParams::default(), FpgaParams::paper_exact()] {
        let mut f = FpgaFixed::new(params).unwrap();
        let mut rng = SplitMixRng::new(9);
        for k in 0..60 {
            let (img, _, _) = snr_frame(&mut rng, SNRS[k % 5], 4);
            f.locate(img.view().into(), None).unwrap();
            f.process_frame(img.view().into(), None).unwrap();
        }
        total.merge(f.audit());
    }
    // 16-bit input scaled to an 8-bit stream, and a full 16-bit stream with a
    // near-full-scale spot.
    for stream_bits in [Some(8), None] {
        let mut p = FpgaParams::default();
        p.stream.stream_bits = stream_bits;
        let mut f = FpgaFixed::new(p).unwrap();
        let mut rng = SplitMixRng::new(10);
        for _ in 0..10 {
            let spots = vec![(20.3, 20.8, 60000.0), (50.5, 40.1, 20000.0)];
            let img = GaussScene {
                width: 80,
                height: 64,
                spots,
                sigma: 1.5,
                background: 3000.0,
                noise: 300.0,
            }
            .render_u16(&mut rng, 65535.0);
            assert_eq!(f.locate(img.view().into(), None).unwrap().len(), 2);
            f.process_frame(img.view().into(), None).unwrap();
        }
        total.merge(f.audit());
    }
    // The worst-case ROIs straight into the fit: all full scale and all zero, on
    // 8- and 16-bit streams, both models, any background, any previous κ.
    let tables = Tables::default();
    let window =
        roi_fifo::place(10 << 8, 10 << 8, &roi_fifo::FitRoiParams::default(), 64, 64).unwrap();
    let fits = [
        surface_fit::SurfaceFitParams::default(),
        surface_fit::SurfaceFitParams::paper_exact(),
    ];
    let run = |roi: &[u32], bits: u32, audit: &mut Audit| {
        let fs = (1u32 << bits) - 1;
        let mut outs = Vec::new();
        for fit in &fits {
            let cfg = FixedFitConfig::new(fit, bits);
            // The ring plane can extrapolate outside [0, fs], to [−0.441, 1.441]·fs
            // (`local_background::tests`): those extremes, and the middle.
            let fs = fs as i32;
            for bg in [-fs * 45 / 100, 0, fs / 2, fs, fs * 145 / 100] {
                let bgs = [bg; 36];
                for prev in [None, Some(cfg.kappa_lo as i64), Some(cfg.kappa_hi as i64)] {
                    let input = FixedFitInput {
                        pixels: roi,
                        window,
                        seed_q: (10 << 8, 10 << 8),
                        background: &bgs,
                        saturation: fs as u32,
                        prev_kappa: prev,
                    };
                    let mark = audit.total_overflows();
                    let out = fit_fixed(&input, &cfg, &tables, audit, None);
                    outs.push((out, audit.total_overflows() != mark));
                }
            }
        }
        outs
    };
    for bits in [8u32, 16] {
        let fs = (1u32 << bits) - 1;
        for roi in [vec![fs; 36], vec![0; 36]] {
            for (out, _) in run(&roi, bits, &mut total) {
                assert!(
                    out.flags.contains(Flags::FALLBACK),
                    "a flat ROI has no maximum"
                );
            }
        }
    }
    let report = total.report();
    println!("{report}");
    if let Some(d) = report.row("ldl_d") {
        println!(
            "smallest pivot D: {:.6}",
            d.min_raw as f64 / (1u64 << 22) as f64
        );
    }
    assert_eq!(report.overflows(), 0, "{:?}", total.first_overflow());
    // Adversarial ROIs (checkerboard, ramp, impulse) may drive an unchecked
    // paper-mode centre past ±2048 px: that saturates, and must never be silent.
    let mut adversarial = Audit::new();
    for bits in [8u32, 16] {
        let fs = (1u32 << bits) - 1;
        let rois: Vec<Vec<u32>> = vec![
            (0..36)
                .map(|k| if (k % 6 + k / 6) % 2 == 0 { fs } else { 0 })
                .collect(),
            (0..36).map(|k| (k as u32 * fs) / 35).collect(),
            (0..36).map(|k| if k == 14 { fs } else { 0 }).collect(),
        ];
        for roi in &rois {
            for (out, clipped) in run(roi, bits, &mut adversarial) {
                if clipped {
                    assert!(
                        out.flags
                            .contains(Flags::FIXED_POINT_CLIPPED | Flags::FALLBACK),
                        "{:?}",
                        out.flags
                    );
                }
            }
        }
    }
    let rows: Vec<String> = adversarial
        .report()
        .rows
        .iter()
        .filter(|r| r.overflows > 0)
        .map(|r| format!("{} ({} values clipped)", r.signal, r.overflows))
        .collect();
    println!("adversarial ROIs: saturated signals, all flagged: {rows:?}");
}

#[test]
fn docs_table_mirrors_the_declared_signals() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/fpga-datapath.md");
    let doc =
        std::fs::read_to_string(path).expect("docs/fpga-datapath.md is part of the repository");
    let rows: Vec<(String, String, String)> = doc
        .lines()
        .filter(|l| l.starts_with("| `"))
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (cells.len() > 5).then(|| {
                (
                    cells[1].trim_matches('`').to_string(),
                    cells[3].trim_matches('`').to_string(),
                    cells[5].to_string(),
                )
            })
        })
        .collect();
    let signals = crate::fpga::datapath::signals::SIGNALS;
    assert_eq!(rows.len(), signals.len(), "one table row per signal");
    for (row, s) in rows.iter().zip(signals) {
        assert_eq!(row.0, s.name);
        assert_eq!(row.1, s.format.to_string(), "{}", s.name);
        assert_eq!(row.2, s.round.name(), "{}", s.name);
    }
}

mod no_panic {
    use super::*;
    use proptest::prelude::*;

    fn params(variant: u8, lanes: usize, size: usize, min_count: u8) -> FpgaParams {
        let mut p = if variant.is_multiple_of(2) {
            FpgaParams::default()
        } else {
            FpgaParams::paper_exact()
        };
        p.stream.lanes = lanes;
        p.roi.size = size;
        p.candidate.min_count = min_count;
        if variant >= 2 {
            p.candidate.threshold = candidate::Threshold::Global(u32::from(variant) * 20);
            p.fit.model = if variant.is_multiple_of(3) {
                surface_fit::FitModel::Intensity
            } else {
                surface_fit::FitModel::LogIntensity
            };
        }
        p
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 96, rng_seed: proptest::test_runner::RngSeed::Fixed(23), ..ProptestConfig::default() })]
        #[test]
        fn arbitrary_small_frames_never_panic(
            w in 1usize..28, h in 1usize..20, variant in 0u8..8, lanes in 1usize..10, size in 5usize..=7,
            min_count in 7u8..=9, wide in any::<bool>(), px in proptest::collection::vec(any::<u16>(), 64)
        ) {
            let p = params(variant, lanes, size, min_count);
            let mut r = FpgaReference::new(p.clone()).unwrap();
            let mut f = FpgaFixed::new(p).unwrap();
            for frame in 0..3usize {
                let pick = |x: usize, y: usize| px[(x * 7 + y * 13 + frame) % px.len()];
                let (a, b) = if wide {
                    let img = Image::<u16>::from_fn(w, h, pick);
                    (r.locate(img.view().into(), None), f.process_frame(img.view().into(), None))
                } else {
                    let img = Image::<u8>::from_fn(w, h, |x, y| (pick(x, y) >> 8) as u8);
                    (r.process_frame(img.view().into(), None), f.locate(img.view().into(), None))
                };
                for d in [a.unwrap(), b.unwrap()] {
                    for s in &d.spots {
                        prop_assert!(s.x.is_finite() && s.y.is_finite());
                    }
                }
            }
        }
    }

    #[test]
    fn invalid_parameters_are_errors() {
        let mut p = FpgaParams::default();
        p.fit.sigma_min = f64::NAN;
        assert!(FpgaReference::new(p).is_err());
        let mut p = FpgaParams::default();
        p.roi.size = 9;
        assert!(FpgaFixed::new(p).is_err());
        let mut p = FpgaParams::default();
        p.stream.lanes = 0;
        assert!(FpgaFixed::new(p).is_err());
        let mut p = FpgaParams::default();
        p.kalman.gate = -1.0;
        assert!(FpgaReference::new(p).is_err());
    }
}

#[cfg(feature = "serde")]
#[test]
fn params_round_trip_through_json_and_fill_defaults() {
    for p in [FpgaParams::default(), FpgaParams::paper_exact()] {
        let json = serde_json::to_string(&p).unwrap();
        let back: FpgaParams = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
    }
    // A partial config: everything not given takes the (corrected) default.
    let partial: FpgaParams =
        serde_json::from_str(r#"{"roi": {"size": 7}, "kalman": {"kp_shift": 3}}"#).unwrap();
    assert_eq!(partial.roi.size, 7);
    assert_eq!(partial.kalman.kp_shift, 3);
    assert_eq!(partial.fit, surface_fit::SurfaceFitParams::default());
    assert!(FpgaReference::new(partial).is_ok());
}

#[test]
fn fit_variants_ablation_chooses_the_default() {
    // NOTES item 3's options, each on the same frames: RMSE/CRLB at 15 and 25 dB
    // over random positions, and the noise-free pixel-locking amplitude (largest
    // |error| over a sweep of the true position across one pixel).
    use surface_fit::{FitModel, SigmaSource};
    let variant = |model: FitModel, passes: u32, size: usize| {
        let mut p = FpgaParams::default();
        p.fit.model = model;
        p.fit.passes = passes;
        p.fit.sigma_from_fit = model == FitModel::LogIntensity;
        p.roi.size = size;
        p
    };
    let paper_fit = FpgaParams {
        fit: surface_fit::SurfaceFitParams {
            sigma_source: SigmaSource::Fixed,
            ..surface_fit::SurfaceFitParams::paper_exact()
        },
        roi: roi_fifo::FitRoiParams::paper_exact(),
        ..FpgaParams::default()
    };
    let cases = [
        ("printed fit (1 pass, seed)", paper_fit),
        ("intensity, 1 pass", variant(FitModel::Intensity, 1, 6)),
        ("intensity, 3 passes", variant(FitModel::Intensity, 3, 6)),
        (
            "intensity, 3 passes, 7x7",
            variant(FitModel::Intensity, 3, 7),
        ),
        ("log, 1 pass", variant(FitModel::LogIntensity, 1, 6)),
        ("log, 3 passes (default)", FpgaParams::default()),
        ("log, 3 passes, 5x5", variant(FitModel::LogIntensity, 3, 5)),
        ("log, 3 passes, 7x7", variant(FitModel::LogIntensity, 3, 7)),
    ];
    let mut results = Vec::new();
    for (name, params) in cases {
        let mut m = FpgaReference::new(params).unwrap();
        let mut ratios = Vec::new();
        for (k, snr) in [15.0, 25.0].into_iter().enumerate() {
            let t = snr_sweep(&mut [&mut m], snr, 100, 900 + k as u64);
            ratios.push(stats(&t[0].errors).2 / t[0].crlb());
        }
        let mut lock: f64 = 0.0;
        for k in 0..=20 {
            let x = 30.0 + k as f64 / 20.0;
            let img = GaussScene {
                width: 64,
                height: 64,
                spots: vec![(x, 30.3, 100.0)],
                sigma: 2.0,
                background: 80.0,
                noise: 0.0,
            }
            .render_u8(&mut SplitMixRng::new(1));
            let d = m.locate(img.view().into(), None).unwrap();
            lock = lock.max((d.spots[0].x - x).abs());
        }
        println!(
            "{name:<28} RMSE/CRLB 15 dB {:.3}  25 dB {:.3}  noise-free pixel locking {lock:.4} px",
            ratios[0], ratios[1]
        );
        results.push((name, ratios, lock));
    }
    let default = results
        .iter()
        .find(|r| r.0.contains("default"))
        .unwrap()
        .clone();
    assert!(
        default.2 < 0.006,
        "the log fit does not lock to pixels: {}",
        default.2
    );
    for (name, ratios, lock) in &results {
        if name.starts_with("intensity") || name.starts_with("printed") {
            assert!(
                *lock > 0.015,
                "{name}: the intensity quadratic locks ({lock})"
            );
        }
        if name.contains("6x6") || !name.contains('x') || name.contains("default") {
            // Among 6×6 variants the default is best at both SNRs (within 2 %).
            assert!(
                default.1[0] <= ratios[0] * 1.02 && default.1[1] <= ratios[1] * 1.02,
                "{name}: {ratios:?} vs {:?}",
                default.1
            );
        }
    }
}
#[test]
fn strict_overflow_turns_a_saturated_signal_into_an_error() {
    // A three-row ramp: the printed fit (no checks) finds almost no curvature
    // along it, so eq. (15) puts the centre ~5000 px away, past `centre_uv`.
    let img = Image::<u8>::from_fn(40, 40, |x, y| match y {
        18 | 20 => 130 + 3 * x as u8,
        19 => 131 + 3 * x as u8,
        _ => 0,
    });
    let mut p = FpgaParams::paper_exact();
    let d = FpgaFixed::new(p.clone())
        .unwrap()
        .locate(img.view().into(), None)
        .unwrap();
    assert_eq!(d.len(), 1);
    assert!(
        d.spots[0]
            .flags
            .contains(Flags::FIXED_POINT_CLIPPED | Flags::FALLBACK),
        "{}",
        d.spots[0].flags
    );
    p.strict_overflow = true;
    match FpgaFixed::new(p).unwrap().locate(img.view().into(), None) {
        Err(crate::error::Error::Overflow { signal, format, .. }) => {
            assert_eq!(
                (signal.as_str(), format.as_str()),
                ("centre_uv", "s(24,12)")
            );
        }
        other => panic!("expected an overflow error, got {other:?}"),
    }
}

/// Issue 13 item 8: the error names the first overflow of *this* frame, not a
/// signal that overflowed in an earlier one (the audit is cumulative).
#[test]
fn strict_overflow_names_this_frames_signal() {
    let ramp = Image::<u8>::from_fn(40, 40, |x, y| match y {
        18 | 20 => 130 + 3 * x as u8,
        19 => 131 + 3 * x as u8,
        _ => 0,
    });
    // A spot at x ≈ 8250 px: past the ±8192 px of `pos` s(24,10).
    let wide = Image::<u8>::from_fn(8300, 16, |x, y| {
        let d2 = (x as f64 - 8250.3).powi(2) + (y as f64 - 8.4).powi(2);
        (20.0 + 200.0 * (-d2 / 8.0).exp()) as u8
    });
    let mut p = FpgaParams::paper_exact();
    p.strict_overflow = true;
    let mut m = FpgaFixed::new(p).unwrap();
    let signal_of = |r: Result<Detections, crate::error::Error>| match r {
        Err(crate::error::Error::Overflow { signal, .. }) => signal,
        other => panic!("expected an overflow error, got {other:?}"),
    };
    assert_eq!(signal_of(m.locate(ramp.view().into(), None)), "centre_uv");
    assert_eq!(signal_of(m.locate(wide.view().into(), None)), "pos");
    // A clean frame after both: no error.
    let clean = Image::<u8>::filled(40, 40, 10);
    assert!(m.locate(clean.view().into(), None).is_ok());
}
