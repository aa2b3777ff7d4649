//! Evaluation against ground truth: matching, bias / std / RMSE, the papers'
//! metrics, Cramér–Rao bounds, and text reports.

pub mod matching;
pub mod metrics;
pub mod report;
