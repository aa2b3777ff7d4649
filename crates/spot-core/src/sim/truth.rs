//! Ground truth of simulated frames: one [`TruthRow`] per spot per frame, and
//! its CSV form.
//!
//! The header is
//!
//! ```text
//! frame,id,x,y,amplitude,profile,sigma,diameter,edge_sigma,flux,saturated,crlb_x,crlb_y
//! ```
//!
//! Floats are written in Rust's shortest round-trip form (reading gives back the
//! same bits); `NaN` marks a field that does not apply (σ of a disc, the diameter
//! of a Gaussian). `saturated` is `true`/`false` (`1`/`0` are accepted on reading).
//! Reading finds columns by name, so their order may change and unknown extra
//! columns are ignored; `frame,id,x,y` are required, a missing optional column
//! reads as NaN / `false` / `"unknown"`. Blank lines and lines starting with `#`
//! are skipped. Errors are [`Error::Parse`] with the 1-based line number.
//!
//! The CRLB columns are the bound for that spot from [`crate::sim::crlb`], for the
//! exact model and sensor, over the spot's whole support inside the frame with the
//! nuisance parameters (amplitude, background, width) free — so `spot eval` can
//! report RMSE / CRLB straight from the table.
//!
//! ```
//! use spot_core::sim::truth::{read_csv, to_csv_string, TruthRow};
//! let row = TruthRow {
//!     frame: 3, id: 1, x: 10.25, y: 7.5, amplitude: 200.0, profile: "gaussian",
//!     sigma: 2.0, diameter: f64::NAN, edge_sigma: f64::NAN, flux: 5026.548245743669,
//!     saturated: false, crlb_x: 0.0204, crlb_y: 0.0205,
//! };
//! let text = to_csv_string(&[row.clone()]);
//! assert!(text.starts_with("frame,id,x,y,"));
//! let back = read_csv(&text).unwrap();
//! assert_eq!(back[0].x, 10.25);
//! assert!(back[0].diameter.is_nan());
//! assert_eq!(back[0].profile, "gaussian");
//! ```

use crate::error::Error;
use crate::sim::crlb::Crlb;
use crate::sim::model::{Profile, SpotSpec};
use std::fmt::Write as _;

/// The CSV header, in the order [`write_csv`] writes the columns.
pub const HEADER: &str =
    "frame,id,x,y,amplitude,profile,sigma,diameter,edge_sigma,flux,saturated,crlb_x,crlb_y";

/// Profile names a truth table may carry.
const PROFILE_NAMES: [&str; 4] = ["gaussian", "elliptical", "disc", "unknown"];

/// The truth about one spot in one frame.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct TruthRow {
    /// Frame index in its sequence.
    pub frame: usize,
    /// Spot identity, stable across the frames of a sequence (the LED number).
    pub id: u32,
    /// True centre column, px (pixel centres at integers).
    pub x: f64,
    /// True centre row, px.
    pub y: f64,
    /// Amplitude in this frame (after flicker), DN: Gaussian peak or disc plateau.
    pub amplitude: f64,
    /// `"gaussian"`, `"elliptical"` or `"disc"`.
    pub profile: &'static str,
    /// Gaussian σ, px (`√(σx σy)` for an ellipse); NaN for a disc.
    pub sigma: f64,
    /// Disc diameter, px; NaN for a Gaussian.
    pub diameter: f64,
    /// Disc edge blur σ_b, px; NaN for a Gaussian.
    pub edge_sigma: f64,
    /// Total integrated signal, DN·px² (before clipping).
    pub flux: f64,
    /// Whether the noise-free image of the spot reaches the clip level somewhere.
    pub saturated: bool,
    /// Cramér–Rao bound on x, px.
    pub crlb_x: f64,
    /// Cramér–Rao bound on y, px.
    pub crlb_y: f64,
}

impl TruthRow {
    /// The row describing `spec` (already flickered) in frame `frame`.
    pub fn from_spec(frame: usize, id: u32, spec: &SpotSpec, saturated: bool, crlb: &Crlb) -> Self {
        let (sigma, diameter, edge_sigma) = match spec.profile {
            Profile::Gaussian { sigma } => (sigma, f64::NAN, f64::NAN),
            Profile::EllipticalGaussian { .. } => (spec.profile.width(), f64::NAN, f64::NAN),
            Profile::Disc {
                diameter,
                edge_sigma,
            } => (f64::NAN, diameter, edge_sigma),
        };
        TruthRow {
            frame,
            id,
            x: spec.x,
            y: spec.y,
            amplitude: spec.amplitude,
            profile: spec.profile.name(),
            sigma,
            diameter,
            edge_sigma,
            flux: spec.flux(),
            saturated,
            crlb_x: crlb.sigma_x,
            crlb_y: crlb.sigma_y,
        }
    }

