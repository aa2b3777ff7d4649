//! The streaming pipeline of paper 2: stream → candidates → NMS → tracks → ROI
//! capture → fit, one type generic over the arithmetic of the fit and the α-β
//! filter ([`Backend`]): [`crate::fpga::reference::FpgaReference`] (f64) and
//! [`crate::fpga::fixed::FpgaFixed`] (fixed point) are its two instances.

use crate::error::Error;
use crate::fpga::backend::{Backend, FitCtx, Measured};
use crate::fpga::candidate::{
    BackgroundEstimate, BackgroundScratch, CandidateTest, Threshold as ThresholdRule, ThresholdMap,
    WindowHit, estimate_background, k_sigma_q8, resolve_threshold, stream_floor,
};
use crate::fpga::datapath::audit::Audit;
use crate::fpga::datapath::q::Fx;
use crate::fpga::datapath::signals::BgPix;
use crate::fpga::datapath::signals::{
    BgLevel, BgMad, MeshLevel, MeshNoise, MeshThr, NmsWsum, NmsWxsum, Seed, ThrAcc, Threshold,
};
use crate::fpga::fixed::fit::FitRecord;
use crate::fpga::frame_vectors::{FitKind, FitVector, FrameVectors, TrackVector};
use crate::fpga::kalman::{Filter2, FilterTrack, associate};
use crate::fpga::local_background::{
    RingGeometry, RingSums, RoiBackground, plane_background, ring_rect, ring_sums,
};
use crate::fpga::mesh::{Mesh, MeshScratch, estimate_mesh};
use crate::fpga::nms::{NmsScratch, SEED_FRAC_BITS, Survivor, suppress};
use crate::fpga::params::FpgaParams;
use crate::fpga::roi_fifo::{RoiWindow, capture, place};
use crate::fpga::scale::StreamScale;
use crate::fpga::stream::{ScanScratch, scan_candidates};
use crate::geom::Point;
use crate::geom::Rect;
use crate::image::{FrameView, ImageView, Pixel, SignalDepth};
use crate::locator::{Locator, SequenceLocator, TrackState, apply_border_contract};
use crate::spot::MethodKind;
use crate::spot::{Detections, Flags, Spot};
use crate::trace::{Trace, record};

/// Counters of the last processed frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PipelineStats {
    /// Candidate windows (eq. 1).
    pub candidates: usize,
    /// NMS survivors.
    pub survivors: usize,
    /// Surface fits run.
    pub fits: usize,
    /// Fits that fell back to the centroid.
    pub fallbacks: usize,
    /// Tracks re-acquired from the detector after their ROI missed.
    pub reacquired: usize,
    /// Tracks born.
    pub births: usize,
    /// Tracks deleted.
    pub deaths: usize,
    /// Live tracks after the frame.
    pub tracks: usize,
    /// The candidate FIFO overflowed (no survivors this frame).
    pub candidate_overflow: bool,
    /// The background estimate used.
    pub background: BackgroundEstimate,
    /// The threshold T used, stream units (with the local threshold: the
    /// lowest tile threshold).
    pub threshold: u32,
    /// Sequence mode: the scene changed, so this frame was detected with its
    /// own background statistics instead of the previous frame's latched ones.
    pub scene_change: bool,
}

#[derive(Clone, Copy, Debug)]
struct FrameFormat {
    scale: StreamScale,
    saturation: u32,
    lanes: usize,
    /// Stream → input grey values.
    to_input: f64,
}

/// What the stages of one frame share: the format, the background and the
/// candidate test the fits use.
#[derive(Clone, Debug)]
struct FrameSetup {
    fmt: FrameFormat,
    bg: BackgroundEstimate,
    test: CandidateTest,
    /// The latched background/mesh of the previous frame was replaced by this
    /// frame's own because the scene changed (sequence mode).
    scene_change: bool,
}

/// The optional records of one frame: the viewer's trace and the golden vectors.
struct Records<'r, 't> {
    trace: Option<&'r mut Trace>,
    vectors: Option<&'t mut FrameVectors>,
}

