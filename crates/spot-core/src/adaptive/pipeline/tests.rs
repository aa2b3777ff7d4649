use super::*;
use crate::adaptive::testutil::{Disc, DiscRng, render};
use crate::image::Image;

fn disc(x: f64, y: f64, d: f64) -> Disc {
    Disc {
        x,
        y,
        diameter: d,
        edge_sigma: 0.7,
        plateau: 470.0,
    }
}

#[test]
fn single_disc_is_found() {
    let mut rng = DiscRng::new(1);
    let img: Image<u8> = render(64, 64, &[disc(30.3, 33.8, 10.0)], 20.0, 2.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let mut t = Trace::new();
    let d = p.process(img.view(), None, Some(&mut t)).unwrap();
    assert_eq!(d.spots.len(), 1, "{:?}", t.notes);
    let s = &d.spots[0];
    println!("{s:?}");
    assert!(
        (s.x - 30.3).abs() < 0.05 && (s.y - 33.8).abs() < 0.05,
        "{s:?}"
    );
}

use crate::adaptive::testutil::{Stats, crlb_x, stats};

/// One accuracy scenario: `frames` frames of 9 discs of diameter `d` at random
/// sub-pixel positions, additive noise `s`, 8-bit, background 20, plateau 470
/// (clipped at 255 halfway up the edge), edge blur `sb`. Every locator sees the
/// same frames. Returns, per locator, the error statistics of x and y pooled and
/// the number of misses, and the numerical CRLB.
fn study(
    locators: &mut [&mut dyn Locator],
    d: f64,
    sb: f64,
    s: f64,
    frames: usize,
    seed: u64,
) -> (Vec<(Stats, usize, f64)>, f64) {
    let mut rng = DiscRng::new(seed);
    let mut errs = vec![Vec::new(); locators.len()];
    let mut sig = vec![Vec::new(); locators.len()];
    let mut missed = vec![0; locators.len()];
    for _ in 0..frames {
        let discs: Vec<Disc> = (0..9)
            .map(|i| {
                let (gx, gy) = ((i % 3) as f64, (i / 3) as f64);
                Disc {
                    x: 20.0 + 40.0 * gx + rng.uniform(),
                    y: 20.0 + 40.0 * gy + rng.uniform(),
                    diameter: d,
                    edge_sigma: sb,
                    plateau: 470.0,
                }
            })
            .collect();
        let img: Image<u8> = render(120, 120, &discs, 20.0, s, 255, &mut rng);
        for (k, locator) in locators.iter_mut().enumerate() {
            let found = locator.locate(img.view().into(), None).unwrap();
            for t in &discs {
                match found
                    .spots
                    .iter()
                    .find(|b| b.center().distance(Point::new(t.x, t.y)) < 2.0)
                {
                    Some(b) => {
                        errs[k].push(b.x - t.x);
                        errs[k].push(b.y - t.y);
                        sig[k].extend(b.sigma_x);
                        sig[k].extend(b.sigma_y);
                    }
                    None => missed[k] += 1,
                }
            }
        }
    }
    let bound = {
        let mut acc = 0.0;
        for k in 0..4 {
            let dd = Disc {
                x: 30.0 + 0.25 * k as f64,
                y: 30.0 + 0.37 * k as f64,
                diameter: d,
                edge_sigma: sb,
                plateau: 470.0,
            };
            acc += crlb_x(&dd, 20.0, s, 255.0).powi(2);
        }
        (acc / 4.0).sqrt()
    };
    // The reported uncertainty as a fraction of the measured RMSE (RMS of σ̂).
    let calib = |e: &[f64], g: &[f64]| {
        let rms = (g.iter().map(|v| v * v).sum::<f64>() / g.len().max(1) as f64).sqrt();
        rms / stats(e).rmse
    };
    (
        errs.iter()
            .zip(missed)
            .zip(&sig)
            .map(|((e, m), g)| (stats(e), m, calib(e, g)))
            .collect(),
        bound,
    )
}

/// The accuracy claim: on over-exposed discs D = 8–15 px at three noise levels
/// (and edge blur 0.5 / 0.7 / 1.0 px at the middle noise level), random
/// sub-pixel positions, the adaptive path reaches RMSE ≤ 1.3 × CRLB with
/// |bias| ≤ 0.005 px, and beats the traditional Zernike baseline. The paper's
/// stages alone (no disc refinement) and the printed pipeline are reported
/// beside it.
#[test]
fn accuracy_against_crlb_and_baseline() {
    let mut adaptive = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let mut stages = AdaptivePipeline::new(AdaptiveParams {
        refine: DiscFitParams::paper_exact(),
        ..AdaptiveParams::default()
    })
    .unwrap();
    let mut printed = AdaptivePipeline::new(AdaptiveParams::paper_exact()).unwrap();
    let mut zern =
        crate::adaptive::traditional::TraditionalZernike::new(Default::default()).unwrap();
    println!(
        "8-bit, background 20, plateau 470 (clipped at 255), 12 frames × 9 discs per row; x and y errors pooled"
    );
    println!(
        "{:>4} {:>4} {:>4} | {:>8} {:>7} {:>7} {:>7} {:>5} | {:>8} {:>8} {:>8} | {:>4}",
        "D",
        "σb",
        "s",
        "bias",
        "std",
        "rmse",
        "crlb",
        "ratio",
        "stages",
        "printed",
        "trad.Z",
        "miss"
    );
    let mut rows = Vec::new();
    let mut calibration = Vec::new();
    for &(sb, s) in &[(0.7, 1.0), (0.7, 3.0), (0.7, 8.0), (0.5, 3.0), (1.0, 3.0)] {
        for &d in &[8.0, 10.0, 12.0, 15.0] {
            let seed = 1000 + (d * 10.0) as u64 + (s * 100.0) as u64 + (sb * 1000.0) as u64;
            let (r, bound) = study(
                &mut [&mut adaptive, &mut stages, &mut printed, &mut zern],
                d,
                sb,
                s,
                12,
                seed,
            );
            let ((a, miss, acal), (st, _, scal), (pe, pmiss, _), (z, zmiss, _)) =
                (r[0], r[1], r[2], r[3]);
            calibration.push((acal, scal));
            println!(
                "{d:>4} {sb:>4} {s:>4} | {:>+8.4} {:>7.4} {:>7.4} {:>7.4} {:>5.2} | {:>8.4} {:>8.4} {:>8.4} | {miss}/{pmiss}/{zmiss}",
                a.bias,
                a.std,
                a.rmse,
                bound,
                a.rmse / bound,
                st.rmse,
                pe.rmse,
                z.rmse
            );
            rows.push((d, sb, s, a, bound, miss, z));
        }
    }
    let n = calibration.len() as f64;
    let (ma, ms) = calibration
        .iter()
        .fold((0.0, 0.0), |acc, c| (acc.0 + c.0 / n, acc.1 + c.1 / n));
    println!(
        "reported sigma / measured RMSE, mean over rows: adaptive {ma:.2}, paper stages {ms:.2}"
    );
    for &(acal, _) in &calibration {
        assert!(
            (0.7..1.4).contains(&acal),
            "adaptive sigma calibration {acal:.2}"
        );
    }
    for (d, sb, s, a, bound, miss, z) in rows {
        assert_eq!(miss, 0, "D {d} σb {sb} s {s}: missed spots");
        assert!(
            a.rmse <= 1.3 * bound,
            "D {d} σb {sb} s {s}: RMSE {:.4} > 1.3 × CRLB {bound:.4}",
            a.rmse
        );
        assert!(
            a.bias.abs() <= 0.005,
            "D {d} σb {sb} s {s}: bias {:.4}",
            a.bias
        );
        assert!(
            a.rmse < z.rmse,
            "D {d} σb {sb} s {s}: not better than traditional Zernike"
        );
    }
}

/// Noise-free floor on 16-bit data (plateau 470·256 clipped at 255·256): the
/// deterministic, position-dependent error of a configuration.
fn floor(params: AdaptiveParams, d: f64, frames: usize, seed: u64) -> Stats {
    let mut p = AdaptivePipeline::new(params).unwrap();
    let mut rng = DiscRng::new(seed);
    let mut errs = Vec::new();
    for _ in 0..frames {
        let discs: Vec<Disc> = (0..9)
            .map(|i| Disc {
                x: 20.0 + 40.0 * (i % 3) as f64 + rng.uniform(),
                y: 20.0 + 40.0 * (i / 3) as f64 + rng.uniform(),
                diameter: d,
                edge_sigma: 0.7,
                plateau: 470.0 * 256.0,
            })
            .collect();
        let img: Image<u16> = render(120, 120, &discs, 20.0 * 256.0, 0.0, 255 * 256, &mut rng);
        let found = p.process(img.view(), None, None).unwrap();
        for t in &discs {
            if let Some(b) = found
                .spots
                .iter()
                .find(|s| s.center().distance(Point::new(t.x, t.y)) < 2.0)
            {
                errs.push(b.x - t.x);
                errs.push(b.y - t.y);
            }
        }
    }
    stats(&errs)
}

/// What limits the paper's stages: a noise-free, position-dependent floor that
/// comes from Zernike windows spanning only N/R original pixels of a bilinear
/// interpolant (×1 or wider windows lower it, ×5 raises it); the disc
/// refinement removes it.
#[test]
fn noise_free_floor_of_the_edge_stages() {
    let base = AdaptiveParams {
        saturation: Some(255 * 256),
        refine: DiscFitParams::paper_exact(),
        ..AdaptiveParams::default()
    };
    let show = |name: &str, p: AdaptiveParams| {
        let s = floor(p, 10.0, 6, 5);
        println!(
            "{name:<44} rmse {:.4} bias {:+.4} (n {})",
            s.rmse, s.bias, s.n
        );
        s.rmse
    };
    let r3 = show("paper stages (R = 3, N = 7)", base.clone());
    let r1 = show(
        "R = 1",
        AdaptiveParams {
            upsample: UpsampleParams { factor: 1 },
            ..base.clone()
        },
    );
    let r5 = show(
        "R = 5",
        AdaptiveParams {
            upsample: UpsampleParams { factor: 5 },
            ..base.clone()
        },
    );
    let n9 = show(
        "R = 3, N = 9",
        AdaptiveParams {
            zernike: ZernikeParams {
                mask_size: 9,
                ..base.zernike.clone()
            },
            ..base.clone()
        },
    );
    show(
        "no outlier rejection",
        AdaptiveParams {
            circle: CircleFitParams {
                rejection_lambda: None,
                ..base.circle.clone()
            },
            ..base.clone()
        },
    );
    show(
        "step model instead of ramp",
        AdaptiveParams {
            zernike: ZernikeParams::step_model(),
            ..base.clone()
        },
    );
    show(
        "printed eq. (11)/(13)",
        AdaptiveParams {
            zernike: ZernikeParams {
                model: crate::adaptive::zernike::EdgeModel::RampPaper,
                ..base.zernike.clone()
            },
            ..base.clone()
        },
    );
    show(
        "blurred sub-images",
        AdaptiveParams {
            source: SubImageSource::Blurred,
            ..base.clone()
        },
    );
    let refined = show(
        "with the disc refinement (default)",
        AdaptiveParams {
            refine: DiscFitParams::default(),
            ..base.clone()
        },
    );
    assert!(r3 > 0.01, "the floor is what the study says: {r3}");
    assert!(r1 < 0.5 * r3 && r5 > r3 && n9 < 0.6 * r3);
    assert!(refined < 0.001, "{refined}");
}

/// A 2432×2048 8-bit frame with 12 discs (D 8–15) at random sub-pixel positions.
fn big_frame(seed: u64) -> (Image<u8>, Vec<Disc>) {
    let mut rng = DiscRng::new(seed);
    let discs: Vec<Disc> = (0..12)
        .map(|i| Disc {
            x: 300.0 + 160.0 * (i % 4) as f64 + rng.uniform(),
            y: 400.0 + 150.0 * (i / 4) as f64 + rng.uniform(),
            diameter: 8.0 + (i % 8) as f64,
            edge_sigma: 0.7,
            plateau: 470.0,
        })
        .collect();
    (render(2432, 2048, &discs, 20.0, 3.0, 255, &mut rng), discs)
}

/// `(min, median)` wall time of `f` in milliseconds over `reps` runs.
fn min_median_ms(reps: usize, mut f: impl FnMut()) -> (f64, f64) {
    let mut v: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = std::time::Instant::now();
            f();
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    v.sort_by(f64::total_cmp);
    (v[0], v[reps / 2])
}

#[test]
fn speed_full_frame_and_roi() {
    let (img, discs) = big_frame(77);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let found = p.process(img.view(), None, None).unwrap();
    assert_eq!(found.spots.len(), 12);
    for t in &discs {
        assert!(
            found
                .spots
                .iter()
                .any(|s| s.center().distance(Point::new(t.x, t.y)) < 0.05)
        );
    }
    // The minimum over repetitions: the machine is shared, the minimum is the
    // undisturbed single-core time; the median is printed beside it.
    let full = min_median_ms(10, || {
        std::hint::black_box(p.process(img.view(), None, None).unwrap());
    });
    // The tracked ROI: the box around the spots plus Δ = 100 (eq. 18).
    let mut roi = crate::track::roi::RoiPredictor::new(Default::default()).unwrap();
    roi.init(&found.spots);
    let r = roi.predict(img.width(), img.height());
    let roi_t = min_median_ms(30, || {
        std::hint::black_box(p.process(img.view(), Some(r), None).unwrap());
    });
    println!(
        "full frame 2432x2048, 12 discs: min {:.2} ms (median {:.2}); tracked ROI {r} ({} px): min {:.3} ms (median {:.3})",
        full.0,
        full.1,
        r.area(),
        roi_t.0,
        roi_t.1
    );
    // The targets are 10 ms and 1 ms on an idle core: printed here, measured by
    // `cargo bench --bench paper1`; no timing is asserted on a shared machine.
}

fn find(d: &Detections, x: f64, y: f64) -> Option<&Spot> {
    d.spots
        .iter()
        .find(|s| s.center().distance(Point::new(x, y)) < 1.0)
}

#[test]
fn sixteen_and_twelve_bit() {
    let discs = [disc(40.3, 30.6, 12.0), disc(90.8, 61.2, 9.0)];
    // 16-bit: everything ×256, saturation = storage maximum.
    let scaled: Vec<Disc> = discs
        .iter()
        .map(|d| Disc {
            plateau: d.plateau * 256.0,
            ..*d
        })
        .collect();
    let mut rng = DiscRng::new(5);
    let img: Image<u16> = render(128, 96, &scaled, 20.0 * 256.0, 3.0 * 256.0, 65535, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 2, "{:?}", d.spots);
    for t in &discs {
        let s = find(&d, t.x, t.y).unwrap();
        assert!(
            (s.x - t.x).abs() < 0.02 && (s.y - t.y).abs() < 0.02,
            "{s:?}"
        );
        assert!(
            s.flags.contains(Flags::SATURATED),
            "plateau 120 320 clips at 65535: {s:?}"
        );
    }
    // 12-bit camera in a u16 container: saturation 4095 must be given.
    let scaled: Vec<Disc> = discs
        .iter()
        .map(|d| Disc {
            plateau: d.plateau * 16.0,
            ..*d
        })
        .collect();
    let img: Image<u16> = render(128, 96, &scaled, 20.0 * 16.0, 3.0 * 16.0, 4095, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams {
        saturation: Some(4095),
        ..AdaptiveParams::default()
    })
    .unwrap();
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 2);
    for t in &discs {
        let s = find(&d, t.x, t.y).unwrap();
        assert!(
            (s.x - t.x).abs() < 0.02 && (s.y - t.y).abs() < 0.02,
            "{s:?}"
        );
        assert!(s.flags.contains(Flags::SATURATED));
    }
}

