//! The one output type, [`Spot`], and the per-frame [`Detections`].

use crate::error::Error;
use crate::geom::{Point, Rect};

/// Quality flags of a [`Spot`], a bit set.
///
/// ```
/// use spot_core::spot::Flags;
/// let f = Flags::SATURATED | Flags::BORDER;
/// assert!(f.contains(Flags::SATURATED));
/// assert_eq!(f.to_string(), "saturated|border");
/// assert_eq!("saturated|border".parse::<Flags>().unwrap(), f);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(transparent))]
pub struct Flags(pub u32);

impl Flags {
    /// No flag set.
    pub const NONE: Flags = Flags(0);
    /// At least one pixel of the spot reached the saturation level.
    pub const SATURATED: Flags = Flags(1 << 0);
    /// The spot's support is cut by the image or ROI border.
    pub const BORDER: Flags = Flags(1 << 1);
    /// An iterative fit stopped before converging.
    pub const NOT_CONVERGED: Flags = Flags(1 << 2);
    /// The primary estimator failed its validity checks; a fallback estimate is reported.
    pub const FALLBACK: Flags = Flags(1 << 3);
    /// Too few samples (edge points, pixels) for a reliable estimate.
    pub const FEW_SAMPLES: Flags = Flags(1 << 4);
    /// The spot may be blended with a neighbour.
    pub const CROWDED: Flags = Flags(1 << 5);
    /// Found by a full-frame re-acquisition after the predicted ROI missed it.
    pub const REACQUIRED: Flags = Flags(1 << 6);
    /// A fixed-point signal saturated while measuring this spot.
    pub const FIXED_POINT_CLIPPED: Flags = Flags(1 << 7);

    const NAMES: [(Flags, &'static str); 8] = [
        (Flags::SATURATED, "saturated"),
        (Flags::BORDER, "border"),
        (Flags::NOT_CONVERGED, "not_converged"),
        (Flags::FALLBACK, "fallback"),
        (Flags::FEW_SAMPLES, "few_samples"),
        (Flags::CROWDED, "crowded"),
        (Flags::REACQUIRED, "reacquired"),
        (Flags::FIXED_POINT_CLIPPED, "fixed_point_clipped"),
    ];

    /// Whether every bit of `other` is set.
    pub const fn contains(self, other: Flags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Whether no bit is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: Flags) {
        self.0 |= other.0;
    }

    /// Sets the bits of `other` when `cond` holds.
    pub fn set_if(&mut self, other: Flags, cond: bool) {
        if cond {
            self.insert(other);
        }
    }
}

impl std::ops::BitOr for Flags {
    type Output = Flags;
    fn bitor(self, o: Flags) -> Flags {
        Flags(self.0 | o.0)
    }
}

impl std::ops::BitOrAssign for Flags {
    fn bitor_assign(&mut self, o: Flags) {
        self.0 |= o.0;
    }
}

impl std::fmt::Display for Flags {
    /// `|`-separated names, empty for no flag.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut first = true;
        for (flag, name) in Flags::NAMES {
            if self.contains(flag) {
                if !first {
                    f.write_str("|")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        Ok(())
    }
}

impl std::str::FromStr for Flags {
    type Err = crate::error::Error;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut flags = Flags::NONE;
        for part in s.split('|').map(str::trim).filter(|p| !p.is_empty()) {
            let found = Flags::NAMES.iter().find(|(_, n)| *n == part);
            match found {
                Some((flag, _)) => flags.insert(*flag),
                None => {
                    return Err(crate::error::Error::Parse {
                        what: "flags".into(),
                        line: 0,
                        message: format!(
                            "unknown flag `{part}`; valid flags: {}",
                            Flags::NAMES.map(|(_, n)| n).join(", ")
                        ),
                    });
                }
            }
        }
        Ok(flags)
    }
}

/// One located spot, the same type for every method.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Spot {
    /// Index of the spot in its frame after sorting, or the stable track id when
    /// a tracker produced it.
    pub id: u32,
    /// Centre column in frame pixels (pixel centres at integers, see [`crate::geom`]).
    pub x: f64,
    /// Centre row in frame pixels.
    pub y: f64,
    /// Size in pixels: the fitted circle's radius for edge methods, the Gaussian σ
    /// for Gaussian models, the intensity-weighted RMS radius for centroids.
    pub radius: f64,
    /// Highest grey value of the spot's pixels above the local background.
    pub peak: f64,
    /// Sum of the spot's grey values above the local background (a fitted
    /// model's total flux where the method fits one).
    pub flux: f64,
    /// Estimated 1σ uncertainty of `flux`, DN, where the method can estimate it.
    #[cfg_attr(feature = "serde", serde(default))]
    pub flux_err: Option<f64>,
    /// Estimated 1σ uncertainty of `x` in pixels, where the method can estimate it.
    pub sigma_x: Option<f64>,
    /// Estimated 1σ uncertainty of `y` in pixels.
    pub sigma_y: Option<f64>,
    /// Quality flags.
    pub flags: Flags,
    /// The method that produced the spot.
    pub method: MethodKind,
    /// The model its position comes from (a method may use several).
    #[cfg_attr(feature = "serde", serde(default))]
    pub model: SpotModel,
    /// Where a tracker predicted the spot before measuring it (not the measurement).
    pub predicted: Option<Point>,
    /// A tracker's filtered (smoothed) position, reported beside, never instead of,
    /// the per-frame measurement in `x`, `y`.
    pub filtered: Option<Point>,
}

impl Spot {
    /// A spot at `(x, y)` with every other field empty.
    pub fn new(x: f64, y: f64, method: MethodKind) -> Self {
        Spot {
            id: 0,
            x,
            y,
            radius: f64::NAN,
            peak: f64::NAN,
            flux: f64::NAN,
            flux_err: None,
            sigma_x: None,
            sigma_y: None,
            flags: Flags::NONE,
            method,
            model: SpotModel::default_for(method),
            predicted: None,
            filtered: None,
        }
    }

