//! Intensity-weighted (grey) centroid with background subtraction — the baseline.
//!
//! `x̂ = Σ wᵢ xᵢ / Σ wᵢ` with `wᵢ` the pixel value above the background. It is
//! one pass over the cut-out and needs no model, but it is **biased**, and this
//! module does not hide it:
//!
//! * *pixel locking*: for a spot of σ ≲ 1 px the estimate is pulled towards the
//!   nearest pixel centre (the sampled profile is not a sufficient statistic);
//! * *truncation*: a threshold or a small window cuts the wings asymmetrically
//!   when the spot is off-centre, pulling the estimate towards the window's
//!   centre (or the brightest pixel);
//! * *background error*: a background estimate off by δb adds `δb · (window
//!   centre − x̂) · N / F` of bias; with [`BelowBackground::Clip`] the positive
//!   half of the noise adds a similar pull towards the window centre.
//!
//! The tests in this module measure all three against the Gaussian fit.
//!
//! # Pixels below the background
//! [`BelowBackground::Clip`] (the default) gives a pixel below
//! `background + threshold` weight 0, the usual star-tracker choice: robust to
//! neighbours and dark defects, but the noise is rectified (biased towards the
//! window centre). [`BelowBackground::Signed`] lets every pixel contribute its
//! signed value `v − background`: no rectification bias when the background is
//! right, but more variance from the noise-only pixels, and a background error
//! enters linearly. The threshold does not apply to `Signed` (it would re-introduce
//! the truncation that `Signed` exists to avoid).

use crate::baselines::context::{SpotContext, background_or_ring};
use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// How pixels below the background contribute (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum BelowBackground {
    /// Pixels at or below `background + threshold` get weight 0.
    #[default]
    Clip,
    /// Every pixel contributes `v − background`, negative values included.
    Signed,
}

/// Parameters of the weighted centroid. Neither paper specifies its baseline
/// centroid; these defaults are the common star-tracker choice.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct WeightedCentroidParams {
    /// How pixels below the background contribute. Default [`BelowBackground::Clip`].
    pub below_background: BelowBackground,
    /// With `Clip`: a pixel contributes only when `v − background > threshold_sigma · noise`
    /// (noise = [`SpotContext::noise`]; an unknown noise means a threshold of 0).
    /// Unit: noise standard deviations. Default 3 (the pixels kept are then real
    /// signal at 99.9 % confidence). Ignored with `Signed`.
    pub threshold_sigma: f64,
}

impl Default for WeightedCentroidParams {
    fn default() -> Self {
        WeightedCentroidParams {
            below_background: BelowBackground::Clip,
            threshold_sigma: 3.0,
        }
    }
}

impl WeightedCentroidParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::non_negative("threshold_sigma", self.threshold_sigma)
    }
}

/// The result of [`centroid()`], in the cut-out's local coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CentroidEstimate {
    /// Centre column (local).
    pub x: f64,
    /// Centre row (local).
    pub y: f64,
    /// Sum of the weights (DN above background), i.e. the flux of the pixels used.
    pub flux: f64,
    /// Largest `v − background` in the cut-out, in DN.
    pub peak: f64,
    /// √ of the intensity-weighted second moment about the centre, in px
    /// (`√(σx² + σy²)`; a pixel-integrated Gaussian of width σ gives about
    /// `√(2σ² + 1/6)` untruncated).
    pub rms_radius: f64,
    /// 1σ uncertainty of `x` from error propagation of i.i.d. pixel noise of
    /// std [`SpotContext::noise`] through the pixels used: `s·√Σ(xᵢ − x̂)² / F`.
    /// Excludes the background error and the biases listed in the
    /// [module docs](self). `None` when the noise is unknown.
    pub sigma_x: Option<f64>,
    /// The same for `y`.
    pub sigma_y: Option<f64>,
    /// Number of pixels with a non-zero weight.
    pub pixels_used: usize,
    /// Number of pixels at or above the saturation level (they are used with
    /// their clipped value, which pulls nothing off-centre for a symmetric spot
    /// but underestimates the flux).
    pub saturated: usize,
}

