//! Paper 2's streaming path in software on a full 2432×2048 8-bit frame with
//! 12 spots: the f64 reference and the bit-accurate fixed-point model, single
//! frame (`locate`: detector + one fit per survivor) and sequence mode
//! (`process_frame`: detector + predicted ROIs + α-β tracks), against a
//! memory-read pass over the same frame in the same run.
//!
//! Targets (issue 4): reference ≤ 2 ms (faster than the FPGA's 6.2 ms), fixed
//! point ≤ 10 ms, one core. Answers are checked before anything is timed. After
//! criterion's own output, `cargo bench --bench paper2` prints a table of
//! medians and their ratios to the memory-read pass.

mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use spot_core::fpga::{FpgaFixed, FpgaParams, FpgaReference};
use spot_core::image::{Frame, FrameView};
use spot_core::locator::SequenceLocator;
use spot_core::{Detections, Locator};

/// Reads every pixel once (the floor any full-frame method pays).
fn memory_read(frame: FrameView<'_>) -> u64 {
    let FrameView::U8(v) = frame else {
        return 0;
    };
    let mut total = 0u64;
    for y in 0..v.height() {
        // A row of 2432 × 255 fits a u32: the inner sum vectorises.
        total += u64::from(v.row(y).iter().map(|&p| u32::from(p)).sum::<u32>());
    }
    total
}

fn centres(d: &Detections) -> Vec<(f64, f64)> {
    d.spots.iter().map(|s| (s.x, s.y)).collect()
}

struct Models {
    frame: Frame,
    reference: FpgaReference,
    reference_seq: FpgaReference,
    fixed: FpgaFixed,
    fixed_seq: FpgaFixed,
}

fn setup() -> Models {
    let (frame, truth) = common::paper2_full_frame();
    let mut m = Models {
        reference: FpgaReference::new(FpgaParams::default()).expect("defaults are valid"),
        reference_seq: FpgaReference::new(FpgaParams::default()).expect("defaults are valid"),
        fixed: FpgaFixed::new(FpgaParams::default()).expect("defaults are valid"),
        fixed_seq: FpgaFixed::new(FpgaParams::default()).expect("defaults are valid"),
        frame,
    };
    let v = m.frame.view();
    // At 50 dB (A/s = 150/3) the CRLB is ≈ 0.02 px: 0.1 px is a generous check
    // that each model finds every spot where it is and nothing else.
    common::check_answers(
        "reference locate",
        &centres(&m.reference.locate(v, None).unwrap()),
        &truth,
        0.1,
    );
    common::check_answers(
        "fixed locate",
        &centres(&m.fixed.locate(v, None).unwrap()),
        &truth,
        0.1,
    );
    // Sequence mode: births on frame 0, steady-state tracking afterwards.
    for _ in 0..3 {
        common::check_answers(
            "reference process_frame",
            &centres(&m.reference_seq.process_frame(v, None).unwrap()),
            &truth,
            0.1,
        );
        common::check_answers(
            "fixed process_frame",
            &centres(&m.fixed_seq.process_frame(v, None).unwrap()),
            &truth,
            0.1,
        );
    }
    assert_eq!(
        m.fixed.audit_report().overflows(),
        0,
        "no fixed-point signal overflowed"
    );
    m
}

fn bench(c: &mut Criterion, m: &mut Models) {
    let mut g = c.benchmark_group("paper2_2432x2048_u8_12_spots");
    let v = m.frame.view();
    g.bench_function("memory_read", |b| b.iter(|| memory_read(black_box(v))));
    g.bench_function("reference_locate", |b| {
        b.iter(|| m.reference.locate(black_box(v), None).unwrap().len())
    });
    g.bench_function("reference_process_frame", |b| {
        b.iter(|| {
            m.reference_seq
                .process_frame(black_box(v), None)
                .unwrap()
                .len()
        })
    });
    g.bench_function("fixed_locate", |b| {
        b.iter(|| m.fixed.locate(black_box(v), None).unwrap().len())
    });
    g.bench_function("fixed_process_frame", |b| {
        b.iter(|| m.fixed_seq.process_frame(black_box(v), None).unwrap().len())
    });
    g.finish();
}

/// Median wall time of `runs` calls, seconds.
fn median(runs: usize, mut f: impl FnMut() -> usize) -> f64 {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            black_box(f());
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[runs / 2]
}

fn summary(m: &mut Models) {
    let v = m.frame.view();
    let runs = 51;
    let mem = median(runs, || memory_read(black_box(v)) as usize);
    let rows = [
        ("memory_read", mem, None),
        (
            "reference_locate",
            median(runs, || m.reference.locate(v, None).unwrap().len()),
            Some(2e-3),
        ),
        (
            "reference_process_frame",
            median(runs, || {
                m.reference_seq.process_frame(v, None).unwrap().len()
            }),
            Some(2e-3),
        ),
        (
            "fixed_locate",
            median(runs, || m.fixed.locate(v, None).unwrap().len()),
            Some(10e-3),
        ),
        (
            "fixed_process_frame",
            median(runs, || m.fixed_seq.process_frame(v, None).unwrap().len()),
            Some(10e-3),
        ),
    ];
    println!("\npaper 2, 2432x2048 8-bit, 12 spots: medians of {runs} runs (one core)");
    println!(
        "{:<26} {:>10} {:>14} {:>10} {:>8}",
        "workload", "median ms", "x memory read", "target ms", "met"
    );
    for (name, t, target) in rows {
        println!(
            "{name:<26} {:>10.3} {:>14.1} {:>10} {:>8}",
            t * 1e3,
            t / mem,
            target.map_or("-".to_string(), |x: f64| format!("{:.1}", x * 1e3)),
            target.map_or("-", |x| if t <= x { "yes" } else { "NO" })
        );
    }
    println!("eq. (20) FPGA stream bound for this frame: 6.23 ms");
}

fn main() {
    let mut models = setup();
    let mut c = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    bench(&mut c, &mut models);
    c.final_summary();
    // Only under `cargo bench` (criterion's test mode runs each benchmark once).
    if std::env::args().any(|a| a == "--bench") {
        summary(&mut models);
    }
}
