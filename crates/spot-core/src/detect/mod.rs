//! Candidate detection: where the spots of a frame are, before any method locates
//! them to sub-pixel precision.
//!
//! The full-frame [`detector`] composes the stages, each a module with its own
//! parameters, in pipeline order: the [`background`] mesh, the [`noise`]
//! estimate, the matched filter of [`smooth`], the `k·σ` [`threshold`], the
//! connected [`components`], the [`cutout`] windows and the [`blend`] test. It
//! returns one candidate window per spot; the baselines and the adaptive path's
//! prescreen feed their estimators from it.

pub mod background;
pub mod blend;
pub mod components;
pub mod cutout;
pub mod detector;
pub mod noise;
pub mod outliers;
pub mod smooth;
pub mod threshold;
