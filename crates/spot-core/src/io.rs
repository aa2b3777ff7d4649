//! Reading and writing frames (PNG, TIFF, BMP, PGM; 8 and 16 bit) through the
//! `image` crate (PNG, BMP), the `tiff` crate (TIFF) and a reader of our own
//! (binary and ASCII PGM, whose samples are kept as written).
//!
//! Grey images load as they are; an alpha channel is ignored. Colour images
//! whose channels are identical in every pixel (common for "grey" PNGs and BMPs
//! saved by camera tools) load as their first channel, exactly. Colour images
//! with distinct channels are reduced to grey by a [`ColourPolicy`] — by default
//! the mean of the three channels, a linear combination, so centroids and
//! relative photometry are preserved — or refused with
//! [`ColourPolicy::Refuse`]. Floating-point and signed images (including float
//! TIFFs) are refused with [`Error::UnsupportedFormat`].
//!
//! **Signal depth.** A frame carries the depth its file declares
//! ([`Frame::signal_depth`], [`crate::image::SignalDepth`]): PNG `sBIT`, TIFF
//! `MaxSampleValue` / `SMaxSampleValue` / `BitsPerSample`, PGM maxval. A
//! declaration the pixels contradict (values above it) is dropped and the depth
//! is inferred from the data instead. Without one, the depth is inferred from
//! the data when a method runs.
//!
//! **Multi-page TIFF.** [`load_frame`] refuses a TIFF of more than one page
//! (it would be page 0 only); [`tiff_pages`] counts the pages and a path
//! `stack.tif#3` (page 3, from 0) addresses one, which is how `spot detect`
//! makes every page a frame.

use std::path::Path;

use ::image as img;

use crate::error::Error;
use crate::image::{DepthSource, Frame, Image, SignalDepth};

/// How colour images with distinct channels become grey.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[non_exhaustive]
pub enum ColourPolicy {
    /// The mean of R, G and B (rounded to nearest).
    #[default]
    Mean,
    /// Rec. 601 luma, 0.299 R + 0.587 G + 0.114 B (rounded to nearest).
    Luma,
    /// One channel: 0 = red, 1 = green, 2 = blue.
    Channel(u8),
    /// Refuse with [`Error::UnsupportedFormat`].
    Refuse,
}

impl std::str::FromStr for ColourPolicy {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        Ok(match s.trim().to_ascii_lowercase().as_str() {
            "mean" => ColourPolicy::Mean,
            "luma" => ColourPolicy::Luma,
            "red" | "r" => ColourPolicy::Channel(0),
            "green" | "g" => ColourPolicy::Channel(1),
            "blue" | "b" => ColourPolicy::Channel(2),
            "refuse" => ColourPolicy::Refuse,
            _ => {
                return Err(Error::invalid(
                    "colour",
                    s,
                    "one of mean, luma, red, green, blue, refuse",
                ));
            }
        })
    }
}

/// Loads a frame from a file; the format is guessed from the content. Colour
/// input with distinct channels is averaged to grey ([`ColourPolicy::Mean`]).
/// A path `file.tif#k` that is not itself a file reads page `k` of `file.tif`.
pub fn load_frame(path: impl AsRef<Path>) -> Result<Frame, Error> {
    load_frame_with(path, ColourPolicy::default())
}

/// Loads a frame from a file with an explicit [`ColourPolicy`].
pub fn load_frame_with(path: impl AsRef<Path>, colour: ColourPolicy) -> Result<Frame, Error> {
    let path = path.as_ref();
    let (file, page) = split_page(path);
    let bytes = std::fs::read(&file).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let frame = match page {
        None => decode_frame_with(&bytes, colour),
        Some(k) => decode_page(&bytes, k, colour),
    };
    frame.map_err(|e| with_path(e, path))
}

/// `file#k` → (`file`, `Some(k)`) when `file#k` is not an existing file but
/// `file` is; anything else is the path itself.
fn split_page(path: &Path) -> (std::path::PathBuf, Option<usize>) {
    let whole = (path.to_path_buf(), None);
    if path.exists() {
        return whole;
    }
    let text = path.to_string_lossy();
    let Some((file, page)) = text.rsplit_once('#') else {
        return whole;
    };
    match page.parse::<usize>() {
        Ok(k) if !page.starts_with('+') && Path::new(file).is_file() => (file.into(), Some(k)),
        _ => whole,
    }
}

/// The number of pages of a TIFF file (1 for any other format), reading only
/// the file's directory chain.
pub fn tiff_pages(path: impl AsRef<Path>) -> Result<usize, Error> {
    let path = path.as_ref();
    let io_err = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::io::BufReader::new(std::fs::File::open(path).map_err(io_err)?);
    let mut magic = [0u8; 4];
    use std::io::{Read, Seek};
    let n = file.read(&mut magic).map_err(io_err)?;
    if !is_tiff(&magic[..n]) {
        return Ok(1);
    }
    file.rewind().map_err(io_err)?;
    count_pages(file).map_err(|e| with_path(e, path))
}

