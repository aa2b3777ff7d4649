//! The pipeline both FPGA models share: stream → candidates → NMS → tracks →
//! ROI capture → fit. Only the fit backend (and its α-β filter) differs.

use crate::error::Error;
use crate::fpga::FpgaParams;
use crate::fpga::candidate::{
    BackgroundEstimate, BackgroundScratch, Candidate, CandidateTest, estimate_background,
    resolve_threshold,
};
use crate::fpga::datapath::audit::Audit;
use crate::fpga::datapath::q::Fx;
use crate::fpga::datapath::signals::BgPix;
use crate::fpga::datapath::signals::{BgLevel, BgMad, NmsWsum, NmsWxsum, Seed, Threshold};
use crate::fpga::fixed::fit::FitRecord;
use crate::fpga::kalman::{Filter2, Track, associate};
use crate::fpga::local_background::{
    RingGeometry, RingSums, RoiBackground, plane_background, ring_rect, ring_sums,
};
use crate::fpga::nms::{NmsScratch, SEED_FRAC_BITS, Survivor, suppress};
use crate::fpga::roi_fifo::{RoiWindow, capture, place};
use crate::fpga::stream::{ScanScratch, StreamScale, scan_candidates};
use crate::fpga::surface_fit::FallbackReason;
use crate::fpga::vectors::{FitKind, FitVector, FrameVectors, TrackVector};
use crate::geom::Point;
use crate::geom::Rect;
use crate::image::{FrameView, ImageView, Pixel};
use crate::spot::MethodKind;
use crate::spot::{Detections, Flags, Spot};
use crate::trace::{Trace, record};

/// What a fit backend needs for one ROI.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FitCtx<'a> {
    pub pixels: &'a [u32],
    pub window: RoiWindow,
    pub seed_q: (i64, i64),
    /// Per-pixel background (`bg_pix`), row-major like `pixels`.
    pub background: &'a [i32],
    pub saturation: u32,
    pub stream_bits: u32,
    /// Eq. (19) state of the track (grey std for f64, raw κ for fixed).
    pub prev_grey: Option<f64>,
}

/// What a fit backend returns.
#[derive(Clone, Debug)]
pub(crate) struct Measured {
    pub x: f64,
    pub y: f64,
    pub sigma_x: f64,
    pub sigma_y: f64,
    /// Per-axis 1σ uncertainty of the centre, pixels.
    pub std: Option<(f64, f64)>,
    pub peak: f64,
    pub flux: f64,
    pub flags: Flags,
    pub grey_next: f64,
    pub raw: Option<(i64, i64)>,
    pub fallback: Option<FallbackReason>,
}

/// The arithmetic of the fit and of the α-β filter.
pub(crate) trait Backend: Send + std::fmt::Debug {
    type Filter: Filter2;
    const KIND: MethodKind;
    fn new(params: &FpgaParams) -> Self;
    fn fit(&mut self, ctx: &FitCtx<'_>, audit: &mut Audit, rec: Option<&mut FitRecord>)
    -> Measured;
}

/// Counters of the last processed frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameStats {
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
    /// The threshold T used, stream units.
    pub threshold: u32,
}

#[derive(Clone, Copy, Debug)]
struct FrameFormat {
    scale: StreamScale,
    saturation: u32,
    lanes: usize,
    /// Stream → input grey values.
    to_input: f64,
}

