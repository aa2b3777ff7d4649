//! `--method auto`: [`AutoLocator`], the default of every front end.
//!
//! ```text
//! frame
//!  └ detector (background mesh, noise, matched filter, k·σ, components)   detect/
//!     └ per candidate: binary structures (cosmic-ray tracks, hot-pixel
//!       clusters), then hot/dead pixels masked                            detect::outliers
//!        ├ ≥ disc.min_saturated saturated pixels → clipped-disc model on
//!        │  the patched window (its edge fit drops outlying pixels)        adaptive/ (paper 1)
//!        └ otherwise → seeds → joint Gaussian fit on a plane              psf_fit, deblend
//!                      (the candidate's seeds and, as nuisance components,
//!                      every other seed of the window; up to 8 in all);
//!                      what the fit leaves as a binary structure or a lone
//!                      pixel off by half its peak is masked, the fit rerun
//!  └ shot-noise term κ: median over the frame's fits, each weighing its
//!    signal up to the median fit's, at most saturation / 1000 e⁻; every
//!    group refitted with it, then the prune (F-test) and split tests       deblend
//!  └ κ re-measured on the settled groups; when lower, every group refitted
//! ```
//!
//! Every spot says which model gave its position (`model`: `clipped-disc`,
//! `gaussian`, `gaussian-group`, `centroid` for a failed fit) and carries its
//! uncertainty (`sigma_x`, `sigma_y`, `flux_err`) from that model's Fisher
//! information.
//!
//! # Example
//!
//! ```
//! use spot_core::auto::{AutoLocator, AutoParams};
//! use spot_core::image::{FrameView, Image};
//! use spot_core::locator::Locator;
//! use spot_core::math::gauss_pixel_fraction;
//! use spot_core::SpotModel;
//!
//! // Two σ = 1.2 px spots 4 px apart on a sloping background.
//! let img = Image::<u16>::from_fn(40, 32, |x, y| {
//!     let g = |cx: f64, cy: f64| {
//!         30000.0 * gauss_pixel_fraction(x as f64, cx, 1.2) * gauss_pixel_fraction(y as f64, cy, 1.2)
//!     };
//!     (200.0 + 0.2 * x as f64 + g(17.3, 15.6) + g(21.2, 16.4)).round() as u16
//! });
//! let mut auto = AutoLocator::new(AutoParams::default()).unwrap();
//! let found = auto.locate(FrameView::from(img.view()), None).unwrap();
//! assert_eq!(found.spots.len(), 2);
//! assert!(found.spots.iter().all(|s| s.model == SpotModel::GaussianGroup));
//! assert!((found.spots[0].x - 17.3).abs() < 0.05 && (found.spots[1].x - 21.2).abs() < 0.05);
//! ```

use crate::adaptive::pipeline::{AdaptiveParams, AdaptivePipeline};
use crate::auto::deblend::{DeblendParams, Seed, seeds, smoothed_excess};
use crate::auto::psf_fit::{self, FitLimits, GroupFit, NoiseModel, Start, Window};
use crate::detect::cutout::Candidate;
use crate::detect::detector::{Detector, DetectorParams};
use crate::detect::outliers::{Grid, OutlierParams, mark_binary_structures, mark_outliers};
use crate::error::{Error, check};
use crate::geom::Rect;
use crate::image::{FrameView, Image, ImageView, Pixel, SignalDepth};
use crate::locator::{Locator, apply_border_contract};
use crate::math::gauss_pixel_fraction;
use crate::spot::{Detections, Flags, MethodKind, Spot, SpotModel};
use crate::trace::Trace;

/// The joint Gaussian fit's limits (key `fit`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct PsfFitParams {
    /// Solver iterations per pass. Default 60.
    pub max_iterations: usize,
    /// Convergence tolerance on centres and width, px. Default 1e-4.
    pub tolerance: f64,
    /// Narrowest Gaussian, px; a fit that ends at this bound is dropped as a
    /// hot pixel. Default 0.3: undersampled stars (the 1–4 px stars of a
    /// short-focal-length star tracker) fit at σ ≈ 0.35–0.45 px.
    pub min_sigma: f64,
    /// Widest Gaussian, px (a laser beam on the sensor may have σ ≈ 20–50 px). Default 100.
    pub max_sigma: f64,
    /// The window reaches this many start widths beyond the candidate's box. Default 3.5.
    pub margin: f64,
}

impl Default for PsfFitParams {
    fn default() -> Self {
        PsfFitParams {
            max_iterations: 60,
            tolerance: 1e-4,
            min_sigma: 0.3,
            max_sigma: 100.0,
            margin: 3.5,
        }
    }
}

impl PsfFitParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("fit.max_iterations", self.max_iterations, 1, 10_000)?;
        check::in_range("fit.tolerance", self.tolerance, 1e-12, 1.0)?;
        check::in_range("fit.min_sigma", self.min_sigma, 0.05, 100.0)?;
        check::in_range("fit.max_sigma", self.max_sigma, self.min_sigma, 1000.0)?;
        check::in_range("fit.margin", self.margin, 0.0, 100.0)
    }

    fn limits(&self) -> FitLimits {
        FitLimits {
            max_iterations: self.max_iterations,
            tolerance: self.tolerance,
            min_sigma: self.min_sigma,
            max_sigma: self.max_sigma,
        }
    }
}

/// When a spot is an over-exposed disc, and how it is then located (key `disc`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct DiscParams {
    /// A candidate with at least this many saturated pixels is a clipped disc
    /// (a saturated core of radius ≥ 2.5 px; smaller clipped cores are
    /// Gaussians fitted with the censored likelihood). 0 = never. Default 20.
    pub min_saturated: usize,
    /// Paper 1's pipeline for the disc (its saturation is set from `auto`'s).
    /// Its defaults, except that the prescreen is off: it runs on the
    /// surroundings of one detector candidate, which a second detection pass
    /// would only find again (on paper 1's frame of 12 discs it made `auto`
    /// 1.30× the adaptive path's time instead of 1.19×).
    pub adaptive: AdaptiveParams,
}

