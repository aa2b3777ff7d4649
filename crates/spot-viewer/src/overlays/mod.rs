//! Overlays: each file turns one record of the core's [`spot_core::Trace`] (or
//! the detections, or the truth) into drawing primitives ([`prim::Prim`]) in
//! **frame coordinates**; [`paint::paint`] maps them to the screen through the
//! canvas's [`paint::ViewTransform`]. This file is the registry: every overlay,
//! its key, label, colour and builder.
//!
//! Keeping the primitives in frame coordinates makes them testable against the
//! core's numbers without a screen, and lets the canvas cull and scale them
//! however it is zoomed. The pixel-centre convention holds throughout: pixel
//! `(i, j)` covers `[i − ½, i + ½] × [j − ½, j + ½]`, so an ROI `Rect` is drawn
//! on pixel boundaries and a point at `(i, j)` sits in the middle of its pixel.

use egui::Color32;

use crate::engine::FrameResult;
use crate::overlays::prim::{OverlayInput, Prim};

pub mod canny;
pub mod centroids;
pub mod fits;
pub mod fpga_candidates;
pub mod fpga_rois;
pub mod kalman;
pub mod nms;
pub mod paint;
pub mod prim;
pub mod rois_measured;
pub mod rois_predicted;
pub mod sobel;
pub mod spot_regions;
pub mod subpixel_kept;
pub mod subpixel_rejected;
pub mod threshold_mask;
pub mod truth;

/// Every overlay the viewer can draw, each toggled on its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum OverlayKind {
    /// ROIs predicted from previous frames (`Trace::rois_predicted`).
    RoisPredicted,
    /// ROIs measured in this frame (`Trace::rois_measured`).
    RoisMeasured,
    /// Per-spot sub-image rectangles (`Trace::spot_regions`).
    SpotRegions,
    /// Threshold (Otsu, detector) foreground masks (`Trace::masks`, `Trace::thresholds`).
    ThresholdMask,
    /// Canny edge pixels (`Trace::canny_edges`).
    CannyEdges,
    /// Multi-direction Sobel edge points (`Trace::sobel_edges`).
    SobelEdges,
    /// Sub-pixel edge points kept (`Trace::subpixel_kept`).
    SubpixelKept,
    /// Sub-pixel edge points rejected (`Trace::subpixel_rejected`).
    SubpixelRejected,
    /// Fitted circles and ellipses (`Trace::circles`, `Trace::ellipses`).
    Fits,
    /// Spot centres as crosshairs with magnified 1σ ellipses (the detections).
    Centroids,
    /// FPGA 3×3 candidate windows (`Trace::fpga_candidates`).
    FpgaCandidates,
    /// NMS survivors (`Trace::nms_survivors`).
    NmsSurvivors,
    /// 6×6 ROIs of the surface fit (`Trace::fpga_rois`).
    FpgaRois,
    /// Kalman / α-β predictions for the next frame (`Trace::kalman_predictions`).
    KalmanPredictions,
    /// Ground truth and magnified error vectors (simulated frames).
    Truth,
}

impl OverlayKind {
    /// Every overlay, in drawing order (areas first, points last, truth on top).
    pub const ALL: [OverlayKind; 15] = [
        OverlayKind::ThresholdMask,
        OverlayKind::SpotRegions,
        OverlayKind::RoisPredicted,
        OverlayKind::RoisMeasured,
        OverlayKind::FpgaRois,
        OverlayKind::FpgaCandidates,
        OverlayKind::CannyEdges,
        OverlayKind::SobelEdges,
        OverlayKind::SubpixelRejected,
        OverlayKind::SubpixelKept,
        OverlayKind::Fits,
        OverlayKind::NmsSurvivors,
        OverlayKind::KalmanPredictions,
        OverlayKind::Centroids,
        OverlayKind::Truth,
    ];