/// Decodes a frame from the bytes of an image file (used by the web viewer).
pub fn decode_frame(bytes: &[u8]) -> Result<Frame, Error> {
    decode_frame_with(bytes, ColourPolicy::default())
}

/// Decodes a frame from bytes with an explicit [`ColourPolicy`]. A TIFF of
/// several pages is refused (see [`decode_page`]).
pub fn decode_frame_with(bytes: &[u8], colour: ColourPolicy) -> Result<Frame, Error> {
    if is_tiff(bytes) {
        return decode_tiff(bytes, None, colour);
    }
    if let Some(pgm) = decode_pgm(bytes)? {
        return Ok(pgm);
    }
    let dynamic = img::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(decode_error)?
        .decode()
        .map_err(decode_error)?;
    let frame = from_dynamic(dynamic, colour)?;
    let declared = if bytes.starts_with(PNG_MAGIC) {
        png_sbit(bytes).and_then(|bits| {
            let storage = frame.view().storage_bits();
            SignalDepth::new(
                bits.min(storage as u8) as u32,
                0,
                storage,
                DepthSource::Sbit,
            )
        })
    } else {
        None
    };
    Ok(declare(frame, declared))
}

/// Decodes page `page` (from 0) of a TIFF; page 0 of any other format.
pub fn decode_page(bytes: &[u8], page: usize, colour: ColourPolicy) -> Result<Frame, Error> {
    if is_tiff(bytes) {
        return decode_tiff(bytes, Some(page), colour);
    }
    if page == 0 {
        return decode_frame_with(bytes, colour);
    }
    Err(Error::UnsupportedFormat {
        path: None,
        what: format!("page {page} of a single-image file (only TIFF holds pages)"),
    })
}

fn decode_error(e: impl std::fmt::Display) -> Error {
    Error::Decode {
        path: None,
        message: e.to_string(),
    }
}

/// The frame with a file's declared depth, unless the pixels contradict it
/// (then the data decide when a method runs) or it is the storage range. A
/// narrow declaration of shifted samples (sBIT = 12 with values up to 65520)
/// becomes the shifted depth.
fn declare(frame: Frame, declared: Option<SignalDepth>) -> Frame {
    let Some(d) = declared else {
        return frame;
    };
    if d.bits == d.storage_bits && d.saturation == d.storage_max() {
        return frame;
    }
    let view = frame.view();
    let fitting = if fits_view(&view, &d) {
        Some(d)
    } else {
        // Samples scaled to the full word (the PNG convention for sBIT; the
        // low bits are zeros or a copy of the high bits, so the test of a
        // shifted depth is done on the value with them dropped).
        SignalDepth::new(d.bits, d.storage_bits - d.bits, d.storage_bits, d.source)
            .filter(|s| d.source == DepthSource::Sbit && s.shift > 0 && fits_scaled(&view, s))
    };
    match fitting {
        Some(d) => frame.with_depth(d),
        None => frame,
    }
}

/// Whether every sample of `view` is one of `d`'s (shifted) values with its
/// low `shift` bits zero or replicated from the top (PNG's scaling).
fn fits_scaled(view: &crate::image::FrameView<'_>, d: &SignalDepth) -> bool {
    let crate::image::FrameView::U16(v) = view else {
        return false;
    };
    let (shift, bits) = (d.shift, d.bits);
    v.rows().all(|row| {
        row.iter().all(|&p| {
            let hi = u32::from(p) >> shift;
            let lo = u32::from(p) & ((1 << shift) - 1);
            lo == 0 || lo == hi >> bits.saturating_sub(shift)
        })
    })
}

fn fits_view(view: &crate::image::FrameView<'_>, d: &SignalDepth) -> bool {
    match view {
        crate::image::FrameView::U8(v) => d.fits(v),
        crate::image::FrameView::U16(v) => d.fits(v),
    }
}

const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";

/// The first value of a PNG's `sBIT` chunk (the grey channel's significant
/// bits; for colour, the largest of the channels), read from the chunk list
/// before `IDAT`. `None` when absent or malformed.
fn png_sbit(bytes: &[u8]) -> Option<u8> {
    let mut at = PNG_MAGIC.len();
    while let Some(head) = bytes.get(at..at.checked_add(8)?) {
        let len = u32::from_be_bytes(head[..4].try_into().ok()?) as usize;
        let kind = &head[4..8];
        let data = bytes.get(at + 8..(at + 8).checked_add(len)?)?;
        match kind {
            b"sBIT" => {
                return data
                    .iter()
                    .copied()
                    .max()
                    .filter(|&b| (1..=16).contains(&b));
            }
            b"IDAT" | b"IEND" => return None,
            _ => at = at + 8 + len + 4,
        }
    }
    None
}