/// Paper 2's streaming path with the fit and the α-β filter in the arithmetic
/// of `B` (see [`crate::fpga`] for the stages).
///
/// As a [`Locator`], one frame: full-frame detection and a fit at every NMS
/// survivor (no track is touched). As a [`SequenceLocator`]: full-frame detection
/// every frame, ROI fits at each track's prediction, α-β update, birth and death
/// of tracks. `Spot::id` is then the stable track id, `Spot::predicted` the
/// prediction the ROI was placed at, `Spot::filtered` the filtered position;
/// `x`, `y` are always the fit's (or its flagged fallback's) centre.
#[derive(Debug)]
pub struct Fpga<B: Backend> {
    params: FpgaParams,
    backend: B,
    /// The bit-width audit of every signal produced since construction (the
    /// integer stages' and, with the fixed backend, the fit's and filter's).
    pub(crate) audit: Audit,
    stats: PipelineStats,
    tracks: Vec<FilterTrack<B::Filter>>,
    next_id: u32,
    prev_bg: Option<BackgroundEstimate>,
    prev_mesh: Option<Mesh>,
    scan: ScanScratch,
    bg: BackgroundScratch,
    mesh: MeshScratch,
    nms: NmsScratch,
    cands: Vec<WindowHit>,
    survivors: Vec<Survivor>,
    roi: Vec<u32>,
    bgpix: Vec<i32>,
    ring: Option<RingGeometry>,
    preds: Vec<Point>,
    surv_pts: Vec<Point>,
    pairs: Vec<(f64, usize, usize)>,
    assoc: Vec<Option<usize>>,
    claimed: Vec<bool>,
    measured: Vec<(usize, Measured)>,
    dead: Vec<bool>,
    was_measured: Vec<bool>,
}

/// The seed format of a point (round half up to 8 fraction bits).
fn seed_q(p: Point) -> (i64, i64) {
    let s = (SEED_FRAC_BITS as f64).exp2();
    let q = |v: f64| {
        if v.is_finite() {
            (v * s + 0.5)
                .floor()
                .clamp(-(1i64 << 40) as f64, (1i64 << 40) as f64) as i64
        } else {
            0
        }
    };
    (q(p.x), q(p.y))
}

fn seed_point(q: (i64, i64)) -> Point {
    let s = (SEED_FRAC_BITS as f64).exp2();
    Point::new(q.0 as f64 / s, q.1 as f64 / s)
}

/// Whether a 3×3 window wholly inside the ROI `rect` (pixels `px`) passes the
/// candidate test, each pixel against its own `T`.
fn roi_has_candidate(px: &[u32], rect: Rect, test: &CandidateTest) -> bool {
    let n = rect.width;
    let hot = |x: usize, y: usize| px[y * n + x] >= test.threshold_at(rect.x + x, rect.y + y);
    for cy in 1..n - 1 {
        for cx in 1..n - 1 {
            let mut count = 0u32;
            for y in cy - 1..=cy + 1 {
                for x in cx - 1..=cx + 1 {
                    count += u32::from(hot(x, y));
                }
            }
            let peak = || {
                let c = px[cy * n + cx];
                (cy - 1..=cy + 1).all(|y| (cx - 1..=cx + 1).all(|x| px[y * n + x] <= c))
            };
            if test.passes(count, peak) {
                return true;
            }
        }
    }
    false
}

