//! Points, circles, ellipses, and **the coordinate convention**, written once.
//!
//! # The convention
//!
//! `x` grows to the right, `y` downwards, both in pixels of the original frame.
//! The **centre** of the top-left pixel is `(0, 0)`; that pixel covers
//! `[-0.5, 0.5] × [-0.5, 0.5]`. Pixel `(i, j)` (column `i`, row `j`) has its
//! centre at `(i, j)`. This is the convention of OpenCV moments and of photutils.
//! Software that puts the first pixel centre at `(0.5, 0.5)` (tetra3) or `(1, 1)`
//! (FITS, astrometry.net) differs by a constant offset.
//!
//! # Changing scale or offset
//!
//! Every stage that works on a cropped or resampled sub-image reports positions in
//! that sub-image's *local* coordinates and converts them back with a [`Transform`]:
//!
//! * a crop whose top-left pixel is frame pixel `(x0, y0)`: [`Transform::crop`],
//!   `x_frame = x_local + x0` (paper 1, eq. 29, the `P_b` term);
//! * bilinear ×R up-sampling in the **align-corners** convention used by
//!   [`crate::adaptive::upsample`]: output sample `j` lies exactly on input
//!   coordinate `j / R`, so `x_in = x_up / R` (paper 1, eq. 29, the `C/R` term;
//!   `../shared/papers/NOTES.md` item 6 explains why this is the convention in
//!   which eq. 29 is exact): [`Transform::upsample`].
//!
//! ```
//! use spot_core::geom::{Point, Transform};
//! // A 3× up-sampled crop whose top-left pixel is frame pixel (100, 40).
//! let to_frame = Transform::upsample(3).then(Transform::crop(100, 40));
//! let local = Point::new(7.5, 12.0);
//! let frame = to_frame.apply(local);
//! assert_eq!(frame, Point::new(102.5, 44.0));
//! assert_eq!(to_frame.invert(frame), local);
//! ```

/// A point in pixel coordinates (see the [module docs](self) for the convention).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Point {
    /// Column coordinate, growing to the right.
    pub x: f64,
    /// Row coordinate, growing downwards.
    pub y: f64,
}

impl Point {
    /// A point from its coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        Point { x, y }
    }

    /// Euclidean distance to `other`.
    pub fn distance(&self, other: Point) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// Squared Euclidean distance to `other`.
    pub fn distance_sq(&self, other: Point) -> f64 {
        let dx = self.x - other.x;
        let dy = self.y - other.y;
        dx * dx + dy * dy
    }

    /// The pixel whose area contains the point (round half up, the convention's
    /// pixel boundaries at half-integers).
    pub fn nearest_pixel(&self) -> (i64, i64) {
        ((self.x + 0.5).floor() as i64, (self.y + 0.5).floor() as i64)
    }

    /// Whether both coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl std::ops::Add for Point {
    type Output = Point;
    fn add(self, o: Point) -> Point {
        Point::new(self.x + o.x, self.y + o.y)
    }
}

impl std::ops::Sub for Point {
    type Output = Point;
    fn sub(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }
}

/// A circle in pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Circle {
    /// Centre.
    pub center: Point,
    /// Radius in pixels.
    pub radius: f64,
}

/// An ellipse in pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Ellipse {
    /// Centre.
    pub center: Point,
    /// Semi-axis along the direction `angle`.
    pub semi_major: f64,
    /// Semi-axis perpendicular to it.
    pub semi_minor: f64,
    /// Angle of the major axis from the +x axis towards +y, in radians.
    pub angle: f64,
}

/// A per-axis affine map from a sub-image's local coordinates to another
/// coordinate system: `x' = x · scale + offset_x`, `y' = y · scale + offset_y`.
///
/// The only sanctioned way to move positions between frames, crops and
/// up-sampled images (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Transform {
    /// Both axes are multiplied by `1 / divisor` (an integer up-sampling factor,
    /// kept as a divisor so that the inverse is an exact multiplication in the
    /// common case).
    divisor: f64,
    offset_x: f64,
    offset_y: f64,
}

impl Default for Transform {
    fn default() -> Self {
        Transform::IDENTITY
    }
}

impl Transform {
    /// The identity.
    pub const IDENTITY: Transform = Transform {
        divisor: 1.0,
        offset_x: 0.0,
        offset_y: 0.0,
    };

    /// From the local coordinates of a crop whose pixel `(0, 0)` is frame pixel
    /// `(x0, y0)` to frame coordinates.
    pub fn crop(x0: usize, y0: usize) -> Self {
        Transform {
            divisor: 1.0,
            offset_x: x0 as f64,
            offset_y: y0 as f64,
        }
    }

