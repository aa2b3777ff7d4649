//! Candidate detection: where the spots of a frame are, before any method locates
//! them to sub-pixel precision.
//!
//! The full-frame [`detector`] estimates the background and noise, smooths with the
//! matched filter of [`smooth`], thresholds at `k·σ` above the local background, and
//! returns one candidate window per spot. The baselines and the adaptive path's
//! prescreen feed their estimators from it.

pub mod detector;
pub mod smooth;
