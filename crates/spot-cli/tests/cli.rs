//! End-to-end tests of the `spot` binary.

use std::path::PathBuf;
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

/// A fresh scratch directory under the target dir.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

#[test]
fn fpga_report_prints_the_paper_configuration() {
    let out = spot(&["fpga", "report"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    print!("{s}");
    // Paper 2 eq. (20): 2432×2048 at 100 MHz, 8 px/clk.
    assert!(s.contains("6.23 ms / 160 fps"), "{s}");
    assert!(s.contains("2432x2048") && s.contains("100 MHz") && s.contains("8 px/clk"), "{s}");
    assert!(s.contains("stream-limited"), "{s}");
}

#[test]
fn fpga_report_options_and_json() {
    let out = spot(&[
        "fpga", "report", "--width", "1024", "--height", "1000", "--clock-mhz", "200", "--lanes", "4", "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let bound = v["stream_bound_ms"].as_f64().unwrap();
    assert!((bound - 1024.0 * 1000.0 / (200e6 * 4.0) * 1e3).abs() < 1e-9, "{bound}");
    assert_eq!(v["clocks_per_frame"].as_u64(), Some(256 * 1000));
    assert_eq!(v["fit_limited"].as_bool(), Some(false));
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
        "simulate", "paper2-snr", "--out", sim.to_str().unwrap(), "--frames", "1", "--snr", "25", "--set",
        "spots_per_frame=4",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let frame = sim.join("frame_00000.png");
    let vec_dir = dir.join("vec");
    let out = spot(&["fpga", "vectors", frame.to_str().unwrap(), "--out", vec_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let file = vec_dir.join("frame_00000.txt");
    let body = std::fs::read_to_string(&file).expect("vectors written");
    assert!(body.starts_with("spot-fpga-vectors 2\npreset default storage 8 lanes 8\n"), "{}", &body[..80]);
    let set = spot_core::fpga::vectors::parse(&body).expect("the crate reads what the CLI wrote");
    assert_eq!(set.frames.len(), 1);
    let f = &set.frames[0];
    assert_eq!((f.width, f.height), (64, 64));
    // One clock per 8-pixel group of every row.
    assert_eq!(f.beats.len(), 64 * 8);
    assert_eq!(f.spots.len(), 4, "four spots at 25 dB");
    assert!(f.fits.iter().all(|fit| fit.ring.is_some()), "the default fits on the ring background");
    // The paper preset and a missing file.
    let out = spot(&["fpga", "vectors", frame.to_str().unwrap(), "--out", vec_dir.to_str().unwrap(), "--paper-exact"]);
    assert!(out.status.success());
    assert!(std::fs::read_to_string(&file).unwrap().contains("preset paper"));
    let out = spot(&["fpga", "vectors", "/nonexistent.png", "--out", vec_dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn fpga_audit_of_a_scenario() {
    let out = spot(&["fpga", "audit", "paper2-snr", "--frames", "4", "--snr", "15", "--set", "spots_per_frame=9"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    print!("{s}");
    assert!(s.contains("over paper2-snr: 4 frame(s)"), "{s}");
    for signal in ["pix", "bg_pix", "ring_s0", "m_acc", "ldl_d", "centre_uv", "kal_p"] {
        assert!(s.lines().any(|l| l.starts_with(&format!("{signal} "))), "row {signal}");
    }
    assert!(text(&out.stderr).contains("no signal overflowed"));
    let out = spot(&["fpga", "audit", "paper2-small", "--frames", "2", "--bits", "12", "--paper-exact", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["frames"].as_u64(), Some(2));
    assert!(v["overflowed"].as_array().unwrap().is_empty());
    assert!(v["signals"].as_array().unwrap().len() > 30);
    let out = spot(&["fpga", "audit", "paper3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("paper2-snr"), "lists the valid scenarios");
}
