//! Paper 1 §4.2.1: the 12-LED target on the rail (static 0.4 s, +5 m/s² to
//! 2 m/s, cruise, −6.25 m/s² to rest, static, −8.75 m/s² to −2 m/s, cruise,
//! +10 m/s² to rest, static), transverse and along the optical axis, at 10, 20
//! and 30 m (50 mm lens, 3.45 µm pixels, 2432×2048).
//!
//! 1. The ROI coverage η = n/N (eq. 33) of the paper's **bare predictor**
//!    (eqs. 16–19, Δ = 100 px, no re-acquisition), from the truth alone: the
//!    predictor is fed the centres of the LEDs its box covered (a spot cut by
//!    the box is lost, as in the paper), and an LED counts as covered when its
//!    disc grown by 1 px lies inside the box. No pixels are rendered for this
//!    part. Frame rates from 200 fps down to 5 fps, where the prediction error
//!    of the constant-acceleration extrapolation (≈ a·Δt² in pixels) exceeds Δ
//!    across the axis (at 10 fps at 10 m), and on to 1 fps for the along-axis
//!    runs, where only the looming changes the box: it stays within Δ even
//!    there (largest corner error 59 px at 10 m), so η = 100 % throughout.
//! 2. The tracker (`spot_core::track::Tracker`) with re-acquisition on
//!    **rendered** frames (the adaptive path in the loop): every LED found,
//!    with a stable id, on every frame —
//!    at 5 fps for every mode and distance (the rate where the bare predictor
//!    fails worst) and at 200 fps through the 10 m/s² phase at 10 m. To keep
//!    the runtime sane the rendered frames are 2432 px wide as in the paper
//!    but only 512 (transverse) or 640 (along-axis) rows tall: the target stays
//!    centred as on the full sensor, the box never reaches the cropped rows,
//!    and a full-frame re-acquisition is correspondingly cheaper.

use spot_core::eval::report::Table;
use spot_core::geom::Point;
use spot_core::geom::Rect;
use spot_core::registry::{self, MethodConfig};
use spot_core::sim::motion::{RailMode, RailSetup};
use spot_core::sim::scenarios::{Scenario, ScenarioParams};
use spot_core::spot::MethodKind;
use spot_core::track::TrackerParams;
use spot_core::track::roi::{RoiParams, RoiPredictor};

/// Frame rates of the bare-predictor table; the tracker runs at 5 and 200 fps.
/// (Along the axis only the looming changes the box; measured: even at 1 fps
/// the box is at most 59 px off at 10 m, less than Δ, so no LED is lost.)
const FPS: [f64; 8] = [200.0, 100.0, 50.0, 25.0, 10.0, 5.0, 2.0, 1.0];
const DISTANCES: [f64; 3] = [10.0, 20.0, 30.0];
const MODES: [RailMode; 2] = [RailMode::Transverse, RailMode::AlongAxis];

/// Whether the disc of radius `r` around `c` lies inside `roi`.
fn covered(roi: Rect, c: Point, r: f64) -> bool {
    c.x - r >= roi.x as f64 - 0.5
        && c.y - r >= roi.y as f64 - 0.5
        && c.x + r <= roi.right() as f64 - 0.5
        && c.y + r <= roi.bottom() as f64 - 0.5
}

/// Label of a profile segment.
fn segment_label(a: f64, v0: f64) -> String {
    if a == 0.0 {
        if v0 == 0.0 {
            "static".into()
        } else {
            format!("{v0:+} m/s")
        }
    } else {
        format!("{a:+} m/s²")
    }
}

struct BareRun {
    /// Minimum η per profile segment (NaN: no frame in it).
    min_eta: Vec<f64>,
    /// Frames with η < 100 %.
    short_frames: usize,
    frames: usize,
    /// Largest distance between a predicted corner and the corner the truth
    /// would give (eq. 18 on all LEDs), px.
    max_error: f64,
}