    /// The centre as a point.
    pub fn center(&self) -> Point {
        Point::new(self.x, self.y)
    }
}

/// The model a spot's position was estimated with: the `model` column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[non_exhaustive]
pub enum SpotModel {
    /// A pixel-integrated Gaussian fitted alone.
    #[default]
    Gaussian,
    /// One component of a joint fit of several Gaussians sharing pixels (a blend).
    GaussianGroup,
    /// The clipped (saturated) disc profile of an over-exposed marker.
    ClippedDisc,
    /// A circle fitted to sub-pixel edge points.
    Circle,
    /// The intensity-weighted centroid.
    Centroid,
    /// Paper 2's distance-weighted quadratic surface.
    Quadratic,
}

impl SpotModel {
    /// The model a method reports unless it says otherwise.
    pub const fn default_for(method: MethodKind) -> Self {
        match method {
            MethodKind::Auto | MethodKind::Gauss => SpotModel::Gaussian,
            MethodKind::Centroid => SpotModel::Centroid,
            MethodKind::Adaptive => SpotModel::ClippedDisc,
            MethodKind::Zernike => SpotModel::Circle,
            MethodKind::Fpga | MethodKind::FpgaFixed => SpotModel::Quadratic,
        }
    }

    /// The name in CSV and JSON output.
    pub const fn name(self) -> &'static str {
        match self {
            SpotModel::Gaussian => "gaussian",
            SpotModel::GaussianGroup => "gaussian-group",
            SpotModel::ClippedDisc => "clipped-disc",
            SpotModel::Circle => "circle",
            SpotModel::Centroid => "centroid",
            SpotModel::Quadratic => "quadratic",
        }
    }

    /// Every model.
    pub const ALL: [SpotModel; 6] = [
        SpotModel::Gaussian,
        SpotModel::GaussianGroup,
        SpotModel::ClippedDisc,
        SpotModel::Circle,
        SpotModel::Centroid,
        SpotModel::Quadratic,
    ];
}

impl std::fmt::Display for SpotModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for SpotModel {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        SpotModel::ALL
            .into_iter()
            .find(|m| m.name() == s.trim())
            .ok_or_else(|| Error::Parse {
                what: "model".into(),
                line: 0,
                message: format!(
                    "unknown model `{s}`; valid models: {}",
                    SpotModel::ALL.map(|m| m.name()).join(", ")
                ),
            })
    }
}

