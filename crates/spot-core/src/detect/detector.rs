//! The full-frame detector that feeds cut-outs to the per-spot estimators: the
//! stages of this module's siblings, composed. Cheapest rejection first:
//!
//! 1. **Background mesh** ([`super::background`]) — σ-clipped cell medians,
//!    interpolated bilinearly, so gradients and vignetting cancel.
//! 2. **Noise** ([`super::noise`]) — robust σ of the background-subtracted and of
//!    the smoothed frame on a sparse grid.
//! 3. **Matched smoothing** ([`super::smooth`]) — a separable binomial kernel
//!    (default 7 taps, σ ≈ 1.22 px) in exact integer arithmetic, streamed row by
//!    row (no full-frame smoothed copy).
//! 4. **Threshold** ([`super::threshold`]) — `k·σ_smoothed` above the local
//!    background, default `k = 6`, into runs of foreground pixels.
//! 5. **Connected components** ([`super::components`]) — 8-connected, with area
//!    limits and hot-pixel rejection.
//! 6. **Cut-outs** ([`super::cutout`]) — the window handed to an estimator, the
//!    background plane over it, `BORDER` and overlap `CROWDED` flags.
//! 7. **Blends** ([`super::blend`]) — two maxima separated by a dip flag a
//!    component `CROWDED`.
//!
//! Each stage has its own parameters (a field of [`DetectorParams`], dotted keys
//! `detector.<stage>.<field>`). A [`Detector`] owns every buffer and is reused
//! across frames: the steady state allocates nothing (the candidate and run
//! vectors keep their capacity).

use crate::detect::background::{BackgroundMesh, BackgroundMeshParams};
use crate::detect::blend::{BlendParams, BlendTest};
use crate::detect::components::{
    Component, ComponentLabels, ComponentParams, is_hot, spot_beside_hot_peak,
};
use crate::detect::cutout::{Candidate, CutoutParams, background_plane, flag_overlaps};
use crate::detect::noise::NoiseSampler;
use crate::detect::smooth::{Smoother, SmoothingParams};
use crate::detect::threshold::{ThresholdParams, Thresholder};
use crate::error::Error;
use crate::geom::Rect;
use crate::image::{ImageView, Pixel};
use crate::spot::Flags;
use crate::trace::{Mask, Trace};

/// Parameters of the full-frame detector, one group per stage. Neither paper
/// specifies a full-frame detector for its baselines; the defaults work on
/// frames never seen (8/12/16-bit, any background, gradients, vignetting, hot
/// pixels, noise 1–1000 DN).
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct DetectorParams {
    /// The background mesh.
    pub background: BackgroundMeshParams,
    /// The matched filter.
    pub smoothing: SmoothingParams,
    /// The `k·σ` threshold.
    pub threshold: ThresholdParams,
    /// Area limits and hot-pixel rejection of the components.
    pub components: ComponentParams,
    /// The cut-out around each component.
    pub cutout: CutoutParams,
    /// The blend test.
    pub blend: BlendParams,
}

impl DetectorParams {
    /// Checks every stage's fields.
    pub fn validate(&self) -> Result<(), Error> {
        self.background.validate()?;
        self.smoothing.validate()?;
        self.threshold.validate()?;
        self.components.validate()?;
        self.cutout.validate()?;
        self.blend.validate()
    }
}

/// What the detector measured on the last frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DetectionStats {
    /// Median of the background mesh, DN.
    pub background: f64,
    /// Robust per-pixel noise σ of the background-subtracted frame, DN.
    pub noise: f64,
    /// Robust noise σ of the smoothed frame, DN.
    pub smoothed_noise: f64,
    /// Median of (smoothed frame − mesh background), DN: ≈ 0 for symmetric
    /// noise, positive for skewed noise (clipped black level). Added to the
    /// threshold.
    pub smoothed_offset: f64,
    /// Threshold above the local background applied to the smoothed frame, DN.
    pub threshold: f64,
    /// Quantisation step of the data (a power of two), DN.
    pub quantum: u32,
    /// Components before any rejection.
    pub components: usize,
    /// Components dropped as hot pixels.
    pub hot_pixels: usize,
    /// Components dropped for their area (too small or too large).
    pub area_rejected: usize,
}

