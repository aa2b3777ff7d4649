//! Reliability of `spot detect` as a pipeline stage: a consumer that closes the
//! pipe early (`| head`), write errors (a full disk, `ulimit -f`), SIGINT and
//! SIGTERM, duplicate and non-file inputs. Every child process runs under a
//! timeout, so a hang fails the test instead of hanging CI.
//!
//! Cost: about 2–5 s in debug (small synthetic PGM frames written by the test).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// Longest a child may run; far above what any case needs (well under a second
/// each), so only a hang reaches it.
const TIMEOUT: Duration = Duration::from_secs(60);

fn spot() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spot"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spot-rel-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A `size`×`size` 8-bit PGM with three Gaussian spots (σ 1.5 px) on a flat
/// background of 10; the first spot moves with `k` so frames differ.
fn pgm(size: usize, k: usize) -> Vec<u8> {
    let mut bytes = format!("P5\n{size} {size}\n255\n").into_bytes();
    let f = size as f64 / 48.0;
    let spots = [
        (12.3 * f + 0.1 * (k % 20) as f64, 14.7 * f),
        (33.2 * f, 30.1 * f),
        (20.0 * f, 36.4 * f),
    ];
    for y in 0..size {
        for x in 0..size {
            let mut v = 10.0;
            for (cx, cy) in spots {
                let r2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                v += 200.0 * (-r2 / (2.0 * 1.5f64.powi(2))).exp();
            }
            bytes.push(v.min(255.0) as u8);
        }
    }
    bytes
}

/// A directory of `n` small frames `f0000.pgm …`.
fn frames(name: &str, n: usize, size: usize) -> PathBuf {
    let dir = scratch(name).join("frames");
    std::fs::create_dir_all(&dir).unwrap();
    for k in 0..n {
        std::fs::write(dir.join(format!("f{k:04}.pgm")), pgm(size, k)).unwrap();
    }
    dir
}

/// Waits for `child` (its stdout and stderr already taken or null) at most
/// [`TIMEOUT`]; kills it and fails the test if it is still running then.
fn wait_or_kill(child: &mut Child, what: &str) -> ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {TIMEOUT:?} (hang)");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Runs `cmd` to completion under [`TIMEOUT`], collecting its output.
fn output(mut cmd: Command, what: &str) -> Output {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        out.read_to_end(&mut v).unwrap();
        v
    });
    let mut stderr = Vec::new();
    let err_reader = std::thread::spawn(move || {
        err.read_to_end(&mut stderr).unwrap();
        stderr
    });
    let status = wait_or_kill(&mut child, what);
    Output {
        status,
        stdout: reader.join().unwrap(),
        stderr: err_reader.join().unwrap(),
    }
}

/// How the consumer of stdout leaves.
#[derive(Clone, Copy, Debug)]
enum Close {
    /// `| head -c N`: reads N bytes, then closes the pipe.
    AfterBytes(usize),
    /// `| sleep 1`: reads nothing, closes the pipe after a while (by then
    /// the pipe buffer is full and the writer is blocked in `write`).
    AfterSleep(Duration),
}

