//! The command-line grammar.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use spot_core::config::parse_value;

/// Sub-pixel localisation of bright compact spots.
#[derive(Parser, Debug)]
#[command(name = "spot", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The sub-commands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Find and locate spots in frames (files, directories, globs).
    Detect(DetectArgs),
    /// Write a simulated scenario's frames and ground truth.
    Simulate(SimulateArgs),
    /// Score detections against ground truth (bias, std, RMSE, RMSE/CRLB, recall).
    Eval(EvalArgs),
    /// List the methods.
    Methods,
    /// Print a method's parameters (JSON), the file format of `--params`.
    Params(ParamsArgs),
    /// The FPGA model: cycle report, golden vectors, bit-width audit.
    Fpga(FpgaArgs),
}

/// Options shared by everything that builds a method.
#[derive(Args, Debug, Clone)]
pub struct MethodArgs {
    /// The method: auto (default: per spot the model the data support), adaptive, zernike, gauss, centroid, fpga, fpga-fixed.
    #[arg(short, long, default_value = "auto")]
    pub method: String,
    /// Parameters from a JSON file (as printed by `spot params METHOD`); keys left out keep their defaults.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Override one parameter by dotted key, e.g. `--set detector.threshold.sigma=6` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Start from the paper-as-printed preset instead of the corrected defaults.
    #[arg(long)]
    pub paper_exact: bool,
    /// Saturation level in grey values (default: the storage maximum, 255 or 65535).
    #[arg(long, value_name = "DN")]
    pub saturation: Option<u32>,
}

/// `spot detect`.
#[derive(Args, Debug)]
pub struct DetectArgs {
    /// Frames: image files (PNG, TIFF, BMP, PGM; 8 or 16 bit), directories, or glob patterns.
    #[arg(required = true, value_name = "INPUT")]
    pub inputs: Vec<String>,
    #[command(flatten)]
    pub method: MethodArgs,
    /// Output file: .csv, .json or .jsonl (default: CSV on stdout).
    #[arg(short, long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also write a CSV table with one row per frame (failed frames and frames
    /// without spots included): frame, file, status (ok, reacquired, error),
    /// spots, size, background, noise, bit depth, saturation, error message.
    #[arg(long, value_name = "FILE")]
    pub frames: Option<PathBuf>,
    /// Worker threads across frames (default: all cores).
    #[arg(short = 'j', long, value_name = "N")]
    pub threads: Option<usize>,
    /// How colour images become grey: mean, luma, red, green, blue, refuse.
    #[arg(long, default_value = "mean", value_name = "POLICY")]
    pub colour: String,
    /// Do not draw a progress bar.
    #[arg(long)]
    pub no_progress: bool,
    /// Track spots across the frames (in order): full-frame search on the first
    /// frame, then paper 1's predicted ROI with re-acquisition; the CSV `id` is
    /// the stable track id and `predicted_x/y` the track's prediction. With
    /// `fpga`/`fpga-fixed` the FPGA path's own α-β tracker runs.
    #[arg(long)]
    pub track: bool,
    /// Override a tracker parameter by dotted key, e.g. `--track-set gate=6` or
    /// `--track-set reacquire=false` (the paper's bare predictor); repeatable.
    #[arg(long = "track-set", value_name = "KEY=VALUE", requires = "track")]
    pub track_set: Vec<String>,
}

/// `spot simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Scenario name (see `spot simulate --list`).
    #[arg(required_unless_present = "list")]
    pub scenario: Option<String>,
    /// Output directory (created if missing).
    #[arg(short, long, required_unless_present = "list", value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// List the scenarios and exit.
    #[arg(long)]
    pub list: bool,
    #[command(flatten)]
    pub options: ScenarioOptions,
    /// Image format of the frames: png, tif or pgm.
    #[arg(long, default_value = "png")]
    pub format: String,
    /// Worker threads (default: all cores).
    #[arg(short = 'j', long)]
    pub threads: Option<usize>,
}

