//! The baseline locators: a full-frame [`detector`](crate::detect::detector)
//! feeding cut-outs to the per-spot estimators of [`crate::baselines`].
//!
//! * [`CentroidLocator`] (`--method centroid`): detector → intensity-weighted
//!   centroid of each cut-out. The classic baseline, biased (see
//!   [`crate::baselines::centroid`](mod@crate::baselines::centroid)).
//! * [`GaussLocator`] (`--method gauss`): detector → pixel-integrated Gaussian
//!   least-squares fit of each cut-out, saturated pixels censored, falling
//!   back to the centroid (flag `FALLBACK`) when a fit fails. Reaches the
//!   Cramér–Rao bound for Gaussian spots.
//!
//! (Paper 1's third baseline, the traditional Zernike method, `--method
//! zernike`, is not detector-fed: it is the adaptive pipeline configured with
//! step-model Zernike edges and a least-squares circle,
//! [`crate::adaptive::traditional::TraditionalZernike`].)
//!
//! Both are generic over the pixel type inside and take any [`FrameView`];
//! both own their buffers (detector, fitter) and are reused across frames.
//! With the `rayon` feature the Gaussian fits of a frame with at least 64
//! candidates run in parallel, one fitter per worker (a frame of 1000 spots is
//! tens of milliseconds of fitting; fewer spots stay on the calling thread).

use crate::baselines::centroid::WeightedCentroidParams;
use crate::baselines::centroid::centroid;
use crate::baselines::context::SpotContext;
use crate::baselines::gauss::{GaussFitParams, GaussFitter, GaussModel, Uncertainty, Weighting};
use crate::detect::cutout::Candidate;
use crate::detect::detector::{DetectionStats, Detector, DetectorParams};
use crate::error::Error;
use crate::geom::{Rect, Transform};
use crate::image::{FrameView, ImageView, Pixel, check_saturation};
use crate::locator::{Locator, apply_border_contract};
use crate::spot::MethodKind;
use crate::spot::{Detections, Flags, Spot};
use crate::trace::Trace;

/// Parameters of [`CentroidLocator`].
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct CentroidParams {
    /// The full-frame detector.
    pub detector: DetectorParams,
    /// Saturation level in DN (pixels `>=` it are saturated), 1..=65535,
    /// clamped to an 8-bit frame's 255; `None` = the frame's own level
    /// ([`crate::image::SignalDepth`]: declared by the file, else inferred).
    pub saturation: Option<u32>,
    /// The centroid estimator (background handling, threshold).
    pub centroid: WeightedCentroidParams,
}

impl CentroidParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        self.detector.validate()?;
        check_saturation("saturation", self.saturation)?;
        self.centroid.validate()
    }
}

/// Parameters of [`GaussLocator`].
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct GaussParams {
    /// The full-frame detector.
    pub detector: DetectorParams,
    /// Circular `(x, y, A, b, σ)` or elliptical model. Default circular.
    pub model: GaussModel,
    /// Saturation level in DN, 1..=65535 (clamped to an 8-bit frame's 255);
    /// `None` = the frame's own level ([`crate::image::SignalDepth`]).
    /// Saturated pixels are censored from the fit.
    pub saturation: Option<u32>,
    /// Largest number of Levenberg–Marquardt iterations per fit. Default 100.
    pub max_iterations: usize,
    /// Pixel weights (uniform, or Poisson + read noise). Default uniform.
    pub weighting: Weighting,
    /// Covariance scaling for `sigma_x`, `sigma_y`. Default residual variance.
    pub uncertainty: Uncertainty,
    /// Exclude saturated pixels from the fit. Default true.
    pub censor_saturated: bool,
    /// The centroid used when a fit fails (reported with `FALLBACK`).
    pub fallback: WeightedCentroidParams,
}

impl Default for GaussParams {
    fn default() -> Self {
        let fit = GaussFitParams::default();
        GaussParams {
            detector: DetectorParams::default(),
            model: fit.model,
            saturation: None,
            max_iterations: fit.max_iterations,
            weighting: fit.weighting,
            uncertainty: fit.uncertainty,
            censor_saturated: fit.censor_saturated,
            fallback: WeightedCentroidParams::default(),
        }
    }
}

impl GaussParams {
    /// The per-spot fit parameters these translate to.
    pub fn fit_params(&self) -> GaussFitParams {
        GaussFitParams {
            model: self.model,
            max_iterations: self.max_iterations,
            weighting: self.weighting,
            uncertainty: self.uncertainty,
            censor_saturated: self.censor_saturated,
            ..GaussFitParams::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        self.detector.validate()?;
        check_saturation("saturation", self.saturation)?;
        self.fit_params().validate()?;
        self.fallback.validate()
    }
}

/// `--method centroid`: full-frame detector + intensity-weighted centroid.
#[derive(Debug)]
pub struct CentroidLocator {
    params: CentroidParams,
    detector: Detector,
}

impl CentroidLocator {
    /// Validates the parameters and builds the locator.
    pub fn new(params: CentroidParams) -> Result<Self, Error> {
        params.validate()?;
        let detector = Detector::new(params.detector.clone())?;
        Ok(CentroidLocator { params, detector })
    }

