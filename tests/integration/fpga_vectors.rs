//! The fixed-point model reproduces the committed golden vectors exactly.
//!
//! `tests/vectors/fpga/*.txt` hold, for a few small frames, every event of the
//! model (stream clocks, candidates, survivors, ROI FIFO contents, fit samples,
//! accumulators, solver outputs, outputs, α-β states; format in
//! `spot_core::fpga::vectors`). The test re-runs the model on the inputs stored
//! in each file and requires the identical text. After an intended change of the
//! datapath, regenerate with `SPOT_BLESS_VECTORS=1 cargo test --test integration
//! fpga_vectors` and review the diff.

use spot_core::fpga::vectors;
use spot_core::image::{Frame, Image};
use spot_core::math::gauss_pixel_fraction;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/vectors/fpga");

/// A deterministic frame: Gaussian spots (peak, σ) on a background with a fixed
/// ±3 DN ripple standing in for noise.
fn frame(
    w: usize,
    h: usize,
    spots: &[(f64, f64, f64, f64)],
    bg: f64,
    max: f64,
    wide: bool,
) -> Frame {
    let value = |x: usize, y: usize| {
        let ripple = (((x * 3 + y * 5) % 7) as f64) - 3.0;
        let mut v = bg + ripple * (max / 255.0);
        for &(sx, sy, a, s) in spots {
            let norm = std::f64::consts::TAU * s * s;
            v += a
                * norm
                * gauss_pixel_fraction(x as f64, sx, s)
                * gauss_pixel_fraction(y as f64, sy, s);
        }
        v.round().clamp(0.0, max)
    };
    if wide {
        Frame::U16(Image::from_fn(w, h, |x, y| value(x, y) as u16))
    } else {
        Frame::U8(Image::from_fn(w, h, |x, y| value(x, y) as u8))
    }
}

fn cases() -> Vec<(&'static str, &'static str, Vec<Frame>, bool)> {
    vec![
        (
            "single_default",
            "default",
            vec![frame(
                24,
                16,
                &[(11.3, 7.6, 150.0, 1.6)],
                20.0,
                255.0,
                false,
            )],
            false,
        ),
        (
            "single_paper",
            "paper",
            vec![frame(
                24,
                16,
                &[(12.7, 8.2, 180.0, 2.0)],
                40.0,
                255.0,
                false,
            )],
            false,
        ),
        (
            "single_default_u16",
            "default",
            vec![frame(
                24,
                16,
                &[(10.4, 7.9, 40000.0, 1.8)],
                3000.0,
                65535.0,
                true,
            )],
            false,
        ),
        (
            "sequence_default",
            "default",
            (0..3)
                .map(|k| {
                    let t = k as f64;
                    frame(
                        32,
                        24,
                        &[
                            (9.2 + 1.1 * t, 8.4 + 0.3 * t, 160.0, 1.7),
                            (22.6 - 0.6 * t, 15.1, 120.0, 1.5),
                        ],
                        25.0,
                        255.0,
                        false,
                    )
                })
                .collect(),
            true,
        ),
    ]
}

#[test]
fn fpga_golden_vectors_are_reproduced_exactly() {
    let bless = std::env::var_os("SPOT_BLESS_VECTORS").is_some();
    for (name, preset, frames, sequence) in cases() {
        let views: Vec<_> = frames.iter().map(Frame::view).collect();
        let set = vectors::record(preset, &views, sequence).expect("the model runs");
        assert!(
            !set.frames.iter().all(|f| f.fits.is_empty()),
            "{name}: the scene must exercise the fit"
        );
        let text = vectors::write(&set);
        // Write → parse → write is the identity.
        assert_eq!(
            vectors::write(&vectors::parse(&text).expect("parse")),
            text,
            "{name}: round trip"
        );
        let path = format!("{DIR}/{name}.txt");
        if bless {
            std::fs::write(&path, &text).expect("write vectors");
            continue;
        }
        let committed = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{path}: {e} (generate with SPOT_BLESS_VECTORS=1)"));
        // Replay from the committed inputs alone, as an RTL bench would.
        let parsed = vectors::parse(&committed).expect("committed vectors parse");
        let inputs = vectors::frames_of(&parsed).expect("inputs");
        let replay_views: Vec<_> = inputs.iter().map(Frame::view).collect();
        let replay = vectors::record(&parsed.preset, &replay_views, sequence).expect("replay");
        assert_eq!(
            vectors::write(&replay),
            committed,
            "{name}: the model no longer reproduces {path}"
        );
        assert!(committed.len() < 64 * 1024, "{name}: vectors stay small");
    }
}
