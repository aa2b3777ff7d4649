//! Reading and writing frames (PNG, TIFF, BMP, PGM; 8 and 16 bit) through the
//! `image` crate. Behind the `io` feature.
//!
//! Grey images load as they are; an alpha channel is ignored. Colour images
//! whose channels are identical in every pixel (common for "grey" PNGs and BMPs
//! saved by camera tools) load as their first channel, exactly. Colour images
//! with distinct channels are reduced to grey by a [`ColourPolicy`] — by default
//! the mean of the three channels, a linear combination, so centroids and
//! relative photometry are preserved — or refused with
//! [`ColourPolicy::Refuse`]. Floating-point images are refused with
//! [`Error::UnsupportedFormat`].

use std::path::Path;

use ::image as img;

use crate::error::Error;
use crate::image::{Frame, Image};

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
pub fn load_frame(path: impl AsRef<Path>) -> Result<Frame, Error> {
    load_frame_with(path, ColourPolicy::default())
}

/// Loads a frame from a file with an explicit [`ColourPolicy`].
pub fn load_frame_with(path: impl AsRef<Path>, colour: ColourPolicy) -> Result<Frame, Error> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode_frame_with(&bytes, colour).map_err(|e| with_path(e, path))
}

/// Decodes a frame from the bytes of an image file (used by the web viewer).
pub fn decode_frame(bytes: &[u8]) -> Result<Frame, Error> {
    decode_frame_with(bytes, ColourPolicy::default())
}

/// Decodes a frame from bytes with an explicit [`ColourPolicy`].
pub fn decode_frame_with(bytes: &[u8], colour: ColourPolicy) -> Result<Frame, Error> {
    let dynamic = img::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::Decode {
            path: None,
            message: e.to_string(),
        })?
        .decode()
        .map_err(|e| Error::Decode {
            path: None,
            message: e.to_string(),
        })?;
    from_dynamic(dynamic, colour)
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
