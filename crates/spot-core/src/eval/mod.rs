//! Evaluation against ground truth: matching, bias / std / RMSE, the papers'
//! metrics, RMSE over the Cramér–Rao bound (the bound itself is the
//! simulator's, [`crate::sim::crlb`]), and text reports.

pub mod matching;
pub mod metrics;
pub mod report;