impl Default for DiscParams {
    fn default() -> Self {
        let mut adaptive = AdaptiveParams::default();
        adaptive.prescreen.enabled = false;
        DiscParams {
            min_saturated: 20,
            adaptive,
        }
    }
}

/// Parameters of `--method auto`, one block per stage.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct AutoParams {
    /// Saturation level, DN; `None` = the storage maximum.
    pub saturation: Option<u32>,
    /// Camera gain, e⁻/DN, when known; `None` = the shot-noise term is
    /// measured from each frame's fit residuals (bounded by a full well of at
    /// least 1000 e⁻ at the saturation level).
    pub gain: Option<f64>,
    /// The candidate detector.
    pub detector: DetectorParams,
    /// Hot and dead pixels masked in each fit window.
    pub outliers: OutlierParams,
    /// The joint Gaussian fit.
    pub fit: PsfFitParams,
    /// Seeds, split and prune tests.
    pub deblend: DeblendParams,
    /// Saturated discs.
    pub disc: DiscParams,
}

impl AutoParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        if let Some(s) = self.saturation {
            check::int_in_range("saturation", s as usize, 1, u16::MAX as usize)?;
        }
        if let Some(g) = self.gain {
            check::in_range("gain", g, 1e-6, 1e9)?;
        }
        self.detector.validate()?;
        self.outliers.validate()?;
        self.fit.validate()?;
        self.deblend.validate()?;
        self.disc.adaptive.validate()
    }
}

/// One candidate's fit window and its joint fit.
struct Job {
    window: Window,
    /// Where the window lies in the frame.
    rect: Rect,
    /// The candidate's box, window coordinates: its own components start here.
    own_box: Rect,
    /// Components `0..own` are the candidate's, the rest its neighbours'.
    own: usize,
    start: Start,
    fit: Option<GroupFit>,
    candidate: Candidate,
    /// The narrowest width the fit may take, px.
    min_sigma: f64,
}

/// `--method auto`.
#[derive(Debug)]
pub struct AutoLocator {
    params: AutoParams,
    detector: Detector,
    adaptive: AdaptivePipeline,
    smoothed: Vec<f64>,
}

