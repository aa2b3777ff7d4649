//! Property tests of every registered method over random frames and random
//! valid parameters (proptest, fixed seeds, stable toolchain):
//!
//! * random frames — 1×1 to 300×300, 8 or 16 bit, background, noise, 0–8
//!   Gaussian spots of random size anywhere (also centred off the frame), the
//!   signal clipped at a random full-well level — and random valid parameters
//!   (the default or the paper preset, a random saturation level, and a few
//!   numeric parameters scaled by 0.5–2× where the result still validates)
//!   never panic and never fail;
//! * every reported spot has a finite centre inside the frame (the border
//!   contract of `Locator`), and inside the clipped ROI for `locate_in`;
//! * the result is deterministic: the same locator run twice and a fresh one
//!   give the same result, bit for bit, and so do 1 and 2 rayon threads.
//!
//! Cost: `cargo test -p spot-core --test reliability` — see the report; the
//! case counts below keep it well under a minute.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use serde_json::Value;
use spot_core::registry::{self, MethodConfig};
use spot_core::spot::MethodKind;
use spot_core::{Detections, Frame, Image, Rect};

/// SplitMix64: the frames and parameter draws of one case come from its seed,
/// so proptest shrinks sizes and spot counts while the seed stays fixed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(0.0, 1.0);
        let u2 = self.uniform(0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A random frame: its storage maximum, the full-well (clip) level, and pixels.
fn random_frame(w: usize, h: usize, sixteen: bool, spots: usize, rng: &mut Rng) -> (Frame, u32) {
    let max = if sixteen {
        [1023.0, 4095.0, 65535.0][rng.below(3) as usize]
    } else {
        255.0
    };
    let clip = (max * rng.uniform(0.3, 1.0)).round().max(1.0);
    let background = max * rng.uniform(0.0, 0.3);
    let noise = max * rng.uniform(0.0, 0.05);
    let blobs: Vec<(f64, f64, f64, f64)> = (0..spots)
        .map(|_| {
            (
                rng.uniform(-3.0, w as f64 + 3.0),
                rng.uniform(-3.0, h as f64 + 3.0),
                rng.uniform(0.4, 5.0),
                max * rng.uniform(0.05, 1.5),
            )
        })
        .collect();
    let mut data = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let mut v = background + noise * rng.normal();
            for &(x, y, s, a) in &blobs {
                let r2 = (i as f64 - x).powi(2) + (j as f64 - y).powi(2);
                if r2 < 100.0 * s * s {
                    v += a * (-r2 / (2.0 * s * s)).exp();
                }
            }
            data.push(v.round().clamp(0.0, clip));
        }
    }
    let frame = if sixteen {
        Frame::U16(Image::from_vec(w, h, data.iter().map(|&v| v as u16).collect()).unwrap())
    } else {
        Frame::U8(Image::from_vec(w, h, data.iter().map(|&v| v as u8).collect()).unwrap())
    };
    (frame, clip as u32)
}

/// Random valid parameters of `kind`: the default or the paper preset, a
/// saturation level (none, the clip level, or anything in `[1, max]`), and up
/// to three numeric parameters scaled by 0.5–2× (each kept only if the result
/// validates).
fn random_config(kind: MethodKind, max: u32, clip: u32, rng: &mut Rng) -> MethodConfig {
    let mut config = if rng.below(2) == 0 {
        MethodConfig::default_for(kind)
    } else {
        MethodConfig::paper_exact(kind)
    };
    match rng.below(3) {
        0 => {}
        1 => config.set_saturation(Some(clip)),
        _ => config.set_saturation(Some(1 + rng.below(max as u64) as u32)),
    }
    let tree = serde_json::to_value(&config).unwrap()["params"].clone();
    let numeric: Vec<String> = config
        .keys()
        .into_iter()
        .filter(|k| {
            k.split('.')
                .try_fold(&tree, |n, p| n.get(p))
                .is_some_and(Value::is_number)
        })
        .filter(|k| !k.ends_with("saturation"))
        .collect();
    for _ in 0..rng.below(4) {
        if numeric.is_empty() {
            break;
        }
        let key = &numeric[rng.below(numeric.len() as u64) as usize];
        let old = key.split('.').try_fold(&tree, |n, p| n.get(p)).unwrap();
        let factor = rng.uniform(0.5, 2.0);
        let new = if old.is_u64() || old.is_i64() {
            Value::from((old.as_f64().unwrap() * factor).round() as i64)
        } else {
            Value::from(old.as_f64().unwrap() * factor)
        };
        if let Ok(c) = config.with_overrides(&[(key.clone(), new)])
            && c.validate().is_ok()
        {
            config = c;
        }
    }
    config
}

