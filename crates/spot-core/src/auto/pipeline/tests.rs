//! The choices `auto` makes, each on the scene it is for.

use super::*;
use crate::testutil::TestRng;

/// Renders Gaussian spots `(x, y, flux, σ)` on `bg + gx·x`, with shot noise
/// (`gain` e⁻/DN) and read noise, clipped at `full`.
fn frame_u16(
    w: usize,
    h: usize,
    spots: &[(f64, f64, f64, f64)],
    bg: f64,
    gx: f64,
    gain: f64,
    read: f64,
    full: u32,
    rng: &mut TestRng,
) -> Image<u16> {
    let data: Vec<u16> = (0..w * h)
        .map(|k| {
            let (i, j) = ((k % w) as f64, (k / w) as f64);
            let signal: f64 = spots
                .iter()
                .map(|&(x, y, f, s)| {
                    f * gauss_pixel_fraction(i, x, s) * gauss_pixel_fraction(j, y, s)
                })
                .sum();
            let mean = bg + gx * i + signal;
            let electrons = rng.poisson((mean * gain).max(0.0));
            let v = electrons / gain + read * rng.normal();
            v.round().clamp(0.0, full as f64) as u16
        })
        .collect();
    Image::from_vec(w, h, data).unwrap()
}

fn locate(img: &Image<u16>, params: AutoParams) -> Detections {
    let mut auto = AutoLocator::new(params).unwrap();
    auto.locate(FrameView::from(img.view()), None).unwrap()
}

#[test]
fn hot_pixels_next_to_a_spot_neither_count_nor_pull() {
    let mut rng = TestRng::new(3);
    let mut img = frame_u16(
        48,
        40,
        &[(20.4, 18.7, 20000.0, 1.3)],
        100.0,
        0.0,
        1.0,
        3.0,
        4095,
        &mut rng,
    );
    // Full-scale hot pixels 3 px from the spot, and a lone one far away.
    for (x, y) in [(23, 18), (20, 15), (40, 30)] {
        img.row_mut(y)[x] = 4095;
    }
    let found = locate(
        &img,
        AutoParams {
            saturation: Some(4095),
            ..AutoParams::default()
        },
    );
    assert_eq!(found.spots.len(), 1, "{:?}", found.spots);
    let s = &found.spots[0];
    assert!(
        (s.x - 20.4).abs() < 0.05 && (s.y - 18.7).abs() < 0.05,
        "{s:?}"
    );
}

#[test]
fn close_pair_is_split_and_an_isolated_spot_is_not() {
    let mut rng = TestRng::new(11);
    // σ = 1.2 px (FWHM 2.83 px): a pair 1.5 FWHM apart and a lone spot.
    let spots = [
        (20.0, 20.3, 15000.0, 1.2),
        (24.2, 20.5, 10000.0, 1.2),
        (50.6, 30.2, 15000.0, 1.2),
    ];
    let img = frame_u16(72, 48, &spots, 80.0, 0.0, 2.0, 2.0, 65535, &mut rng);
    let found = locate(&img, AutoParams::default());
    assert_eq!(found.spots.len(), 3, "{:?}", found.spots);
    for t in spots {
        let s = found
            .spots
            .iter()
            .min_by(|a, b| {
                (a.x - t.0)
                    .hypot(a.y - t.1)
                    .total_cmp(&(b.x - t.0).hypot(b.y - t.1))
            })
            .unwrap();
        assert!((s.x - t.0).hypot(s.y - t.1) < 0.15, "{s:?} vs {t:?}");
    }
    let lone = found.spots.iter().find(|s| s.x > 40.0).unwrap();
    assert_eq!(lone.model, SpotModel::Gaussian);
    assert!(!lone.flags.contains(Flags::CROWDED));
    assert!(
        found
            .spots
            .iter()
            .filter(|s| s.x < 40.0)
            .all(|s| s.model == SpotModel::GaussianGroup && s.flags.contains(Flags::CROWDED))
    );
}

#[test]
fn a_gradient_does_not_pull_and_flux_error_is_reported() {
    let mut rng = TestRng::new(5);
    let img = frame_u16(
        40,
        40,
        &[(19.3, 20.6, 3000.0, 1.5)],
        50.0,
        0.2,
        4.0,
        2.0,
        65535,
        &mut rng,
    );
    let found = locate(&img, AutoParams::default());
    assert_eq!(found.spots.len(), 1);
    let s = &found.spots[0];
    assert!(
        (s.x - 19.3).abs() < 0.1 && (s.y - 20.6).abs() < 0.1,
        "{s:?}"
    );
    let fe = s.flux_err.unwrap();
    assert!(fe > 0.0 && (s.flux - 3000.0).abs() < 5.0 * fe, "{s:?}");
}