impl AutoLocator {
    /// Validates the parameters and builds the locator.
    pub fn new(params: AutoParams) -> Result<Self, Error> {
        params.validate()?;
        let mut disc = params.disc.adaptive.clone();
        disc.saturation = params.saturation;
        Ok(AutoLocator {
            detector: Detector::new(params.detector.clone())?,
            adaptive: AdaptivePipeline::new(disc)?,
            params,
            smoothed: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &AutoParams {
        &self.params
    }

    fn run<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        mut trace: Option<&mut Trace>,
    ) -> Detections {
        let depth = view.depth_with(self.params.saturation);
        let sat = depth.saturation;
        let candidates = self
            .detector
            .detect(view, sat, trace.as_deref_mut())
            .to_vec();
        let stats = self.detector.stats();
        let mut out = Detections::empty(view.width(), view.height());
        out.depth = Some(depth);
        out.background = Some(stats.background);
        out.noise = Some(stats.noise);
        let sd = if stats.noise.is_finite() && stats.noise > 0.0 {
            stats.noise
        } else {
            1.0
        };
        let mut noise = NoiseModel {
            background_var: sd * sd,
            kappa: self.params.gain.map_or(0.0, |g| 1.0 / g),
        };
        let mut jobs = Vec::new();
        for cand in &candidates {
            let disc = self.params.disc.min_saturated > 0
                && cand.saturated >= self.params.disc.min_saturated;
            if disc {
                let found = self.disc_spots(view, cand, depth, sd);
                if !found.is_empty() {
                    out.spots.extend(found);
                    continue;
                }
            }
            if let Some(job) = self.job(view, cand, sat, sd) {
                jobs.push(job);
            }
        }
        let limits = self.params.fit.limits();
        let mut fitted = Vec::with_capacity(jobs.len());
        for mut job in jobs {
            job.fit = psf_fit::fit(&job.window, &job.start, noise, &limits);
            let reference = unsaturated_fit(&job, noise, &limits).or_else(|| job.fit.clone());
            let masked = reference.is_some_and(|r| self.mask_sharp_residuals(&mut job, &r, sd));
            if masked {
                if !self.has_seed(&job, sd) {
                    // The candidate was the outlier the residual showed.
                    continue;
                }
                job.fit = match job.fit.take() {
                    Some(f) => refit(&job, &f, noise, &limits).or(Some(f)),
                    None => psf_fit::fit(&job.window, &job.start, noise, &limits),
                };
            }
            fitted.push(job);
        }
        let mut jobs = fitted;
        if self.params.gain.is_none() {
            noise.kappa = pooled_kappa(&jobs, noise.background_var, sat);
        }
        for job in &mut jobs {
            self.settle(job, noise, sd);
        }
        if self.params.gain.is_none() {
            // Settling adds the components the first fits lacked (a crowded
            // group's fifth star): when the κ of the settled groups is lower,
            // the first one was inflated by those misfits, and every group is
            // refitted under the settled κ for its uncertainties. When it is
            // higher (on real point-spread functions κ also absorbs the
            // profile's mismatch, and its median over a few bright stars
            // scatters by 2–3×), the first estimate stands.
            let settled = pooled_kappa(&jobs, noise.background_var, sat);
            if settled < 0.9 * noise.kappa {
                noise.kappa = settled;
                for job in &mut jobs {
                    if let Some(f) = job.fit.take() {
                        job.fit = refit(job, &f, noise, &limits).or(Some(f));
                    }
                }
            }
        }
        for job in &jobs {
            out.spots.extend(job_spots(job));
        }
        if let Some(t) = trace {
            t.notes.push(format!(
                "auto: shot-noise term κ = {:.4} DN/DN, background σ = {sd:.3} DN",
                noise.kappa
            ));
        }
        dedupe(&mut out.spots);
        out.sort();
        out
    }

    /// The clipped-disc model of paper 1 on a copy of the candidate's
    /// surroundings with hot and dead pixels patched.
    fn disc_spots<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        cand: &Candidate,
        depth: SignalDepth,
        sd: f64,
    ) -> Vec<Spot> {
        let pad = (cand.bbox.width.max(cand.bbox.height) / 2).max(8);
        let rect = cand.bbox.expand_clamped(pad, view.width(), view.height());
        let Ok(sub) = view.sub_view(rect) else {
            return Vec::new();
        };
        let (values, used) = self.masked(sub, cand, rect, sd, depth.saturation as f64);
        // A track across a small spot saturates pixels too: the core counted
        // is what is left once it is masked.
        let clipped = (0..values.len())
            .filter(|&k| used[k] && values[k] >= depth.saturation as f64)
            .count();
        if clipped < self.params.disc.min_saturated {
            return Vec::new();
        }
        let plane = plane_in(cand, rect);
        let patched = Image::<P>::from_fn(rect.width, rect.height, |i, j| {
            let idx = j * rect.width + i;
            if used[idx] {
                sub.get(i, j)
            } else {
                P::from_f64_clamped(
                    neighbour_median(&values, &used, rect.width, i, j).unwrap_or(plane.at(i, j)),
                )
            }
        })
        .with_depth(depth);
        let Ok(found) = self.adaptive.process(patched.view(), None, None) else {
            return Vec::new();
        };
        let own = cand.bbox.expand_clamped(1, view.width(), view.height());
        found
            .spots
            .into_iter()
            .map(|mut s| {
                s.x += rect.x as f64;
                s.y += rect.y as f64;
                s.method = MethodKind::Auto;
                s.flags
                    .set_if(Flags::BORDER, cand.flags.contains(Flags::BORDER));
                s.flags.set_if(
                    Flags::SATURATED,
                    cand.saturated > 0 || s.flags.contains(Flags::SATURATED),
                );
                s
            })
            .filter(|s| own.contains_point(s.x, s.y))
            .collect()
    }

    /// The candidate's pixels as `f64` and the mask of its outliers: binary
    /// structures (cosmic-ray tracks, clusters of hot pixels), then single hot
    /// and dead pixels.
    fn masked<P: Pixel>(
        &self,
        sub: ImageView<'_, P>,
        cand: &Candidate,
        rect: Rect,
        sd: f64,
        saturation: f64,
    ) -> (Vec<f64>, Vec<bool>) {
        let (w, h) = (rect.width, rect.height);
        let values: Vec<f64> = (0..h)
            .flat_map(|j| (0..w).map(move |i| (i, j)))
            .map(|(i, j)| sub.get(i, j).to_f64())
            .collect();
        let mut used = vec![true; w * h];
        let plane = plane_in(cand, rect);
        let bg = |i: usize, j: usize| plane.at(i, j);
        let outliers = &self.params.outliers;
        let grid = Grid {
            values: &values,
            width: w,
            height: h,
        };
        mark_binary_structures(grid, bg, sd, saturation, outliers, &mut used);
        let structure = used.clone();
        mark_outliers(grid, bg, sd, outliers, &mut used);
        // The candidate's peak (of the 3×3-smoothed pixels, which a lone hot
        // pixel does not dominate, binary structures replaced by the
        // background) and its 8 neighbours stay: a star about one pixel wide
        // (undersampled optics) looks like a hot pixel there.
        let own = Rect::new(
            cand.bbox.x - rect.x,
            cand.bbox.y - rect.y,
            cand.bbox.width,
            cand.bbox.height,
        );
        let clean: Vec<f64> = (0..w * h)
            .map(|k| {
                if structure[k] {
                    values[k]
                } else {
                    bg(k % w, k / w)
                }
            })
            .collect();
        let (px, py) = smoothed_peak(&clean, w, h, own);
        if !has_wing(&clean, w, h, (px, py), bg, sd) {
            // Nothing around the peak: a hot pixel, not a star.
            return (values, used);
        }
        for j in py.saturating_sub(1)..=(py + 1).min(h - 1) {
            for i in px.saturating_sub(1)..=(px + 1).min(w - 1) {
                used[j * w + i] = structure[j * w + i];
            }
        }
        (values, used)
    }

    /// Masks what the first fit leaves as a binary structure in its residual
    /// (a cosmic-ray track or hot pixels on a spot's wing, which share its
    /// light and so passed the tests on the data); returns whether anything
    /// was masked. A second spot or a misfit profile leaves a residual with a
    /// wing and stays: the split test adds it later.
    fn mask_sharp_residuals(&self, job: &mut Job, fit: &GroupFit, sd: f64) -> bool {
        let win = &job.window;
        let (w, h) = (win.width, win.height);
        let residual: Vec<f64> = (0..w * h)
            .map(|k| {
                let (i, j) = (k % w, k / w);
                let mu = fit.model_at(win, i, j);
                let plane = fit.plane_at(win, i, j);
                if win.values[k] >= win.saturation && mu >= win.saturation {
                    plane
                } else {
                    win.values[k] - mu + plane
                }
            })
            .collect();
        let grid = Grid {
            values: &residual,
            width: w,
            height: h,
        };
        let bg = |i: usize, j: usize| fit.plane_at(win, i, j);
        let outliers = &self.params.outliers;
        let mut used = win.used.clone();
        let mut n = mark_binary_structures(grid, bg, sd, f64::INFINITY, outliers, &mut used);
        // Single pixels: the data's test spares a hot pixel beside a spot's
        // peak (it cannot tell it from an undersampled star's core); in the
        // residual it stands alone. Only a pixel off by half the model's peak
        // and by RESIDUAL_OUTLIER_SIGMA noise σ goes: a real point-spread
        // function that is not Gaussian leaves isolated residuals at its core
        // too, but far smaller, and on a faint star the noise alone moves a
        // pixel by half the peak.
        let peak = (0..w * h)
            .map(|k| fit.model_at(win, k % w, k / w) - bg(k % w, k / w))
            .fold(0.0, f64::max);
        let mut single = used.clone();
        mark_outliers(grid, bg, sd, outliers, &mut single);
        let limit = (RESIDUAL_OUTLIER_SHARE * peak).max(RESIDUAL_OUTLIER_SIGMA * sd);
        for k in 0..w * h {
            let (i, j) = (k % w, k / w);
            let off = (residual[k] - bg(i, j)).abs();
            // A saturated pixel where the spot reaches less than half the
            // saturation level is a track or a hot pixel, whatever surrounds it.
            let clipped = win.values[k] >= win.saturation
                && fit.model_at(win, i, j) - bg(i, j) < 0.5 * (win.saturation - bg(i, j));
            if used[k] && (!single[k] && off > limit || clipped) {
                used[k] = false;
                n += 1;
            }
        }
        job.window.used = used;
        n > 0
    }

    /// The fit window of a candidate, its seeds and the start of its joint fit.
    /// The neighbours are the window's other seeds (nuisance components).
    fn job<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        cand: &Candidate,
        sat: u32,
        sd: f64,
    ) -> Option<Job> {
        let p = &self.params;
        let sigma0 = start_sigma(cand).clamp(p.fit.min_sigma, p.fit.max_sigma);
        let margin = ((p.fit.margin * sigma0).ceil() as usize).max(3);
        let rect = cand
            .bbox
            .expand_clamped(margin, view.width(), view.height());
        let sub = view.sub_view(rect).ok()?;
        let (values, used) = self.masked(sub, cand, rect, sd, sat as f64);
        let mut window = Window {
            width: rect.width,
            height: rect.height,
            values,
            used,
            saturation: sat as f64,
        };
        let plane = plane_in(cand, rect);
        let own_box = Rect::new(
            cand.bbox.x - rect.x,
            cand.bbox.y - rect.y,
            cand.bbox.width,
            cand.bbox.height,
        );
        let values = std::mem::take(&mut window.values);
        smoothed_excess(&window, &values, |i, j| plane.at(i, j), &mut self.smoothed);
        window.values = values;
        let level = p.deblend.seed_sigma * sd * SMOOTHED_NOISE_3X3;
        if p.outliers.enabled
            && (binary_block(&window, own_box, &plane)
                || cand.saturated == 0
                    && sharp_edged(&window, own_box, &plane, p.outliers.max_step))
        {
            return None;
        }
        let mut own = seeds(
            &self.smoothed,
            rect.width,
            rect.height,
            own_box,
            level,
            p.deblend.merge_distance,
        );
        // The neighbours: every other seed of the window (the light of other
        // candidates, each star of a neighbouring group, not only its peak),
        // fitted as nuisance components so their wings neither pull the
        // candidate's centre nor inflate its residuals.
        let others: Vec<Seed> = seeds(
            &self.smoothed,
            rect.width,
            rect.height,
            Rect::new(0, 0, rect.width, rect.height),
            level,
            p.deblend.merge_distance,
        )
        .into_iter()
        .filter(|s| !own_box.contains_point(s.x, s.y))
        .collect();
        let (pi, pj) = (cand.peak_x - rect.x, cand.peak_y - rect.y);
        if !window.used[pj * rect.width + pi] {
            // The candidate's peak was a masked structure (a cosmic-ray track,
            // hot pixels): it holds a spot only where one stands clear of the
            // noise beside the mask, whose rim smooths over fewer pixels.
            own.retain(|s| s.height >= MASKED_PEAK_SEED * level);
            if own.is_empty() {
                return None;
            }
        }
        if own.is_empty() {
            let peak = Seed {
                x: pi as f64,
                y: pj as f64,
                height: cand.peak as f64 - plane.at(pi, pj),
            };
            own.push(peak);
        }
        let cap = p.deblend.max_components;
        own.truncate(cap);
        let n_own = own.len();
        let room = cap - n_own;
        own.extend(others.into_iter().take(room));
        // The candidate's area holds all its seeds' light: each spot of a
        // group of k is about 1/√k as wide. A start as wide as the group
        // gives every component the whole group's flux, and the first steps
        // throw the brightest one out of the window.
        let width = (sigma0 / (n_own as f64).sqrt()).max(p.fit.min_sigma);
        let flux =
            |s: &Seed| (s.height * 2.0 * std::f64::consts::PI * (width * width + 0.5)).max(1.0);
        let start = Start {
            plane: (plane.b0, plane.gx, plane.gy),
            sigma: width,
            components: own.iter().map(|s| (s.x, s.y, flux(s))).collect(),
        };
        Some(Job {
            window,
            rect,
            own_box,
            own: n_own,
            start,
            fit: None,
            candidate: *cand,
            min_sigma: p.fit.min_sigma,
        })
    }

