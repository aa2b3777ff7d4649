//! An optional record of a pipeline's intermediate products.
//!
//! Pipelines take `Option<&mut Trace>`; with `None` they record nothing and pay
//! nothing. With a trace they append what the viewer draws and what a developer
//! debugging a frame wants to see. Every position is in **frame** coordinates
//! (the convention of [`crate::geom`]), already mapped back from crops and
//! up-sampling.

use crate::geom::Rect;
use crate::geom::{Circle, Ellipse, Point};

/// A binary mask over a rectangle of the frame (e.g. the Otsu foreground of an ROI).
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Mask {
    /// The region the mask covers.
    pub rect: Rect,
    /// Row-major, `rect.width × rect.height` values.
    pub bits: Vec<bool>,
}

impl Mask {
    /// Whether frame pixel `(x, y)` is set (false outside the rectangle).
    pub fn get(&self, x: usize, y: usize) -> bool {
        self.rect.contains(x, y)
            && self.bits[(y - self.rect.y) * self.rect.width + (x - self.rect.x)]
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.bits.iter().filter(|b| **b).count()
    }
}

/// The thresholds a stage derived for one region.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ThresholdRecord {
    /// Region the thresholds apply to.
    pub rect: Rect,
    /// Name of the threshold (e.g. `"otsu"`, `"canny_high"`, `"detect"`).
    pub name: String,
    /// Its value in grey levels (or the stage's documented unit).
    pub value: f64,
}

/// A record of intermediate products, filled by pipelines when asked.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Trace {
    /// ROIs predicted from previous frames (paper 1 eq. 17, trackers).
    pub rois_predicted: Vec<Rect>,
    /// ROIs measured in this frame (paper 1 eq. 18).
    pub rois_measured: Vec<Rect>,
    /// Thresholds (Otsu g, Canny 1.5g / g, Sobel, detector k·σ …).
    pub thresholds: Vec<ThresholdRecord>,
    /// Foreground masks (Otsu binarisation, detector threshold).
    pub masks: Vec<Mask>,
    /// Per-spot sub-image rectangles (paper 1's set S with offsets P_b, detector cut-outs).
    pub spot_regions: Vec<Rect>,
    /// Canny edge pixels, frame pixel centres.
    pub canny_edges: Vec<Point>,
    /// Pixel-level edge points of the multi-direction Sobel on the up-sampled image,
    /// mapped back to the frame.
    pub sobel_edges: Vec<Point>,
    /// Sub-pixel edge points that passed the filters (paper 1 eq. 25).
    pub subpixel_kept: Vec<Point>,
    /// Sub-pixel edge points rejected by the filters or the robust fit.
    pub subpixel_rejected: Vec<Point>,
    /// Fitted circles.
    pub circles: Vec<Circle>,
    /// Fitted ellipses.
    pub ellipses: Vec<Ellipse>,
    /// FPGA 3×3 candidate window centres (paper 2 eq. 1–2).
    pub fpga_candidates: Vec<Point>,
    /// NMS survivors after the brightness-weighted merge (paper 2 eqs. 3–5).
    pub nms_survivors: Vec<Point>,
    /// The 6×6 ROIs read out for the surface fit.
    pub fpga_rois: Vec<Rect>,
    /// Kalman / α-β predictions for the next frame (paper 2 eqs. 9–10).
    pub kalman_predictions: Vec<Point>,
    /// Free-form remarks (why a spot was dropped, which fallback ran …).
    pub notes: Vec<String>,
}

impl Trace {
    /// An empty trace.
    pub fn new() -> Self {
        Trace::default()
    }

    /// Empties every record, keeping allocations for reuse.
    pub fn clear(&mut self) {
        self.rois_predicted.clear();
        self.rois_measured.clear();
        self.thresholds.clear();
        self.masks.clear();
        self.spot_regions.clear();
        self.canny_edges.clear();
        self.sobel_edges.clear();
        self.subpixel_kept.clear();
        self.subpixel_rejected.clear();
        self.circles.clear();
        self.ellipses.clear();
        self.fpga_candidates.clear();
        self.nms_survivors.clear();
        self.fpga_rois.clear();
        self.kalman_predictions.clear();
        self.notes.clear();
    }

    /// Records a threshold.
    pub fn threshold(&mut self, rect: Rect, name: &str, value: f64) {
        self.thresholds.push(ThresholdRecord {
            rect,
            name: name.to_string(),
            value,
        });
    }

    /// Appends `local`, recorded on a crop whose pixel `(0, 0)` is frame pixel
    /// `(x0, y0)`, shifting every position and rectangle into frame coordinates.
    pub fn merge_offset(&mut self, local: Trace, x0: usize, y0: usize) {
        let t = crate::geom::Transform::crop(x0, y0);
        let shift_rect = |r: Rect| Rect::new(r.x + x0, r.y + y0, r.width, r.height);
        let shift_pts = |v: Vec<Point>| v.into_iter().map(|p| t.apply(p));
        self.rois_predicted
            .extend(local.rois_predicted.into_iter().map(shift_rect));
        self.rois_measured
            .extend(local.rois_measured.into_iter().map(shift_rect));
        self.thresholds
            .extend(local.thresholds.into_iter().map(|mut r| {
                r.rect = shift_rect(r.rect);
                r
            }));
        self.masks.extend(local.masks.into_iter().map(|mut m| {
            m.rect = shift_rect(m.rect);
            m
        }));
        self.spot_regions
            .extend(local.spot_regions.into_iter().map(shift_rect));
        self.canny_edges.extend(shift_pts(local.canny_edges));
        self.sobel_edges.extend(shift_pts(local.sobel_edges));
        self.subpixel_kept.extend(shift_pts(local.subpixel_kept));
        self.subpixel_rejected
            .extend(shift_pts(local.subpixel_rejected));
        self.circles
            .extend(local.circles.into_iter().map(|c| t.apply_circle(c)));
        self.ellipses
            .extend(local.ellipses.into_iter().map(|e| t.apply_ellipse(e)));
        self.fpga_candidates
            .extend(shift_pts(local.fpga_candidates));
        self.nms_survivors.extend(shift_pts(local.nms_survivors));
        self.fpga_rois
            .extend(local.fpga_rois.into_iter().map(shift_rect));
        self.kalman_predictions
            .extend(shift_pts(local.kalman_predictions));
        self.notes.extend(local.notes);
    }

    /// Looks up the first threshold of that name.
    pub fn find_threshold(&self, name: &str) -> Option<f64> {
        self.thresholds
            .iter()
            .find(|t| t.name == name)
            .map(|t| t.value)
    }
}

/// Runs `f` on the trace if there is one. Keeps call sites short:
/// `record(&mut trace, |t| t.circles.push(c))`.
#[inline]
pub fn record(trace: &mut Option<&mut Trace>, f: impl FnOnce(&mut Trace)) {
    if let Some(t) = trace.as_deref_mut() {
        f(t);
    }
}