fn is_tiff(bytes: &[u8]) -> bool {
    bytes.starts_with(b"II*\0") || bytes.starts_with(b"MM\0*")
}

fn with_path(e: Error, path: &Path) -> Error {
    match e {
        Error::Decode {
            path: None,
            message,
        } => Error::Decode {
            path: Some(path.to_path_buf()),
            message,
        },
        Error::UnsupportedFormat { path: None, what } => Error::UnsupportedFormat {
            path: Some(path.to_path_buf()),
            what,
        },
        other => other,
    }
}

/// Counts the pages of a TIFF by walking its directory chain.
fn count_pages<R: std::io::Read + std::io::Seek>(reader: R) -> Result<usize, Error> {
    let mut dec = tiff::decoder::Decoder::new(reader).map_err(decode_error)?;
    let mut pages = 1;
    while dec.more_images() {
        dec.next_image().map_err(decode_error)?;
        pages += 1;
    }
    Ok(pages)
}

/// Decodes one page of a TIFF (`None`: the file must have exactly one).
fn decode_tiff(bytes: &[u8], page: Option<usize>, colour: ColourPolicy) -> Result<Frame, Error> {
    use tiff::decoder::{Decoder, DecodingResult};
    use tiff::tags::Tag;
    let mut dec = Decoder::new(std::io::Cursor::new(bytes)).map_err(decode_error)?;
    match page {
        None if dec.more_images() => {
            let pages = count_pages(std::io::Cursor::new(bytes))?;
            return Err(Error::UnsupportedFormat {
                path: None,
                what: format!(
                    "multi-page TIFF ({pages} pages); read one page as <file>#<page> (from 0), or pass the file to `spot detect`, which makes every page a frame"
                ),
            });
        }
        None | Some(0) => {}
        Some(k) => {
            let pages = count_pages(std::io::Cursor::new(bytes))?;
            if k >= pages {
                return Err(Error::UnsupportedFormat {
                    path: None,
                    what: format!("page {k} of a TIFF of {pages} page(s) (pages count from 0)"),
                });
            }
            dec.seek_to_image(k).map_err(decode_error)?;
        }
    }
    // SampleFormat 1 = unsigned integer; 2 = signed, 3 = IEEE float.
    let formats = dec
        .find_tag_unsigned_vec::<u16>(Tag::SampleFormat)
        .map_err(decode_error)?
        .unwrap_or_default();
    if let Some(&f) = formats.iter().find(|&&f| f != 1) {
        let kind = match f {
            2 => "signed-integer",
            3 => "floating-point",
            _ => "undefined-format",
        };
        return Err(Error::UnsupportedFormat {
            path: None,
            what: format!(
                "TIFF with {kind} samples (SampleFormat {f}); spot takes 8- or 16-bit unsigned integer grey images"
            ),
        });
    }
    let colour_type = dec.colortype().map_err(decode_error)?;
    let (w, h) = dec.dimensions().map_err(decode_error)?;
    let declared = tiff_depth(&mut dec);
    let (w, h) = (w as usize, h as usize);
    let unsupported = |what: String| Error::UnsupportedFormat { path: None, what };
    use tiff::ColorType as C;
    let image = dec.read_image().map_err(decode_error)?;
    let frame = match (colour_type, image) {
        (C::Gray(b), DecodingResult::U8(v)) if b <= 8 => Frame::U8(Image::from_vec(w, h, v)?),
        (C::Gray(b), DecodingResult::U16(v)) if b <= 16 => Frame::U16(Image::from_vec(w, h, v)?),
        (C::GrayA(8), DecodingResult::U8(v)) => Frame::U8(Image::from_vec(w, h, drop_alpha(&v))?),
        (C::GrayA(16), DecodingResult::U16(v)) => {
            Frame::U16(Image::from_vec(w, h, drop_alpha(&v))?)
        }
        (C::RGB(8), DecodingResult::U8(v)) => {
            Frame::U8(Image::from_vec(w, h, to_grey(&v, 3, colour, "8-bit RGB")?)?)
        }
        (C::RGBA(8), DecodingResult::U8(v)) => Frame::U8(Image::from_vec(
            w,
            h,
            to_grey(&v, 4, colour, "8-bit RGBA")?,
        )?),
        (C::RGB(16), DecodingResult::U16(v)) => Frame::U16(Image::from_vec(
            w,
            h,
            to_grey(&v, 3, colour, "16-bit RGB")?,
        )?),
        (C::RGBA(16), DecodingResult::U16(v)) => Frame::U16(Image::from_vec(
            w,
            h,
            to_grey(&v, 4, colour, "16-bit RGBA")?,
        )?),
        (other, _) => {
            return Err(unsupported(format!(
                "TIFF of {other:?} pixels; spot takes 8- or 16-bit integer grey images"
            )));
        }
    };
    let storage = frame.view().storage_bits();
    Ok(declare(frame, declared.and_then(|d| d(storage))))
}