#[test]
fn gradient_background_and_hot_pixels() {
    let discs = [
        disc(100.4, 80.7, 10.0),
        disc(400.2, 250.9, 14.0),
        disc(520.6, 60.1, 8.0),
    ];
    let mut rng = DiscRng::new(9);
    let mut img: Image<u8> = render(640, 320, &discs, 0.0, 2.0, 255, &mut rng);
    // A background gradient of 60 DN across the frame, and 40 hot pixels.
    for y in 0..320 {
        for x in 0..640 {
            let v = img.get(x, y) as f64 + 10.0 + 60.0 * x as f64 / 640.0 + 20.0 * y as f64 / 320.0;
            img.set(x, y, v.min(255.0) as u8);
        }
    }
    for _ in 0..40 {
        let (x, y) = (
            (rng.uniform() * 640.0) as usize,
            (rng.uniform() * 320.0) as usize,
        );
        img.set(x, y, 255);
    }
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 3, "{:?}", d.spots);
    for t in &discs {
        let s = find(&d, t.x, t.y).unwrap();
        assert!(
            (s.x - t.x).abs() < 0.03 && (s.y - t.y).abs() < 0.03,
            "{s:?}"
        );
    }
}

#[test]
fn spots_at_the_border_are_flagged() {
    let discs = [disc(2.5, 30.2, 12.0), disc(60.3, 62.0, 10.0)];
    let mut rng = DiscRng::new(11);
    let img: Image<u8> = render(96, 64, &discs, 20.0, 2.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 2, "{:?}", d.spots);
    for (t, tol) in discs.iter().zip([0.3, 0.3]) {
        let s = find(&d, t.x, t.y).unwrap();
        assert!(s.flags.contains(Flags::BORDER), "{s:?}");
        assert!((s.x - t.x).abs() < tol && (s.y - t.y).abs() < tol, "{s:?}");
    }
}

