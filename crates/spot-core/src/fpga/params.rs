//! All parameters of the streaming path, one struct per stage.

use crate::error::Error;
use crate::fpga::candidate::CandidateParams;
use crate::fpga::kalman::KalmanParams;
use crate::fpga::nms::NmsParams;
use crate::fpga::roi_fifo::FitRoiParams;
use crate::fpga::stream::StreamParams;
use crate::fpga::surface_fit::SurfaceFitParams;

/// All parameters of the FPGA path, one struct per stage.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct FpgaParams {
    /// Lanes, bit widths, saturation (§2.1).
    pub stream: StreamParams,
    /// Candidate test and threshold (eq. 1).
    pub candidate: CandidateParams,
    /// Suppression and merge (eqs. 3–5).
    pub nms: NmsParams,
    /// ROI size and placement (§2.3).
    pub roi: FitRoiParams,
    /// The surface fit (eqs. 11–19).
    pub fit: SurfaceFitParams,
    /// The α-β filter and tracks (eqs. 8–10).
    pub kalman: KalmanParams,
    /// Fixed-point model: a frame in which any signal saturated returns
    /// [`Error::Overflow`] naming the **first value of that frame** that did not
    /// fit (its signal, the value, the format) instead of saturating and
    /// flagging the spot. The frame is processed to its end first (the RTL
    /// raises a sticky per-frame error flag), and the pipeline's tracks are
    /// updated by it; the audit keeps the cumulative record.
    pub strict_overflow: bool,
}

impl FpgaParams {
    /// The method as printed: global T, raster-order merge, 6×6 ROI on the integer
    /// seed, one intensity-quadratic pass with eq. (19)'s σ, no validity checks.
    pub fn paper_exact() -> Self {
        FpgaParams {
            stream: StreamParams::paper_exact(),
            candidate: CandidateParams::paper_exact(),
            nms: NmsParams::paper_exact(),
            roi: FitRoiParams::paper_exact(),
            fit: SurfaceFitParams::paper_exact(),
            kalman: KalmanParams::paper_exact(),
            strict_overflow: false,
        }
    }

    /// Checks every stage.
    pub fn validate(&self) -> Result<(), Error> {
        self.stream.validate()?;
        self.candidate.validate()?;
        self.nms.validate()?;
        self.roi.validate()?;
        self.fit.validate()?;
        self.kalman.validate()
    }
}
