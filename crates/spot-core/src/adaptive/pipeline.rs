//! The adaptive edge pipeline of paper 1, chained: [`AdaptivePipeline`].
//!
//! ```text
//! search area (ROI or frame)
//!  └ prescreen: work areas around tiles with contrast          (ours, for speed)
//!     └ per work area: Otsu g → mask → opening → blur → Canny  (§3.1)
//!        └ regions: blobs, ownership, padded sub-images P_b      (eqs. 20–21)
//!           └ per spot: ×R bilinear (align corners)             (eq. 22)
//!              → multi-direction Sobel edge samples              (eqs. 23–24)
//!              → ramp-model Zernike sub-pixel edge points        (eqs. 1–15, 25, 27)
//!              → robust circle (or ellipse) fit                  (§3.3)
//!              → frame coordinates via geom::Transform           (eq. 29)
//!              → disc-profile refinement on the raw pixels        (ours, disc_fit)
//! ```
//!
//! # Relation to the paper's full-frame processing
//!
//! With the default [`PrescreenParams`] the stages run on the work areas only,
//! with Otsu's `g` computed per work area; see [`super::prescreen`] for why this
//! is both faster and more robust, and in which sense the results near the
//! spots are the same as processing the whole search area. `paper_exact()`
//! turns the prescreen off and processes the search area as one piece.
//!
//! # Which image the Zernike moments see
//!
//! The paper up-samples "the spot region images `s_i`" without saying whether
//! they are cut from the raw or the pre-processed (blurred) image.
//! [`SubImageSource::Raw`] (default) takes the raw pixels — the blur is a
//! pre-processing step for the thresholding and Canny stages, and blurring
//! before the edge estimator widens the edge beyond the ramp model;
//! [`SubImageSource::Blurred`] takes the blurred ones.
//!
//! # Spot fields
//!
//! `x`, `y`: the refined centre ([`super::disc_fit`], default) or the paper's
//! fitted circle centre (refinement off or failed); `radius`: the refined
//! top-hat radius `R`, or the fitted circle radius (geometric mean of the
//! semi-axes for an ellipse); `peak`, `flux`: maximum and sum of
//! `v − background` over the pixels the spot owns, background = Otsu class-0
//! mean of its work area; `sigma_x`, `sigma_y`: the refinement's covariance, or
//! the circle fit's covariance scaled by [`AdaptiveParams::covariance_inflation`]
//! (edge points of an up-sampled image are correlated, so the independent-point
//! covariance is too small);
//! flags: `SATURATED` (a pixel reached the saturation level), `BORDER` (the
//! padded sub-image was cut by the search area), `FEW_SAMPLES` + `FALLBACK`
//! (fewer edge points than [`CircleFitParams::min_points`]: the intensity-
//! weighted centroid is reported), `FALLBACK` alone (the refinement failed:
//! the circle is reported), `NOT_CONVERGED`, `CROWDED` (the edge points do not
//! lie on one circle: RMS residual above [`AdaptiveParams::crowded_rms`] px —
//! e.g. two overlapping spots in one blob).
//!
//! # Allocation
//!
//! Every scratch buffer (planes, histograms, edge-point lists, fitters) lives
//! in the pipeline and is reused; after the first frames of a given size the
//! only allocation per frame is the returned `Detections::spots` (and, with a
//! trace, the trace's own records).
//!
//! # Example
//!
//! ```
//! use spot_core::adaptive::{AdaptiveParams, AdaptivePipeline};
//! use spot_core::image::Image;
//!
//! // A saturated disc of radius 5 px centred at (30.4, 21.7) on a dark frame.
//! let img = Image::from_fn(64, 48, |x, y| {
//!     let r = ((x as f64 - 30.4).powi(2) + (y as f64 - 21.7).powi(2)).sqrt();
//!     let v = 10.0 + 400.0 * 0.5 * (1.0 + ((5.0 - r) / 0.8).tanh());
//!     v.min(255.0) as u8
//! });
//! let mut pipeline = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
//! let found = pipeline.process(img.view(), None, None).unwrap();
//! assert_eq!(found.spots.len(), 1);
//! let s = &found.spots[0];
//! assert!((s.x - 30.4).abs() < 0.05 && (s.y - 21.7).abs() < 0.05);
//! assert!((s.radius - 5.0).abs() < 0.5);
//! ```

// Negated comparisons (`!(x > 0.0)`) are deliberate here: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::adaptive::blur::{BlurParams, GaussianBlur};
use crate::adaptive::canny::{Canny, CannyParams};
use crate::adaptive::circle_fit::{CircleFit, CircleFitParams, RobustCircleFitter, fit_ellipse};
use crate::adaptive::disc_fit::{DiscFitParams, DiscFitter};
use crate::adaptive::morphology::{MorphologyParams, open};
use crate::adaptive::plane::Plane;
use crate::adaptive::prescreen::{Prescreen, PrescreenParams};
use crate::adaptive::regions::{Region, RegionExtractor, RegionParams, Skipped};
use crate::adaptive::sobel::{SobelParams, gradient_magnitude};
use crate::adaptive::threshold::{Histogram, OtsuParams, OtsuResult, otsu};
use crate::adaptive::upsample::{UpsampleParams, upsample_bilinear};
use crate::adaptive::zernike::{ZernikeDetector, ZernikeParams};
use crate::baselines::context::SpotContext;
use crate::baselines::gauss::{GaussFitParams, GaussFitter};
use crate::error::{Error, check};
use crate::geom::Rect;
use crate::geom::{Circle, Point, Transform};
use crate::image::{FrameView, ImageView, Pixel};
use crate::locator::{Locator, apply_border_contract, clip_roi};
use crate::spot::MethodKind;
use crate::spot::{Detections, Flags, Spot, SpotModel};
use crate::trace::{Mask, Trace, record};
use crate::track::roi::RoiParams;

/// Which pixels the per-spot sub-images are cut from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SubImageSource {
    /// The raw frame pixels.
    Raw,
    /// The Gaussian-blurred work area.
    Blurred,
}

/// Which samples the Zernike operator is evaluated at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum EdgeSelector {
    /// The paper's multi-direction Sobel on the up-sampled sub-image (§3.2).
    MultiSobel,
    /// The Canny edge pixels (the traditional Zernike baseline).
    Canny,
}

/// The shape fitted to the sub-pixel edge points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ShapeFit {
    /// The paper's robust circle (§3.3).
    Circle,
    /// A direct + Sampson-refined ellipse, for oblique targets (outliers are
    /// first removed by the robust circle fit's rejection rule).
    Ellipse,
}

