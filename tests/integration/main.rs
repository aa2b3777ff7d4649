//! Cross-crate integration tests: accuracy against the papers' claims, tracking
//! scenarios, FPGA golden vectors, real-data checks.

mod fpga_led_target;
mod fpga_vectors;
mod paper2_tables;
