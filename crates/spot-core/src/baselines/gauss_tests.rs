use super::*;
use crate::baselines::centroid::{WeightedCentroidParams, centroid};
use crate::image::Image;
use crate::testutil::*;

fn exact(w: usize, h: usize, b: f64, spot: GaussSpot) -> Vec<f64> {
    render_f64(w, h, b, &[spot], 0.0, &mut TestRng::new(0))
}

fn ctx(background: f64, noise: f64) -> SpotContext {
    SpotContext {
        background,
        gradient_x: 0.0,
        gradient_y: 0.0,
        noise,
        saturation: u32::MAX,
    }
}

#[test]
fn gauss_legendre_nodes_integrate_polynomials() {
    for n in 1..=12 {
        let nodes = gauss_legendre(n);
        let total: f64 = nodes.iter().map(|(_, w)| w).sum();
        assert!((total - 1.0).abs() < 1e-14, "n = {n}");
        // Exact for degree 2n − 1 on [−½, ½]: ∫ x^k = (½^{k+1} − (−½)^{k+1})/(k+1).
        for k in 0..(2 * n) {
            let q: f64 = nodes.iter().map(|(x, w)| w * x.powi(k as i32)).sum();
            let e = (0.5f64.powi(k as i32 + 1) - (-0.5f64).powi(k as i32 + 1)) / (k + 1) as f64;
            assert!((q - e).abs() < 1e-14, "n = {n}, k = {k}: {q} vs {e}");
        }
    }
}

#[test]
fn noise_free_fit_recovers_every_parameter() {
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    for (k, &(x, y, a, b, s)) in [
        (7.3, 6.85, 1000.0, 100.0, 2.0),
        (5.02, 5.49, 250.0, 3.0, 1.2),
        (8.5, 7.5, 5000.0, 2000.0, 3.1),
        (6.77, 7.13, 80.0, 0.0, 0.8),
    ]
    .iter()
    .enumerate()
    {
        let (w, h) = (15, 14);
        let data = exact(
            w,
            h,
            b,
            GaussSpot {
                x,
                y,
                amplitude: a,
                sigma: s,
            },
        );
        let r = f.fit_f64(&data, w, h, &ctx(b + 5.0, 1.0), None).unwrap();
        assert!(r.converged, "case {k}: {r:?}");
        assert!(
            (r.x - x).abs() < 1e-6 && (r.y - y).abs() < 1e-6,
            "case {k}: {r:?}"
        );
        assert!((r.amplitude - a).abs() < 1e-6 * a, "case {k}: {r:?}");
        assert!((r.background - b).abs() < 1e-6 * a, "case {k}: {r:?}");
        assert!((r.sigma - s).abs() < 1e-6, "case {k}: {r:?}");
        assert!(r.chi2 < 1e-12 * a * a, "case {k}: {r:?}");
        assert!(r.iterations < 20, "case {k}: {} iterations", r.iterations);
    }
}

#[test]
fn start_one_pixel_off_converges() {
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    let (w, h) = (15, 15);
    let truth = GaussSpot {
        x: 7.21,
        y: 6.64,
        amplitude: 400.0,
        sigma: 2.0,
    };
    let data = exact(w, h, 50.0, truth);
    for (dx, dy) in [(1.0, 0.0), (0.0, -1.0), (1.0, 1.0), (-1.0, 0.7)] {
        let start = InitialGuess {
            x: truth.x + dx,
            y: truth.y + dy,
            amplitude: Some(250.0),
            background: Some(40.0),
            sigma: Some(2.6),
        };
        let r = f
            .fit_f64(&data, w, h, &ctx(50.0, 1.0), Some(&start))
            .unwrap();
        assert!(r.converged);
        assert!(
            (r.x - truth.x).abs() < 1e-6 && (r.y - truth.y).abs() < 1e-6,
            "{dx},{dy}: {r:?}"
        );
        assert!((r.sigma - 2.0).abs() < 1e-6);
    }
    // With noise the start does not matter either: both starts reach the same minimum.
    let mut rng = TestRng::new(5);
    let noisy = render_f64(w, h, 50.0, &[truth], 20.0, &mut rng);
    let a = f.fit_f64(&noisy, w, h, &ctx(50.0, 20.0), None).unwrap();
    let start = InitialGuess {
        x: truth.x + 1.0,
        y: truth.y - 1.0,
        ..Default::default()
    };
    let b = f
        .fit_f64(&noisy, w, h, &ctx(50.0, 20.0), Some(&start))
        .unwrap();
    assert!(
        (a.x - b.x).abs() < 1e-5 && (a.y - b.y).abs() < 1e-5,
        "{a:?} vs {b:?}"
    );
}

