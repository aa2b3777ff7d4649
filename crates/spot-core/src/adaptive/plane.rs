//! The scratch plane every stage of the adaptive path reads and writes.

/// A row-major plane of scratch values (`f32` grey levels, `u8` masks, `u32`
/// labels) that the stages read and write.
///
/// Resizing keeps the allocation, so a pipeline that reuses its planes across
/// frames allocates nothing once the largest size has been seen.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plane<T> {
    /// The values, `width · height` of them, row-major.
    pub data: Vec<T>,
    /// Width in samples.
    pub width: usize,
    /// Height in samples.
    pub height: usize,
}

impl<T: Copy + Default> Plane<T> {
    /// An empty plane.
    pub fn new() -> Self {
        Plane {
            data: Vec::new(),
            width: 0,
            height: 0,
        }
    }

    /// A `width × height` plane filled with `T::default()`.
    pub fn with_size(width: usize, height: usize) -> Self {
        let mut p = Plane::new();
        p.reset(width, height);
        p
    }

    /// Resizes to `width × height` and fills with `T::default()` (keeps capacity).
    pub fn reset(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.clear();
        self.data.resize(width * height, T::default());
    }

    /// Row `y`.
    #[inline]
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Row `y`, mutable.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> &mut [T] {
        let w = self.width;
        &mut self.data[y * w..(y + 1) * w]
    }

    /// The value at `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> T {
        self.data[y * self.width + x]
    }

    /// Sets the value at `(x, y)`.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: T) {
        let w = self.width;
        self.data[y * w + x] = v;
    }

    /// Whether the plane holds no sample.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }
}

impl Plane<f32> {
    /// Copies an image view into the plane as `f32` grey levels.
    pub fn load<P: crate::image::Pixel>(&mut self, view: &crate::image::ImageView<'_, P>) {
        self.width = view.width();
        self.height = view.height();
        self.data.clear();
        self.data.reserve(self.width * self.height);
        for row in view.rows() {
            self.data.extend(row.iter().map(|p| p.to_u32() as f32));
        }
    }

    /// Copies the rectangle `rect` (in this plane's coordinates) of `src` into `self`.
    ///
    /// # Panics
    /// If `rect` does not fit inside `src`.
    pub fn load_rect(&mut self, src: &Plane<f32>, rect: crate::geom::Rect) {
        assert!(
            rect.fits_in(src.width, src.height),
            "rect {rect} outside plane"
        );
        self.width = rect.width;
        self.height = rect.height;
        self.data.clear();
        for y in rect.y..rect.bottom() {
            self.data
                .extend_from_slice(&src.row(y)[rect.x..rect.right()]);
        }
    }
}