/// Parameters of the whole adaptive pipeline: one block per stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct AdaptiveParams {
    /// Saturation level in grey values, 1..=65535 (clamped to an 8-bit frame's
    /// 255); `None` = the frame's own level ([`crate::image::SignalDepth`]:
    /// declared by the file, else inferred). Paper: 8-bit data, 255.
    pub saturation: Option<u32>,
    /// The ROI model's expansion Δ (eq. 18), used to record the measured ROI
    /// `[min P_j − Δ, max P_j + Δ]` of each frame in the trace.
    pub roi: RoiParams,
    /// Cheap rejection before the paper's stages (ours).
    pub prescreen: PrescreenParams,
    /// Otsu (§3.1).
    pub otsu: OtsuParams,
    /// Opening of the Otsu mask (§3.1).
    pub morphology: MorphologyParams,
    /// Gaussian blur (§3.1).
    pub blur: BlurParams,
    /// Adaptive Canny (§3.1).
    pub canny: CannyParams,
    /// Spot regions (eqs. 20–21).
    pub regions: RegionParams,
    /// Which image the sub-images are cut from.
    pub source: SubImageSource,
    /// Bilinear up-sampling (eq. 22).
    pub upsample: UpsampleParams,
    /// Where the Zernike operator is evaluated.
    pub edges: EdgeSelector,
    /// Multi-direction Sobel (eqs. 23–24).
    pub sobel: SobelParams,
    /// Zernike sub-pixel edges (eqs. 1–15, 25, 27).
    pub zernike: ZernikeParams,
    /// Robust circle fit (§3.3).
    pub circle: CircleFitParams,
    /// Circle or ellipse.
    pub shape: ShapeFit,
    /// Disc-profile refinement of the centre on the raw pixels (ours, after
    /// §3.3; circle shape only).
    pub refine: DiscFitParams,
    /// Factor applied to the circle fit's independent-point centre uncertainty
    /// when the disc refinement is off or failed: edge points of an up-sampled
    /// image are correlated, and the stages have a position-dependent floor.
    /// 1.5 makes the reported σ match the measured RMSE of the paper's stages on
    /// the simulated discs of `accuracy_against_crlb_and_baseline` (mean over its
    /// 20 scenarios; see `docs/paper-map.md`).
    pub covariance_inflation: f64,
    /// RMS edge residual (frame pixels) above which a spot is flagged `CROWDED`.
    pub crowded_rms: f64,
    /// Spots the edge model does not describe (ours; off in `paper_exact()`):
    /// an unsaturated spot is also fitted with the pixel-integrated Gaussian of
    /// [`crate::baselines::gauss`](mod@crate::baselines::gauss) on its sub-image `s_i`, and the Gaussian is
    /// reported (flag `FALLBACK`, `radius` = σ) when its RMS residual is below
    /// the disc refinement's or the edge stages failed; it also replaces the
    /// centroid when there are too few edge points. Saturated (over-exposed)
    /// spots — the paper's regime — never pay for it. Default true.
    pub gaussian_alternative: bool,
    /// Reject an edge-fit centre outside the blob's bounding box (+1 px) and
    /// report the intensity-weighted centroid (flag `FALLBACK`) instead (ours,
    /// a validity check the paper lacks; off in `paper_exact()`). Default true.
    pub center_check: bool,
}

impl Default for AdaptiveParams {
    fn default() -> Self {
        AdaptiveParams {
            saturation: None,
            roi: RoiParams::default(),
            prescreen: PrescreenParams::default(),
            otsu: OtsuParams::default(),
            morphology: MorphologyParams::default(),
            blur: BlurParams::default(),
            canny: CannyParams::default(),
            regions: RegionParams::default(),
            source: SubImageSource::Raw,
            upsample: UpsampleParams::default(),
            edges: EdgeSelector::MultiSobel,
            sobel: SobelParams::default(),
            zernike: ZernikeParams::default(),
            circle: CircleFitParams::default(),
            shape: ShapeFit::Circle,
            refine: DiscFitParams::default(),
            covariance_inflation: 1.5,
            crowded_rms: 0.25,
            gaussian_alternative: true,
            center_check: true,
        }
    }
}

impl AdaptiveParams {
    /// The paper as printed: no prescreen, OpenCV-style Canny thresholds
    /// 1.5g / g, six-kernel Sobel mean against 0.5g, eqs. (11)–(13) with
    /// `arctan`, `k ≥ 0.5g`, Kåsa start.
    pub fn paper_exact() -> Self {
        AdaptiveParams {
            prescreen: PrescreenParams::paper_exact(),
            otsu: OtsuParams::paper_exact(),
            morphology: MorphologyParams::paper_exact(),
            blur: BlurParams::paper_exact(),
            canny: CannyParams::paper_exact(),
            regions: RegionParams::paper_exact(),
            upsample: UpsampleParams::paper_exact(),
            sobel: SobelParams::paper_exact(),
            zernike: ZernikeParams::paper_exact(),
            circle: CircleFitParams::paper_exact(),
            refine: DiscFitParams::paper_exact(),
            gaussian_alternative: false,
            center_check: false,
            ..AdaptiveParams::default()
        }
    }

    /// Paper 1's baseline "traditional Zernike": the same pre-processing
    /// (prescreen, Otsu, opening, blur, Canny), step-model Zernike at the Canny
    /// edge pixels of the pre-processed image without up-sampling, and a plain
    /// least-squares (Kåsa) circle.
    pub fn traditional_zernike() -> Self {
        AdaptiveParams {
            source: SubImageSource::Blurred,
            upsample: UpsampleParams { factor: 1 },
            edges: EdgeSelector::Canny,
            zernike: ZernikeParams::step_model(),
            circle: CircleFitParams::least_squares(),
            refine: DiscFitParams::paper_exact(),
            covariance_inflation: 1.0,
            gaussian_alternative: false,
            ..AdaptiveParams::default()
        }
    }

    /// Checks every stage's parameters.
    pub fn validate(&self) -> Result<(), Error> {
        crate::image::check_saturation("saturation", self.saturation)?;
        self.roi.validate()?;
        self.prescreen.validate()?;
        self.otsu.validate()?;
        self.morphology.validate()?;
        self.blur.validate()?;
        self.canny.validate()?;
        self.regions.validate()?;
        self.upsample.validate()?;
        self.sobel.validate()?;
        self.zernike.validate()?;
        self.circle.validate()?;
        self.refine.validate()?;
        check::in_range("covariance_inflation", self.covariance_inflation, 0.0, 1e3)?;
        check::positive("crowded_rms", self.crowded_rms)?;
        if self.prescreen.enabled
            && self.prescreen.margin < self.regions.margin + self.blur.kernel().len() / 2 + 1
        {
            return Err(Error::invalid(
                "prescreen.margin",
                self.prescreen.margin,
                "at least regions.margin + blur radius + 1",
            ));
        }
        Ok(())
    }
}