#[test]
fn close_and_overlapping_spots() {
    // Gap of 3 px between two D = 10 discs: both found, accurate.
    let mut rng = DiscRng::new(12);
    let discs = [disc(30.2, 30.4, 10.0), disc(43.4, 30.7, 10.0)];
    let img: Image<u8> = render(80, 60, &discs, 20.0, 2.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 2, "{:?}", d.spots);
    for t in &discs {
        let s = find(&d, t.x, t.y).unwrap();
        assert!(
            (s.x - t.x).abs() < 0.03 && (s.y - t.y).abs() < 0.03,
            "{s:?}"
        );
    }
    // Centres 6 px apart (closer than the diameter): one merged blob, reported as
    // one spot between them and flagged CROWDED.
    let discs = [disc(30.2, 30.4, 10.0), disc(36.2, 30.4, 10.0)];
    let img: Image<u8> = render(80, 60, &discs, 20.0, 2.0, 255, &mut rng);
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 1, "{:?}", d.spots);
    let s = &d.spots[0];
    assert!(s.x > 30.2 && s.x < 36.2, "{s:?}");
    assert!(s.flags.contains(Flags::CROWDED), "{s:?}");
}

#[test]
fn degenerate_frames_give_empty_results() {
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    for v in [0u8, 100, 255] {
        let img = Image::filled(64, 48, v);
        let mut t = Trace::new();
        let d = p.process(img.view(), None, Some(&mut t)).unwrap();
        assert!(d.spots.is_empty());
        assert!(!t.notes.is_empty(), "a reason is recorded");
    }
    let one = Image::filled(1, 1, 7u16);
    assert!(p.process(one.view(), None, None).unwrap().spots.is_empty());
    // Pure noise: no spot.
    let mut rng = DiscRng::new(13);
    let img: Image<u8> = render(256, 256, &[], 60.0, 6.0, 255, &mut rng);
    assert!(p.process(img.view(), None, None).unwrap().spots.is_empty());
    // An ROI past the border is clipped, one outside is an error.
    assert!(
        p.process(img.view(), Some(Rect::new(200, 200, 100, 100)), None)
            .is_ok()
    );
    assert!(matches!(
        p.process(img.view(), Some(Rect::new(300, 0, 10, 10)), None),
        Err(Error::RectOutOfBounds { .. })
    ));
    // Invalid parameters are refused at construction.
    let mut bad = AdaptiveParams::default();
    bad.zernike.ramp_width = f64::NAN;
    assert!(AdaptivePipeline::new(bad).is_err());
}

