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

/// What became of one frame: the frame-level status that every output format
/// carries (`status` in JSON, a column of the `--frames` table; in CSV the
/// spots of a re-acquired frame are also flagged `reacquired`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrameStatus {
    /// Searched as asked: the whole frame, or a tracker's predicted ROIs.
    Ok,
    /// A tracker's predictions failed (a gap, a jump, a scene change) and the
    /// whole frame was searched again in this same frame.
    Reacquired,
    /// The frame could not be read or located: reported on stderr and
    /// skipped, no spots.
    Error,
}

impl FrameStatus {
    /// The status of a located frame.
    pub fn of(d: &Detections) -> FrameStatus {
        if d.reacquired {
            FrameStatus::Reacquired
        } else {
            FrameStatus::Ok
        }
    }

    /// The name written to the outputs.
    pub fn as_str(self) -> &'static str {
        match self {
            FrameStatus::Ok => "ok",
            FrameStatus::Reacquired => "reacquired",
            FrameStatus::Error => "error",
        }
    }
}

/// Whole records to one output.
///
/// Each record is handed to the OS in one `write_all`, unbuffered, so it is
/// never split across two flushes. If a write fails part-way (a full disk, a
/// file-size limit) and the output is a regular file, the file is cut back to
/// the end of the last whole record: what is on disk is always whole records.
struct Records {
    out: Box<dyn Write + Send>,
    /// The same open file as `out` when it is a regular file we write from its
    /// start: used to cut a partly written record back off.
    file: Option<File>,
    /// Bytes of whole records written (header and JSON opening included).
    committed: u64,
}

impl Records {
    /// Records into a newly created (empty) file.
    fn to_file(file: File) -> io::Result<Records> {
        let clone = file.try_clone()?;
        Ok(Records {
            out: Box::new(file),
            file: Some(clone),
            committed: 0,
        })
    }

    /// Records to standard output. On Unix the output is the raw descriptor
    /// (no line buffering: one write per record); when it is a regular file
    /// written from its start (`> file`), a torn record is cut back as for a
    /// file.
    fn to_stdout() -> io::Result<Records> {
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
            Ok(Records {
                out: Box::new(file),
                file: clone,
                committed: 0,
            })
        }
        #[cfg(not(unix))]
        Ok(Records {
            out: Box::new(io::stdout()),
            file: None,
            committed: 0,
        })
    }

    /// Writes `bytes` whole, or cuts a regular file back to where it was.
    fn write(&mut self, bytes: &[u8]) -> io::Result<()> {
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

/// Writes frames' detections in order, one whole record per frame (see
/// [`Records`]): for `.json`, what is on disk is a prefix of the array that
/// ends on a whole frame object until [`Sink::finish`] closes it.
pub struct Sink {
    records: Records,
    format: Format,
    frames_written: usize,
    /// The `--frames` table, written frame by frame beside the results.
    table: Option<FrameTable>,
}

impl std::fmt::Debug for Sink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sink")
            .field("format", &self.format)
            .field("committed", &self.records.committed)
            .field("frames_written", &self.frames_written)
            .finish_non_exhaustive()
    }
}

impl Sink {
    /// A sink writing `format` into a newly created (empty) file.
    pub fn to_file(file: File, format: Format) -> io::Result<Sink> {
        Sink::new(Records::to_file(file)?, format)
    }

    /// A sink writing `format` to standard output.
    pub fn to_stdout(format: Format) -> io::Result<Sink> {
        Sink::new(Records::to_stdout()?, format)
    }

    /// A sink writing `format` to any writer (no cutting back of torn records).
    #[cfg(test)]
    pub fn to_writer(out: Box<dyn Write + Send>, format: Format) -> io::Result<Sink> {
        let records = Records {
            out,
            file: None,
            committed: 0,
        };
        Sink::new(records, format)
    }

