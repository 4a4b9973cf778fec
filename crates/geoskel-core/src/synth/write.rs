//! Writing synthetic scenes as recording folders (FORMATS.md).

use super::render::{IntensityImage, Scene};
use crate::error::{Error, Result};
use crate::io::{write_png_rgb8, write_png_u16};
use crate::pose::JOINT_NAMES;
use std::fmt::Write as _;
use std::path::Path;

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthRecording {
    /// Frames written.
    pub frames: usize,
}

fn pt(out: &mut String, p: [f32; 3]) {
    let _ = write!(out, "[{}, {}, {}]", p[0], p[1], p[2]);
}

/// How to store the intensity images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IntensityFormat {
    /// As rendered: 8-bit RGB (Kinect) or 16-bit amplitude (ToF).
    #[default]
    Native,
    /// 8-bit gray (ITU-R BT.601 luma of RGB; amplitude scaled to 8 bits): a third of
    /// the size, for committed fixtures.
    Gray8,
    /// No intensity folder.
    None,
}

/// Renders `frames` frames of `scene` into the recording folder `dir` (created),
/// with `camera.json`, `depth/`, `intensity/`, `background.png`, `timestamps.txt` and
/// `groundtruth.jsonl` (joints, plus the true extremities under `extremities`, `null`
/// where out of view).
pub fn write_recording(scene: &Scene, frames: usize, dir: &Path) -> Result<SynthRecording> {
    write_recording_with(scene, frames, dir, IntensityFormat::Native)
}

/// [`write_recording`] with a choice of intensity format.
pub fn write_recording_with(
    scene: &Scene,
    frames: usize,
    dir: &Path,
    intensity: IntensityFormat,
) -> Result<SynthRecording> {
    let k = scene.profile.intrinsics();
    std::fs::create_dir_all(dir.join("depth")).map_err(|e| Error::io(dir, e))?;
    if intensity != IntensityFormat::None {
        std::fs::create_dir_all(dir.join("intensity")).map_err(|e| Error::io(dir, e))?;
    }
    let cam = serde_json::to_string_pretty(&k).map_err(|e| Error::Json {
        path: dir.join("camera.json"),
        line: 1,
        message: e.to_string(),
    })?;
    std::fs::write(dir.join("camera.json"), cam + "\n")
        .map_err(|e| Error::io(dir.join("camera.json"), e))?;
    let bg = scene.render_background();
    write_png_u16(&dir.join("background.png"), k.width, k.height, &bg.depth)?;
    let mut stamps = String::new();
    let mut gt = String::new();
    for i in 0..frames {
        let f = scene.render(i);
        let name = format!("{i:06}.png");
        write_png_u16(&dir.join("depth").join(&name), k.width, k.height, &f.depth)?;
        let ipath = dir.join("intensity").join(&name);
        match (intensity, &f.intensity) {
            (IntensityFormat::None, _) => {}
            (IntensityFormat::Native, IntensityImage::Rgb8(v)) => {
                write_png_rgb8(&ipath, k.width, k.height, v)?
            }
            (IntensityFormat::Native, IntensityImage::Gray16(v)) => {
                write_png_u16(&ipath, k.width, k.height, v)?
            }
            (IntensityFormat::Gray8, img) => {
                let g: Vec<u8> = match img {
                    IntensityImage::Rgb8(v) => v
                        .chunks_exact(3)
                        .map(|c| {
                            (0.299 * c[0] as f32 + 0.587 * c[1] as f32 + 0.114 * c[2] as f32)
                                .round() as u8
                        })
                        .collect(),
                    IntensityImage::Gray16(v) => v.iter().map(|&a| (a >> 8) as u8).collect(),
                };
                crate::io::write_png_gray8(&ipath, k.width, k.height, &g)?;
            }
        }
        let stamp = (i as f64 * 1e9 / k.fps).round() as i64;
        let _ = writeln!(stamps, "{stamp}");
        let sk = f
            .skeleton
            .as_ref()
            .expect("a rendered person has a skeleton");
        let _ = write!(gt, "{{\"frame\": {i}, \"joints\": {{");
        for (j, n) in JOINT_NAMES.iter().enumerate() {
            if j > 0 {
                gt.push_str(", ");
            }
            let _ = write!(gt, "\"{n}\": ");
            pt(&mut gt, sk.joints[j]);
        }
        gt.push_str("}, \"extremities\": {");
        let vis = sk.visible_extremities(&k);
        for (j, n) in crate::io::EXTREMITY_NAMES.iter().enumerate() {
            if j > 0 {
                gt.push_str(", ");
            }
            let _ = write!(gt, "\"{n}\": ");
            match vis[j] {
                Some(p) => pt(&mut gt, p),
                None => gt.push_str("null"),
            }
        }
        gt.push_str("}}\n");
    }
    std::fs::write(dir.join("timestamps.txt"), stamps)
        .map_err(|e| Error::io(dir.join("timestamps.txt"), e))?;
    std::fs::write(dir.join("groundtruth.jsonl"), gt)
        .map_err(|e| Error::io(dir.join("groundtruth.jsonl"), e))?;
    Ok(SynthRecording { frames })
}

/// Renders `frames` frames of `scene` into a ROS 2 MCAP file at `path` (realsense-ros's
/// topic names: depth 16UC1 on `/camera/camera/depth/image_rect_raw`, its CameraInfo,
/// intensity on `/camera/camera/infra1/image_rect_raw`, the empty scene once on
/// `/camera/camera/depth/background`), zstd-compressed chunks. The ground truth stays
/// out (write a folder for it).
pub fn write_mcap(
    scene: &Scene,
    frames: usize,
    path: &Path,
    intensity: IntensityFormat,
) -> Result<SynthRecording> {
    use crate::io::{DepthMcapWriter, IntensityBuf};
    let k = scene.profile.intrinsics();
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let err = |e: mcap::McapError| Error::io(path, std::io::Error::other(e.to_string()));
    let mut w = DepthMcapWriter::new(
        std::io::BufWriter::new(file),
        &k,
        crate::io::mcap_out::DEFAULT_NAMESPACE,
    )
    .map_err(err)?;
    let bg = scene.render_background();
    w.write_background(0, &bg.depth).map_err(err)?;
    for i in 0..frames {
        let f = scene.render(i);
        let stamp = (i as f64 * 1e9 / k.fps).round() as i64;
        let buf = match (intensity, f.intensity) {
            (IntensityFormat::None, _) => None,
            (IntensityFormat::Native, IntensityImage::Rgb8(v)) => Some(IntensityBuf::Rgb8(v)),
            (IntensityFormat::Native, IntensityImage::Gray16(v)) => Some(IntensityBuf::Gray16(v)),
            (IntensityFormat::Gray8, IntensityImage::Rgb8(v)) => Some(IntensityBuf::Gray8(
                v.chunks_exact(3)
                    .map(|c| {
                        (0.299 * c[0] as f32 + 0.587 * c[1] as f32 + 0.114 * c[2] as f32).round()
                            as u8
                    })
                    .collect(),
            )),
            (IntensityFormat::Gray8, IntensityImage::Gray16(v)) => Some(IntensityBuf::Gray8(
                v.iter().map(|&a| (a >> 8) as u8).collect(),
            )),
        };
        w.write_frame(stamp, &f.depth, buf.as_ref()).map_err(err)?;
    }
    let mut inner = w.finish().map_err(err)?;
    use std::io::Write;
    inner.flush().map_err(|e| Error::io(path, e))?;
    Ok(SynthRecording { frames })
}
