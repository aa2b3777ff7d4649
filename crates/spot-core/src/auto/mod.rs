//! `--method auto`, the default: per spot the model the data support.
//!
//! Paper 1's edge path is near the Cramér–Rao bound on over-exposed discs and
//! a pixel-integrated Gaussian on small spots; neither is right on the other's
//! scene, and real frames add blends, hot pixels, gradients, clipped cores and
//! 12-bit data in 16-bit words. [`pipeline::AutoLocator`] detects candidates
//! once and chooses per candidate:
//!
//! * a **clipped disc** (paper 1's pipeline with its disc-profile refinement)
//!   for a candidate with a saturated core of radius ≳ 2.5 px;
//! * otherwise a **joint fit of pixel-integrated Gaussians** on a plane
//!   background ([`psf_fit`]): every spot that shares the window is a
//!   component, the number of components decided by the likelihood
//!   ([`deblend`]), saturated pixels censored, hot and dead pixels and
//!   cosmic-ray tracks masked — in the data and again in the first fit's
//!   residual, where a track on a spot's wing stands alone
//!   ([`crate::detect::outliers`]) — weights from a shot + read noise model
//!   whose shot term is measured from the frame's own residuals.
//!
//! The `model` column says which.

pub mod deblend;
pub mod pipeline;
pub mod psf_fit;

pub use pipeline::{AutoLocator, AutoParams};