    /// A sink writing `format` to `records`; writes the CSV header / JSON opening now.
    fn new(records: Records, format: Format) -> io::Result<Sink> {
        let mut sink = Sink {
            records,
            format,
            frames_written: 0,
            table: None,
        };
        let mut opening = String::new();
        match format {
            Format::Csv => csv::write_header(&mut opening).expect("writing to a String"),
            Format::Json => opening.push_str("[\n"),
            Format::JsonLines => {}
        }
        sink.records.write(opening.as_bytes())?;
        Ok(sink)
    }

    /// Also writes the one-row-per-frame table `table`.
    pub fn with_table(mut self, table: FrameTable) -> Sink {
        self.table = Some(table);
        self
    }

    /// Writes one frame's results (one record, one write) and flushes them.
    pub fn frame(&mut self, index: usize, file: &str, d: &Detections) -> io::Result<()> {
        let status = FrameStatus::of(d);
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
                    status,
                    detections: d,
                };
                self.json_record(&mut record, &object)?;
            }
        }
        self.records.write(record.as_bytes())?;
        self.frames_written += 1;
        if let Some(t) = &mut self.table {
            t.row(index, file, status, Some(d), None)?;
        }
        Ok(())
    }

    /// Records frame `index` as failed with `message`: a frame object with
    /// `status: "error"`, the message and no spots in JSON; nothing in the
    /// results CSV (its rows are spots); a row in the `--frames` table.
    pub fn failed(&mut self, index: usize, file: &str, message: &str) -> io::Result<()> {
        if self.format != Format::Csv {
            let object = FailedRecord {
                frame: index,
                file,
                status: FrameStatus::Error,
                error: message,
                spots: [],
            };
            let mut record = String::new();
            self.json_record(&mut record, &object)?;
            self.records.write(record.as_bytes())?;
            self.frames_written += 1;
        }
        if let Some(t) = &mut self.table {
            t.row(index, file, FrameStatus::Error, None, Some(message))?;
        }
        Ok(())
    }

    /// Formats `object` as the next JSON / JSON-lines record into `record`.
    fn json_record(&self, record: &mut String, object: &impl serde::Serialize) -> io::Result<()> {
        let text = serde_json::to_string(object).map_err(io::Error::other)?;
        if self.format == Format::Json {
            record.push_str(if self.frames_written == 0 { "" } else { ",\n" });
            record.push_str(&text);
        } else {
            record.push_str(&text);
            record.push('\n');
        }
        Ok(())
    }

    /// Frame records written so far (failed frames included in JSON).
    pub fn frames_written(&self) -> usize {
        self.frames_written
    }

    /// Closes the JSON array (if any) and flushes.
    pub fn finish(mut self) -> io::Result<()> {
        if self.format == Format::Json {
            self.records.write(b"\n]\n")?;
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
}

/// A located frame's JSON object.
#[derive(serde::Serialize)]
struct FrameRecord<'a> {
    frame: usize,
    file: &'a str,
    status: FrameStatus,
    #[serde(flatten)]
    detections: &'a Detections,
}

/// A failed frame's JSON object: why, and (so that readers of `spots` need no
/// special case) an empty spot list.
#[derive(serde::Serialize)]
struct FailedRecord<'a> {
    frame: usize,
    file: &'a str,
    status: FrameStatus,
    error: &'a str,
    spots: [(); 0],
}

/// The `--frames` table: one CSV row per frame, failed frames included, so
/// that a results CSV (one row per spot) can be read with every frame's
/// status, including frames with no spot.
pub struct FrameTable {
    records: Records,
}

impl FrameTable {
    /// The columns, in order.
    pub const COLUMNS: [&str; 11] = [
        "frame",
        "file",
        "status",
        "spots",
        "width",
        "height",
        "background",
        "noise",
        "bit_depth",
        "saturation",
        "error",
    ];

    /// A table written into a newly created (empty) file; writes the header.
    pub fn to_file(file: File) -> io::Result<FrameTable> {
        FrameTable::new(Records::to_file(file)?)
    }