/// The paper's predictor fed from the truth; see the module docs.
fn bare_predictor(setup: &RailSetup, fps: f64) -> BareRun {
    let (w, h) = (setup.camera.width, setup.camera.height);
    let segs = setup.profile.segments();
    let frames = (setup.profile.duration() * fps).floor() as usize + 1;
    let delta = RoiParams::default().expansion;
    let mut roi = RoiPredictor::new(RoiParams::default()).unwrap();
    let mut run = BareRun {
        min_eta: vec![f64::NAN; segs.len()],
        short_frames: 0,
        frames,
        max_error: 0.0,
    };
    let mut found = Vec::new();
    for i in 0..frames {
        let t = i as f64 / fps;
        let leds = setup.leds(t);
        let box_rect = roi.predict(w, h);
        let pred = roi.state().map(|s| (s.predicted_tl, s.predicted_br));
        found.clear();
        for l in &leds {
            if covered(box_rect, l.center, 0.5 * l.diameter + 1.0) {
                found.push(l.center);
            }
        }
        // Before initialisation (frame 0, or after a frame without spots) the
        // predictor returns the whole frame: a full-frame search.
        let eta = found.len() as f64 / leds.len() as f64;
        if let Some((tl, br)) = pred.filter(|_| roi.is_initialised()) {
            let (mut x0, mut y0, mut x1, mut y1) = (
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            );
            for l in &leds {
                x0 = x0.min(l.center.x);
                y0 = y0.min(l.center.y);
                x1 = x1.max(l.center.x);
                y1 = y1.max(l.center.y);
            }
            let e = (tl.x - (x0 - delta))
                .abs()
                .max((tl.y - (y0 - delta)).abs())
                .max((br.x - (x1 + delta)).abs())
                .max((br.y - (y1 + delta)).abs());
            run.max_error = run.max_error.max(e);
        }
        let seg = segs
            .partition_point(|s| s.start <= t + 1e-12)
            .saturating_sub(1);
        let m = &mut run.min_eta[seg];
        *m = if m.is_nan() { eta } else { m.min(eta) };
        run.short_frames += (eta < 1.0) as usize;
        roi.update_points(&found);
    }
    run
}

#[test]
fn bare_predictor_coverage_per_phase() {
    let setup = RailSetup::paper1(RailMode::Transverse, 10.0);
    let segs = setup.profile.segments().to_vec();
    let mut header = vec![
        "mode".to_string(),
        "Z m".into(),
        "fps".into(),
        "frames".into(),
    ];
    header.extend(segs.iter().map(|s| segment_label(s.acceleration, s.v0)));
    header.extend(["η<100 % frames".to_string(), "max corner err px".into()]);
    let mut t = Table::new(header).with_title(
        "ROI coverage η (eq. 33) of the paper's bare predictor (Δ = 100 px), minimum per phase, from the truth",
    );
    for mode in MODES {
        for z in DISTANCES {
            let setup = RailSetup::paper1(mode, z);
            for fps in FPS {
                let r = bare_predictor(&setup, fps);
                let mut row = vec![
                    format!("{mode:?}"),
                    format!("{z}"),
                    format!("{fps}"),
                    r.frames.to_string(),
                ];
                // "—": no frame fell in that phase at this rate.
                row.extend(r.min_eta.iter().map(|e| {
                    if e.is_nan() {
                        "—".to_string()
                    } else {
                        format!("{:.0} %", 100.0 * e)
                    }
                }));
                row.extend([r.short_frames.to_string(), format!("{:.1}", r.max_error)]);
                t.row(row);
                // Known answers. At 200 fps the extrapolation error is below a
                // pixel (a·Δt² = 0.36 px at 10 m/s², 10 m): full coverage.
                if fps == 200.0 {
                    assert_eq!(r.short_frames, 0, "{mode:?} {z} m {fps} fps");
                    assert!(
                        r.max_error < 2.0,
                        "{mode:?} {z} m {fps} fps: {}",
                        r.max_error
                    );
                }
                // At 5 fps across the axis the error exceeds Δ (a·Δt² = 580 px
                // at 10 m/s², 10 m; 193 px at 30 m): LEDs are lost.
                if fps == 5.0 && mode == RailMode::Transverse {
                    assert!(r.max_error > 100.0, "{z} m: {}", r.max_error);
                    assert!(r.short_frames > 0, "{z} m");
                }
            }
        }
    }
    println!("{t}");
}

struct TrackRun {
    frames: usize,
    reacquired: usize,
    /// Mean ROI area / frame area over the frames searched by ROI first.
    roi_fraction: f64,
    /// Largest distance of a found LED from its truth, px.
    max_error: f64,
}

