//! The two quality gaps of the first round: the log fit's background (now the
//! ROI's ring plane, tested on gradients and crowded frames against the frame
//! median) and the per-spot uncertainty `Spot::sigma_x/sigma_y` (tested against
//! the measured scatter).

use super::*;
use crate::fpga::local_background::RoiBackground;
use crate::fpga::surface_fit::tests::SplitMixRng;
use crate::fpga::tests::{GaussScene, crlb_window, stats};
use crate::geom::Point;
use crate::image::Image;
use crate::locator::Locator;
use crate::spot::{Detections, Flags};

/// Per-axis errors of the truths matched within 1.5 px, and the counts.
#[derive(Default)]
struct Errors {
    x: Vec<f64>,
    y: Vec<f64>,
    truths: usize,
    crlb2: f64,
    crlb_n: usize,
}

impl Errors {
    fn add(&mut self, det: &Detections, truths: &[(f64, f64, f64)]) {
        for &(x, y, _) in truths {
            self.truths += 1;
            let t = Point::new(x, y);
            if let Some(s) = det.spots.iter().find(|s| s.center().distance(t) < 1.5) {
                self.x.push(s.x - x);
                self.y.push(s.y - y);
            }
        }
    }

    fn row(&self, label: &str) -> String {
        let (bx, sx, rx) = stats(&self.x);
        let (by, sy, ry) = stats(&self.y);
        let c = (self.crlb2 / self.crlb_n as f64).sqrt();
        format!(
            "{label:<34} bias {bx:+.4} / {by:+.4}  std {sx:.4} / {sy:.4}  RMSE/CRLB6x6 {:.3}  found {}/{}",
            rx.hypot(ry) / std::f64::consts::SQRT_2 / c,
            self.x.len(),
            self.truths
        )
    }
}

/// `grid²` σ = 2 spots of amplitude `a` at pitch `pitch` px (uniform sub-pixel
/// positions), on `bg(x, y)`, additive noise for `snr` dB, 8-bit.
fn frame(
    rng: &mut SplitMixRng,
    grid: usize,
    pitch: usize,
    snr: f64,
    bg: impl Fn(f64, f64) -> f64,
) -> (Image<u8>, Vec<(f64, f64, f64)>, f64) {
    let a = 100.0;
    let noise = a / 10f64.powf(snr / 20.0);
    let spots: Vec<(f64, f64, f64)> = (0..grid * grid)
        .map(|k| {
            let c = |i: usize| (i * pitch + pitch / 2 - 1) as f64;
            (c(k % grid) + rng.uniform(), c(k / grid) + rng.uniform(), a)
        })
        .collect();
    let side = grid * pitch;
    let scene = GaussScene {
        width: side,
        height: side,
        spots: spots.clone(),
        sigma: 2.0,
        background: 0.0,
        noise,
    };
    let flat = scene.render_f64(rng);
    let img = Image::from_fn(side, side, |x, y| {
        (flat[y * side + x] + bg(x as f64, y as f64))
            .round()
            .clamp(0.0, 255.0) as u8
    });
    (img, spots, noise)
}