/// The options of a scenario (shared by `spot simulate` and `spot fpga audit`).
#[derive(Args, Debug, Clone)]
pub struct ScenarioOptions {
    /// Seed of the sequence.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of frames.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Bit depth (8 by default; 9..16 write 16-bit files).
    #[arg(long)]
    pub bits: Option<u32>,
    /// paper2-*: SNR in dB (20·log10(A/s)).
    #[arg(long)]
    pub snr: Option<f64>,
    /// paper1-discs: disc diameter in px (8..15 in the paper).
    #[arg(long)]
    pub diameter: Option<f64>,
    /// paper1-discs: noise level low, mid, high.
    #[arg(long)]
    pub noise: Option<String>,
    /// led-target: frames per second.
    #[arg(long)]
    pub fps: Option<f64>,
    /// led-target: distance in m; paper1-discs with --diffraction: target distance.
    #[arg(long)]
    pub distance: Option<f64>,
    /// led-target: transverse or along-axis.
    #[arg(long)]
    pub mode: Option<String>,
    /// The same true positions in every frame (repeatability set-up).
    #[arg(long = "static")]
    pub static_position: bool,
    /// Add paper 1's eq. (31) diffraction ringing.
    #[arg(long)]
    pub diffraction: bool,
    /// Any other scenario parameter by key, e.g. `--set spots_per_frame=16` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// `spot fpga`.
#[derive(Args, Debug)]
pub struct FpgaArgs {
    /// What to report.
    #[command(subcommand)]
    pub command: FpgaCommand,
}

/// The `spot fpga` sub-commands.
#[derive(Subcommand, Debug)]
pub enum FpgaCommand {
    /// The cycle / latency / frame-rate table of the datapath (paper 2 eq. 20).
    Report(FpgaReportArgs),
    /// Golden vectors of the fixed-point model for one image file.
    Vectors(FpgaVectorsArgs),
    /// Bit-width audit of the fixed-point model over a scenario (exit 1 if a signal overflowed).
    Audit(FpgaAuditArgs),
}

/// `spot fpga report`.
#[derive(Args, Debug)]
pub struct FpgaReportArgs {
    /// Frame width, px.
    #[arg(long, default_value_t = 2432)]
    pub width: usize,
    /// Frame height, px.
    #[arg(long, default_value_t = 2048)]
    pub height: usize,
    /// Pixel clock, MHz (paper: 100).
    #[arg(long, default_value_t = 100.0)]
    pub clock_mhz: f64,
    /// Pixels per clock (paper: 8).
    #[arg(long, default_value_t = 8)]
    pub lanes: usize,
    /// Spots fitted per frame (the fit load; the 12-LED target by default).
    #[arg(long, default_value_t = 12)]
    pub spots: u64,
    /// Fit-domain clock, MHz.
    #[arg(long, default_value_t = 50.0)]
    pub fit_clock_mhz: f64,
    /// Parallel fit engines.
    #[arg(long, default_value_t = 1)]
    pub fit_engines: u64,
    /// Line blanking, clocks per row.
    #[arg(long, default_value_t = 0)]
    pub h_blank: u64,
    /// Vertical blanking, rows per frame.
    #[arg(long, default_value_t = 0)]
    pub v_blank: u64,
    /// Take the fit's ROI size and passes from the paper preset (one pass).
    #[arg(long)]
    pub paper_exact: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `spot fpga vectors`.
#[derive(Args, Debug)]
pub struct FpgaVectorsArgs {
    /// The image file (PNG, TIFF, BMP, PGM; 8 or 16 bit).
    pub frame: PathBuf,
    /// Output directory (created if missing); the vectors go to `<DIR>/<frame stem>.txt`.
    #[arg(short, long, value_name = "DIR")]
    pub out: PathBuf,
    /// Record the paper-as-printed preset instead of the corrected defaults.
    #[arg(long)]
    pub paper_exact: bool,
    /// How colour images become grey: mean, luma, red, green, blue, refuse.
    #[arg(long, default_value = "mean", value_name = "POLICY")]
    pub colour: String,
}

/// `spot fpga audit`.
#[derive(Args, Debug)]
pub struct FpgaAuditArgs {
    /// Scenario name (see `spot simulate --list`).
    pub scenario: String,
    #[command(flatten)]
    pub options: ScenarioOptions,
    /// Audit the paper-as-printed preset instead of the corrected defaults.
    #[arg(long)]
    pub paper_exact: bool,
    /// Only single-frame detection (no tracks).
    #[arg(long, conflicts_with = "sequence_only")]
    pub single_only: bool,
    /// Only the sequence mode (tracks, predicted ROIs).
    #[arg(long)]
    pub sequence_only: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `spot eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Ground truth written by `spot simulate` (truth.csv).
    #[arg(long, value_name = "FILE")]
    pub truth: PathBuf,
    /// Results written by `spot detect` (CSV); several files (or one file holding several
    /// methods) give one row per method in the same table.
    #[arg(long, value_name = "FILE", num_args = 1.., required = true)]
    pub results: Vec<PathBuf>,
    /// Matching gate in px: a detection farther than this from every true spot is spurious.
    #[arg(long, default_value_t = 2.0)]
    pub gate: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Print one Markdown table row per method (the columns of docs/accuracy.md).
    #[arg(long, conflicts_with = "json")]
    pub markdown: bool,
}

/// `spot params`.
#[derive(Args, Debug)]
pub struct ParamsArgs {
    /// The method whose parameters to print.
    pub method: String,
    /// Print the paper-as-printed preset instead of the corrected defaults.
    #[arg(long)]
    pub paper_exact: bool,
    /// List the dotted keys that `--set` accepts instead of the JSON.
    #[arg(long)]
    pub keys: bool,
}

/// Parses the `KEY=VALUE` pairs of `--set` and `--track-set`.
///
/// `KEY` is a dotted parameter key; `VALUE` is JSON where it parses as JSON,
/// else text. An object value (`--set 'detector={"threshold":{"sigma":6}}'`)
/// is merged key by key into the current parameters by the core
/// (`config::apply_overrides`): keys it leaves out keep their values, and a
/// misspelt key is an error naming it.
pub fn parse_sets(sets: &[String]) -> Result<Vec<(String, serde_json::Value)>, String> {
    sets.iter()
        .map(|s| {
            let (k, v) = s
                .split_once('=')
                .ok_or_else(|| format!("--set expects KEY=VALUE, got `{s}`"))?;
            let key = k.trim();
            if key.is_empty() || key.split('.').any(str::is_empty) {
                return Err(format!(
                    "--set expects KEY=VALUE with a dotted parameter key (see `spot params METHOD --keys`), got `{s}`"
                ));
            }
            Ok((key.to_string(), parse_value(v.trim())))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::parse_sets;

    #[test]
    fn sets_parse_json_or_text_and_refuse_empty_keys() {
        let s = |v: &[&str]| parse_sets(&v.iter().map(|x| x.to_string()).collect::<Vec<_>>());
        let ok = s(&[
            "a.b=2.5",
            r#"detector={"threshold":{"sigma":6}}"#,
            "m = text",
        ])
        .unwrap();
        assert_eq!(ok[0], ("a.b".into(), serde_json::json!(2.5)));
        assert_eq!(ok[1].1, serde_json::json!({"threshold": {"sigma": 6}}));
        assert_eq!(ok[2], ("m".into(), serde_json::json!("text")));
        for bad in ["=3", " =3", "a..b=3", "a.=3", "novalue"] {
            let e = s(&[bad]).unwrap_err();
            assert!(
                e.contains(bad.trim_start()) || e.contains(bad),
                "{bad}: {e}"
            );
        }
    }
}