    /// Refits a job under the frame's noise model, then lets the split and
    /// prune tests change its number of components.
    fn settle(&mut self, job: &mut Job, noise: NoiseModel, sd: f64) {
        let limits = self.params.fit.limits();
        let Some(first) = job.fit.take() else {
            return;
        };
        let mut current = refit(job, &first, noise, &limits).unwrap_or(first);
        let d = self.params.deblend.clone();
        // Prune: an own component the data do not need, or one that is no
        // spot of its own (a sliver of a neighbour's flux), goes.
        while job.own > 1 {
            let weakest = (0..job.own)
                .min_by(|&a, &b| {
                    current.components[a]
                        .flux
                        .total_cmp(&current.components[b].flux)
                })
                .unwrap_or(0);
            let mut start = start_from(&current);
            start.components.remove(weakest);
            match psf_fit::fit(&job.window, &start, noise, &limits) {
                Some(fewer) if !d.needed(&fewer, &current) || !d.distinct(&current, weakest) => {
                    current = fewer;
                    job.own -= 1;
                }
                _ => break,
            }
        }
        // Split: one more component where the residual asks for it, while
        // each one lowers the cost significantly and is a spot of its own. A
        // group of five needs four splits before its model fits, so only the
        // end of the sequence must describe the data; when it does not (a
        // beam that is simply not Gaussian), every split is undone.
        let (before, own_before) = (current.clone(), job.own);
        while d.split && current.components.len() < d.max_components {
            let Some(seed) = self.residual_peak(job, &current, sd) else {
                break;
            };
            let mut start = start_from(&current);
            let f =
                seed.height * 2.0 * std::f64::consts::PI * (current.sigma * current.sigma + 0.5);
            start
                .components
                .insert(job.own, (seed.x, seed.y, f.max(1.0)));
            match psf_fit::fit(&job.window, &start, noise, &limits) {
                Some(more)
                    if d.significant(&current, &more)
                        && more.converged
                        && (0..=job.own).all(|a| d.distinct(&more, a)) =>
                {
                    current = more;
                    job.own += 1;
                }
                _ => break,
            }
        }
        if job.own > own_before && !d.adequate(&current) {
            (current, job.own) = (before, own_before);
        }
        job.fit = Some(current);
    }