/// The depth a TIFF page declares, as a function of the storage bits:
/// `MaxSampleValue`, else `SMaxSampleValue`, else a `BitsPerSample` narrower
/// than the storage word.
#[allow(clippy::type_complexity)]
fn tiff_depth<R: std::io::Read + std::io::Seek>(
    dec: &mut tiff::decoder::Decoder<R>,
) -> Option<Box<dyn Fn(u32) -> Option<SignalDepth>>> {
    use tiff::tags::Tag;
    let first = |dec: &mut tiff::decoder::Decoder<R>, tag| -> Option<u64> {
        let v = dec.find_tag(tag).ok()??;
        v.into_u64_vec().ok()?.into_iter().max()
    };
    if let Some(m) = first(dec, Tag::MaxSampleValue) {
        return Some(Box::new(move |storage| {
            SignalDepth::from_max_value(
                u32::try_from(m).ok()?,
                storage,
                DepthSource::MaxSampleValue,
            )
        }));
    }
    if let Some(m) = first(dec, Tag::SMaxSampleValue) {
        return Some(Box::new(move |storage| {
            SignalDepth::from_max_value(
                u32::try_from(m).ok()?,
                storage,
                DepthSource::SMaxSampleValue,
            )
        }));
    }
    let bits = first(dec, Tag::BitsPerSample)?;
    Some(Box::new(move |storage| {
        SignalDepth::new(
            u32::try_from(bits).ok()?,
            0,
            storage,
            DepthSource::BitsPerSample,
        )
    }))
}

/// A grey PGM (`P5` binary or `P2` ASCII) with its samples as written and its
/// maxval as the declared depth; `Ok(None)` for anything else (left to the
/// `image` crate, which rescales samples to the full word).
fn decode_pgm(bytes: &[u8]) -> Result<Option<Frame>, Error> {
    let binary = match bytes.get(..2) {
        Some(b"P5") => true,
        Some(b"P2") => false,
        _ => return Ok(None),
    };
    let bad = |what: &str| Error::Decode {
        path: None,
        message: format!("PGM: {what}"),
    };
    let mut at = 2;
    let mut field = |name: &str| -> Result<u32, Error> {
        loop {
            match bytes.get(at) {
                Some(b'#') => {
                    while bytes.get(at).is_some_and(|&c| c != b'\n' && c != b'\r') {
                        at += 1;
                    }
                }
                Some(c) if c.is_ascii_whitespace() => at += 1,
                _ => break,
            }
        }
        let start = at;
        while bytes.get(at).is_some_and(u8::is_ascii_digit) {
            at += 1;
        }
        std::str::from_utf8(&bytes[start..at])
            .ok()
            .and_then(|t| t.parse::<u32>().ok())
            .ok_or_else(|| bad(&format!("missing or invalid {name} in the header")))
    };
    let (w, h) = (field("width")? as usize, field("height")? as usize);
    let maxval = field("maxval")?;
    if !(1..=65535).contains(&maxval) {
        return Err(bad(&format!("maxval {maxval} outside 1..=65535")));
    }
    let n = w
        .checked_mul(h)
        .filter(|&n| n > 0 && n <= 1 << 28)
        .ok_or_else(|| bad(&format!("size {w}x{h} is empty or too large")))?;
    let wide = maxval > 255;
    let samples: Vec<u32> = if binary {
        // Exactly one whitespace byte separates maxval from the raster.
        let start = at + 1;
        let size = if wide { 2 } else { 1 };
        let raster = bytes
            .get(start..start + n * size)
            .ok_or_else(|| bad(&format!("raster truncated: {w}x{h} samples expected")))?;
        if wide {
            raster
                .chunks_exact(2)
                .map(|c| u32::from(u16::from_be_bytes([c[0], c[1]])))
                .collect()
        } else {
            raster.iter().map(|&b| u32::from(b)).collect()
        }
    } else {
        let text =
            std::str::from_utf8(&bytes[at..]).map_err(|_| bad("ASCII raster is not text"))?;
        let v: Vec<u32> = text
            .split_ascii_whitespace()
            .take(n)
            .map(|t| {
                t.parse::<u32>()
                    .map_err(|_| bad(&format!("sample `{t}` is not a number")))
            })
            .collect::<Result<_, _>>()?;
        if v.len() < n {
            return Err(bad(&format!("raster truncated: {w}x{h} samples expected")));
        }
        v
    };
    // A sample above maxval breaks the format's promise; the frame still
    // loads, and `declare` drops the declaration the data contradict.
    let frame = if wide {
        Frame::U16(Image::from_vec(
            w,
            h,
            samples.iter().map(|&v| v as u16).collect(),
        )?)
    } else {
        Frame::U8(Image::from_vec(
            w,
            h,
            samples.iter().map(|&v| v as u8).collect(),
        )?)
    };
    let storage = if wide { 16 } else { 8 };
    let declared = SignalDepth::from_max_value(maxval, storage, DepthSource::Maxval);
    Ok(Some(declare(frame, declared)))
}