#[test]
fn roi_and_full_frame_agree_and_trace_is_filled() {
    let discs = [disc(100.4, 80.7, 10.0), disc(300.2, 150.9, 14.0)];
    let mut rng = DiscRng::new(21);
    let img: Image<u8> = render(400, 240, &discs, 20.0, 3.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let full = p.process(img.view(), None, None).unwrap();
    let mut t = Trace::new();
    let roi = Rect::new(50, 30, 330, 180);
    let part = p.locate_in(img.view().into(), roi, Some(&mut t)).unwrap();
    assert_eq!(part.roi, Some(roi));
    assert_eq!(full.spots.len(), 2);
    assert_eq!(part.spots.len(), 2);
    for (a, b) in full.spots.iter().zip(&part.spots) {
        // Same work areas → bit-identical results.
        assert_eq!((a.x, a.y, a.radius), (b.x, b.y, b.radius));
    }
    assert_eq!(t.rois_predicted, vec![roi]);
    // Eq. (18): centres ± Δ = 100, clipped to the frame.
    let (a, b) = (&part.spots[0], &part.spots[1]);
    let x1 = (a.x.max(b.x) + 100.0).ceil() as usize;
    assert_eq!(t.rois_measured, vec![Rect::new(0, 0, x1.min(399) + 1, 240)]);
    assert!(t.find_threshold("otsu").is_some() && t.find_threshold("canny_high").is_some());
    assert!(t.find_threshold("sobel").is_some());
    assert_eq!(t.masks.len(), 2);
    assert_eq!(t.spot_regions.len(), 2);
    assert_eq!(t.circles.len(), 2);
    assert!(!t.canny_edges.is_empty() && !t.sobel_edges.is_empty());
    assert!(t.subpixel_kept.len() > 100 && !t.subpixel_rejected.is_empty());
    // Kept sub-pixel edge points lie near the fitted circles (frame coordinates).
    let c = t.circles[0];
    let near = t
        .subpixel_kept
        .iter()
        .filter(|q| (q.distance(c.center) - c.radius).abs() < 1.5)
        .count();
    assert!(near > 50);
    assert_eq!(p.kind(), MethodKind::Adaptive);
}

#[test]
fn paper_exact_and_ellipse_variants_run() {
    let discs = [disc(40.3, 30.6, 12.0)];
    let mut rng = DiscRng::new(31);
    let img: Image<u8> = render(96, 64, &discs, 20.0, 2.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::paper_exact()).unwrap();
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 1, "{:?}", d.spots);
    assert!((d.spots[0].x - 40.3).abs() < 0.1, "{:?}", d.spots);
    let mut e = AdaptivePipeline::new(AdaptiveParams {
        shape: ShapeFit::Ellipse,
        ..AdaptiveParams::default()
    })
    .unwrap();
    let mut t = Trace::new();
    let d = e.process(img.view(), None, Some(&mut t)).unwrap();
    assert_eq!(d.spots.len(), 1);
    assert_eq!(t.ellipses.len(), 1);
    let el = t.ellipses[0];
    assert!(
        (el.center.x - 40.3).abs() < 0.1 && (el.semi_major / el.semi_minor) < 1.05,
        "{el:?}"
    );
}

