//! Expanding `spot detect` arguments (files, directories, globs) into a sorted
//! list of frames.

use std::path::{Path, PathBuf};

use spot_core::io::is_image_path;

/// Why an argument produced no frames.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The frames of a batch, and the arguments that named a frame already taken.
#[derive(Debug, Default)]
pub struct Expanded {
    /// Frame paths in natural order, each file once.
    pub paths: Vec<PathBuf>,
    /// `(dropped, kept)`: a path dropped because it is the same file as one
    /// kept (`./a.png` and `a.png`, a directory and a file inside it).
    pub duplicates: Vec<(PathBuf, PathBuf)>,
}

/// Expands the arguments into frame paths in **natural order** (digit runs
/// compare as numbers, so `f2.png` < `f10.png`), each file once.
///
/// * an existing regular file is taken as is (whatever its extension: the
///   decoder decides, and reports a clear error per frame if it cannot read it);
/// * a directory contributes the image files directly inside it (by extension:
///   png, tif, tiff, pgm, pnm, bmp);
/// * something that exists but is neither (`/dev/null`, a FIFO, a socket) is
///   refused: frames are read from regular files only;
/// * anything else is treated as a glob pattern (`frames/*.png`);
/// * a multi-page TIFF becomes one frame per page, `stack.tif#0`, `stack.tif#1`, ….
///
/// Two paths are the same frame when they resolve to the same file
/// (`std::fs::canonicalize`: `./a.png` and `a.png`, symbolic links); the later
/// one in natural order is dropped and listed in [`Expanded::duplicates`].
///
/// An argument that matches nothing is an error (a typo should not silently
/// shrink a batch).
pub fn expand(args: &[String]) -> Result<Expanded, InputError> {
    let mut out = Vec::new();
    for arg in args {
        let p = Path::new(arg);
        if p.is_file() {
            out.push(p.to_path_buf());
        } else if p.is_dir() {
            let entries = std::fs::read_dir(p)
                .map_err(|e| InputError(format!("cannot read directory {arg}: {e}")))?;
            let before = out.len();
            for entry in entries.flatten() {
                let path = entry.path();
                if path.is_file() && is_image_path(&path) {
                    out.push(path);
                }
            }
            if out.len() == before {
                return Err(InputError(format!(
                    "directory {arg} holds no image files (.png, .tif, .tiff, .pgm, .bmp)"
                )));
            }
        } else if let Ok(meta) = std::fs::metadata(p) {
            return Err(InputError(format!(
                "{arg} is not a regular file ({}): frames are read from image files \
                 (PNG, TIFF, BMP, PGM), directories of them, or globs",
                file_kind(&meta)
            )));
        } else {
            let paths = glob::glob(arg).map_err(|e| {
                InputError(format!(
                    "{arg} is neither a file, a directory nor a valid glob: {e}"
                ))
            })?;
            let before = out.len();
            for path in paths.flatten() {
                if path.is_file() {
                    out.push(path);
                }
            }
            if out.len() == before {
                return Err(InputError(format!(
                    "no such file, directory or matching glob: {arg}"
                )));
            }
        }
    }
    out.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    let mut expanded = drop_duplicates(out);
    expanded.paths = expanded.paths.into_iter().flat_map(pages).collect();
    Ok(expanded)
}

/// Keeps the first path of each file (by canonical path).
fn drop_duplicates(sorted: Vec<PathBuf>) -> Expanded {
    let mut kept_as = std::collections::HashMap::new();
    let mut expanded = Expanded::default();
    for path in sorted {
        // A path that cannot be resolved (removed meanwhile) stands for
        // itself; reading it will report the error.
        let key = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
        match kept_as.entry(key) {
            std::collections::hash_map::Entry::Occupied(first) => {
                let kept: &PathBuf = first.get();
                expanded.duplicates.push((path, kept.clone()));
            }
            std::collections::hash_map::Entry::Vacant(slot) => {
                slot.insert(path.clone());
                expanded.paths.push(path);
            }
        }
    }
    expanded
}

/// What kind of file system object `meta` is, in words.
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a named pipe";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    let _ = meta;
    "not a file or directory"
}

/// A multi-page TIFF as one frame per page, `file#0`, `file#1`, … (what
/// [`spot_core::io::load_frame`] reads and the `file` column shows); any other
/// file as itself. A TIFF whose page chain cannot be read stays one path, and
/// its decoding error is reported for that frame.
fn pages(path: PathBuf) -> Vec<PathBuf> {
    let tiff = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff"));
    match tiff.then(|| spot_core::io::tiff_pages(&path)) {
        Some(Ok(n)) if n > 1 => (0..n)
            .map(|k| PathBuf::from(format!("{}#{k}", path.display())))
            .collect(),
        _ => vec![path],
    }
}

