//! Paper 1: the adaptive edge path (Gao et al., Opt. Precision Eng. 33(17), 2025).
//!
//! ```text
//! ROI prediction (crate::track::roi, eqs. 16–19)
//!   → cheap rejection (prescreen: tiles under a detector candidate, or with
//!     contrast; our addition for speed)
//!   → Otsu g (threshold) → opening (morphology) → Gaussian blur (blur)
//!   → adaptive Canny 1.5g / g (canny) → per-spot sub-images S, P_b (regions, eqs. 20–21)
//!   → bilinear ×R up-sampling, align corners (upsample, eq. 22)
//!   → multi-direction Sobel edge points (sobel, eqs. 23–24)
//!   → ramp-model Zernike sub-pixel edges (zernike, eqs. 1–15, 25, 27)
//!   → robust circle fit (circle_fit, §3.3, eqs. 27–28)
//!   → back to frame coordinates through geom::Transform (eq. 29)
//!   → disc-profile refinement on the raw pixels (disc_fit, ours)
//! ```
//!
//! Each stage is its own module with a `Params` struct whose `Default` is the
//! paper's value (or, where the paper is wrong — `../shared/papers/NOTES.md` —
//! the corrected behaviour, with `paper_exact()` reproducing the print).
//! [`pipeline::AdaptivePipeline`] chains them and implements
//! [`crate::locator::Locator`]; [`traditional`] configures the same stages as
//! paper 1's traditional-Zernike baseline. `docs/paper-map.md` maps every
//! equation to the code and the test that checks it.

pub mod blur;
pub mod canny;
pub mod circle_fit;
pub mod disc_fit;
pub mod morphology;
pub mod pipeline;
pub mod plane;
pub mod prescreen;
pub mod regions;
pub mod sobel;
pub mod threshold;
pub mod traditional;
pub mod upsample;
pub mod zernike;

#[cfg(test)]
pub(crate) mod testutil;

pub use pipeline::{AdaptiveParams, AdaptivePipeline};
