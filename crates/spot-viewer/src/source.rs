//! Where frames come from: the core's simulator, files on disk (native), or the
//! bytes of files dropped on the window (native and web).
//!
//! Frames are produced lazily, one index at a time: a 2432×2048 sequence of
//! hundreds of frames never sits in memory. Ground truth comes with simulated
//! frames, and with a folder written by `spot simulate` (its `truth.csv`, rows
//! matched by frame index in file-name order).

use std::sync::Arc;

use spot_core::Frame;
use spot_core::sim::scenarios::{Scenario, ScenarioParams};
use spot_core::sim::truth::{self, TruthRow};

/// One input file: a path to read on demand (native) or bytes already read
/// (drag and drop, the browser's file picker).
#[derive(Clone, Debug)]
pub struct FileEntry {
    /// File name shown in the UI and written to the CSV export.
    pub name: String,
    /// Where to read it (native).
    pub path: Option<std::path::PathBuf>,
    /// Its bytes (web, or dropped files whose bytes arrived with the drop).
    pub bytes: Option<Arc<[u8]>>,
}

/// A sequence of frames.
#[derive(Clone, Debug, Default)]
pub enum Source {
    /// Nothing opened yet.
    #[default]
    Empty,
    /// A simulator scenario (frames and truth generated on demand).
    Scenario(Box<Scenario>),
    /// Image files in order, with optional ground truth for them.
    Files {
        /// The files.
        files: Vec<FileEntry>,
        /// Truth rows of every frame (`TruthRow::frame` = index into `files`).
        truth: Vec<TruthRow>,
    },
}

/// A frame ready for display and detection.
#[derive(Clone, Debug)]
pub struct LoadedFrame {
    /// Index in the sequence.
    pub index: usize,
    /// Display name (file name, or `scenario #i`).
    pub name: String,
    /// The pixels.
    pub frame: Arc<Frame>,
    /// Ground truth of this frame, empty when unknown.
    pub truth: Vec<TruthRow>,
    /// Whether the source knows the truth at all (an empty `truth` then means "no spot").
    pub has_truth: bool,
}

impl Source {
    /// The scenario `name` with `params`.
    pub fn scenario(name: &str, params: ScenarioParams) -> Result<Source, String> {
        Scenario::by_name(name, params)
            .map(|s| Source::Scenario(Box::new(s)))
            .map_err(|e| e.to_string())
    }

    /// Files, with truth taken from any `truth.csv` among them (dropped or picked
    /// together with the frames) or beside the first file on disk.
    pub fn files(mut entries: Vec<FileEntry>) -> Source {
        let mut truth = Vec::new();
        if let Some(pos) = entries
            .iter()
            .position(|e| e.name.eq_ignore_ascii_case("truth.csv"))
        {
            let entry = entries.remove(pos);
            if let Some(text) = entry_text(&entry) {
                truth = truth::read_csv(&text).unwrap_or_default();
            }
        }
        entries.retain(|e| is_image_name(&e.name));
        entries.sort_by(|a, b| a.name.cmp(&b.name));
        if truth.is_empty() {
            truth = truth_beside(&entries);
        }
        Source::Files {
            files: entries,
            truth,
        }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        match self {
            Source::Empty => 0,
            Source::Scenario(s) => s.len(),
            Source::Files { files, .. } => files.len(),
        }
    }

    /// Whether there is no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A short description for the title bar.
    pub fn describe(&self) -> String {
        match self {
            Source::Empty => "no frames".to_string(),
            Source::Scenario(s) => format!("simulated `{}` ({} frames)", s.name(), s.len()),
            Source::Files { files, truth } => {
                let t = if truth.is_empty() { "" } else { ", with truth" };
                format!("{} file(s){t}", files.len())
            }
        }
    }

    /// Produces frame `index` (decoding or simulating it).
    pub fn load(&self, index: usize) -> Result<LoadedFrame, String> {
        match self {
            Source::Empty => Err("no frames opened".to_string()),
            Source::Scenario(s) => {
                // The simulator would produce any index; the sequence has `len()` frames.
                if index >= s.len() {
                    return Err(format!(
                        "frame {index} is past the end ({} frames)",
                        s.len()
                    ));
                }
                let (frame, truth) = s.frame(index).map_err(|e| e.to_string())?;
                Ok(LoadedFrame {
                    index,
                    name: format!("{} #{index}", s.name()),
                    frame: Arc::new(frame),
                    truth,
                    has_truth: true,
                })
            }
            Source::Files { files, truth } => {
                let entry = files.get(index).ok_or_else(|| {
                    format!("frame {index} is past the end ({} files)", files.len())
                })?;
                let frame = decode_entry(entry)?;
                Ok(LoadedFrame {
                    index,
                    name: entry.name.clone(),
                    frame: Arc::new(frame),
                    truth: truth.iter().filter(|t| t.frame == index).cloned().collect(),
                    has_truth: !truth.is_empty(),
                })
            }
        }
    }
}