impl<B: Backend> Fpga<B> {
    /// A pipeline; the parameters are validated here, once.
    pub fn new(params: FpgaParams) -> Result<Self, Error> {
        params.validate()?;
        let ring = (params.roi.background == RoiBackground::RingPlane).then(|| {
            let t = params.roi.ring_width;
            RingGeometry::new(params.roi.size + 2 * (params.roi.ring_margin + t - 1), t)
        });
        Ok(Fpga {
            backend: B::new(&params),
            params,
            audit: Audit::new(),
            stats: PipelineStats::default(),
            tracks: Vec::new(),
            next_id: 0,
            prev_bg: None,
            prev_mesh: None,
            scan: ScanScratch::default(),
            bg: BackgroundScratch::default(),
            mesh: MeshScratch::default(),
            nms: NmsScratch::default(),
            cands: Vec::new(),
            survivors: Vec::new(),
            roi: Vec::new(),
            bgpix: Vec::new(),
            ring,
            preds: Vec::new(),
            surv_pts: Vec::new(),
            pairs: Vec::new(),
            assoc: Vec::new(),
            claimed: Vec::new(),
            measured: Vec::new(),
            dead: Vec::new(),
            was_measured: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &FpgaParams {
        &self.params
    }

    /// Counters of the last frame.
    pub fn stats(&self) -> PipelineStats {
        self.stats
    }

    /// The predictions for the next frame, one per live track: `(id, position)`.
    pub fn predictions(&self) -> Vec<(u32, Point)> {
        self.tracks
            .iter()
            .map(|t| (t.id, t.filter.predict()))
            .collect()
    }

    /// One frame: single-frame detection (`sequence = false`) or the next frame
    /// of the sequence, recording into `vectors` when given.
    pub(crate) fn run(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
        vectors: Option<&mut FrameVectors>,
        sequence: bool,
    ) -> Result<Detections, Error> {
        let mut rec = Records { trace, vectors };
        // The input width and saturation follow the frame's signal depth.
        let depth = frame.depth_with(self.params.stream.saturation);
        let mut det = match frame {
            FrameView::U8(v) => self.process(&v, &depth, &mut rec, sequence),
            FrameView::U16(v) => self.process(&v, &depth, &mut rec, sequence),
        }?;
        det.depth = Some(depth);
        Ok(det)
    }

    fn format(&self, depth: &SignalDepth) -> Result<FrameFormat, Error> {
        let scale = self.params.stream.scale_for(depth)?;
        let saturation = self.params.stream.stream_saturation(scale, depth);
        let to_input = (scale.input_bits as f64 - scale.stream_bits as f64).exp2();
        Ok(FrameFormat {
            scale,
            saturation,
            lanes: self.params.stream.lanes,
            to_input,
        })
    }

    /// Places the ROI at `seed`, captures it with its background and fits it.
    /// `None` when the frame is smaller than the ROI.
    fn measure<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        setup: &FrameSetup,
        seed: (i64, i64),
        prev_grey: Option<f64>,
        kind: FitKind,
        track: Option<u32>,
        rec: &mut Records<'_, '_>,
    ) -> Option<(Measured, RoiWindow)> {
        let fmt = setup.fmt;
        let window = place(
            seed.0,
            seed.1,
            &self.params.roi,
            view.width(),
            view.height(),
        )?;
        capture(view, fmt.scale, fmt.lanes, window.rect, &mut self.roi);
        let ring = self.local_background(view, fmt, &setup.bg, window.rect);
        record(&mut rec.trace, |t| t.fpga_rois.push(window.rect));
        let ctx = FitCtx {
            pixels: &self.roi,
            window,
            seed_q: seed,
            background: &self.bgpix,
            saturation: fmt.saturation,
            stream_bits: fmt.scale.stream_bits,
            prev_grey,
        };
        let mut fit_rec = rec.vectors.as_ref().map(|_| FitRecord::default());
        let mut m = self.backend.fit(&ctx, &mut self.audit, fit_rec.as_mut());
        // A centre the window cannot be centred on (closer than n/2 − 1 px to an
        // edge) has its support cut by the frame, even if the ROI was not clamped.
        let n = window.rect.width as f64;
        let lo = n / 2.0 - 1.0;
        // A fallback position (a weighted centroid of what the frame kept) is
        // pulled inward by the cut — a spot at x = 1.5 comes out at 2.5 — so
        // it gets a pixel more of margin.
        let margin = if m.fallback.is_some() { 1.0 } else { 0.0 };
        let inside = |c: f64, len: usize| c >= lo + margin && c < len as f64 - n / 2.0 - margin;
        m.flags.set_if(
            Flags::BORDER,
            !(inside(m.x, view.width()) && inside(m.y, view.height())),
        );
        self.stats.fits += 1;
        self.stats.fallbacks += usize::from(m.fallback.is_some());
        if let (Some(v), Some(fit_rec)) = (rec.vectors.as_deref_mut(), fit_rec) {
            v.fits.push(FitVector {
                kind,
                track,
                window,
                seed_q: seed,
                pixels: self.roi.clone(),
                ring,
                background: self.bgpix.clone(),
                record: fit_rec,
                out_q: m.raw.unwrap_or_default(),
                flags: m.flags,
            });
        }
        Some((m, window))
    }

    /// Fills `self.bgpix` with the background of each pixel of the ROI `rect`:
    /// the ring plane when configured and the ring fits in the frame, else the
    /// frame level. Returns the ring's accumulators when they were used.
    fn local_background<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        fmt: FrameFormat,
        bg: &BackgroundEstimate,
        rect: Rect,
    ) -> Option<RingSums> {
        let ring = self.ring.and_then(|g| {
            let roi = &self.params.roi;
            let r = ring_rect(
                rect,
                roi.ring_margin,
                roi.ring_width,
                view.width(),
                view.height(),
            )?;
            Some((g, r))
        });
        match ring {
            Some((geom, r)) => {
                let sums = ring_sums(view, fmt.scale, &geom, r, &mut self.audit);
                plane_background(&sums, &geom, rect, &mut self.audit, &mut self.bgpix);
                Some(sums)
            }
            None => {
                let level = Fx::<BgPix>::exact(i128::from(bg.level), &mut self.audit).raw() as i32;
                self.bgpix.clear();
                self.bgpix.resize(rect.area(), level);
                None
            }
        }
    }

    fn spot(&self, m: &Measured, fmt: FrameFormat) -> Spot {
        let mut s = Spot::new(m.x, m.y, B::KIND);
        s.radius = 0.5 * (m.sigma_x + m.sigma_y);
        s.sigma_x = m.std.map(|v| v.0);
        s.sigma_y = m.std.map(|v| v.1);
        s.peak = m.peak * fmt.to_input;
        s.flux = m.flux * fmt.to_input;
        s.flags = m.flags;
        s
    }

    fn process<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        depth: &SignalDepth,
        rec: &mut Records<'_, '_>,
        sequence: bool,
    ) -> Result<Detections, Error> {
        let fmt = self.format(depth)?;
        self.audit.begin_frame();
        self.stats = PipelineStats::default();
        let setup = self.frame_setup(view, fmt, sequence);
        self.detect(view, &setup, rec);
        let mut spots = Vec::new();
        if sequence {
            self.track_frame(view, &setup, rec, &mut spots);
        } else {
            self.fit_survivors(view, &setup, rec, &mut spots);
        }
        if self.params.strict_overflow
            && let Some((signal, value, format)) = self.audit.first_overflow_in_frame()
        {
            return Err(Error::Overflow {
                signal: signal.to_string(),
                value,
                format: format.to_string(),
            });
        }
        let bg = setup.bg;
        let mut det = Detections::empty(view.width(), view.height());
        det.background = Some(bg.level as f64 * fmt.to_input);
        det.noise = Some(bg.noise() * fmt.to_input);
        det.spots = spots;
        // The frame-level status: re-detected with its own statistics.
        det.reacquired = setup.scene_change;
        if setup.scene_change {
            record(&mut rec.trace, |t| {
                t.notes.push(
                    "fpga: scene change (background moved); frame detected with its own statistics, not the latched ones".into(),
                )
            });
        }
        if sequence {
            // Reading order, but keep the stable track ids.
            det.spots.sort_by(|a, b| {
                a.y.total_cmp(&b.y)
                    .then(a.x.total_cmp(&b.x))
                    .then(a.id.cmp(&b.id))
            });
        } else {
            det.sort();
        }
        Ok(det)
    }