#[test]
fn integer_pixels_fit_like_floats() {
    // The generic entry point on u16 pixels: quantisation (0.29 DN rms) is the only error.
    let truth = GaussSpot {
        x: 6.4,
        y: 7.7,
        amplitude: 30000.0,
        sigma: 1.7,
    };
    let data = exact(15, 15, 1000.0, truth);
    let img = quantize::<u16>(15, 15, &data, 65535);
    let r = gauss(
        img.view(),
        &SpotContext::new::<u16>(1000.0, 0.3),
        &GaussFitParams::default(),
    )
    .unwrap();
    assert!(
        (r.x - truth.x).abs() < 1e-4 && (r.y - truth.y).abs() < 1e-4,
        "{r:?}"
    );
    assert!(r.std_x.unwrap() < 1e-4);
}

#[test]
fn censored_clipped_gaussian_is_unbiased() {
    // Peak 4× the clip level: the core is flat. Censoring fits the wings only.
    let (w, sat) = (17usize, 4000u32);
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    let mut rng = TestRng::new(77);
    // Noise-free (clipped floats): the unsaturated pixels are exactly the model.
    for _ in 0..20 {
        let truth = GaussSpot {
            x: 8.0 + rng.uniform_in(-0.5, 0.5),
            y: 8.0 + rng.uniform_in(-0.5, 0.5),
            amplitude: 16000.0,
            sigma: 2.0,
        };
        let data: Vec<f64> = exact(w, w, 200.0, truth)
            .iter()
            .map(|v| v.min(sat as f64))
            .collect();
        let c = SpotContext {
            saturation: sat,
            ..SpotContext::new::<u16>(200.0, 10.0)
        };
        let r = f.fit_f64(&data, w, w, &c, None).unwrap();
        assert!(
            r.censored > 5 && r.flags.contains(Flags::SATURATED),
            "{r:?}"
        );
        assert!(
            (r.x - truth.x).abs() < 1e-6 && (r.y - truth.y).abs() < 1e-6,
            "{r:?}"
        );
        assert!((r.amplitude - 16000.0).abs() < 1e-3, "{r:?}");
        // Without censoring the flat top is fitted and A, σ are badly off.
        let mut g = GaussFitter::new(GaussFitParams {
            censor_saturated: false,
            ..Default::default()
        })
        .unwrap();
        let u = g.fit_f64(&data, w, w, &c, None).unwrap();
        assert!(u.amplitude < 0.5 * 16000.0, "{u:?}");
    }
    // With noise and integer pixels: unbiased over random sub-pixel positions.
    let n = 1500;
    let (mut ex, mut ey) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let truth = GaussSpot {
            x: 8.0 + rng.uniform_in(-0.5, 0.5),
            y: 8.0 + rng.uniform_in(-0.5, 0.5),
            amplitude: 16000.0,
            sigma: 2.0,
        };
        let data = render_f64(w, w, 200.0, &[truth], 40.0, &mut rng);
        let img = quantize::<u16>(w, w, &data, sat);
        let c = SpotContext {
            saturation: sat,
            ..SpotContext::new::<u16>(200.0, 40.0)
        };
        let r = f.fit(img.view(), &c, None).unwrap();
        ex.push(r.x - truth.x);
        ey.push(r.y - truth.y);
    }
    let (sx, sy) = (ErrStats::of(&ex), ErrStats::of(&ey));
    println!("censored A = 4×clip, s = 40: x {sx:?}\n                            y {sy:?}");
    assert!(sx.bias.abs() < 3.0 * sx.bias_se() + 1e-4 && sy.bias.abs() < 3.0 * sy.bias_se() + 1e-4);
    assert!(sx.rmse < 0.02 && sy.rmse < 0.02);
}