    /// Whether the candidate's box still holds a seed: a local maximum of
    /// the smoothed used pixels above the seeds' level.
    fn has_seed(&mut self, job: &Job, sd: f64) -> bool {
        let win = &job.window;
        let (cx, cy) = (
            0.5 * (win.width as f64 - 1.0),
            0.5 * (win.height as f64 - 1.0),
        );
        let (b0, gx, gy) = job.start.plane;
        let plane = |i: usize, j: usize| b0 + gx * (i as f64 - cx) + gy * (j as f64 - cy);
        smoothed_excess(win, &win.values, plane, &mut self.smoothed);
        !self.smoothed_seeds(job, sd).is_empty()
    }

    /// The seeds of the last smoothed window inside the candidate's box,
    /// highest first.
    fn smoothed_seeds(&self, job: &Job, sd: f64) -> Vec<Seed> {
        let level = self.params.deblend.seed_sigma * sd * SMOOTHED_NOISE_3X3;
        let win = &job.window;
        seeds(
            &self.smoothed,
            win.width,
            win.height,
            job.own_box,
            level,
            0.0,
        )
    }

    /// The highest peak of the smoothed residual inside the candidate's box,
    /// when it rises above the seed level.
    fn residual_peak(&mut self, job: &Job, fit: &GroupFit, sd: f64) -> Option<Seed> {
        let win = &job.window;
        let resid: Vec<f64> = (0..win.height)
            .flat_map(|j| (0..win.width).map(move |i| (i, j)))
            .map(|(i, j)| {
                let idx = j * win.width + i;
                if win.values[idx] >= win.saturation {
                    0.0
                } else {
                    win.values[idx] - fit.model_at(win, i, j)
                }
            })
            .collect();
        smoothed_excess(win, &resid, |_, _| 0.0, &mut self.smoothed);
        self.smoothed_seeds(job, sd).into_iter().next()
    }
}

/// A candidate whose peak pixel is masked keeps only seeds this many times
/// the seed level high (see `job`).
const MASKED_PEAK_SEED: f64 = 2.0;

/// The noise σ of a 3×3-binomial mean relative to one pixel's: `√Σk²/Σk = 6/16`.
const SMOOTHED_NOISE_3X3: f64 = 0.375;

/// The detector's background plane, moved to the centre of `rect` (window coordinates).
#[derive(Clone, Copy)]
struct Plane {
    b0: f64,
    gx: f64,
    gy: f64,
    cx: f64,
    cy: f64,
}

impl Plane {
    fn at(&self, i: usize, j: usize) -> f64 {
        self.b0 + self.gx * (i as f64 - self.cx) + self.gy * (j as f64 - self.cy)
    }
}

fn plane_in(cand: &Candidate, rect: Rect) -> Plane {
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    let (gx, gy) = (finite(cand.gradient_x), finite(cand.gradient_y));
    let centre = |r: Rect| {
        (
            r.x as f64 + 0.5 * (r.width as f64 - 1.0),
            r.y as f64 + 0.5 * (r.height as f64 - 1.0),
        )
    };
    let (ox, oy) = centre(cand.cutout);
    let (nx, ny) = centre(rect);
    Plane {
        b0: finite(cand.background) + gx * (nx - ox) + gy * (ny - oy),
        gx,
        gy,
        cx: 0.5 * (rect.width as f64 - 1.0),
        cy: 0.5 * (rect.height as f64 - 1.0),
    }
}

/// Whether the unsaturated candidate in `own` (window coordinates) is a flat
/// block with an edge no optical spot has: at least [`FLAT_TOP_PIXELS`]
/// pixels within 10 % of its peak, and somewhere a fall by more than
/// `max_step` of the peak between two 4-adjacent pixels. A spot that wide has
/// a soft edge; a cosmic-ray track or a block of hot pixels falls by all of it.
fn sharp_edged(win: &Window, own: Rect, plane: &Plane, max_step: f64) -> bool {
    let w = win.width;
    let at = |i: usize, j: usize| win.values[j * w + i] - plane.at(i, j);
    let peak = (own.y..own.bottom())
        .flat_map(|j| (own.x..own.right()).map(move |i| (i, j)))
        .filter(|&(i, j)| win.used[j * w + i])
        .map(|(i, j)| at(i, j))
        .fold(0.0f64, f64::max);
    if peak.is_nan() || peak <= 0.0 {
        return false;
    }
    // A flat top first: an optical spot with five pixels within 10 % of its
    // peak is wide (σ ≳ 1.5 px) and its edges are soft, while a small star
    // (one or four peak pixels) may fall steeply and must not be tested.
    let flat = (own.y..own.bottom())
        .flat_map(|j| (own.x..own.right()).map(move |i| (i, j)))
        .filter(|&(i, j)| win.used[j * w + i] && at(i, j) >= 0.9 * peak)
        .count();
    if flat < FLAT_TOP_PIXELS {
        return false;
    }
    for j in own.y..own.bottom() {
        for i in own.x..own.right() {
            if !win.used[j * w + i] {
                continue;
            }
            let v = at(i, j);
            let step = |ni: usize, nj: usize| {
                if win.used[nj * w + ni] {
                    (v - at(ni, nj)).abs()
                } else {
                    0.0
                }
            };
            let right = if i + 1 < w { step(i + 1, j) } else { 0.0 };
            let down = if j + 1 < win.height {
                step(i, j + 1)
            } else {
                0.0
            };
            if right.max(down) > max_step * peak {
                return true;
            }
        }
    }
    false
}

