//! Kalman / α-β predictions for the next frame (paper 2 eqs. 9–10): orange ×,
//! the colour of every prediction.

use egui::Color32;

use crate::overlays::prim::{MarkerShape, OverlayInput, Prim, markers};

/// Orange, as the predicted ROIs.
pub const COLOR: Color32 = crate::overlays::rois_predicted::COLOR;

/// `Trace::kalman_predictions` as crosses.
pub fn build(input: &OverlayInput<'_>, out: &mut Vec<Prim>) {
    markers(
        &input.result.trace.kalman_predictions,
        MarkerShape::Saltire,
        COLOR,
        6.0,
        out,
    );
}
