//! Borrowed and owned grey images of `u8` or `u16` pixels, and rectangles.
//!
//! An [`ImageView`] borrows pixels with an explicit row stride, so a region of
//! interest is a sub-view of the frame without copying ([`ImageView::sub_view`]).
//! [`Image`] owns its pixels. [`FrameView`] / [`Frame`] erase the pixel type for
//! front ends that accept either bit depth (the CLI, the viewer, Python).
//!
//! ```
//! use spot_core::geom::Rect;
//! use spot_core::image::ImageView;
//! let pixels: Vec<u8> = (0..12).collect();
//! let view = ImageView::new(&pixels, 4, 3).unwrap();
//! assert_eq!(view.get(1, 2), 9);
//! let roi = view.sub_view(Rect::new(1, 1, 2, 2)).unwrap();
//! assert_eq!(roi.row(0), &[5, 6]);
//! assert_eq!(roi.row(1), &[9, 10]);
//! ```

use crate::error::Error;
use crate::geom::Rect;

/// A pixel type the pipelines accept: `u8` or `u16`.
///
/// Sealed: the algorithms rely on pixels being unsigned integers of at most 16
/// bits (integer accumulators are sized for that).
pub trait Pixel:
    Copy + Default + PartialOrd + Ord + Send + Sync + std::fmt::Debug + 'static + sealed::Sealed
{
    /// Largest representable value (255 or 65535).
    const MAX_VALUE: u32;
    /// Number of bits of the storage type.
    const BITS: u32;
    /// The value widened to `u32`.
    fn to_u32(self) -> u32;
    /// The value as `f64`.
    #[inline]
    fn to_f64(self) -> f64 {
        self.to_u32() as f64
    }
    /// Converts from `u32`, saturating at [`Pixel::MAX_VALUE`].
    fn from_u32_saturating(v: u32) -> Self;
    /// Converts from `f64`, rounding to nearest and clamping to the valid range
    /// (NaN becomes 0).
    #[inline]
    fn from_f64_clamped(v: f64) -> Self {
        if v.is_nan() || v <= 0.0 {
            Self::from_u32_saturating(0)
        } else {
            Self::from_u32_saturating((v + 0.5).min(Self::MAX_VALUE as f64) as u32)
        }
    }
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for u16 {}
}

impl Pixel for u8 {
    const MAX_VALUE: u32 = u8::MAX as u32;
    const BITS: u32 = 8;
    #[inline]
    fn to_u32(self) -> u32 {
        self as u32
    }
    #[inline]
    fn from_u32_saturating(v: u32) -> Self {
        v.min(u8::MAX as u32) as u8
    }
}

impl Pixel for u16 {
    const MAX_VALUE: u32 = u16::MAX as u32;
    const BITS: u32 = 16;
    #[inline]
    fn to_u32(self) -> u32 {
        self as u32
    }
    #[inline]
    fn from_u32_saturating(v: u32) -> Self {
        v.min(u16::MAX as u32) as u16
    }
}