/// The adaptive edge pipeline with all its scratch buffers.
#[derive(Debug)]
pub struct AdaptivePipeline {
    params: AdaptiveParams,
    prescreen: Prescreen,
    /// The work areas of the current search area (a reused allocation).
    work: Vec<Rect>,
    /// The Otsu background of each work area processed (a reused allocation).
    backgrounds: Vec<f64>,
    area: AreaStages,
    spot: SpotStages,
}

/// The per-work-area stages (Otsu, opening, blur, Canny, regions) with their
/// planes, reused from area to area.
#[derive(Debug)]
struct AreaStages {
    hist: Histogram,
    blur: GaussianBlur,
    canny: Canny,
    extractor: RegionExtractor,
    mask: Plane<u8>,
    tmp: Plane<u8>,
    edges: Plane<u8>,
    blurred: Plane<f32>,
    regions: Vec<Region>,
    /// Matched-filter mode, per candidate of the area: the largest blob
    /// meeting it `(area, region index)`.
    best_blob: Vec<(usize, usize)>,
    /// Per region of the area: it is the largest blob of some candidate.
    keep_blob: Vec<bool>,
}

/// The per-spot stages (sub-image, up-sampling, edge points, circle fit,
/// refinement, the Gaussian alternative) with their buffers, reused from spot
/// to spot.
#[derive(Debug)]
struct SpotStages {
    /// The label of the spots (the baselines reuse the pipeline).
    method: MethodKind,
    zernike: ZernikeDetector,
    fitter: RobustCircleFitter,
    disc: DiscFitter,
    gauss: GaussFitter,
    sub: Plane<f32>,
    up: Plane<f32>,
    mag: Plane<f32>,
    points: Vec<Point>,
    rejected: Vec<Point>,
    kept: Vec<Point>,
}

/// One search area as the prescreen left it: what every work area of it shares.
#[derive(Clone, Copy)]
struct Search {
    /// The search area (ROI or frame), frame coordinates.
    bounds: Rect,
    /// Saturation level of the frame, grey values.
    saturation: u32,
    /// The contrast an Otsu split and a blob's peak must reach.
    min_contrast: f64,
    /// Per-pixel noise of the search area (NaN without the prescreen).
    noise: f64,
    /// The prescreen ran in matched-filter mode: blobs must overlap a
    /// candidate of their work area.
    matched: bool,
}

/// The detector candidates of one work area (matched-filter mode).
#[derive(Clone, Copy)]
struct Candidates<'a> {
    /// Foreground boxes, frame coordinates.
    boxes: &'a [Rect],
    /// Per box, the detector's count of separate maxima.
    maxima: &'a [u32],
}

impl<'a> Candidates<'a> {
    /// The candidates of the prescreen's `index`-th work area.
    fn of(prescreen: &'a Prescreen, index: usize) -> Self {
        Candidates {
            boxes: prescreen.area_candidates(index),
            maxima: prescreen.area_candidate_maxima(index),
        }
    }

    /// The candidate boxes, each grown by 2 px: the Otsu blob and the smoothed
    /// foreground of a faint spot differ by a pixel or so.
    fn grown(&self) -> impl Iterator<Item = Rect> + 'a {
        self.boxes
            .iter()
            .map(|r| r.expand_clamped(2, usize::MAX >> 2, usize::MAX >> 2))
    }

    /// Whether `bbox` meets a (grown) candidate.
    fn overlaps(&self, bbox: Rect) -> bool {
        self.grown().any(|g| g.intersect(&bbox).is_some())
    }

    /// Whether `p` lies in a (grown) candidate.
    fn contain(&self, p: Point) -> bool {
        self.grown().any(|g| g.contains_point(p.x, p.y))
    }

    /// Whether `bbox` meets a (grown) candidate in which the detector's blend
    /// test found two or more maxima.
    fn blend(&self, bbox: Rect) -> bool {
        self.grown()
            .zip(self.maxima)
            .any(|(g, &m)| m >= 2 && g.intersect(&bbox).is_some())
    }
}

/// One work area as the per-spot stages see it: what the area stages found.
struct Area<'a> {
    /// The work area, frame coordinates.
    rect: Rect,
    /// Its Otsu split.
    otsu: OtsuResult,
    search: Search,
    /// Which blob owns each pixel of the work area (its local coordinates).
    owner: &'a Plane<u32>,
    /// The Canny edges of the work area.
    edges: &'a Plane<u8>,
    /// The blurred work area.
    blurred: &'a Plane<f32>,
    /// Matched-filter mode: the detector candidates of the area.
    candidates: Option<Candidates<'a>>,
}

impl Area<'_> {
    /// Whether frame pixel `(x, y)` lies in the work area and belongs to blob `label`.
    fn owns(&self, x: usize, y: usize, label: u32) -> bool {
        let wr = self.rect;
        wr.contains(x, y) && self.owner.get(x - wr.x, y - wr.y) == label
    }
}

/// Peak, flux, saturation and the weights of the fallback centroid over the
/// pixels a blob owns (background: its area's Otsu class-0 mean).
struct Blob {
    peak: f64,
    flux: f64,
    saturated: bool,
    cw: f64,
    cx: f64,
    cy: f64,
}

impl Blob {
    fn measure<P: Pixel>(view: &ImageView<'_, P>, region: &Region, area: &Area<'_>) -> Blob {
        let bg = area.otsu.background;
        let mut b = Blob {
            peak: f64::NEG_INFINITY,
            flux: 0.0,
            saturated: false,
            cw: 0.0,
            cx: 0.0,
            cy: 0.0,
        };
        for y in region.rect.y..region.rect.bottom() {
            let row = view.row(y);
            for x in region.rect.x..region.rect.right() {
                if !area.owns(x, y, region.label) {
                    continue;
                }
                let v = row[x].to_u32();
                b.saturated |= v >= area.search.saturation;
                let a = v as f64 - bg;
                b.peak = b.peak.max(a);
                b.flux += a;
                if a > 0.0 {
                    b.cw += a;
                    b.cx += a * x as f64;
                    b.cy += a * y as f64;
                }
            }
        }
        b
    }

    /// The intensity-weighted centroid, `None` without positive weight.
    fn centroid(&self) -> Option<Point> {
        (self.cw > 0.0).then(|| Point::new(self.cx / self.cw, self.cy / self.cw))
    }

    /// A spot of `method` with the blob's peak, flux and flags, no position yet.
    fn spot(&self, method: MethodKind, region: &Region) -> Spot {
        let mut spot = Spot::new(f64::NAN, f64::NAN, method);
        spot.peak = self.peak;
        spot.flux = self.flux;
        spot.flags.set_if(Flags::SATURATED, self.saturated);
        spot.flags.set_if(Flags::BORDER, region.clipped);
        spot
    }
}

