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

/// Renders `frames` frames of `scene` into the recording folder `dir` (created),
/// with `camera.json`, `depth/`, `intensity/`, `background.png`, `timestamps.txt` and
/// `groundtruth.jsonl` (joints, plus the true extremities under `extremities`).
pub fn write_recording(scene: &Scene, frames: usize, dir: &Path) -> Result<SynthRecording> {
    let k = scene.profile.intrinsics();
    std::fs::create_dir_all(dir.join("depth")).map_err(|e| Error::io(dir, e))?;
    std::fs::create_dir_all(dir.join("intensity")).map_err(|e| Error::io(dir, e))?;
    let cam = serde_json::to_string_pretty(&k).map_err(|e| Error::Json { path: dir.join("camera.json"), line: 1, message: e.to_string() })?;
    std::fs::write(dir.join("camera.json"), cam + "\n").map_err(|e| Error::io(dir.join("camera.json"), e))?;
    let bg = scene.render_background();
    write_png_u16(&dir.join("background.png"), k.width, k.height, &bg.depth)?;
    let mut stamps = String::new();
    let mut gt = String::new();
    for i in 0..frames {
        let f = scene.render(i);
        let name = format!("{i:06}.png");
        write_png_u16(&dir.join("depth").join(&name), k.width, k.height, &f.depth)?;
        match &f.intensity {
            IntensityImage::Rgb8(v) => write_png_rgb8(&dir.join("intensity").join(&name), k.width, k.height, v)?,
            IntensityImage::Gray16(v) => write_png_u16(&dir.join("intensity").join(&name), k.width, k.height, v)?,
        }
        let stamp = (i as f64 * 1e9 / k.fps).round() as i64;
        let _ = writeln!(stamps, "{stamp}");
        let sk = f.skeleton.as_ref().expect("a rendered person has a skeleton");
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
    std::fs::write(dir.join("timestamps.txt"), stamps).map_err(|e| Error::io(dir.join("timestamps.txt"), e))?;
    std::fs::write(dir.join("groundtruth.jsonl"), gt).map_err(|e| Error::io(dir.join("groundtruth.jsonl"), e))?;
    Ok(SynthRecording { frames })
}