/// σ_x CRLB averaged (in variance) over a grid of sub-pixel positions.
fn crlb_rms(w: usize, c0: f64, amplitude: f64, sigma: f64, s: f64) -> f64 {
    let mut v = 0.0;
    let k = 5;
    for a in 0..k {
        for b in 0..k {
            let spot = GaussSpot {
                x: c0 - 0.5 + (a as f64 + 0.5) / k as f64,
                y: c0 - 0.5 + (b as f64 + 0.5) / k as f64,
                amplitude,
                sigma,
            };
            let (cx, _) = crlb_circular(w, w, &spot, s);
            v += cx * cx;
        }
    }
    (v / (k * k) as f64).sqrt()
}

/// The accuracy target of the brief: σ = 2 spots, SNR 15–25 dB, uniformly
/// random sub-pixel positions, RMSE ≤ 1.10 × CRLB and |bias| ≤ 0.005 px with at
/// least 3 standard errors of margin; the centroid alongside for comparison.
#[test]
fn gauss_fit_reaches_the_crlb() {
    let (w, sigma, s, bg) = (15usize, 2.0, 20.0, 1000.0);
    let c0 = (w / 2) as f64;
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    let cp = WeightedCentroidParams::default();
    println!(
        "Gaussian LSQ, σ = 2 px, {w}×{w} window, s = {s} DN, u16 pixels, uniform random sub-pixel centres"
    );
    println!(
        " SNR   n      bias_x    bias_y    std_x    rmse_x   rmse_y   CRLB    ratio_x ratio_y | centroid rmse_x ratio  | mean σ̂_x/std"
    );
    for (snr, n) in [
        (15.0, 10000),
        (17.5, 6000),
        (20.0, 4000),
        (22.5, 2500),
        (25.0, 2500),
    ] {
        let a = s * 10f64.powf(snr / 20.0);
        let crlb = crlb_rms(w, c0, a, sigma, s);
        let mut rng = TestRng::new(snr as u64 * 31 + 1);
        let (mut ex, mut ey, mut ec, mut rep) = (Vec::new(), Vec::new(), Vec::new(), 0.0);
        let mut failures = 0;
        for _ in 0..n {
            let truth = GaussSpot {
                x: c0 + rng.uniform_in(-0.5, 0.5),
                y: c0 + rng.uniform_in(-0.5, 0.5),
                amplitude: a,
                sigma,
            };
            let data = render_f64(w, w, bg, &[truth], s, &mut rng);
            let img = quantize::<u16>(w, w, &data, 65535);
            let c = SpotContext::new::<u16>(bg, s);
            match f.fit(img.view(), &c, None) {
                Ok(r) => {
                    ex.push(r.x - truth.x);
                    ey.push(r.y - truth.y);
                    rep += r.std_x.unwrap_or(f64::NAN);
                }
                Err(_) => failures += 1,
            }
            if let Some(cc) = centroid(img.view(), &c, &cp) {
                ec.push(cc.x - truth.x);
            }
        }
        let (sx, sy, sc) = (ErrStats::of(&ex), ErrStats::of(&ey), ErrStats::of(&ec));
        let rep = rep / ex.len() as f64;
        println!(
            "{snr:4.1} {n:6}  {:+.5}  {:+.5}  {:.5}  {:.5}  {:.5}  {:.5}  {:.3}   {:.3}  |  {:.5}  {:.2}  |  {:.3}",
            sx.bias,
            sy.bias,
            sx.std,
            sx.rmse,
            sy.rmse,
            crlb,
            sx.rmse / crlb,
            sy.rmse / crlb,
            sc.rmse,
            sc.rmse / crlb,
            rep / sx.std
        );
        assert_eq!(failures, 0, "{snr} dB: {failures} fits failed");
        for st in [sx, sy] {
            assert!(
                st.rmse <= 1.10 * crlb,
                "{snr} dB: rmse {} > 1.10 × CRLB {crlb}",
                st.rmse
            );
            assert!(
                3.0 * st.bias_se() <= 0.005,
                "{snr} dB: too few samples for the bias test"
            );
            assert!(st.bias.abs() <= 0.005, "{snr} dB: bias {}", st.bias);
        }
        // The reported uncertainty is honest (within 15 % of the scatter).
        assert!(
            (rep / sx.std - 1.0).abs() < 0.15,
            "{snr} dB: reported σ̂ {rep} vs std {}",
            sx.std
        );
        // The baseline is worse.
        assert!(sc.rmse > sx.rmse);
    }
}