/// `spot` at centroid `c`, with the radius of a disc of the blob's area.
fn at_centroid(mut spot: Spot, c: Point, region: &Region) -> Spot {
    spot.model = SpotModel::Centroid;
    spot.x = c.x;
    spot.y = c.y;
    spot.radius = (region.area as f64 / std::f64::consts::PI).sqrt();
    spot
}

/// The edge stages' answer for one spot, frame coordinates.
#[derive(Clone, Copy)]
struct EdgeSpot {
    center: Point,
    radius: f64,
    /// Centre uncertainty `(σ_x, σ_y)`.
    sigma: (f64, f64),
    /// RMS residual of the disc refinement, when it ran and succeeded.
    disc_rms: Option<f64>,
}

/// Which up-sampled samples belong to a region: those whose nearest original
/// pixel its blob owns.
struct Samples<'a> {
    area: &'a Area<'a>,
    /// The sub-image, frame coordinates.
    rect: Rect,
    /// The up-sampling factor.
    factor: usize,
    label: u32,
}

impl Samples<'_> {
    fn owned(&self, u: usize, v: usize) -> bool {
        // The original pixel nearest to up-sampled sample (u, v).
        let ri = self.factor;
        let x = self.rect.x + (u + ri / 2) / ri;
        let y = self.rect.y + (v + ri / 2) / ri;
        self.area.owns(x, y, self.label)
    }
}

/// The Gaussian alternative of one spot, frame coordinates.
struct GaussAlternative {
    center: Point,
    sigma: f64,
    std: (Option<f64>, Option<f64>),
    rms: f64,
    flags: Flags,
}

/// `spot` with the Gaussian's centre, σ as radius, uncertainties and flags
/// (plus `FALLBACK`: the paper's edge model did not produce it).
fn apply_gaussian(mut spot: Spot, g: &GaussAlternative) -> Spot {
    spot.model = SpotModel::Gaussian;
    spot.x = g.center.x;
    spot.y = g.center.y;
    spot.radius = g.sigma;
    spot.sigma_x = g.std.0;
    spot.sigma_y = g.std.1;
    spot.flags.insert(g.flags | Flags::FALLBACK);
    spot
}

impl AdaptivePipeline {
    /// A pipeline with validated parameters.
    pub fn new(params: AdaptiveParams) -> Result<Self, Error> {
        Self::with_method(params, MethodKind::Adaptive)
    }

    /// A pipeline whose spots are labelled `method` (the baselines reuse it).
    pub(crate) fn with_method(params: AdaptiveParams, method: MethodKind) -> Result<Self, Error> {
        params.validate()?;
        Ok(AdaptivePipeline {
            prescreen: Prescreen::with_params(&params.prescreen)?,
            work: Vec::new(),
            backgrounds: Vec::new(),
            area: AreaStages {
                hist: Histogram::new(),
                blur: GaussianBlur::new(&params.blur)?,
                canny: Canny::new(),
                extractor: RegionExtractor::new(),
                mask: Plane::new(),
                tmp: Plane::new(),
                edges: Plane::new(),
                blurred: Plane::new(),
                regions: Vec::new(),
                best_blob: Vec::new(),
                keep_blob: Vec::new(),
            },
            spot: SpotStages {
                method,
                zernike: ZernikeDetector::new(&params.zernike)?,
                fitter: RobustCircleFitter::new(),
                disc: DiscFitter::new(),
                gauss: GaussFitter::new(GaussFitParams::default())?,
                sub: Plane::new(),
                up: Plane::new(),
                mag: Plane::new(),
                points: Vec::new(),
                rejected: Vec::new(),
                kept: Vec::new(),
            },
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &AdaptiveParams {
        &self.params
    }

    /// Finds and locates the spots of `view` inside `roi` (the whole frame when
    /// `None`; an ROI partly outside the frame is clipped to it, one wholly
    /// outside is an error). Positions are in frame coordinates, sorted.
    pub fn process<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        roi: Option<Rect>,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let full = view.rect();
        let bounds = match roi {
            None => full,
            Some(r) => r.intersect(&full).ok_or(Error::RectOutOfBounds {
                rect: r,
                width: view.width(),
                height: view.height(),
            })?,
        };
        let mut det = Detections::empty(view.width(), view.height());
        det.roi = roi.map(|_| bounds);
        // The frame's level (declared or inferred on the whole view, not the
        // ROI), or the parameter clamped to the storage maximum.
        let depth = view.depth_with(self.params.saturation);
        let saturation = depth.saturation;
        det.depth = Some(depth);
        // The ROI given by the caller is the prediction (eq. 17).
        if let Some(r) = roi {
            record(&mut trace, |t| t.rois_predicted.push(r));
        }
        let search = self.screen(&view, bounds, saturation, &mut det, &mut trace);
        let mut backgrounds = std::mem::take(&mut self.backgrounds);
        backgrounds.clear();
        for wi in 0..self.work.len() {
            let wr = self.work[wi];
            self.process_area(
                &view,
                wr,
                wi,
                &search,
                &mut det,
                &mut backgrounds,
                &mut trace,
            )?;
        }
        if !backgrounds.is_empty() {
            det.background = crate::math::median_in_place(&mut backgrounds);
        }
        self.backgrounds = backgrounds;
        det.sort();
        record(&mut trace, |t| {
            record_measured_roi(t, &det, self.params.roi.expansion, &view)
        });
        Ok(det)
    }

    /// The prescreen: the work areas of `bounds` into `self.work`, and what
    /// they share. Without the prescreen, `bounds` is the one work area.
    fn screen<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        bounds: Rect,
        saturation: u32,
        det: &mut Detections,
        trace: &mut Option<&mut Trace>,
    ) -> Search {
        self.work.clear();
        if !self.params.prescreen.enabled {
            self.work.push(bounds);
            return Search {
                bounds,
                saturation,
                min_contrast: 0.0,
                noise: f64::NAN,
                matched: false,
            };
        }
        let s = self.prescreen.run(
            view,
            bounds,
            saturation,
            &self.params.prescreen,
            &mut self.work,
        );
        det.noise = Some(s.noise);
        record(trace, |t| {
            t.threshold(bounds, "prescreen_contrast", s.min_contrast);
            if s.active_tiles == 0 {
                t.notes.push(format!(
                    "no tile of {bounds} reaches contrast {:.1}: empty, flat or fully saturated area",
                    s.min_contrast
                ));
            }
        });
        Search {
            bounds,
            saturation,
            min_contrast: s.min_contrast,
            noise: s.noise,
            matched: s.matched,
        }
    }

    /// One work area: the area stages, every region through the spot stages,
    /// then (matched-filter mode) the candidates no region answered.
    #[allow(clippy::too_many_arguments)]
    fn process_area<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        wr: Rect,
        index: usize,
        search: &Search,
        det: &mut Detections,
        backgrounds: &mut Vec<f64>,
        trace: &mut Option<&mut Trace>,
    ) -> Result<(), Error> {
        let p = &self.params;
        let sub = view.sub_view(wr)?;
        let Some(otsu) = self.area.threshold(&sub, wr, search, p, trace) else {
            return Ok(());
        };
        backgrounds.push(otsu.background);
        self.area.mask_and_edges(&sub, wr, &otsu, p, trace);
        self.area.extract_regions(wr, search.bounds, p, trace);
        let candidates = search
            .matched
            .then(|| Candidates::of(&self.prescreen, index));
        if let Some(c) = &candidates {
            self.area.pick_largest_blobs(c);
        }
        let area = Area {
            rect: wr,
            otsu,
            search: *search,
            owner: self.area.extractor.owner(),
            edges: &self.area.edges,
            blurred: &self.area.blurred,
            candidates,
        };
        let first = det.spots.len();
        for (ri, region) in self.area.regions.iter().enumerate() {
            // A smaller blob of a candidate is a spot of its own only when it
            // is saturated (two close discs: the smoothing merges them into
            // one candidate) or the detector saw two maxima under the
            // candidate; otherwise it is a fragment of the same spot.
            let secondary =
                candidates.is_some_and(|c| !self.area.keep_blob[ri] && c.overlaps(region.bbox));
            if let Some(spot) = self.spot.locate(view, region, &area, p, trace)?
                && admit(&spot, region, secondary, &area, &det.spots[first..], trace)
            {
                det.spots.push(spot);
            }
        }
        if let Some(c) = candidates
            && p.gaussian_alternative
        {
            self.spot
                .orphan_candidates(view, &c, &area, p.regions.margin, first, det, trace);
        }
        Ok(())
    }