    /// From the coordinates of a ×`factor` align-corners up-sampled image to the
    /// coordinates of the image it was sampled from: `x = x_up / factor`.
    ///
    /// # Panics
    /// If `factor == 0`.
    pub fn upsample(factor: u32) -> Self {
        assert!(factor > 0, "up-sampling factor must be positive");
        Transform {
            divisor: factor as f64,
            offset_x: 0.0,
            offset_y: 0.0,
        }
    }

    /// The composition "first `self`, then `next`".
    pub fn then(self, next: Transform) -> Transform {
        // next(self(p)) = (p / d1 + o1) / d2 + o2 = p / (d1 d2) + (o1 / d2 + o2)
        Transform {
            divisor: self.divisor * next.divisor,
            offset_x: self.offset_x / next.divisor + next.offset_x,
            offset_y: self.offset_y / next.divisor + next.offset_y,
        }
    }

    /// Maps a local point out.
    #[inline]
    pub fn apply(&self, p: Point) -> Point {
        Point::new(
            p.x / self.divisor + self.offset_x,
            p.y / self.divisor + self.offset_y,
        )
    }

    /// Maps a point back in (the inverse of [`Transform::apply`]).
    #[inline]
    pub fn invert(&self, p: Point) -> Point {
        Point::new(
            (p.x - self.offset_x) * self.divisor,
            (p.y - self.offset_y) * self.divisor,
        )
    }

    /// Maps a length (radius, σ) out.
    #[inline]
    pub fn apply_length(&self, l: f64) -> f64 {
        l / self.divisor
    }

    /// Maps a circle out.
    pub fn apply_circle(&self, c: Circle) -> Circle {
        Circle {
            center: self.apply(c.center),
            radius: self.apply_length(c.radius),
        }
    }

    /// Maps an ellipse out.
    pub fn apply_ellipse(&self, e: Ellipse) -> Ellipse {
        Ellipse {
            center: self.apply(e.center),
            semi_major: self.apply_length(e.semi_major),
            semi_minor: self.apply_length(e.semi_minor),
            angle: e.angle,
        }
    }

    /// The scale factor local → out (`1 / divisor`).
    pub fn scale(&self) -> f64 {
        1.0 / self.divisor
    }
}

/// An axis-aligned rectangle of whole pixels: columns `x .. x + width`, rows
/// `y .. y + height` (half-open).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Rect {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
}

impl Rect {
    /// A rectangle from its top-left corner and size.
    pub const fn new(x: usize, y: usize, width: usize, height: usize) -> Self {
        Rect {
            x,
            y,
            width,
            height,
        }
    }

    /// The whole of a `width × height` image.
    pub const fn full(width: usize, height: usize) -> Self {
        Rect::new(0, 0, width, height)
    }

    /// The rectangle spanning columns `x0 ..= x1` and rows `y0 ..= y1` (inclusive,
    /// possibly outside the image or inverted), clipped to a `width × height`
    /// image. `None` if nothing of it lies inside.
    pub fn from_corners_clamped(
        x0: i64,
        y0: i64,
        x1: i64,
        y1: i64,
        width: usize,
        height: usize,
    ) -> Option<Rect> {
        let (x0, x1) = (x0.min(x1), x0.max(x1));
        let (y0, y1) = (y0.min(y1), y0.max(y1));
        let cx0 = x0.max(0);
        let cy0 = y0.max(0);
        let cx1 = x1.min(width as i64 - 1);
        let cy1 = y1.min(height as i64 - 1);
        if cx1 < cx0 || cy1 < cy0 {
            return None;
        }
        Some(Rect::new(
            cx0 as usize,
            cy0 as usize,
            (cx1 - cx0 + 1) as usize,
            (cy1 - cy0 + 1) as usize,
        ))
    }

    /// The square of side `2·half + 1` centred on pixel `(cx, cy)`, clipped to the image.
    pub fn around(cx: i64, cy: i64, half: i64, width: usize, height: usize) -> Option<Rect> {
        Rect::from_corners_clamped(cx - half, cy - half, cx + half, cy + half, width, height)
    }

    /// One past the right-most column.
    pub const fn right(&self) -> usize {
        self.x + self.width
    }

    /// One past the bottom row.
    pub const fn bottom(&self) -> usize {
        self.y + self.height
    }

    /// Number of pixels covered.
    pub const fn area(&self) -> usize {
        self.width * self.height
    }

    /// Whether the rectangle covers no pixel.
    pub const fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// Whether pixel `(x, y)` lies inside.
    pub const fn contains(&self, x: usize, y: usize) -> bool {
        x >= self.x && x < self.right() && y >= self.y && y < self.bottom()
    }