#[test]
fn elliptical_model_recovers_shape() {
    let p = GaussFitParams {
        model: GaussModel::Elliptical,
        ..Default::default()
    };
    let mut f = GaussFitter::new(p).unwrap();
    // Circular truth (exact erf render): the quadrature model recovers it to its own accuracy.
    let (w, h) = (17, 17);
    let truth = GaussSpot {
        x: 8.3,
        y: 7.6,
        amplitude: 1000.0,
        sigma: 2.0,
    };
    let r = f
        .fit_f64(&exact(w, h, 10.0, truth), w, h, &ctx(10.0, 1.0), None)
        .unwrap();
    assert!(r.converged, "{r:?}");
    assert!(
        (r.x - 8.3).abs() < 1e-5 && (r.y - 7.6).abs() < 1e-5,
        "{r:?}"
    );
    assert!(
        (r.sigma_major - 2.0).abs() < 1e-4 && (r.sigma_minor - 2.0).abs() < 1e-4,
        "{r:?}"
    );
    assert!((r.amplitude - 1000.0).abs() < 0.1, "{r:?}");
    // Axis-aligned σx = 2.5, σy = 1.5: separable, rendered exactly with erf.
    let data: Vec<f64> = (0..w * h)
        .map(|k| {
            let (i, j) = ((k % w) as f64, (k / w) as f64);
            10.0 + 1000.0
                * 2.0
                * PI
                * 2.5
                * 1.5
                * crate::math::gauss_pixel_fraction(i, 8.2, 2.5)
                * crate::math::gauss_pixel_fraction(j, 7.9, 1.5)
        })
        .collect();
    let r = f.fit_f64(&data, w, h, &ctx(10.0, 1.0), None).unwrap();
    assert!(
        (r.x - 8.2).abs() < 1e-5 && (r.y - 7.9).abs() < 1e-5,
        "{r:?}"
    );
    assert!(
        (r.sigma_major - 2.5).abs() < 1e-4 && (r.sigma_minor - 1.5).abs() < 1e-4,
        "{r:?}"
    );
    assert!(r.angle.abs() < 1e-4, "{r:?}");
    // Rotated by 30°: rendered by a fine 40×40 midpoint rule (independent of the fitter).
    let (th, su, sv, x0, y0) = (30f64.to_radians(), 3.0, 1.4, 8.1, 8.45);
    let (c, s) = (th.cos(), th.sin());
    let m = 40;
    let data: Vec<f64> = (0..w * h)
        .map(|k| {
            let (i, j) = ((k % w) as f64, (k / w) as f64);
            let mut acc = 0.0;
            for a in 0..m {
                for b in 0..m {
                    let dx = i - 0.5 + (a as f64 + 0.5) / m as f64 - x0;
                    let dy = j - 0.5 + (b as f64 + 0.5) / m as f64 - y0;
                    let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                    acc += (-0.5 * (u * u / (su * su) + v * v / (sv * sv))).exp();
                }
            }
            5.0 + 800.0 * acc / (m * m) as f64
        })
        .collect();
    let r = f.fit_f64(&data, w, h, &ctx(5.0, 1.0), None).unwrap();
    assert!(r.converged, "{r:?}");
    assert!((r.x - x0).abs() < 1e-5 && (r.y - y0).abs() < 1e-5, "{r:?}");
    assert!(
        (r.sigma_major - su).abs() < 1e-3 && (r.sigma_minor - sv).abs() < 1e-3,
        "{r:?}"
    );
    assert!((r.angle - th).abs() < 1e-3, "{r:?}");
    assert!((r.amplitude - 800.0).abs() < 0.5, "{r:?}");
}