    fn locate_view(
        &mut self,
        frame: FrameView<'_>,
        roi: Option<Rect>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        match frame {
            FrameView::U8(v) => self.process(v, roi, trace),
            FrameView::U16(v) => self.process(v, roi, trace),
        }
    }
}

/// The measured ROI of eq. (18): the spot centres' box grown by `expansion`.
fn record_measured_roi<P: Pixel>(
    t: &mut Trace,
    det: &Detections,
    expansion: f64,
    view: &ImageView<'_, P>,
) {
    let d = expansion;
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for s in &det.spots {
        x0 = x0.min(s.x);
        y0 = y0.min(s.y);
        x1 = x1.max(s.x);
        y1 = y1.max(s.y);
    }
    if x0.is_finite() {
        let c = |v: f64| v.clamp(-1e12, 1e12) as i64;
        if let Some(r) = Rect::from_corners_clamped(
            c((x0 - d).floor()),
            c((y0 - d).floor()),
            c((x1 + d).ceil()),
            c((y1 + d).ceil()),
            view.width(),
            view.height(),
        ) {
            t.rois_measured.push(r);
        }
    }
}

/// Whether a located spot is reported. In matched-filter mode it is not
/// when it is an unsaturated fragment (`secondary`) beside the larger blob
/// of its candidate, lies off every candidate, or repeats a spot of the same
/// area (`earlier`).
fn admit(
    spot: &Spot,
    region: &Region,
    secondary: bool,
    area: &Area<'_>,
    earlier: &[Spot],
    trace: &mut Option<&mut Trace>,
) -> bool {
    let Some(c) = &area.candidates else {
        return true;
    };
    if secondary && !spot.flags.contains(Flags::SATURATED) && !c.blend(region.bbox) {
        record(trace, |t| {
            t.notes.push(format!(
                "blob {}: unsaturated fragment beside the larger blob of its matched-filter candidate, dropped",
                region.bbox
            ))
        });
        return false;
    }
    // A spot must lie on the detector's evidence: a faint star's Otsu blob
    // can be a noise patch beside it (the mask's threshold sits in the
    // noise), and its centroid or edge fit then lands pixels away. Such a
    // spot is dropped; the candidate gets its Gaussian fit instead
    // (`orphan_candidates`).
    if !c.contain(spot.center()) {
        record(trace, |t| {
            t.notes.push(format!(
                "blob {}: spot ({:.2}, {:.2}) outside every matched-filter candidate, dropped",
                region.bbox, spot.x, spot.y
            ))
        });
        return false;
    }
    // Noise can split a faint spot's Otsu mask into two blobs that both
    // lead to the same spot: keep the first.
    if earlier
        .iter()
        .any(|s| s.center().distance(spot.center()) < 1.0)
    {
        record(trace, |t| {
            t.notes.push(format!(
                "blob {}: same spot as an earlier blob of its area, dropped",
                region.bbox
            ))
        });
        return false;
    }
    true
}

impl AreaStages {
    /// Otsu's split of the work area `sub` (`None`: uniform, or — outside
    /// matched-filter mode — classes closer than the search's contrast).
    fn threshold<P: Pixel>(
        &mut self,
        sub: &ImageView<'_, P>,
        wr: Rect,
        search: &Search,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) -> Option<OtsuResult> {
        self.hist.build(sub, &p.otsu);
        let Some(o) = otsu(&self.hist) else {
            record(trace, |t| {
                t.notes
                    .push(format!("work area {wr}: uniform, no Otsu threshold"))
            });
            return None;
        };
        record(trace, |t| t.threshold(wr, "otsu", o.threshold));
        // (In matched-filter mode the detector has vouched for the area: a faint
        // spot's Otsu split may sit inside the background noise.)
        if !search.matched && o.foreground - o.background < search.min_contrast {
            record(trace, |t| {
                t.notes.push(format!(
                    "work area {wr}: Otsu classes {:.1} / {:.1} closer than the contrast {:.1}",
                    o.background, o.foreground, search.min_contrast
                ))
            });
            return None;
        }
        Some(o)
    }

    /// The Otsu mask (`v > g`) and its opening, the blurred area and its
    /// Canny edges.
    fn mask_and_edges<P: Pixel>(
        &mut self,
        sub: &ImageView<'_, P>,
        wr: Rect,
        o: &OtsuResult,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) {
        let g = o.threshold;
        self.mask.reset(wr.width, wr.height);
        for y in 0..wr.height {
            let src = sub.row(y);
            let dst = self.mask.row_mut(y);
            for (d, s) in dst.iter_mut().zip(src) {
                *d = (s.to_u32() as f64 > g) as u8;
            }
        }
        open(&mut self.mask, &p.morphology, &mut self.tmp);
        self.blur.apply(sub, &mut self.blurred);
        let th = p.canny.thresholds(o);
        self.canny
            .run(&self.blurred, p.canny.scale, th, &mut self.edges);
        record(trace, |t| {
            t.threshold(wr, "canny_low", th.low as f64);
            t.threshold(wr, "canny_high", th.high as f64);
            t.masks.push(Mask {
                rect: wr,
                bits: self.mask.data.iter().map(|&b| b != 0).collect(),
            });
            for y in 0..wr.height {
                for x in 0..wr.width {
                    if self.edges.get(x, y) != 0 {
                        t.canny_edges
                            .push(Point::new((x + wr.x) as f64, (y + wr.y) as f64));
                    }
                }
            }
        });
    }