    /// The key in the settings.
    pub const fn key(self) -> &'static str {
        match self {
            OverlayKind::RoisPredicted => "rois_predicted",
            OverlayKind::RoisMeasured => "rois_measured",
            OverlayKind::SpotRegions => "spot_regions",
            OverlayKind::ThresholdMask => "threshold_mask",
            OverlayKind::CannyEdges => "canny_edges",
            OverlayKind::SobelEdges => "sobel_edges",
            OverlayKind::SubpixelKept => "subpixel_kept",
            OverlayKind::SubpixelRejected => "subpixel_rejected",
            OverlayKind::Fits => "fits",
            OverlayKind::Centroids => "centroids",
            OverlayKind::FpgaCandidates => "fpga_candidates",
            OverlayKind::NmsSurvivors => "nms_survivors",
            OverlayKind::FpgaRois => "fpga_rois",
            OverlayKind::KalmanPredictions => "kalman_predictions",
            OverlayKind::Truth => "truth",
        }
    }

    /// The label in the overlay panel.
    pub const fn label(self) -> &'static str {
        match self {
            OverlayKind::RoisPredicted => "ROIs predicted",
            OverlayKind::RoisMeasured => "ROIs measured",
            OverlayKind::SpotRegions => "Spot sub-images",
            OverlayKind::ThresholdMask => "Threshold mask",
            OverlayKind::CannyEdges => "Canny edge pixels",
            OverlayKind::SobelEdges => "Sobel edge points",
            OverlayKind::SubpixelKept => "Sub-pixel edges kept",
            OverlayKind::SubpixelRejected => "Sub-pixel edges rejected",
            OverlayKind::Fits => "Fitted circles / ellipses",
            OverlayKind::Centroids => "Centres + 1σ ellipses",
            OverlayKind::FpgaCandidates => "FPGA 3×3 candidates",
            OverlayKind::NmsSurvivors => "NMS survivors",
            OverlayKind::FpgaRois => "FPGA 6×6 ROIs",
            OverlayKind::KalmanPredictions => "Kalman predictions",
            OverlayKind::Truth => "Truth + error vectors",
        }
    }

    /// On before the user first toggles it.
    pub const fn default_on(self) -> bool {
        // The noisiest layers (every Sobel point, every candidate window) start off.
        !matches!(
            self,
            OverlayKind::SobelEdges | OverlayKind::FpgaCandidates | OverlayKind::SpotRegions
        )
    }

    /// The colour that identifies the overlay (legend swatch).
    pub const fn color(self) -> Color32 {
        match self {
            OverlayKind::RoisPredicted => rois_predicted::COLOR,
            OverlayKind::RoisMeasured => rois_measured::COLOR,
            OverlayKind::SpotRegions => spot_regions::COLOR,
            OverlayKind::ThresholdMask => threshold_mask::COLOR,
            OverlayKind::CannyEdges => canny::COLOR,
            OverlayKind::SobelEdges => sobel::COLOR,
            OverlayKind::SubpixelKept => subpixel_kept::COLOR,
            OverlayKind::SubpixelRejected => subpixel_rejected::COLOR,
            OverlayKind::Fits => fits::COLOR,
            OverlayKind::Centroids => centroids::COLOR,
            OverlayKind::FpgaCandidates => fpga_candidates::COLOR,
            OverlayKind::NmsSurvivors => nms::COLOR,
            OverlayKind::FpgaRois => fpga_rois::COLOR,
            OverlayKind::KalmanPredictions => kalman::COLOR,
            OverlayKind::Truth => truth::COLOR,
        }
    }

    /// How many records of this overlay the result holds (for the panel, and to
    /// grey out overlays the chosen method does not produce).
    pub fn count(self, r: &FrameResult) -> usize {
        let t = &r.trace;
        match self {
            OverlayKind::RoisPredicted => t.rois_predicted.len(),
            OverlayKind::RoisMeasured => t.rois_measured.len(),
            OverlayKind::SpotRegions => t.spot_regions.len(),
            OverlayKind::ThresholdMask => t.masks.len(),
            OverlayKind::CannyEdges => t.canny_edges.len(),
            OverlayKind::SobelEdges => t.sobel_edges.len(),
            OverlayKind::SubpixelKept => t.subpixel_kept.len(),
            OverlayKind::SubpixelRejected => t.subpixel_rejected.len(),
            OverlayKind::Fits => t.circles.len() + t.ellipses.len(),
            OverlayKind::Centroids => r.detections.spots.len(),
            OverlayKind::FpgaCandidates => t.fpga_candidates.len(),
            OverlayKind::NmsSurvivors => t.nms_survivors.len(),
            OverlayKind::FpgaRois => t.fpga_rois.len(),
            OverlayKind::KalmanPredictions => t.kalman_predictions.len(),
            OverlayKind::Truth => r.truth.len(),
        }
    }

    /// The primitives of this overlay for a result.
    pub fn build(self, input: &OverlayInput<'_>) -> Vec<Prim> {
        let mut out = Vec::new();
        match self {
            OverlayKind::RoisPredicted => rois_predicted::build(input, &mut out),
            OverlayKind::RoisMeasured => rois_measured::build(input, &mut out),
            OverlayKind::SpotRegions => spot_regions::build(input, &mut out),
            OverlayKind::ThresholdMask => threshold_mask::build(input, &mut out),
            OverlayKind::CannyEdges => canny::build(input, &mut out),
            OverlayKind::SobelEdges => sobel::build(input, &mut out),
            OverlayKind::SubpixelKept => subpixel_kept::build(input, &mut out),
            OverlayKind::SubpixelRejected => subpixel_rejected::build(input, &mut out),
            OverlayKind::Fits => fits::build(input, &mut out),
            OverlayKind::Centroids => centroids::build(input, &mut out),
            OverlayKind::FpgaCandidates => fpga_candidates::build(input, &mut out),
            OverlayKind::NmsSurvivors => nms::build(input, &mut out),
            OverlayKind::FpgaRois => fpga_rois::build(input, &mut out),
            OverlayKind::KalmanPredictions => kalman::build(input, &mut out),
            OverlayKind::Truth => truth::build(input, &mut out),
        }
        out
    }
}