/// The full-frame detector (see the [module docs](self)). Reuse one object
/// across frames: it owns every buffer.
#[derive(Clone, Debug)]
pub struct Detector {
    params: DetectorParams,
    mesh: BackgroundMesh,
    noise: NoiseSampler,
    smoother: Smoother,
    threshold: Thresholder,
    labels: ComponentLabels,
    blend: BlendTest,
    candidates: Vec<Candidate>,
    stats: DetectionStats,
    width: usize,
    height: usize,
}

impl Detector {
    /// A detector with validated parameters.
    pub fn new(params: DetectorParams) -> Result<Self, Error> {
        params.validate()?;
        Ok(Detector {
            params,
            mesh: BackgroundMesh::default(),
            noise: NoiseSampler::default(),
            smoother: Smoother::default(),
            threshold: Thresholder::default(),
            labels: ComponentLabels::default(),
            blend: BlendTest::default(),
            candidates: Vec::new(),
            stats: DetectionStats::default(),
            width: 0,
            height: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// What was measured on the last frame.
    pub fn stats(&self) -> DetectionStats {
        self.stats
    }

    /// The candidates of the last frame.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates
    }

    /// The interpolated background of the last frame at `(x, y)` (frame pixel
    /// coordinates), DN. NaN before the first frame.
    pub fn background_at(&self, x: f64, y: f64) -> f64 {
        self.mesh.at(x, y)
    }

    /// Detects the spots of `view` (saturation level `saturation`, DN) and
    /// returns the candidates, sorted in reading order of their bounding boxes.
    pub fn detect<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        saturation: u32,
        mut trace: Option<&mut Trace>,
    ) -> &[Candidate] {
        self.width = view.width();
        self.height = view.height();
        self.candidates.clear();
        self.stats = DetectionStats::default();
        self.measure(view);
        let t = self.stats.threshold;
        if let Some(tr) = trace.as_deref_mut() {
            let full = view.rect();
            tr.threshold(full, "detect", t);
            tr.threshold(full, "background", self.stats.background);
            tr.threshold(full, "noise", self.stats.noise);
            tr.threshold(full, "noise_smoothed", self.stats.smoothed_noise);
        }
        let taps = self.params.smoothing.taps;
        let offset = self.stats.smoothed_offset;
        self.threshold
            .stream(view, &self.mesh, &mut self.smoother, taps, t, offset);
        self.labels
            .label(self.threshold.runs(), view, &self.mesh, saturation);
        self.stats.components = self.labels.components().len();
        self.finish(view, trace);
        if !self.candidates.is_empty() {
            // Re-measured without the spots' cut-outs.
            let cutouts = self.candidates.iter().map(|c| c.cutout);
            let quantum = self.stats.quantum;
            self.stats.noise = self.noise.raw_sigma(cutouts, quantum, self.stats.noise);
        }
        &self.candidates
    }

    /// Stages 1–2 and the threshold level: background mesh, quantisation step,
    /// noise of the raw and the smoothed frame, `T`.
    fn measure<P: Pixel>(&mut self, view: ImageView<'_, P>) {
        let (quantum, background) = self.mesh.fill(view, &self.params.background);
        self.stats.quantum = quantum;
        self.stats.background = background;
        let taps = self.params.smoothing.taps;
        let (offset, smoothed) = self
            .noise
            .sample(view, &self.mesh, &mut self.smoother, taps);
        self.stats.smoothed_noise = smoothed;
        self.stats.smoothed_offset = offset;
        self.stats.noise = self
            .noise
            .raw_sigma(std::iter::empty(), quantum, self.stats.noise);
        self.stats.threshold = self.params.threshold.level(smoothed, quantum);
    }

    /// Rejection, flags and cut-outs of the labelled components.
    fn finish<P: Pixel>(&mut self, view: ImageView<'_, P>, mut trace: Option<&mut Trace>) {
        for ci in 0..self.labels.components().len() {
            let mut c = self.labels.components()[ci];
            if self.rejected(view, &mut c, trace.as_deref_mut()) {
                continue;
            }
            let cand = self.candidate(view, &c);
            if let Some(t) = trace.as_deref_mut() {
                t.spot_regions.push(cand.cutout);
                t.masks.push(self.mask(ci, cand.bbox));
            }
            self.candidates.push(cand);
        }
        self.candidates.sort_by_key(|c| (c.bbox.y, c.bbox.x));
        flag_overlaps(&mut self.candidates, self.params.cutout.max_margin);
    }

    /// Whether component `c` is dropped for its area or as a hot pixel
    /// (counted in the stats, noted in the trace). A component whose peak is
    /// a hot pixel but which holds a spot beside it is kept, its peak moved to
    /// the spot.
    fn rejected<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        c: &mut Component,
        trace: Option<&mut Trace>,
    ) -> bool {
        let p = &self.params.components;
        if !p.area_kept(c.area) {
            self.stats.area_rejected += 1;
            if c.area > p.max_area
                && let Some(t) = trace
            {
                t.notes.push(format!(
                    "detector: component at ({}, {})–({}, {}) of {} px exceeds max_area {}",
                    c.x0, c.y0, c.x1, c.y1, c.area, p.max_area
                ));
            }
            return true;
        }
        let bg_peak = self.mesh.at(c.peak_x as f64, c.peak_y as f64);
        if p.hot_pixel_ratio > 0.0 && is_hot(view, c, bg_peak, p.hot_pixel_ratio, self.stats.noise)
        {
            let mesh = &self.mesh;
            let bg = |x: usize, y: usize| mesh.at(x as f64, y as f64);
            if let Some((v, x, y)) =
                spot_beside_hot_peak(view, c, bg, p.hot_pixel_ratio, self.stats.noise)
            {
                (c.peak, c.peak_x, c.peak_y) = (v, x, y);
                return false;
            }
            self.stats.hot_pixels += 1;
            if let Some(t) = trace {
                t.notes.push(format!(
                    "detector: hot pixel at ({}, {}) rejected: {} DN over a background of {:.1}",
                    c.peak_x, c.peak_y, c.peak, bg_peak
                ));
            }
            return true;
        }
        false
    }

