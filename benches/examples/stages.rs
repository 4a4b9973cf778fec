//! Per-stage medians of `Tracker::track` over a tracked synthetic sequence (the
//! pose's own timings), for profiling: `cargo run --release -p geoskel-benches
//! --example stages [kinect|tof] [frames] [passes] [distance_m]`. Under callgrind,
//! `--toggle-collect='stages::steady'` counts the timed frames only, not the
//! warm-up and calibration before them.

use geoskel_benches::prepare_scene;
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::Pose;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let profile = a
        .first()
        .and_then(|p| CameraProfile::from_name(p))
        .unwrap_or(CameraProfile::Kinect);
    let n: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(30);
    let passes: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let mut scene = Scene::new(profile, BodyShape::AVERAGE, Motion::Wave);
    if let Some(z) = a.get(3).and_then(|s| s.parse().ok()) {
        scene.distance_m = z;
    }
    let mut p = prepare_scene(scene, n);
    let mut pose = Pose::default();
    let mut t: Vec<[u32; 7]> = Vec::new();
    let mut stamp = 0i64;
    for _ in 0..passes {
        for f in &p.frames {
            stamp += 33_333_333;
            steady(&mut p.tracker, f, stamp, &mut pose);
            t.push(pose.timings.stages().map(|(_, us)| us));
        }
    }
    let names = pose.timings.stages().map(|(name, _)| name);
    println!(
        "{} ({} foreground px), {} frames:",
        profile.name(),
        p.foreground,
        t.len()
    );
    for (k, name) in names.iter().enumerate() {
        let mut v: Vec<u32> = t.iter().map(|x| x[k]).collect();
        v.sort_unstable();
        println!(
            "  {name:10} median {:7.3} ms",
            v[v.len() / 2] as f64 / 1000.0
        );
    }
}

/// One timed frame, out of line, for callgrind's `--toggle-collect`.
#[inline(never)]
fn steady(tracker: &mut geoskel_core::Tracker, depth: &[u16], stamp: i64, pose: &mut Pose) {
    tracker.track(depth, None, stamp, pose).unwrap();
}