/// Whether a file name has an extension the core's `io` reads.
pub fn is_image_name(name: &str) -> bool {
    spot_core::io::is_image_path(std::path::Path::new(name))
}

fn entry_text(entry: &FileEntry) -> Option<String> {
    if let Some(b) = &entry.bytes {
        return String::from_utf8(b.to_vec()).ok();
    }
    #[cfg(not(target_arch = "wasm32"))]
    if let Some(p) = &entry.path {
        return std::fs::read_to_string(p).ok();
    }
    None
}

fn decode_entry(entry: &FileEntry) -> Result<Frame, String> {
    if let Some(bytes) = &entry.bytes {
        return spot_core::io::decode_frame(bytes).map_err(|e| format!("{}: {e}", entry.name));
    }
    match &entry.path {
        Some(p) => spot_core::io::load_frame(p).map_err(|e| e.to_string()),
        None => Err(format!("{}: no data", entry.name)),
    }
}

/// `truth.csv` in the folder of the first file on disk (what `spot simulate` writes).
fn truth_beside(entries: &[FileEntry]) -> Vec<TruthRow> {
    #[cfg(not(target_arch = "wasm32"))]
    {
        let dir = entries
            .iter()
            .find_map(|e| e.path.as_ref()?.parent().map(|p| p.to_path_buf()));
        if let Some(dir) = dir {
            let path = dir.join("truth.csv");
            if path.is_file() {
                return truth::read_csv_file(&path).unwrap_or_default();
            }
        }
    }
    let _ = entries;
    Vec::new()
}

/// The image files of a folder, sorted by name (native).
#[cfg(not(target_arch = "wasm32"))]
pub fn folder_entries(dir: &std::path::Path) -> Result<Vec<FileEntry>, String> {
    let read = std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    let mut out: Vec<FileEntry> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && spot_core::io::is_image_path(p))
        .map(path_entry)
        .collect();
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// A file entry for a path on disk (native).
#[cfg(not(target_arch = "wasm32"))]
pub fn path_entry(path: std::path::PathBuf) -> FileEntry {
    FileEntry {
        name: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        path: Some(path),
        bytes: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_frames_carry_truth() {
        let s = Source::scenario(
            "paper1-discs",
            ScenarioParams {
                frames: Some(3),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(s.len(), 3);
        let f = s.load(2).unwrap();
        assert_eq!(f.index, 2);
        assert_eq!(f.truth.len(), 9);
        assert!(f.has_truth);
        assert!(s.load(3).is_err());
    }

    #[test]
    fn dropped_bytes_decode_and_truth_csv_is_picked_up() {
        let sc = Scenario::by_name(
            "paper2-small",
            ScenarioParams {
                frames: Some(2),
                ..Default::default()
            },
        )
        .unwrap();
        let mut entries = Vec::new();
        let mut rows = Vec::new();
        let dir = std::env::temp_dir().join(format!("spot-viewer-src-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for i in 0..2 {
            let (frame, truth) = sc.frame(i).unwrap();
            let path = dir.join(format!("f{i}.png"));
            spot_core::io::save_frame(&frame, &path).unwrap();
            let bytes: Arc<[u8]> = std::fs::read(&path).unwrap().into();
            entries.push(FileEntry {
                name: format!("f{i}.png"),
                path: None,
                bytes: Some(bytes),
            });
            rows.extend(truth);
        }
        std::fs::remove_dir_all(&dir).ok();
        let csv: Arc<[u8]> = truth::to_csv_string(&rows).into_bytes().into();
        entries.push(FileEntry {
            name: "truth.csv".into(),
            path: None,
            bytes: Some(csv),
        });
        entries.push(FileEntry {
            name: "notes.txt".into(),
            path: None,
            bytes: Some(Arc::from(&b"x"[..])),
        });
        let s = Source::files(entries);
        assert_eq!(s.len(), 2);
        let f = s.load(1).unwrap();
        assert_eq!(f.truth.len(), 12);
        assert!(f.truth.iter().all(|t| t.frame == 1));
        assert_eq!(*f.frame, sc.frame(1).unwrap().0);
    }

    #[test]
    fn undecodable_bytes_are_an_error_not_a_panic() {
        let s = Source::files(vec![FileEntry {
            name: "bad.png".into(),
            path: None,
            bytes: Some(Arc::from(&b"not a png"[..])),
        }]);
        let e = s.load(0).unwrap_err();
        assert!(e.contains("bad.png"), "{e}");
    }
}
