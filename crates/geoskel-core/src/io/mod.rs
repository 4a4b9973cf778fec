//! Reading and writing the formats of FORMATS.md: recording folders, ground truth and
//! the JSON Lines pose stream.

pub mod cdr;
mod folder;
mod groundtruth;
pub mod mcap_in;
pub mod mcap_out;
mod posestream;
pub mod ros;

pub use folder::{Frame, IntensityBuf, Recording};
pub use groundtruth::{GroundTruth, GroundTruthReader, EXTREMITY_NAMES};
pub use mcap_in::{list_topics, McapFrames, McapRecording, TopicInfo, TopicSelect};
pub use mcap_out::{DepthMcapWriter, PoseMcapWriter};
pub use posestream::{write_pose_line, PoseStreamOptions};

use crate::error::{Error, Result};
use std::path::Path;

/// Reads a 16-bit grayscale PNG into `out` (resized to fit), returning its size.
///
/// Fails with [`Error::Io`] if the file cannot be opened, [`Error::Decode`] if it is
/// not a PNG and [`Error::PixelFormat`] if it is not 16-bit gray.
pub fn read_png_u16(path: &Path, out: &mut Vec<u16>) -> Result<(u32, u32)> {
    let img = decode(path)?;
    match img {
        Decoded::L16(w, h, v) => {
            *out = v;
            Ok((w, h))
        }
        other => Err(Error::PixelFormat {
            path: path.to_path_buf(),
            expected: "a 16-bit grayscale PNG",
            got: other.describe(),
        }),
    }
}

pub(crate) enum Decoded {
    L8(u32, u32, Vec<u8>),
    L16(u32, u32, Vec<u16>),
    Rgb8(u32, u32, Vec<u8>),
    Other(String),
}

impl Decoded {
    pub(crate) fn describe(&self) -> String {
        match self {
            Decoded::L8(..) => "8-bit grayscale".into(),
            Decoded::L16(..) => "16-bit grayscale".into(),
            Decoded::Rgb8(..) => "8-bit RGB".into(),
            Decoded::Other(s) => s.clone(),
        }
    }
}

pub(crate) fn decode(path: &Path) -> Result<Decoded> {
    use image::ImageDecoder;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let dec = image::codecs::png::PngDecoder::new(std::io::BufReader::new(file)).map_err(|e| {
        Error::Decode {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })?;
    let (w, h) = dec.dimensions();
    if w == 0 || h == 0 || w > crate::camera::MAX_IMAGE_SIDE || h > crate::camera::MAX_IMAGE_SIDE {
        return Err(Error::Decode {
            path: path.to_path_buf(),
            message: format!("implausible image size {w}x{h}"),
        });
    }
    let ct = dec.color_type();
    let mut bytes = vec![0u8; dec.total_bytes() as usize];
    let kind = match ct {
        image::ColorType::L8 | image::ColorType::L16 | image::ColorType::Rgb8 => ct,
        other => {
            return Ok(Decoded::Other(format!("{other:?}")));
        }
    };
    dec.read_image(&mut bytes).map_err(|e| Error::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(match kind {
        image::ColorType::L8 => Decoded::L8(w, h, bytes),
        image::ColorType::Rgb8 => Decoded::Rgb8(w, h, bytes),
        _ => Decoded::L16(
            w,
            h,
            bytes
                .chunks_exact(2)
                .map(|c| u16::from_ne_bytes([c[0], c[1]]))
                .collect(),
        ),
    })
}

fn write_png<P>(path: &Path, width: u32, height: u32, data: &[P::Subpixel]) -> Result<()>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let expected = (width as usize) * (height as usize) * P::CHANNEL_COUNT as usize;
    let img = image::ImageBuffer::<P, &[P::Subpixel]>::from_raw(width, height, data).ok_or(
        Error::BufferLength {
            what: "png",
            expected,
            got: data.len(),
        },
    )?;
    img.save(path)
        .map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))
}

/// Writes a 16-bit grayscale PNG.
pub fn write_png_u16(path: &Path, width: u32, height: u32, data: &[u16]) -> Result<()> {
    write_png::<image::Luma<u16>>(path, width, height, data)
}

/// Writes an 8-bit grayscale PNG.
pub fn write_png_gray8(path: &Path, width: u32, height: u32, data: &[u8]) -> Result<()> {
    write_png::<image::Luma<u8>>(path, width, height, data)
}

/// Writes an 8-bit RGB PNG.
pub fn write_png_rgb8(path: &Path, width: u32, height: u32, data: &[u8]) -> Result<()> {
    write_png::<image::Rgb<u8>>(path, width, height, data)
}

/// Refuses integer depth that cannot be in `unit_m` units: at least 100 pixels
/// with a measurement, none farther than 5 cm (no depth camera sees a whole scene
/// within 5 cm; metres written into a 16UC1 image look like this).
pub fn check_depth_scale(what: impl FnOnce() -> String, depth: &[u16], unit_m: f64) -> Result<()> {
    let (mut pixels, mut max) = (0usize, 0u16);
    for &d in depth {
        if d > 0 {
            pixels += 1;
            max = max.max(d);
        }
    }
    if pixels >= 100 && (max as f64) * unit_m < 0.05 {
        return Err(Error::DepthScale {
            what: what(),
            max,
            pixels,
            unit_m,
        });
    }
    Ok(())
}

/// A background from frames of the empty scene: per pixel, the median of the frames'
/// measurements (0 = none is ignored; 0 where no frame has one).
pub fn median_background(frames: &[Vec<u16>]) -> Vec<u16> {
    let n = frames.first().map_or(0, Vec::len);
    let mut vals = Vec::with_capacity(frames.len());
    (0..n)
        .map(|i| {
            vals.clear();
            vals.extend(
                frames
                    .iter()
                    .filter_map(|f| f.get(i).copied())
                    .filter(|&v| v > 0),
            );
            if vals.is_empty() {
                return 0;
            }
            vals.sort_unstable();
            vals[vals.len() / 2]
        })
        .collect()
}
