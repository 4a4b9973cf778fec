//! Recording folders (FORMATS.md, "Recording folder"), read frame by frame.

use super::{decode, Decoded};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::tracker::Intensity;
use std::path::{Path, PathBuf};

/// An intensity image as read from disk.
#[derive(Debug, Clone, PartialEq)]
pub enum IntensityBuf {
    /// 8-bit gray.
    Gray8(Vec<u8>),
    /// 16-bit gray.
    Gray16(Vec<u16>),
    /// 8-bit RGB, interleaved.
    Rgb8(Vec<u8>),
}

impl IntensityBuf {
    /// A borrowed view for [`crate::Tracker::track`].
    pub fn view(&self) -> Intensity<'_> {
        match self {
            IntensityBuf::Gray8(v) => Intensity::Gray8(v),
            IntensityBuf::Gray16(v) => Intensity::Gray16(v),
            IntensityBuf::Rgb8(v) => Intensity::Rgb8(v),
        }
    }
}

/// One frame of a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    /// 0-based index.
    pub index: usize,
    /// Time stamp, nanoseconds.
    pub stamp_ns: i64,
    /// When it was logged (MCAP log time), nanoseconds; the stamp for folders.
    pub log_time_ns: i64,
    /// Depth in the camera's units, row major.
    pub depth: Vec<u16>,
    /// Intensity, if the recording has it.
    pub intensity: Option<IntensityBuf>,
}

/// A recording folder, opened and checked; frames are read one at a time.
#[derive(Debug, Clone)]
pub struct Recording {
    root: PathBuf,
    camera: Intrinsics,
    names: Vec<String>,
    has_intensity: bool,
    background: Option<Vec<u16>>,
    stamps: Option<Vec<i64>>,
}

impl Recording {
    /// Opens the folder at `root`: reads and checks `camera.json`, lists `depth/`,
    /// checks that `intensity/` (if present) has the same names, reads
    /// `background.png` and `timestamps.txt` if present.
    ///
    /// Fails with a typed error naming the file: [`Error::Missing`] (no folder, no
    /// camera.json, no depth/), [`Error::Json`], [`Error::Intrinsics`], [`Error::Empty`],
    /// [`Error::IntensityName`], [`Error::FrameSize`] / [`Error::PixelFormat`] for the
    /// background, [`Error::Parse`] / [`Error::FrameCount`] for the time stamps.
    pub fn open(root: impl AsRef<Path>) -> Result<Recording> {
        let root = root.as_ref().to_path_buf();
        if !root.is_dir() {
            return Err(Error::Missing {
                path: root,
                what: "recording folder",
            });
        }
        let cam_path = root.join("camera.json");
        if !cam_path.is_file() {
            return Err(Error::Missing {
                path: cam_path,
                what: "camera intrinsics (camera.json)",
            });
        }
        let text = std::fs::read_to_string(&cam_path).map_err(|e| Error::io(&cam_path, e))?;
        let camera: Intrinsics = serde_json::from_str(&text).map_err(|e| Error::Json {
            path: cam_path.clone(),
            line: e.line(),
            message: e.to_string(),
        })?;
        camera.validate()?;
        let depth_dir = root.join("depth");
        if !depth_dir.is_dir() {
            return Err(Error::Missing {
                path: depth_dir,
                what: "depth frames folder (depth/)",
            });
        }
        let names = list_pngs(&depth_dir)?;
        if names.is_empty() {
            return Err(Error::Empty { path: root });
        }
        let int_dir = root.join("intensity");
        let has_intensity = int_dir.is_dir();
        if has_intensity {
            let int_names = list_pngs(&int_dir)?;
            if let Some(missing) = names.iter().find(|n| int_names.binary_search(n).is_err()) {
                return Err(Error::IntensityName {
                    path: int_dir,
                    expected: missing.clone(),
                });
            }
        }
        let bg_path = root.join("background.png");
        let background = if bg_path.exists() {
            let mut bg = Vec::new();
            let (w, h) = super::read_png_u16(&bg_path, &mut bg)?;
            check_size(&bg_path, &camera, w, h)?;
            Some(bg)
        } else {
            None
        };
        let ts_path = root.join("timestamps.txt");
        let stamps = if ts_path.exists() {
            let text = std::fs::read_to_string(&ts_path).map_err(|e| Error::io(&ts_path, e))?;
            let mut v = Vec::with_capacity(names.len());
            for (i, line) in text.lines().enumerate() {
                let t = line.trim();
                if t.is_empty() {
                    continue;
                }
                let s: i64 = t.parse().map_err(|_| Error::Parse {
                    path: ts_path.clone(),
                    line: i + 1,
                    message: format!("expected an integer nanosecond time stamp, got {t:?}"),
                })?;
                v.push(s);
            }
            if v.len() != names.len() {
                return Err(Error::FrameCount {
                    path: ts_path,
                    expected: names.len(),
                    got: v.len(),
                });
            }
            Some(v)
        } else {
            None
        };
        Ok(Recording {
            root,
            camera,
            names,
            has_intensity,
            background,
            stamps,
        })
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// The intrinsics from camera.json.
    pub fn camera(&self) -> &Intrinsics {
        &self.camera
    }
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.names.len()
    }
    /// True when there are no frames (never, for an opened recording).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
    /// True when the recording has intensity images.
    pub fn has_intensity(&self) -> bool {
        self.has_intensity
    }
    /// The background depth image, if any.
    pub fn background(&self) -> Option<&[u16]> {
        self.background.as_deref()
    }
    /// Path of groundtruth.jsonl if the recording has one.
    pub fn groundtruth_path(&self) -> Option<PathBuf> {
        let p = self.root.join("groundtruth.jsonl");
        p.is_file().then_some(p)
    }
    /// The time stamp of frame `i`: from timestamps.txt, else `i / fps`.
    pub fn stamp_ns(&self, i: usize) -> i64 {
        match &self.stamps {
            Some(s) => s[i],
            None => (i as f64 * 1e9 / self.camera.fps).round() as i64,
        }
    }