    /// The parameters.
    pub fn params(&self) -> &CentroidParams {
        &self.params
    }

    /// The detector, with the last frame's statistics and candidates.
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    fn run<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        mut trace: Option<&mut Trace>,
    ) -> Detections {
        let depth = view.depth_with(self.params.saturation);
        let sat = depth.saturation;
        self.detector.detect(view, sat, trace.as_deref_mut());
        let stats = self.detector.stats();
        let mut out = frame_detections(view.width(), view.height(), &stats);
        out.depth = Some(depth);
        for cand in self.detector.candidates() {
            let Ok(sub) = view.sub_view(cand.cutout) else {
                continue;
            };
            let ctx = SpotContext {
                background: cand.background,
                gradient_x: cand.gradient_x,
                gradient_y: cand.gradient_y,
                noise: stats.noise,
                saturation: sat,
            };
            match centroid_spot(sub, &ctx, &self.params.centroid, cand, MethodKind::Centroid) {
                Some(s) => out.spots.push(s),
                None => note(
                    &mut trace,
                    cand,
                    "centroid: no signal above the background in the cut-out",
                ),
            }
        }
        out.sort();
        out
    }
}

impl Locator for CentroidLocator {
    fn kind(&self) -> MethodKind {
        MethodKind::Centroid
    }

    fn locate(
        &mut self,
        frame: FrameView<'_>,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let mut found = match frame {
            FrameView::U8(v) => self.run(v, trace.as_deref_mut()),
            FrameView::U16(v) => self.run(v, trace.as_deref_mut()),
        };
        let full = Rect::full(frame.width(), frame.height());
        apply_border_contract(&mut found, full, trace);
        Ok(found)
    }
}

/// `--method gauss`: full-frame detector + pixel-integrated Gaussian fit.
#[derive(Debug)]
pub struct GaussLocator {
    params: GaussParams,
    detector: Detector,
    fitter: GaussFitter,
    /// One fitter per worker for the parallel path.
    #[cfg(feature = "rayon")]
    pool: Vec<GaussFitter>,
}

