//! Small frame builders for these tests (the crate's own `testutil` is private).

use spot_core::{Frame, Image};

/// A bright Gaussian blob of standard deviation `sigma` px centred at `(x, y)`
/// (pixel-centre coordinates, possibly outside the frame) on a flat
/// background, with a deterministic ±`noise` ripple, in 8 or 16 bits.
pub fn blob_frame(w: usize, h: usize, spots: &[(f64, f64)], sigma: f64, sixteen: bool) -> Frame {
    let full = if sixteen { 4000.0 } else { 200.0 };
    let background = full * 0.1;
    let noise = full * 0.01;
    let mut data = vec![0.0f64; w * h];
    for (j, row) in data.chunks_mut(w).enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            // A fixed pseudo-random ripple (hash of the pixel), not a flat frame:
            // the noise estimators need some texture.
            let hash = ((i as u64).wrapping_mul(0x9E37_79B9)
                ^ (j as u64).wrapping_mul(0x85EB_CA6B))
            .wrapping_mul(0xC2B2_AE35)
                >> 40;
            *v = background + noise * ((hash % 1000) as f64 / 500.0 - 1.0);
            for &(x, y) in spots {
                let r2 = (i as f64 - x).powi(2) + (j as f64 - y).powi(2);
                *v += full * 0.7 * (-r2 / (2.0 * sigma * sigma)).exp();
            }
        }
    }
    if sixteen {
        Frame::U16(Image::from_vec(w, h, data.iter().map(|v| v.round() as u16).collect()).unwrap())
    } else {
        Frame::U8(Image::from_vec(w, h, data.iter().map(|v| v.round() as u8).collect()).unwrap())
    }
}