/// `spot detect DIR -j J | <consumer>`: returns how the CLI ended and its stderr.
fn detect_into_closed_pipe(dir: &Path, threads: usize, close: Close) -> (ExitStatus, String) {
    let mut child = spot()
        .args([
            "detect",
            s(dir),
            "--no-progress",
            "-j",
            &threads.to_string(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let err_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        err.read_to_end(&mut v).unwrap();
        v
    });
    match close {
        Close::AfterBytes(keep) => {
            let mut buf = vec![0u8; keep];
            let mut got = 0;
            while got < keep {
                match out.read(&mut buf[got..]).unwrap() {
                    0 => break,
                    k => got += k,
                }
            }
        }
        Close::AfterSleep(d) => std::thread::sleep(d),
    }
    drop(out);
    let status = wait_or_kill(&mut child, &format!("-j {threads}, pipe closed {close:?}"));
    (status, text(&err_reader.join().unwrap()))
}

#[test]
fn a_consumer_closing_the_pipe_early_ends_the_run_quietly_with_exit_0() {
    // 800 frames × 3 spots is about 160 KiB of CSV, more than a pipe buffer
    // (64 KiB): the writer blocks until the consumer leaves.
    let dir = frames("pipe", 800, 48);
    let closes = [
        // `| sleep 1`: the writer is blocked on a full pipe when it closes.
        Close::AfterSleep(Duration::from_millis(1000)),
        // `| head -n 3`-like: a few rows got through.
        Close::AfterBytes(300),
        // the header is written, the first frames fail.
        Close::AfterBytes(1),
        // even the header write fails.
        Close::AfterBytes(0),
    ];
    for threads in [1, 2, 3, 4, 8] {
        for close in closes {
            let (status, err) = detect_into_closed_pipe(&dir, threads, close);
            assert_eq!(
                status.code(),
                Some(0),
                "-j {threads}, closed {close:?}: {status:?}\n{err}"
            );
            assert!(
                !err.contains("error") && !err.contains("panic"),
                "-j {threads}, closed {close:?}: a broken pipe is not an error: {err}"
            );
        }
    }
}

#[test]
fn a_write_error_stops_the_run_with_exit_2_and_says_why() {
    let dir = frames("full", 60, 48);
    for threads in [1, 4] {
        let mut cmd = spot();
        cmd.args([
            "detect",
            s(&dir),
            "--no-progress",
            "-j",
            &threads.to_string(),
        ]);
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(std::fs::File::create("/dev/full").unwrap())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut err = child.stderr.take().unwrap();
        let status = wait_or_kill(&mut child, "stdout on /dev/full");
        let mut e = String::new();
        err.read_to_string(&mut e).unwrap();
        assert_eq!(status.code(), Some(2), "-j {threads}: {e}");
        assert!(
            e.contains("cannot write results") && e.contains("No space left"),
            "-j {threads}: {e}"
        );
    }
}

/// Every line of `text` is complete: it ends with a newline, and every CSV row
/// has as many fields as the header.
fn assert_whole_csv_rows(text: &str, what: &str) -> usize {
    assert!(
        text.is_empty() || text.ends_with('\n'),
        "{what}: torn last line: {:?}",
        &text[text.len().saturating_sub(80)..]
    );
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return 0 };
    let columns = header.split(',').count();
    let mut rows = 0;
    for line in lines {
        assert_eq!(
            line.split(',').count(),
            columns,
            "{what}: torn row {line:?}"
        );
        rows += 1;
    }
    rows
}

/// `ulimit -f` (a file-size limit): the write that crosses it is short, the
/// next fails (SIGXFSZ / EFBIG). The file must end on a whole row (or a valid
/// JSON prefix) and the run must say why it stopped, exit 2.
#[test]
fn a_file_size_limit_keeps_whole_rows_only() {
    let dir = frames("fsize", 60, 48);
    let work = dir.parent().unwrap().to_path_buf();
    for (name, threads) in [
        ("out.csv", 1),
        ("out4.csv", 4),
        ("out.json", 2),
        ("out.jsonl", 1),
    ] {
        let out_path = work.join(name);
        let mut cmd = Command::new("sh");
        // 4 blocks: 2 KiB in dash's and POSIX units (512 B), 4 KiB in bash's;
        // either is well below the ~12 KiB the run writes.
        cmd.arg("-c")
            .arg("ulimit -f 4 && exec \"$@\"")
            .arg("sh")
            .arg(env!("CARGO_BIN_EXE_spot"))
            .args([
                "detect",
                s(&dir),
                "--no-progress",
                "-j",
                &threads.to_string(),
            ])
            .args(["-o", s(&out_path)]);
        let out = output(cmd, name);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {:?} {err}", out.status);
        assert!(err.contains("cannot write results"), "{name}: {err}");
        let written = std::fs::read_to_string(&out_path).unwrap();
        assert!(
            !written.is_empty(),
            "{name}: the rows before the limit are kept"
        );
        if name.ends_with(".csv") {
            let rows = assert_whole_csv_rows(&written, name);
            assert!(rows > 3, "{name}: {rows} rows kept");
        } else if name.ends_with(".jsonl") {
            assert!(written.ends_with('\n'), "{name}: torn last line");
            for line in written.lines() {
                serde_json::from_str::<serde_json::Value>(line)
                    .unwrap_or_else(|e| panic!("{name}: torn record {line:?}: {e}"));
            }
        } else {
            // The JSON array: closed if the closing bracket fitted, else a
            // prefix that ends on a whole frame record.
            let closed = serde_json::from_str::<serde_json::Value>(&written).is_ok();
            let prefix_ok =
                serde_json::from_str::<serde_json::Value>(&format!("{written}\n]")).is_ok();
            assert!(closed || prefix_ok, "{name}: torn JSON: {written}");
        }
    }
}

/// Sends `signal` (by name, through kill(1)) to the child.
fn kill(child: &Child, signal: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{signal}");
}

