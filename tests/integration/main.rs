//! Cross-crate integration tests: accuracy against the papers' claims, tracking
//! scenarios, FPGA golden vectors, real-data checks. One test binary; each
//! module is one subject.

mod auto_outliers;
mod common;
mod foundation;
mod fpga_led_target;
mod fpga_vectors;
mod paper1_detection;
mod paper1_edge_cases;
mod paper1_fig8;
mod paper1_rail;
mod paper1_repeatability;
mod paper2_tables;
mod real_frames;
