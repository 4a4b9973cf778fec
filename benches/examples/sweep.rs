//! How the per-frame time grows with the number of foreground pixels: the Kinect
//! profile's average person waving at distances from 4.6 m to 1.45 m (about 10,000 to
//! 75,000 foreground pixels; below 2 m the image's edges crop the body), per-stage
//! medians over `frames × passes` tracked frames:
//! `cargo run --release -p geoskel-benches --example sweep [frames] [passes] [4.6,2.0,...]
//! [wave|occluded] [blocks]` (`blocks`: as 2×2 blocks, `preprocess.max_width` 400).

use geoskel_benches::{blocks, prepare_occluded_with, prepare_scene_with};
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::{Pose, TrackState};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = a.first().and_then(|s| s.parse().ok()).unwrap_or(20);
    let passes: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    println!("| distance | foreground px | tracked | preprocess | graph | geodesic | landmarks | flow | ik | total |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    // Optional third argument: the distances, comma-separated (default all nine).
    let all = [4.6f32, 4.2, 3.6, 2.8, 2.3, 2.0, 1.8, 1.6, 1.45];
    let zs: Vec<f32> = a
        .get(2)
        .map(|s| s.split(',').filter_map(|v| v.parse().ok()).collect())
        .unwrap_or_else(|| all.to_vec());
    // Optional fourth argument: `occluded` times the frames of a hand passing in
    // front of the body in which the flow runs (each on the tracker as it was
    // before it), instead of the wave.
    let occluded = a.get(3).is_some_and(|s| s == "occluded");
    // `blocks` anywhere after them: the frame tracked as 2×2 blocks
    // (`preprocess.max_width` 400), not on every pixel.
    let config = if a.iter().any(|s| s == "blocks") {
        blocks(CameraProfile::Kinect)
    } else {
        geoskel_core::TrackerConfig::for_sensor(CameraProfile::Kinect.sensor())
    };
    for z in zs {
        if occluded {
            let mut scene =
                Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, Motion::HandFront);
            scene.distance_m = z;
            let o = prepare_occluded_with(scene, 200, config.clone());
            let mut pose = Pose::default();
            let mut t: Vec<[u32; 7]> = Vec::new();
            for _ in 0..passes {
                let mut tr = o.start.clone();
                for (k, f) in o.frames.iter().enumerate() {
                    tr.track(&f.depth, Some(f.intensity_view()), o.stamps[k], &mut pose)
                        .unwrap();
                    if o.with_flow[k] {
                        t.push(pose.timings.stages().map(|(_, us)| us));
                    }
                }
            }
            print_row(z, o.foreground as u64, 1.0, &t);
            continue;
        }
        let mut scene = Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, Motion::Wave);
        scene.distance_m = z;
        let mut p = prepare_scene_with(scene, n, config.clone());
        let mut pose = Pose::default();
        let mut t: Vec<[u32; 7]> = Vec::new();
        let mut tracked = 0;
        let mut fg = 0u64;
        let mut stamp = 0i64;
        for _ in 0..passes {
            for f in &p.frames {
                stamp += 33_333_333;
                p.tracker.track(f, None, stamp, &mut pose).unwrap();
                tracked += usize::from(pose.state == TrackState::Tracking);
                fg += pose.foreground_pixels as u64;
                t.push(pose.timings.stages().map(|(_, us)| us));
            }
        }
        print_row(z, fg / t.len() as u64, tracked as f64 / t.len() as f64, &t);
    }
}

/// One table row: per-stage medians of `t`.
fn print_row(z: f32, fg: u64, tracked: f64, t: &[[u32; 7]]) {
    let med = |k: usize| {
        let mut v: Vec<u32> = t.iter().map(|x| x[k]).collect();
        v.sort_unstable();
        v[v.len() / 2] as f64 / 1000.0
    };
    println!(
        "| {z:.2} m | {fg} | {:.0}% | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
        100.0 * tracked,
        med(0),
        med(1),
        med(2),
        med(3),
        med(4),
        med(5),
        med(6)
    );
}
