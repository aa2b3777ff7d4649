//! What an estimator knows about a spot's surroundings: [`SpotContext`], and the
//! ring-median background of a cut-out.

/// What the caller knows about one spot's surroundings, shared by every estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotContext {
    /// Local background level at the **centre of the cut-out** (local
    /// coordinates `((w − 1)/2, (h − 1)/2)`), in grey values (DN), e.g. from the
    /// detector's background mesh. Estimators that fit the background use it as
    /// the starting value; the centroid subtracts it. NaN = unknown (the
    /// estimators then take the median of the cut-out's outer ring).
    pub background: f64,
    /// Known slope of the background along x across the cut-out, DN/px (0 =
    /// flat). The background at local `(x, y)` is `background + gradient_x·(x −
    /// x_c) + gradient_y·(y − y_c)`. The estimators subtract this plane; a
    /// Gaussian fit with a flat background would otherwise be pulled by
    /// `≈ 4·gradient·σ²/A` px towards the bright side.
    pub gradient_x: f64,
    /// Known slope of the background along y, DN/px.
    pub gradient_y: f64,
    /// Per-pixel noise standard deviation in DN (read + background shot noise),
    /// used for uncertainties and noise-relative thresholds. `0` or NaN = unknown.
    pub noise: f64,
    /// Saturation level in DN: a pixel whose value is `>= saturation` is
    /// saturated (clipped). Use the storage maximum when the camera's is unknown.
    pub saturation: u32,
}

impl SpotContext {
    /// A context with the given background and noise and the storage maximum of
    /// `P` as the saturation level.
    pub fn new<P: crate::image::Pixel>(background: f64, noise: f64) -> Self {
        SpotContext {
            background,
            gradient_x: 0.0,
            gradient_y: 0.0,
            noise,
            saturation: P::MAX_VALUE,
        }
    }

    /// The plane's value minus `background` at local pixel `(x, y)` of a
    /// `w × h` cut-out (0 for a flat background or non-finite slopes).
    #[inline]
    pub(crate) fn slope_at(&self, x: f64, y: f64, w: usize, h: usize) -> f64 {
        let (gx, gy) = (
            finite_or_zero(self.gradient_x),
            finite_or_zero(self.gradient_y),
        );
        gx * (x - 0.5 * (w as f64 - 1.0)) + gy * (y - 0.5 * (h as f64 - 1.0))
    }

    /// Whether a non-zero plane is set.
    #[inline]
    pub(crate) fn has_slope(&self) -> bool {
        finite_or_zero(self.gradient_x) != 0.0 || finite_or_zero(self.gradient_y) != 0.0
    }

    /// The noise if it is known (finite and `> 0`).
    pub(crate) fn known_noise(&self) -> Option<f64> {
        (self.noise.is_finite() && self.noise > 0.0).then_some(self.noise)
    }
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// The median of the cut-out's outer ring of pixels: a background estimate
/// for callers that have none. `None` for an empty view (cannot happen for a
/// valid [`ImageView`](crate::image::ImageView)).
pub fn ring_median<P: crate::image::Pixel>(view: crate::image::ImageView<'_, P>) -> Option<f64> {
    let (w, h) = (view.width(), view.height());
    let mut ring: Vec<f64> = Vec::with_capacity(2 * (w + h));
    for y in 0..h {
        let row = view.row(y);
        if y == 0 || y + 1 == h {
            ring.extend(row.iter().map(|p| p.to_f64()));
        } else {
            ring.push(row[0].to_f64());
            if w > 1 {
                ring.push(row[w - 1].to_f64());
            }
        }
    }
    crate::math::median_in_place(&mut ring)
}

/// The background to use: the context's when known, else the ring median.
pub(crate) fn background_or_ring<P: crate::image::Pixel>(
    view: crate::image::ImageView<'_, P>,
    ctx: &SpotContext,
) -> f64 {
    if ctx.background.is_finite() {
        ctx.background
    } else {
        ring_median(view).unwrap_or(0.0)
    }
}
