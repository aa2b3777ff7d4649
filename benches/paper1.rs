//! Paper 1's speed claims (Table 1: 20.4 ms per frame for its ROI path on an
//! Intel Ultra 7 155H; targets here: full frame ≤ 10 ms, tracked frame ≤ 1 ms
//! on one core). The scene is paper 1's: the 12-LED target at 10 m on the
//! 2432×2048 8-bit sensor (`led-target`, discs of 15 px). Every method runs on
//! the same full frame, and on the same tracked ROI (the tracker's prediction,
//! eq. 17 grown to cover each track), and a plain memory-read pass over the
//! frame runs in the same process so that ratios are reported. The answers
//! (12 spots, within stated distances of the truth) are checked before timing.
//!
//! `cargo bench --bench paper1` prints a ratio table (medians of plain wall
//! time measurements, one thread) and then runs the criterion groups.

mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use spot_core::Locator;
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::spot::MethodKind;
use spot_core::track::TrackerParams;

use common::{check, led_frames, median_ms, memory_read};

const METHODS: [(MethodKind, f64); 5] = [
    // Accuracy each method must reach on the frame before it is timed, px.
    (MethodKind::Auto, 0.05),
    (MethodKind::Adaptive, 0.05),
    (MethodKind::Zernike, 0.2),
    (MethodKind::Gauss, 0.2),
    (MethodKind::Centroid, 0.5),
];

fn paper1(c: &mut Criterion) {
    // Frames 96..=100 of the rail run (accelerating at 5 m/s²): the tracker is
    // warmed up on 96..=99 and frame 100 is timed.
    let frames = led_frames(96, 100);
    let (frame, truth) = &frames[4];
    let view = frame.view();
    let mut tracker = registry::build_tracker(
        &MethodConfig::default_for(MethodKind::Adaptive),
        TrackerParams::default(),
    )
    .expect("tracker");
    for (f, _) in &frames[..4] {
        tracker.update(f.view(), None).expect("track");
    }
    let roi = tracker.predicted_roi().expect("an ROI after four frames");
    let mut locs: Vec<(MethodKind, f64, Box<dyn Locator>)> = METHODS
        .iter()
        .map(|&(k, tol)| {
            (
                k,
                tol,
                registry::build(&MethodConfig::default_for(k)).expect("method"),
            )
        })
        .collect();
    for (k, tol, l) in locs.iter_mut() {
        for (what, d) in [
            ("full frame", l.locate(view, None).unwrap()),
            ("ROI", l.locate_in(view, roi, None).unwrap()),
        ] {
            let (found, worst) = check(&d, truth, 2.0);
            assert!(
                found == 12 && d.spots.len() == 12 && worst < *tol,
                "{k} {what}: {found} found, {} spots, worst {worst:.4} px",
                d.spots.len()
            );
        }
    }
    // The tracked frame itself.
    let tracked = tracker.update(view, None).expect("track");
    let (found, worst) = check(&tracked.detections, truth, 2.0);
    assert!(
        found == 12 && !tracked.reacquired && worst < 0.05,
        "tracker: {found} found, worst {worst:.4}"
    );
    println!(
        "scene: 2432x2048 u8, 12 discs of {:.1} px; tracked ROI {roi} = {:.1} % of the frame",
        truth[0].diameter,
        100.0 * roi.area() as f64 / (frame.width() * frame.height()) as f64
    );

    // Ratio table: medians of plain wall-time runs in this process.
    let n = 30;
    let mem = median_ms(n, || {
        std::hint::black_box(memory_read(frame));
    });
    println!(
        "{:<34} {:>9} {:>12}",
        "one thread, median of 30", "ms", "÷ mem read"
    );
    println!(
        "{:<34} {:>9.3} {:>12.1}",
        "memory read (sum of all pixels)", mem, 1.0
    );
    let mut full_ms = Vec::new();
    for (k, _, l) in locs.iter_mut() {
        let full = median_ms(n, || {
            std::hint::black_box(l.locate(view, None).unwrap());
        });
        let in_roi = median_ms(n, || {
            std::hint::black_box(l.locate_in(view, roi, None).unwrap());
        });
        full_ms.push((*k, full));
        println!(
            "{:<34} {:>9.3} {:>12.1}",
            format!("{k} full frame"),
            full,
            full / mem
        );
        println!(
            "{:<34} {:>9.3} {:>12.1}",
            format!("{k} tracked ROI (locate_in)"),
            in_roi,
            in_roi / mem
        );
    }
    // Issue 12's speed target: the default within 1.2× the adaptive path on
    // paper 1's frame (it hands each disc to that path).
    let time_of = |m: MethodKind| full_ms.iter().find(|(k, _)| *k == m).map(|&(_, t)| t);
    if let (Some(auto), Some(adaptive)) = (time_of(MethodKind::Auto), time_of(MethodKind::Adaptive))
    {
        println!(
            "auto ÷ adaptive, full frame: {:.2} from the medians above (target ≤ 1.2)",
            auto / adaptive
        );
    }
    // The same ratio from interleaved calls (auto, adaptive, auto, …): on a
    // shared machine the load drifts between the two blocks above, not
    // between two calls a few milliseconds apart.
    let at = |m: MethodKind| locs.iter().position(|(k, _, _)| *k == m);
    if let (Some(a), Some(b)) = (at(MethodKind::Auto), at(MethodKind::Adaptive)) {
        let mut ratios: Vec<f64> = (0..n)
            .map(|_| {
                let mut time = |i: usize| {
                    let s = std::time::Instant::now();
                    std::hint::black_box(locs[i].2.locate(view, None).unwrap());
                    s.elapsed().as_secs_f64()
                };
                let ta = time(a);
                ta / time(b)
            })
            .collect();
        ratios.sort_by(f64::total_cmp);
        println!(
            "auto ÷ adaptive, full frame, interleaved: median {:.2}, quartiles {:.2}–{:.2} (target ≤ 1.2)",
            ratios[n / 2],
            ratios[n / 4],
            ratios[3 * n / 4]
        );
    }
    // Repeated updates with the same frame: a target at rest, the steady state
    // of the ROI path (box and per-track coverage around the 12 spots).
    let upd = median_ms(n, || {
        std::hint::black_box(tracker.update(view, None).unwrap());
    });
    println!(
        "{:<34} {:>9.3} {:>12.1}",
        "adaptive tracker.update (ROI)",
        upd,
        upd / mem
    );

    let mut g = c.benchmark_group("paper1");
    g.sample_size(20);
    g.bench_function("memory_read", |b| b.iter(|| memory_read(frame)));
    for (k, _, l) in locs.iter_mut() {
        g.bench_function(format!("{k}/full_frame"), |b| {
            b.iter(|| l.locate(view, None).unwrap())
        });
        g.bench_function(format!("{k}/tracked_roi"), |b| {
            b.iter(|| l.locate_in(view, roi, None).unwrap())
        });
    }
    g.bench_function("adaptive/tracker_update", |b| {
        b.iter(|| tracker.update(view, None).unwrap())
    });
    g.finish();
}

criterion_group!(benches, paper1);
criterion_main!(benches);
