//! Evaluation against ground truth: matching, metrics, Cramér–Rao bounds.
pub mod crlb;
