//! Paper 2: the streaming FPGA path (Han et al., "A high-speed subpixel
//! localization approach for small-scale spots", Metrology & Measurement
//! Technology 45(6), 2025).
//!
//! The frame is consumed as the hardware consumes it — N = 8 pixels per clock,
//! row by row — through these stages:
//!
//! | stage | module | paper |
//! |---|---|---|
//! | input samples → stream pixels of width B | [`scale`] | §2.1 |
//! | unpack, 2-line buffer, N 3×3 windows per clock, eq. (2) coordinates | [`stream`] | §2.1, Fig. 3 |
//! | "all nine ≥ T" test, adaptive T | [`candidate`] | eq. (1) |
//! | local T: per-tile background and noise, interpolated | [`mesh`] | — (NOTES item 5) |
//! | 5×5 suppression, brightness-weighted merge | [`nms`] | eqs. (3)–(5) |
//! | α-β prediction, association, birth/death | [`kalman`] | eqs. (8)–(10), Fig. 4 |
//! | 6×6 ROI capture, pixel stitching, FIFO | [`roi_fifo`] | §2.3, Fig. 6 |
//! | local background (ring plane) of each ROI | [`local_background`] | — (NOTES item 3) |
//! | distance-weighted quadratic fit | [`surface_fit`] (f64), [`fixed::fit`] | eqs. (11)–(19) |
//! | u, v, u², uv, v² and weight LUTs | [`lut`] | §2.3 |
//! | cycle and frame-rate model | [`cycles`] | eq. (20) |
//! | the stages in order, one frame or a sequence | [`pipeline`] | Fig. 2 |
//! | golden vectors of the fixed-point model | [`frame_vectors`], [`vectors`] | — |
//!
//! One pipeline, [`Fpga`], runs every integer stage (stream, candidates, NMS,
//! ROI placement and capture, association) and is generic over the arithmetic
//! of the fit and of the α-β filter ([`backend`]): [`FpgaReference`] (f64) and
//! [`FpgaFixed`] (integers of the declared formats of `docs/fpga-datapath.md`,
//! [`datapath`], with a bit-width audit).
//!
//! Corrections of `../shared/papers/NOTES.md` are the defaults; each stage's
//! `paper_exact()` and [`FpgaParams::paper_exact`] reproduce the printed method.

pub mod backend;
pub mod candidate;
pub mod cycles;
pub mod datapath;
pub mod fixed;
pub mod frame_vectors;
pub mod kalman;
pub mod local_background;
pub mod lut;
pub mod mesh;
pub mod nms;
pub mod params;
pub mod pipeline;
pub mod reference;
pub mod roi_fifo;
pub mod scale;
pub mod stream;
pub mod surface_fit;
pub mod vectors;

pub use fixed::FpgaFixed;
pub use params::FpgaParams;
pub use pipeline::{Fpga, PipelineStats};
pub use reference::FpgaReference;

#[cfg(test)]
mod quality_tests;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod threshold_tests;