    /// A table written to `records`; writes the header.
    fn new(records: Records) -> io::Result<FrameTable> {
        let mut table = FrameTable { records };
        let header = format!("{}\n", FrameTable::COLUMNS.join(","));
        table.records.write(header.as_bytes())?;
        Ok(table)
    }

    /// One frame's row: `d` for a located frame, `error` for a failed one.
    fn row(
        &mut self,
        index: usize,
        file: &str,
        status: FrameStatus,
        d: Option<&Detections>,
        error: Option<&str>,
    ) -> io::Result<()> {
        let mut row = String::new();
        self.format_row(&mut row, index, file, status, d, error)
            .expect("writing to a String");
        self.records.write(row.as_bytes())
    }

    fn format_row(
        &self,
        row: &mut String,
        index: usize,
        file: &str,
        status: FrameStatus,
        d: Option<&Detections>,
        error: Option<&str>,
    ) -> std::fmt::Result {
        use std::fmt::Write as _;
        write!(row, "{index},")?;
        csv::write_field(row, file)?;
        write!(row, ",{}", status.as_str())?;
        let count = |v: Option<usize>| v.map_or(String::new(), |v| v.to_string());
        let depth = d.and_then(|d| d.depth);
        for v in [
            d.map(|d| d.spots.len()),
            d.map(|d| d.width),
            d.map(|d| d.height),
        ] {
            write!(row, ",{}", count(v))?;
        }
        for v in [d.and_then(|d| d.background), d.and_then(|d| d.noise)] {
            row.push(',');
            csv::write_num(row, v)?;
        }
        let bits = depth.map(|s| s.bits as usize);
        let saturation = depth.map(|s| s.saturation as usize);
        write!(row, ",{},{},", count(bits), count(saturation))?;
        csv::write_field(row, &error.unwrap_or("").replace(['\n', '\r'], " "))?;
        row.push('\n');
        Ok(())
    }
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

    /// A sink into a shared buffer, read back after the run.
    fn shared() -> (
        std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
        Box<dyn Write + Send>,
    ) {
        struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
        impl Write for Shared {
            fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
                self.0.lock().unwrap().extend_from_slice(buf);
                Ok(buf.len())
            }
            fn flush(&mut self) -> io::Result<()> {
                Ok(())
            }
        }
        let buf = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        (buf.clone(), Box::new(Shared(buf)))
    }

    #[test]
    fn every_frame_has_a_status_in_json_and_in_the_frame_table() {
        let (json, out) = shared();
        let (table, table_out) = shared();
        let t = FrameTable::new(Records {
            out: table_out,
            file: None,
            committed: 0,
        })
        .unwrap();
        let mut sink = Sink::to_writer(out, Format::Json).unwrap().with_table(t);
        let mut d = Detections::empty(8, 4);
        sink.frame(0, "a.png", &d).unwrap();
        d.reacquired = true;
        d.background = Some(2.5);
        sink.frame(1, "b.png", &d).unwrap();
        sink.failed(2, "c,d.png", "cannot decode\nimage").unwrap();
        sink.finish().unwrap();
        let text = String::from_utf8(json.lock().unwrap().clone()).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let statuses: Vec<&str> = (0..3).map(|i| v[i]["status"].as_str().unwrap()).collect();
        assert_eq!(statuses, ["ok", "reacquired", "error"]);
        assert_eq!(v[2]["error"], "cannot decode\nimage");
        assert_eq!(v[2]["spots"].as_array().map(Vec::len), Some(0));
        let text = String::from_utf8(table.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], FrameTable::COLUMNS.join(","));
        assert_eq!(lines[1], "0,a.png,ok,0,8,4,,,,,");
        assert_eq!(lines[2], "1,b.png,reacquired,0,8,4,2.5,,,,");
        assert_eq!(lines[3], "2,\"c,d.png\",error,,,,,,,,cannot decode image");
        assert_eq!(lines.len(), 4);
    }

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
