//! Streaming result writers: rows go to disk as each frame finishes, in frame
//! order, and are flushed, so a run that stops loses nothing already computed.

use std::io::{self, Write};
use std::path::Path;

use spot_core::Detections;
use spot_core::spot::csv;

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
            Format::Csv => {
                let mut header = String::new();
                csv::write_header(&mut header).expect("writing to a String");
                sink.out.write_all(header.as_bytes())?;
            }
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
                // One buffer per frame, one write: rows are formatted once, in memory.
                let mut rows = String::new();
                for s in &d.spots {
                    csv::write_row(&mut rows, index, file, s).expect("writing to a String");
                }
                self.out.write_all(rows.as_bytes())?;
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
        let mut f = String::new();
        csv::write_field(&mut f, "a,\"b\".png").unwrap();
        assert_eq!(f, "\"a,\"\"b\"\".png\"");
        assert_eq!(
            split_csv_line(&format!("1,{f},x")),
            ["1", "a,\"b\".png", "x"]
        );
    }
}
