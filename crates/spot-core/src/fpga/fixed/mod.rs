//! The bit-accurate fixed-point model of the FPGA datapath.
//!
//! Every signal has a declared format ([`crate::fpga::datapath::signals`],
//! mirrored one-to-one by the table in `docs/fpga-datapath.md`), every value is
//! produced by an explicit narrowing ([`crate::fpga::datapath::q::Fx::narrow`]:
//! truncate, round half up, truncate toward zero, or exact), and every value is
//! recorded by the [`Audit`] so that the widths are shown sufficient over a
//! scenario. A value that does not fit saturates, is counted, and flags its spot
//! [`crate::spot::Flags::FIXED_POINT_CLIPPED`] (and, in the solver, sends the spot
//! to the fallback); with [`FpgaParams::strict_overflow`] the frame returns
//! [`crate::error::Error::Overflow`] instead.
//!
//! The integer stages (stream, candidates, NMS, ROI capture, association) are the
//! very code of the f64 reference; the fit ([`fit`]) and the α-β filter
//! ([`AlphaBetaFixed`]) are the fixed-point parts.

pub mod fit;

use crate::error::Error;
use crate::fpga::backend::{Backend, FitCtx, Measured};
use crate::fpga::datapath::audit::{Audit, AuditReport};
use crate::fpga::frame_vectors::FrameVectors;
use crate::fpga::kalman::AlphaBetaFixed;
use crate::fpga::lut::Tables;
use crate::fpga::params::FpgaParams;
use crate::fpga::pipeline::Fpga;
use crate::fpga::surface_fit::FitModel;
use crate::image::FrameView;
use crate::spot::Detections;
use crate::spot::MethodKind;
use fit::{FitRecord, FixedFitConfig, FixedFitInput, POS_FRAC, SOLVE_FRAC, fit_fixed};

/// The fixed-point arithmetic: [`fit_fixed`] and [`AlphaBetaFixed`].
#[derive(Debug)]
pub struct FixedBackend {
    cfg: FixedFitConfig,
    tables: Tables,
}

impl Backend for FixedBackend {
    type Filter = AlphaBetaFixed;
    const KIND: MethodKind = MethodKind::FpgaFixed;

    fn new(params: &FpgaParams) -> Self {
        FixedBackend {
            cfg: FixedFitConfig::new(&params.fit, 8),
            tables: Tables::default(),
        }
    }

    fn fit(
        &mut self,
        ctx: &FitCtx<'_>,
        audit: &mut Audit,
        rec: Option<&mut FitRecord>,
    ) -> Measured {
        self.cfg.stream_bits = ctx.stream_bits;
        let input = FixedFitInput {
            pixels: ctx.pixels,
            window: ctx.window,
            seed_q: ctx.seed_q,
            background: ctx.background,
            saturation: ctx.saturation,
            prev_kappa: ctx.prev_grey.map(|k| k as i64),
        };
        let o = fit_fixed(&input, &self.cfg, &self.tables, audit, rec);
        let (x, y) = o.position();
        // Host-side conversions of datapath outputs (not datapath signals).
        let a = |i: usize| o.coeffs[i] as f64 / (SOLVE_FRAC as f64).exp2();
        let k = |i: usize| o.kappa[i] as f64 / (fit::KAPPA_FRAC as f64).exp2();
        let (sx, sy) =
            if o.fallback_reason.is_none() && self.cfg.params.model == FitModel::LogIntensity {
                ((-0.5 / a(3)).sqrt(), (-0.5 / a(5)).sqrt())
            } else {
                (1.0 / k(0).sqrt(), 1.0 / k(1).sqrt())
            };
        Measured {
            x,
            y,
            sigma_x: sx,
            sigma_y: sy,
            std: o.std,
            peak: o.peak as f64,
            flux: o.flux as f64,
            flags: o.flags,
            grey_next: o.kappa_next as f64,
            raw: Some((o.x_q, o.y_q)),
            fallback: o.fallback_reason,
        }
    }
}

/// Paper 2's streaming path as a bit-accurate fixed-point model
/// ([`MethodKind::FpgaFixed`]): positions are multiples of 2⁻¹⁰ px.
pub type FpgaFixed = Fpga<FixedBackend>;

impl Fpga<FixedBackend> {
    /// Fraction bits of the reported positions.
    pub const POSITION_FRAC_BITS: u32 = POS_FRAC;

    /// [`crate::locator::SequenceLocator::process_frame`] that also records the
    /// frame's golden vectors (candidates, survivors, ROIs, accumulators, solver
    /// outputs, tracks) into `vectors` (its stream beats are recorded by
    /// [`crate::fpga::vectors`]).
    pub fn process_frame_recorded(
        &mut self,
        frame: FrameView<'_>,
        vectors: &mut FrameVectors,
    ) -> Result<Detections, Error> {
        self.run(frame, None, Some(vectors), true)
    }

    /// Single-frame [`crate::locator::Locator::locate`] that records golden vectors.
    pub fn locate_recorded(
        &mut self,
        frame: FrameView<'_>,
        vectors: &mut FrameVectors,
    ) -> Result<Detections, Error> {
        self.run(frame, None, Some(vectors), false)
    }

    /// The running bit-width audit (every frame since construction or
    /// [`FpgaFixed::clear_audit`]).
    pub fn audit(&self) -> &Audit {
        &self.audit
    }

    /// The audit as a table.
    pub fn audit_report(&self) -> AuditReport {
        self.audit.report()
    }

    /// Starts a new audit.
    pub fn clear_audit(&mut self) {
        self.audit.clear();
    }
}
