//! `spot-viewer`: the native window. Options:
//!
//! ```text
//! spot-viewer [FILES or FOLDERS …] [--scenario NAME] [--frames N] [--seed N]
//!             [--method NAME] [--fresh] [--focus-spot I] [--zoom Z]
//!             [--report] [--bench-frames N]
//! ```
//! Without files it simulates the stored (or default, `paper1-discs`) scene.

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    let options = match parse(std::env::args().skip(1)) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("spot-viewer: {e}");
            eprintln!(
                "usage: spot-viewer [FILES|FOLDERS…] [--scenario NAME] [--frames N] [--seed N] [--method NAME] \
                 [--fresh] [--focus-spot I] [--zoom Z] [--report] [--bench-frames N]"
            );
            return std::process::ExitCode::from(2);
        }
    };
    match spot_viewer::run_native(options) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("spot-viewer: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(not(target_arch = "wasm32"))]
fn parse(args: impl Iterator<Item = String>) -> Result<spot_viewer::StartOptions, String> {
    let mut o = spot_viewer::StartOptions::default();
    let mut args = args.peekable();
    fn value<T: std::str::FromStr>(name: &str, v: Option<String>) -> Result<T, String>
    where
        T::Err: std::fmt::Display,
    {
        let v = v.ok_or_else(|| format!("{name} needs a value"))?;
        v.parse().map_err(|e| format!("{name} {v}: {e}"))
    }
    while let Some(a) = args.next() {
        match a.as_str() {
            "--fresh" => o.fresh = true,
            "--report" => o.report = true,
            "--scenario" => o.scenario = Some(value("--scenario", args.next())?),
            "--frames" => o.frames = Some(value("--frames", args.next())?),
            "--seed" => o.seed = Some(value("--seed", args.next())?),
            "--method" => o.method = Some(value("--method", args.next())?),
            "--focus-spot" => o.focus_spot = Some(value("--focus-spot", args.next())?),
            "--zoom" => o.focus_zoom = Some(value("--zoom", args.next())?),
            "--bench-frames" => o.bench_frames = Some(value("--bench-frames", args.next())?),
            "-h" | "--help" => return Err("help".into()),
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            _ => o.files.push(a.into()),
        }
    }
    if let Some(s) = &o.scenario
        && !spot_core::sim::scenarios::NAMES.contains(&s.as_str())
    {
        return Err(format!(
            "unknown scenario {s}; valid: {}",
            spot_core::sim::scenarios::NAMES.join(", ")
        ));
    }
    Ok(o)
}

// The web build starts from `spot_viewer::start` (wasm-bindgen); this binary is native only.
#[cfg(target_arch = "wasm32")]
fn main() {}
