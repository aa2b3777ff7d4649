//! End-to-end tests of the `spot` binary: simulate → detect → eval, streaming
//! output, bad frames skipped with exit code 1, usage errors with exit code 2,
//! and the `spot fpga report / vectors / audit` tools.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spot"))
        .args(args)
        .output()
        .expect("the spot binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A fresh scratch directory per test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spot-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn simulate_detect_eval_round_trip() {
    let dir = scratch("round-trip");
    let sim = dir.join("sim");
    let out = spot(&[
        "simulate",
        "paper2-snr",
        "--out",
        s(&sim),
        "--frames",
        "6",
        "--snr",
        "20",
        "--set",
        "spots_per_frame=4",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(sim.join("frame_00005.png").is_file());
    let truth = std::fs::read_to_string(sim.join("truth.csv")).unwrap();
    assert_eq!(truth.lines().count(), 1 + 6 * 4, "{truth}");

    let results = dir.join("gauss.csv");
    let out = spot(&[
        "detect",
        s(&sim),
        "-m",
        "gauss",
        "-o",
        s(&results),
        "-j",
        "2",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let header = std::fs::read_to_string(&results)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    for col in [
        "frame", "file", "id", "x", "y", "radius", "peak", "flux", "sigma_x", "sigma_y", "flags",
        "method",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "missing column {col} in {header}"
        );
    }
    let rows = csv_rows(&results);
    assert_eq!(rows.len(), 24);
    // Frames are numbered in sorted input order and written in order.
    let frames: Vec<usize> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(frames.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(frames[0], 0);
    assert_eq!(frames[23], 5);

    let out = spot(&[
        "eval",
        "--truth",
        s(&sim.join("truth.csv")),
        "--results",
        s(&results),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let table = text(&out.stdout);
    assert!(
        table.contains("rmse/crlb_x") && table.contains("100.00%"),
        "{table}"
    );

    let out = spot(&[
        "eval",
        "--truth",
        s(&sim.join("truth.csv")),
        "--results",
        s(&results),
        "--json",
    ]);
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("eval --json prints JSON");
    let e = &v[0]["evaluation"];
    assert_eq!(e["n_matched"], 24);
    let ratio =
        e["errors"]["x"]["rmse"].as_f64().unwrap() / e["errors"]["crlb_x"].as_f64().unwrap();
    assert!(ratio > 0.3 && ratio < 3.0, "rmse/crlb {ratio}");

    // Several results files: one table, one row per method; the same method twice is refused.
    let centroid = dir.join("centroid.csv");
    let out = spot(&["detect", s(&sim), "-m", "centroid", "-o", s(&centroid)]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = spot(&[
        "eval",
        "--truth",
        s(&sim.join("truth.csv")),
        "--results",
        s(&results),
        s(&centroid),
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("eval --json prints JSON");
    let methods: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["method"].as_str().unwrap())
        .collect();
    assert_eq!(methods, ["centroid", "gauss"]);
    let out = spot(&[
        "eval",
        "--truth",
        s(&sim.join("truth.csv")),
        "--results",
        s(&results),
        s(&results),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("more than one results file"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn corrupt_frame_is_reported_skipped_and_the_rest_is_on_disk() {
    let dir = scratch("corrupt");
    let sim = dir.join("sim");
    let out = spot(&[
        "simulate",
        "paper1-discs",
        "--out",
        s(&sim),
        "--frames",
        "3",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // frame_00001 is replaced by garbage with a PNG signature.
    std::fs::write(sim.join("frame_00001.png"), b"\x89PNG\r\n\x1a\nbroken").unwrap();
    let results = dir.join("r.jsonl");
    let out = spot(&["detect", s(&sim), "-m", "centroid", "-o", s(&results)]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "exit code 1 when a frame failed"
    );
    let err = text(&out.stderr);
    assert!(
        err.contains("frame 1") && err.contains("frame_00001.png"),
        "{err}"
    );
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&results)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // Every frame has a record: the corrupt one with its status and error.
    assert_eq!(lines.len(), 3, "frames 0, 1 and 2 are written");
    let frames: Vec<_> = lines.iter().map(|l| l["frame"].as_u64().unwrap()).collect();
    assert_eq!(frames, [0, 1, 2]);
    let statuses: Vec<_> = lines
        .iter()
        .map(|l| l["status"].as_str().unwrap())
        .collect();
    assert_eq!(statuses, ["ok", "error", "ok"]);
    let error = lines[1]["error"].as_str().unwrap();
    assert!(
        error.contains("cannot decode") && error.contains("frame_00001.png"),
        "{error}"
    );
    assert!(lines[1]["spots"].as_array().unwrap().is_empty());
    assert_eq!(lines[2]["spots"].as_array().unwrap().len(), 9);
}

#[test]
fn json_output_is_one_array_and_globs_work() {
    let dir = scratch("json");
    let sim = dir.join("sim");
    assert!(
        spot(&[
            "simulate",
            "paper1-discs",
            "--out",
            s(&sim),
            "--frames",
            "2"
        ])
        .status
        .success()
    );
    let results = dir.join("r.json");
    let pattern = format!("{}/frame_*.png", s(&sim));
    let out = spot(&["detect", &pattern, "-m", "adaptive", "-o", s(&results)]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
    let frames = v.as_array().unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1]["spots"].as_array().unwrap().len(), 9);
    assert_eq!(frames[1]["spots"][0]["method"], "adaptive");
}

#[test]
fn usage_errors_exit_2_with_a_clear_message() {
    let dir = scratch("usage");
    let cases: [(&[&str], &str); 5] = [
        (&["detect", "/no/such/file.png"], "no such file"),
        (&["detect", "x.png", "-m", "gaussian"], "valid methods"),
        (&["detect", s(&dir), "-m", "gauss"], "no image files"),
        (&["params", "gauss", "--keys", "--bogus"], "--bogus"),
        (&["simulate", "paper3", "--out", s(&dir)], "valid scenarios"),
    ];
    for (args, needle) in cases {
        let out = spot(args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            text(&out.stderr)
        );
        assert!(
            text(&out.stderr).contains(needle),
            "{args:?}: {}",
            text(&out.stderr)
        );
    }
    let out = spot(&["detect", s(&dir), "--set", "detector.no_such=1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("detector.threshold.sigma"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn params_print_and_read_back() {
    let dir = scratch("params");
    let out = spot(&["params", "adaptive", "--paper-exact"]);
    assert!(out.status.success());
    let file = dir.join("p.json");
    std::fs::write(&file, &out.stdout).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["method"], "adaptive");
    let sim = dir.join("sim");
    assert!(
        spot(&[
            "simulate",
            "paper1-discs",
            "--out",
            s(&sim),
            "--frames",
            "1"
        ])
        .status
        .success()
    );
    let out = spot(&[
        "detect",
        s(&sim),
        "-m",
        "adaptive",
        "--params",
        s(&file),
        "-o",
        s(&dir.join("r.csv")),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let keys = text(&spot(&["params", "gauss", "--keys"]).stdout);
    assert!(
        keys.lines().any(|k| k == "detector.threshold.sigma"),
        "{keys}"
    );
    let methods = text(&spot(&["methods"]).stdout);
    for m in [
        "adaptive",
        "zernike",
        "gauss",
        "centroid",
        "fpga",
        "fpga-fixed",
    ] {
        assert!(methods.lines().any(|l| l.starts_with(m)), "{methods}");
    }
}

#[test]
fn detect_track_keeps_stable_ids_and_fills_predictions() {
    let dir = scratch("track");
    let sim = dir.join("sim");
    // The 12-LED rail target at 5 fps (jumps of up to hundreds of px between
    // frames once it accelerates), 512 rows tall to keep the test quick.
    let out = spot(&[
        "simulate",
        "led-target",
        "--out",
        s(&sim),
        "--frames",
        "8",
        "--set",
        "fps=5",
        "--set",
        "height=512",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let results = dir.join("tracked.csv");
    let out = spot(&[
        "detect",
        s(&sim),
        "-m",
        "adaptive",
        "--track",
        "-o",
        s(&results),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let header: Vec<String> = std::fs::read_to_string(&results)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (fc, ic, px, py) = (
        col("frame"),
        col("id"),
        col("predicted_x"),
        col("predicted_y"),
    );
    let rows = csv_rows(&results);
    assert_eq!(rows.len(), 8 * 12, "12 LEDs on each of 8 frames");
    let ids_of = |f: usize| {
        let mut v: Vec<u32> = rows
            .iter()
            .filter(|r| r[fc] == f.to_string())
            .map(|r| r[ic].parse().unwrap())
            .collect();
        v.sort_unstable();
        v
    };
    // Stable track ids: the first frame's 12 ids on every frame.
    let first = ids_of(0);
    assert_eq!(first, (0..12).collect::<Vec<u32>>());
    for f in 1..8 {
        assert_eq!(ids_of(f), first, "frame {f}");
    }
    // Predictions: empty on the first frame (newborn tracks), filled after.
    for r in &rows {
        let filled = !r[px].is_empty() && !r[py].is_empty();
        assert_eq!(filled, r[fc] != "0", "{r:?}");
    }
    // Every LED is found (and nothing else) on every frame, at the truth.
    let out = spot(&[
        "eval",
        "--truth",
        s(&sim.join("truth.csv")),
        "--results",
        s(&results),
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("eval --json prints JSON");
    let e = &v[0]["evaluation"];
    assert_eq!(e["n_matched"], 96, "{e}");
    assert!(e["errors"]["x"]["rmse"].as_f64().unwrap() < 0.05, "{e}");
}

// ---- spot fpga report / vectors / audit (issue 4) ----

#[test]
fn fpga_report_prints_the_paper_configuration() {
    let out = spot(&["fpga", "report"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    print!("{s}");
    // Paper 2 eq. (20): 2432×2048 at 100 MHz, 8 px/clk.
    assert!(s.contains("6.23 ms / 160 fps"), "{s}");
    assert!(
        s.contains("2432x2048") && s.contains("100 MHz") && s.contains("8 px/clk"),
        "{s}"
    );
    assert!(s.contains("stream-limited"), "{s}");
}

#[test]
fn fpga_report_options_and_json() {
    let out = spot(&[
        "fpga",
        "report",
        "--width",
        "1024",
        "--height",
        "1000",
        "--clock-mhz",
        "200",
        "--lanes",
        "4",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let bound = v["stream_bound_ms"].as_f64().unwrap();
    assert!(
        (bound - 1024.0 * 1000.0 / (200e6 * 4.0) * 1e3).abs() < 1e-9,
        "{bound}"
    );
    assert_eq!(v["clocks_per_frame"].as_u64(), Some(256 * 1000));
    assert_eq!(v["fit_limited"].as_bool(), Some(false));
    // The JSON is the core's CycleReport, keys with their units.
    assert_eq!(v["clock_hz"].as_f64(), Some(200e6));
    assert_eq!(v["lanes"].as_u64(), Some(4));
    let fit = &v["fit"];
    assert_eq!(
        fit["total_clocks"].as_u64(),
        Some(
            fit["samples_clocks"].as_u64().unwrap()
                + fit["sigma_clocks"].as_u64().unwrap()
                + fit["passes"].as_u64().unwrap() * fit["per_pass_clocks"].as_u64().unwrap()
        )
    );
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    keys.sort_unstable();
    let mut schema = [
        "width",
        "height",
        "clock_hz",
        "lanes",
        "fit_clock_hz",
        "fit_engines",
        "stream_bound_ms",
        "stream_bound_fps",
        "clocks_per_frame",
        "frame_time_ms",
        "detector_latency_clocks",
        "fit",
        "fit_time_us",
        "roi_to_result_us",
        "fits_per_frame",
        "spots",
        "fps",
        "fit_limited",
    ];
    schema.sort_unstable();
    assert_eq!(keys, schema);
    // Enough spots make the fit the bottleneck.
    let out = spot(&["fpga", "report", "--spots", "100000", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["fit_limited"].as_bool(), Some(true));
    // Nonsense is a usage error (exit 2), not a panic.
    let out = spot(&["fpga", "report", "--lanes", "0"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let out = spot(&["fpga", "report", "--width", "0"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn fpga_vectors_of_a_simulated_frame() {
    let dir = scratch("fpga_vectors");
    let sim = dir.join("sim");
    let out = spot(&[
        "simulate",
        "paper2-snr",
        "--out",
        sim.to_str().unwrap(),
        "--frames",
        "1",
        "--snr",
        "25",
        "--set",
        "spots_per_frame=4",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let frame = sim.join("frame_00000.png");
    let vec_dir = dir.join("vec");
    let out = spot(&[
        "fpga",
        "vectors",
        frame.to_str().unwrap(),
        "--out",
        vec_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let file = vec_dir.join("frame_00000.txt");
    let body = std::fs::read_to_string(&file).expect("vectors written");
    assert!(
        body.starts_with("spot-fpga-vectors 2\npreset default storage 8 lanes 8\n"),
        "{}",
        &body[..80]
    );
    let set = spot_core::fpga::vectors::parse(&body).expect("the crate reads what the CLI wrote");
    assert_eq!(set.frames.len(), 1);
    let f = &set.frames[0];
    assert_eq!((f.width, f.height), (64, 64));
    // One clock per 8-pixel group of every row.
    assert_eq!(f.beats.len(), 64 * 8);
    assert_eq!(f.spots.len(), 4, "four spots at 25 dB");
    assert!(
        f.fits.iter().all(|fit| fit.ring.is_some()),
        "the default fits on the ring background"
    );
    // Replaying the stored stream input alone reproduces the file exactly.
    let inputs = spot_core::fpga::vectors::frames_of(&set).expect("inputs");
    let views: Vec<_> = inputs.iter().map(|fr| fr.view()).collect();
    let replay = spot_core::fpga::vectors::record(&set.preset, &views, false).expect("replay");
    assert_eq!(
        spot_core::fpga::vectors::write(&replay),
        body,
        "replay of the CLI's vectors"
    );
    // The paper preset and a missing file.
    let out = spot(&[
        "fpga",
        "vectors",
        frame.to_str().unwrap(),
        "--out",
        vec_dir.to_str().unwrap(),
        "--paper-exact",
    ]);
    assert!(out.status.success());
    assert!(
        std::fs::read_to_string(&file)
            .unwrap()
            .contains("preset paper")
    );
    let out = spot(&[
        "fpga",
        "vectors",
        "/nonexistent.png",
        "--out",
        vec_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn fpga_audit_of_a_scenario() {
    let out = spot(&[
        "fpga",
        "audit",
        "paper2-snr",
        "--frames",
        "4",
        "--snr",
        "15",
        "--set",
        "spots_per_frame=9",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    print!("{s}");
    assert!(s.contains("over paper2-snr: 4 frame(s)"), "{s}");
    for signal in [
        "pix",
        "bg_pix",
        "ring_s0",
        "m_acc",
        "ldl_d",
        "centre_uv",
        "kal_p",
    ] {
        assert!(
            s.lines().any(|l| l.starts_with(&format!("{signal} "))),
            "row {signal}"
        );
    }
    assert!(text(&out.stderr).contains("no signal overflowed"));
    let out = spot(&[
        "fpga",
        "audit",
        "paper2-small",
        "--frames",
        "2",
        "--bits",
        "12",
        "--paper-exact",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["frames"].as_u64(), Some(2));
    assert!(v["overflowed"].as_array().unwrap().is_empty());
    assert!(v["signals"].as_array().unwrap().len() > 30);
    let out = spot(&["fpga", "audit", "paper3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("paper2-snr"),
        "lists the valid scenarios"
    );
}

#[test]
fn eval_reports_pulls_flags_and_markdown() {
    let dir = scratch("eval-pulls");
    let truth = dir.join("truth.csv");
    let mut t = String::from(
        "frame,id,x,y,amplitude,profile,sigma,diameter,edge_sigma,flux,saturated,crlb_x,crlb_y\n",
    );
    for f in 0..4 {
        t.push_str(&format!(
            "{f},0,10,10,100,gaussian,1.5,NaN,NaN,1413.7,false,0.05,0.05\n"
        ));
    }
    std::fs::write(&truth, t).unwrap();
    // Errors ±0.1 px in x, 0 in y; claimed σ 0.05 px: x pulls ±2. One row flagged
    // crowded, one fallback; a fifth detection is spurious and reports no σ.
    let results = dir.join("r.csv");
    std::fs::write(
        &results,
        "frame,file,id,x,y,radius,peak,flux,sigma_x,sigma_y,flags,method\n\
         0,a.png,0,10.1,10,1,1,1,0.05,0.05,crowded,m\n\
         1,b.png,0,9.9,10,1,1,1,0.05,0.05,,m\n\
         2,c.png,0,10.1,10,1,1,1,0.05,0.05,fallback|border,m\n\
         3,d.png,0,9.9,10,1,1,1,0.05,0.05,,m\n\
         3,d.png,1,50,50,1,1,1,,,,m\n",
    )
    .unwrap();
    let out = spot(&[
        "eval",
        "--truth",
        s(&truth),
        "--results",
        s(&results),
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let e = &v[0]["evaluation"];
    assert_eq!(e["n_matched"], 4);
    assert_eq!(e["pulls"]["n"], 4);
    assert!(
        (e["pulls"]["std_x"].as_f64().unwrap() - 2.0).abs() < 1e-9,
        "{e}"
    );
    assert!(e["pulls"]["std_y"].as_f64().unwrap().abs() < 1e-9, "{e}");
    assert_eq!(e["flags"]["crowded"].as_f64().unwrap(), 0.2);
    assert_eq!(e["flags"]["fallback"].as_f64().unwrap(), 0.2);
    // RMSE/CRLB = 0.1 / 0.05 = 2 on x.
    let out = spot(&[
        "eval",
        "--truth",
        s(&truth),
        "--results",
        s(&results),
        "--markdown",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = text(&out.stdout);
    let row = md.lines().find(|l| l.starts_with("| m |")).expect(&md);
    assert!(
        row.contains("| 5 / 4 | 100.0% | 80.0% |") && row.contains("| 2.00, 0.00 |"),
        "{row}"
    );
    // A bad flag is a clear error, not a panic.
    std::fs::write(
        &results,
        "frame,x,y,sigma_x,sigma_y,flags\n0,10,10,0.1,0.1,wobbly\n",
    )
    .unwrap();
    let out = spot(&["eval", "--truth", s(&truth), "--results", s(&results)]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("unknown flag"),
        "{}",
        text(&out.stderr)
    );
}

/// The `sBIT` chunk's data byte of a PNG file, if it has one.
fn png_sbit(path: &Path) -> Option<u8> {
    let bytes = std::fs::read(path).unwrap();
    let at = bytes.windows(4).position(|w| w == b"sBIT")?;
    let idat = bytes.windows(4).position(|w| w == b"IDAT").unwrap();
    assert!(at < idat, "sBIT must precede the image data");
    Some(bytes[at + 4])
}

#[test]
fn simulate_depth12_writes_sbit_when_asked() {
    let dir = scratch("depth12");
    for (name, sets, sbit) in [
        ("plain", vec![], None),
        ("sbit", vec!["--set", "sbit=true"], Some(12)),
        (
            "shift-sbit",
            vec!["--set", "shift_bits=4", "--set", "sbit=true"],
            Some(12),
        ),
    ] {
        let sim = dir.join(name);
        let mut args = vec!["simulate", "depth12", "--out", s(&sim), "--frames", "2"];
        args.extend(sets);
        let out = spot(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        assert_eq!(png_sbit(&sim.join("frame_00001.png")), sbit, "{name}");
        // The file decodes as 16-bit and a method finds the spots in it.
        let results = dir.join(format!("{name}.csv"));
        let out = spot(&["detect", s(&sim), "-m", "gauss", "-o", s(&results)]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let out = spot(&[
            "eval",
            "--truth",
            s(&sim.join("truth.csv")),
            "--results",
            s(&results),
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let found = v[0]["evaluation"]["n_matched"].as_u64().unwrap();
        println!("depth12 {name}: gauss matched {found} of 32");
        assert!(found > 0, "{name}: nothing found");
    }
}

/// `--set` with an object value merges key by key, as `--params` does: a typo
/// inside it is an error naming the key (it was dropped, and the rest of the
/// subtree reset to defaults), and `--paper-exact --set 'canny={}'` keeps the
/// preset (it reset canny to the corrected defaults).
#[test]
fn set_with_an_object_value_merges_and_rejects_typos() {
    let dir = scratch("set-merge");
    let sim = dir.join("sim");
    let ok = spot(&[
        "simulate",
        "paper1-discs",
        "--out",
        s(&sim),
        "--frames",
        "1",
    ]);
    assert!(ok.status.success(), "{}", text(&ok.stderr));
    let out = spot(&[
        "detect",
        s(&sim),
        "--no-progress",
        "--set",
        r#"detector={"treshold_sigma":1e6}"#,
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(
        err.contains("`detector.treshold_sigma`") && err.contains("detector.threshold.sigma"),
        "{err}"
    );
    let run = |extra: &[&str]| {
        let mut args = vec![
            "detect",
            s(&sim),
            "--no-progress",
            "-m",
            "adaptive",
            "--paper-exact",
        ];
        args.extend_from_slice(extra);
        let out = spot(&args);
        assert!(out.status.success(), "{extra:?}: {}", text(&out.stderr));
        text(&out.stdout)
    };
    let preset = run(&[]);
    assert!(preset.lines().count() > 1, "{preset}");
    assert_eq!(run(&["--set", "canny={}"]), preset);
    assert_eq!(run(&["--set", r#"canny={"high_factor":1.5}"#]), preset);
}
