//! Paper 2: the streaming FPGA path (Han et al., "A high-speed subpixel
//! localization approach for small-scale spots", Metrology & Measurement
//! Technology 45(6), 2025).
//!
//! The frame is consumed as the hardware consumes it — N = 8 pixels per clock,
//! row by row — through these stages:
//!
//! | stage | module | paper |
//! |---|---|---|
//! | unpack, 2-line buffer, N 3×3 windows per clock, eq. (2) coordinates | [`stream`] | §2.1, Fig. 3 |
//! | "all nine ≥ T" test, adaptive T | [`candidate`] | eq. (1) |
//! | 5×5 suppression, brightness-weighted merge | [`nms`] | eqs. (3)–(5) |
//! | α-β prediction, association, birth/death | [`kalman`] | eqs. (8)–(10), Fig. 4 |
//! | 6×6 ROI capture, pixel stitching, FIFO | [`roi_fifo`] | §2.3, Fig. 6 |
//! | local background (ring plane) of each ROI | [`local_background`] | — (NOTES item 3) |
//! | distance-weighted quadratic fit | [`surface_fit`] (f64), [`fixed::fit`] | eqs. (11)–(19) |
//! | u, v, u², uv, v² and weight LUTs | [`lut`] | §2.3 |
//! | cycle and frame-rate model | [`cycles`] | eq. (20) |
//! | golden vectors | [`vectors`] | — |
//!
//! Two pipelines share every integer stage (stream, candidates, NMS, ROI
//! placement and capture, association) and differ in the arithmetic of the fit
//! and of the α-β filter: [`FpgaReference`] (f64) and [`FpgaFixed`] (integers of
//! the declared formats of `docs/fpga-datapath.md`, with a bit-width audit).
//!
//! Corrections of `../shared/papers/NOTES.md` are the defaults; each stage's
//! `paper_exact()` and [`FpgaParams::paper_exact`] reproduce the printed method.

pub mod candidate;
pub mod cycles;
pub mod datapath;
pub mod fixed;
pub mod kalman;
pub mod local_background;
pub mod lut;
pub mod nms;
mod pipeline;
pub mod reference;
pub mod roi_fifo;
pub mod stream;
pub mod surface_fit;
pub mod vectors;

pub use fixed::FpgaFixed;
pub use pipeline::FrameStats;
pub use reference::FpgaReference;

use crate::error::Error;

/// All parameters of the FPGA path, one struct per stage.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct FpgaParams {
    /// Lanes, bit widths, saturation (§2.1).
    pub stream: stream::StreamParams,
    /// Candidate test and threshold (eq. 1).
    pub candidate: candidate::CandidateParams,
    /// Suppression and merge (eqs. 3–5).
    pub nms: nms::NmsParams,
    /// ROI size and placement (§2.3).
    pub roi: roi_fifo::RoiParams,
    /// The surface fit (eqs. 11–19).
    pub fit: surface_fit::SurfaceFitParams,
    /// The α-β filter and tracks (eqs. 8–10).
    pub kalman: kalman::KalmanParams,
    /// Fixed-point model: return [`Error::Overflow`] on the first saturated
    /// signal instead of saturating and flagging the spot.
    pub strict_overflow: bool,
}

impl FpgaParams {
    /// The method as printed: global T, raster-order merge, 6×6 ROI on the integer
    /// seed, one intensity-quadratic pass with eq. (19)'s σ, no validity checks.
    pub fn paper_exact() -> Self {
        FpgaParams {
            stream: stream::StreamParams::paper_exact(),
            candidate: candidate::CandidateParams::paper_exact(),
            nms: nms::NmsParams::paper_exact(),
            roi: roi_fifo::RoiParams::paper_exact(),
            fit: surface_fit::SurfaceFitParams::paper_exact(),
            kalman: kalman::KalmanParams::paper_exact(),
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
#[cfg(test)]
mod quality_tests;
#[cfg(test)]
mod tests;