/// Bit-exact comparison (NaN fields included).
fn same(a: &Detections, b: &Detections) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn inside(d: &Detections, area: Rect) -> Result<(), String> {
    match d
        .spots
        .iter()
        .find(|s| !(s.x.is_finite() && s.y.is_finite() && area.contains_point(s.x, s.y)))
    {
        Some(s) => Err(format!("spot outside {area}: {s:?}")),
        None => Ok(()),
    }
}

fn config(cases: u32, seed: u64) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Runs every property on one frame with one random configuration per method.
fn check_frame(
    w: usize,
    h: usize,
    sixteen: bool,
    spots: usize,
    seed: u64,
) -> Result<(), TestCaseError> {
    let mut rng = Rng(seed);
    let (frame, clip) = random_frame(w, h, sixteen, spots, &mut rng);
    let max = if sixteen { 65535 } else { 255 };
    for kind in MethodKind::ALL {
        let config = random_config(kind, max, clip, &mut rng);
        let mut loc = registry::build(&config)
            .map_err(|e| TestCaseError::fail(format!("{kind}: {e} for {config:?}")))?;
        let a = loc
            .locate(frame.view(), None)
            .map_err(|e| TestCaseError::fail(format!("{kind}: {e}")))?;
        prop_assert_eq!((a.width, a.height), (w, h));
        inside(&a, Rect::full(w, h)).map_err(|e| TestCaseError::fail(format!("{kind}: {e}")))?;
        let again = loc.locate(frame.view(), None).unwrap();
        prop_assert!(same(&a, &again), "{kind}: a second run differs");
        let fresh = registry::build(&config)
            .unwrap()
            .locate(frame.view(), None)
            .unwrap();
        prop_assert!(same(&a, &fresh), "{kind}: a fresh locator differs");
        // An ROI anywhere in the frame, possibly crossing its right/bottom edge.
        let rx = rng.below(w as u64) as usize;
        let ry = rng.below(h as u64) as usize;
        let roi = Rect::new(
            rx,
            ry,
            1 + rng.below(w as u64) as usize,
            1 + rng.below(h as u64) as usize,
        );
        let clipped = roi.intersect(&Rect::full(w, h)).unwrap();
        let d = loc
            .locate_in(frame.view(), roi, None)
            .map_err(|e| TestCaseError::fail(format!("{kind} in {roi}: {e}")))?;
        prop_assert_eq!(d.roi, Some(clipped), "{}", kind);
        inside(&d, clipped).map_err(|e| TestCaseError::fail(format!("{kind} in {roi}: {e}")))?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(120, 0x5EED_0001))]

    #[test]
    fn every_method_on_random_frames(
        w in 1usize..=300,
        h in 1usize..=300,
        sixteen in any::<bool>(),
        spots in 0usize..=8,
        seed in any::<u64>(),
    ) {
        check_frame(w, h, sixteen, spots, seed)?;
    }
}

proptest! {
    #![proptest_config(config(64, 0x5EED_0002))]

    /// Tiny frames, where windows, meshes and kernels do not fit.
    #[test]
    fn every_method_on_tiny_frames(
        w in 1usize..=12,
        h in 1usize..=12,
        sixteen in any::<bool>(),
        spots in 0usize..=2,
        seed in any::<u64>(),
    ) {
        check_frame(w, h, sixteen, spots, seed)?;
    }
}

proptest! {
    #![proptest_config(config(6, 0x5EED_0003))]

    /// Enough spots for the per-spot parallel paths (the Gaussian fit goes
    /// parallel from 64 candidates): 1 and 2 rayon threads agree bit for bit.
    #[test]
    fn every_method_is_the_same_on_1_and_2_threads(seed in any::<u64>(), sixteen in any::<bool>()) {
        let mut rng = Rng(seed);
        let (frame, clip) = random_frame(200, 200, sixteen, 90, &mut rng);
        let max = if sixteen { 65535 } else { 255 };
        let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        let (one, two) = (pool(1), pool(2));
        for kind in MethodKind::ALL {
            let config = random_config(kind, max, clip, &mut rng);
            let run = |p: &rayon::ThreadPool| {
                p.install(|| registry::build(&config).unwrap().locate(frame.view(), None).unwrap())
            };
            let (a, b) = (run(&one), run(&two));
            prop_assert!(same(&a, &b), "{kind}: 1 and 2 threads differ");
        }
    }
}
