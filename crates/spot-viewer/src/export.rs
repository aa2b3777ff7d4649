//! CSV export of spots in the column layout `spot detect -o results.csv` writes,
//! so `spot eval --results` reads the viewer's export unchanged.

use spot_core::Spot;
use spot_core::spot::csv;

/// The header line (with newline).
pub fn header() -> String {
    let mut s = String::new();
    csv::write_header(&mut s).expect("writing to a String");
    s
}

/// Appends one row per spot of frame `frame` (file name `file`).
pub fn push_rows(out: &mut String, frame: usize, file: &str, spots: &[Spot]) {
    for s in spots {
        csv::write_row(out, frame, file, s).expect("writing to a String");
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
        assert_eq!(lines[0].split(',').count(), 18);
        assert!(
            lines[1].starts_with(
                "3,\"a,b.png\",0,12.345678901234567,0.1,,,,,0.01,,saturated|border,gauss,gaussian,"
            ),
            "{}",
            lines[1]
        );
    }
}