/// Runs the tracker with re-acquisition over frames `frames` of the rendered
/// scenario; asserts every LED found with a stable id on every frame.
fn track_rendered(mode: RailMode, z: f64, fps: f64, frames: std::ops::Range<usize>) -> TrackRun {
    let height = if mode == RailMode::Transverse {
        512
    } else {
        640
    };
    let s = Scenario::by_name(
        "led-target",
        ScenarioParams {
            seed: 33,
            mode,
            distance_m: Some(z),
            fps: Some(fps),
            height: Some(height),
            ..ScenarioParams::default()
        },
    )
    .unwrap();
    let config = MethodConfig::default_for(MethodKind::Adaptive);
    let mut tracker = registry::build_tracker(&config, TrackerParams::default()).unwrap();
    let mut ids: Vec<Option<u32>> = vec![None; 12];
    let mut run = TrackRun {
        frames: 0,
        reacquired: 0,
        roi_fraction: 0.0,
        max_error: 0.0,
    };
    let mut roi_frames = 0;
    let label = format!("{mode:?} {z} m {fps} fps");
    for i in frames.clone().take_while(|&i| i < s.len()) {
        let (frame, truth) = s.frame(i).unwrap();
        let f = tracker.update(frame.view(), None).unwrap();
        run.frames += 1;
        run.reacquired += f.reacquired as usize;
        if let Some(r) = f.roi {
            roi_frames += 1;
            run.roi_fraction += r.area() as f64 / (frame.width() * frame.height()) as f64;
        }
        assert_eq!(truth.len(), 12, "{label} frame {i}");
        for t in &truth {
            let p = Point::new(t.x, t.y);
            let hit = f
                .detections
                .spots
                .iter()
                .filter(|s| s.center().distance(p) < 1.0)
                .min_by(|a, b| a.center().distance(p).total_cmp(&b.center().distance(p)));
            let Some(hit) = hit else {
                panic!(
                    "{label} frame {i}: LED {} at ({:.1}, {:.1}) not found (roi {:?}, reacquired {})",
                    t.id, t.x, t.y, f.roi, f.reacquired
                );
            };
            run.max_error = run.max_error.max(hit.center().distance(p));
            let id = &mut ids[t.id as usize];
            match id {
                None => *id = Some(hit.id),
                Some(k) => assert_eq!(
                    *k, hit.id,
                    "{label} frame {i}: LED {} changed track id",
                    t.id
                ),
            }
        }
        assert_eq!(
            f.detections.spots.len(),
            12,
            "{label} frame {i}: spurious detections"
        );
        assert!(
            f.lost.is_empty(),
            "{label} frame {i}: tracks lost {:?}",
            f.lost
        );
        if i > frames.start {
            assert!(
                f.born.is_empty(),
                "{label} frame {i}: tracks born {:?}",
                f.born
            );
        }
    }
    run.roi_fraction /= roi_frames.max(1) as f64;
    run
}

#[test]
fn tracker_keeps_every_led_on_every_frame() {
    let mut t = Table::new(["run", "frames", "re-acquired", "mean ROI / frame", "max |error| px"])
        .with_title("Tracker with re-acquisition (adaptive path) on rendered frames: η = 100 % and stable ids asserted on every frame");
    let mut add = |label: String, r: TrackRun| {
        t.row([
            label,
            r.frames.to_string(),
            r.reacquired.to_string(),
            format!("{:.1} %", 100.0 * r.roi_fraction),
            format!("{:.3}", r.max_error),
        ]);
    };
    for mode in MODES {
        for z in DISTANCES {
            let r = track_rendered(mode, z, 5.0, 0..usize::MAX);
            add(format!("{mode:?} {z} m 5 fps, whole profile"), r);
        }
    }
    // 200 fps through the +10 m/s² phase at 10 m (starts 2.5486 s, 0.2 s long),
    // from 0.1 s before it to 0.1 s after.
    let setup = RailSetup::paper1(RailMode::Transverse, 10.0);
    let seg = setup.profile.segments()[7];
    assert_eq!(seg.acceleration, 10.0);
    let start = ((seg.start - 0.1) * 200.0).floor() as usize;
    let end = ((seg.start + seg.duration + 0.1) * 200.0).ceil() as usize;
    let r = track_rendered(RailMode::Transverse, 10.0, 200.0, start..end);
    add(
        "Transverse 10 m 200 fps, the +10 m/s² phase ±0.1 s".into(),
        r,
    );
    println!("{t}");
}
