use super::*;
use crate::adaptive::testutil::{Disc, Rng, render};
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
    let mut rng = Rng::new(1);
    let img: Image<u8> = render(64, 64, &[disc(30.3, 33.8, 10.0)], 20.0, 2.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let mut t = Trace::new();
    let d = p.process(img.view(), None, Some(&mut t)).unwrap();
    assert_eq!(d.spots.len(), 1, "{:?}", t.notes);
    let s = &d.spots[0];
    println!("{s:?}");
    assert!((s.x - 30.3).abs() < 0.05 && (s.y - 33.8).abs() < 0.05, "{s:?}");
}

use crate::adaptive::testutil::{Stats, crlb_x, stats};

/// One accuracy scenario: `frames` frames of 9 discs of diameter `d` at random
/// sub-pixel positions, additive noise `s`, 8-bit, background 20, plateau 470
/// (clipped at 255 halfway up the edge), edge blur 0.7 px.
fn study(locator: &mut dyn Locator, d: f64, s: f64, frames: usize, seed: u64) -> (Stats, f64, usize) {
    let mut rng = Rng::new(seed);
    let mut errs = Vec::new();
    let mut missed = 0;
    for _ in 0..frames {
        let discs: Vec<Disc> = (0..9)
            .map(|i| {
                let (gx, gy) = ((i % 3) as f64, (i / 3) as f64);
                Disc {
                    x: 20.0 + 40.0 * gx + rng.uniform(),
                    y: 20.0 + 40.0 * gy + rng.uniform(),
                    diameter: d,
                    edge_sigma: 0.7,
                    plateau: 470.0,
                }
            })
            .collect();
        let img: Image<u8> = render(120, 120, &discs, 20.0, s, 255, &mut rng);
        let found = locator.locate(img.view().into(), None).unwrap();
        for t in &discs {
            let best = found
                .spots
                .iter()
                .min_by(|a, b| a.center().distance(Point::new(t.x, t.y)).total_cmp(&b.center().distance(Point::new(t.x, t.y))));
            match best {
                Some(b) if b.center().distance(Point::new(t.x, t.y)) < 2.0 => {
                    errs.push(b.x - t.x);
                    errs.push(b.y - t.y);
                }
                _ => missed += 1,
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
                edge_sigma: 0.7,
                plateau: 470.0,
            };
            acc += crlb_x(&dd, 20.0, s, 255.0).powi(2);
        }
        (acc / 4.0).sqrt()
    };
    (stats(&errs), bound, missed)
}

#[test]
fn accuracy_study_prints_table() {
    let mut adaptive = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let mut zern = crate::baselines::zernike::ZernikeLocator::new(Default::default()).unwrap();
    println!("{:>4} {:>4} | {:>8} {:>8} {:>8} {:>8} {:>6} | {:>8} {:>8} {:>6}", "D", "s", "bias", "std", "rmse", "crlb", "ratio", "Z rmse", "Z bias", "miss");
    for &s in &[1.0, 3.0, 8.0] {
        for &d in &[8.0, 10.0, 12.0, 15.0] {
            let (a, bound, miss) = study(&mut adaptive, d, s, 8, 100 + d as u64 * 10 + s as u64);
            let (z, _, zmiss) = study(&mut zern, d, s, 8, 100 + d as u64 * 10 + s as u64);
            println!(
                "{d:>4} {s:>4} | {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>6.2} | {:>8.4} {:>8.4} {:>3}/{:<3}",
                a.bias, a.std, a.rmse, bound, a.rmse / bound, z.rmse, z.bias, miss, zmiss
            );
        }
    }
}

/// Noise-free floor on 16-bit data (plateau 470·256 clipped at 255·256): the
/// deterministic, position-dependent error of a configuration.
fn floor(params: AdaptiveParams, d: f64, frames: usize, seed: u64) -> Stats {
    let mut p = AdaptivePipeline::new(params).unwrap();
    let mut rng = Rng::new(seed);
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
            if let Some(b) = found.spots.iter().find(|s| s.center().distance(Point::new(t.x, t.y)) < 2.0) {
                errs.push(b.x - t.x);
                errs.push(b.y - t.y);
            }
        }
    }
    stats(&errs)
}

#[test]
fn floor_experiments() {
    let base = AdaptiveParams { saturation: Some(255 * 256), ..AdaptiveParams::default() };
    let show = |name: &str, p: AdaptiveParams| {
        let s = floor(p, 10.0, 6, 5);
        println!("{name:<40} rmse {:.4} bias {:+.4} n {}", s.rmse, s.bias, s.n);
    };
    show("default", base.clone());
    show("no rejection", AdaptiveParams { circle: CircleFitParams { rejection_lambda: None, ..base.circle.clone() }, ..base.clone() });
    show("R=1", AdaptiveParams { upsample: UpsampleParams { factor: 1 }, ..base.clone() });
    show("R=5", AdaptiveParams { upsample: UpsampleParams { factor: 5 }, ..base.clone() });
    show("step model", AdaptiveParams { zernike: ZernikeParams { model: super::super::zernike::EdgeModel::Step, ..base.zernike.clone() }, ..base.clone() });
    for w in [0.2, 0.45, 0.55] {
        show(&format!("w={w}"), AdaptiveParams { zernike: ZernikeParams { ramp_width: w, ..base.zernike.clone() }, ..base.clone() });
    }
    show("blurred source", AdaptiveParams { source: SubImageSource::Blurred, ..base.clone() });
    show("sobel 0.2", AdaptiveParams { sobel: SobelParams { threshold: super::super::sobel::SobelThreshold::RelativeToMax(0.2), ..base.sobel.clone() }, ..base.clone() });
    show("offset limit 0.7", AdaptiveParams { zernike: ZernikeParams { offset_limit: 0.7, ..base.zernike.clone() }, ..base.clone() });
    show("offset limit 3", AdaptiveParams { zernike: ZernikeParams { offset_limit: 3.0, ..base.zernike.clone() }, ..base.clone() });
    show("N=5", AdaptiveParams { zernike: ZernikeParams { mask_size: 5, ..base.zernike.clone() }, ..base.clone() });
    show("N=9", AdaptiveParams { zernike: ZernikeParams { mask_size: 9, ..base.zernike.clone() }, ..base.clone() });
}