impl GaussLocator {
    /// Validates the parameters and builds the locator.
    pub fn new(params: GaussParams) -> Result<Self, Error> {
        params.validate()?;
        let detector = Detector::new(params.detector.clone())?;
        let fitter = GaussFitter::new(params.fit_params())?;
        Ok(GaussLocator {
            params,
            detector,
            fitter,
            #[cfg(feature = "rayon")]
            pool: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &GaussParams {
        &self.params
    }

    /// The detector, with the last frame's statistics and candidates.
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    fn run<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        mut trace: Option<&mut Trace>,
    ) -> Detections {
        let depth = view.depth_with(self.params.saturation);
        let sat = depth.saturation;
        self.detector.detect(view, sat, trace.as_deref_mut());
        let stats = self.detector.stats();
        let mut out = frame_detections(view.width(), view.height(), &stats);
        out.depth = Some(depth);
        let want_notes = trace.is_some();
        let cands = self.detector.candidates();
        #[cfg(feature = "rayon")]
        {
            // Across spots, when there are enough of them to amortise waking the
            // workers (~0.1 ms): each worker owns a fitter from the pool.
            let threads = rayon::current_num_threads();
            if threads > 1 && cands.len() >= PARALLEL_MIN_SPOTS {
                use rayon::prelude::*;
                let fit_params = self.params.fit_params();
                while self.pool.len() < threads {
                    // Same parameters as `self.fitter`, validated in `new`.
                    match GaussFitter::new(fit_params.clone()) {
                        Ok(f) => self.pool.push(f),
                        Err(_) => break,
                    }
                }
                let chunk = cands.len().div_ceil(self.pool.len().max(1));
                let fallback = &self.params.fallback;
                let parts: Vec<(Vec<Spot>, Vec<String>)> = cands
                    .par_chunks(chunk)
                    .zip(self.pool.par_iter_mut())
                    .map(|(part, fitter)| {
                        let (mut spots, mut notes) = (Vec::with_capacity(part.len()), Vec::new());
                        for cand in part {
                            fit_candidate(
                                fitter, view, cand, &stats, sat, fallback, want_notes, &mut spots,
                                &mut notes,
                            );
                        }
                        (spots, notes)
                    })
                    .collect();
                for (spots, notes) in parts {
                    out.spots.extend(spots);
                    if let Some(t) = trace.as_deref_mut() {
                        t.notes.extend(notes);
                    }
                }
                out.sort();
                return out;
            }
        }
        let mut notes = Vec::new();
        for cand in cands {
            fit_candidate(
                &mut self.fitter,
                view,
                cand,
                &stats,
                sat,
                &self.params.fallback,
                want_notes,
                &mut out.spots,
                &mut notes,
            );
        }
        if let Some(t) = trace {
            t.notes.extend(notes);
        }
        out.sort();
        out
    }
}

/// Below this many candidates in a frame the fits run on the calling thread.
#[cfg(feature = "rayon")]
const PARALLEL_MIN_SPOTS: usize = 64;

/// Fits one candidate (falling back to the centroid) and appends the spot.
fn fit_candidate<P: Pixel>(
    fitter: &mut GaussFitter,
    view: ImageView<'_, P>,
    cand: &Candidate,
    stats: &DetectionStats,
    sat: u32,
    fallback: &WeightedCentroidParams,
    want_notes: bool,
    spots: &mut Vec<Spot>,
    notes: &mut Vec<String>,
) {
    let Ok(sub) = view.sub_view(cand.cutout) else {
        return;
    };
    let ctx = SpotContext {
        background: cand.background,
        gradient_x: cand.gradient_x,
        gradient_y: cand.gradient_y,
        noise: stats.noise,
        saturation: sat,
    };
    let to_frame = Transform::crop(cand.cutout.x, cand.cutout.y);
    match fitter.fit(sub, &ctx, None) {
        Ok(fit) => {
            let c = to_frame.apply(crate::geom::Point::new(fit.x, fit.y));
            let mut s = Spot::new(c.x, c.y, MethodKind::Gauss);
            s.radius = to_frame.apply_length(fit.sigma);
            s.peak = cand.peak as f64 - fit.background;
            s.flux = fit.flux;
            s.sigma_x = fit.std_x;
            s.sigma_y = fit.std_y;
            s.flags = cand.flags | fit.flags;
            spots.push(s);
        }
        Err(e) => {
            if want_notes {
                notes.push(format!(
                    "gauss: fit of the spot in {} failed ({e}); centroid fallback",
                    cand.cutout
                ));
            }
            match centroid_spot(sub, &ctx, fallback, cand, MethodKind::Gauss) {
                Some(mut s) => {
                    s.flags.insert(Flags::FALLBACK);
                    spots.push(s);
                }
                None => {
                    if want_notes {
                        notes.push(format!(
                            "gauss: fit and centroid fallback both failed (cut-out {}, dropped)",
                            cand.cutout
                        ));
                    }
                }
            }
        }
    }
}

impl Locator for GaussLocator {
    fn kind(&self) -> MethodKind {
        MethodKind::Gauss
    }

    fn locate(
        &mut self,
        frame: FrameView<'_>,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let mut found = match frame {
            FrameView::U8(v) => self.run(v, trace.as_deref_mut()),
            FrameView::U16(v) => self.run(v, trace.as_deref_mut()),
        };
        let full = Rect::full(frame.width(), frame.height());
        apply_border_contract(&mut found, full, trace);
        Ok(found)
    }
}

fn frame_detections(width: usize, height: usize, stats: &DetectionStats) -> Detections {
    let mut d = Detections::empty(width, height);
    d.background = Some(stats.background);
    d.noise = Some(stats.noise);
    d
}

fn note(trace: &mut Option<&mut Trace>, cand: &Candidate, what: &str) {
    if let Some(t) = trace.as_deref_mut() {
        t.notes
            .push(format!("{what} (cut-out {}, dropped)", cand.cutout));
    }
}

fn centroid_spot<P: Pixel>(
    sub: ImageView<'_, P>,
    ctx: &SpotContext,
    params: &WeightedCentroidParams,
    cand: &Candidate,
    method: MethodKind,
) -> Option<Spot> {
    let est = centroid(sub, ctx, params)?;
    let to_frame = Transform::crop(cand.cutout.x, cand.cutout.y);
    let c = to_frame.apply(crate::geom::Point::new(est.x, est.y));
    let mut s = Spot::new(c.x, c.y, method);
    s.radius = to_frame.apply_length(est.rms_radius);
    s.peak = est.peak;
    s.flux = est.flux;
    s.sigma_x = est.sigma_x;
    s.sigma_y = est.sigma_y;
    s.flags = cand.flags;
    s.flags.set_if(Flags::SATURATED, est.saturated > 0);
    s.flags.set_if(Flags::FEW_SAMPLES, est.pixels_used < 3);
    Some(s)
}

#[cfg(test)]
mod tests;