mod no_panic {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::RngSeed;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, rng_seed: RngSeed::Fixed(1234), ..ProptestConfig::default() })]
        #[test]
        fn arbitrary_small_images_never_panic(
            w in 1usize..40,
            h in 1usize..40,
            seed in any::<u64>(),
            bright in any::<bool>(),
            paper in any::<bool>(),
            wide in any::<bool>(),
        ) {
            let mut rng = crate::adaptive::testutil::DiscRng::new(seed);
            let img8 = Image::from_fn(w, h, |_, _| {
                let u = rng.uniform();
                if bright && u > 0.7 { 255 } else { (u * 80.0) as u8 }
            });
            let img16 = Image::from_fn(w, h, |x, y| ((x * 977 + y * 131) as u64 ^ seed) as u16);
            let mut params = if paper { AdaptiveParams::paper_exact() } else { AdaptiveParams::default() };
            if wide { params.regions.min_area = 1; }
            let mut p = AdaptivePipeline::new(params).unwrap();
            let d = p.process(img8.view(), None, None).unwrap();
            for s in &d.spots { prop_assert!(s.x.is_finite() && s.y.is_finite()); }
            let mut t = Trace::new();
            let _ = p.process(img16.view(), Some(Rect::new(w / 2, h / 2, w, h)), Some(&mut t));
        }
    }
}