    /// The frame's background estimate, the one its fits use and the candidate
    /// test they imply.
    fn frame_setup<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        fmt: FrameFormat,
        sequence: bool,
    ) -> FrameSetup {
        let bg_now = match self.params.candidate.background.fixed_level {
            Some(level) => BackgroundEstimate {
                level,
                mad: 0,
                samples: 0,
            },
            None => estimate_background(
                view,
                fmt.scale,
                &self.params.candidate.background,
                &mut self.bg,
            ),
        };
        let rule = self.params.candidate.threshold.clone();
        let floor = match rule {
            ThresholdRule::Local { floor, .. } => stream_floor(floor, fmt.scale),
            _ => 1,
        };
        // In a sequence the fits of frame k use frame k−1's histogram and mesh
        // (the RTL latches them at the end of the frame); the first frame uses
        // its own, and so does a frame whose scene changed (a latched black
        // frame would put every pixel of a lit one above T: the frame is
        // re-detected with its own statistics and says so).
        let mesh_now = matches!(rule, ThresholdRule::Local { .. })
            .then(|| estimate_mesh(view, fmt.scale, &self.params.candidate.mesh, &mut self.mesh));
        let mut scene_change = false;
        let (bg, mesh) = if sequence {
            let changed = match (&self.prev_mesh, &mesh_now) {
                (Some(prev), Some(now)) => prev.scene_changed(now, floor),
                _ => self.prev_bg.is_some_and(|p| {
                    let tol = 4 * p.mad.max(bg_now.mad).max(floor).max(1);
                    p.level.abs_diff(bg_now.level) > tol
                }),
            };
            scene_change = changed;
            let bg = match self.prev_bg {
                Some(p) if !changed => p,
                _ => bg_now,
            };
            let mesh = match (&self.prev_mesh, &mesh_now) {
                (Some(p), Some(_)) if !changed => Some(p.clone()),
                _ => mesh_now.clone(),
            };
            self.prev_bg = Some(bg_now);
            self.prev_mesh = mesh_now;
            (bg, mesh)
        } else {
            (bg_now, mesh_now)
        };
        let map = match (&rule, mesh) {
            (ThresholdRule::Local { k, .. }, Some(mut m)) => {
                m.resolve(k_sigma_q8(*k), floor, fmt.saturation);
                ThresholdMap::Mesh(m)
            }
            _ => ThresholdMap::Flat(resolve_threshold(&rule, &bg, fmt.scale)),
        };
        let test = CandidateTest {
            map,
            min_count: self.params.candidate.min_count,
            peak_count: self.params.candidate.peak_count,
        };
        self.stats.background = bg;
        self.stats.threshold = test.summary();
        self.stats.scene_change = scene_change;
        FrameSetup {
            fmt,
            bg,
            test,
            scene_change,
        }
    }

    /// The detector: candidate scan and NMS into `self.survivors`, with their
    /// signals audited and recorded.
    fn detect<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        setup: &FrameSetup,
        rec: &mut Records<'_, '_>,
    ) {
        let (fmt, bg, test) = (setup.fmt, setup.bg, &setup.test);
        let threshold = test.summary();
        // The integer stages' signals, audited like the fit's.
        Fx::<BgLevel>::exact(i128::from(bg.level), &mut self.audit);
        Fx::<BgMad>::exact(i128::from(bg.mad), &mut self.audit);
        match &test.map {
            ThresholdMap::Flat(t) => {
                Fx::<Threshold>::exact(i128::from(*t), &mut self.audit);
            }
            ThresholdMap::Mesh(m) => {
                for t in &m.tiles {
                    Fx::<MeshLevel>::exact(i128::from(t.level), &mut self.audit);
                    Fx::<MeshNoise>::exact(i128::from(t.noise), &mut self.audit);
                    Fx::<MeshThr>::exact(i128::from(t.threshold), &mut self.audit);
                }
                for (x, y) in m.extreme_points() {
                    Fx::<ThrAcc>::exact(i128::from(m.acc_at(x, y)), &mut self.audit);
                }
            }
        }
        scan_candidates(view, fmt.scale, test, &mut self.scan, &mut self.cands);
        let fifo_ok = suppress(
            &self.cands,
            &self.params.nms,
            &mut self.nms,
            &mut self.survivors,
        );
        self.stats.candidates = self.cands.len();
        self.stats.survivors = self.survivors.len();
        for s in &self.survivors {
            Fx::<NmsWsum>::exact(i128::from(s.weight), &mut self.audit);
            Fx::<NmsWxsum>::exact(i128::from(s.wx), &mut self.audit);
            Fx::<NmsWxsum>::exact(i128::from(s.wy), &mut self.audit);
            Fx::<Seed>::exact(i128::from(s.x_q), &mut self.audit);
            Fx::<Seed>::exact(i128::from(s.y_q), &mut self.audit);
        }
        self.stats.candidate_overflow = !fifo_ok;
        record(&mut rec.trace, |t| {
            t.threshold(
                view.rect(),
                "fpga_threshold",
                threshold as f64 * fmt.to_input,
            );
            t.fpga_candidates.extend(
                self.cands
                    .iter()
                    .map(|c| Point::new(c.x as f64, c.y as f64)),
            );
            t.nms_survivors
                .extend(self.survivors.iter().map(Survivor::position));
            if !fifo_ok {
                t.notes.push(format!(
                    "fpga: {} candidates overflow the candidate FIFO ({}); frame skipped",
                    self.cands.len(),
                    self.params.nms.max_candidates
                ));
            }
        });
        if let Some(v) = rec.vectors.as_deref_mut() {
            v.background = bg;
            v.threshold = threshold;
            v.mesh = match &test.map {
                ThresholdMap::Mesh(m) => Some(m.clone()),
                ThresholdMap::Flat(_) => None,
            };
            v.candidates = self.cands.clone();
            v.survivors = self.survivors.clone();
        }
    }

    /// Single frame: a fit at every survivor (a flagged seed where no ROI fits).
    fn fit_survivors<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        setup: &FrameSetup,
        rec: &mut Records<'_, '_>,
        spots: &mut Vec<Spot>,
    ) {
        let survivors = std::mem::take(&mut self.survivors);
        for s in &survivors {
            let seed = (s.x_q, s.y_q);
            match self.measure(view, setup, seed, None, FitKind::Detect, None, rec) {
                Some((m, _)) => spots.push(self.spot(&m, setup.fmt)),
                None => {
                    let p = seed_point(seed);
                    let mut sp = Spot::new(p.x, p.y, B::KIND);
                    sp.flags = Flags::FALLBACK | Flags::BORDER;
                    spots.push(sp);
                }
            }
        }
        self.survivors = survivors;
    }

    /// One frame of the sequence: predict and associate, measure every track,
    /// drop duplicates, update or coast the filters, give birth, report.
    fn track_frame<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        setup: &FrameSetup,
        rec: &mut Records<'_, '_>,
        spots: &mut Vec<Spot>,
    ) {
        self.predict_and_associate(view, rec);
        let mut measured = std::mem::take(&mut self.measured);
        self.measure_tracks(view, setup, rec, &mut measured);
        let mut dead = std::mem::take(&mut self.dead);
        self.mark_duplicates(&measured, &mut dead);
        self.update_tracks(&measured, &mut dead, setup.fmt, spots);
        self.measured = measured;
        self.dead = dead;
        self.births(view, setup, rec, spots);
        self.stats.tracks = self.tracks.len();
        record(&mut rec.trace, |t| {
            t.kalman_predictions
                .extend(self.tracks.iter().map(|k| k.filter.predict()))
        });
        if let Some(v) = rec.vectors.as_deref_mut() {
            v.tracks = self
                .tracks
                .iter()
                .map(|t| TrackVector {
                    id: t.id,
                    state: t.filter.raw_state().unwrap_or_default(),
                    missed: t.missed,
                })
                .collect();
        }
    }

    /// Each track's prediction, and the gated one-to-one match of the tracks to
    /// this frame's survivors (`self.assoc`; `self.claimed` marks the matched
    /// survivors).
    fn predict_and_associate<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        rec: &mut Records<'_, '_>,
    ) {
        self.preds.clear();
        self.preds
            .extend(self.tracks.iter().map(|t| t.filter.predict()));
        self.surv_pts.clear();
        self.surv_pts
            .extend(self.survivors.iter().map(Survivor::position));
        associate(
            &self.preds,
            &self.surv_pts,
            self.params.kalman.gate,
            &mut self.pairs,
            &mut self.assoc,
        );
        record(&mut rec.trace, |t| {
            t.rois_predicted.extend(self.preds.iter().filter_map(|p| {
                let q = seed_q(*p);
                place(q.0, q.1, &self.params.roi, view.width(), view.height()).map(|w| w.rect)
            }))
        });
        self.claimed.clear();
        self.claimed.resize(self.survivors.len(), false);
        for a in self.assoc.iter().flatten() {
            self.claimed[*a] = true;
        }
    }

    /// Measures every track: at its prediction, else re-acquired at its
    /// survivor. `measured` receives `(track index, measurement)`.
    fn measure_tracks<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        setup: &FrameSetup,
        rec: &mut Records<'_, '_>,
        measured: &mut Vec<(usize, Measured)>,
    ) {
        measured.clear();
        let tracks = std::mem::take(&mut self.tracks);
        for (i, t) in tracks.iter().enumerate() {
            let pred_q = seed_q(self.preds[i]);
            let pred_q = (
                Fx::<Seed>::exact(i128::from(pred_q.0), &mut self.audit).raw(),
                Fx::<Seed>::exact(i128::from(pred_q.1), &mut self.audit).raw(),
            );
            let mut got = None;
            let mut blind = false;
            if let Some(w) = place(
                pred_q.0,
                pred_q.1,
                &self.params.roi,
                view.width(),
                view.height(),
            ) {
                capture(
                    view,
                    setup.fmt.scale,
                    setup.fmt.lanes,
                    w.rect,
                    &mut self.roi,
                );
                if roi_has_candidate(&self.roi, w.rect, &setup.test) {
                    got = self.measure(
                        view,
                        setup,
                        pred_q,
                        t.grey,
                        FitKind::Predict,
                        Some(t.id),
                        rec,
                    );
                    // A window wholly on a saturated plateau carries no position:
                    // its fallback would echo the prediction back.
                    blind = self.roi.iter().all(|&p| p >= setup.fmt.saturation);
                }
            }
            // Re-acquire from the detector when the ROI at the prediction held no
            // spot, or its fit failed (the spot sits off the predicted window).
            // The re-acquired measurement replaces a failed one even when it falls
            // back itself: its ROI sits where the detector saw the spot now, the
            // predicted one where the filter guessed (an over-exposed disc fails
            // every fit, and a fallback at the prediction would only echo the
            // prediction back into the filter).
            let failed = got.as_ref().is_none_or(|(m, _)| m.fallback.is_some());
            if failed && let Some(s) = self.assoc[i] {
                let sv = self.survivors[s];
                let again = self.measure(
                    view,
                    setup,
                    (sv.x_q, sv.y_q),
                    t.grey,
                    FitKind::Reacquire,
                    Some(t.id),
                    rec,
                );
                if let Some((mut m, w)) = again {
                    m.flags.insert(Flags::REACQUIRED);
                    got = Some((m, w));
                    self.stats.reacquired += 1;
                }
            }
            // A prediction that landed on a saturated plateau (a disc larger than
            // the window, the prediction off by more than the gate, so no
            // survivor to re-acquire) is no measurement: the track coasts and the
            // detector's survivor there gives birth to a track at the spot,
            // instead of a spurious spot at the prediction.
            let echo = blind
                && got.as_ref().is_some_and(|(m, _)| {
                    m.fallback.is_some() && !m.flags.contains(Flags::REACQUIRED)
                });
            if let Some((m, _)) = got
                && !echo
            {
                measured.push((i, m));
            }
        }
        self.tracks = tracks;
    }

    /// Duplicates: of two tracks whose measurements lie closer than
    /// `min_separation`, the younger goes (`dead[track index]`).
    fn mark_duplicates(&self, measured: &[(usize, Measured)], dead: &mut Vec<bool>) {
        let sep = self.params.kalman.min_separation;
        let sep2 = sep * sep;
        dead.clear();
        dead.resize(self.tracks.len(), false);
        for a in 0..measured.len() {
            for b in a + 1..measured.len() {
                let (ia, ma) = (&measured[a].0, &measured[a].1);
                let (ib, mb) = (&measured[b].0, &measured[b].1);
                if Point::new(ma.x, ma.y).distance_sq(Point::new(mb.x, mb.y)) < sep2 {
                    let younger = if self.tracks[*ia].id > self.tracks[*ib].id {
                        *ia
                    } else {
                        *ib
                    };
                    dead[younger] = true;
                }
            }
        }
    }

    /// The α-β update of every measured track (reported as a spot), the coast of
    /// every other one; tracks past `max_missed` and duplicates are deleted.
    fn update_tracks(
        &mut self,
        measured: &[(usize, Measured)],
        dead: &mut [bool],
        fmt: FrameFormat,
        spots: &mut Vec<Spot>,
    ) {
        let kp = &self.params.kalman;
        let mut was_measured = std::mem::take(&mut self.was_measured);
        was_measured.clear();
        was_measured.resize(self.tracks.len(), false);
        for (i, m) in measured {
            if dead[*i] {
                continue;
            }
            was_measured[*i] = true;
            let mut s = self.spot(m, fmt);
            let t = &mut self.tracks[*i];
            t.filter.update(Point::new(m.x, m.y), kp, &mut self.audit);
            t.missed = 0;
            t.age += 1;
            t.grey = Some(m.grey_next);
            t.radius = s.radius;
            s.id = t.id;
            s.predicted = Some(self.preds[*i]);
            s.filtered = Some(t.filter.position());
            spots.push(s);
        }
        for i in 0..self.tracks.len() {
            if !was_measured[i] && !dead[i] {
                let t = &mut self.tracks[i];
                t.filter.coast(&mut self.audit);
                t.missed += 1;
                t.age += 1;
                t.radius = f64::NAN;
                if t.missed > kp.max_missed {
                    dead[i] = true;
                }
            }
        }
        let before = self.tracks.len();
        let mut k = 0;
        self.tracks.retain(|_| {
            k += 1;
            !dead[k - 1]
        });
        self.stats.deaths = before - self.tracks.len();
        self.was_measured = was_measured;
    }

    /// Births: survivors no track claimed and no measured spot explains start a
    /// track, measured at once; beyond `max_tracks` the spot is still measured
    /// and reported, untracked.
    fn births<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        setup: &FrameSetup,
        rec: &mut Records<'_, '_>,
        spots: &mut Vec<Spot>,
    ) {
        let (gate, max_tracks) = (self.params.kalman.gate, self.params.kalman.max_tracks);
        let survivors = std::mem::take(&mut self.survivors);
        for (si, sv) in survivors.iter().enumerate() {
            if self.claimed[si] {
                continue;
            }
            let p = sv.position();
            if spots.iter().any(|s| s.center().distance(p) <= gate) {
                continue;
            }
            let seed = (sv.x_q, sv.y_q);
            if self.tracks.len() >= max_tracks {
                // No capture unit left for a new track: the spot is still measured
                // and reported (id u32::MAX, no prediction), never dropped.
                if let Some((m, _)) =
                    self.measure(view, setup, seed, None, FitKind::Detect, None, rec)
                {
                    let mut s = self.spot(&m, setup.fmt);
                    s.id = u32::MAX;
                    spots.push(s);
                    record(&mut rec.trace, |t| {
                        t.notes.push(format!(
                            "fpga: track table full ({max_tracks}), spot at {p:?} untracked"
                        ))
                    });
                }
                continue;
            }
            let id = self.next_id;
            if let Some((m, _)) =
                self.measure(view, setup, seed, None, FitKind::Detect, Some(id), rec)
            {
                self.next_id += 1;
                let filter =
                    B::Filter::init(Point::new(m.x, m.y), &self.params.kalman, &mut self.audit);
                let mut s = self.spot(&m, setup.fmt);
                s.id = id;
                s.filtered = Some(filter.position());
                self.tracks.push(FilterTrack {
                    id,
                    filter,
                    missed: 0,
                    age: 0,
                    grey: Some(m.grey_next),
                    radius: s.radius,
                });
                spots.push(s);
                self.stats.births += 1;
            }
        }
        self.survivors = survivors;
    }
}

