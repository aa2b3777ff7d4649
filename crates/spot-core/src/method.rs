//! The locator abstraction every path plugs into, and the method registry.
//!
//! A [`Locator`] turns a frame into [`Detections`]. Every method — the adaptive
//! edge path (paper 1), the FPGA reference and fixed-point model (paper 2), the
//! traditional Zernike baseline, the Gaussian fit and the grey centroid — is a
//! `Locator`, built from a [`MethodConfig`] by [`build`]. The CLI, the viewer and
//! the Python bindings reach all of them through this one door.
//!

use crate::error::Error;
use crate::geom::Transform;
use crate::image::{FrameView, Rect};
use crate::spot::{Detections, Flags};
use crate::trace::Trace;

/// The methods `spot` implements.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[non_exhaustive]
pub enum MethodKind {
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
    pub const ALL: [MethodKind; 6] = [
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
            MethodKind::Centroid => "centroid",
            MethodKind::Gauss => "gauss",
            MethodKind::Adaptive => "adaptive",
            MethodKind::Zernike => "zernike",
            MethodKind::Fpga => "fpga",
            MethodKind::FpgaFixed => "fpga-fixed",
        }
    }

    /// Comma-separated list of every name, for error messages.
    pub fn valid_names() -> String {
        MethodKind::ALL.map(MethodKind::name).join(", ")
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

/// Something that finds and locates spots in a frame.
///
/// Implementations own their scratch buffers, so a `Locator` reused across
/// frames allocates nothing in the steady state.
pub trait Locator: Send {
    /// Which method this is.
    fn kind(&self) -> MethodKind;

    /// Finds every spot in the frame. Positions are in frame coordinates; the
    /// result is sorted ([`Detections::sort`]). A frame without spots gives an
    /// empty result, not an error.
    fn locate(&mut self, frame: FrameView<'_>, trace: Option<&mut Trace>)
    -> Result<Detections, Error>;

    /// Finds the spots inside `roi` only (trackers call this with a predicted
    /// region). Positions are still in frame coordinates. Spots whose support
    /// touches an ROI edge that is not a frame edge are flagged
    /// [`Flags::BORDER`].
    ///
    /// The default runs [`Locator::locate`] on the sub-view and maps back.
    fn locate_in(
        &mut self,
        frame: FrameView<'_>,
        roi: Rect,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let sub = frame.sub_view(roi)?;
        let mut local_trace = trace.as_ref().map(|_| Trace::new());
        let mut found = self.locate(sub, local_trace.as_mut())?;
        let to_frame = Transform::crop(roi.x, roi.y);
        for s in &mut found.spots {
            let p = to_frame.apply(s.center());
            s.x = p.x;
            s.y = p.y;
            let margin = if s.radius.is_finite() { s.radius.max(1.0) } else { 1.0 };
            let inner_left = roi.x > 0 && p.x - margin < roi.x as f64;
            let inner_top = roi.y > 0 && p.y - margin < roi.y as f64;
            let inner_right = roi.right() < frame.width() && p.x + margin > roi.right() as f64 - 1.0;
            let inner_bottom =
                roi.bottom() < frame.height() && p.y + margin > roi.bottom() as f64 - 1.0;
            s.flags
                .set_if(Flags::BORDER, inner_left || inner_top || inner_right || inner_bottom);
        }
        found.width = frame.width();
        found.height = frame.height();
        found.roi = Some(roi);
        if let (Some(t), Some(local)) = (trace.as_deref_mut(), local_trace) {
            t.merge_offset(local, roi.x, roi.y);
        }
        found.sort();
        Ok(found)
    }
}