/// Whether the candidate in `own` (window coordinates) is a binary block: at
/// least two pixels at its top (saturated, or within 10 % of its peak excess)
/// and every other pixel within 10 % of the background — not one on a ramp
/// between. No optical spot looks like that: a point-spread function of
/// σ ≥ 0.5 px puts more than 10 % of a pixel's excess into its neighbours, and
/// the edge of an over-exposed disc is sampled at every phase around its rim.
/// A cosmic-ray track or a cluster of hot pixels is binary (saturated or not).
/// Pixels masked as outliers (hot, dead) are left out: a hot pixel beside a
/// real spot must not make it look binary. On a faint candidate the
/// background's noise fills the ramp, so the test only ever fires on bright,
/// sharp structures.
fn binary_block(win: &Window, own: Rect, plane: &Plane) -> bool {
    let w = win.width;
    let cells = || {
        (own.y..own.bottom().min(win.height))
            .flat_map(move |j| (own.x..own.right().min(w)).map(move |i| (i, j)))
            .filter(|&(i, j)| win.used[j * w + i])
    };
    let excess = |i: usize, j: usize| win.values[j * w + i] - plane.at(i, j);
    let peak = cells().map(|(i, j)| excess(i, j)).fold(0.0f64, f64::max);
    if peak.is_nan() || peak <= 0.0 {
        return false;
    }
    let (mut top, mut ramp) = (0usize, 0usize);
    for (i, j) in cells() {
        let v = excess(i, j);
        if win.values[j * w + i] >= win.saturation || v >= 0.9 * peak {
            top += 1;
        } else if v > 0.1 * peak {
            ramp += 1;
        }
    }
    top >= 2 && ramp == 0
}

/// The pixel of `own` (window coordinates) where the 3×3 binomial sum of
/// `values` peaks.
fn smoothed_peak(values: &[f64], w: usize, h: usize, own: Rect) -> (usize, usize) {
    let mut best = (f64::NEG_INFINITY, own.x, own.y);
    for j in own.y..own.bottom().min(h) {
        for i in own.x..own.right().min(w) {
            let mut sum = 0.0;
            for (dj, kj) in [(-1i64, 1.0), (0, 2.0), (1, 1.0)] {
                for (di, ki) in [(-1i64, 1.0), (0, 2.0), (1, 1.0)] {
                    let (ni, nj) = (
                        (i as i64 + di).clamp(0, w as i64 - 1),
                        (j as i64 + dj).clamp(0, h as i64 - 1),
                    );
                    sum += ki * kj * values[nj as usize * w + ni as usize];
                }
            }
            if sum > best.0 {
                best = (sum, i, j);
            }
        }
    }
    (best.1, best.2)
}

/// A single pixel of a fit's residual is an outlier only when it is off by
/// this share of the model's peak excess (see `mask_sharp_residuals`).
const RESIDUAL_OUTLIER_SHARE: f64 = 0.5;

/// … and by this many background noise σ.
const RESIDUAL_OUTLIER_SIGMA: f64 = 10.0;

/// Whether the brightest pixel of the 3×3 block about `(px, py)` has a
/// wing: its 4-neighbours hold at least [`CORE_WING_SHARE`] of its excess on
/// average, and 1.5 noise σ (three σ of a mean of four). A star as narrow as
/// σ = 0.3 px puts 5 % of its peak into each 4-neighbour; a hot pixel puts
/// nothing.
fn has_wing(
    values: &[f64],
    w: usize,
    h: usize,
    (px, py): (usize, usize),
    bg: impl Fn(usize, usize) -> f64,
    sd: f64,
) -> bool {
    let excess = |i: usize, j: usize| values[j * w + i] - bg(i, j);
    let block = (py.saturating_sub(1)..=(py + 1).min(h - 1))
        .flat_map(|j| (px.saturating_sub(1)..=(px + 1).min(w - 1)).map(move |i| (i, j)));
    let Some((ci, cj)) = block.max_by(|a, b| excess(a.0, a.1).total_cmp(&excess(b.0, b.1))) else {
        return true;
    };
    let ring: Vec<f64> = [(0i64, -1i64), (-1, 0), (1, 0), (0, 1)]
        .iter()
        .map(|&(di, dj)| (ci as i64 + di, cj as i64 + dj))
        .filter(|&(i, j)| i >= 0 && j >= 0 && i < w as i64 && j < h as i64)
        .map(|(i, j)| excess(i as usize, j as usize))
        .collect();
    if ring.is_empty() {
        return true;
    }
    let wing = ring.iter().sum::<f64>() / ring.len() as f64;
    wing >= CORE_WING_SHARE * excess(ci, cj) && wing >= 1.5 * sd
}

/// See [`has_wing`].
const CORE_WING_SHARE: f64 = 0.03;

/// Pixels within 10 % of the peak that make a flat top (see [`sharp_edged`]).
const FLAT_TOP_PIXELS: usize = 5;

/// A start width from the candidate's foreground area (a Gaussian's area
/// above `k·σ` grows with its width; the box is a coarse but safe guide).
fn start_sigma(cand: &Candidate) -> f64 {
    let r = (cand.area as f64 / std::f64::consts::PI).sqrt();
    (0.5 * r).max(0.8)
}