/// Starts `spot detect` on `dir` into `out`, waits until it has written
/// something beyond the opening, and interrupts it with `signals`.
fn interrupt_run(dir: &Path, out: &Path, threads: usize, signals: &[&str]) -> (ExitStatus, String) {
    let mut child = spot()
        .args(["detect", s(dir), "--no-progress", "-m", "adaptive"])
        .args(["-j", &threads.to_string(), "-o", s(out)])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while std::fs::metadata(out).map(|m| m.len()).unwrap_or(0) < 200 {
        assert!(
            start.elapsed() < TIMEOUT && child.try_wait().unwrap().is_none(),
            "the run ended (or never started writing) before it could be interrupted"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    for signal in signals {
        kill(&child, signal);
    }
    let mut err = child.stderr.take().unwrap();
    let status = wait_or_kill(&mut child, "interrupted run");
    let mut e = String::new();
    err.read_to_string(&mut e).unwrap();
    (status, e)
}

#[test]
fn sigint_and_sigterm_close_the_json_array_and_exit_130() {
    // Enough frames that the run cannot finish before the signal arrives.
    let dir = frames("sigint", 3000, 64);
    let work = dir.parent().unwrap().to_path_buf();
    for (signal, threads) in [("INT", 1), ("INT", 3), ("TERM", 2)] {
        let out = work.join(format!("r-{signal}-{threads}.json"));
        let (status, err) = interrupt_run(&dir, &out, threads, &[signal]);
        assert_eq!(
            status.code(),
            Some(130),
            "SIG{signal} -j {threads}: {status:?} {err}"
        );
        assert!(err.contains("interrupted"), "SIG{signal}: {err}");
        let written = std::fs::read_to_string(&out).unwrap();
        let v: serde_json::Value = serde_json::from_str(&written).unwrap_or_else(|e| {
            panic!(
                "SIG{signal}: not a closed JSON array ({e}): …{}",
                &written[written.len().saturating_sub(200)..]
            )
        });
        let frames = v.as_array().unwrap();
        assert!(
            !frames.is_empty() && frames.len() < 3000,
            "{} frames",
            frames.len()
        );
        // The frames kept are the first ones, in order, none missing.
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f["frame"], i, "SIG{signal}: frame records in order");
        }
        // The CSV too: whole rows only.
    }
    let out = work.join("r.csv");
    let (status, err) = interrupt_run(&dir, &out, 2, &["INT"]);
    assert_eq!(status.code(), Some(130), "{err}");
    assert_whole_csv_rows(&std::fs::read_to_string(&out).unwrap(), "SIGINT csv");
}

#[test]
fn a_second_sigint_exits_at_once_with_130() {
    let dir = frames("sigint2", 3000, 64);
    let out = dir.parent().unwrap().join("r.csv");
    let (status, err) = interrupt_run(&dir, &out, 2, &["INT", "INT"]);
    assert_eq!(status.code(), Some(130), "{status:?} {err}");
}

#[test]
fn the_same_file_named_twice_is_read_once_and_the_duplicate_named() {
    let dir = frames("dup", 2, 48);
    let mut cmd = spot();
    cmd.current_dir(&dir)
        .args([
            "detect",
            "./f0000.pgm",
            "f0000.pgm",
            "f0001.pgm",
            "--no-progress",
        ])
        .args(["-o", "r.jsonl"]);
    let out = output(cmd, "duplicates");
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let lines = std::fs::read_to_string(dir.join("r.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2, "two distinct frames: {lines}");
    assert!(
        err.contains("f0000.pgm") && err.contains("more than once"),
        "the dropped duplicate is named: {err}"
    );
    // A directory and a file inside it.
    let mut cmd = spot();
    cmd.current_dir(&dir).args([
        "detect",
        ".",
        "f0001.pgm",
        "--no-progress",
        "-o",
        "r2.jsonl",
    ]);
    let out = output(cmd, "dir + file");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let lines = std::fs::read_to_string(dir.join("r2.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2, "{lines}");
}

#[test]
fn a_device_or_an_empty_file_gets_a_true_message() {
    let mut cmd = spot();
    cmd.args(["detect", "/dev/null", "--no-progress"]);
    let out = output(cmd, "/dev/null");
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(!err.contains("no such file"), "/dev/null exists: {err}");
    assert!(err.contains("not a regular file"), "{err}");

    let dir = frames("empty", 2, 48);
    std::fs::write(dir.join("f0001.pgm"), b"").unwrap();
    let mut cmd = spot();
    cmd.args(["detect", s(&dir), "--no-progress"]);
    let out = output(cmd, "empty file");
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("f0001.pgm") && err.contains("empty file"),
        "{err}"
    );
    // The good frame is written.
    assert_eq!(
        text(&out.stdout).lines().count(),
        1 + 3,
        "{}",
        text(&out.stdout)
    );
}