#[test]
fn poisson_weighting_is_the_better_estimator_for_shot_noise() {
    // Bright spot on a faint background, shot-noise dominated (gain 1 e⁻/DN, read 3 DN).
    let (w, n) = (15usize, 1500);
    let read = 3.0;
    let pw = GaussFitParams {
        weighting: Weighting::Poisson {
            gain: 1.0,
            read_noise: read,
            bias: 0.0,
        },
        uncertainty: Uncertainty::KnownNoise,
        ..Default::default()
    };
    let mut fw = GaussFitter::new(pw).unwrap();
    let mut fu = GaussFitter::new(GaussFitParams::default()).unwrap();
    let mut rng = TestRng::new(99);
    let (mut eu, mut ew, mut rep) = (Vec::new(), Vec::new(), 0.0);
    for _ in 0..n {
        let truth = GaussSpot {
            x: 7.0 + rng.uniform_in(-0.5, 0.5),
            y: 7.0 + rng.uniform_in(-0.5, 0.5),
            amplitude: 2000.0,
            sigma: 1.5,
        };
        let mean = exact(w, w, 10.0, truth);
        let data: Vec<f64> = mean
            .iter()
            .map(|&m| rng.poisson(m) + read * rng.normal())
            .collect();
        let img = quantize::<u16>(w, w, &data, 65535);
        let c = SpotContext::new::<u16>(10.0, (10.0 + read * read).sqrt());
        eu.push(fu.fit(img.view(), &c, None).unwrap().x - truth.x);
        let r = fw.fit(img.view(), &c, None).unwrap();
        ew.push(r.x - truth.x);
        rep += r.std_x.unwrap();
    }
    let (su, sw) = (ErrStats::of(&eu), ErrStats::of(&ew));
    println!(
        "shot noise: uniform {su:?}\n            weighted {sw:?}, mean reported σ̂_x {}",
        rep / n as f64
    );
    assert!(
        sw.rmse < su.rmse,
        "weighted {} vs uniform {}",
        sw.rmse,
        su.rmse
    );
    assert!(sw.bias.abs() < 3.0 * sw.bias_se() + 1e-4);
    // Absolute weights: the reported σ̂ matches the scatter.
    assert!(((rep / n as f64) / sw.std - 1.0).abs() < 0.15);
}