/// Reduces an interleaved buffer of `stride` channels (R, G, B first) to one grey
/// channel: exactly channel 0 when R = G = B everywhere, otherwise by `policy`.
fn to_grey<T>(data: &[T], stride: usize, policy: ColourPolicy, kind: &str) -> Result<Vec<T>, Error>
where
    T: Copy + PartialEq + Into<f64> + TryFrom<u32>,
{
    if data
        .chunks_exact(stride)
        .all(|px| px[1] == px[0] && px[2] == px[0])
    {
        return Ok(data.iter().step_by(stride).copied().collect());
    }
    let weights = match policy {
        ColourPolicy::Mean => [1.0 / 3.0; 3],
        ColourPolicy::Luma => [0.299, 0.587, 0.114],
        ColourPolicy::Channel(c) if c < 3 => {
            let mut w = [0.0; 3];
            w[c as usize] = 1.0;
            w
        }
        ColourPolicy::Channel(c) => {
            return Err(Error::invalid(
                "colour channel",
                c,
                "0 (red), 1 (green) or 2 (blue)",
            ));
        }
        ColourPolicy::Refuse => {
            return Err(Error::UnsupportedFormat {
                path: None,
                what: format!(
                    "{kind} image with distinct colour channels (refused by the colour policy; choose mean, luma or one channel)"
                ),
            });
        }
    };
    Ok(data
        .chunks_exact(stride)
        .map(|px| {
            let v =
                weights[0] * px[0].into() + weights[1] * px[1].into() + weights[2] * px[2].into();
            // A convex combination of in-range values stays in range.
            T::try_from((v + 0.5) as u32).unwrap_or(px[0])
        })
        .collect())
}

/// Channel 0 of a grey + alpha buffer.
fn drop_alpha<T: Copy>(data: &[T]) -> Vec<T> {
    data.iter().step_by(2).copied().collect()
}

fn from_dynamic(d: img::DynamicImage, colour: ColourPolicy) -> Result<Frame, Error> {
    let (w, h) = (d.width() as usize, d.height() as usize);
    let frame = match d {
        img::DynamicImage::ImageLuma8(b) => Frame::U8(Image::from_vec(w, h, b.into_raw())?),
        img::DynamicImage::ImageLuma16(b) => Frame::U16(Image::from_vec(w, h, b.into_raw())?),
        img::DynamicImage::ImageLumaA8(b) => {
            Frame::U8(Image::from_vec(w, h, drop_alpha(b.as_raw()))?)
        }
        img::DynamicImage::ImageLumaA16(b) => {
            Frame::U16(Image::from_vec(w, h, drop_alpha(b.as_raw()))?)
        }
        img::DynamicImage::ImageRgb8(b) => Frame::U8(Image::from_vec(
            w,
            h,
            to_grey(b.as_raw(), 3, colour, "8-bit RGB")?,
        )?),
        img::DynamicImage::ImageRgba8(b) => Frame::U8(Image::from_vec(
            w,
            h,
            to_grey(b.as_raw(), 4, colour, "8-bit RGBA")?,
        )?),
        img::DynamicImage::ImageRgb16(b) => Frame::U16(Image::from_vec(
            w,
            h,
            to_grey(b.as_raw(), 3, colour, "16-bit RGB")?,
        )?),
        img::DynamicImage::ImageRgba16(b) => Frame::U16(Image::from_vec(
            w,
            h,
            to_grey(b.as_raw(), 4, colour, "16-bit RGBA")?,
        )?),
        other => {
            return Err(Error::UnsupportedFormat {
                path: None,
                what: format!(
                    "{:?} pixels; spot takes 8- or 16-bit integer grey images",
                    other.color()
                ),
            });
        }
    };
    Ok(frame)
}

/// The file formats [`save_frame`] writes, chosen from the extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FileFormat {
    /// PNG (8 or 16 bit grey).
    Png,
    /// TIFF (8 or 16 bit grey).
    Tiff,
    /// Binary PGM (8 or 16 bit, big-endian as PGM requires).
    Pgm,
    /// BMP (8 bit only).
    Bmp,
}

impl FileFormat {
    /// The format for a file extension (`png`, `tif`/`tiff`, `pgm`, `bmp`).
    pub fn from_extension(path: &Path) -> Option<FileFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "png" => FileFormat::Png,
            "tif" | "tiff" => FileFormat::Tiff,
            "pgm" | "pnm" => FileFormat::Pgm,
            "bmp" => FileFormat::Bmp,
            _ => return None,
        })
    }
}

