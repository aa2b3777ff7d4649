//! # spot-viewer
//!
//! An egui/eframe inspection tool for `spot`: open camera frames (or simulate a
//! scene), run any of the core's methods on them with live parameter tuning, and
//! look at what each stage did — ROIs, threshold masks, edge pixels, sub-pixel
//! edge points, fitted circles, FPGA windows, Kalman predictions, centroids with
//! their 1σ ellipses and, for simulated frames, the error against the truth.
//!
//! The viewer holds no algorithm: it calls [`spot_core`] with a
//! [`spot_core::Trace`] and draws what the trace records. Everything is drawn in
//! frame coordinates with the core's pixel-centre convention (pixel `(i, j)`
//! covers `[i − ½, i + ½] × [j − ½, j + ½]`).
//!
//! The same code runs as a native window ([`run_native`], the `spot-viewer`
//! binary) and in the browser (the `start` function exported to JavaScript on
//! wasm32, see `web/index.html`).
//!
//! | module | what |
//! |---|---|
//! | [`app`] | [`ViewerApp`]: the state, and the actions panels and tests call |
//! | `frame_loop` | one pass of the UI: input, playback, panels, canvas, timing, hooks |
//! | [`settings`] | what persists between runs (method, parameters, overlay toggles …) |
//! | [`source`] | frame sources: the simulator's scenarios, files, dropped bytes |
//! | [`engine`] | runs the chosen method (or tracker) on a frame with a trace |
//! | [`history`] | per-frame results kept for the track plot and the CSV export |
//! | [`canvas`] | the zoom/pan image view, contrast stretch, pixel grid, cursor readout |
//! | [`overlays`] | one file per overlay: trace records → drawing primitives |
//! | [`panels`] | menus, method and parameter controls, sequence controls, plot, table |
//! | [`param_tree`] | generic editor of a `serde` parameter tree |
//! | [`export`] | CSV of the spots, in the `spot detect` format |
#![warn(missing_docs)]

pub mod app;
pub mod canvas;
pub mod engine;
pub mod export;
mod frame_loop;
pub mod history;
pub mod overlays;
pub mod panels;
pub mod param_tree;
pub mod platform;
pub mod settings;
pub mod source;

#[cfg(target_arch = "wasm32")]
mod web;

pub use app::{StartOptions, ViewerApp};

/// Opens the native window and runs the viewer until it is closed.
#[cfg(not(target_arch = "wasm32"))]
pub fn run_native(options: StartOptions) -> eframe::Result<()> {
    let native_options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("spot viewer")
            .with_app_id("spot-viewer")
            .with_inner_size([1280.0, 800.0])
            .with_min_inner_size([640.0, 400.0])
            .with_drag_and_drop(true),
        // A fresh run (tests, screenshots) must not read or write the user's settings.
        persist_window: !options.fresh,
        ..Default::default()
    };
    eframe::run_native(
        "spot-viewer",
        native_options,
        Box::new(move |cc| Ok(Box::new(ViewerApp::new(cc, options)))),
    )
}