#[test]
fn caller_weights_and_bad_inputs() {
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    let truth = GaussSpot {
        x: 4.4,
        y: 4.6,
        amplitude: 3000.0,
        sigma: 1.5,
    };
    let data = exact(9, 9, 100.0, truth);
    let img = quantize::<u16>(9, 9, &data, 65535);
    let c = SpotContext::new::<u16>(100.0, 1.0);
    let r = f
        .fit_weighted(img.view(), &c, &vec![0.25; 81], None)
        .unwrap();
    assert!((r.x - 4.4).abs() < 1e-3);
    assert!(matches!(
        f.fit_weighted(img.view(), &c, &[1.0; 3], None),
        Err(FitFailure::BadWeights(_))
    ));
    assert!(matches!(
        f.fit_weighted(img.view(), &c, &vec![f64::NAN; 81], None),
        Err(FitFailure::BadWeights(_))
    ));
    // Too small, fully saturated, flat: errors or a fit, never a panic.
    let tiny = Image::<u8>::filled(2, 2, 9);
    assert!(matches!(
        f.fit(tiny.view(), &SpotContext::new::<u8>(0.0, 1.0), None),
        Err(FitFailure::TooFewPixels { .. })
    ));
    let full = Image::<u8>::filled(9, 9, 255);
    assert!(matches!(
        f.fit(full.view(), &SpotContext::new::<u8>(255.0, 0.0), None),
        Err(FitFailure::TooFewPixels { .. })
    ));
    let flat = Image::<u8>::filled(9, 9, 40);
    let _ = f.fit(flat.view(), &SpotContext::new::<u8>(40.0, 0.0), None);
    let _ = f.fit(
        flat.view(),
        &SpotContext::new::<u8>(f64::NAN, f64::NAN),
        None,
    );
    assert!(f.fit_f64(&[], 0, 0, &ctx(0.0, 1.0), None).is_err());
    assert!(f.fit_f64(&[1.0; 5], 2, 2, &ctx(0.0, 1.0), None).is_err());
    let bad = GaussFitParams {
        max_sigma: 0.1,
        ..Default::default()
    };
    assert!(bad.validate().is_err());
    assert!(matches!(
        gauss(img.view(), &c, &bad),
        Err(FitFailure::InvalidParams(_))
    ));
    let bad = GaussFitParams {
        weighting: Weighting::Poisson {
            gain: 0.0,
            read_noise: 1.0,
            bias: 0.0,
        },
        ..Default::default()
    };
    assert!(GaussFitter::new(bad).is_err());
}

#[test]
fn fit_speed() {
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    let mut rng = TestRng::new(3);
    let imgs: Vec<Image<u16>> = (0..200)
        .map(|_| {
            let t = GaussSpot {
                x: 7.0 + rng.uniform_in(-0.5, 0.5),
                y: 7.0 + rng.uniform_in(-0.5, 0.5),
                amplitude: 200.0,
                sigma: 2.0,
            };
            quantize::<u16>(
                15,
                15,
                &render_f64(15, 15, 1000.0, &[t], 20.0, &mut rng),
                65535,
            )
        })
        .collect();
    let c = SpotContext::new::<u16>(1000.0, 20.0);
    let t0 = std::time::Instant::now();
    let mut iters = 0;
    for _ in 0..5 {
        for img in &imgs {
            iters += f.fit(img.view(), &c, None).unwrap().iterations;
        }
    }
    let dt = t0.elapsed().as_secs_f64() / 1000.0;
    println!(
        "circular fit, 15×15, 20 dB: {:.1} µs per spot ({:.0} spots/s), {:.1} iterations on average",
        dt * 1e6,
        1.0 / dt,
        iters as f64 / 1000.0
    );
}