#[test]
fn a_saturated_disc_gets_the_disc_model() {
    let img = Image::<u8>::from_fn(64, 48, |x, y| {
        let r = ((x as f64 - 30.4).powi(2) + (y as f64 - 21.7).powi(2)).sqrt();
        let v = 10.0 + 400.0 * 0.5 * (1.0 + ((5.0 - r) / 0.8).tanh());
        v.min(255.0) as u8
    });
    let mut auto = AutoLocator::new(AutoParams::default()).unwrap();
    let found = auto.locate(FrameView::from(img.view()), None).unwrap();
    assert_eq!(found.spots.len(), 1);
    let s = &found.spots[0];
    assert_eq!(
        (s.model, s.method),
        (SpotModel::ClippedDisc, MethodKind::Auto)
    );
    assert!(
        (s.x - 30.4).abs() < 0.05 && (s.y - 21.7).abs() < 0.05,
        "{s:?}"
    );
}

/// A sharp-edged block (a cosmic-ray track: saturated and near-saturated
/// pixels, none on a ramp) is not a spot; saturated and undersampled small
/// stars in the same frame are.
#[test]
fn binary_blocks_are_not_spots_and_small_saturated_stars_are() {
    let mut rng = TestRng::new(8);
    let stars = [
        (14.3, 12.6, 40000.0, 0.8), // saturated core
        (44.7, 30.2, 3000.0, 0.7),  // undersampled, unsaturated
    ];
    let mut img = frame_u16(64, 48, &stars, 100.0, 0.0, 1.0, 3.0, 4095, &mut rng);
    // A cosmic-ray track as a hit deposits it: a diagonal band, 2–3 px wide,
    // of saturated pixels and pixels at 92 % of full scale, nothing between.
    let mut set = |x: usize, y: usize, v: u16| img.row_mut(y)[x] = v;
    for k in 0..5 {
        set(30 + k, 20 - k, 4095);
        set(31 + k, 20 - k, if k % 2 == 0 { 3770 } else { 4095 });
        set(30 + k, 21 - k, if k % 2 == 1 { 3770 } else { 4095 });
    }
    let found = locate(
        &img,
        AutoParams {
            saturation: Some(4095),
            ..AutoParams::default()
        },
    );
    let near = |x: f64, y: f64| found.spots.iter().any(|s| (s.x - x).hypot(s.y - y) < 0.5);
    assert!(near(14.3, 12.6) && near(44.7, 30.2), "{:?}", found.spots);
    assert_eq!(found.spots.len(), 2, "blocks reported: {:?}", found.spots);
}

#[test]
fn a_group_of_five_is_fitted_whole_and_its_sigma_is_calibrated() {
    // Five σ = 1.5 px stars 7–8 px apart (≈ 2 FWHM; a star tracker's crowded group,
    // more than the old cap of four components) among isolated stars, shot
    // noise known (gain 0.5 e⁻/DN, so κ = 2): every star within a tenth of a
    // pixel, and the frame's κ, measured from the fits, close to 2 — a group
    // the model fits badly must not inflate every spot's variance.
    let mut rng = TestRng::new(5);
    let group = [
        (30.0, 30.0, 60000.0, 1.5),
        (37.0, 31.5, 40000.0, 1.5),
        (31.0, 37.5, 30000.0, 1.5),
        (23.4, 33.5, 50000.0, 1.5),
        (35.5, 24.0, 25000.0, 1.5),
    ];
    let lone = [(70.2, 20.6, 50000.0, 1.5), (72.7, 50.1, 30000.0, 1.5)];
    let spots: Vec<_> = group.iter().chain(&lone).copied().collect();
    let img = frame_u16(96, 64, &spots, 200.0, 0.0, 0.5, 4.0, 65535, &mut rng);
    let mut trace = Trace::default();
    let mut auto = AutoLocator::new(AutoParams::default()).unwrap();
    let found = auto
        .locate(FrameView::from(img.view()), Some(&mut trace))
        .unwrap();
    assert_eq!(found.spots.len(), spots.len(), "{:?}", found.spots);
    for t in &spots {
        let d = found
            .spots
            .iter()
            .map(|s| (s.x - t.0).hypot(s.y - t.1))
            .fold(f64::INFINITY, f64::min);
        assert!(d < 0.1, "{t:?} missed by {d:.3} px: {:?}", found.spots);
    }
    let kappa: f64 = trace
        .notes
        .iter()
        .find_map(|n| n.split("κ = ").nth(1))
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect("κ in the trace");
    assert!((1.5..2.7).contains(&kappa), "κ = {kappa}");
}