/// Compares strings with digit runs compared numerically.
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return Ordering::Equal,
            (None, Some(_)) => return Ordering::Less,
            (Some(_), None) => return Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let da = a.iter().take_while(|c| c.is_ascii_digit()).count();
                let db = b.iter().take_while(|c| c.is_ascii_digit()).count();
                let (na, nb) = (&a[..da], &b[..db]);
                let ta = trim_zeros(na);
                let tb = trim_zeros(nb);
                let ord = ta
                    .len()
                    .cmp(&tb.len())
                    .then_with(|| ta.cmp(tb))
                    .then(da.cmp(&db));
                if ord != Ordering::Equal {
                    return ord;
                }
                a = &a[da..];
                b = &b[db..];
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                a = &a[1..];
                b = &b[1..];
            }
        }
    }
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let n = d.iter().take_while(|c| **c == b'0').count();
    &d[n.min(d.len().saturating_sub(1))..]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A little-endian TIFF of `pages` 2×2 8-bit grey pages, page `k` filled
    /// with `10·k` (uncompressed, one strip each), written by hand.
    fn multi_page_tiff(pages: u8) -> Vec<u8> {
        let mut b = b"II*\0".to_vec();
        b.extend(8u32.to_le_bytes());
        let entry = |b: &mut Vec<u8>, tag: u16, kind: u16, value: u32| {
            b.extend(tag.to_le_bytes());
            b.extend(kind.to_le_bytes());
            b.extend(1u32.to_le_bytes());
            b.extend(value.to_le_bytes());
        };
        let ifd_len = 2 + 9 * 12 + 4;
        for k in 0..pages {
            let start = b.len() as u32;
            let data = start + ifd_len;
            b.extend(9u16.to_le_bytes());
            entry(&mut b, 256, 4, 2); // ImageWidth
            entry(&mut b, 257, 4, 2); // ImageLength
            entry(&mut b, 258, 3, 8); // BitsPerSample
            entry(&mut b, 259, 3, 1); // Compression: none
            entry(&mut b, 262, 3, 1); // Photometric: black is zero
            entry(&mut b, 273, 4, data); // StripOffsets
            entry(&mut b, 277, 3, 1); // SamplesPerPixel
            entry(&mut b, 278, 4, 2); // RowsPerStrip
            entry(&mut b, 279, 4, 4); // StripByteCounts
            let next = if k + 1 < pages { data + 4 } else { 0 };
            b.extend(next.to_le_bytes());
            b.extend([10 * k; 4]);
        }
        b
    }

    #[test]
    fn every_page_of_a_multi_page_tiff_is_a_frame() {
        let dir = std::env::temp_dir().join(format!("spot-inputs-pages-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stack = dir.join("stack.tif");
        std::fs::write(&stack, multi_page_tiff(3)).unwrap();
        let one = dir.join("one.tif");
        std::fs::write(&one, multi_page_tiff(1)).unwrap();
        let args = [stack.display().to_string(), one.display().to_string()];
        let got = expand(&args).unwrap().paths;
        let want: Vec<PathBuf> = [
            one.clone(),
            PathBuf::from(format!("{}#0", stack.display())),
            PathBuf::from(format!("{}#1", stack.display())),
            PathBuf::from(format!("{}#2", stack.display())),
        ]
        .into();
        assert_eq!(got, want);
        for (k, p) in got[1..].iter().enumerate() {
            let f = spot_core::io::load_frame(p).unwrap();
            assert_eq!(
                f.view().get_checked(1, 1),
                Some(10 * k as u32),
                "{}",
                p.display()
            );
        }
    }

    #[test]
    fn the_same_file_under_two_names_is_kept_once() {
        let dir = std::env::temp_dir().join(format!("spot-inputs-dups-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = dir.join("a.pgm");
        std::fs::write(&a, b"P5 1 1 255 x").unwrap();
        let dotted = dir.join(".").join("a.pgm");
        let e = expand(&[
            a.to_string_lossy().into_owned(),
            dotted.to_string_lossy().into_owned(),
            dir.to_string_lossy().into_owned(),
        ])
        .unwrap();
        assert_eq!(e.paths.len(), 1, "{e:?}");
        assert_eq!(e.duplicates.len(), 2, "{e:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn natural_order() {
        let mut v = vec!["f10.png", "f2.png", "f1.png", "g.png", "f02.png"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["f1.png", "f2.png", "f02.png", "f10.png", "g.png"]);
    }
}
