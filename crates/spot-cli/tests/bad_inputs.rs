//! The bad-input corpus (`tests/bad-input/manifest.json`) through the CLI.
//!
//! `scripts/make-bad-inputs.py` writes the inputs into a scratch directory
//! (python3 with only its standard library; the test fails, it is not
//! skipped, when python3 is missing); then every case of the manifest runs the
//! `spot` binary and checks its exit code, stderr fragments and output. A
//! case marked `pending: <helper>` is run too, but its failure is reported as
//! `SKIPPED pending <helper>` instead of failing the test (the fix is on that
//! helper's branch); a pending case that passes is reported so the mark can go.
//!
//! Cost: about 3–6 s in debug (50 cases, most a single 32×32 frame).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(60);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Writes the corpus into a scratch directory of its own for test `tag`.
fn corpus(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spot-bad-input-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let script = repo().join("scripts/make-bad-inputs.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(&dir)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "python3 {} must run to write the corpus: {e}",
                script.display()
            )
        });
    assert!(out.status.success(), "{}", text(&out.stderr));
    dir
}

fn manifest() -> Value {
    let path = repo().join("tests/bad-input/manifest.json");
    let text = std::fs::read_to_string(&path).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// What one run of the CLI produced.
struct Run {
    status: ExitStatus,
    stderr: String,
    out_file: Option<PathBuf>,
    /// Where `{table}` (a `--frames` table) points.
    table_file: PathBuf,
}

fn wait_or_kill(child: &mut Child) -> Result<ExitStatus, String> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return Ok(status);
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("still running after {TIMEOUT:?}: a hang"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn expand(args: &Value, dir: &Path, out: Option<&Path>, table: &Path) -> Vec<String> {
    args.as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let a = a.as_str().unwrap().replace("{dir}", dir.to_str().unwrap());
            let a = a.replace("{table}", table.to_str().unwrap());
            match out {
                Some(o) => a.replace("{out}", o.to_str().unwrap()),
                None => a,
            }
        })
        .collect()
}

/// Runs the CLI as the case's `cli` entry says.
fn run_cli(cli: &Value, dir: &Path, scratch: &Path) -> Result<Run, String> {
    let out_file = cli["out"].as_str().map(|name| scratch.join(name));
    let table_file = scratch.join("frames.csv");
    let args = expand(&cli["args"], dir, out_file.as_deref(), &table_file);
    let bin = env!("CARGO_BIN_EXE_spot");
    let mut cmd = if let Some(blocks) = cli["ulimit_f"].as_u64() {
        let mut c = Command::new("sh");
        c.arg("-c")
            .arg(format!("ulimit -f {blocks} && exec \"$@\""))
            .arg("sh")
            .arg(bin);
        c
    } else {
        Command::new(bin)
    };
    cmd.args(&args).stdin(Stdio::null()).stderr(Stdio::piped());
    let stdout_mode = cli["stdout"].as_str().unwrap_or("");
    if stdout_mode == "/dev/full" {
        cmd.stdout(std::fs::File::create("/dev/full").unwrap());
    } else {
        cmd.stdout(Stdio::piped());
    }
    let mut child = cmd.spawn().map_err(|e| e.to_string())?;
    let mut err = child.stderr.take().unwrap();
    let err_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err.read_to_end(&mut v);
        v
    });
    let out_reader = child.stdout.take().map(|mut o| {
        let keep = stdout_mode
            .strip_prefix("close-after-bytes:")
            .map(|n| n.parse::<usize>().unwrap());
        let sleep = stdout_mode
            .strip_prefix("close-after-ms:")
            .map(|n| Duration::from_millis(n.parse().unwrap()));
        std::thread::spawn(move || {
            let mut v = Vec::new();
            if let Some(d) = sleep {
                // `| sleep 1`: read nothing; the pipe fills, the writer blocks.
                std::thread::sleep(d);
                return v;
            }
            match keep {
                Some(n) => {
                    let mut buf = vec![0u8; n];
                    let mut got = 0;
                    while got < n {
                        match o.read(&mut buf[got..]) {
                            Ok(0) | Err(_) => break,
                            Ok(k) => got += k,
                        }
                    }
                    v.extend_from_slice(&buf[..got]);
                    // Dropping `o` closes the pipe.
                }
                None => {
                    let _ = o.read_to_end(&mut v);
                }
            }
            v
        })
    });
    if let Some(signal) = cli.get("signal") {
        let path = out_file.clone().expect("a signal case writes to {out}");
        let after = signal["after_bytes"].as_u64().unwrap();
        let start = Instant::now();
        while std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) < after {
            if child.try_wait().unwrap().is_some() || start.elapsed() > TIMEOUT {
                return Err("the run ended before the signal could be sent".into());
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let name = signal["name"].as_str().unwrap();
        Command::new("kill")
            .args([format!("-{name}"), child.id().to_string()])
            .status()
            .map_err(|e| e.to_string())?;
    }
    let status = wait_or_kill(&mut child)?;
    if let Some(r) = out_reader {
        r.join().unwrap();
    }
    Ok(Run {
        status,
        stderr: text(&err_reader.join().unwrap()),
        out_file,
        table_file,
    })
}

