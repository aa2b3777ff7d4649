//! Separable Gaussian blur (paper 1 §3.1: "Gaussian filtering" before Canny).
//!
//! The paper gives neither σ nor the kernel size; the defaults (σ = 1 px,
//! 5 taps) are the common OpenCV `GaussianBlur(5×5, 1)` choice. The kernel is
//! the sampled Gaussian `exp(−i²/2σ²)`, normalised to sum 1.
//!
//! **Border handling**: replicate (clamp to edge) — the value of the nearest
//! pixel inside is used outside the image, so a flat region stays flat up to the
//! border and no artificial edge appears there. (OpenCV's default is
//! reflect-101; for the pipeline this matters only within `size / 2` pixels of a
//! region border, which the region margins keep away from the spots.)

use crate::adaptive::plane::Plane;
use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// Parameters of the blur stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct BlurParams {
    /// Standard deviation of the kernel in pixels; 0 disables the blur. Not given
    /// in the paper.
    pub sigma: f64,
    /// Number of taps (odd), or 0 for `2·ceil(3σ) + 1`. Not given in the paper.
    pub kernel_size: usize,
}

impl Default for BlurParams {
    fn default() -> Self {
        BlurParams {
            sigma: 1.0,
            kernel_size: 5,
        }
    }
}

impl BlurParams {
    /// The paper's stage as we read it (the same as the default).
    pub fn paper_exact() -> Self {
        BlurParams::default()
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("blur.sigma", self.sigma, 0.0, 10.0)?;
        if self.kernel_size.is_multiple_of(2) && self.kernel_size != 0 || self.kernel_size > 61 {
            return Err(Error::invalid(
                "blur.kernel_size",
                self.kernel_size,
                "0 (automatic) or an odd integer in [1, 61]",
            ));
        }
        Ok(())
    }

    /// The normalised kernel taps (length odd; `[1.0]` when σ = 0).
    pub fn kernel(&self) -> Vec<f32> {
        if self.sigma <= 0.0 {
            return vec![1.0];
        }
        let size = if self.kernel_size == 0 {
            2 * (3.0 * self.sigma).ceil() as usize + 1
        } else {
            self.kernel_size
        };
        let r = (size / 2) as i64;
        let k: Vec<f64> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * self.sigma * self.sigma)).exp())
            .collect();
        let s: f64 = k.iter().sum();
        k.iter().map(|v| (v / s) as f32).collect()
    }
}

/// A Gaussian blur with its kernel and scratch rows, reused across calls.
#[derive(Clone, Debug)]
pub struct GaussianBlur {
    kernel: Vec<f32>,
    padded: Vec<f32>,
    tmp: Plane<f32>,
}

impl GaussianBlur {
    /// A blur with validated parameters.
    pub fn new(params: &BlurParams) -> Result<Self, Error> {
        params.validate()?;
        Ok(GaussianBlur {
            kernel: params.kernel(),
            padded: Vec::new(),
            tmp: Plane::new(),
        })
    }

    /// The kernel taps.
    pub fn kernel(&self) -> &[f32] {
        &self.kernel
    }

    /// Blurs `src` into `dst` (resized to the same size).
    pub fn apply<P: Pixel>(&mut self, src: &ImageView<'_, P>, dst: &mut Plane<f32>) {
        let (w, h) = (src.width(), src.height());
        let r = self.kernel.len() / 2;
        self.tmp.reset(w, h);
        // Horizontal pass: pad each row by replication, then a straight dot product.
        for y in 0..h {
            let row = src.row(y);
            self.padded.clear();
            let first = row[0].to_u32() as f32;
            let last = row[w - 1].to_u32() as f32;
            self.padded.extend(std::iter::repeat_n(first, r));
            self.padded.extend(row.iter().map(|p| p.to_u32() as f32));
            self.padded.extend(std::iter::repeat_n(last, r));
            let out = self.tmp.row_mut(y);
            horizontal(&self.padded, &self.kernel, out);
        }
        vertical(&self.tmp, &self.kernel, dst);
    }

