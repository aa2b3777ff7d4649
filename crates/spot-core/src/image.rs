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
    /// The signal depth declared for these pixels (by the file, the user or a
    /// front end that resolved it on the whole frame); `None` = infer from the data.
    depth: Option<SignalDepth>,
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
                depth: None,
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
            depth: self.depth,
        })
    }

    /// The view with its signal depth declared (a sub-view keeps it). A depth
    /// for another storage type than `P` is ignored.
    pub fn with_depth(mut self, depth: SignalDepth) -> Self {
        self.depth = (depth.storage_bits == P::BITS).then_some(depth);
        self
    }

    /// The declared signal depth, if any (see [`ImageView::with_depth`]).
    pub fn declared_depth(&self) -> Option<SignalDepth> {
        self.depth
    }

    /// The signal depth of these pixels: the declared one, else inferred from
    /// the data ([`SignalDepth::infer`], one pass over the pixels).
    pub fn signal_depth(&self) -> SignalDepth {
        self.depth.unwrap_or_else(|| SignalDepth::infer(self))
    }

    /// The signal depth with a method's `saturation` parameter applied: the
    /// one saturation rule of every method ([`SignalDepth::with_user_saturation`]).
    /// `user = None` keeps the declared or inferred level.
    pub fn depth_with(&self, user: Option<u32>) -> SignalDepth {
        let d = self.signal_depth();
        match user {
            Some(s) => d.with_user_saturation(s),
            None => d,
        }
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
            depth: self.depth,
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
    /// The signal depth its file declared (see [`ImageView::with_depth`]).
    depth: Option<SignalDepth>,
}