/// The median of the used 8-neighbours of pixel `(i, j)`; `None` inside a
/// masked block.
fn neighbour_median(values: &[f64], used: &[bool], w: usize, i: usize, j: usize) -> Option<f64> {
    let h = values.len() / w;
    let mut n: Vec<f64> = Vec::with_capacity(8);
    for dj in -1i64..=1 {
        for di in -1i64..=1 {
            let (ni, nj) = (i as i64 + di, j as i64 + dj);
            if (di, dj) == (0, 0) || ni < 0 || nj < 0 || ni >= w as i64 || nj >= h as i64 {
                continue;
            }
            let idx = nj as usize * w + ni as usize;
            if used[idx] {
                n.push(values[idx]);
            }
        }
    }
    crate::math::median_in_place(&mut n)
}

/// The first fit again without the window's saturated pixels, when it has
/// some: the reference `mask_sharp_residuals` judges them by. A cosmic-ray
/// track saturates pixels on a spot that does not; the censored likelihood
/// then lifts the whole model to meet them, while the spot's unsaturated
/// pixels alone say where it really peaks.
fn unsaturated_fit(job: &Job, noise: NoiseModel, limits: &FitLimits) -> Option<GroupFit> {
    let win = &job.window;
    let clipped = |k: usize| win.used[k] && win.values[k] >= win.saturation;
    if !(0..win.values.len()).any(clipped) {
        return None;
    }
    let mut unclipped = win.clone();
    for k in 0..win.values.len() {
        if clipped(k) {
            unclipped.used[k] = false;
        }
    }
    psf_fit::fit(&unclipped, &job.start, noise, limits)
}

fn start_from(fit: &GroupFit) -> Start {
    Start {
        plane: (fit.p[0], fit.p[1], fit.p[2]),
        sigma: fit.sigma,
        components: fit.components.iter().map(|c| (c.x, c.y, c.flux)).collect(),
    }
}

fn refit(job: &Job, fit: &GroupFit, noise: NoiseModel, limits: &FitLimits) -> Option<GroupFit> {
    psf_fit::fit(&job.window, &start_from(fit), noise, limits)
}

/// The fewest photo-electrons a pixel holds at saturation on any camera this
/// is for ([`kappa_ceiling`]).
const MIN_FULL_WELL_E: f64 = 1000.0;

/// The largest shot-noise term a camera can have: `κ` is DN per electron, and
/// a pixel that saturates at `S` DN holds at least [`MIN_FULL_WELL_E`]
/// electrons there, so `κ ≤ S / 1000`. Residuals beyond that are the model's
/// mismatch (a beam that is not quite Gaussian, a cosmic-ray track fitted as a
/// spot), not photon noise: measured from the frame's own fits, `κ` would
/// absorb them, every fit would look adequate and a single beam would be split
/// into a group. Set `gain` when the camera is known.
fn kappa_ceiling(saturation: u32) -> f64 {
    saturation as f64 / MIN_FULL_WELL_E
}

/// The shot-noise term `κ` of the frame: the weighted median over its fits of
/// each fit's `Σ (r²/(1 − h) − v₀) / Σ s`, at least 0; 0 when the frame's
/// spots carry too little signal to tell; at most the camera's
/// [`kappa_ceiling`]. A median, not the ratio of the sums: a group the model
/// does not describe (a missed neighbour, a non-Gaussian beam, the wing of a
/// source beyond the frame) has residuals far above its noise, and in a ratio
/// of sums one such bright group would inflate every spot's variance, weaken
/// every split test and make every reported σ too large. A fit weighs its
/// signal, the precision of its own estimate, but no more than the median
/// fit's signal: the misfits are the bright ones (a mismatch grows with the
/// amplitude, photon noise with its root), and one beam wing holding more
/// light than eight stars together must not be the median.
fn pooled_kappa(jobs: &[Job], background_var: f64, saturation: u32) -> f64 {
    let mut per_fit: Vec<(f64, f64)> = jobs
        .iter()
        .filter_map(|j| j.fit.as_ref().map(|f| (j, f)))
        // A fit pressed against the narrowest width is a hot pixel or a
        // track, not a spot: its residuals say nothing about the camera.
        .filter(|(j, f)| f.excess.1 > 0.0 && f.sigma > NARROWEST * j.min_sigma)
        .map(|(_, f)| (f.excess.0 / f.excess.1, f.excess.1))
        .collect();
    let signal: f64 = per_fit.iter().map(|&(_, s)| s).sum();
    if signal <= 100.0 * background_var.sqrt() {
        return 0.0;
    }
    let mut weights: Vec<f64> = per_fit.iter().map(|&(_, s)| s).collect();
    weights.sort_by(f64::total_cmp);
    let cap = weights[weights.len() / 2];
    let total: f64 = weights.iter().map(|&s| s.min(cap)).sum();
    per_fit.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut seen = 0.0;
    for &(kappa, s) in &per_fit {
        seen += s.min(cap);
        if seen >= 0.5 * total {
            return kappa.clamp(0.0, kappa_ceiling(saturation));
        }
    }
    0.0
}

/// The candidate's own components of a settled job, as spots.
fn job_spots(job: &Job) -> Vec<Spot> {
    let Some(fit) = &job.fit else {
        return centroid_fallback(job).into_iter().collect();
    };
    let k = fit.components.len();
    if fit.sigma <= NARROWEST * job.min_sigma {
        // Pressed against the narrowest width: one pixel or a sharp track, not a spot.
        return Vec::new();
    }
    let mut spots = Vec::with_capacity(job.own);
    for (a, c) in fit.components.iter().enumerate() {
        // The candidate's own components, and any neighbour's that a
        // converged fit moved into the candidate's box (the star a seed of
        // this box lost to a neighbour's seed is reported by no other job; an
        // unconverged group of eight on a Shack–Hartmann grid drifts its
        // nuisance components onto side lobes); a component the fit emptied
        // has no light and is no spot.
        let own = a < job.own || (fit.converged && job.own_box.contains_point(c.x, c.y));
        if !own || c.flux <= 0.0 || pinned(c, &job.window) {
            continue;
        }
        let mut s = Spot::new(
            c.x + job.rect.x as f64,
            c.y + job.rect.y as f64,
            MethodKind::Auto,
        );
        s.model = if k > 1 {
            SpotModel::GaussianGroup
        } else {
            SpotModel::Gaussian
        };
        s.radius = fit.sigma;
        let (pi, pj) = (c.x.round(), c.y.round());
        s.peak = c.flux
            * gauss_pixel_fraction(pi, c.x, fit.sigma)
            * gauss_pixel_fraction(pj, c.y, fit.sigma);
        s.flux = c.flux;
        s.flux_err = Some(c.std_flux);
        s.sigma_x = Some(c.std_x);
        s.sigma_y = Some(c.std_y);
        let cand_flags = job.candidate.flags;
        s.flags
            .set_if(Flags::BORDER, cand_flags.contains(Flags::BORDER));
        s.flags
            .set_if(Flags::SATURATED, saturated_near(&job.window, c, fit.sigma));
        s.flags.set_if(Flags::NOT_CONVERGED, !fit.converged);
        let crowded = fit
            .components
            .iter()
            .enumerate()
            .any(|(b, o)| b != a && contamination(c, o, fit.sigma) >= CROWDED_SHARE);
        s.flags.set_if(Flags::CROWDED, crowded);
        spots.push(s);
    }
    spots
}

