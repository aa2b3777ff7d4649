//! The arithmetic a streaming pipeline ([`crate::fpga::pipeline::Fpga`]) is
//! generic over: the surface fit of one ROI and the α-β filter. Every other stage
//! (stream, candidates, NMS, ROI placement and capture, association) is integer
//! logic shared by both backends: [`crate::fpga::reference::F64Backend`] (f64)
//! and [`crate::fpga::fixed::FixedBackend`] (the declared fixed-point formats).

use crate::fpga::datapath::audit::Audit;
use crate::fpga::fixed::fit::FitRecord;
use crate::fpga::kalman::Filter2;
use crate::fpga::params::FpgaParams;
use crate::fpga::roi_fifo::RoiWindow;
use crate::fpga::surface_fit::FallbackReason;
use crate::spot::{Flags, MethodKind};

/// What a fit backend needs for one ROI.
#[derive(Clone, Copy, Debug)]
pub struct FitCtx<'a> {
    /// The ROI's stream values, row-major.
    pub pixels: &'a [u32],
    /// Where the ROI is.
    pub window: RoiWindow,
    /// The seed, raw seed format (8 fraction bits).
    pub seed_q: (i64, i64),
    /// Per-pixel background (`bg_pix`), row-major like `pixels`.
    pub background: &'a [i32],
    /// Saturation level, stream units.
    pub saturation: u32,
    /// Stream width B.
    pub stream_bits: u32,
    /// Eq. (19) state of the track (grey std for f64, raw κ for fixed).
    pub prev_grey: Option<f64>,
}

/// What a fit backend returns.
#[derive(Clone, Debug)]
pub struct Measured {
    /// Centre column, frame coordinates (the fit's or its fallback's).
    pub x: f64,
    /// Centre row.
    pub y: f64,
    /// Spot σ along x, pixels.
    pub sigma_x: f64,
    /// Spot σ along y, pixels.
    pub sigma_y: f64,
    /// Per-axis 1σ uncertainty of the centre, pixels.
    pub std: Option<(f64, f64)>,
    /// Largest `I − b`, stream units.
    pub peak: f64,
    /// `Σ(I − b)₊`, stream units.
    pub flux: f64,
    /// The spot's flags.
    pub flags: Flags,
    /// Eq. (19) state for the track's next frame (see [`FitCtx::prev_grey`]).
    pub grey_next: f64,
    /// The raw output position (fixed point only), for golden vectors.
    pub raw: Option<(i64, i64)>,
    /// Why the fit fell back, if it did.
    pub fallback: Option<FallbackReason>,
}

/// The arithmetic of the fit and of the α-β filter.
pub trait Backend: Send + std::fmt::Debug {
    /// The α-β filter in this arithmetic.
    type Filter: Filter2;
    /// The method a pipeline with this backend is.
    const KIND: MethodKind;
    /// The backend for a validated parameter set.
    fn new(params: &FpgaParams) -> Self;
    /// Fits one ROI. `audit` records the fixed-point signals; `rec`, when given,
    /// receives the fit's golden-vector record.
    fn fit(&mut self, ctx: &FitCtx<'_>, audit: &mut Audit, rec: Option<&mut FitRecord>)
    -> Measured;
}
