use super::*;
use crate::detect::threshold::border_noise_gain;
use crate::image::Image;
use crate::testutil::*;

/// Adds an over-exposed disc (top hat of diameter `d`, edge blur `sb`, plateau `hgt`).
pub(crate) fn add_disc(
    buf: &mut [f64],
    w: usize,
    h: usize,
    cx: f64,
    cy: f64,
    d: f64,
    sb: f64,
    hgt: f64,
) {
    let r = 0.5 * d;
    let reach = (r + 6.0 * sb).ceil() as i64 + 1;
    for j in (cy as i64 - reach).max(0)..(cy as i64 + reach + 1).min(h as i64) {
        for i in (cx as i64 - reach).max(0)..(cx as i64 + reach + 1).min(w as i64) {
            let dist = ((i as f64 - cx).powi(2) + (j as f64 - cy).powi(2)).sqrt();
            buf[j as usize * w + i as usize] +=
                hgt * 0.5 * crate::math::erfc((dist - r) / (std::f64::consts::SQRT_2 * sb));
        }
    }
}

/// A grid of spots with random sub-pixel offsets; returns the truths.
pub(crate) fn spot_grid(
    w: usize,
    h: usize,
    spacing: usize,
    amplitude: f64,
    sigma: f64,
    rng: &mut TestRng,
) -> Vec<GaussSpot> {
    let mut v = Vec::new();
    let mut y = spacing / 2;
    while y + spacing / 2 <= h {
        let mut x = spacing / 2;
        while x + spacing / 2 <= w {
            v.push(GaussSpot {
                x: x as f64 + rng.uniform_in(-0.5, 0.5),
                y: y as f64 + rng.uniform_in(-0.5, 0.5),
                amplitude,
                sigma,
            });
            x += spacing;
        }
        y += spacing;
    }
    v
}

/// Matches candidates to truths: (found truths, unmatched candidates).
pub(crate) fn match_candidates(cands: &[Candidate], truths: &[(f64, f64)]) -> (usize, usize) {
    let mut found = 0;
    let mut used = vec![false; cands.len()];
    for &(x, y) in truths {
        if let Some(k) = cands.iter().position(|c| {
            c.bbox
                .expand_clamped(1, usize::MAX, usize::MAX)
                .contains_point(x, y)
        }) {
            found += 1;
            used[k] = true;
        }
    }
    (found, used.iter().filter(|u| !**u).count())
}

#[test]
fn recall_at_15_db_and_no_false_detections() {
    let (w, h, s, bg) = (1024usize, 1024usize, 5.0, 60.0);
    let a = s * 10f64.powf(15.0 / 20.0);
    let mut rng = TestRng::new(3);
    let truths = spot_grid(w, h, 40, a, 2.0, &mut rng);
    let data = render_f64(w, h, bg, &truths, s, &mut rng);
    let img = quantize::<u8>(w, h, &data, 255);
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let cands = det.detect(img.view(), 255, None).to_vec();
    let pts: Vec<(f64, f64)> = truths.iter().map(|t| (t.x, t.y)).collect();
    let (found, spurious) = match_candidates(&cands, &pts);
    let st = det.stats();
    println!(
        "15 dB recall: {found}/{} found, {spurious} spurious; background {:.2}, noise {:.3} (true {s}), smoothed noise {:.3}, threshold {:.3}",
        truths.len(),
        st.background,
        st.noise,
        st.smoothed_noise,
        st.threshold
    );
    assert!(found as f64 >= 0.99 * truths.len() as f64);
    assert_eq!(spurious, 0);
    assert!((st.noise / s - 1.0).abs() < 0.1);
    assert!((st.background - bg).abs() < 0.5);
    assert!(cands.iter().all(|c| !c.flags.contains(Flags::CROWDED)));
}