    /// The blobs of the opened mask with their edges and padded sub-images
    /// (clipped to the search area `bounds`) into `self.regions`.
    fn extract_regions(
        &mut self,
        wr: Rect,
        bounds: Rect,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) {
        self.regions.clear();
        self.extractor.extract(
            &self.mask,
            &self.edges,
            (wr.x, wr.y),
            bounds,
            &p.regions,
            &mut self.regions,
        );
        record(trace, |t| {
            for s in &self.extractor.skipped {
                t.notes.push(match s {
                    Skipped::TooLarge(r) => {
                        format!("blob {r} larger than regions.max_size: skipped")
                    }
                    Skipped::TooMany(r) => format!("blob {r} beyond regions.max_regions: skipped"),
                });
            }
        });
    }

    /// Matched-filter mode, one spot per detector candidate: noise can split
    /// a faint spot's Otsu mask into several blobs, or add a small noise blob
    /// beside it. Each candidate keeps its largest blob; `keep_blob[ri]`: the
    /// region is the largest of at least one candidate it meets.
    fn pick_largest_blobs(&mut self, cands: &Candidates<'_>) {
        self.best_blob.clear();
        self.best_blob.resize(cands.boxes.len(), (0, usize::MAX));
        for (ri, region) in self.regions.iter().enumerate() {
            let g = region
                .bbox
                .expand_clamped(2, usize::MAX >> 2, usize::MAX >> 2);
            for (ci, c) in cands.boxes.iter().enumerate() {
                if c.intersect(&g).is_some() && region.area > self.best_blob[ci].0 {
                    self.best_blob[ci] = (region.area, ri);
                }
            }
        }
        self.keep_blob.clear();
        self.keep_blob.resize(self.regions.len(), false);
        for &(_, ri) in &self.best_blob {
            if ri != usize::MAX {
                self.keep_blob[ri] = true;
            }
        }
    }
}