impl<B: Backend> Locator for Fpga<B> {
    fn kind(&self) -> MethodKind {
        B::KIND
    }

    /// Single-frame detection and fit in one pass (no tracks are touched).
    fn locate(
        &mut self,
        frame: FrameView<'_>,
        mut trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let mut found = self.run(frame, trace.as_deref_mut(), None, false)?;
        let full = Rect::full(frame.width(), frame.height());
        apply_border_contract(&mut found, full, trace);
        Ok(found)
    }
}

impl<B: Backend> SequenceLocator for Fpga<B> {
    fn kind(&self) -> MethodKind {
        B::KIND
    }

    /// The sequence API: full-frame detection, ROI fits at each track's
    /// prediction, α-β update, birth and death of tracks.
    fn process_frame(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        self.run(frame, trace, None, true)
    }

    /// Forgets the tracks and the previous frame's background (the audit is kept).
    fn reset(&mut self) {
        self.tracks.clear();
        self.next_id = 0;
        self.prev_bg = None;
        self.prev_mesh = None;
    }

    /// The live tracks: the filtered position and velocity; the radius of the
    /// spot measured in the last frame (NaN for a track that coasted through it).
    fn tracks(&self) -> Vec<TrackState> {
        self.tracks
            .iter()
            .map(|t| TrackState {
                id: t.id,
                position: t.filter.position(),
                velocity: t.filter.velocity(),
                radius: t.radius,
                missed: t.missed,
                age: t.age,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_format_rounds_half_up() {
        assert_eq!(seed_q(Point::new(1.0, -0.5)), (256, -128));
        assert_eq!(seed_q(Point::new(1.001953125, f64::NAN)), (257, 0));
        assert_eq!(seed_point((384, 0)), Point::new(1.5, 0.0));
    }

    #[test]
    fn presence_needs_a_whole_window() {
        let mut px = vec![0u32; 36];
        for y in 0..3 {
            for x in 3..6 {
                px[y * 6 + x] = 100;
            }
        }
        let r = Rect::new(10, 20, 6, 6);
        let t = CandidateTest::flat(50, 9);
        assert!(roi_has_candidate(&px, r, &t));
        px[6 + 4] = 0;
        assert!(!roi_has_candidate(&px, r, &t));
        assert!(roi_has_candidate(&px, r, &CandidateTest::flat(50, 8)));
    }
}
