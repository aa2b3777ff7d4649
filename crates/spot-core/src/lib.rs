//! # spot-core
//!
//! Sub-pixel localisation of bright compact spots — LED markers on cooperative
//! targets, laser spots, star-like points — in 8- and 16-bit camera frames.
//!
//! The crate implements two published methods and the baselines they compare
//! against, and measures every one of them against the Cramér–Rao lower bound:
//!
//! | module | what |
//! |---|---|
//! | [`image`] | borrowed/owned `u8`/`u16` images with row stride, ROIs without copying |
//! | [`geom`] | points, circles, **the coordinate convention** and the one back-transform |
//! | [`spot`] | the output type [`Spot`] and per-frame [`Detections`] |
//! | [`trace`] | optional record of intermediate products for the viewer |
//! | [`method`] | the [`Locator`] trait every method implements, and the registry |
//! | [`adaptive`] | paper 1: the adaptive edge path, stage by stage, and [`adaptive::AdaptivePipeline`] |
//! | [`fpga`] | paper 2's streaming path: f64 reference and bit-accurate fixed-point model |
//! | [`sim`] | the seeded scene simulator: spot models, sensor noise, diffraction, motion, scenarios |
//! | [`eval`] | evaluation against ground truth, Cramér–Rao bounds |
//! | [`baselines`] | the full-frame detector, the `centroid` / `gauss` locators and paper 1's traditional Zernike |
//! | [`refine`] | per-spot estimators: weighted centroid, pixel-integrated Gaussian fit, radial symmetry |
//! | [`track`] | multi-frame tracking: paper 1's ROI predictor, association, re-acquisition |
//!
//! Coordinates: `x` right, `y` down, the centre of the top-left pixel is `(0, 0)`
//! (see [`geom`]).
#![warn(missing_docs)]

pub mod adaptive;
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
pub mod trace;
pub mod track;

pub use error::Error;
pub use geom::{Circle, Ellipse, Point, Rect, Transform};
pub use image::{Frame, FrameView, Image, ImageView, Pixel};
pub use locator::Locator;
pub use spot::{Detections, Flags, MethodKind, Spot};
pub use trace::Trace;
