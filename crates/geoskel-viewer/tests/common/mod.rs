//! Helpers of the viewer's tests: fixtures, scratch files, the tracker run
//! directly over a folder.

#![allow(dead_code)]

use geoskel_core::io::{write_pose_line, Frame, PoseStreamOptions, Recording};
use geoskel_core::{Pose, Tracker, TrackerConfig};
use std::path::{Path, PathBuf};

/// A bundled fixture.
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

/// A scratch file of this test binary and process.
pub fn tmp(name: &str) -> PathBuf {
    let exe = std::env::current_exe().ok();
    let stem = exe
        .as_deref()
        .and_then(Path::file_stem)
        .and_then(|s| s.to_str())
        .unwrap_or("test");
    let d = std::env::temp_dir().join(format!("geoskel-viewer-{stem}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Every frame's pose, the tracker run directly over a folder.
pub fn track_folder(path: &Path) -> Vec<Pose> {
    let rec = Recording::open(path).unwrap();
    let mut t = Tracker::new(TrackerConfig::default(), *rec.camera(), rec.background()).unwrap();
    let mut f = Frame::default();
    let mut pose = Pose::default();
    (0..rec.len())
        .map(|i| {
            rec.read_frame(i, &mut f).unwrap();
            let int = f.intensity.as_ref().map(|b| b.view());
            t.track(&f.depth, int, f.stamp_ns, &mut pose).unwrap();
            pose
        })
        .collect()
}

/// The pose stream `track --out` writes for a folder.
pub fn pose_stream(path: &Path) -> String {
    let mut text = String::new();
    for pose in track_folder(path) {
        write_pose_line(&mut text, &pose, PoseStreamOptions::default());
    }
    text
}