/// The spots found in one frame, plus what the method knows about the frame.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Detections {
    /// The spots, sorted by [`Detections::sort`].
    pub spots: Vec<Spot>,
    /// Frame width.
    pub width: usize,
    /// Frame height.
    pub height: usize,
    /// The region that was searched, when it was not the whole frame.
    pub roi: Option<Rect>,
    /// Whether a full-frame re-acquisition ran in this frame (trackers).
    pub reacquired: bool,
    /// Median background level estimated by the method, in grey values.
    pub background: Option<f64>,
    /// Robust per-pixel noise estimate, in grey values.
    pub noise: Option<f64>,
    /// The bit depth and saturation level the method used (set by the
    /// [`crate::registry`] locators; in JSON the fields `bit_depth`,
    /// `bit_shift`, `saturation`, `storage_bits`, `depth_source`).
    #[cfg_attr(feature = "serde", serde(flatten, default))]
    pub depth: Option<crate::image::SignalDepth>,
}

impl Detections {
    /// An empty result for a `width × height` frame.
    pub fn empty(width: usize, height: usize) -> Self {
        Detections {
            width,
            height,
            ..Detections::default()
        }
    }

    /// Sorts the spots in reading order of their centres (by `y`, then `x`) and
    /// numbers them `0..n` in that order. Deterministic for any input order.
    pub fn sort(&mut self) {
        self.spots.sort_by(|a, b| {
            a.y.total_cmp(&b.y)
                .then(a.x.total_cmp(&b.x))
                .then(a.radius.total_cmp(&b.radius))
        });
        for (i, s) in self.spots.iter_mut().enumerate() {
            s.id = i as u32;
        }
    }

    /// Number of spots.
    pub fn len(&self) -> usize {
        self.spots.len()
    }

    /// Whether no spot was found.
    pub fn is_empty(&self) -> bool {
        self.spots.is_empty()
    }
}

/// The methods `spot` implements.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[non_exhaustive]
pub enum MethodKind {
    /// The default: per spot, the model the data support (clipped disc,
    /// pixel-integrated Gaussian, joint fit of a blend), see [`crate::auto`].
    Auto,
    /// Intensity-weighted centroid with local background subtraction.
    Centroid,
    /// Pixel-integrated 2-D Gaussian least-squares fit (Levenberg–Marquardt).
    Gauss,
    /// Paper 1: the adaptive Otsu/Canny → Sobel → ramp-Zernike → robust circle path.
    Adaptive,
    /// Paper 1's baseline: step-model Zernike edges + least-squares circle.
    Zernike,
    /// Paper 2's streaming path, floating-point reference.
    Fpga,
    /// Paper 2's streaming path, bit-accurate fixed-point model.
    FpgaFixed,
}

impl MethodKind {
    /// Every method, in the order the CLI lists them.
    pub const ALL: [MethodKind; 7] = [
        MethodKind::Auto,
        MethodKind::Adaptive,
        MethodKind::Zernike,
        MethodKind::Gauss,
        MethodKind::Centroid,
        MethodKind::Fpga,
        MethodKind::FpgaFixed,
    ];

    /// The name used on the command line, in CSV files and in Python.
    pub const fn name(self) -> &'static str {
        match self {
            MethodKind::Auto => "auto",
            MethodKind::Centroid => "centroid",
            MethodKind::Gauss => "gauss",
            MethodKind::Adaptive => "adaptive",
            MethodKind::Zernike => "zernike",
            MethodKind::Fpga => "fpga",
            MethodKind::FpgaFixed => "fpga-fixed",
        }
    }

    /// One line saying what the method is.
    pub const fn description(self) -> &'static str {
        match self {
            MethodKind::Auto => {
                "default: per spot the model the data support (clipped disc, Gaussian, joint fit of a blend)"
            }
            MethodKind::Centroid => {
                "intensity-weighted centroid after local background subtraction (baseline)"
            }
            MethodKind::Gauss => {
                "pixel-integrated 2-D Gaussian least squares, saturated pixels censored (reaches the CRLB)"
            }
            MethodKind::Adaptive => {
                "paper 1: Otsu/adaptive Canny, x3 bilinear, multi-direction Sobel, ramp Zernike, robust circle fit"
            }
            MethodKind::Zernike => {
                "paper 1 baseline: step-model Zernike edges + least-squares circle"
            }
            MethodKind::Fpga => {
                "paper 2: streaming 3x3 candidates, NMS, 6x6 weighted quadratic fit (f64 reference)"
            }
            MethodKind::FpgaFixed => "paper 2: bit-accurate fixed-point model of the FPGA datapath",
        }
    }

    /// Every name, for error messages.
    pub fn valid_names() -> Vec<String> {
        MethodKind::ALL.map(|m| m.name().to_string()).to_vec()
    }
}

