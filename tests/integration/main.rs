//! Cross-crate integration tests: accuracy against the papers' claims, tracking
//! scenarios, FPGA golden vectors, real-data checks.

mod fpga_paper2;
mod fpga_vectors;