    /// Blurs an `f32` plane into `dst`.
    pub fn apply_plane(&mut self, src: &Plane<f32>, dst: &mut Plane<f32>) {
        let (w, h) = (src.width, src.height);
        let r = self.kernel.len() / 2;
        self.tmp.reset(w, h);
        for y in 0..h {
            let row = src.row(y);
            self.padded.clear();
            self.padded.extend(std::iter::repeat_n(row[0], r));
            self.padded.extend_from_slice(row);
            self.padded.extend(std::iter::repeat_n(row[w - 1], r));
            let out = self.tmp.row_mut(y);
            horizontal(&self.padded, &self.kernel, out);
        }
        vertical(&self.tmp, &self.kernel, dst);
    }
}

#[inline]
fn horizontal(padded: &[f32], kernel: &[f32], out: &mut [f32]) {
    out.fill(0.0);
    for (j, &k) in kernel.iter().enumerate() {
        let src = &padded[j..j + out.len()];
        for (o, &s) in out.iter_mut().zip(src) {
            *o += k * s;
        }
    }
}

fn vertical(tmp: &Plane<f32>, kernel: &[f32], dst: &mut Plane<f32>) {
    let (w, h) = (tmp.width, tmp.height);
    let r = kernel.len() / 2;
    dst.reset(w, h);
    for y in 0..h {
        let out = &mut dst.data[y * w..(y + 1) * w];
        for (j, &k) in kernel.iter().enumerate() {
            let yy = (y + j).saturating_sub(r).min(h - 1);
            let src = &tmp.data[yy * w..(yy + 1) * w];
            for (o, &s) in out.iter_mut().zip(src) {
                *o += k * s;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;

    #[test]
    fn kernel_is_normalised_gaussian() {
        let k = BlurParams::default().kernel();
        assert_eq!(k.len(), 5);
        let s: f32 = k.iter().sum();
        assert!((s - 1.0).abs() < 1e-6);
        assert!((k[2] / k[1] - (0.5f32).exp()).abs() < 1e-5);
        assert_eq!(
            BlurParams {
                sigma: 1.0,
                kernel_size: 0
            }
            .kernel()
            .len(),
            7
        );
        assert_eq!(
            BlurParams {
                sigma: 0.0,
                kernel_size: 5
            }
            .kernel(),
            vec![1.0]
        );
    }

    #[test]
    fn impulse_response_and_flat_borders() {
        let mut img = Image::filled(9, 9, 10u8);
        img.set(4, 4, 110);
        let mut b = GaussianBlur::new(&BlurParams::default()).unwrap();
        let mut out = Plane::new();
        b.apply(&img.view(), &mut out);
        let k = b.kernel().to_vec();
        for y in 0..9 {
            for x in 0..9 {
                let dx = x as i64 - 4;
                let dy = y as i64 - 4;
                let expect = if dx.abs() <= 2 && dy.abs() <= 2 {
                    10.0 + 100.0 * k[(dx + 2) as usize] * k[(dy + 2) as usize]
                } else {
                    10.0
                };
                assert!((out.get(x, y) - expect).abs() < 1e-4, "({x},{y})");
            }
        }
        // A linear ramp stays linear inside (the kernel is symmetric).
        let img = Image::from_fn(12, 3, |x, _| (x * 10) as u16);
        b.apply(&img.view(), &mut out);
        for x in 2..10 {
            assert!((out.get(x, 1) - (x * 10) as f32).abs() < 1e-3);
        }
    }

    #[test]
    fn validation() {
        assert!(
            BlurParams {
                sigma: f64::NAN,
                kernel_size: 5
            }
            .validate()
            .is_err()
        );
        assert!(
            BlurParams {
                sigma: 1.0,
                kernel_size: 4
            }
            .validate()
            .is_err()
        );
        assert!(
            BlurParams {
                sigma: -1.0,
                kernel_size: 5
            }
            .validate()
            .is_err()
        );
    }
}