#[test]
fn over_exposed_discs_are_all_found() {
    let (w, h) = (640usize, 480usize);
    let mut rng = TestRng::new(4);
    let mut data = render_f64(w, h, 20.0, &[], 3.0, &mut rng);
    let mut truths = Vec::new();
    for (k, d) in (8..=15).enumerate() {
        for row in 0..3 {
            let (cx, cy) = (
                40.0 + 70.0 * k as f64 + rng.uniform(),
                80.0 + 140.0 * row as f64 + rng.uniform(),
            );
            add_disc(
                &mut data,
                w,
                h,
                cx,
                cy,
                d as f64,
                0.7,
                400.0 + 300.0 * row as f64,
            );
            truths.push((cx, cy));
        }
    }
    let img = quantize::<u8>(w, h, &data, 255);
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let cands = det.detect(img.view(), 255, None).to_vec();
    let (found, spurious) = match_candidates(&cands, &truths);
    assert_eq!((found, spurious), (truths.len(), 0), "{cands:?}");
    for c in &cands {
        assert!(c.flags.contains(Flags::SATURATED), "{c:?}");
        assert!(
            !c.flags.contains(Flags::CROWDED),
            "a disc is one spot: {c:?}"
        );
        assert_eq!(c.maxima, 1);
    }
}

#[test]
fn nothing_on_noise_flat_and_saturated_frames() {
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let (w, h) = (2432usize, 2048usize);
    let mut rng = TestRng::new(5);
    // Noise only: 8-bit at several levels, 16-bit at high noise.
    let mut total = 0;
    let mut frames = 0;
    for &(bg, s) in &[(40.0, 1.0), (100.0, 5.0), (128.0, 20.0)] {
        let img = quantize::<u8>(w, h, &render_f64(w, h, bg, &[], s, &mut rng), 255);
        let n = det.detect(img.view(), 255, None).len();
        println!(
            "noise-only 8-bit bg {bg} s {s}: {n} detections, noise est. {:.3}",
            det.stats().noise
        );
        total += n;
        frames += 1;
    }
    for &(bg, s) in &[(20000.0, 1000.0), (500.0, 3.0)] {
        let img = quantize::<u16>(w, h, &render_f64(w, h, bg, &[], s, &mut rng), 65535);
        let n = det.detect(img.view(), 65535, None).len();
        println!(
            "noise-only 16-bit bg {bg} s {s}: {n} detections, noise est. {:.3}",
            det.stats().noise
        );
        total += n;
        frames += 1;
    }
    assert_eq!(
        total, 0,
        "{total} false detections in {frames} noise-only frames"
    );
    // Flat frames, noise 0, including all-zero and full scale (saturated).
    for v in [0u8, 17, 255] {
        let img = Image::<u8>::filled(w, h, v);
        assert!(det.detect(img.view(), 255, None).is_empty(), "flat {v}");
        assert_eq!(det.stats().background, v as f64);
    }
    let img = Image::<u16>::filled(w, h, 65535);
    assert!(det.detect(img.view(), 65535, None).is_empty());
    assert_eq!(det.stats().background, 65535.0);
    let img = Image::<u16>::filled(1, 1, 65535);
    assert!(det.detect(img.view(), 65535, None).is_empty());
}

