//! Seeded scene simulator (placeholder, filled in below).
pub mod model;
pub mod quad;
pub mod rng;
