//! Per-stage times of the frames in which the optical flow runs (a hand passing in
//! front of the body, Kinect profile, the average person at a distance): each such
//! frame tracked again and again from a copy of the tracker as it was before it, so
//! that a profiler sees only these frames. The copies leave the caches cold: the
//! times are higher than in a recording (criterion's `frame/track_with_flow` runs the
//! sequence in order instead).
//! `cargo run --release -p geoskel-benches --example flow_frames [distance_m] [reps]`.

use geoskel_benches::prepare_occluded;
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::Pose;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let z: f32 = a.first().and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let reps: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let mut scene = Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, Motion::HandFront);
    scene.distance_m = z;
    let o = prepare_occluded(scene, 200);
    let mut tracker = o.start.clone();
    let mut pose = Pose::default();
    let mut before = Vec::new();
    for (k, f) in o.frames.iter().enumerate() {
        if o.with_flow[k] {
            before.push((k, tracker.clone()));
        }
        tracker
            .track(&f.depth, Some(f.intensity_view()), o.stamps[k], &mut pose)
            .unwrap();
    }
    let mut work: Vec<_> = before.iter().map(|(_, t)| t.clone()).collect();
    let mut sums = [0u64; 7];
    let mut names = [""; 7];
    for _ in 0..reps {
        for (w, (k, start)) in work.iter_mut().zip(&before) {
            w.clone_from(start);
            let f = &o.frames[*k];
            w.track(&f.depth, Some(f.intensity_view()), o.stamps[*k], &mut pose)
                .unwrap();
            for (j, (name, us)) in pose.timings.stages().into_iter().enumerate() {
                sums[j] += us as u64;
                names[j] = name;
            }
        }
    }
    let n = (reps * before.len()).max(1) as f64;
    println!(
        "{} frames with the flow, {reps} times each; mean ms per stage:",
        before.len()
    );
    for (name, s) in names.iter().zip(sums) {
        println!("  {name:<10} {:.2}", s as f64 / n / 1000.0);
    }
}