#[test]
fn gradient_and_vignetting_do_not_matter() {
    let (w, h, s) = (1200usize, 900usize, 4.0);
    let a = s * 10f64.powf(15.0 / 20.0);
    let mut rng = TestRng::new(6);
    let truths = spot_grid(w, h, 60, a, 1.6, &mut rng);
    let mut data = render_f64(w, h, 0.0, &truths, s, &mut rng);
    let (cx, cy) = (0.5 * w as f64, 0.5 * h as f64);
    let r2max = cx * cx + cy * cy;
    for j in 0..h {
        for i in 0..w {
            let r2 = (i as f64 - cx).powi(2) + (j as f64 - cy).powi(2);
            // A strong left-right gradient under cos⁴-like vignetting.
            data[j * w + i] += (40.0 + 0.1 * i as f64) * (1.0 - 0.7 * r2 / r2max) + 10.0;
        }
    }
    let pts: Vec<(f64, f64)> = truths.iter().map(|t| (t.x, t.y)).collect();
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let img8 = quantize::<u8>(w, h, &data, 255);
    let (f8, s8) = match_candidates(det.detect(img8.view(), 255, None), &pts);
    // The same scene as 16-bit data ×50 with 16-bit noise on top.
    let data16: Vec<f64> = data
        .iter()
        .map(|v| 50.0 * v + 200.0 * rng.normal())
        .collect();
    let img16 = quantize::<u16>(w, h, &data16, 65535);
    let (f16, s16) = match_candidates(det.detect(img16.view(), 65535, None), &pts);
    println!(
        "gradient + vignetting: 8-bit {f8}/{} found, {s8} spurious; 16-bit {f16} found, {s16} spurious",
        pts.len()
    );
    assert!(f8 as f64 >= 0.99 * pts.len() as f64 && s8 == 0);
    assert!(f16 as f64 >= 0.99 * pts.len() as f64 && s16 == 0);
}

#[test]
fn hot_pixels_are_rejected_and_noted() {
    let (w, h) = (400usize, 300usize);
    let mut rng = TestRng::new(7);
    let truths = spot_grid(w, h, 50, 60.0, 1.2, &mut rng);
    let mut data = render_f64(w, h, 30.0, &truths, 2.0, &mut rng);
    let mut hots = Vec::new();
    for k in 0..15 {
        let (x, y) = (25 + 25 * k, 12 + (k * 37) % 270);
        data[y * w + x] = 80.0 + 12.0 * k as f64;
        hots.push((x, y));
    }
    let img = quantize::<u8>(w, h, &data, 255);
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let mut trace = Trace::new();
    let cands = det.detect(img.view(), 255, Some(&mut trace)).to_vec();
    for &(x, y) in &hots {
        assert!(
            !cands.iter().any(|c| c.bbox.contains(x, y)
                && !truths.iter().any(|t| c.bbox.contains_point(t.x, t.y))),
            "hot pixel ({x}, {y}) reported"
        );
    }
    let pts: Vec<(f64, f64)> = truths.iter().map(|t| (t.x, t.y)).collect();
    let (found, spurious) = match_candidates(&cands, &pts);
    assert_eq!((found, spurious), (truths.len(), 0));
    assert!(det.stats().hot_pixels >= 10, "{:?}", det.stats());
    assert_eq!(
        trace
            .notes
            .iter()
            .filter(|n| n.contains("hot pixel"))
            .count(),
        det.stats().hot_pixels
    );
    assert_eq!(trace.find_threshold("detect"), Some(det.stats().threshold));
    assert_eq!(trace.spot_regions.len(), cands.len());
    assert_eq!(trace.masks.len(), cands.len());
    assert_eq!(
        trace.masks.iter().map(|m| m.count()).sum::<usize>(),
        cands.iter().map(|c| c.area).sum::<usize>()
    );
    // Disabled: they come back.
    let mut params = DetectorParams::default();
    params.components.hot_pixel_ratio = 0.0;
    let mut det = Detector::new(params).unwrap();
    assert!(det.detect(img.view(), 255, None).len() >= truths.len() + 10);
}