#[test]
fn known_background_slope_is_removed() {
    // A tilted background of 3 DN/px in x and −2 DN/px in y under a 300 DN spot:
    // flat-background fits are pulled by ≈ 4·g·σ²/A; with the plane known they are exact.
    let (w, h) = (15usize, 13usize);
    let truth = GaussSpot {
        x: 7.3,
        y: 5.8,
        amplitude: 300.0,
        sigma: 1.8,
    };
    let (gx, gy) = (3.0, -2.0);
    let data: Vec<f64> = exact(w, h, 0.0, truth)
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let (i, j) = ((k % w) as f64, (k / w) as f64);
            v + 500.0 + gx * (i - 7.0) + gy * (j - 6.0)
        })
        .collect();
    let mut c = ctx(500.0, 1.0);
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    let flat = f.fit_f64(&data, w, h, &c, None).unwrap();
    c.gradient_x = gx;
    c.gradient_y = gy;
    let r = f.fit_f64(&data, w, h, &c, None).unwrap();
    println!(
        "tilted background: flat fit x {:.4} y {:.4}, plane-aware x {:.6} y {:.6}",
        flat.x, flat.y, r.x, r.y
    );
    assert!((flat.x - truth.x).abs() > 0.05);
    assert!(
        (r.x - truth.x).abs() < 1e-6 && (r.y - truth.y).abs() < 1e-6,
        "{r:?}"
    );
    assert!((r.background - 500.0).abs() < 1e-4);
    // The centroid subtracts the same plane: a symmetric spot at the centre is exact.
    let sym: Vec<u16> = exact(
        w,
        h,
        0.0,
        GaussSpot {
            x: 7.0,
            y: 6.0,
            ..truth
        },
    )
    .iter()
    .enumerate()
    .map(|(k, v)| {
        let (i, j) = ((k % w) as f64, (k / w) as f64);
        (100.0 * v + 5000.0 + 100.0 * (i - 7.0) - 50.0 * (j - 6.0)) as u16
    })
    .collect();
    let img = Image::from_vec(w, h, sym).unwrap();
    let mut cc = SpotContext::new::<u16>(5000.0, 1.0);
    let p = WeightedCentroidParams {
        threshold_sigma: 0.0,
        ..Default::default()
    };
    let tilted = centroid(img.view(), &cc, &p).unwrap();
    cc.gradient_x = 100.0;
    cc.gradient_y = -50.0;
    let fixed = centroid(img.view(), &cc, &p).unwrap();
    assert!((tilted.x - 7.0).abs() > 0.01);
    assert!(
        (fixed.x - 7.0).abs() < 2e-4 && (fixed.y - 6.0).abs() < 2e-4,
        "{fixed:?}"
    );
}

/// Noise-free systematic errors (pixel locking, truncation) against σ: the
/// centroid's position-dependent bias, which random positions turn into RMSE,
/// and the pixel-integrated fit, which has none.
#[test]
fn pixel_locking_table() {
    let w = 15usize;
    let mut f = GaussFitter::new(GaussFitParams::default()).unwrap();
    let mut rng = TestRng::new(404);
    println!("noise-free systematic error over 400 random sub-pixel centres, {w}×{w} window");
    println!(" σ     centroid(3σ thr) rms / max   centroid(no thr) rms / max   gauss rms / max");
    for sigma in [0.5, 0.7, 1.0, 1.5, 2.0] {
        let (mut c3, mut c0, mut g) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..400 {
            let t = GaussSpot {
                x: 7.0 + rng.uniform_in(-0.5, 0.5),
                y: 7.0 + rng.uniform_in(-0.5, 0.5),
                amplitude: 1000.0,
                sigma,
            };
            let data = exact(w, w, 100.0, t);
            let ctx3 = SpotContext::new::<u16>(100.0, 10.0);
            let img = Image::<u16>::from_vec(
                w,
                w,
                data.iter().map(|v| (v * 16.0).round() as u16).collect(),
            )
            .unwrap();
            let ctx_img = SpotContext::new::<u16>(1600.0, 160.0);
            c3.push(
                centroid(img.view(), &ctx_img, &WeightedCentroidParams::default())
                    .unwrap()
                    .x
                    - t.x,
            );
            let p0 = WeightedCentroidParams {
                threshold_sigma: 0.0,
                ..Default::default()
            };
            c0.push(centroid(img.view(), &ctx_img, &p0).unwrap().x - t.x);
            g.push(f.fit_f64(&data, w, w, &ctx3, None).unwrap().x - t.x);
        }
        let rm = |v: &[f64]| {
            (
                ErrStats::of(v).rmse,
                v.iter().fold(0.0f64, |m, e| m.max(e.abs())),
            )
        };
        let ((a, b), (c, d), (e, gm)) = (rm(&c3), rm(&c0), rm(&g));
        println!(
            " {sigma:.1}   {a:.5} / {b:.5}              {c:.5} / {d:.5}              {e:.1e} / {gm:.1e}"
        );
        assert!(gm < 1e-6, "σ = {sigma}: gauss systematic error {gm}");
    }
}