#[cfg(feature = "serde")]
#[test]
fn params_round_trip_through_json_and_fill_defaults() {
    let p = AdaptiveParams::paper_exact();
    let text = serde_json::to_string(&p).unwrap();
    let back: AdaptiveParams = serde_json::from_str(&text).unwrap();
    assert_eq!(back, p);
    // A partial config keeps the defaults for everything it does not name.
    let partial: AdaptiveParams =
        serde_json::from_str(r#"{"upsample": {"factor": 2}, "saturation": 4095}"#).unwrap();
    assert_eq!(partial.upsample.factor, 2);
    assert_eq!(partial.saturation, Some(4095));
    assert_eq!(partial.zernike, ZernikeParams::default());
}

/// Reads a binary PGM (P5, 8- or 16-bit big-endian) — enough for the test data.
fn read_pgm(path: &std::path::Path) -> Option<crate::image::Frame> {
    let bytes = std::fs::read(path).ok()?;
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while bytes.get(i)?.is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while !bytes.get(i)?.is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[start..i]).to_string());
    }
    let data = &bytes[i + 1..];
    let (w, h, max): (usize, usize, u32) = (
        fields[1].parse().ok()?,
        fields[2].parse().ok()?,
        fields[3].parse().ok()?,
    );
    if fields[0] != "P5" {
        return None;
    }
    if max < 256 {
        Image::from_vec(w, h, data.get(..w * h)?.to_vec())
            .ok()
            .map(crate::image::Frame::U8)
    } else {
        let px = data
            .get(..2 * w * h)?
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect();
        Image::from_vec(w, h, px).ok().map(crate::image::Frame::U16)
    }
}

