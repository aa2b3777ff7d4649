//! The FPGA path's sequence mode (`process_frame`: full-frame detector, α-β
//! tracks, ROIs at the predictions, re-acquisition) on the simulator's moving
//! 12-LED target, and the static-spot jitter of paper 2 Fig. 5.
//!
//! `led-target` renders paper 1's target on its rail (over-exposed discs of
//! 15 px at 10 m, 11 px at 20 m; [`spot_core::sim::motion`]). To keep the test
//! quick the frames are cropped to the band the LEDs sweep (the camera's
//! principal point stays at the frame centre, so the image positions are those
//! of the full 2432×2048 sensor, shifted): 2432×256 for the transverse rail at
//! 10 m, 1280×192 at 20 m, 960×576 along the axis. Every frame of the whole
//! rail profile (3.15 s: rest, ±5…10 m/s², 2 m/s cruise) is processed.

use spot_core::eval::matching::match_points;
use spot_core::eval::metrics::{peak_to_peak, std_dev};
use spot_core::fpga::{FpgaFixed, FpgaParams, FpgaReference};
use spot_core::geom::Point;
use spot_core::locator::SequenceLocator;
use spot_core::sim::motion::RailMode;
use spot_core::sim::scenarios::{Scenario, ScenarioParams};
use spot_core::{Detections, Flags};

struct Case {
    mode: RailMode,
    distance: f64,
    fps: f64,
    width: usize,
    height: usize,
}

/// What one case's sequence gave: the position error of every matched LED and
/// the counters of the run.
struct CaseOutcome {
    frames: usize,
    errors: Vec<f64>,
    worst: f64,
    fallbacks: usize,
    reacquired: usize,
    id_switches: usize,
    worst_prediction: f64,
    spots: usize,
}

fn run_case(c: &Case, fixed: bool) -> CaseOutcome {
    let scenario = Scenario::by_name(
        "led-target",
        ScenarioParams {
            seed: 3,
            mode: c.mode,
            distance_m: Some(c.distance),
            fps: Some(c.fps),
            width: Some(c.width),
            height: Some(c.height),
            ..ScenarioParams::default()
        },
    )
    .expect("led-target");
    let mut reference = FpgaReference::new(FpgaParams::default()).expect("defaults");
    let mut fixed_model = FpgaFixed::new(FpgaParams::default()).expect("defaults");
    let mut out = CaseOutcome {
        frames: scenario.len(),
        errors: Vec::new(),
        worst: 0.0,
        fallbacks: 0,
        reacquired: 0,
        id_switches: 0,
        worst_prediction: 0.0,
        spots: 0,
    };
    // The track id each LED was first seen with.
    let mut ids: Vec<Option<u32>> = vec![None; 12];
    for i in 0..scenario.len() {
        let (frame, truth) = scenario.frame(i).expect("frame");
        let det: Detections = if fixed {
            fixed_model.process_frame(frame.view(), None)
        } else {
            reference.process_frame(frame.view(), None)
        }
        .expect("process_frame");
        assert_eq!(truth.len(), 12);
        let tp: Vec<Point> = truth.iter().map(|t| Point::new(t.x, t.y)).collect();
        let fp: Vec<Point> = det.spots.iter().map(|s| s.center()).collect();
        let m = match_points(&tp, &fp, 1.0);
        assert!(
            m.missed.is_empty(),
            "{:?} {} m {} fps, frame {i} (t = {:.3} s): LEDs {:?} lost; spots {:?}",
            c.mode,
            c.distance,
            c.fps,
            scenario.time(i),
            m.missed.iter().map(|&k| truth[k].id).collect::<Vec<_>>(),
            fp
        );
        assert!(
            m.spurious.is_empty(),
            "{:?} {} m, frame {i}: spurious spots {:?}",
            c.mode,
            c.distance,
            m.spurious.iter().map(|&k| fp[k]).collect::<Vec<_>>()
        );
        out.spots += det.len();
        for (t, f) in m.pairs {
            let s = &det.spots[f];
            let e = fp[f].distance(tp[t]);
            out.errors.push(fp[f].x - tp[t].x);
            out.errors.push(fp[f].y - tp[t].y);
            out.worst = out.worst.max(e);
            out.fallbacks += usize::from(s.flags.contains(Flags::FALLBACK));
            out.reacquired += usize::from(s.flags.contains(Flags::REACQUIRED));
            let led = truth[t].id as usize;
            match ids[led] {
                None => ids[led] = Some(s.id),
                Some(id) if id != s.id => {
                    out.id_switches += 1;
                    ids[led] = Some(s.id);
                }
                _ => {}
            }
            if let Some(p) = s.predicted {
                out.worst_prediction = out.worst_prediction.max(p.distance(tp[t]));
            }
        }
    }
    out
}