/// A borrowed grey image: `height` rows of `width` pixels, rows `stride` pixels apart.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a, P> {
    data: &'a [P],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a, P: Pixel> ImageView<'a, P> {
    /// A view of a tightly packed row-major buffer (`stride == width`).
    pub fn new(data: &'a [P], width: usize, height: usize) -> Result<Self, Error> {
        Self::with_stride(data, width, height, width)
    }

    /// A view with an explicit row stride (in pixels, `stride >= width`).
    ///
    /// The buffer must hold at least `(height - 1) · stride + width` pixels.
    pub fn with_stride(
        data: &'a [P],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, Error> {
        if width == 0 || height == 0 {
            return Err(Error::EmptyImage { width, height });
        }
        let needed = (height - 1)
            .checked_mul(stride)
            .and_then(|n| n.checked_add(width));
        match needed {
            Some(n) if stride >= width && data.len() >= n => Ok(ImageView {
                data,
                width,
                height,
                stride,
            }),
            _ => Err(Error::BufferSize {
                width,
                height,
                stride,
                len: data.len(),
            }),
        }
    }

    /// Width in pixels.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// Distance between the starts of consecutive rows, in pixels.
    #[inline]
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The rectangle covering the whole view.
    #[inline]
    pub fn rect(&self) -> Rect {
        Rect::full(self.width, self.height)
    }

    /// Row `y` as a slice of `width` pixels.
    ///
    /// # Panics
    /// If `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> &'a [P] {
        assert!(
            y < self.height,
            "row {y} out of range (height {})",
            self.height
        );
        let start = y * self.stride;
        &self.data[start..start + self.width]
    }

    /// The pixel at column `x`, row `y`.
    ///
    /// # Panics
    /// If the position is outside the view.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> P {
        assert!(
            x < self.width,
            "column {x} out of range (width {})",
            self.width
        );
        self.row(y)[x]
    }

    /// The pixel at `(x, y)`, or `None` outside the view (signed coordinates).
    #[inline]
    pub fn get_checked(&self, x: i64, y: i64) -> Option<P> {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            None
        } else {
            Some(self.data[y as usize * self.stride + x as usize])
        }
    }

    /// Iterator over the rows, top to bottom.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &'a [P]> + '_ {
        (0..self.height).map(move |y| self.row(y))
    }

    /// A view of the pixels inside `rect`, sharing the buffer (no copy).
    ///
    /// Pixel `(0, 0)` of the sub-view is pixel `(rect.x, rect.y)` of `self`;
    /// use [`crate::geom::Transform::crop`] to carry coordinates back.
    pub fn sub_view(&self, rect: Rect) -> Result<ImageView<'a, P>, Error> {
        if rect.is_empty() || !rect.fits_in(self.width, self.height) {
            return Err(Error::RectOutOfBounds {
                rect,
                width: self.width,
                height: self.height,
            });
        }
        let start = rect.y * self.stride + rect.x;
        Ok(ImageView {
            data: &self.data[start..],
            width: rect.width,
            height: rect.height,
            stride: self.stride,
        })
    }

    /// Copies the view into a tightly packed owned image.
    pub fn to_image(&self) -> Image<P> {
        let mut data = Vec::with_capacity(self.width * self.height);
        for row in self.rows() {
            data.extend_from_slice(row);
        }
        Image {
            data,
            width: self.width,
            height: self.height,
        }
    }

    /// The largest pixel value in the view.
    pub fn max_value(&self) -> P {
        self.rows()
            .map(|r| r.iter().copied().max().unwrap_or_default())
            .max()
            .unwrap_or_default()
    }

    /// Whether the rows are contiguous (`stride == width`), so
    /// [`ImageView::as_contiguous`] returns the whole buffer.
    pub fn is_contiguous(&self) -> bool {
        self.stride == self.width || self.height == 1
    }

    /// The pixels as one slice when the view is contiguous.
    pub fn as_contiguous(&self) -> Option<&'a [P]> {
        self.is_contiguous()
            .then(|| &self.data[..(self.height - 1) * self.stride + self.width])
    }
}

/// An owned, tightly packed grey image.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Image<P> {
    data: Vec<P>,
    width: usize,
    height: usize,
}

impl<P: Pixel> Image<P> {
    /// An image filled with `value`.
    pub fn filled(width: usize, height: usize, value: P) -> Self {
        Image {
            data: vec![value; width * height],
            width,
            height,
        }
    }