#[test]
fn the_frame_kappa_is_the_median_fit_not_the_worst() {
    // Three fits agree on κ ≈ 1; one misfit group has a hundred times the
    // excess per DN of signal. The ratio of sums would be ≈ 34.
    let fit = |excess: f64, signal: f64| GroupFit {
        components: Vec::new(),
        sigma: 1.5,
        background: 0.0,
        cost: 0.0,
        pixels: 100,
        converged: true,
        excess: (excess, signal),
        p: Vec::new(),
    };
    let jobs: Vec<Job> = [(1000.0, 1000.0), (1100.0, 1000.0), (900.0, 1000.0)]
        .into_iter()
        .chain([(100_000.0, 1000.0)])
        .map(|(e, s)| Job {
            window: Window::default(),
            rect: Rect::new(0, 0, 1, 1),
            own_box: Rect::new(0, 0, 1, 1),
            own: 1,
            start: Start {
                plane: (0.0, 0.0, 0.0),
                sigma: 1.5,
                components: Vec::new(),
            },
            fit: Some(fit(e, s)),
            candidate: Candidate {
                bbox: Rect::new(0, 0, 1, 1),
                cutout: Rect::new(0, 0, 1, 1),
                area: 1,
                peak: 1,
                peak_x: 0,
                peak_y: 0,
                flux: 1.0,
                background: 0.0,
                gradient_x: 0.0,
                gradient_y: 0.0,
                saturated: 0,
                maxima: 1,
                flags: Flags::default(),
            },
            min_sigma: 0.3,
        })
        .collect();
    let kappa = pooled_kappa(&jobs, 1.0, 65535);
    assert!((0.9..=1.1).contains(&kappa), "κ = {kappa}");
}

#[test]
fn a_large_beam_with_fringes_is_one_spot() {
    // A σ = 20 px laser beam on a 16-bit camera, its profile modulated by
    // ±16 % etalon fringes: not Gaussian, yet one spot. (With ±20 % fringes,
    // or an elliptical beam, `auto` still reports a group: the model has one
    // circular width.)
    let mut rng = TestRng::new(9);
    let (w, h, cx, cy, s) = (200usize, 180usize, 101.3, 88.6, 20.0);
    let data: Vec<u16> = (0..w * h)
        .map(|k| {
            let (x, y) = ((k % w) as f64, (k / w) as f64);
            let r2 = (x - cx).powi(2) + (y - cy).powi(2);
            let fringe = 1.0 + 0.16 * (0.45 * (x + 0.6 * y)).sin();
            let mean = 3000.0 + 40000.0 * (-0.5 * r2 / (s * s)).exp() * fringe;
            let e = rng.poisson(mean * 0.2);
            (e / 0.2 + 20.0 * rng.normal()).round().clamp(0.0, 65535.0) as u16
        })
        .collect();
    let img = Image::from_vec(w, h, data).unwrap();
    let found = locate(&img, AutoParams::default());
    assert_eq!(found.spots.len(), 1, "{:?}", found.spots);
    let b = &found.spots[0];
    assert!((b.x - cx).hypot(b.y - cy) < 0.5, "{b:?}");
}

#[test]
fn a_track_beside_a_spot_and_a_hot_pixel_at_its_peak_neither_hide_nor_split_it() {
    // The hot-pixels family's two failures: a cosmic-ray block 5 px from a
    // star merged into its candidate (the fit ran onto the block and the star
    // was dropped with it), and a full-scale pixel beside a star's peak,
    // which the data's test spares (an undersampled core looks like that)
    // and the fit split into narrow components. Hot pixels alone, whose
    // lack of a wing the 3×3 protection of a candidate's peak once ignored,
    // are no spots.
    let mut rng = TestRng::new(11);
    let stars = [(20.4, 20.1, 1700.0, 1.35), (50.6, 21.3, 1700.0, 1.3)];
    let mut img = frame_u16(72, 40, &stars, 10.0, 0.0, 4.0, 2.0, 255, &mut rng);
    for (x, y) in [(22, 25), (23, 25), (24, 25), (23, 26), (24, 26), (25, 26)] {
        img.row_mut(y)[x] = 255;
    }
    img.row_mut(20)[51] = 255;
    // Lone hot pixels and a vertical pair of them, far from both: no spots.
    for (x, y) in [(36, 32), (40, 8), (64, 30)] {
        img.row_mut(y)[x] = 255;
    }
    img.row_mut(30)[8] = 255;
    img.row_mut(31)[8] = 255;
    // As the 8-bit frames of the hot-pixels family store it.
    let img8 = Image::<u8>::from_fn(72, 40, |x, y| img.view().get(x, y) as u8);
    let mut auto = AutoLocator::new(AutoParams::default()).unwrap();
    let found = auto.locate(FrameView::from(img8.view()), None).unwrap();
    assert_eq!(found.spots.len(), 2, "{:?}", found.spots);
    for t in &stars {
        let d = found
            .spots
            .iter()
            .map(|s| (s.x - t.0).hypot(s.y - t.1))
            .fold(f64::INFINITY, f64::min);
        assert!(d < 0.1, "{t:?} missed by {d:.3} px: {:?}", found.spots);
    }
}