fn strings(v: &Value) -> Vec<String> {
    match v {
        Value::String(s) => vec![s.clone()],
        Value::Array(a) => a.iter().map(|s| s.as_str().unwrap().to_string()).collect(),
        _ => Vec::new(),
    }
}

fn jsonl(path: &Path) -> Result<Vec<Value>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    text.lines()
        .map(|l| serde_json::from_str(l).map_err(|e| format!("torn record {l:?}: {e}")))
        .collect()
}

/// Checks one set of expectations against a run; `Err` says what differs.
fn check(expect: &Value, run: &Run) -> Result<(), String> {
    let code = run.status.code();
    if let Some(want) = expect["exit"].as_i64()
        && code != Some(want as i32)
    {
        return Err(format!("exit {code:?} ({:?}), want {want}", run.status));
    }
    for fragment in strings(&expect["stderr"]) {
        if !run.stderr.contains(&fragment) {
            return Err(format!("stderr lacks {fragment:?}"));
        }
    }
    for fragment in strings(&expect["stderr_not"]) {
        if run.stderr.contains(&fragment) {
            return Err(format!("stderr contains {fragment:?}"));
        }
    }
    let out = run.out_file.as_deref();
    if let Some(frames) = expect["frames"].as_array() {
        let records = jsonl(out.unwrap())?;
        let got: Vec<u64> = records.iter().filter_map(|r| r["frame"].as_u64()).collect();
        let want: Vec<u64> = frames.iter().map(|f| f.as_u64().unwrap()).collect();
        if got != want {
            return Err(format!("frames written {got:?}, want {want:?}"));
        }
    }
    if let Some(want) = expect["statuses"].as_array() {
        let records = jsonl(out.unwrap())?;
        let got: Vec<&str> = records
            .iter()
            .map(|r| r["status"].as_str().unwrap_or("-"))
            .collect();
        let want: Vec<&str> = want.iter().map(|s| s.as_str().unwrap()).collect();
        if got != want {
            return Err(format!("frame statuses {got:?}, want {want:?}"));
        }
    }
    if let Some(want) = expect["table"].as_array() {
        let text =
            std::fs::read_to_string(&run.table_file).map_err(|e| format!("no table: {e}"))?;
        let mut lines = text.lines();
        let header = lines.next().unwrap_or_default();
        if !header.starts_with("frame,file,status,spots,") {
            return Err(format!("frame table header {header:?}"));
        }
        let got: Vec<(String, String)> = lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (
                    f[0].to_string(),
                    f.get(2).copied().unwrap_or("-").to_string(),
                )
            })
            .collect();
        let want: Vec<(String, String)> = want
            .iter()
            .enumerate()
            .map(|(i, s)| (i.to_string(), s.as_str().unwrap().to_string()))
            .collect();
        if got != want {
            return Err(format!(
                "frame table (frame, status) {got:?}, want {want:?}"
            ));
        }
    }
    if let Some(mins) = expect["spots_min"].as_object() {
        let records = jsonl(out.unwrap())?;
        for (frame, min) in mins {
            let f: u64 = frame.parse().unwrap();
            let n = records
                .iter()
                .find(|r| r["frame"].as_u64() == Some(f))
                .and_then(|r| r["spots"].as_array().map(Vec::len))
                .unwrap_or(0);
            if (n as u64) < min.as_u64().unwrap() {
                return Err(format!("frame {f}: {n} spots, want at least {min}"));
            }
        }
    }
    if expect["whole_rows"].as_bool() == Some(true) {
        let text = std::fs::read_to_string(out.unwrap()).map_err(|e| e.to_string())?;
        if !text.is_empty() && !text.ends_with('\n') {
            return Err("torn last CSV line".into());
        }
        let mut lines = text.lines();
        let columns = lines.next().map_or(0, |h| h.split(',').count());
        if let Some(torn) = lines.find(|l| l.split(',').count() != columns) {
            return Err(format!("torn CSV row {torn:?}"));
        }
    }
    if expect["json_closed"].as_bool() == Some(true) {
        let text = std::fs::read_to_string(out.unwrap()).map_err(|e| e.to_string())?;
        let v: Value = serde_json::from_str(&text).map_err(|e| format!("not closed JSON: {e}"))?;
        let frames = v.as_array().ok_or("not an array")?;
        for (i, f) in frames.iter().enumerate() {
            if f["frame"].as_u64() != Some(i as u64) {
                return Err(format!("record {i} is frame {}", f["frame"]));
            }
        }
    }
    Ok(())
}