    /// The spot this row describes, when the row holds enough to rebuild it
    /// (a Gaussian or a disc; an ellipse's axes are not in the table).
    pub fn spec(&self) -> Option<SpotSpec> {
        let spec = match self.profile {
            "gaussian" => SpotSpec::gaussian(self.x, self.y, self.amplitude, self.sigma),
            "disc" => SpotSpec::disc(
                self.x,
                self.y,
                self.amplitude,
                self.diameter,
                self.edge_sigma,
            ),
            _ => return None,
        };
        spec.validate().is_ok().then_some(spec)
    }

    fn write_line(&self, out: &mut String) {
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.frame,
            self.id,
            self.x,
            self.y,
            self.amplitude,
            self.profile,
            self.sigma,
            self.diameter,
            self.edge_sigma,
            self.flux,
            self.saturated,
            self.crlb_x,
            self.crlb_y
        );
    }
}

/// The table as CSV text, header included.
pub fn to_csv_string(rows: &[TruthRow]) -> String {
    let mut s = String::with_capacity(64 + rows.len() * 160);
    s.push_str(HEADER);
    s.push('\n');
    for r in rows {
        r.write_line(&mut s);
    }
    s
}

/// Writes the table as CSV, header included.
pub fn write_csv(rows: &[TruthRow], mut out: impl std::io::Write) -> std::io::Result<()> {
    out.write_all(HEADER.as_bytes())?;
    out.write_all(b"\n")?;
    let mut line = String::with_capacity(200);
    for r in rows {
        line.clear();
        r.write_line(&mut line);
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Writes only the data lines (no header): for appending frame by frame to a
/// stream that already has one.
pub fn write_csv_rows(rows: &[TruthRow], mut out: impl std::io::Write) -> std::io::Result<()> {
    let mut line = String::with_capacity(200);
    for r in rows {
        line.clear();
        r.write_line(&mut line);
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

fn parse_err(line: usize, message: String) -> Error {
    Error::Parse {
        what: "truth CSV".to_string(),
        line,
        message,
    }
}

/// Parses a truth table (see the [module docs](self) for the format).
pub fn read_csv(text: &str) -> Result<Vec<TruthRow>, Error> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err(parse_err(
            0,
            "empty input: expected the header `frame,id,x,y,...`".into(),
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| names.iter().position(|n| *n == name);
    let required = ["frame", "id", "x", "y"];
    let mut req = [0usize; 4];
    for (slot, name) in req.iter_mut().zip(required) {
        *slot = col(name).ok_or_else(|| {
            parse_err(
                header_line,
                format!("missing column `{name}` in header `{header}` (expected `{HEADER}`)"),
            )
        })?;
    }
    let opt = [
        "amplitude",
        "sigma",
        "diameter",
        "edge_sigma",
        "flux",
        "crlb_x",
        "crlb_y",
    ]
    .map(col);
    let (profile_col, saturated_col) = (col("profile"), col("saturated"));
    let mut rows = Vec::new();
    for (line_no, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() < names.len() {
            return Err(parse_err(
                line_no,
                format!("{} fields, the header has {}", fields.len(), names.len()),
            ));
        }
        let float = |c: usize| -> Result<f64, Error> {
            fields[c].parse::<f64>().map_err(|e| {
                parse_err(
                    line_no,
                    format!(
                        "column `{}`: `{}` is not a number ({e})",
                        names[c], fields[c]
                    ),
                )
            })
        };
        let opt_float = |c: Option<usize>| c.map_or(Ok(f64::NAN), float);
        let frame = fields[req[0]].parse::<usize>().map_err(|e| {
            parse_err(
                line_no,
                format!("column `frame`: `{}` ({e})", fields[req[0]]),
            )
        })?;
        let id = fields[req[1]]
            .parse::<u32>()
            .map_err(|e| parse_err(line_no, format!("column `id`: `{}` ({e})", fields[req[1]])))?;
        let profile = match profile_col {
            None => "unknown",
            Some(c) => PROFILE_NAMES
                .iter()
                .copied()
                .find(|p| *p == fields[c])
                .ok_or_else(|| {
                    parse_err(
                        line_no,
                        format!(
                            "unknown profile `{}`; expected one of {}",
                            fields[c],
                            PROFILE_NAMES.join(", ")
                        ),
                    )
                })?,
        };
        let saturated = match saturated_col.map(|c| fields[c]) {
            None | Some("false") | Some("0") => false,
            Some("true") | Some("1") => true,
            Some(other) => {
                return Err(parse_err(
                    line_no,
                    format!("column `saturated`: `{other}` is not true/false"),
                ));
            }
        };
        rows.push(TruthRow {
            frame,
            id,
            x: float(req[2])?,
            y: float(req[3])?,
            amplitude: opt_float(opt[0])?,
            profile,
            sigma: opt_float(opt[1])?,
            diameter: opt_float(opt[2])?,
            edge_sigma: opt_float(opt[3])?,
            flux: opt_float(opt[4])?,
            saturated,
            crlb_x: opt_float(opt[5])?,
            crlb_y: opt_float(opt[6])?,
        });
    }
    Ok(rows)
}

/// Writes a truth table to a file.
#[cfg(feature = "io")]
pub fn write_csv_file(path: impl AsRef<std::path::Path>, rows: &[TruthRow]) -> Result<(), Error> {
    let path = path.as_ref();
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    write_csv(rows, &mut w).map_err(io)?;
    std::io::Write::flush(&mut w).map_err(io)
}

/// Reads a truth table from a file.
#[cfg(feature = "io")]
pub fn read_csv_file(path: impl AsRef<std::path::Path>) -> Result<Vec<TruthRow>, Error> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_csv(&text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> Vec<TruthRow> {
        vec![
            TruthRow {
                frame: 0,
                id: 0,
                x: 1.0 / 3.0,
                y: -2.5e-7,
                amplitude: 510.0,
                profile: "disc",
                sigma: f64::NAN,
                diameter: 12.25,
                edge_sigma: 0.6,
                flux: 0.1 + 0.2,
                saturated: true,
                crlb_x: 0.00123,
                crlb_y: f64::INFINITY,
            },
            TruthRow {
                frame: 17,
                id: 11,
                x: 2431.999,
                y: 0.0,
                amplitude: 90.0,
                profile: "gaussian",
                sigma: 2.0,
                diameter: f64::NAN,
                edge_sigma: f64::NAN,
                flux: 2261.946710584651,
                saturated: false,
                crlb_x: 0.07,
                crlb_y: 0.071,
            },
        ]
    }

    fn same(a: &TruthRow, b: &TruthRow) -> bool {
        let f = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
        a.frame == b.frame
            && a.id == b.id
            && f(a.x, b.x)
            && f(a.y, b.y)
            && f(a.amplitude, b.amplitude)
            && a.profile == b.profile
            && f(a.sigma, b.sigma)
            && f(a.diameter, b.diameter)
            && f(a.edge_sigma, b.edge_sigma)
            && f(a.flux, b.flux)
            && a.saturated == b.saturated
            && f(a.crlb_x, b.crlb_x)
            && f(a.crlb_y, b.crlb_y)
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let r = rows();
        let text = to_csv_string(&r);
        let mut buf = Vec::new();
        write_csv(&r, &mut buf).unwrap();
        assert_eq!(String::from_utf8(buf).unwrap(), text);
        let back = read_csv(&text).unwrap();
        assert_eq!(back.len(), 2);
        for (a, b) in r.iter().zip(&back) {
            assert!(same(a, b), "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn columns_by_name_extra_ignored_optional_missing() {
        let text = "# comment\n\nid,frame,y,x,extra,profile\n3,7,1.5,2.5,hello,disc\n";
        let r = read_csv(text).unwrap();
        assert_eq!((r[0].frame, r[0].id, r[0].x, r[0].y), (7, 3, 2.5, 1.5));
        assert_eq!(r[0].profile, "disc");
        assert!(r[0].crlb_x.is_nan() && r[0].amplitude.is_nan());
        assert!(!r[0].saturated);
        let r = read_csv("frame,id,x,y,saturated\n0,0,1,1,1\n").unwrap();
        assert!(r[0].saturated);
        assert_eq!(r[0].profile, "unknown");
    }

    #[test]
    fn errors_carry_line_numbers() {
        let err = |t: &str| match read_csv(t) {
            Err(Error::Parse { line, message, .. }) => (line, message),
            other => panic!("expected a parse error, got {other:?}"),
        };
        assert_eq!(err("").0, 0);
        let (line, msg) = err("frame,id,y\n0,0,1\n");
        assert_eq!(line, 1);
        assert!(msg.contains("`x`"), "{msg}");
        let (line, msg) = err("frame,id,x,y\n0,0,1,1\n1,0,abc,1\n");
        assert_eq!(line, 3);
        assert!(msg.contains("abc"), "{msg}");
        assert_eq!(err("frame,id,x,y\n0,0,1\n").0, 2);
        assert_eq!(err("frame,id,x,y,profile\n0,0,1,1,blob\n").0, 2);
        assert_eq!(err("frame,id,x,y,saturated\n0,0,1,1,maybe\n").0, 2);
        assert_eq!(err("frame,id,x,y\n-1,0,1,1\n").0, 2);
    }

    #[test]
    fn spec_rebuilds_gaussians_and_discs() {
        let r = rows();
        let d = r[0].spec().unwrap();
        assert_eq!(
            d.profile,
            Profile::Disc {
                diameter: 12.25,
                edge_sigma: 0.6
            }
        );
        let g = r[1].spec().unwrap();
        assert_eq!(g.profile, Profile::Gaussian { sigma: 2.0 });
    }

    #[cfg(feature = "io")]
    #[test]
    fn file_round_trip() {
        let dir = std::env::temp_dir().join(format!("spot-truth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("truth.csv");
        write_csv_file(&path, &rows()).unwrap();
        let back = read_csv_file(&path).unwrap();
        assert_eq!(back.len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(matches!(
            read_csv_file(dir.join("missing.csv")),
            Err(Error::Io { .. })
        ));
    }
}
