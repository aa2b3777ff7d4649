//! The seeded scene simulator: spot models, sensor noise, saturation,
//! diffraction, motion profiles and the papers' scenarios.
//!
//! | module | what |
//! |---|---|
//! | [`rng`] | xoshiro256** + SplitMix64: bit-identical streams on every platform |
//! | [`quad`] | Gauss–Legendre / Gauss–Hermite rules for the pixel integrals |
//! | [`model`] | [`SpotSpec`]: Gaussian, elliptical Gaussian, blurred disc, integrated over pixels |
//! | [`sensor`] | [`Sensor`]: gain, shot/read noise, background, quantisation, clipping |
//! | [`diffraction`] | paper 1 eq. (31) as coherent defocus ringing |
//! | [`crlb`] | the Cramér–Rao bound of a spot model seen through a sensor |
//! | [`truth`] | [`TruthRow`] and its CSV form, with per-spot Cramér–Rao bounds |
//! | [`scene`] | [`Scene`]: spots → noisy [`crate::image::Frame`] + [`TruthRow`]s |
//! | [`motion`] | paper 1's rail profile, camera, 12-LED target |
//! | [`families`] | layouts and outlier pixels of the scenes a stranger's camera gives (pairs, hot pixels, gradients, …) |
//! | [`scenarios`] | the named scenarios (`paper1-discs`, `paper2-snr`, `led-target`, …) |
//!
//! The table is in import order: each module imports only those above it.
//!
//! Everything is deterministic given a seed and runs on wasm32 (no threads, no
//! file I/O outside the `io` feature).
//!
//! ```
//! use spot_core::sim::{model::SpotSpec, rng::Rng, scene::Scene, sensor::Sensor};
//! let scene = Scene::new(32, 32).with_spots(vec![SpotSpec::disc(15.3, 16.1, 500.0, 10.0, 0.6)]);
//! let (frame, truth) = scene.render(&Sensor::default(), &mut Rng::new(7)).unwrap();
//! assert_eq!(frame.width(), 32);
//! assert!(truth[0].saturated); // plateau 10 + 500 DN clips at 255
//! ```

pub mod crlb;
pub mod diffraction;
pub mod families;
pub mod model;
pub mod motion;
pub mod quad;
pub mod rng;
pub mod scenarios;
pub mod scene;
pub mod sensor;
pub mod truth;

pub use diffraction::Diffraction;
pub use model::{Profile, SpotModel, SpotSpec};
pub use rng::Rng;
pub use scenarios::{Scenario, ScenarioParams};
pub use scene::Scene;
pub use sensor::{Sensor, Storage};
pub use truth::TruthRow;
