//! Inputs of the benchmarks: tracked frames of the synthetic renderer.

use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::{Pose, Tracker, TrackerConfig};

/// A tracker that has calibrated on the T-pose and tracked into the motion, with the
/// next frame to track.
pub struct Prepared {
    /// The tracker, in the tracking state.
    pub tracker: Tracker,
    /// Depth frames to cycle through.
    pub frames: Vec<Vec<u16>>,
    /// Foreground pixels of the first frame.
    pub foreground: usize,
}

/// Calibrates a tracker on `profile`'s average person waving, then renders `n` frames
/// of the motion for the timed loop.
pub fn prepare(profile: CameraProfile, n: usize) -> Prepared {
    prepare_scene(Scene::new(profile, BodyShape::AVERAGE, Motion::Wave), n)
}

/// [`prepare`] for any scene (another distance, body or motion).
pub fn prepare_scene(scene: Scene, n: usize) -> Prepared {
    let profile = scene.profile;
    let k = profile.intrinsics();
    let bg = scene.render_background();
    // The settings a user of that sensor runs with (`track --sensor`).
    let config = TrackerConfig::for_sensor(profile.sensor());
    let mut tracker = Tracker::new(config, k, Some(&bg.depth)).expect("tracker");
    let mut pose = Pose::default();
    let start = (1.6 * k.fps) as usize;
    for i in 0..start {
        tracker
            .track(
                &scene.render(i).depth,
                None,
                (i as f64 * 1e9 / k.fps) as i64,
                &mut pose,
            )
            .expect("track");
    }
    let frames: Vec<Vec<u16>> = (start..start + n).map(|i| scene.render(i).depth).collect();
    tracker
        .track(&frames[0], None, 0, &mut pose)
        .expect("track");
    Prepared {
        foreground: pose.foreground_pixels as usize,
        tracker,
        frames,
    }
}