/// Whether component `c` ended on the bound of its window that the fit holds
/// centres to (half a pixel beyond the outer pixels): the light it fits comes
/// from beyond the window — the wing of a source outside the frame, or a
/// neighbour's — and its centre is not determined.
fn pinned(c: &psf_fit::Component, win: &Window) -> bool {
    let at = |v: f64, hi: f64| v <= -0.5 + 1e-9 || v >= hi - 0.5 - 1e-9;
    at(c.x, win.width as f64) || at(c.y, win.height as f64)
}

/// Whether a used pixel within 3σ of component `c` reached the saturation level.
fn saturated_near(win: &Window, c: &psf_fit::Component, sigma: f64) -> bool {
    let r = 3.0 * sigma;
    let (x0, x1) = (
        (c.x - r).floor().max(0.0) as usize,
        ((c.x + r).ceil() as usize).min(win.width - 1),
    );
    let (y0, y1) = (
        (c.y - r).floor().max(0.0) as usize,
        ((c.y + r).ceil() as usize).min(win.height - 1),
    );
    (y0..=y1).any(|j| {
        (x0..=x1)
            .any(|i| win.used[j * win.width + i] && win.values[j * win.width + i] >= win.saturation)
    })
}

/// A group whose fitted width ends within this factor of `fit.min_sigma` is
/// no optical spot (a spot is wider than one pixel at its detection scale).
const NARROWEST: f64 = 1.05;

/// `CROWDED`: a neighbour's profile reaches this share of a spot's own peak
/// somewhere inside the spot's core (radius 2σ) — the two share pixels. For
/// equal spots, closer than about 5σ.
const CROWDED_SHARE: f64 = 0.01;

fn contamination(c: &psf_fit::Component, o: &psf_fit::Component, sigma: f64) -> f64 {
    let gap = ((c.x - o.x).hypot(c.y - o.y) - 2.0 * sigma).max(0.0);
    o.flux / c.flux.max(f64::MIN_POSITIVE) * (-0.5 * gap * gap / (sigma * sigma)).exp()
}

/// The intensity-weighted centroid of the candidate's box, for a fit that failed.
fn centroid_fallback(job: &Job) -> Option<Spot> {
    let win = &job.window;
    let plane = job.start.plane;
    let (cx, cy) = (
        0.5 * (win.width as f64 - 1.0),
        0.5 * (win.height as f64 - 1.0),
    );
    let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
    for j in job.own_box.y..job.own_box.bottom() {
        for i in job.own_box.x..job.own_box.right() {
            let idx = j * win.width + i;
            let bg = plane.0 + plane.1 * (i as f64 - cx) + plane.2 * (j as f64 - cy);
            let v = (win.values[idx] - bg).max(0.0);
            if win.used[idx] {
                (sx, sy, sw) = (sx + v * i as f64, sy + v * j as f64, sw + v);
            }
        }
    }
    (sw > 0.0).then(|| {
        let mut s = Spot::new(
            sx / sw + job.rect.x as f64,
            sy / sw + job.rect.y as f64,
            MethodKind::Auto,
        );
        s.model = SpotModel::Centroid;
        s.flux = sw;
        s.flags = job.candidate.flags | Flags::FALLBACK;
        s
    })
}

/// Of two spots closer than half a pixel (two candidates' fits that
/// converged on one spot), keeps the better determined one: the smaller
/// position uncertainty (a neighbour's fit that shares one width with a wide
/// beam describes the spot worse than the spot's own fit), else the brighter.
fn dedupe(spots: &mut Vec<Spot>) {
    spots.sort_by(|a, b| a.y.total_cmp(&b.y));
    let mut keep = vec![true; spots.len()];
    for a in 0..spots.len() {
        for b in a + 1..spots.len() {
            if spots[b].y - spots[a].y > 0.5 {
                break;
            }
            if keep[a] && keep[b] && (spots[a].x - spots[b].x).hypot(spots[a].y - spots[b].y) < 0.5
            {
                let weaker = if better(&spots[a], &spots[b]) { b } else { a };
                keep[weaker] = false;
            }
        }
    }
    let mut it = keep.iter();
    spots.retain(|_| *it.next().unwrap_or(&true));
}

/// Whether `a` is at least as well determined as `b` (see [`dedupe`]).
fn better(a: &Spot, b: &Spot) -> bool {
    let spread = |s: &Spot| match (s.sigma_x, s.sigma_y) {
        (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Some(x.hypot(y)),
        _ => None,
    };
    match (spread(a), spread(b)) {
        (Some(sa), Some(sb)) if sa != sb => sa < sb,
        (Some(_), None) => true,
        (None, Some(_)) => false,
        _ => a.flux >= b.flux,
    }
}

impl Locator for AutoLocator {
    fn kind(&self) -> MethodKind {
        MethodKind::Auto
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
        apply_border_contract(&mut found, Rect::full(frame.width(), frame.height()), trace);
        Ok(found)
    }
}

#[cfg(test)]
mod tests;