#[test]
fn spots_touching_the_border_are_found_and_flagged() {
    let (w, h) = (200usize, 150usize);
    let mut rng = TestRng::new(8);
    let truths = [
        GaussSpot {
            x: 0.3,
            y: 70.0,
            amplitude: 80.0,
            sigma: 1.5,
        },
        GaussSpot {
            x: 199.2,
            y: 20.4,
            amplitude: 80.0,
            sigma: 1.5,
        },
        GaussSpot {
            x: 100.0,
            y: 0.0,
            amplitude: 80.0,
            sigma: 1.5,
        },
        GaussSpot {
            x: 60.5,
            y: 149.4,
            amplitude: 80.0,
            sigma: 1.5,
        },
        GaussSpot {
            x: 0.0,
            y: 0.0,
            amplitude: 80.0,
            sigma: 1.5,
        },
        GaussSpot {
            x: 100.0,
            y: 75.0,
            amplitude: 80.0,
            sigma: 1.5,
        },
    ];
    let img = quantize::<u8>(w, h, &render_f64(w, h, 20.0, &truths, 2.0, &mut rng), 255);
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let cands = det.detect(img.view(), 255, None).to_vec();
    let pts: Vec<(f64, f64)> = truths.iter().map(|t| (t.x, t.y)).collect();
    assert_eq!(match_candidates(&cands, &pts), (6, 0));
    assert_eq!(
        cands
            .iter()
            .filter(|c| c.flags.contains(Flags::BORDER))
            .count(),
        5
    );
}

#[test]
fn twelve_bit_left_shifted_frames() {
    let (w, h) = (512usize, 384usize);
    let mut rng = TestRng::new(9);
    let truths = spot_grid(w, h, 48, 25.0, 1.3, &mut rng);
    let data = render_f64(w, h, 100.0, &truths, 4.0, &mut rng);
    let img12 = quantize::<u16>(w, h, &data, 4095);
    let shifted =
        Image::<u16>::from_vec(w, h, img12.as_slice().iter().map(|v| v << 4).collect()).unwrap();
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let a = det.detect(img12.view(), 4095, None).to_vec();
    let sa = det.stats();
    let b = det.detect(shifted.view(), 4095 << 4, None).to_vec();
    let sb = det.stats();
    assert_eq!((sa.quantum, sb.quantum), (1, 16));
    assert!((sb.noise / sa.noise - 16.0).abs() < 0.5);
    let pts: Vec<(f64, f64)> = truths.iter().map(|t| (t.x, t.y)).collect();
    assert_eq!(match_candidates(&a, &pts), (truths.len(), 0));
    assert_eq!(match_candidates(&b, &pts), (truths.len(), 0));
    let rects = |c: &[Candidate]| c.iter().map(|c| c.cutout).collect::<Vec<_>>();
    assert_eq!(rects(&a), rects(&b));
}

#[test]
fn blends_are_flagged_crowded() {
    let (w, h) = (120usize, 80usize);
    let mut rng = TestRng::new(10);
    let truths = [
        GaussSpot {
            x: 30.0,
            y: 40.2,
            amplitude: 150.0,
            sigma: 1.5,
        },
        GaussSpot {
            x: 35.5,
            y: 40.0,
            amplitude: 100.0,
            sigma: 1.5,
        },
        GaussSpot {
            x: 90.3,
            y: 39.6,
            amplitude: 150.0,
            sigma: 1.5,
        },
    ];
    let img = quantize::<u8>(w, h, &render_f64(w, h, 20.0, &truths, 2.0, &mut rng), 255);
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let cands = det.detect(img.view(), 255, None).to_vec();
    assert_eq!(cands.len(), 2, "{cands:?}");
    let blend = cands
        .iter()
        .find(|c| c.bbox.contains_point(30.0, 40.0))
        .unwrap();
    assert!(
        blend.flags.contains(Flags::CROWDED) && blend.maxima == 2,
        "{blend:?}"
    );
    let single = cands
        .iter()
        .find(|c| c.bbox.contains_point(90.3, 39.6))
        .unwrap();
    assert!(
        !single.flags.contains(Flags::CROWDED) && single.maxima == 1,
        "{single:?}"
    );
}

#[test]
fn invalid_params_are_errors() {
    let mut cases = vec![DetectorParams::default(); 5];
    cases[0].smoothing.taps = 4;
    cases[1].threshold.sigma = f64::NAN;
    cases[2].background.mesh_cell = 0;
    cases[3].components.min_area = 10;
    cases[3].components.max_area = 5;
    cases[4].blend.dip = 1.5;
    for p in cases {
        assert!(Detector::new(p).is_err());
    }
}