/// The shared pipeline.
#[derive(Debug)]
pub(crate) struct Pipeline<B: Backend> {
    pub params: FpgaParams,
    pub backend: B,
    pub audit: Audit,
    pub stats: FrameStats,
    pub tracks: Vec<Track<B::Filter>>,
    next_id: u32,
    prev_bg: Option<BackgroundEstimate>,
    scan: ScanScratch,
    bg: BackgroundScratch,
    nms: NmsScratch,
    cands: Vec<Candidate>,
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
pub(crate) fn seed_q(p: Point) -> (i64, i64) {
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

/// Whether a 3×3 window wholly inside the ROI passes the candidate test.
fn roi_has_candidate(px: &[u32], n: usize, test: CandidateTest) -> bool {
    for cy in 1..n - 1 {
        for cx in 1..n - 1 {
            let mut count = 0u32;
            for y in cy - 1..=cy + 1 {
                for x in cx - 1..=cx + 1 {
                    count += u32::from(px[y * n + x] >= test.threshold);
                }
            }
            if count >= u32::from(test.min_count) {
                return true;
            }
        }
    }
    false
}

impl<B: Backend> Pipeline<B> {
    /// The live tracks: `(id, filtered position, velocity per frame, missed, age)`.
    pub fn track_states(&self) -> Vec<(u32, Point, Point, u32, u32)> {
        self.tracks
            .iter()
            .map(|t| {
                (
                    t.id,
                    t.filter.position(),
                    t.filter.velocity(),
                    t.missed,
                    t.age,
                )
            })
            .collect()
    }

    pub fn new(params: FpgaParams) -> Result<Self, Error> {
        params.validate()?;
        let ring = (params.roi.background == RoiBackground::RingPlane).then(|| {
            let t = params.roi.ring_width;
            RingGeometry::new(params.roi.size + 2 * (params.roi.ring_margin + t - 1), t)
        });
        Ok(Pipeline {
            backend: B::new(&params),
            params,
            audit: Audit::new(),
            stats: FrameStats::default(),
            tracks: Vec::new(),
            next_id: 0,
            prev_bg: None,
            scan: ScanScratch::default(),
            bg: BackgroundScratch::default(),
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

    /// Forgets the tracks and the previous frame's background.
    pub fn reset(&mut self) {
        self.tracks.clear();
        self.next_id = 0;
        self.prev_bg = None;
    }

    pub fn run(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
        vectors: Option<&mut FrameVectors>,
        sequence: bool,
    ) -> Result<Detections, Error> {
        match frame {
            FrameView::U8(v) => self.process(&v, trace, vectors, sequence),
            FrameView::U16(v) => self.process(&v, trace, vectors, sequence),
        }
    }

    fn format<P: Pixel>(&self) -> Result<FrameFormat, Error> {
        let scale = self.params.stream.scale(P::BITS)?;
        let saturation = self.params.stream.stream_saturation(scale);
        let to_input = (scale.input_bits as f64 - scale.stream_bits as f64).exp2();
        Ok(FrameFormat {
            scale,
            saturation,
            lanes: self.params.stream.lanes,
            to_input,
        })
    }

    fn measure<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        fmt: FrameFormat,
        bg: &BackgroundEstimate,
        seed: (i64, i64),
        prev_grey: Option<f64>,
        kind: FitKind,
        track: Option<u32>,
        trace: &mut Option<&mut Trace>,
        vectors: &mut Option<&mut FrameVectors>,
    ) -> Option<(Measured, RoiWindow)> {
        let window = place(
            seed.0,
            seed.1,
            &self.params.roi,
            view.width(),
            view.height(),
        )?;
        capture(view, fmt.scale, fmt.lanes, window.rect, &mut self.roi);
        let ring = self.local_background(view, fmt, bg, window.rect);
        record(trace, |t| t.fpga_rois.push(window.rect));
        let ctx = FitCtx {
            pixels: &self.roi,
            window,
            seed_q: seed,
            background: &self.bgpix,
            saturation: fmt.saturation,
            stream_bits: fmt.scale.stream_bits,
            prev_grey,
        };
        let mut rec = vectors.as_ref().map(|_| FitRecord::default());
        let mut m = self.backend.fit(&ctx, &mut self.audit, rec.as_mut());
        // A centre the window cannot be centred on (closer than n/2 − 1 px to an
        // edge) has its support cut by the frame, even if the ROI was not clamped.
        let n = window.rect.width as f64;
        let lo = n / 2.0 - 1.0;
        let inside = |c: f64, len: usize| c >= lo && c < len as f64 - n / 2.0;
        m.flags.set_if(
            Flags::BORDER,
            !(inside(m.x, view.width()) && inside(m.y, view.height())),
        );
        self.stats.fits += 1;
        self.stats.fallbacks += usize::from(m.fallback.is_some());
        if let (Some(v), Some(rec)) = (vectors.as_deref_mut(), rec) {
            v.fits.push(FitVector {
                kind,
                track,
                window,
                seed_q: seed,
                pixels: self.roi.clone(),
                ring,
                background: self.bgpix.clone(),
                record: rec,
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
        mut trace: Option<&mut Trace>,
        mut vectors: Option<&mut FrameVectors>,
        sequence: bool,
    ) -> Result<Detections, Error> {
        let fmt = self.format::<P>()?;
        let overflow_mark = self.audit.total_overflows();
        self.stats = FrameStats::default();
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
        // In a sequence the fits of frame k use frame k−1's histogram (the RTL
        // latches it at the end of the frame); the first frame uses its own.
        let bg = if sequence {
            self.prev_bg.unwrap_or(bg_now)
        } else {
            bg_now
        };
        if sequence {
            self.prev_bg = Some(bg_now);
        }
        let threshold = resolve_threshold(&self.params.candidate.threshold, &bg, fmt.scale);
        let test = CandidateTest {
            threshold,
            min_count: self.params.candidate.min_count,
        };
        self.stats.background = bg;
        self.stats.threshold = threshold;
        // The integer stages' signals, audited like the fit's.
        Fx::<BgLevel>::exact(i128::from(bg.level), &mut self.audit);
        Fx::<BgMad>::exact(i128::from(bg.mad), &mut self.audit);
        Fx::<Threshold>::exact(i128::from(threshold), &mut self.audit);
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
        record(&mut trace, |t| {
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
        if let Some(v) = vectors.as_deref_mut() {
            v.background = bg;
            v.threshold = threshold;
            v.candidates = self.cands.clone();
            v.survivors = self.survivors.clone();
        }

        let mut spots = Vec::new();
        if !sequence {
            let survivors = std::mem::take(&mut self.survivors);
            for s in &survivors {
                let seed = (s.x_q, s.y_q);
                match self.measure(
                    view,
                    fmt,
                    &bg,
                    seed,
                    None,
                    FitKind::Detect,
                    None,
                    &mut trace,
                    &mut vectors,
                ) {
                    Some((m, _)) => spots.push(self.spot(&m, fmt)),
                    None => {
                        let p = seed_point(seed);
                        let mut sp = Spot::new(p.x, p.y, B::KIND);
                        sp.flags = Flags::FALLBACK | Flags::BORDER;
                        spots.push(sp);
                    }
                }
            }
            self.survivors = survivors;
        } else {
            self.track_frame(view, fmt, &bg, test, &mut trace, &mut vectors, &mut spots);
        }
        if self.params.strict_overflow
            && self.audit.total_overflows() != overflow_mark
            && let Some((signal, value, format)) = self.audit.first_overflow()
        {
            return Err(Error::Overflow {
                signal: signal.to_string(),
                value,
                format: format.to_string(),
            });
        }
        let mut det = Detections::empty(view.width(), view.height());
        det.background = Some(bg.level as f64 * fmt.to_input);
        det.noise = Some(bg.noise() * fmt.to_input);
        det.spots = spots;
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

    #[allow(clippy::too_many_arguments)]
    fn track_frame<P: Pixel>(
        &mut self,
        view: &ImageView<'_, P>,
        fmt: FrameFormat,
        bg: &BackgroundEstimate,
        test: CandidateTest,
        trace: &mut Option<&mut Trace>,
        vectors: &mut Option<&mut FrameVectors>,
        spots: &mut Vec<Spot>,
    ) {
        let kp = self.params.kalman.clone();
        self.preds.clear();
        self.preds
            .extend(self.tracks.iter().map(|t| t.filter.predict()));
        self.surv_pts.clear();
        self.surv_pts
            .extend(self.survivors.iter().map(Survivor::position));
        associate(
            &self.preds,
            &self.surv_pts,
            kp.gate,
            &mut self.pairs,
            &mut self.assoc,
        );
        record(trace, |t| {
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
        // Measure every track: at its prediction, else re-acquired at its survivor.
        let mut measured = std::mem::take(&mut self.measured);
        measured.clear();
        let tracks = std::mem::take(&mut self.tracks);
        for (i, t) in tracks.iter().enumerate() {
            let pred_q = seed_q(self.preds[i]);
            let pred_q = (
                Fx::<Seed>::exact(i128::from(pred_q.0), &mut self.audit).raw(),
                Fx::<Seed>::exact(i128::from(pred_q.1), &mut self.audit).raw(),
            );
            let mut got = None;
            if let Some(w) = place(
                pred_q.0,
                pred_q.1,
                &self.params.roi,
                view.width(),
                view.height(),
            ) {
                capture(view, fmt.scale, fmt.lanes, w.rect, &mut self.roi);
                if roi_has_candidate(&self.roi, w.rect.width, test) {
                    got = self.measure(
                        view,
                        fmt,
                        bg,
                        pred_q,
                        t.grey,
                        FitKind::Predict,
                        Some(t.id),
                        trace,
                        vectors,
                    );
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
                    fmt,
                    bg,
                    (sv.x_q, sv.y_q),
                    t.grey,
                    FitKind::Reacquire,
                    Some(t.id),
                    trace,
                    vectors,
                );
                if let Some((mut m, w)) = again {
                    m.flags.insert(Flags::REACQUIRED);
                    got = Some((m, w));
                    self.stats.reacquired += 1;
                }
            }
            if let Some((m, _)) = got {
                measured.push((i, m));
            }
        }
        self.tracks = tracks;
        // Duplicates: the younger of two tracks on the same spot goes.
        let sep2 = kp.min_separation * kp.min_separation;
        let mut dead = std::mem::take(&mut self.dead);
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
        let mut was_measured = std::mem::take(&mut self.was_measured);
        was_measured.clear();
        was_measured.resize(self.tracks.len(), false);
        for (i, m) in &measured {
            if dead[*i] {
                continue;
            }
            was_measured[*i] = true;
            let t = &mut self.tracks[*i];
            let pred = self.preds[*i];
            t.filter.update(Point::new(m.x, m.y), &kp, &mut self.audit);
            t.missed = 0;
            t.age += 1;
            t.grey = Some(m.grey_next);
            let mut s = Spot::new(m.x, m.y, B::KIND);
            s.id = t.id;
            s.radius = 0.5 * (m.sigma_x + m.sigma_y);
            s.sigma_x = m.std.map(|v| v.0);
            s.sigma_y = m.std.map(|v| v.1);
            s.peak = m.peak * fmt.to_input;
            s.flux = m.flux * fmt.to_input;
            s.flags = m.flags;
            s.predicted = Some(pred);
            s.filtered = Some(t.filter.position());
            spots.push(s);
        }
        for i in 0..self.tracks.len() {
            if !was_measured[i] && !dead[i] {
                let t = &mut self.tracks[i];
                t.filter.coast(&mut self.audit);
                t.missed += 1;
                t.age += 1;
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
        self.measured = measured;
        self.dead = dead;
        self.was_measured = was_measured;
        // Births: survivors no track claimed and no measured spot explains.
        let survivors = std::mem::take(&mut self.survivors);
        for (si, sv) in survivors.iter().enumerate() {
            if self.claimed[si] {
                continue;
            }
            let p = sv.position();
            if spots.iter().any(|s| s.center().distance(p) <= kp.gate) {
                continue;
            }
            if self.tracks.len() >= kp.max_tracks {
                // No capture unit left for a new track: the spot is still measured
                // and reported (id u32::MAX, no prediction), never dropped.
                let seed = (sv.x_q, sv.y_q);
                if let Some((m, _)) = self.measure(
                    view,
                    fmt,
                    bg,
                    seed,
                    None,
                    FitKind::Detect,
                    None,
                    trace,
                    vectors,
                ) {
                    let mut s = self.spot(&m, fmt);
                    s.id = u32::MAX;
                    spots.push(s);
                    record(trace, |t| {
                        t.notes.push(format!(
                            "fpga: track table full ({}), spot at {p:?} untracked",
                            kp.max_tracks
                        ))
                    });
                }
                continue;
            }
            let id = self.next_id;
            if let Some((m, _)) = self.measure(
                view,
                fmt,
                bg,
                (sv.x_q, sv.y_q),
                None,
                FitKind::Detect,
                Some(id),
                trace,
                vectors,
            ) {
                self.next_id += 1;
                let filter = B::Filter::init(Point::new(m.x, m.y), &kp, &mut self.audit);
                let mut s = self.spot(&m, fmt);
                s.id = id;
                s.filtered = Some(filter.position());
                spots.push(s);
                self.tracks.push(Track {
                    id,
                    filter,
                    missed: 0,
                    age: 0,
                    grey: Some(m.grey_next),
                });
                self.stats.births += 1;
            }
        }
        self.survivors = survivors;
        self.stats.tracks = self.tracks.len();
        record(trace, |t| {
            t.kalman_predictions
                .extend(self.tracks.iter().map(|k| k.filter.predict()))
        });
        if let Some(v) = vectors.as_deref_mut() {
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
        let t = CandidateTest {
            threshold: 50,
            min_count: 9,
        };
        assert!(roi_has_candidate(&px, 6, t));
        px[6 + 4] = 0;
        assert!(!roi_has_candidate(&px, 6, t));
        assert!(roi_has_candidate(
            &px,
            6,
            CandidateTest { min_count: 8, ..t }
        ));
    }
}