impl<P: Pixel> Image<P> {
    /// An image filled with `value`.
    pub fn filled(width: usize, height: usize, value: P) -> Self {
        Image {
            data: vec![value; width * height],
            width,
            height,
            depth: None,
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
            depth: None,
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
            depth: None,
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

    /// The image with a declared signal depth, which its views carry (a depth
    /// for another storage type than `P` is ignored).
    pub fn with_depth(mut self, depth: SignalDepth) -> Self {
        self.depth = (depth.storage_bits == P::BITS).then_some(depth);
        self
    }

    /// The declared signal depth, if any.
    pub fn declared_depth(&self) -> Option<SignalDepth> {
        self.depth
    }

    /// A borrowed view of the whole image.
    ///
    /// # Panics
    /// On an empty image (only [`Image::default`] can be empty).
    pub fn view(&self) -> ImageView<'_, P> {
        let v = ImageView::new(&self.data, self.width, self.height).expect("non-empty image");
        match self.depth {
            Some(d) => v.with_depth(d),
            None => v,
        }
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

    /// Largest value of the storage type (255 or 65535). The saturation level
    /// of a frame is [`FrameView::signal_depth`]'s, not this.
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

    /// The frame with its signal depth declared (kept by sub-views).
    pub fn with_depth(self, depth: SignalDepth) -> Self {
        match self {
            FrameView::U8(v) => FrameView::U8(v.with_depth(depth)),
            FrameView::U16(v) => FrameView::U16(v.with_depth(depth)),
        }
    }

    /// The declared signal depth, if any.
    pub fn declared_depth(&self) -> Option<SignalDepth> {
        match self {
            FrameView::U8(v) => v.declared_depth(),
            FrameView::U16(v) => v.declared_depth(),
        }
    }

    /// The signal depth: declared, else inferred from the data.
    pub fn signal_depth(&self) -> SignalDepth {
        match self {
            FrameView::U8(v) => v.signal_depth(),
            FrameView::U16(v) => v.signal_depth(),
        }
    }

    /// The signal depth with a method's `saturation` parameter applied
    /// (see [`ImageView::depth_with`]).
    pub fn depth_with(&self, user: Option<u32>) -> SignalDepth {
        match self {
            FrameView::U8(v) => v.depth_with(user),
            FrameView::U16(v) => v.depth_with(user),
        }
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

impl Frame {
    /// The signal depth: the one its file declared, else inferred from the data.
    pub fn signal_depth(&self) -> SignalDepth {
        self.view().signal_depth()
    }

    /// The frame with a declared signal depth.
    pub fn with_depth(self, depth: SignalDepth) -> Self {
        match self {
            Frame::U8(i) => Frame::U8(i.with_depth(depth)),
            Frame::U16(i) => Frame::U16(i.with_depth(depth)),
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

/// Where a frame's [`SignalDepth`] comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[non_exhaustive]
pub enum DepthSource {
    /// The PNG `sBIT` chunk (significant bits).
    Sbit,
    /// The TIFF `BitsPerSample` tag, narrower than the storage type.
    BitsPerSample,
    /// The TIFF `MaxSampleValue` tag (281).
    MaxSampleValue,
    /// The TIFF `SMaxSampleValue` tag (341).
    SMaxSampleValue,
    /// The PGM header's maxval.
    Maxval,
    /// Inferred from the pixel values ([`SignalDepth::infer`]).
    Data,
    /// Nothing narrower was declared or seen: the storage type's full range.
    Storage,
    /// A saturation level the user gave (`--saturation`, a method's `saturation`).
    User,
}

impl DepthSource {
    /// The kebab-case name used in JSON and on stderr (`sbit`, `max-sample-value`, …).
    pub fn name(self) -> &'static str {
        match self {
            DepthSource::Sbit => "sbit",
            DepthSource::BitsPerSample => "bits-per-sample",
            DepthSource::MaxSampleValue => "max-sample-value",
            DepthSource::SMaxSampleValue => "s-max-sample-value",
            DepthSource::Maxval => "maxval",
            DepthSource::Data => "data",
            DepthSource::Storage => "storage",
            DepthSource::User => "user",
        }
    }

    /// Whether the file declared it (a header field or chunk).
    pub fn is_file(self) -> bool {
        matches!(
            self,
            DepthSource::Sbit
                | DepthSource::BitsPerSample
                | DepthSource::MaxSampleValue
                | DepthSource::SMaxSampleValue
                | DepthSource::Maxval
        )
    }
}

/// How many bits of a frame's storage words carry signal, where they sit, and
/// the grey value at which a pixel counts as saturated.
///
/// A 12-bit camera writes its samples into 16-bit words either as they are
/// (`0..=4095`, `shift = 0`) or shifted left by 4 (`0..=65520`, every value a
/// multiple of 16). Every method takes its default saturation level from here,
/// and the streaming path its input width ([`SignalDepth::input_bits`]).
///
/// The level only sets the `SATURATED` flag and censors pixels in the fits; no
/// pixel value is ever changed because of it, except by the streaming path's
/// input clamp at `2^input_bits − 1`, which the data-only rule keeps above the
/// frame's maximum (see [`SignalDepth::infer`]).
///
/// ```
/// use spot_core::image::{DepthSource, Image, SignalDepth};
/// // 12-bit data in 16-bit words, not shifted: maximum ≤ 4095.
/// let img = Image::<u16>::from_fn(32, 32, |x, y| (100 + 37 * x + 11 * y) as u16 % 4096);
/// let d = SignalDepth::infer(&img.view());
/// assert_eq!((d.bits, d.shift, d.saturation, d.source), (12, 0, 4095, DepthSource::Data));
/// // The same samples shifted left by 4.
/// let shifted = Image::<u16>::from_fn(32, 32, |x, y| img.get(x, y) << 4);
/// let d = SignalDepth::infer(&shifted.view());
/// assert_eq!((d.bits, d.shift, d.saturation), (12, 4, 65520));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SignalDepth {
    /// Significant bits of a sample (1..=16).
    #[cfg_attr(feature = "serde", serde(rename = "bit_depth"))]
    pub bits: u32,
    /// Left shift of the samples inside the storage word (`bits + shift <=
    /// storage_bits`).
    #[cfg_attr(feature = "serde", serde(rename = "bit_shift"))]
    pub shift: u32,
    /// Grey value (storage units) at or above which a pixel is saturated.
    pub saturation: u32,
    /// Bits of the storage type (8 or 16).
    pub storage_bits: u32,
    /// Where it comes from.
    #[cfg_attr(feature = "serde", serde(rename = "depth_source"))]
    pub source: DepthSource,
}

/// Narrower depths the data-only rule considers inside 16-bit words.
const CANDIDATE_BITS: [u32; 4] = [8, 10, 12, 14];

/// Bits needed to write `v` (0 for 0).
fn bit_length(v: u32) -> u32 {
    32 - v.leading_zeros()
}

impl SignalDepth {
    /// The storage type's full range (`bits = storage_bits`, saturation 255 / 65535).
    pub fn storage(storage_bits: u32) -> SignalDepth {
        let storage_bits = storage_bits.clamp(1, 16);
        SignalDepth {
            bits: storage_bits,
            shift: 0,
            saturation: (1u32 << storage_bits) - 1,
            storage_bits,
            source: DepthSource::Storage,
        }
    }

    /// `bits` significant bits shifted left by `shift` in `storage_bits`-bit
    /// words, saturating at the largest such value. `None` when the widths do
    /// not fit (`bits` 1..=16, `bits + shift <= storage_bits`).
    pub fn new(bits: u32, shift: u32, storage_bits: u32, source: DepthSource) -> Option<Self> {
        if !(1..=16).contains(&bits) || !matches!(storage_bits, 8 | 16) {
            return None;
        }
        if bits + shift > storage_bits {
            return None;
        }
        Some(SignalDepth {
            bits,
            shift,
            saturation: ((1u32 << bits) - 1) << shift,
            storage_bits,
            source,
        })
    }

    /// A depth from a declared largest sample value (TIFF `MaxSampleValue`, PGM
    /// maxval): `bits = ⌈log2(max + 1)⌉`, saturation `max`. `None` for 0 or a
    /// value above the storage maximum.
    pub fn from_max_value(max: u32, storage_bits: u32, source: DepthSource) -> Option<Self> {
        let mut d = SignalDepth::new(bit_length(max).max(1), 0, storage_bits, source)?;
        if max == 0 {
            return None;
        }
        d.saturation = max;
        Some(d)
    }

    /// Largest value of the storage type.
    pub fn storage_max(&self) -> u32 {
        (1u32 << self.storage_bits) - 1
    }

    /// Largest value the signal can take: `(2^bits − 1) << shift`.
    pub fn max_value(&self) -> u32 {
        ((1u32 << self.bits) - 1) << self.shift
    }

    /// The input width of a pipeline that keeps the storage value as it is:
    /// `bits + shift` (12 for unshifted 12-bit data, 16 for shifted).
    pub fn input_bits(&self) -> u32 {
        self.bits + self.shift
    }

    /// The data-only rule, for frames whose file declares nothing (and for
    /// library users who pass a plain view):
    ///
    /// * `u8` pixels, or an all-black frame: the storage range.
    /// * **shifted**: every value below the storage maximum (clipped pixels
    ///   excepted) is a multiple of `2^(16 − b)` for `b` in 8, 10, 12, 14 —
    ///   the smallest such `b`: `b` bits shifted left by `16 − b`, saturation
    ///   `(2^b − 1) << (16 − b)` (65520 for 12 bits).
    /// * **narrow**: else the smallest `b` in 8, 10, 12, 14 with maximum
    ///   `<= 2^b − 1`: `b` bits, saturation `2^b − 1`.
    /// * else the storage range (16 bits).
    ///
    /// Why this is safe on a dark true-16-bit frame: the rule never picks a
    /// range the data exceed, so no pixel is clipped and only pixels exactly
    /// at `2^b − 1` (a real 12-bit sensor's clipped core; a coincidence
    /// otherwise) are flagged `SATURATED`. The price is on such a frame only:
    /// the streaming path's contrast floor (a fraction of its full scale) is
    /// taken from the narrower range, i.e. it is more sensitive, as it is on
    /// a real 12-bit frame.
    pub fn infer<P: Pixel>(view: &ImageView<'_, P>) -> SignalDepth {
        if P::BITS != 16 {
            return SignalDepth::storage(P::BITS);
        }
        let full = P::MAX_VALUE;
        let (mut max, mut or) = (0u32, 0u32);
        for row in view.rows() {
            for &p in row {
                let v = p.to_u32();
                max = max.max(v);
                // Clipped pixels may read the storage maximum (all ones) even
                // when the sensor's samples are shifted.
                or |= if v == full { 0 } else { v };
            }
        }
        if max == 0 {
            return SignalDepth::storage(16);
        }
        if or != 0 {
            let zeros = or.trailing_zeros();
            if let Some(&b) = CANDIDATE_BITS.iter().find(|&&b| zeros >= 16 - b) {
                return SignalDepth::new(b, 16 - b, 16, DepthSource::Data).expect("b + shift = 16");
            }
        }
        match CANDIDATE_BITS.iter().find(|&&b| max < (1u32 << b)) {
            Some(&b) => SignalDepth::new(b, 0, 16, DepthSource::Data).expect("b < 16"),
            None => SignalDepth::storage(16),
        }
    }

    /// Whether the pixels of `view` fit this depth: none above
    /// [`SignalDepth::max_value`] and, when shifted, every value a multiple
    /// of `2^shift` (clipped storage-maximum pixels excepted). A file's
    /// declaration that the data contradict is not used ([`crate::io`] falls
    /// back to [`SignalDepth::infer`]).
    pub fn fits<P: Pixel>(&self, view: &ImageView<'_, P>) -> bool {
        let max = self.max_value().max(self.saturation);
        let full = self.storage_max();
        let low = (1u32 << self.shift) - 1;
        view.rows().all(|row| {
            row.iter().all(|p| {
                let v = p.to_u32();
                (v <= max && v & low == 0) || (self.shift > 0 && v == full)
            })
        })
    }

    /// The depth with a user's saturation level `s`: clamped to
    /// `[1, storage maximum]` (a level above the storage maximum could never
    /// be reached, so it would silently disable the `SATURATED` flag; the
    /// front ends warn when they clamp). The significant range follows it:
    /// `bits + shift = ⌈log2(s + 1)⌉` (so `--saturation 4095` makes the
    /// streaming path read 12-bit input), keeping this depth's bits and shift
    /// when they already give that width.
    pub fn with_user_saturation(&self, s: u32) -> SignalDepth {
        let s = s.clamp(1, self.storage_max());
        let width = bit_length(s);
        let (bits, shift) = if self.input_bits() == width {
            (self.bits, self.shift)
        } else {
            (width, 0)
        };
        SignalDepth {
            bits,
            shift,
            saturation: s,
            storage_bits: self.storage_bits,
            source: DepthSource::User,
        }
    }
}

impl std::fmt::Display for SignalDepth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}-bit", self.bits)?;
        if self.bits != self.storage_bits {
            write!(f, " in {}-bit words", self.storage_bits)?;
        }
        if self.shift > 0 {
            write!(f, " shifted left by {}", self.shift)?;
        }
        write!(
            f,
            ", saturation {} (from {})",
            self.saturation,
            self.source.name()
        )
    }
}

/// Checks a saturation parameter: `None` (the frame's own level) or an integer
/// in `[1, 65535]`. The one check every method's `validate` runs (a level above
/// an 8-bit frame's 255 is clamped per frame, see
/// [`SignalDepth::with_user_saturation`]).
pub fn check_saturation(name: &str, saturation: Option<u32>) -> Result<(), Error> {
    match saturation {
        Some(s) if !(1..=u16::MAX as u32).contains(&s) => Err(Error::invalid(
            name,
            s,
            "an integer in [1, 65535] (grey values; 4095 for a 12-bit camera), or unset for the frame's own level",
        )),
        _ => Ok(()),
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

    /// A noisy 64×48 frame of values in `[lo, lo + span)` (xorshift, fixed seed).
    fn noisy(lo: u32, span: u32) -> Image<u16> {
        let mut st = 0x9E37_79B9_7F4A_7C15u64;
        Image::from_fn(64, 48, |_, _| {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            (lo + (st % span as u64) as u32) as u16
        })
    }

    #[test]
    fn data_only_depth_12_bit_and_12_bit_shifted() {
        let d = SignalDepth::infer(&noisy(100, 3996).view());
        assert_eq!((d.bits, d.shift, d.saturation), (12, 0, 4095));
        assert_eq!((d.source, d.input_bits()), (DepthSource::Data, 12));
        let mut img = noisy(100, 3996);
        img.as_mut_slice().iter_mut().for_each(|v| *v <<= 4);
        // A clipped core reads 65535 even though the samples are shifted.
        img.set(3, 4, u16::MAX);
        let d = SignalDepth::infer(&img.view());
        assert_eq!((d.bits, d.shift, d.saturation), (12, 4, 65520));
        assert_eq!(d.input_bits(), 16);
        for (span, bits) in [(200, 8), (1000, 10), (16000, 14)] {
            assert_eq!(
                SignalDepth::infer(&noisy(0, span).view()).bits,
                bits,
                "{span}"
            );
        }
    }

    #[test]
    fn true_16_bit_frames_stay_16_bit() {
        let d = SignalDepth::infer(&noisy(1000, 60000).view());
        assert_eq!(d, SignalDepth::storage(16));
        // One odd value above 4095 is enough: not narrow, not shifted.
        let mut img = noisy(100, 3000);
        img.set(0, 0, 40001);
        assert_eq!(SignalDepth::infer(&img.view()).bits, 16);
        // A black frame or an 8-bit one: the storage range.
        assert_eq!(
            SignalDepth::infer(&Image::<u16>::filled(4, 4, 0).view()),
            SignalDepth::storage(16)
        );
        let d = SignalDepth::infer(&Image::<u8>::filled(4, 4, 9).view());
        assert_eq!(
            (d.bits, d.saturation, d.source),
            (8, 255, DepthSource::Storage)
        );
        // Never a range the data exceed: nothing is clipped.
        for (lo, span) in [(0, 5000), (0, 255), (17, 4078), (3, 16380)] {
            let img = noisy(lo, span);
            let d = SignalDepth::infer(&img.view());
            assert!(d.fits(&img.view()) && d.max_value() >= img.view().max_value() as u32);
        }
    }

    #[test]
    fn declared_depth_rides_on_views_and_sub_views() {
        let img = noisy(100, 3000);
        let d = SignalDepth::new(14, 0, 16, DepthSource::Sbit).unwrap();
        let v = img.view().with_depth(d);
        assert_eq!(v.signal_depth(), d);
        assert_eq!(v.sub_view(Rect::new(2, 2, 5, 5)).unwrap().signal_depth(), d);
        // A depth for the other storage type is ignored.
        let v8 = Image::<u8>::filled(3, 3, 1);
        assert_eq!(v8.view().with_depth(d).declared_depth(), None);
        let f = Frame::U16(img.clone()).with_depth(d);
        assert_eq!(f.signal_depth(), d);
        assert_eq!(f.view().to_frame().signal_depth(), d);
    }

    #[test]
    fn user_saturation_overrides_clamps_and_sets_the_width() {
        let storage = SignalDepth::storage(16);
        let u = storage.with_user_saturation(4095);
        assert_eq!(
            (u.bits, u.shift, u.saturation, u.source),
            (12, 0, 4095, DepthSource::User)
        );
        let shifted = SignalDepth::new(12, 4, 16, DepthSource::Data).unwrap();
        let u = shifted.with_user_saturation(65000);
        assert_eq!(
            (u.bits, u.shift, u.input_bits(), u.saturation),
            (12, 4, 16, 65000)
        );
        // Above an 8-bit frame's maximum: clamped, so 255 still flags SATURATED.
        let u = SignalDepth::storage(8).with_user_saturation(4095);
        assert_eq!((u.bits, u.saturation), (8, 255));
        assert!(check_saturation("saturation", Some(0)).is_err());
        assert!(check_saturation("saturation", Some(70000)).is_err());
        assert!(check_saturation("saturation", Some(65535)).is_ok());
        assert!(check_saturation("saturation", None).is_ok());
        assert_eq!(
            SignalDepth::from_max_value(4095, 16, DepthSource::Maxval)
                .map(|d| (d.bits, d.saturation)),
            Some((12, 4095))
        );
        assert_eq!(
            SignalDepth::from_max_value(300, 8, DepthSource::Maxval),
            None
        );
        assert_eq!(
            shifted.to_string(),
            "12-bit in 16-bit words shifted left by 4, saturation 65520 (from data)"
        );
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
