//! CSV export of spots in the column layout `spot detect -o results.csv` writes,
//! so `spot eval --results` reads the viewer's export unchanged.

use spot_core::Spot;

/// The columns, in order (the same as the CLI's).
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

/// The header line (with newline).
pub fn header() -> String {
    let mut s = CSV_COLUMNS.join(",");
    s.push('\n');
    s
}

/// Appends one row per spot of frame `frame` (file name `file`).
pub fn push_rows(out: &mut String, frame: usize, file: &str, spots: &[Spot]) {
    use std::fmt::Write;
    for s in spots {
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{frame},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            field(file),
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
        );
    }
}

/// Full precision (shortest round-trip form); non-finite values as empty fields.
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

/// RFC 4180 quoting when needed.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spot_core::{Flags, MethodKind};

    #[test]
    fn rows_keep_full_precision_and_quote_names() {
        let mut s = Spot::new(12.345678901234567, 0.1, MethodKind::Gauss);
        s.sigma_x = Some(0.01);
        s.flags = Flags::SATURATED | Flags::BORDER;
        let mut out = header();
        push_rows(&mut out, 3, "a,b.png", &[s]);
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0].split(',').count(), 16);
        assert!(
            lines[1].starts_with(
                "3,\"a,b.png\",0,12.345678901234567,0.1,,,,0.01,,saturated|border,gauss,"
            ),
            "{}",
            lines[1]
        );
    }
}
