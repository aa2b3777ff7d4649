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

/// Expands the arguments into frame paths in **natural order** (digit runs
/// compare as numbers, so `f2.png` < `f10.png`), without duplicates.
///
/// * an existing file is taken as is (whatever its extension: the decoder
///   decides, and reports a clear error per frame if it cannot read it);
/// * a directory contributes the image files directly inside it (by extension:
///   png, tif, tiff, pgm, pnm, bmp);
/// * anything else is treated as a glob pattern (`frames/*.png`).
///
/// An argument that matches nothing is an error (a typo should not silently
/// shrink a batch).
pub fn expand(args: &[String]) -> Result<Vec<PathBuf>, InputError> {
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
    out.dedup();
    Ok(out)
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

    #[test]
    fn natural_order() {
        let mut v = vec!["f10.png", "f2.png", "f1.png", "g.png", "f02.png"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["f1.png", "f2.png", "f02.png", "f10.png", "g.png"]);
    }
}