#[test]
fn the_wing_of_a_source_outside_the_frame_is_no_spot() {
    // A wide beam centred beyond the frame's corner lights the corner with a
    // smooth slope; the fit's centre runs to the window's bound, where no
    // centre is determined. Only the star is a spot.
    let mut rng = TestRng::new(13);
    let sources = [(-12.0, -10.0, 3.0e5, 10.0), (40.3, 33.6, 3000.0, 1.3)];
    let img = frame_u16(64, 56, &sources, 10.0, 0.0, 4.0, 1.0, 255, &mut rng);
    let img8 = Image::<u8>::from_fn(64, 56, |x, y| img.view().get(x, y) as u8);
    let mut auto = AutoLocator::new(AutoParams::default()).unwrap();
    let found = auto.locate(FrameView::from(img8.view()), None).unwrap();
    assert_eq!(found.spots.len(), 1, "{:?}", found.spots);
    let s = &found.spots[0];
    assert!((s.x - 40.3).hypot(s.y - 33.6) < 0.1, "{s:?}");
}

#[test]
fn a_bright_misfit_does_not_set_every_spots_uncertainty() {
    // Eight stars and the wing of a beam centred beyond the corner, which
    // holds more light than the stars together and fits no Gaussian in the
    // frame: the frame's shot-noise term, and with it every star's σ, is the
    // stars' own (it was the beam's, 10× the camera's, σ 2.4× too large).
    let stars: Vec<(f64, f64, f64, f64)> = (0..8)
        .map(|k| {
            let (i, j) = ((k % 4) as f64, (k / 4) as f64);
            (30.3 + 33.0 * i, 60.6 + 50.0 * j, 1500.0, 1.5)
        })
        .collect();
    let beam = (-30.0, -30.0, 1.5e6, 25.0);
    let sigmas = |with_beam: bool| {
        let mut rng = TestRng::new(17);
        let mut sources = stars.clone();
        if with_beam {
            sources.push(beam);
        }
        let img = frame_u16(160, 160, &sources, 10.0, 0.0, 40.0, 0.5, 255, &mut rng);
        let found = locate(&img, AutoParams::default());
        stars
            .iter()
            .map(|&(x, y, _, _)| {
                let s = found
                    .spots
                    .iter()
                    .find(|s| (s.x - x).hypot(s.y - y) < 0.5)
                    .unwrap_or_else(|| panic!("star at ({x}, {y}) missed: {:?}", found.spots));
                s.sigma_x.unwrap()
            })
            .collect::<Vec<_>>()
    };
    let (alone, beside) = (sigmas(false), sigmas(true));
    for (a, b) in alone.iter().zip(&beside) {
        assert!(
            (b / a - 1.0).abs() < 0.15,
            "σ_x {b:.4} beside the beam, {a:.4} without"
        );
    }
}

#[test]
fn a_bright_star_beside_a_crowded_group_is_kept() {
    // Frame 0 of `star-field` (seed 12, as in docs/accuracy.md), 60 × 60 px
    // about (147, 150): star A (146.3, 144.9) at 70σ lies 10 px from C
    // (150.2, 155.3), whose faint neighbour B (1:5.6, 6 px) is unresolved, so
    // C's group fits badly (χ²/dof ≈ 4) with or without A. The prune measured
    // the fall A explains in units of that misfit but the excess it must
    // explain a share of in raw units, and dropped A.
    use crate::image::Frame;
    use crate::sim::scenarios::{Scenario, ScenarioParams};
    let params = ScenarioParams {
        seed: 12,
        ..ScenarioParams::default()
    };
    let (frame, _) = Scenario::by_name("star-field", params)
        .unwrap()
        .frame(0)
        .unwrap();
    let Frame::U16(full) = frame else {
        panic!("star-field is 16-bit");
    };
    let (x0, y0) = (117, 120);
    let crop = Image::<u16>::from_fn(60, 60, |x, y| full.get(x0 + x, y0 + y));
    let found = locate(&crop, AutoParams::default());
    for (x, y) in [(146.27, 144.88), (150.19, 155.33)] {
        let (cx, cy) = (x - x0 as f64, y - y0 as f64);
        assert!(
            found.spots.iter().any(|s| (s.x - cx).hypot(s.y - cy) < 0.5),
            "star at ({x}, {y}) missed: {:?}",
            found.spots
        );
    }
}