    /// Whether the point `(x, y)` in pixel-centre coordinates lies inside the
    /// rectangle's area (each pixel covers ±0.5 around its centre).
    pub fn contains_point(&self, x: f64, y: f64) -> bool {
        x >= self.x as f64 - 0.5
            && x < self.right() as f64 - 0.5
            && y >= self.y as f64 - 0.5
            && y < self.bottom() as f64 - 0.5
    }

    /// Whether the rectangle lies entirely inside a `width × height` image.
    pub const fn fits_in(&self, width: usize, height: usize) -> bool {
        self.right() <= width && self.bottom() <= height
    }

    /// The overlap of two rectangles, `None` if they do not overlap.
    pub fn intersect(&self, other: &Rect) -> Option<Rect> {
        let x0 = self.x.max(other.x);
        let y0 = self.y.max(other.y);
        let x1 = self.right().min(other.right());
        let y1 = self.bottom().min(other.bottom());
        (x1 > x0 && y1 > y0).then(|| Rect::new(x0, y0, x1 - x0, y1 - y0))
    }

    /// The smallest rectangle covering both.
    pub fn union(&self, other: &Rect) -> Rect {
        if self.is_empty() {
            return *other;
        }
        if other.is_empty() {
            return *self;
        }
        let x0 = self.x.min(other.x);
        let y0 = self.y.min(other.y);
        let x1 = self.right().max(other.right());
        let y1 = self.bottom().max(other.bottom());
        Rect::new(x0, y0, x1 - x0, y1 - y0)
    }

    /// Grows the rectangle by `margin` pixels on every side, clipped to the image.
    pub fn expand_clamped(&self, margin: usize, width: usize, height: usize) -> Rect {
        let x0 = self.x.saturating_sub(margin);
        let y0 = self.y.saturating_sub(margin);
        let x1 = (self.right() + margin).min(width);
        let y1 = (self.bottom() + margin).min(height);
        Rect::new(x0, y0, x1.saturating_sub(x0), y1.saturating_sub(y0))
    }
}

impl std::fmt::Display for Rect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}+{}+{}", self.width, self.height, self.x, self.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn pixel_centres_are_integers() {
        assert_eq!(Point::new(0.0, 0.0).nearest_pixel(), (0, 0));
        assert_eq!(Point::new(0.49, -0.49).nearest_pixel(), (0, 0));
        assert_eq!(Point::new(0.5, -0.5).nearest_pixel(), (1, 0));
        assert_eq!(Point::new(-0.51, 2.6).nearest_pixel(), (-1, 3));
    }

    #[test]
    fn upsample_then_crop_matches_eq_29() {
        // Eq. 29: C_o = C / R + P_b.
        let t = Transform::upsample(3).then(Transform::crop(10, 20));
        let c = Point::new(13.5, 6.0);
        assert_eq!(t.apply(c), Point::new(13.5 / 3.0 + 10.0, 6.0 / 3.0 + 20.0));
        // Sample j of the up-sampled image is input coordinate j / 3: the corner
        // samples coincide with input pixel centres.
        assert_eq!(t.apply(Point::new(0.0, 0.0)), Point::new(10.0, 20.0));
        assert_eq!(t.apply(Point::new(6.0, 3.0)), Point::new(12.0, 21.0));
        assert_eq!(t.apply_length(4.5), 1.5);
    }

    #[test]
    fn nested_crops_compose() {
        let t = Transform::crop(3, 4).then(Transform::crop(100, 200));
        assert_eq!(t, Transform::crop(103, 204));
    }

    #[test]
    fn exact_round_trip_on_dyadic_points() {
        // Points with few mantissa bits survive both directions bit for bit.
        let t = Transform::upsample(3).then(Transform::crop(512, 77));
        for i in 0..200 {
            let p = Point::new(i as f64 * 0.125 - 3.0, 17.0 - i as f64 * 0.0625);
            let q = t.apply(t.invert(p));
            assert_eq!(q, p, "frame -> local -> frame at {p:?}");
        }
        let t = Transform::upsample(4).then(Transform::crop(9, 1));
        for i in 0..200 {
            let p = Point::new(i as f64 * 0.375, i as f64 * -0.8125);
            assert_eq!(t.invert(t.apply(p)), p, "local -> frame -> local at {p:?}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]
        #[test]
        fn round_trip_is_exact_to_rounding(x in -1e4f64..1e4, y in -1e4f64..1e4, r in 1u32..8, ox in 0usize..5000, oy in 0usize..5000) {
            let t = Transform::upsample(r).then(Transform::crop(ox, oy));
            let p = Point::new(x, y);
            let q = t.apply(t.invert(p));
            prop_assert!((q.x - p.x).abs() <= 1e-12 * (1.0 + p.x.abs()));
            prop_assert!((q.y - p.y).abs() <= 1e-12 * (1.0 + p.y.abs()));
        }
    }
}
