//! Bilinear ×R up-sampling of each spot sub-image (paper 1 §3.1, eq. 22,
//! `R_u = R_v = 3`).
//!
//! **Convention: align corners** (NOTES item 6). Output sample `j` lies exactly
//! on input coordinate `j / R`, so the corner samples coincide with the corner
//! pixel centres and an `n`-sample axis becomes `(n − 1)·R + 1` samples. In this
//! convention the paper's back-transform `C_o = C / R + P_b` (eq. 29) is exact;
//! it is [`crate::geom::Transform::upsample`]. (With "half-pixel centres"
//! resampling, `x = (x_up + 0.5)/R − 0.5`, eq. 29 would be off by `1/3` px.)
//!
//! ```
//! use spot_core::adaptive::plane::Plane;
//! use spot_core::adaptive::upsample::{upsample_bilinear, upsampled_len};
//! use spot_core::geom::{Point, Transform};
//! let mut src = Plane::with_size(3, 2);
//! src.data.copy_from_slice(&[0.0, 3.0, 6.0, 30.0, 33.0, 36.0]); // 3x + 30y
//! let mut dst = Plane::new();
//! upsample_bilinear(&src, 3, &mut dst);
//! assert_eq!((dst.width, dst.height), (upsampled_len(3, 3), upsampled_len(2, 3)));
//! // Output sample (4, 2) is input point (4/3, 2/3): 3·4/3 + 30·2/3 = 24.
//! assert!((dst.get(4, 2) - 24.0).abs() < 1e-5);
//! assert_eq!(Transform::upsample(3).apply(Point::new(4.0, 2.0)), Point::new(4.0 / 3.0, 2.0 / 3.0));
//! ```

use crate::adaptive::plane::Plane;
use crate::error::{Error, check};

/// Parameters of the up-sampling stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct UpsampleParams {
    /// The factor `R = R_u = R_v` (paper §4: 3). 1 disables up-sampling.
    pub factor: u32,
}

impl Default for UpsampleParams {
    fn default() -> Self {
        UpsampleParams { factor: 3 }
    }
}

impl UpsampleParams {
    /// The paper's value (the same as the default).
    pub fn paper_exact() -> Self {
        UpsampleParams::default()
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("upsample.factor", self.factor as usize, 1, 8)
    }
}

/// Length of an axis of `n ≥ 1` samples after ×`factor` align-corners up-sampling.
pub const fn upsampled_len(n: usize, factor: u32) -> usize {
    if n == 0 {
        0
    } else {
        (n - 1) * factor as usize + 1
    }
}

/// Bilinear ×`factor` up-sampling of `src` into `dst`, align-corners convention.
///
/// Separable: rows are interpolated first, then whole rows are blended, so the
/// inner loops run along memory.
pub fn upsample_bilinear(src: &Plane<f32>, factor: u32, dst: &mut Plane<f32>) {
    let (w, h) = (src.width, src.height);
    let r = factor.max(1) as usize;
    let (wo, ho) = (
        upsampled_len(w, factor.max(1)),
        upsampled_len(h, factor.max(1)),
    );
    dst.reset(wo, ho);
    if w == 0 || h == 0 {
        return;
    }
    let inv = 1.0 / r as f32;
    for yo in 0..ho {
        let y0 = yo / r;
        let fy = (yo % r) as f32 * inv;
        let y1 = (y0 + 1).min(h - 1);
        let a = src.row(y0);
        let b = src.row(y1);
        let out = &mut dst.data[yo * wo..(yo + 1) * wo];
        for x0 in 0..w {
            let x1 = (x0 + 1).min(w - 1);
            let top0 = a[x0] + fy * (b[x0] - a[x0]);
            let top1 = a[x1] + fy * (b[x1] - a[x1]);
            let base = x0 * r;
            let n = if x0 + 1 == w { 1 } else { r };
            for k in 0..n {
                out[base + k] = top0 + (k as f32 * inv) * (top1 - top0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{Point, Transform};

    #[test]
    fn sizes_and_corner_samples() {
        let mut src = Plane::with_size(4, 3);
        for (i, v) in src.data.iter_mut().enumerate() {
            *v = (i * i) as f32;
        }
        let mut dst = Plane::new();
        upsample_bilinear(&src, 3, &mut dst);
        assert_eq!((dst.width, dst.height), (10, 7));
        // Every third sample is an input pixel centre, exactly.
        for y in 0..3 {
            for x in 0..4 {
                assert_eq!(dst.get(3 * x, 3 * y), src.get(x, y));
            }
        }
        let one = Plane {
            data: vec![5.0],
            width: 1,
            height: 1,
        };
        upsample_bilinear(&one, 3, &mut dst);
        assert_eq!((dst.width, dst.height, dst.data[0]), (1, 1, 5.0));
    }

    #[test]
    fn round_trip_of_a_sub_pixel_point() {
        // A linear image I = 2x + 7y + 1 is reproduced exactly by bilinear
        // interpolation; its level-set through a known sub-pixel point, found on
        // the up-sampled grid and mapped back with Transform, is the same point.
        let (w, h) = (9, 8);
        let mut src = Plane::with_size(w, h);
        for y in 0..h {
            for x in 0..w {
                src.set(x, y, 2.0 * x as f32 + 7.0 * y as f32 + 1.0);
            }
        }
        let mut dst = Plane::new();
        upsample_bilinear(&src, 3, &mut dst);
        // Sample (j, i) of the up-sampled plane must equal I(j/3, i/3).
        for i in 0..dst.height {
            for j in 0..dst.width {
                let p = Transform::upsample(3).apply(Point::new(j as f64, i as f64));
                let expect = 2.0 * p.x + 7.0 * p.y + 1.0;
                assert!((dst.get(j, i) as f64 - expect).abs() < 1e-4, "({j},{i})");
            }
        }
        // Known frame point → up-sampled crop coordinates → back, exactly.
        let to_frame = Transform::upsample(3).then(Transform::crop(40, 17));
        let p = Point::new(43.25, 19.625);
        let local = to_frame.invert(p);
        assert_eq!(local, Point::new(9.75, 7.875));
        assert_eq!(to_frame.apply(local), p);
    }
}
