//! numpy arrays → [`FrameView`]s, without copying where the layout allows.
//!
//! A 2-D `uint8`/`uint16` array whose elements along a row are adjacent (inner
//! stride of one element) and whose rows are a positive number of elements
//! apart is exactly an [`ImageView::with_stride`]: C-contiguous arrays, crops
//! (`a[10:50, 20:80]`) and row-strided views (`a[::2, :]`) are used in place.
//! Every other layout — Fortran order, a column step (`a[::2, ::2]`), negative
//! strides, misaligned buffers — is copied once into a packed buffer, in the
//! array's logical order, so the answer is the same either way.
//!
//! The array stays borrowed (a `PyReadonlyArray`) for as long as the view is
//! used, so its buffer cannot be freed or reallocated; the work runs with the
//! GIL released. As with every numpy extension that releases the GIL, another
//! Python thread writing into the same array meanwhile is a data race the
//! caller must avoid.

#![allow(unsafe_code)]

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use spot_core::image::{Frame, FrameView, ImageView, Pixel};

use crate::errors::IntoPyResult;

use crate::errors;

/// The pixels of one input frame: borrowed from numpy, or copied.
#[derive(Debug)]
pub enum Pixels<'py, P: Pixel + numpy::Element> {
    /// Used in place: the array, and the row stride in elements.
    Borrowed(PyReadonlyArray2<'py, P>, usize),
    /// Copied into a packed row-major buffer.
    Copied(Vec<P>),
}

/// One input frame as received from Python.
#[derive(Debug)]
pub struct InputFrame<'py> {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    pixels: Storage<'py>,
}

#[derive(Debug)]
enum Storage<'py> {
    U8(Pixels<'py, u8>),
    U16(Pixels<'py, u16>),
}

impl<'py> InputFrame<'py> {
    /// Reads a Python object that must be a 2-D `uint8` or `uint16` numpy array.
    pub fn extract(obj: &Bound<'py, PyAny>) -> PyResult<InputFrame<'py>> {
        let py = obj.py();
        if let Ok(a) = obj.cast::<PyArray2<u8>>() {
            let (w, h, p) = pixels(a)?;
            return Ok(InputFrame {
                width: w,
                height: h,
                pixels: Storage::U8(p),
            });
        }
        if let Ok(a) = obj.cast::<PyArray2<u16>>() {
            let (w, h, p) = pixels(a)?;
            return Ok(InputFrame {
                width: w,
                height: h,
                pixels: Storage::U16(p),
            });
        }
        Err(describe_bad_input(py, obj))
    }

    /// Whether the pixels are used in place (no copy was made).
    pub fn is_borrowed(&self) -> bool {
        matches!(
            self.pixels,
            Storage::U8(Pixels::Borrowed(..)) | Storage::U16(Pixels::Borrowed(..))
        )
    }

    /// Row stride of the view in pixels.
    pub fn stride(&self) -> usize {
        match &self.pixels {
            Storage::U8(Pixels::Borrowed(_, s)) | Storage::U16(Pixels::Borrowed(_, s)) => *s,
            _ => self.width,
        }
    }

    /// The frame as the core sees it. (Errors only for an empty array.)
    pub fn view(&self) -> Result<FrameView<'_>, spot_core::Error> {
        Ok(match &self.pixels {
            Storage::U8(p) => FrameView::U8(image_view(p, self.width, self.height)?),
            Storage::U16(p) => FrameView::U16(image_view(p, self.width, self.height)?),
        })
    }
}

fn image_view<'a, P: Pixel + numpy::Element>(
    p: &'a Pixels<'_, P>,
    width: usize,
    height: usize,
) -> Result<ImageView<'a, P>, spot_core::Error> {
    match p {
        Pixels::Borrowed(a, stride) => {
            ImageView::with_stride(span(a, width, height, *stride), width, height, *stride)
        }
        Pixels::Copied(v) => ImageView::new(v, width, height),
    }
}

/// The memory from the first pixel to the last one of a borrowed array with
/// unit inner stride and row stride `stride` (elements).
fn span<'a, P: numpy::Element>(
    a: &'a PyReadonlyArray2<'_, P>,
    width: usize,
    height: usize,
    stride: usize,
) -> &'a [P] {
    if width == 0 || height == 0 {
        return &[];
    }
    let len = (height - 1) * stride + width;
    let ptr = a.as_array().as_ptr();
    // SAFETY: `pixels` admitted this array only with a unit inner stride, a row
    // stride of `stride >= width` elements (positive), and an aligned data
    // pointer, so the `len` elements from `ptr` lie within the one buffer numpy
    // allocated for the array's base (numpy never lays out a view's elements
    // outside its base's buffer). The elements between rows are not read: the
    // ImageView built over this slice only hands out `width`-long row slices.
    // The buffer is kept alive and unmoved by the `PyReadonlyArray` borrow for
    // the lifetime `'a` of the returned slice.
    unsafe { std::slice::from_raw_parts(ptr, len) }
}