fn run_case(case: &Value, dir: &Path, root: &Path) -> Result<(), String> {
    let cli = &case["cli"];
    let name = case["name"].as_str().unwrap();
    let scratch = root.join("out").join(name);
    std::fs::create_dir_all(&scratch).unwrap();
    let run = run_cli(cli, dir, &scratch)?;
    let result = match cli["one_of"].as_array() {
        Some(options) => {
            let errors: Vec<String> = options
                .iter()
                .filter_map(|o| check(o, &run).err())
                .collect();
            if errors.len() < options.len() {
                Ok(())
            } else {
                Err(format!("none of the alternatives: {}", errors.join("; ")))
            }
        }
        None => check(cli, &run),
    };
    result.map_err(|e| format!("{e}\n    stderr: {}", run.stderr.trim()))
}

#[test]
fn every_case_of_the_bad_input_corpus_through_the_cli() {
    let dir = corpus("cases");
    let manifest = manifest();
    let cases = manifest["cases"].as_array().unwrap();
    assert!(cases.len() >= 40, "{} cases", cases.len());
    let mut failures = Vec::new();
    let mut pending_failed = Vec::new();
    let mut pending_passed = Vec::new();
    for case in cases {
        let name = case["name"].as_str().unwrap();
        if case.get("cli").is_none() {
            continue;
        }
        let result = run_case(case, &dir, &dir);
        match (case["pending"].as_str(), result) {
            (None, Ok(())) => {}
            (None, Err(e)) => failures.push(format!("{name}: {e}")),
            (Some(helper), Err(e)) => {
                println!("SKIPPED pending {helper}: {name}: {e}");
                pending_failed.push(name);
            }
            (Some(helper), Ok(())) => {
                println!("pending {helper} but passes: {name} (remove its mark)");
                pending_passed.push(name);
            }
        }
    }
    eprintln!(
        "bad-input corpus: {} cases, {} failed, {} SKIPPED pending ({}), {} pending but passing ({})",
        cases.len(),
        failures.len(),
        pending_failed.len(),
        pending_failed.join(", "),
        pending_passed.len(),
        pending_passed.join(", ")
    );
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn every_input_the_manifest_names_is_written_by_the_script() {
    let dir = corpus("names");
    let manifest = manifest();
    for case in manifest["cases"].as_array().unwrap() {
        for a in expand(
            &case["cli"]["args"],
            &dir,
            None,
            Path::new("/nonexistent/frames.csv"),
        ) {
            let p = Path::new(&a);
            if p.starts_with(&dir) && !case["name"].as_str().unwrap().starts_with("missing") {
                assert!(
                    p.exists(),
                    "{}: {} is not written",
                    case["name"],
                    p.display()
                );
            }
        }
        if let Some(f) = case["python"]["file"].as_str() {
            let missing = case["name"].as_str().unwrap().starts_with("missing");
            assert_eq!(dir.join(f).exists(), !missing, "{}: {f}", case["name"]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