/// Speed of the detector on a 2432×2048 frame (printed, not asserted), and
/// the false-alarm count against k measured on the same kind of frame.
/// The full-size frames of the speed test: the same grid of σ = 1.5 px spots as an
/// 8-bit and a brighter 16-bit frame, with the generator for further frames.
pub(crate) fn full_size_grid() -> (Image<u8>, Image<u16>, Vec<GaussSpot>, TestRng) {
    let (w, h) = (2432usize, 2048usize);
    let mut rng = TestRng::new(11);
    let truths = spot_grid(w, h, 64, 40.0, 1.5, &mut rng);
    let img8 = quantize::<u8>(w, h, &render_f64(w, h, 30.0, &truths, 3.0, &mut rng), 255);
    let bright: Vec<GaussSpot> = truths
        .iter()
        .map(|t| GaussSpot {
            amplitude: 4000.0,
            ..*t
        })
        .collect();
    let img16 = quantize::<u16>(
        w,
        h,
        &render_f64(w, h, 3000.0, &bright, 300.0, &mut rng),
        65535,
    );
    (img8, img16, truths, rng)
}

#[test]
fn detector_speed_and_threshold_choice() {
    let (img8, img16, truths, mut rng) = full_size_grid();
    let (w, h) = (img8.width(), img8.height());
    let mut det = Detector::new(DetectorParams::default()).unwrap();
    let reps = 10;
    let frames = [
        ("8-bit", crate::image::FrameView::U8(img8.view())),
        ("16-bit", crate::image::FrameView::U16(img16.view())),
    ];
    for (name, frame) in frames {
        let mut best = f64::INFINITY;
        let mut n = 0;
        for _ in 0..reps {
            let t0 = std::time::Instant::now();
            n = match frame {
                crate::image::FrameView::U8(v) => det.detect(v, 255, None).len(),
                crate::image::FrameView::U16(v) => det.detect(v, 65535, None).len(),
            };
            best = best.min(t0.elapsed().as_secs_f64());
        }
        println!(
            "detector, {w}×{h} {name}, {} spots: {n} candidates, best of {reps}: {:.2} ms (wall clock, best of N: other jobs share the 2 cores)",
            truths.len(),
            best * 1e3
        );
        assert_eq!(n, truths.len());
    }
    // False alarms vs k on noise-only frames (the default is 6).
    let noise = quantize::<u8>(w, h, &render_f64(w, h, 50.0, &[], 4.0, &mut rng), 255);
    for k in [4.0, 4.5, 5.0, 5.5, 6.0] {
        let mut params = DetectorParams::default();
        params.threshold.sigma = k;
        let mut d = Detector::new(params).unwrap();
        let n = d.detect(noise.view(), 255, None).len();
        println!("noise-only 2432×2048, k = {k}: {n} detections");
    }
}

#[test]
fn border_noise_gain_known_values() {
    // 7 taps (1 6 15 20 15 6 1), outermost column: weights 42 15 6 1 → √(2026/924).
    let g = border_noise_gain(7, 100);
    assert!(
        (g[0] - (2026.0f64 / 924.0).sqrt()).abs() < 1e-12,
        "{}",
        g[0]
    );
    assert!(
        (g[1] - (1146.0f64 / 924.0).sqrt()).abs() < 1e-12,
        "{}",
        g[1]
    );
    assert_eq!(g[0], g[99]);
    assert_eq!(g[2], g[97]);
    assert!(g[3..97].iter().all(|&v| v == 1.0));
    assert!(g.iter().all(|&v| v >= 1.0));
    // One pixel: the whole kernel folds onto it (weight 64).
    assert!((border_noise_gain(7, 1)[0] - (4096.0f64 / 924.0).sqrt()).abs() < 1e-12);
    assert!(border_noise_gain(1, 5).iter().all(|&v| v == 1.0));
    assert!(border_noise_gain(5, 0).is_empty());
}

