//! The fuzz targets' bodies (`fuzz/fuzz_targets/*.rs` call these; `tests/hostile.rs`
//! runs the kept corpus and every crash input through them). Each takes arbitrary
//! bytes; errors are the expected outcome of garbage, a panic is a bug.

use geoskel_core::io::{Frame, GroundTruthReader, McapRecording, Recording, TopicSelect};
use geoskel_core::skeleton::SkeletonModel;
use geoskel_core::{Intensity, Intrinsics, Pose, TrackState, Tracker, TrackerConfig};
use std::path::PathBuf;

/// A scratch folder of this process and thread.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "geoskel-fuzz-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::create_dir_all(&d).expect("scratch folder");
    d.join(name)
}

/// The MCAP reader: open (topic discovery, CameraInfo, the first frames) and read
/// up to 64 frames.
pub fn mcap_reader(data: &[u8]) {
    let p = scratch("in.mcap");
    std::fs::write(&p, data).expect("write scratch file");
    let _ = geoskel_core::io::list_topics(&p);
    if let Ok(rec) = McapRecording::open(&p, &TopicSelect::default()) {
        let n = rec.camera().pixels();
        if let Ok(mut frames) = rec.frames() {
            let mut f = Frame::default();
            for _ in 0..64 {
                match frames.next_frame(&mut f) {
                    Ok(true) => assert_eq!(f.depth.len(), n, "a frame of the wrong size"),
                    _ => break,
                }
            }
        }
    }
}

/// What separates the files in a `folder_reader` input.
pub const SEPARATOR: &[u8] = b"\n--8<--\n";

/// Splits `data` at [`SEPARATOR`] into up to five parts.
fn parts(data: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut rest = data;
    while out.len() < 4 {
        match rest.windows(SEPARATOR.len()).position(|w| w == SEPARATOR) {
            Some(i) => {
                out.push(&rest[..i]);
                rest = &rest[i + SEPARATOR.len()..];
            }
            None => break,
        }
    }
    out.push(rest);
    out
}

/// The recording-folder reader: `camera.json`, `depth/000000.png`,
/// `timestamps.txt`, `groundtruth.jsonl` and `intensity/000000.png` from the parts
/// of `data` (split at [`SEPARATOR`]); open, read the frame, read the ground truth.
pub fn folder_reader(data: &[u8]) {
    let root = scratch("rec");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("depth")).expect("scratch");
    let p = parts(data);
    let files = [
        "camera.json",
        "depth/000000.png",
        "timestamps.txt",
        "groundtruth.jsonl",
        "intensity/000000.png",
    ];
    for (part, name) in p.iter().zip(files) {
        if name.starts_with("intensity") {
            std::fs::create_dir_all(root.join("intensity")).expect("scratch");
        }
        std::fs::write(root.join(name), part).expect("scratch");
    }
    if let Ok(rec) = Recording::open(&root) {
        let mut f = Frame::default();
        if rec.read_frame(0, &mut f).is_ok() {
            assert_eq!(f.depth.len(), rec.camera().pixels());
        }
    }
    if let Ok(mut g) = GroundTruthReader::open(&root.join("groundtruth.jsonl")) {
        for i in 0..4 {
            if g.for_frame(i).is_err() {
                break;
            }
        }
    }
}

/// The URDF loader; a model that loads has finite forward kinematics at zero.
pub fn urdf(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Ok(m) = SkeletonModel::from_urdf_str(&text) {
        let mut k = m.kinematics();
        let q = vec![0.0; m.dofs()];
        m.forward(&q, &mut k);
        for p in &k.pos {
            assert!(
                p.iter().all(|v| v.is_finite()),
                "non-finite forward kinematics"
            );
        }
    }
}

fn take<const N: usize>(d: &mut &[u8]) -> [u8; N] {
    let mut out = [0u8; N];
    let n = d.len().min(N);
    out[..n].copy_from_slice(&d[..n]);
    *d = &d[n..];
    out
}

/// `Tracker::track` on arbitrary intrinsics (any bit patterns for the focal
/// lengths and the principal point, small images) and arbitrary depth and
/// intensity bytes, for up to eight frames; every pose keeps its invariants.
pub fn track(data: &[u8]) {
    let mut d = data;
    let [w, h, unit, kinds] = take::<4>(&mut d);
    let f = |b: [u8; 4]| f32::from_le_bytes(b) as f64;
    let cam = Intrinsics {
        width: 3 + (w % 62) as u32,
        height: 3 + (h % 46) as u32,
        fx: f(take(&mut d)),
        fy: f(take(&mut d)),
        cx: f(take(&mut d)),
        cy: f(take(&mut d)),
        depth_unit_m: [0.001, 0.0001, 0.01, 1.0, 0.0, -1.0][unit as usize % 6],
        fps: 30.0,
    };
    let Ok(mut t) = Tracker::new(TrackerConfig::default(), cam, None) else {
        return;
    };
    let n = cam.pixels();
    let mut pose = Pose::default();
    let mut depth = vec![0u16; n];
    for frame in 0..8 {
        if d.is_empty() {
            break;
        }
        for (k, v) in depth.iter_mut().enumerate() {
            let b = [d[(2 * k) % d.len()], d[(2 * k + 1) % d.len()]];
            *v = u16::from_le_bytes(b);
        }
        let g8: Vec<u8> = (0..n).map(|k| d[k % d.len()]).collect();
        let g16: Vec<u16> = depth.iter().map(|v| v.rotate_left(3)).collect();
        let rgb: Vec<u8> = (0..3 * n).map(|k| d[(k * 7) % d.len()]).collect();
        let int = match (kinds >> (frame % 4 * 2)) & 3 {
            0 => None,
            1 => Some(Intensity::Gray8(&g8)),
            2 => Some(Intensity::Gray16(&g16)),
            _ => Some(Intensity::Rgb8(&rgb)),
        };
        t.track(&depth, int, frame as i64 * 33_333_333, &mut pose)
            .expect("buffers of the camera's size");
        let finite = |q: &[f32; 3]| q.iter().all(|v| v.is_finite());
        if pose.state == TrackState::Tracking {
            let j = pose.joints.expect("tracking with joints");
            assert!(j.iter().all(finite), "non-finite joints {j:?}");
        }
        assert!(
            pose.landmarks.iter().flatten().all(finite),
            "non-finite landmark"
        );
        assert!(
            pose.angles().iter().all(|a| a.is_finite()),
            "non-finite angle"
        );
        let skip = (d.len() / 3).max(1);
        d = &d[skip.min(d.len())..];
    }
}
