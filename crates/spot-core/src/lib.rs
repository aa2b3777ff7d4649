//! # spot-core
//!
//! Sub-pixel localisation of bright compact spots — LED markers on cooperative
//! targets, laser spots, star-like points — in 8- and 16-bit camera frames.
//!
//! The crate implements two published methods and the baselines they compare
//! against, and measures every one of them against the Cramér–Rao lower bound.
//! Its modules, in pipeline order — frame → candidates → locators → tracks →
//! outputs — with dependencies running one way, from the leaves up
//! (`docs/architecture.md`):
//!
//! | layer | module | what |
//! |---|---|---|
//! | leaves | [`geom`] | points, circles, rectangles, **the coordinate convention** and the one back-transform |
//! | | [`error`] | the one [`Error`] enum |
//! | | [`image`] | borrowed/owned `u8`/`u16` images with row stride, ROIs without copying |
//! | | [`spot`] | the output: [`Spot`], per-frame [`Detections`], [`Flags`], [`MethodKind`] |
//! | | [`math`] | special functions and the one damped least-squares solver of every fit |
//! | | [`trace`], `config`, `io` | what the viewer draws; dotted-key parameters; file decoding |
//! | contracts | [`locator`] | the [`Locator`] trait every method implements, and the sequence contract |
//! | candidates | [`detect`] | background, matched filter, threshold, components, cut-outs |
//! | methods | [`baselines`] | per-spot estimators (centroid, Gaussian fit, radial symmetry) and the `centroid` / `gauss` locators |
//! | | [`adaptive`] | paper 1: the adaptive edge path, stage by stage, and its traditional-Zernike baseline |
//! | | [`fpga`] | paper 2's streaming path: f64 reference and bit-accurate fixed-point model |
//! | tracks | [`track`] | paper 1's ROI predictor, association, re-acquisition, for any locator |
//! | limit & judgement | [`sim`] | the seeded scene simulator and the Cramér–Rao bound of each scene |
//! | | [`eval`] | matching against ground truth, bias / std / RMSE, reports |
//! | assembly | [`registry`] | every method's configuration and the one place that builds any of them |
//!
//! Coordinates: `x` right, `y` down, the centre of the top-left pixel is `(0, 0)`
//! (see [`geom`]).
#![warn(missing_docs)]

pub mod adaptive;
pub mod auto;
pub mod baselines;
#[cfg(feature = "serde")]
pub mod config;
pub mod detect;
pub mod error;
pub mod eval;
pub mod fpga;
pub mod geom;
pub mod image;
#[cfg(feature = "io")]
pub mod io;
pub mod locator;
pub mod math;
pub mod registry;
pub mod sim;
pub mod spot;
#[cfg(test)]
pub(crate) mod testutil;
pub mod trace;
pub mod track;

pub use error::Error;
pub use geom::{Circle, Ellipse, Point, Rect, Transform};
pub use image::{DepthSource, Frame, FrameView, Image, ImageView, Pixel, SignalDepth};
pub use locator::Locator;
pub use spot::{Detections, Flags, MethodKind, Spot, SpotModel};
pub use trace::Trace;