    /// Reads frame `index` into `frame`.
    ///
    /// Fails with [`Error::FrameIndex`], or with the file's [`Error::Io`],
    /// [`Error::Decode`], [`Error::PixelFormat`] or [`Error::FrameSize`].
    pub fn read_frame(&self, index: usize, frame: &mut Frame) -> Result<()> {
        let name = self.names.get(index).ok_or(Error::FrameIndex {
            index,
            len: self.names.len(),
        })?;
        let path = self.root.join("depth").join(name);
        let (w, h) = super::read_png_u16(&path, &mut frame.depth)?;
        check_size(&path, &self.camera, w, h)?;
        if index == 0 {
            super::check_depth_scale(
                || path.display().to_string(),
                &frame.depth,
                self.camera.depth_unit_m,
            )?;
        }
        frame.index = index;
        frame.stamp_ns = self.stamp_ns(index);
        frame.log_time_ns = frame.stamp_ns;
        frame.intensity = if self.has_intensity {
            let ipath = self.root.join("intensity").join(name);
            let img = decode(&ipath)?;
            let buf = match img {
                Decoded::L8(w, h, v) => {
                    check_size(&ipath, &self.camera, w, h)?;
                    IntensityBuf::Gray8(v)
                }
                Decoded::L16(w, h, v) => {
                    check_size(&ipath, &self.camera, w, h)?;
                    IntensityBuf::Gray16(v)
                }
                Decoded::Rgb8(w, h, v) => {
                    check_size(&ipath, &self.camera, w, h)?;
                    IntensityBuf::Rgb8(v)
                }
                other => {
                    return Err(Error::PixelFormat {
                        path: ipath,
                        expected: "8- or 16-bit gray or 8-bit RGB",
                        got: other.describe(),
                    })
                }
            };
            Some(buf)
        } else {
            None
        };
        Ok(())
    }
}

fn check_size(path: &Path, cam: &Intrinsics, w: u32, h: u32) -> Result<()> {
    if (w, h) != (cam.width, cam.height) {
        return Err(Error::FrameSize {
            what: path.display().to_string(),
            expected: (cam.width, cam.height),
            got: (w, h),
        });
    }
    Ok(())
}

fn list_pngs(dir: &Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.to_ascii_lowercase().ends_with(".png") {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}
