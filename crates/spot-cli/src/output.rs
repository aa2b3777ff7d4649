//! Streaming result writers: rows go to disk as each frame finishes, in frame
//! order, and are flushed, so a run that stops loses nothing already computed.

use std::io::{self, Write};
use std::path::Path;

use spot_core::{Detections, Spot};

/// The columns of the results CSV, in order.
pub const CSV_COLUMNS: [&str; 16] = [
    "frame",
    "file",
    "id",
    "x",
    "y",
    "radius",
    "peak",
    "flux",
    "sigma_x",
    "sigma_y",
    "flags",
    "method",
    "predicted_x",
    "predicted_y",
    "filtered_x",
    "filtered_y",
];

/// Output format, chosen from the extension of `--out`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Comma-separated values, one row per spot (`.csv`, and stdout).
    Csv,
    /// One JSON array of frame objects (`.json`); closed when the run ends.
    Json,
    /// One JSON object per frame per line (`.jsonl`, `.ndjson`).
    JsonLines,
}

impl Format {
    /// The format for an output path.
    pub fn for_path(path: &Path) -> Result<Format, String> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("csv") => Ok(Format::Csv),
            Some("json") => Ok(Format::Json),
            Some("jsonl" | "ndjson") => Ok(Format::JsonLines),
            _ => Err(format!(
                "cannot tell the output format of {}: use a .csv, .json or .jsonl file",
                path.display()
            )),
        }
    }
}

/// Writes frames' detections in order.
pub struct Sink {
    out: Box<dyn Write + Send>,
    format: Format,
    frames_written: usize,
}

impl Sink {
    /// A sink writing `format` to `out`; writes the CSV header / JSON opening now.
    pub fn new(out: Box<dyn Write + Send>, format: Format) -> io::Result<Sink> {
        let mut sink = Sink {
            out,
            format,
            frames_written: 0,
        };
        match format {
            Format::Csv => writeln!(sink.out, "{}", CSV_COLUMNS.join(","))?,
            Format::Json => writeln!(sink.out, "[")?,
            Format::JsonLines => {}
        }
        sink.out.flush()?;
        Ok(sink)
    }

    /// Writes one frame's results and flushes them to the OS.
    pub fn frame(&mut self, index: usize, file: &str, d: &Detections) -> io::Result<()> {
        match self.format {
            Format::Csv => {
                for s in &d.spots {
                    write_csv_row(&mut self.out, index, file, s)?;
                }
            }
            Format::Json | Format::JsonLines => {
                let record = FrameRecord {
                    frame: index,
                    file,
                    detections: d,
                };
                let text = serde_json::to_string(&record).map_err(io::Error::other)?;
                if self.format == Format::Json {
                    let sep = if self.frames_written == 0 { "" } else { ",\n" };
                    write!(self.out, "{sep}{text}")?;
                } else {
                    writeln!(self.out, "{text}")?;
                }
            }
        }
        self.frames_written += 1;
        self.out.flush()
    }

    /// Closes the JSON array (if any) and flushes.
    pub fn finish(mut self) -> io::Result<()> {
        if self.format == Format::Json {
            writeln!(self.out, "\n]")?;
        }
        self.out.flush()
    }
}

#[derive(serde::Serialize)]
struct FrameRecord<'a> {
    frame: usize,
    file: &'a str,
    #[serde(flatten)]
    detections: &'a Detections,
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Quotes a CSV field when it holds a comma, quote or newline.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn write_csv_row(out: &mut dyn Write, frame: usize, file: &str, s: &Spot) -> io::Result<()> {
    writeln!(
        out,
        "{frame},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        csv_field(file),
        s.id,
        num(s.x),
        num(s.y),
        num(s.radius),
        num(s.peak),
        num(s.flux),
        opt(s.sigma_x),
        opt(s.sigma_y),
        s.flags,
        s.method,
        opt(s.predicted.map(|p| p.x)),
        opt(s.predicted.map(|p| p.y)),
        opt(s.filtered.map(|p| p.x)),
        opt(s.filtered.map(|p| p.y)),
    )
}

/// Splits one CSV line into fields (RFC 4180 quoting).
pub fn split_csv_line(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    fields.push(cur);
    fields
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quoting_round_trips() {
        let f = csv_field("a,\"b\".png");
        assert_eq!(f, "\"a,\"\"b\"\".png\"");
        assert_eq!(
            split_csv_line(&format!("1,{f},x")),
            ["1", "a,\"b\".png", "x"]
        );
    }
}