    /// The candidate of a kept component: cut-out, background plane, flags
    /// and the blend test.
    fn candidate<P: Pixel>(&mut self, view: ImageView<'_, P>, c: &Component) -> Candidate {
        let (w, h) = (self.width, self.height);
        let bbox = Rect::new(c.x0, c.y0, c.x1 - c.x0 + 1, c.y1 - c.y0 + 1);
        let (cutout, clipped) = self.params.cutout.window(bbox, w, h);
        let (background, gradient_x, gradient_y) = background_plane(&self.mesh, cutout);
        let mut flags = Flags::NONE;
        flags.set_if(Flags::SATURATED, c.saturated > 0);
        flags.set_if(Flags::BORDER, clipped);
        let blend = &self.params.blend;
        let maxima = if blend.enabled() {
            self.blend.count_maxima(
                view,
                bbox.expand_clamped(1, w, h),
                bbox,
                background,
                self.stats.threshold,
                self.stats.smoothed_offset,
                self.stats.noise,
                blend.dip,
            )
        } else {
            1
        };
        flags.set_if(Flags::CROWDED, maxima > 1);
        Candidate {
            bbox,
            cutout,
            area: c.area,
            peak: c.peak,
            peak_x: c.peak_x,
            peak_y: c.peak_y,
            flux: c.flux,
            background,
            gradient_x,
            gradient_y,
            saturated: c.saturated,
            maxima,
            flags,
        }
    }

    /// The foreground pixels of component `ci` inside its box, for the trace.
    fn mask(&self, ci: usize, bbox: Rect) -> Mask {
        let mut bits = vec![false; bbox.area()];
        let runs = self.threshold.runs();
        for (r, &comp) in runs.iter().zip(self.labels.run_components()) {
            if comp as usize == ci {
                for x in r.x0..=r.x1 {
                    bits[(r.y as usize - bbox.y) * bbox.width + (x as usize - bbox.x)] = true;
                }
            }
        }
        Mask { rect: bbox, bits }
    }
}

#[cfg(test)]
#[path = "detector_tests.rs"]
pub(crate) mod tests;