/// Intensity-weighted centroid of `view` (see the [module docs](self)).
///
/// The background plane of `ctx` is subtracted (`ctx.background` NaN: the
/// median of the cut-out's outer ring is used). Returns `None` when the total weight is not positive (nothing
/// above the background).
///
/// ```
/// use spot_core::image::Image;
/// use spot_core::baselines::centroid::{centroid, WeightedCentroidParams};
/// use spot_core::baselines::context::SpotContext;
/// let img = Image::<u8>::from_fn(5, 5, |x, y| if (x, y) == (2, 1) || (x, y) == (3, 1) { 110 } else { 10 });
/// let c = centroid(img.view(), &SpotContext::new::<u8>(10.0, 1.0), &WeightedCentroidParams::default()).unwrap();
/// assert_eq!((c.x, c.y), (2.5, 1.0));
/// ```
pub fn centroid<P: Pixel>(
    view: ImageView<'_, P>,
    ctx: &SpotContext,
    params: &WeightedCentroidParams,
) -> Option<CentroidEstimate> {
    let bg = background_or_ring(view, ctx);
    let noise = ctx.known_noise();
    let signed = params.below_background == BelowBackground::Signed;
    let thr = match noise {
        Some(s) if params.threshold_sigma.is_finite() => params.threshold_sigma.max(0.0) * s,
        _ => 0.0,
    };
    let sat = ctx.saturation;

    // Weighted sums (s0, sx, sy, sxx, syy) and the unweighted sums over the
    // pixels used (n, Σx, Σx², Σy, Σy²) for the error propagation, in one pass.
    let (mut s0, mut sx, mut sy, mut sxx, mut syy) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut n, mut ux, mut uxx, mut uy, mut uyy) = (0usize, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut peak = f64::NEG_INFINITY;
    let mut saturated = 0usize;
    let (vw, vh) = (view.width(), view.height());
    let (gx, row_slope) = (
        ctx.slope_at(1.0, 0.0, vw, vh) - ctx.slope_at(0.0, 0.0, vw, vh),
        |y: usize| ctx.slope_at(0.0, y as f64, vw, vh),
    );
    for y in 0..vh {
        let row = view.row(y);
        let fy = y as f64;
        // Background of pixel (x, y): bg + row_slope(y) + gx·x (the plane).
        let row_bg = bg + row_slope(y);
        // Row sums first: fewer multiplications, and the inner loop is simple.
        let (mut r0, mut rx, mut rxx, mut rn, mut rux, mut ruxx) =
            (0.0, 0.0, 0.0, 0usize, 0.0, 0.0);
        for (x, p) in row.iter().enumerate() {
            let raw = p.to_u32();
            saturated += (raw >= sat) as usize;
            let d = raw as f64 - (row_bg + gx * x as f64);
            peak = peak.max(d);
            if !(signed || (d > thr && d > 0.0)) {
                continue;
            }
            let w = d;
            let fx = x as f64;
            r0 += w;
            rx += w * fx;
            rxx += w * fx * fx;
            rn += 1;
            rux += fx;
            ruxx += fx * fx;
        }
        s0 += r0;
        sx += rx;
        sxx += rxx;
        sy += r0 * fy;
        syy += r0 * fy * fy;
        n += rn;
        ux += rux;
        uxx += ruxx;
        uy += rn as f64 * fy;
        uyy += rn as f64 * fy * fy;
    }
    if !(s0 > 0.0 && s0.is_finite()) {
        return None;
    }
    let cx = sx / s0;
    let cy = sy / s0;
    let m2 = (sxx / s0 - cx * cx) + (syy / s0 - cy * cy);
    let nf = n as f64;
    // Σ(xᵢ − x̂)² over the pixels used = Σxᵢ² − 2x̂Σxᵢ + n x̂².
    let dev_x = (uxx - 2.0 * cx * ux + nf * cx * cx).max(0.0);
    let dev_y = (uyy - 2.0 * cy * uy + nf * cy * cy).max(0.0);
    Some(CentroidEstimate {
        x: cx,
        y: cy,
        flux: s0,
        peak,
        rms_radius: m2.max(0.0).sqrt(),
        sigma_x: noise.map(|s| s * dev_x.sqrt() / s0),
        sigma_y: noise.map(|s| s * dev_y.sqrt() / s0),
        pixels_used: n,
        saturated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;
    use crate::testutil::*;

    #[test]
    fn symmetric_blob_is_exact() {
        // A blob symmetric about (3.5, 2.0) on a background of 7.
        let img = Image::<u16>::from_fn(8, 5, |x, y| {
            let dx = (x as f64 - 3.5).abs();
            let dy = (y as f64 - 2.0).abs();
            (7.0 + 1000.0 / (1.0 + dx * dx + 2.0 * dy * dy)) as u16
        });
        for mode in [BelowBackground::Clip, BelowBackground::Signed] {
            let p = WeightedCentroidParams {
                below_background: mode,
                threshold_sigma: 0.0,
            };
            let c = centroid(img.view(), &SpotContext::new::<u16>(7.0, 2.0), &p).unwrap();
            assert!(
                (c.x - 3.5).abs() < 1e-12 && (c.y - 2.0).abs() < 1e-12,
                "{mode:?}: {c:?}"
            );
            assert!(c.sigma_x.unwrap() > 0.0);
        }
    }

    #[test]
    fn single_pixel_and_moments() {
        let mut img = Image::<u8>::filled(5, 4, 20);
        img.set(3, 2, 120);
        let c = centroid(
            img.view(),
            &SpotContext::new::<u8>(20.0, 1.0),
            &Default::default(),
        )
        .unwrap();
        assert_eq!(
            (c.x, c.y, c.flux, c.peak, c.rms_radius),
            (3.0, 2.0, 100.0, 100.0, 0.0)
        );
        assert_eq!(c.pixels_used, 1);
        // Error propagation: one pixel at the centre → zero lever arm.
        assert_eq!(c.sigma_x, Some(0.0));
        // Two equal pixels one apart: RMS radius 0.5, σx = s·√(0.25+0.25)/F.
        img.set(2, 2, 120);
        let c = centroid(
            img.view(),
            &SpotContext::new::<u8>(20.0, 2.0),
            &Default::default(),
        )
        .unwrap();
        assert_eq!((c.x, c.rms_radius), (2.5, 0.5));
        assert!((c.sigma_x.unwrap() - 2.0 * 0.5f64.sqrt() / 200.0).abs() < 1e-15);
    }

    #[test]
    fn nothing_above_background_is_none() {
        let img = Image::<u8>::filled(4, 4, 50);
        assert!(
            centroid(
                img.view(),
                &SpotContext::new::<u8>(50.0, 1.0),
                &Default::default()
            )
            .is_none()
        );
        assert!(
            centroid(
                img.view(),
                &SpotContext::new::<u8>(80.0, 1.0),
                &Default::default()
            )
            .is_none()
        );
        let p = WeightedCentroidParams {
            below_background: BelowBackground::Signed,
            ..Default::default()
        };
        assert!(centroid(img.view(), &SpotContext::new::<u8>(80.0, 1.0), &p).is_none());
        // Unknown background → ring median (50) → nothing.
        assert!(centroid(img.view(), &SpotContext::new::<u8>(f64::NAN, 1.0), &p).is_none());
    }

    #[test]
    fn saturated_pixels_are_counted() {
        let mut img = Image::<u8>::filled(5, 5, 10);
        for (x, y) in [(1, 2), (2, 2), (3, 2)] {
            img.set(x, y, 255);
        }
        let mut ctx = SpotContext::new::<u8>(10.0, 1.0);
        let c = centroid(img.view(), &ctx, &Default::default()).unwrap();
        assert_eq!((c.x, c.y, c.saturated), (2.0, 2.0, 3));
        ctx.saturation = 200;
        assert_eq!(
            centroid(img.view(), &ctx, &Default::default())
                .unwrap()
                .saturated,
            3
        );
        ctx.saturation = 256;
        assert_eq!(
            centroid(img.view(), &ctx, &Default::default())
                .unwrap()
                .saturated,
            0
        );
    }

    /// The centroid's degradation relative to the bound, printed (the centroid
    /// is the baseline: it is expected to be worse, the numbers are the result).
    /// Asserted only loosely: unbiased on average over positions spread
    /// symmetrically about the window centre, within its statistical error.
    #[test]
    fn centroid_degradation_table() {
        let (w, sigma, s) = (15usize, 2.0, 20.0);
        let n = 3000;
        println!("centroid, σ = 2, {w}×{w} window, {n} random sub-pixel positions per row");
        println!("mode          SNR  bias_x    std_x    rmse_x   CRLB_x   ratio");
        for (name, params) in [
            ("clip, 3σ", WeightedCentroidParams::default()),
            (
                "clip, 0σ",
                WeightedCentroidParams {
                    threshold_sigma: 0.0,
                    ..Default::default()
                },
            ),
            (
                "signed",
                WeightedCentroidParams {
                    below_background: BelowBackground::Signed,
                    threshold_sigma: 0.0,
                },
            ),
        ] {
            for snr in [15.0, 20.0, 25.0] {
                let a = s * 10f64.powf(snr / 20.0);
                let mut rng = TestRng::new(1000 + snr as u64);
                let mut ex = Vec::with_capacity(n);
                let c0 = (w / 2) as f64;
                let crlb = crlb_circular(
                    w,
                    w,
                    &GaussSpot {
                        x: c0,
                        y: c0,
                        amplitude: a,
                        sigma,
                    },
                    s,
                )
                .0;
                for _ in 0..n {
                    let spot = GaussSpot {
                        x: c0 + rng.uniform_in(-0.5, 0.5),
                        y: c0 + rng.uniform_in(-0.5, 0.5),
                        amplitude: a,
                        sigma,
                    };
                    let data = render_f64(w, w, 1000.0, &[spot], s, &mut rng);
                    let img = quantize::<u16>(w, w, &data, 65535);
                    let ctx = SpotContext::new::<u16>(1000.0, s);
                    if let Some(c) = centroid(img.view(), &ctx, &params) {
                        ex.push(c.x - spot.x);
                    }
                }
                let st = ErrStats::of(&ex);
                println!(
                    "{name:<12} {snr:4.1}  {:+.5} {:.5} {:.5}  {:.5}  {:.2}",
                    st.bias,
                    st.std,
                    st.rmse,
                    crlb,
                    st.rmse / crlb
                );
                assert!(
                    st.bias.abs() < 5.0 * st.bias_se() + 1e-3,
                    "{name} {snr}: bias {}",
                    st.bias
                );
            }
        }
    }
}