/// Real frames: the TEM00 laser beams (unsaturated Gaussian beams, ≈ 90 px wide,
/// 8- and 16-bit, with hot pixels and bright columns at the frame edge). Each beam
/// is found once, near the centroid of its core. The 7×7 Zernike windows span
/// only 2.3 px of such a gentle profile, so every edge point fails `k ≥ 0.5(g − b)`:
/// the documented result is the centroid fallback (`FEW_SAMPLES | FALLBACK`).
#[test]
fn real_laser_frames_smoke() {
    let Some(dir) = crate::testutil::real_data("laser-tem00") else {
        return;
    };
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    for name in [
        "TEM00_140mm.pgm",
        "TEM00_150mm.pgm",
        "TEM00_200mm.pgm",
        "TEM00_300mm.pgm",
    ] {
        let frame = read_pgm(&dir.join(name)).expect("readable PGM");
        let found = p.locate(frame.view(), None).unwrap();
        let (vals, w, h) = match &frame {
            crate::image::Frame::U8(i) => (
                i.as_slice().iter().map(|&v| v as f64).collect::<Vec<_>>(),
                i.width(),
                i.height(),
            ),
            crate::image::Frame::U16(i) => (
                i.as_slice().iter().map(|&v| v as f64).collect::<Vec<_>>(),
                i.width(),
                i.height(),
            ),
        };
        let big: Vec<&Spot> = found.spots.iter().filter(|s| s.radius > 15.0).collect();
        assert_eq!(big.len(), 1, "{name}: {:?}", found.spots);
        let s = big[0];
        // Reference: centroid of the beam core (above the midpoint between the
        // frame median and the window maximum) in a ±120 px window around it.
        let mut all = vals.clone();
        let med = crate::math::median_in_place(&mut all).unwrap();
        let (cx, cy) = (s.x.round() as i64, s.y.round() as i64);
        let inside = |x: i64, y: i64| x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h;
        let mut max = 0.0f64;
        for y in cy - 120..=cy + 120 {
            for x in cx - 120..=cx + 120 {
                if inside(x, y) {
                    max = max.max(vals[y as usize * w + x as usize]);
                }
            }
        }
        let cut = 0.5 * (med + max);
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for y in cy - 120..=cy + 120 {
            for x in cx - 120..=cx + 120 {
                if inside(x, y) {
                    let v = vals[y as usize * w + x as usize] - cut;
                    if v > 0.0 {
                        sw += v;
                        sx += v * x as f64;
                        sy += v * y as f64;
                    }
                }
            }
        }
        let reference = Point::new(sx / sw, sy / sw);
        println!(
            "{name}: spot ({:.2}, {:.2}) r {:.1} [{}], core centroid ({:.2}, {:.2})",
            s.x, s.y, s.radius, s.flags, reference.x, reference.y
        );
        // No ground truth, and the fallback (centroid of the blob and its 4-px
        // ring) and the core centroid weight an asymmetric beam differently: a
        // smoke tolerance of 3 px (7 % of the beam radius).
        assert!(
            s.center().distance(reference) < 3.0,
            "{name}: {s:?} vs {reference:?}"
        );
        assert!(s.flags.contains(Flags::FALLBACK));
    }
}

/// A bright background (150 of 255: only 105 DN of contrast left) and heavier
/// noise: the discs are still found and located near the bound.
#[test]
fn bright_background() {
    let discs: Vec<Disc> = (0..6)
        .map(|i| Disc {
            x: 30.0 + 50.0 * i as f64 + 0.137 * i as f64,
            y: 40.0 + 0.29 * i as f64,
            diameter: 9.0 + i as f64,
            edge_sigma: 0.8,
            plateau: 200.0,
        })
        .collect();
    let mut rng = DiscRng::new(41);
    let img: Image<u8> = render(320, 80, &discs, 150.0, 4.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let d = p.process(img.view(), None, None).unwrap();
    assert_eq!(d.spots.len(), 6, "{:?}", d.spots);
    for t in &discs {
        let s = find(&d, t.x, t.y).unwrap();
        let bound = crlb_x(t, 150.0, 4.0, 255.0);
        // Single realisations: within 4 × the per-axis bound.
        assert!(
            (s.x - t.x).abs() < 4.0 * bound && (s.y - t.y).abs() < 4.0 * bound,
            "{s:?} bound {bound}"
        );
        assert!(s.flags.contains(Flags::SATURATED));
    }
}