#[test]
fn sequence_mode_never_loses_a_led_of_the_moving_target() {
    let cases = [
        Case {
            mode: RailMode::Transverse,
            distance: 10.0,
            fps: 200.0,
            width: 2432,
            height: 256,
        },
        Case {
            mode: RailMode::Transverse,
            distance: 20.0,
            fps: 100.0,
            width: 1280,
            height: 192,
        },
        Case {
            mode: RailMode::AlongAxis,
            distance: 10.0,
            fps: 100.0,
            width: 960,
            height: 576,
        },
    ];
    for (k, c) in cases.iter().enumerate() {
        // The fixed-point model on one case (it shares every integer stage).
        for fixed in [false, true] {
            if fixed && k != 1 {
                continue;
            }
            let r = run_case(c, fixed);
            let rms = (r.errors.iter().map(|e| e * e).sum::<f64>() / r.errors.len() as f64).sqrt();
            println!(
                "{:?} {:>4} m {:>5} fps {}x{} {}: {} frames, {} spots, no LED lost; RMSE {rms:.3} px, worst {:.3} px, \
                 fallback {:.1} %, re-acquired {:.1} %, id switches {}, worst prediction error {:.2} px",
                c.mode,
                c.distance,
                c.fps,
                c.width,
                c.height,
                if fixed { "fpga-fixed" } else { "fpga" },
                r.frames,
                r.spots,
                r.worst,
                100.0 * r.fallbacks as f64 / r.spots as f64,
                100.0 * r.reacquired as f64 / r.spots as f64,
                r.id_switches,
                r.worst_prediction
            );
            assert_eq!(
                r.id_switches, 0,
                "{:?} {} m: every LED keeps its track",
                c.mode, c.distance
            );
        }
    }
}

/// Paper 2 Fig. 5: a static spot over 200 frames, the peak-to-peak of the
/// filtered position against the raw (fitted) one. Paper: −63.3 %.
#[test]
fn static_spot_200_frames_jitter() {
    let scenario = Scenario::by_name(
        "paper2-snr",
        ScenarioParams {
            seed: 11,
            snr_db: Some(20.0),
            frames: Some(200),
            static_position: true,
            spots_per_frame: Some(16),
            ..ScenarioParams::default()
        },
    )
    .expect("paper2-snr");
    println!("static spots, paper2-snr 20 dB, 16 spots x 200 frames (first 20 frames settle):");
    for (kp, kv) in [(1u32, 2u32), (2, 4), (3, 6)] {
        let mut p = FpgaParams::default();
        p.kalman.kp_shift = kp;
        p.kalman.kv_shift = kv;
        let theory = p.kalman.noise_gain().sqrt();
        let mut m = FpgaFixed::new(p).expect("valid");
        // Per spot: raw and filtered positions over the frames.
        let mut raw: Vec<Vec<Point>> = vec![Vec::new(); 16];
        let mut filt: Vec<Vec<Point>> = vec![Vec::new(); 16];
        // The track id each spot was born with (ids follow the birth order, not
        // the scenario's order of the truths).
        let mut ids: Vec<Option<u32>> = vec![None; 16];
        for i in 0..scenario.len() {
            let (frame, truth) = scenario.frame(i).expect("frame");
            let det = m.process_frame(frame.view(), None).expect("fpga");
            assert_eq!(det.len(), 16, "frame {i}");
            for (t, tr) in truth.iter().enumerate() {
                let s = det
                    .spots
                    .iter()
                    .find(|s| s.center().distance(Point::new(tr.x, tr.y)) < 1.5)
                    .expect("every static spot every frame");
                let id = *ids[t].get_or_insert(s.id);
                assert_eq!(
                    s.id, id,
                    "frame {i}: spot {t} changed track; one track per spot for the whole sequence"
                );
                if i >= 20 {
                    raw[t].push(s.center());
                    filt[t].push(s.filtered.expect("tracked spots carry the filter state"));
                }
            }
        }
        let (mut pp_raw, mut pp_filt, mut sd_raw, mut sd_filt) = (0.0, 0.0, 0.0, 0.0);
        for t in 0..16 {
            for axis in [|p: &Point| p.x, |p: &Point| p.y] {
                let r: Vec<f64> = raw[t].iter().map(axis).collect();
                let f: Vec<f64> = filt[t].iter().map(axis).collect();
                pp_raw += peak_to_peak(&r);
                pp_filt += peak_to_peak(&f);
                sd_raw += std_dev(&r);
                sd_filt += std_dev(&f);
            }
        }
        let ratio = sd_filt / sd_raw;
        println!(
            "  K_p = 1/{}, K_v = 1/{}: mean peak-to-peak {:.4} -> {:.4} px ({:+.1} %), std ratio {ratio:.3} (alpha-beta theory {theory:.3})",
            1 << kp,
            1 << kv,
            pp_raw / 32.0,
            pp_filt / 32.0,
            100.0 * (pp_filt / pp_raw - 1.0)
        );
        // 16 spots × 2 axes × 180 frames pin the std ratio to a few per cent for
        // the quick gains; the slow filters have correlation times of 10–20
        // frames (≈ 300–500 independent samples), hence the wider relative margin.
        if kp == 1 {
            assert!((ratio - theory).abs() < 0.05, "{ratio} vs {theory}");
        } else {
            assert!(
                (ratio / theory - 1.0).abs() < 0.12,
                "K_p = 1/{}: {ratio} vs {theory}",
                1 << kp
            );
        }
        assert!(pp_filt < pp_raw);
    }
}
