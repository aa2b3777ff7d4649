//! Python bindings for `spot`: the native module `spot._native`.
//!
//! The Python package (`python/spot/`) is the public face; this crate is the
//! thin layer under it. Each binding is split the way PyO3/rust-numpy and
//! polars do it: a plain Rust function that works on core types (testable and
//! readable without Python), and a `#[pyfunction]` wrapper that converts numpy
//! arrays and Python values, releases the GIL around the work (`py.detach`), and
//! maps every [`spot_core::Error`] to a typed exception of the `spot.SpotError`
//! hierarchy ([`errors`]). Every entry point runs inside [`errors::guard`], so a
//! Rust panic becomes `spot.InternalError` and never reaches Python as a
//! `PanicException`.
//!
//! | module | binds |
//! |---|---|
//! | [`frames`] | numpy `uint8`/`uint16` 2-D arrays → [`spot_core::FrameView`] without copying when the inner stride is one element |
//! | [`values`] | Python values ↔ `serde_json::Value` (parameter trees, overrides) |
//! | [`config`] | the method registry: defaults, `paper_exact`, keys, overrides, validation |
//! | [`detect`] | `detect` on one frame or a list (rayon across frames), results and trace as arrays |
//! | [`sim`] | scenarios: frames as a 3-D array, truth as columns |
//! | [`eval`] | `evaluate` against truth, `crlb` for one spot |
//! | [`fpga`] | fixed-point model, bit-width audit, cycle report, golden vectors |
//! | [`track`] | the multi-frame tracker: stable ids, predicted ROI, re-acquisition |
#![warn(missing_docs)]

pub mod config;
pub mod detect;
pub mod errors;
pub mod eval;
pub mod fpga;
pub mod frames;
pub mod sim;
pub mod track;
pub mod values;

use pyo3::prelude::*;

/// The native module. Not meant to be imported directly: use `import spot`.
#[pymodule]
#[pyo3(name = "_native")]
fn native_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    config::register(m)?;
    detect::register(m)?;
    sim::register(m)?;
    eval::register(m)?;
    fpga::register(m)?;
    track::register(m)?;
    errors::register(m)?;
    Ok(())
}
