//! Reliability contracts of every method, through the registry (so a new
//! method is held to them as soon as it is registered): the frame-border and
//! ROI contract of [`spot_core::Locator`], the key-by-key merge of parameter
//! overrides, and property tests over random frames and parameters.
//!
//! Cost: see `properties.rs` (the property suite is sized to stay under a
//! minute in the plain `cargo test`).

mod border;
mod config;
mod frames;
mod properties;
