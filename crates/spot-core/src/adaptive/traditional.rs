//! Paper 1's "traditional Zernike" baseline (§4.1): Ghosal–Mehrotra step-model
//! Zernike edges plus a least-squares circle, after paper 1's common
//! pre-processing (Otsu, morphology, Gaussian blur, Canny).
//!
//! It is the adaptive pipeline configured by
//! [`AdaptiveParams::traditional_zernike`]: the same prescreen, Otsu, opening,
//! blur, Canny and regions (so comparisons are like with like), then the 7×7
//! Zernike operator with the step model `l = Z20/Z11` evaluated at the Canny
//! edge pixels of the pre-processed (blurred) image — no up-sampling, no
//! multi-direction Sobel — and a Kåsa least-squares circle without rejection.
//!
//! ```
//! use spot_core::adaptive::traditional::TraditionalZernike;
//! use spot_core::image::Image;
//! use spot_core::{Locator, MethodKind};
//!
//! let img = Image::from_fn(48, 48, |x, y| {
//!     let r = ((x as f64 - 23.6).powi(2) + (y as f64 - 24.2).powi(2)).sqrt();
//!     (10.0 + 400.0 * 0.5 * (1.0 + ((6.0 - r) / 0.8).tanh())).min(255.0) as u8
//! });
//! let mut z = TraditionalZernike::new(Default::default()).unwrap();
//! let found = z.locate(img.view().into(), None).unwrap();
//! assert_eq!(found.spots.len(), 1);
//! assert_eq!(found.spots[0].method, MethodKind::Zernike);
//! assert!((found.spots[0].x - 23.6).abs() < 0.1);
//! ```

use crate::adaptive::pipeline::{AdaptiveParams, AdaptivePipeline};
use crate::error::Error;
use crate::geom::Rect;
use crate::image::FrameView;
use crate::locator::Locator;
use crate::spot::Detections;
use crate::spot::MethodKind;
use crate::trace::Trace;

/// Parameters of the traditional Zernike baseline: the adaptive pipeline's
/// parameters, defaulting to [`AdaptiveParams::traditional_zernike`].
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct TraditionalParams {
    /// The stage parameters.
    pub pipeline: AdaptiveParams,
}

impl Default for TraditionalParams {
    fn default() -> Self {
        TraditionalParams {
            pipeline: AdaptiveParams::traditional_zernike(),
        }
    }
}

impl TraditionalParams {
    /// The baseline as paper 1 describes it (the same as the default, but with
    /// the paper's own Canny thresholds and `k ≥ 0.5g`).
    pub fn paper_exact() -> Self {
        let paper = AdaptiveParams::paper_exact();
        let mut p = AdaptiveParams::traditional_zernike();
        p.prescreen = paper.prescreen;
        p.canny = paper.canny;
        p.zernike.step_reference = paper.zernike.step_reference;
        TraditionalParams { pipeline: p }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        self.pipeline.validate()
    }
}

/// The traditional Zernike locator (`MethodKind::Zernike`).
#[derive(Debug)]
pub struct TraditionalZernike {
    inner: AdaptivePipeline,
}

impl TraditionalZernike {
    /// A locator with validated parameters.
    pub fn new(params: TraditionalParams) -> Result<Self, Error> {
        params.validate()?;
        Ok(TraditionalZernike {
            inner: AdaptivePipeline::with_method(params.pipeline, MethodKind::Zernike)?,
        })
    }
}

impl Locator for TraditionalZernike {
    fn kind(&self) -> MethodKind {
        MethodKind::Zernike
    }

    fn locate(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        self.inner.locate(frame, trace)
    }

    fn locate_in(
        &mut self,
        frame: FrameView<'_>,
        roi: Rect,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        self.inner.locate_in(frame, roi, trace)
    }
}
