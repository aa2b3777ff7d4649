//! Plain-text tables for the command line and for test output.
//!
//! ```
//! use spot_core::eval::report::Table;
//! let mut t = Table::new(["method", "rmse"]);
//! t.row(["gauss", "0.085"]);
//! t.row(["centroid", "0.2"]);
//! let text = t.to_string();
//! assert!(text.lines().any(|l| l == "centroid    0.2"));
//! ```

use crate::eval::metrics::{ErrorStats, Evaluation};

/// A table of strings printed with aligned columns (numbers right-aligned).
#[derive(Clone, Debug, Default)]
pub struct Table {
    title: Option<String>,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with the given column names.
    pub fn new<S: Into<String>>(header: impl IntoIterator<Item = S>) -> Self {
        Table {
            title: None,
            header: header.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
        }
    }

    /// Sets a title printed above the table.
    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }

    /// Appends a row (missing cells print empty, extra cells are kept).
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) -> &mut Self {
        self.rows.push(cells.into_iter().map(Into::into).collect());
        self
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the table has no data rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The standard accuracy table: one row per labelled [`ErrorStats`].
    pub fn accuracy_header(label: &str) -> Table {
        Table::new([
            label,
            "n",
            "bias_x",
            "bias_y",
            "std_x",
            "std_y",
            "rmse_x",
            "rmse_y",
            "crlb_x",
            "crlb_y",
            "rmse/crlb_x",
            "rmse/crlb_y",
            "eq32",
        ])
    }

    /// Appends a row of the standard accuracy table.
    pub fn accuracy_row(&mut self, label: &str, s: &ErrorStats) -> &mut Self {
        self.row([
            label.to_string(),
            s.n.to_string(),
            fmt_px(s.x.bias),
            fmt_px(s.y.bias),
            fmt_px(s.x.std),
            fmt_px(s.y.std),
            fmt_px(s.x.rmse),
            fmt_px(s.y.rmse),
            fmt_px(s.crlb_x),
            fmt_px(s.crlb_y),
            fmt_ratio(s.ratio_x()),
            fmt_ratio(s.ratio_y()),
            fmt_px(s.paper1_eq32),
        ])
    }

    /// The detection table header: recall and precision beside the accuracy columns.
    pub fn evaluation_header(label: &str) -> Table {
        Table::new([
            label,
            "truth",
            "found",
            "recall",
            "precision",
            "bias_x",
            "bias_y",
            "std_x",
            "std_y",
            "rmse_x",
            "rmse_y",
            "rmse/crlb_x",
            "rmse/crlb_y",
            "eq32",
            "eq34",
        ])
    }

    /// Appends a row of the detection table.
    pub fn evaluation_row(&mut self, label: &str, e: &Evaluation) -> &mut Self {
        let s = &e.errors;
        self.row([
            label.to_string(),
            e.n_truth.to_string(),
            e.n_found.to_string(),
            format!("{:.2}%", 100.0 * e.recall),
            format!("{:.2}%", 100.0 * e.precision),
            fmt_px(s.x.bias),
            fmt_px(s.y.bias),
            fmt_px(s.x.std),
            fmt_px(s.y.std),
            fmt_px(s.x.rmse),
            fmt_px(s.y.rmse),
            fmt_ratio(s.ratio_x()),
            fmt_ratio(s.ratio_y()),
            fmt_px(s.paper1_eq32),
            fmt_px(e.repeatability_eq34),
        ])
    }
}

/// Formats a length in pixels with four decimals (`-` for NaN).
pub fn fmt_px(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "-".into()
    }
}

/// Formats a ratio with two decimals (`-` for NaN).
pub fn fmt_ratio(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "-".into()
    }
}

fn is_numeric(s: &str) -> bool {
    let t = s.trim_end_matches('%');
    !t.is_empty() && (t.parse::<f64>().is_ok() || t == "-")
}

impl std::fmt::Display for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ncol = self
            .rows
            .iter()
            .map(Vec::len)
            .chain(std::iter::once(self.header.len()))
            .max()
            .unwrap_or(0);
        let cell =
            |r: &Vec<String>, i: usize| r.get(i).map(String::as_str).unwrap_or("").to_string();
        let mut width = vec![0usize; ncol];
        for r in std::iter::once(&self.header).chain(&self.rows) {
            for (i, w) in width.iter_mut().enumerate() {
                *w = (*w).max(cell(r, i).chars().count());
            }
        }
        if let Some(t) = &self.title {
            writeln!(f, "{t}")?;
        }
        let line =
            |f: &mut std::fmt::Formatter<'_>, r: &Vec<String>, header: bool| -> std::fmt::Result {
                let mut out = String::new();
                for (i, w) in width.iter().enumerate() {
                    let c = cell(r, i);
                    let pad = w - c.chars().count();
                    if i > 0 {
                        out.push_str("  ");
                    }
                    if !header && i > 0 && is_numeric(&c) {
                        out.push_str(&" ".repeat(pad));
                        out.push_str(&c);
                    } else {
                        out.push_str(&c);
                        out.push_str(&" ".repeat(pad));
                    }
                }
                writeln!(f, "{}", out.trim_end())
            };
        line(f, &self.header, true)?;
        let total: usize = width.iter().sum::<usize>() + 2 * ncol.saturating_sub(1);
        writeln!(f, "{}", "-".repeat(total))?;
        for r in &self.rows {
            line(f, r, false)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_align_and_numbers_right_align() {
        let mut t = Table::new(["a", "value"]).with_title("T");
        t.row(["x", "1.5"]).row(["long-label", "-"]);
        let s = t.to_string();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "T");
        assert_eq!(lines[1], "a           value");
        assert_eq!(lines[3], "x             1.5");
        assert_eq!(lines[4], "long-label      -");
    }
}