/// Whether a path has an extension [`load_frame`] is expected to read.
pub fn is_image_path(path: &Path) -> bool {
    FileFormat::from_extension(path).is_some()
}

/// Writes a frame; the format comes from the extension.
pub fn save_frame(frame: &Frame, path: impl AsRef<Path>) -> Result<(), Error> {
    let path = path.as_ref();
    let format = FileFormat::from_extension(path).ok_or_else(|| Error::UnsupportedFormat {
        path: Some(path.to_path_buf()),
        what: "unknown extension; use .png, .tif, .pgm or .bmp".into(),
    })?;
    let encode_error = |e: img::ImageError| Error::Decode {
        path: Some(path.to_path_buf()),
        message: format!("cannot encode: {e}"),
    };
    let img_format = match format {
        FileFormat::Png => img::ImageFormat::Png,
        FileFormat::Tiff => img::ImageFormat::Tiff,
        FileFormat::Pgm => img::ImageFormat::Pnm,
        FileFormat::Bmp => img::ImageFormat::Bmp,
    };
    match frame {
        Frame::U8(i) => {
            let buf = img::GrayImage::from_raw(
                i.width() as u32,
                i.height() as u32,
                i.as_slice().to_vec(),
            )
            .expect("buffer size matches");
            buf.save_with_format(path, img_format).map_err(encode_error)
        }
        Frame::U16(i) => {
            if format == FileFormat::Bmp {
                return Err(Error::UnsupportedFormat {
                    path: Some(path.to_path_buf()),
                    what: "BMP cannot hold 16-bit grey; use .png, .tif or .pgm".into(),
                });
            }
            let buf: img::ImageBuffer<img::Luma<u16>, Vec<u16>> = img::ImageBuffer::from_raw(
                i.width() as u32,
                i.height() as u32,
                i.as_slice().to_vec(),
            )
            .expect("buffer size matches");
            buf.save_with_format(path, img_format).map_err(encode_error)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("spot-io-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn round_trip_every_format_and_depth() {
        let g8 = Frame::U8(Image::from_fn(7, 5, |x, y| (x * 30 + y) as u8));
        let g16 = Frame::U16(Image::from_fn(7, 5, |x, y| (x * 9000 + y * 3) as u16));
        for ext in ["png", "tif", "pgm", "bmp"] {
            let p = temp(&format!("g8.{ext}"));
            save_frame(&g8, &p).unwrap();
            assert_eq!(load_frame(&p).unwrap(), g8, "8-bit {ext}");
        }
        for ext in ["png", "tif", "pgm"] {
            let p = temp(&format!("g16.{ext}"));
            save_frame(&g16, &p).unwrap();
            assert_eq!(load_frame(&p).unwrap(), g16, "16-bit {ext}");
        }
        assert!(matches!(
            save_frame(&g16, temp("x.bmp")),
            Err(Error::UnsupportedFormat { .. })
        ));
    }

    #[test]
    fn grey_rgb_loads_exactly_colour_follows_policy() {
        let grey = img::RgbImage::from_fn(3, 2, |x, _| img::Rgb([x as u8 * 10; 3]));
        let p = temp("grey_rgb.png");
        grey.save(&p).unwrap();
        let f = load_frame(&p).unwrap();
        assert_eq!(f, Frame::U8(Image::from_fn(3, 2, |x, _| x as u8 * 10)));
        let colour = img::RgbImage::from_fn(3, 2, |x, _| img::Rgb([x as u8 * 30, 0, 3]));
        let p = temp("colour.png");
        colour.save(&p).unwrap();
        let mean = load_frame(&p).unwrap();
        assert_eq!(
            mean,
            Frame::U8(Image::from_fn(
                3,
                2,
                |x, _| ((x as f64 * 30.0 + 3.0) / 3.0 + 0.5) as u8
            ))
        );
        let green = load_frame_with(&p, ColourPolicy::Channel(1)).unwrap();
        assert_eq!(green, Frame::U8(Image::filled(3, 2, 0)));
        let e = load_frame_with(&p, ColourPolicy::Refuse).unwrap_err();
        assert!(matches!(e, Error::UnsupportedFormat { .. }), "{e}");
        assert!(e.to_string().contains("colour.png"), "{e}");
    }

    #[test]
    fn real_camera_frames_load_at_their_depth() {
        let Some(root) = crate::testutil::real_data("") else {
            return;
        };
        let cases = [
            (
                "tetra3-starfield/2019-07-29T204726_Alt40_Azi45_Try1.tiff",
                16,
                1024,
                768,
            ),
            (
                "cedar-exposure-series/test_5mp_g100_e10ms.bmp",
                8,
                1280,
                960,
            ),
            ("openstartracker-sky/img0.png", 8, 1392, 1040),
            ("laser-tem00/TEM00_140mm.pgm", 16, 1280, 960),
            ("laser-tem00/TEM00_150mm.pgm", 8, 1280, 960),
            ("shwfs-hex/sh_flat.png", 16, 648, 492),
        ];
        for (file, bits, w, h) in cases {
            let f = load_frame(root.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!(
                (f.view().storage_bits(), f.width(), f.height()),
                (bits, w, h),
                "{file}"
            );
        }
    }

    /// A 40×30 frame of 12-bit values (0..=4095; one clipped pixel at 4095).
    fn twelve_bit() -> Vec<u16> {
        let mut v: Vec<u16> = (0..40 * 30).map(|i| (i * 37 % 3000 + 200) as u16).collect();
        v[5] = 4095;
        v
    }

    /// A 16-bit grey PNG with an `sBIT` chunk, written with the `png` crate.
    fn png_with_sbit(samples: &[u16], sbit: u8) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, 40, 30);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let mut w = enc.write_header().unwrap();
        w.write_chunk(png::chunk::ChunkType(*b"sBIT"), &[sbit])
            .unwrap();
        let bytes: Vec<u8> = samples.iter().flat_map(|v| v.to_be_bytes()).collect();
        w.write_image_data(&bytes).unwrap();
        w.finish().unwrap();
        out
    }

    fn tiff_pages_of(pages: &[&[u16]], max_sample: Option<u16>) -> Vec<u8> {
        use tiff::encoder::{TiffEncoder, colortype::Gray16};
        let mut cur = std::io::Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut cur).unwrap();
        for page in pages {
            let mut im = enc.new_image::<Gray16>(40, 30).unwrap();
            if let Some(m) = max_sample {
                im.encoder()
                    .write_tag(tiff::tags::Tag::MaxSampleValue, m)
                    .unwrap();
            }
            im.write_data(page).unwrap();
        }
        cur.into_inner()
    }

    #[test]
    fn png_sbit_declares_12_bits_plain_or_scaled() {
        let v = twelve_bit();
        let f = decode_frame(&png_with_sbit(&v, 12)).unwrap();
        let d = f.signal_depth();
        assert_eq!(
            (d.bits, d.shift, d.saturation, d.source),
            (12, 0, 4095, DepthSource::Sbit)
        );
        // The PNG convention: samples scaled to the full word (left shift by 4).
        let scaled: Vec<u16> = v.iter().map(|x| x << 4 | x >> 8).collect();
        let d = decode_frame(&png_with_sbit(&scaled, 12))
            .unwrap()
            .signal_depth();
        assert_eq!(
            (d.bits, d.shift, d.saturation, d.source),
            (12, 4, 65520, DepthSource::Sbit)
        );
        // sBIT = 16 declares the storage range: nothing narrower.
        let d = decode_frame(&png_with_sbit(&v, 16)).unwrap().signal_depth();
        assert_eq!(d.source, DepthSource::Data, "{d}");
    }

    #[test]
    fn tiff_max_sample_value_and_pgm_maxval_declare_the_depth() {
        let v = twelve_bit();
        let f = decode_frame(&tiff_pages_of(&[&v], Some(4095))).unwrap();
        let d = f.signal_depth();
        assert_eq!(
            (d.bits, d.saturation, d.source),
            (12, 4095, DepthSource::MaxSampleValue)
        );
        // A declaration the data contradict is dropped (the data decide).
        let mut hot = v.clone();
        hot[0] = 60001;
        let d = decode_frame(&tiff_pages_of(&[&hot], Some(4095)))
            .unwrap()
            .signal_depth();
        assert_eq!((d.bits, d.source), (16, DepthSource::Storage));
        // PGM: samples as written (the image crate would rescale them), maxval declared.
        let mut pgm = b"P5\n# twelve bits\n40 30\n4095\n".to_vec();
        pgm.extend(v.iter().flat_map(|x| x.to_be_bytes()));
        let f = decode_frame(&pgm).unwrap();
        assert_eq!(
            f,
            Frame::U16(Image::from_vec(40, 30, v.clone()).unwrap()).with_depth(f.signal_depth())
        );
        let d = f.signal_depth();
        assert_eq!(
            (d.bits, d.saturation, d.source),
            (12, 4095, DepthSource::Maxval)
        );
        let ascii = "P2 3 1 1000\n0 999 1000\n";
        let f = decode_frame(ascii.as_bytes()).unwrap();
        assert_eq!(f.view().get_checked(2, 0), Some(1000));
        assert_eq!(f.signal_depth().saturation, 1000);
    }

    #[test]
    fn multi_page_tiff_pages_are_addressed_never_silently_dropped() {
        let pages: Vec<Vec<u16>> = (0..3u16)
            .map(|k| (0..40 * 30).map(|i| i as u16 + 1000 * k).collect())
            .collect();
        let refs: Vec<&[u16]> = pages.iter().map(|p| p.as_slice()).collect();
        let p = temp("stack.tif");
        std::fs::write(&p, tiff_pages_of(&refs, None)).unwrap();
        assert_eq!(tiff_pages(&p).unwrap(), 3);
        let e = load_frame(&p).unwrap_err();
        assert!(matches!(e, Error::UnsupportedFormat { .. }), "{e}");
        assert!(e.to_string().contains("3 pages"), "{e}");
        for k in 0..3 {
            let f = load_frame(format!("{}#{k}", p.display())).unwrap();
            assert_eq!(
                f.view().get_checked(0, 0),
                Some(1000 * k as u32),
                "page {k}"
            );
        }
        let e = load_frame(format!("{}#3", p.display())).unwrap_err();
        assert!(e.to_string().contains("page 3 of a TIFF of 3"), "{e}");
        let single = temp("single.png");
        save_frame(&Frame::U8(Image::filled(3, 3, 7)), &single).unwrap();
        assert_eq!(tiff_pages(&single).unwrap(), 1);
    }

    #[test]
    fn float_tiff_is_unsupported_format() {
        use tiff::encoder::{TiffEncoder, colortype::Gray32Float};
        let mut cur = std::io::Cursor::new(Vec::new());
        TiffEncoder::new(&mut cur)
            .unwrap()
            .write_image::<Gray32Float>(4, 3, &[0.5f32; 12])
            .unwrap();
        let e = decode_frame(&cur.into_inner()).unwrap_err();
        assert!(matches!(e, Error::UnsupportedFormat { .. }), "{e}");
        assert!(e.to_string().contains("floating-point"), "{e}");
    }

    /// Valid files of every decoded format, the seeds of the mutation test.
    fn seed_files() -> &'static [Vec<u8>] {
        static SEEDS: std::sync::OnceLock<Vec<Vec<u8>>> = std::sync::OnceLock::new();
        SEEDS.get_or_init(make_seed_files)
    }

    fn make_seed_files() -> Vec<Vec<u8>> {
        let v = twelve_bit();
        let mut pgm = b"P5 40 30 4095\n".to_vec();
        pgm.extend(v.iter().flat_map(|x| x.to_be_bytes()));
        let mut out = vec![
            png_with_sbit(&v, 12),
            tiff_pages_of(&[&v, &v], Some(4095)),
            pgm,
            b"P2 2 2 255\n0 1 2 3\n".to_vec(),
        ];
        for (ext, frame) in [
            (
                "png",
                Frame::U8(Image::from_fn(9, 7, |x, y| (x * 20 + y) as u8)),
            ),
            (
                "bmp",
                Frame::U8(Image::from_fn(9, 7, |x, y| (x * 20 + y) as u8)),
            ),
            (
                "tif",
                Frame::U8(Image::from_fn(9, 7, |x, y| (x * 20 + y) as u8)),
            ),
        ] {
            let p = temp(&format!("seed.{ext}"));
            save_frame(&frame, &p).unwrap();
            out.push(std::fs::read(&p).unwrap());
        }
        out
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 400,
            rng_seed: proptest::test_runner::RngSeed::Fixed(13),
            failure_persistence: None,
            ..proptest::prelude::ProptestConfig::default()
        })]
        /// Bit flips, byte overwrites (header fields included: most seeds'
        /// headers are in the first 64 bytes), truncation: decoding returns
        /// a frame or an error, never panics.
        #[test]
        fn mutated_files_never_panic(
            which in 0usize..7,
            flips in proptest::collection::vec((0usize..4096, 0u8..8), 0..6),
            header in proptest::collection::vec((0usize..64, proptest::num::u8::ANY), 0..4),
            cut in proptest::option::of(0usize..8192),
        ) {
            let mut bytes = seed_files()[which].clone();
            for (at, bit) in flips {
                let n = bytes.len();
                bytes[at % n] ^= 1 << bit;
            }
            for (at, value) in header {
                let n = bytes.len();
                bytes[at % n] = value;
            }
            if let Some(c) = cut {
                bytes.truncate(c % (bytes.len() + 1));
            }
            let _ = decode_frame(&bytes);
            let _ = decode_page(&bytes, 1, ColourPolicy::Refuse);
        }
    }

    #[test]
    fn corrupt_and_missing_files_are_clear_errors() {
        let p = temp("corrupt.png");
        std::fs::write(&p, b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
        let e = load_frame(&p).unwrap_err();
        assert!(matches!(e, Error::Decode { .. }), "{e}");
        assert!(e.to_string().contains("corrupt.png"));
        let e = load_frame(temp("missing.png")).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e}");
    }
}