/// The replicated border raises the smoothed noise there (×1.48 in σ on the
/// outermost column for 7 taps): with an unscaled threshold the border is cut at
/// about 4σ instead of 6σ and noisy frames grow false spots along it (one in 20
/// frames of the `paper1-discs` high-noise scene before this was fixed). At a
/// lowered k = 3.5, where noise excursions are frequent enough to count, the
/// density of false spots peaking within 2 px of the border must match the
/// interior's; unscaled it is several times higher.
#[test]
fn false_spot_density_is_uniform_up_to_the_border() {
    let mut params = DetectorParams::default();
    params.threshold.sigma = 3.5;
    let mut det = Detector::new(params).unwrap();
    let (w, h) = (256usize, 256usize);
    let band = 2;
    let mut rng = TestRng::new(77);
    let (mut border, mut interior) = (0usize, 0usize);
    for _ in 0..200 {
        let img = quantize::<u16>(w, h, &render_f64(w, h, 1000.0, &[], 20.0, &mut rng), 65535);
        for c in det.detect(img.view(), 65535, None) {
            let near =
                c.peak_x < band || c.peak_y < band || c.peak_x >= w - band || c.peak_y >= h - band;
            if near { border += 1 } else { interior += 1 }
        }
    }
    let band_area = (w * h - (w - 2 * band) * (h - 2 * band)) as f64;
    let inner_area = ((w - 2 * band) * (h - 2 * band)) as f64;
    let (db, di) = (border as f64 / band_area, interior as f64 / inner_area);
    println!(
        "false spots at k = 3.5: {border} in the {band}-px border band ({db:.2e}/px), {interior} inside ({di:.2e}/px)"
    );
    assert!(interior > 100, "too few excursions to compare: {interior}");
    // With the interior's density the band expects about 10 (Poisson); the margin
    // of 2.5× is > 4σ of that count, and the unscaled threshold gives ~50×.
    assert!(
        db <= 2.5 * di,
        "border density {db:.2e}/px vs interior {di:.2e}/px"
    );
}

/// The raw noise handed to the estimators is the pixels' own, not the mesh's
/// misfit: under vignetting the bilinear mesh is off by about 1 DN, three
/// times the smoothed noise of a σ ≈ 1 DN frame, and the σ derived from the
/// smoothed frame's spread about the mesh came out 2.6× too large (every
/// reported uncertainty with it). Noise 0.6–4 DN (where the MAD is lumpy on
/// the integer lattice) on a background falling from 40 to 16 DN towards the
/// corners.
#[test]
fn vignetting_does_not_pass_for_noise() {
    let (w, h) = (256usize, 256usize);
    let mut rng = TestRng::new(31);
    for s in [0.6, 1.0, 1.5, 2.3, 4.0] {
        let mut data = render_f64(w, h, 0.0, &[], s, &mut rng);
        let rc2 = (128.0f64 * 128.0) * 2.0;
        for (i, v) in data.iter_mut().enumerate() {
            let (x, y) = ((i % w) as f64 - 127.5, (i / w) as f64 - 127.5);
            *v += 40.0 * (1.0 - 0.6 * (x * x + y * y) / rc2);
        }
        let img = quantize::<u8>(w, h, &data, 255);
        let mut det = Detector::new(DetectorParams::default()).unwrap();
        det.detect(img.view(), 255, None);
        // Rounding adds 1/12 DN² to what a fit's residuals show.
        let truth = (s * s + 1.0 / 12.0f64).sqrt();
        let est = det.stats().noise;
        println!("vignetting, σ {s}: noise {est:.3} (true {truth:.3})");
        assert!(
            (est / truth - 1.0).abs() < 0.1,
            "σ {s}: {est:.3} vs {truth:.3}"
        );
    }
}
