//! The papers' comparison methods, assembled from the stage modules.

pub mod zernike;