    /// An image from a row-major buffer of exactly `width · height` pixels.
    pub fn from_vec(width: usize, height: usize, data: Vec<P>) -> Result<Self, Error> {
        if width == 0 || height == 0 {
            return Err(Error::EmptyImage { width, height });
        }
        if width.checked_mul(height) != Some(data.len()) {
            return Err(Error::BufferSize {
                width,
                height,
                stride: width,
                len: data.len(),
            });
        }
        Ok(Image {
            data,
            width,
            height,
        })
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> P) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Image {
            data,
            width,
            height,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// A borrowed view of the whole image.
    ///
    /// # Panics
    /// On an empty image (only [`Image::default`] can be empty).
    pub fn view(&self) -> ImageView<'_, P> {
        ImageView::new(&self.data, self.width, self.height).expect("non-empty image")
    }

    /// The pixels, row-major.
    pub fn as_slice(&self) -> &[P] {
        &self.data
    }

    /// The pixels, row-major, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [P] {
        &mut self.data
    }

    /// Consumes the image, returning its buffer.
    pub fn into_vec(self) -> Vec<P> {
        self.data
    }

    /// The pixel at `(x, y)`.
    pub fn get(&self, x: usize, y: usize) -> P {
        self.data[y * self.width + x]
    }

    /// Sets the pixel at `(x, y)`.
    pub fn set(&mut self, x: usize, y: usize, value: P) {
        self.data[y * self.width + x] = value;
    }

    /// Row `y`, mutable.
    pub fn row_mut(&mut self, y: usize) -> &mut [P] {
        let w = self.width;
        &mut self.data[y * w..(y + 1) * w]
    }
}

/// A borrowed frame of either pixel type: what front ends hand to a [`crate::locator::Locator`].
#[derive(Clone, Copy, Debug)]
pub enum FrameView<'a> {
    /// 8-bit pixels.
    U8(ImageView<'a, u8>),
    /// 16-bit pixels (12- and 14-bit cameras deliver these too).
    U16(ImageView<'a, u16>),
}

impl<'a> From<ImageView<'a, u8>> for FrameView<'a> {
    fn from(v: ImageView<'a, u8>) -> Self {
        FrameView::U8(v)
    }
}

impl<'a> From<ImageView<'a, u16>> for FrameView<'a> {
    fn from(v: ImageView<'a, u16>) -> Self {
        FrameView::U16(v)
    }
}

impl FrameView<'_> {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        match self {
            FrameView::U8(v) => v.width(),
            FrameView::U16(v) => v.width(),
        }
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        match self {
            FrameView::U8(v) => v.height(),
            FrameView::U16(v) => v.height(),
        }
    }

    /// Bits of the storage type (8 or 16).
    pub fn storage_bits(&self) -> u32 {
        match self {
            FrameView::U8(_) => 8,
            FrameView::U16(_) => 16,
        }
    }

    /// Largest value of the storage type (255 or 65535): the default saturation level.
    pub fn storage_max(&self) -> u32 {
        match self {
            FrameView::U8(_) => u8::MAX_VALUE,
            FrameView::U16(_) => u16::MAX_VALUE,
        }
    }

    /// The grey value at `(x, y)` widened to `u32`, `None` outside.
    pub fn get_checked(&self, x: i64, y: i64) -> Option<u32> {
        match self {
            FrameView::U8(v) => v.get_checked(x, y).map(u32::from),
            FrameView::U16(v) => v.get_checked(x, y).map(u32::from),
        }
    }

    /// A sub-view of either pixel type.
    pub fn sub_view(&self, rect: Rect) -> Result<Self, Error> {
        Ok(match self {
            FrameView::U8(v) => FrameView::U8(v.sub_view(rect)?),
            FrameView::U16(v) => FrameView::U16(v.sub_view(rect)?),
        })
    }

    /// Copies into an owned [`Frame`].
    pub fn to_frame(&self) -> Frame {
        match self {
            FrameView::U8(v) => Frame::U8(v.to_image()),
            FrameView::U16(v) => Frame::U16(v.to_image()),
        }
    }
}

/// An owned frame of either pixel type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Frame {
    /// 8-bit pixels.
    U8(Image<u8>),
    /// 16-bit pixels.
    U16(Image<u16>),
}