impl std::fmt::Display for MethodKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for MethodKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        let norm = s.trim().to_ascii_lowercase().replace('_', "-");
        MethodKind::ALL
            .into_iter()
            .find(|m| m.name() == norm)
            .ok_or_else(|| Error::UnknownMethod {
                name: s.to_string(),
                valid: MethodKind::valid_names(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sort_is_order_independent() {
        let mk = |x, y| Spot::new(x, y, MethodKind::Centroid);
        let mut a = Detections::empty(10, 10);
        a.spots = vec![mk(3.0, 2.0), mk(1.0, 2.0), mk(5.0, 0.5)];
        let mut b = a.clone();
        b.spots.reverse();
        a.sort();
        b.sort();
        let key = |d: &Detections| d.spots.iter().map(|s| (s.id, s.x, s.y)).collect::<Vec<_>>();
        assert_eq!(key(&a), key(&b));
        assert_eq!(a.spots[0].y, 0.5);
        assert_eq!(a.spots[1].x, 1.0);
        assert_eq!(a.spots[2].id, 2);
    }

    #[test]
    fn flags_parse_errors_name_valid_flags() {
        let e = "saturated|bogus".parse::<Flags>().unwrap_err().to_string();
        assert!(e.contains("bogus") && e.contains("not_converged"), "{e}");
        assert_eq!("".parse::<Flags>().unwrap(), Flags::NONE);
    }
}

/// The results-CSV layout: what `spot detect -o results.csv` writes, the viewer
/// exports and `spot eval --results` reads. One definition, so every writer agrees.
pub mod csv {
    use super::Spot;
    use std::fmt::{self, Write};

    /// The columns, in order.
    pub const COLUMNS: [&str; 18] = [
        "frame",
        "file",
        "id",
        "x",
        "y",
        "radius",
        "peak",
        "flux",
        "flux_err",
        "sigma_x",
        "sigma_y",
        "flags",
        "method",
        "model",
        "predicted_x",
        "predicted_y",
        "filtered_x",
        "filtered_y",
    ];

    /// Writes the header line (with newline).
    pub fn write_header(out: &mut impl Write) -> fmt::Result {
        writeln!(out, "{}", COLUMNS.join(","))
    }

    /// Writes one row for spot `s` of frame `frame` read from `file`: numbers in
    /// full precision (shortest round-trip form), non-finite or absent values as
    /// empty fields, the file name quoted per RFC 4180 when it needs it.
    ///
    /// ```
    /// use spot_core::{MethodKind, Spot};
    /// let mut row = String::new();
    /// spot_core::spot::csv::write_row(&mut row, 3, "a,b.png", &Spot::new(1.25, 0.5, MethodKind::Gauss)).unwrap();
    /// assert!(row.starts_with("3,\"a,b.png\",0,1.25,0.5,"));
    /// ```
    pub fn write_row(out: &mut impl Write, frame: usize, file: &str, s: &Spot) -> fmt::Result {
        write!(out, "{frame},")?;
        write_field(out, file)?;
        write!(out, ",{}", s.id)?;
        for v in [s.x, s.y, s.radius, s.peak, s.flux] {
            out.write_char(',')?;
            write_num(out, Some(v))?;
        }
        for v in [s.flux_err, s.sigma_x, s.sigma_y] {
            out.write_char(',')?;
            write_num(out, v)?;
        }
        write!(out, ",{},{},{}", s.flags, s.method, s.model)?;
        let (p, f) = (s.predicted, s.filtered);
        for v in [
            p.map(|p| p.x),
            p.map(|p| p.y),
            f.map(|p| p.x),
            f.map(|p| p.y),
        ] {
            out.write_char(',')?;
            write_num(out, v)?;
        }
        out.write_char('\n')
    }

    /// Writes a number as the rows do: shortest round-trip form, an absent or
    /// non-finite value as an empty field.
    pub fn write_num(out: &mut impl Write, v: Option<f64>) -> fmt::Result {
        match v {
            Some(v) if v.is_finite() => write!(out, "{v}"),
            _ => Ok(()),
        }
    }

    /// Writes `s` as one CSV field, quoted when it holds a comma, quote or newline.
    pub fn write_field(out: &mut impl Write, s: &str) -> fmt::Result {
        if s.contains([',', '"', '\n', '\r']) {
            write!(out, "\"{}\"", s.replace('"', "\"\""))
        } else {
            out.write_str(s)
        }
    }
}
