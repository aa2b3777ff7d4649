//! The f64 reference of the FPGA path: the shared integer stages with the
//! surface fit and the α-β filter in floating point.

use crate::fpga::backend::{Backend, FitCtx, Measured};
use crate::fpga::datapath::audit::Audit;
use crate::fpga::fixed::fit::FitRecord;
use crate::fpga::kalman::AlphaBeta;
use crate::fpga::params::FpgaParams;
use crate::fpga::pipeline::Fpga;
use crate::fpga::surface_fit::{FitInput, SurfaceFitParams, fit};
use crate::geom::Point;
use crate::spot::MethodKind;

/// The f64 arithmetic: [`crate::fpga::surface_fit::fit`] and [`AlphaBeta`].
#[derive(Debug)]
pub struct F64Backend {
    fit: SurfaceFitParams,
}

impl Backend for F64Backend {
    type Filter = AlphaBeta;
    const KIND: MethodKind = MethodKind::Fpga;

    fn new(params: &FpgaParams) -> Self {
        F64Backend {
            fit: params.fit.clone(),
        }
    }

    fn fit(&mut self, ctx: &FitCtx<'_>, _: &mut Audit, _: Option<&mut FitRecord>) -> Measured {
        let s = 256.0;
        let input = FitInput {
            pixels: ctx.pixels,
            window: ctx.window,
            seed: Point::new(ctx.seed_q.0 as f64 / s, ctx.seed_q.1 as f64 / s),
            background: ctx.background,
            saturation: ctx.saturation,
            prev_grey_std: ctx.prev_grey,
        };
        let o = fit(&input, &self.fit);
        Measured {
            x: o.x,
            y: o.y,
            sigma_x: o.sigma_x,
            sigma_y: o.sigma_y,
            std: o.std_x.zip(o.std_y),
            peak: o.peak,
            flux: o.flux,
            flags: o.flags,
            grey_next: o.grey_std,
            raw: None,
            fallback: o.fallback_reason,
        }
    }
}

/// Paper 2's streaming path with f64 arithmetic in the fit and the filter
/// ([`MethodKind::Fpga`]).
///
/// ```
/// use spot_core::fpga::{FpgaParams, FpgaReference};
/// use spot_core::{Image, Locator};
/// let mut img = Image::<u8>::filled(64, 48, 20);
/// for y in 0..48 {
///     for x in 0..64 {
///         let d2 = (x as f64 - 30.3).powi(2) + (y as f64 - 20.6).powi(2);
///         img.set(x, y, (20.0 + 200.0 * (-d2 / 8.0).exp()).round() as u8);
///     }
/// }
/// let mut fpga = FpgaReference::new(FpgaParams::default()).unwrap();
/// let found = fpga.locate(img.view().into(), None).unwrap();
/// assert_eq!(found.len(), 1);
/// assert!((found.spots[0].x - 30.3).abs() < 0.02 && (found.spots[0].y - 20.6).abs() < 0.02);
/// ```
pub type FpgaReference = Fpga<F64Backend>;