impl Frame {
    /// A borrowed view.
    pub fn view(&self) -> FrameView<'_> {
        match self {
            Frame::U8(i) => FrameView::U8(i.view()),
            Frame::U16(i) => FrameView::U16(i.view()),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        match self {
            Frame::U8(i) => i.width(),
            Frame::U16(i) => i.width(),
        }
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        match self {
            Frame::U8(i) => i.height(),
            Frame::U16(i) => i.height(),
        }
    }
}

impl From<Image<u8>> for Frame {
    fn from(i: Image<u8>) -> Self {
        Frame::U8(i)
    }
}

impl From<Image<u16>> for Frame {
    fn from(i: Image<u16>) -> Self {
        Frame::U16(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stride_and_sub_view_share_pixels() {
        // 3 rows of 4 pixels, stride 5 (one padding pixel per row).
        let buf: Vec<u16> = (0..15).collect();
        let v = ImageView::with_stride(&buf, 4, 3, 5).unwrap();
        assert_eq!(v.row(1), &[5, 6, 7, 8]);
        let s = v.sub_view(Rect::new(2, 1, 2, 2)).unwrap();
        assert_eq!(s.get(0, 0), 7);
        assert_eq!(s.get(1, 1), 13);
        assert_eq!(s.stride(), 5);
        assert_eq!(s.to_image().as_slice(), &[7, 8, 12, 13]);
    }

    #[test]
    fn bad_buffers_are_errors_not_panics() {
        let buf = [0u8; 10];
        assert!(matches!(
            ImageView::new(&buf, 0, 3),
            Err(Error::EmptyImage { .. })
        ));
        assert!(matches!(
            ImageView::new(&buf, 4, 3),
            Err(Error::BufferSize { .. })
        ));
        assert!(matches!(
            ImageView::with_stride(&buf, 4, 2, 3),
            Err(Error::BufferSize { .. })
        ));
        assert!(ImageView::with_stride(&buf, 4, 2, 6).is_ok());
        assert!(ImageView::with_stride(&buf, 1, usize::MAX, usize::MAX).is_err());
        let v = ImageView::new(&buf, 5, 2).unwrap();
        assert!(matches!(
            v.sub_view(Rect::new(3, 0, 3, 1)),
            Err(Error::RectOutOfBounds { .. })
        ));
        assert!(v.sub_view(Rect::new(0, 0, 0, 1)).is_err());
    }

    #[test]
    fn rect_clamping_and_set_operations() {
        assert_eq!(
            Rect::from_corners_clamped(-3, -2, 4, 9, 10, 5),
            Some(Rect::new(0, 0, 5, 5))
        );
        assert_eq!(Rect::from_corners_clamped(12, 0, 14, 2, 10, 5), None);
        assert_eq!(Rect::around(0, 0, 1, 10, 10), Some(Rect::new(0, 0, 2, 2)));
        let a = Rect::new(0, 0, 4, 4);
        let b = Rect::new(2, 3, 4, 4);
        assert_eq!(a.intersect(&b), Some(Rect::new(2, 3, 2, 1)));
        assert_eq!(a.union(&b), Rect::new(0, 0, 6, 7));
        assert_eq!(a.expand_clamped(3, 5, 5), Rect::new(0, 0, 5, 5));
        assert!(a.contains_point(-0.5, 3.49));
        assert!(!a.contains_point(3.5, 0.0));
    }

    #[test]
    fn pixel_conversions_clamp() {
        assert_eq!(u8::from_f64_clamped(300.0), 255);
        assert_eq!(u8::from_f64_clamped(-3.0), 0);
        assert_eq!(u8::from_f64_clamped(f64::NAN), 0);
        assert_eq!(u16::from_f64_clamped(1234.5), 1235);
        assert_eq!(u16::from_u32_saturating(70000), 65535);
    }
}
