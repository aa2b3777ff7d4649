//! The f64 reference of the FPGA path: the shared integer stages with the
//! surface fit and the α-β filter in floating point.

use crate::error::Error;
use crate::fpga::FpgaParams;
use crate::fpga::datapath::audit::Audit;
use crate::fpga::fixed::fit::FitRecord;
use crate::fpga::kalman::AlphaBeta;
use crate::fpga::pipeline::FrameStats;
use crate::fpga::pipeline::{Backend, FitCtx, Measured, Pipeline};
use crate::fpga::surface_fit::{FitInput, SurfaceFitParams, fit};
use crate::geom::Point;
use crate::image::FrameView;
use crate::locator::Locator;
use crate::spot::Detections;
use crate::spot::MethodKind;
use crate::trace::Trace;

#[derive(Debug)]
pub(crate) struct F64Backend {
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
#[derive(Debug)]
pub struct FpgaReference {
    inner: Pipeline<F64Backend>,
}

impl FpgaReference {
    /// A pipeline; the parameters are validated here, once.
    pub fn new(params: FpgaParams) -> Result<Self, Error> {
        Ok(FpgaReference {
            inner: Pipeline::new(params)?,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &FpgaParams {
        &self.inner.params
    }

    /// The sequence API: full-frame detection every frame, ROI fits at each
    /// track's prediction, α-β update, birth and death of tracks. `Spot::id` is
    /// the stable track id, `Spot::predicted` the prediction the ROI was placed
    /// at, `Spot::filtered` the filtered position; `x`, `y` are always the fit's
    /// (or its flagged fallback's) centre.
    pub fn process_frame(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        self.inner.run(frame, trace, None, true)
    }

    /// Forgets every track (a new sequence).
    pub fn reset(&mut self) {
        self.inner.reset();
    }

    /// Counters of the last frame.
    pub fn stats(&self) -> FrameStats {
        self.inner.stats
    }

    /// The live tracks for [`crate::track::Tracker`]: `(id, filtered position,
    /// velocity per frame, missed, age)`.
    pub(crate) fn track_states(&self) -> Vec<(u32, Point, Point, u32, u32)> {
        self.inner.track_states()
    }

    /// The predictions for the next frame, one per live track: `(id, position)`.
    pub fn predictions(&self) -> Vec<(u32, Point)> {
        use crate::fpga::kalman::Filter2;
        self.inner
            .tracks
            .iter()
            .map(|t| (t.id, t.filter.predict()))
            .collect()
    }
}

impl Locator for FpgaReference {
    fn kind(&self) -> MethodKind {
        MethodKind::Fpga
    }

    /// Single-frame detection and fit in one pass (no tracks are touched).
    fn locate(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        self.inner.run(frame, trace, None, false)
    }
}
