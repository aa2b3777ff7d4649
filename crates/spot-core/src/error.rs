//! The one error type of the crate.

use crate::geom::Rect;

/// Everything that can go wrong in `spot-core`.
///
/// Non-exhaustive: new variants may be added without a major version bump.
/// Every variant carries the data a user needs to fix the input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An image with no pixels.
    #[error("empty image ({width}x{height}): an image needs at least one pixel")]
    EmptyImage {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
    },
    /// A pixel buffer too short for the requested shape.
    #[error(
        "pixel buffer of {len} elements is too small for a {width}x{height} image with row stride {stride}"
    )]
    BufferSize {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
        /// Requested row stride in pixels.
        stride: usize,
        /// Length of the buffer supplied.
        len: usize,
    },
    /// A rectangle that does not lie inside the image.
    #[error("rectangle {rect} is empty or does not fit inside a {width}x{height} image")]
    RectOutOfBounds {
        /// The offending rectangle.
        rect: Rect,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// A parameter outside its valid range (NaN, negative, too large ...).
    #[error("invalid parameter `{name}` = {value}: {expected}")]
    InvalidParameter {
        /// Parameter name as it appears in the `Params` struct.
        name: String,
        /// The value given, formatted.
        value: String,
        /// What would have been valid.
        expected: String,
    },
    /// A parameter key that the method does not know.
    #[error("unknown parameter `{name}` for {context}; valid parameters: {}", .valid.join(", "))]
    UnknownParameter {
        /// The key given.
        name: String,
        /// The method or stage it was given to.
        context: String,
        /// The valid keys.
        valid: Vec<String>,
    },
    /// A method name that is not one of [`crate::spot::MethodKind`].
    #[error("unknown method `{name}`; valid methods: {}", .valid.join(", "))]
    UnknownMethod {
        /// The name given.
        name: String,
        /// The valid names.
        valid: Vec<String>,
    },
    /// A simulator scenario name that does not exist.
    #[error("unknown scenario `{name}`; valid scenarios: {}", .valid.join(", "))]
    UnknownScenario {
        /// The name given.
        name: String,
        /// The valid names.
        valid: Vec<String>,
    },
    /// A pixel format the pipelines cannot take (colour with distinct channels, float ...).
    #[error("unsupported pixel format{}: {what}", path_suffix(.path))]
    UnsupportedFormat {
        /// File it came from, if any.
        path: Option<std::path::PathBuf>,
        /// What was found.
        what: String,
    },
    /// An image file that could not be decoded.
    #[error("cannot decode image{}: {message}", path_suffix(.path))]
    Decode {
        /// File it came from, if any.
        path: Option<std::path::PathBuf>,
        /// The decoder's message.
        message: String,
    },
    /// A text input (CSV table, golden vector file, config) that could not be parsed.
    #[error("cannot parse {what}, line {line}: {message}")]
    Parse {
        /// Which input.
        what: String,
        /// 1-based line number (0 when not line oriented).
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// A fixed-point signal that exceeded its declared width (strict FPGA model).
    #[error("fixed-point overflow in signal `{signal}`: value {value} does not fit {format}")]
    Overflow {
        /// Signal name as in `docs/fpga-datapath.md`.
        signal: String,
        /// The value that did not fit.
        value: i128,
        /// The declared format, e.g. `s(18,7)`.
        format: String,
    },
    /// An operating-system I/O failure.
    #[error("I/O error on {}: {source}", .path.display())]
    Io {
        /// The file involved.
        path: std::path::PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

fn path_suffix(path: &Option<std::path::PathBuf>) -> String {
    match path {
        Some(p) => format!(" in {}", p.display()),
        None => String::new(),
    }
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(name: &str, value: impl std::fmt::Display, expected: &str) -> Error {
        Error::InvalidParameter {
            name: name.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }
}

/// Helpers that `Params::validate` implementations share.
pub(crate) mod check {
    use super::Error;

    /// `value` must be finite and `> 0`.
    pub fn positive(name: &str, value: f64) -> Result<(), Error> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(Error::invalid(name, value, "a finite number > 0"))
        }
    }

    /// `value` must be finite and `>= 0`.
    #[allow(dead_code)]
    pub fn non_negative(name: &str, value: f64) -> Result<(), Error> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(Error::invalid(name, value, "a finite number >= 0"))
        }
    }

    /// `value` must be finite.
    pub fn finite(name: &str, value: f64) -> Result<(), Error> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(Error::invalid(name, value, "a finite number"))
        }
    }

    /// `value` must lie in `lo ..= hi`.
    pub fn in_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
        if value.is_finite() && value >= lo && value <= hi {
            Ok(())
        } else {
            Err(Error::invalid(
                name,
                value,
                &format!("a number in [{lo}, {hi}]"),
            ))
        }
    }

    /// Integer `value` must lie in `lo ..= hi`.
    #[allow(dead_code)]
    pub fn int_in_range(name: &str, value: usize, lo: usize, hi: usize) -> Result<(), Error> {
        if (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(Error::invalid(
                name,
                value,
                &format!("an integer in [{lo}, {hi}]"),
            ))
        }
    }
}