fn pixels<'py, P: Pixel + numpy::Element>(
    a: &Bound<'py, PyArray2<P>>,
) -> PyResult<(usize, usize, Pixels<'py, P>)> {
    let shape = a.shape();
    let (h, w) = (shape[0], shape[1]);
    let ro = a
        .try_readonly()
        .map_err(|e| errors::shape_error(a.py(), format!("cannot read the array: {e}")))?;
    if w == 0 || h == 0 {
        return Ok((w, h, Pixels::Copied(Vec::new())));
    }
    let elem = std::mem::size_of::<P>() as isize;
    let strides = a.strides();
    let (row, col) = (strides[0], strides[1]);
    let aligned = (a.data() as usize).is_multiple_of(std::mem::align_of::<P>());
    let row_elems = if row % elem == 0 { row / elem } else { -1 };
    // A single row has no meaningful row stride: any value works, use the width.
    let stride = if h == 1 { w as isize } else { row_elems };
    if aligned && (col == elem || w == 1) && stride >= w as isize {
        return Ok((w, h, Pixels::Borrowed(ro, stride as usize)));
    }
    let copy: Vec<P> = ro.as_array().iter().copied().collect();
    Ok((w, h, Pixels::Copied(copy)))
}

/// The error for an object that is not a 2-D `uint8`/`uint16` array.
fn describe_bad_input(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyErr {
    let ndim = obj.getattr("ndim").and_then(|n| n.extract::<usize>());
    let dtype = obj
        .getattr("dtype")
        .map(|d| d.str().map(|s| s.to_string()).unwrap_or_default());
    match (ndim, dtype) {
        (Ok(n), Ok(d)) if n != 2 => errors::shape_error(
            py,
            format!(
                "expected a 2-D image (height, width), got an array with {n} dimension(s) of dtype {d}"
            ),
        ),
        (Ok(_), Ok(d)) => errors::dtype_error(
            py,
            format!(
                "unsupported pixel dtype {d}: spot takes uint8 or uint16 images (convert with a.astype(numpy.uint16))"
            ),
        ),
        _ => errors::dtype_error(
            py,
            format!(
                "expected a numpy array of dtype uint8 or uint16, got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_else(|_| "an unknown object".into())
            ),
        ),
    }
}

/// Layout facts of an array as spot would use it: `(borrowed, stride)`.
#[pyfunction]
fn _view_info(py: Python<'_>, image: &Bound<'_, PyAny>) -> PyResult<(bool, usize)> {
    errors::guard(py, || {
        let f = InputFrame::extract(image)?;
        Ok((f.is_borrowed(), f.stride()))
    })
}

/// A frame as a new numpy array (a copy of its pixels).
pub fn frame_to_array<'py>(py: Python<'py>, f: &Frame) -> PyResult<Bound<'py, PyAny>> {
    Ok(match f {
        Frame::U8(img) => PyArray1::from_slice(py, img.as_slice())
            .reshape([img.height(), img.width()])?
            .into_any(),
        Frame::U16(img) => PyArray1::from_slice(py, img.as_slice())
            .reshape([img.height(), img.width()])?
            .into_any(),
    })
}

/// Reads an image file (PNG, TIFF, BMP, PGM; 8 or 16 bit; colour by `colour`
/// policy) into a 2-D array.
#[pyfunction]
#[pyo3(signature = (path, colour="mean"))]
fn load_image<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    colour: &str,
) -> PyResult<Bound<'py, PyAny>> {
    errors::guard(py, || {
        let policy: spot_core::io::ColourPolicy = colour.parse().py_err(py)?;
        let f = py
            .detach(|| spot_core::io::load_frame_with(&path, policy))
            .py_err(py)?;
        frame_to_array(py, &f)
    })
}

/// Writes a 2-D array to an image file; the format follows the extension.
#[pyfunction]
fn save_image(py: Python<'_>, image: &Bound<'_, PyAny>, path: std::path::PathBuf) -> PyResult<()> {
    errors::guard(py, || {
        let input = InputFrame::extract(image)?;
        let frame = input.view().py_err(py)?.to_frame();
        py.detach(|| spot_core::io::save_frame(&frame, &path))
            .py_err(py)
    })
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_view_info, m)?)?;
    m.add_function(wrap_pyfunction!(load_image, m)?)?;
    m.add_function(wrap_pyfunction!(save_image, m)?)?;
    Ok(())
}
