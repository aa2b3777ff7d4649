//! Streaming result writers: rows go to disk as each frame finishes, in frame
//! order, and are flushed, so a run that stops loses nothing already computed.

use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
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

/// Writes frames' detections in order, one whole record per frame.
///
/// Each frame's rows (CSV) or object (JSON) are formatted in memory and handed
/// to the OS in one `write_all`, unbuffered, so a record is never split across
/// two flushes. If a write fails part-way (a full disk, a file-size limit) and
/// the output is a regular file, the file is cut back to the end of the last
/// whole record: what is on disk is always whole rows (for `.json`, a prefix
/// of the array that ends on a whole frame object).
pub struct Sink {
    out: Box<dyn Write + Send>,
    /// The same open file as `out` when it is a regular file we write from its
    /// start: used to cut a partly written record back off.
    file: Option<File>,
    /// Bytes of whole records written (header and JSON opening included).
    committed: u64,
    format: Format,
    frames_written: usize,
}

impl std::fmt::Debug for Sink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sink")
            .field("format", &self.format)
            .field("committed", &self.committed)
            .field("frames_written", &self.frames_written)
            .finish_non_exhaustive()
    }
}

impl Sink {
    /// A sink writing `format` into a newly created (empty) file.
    pub fn to_file(file: File, format: Format) -> io::Result<Sink> {
        let clone = file.try_clone()?;
        Sink::new(Box::new(file), Some(clone), format)
    }

    /// A sink writing `format` to standard output. On Unix the output is the
    /// raw descriptor (no line buffering: one write per record); when it is a
    /// regular file written from its start (`> file`), a torn record is cut
    /// back as for [`Sink::to_file`].
    pub fn to_stdout(format: Format) -> io::Result<Sink> {
        #[cfg(unix)]
        {
            use std::os::fd::AsFd;
            let fd = io::stdout().as_fd().try_clone_to_owned()?;
            let mut file = File::from(fd);
            let from_start = file.metadata().is_ok_and(|m| m.is_file() && m.len() == 0)
                && file.stream_position().is_ok_and(|p| p == 0);
            let clone = if from_start {
                Some(file.try_clone()?)
            } else {
                None
            };
            Sink::new(Box::new(file), clone, format)
        }
        #[cfg(not(unix))]
        Sink::new(Box::new(io::stdout()), None, format)
    }

    /// A sink writing `format` to any writer (no cutting back of torn records).
    #[cfg(test)]
    pub fn to_writer(out: Box<dyn Write + Send>, format: Format) -> io::Result<Sink> {
        Sink::new(out, None, format)
    }

    /// A sink writing `format` to `out`; writes the CSV header / JSON opening now.
    fn new(out: Box<dyn Write + Send>, file: Option<File>, format: Format) -> io::Result<Sink> {
        let mut sink = Sink {
            out,
            file,
            committed: 0,
            format,
            frames_written: 0,
        };
        let mut opening = String::new();
        match format {
            Format::Csv => csv::write_header(&mut opening).expect("writing to a String"),
            Format::Json => opening.push_str("[\n"),
            Format::JsonLines => {}
        }
        sink.write_record(opening.as_bytes())?;
        Ok(sink)
    }

    /// Writes one frame's results (one record, one write) and flushes them.
    pub fn frame(&mut self, index: usize, file: &str, d: &Detections) -> io::Result<()> {
        let mut record = String::new();
        match self.format {
            Format::Csv => {
                for s in &d.spots {
                    csv::write_row(&mut record, index, file, s).expect("writing to a String");
                }
            }
            Format::Json | Format::JsonLines => {
                let object = FrameRecord {
                    frame: index,
                    file,
                    detections: d,
                };
                let text = serde_json::to_string(&object).map_err(io::Error::other)?;
                if self.format == Format::Json {
                    record.push_str(if self.frames_written == 0 { "" } else { ",\n" });
                    record.push_str(&text);
                } else {
                    record.push_str(&text);
                    record.push('\n');
                }
            }
        }
        self.write_record(record.as_bytes())?;
        self.frames_written += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames_written(&self) -> usize {
        self.frames_written
    }

    /// Closes the JSON array (if any) and flushes.
    pub fn finish(mut self) -> io::Result<()> {
        if self.format == Format::Json {
            self.write_record(b"\n]\n")?;
        }
        Ok(())
    }

    /// After a write error: tries to close the JSON array all the same (a full
    /// disk may have room for three bytes after a failed record), else leaves
    /// the whole records written so far. Errors are ignored: the first one is
    /// what gets reported.
    pub fn finish_after_error(self) {
        let _ = self.finish();
    }

    /// Writes `bytes` whole, or cuts a regular file back to where it was.
    fn write_record(&mut self, bytes: &[u8]) -> io::Result<()> {
        let written = self.out.write_all(bytes).and_then(|()| self.out.flush());
        match written {
            Ok(()) => {
                self.committed += bytes.len() as u64;
                Ok(())
            }
            Err(e) => {
                if let Some(f) = &mut self.file {
                    // Best effort: if even this fails the error reported is
                    // still the write's.
                    let _ = f
                        .set_len(self.committed)
                        .and_then(|()| f.seek(SeekFrom::Start(self.committed)));
                }
                Err(e)
            }
        }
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