#[test]
fn ring_background_survives_gradients_and_crowding() {
    let ring = FpgaParams::default();
    assert_eq!(ring.roi.background, RoiBackground::RingPlane);
    let mut median = FpgaParams::default();
    median.roi.background = RoiBackground::Frame;
    // Sparse spots on a gradient of 0.25 / 0.125 DN/px (30 … 78 DN over the
    // frame; a steeper one defeats the detector's global threshold, not the
    // fit), and 16 spots on a 20-px pitch in an 80×80 frame (the median sits in
    // the spots' wings). The sparse flat scene is `tests::default_is_unbiased…`.
    type Bg = fn(f64, f64) -> f64;
    let scenes: [(&str, usize, Bg); 2] = [
        ("gradient 0.25/0.125 DN/px", 32, |x, y| {
            30.0 + 0.25 * x + 0.125 * y
        }),
        ("crowded 16 in 80x80", 20, |_, _| 80.0),
    ];
    for (name, pitch, bg) in scenes {
        // 800 frames at 15 dB: 12 800 errors per axis, standard error of the bias
        // ≈ 0.0018 px; 160 at 25 dB (≈ 0.0011 px).
        for (snr, frames) in [(15.0, 800), (25.0, 160)] {
            let mut results = Vec::new();
            for (label, params) in [("ring plane (default)", &ring), ("frame median", &median)] {
                let mut m = FpgaReference::new(params.clone()).unwrap();
                let mut rng = SplitMixRng::new(31 + pitch as u64);
                let mut e = Errors::default();
                for f in 0..frames {
                    let (img, truths, noise) = frame(&mut rng, 4, pitch, snr, bg);
                    if f < 16 {
                        for &(x, y, a) in &truths {
                            let x0 = x.floor() as i64 - 2;
                            let y0 = y.floor() as i64 - 2;
                            let c = crlb_window(x, y, a, 2.0, noise, x0, y0, 6);
                            e.crlb2 += c * c;
                            e.crlb_n += 1;
                        }
                    }
                    e.add(&m.locate(img.view().into(), None).unwrap(), &truths);
                }
                println!("{}", e.row(&format!("{name} {snr} dB {label}")));
                results.push(e);
            }
            let r = &results[0];
            let (bx, sx, rx) = stats(&r.x);
            let (by, sy, ry) = stats(&r.y);
            let se = sx.max(sy) / (r.x.len() as f64).sqrt();
            assert!(se * 2.5 <= 0.005, "{name}: too few spots");
            assert!(
                bx.abs() <= 0.005 && by.abs() <= 0.005,
                "{name} {snr} dB ring plane: bias {bx:+.4} / {by:+.4} (se {se:.4})"
            );
            let ratio =
                rx.hypot(ry) / std::f64::consts::SQRT_2 / (r.crlb2 / r.crlb_n as f64).sqrt();
            assert!(
                ratio <= 1.3,
                "{name} {snr} dB ring plane: RMSE/CRLB {ratio:.3}"
            );
            // The background choice must not lose a spot the detector found. (The
            // detector's threshold is global — frame median + MAD: on the
            // gradient at 15 dB it misses the faintest spots on the dark side, 4 %,
            // and 0.13 % in the crowded frame; printed above.)
            assert!(
                r.x.len() >= results[1].x.len(),
                "{name} {snr} dB: the ring lost spots"
            );
            if snr >= 25.0 {
                assert!(
                    r.x.len() * 1000 >= r.truths * 999,
                    "{name} {snr} dB: found {}/{}",
                    r.x.len(),
                    r.truths
                );
            }
        }
    }
}

#[test]
fn spot_uncertainty_matches_the_measured_scatter() {
    // Per SNR, 3200 spots: the predicted 1σ of each (non-fallback) spot against
    // its actual error. `ratio` = RMS of the predicted σ over the measured std;
    // `pull` = std of error / predicted σ (1 for a calibrated estimate).
    for (label, mut loc) in [
        (
            "fpga",
            Box::new(FpgaReference::new(FpgaParams::default()).unwrap()) as Box<dyn Locator>,
        ),
        (
            "fpga-fixed",
            Box::new(FpgaFixed::new(FpgaParams::default()).unwrap()),
        ),
        (
            "fpga paper_exact",
            Box::new(FpgaReference::new(FpgaParams::paper_exact()).unwrap()),
        ),
    ] {
        for (k, snr) in [15.0, 17.5, 20.0, 22.5, 25.0, 35.0].into_iter().enumerate() {
            let mut rng = SplitMixRng::new(70 + k as u64);
            let (mut err, mut pred, mut pulls) = (Vec::new(), Vec::new(), Vec::new());
            let mut without = 0;
            for _ in 0..200 {
                let (img, truths, _) = frame(&mut rng, 4, 32, snr, |_, _| 80.0);
                let det = loc.locate(img.view().into(), None).unwrap();
                for &(x, y, _) in &truths {
                    let t = Point::new(x, y);
                    let Some(s) = det.spots.iter().find(|s| s.center().distance(t) < 1.5) else {
                        continue;
                    };
                    match (s.sigma_x, s.sigma_y) {
                        (Some(sx), Some(sy)) => {
                            for (e, p) in [(s.x - x, sx), (s.y - y, sy)] {
                                err.push(e);
                                pred.push(p);
                                pulls.push(e / p);
                            }
                        }
                        _ => {
                            assert!(s.flags.contains(Flags::FALLBACK), "only fallbacks lack σ");
                            without += 1;
                        }
                    }
                }
            }
            let (_, sd, _) = stats(&err);
            let rms_pred = (pred.iter().map(|p| p * p).sum::<f64>() / pred.len() as f64).sqrt();
            let (_, pull, _) = stats(&pulls);
            println!(
                "{label:<17} {snr:4.1} dB: measured std {sd:.4}, predicted RMS σ {rms_pred:.4}, ratio {:.3}, pull std {pull:.3}, {without} fallbacks without σ",
                rms_pred / sd
            );
            if !label.contains("paper") {
                assert!(
                    (0.9..=1.1).contains(&(rms_pred / sd)),
                    "{label} {snr} dB: predicted {rms_pred} vs measured {sd}"
                );
                // The pull is wider than 1 even when σ̂ is right on average: σ̂
                // itself comes from ~30 residual degrees of freedom (a Student t
                // with 30 dof has std 1.035), and the log of faint pixels is not
                // Gaussian at 15 dB.
                assert!(
                    (0.9..=1.2).contains(&pull),
                    "{label} {snr} dB: pull std {pull}"
                );
            }
        }
    }
}