impl SpotStages {
    /// One region through the spot stages: its spot, or `None` when it is
    /// not one.
    fn locate<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        region: &Region,
        area: &Area<'_>,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) -> Result<Option<Spot>, Error> {
        if let Some(c) = &area.candidates
            && !c.overlaps(region.bbox)
        {
            record(trace, |t| {
                t.notes.push(format!(
                    "blob {}: no matched-filter candidate under it, not a spot",
                    region.bbox
                ))
            });
            return Ok(None);
        }
        let blob = Blob::measure(view, region, area);
        if blob.peak < area.search.min_contrast {
            record(trace, |t| {
                t.notes.push(format!(
                    "blob {}: peak {:.1} below contrast {:.1}",
                    region.bbox, blob.peak, area.search.min_contrast
                ))
            });
            return Ok(None);
        }
        let Some(rect) = self.load_sub_image(view, region, area, p.source)? else {
            return Ok(None);
        };
        let r = p.upsample.factor;
        let to_frame = Transform::upsample(r).then(Transform::crop(rect.x, rect.y));
        if r > 1 {
            upsample_bilinear(&self.sub, r, &mut self.up);
        }
        let samples = Samples {
            area,
            rect,
            factor: r as usize,
            label: region.label,
        };
        let sobel_trace = self.edge_points(&samples, region, p, &to_frame, trace);
        let mut spot = blob.spot(self.method, region);
        let fit = self.fitter.fit(&self.points, &p.circle);
        record(trace, |t| {
            t.spot_regions.push(region.rect);
            t.sobel_edges.extend(sobel_trace.iter().copied());
            for (q, &k) in self.points.iter().zip(&self.fitter.keep) {
                let f = to_frame.apply(*q);
                if k {
                    t.subpixel_kept.push(f)
                } else {
                    t.subpixel_rejected.push(f)
                }
            }
            t.subpixel_rejected
                .extend(self.rejected.iter().map(|q| to_frame.apply(*q)));
        });
        let Some(fit) = fit else {
            return Ok(self.few_edge_points(view, region, area, &blob, spot, p, trace));
        };
        let edge = self.fit_shape(&fit, &to_frame, &mut spot, p, trace);
        let edge = self.refine(view, region, area, edge, &mut spot, p, trace);
        Ok(self.choose(view, region, area, &blob, spot, edge, p, trace))
    }

    /// The sub-image `s_i` of a region into `self.sub`, from the raw frame or
    /// the blurred work area; its rectangle (frame coordinates, top-left
    /// `P_b`), `None` when a blurred sub-image would be empty.
    fn load_sub_image<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        region: &Region,
        area: &Area<'_>,
        source: SubImageSource,
    ) -> Result<Option<Rect>, Error> {
        let wr = area.rect;
        match source {
            SubImageSource::Raw => {
                let rect = region.rect;
                self.sub.load(&view.sub_view(rect)?);
                Ok(Some(rect))
            }
            SubImageSource::Blurred => {
                let Some(rect) = region.rect.intersect(&wr) else {
                    return Ok(None);
                };
                let local = Rect::new(rect.x - wr.x, rect.y - wr.y, rect.width, rect.height);
                self.sub.load_rect(area.blurred, local);
                Ok(Some(rect))
            }
        }
    }

    /// The edge samples of the (up-sampled) sub-image the region owns and the
    /// Zernike sub-pixel edge point at each, into `self.points` (sub-image
    /// coordinates; with a trace, the rejected samples into
    /// `self.rejected`). Returns the Sobel samples in frame coordinates when
    /// tracing.
    fn edge_points(
        &mut self,
        samples: &Samples<'_>,
        region: &Region,
        p: &AdaptiveParams,
        to_frame: &Transform,
        trace: &mut Option<&mut Trace>,
    ) -> Vec<Point> {
        let min_step = p
            .zernike
            .min_step(samples.area.otsu.threshold, samples.area.otsu.background);
        self.points.clear();
        self.rejected.clear();
        let want_trace = trace.is_some();
        let mut sobel_trace = Vec::new();
        let up = if samples.factor > 1 {
            &self.up
        } else {
            &self.sub
        };
        let mut zernike_at = |u: usize, v: usize| match self.zernike.detect(up, u, v, min_step) {
            Ok(e) => self.points.push(Point::new(e.x, e.y)),
            Err(_) if want_trace => self.rejected.push(Point::new(u as f64, v as f64)),
            Err(_) => {}
        };
        match p.edges {
            EdgeSelector::MultiSobel => {
                let half = self.zernike.half();
                let max = gradient_magnitude(up, p.sobel.combine, &mut self.mag, half);
                let thr = p.sobel.absolute_threshold(max, samples.area.otsu.threshold);
                record(trace, |t| t.threshold(region.rect, "sobel", thr as f64));
                for v in half..up.height.saturating_sub(half) {
                    let mrow = self.mag.row(v);
                    for u in half..up.width.saturating_sub(half) {
                        if mrow[u] < thr || !(mrow[u] > 0.0) || !samples.owned(u, v) {
                            continue;
                        }
                        if want_trace {
                            sobel_trace.push(to_frame.apply(Point::new(u as f64, v as f64)));
                        }
                        zernike_at(u, v);
                    }
                }
            }
            EdgeSelector::Canny => {
                let (rect, wr, ri) = (samples.rect, samples.area.rect, samples.factor);
                for y in rect.y..rect.bottom() {
                    for x in rect.x..rect.right() {
                        if !wr.contains(x, y) || samples.area.edges.get(x - wr.x, y - wr.y) == 0 {
                            continue;
                        }
                        let (u, v) = ((x - rect.x) * ri, (y - rect.y) * ri);
                        if samples.owned(u, v) {
                            zernike_at(u, v);
                        }
                    }
                }
            }
        }
        sobel_trace
    }

    /// Too few edge points for a circle (or a degenerate set): the Gaussian
    /// fit when allowed and it succeeds, else the intensity-weighted centroid
    /// (`None` without positive weight).
    #[allow(clippy::too_many_arguments)]
    fn few_edge_points<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        region: &Region,
        area: &Area<'_>,
        blob: &Blob,
        mut spot: Spot,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) -> Option<Spot> {
        if p.gaussian_alternative
            && let Some(g) = self.gaussian(view, region, area)
        {
            record(trace, |t| {
                t.notes.push(format!(
                    "blob {}: {} edge points, Gaussian fit reported",
                    region.bbox,
                    self.points.len()
                ))
            });
            return Some(apply_gaussian(spot, &g));
        }
        spot.flags.insert(Flags::FEW_SAMPLES | Flags::FALLBACK);
        let c = blob.centroid()?;
        record(trace, |t| {
            t.notes.push(format!(
                "blob {}: {} edge points, centroid fallback",
                region.bbox,
                self.points.len()
            ))
        });
        Some(at_centroid(spot, c, region))
    }

    /// The fitted circle in frame coordinates (or, with
    /// [`ShapeFit::Ellipse`], the ellipse fitted to the points the circle fit
    /// kept), its flags on `spot` and its inflated uncertainty.
    fn fit_shape(
        &mut self,
        fit: &CircleFit,
        to_frame: &Transform,
        spot: &mut Spot,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) -> EdgeSpot {
        let scale = to_frame.scale();
        let mut center = to_frame.apply(fit.circle.center);
        let mut radius = to_frame.apply_length(fit.circle.radius);
        spot.flags.set_if(Flags::NOT_CONVERGED, !fit.converged);
        spot.flags
            .set_if(Flags::CROWDED, fit.rms * scale > p.crowded_rms);
        if p.shape == ShapeFit::Ellipse {
            self.kept.clear();
            self.kept.extend(
                self.points
                    .iter()
                    .zip(&self.fitter.keep)
                    .filter(|(_, k)| **k)
                    .map(|(q, _)| *q),
            );
            match fit_ellipse(&self.kept, p.circle.max_iterations) {
                Some(ef) => {
                    let e = to_frame.apply_ellipse(ef.ellipse);
                    center = e.center;
                    radius = (e.semi_major * e.semi_minor).sqrt();
                    spot.flags.set_if(Flags::NOT_CONVERGED, !ef.converged);
                    record(trace, |t| t.ellipses.push(e));
                }
                None => spot.flags.insert(Flags::FALLBACK),
            }
        }
        EdgeSpot {
            center,
            radius,
            sigma: (
                fit.sigma_x * scale * p.covariance_inflation,
                fit.sigma_y * scale * p.covariance_inflation,
            ),
            disc_rms: None,
        }
    }

    /// The disc-profile refinement on the raw pixels the blob owns (circle
    /// shape only, when enabled); a failed one keeps the circle and flags
    /// `FALLBACK`.
    #[allow(clippy::too_many_arguments)]
    fn refine<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        region: &Region,
        area: &Area<'_>,
        mut edge: EdgeSpot,
        spot: &mut Spot,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) -> EdgeSpot {
        spot.model = SpotModel::Circle;
        if p.shape != ShapeFit::Circle {
            return edge;
        }
        let (center, radius) = (edge.center, edge.radius);
        if p.refine.enabled {
            let init = Circle { center, radius };
            let include = |x: usize, y: usize| area.owns(x, y, region.label);
            match self.disc.fit(
                view,
                region.rect,
                include,
                init,
                area.otsu.background,
                area.search.saturation,
                &p.refine,
            ) {
                Some(df) => {
                    record(trace, |t| {
                        t.notes.push(format!(
                            "spot at ({:.3}, {:.3}): disc refinement moved it by ({:+.4}, {:+.4}), R = {:.3}, σ = {:.3}",
                            center.x,
                            center.y,
                            df.center.x - center.x,
                            df.center.y - center.y,
                            df.radius,
                            df.edge_sigma
                        ))
                    });
                    edge = EdgeSpot {
                        center: df.center,
                        radius: df.radius,
                        sigma: (df.sigma_x, df.sigma_y),
                        disc_rms: Some(df.rms),
                    };
                    spot.flags.set_if(Flags::NOT_CONVERGED, !df.converged);
                    spot.model = SpotModel::ClippedDisc;
                }
                None => {
                    spot.flags.insert(Flags::FALLBACK);
                    record(trace, |t| {
                        t.notes.push(format!(
                            "spot at ({:.3}, {:.3}): disc refinement failed, circle kept",
                            center.x, center.y
                        ))
                    });
                }
            }
        }
        record(trace, |t| {
            t.circles.push(Circle {
                center: edge.center,
                radius: edge.radius,
            })
        });
        edge
    }

    /// The reported spot: the Gaussian alternative for an unsaturated spot
    /// when it fits better (or the edge result is implausible), the centroid
    /// for an edge centre outside the blob, else the edge result.
    #[allow(clippy::too_many_arguments)]
    fn choose<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        region: &Region,
        area: &Area<'_>,
        blob: &Blob,
        mut spot: Spot,
        edge: EdgeSpot,
        p: &AdaptiveParams,
        trace: &mut Option<&mut Trace>,
    ) -> Option<Spot> {
        let EdgeSpot {
            center,
            radius,
            sigma,
            disc_rms,
        } = edge;
        // An unsaturated spot may have no edge at all (a Gaussian star or
        // beam): compare with the Gaussian model and keep the better fit.
        let bx = region
            .bbox
            .expand_clamped(1, usize::MAX >> 2, usize::MAX >> 2);
        let plausible = center.is_finite()
            && radius.is_finite()
            && (!p.center_check || bx.contains_point(center.x, center.y));
        if p.gaussian_alternative
            && !blob.saturated
            && let Some(g) = self.gaussian(view, region, area)
            && (!plausible || disc_rms.is_none_or(|d| g.rms < d))
        {
            record(trace, |t| {
                t.notes.push(format!(
                    "spot at ({:.3}, {:.3}): unsaturated, Gaussian fit (RMS residual {:.2}) beats the disc ({}), Gaussian reported",
                    center.x,
                    center.y,
                    g.rms,
                    disc_rms.map_or("refinement failed".to_string(), |d| format!("{d:.2}"))
                ))
            });
            return Some(apply_gaussian(spot, &g));
        }
        if !plausible {
            // The edge stages put the centre outside the blob (noisy edges,
            // a partial arc): the intensity-weighted centroid instead.
            let c = blob.centroid().filter(|_| p.center_check)?;
            record(trace, |t| {
                t.notes.push(format!(
                    "blob {}: edge-fit centre ({:.2}, {:.2}) outside the blob, centroid fallback",
                    region.bbox, center.x, center.y
                ))
            });
            spot.flags.insert(Flags::FALLBACK);
            return Some(at_centroid(spot, c, region));
        }
        spot.x = center.x;
        spot.y = center.y;
        spot.radius = radius;
        spot.sigma_x = Some(sigma.0);
        spot.sigma_y = Some(sigma.1);
        Some(spot)
    }

    /// The pixel-integrated Gaussian fit of a region's sub-image (frame
    /// coordinates), `None` when it fails or lands outside the blob's box.
    fn gaussian<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        region: &Region,
        area: &Area<'_>,
    ) -> Option<GaussAlternative> {
        let sub = view.sub_view(region.rect).ok()?;
        let ctx = SpotContext {
            background: f64::NAN,
            gradient_x: 0.0,
            gradient_y: 0.0,
            noise: area.search.noise,
            saturation: area.search.saturation,
        };
        let fit = self.gauss.fit(sub, &ctx, None).ok()?;
        let to_frame = Transform::crop(region.rect.x, region.rect.y);
        let c = to_frame.apply(Point::new(fit.x, fit.y));
        let dof = fit.pixels_used.saturating_sub(5).max(1) as f64;
        let inside = region
            .bbox
            .expand_clamped(1, usize::MAX >> 2, usize::MAX >> 2)
            .contains_point(c.x, c.y);
        (c.is_finite() && inside).then(|| GaussAlternative {
            center: c,
            sigma: fit.sigma,
            std: (fit.std_x, fit.std_y),
            rms: (fit.chi2 / dof).sqrt(),
            flags: fit.flags,
        })
    }

    /// Matched-filter mode: a detector candidate without an accepted spot in
    /// its box (no blob of the opened Otsu mask met it — a faint star of a few
    /// pixels vanishes in the 3×3 opening or under the blob-area floor — or its
    /// blob's spot landed off the candidate and was dropped) is still a spot.
    /// It gets the Gaussian fit of its box grown by the region margin (flag
    /// `FALLBACK`); nothing when the fit fails.
    #[allow(clippy::too_many_arguments)]
    fn orphan_candidates<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        cands: &Candidates<'_>,
        area: &Area<'_>,
        region_margin: usize,
        first: usize,
        det: &mut Detections,
        trace: &mut Option<&mut Trace>,
    ) {
        let margin = region_margin.max(3);
        for &c in cands.boxes {
            let grown = c.expand_clamped(1, usize::MAX >> 2, usize::MAX >> 2);
            if det.spots[first..]
                .iter()
                .any(|s| grown.contains_point(s.x, s.y))
            {
                continue;
            }
            // The box grown by the region margin; when a brighter neighbour
            // inside that window pulls the fit away, a tighter window of 2 px
            // (a faint star of σ ≈ 0.6 px still has 7×7 pixels).
            let mut fitted = None;
            for m in [margin, 2] {
                let full = c.expand_clamped(m, usize::MAX >> 2, usize::MAX >> 2);
                let Some(rect) = full.intersect(&area.search.bounds) else {
                    continue;
                };
                let region = Region {
                    label: 0,
                    bbox: c,
                    rect,
                    area: c.area(),
                    edge_pixels: 0,
                    clipped: rect != full,
                };
                if let Some(g) = self.gaussian(view, &region, area) {
                    fitted = Some((region, g));
                    break;
                }
            }
            let Some((region, g)) = fitted else {
                record(trace, |t| {
                    t.notes.push(format!(
                        "candidate {c}: no blob and no Gaussian fit, not a spot"
                    ))
                });
                continue;
            };
            let bg = area.otsu.background;
            let (mut peak, mut flux, mut sat) = (f64::NEG_INFINITY, 0.0, false);
            for y in c.y..c.bottom() {
                for &v in &view.row(y)[c.x..c.right()] {
                    let v = v.to_u32();
                    sat |= v >= area.search.saturation;
                    peak = peak.max(v as f64 - bg);
                    flux += v as f64 - bg;
                }
            }
            let mut spot = Spot::new(f64::NAN, f64::NAN, self.method);
            spot.peak = peak;
            spot.flux = flux;
            spot.flags.set_if(Flags::SATURATED, sat);
            spot.flags.set_if(Flags::BORDER, region.clipped);
            record(trace, |t| {
                t.spot_regions.push(region.rect);
                t.notes.push(format!(
                    "candidate {c}: no blob survived the opening, Gaussian fit reported"
                ))
            });
            det.spots.push(apply_gaussian(spot, &g));
        }
    }
}

impl Locator for AdaptivePipeline {
    fn kind(&self) -> MethodKind {
        self.spot.method
    }

    fn locate(
        &mut self,
        frame: FrameView<'_>,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let mut found = self.locate_view(frame, None, trace.as_deref_mut())?;
        let full = Rect::full(frame.width(), frame.height());
        apply_border_contract(&mut found, full, trace);
        Ok(found)
    }

    /// Searches `roi` (clipped to the frame) directly, with no crop and
    /// re-map: positions are in frame coordinates, and spots whose padded
    /// sub-image is cut by the ROI are flagged `BORDER`.
    fn locate_in(
        &mut self,
        frame: FrameView<'_>,
        roi: Rect,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let area = clip_roi(roi, frame.width(), frame.height())?;
        let mut found = self.locate_view(frame, Some(area), trace.as_deref_mut())?;
        apply_border_contract(&mut found, area, trace);
        Ok(found)
    }
}

#[cfg(test)]
mod tests;
