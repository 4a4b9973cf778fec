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
    // The settings a user of that sensor runs with (`track --sensor`).
    let config = TrackerConfig::for_sensor(scene.profile.sensor());
    prepare_scene_with(scene, n, config)
}

/// The settings a user of `profile`'s sensor runs with, a frame wider than 400
/// pixels tracked as blocks of 2×2 pixels (`preprocess.max_width` 400: a 640×480
/// frame as 320×240).
pub fn blocks(profile: CameraProfile) -> TrackerConfig {
    let mut c = TrackerConfig::for_sensor(profile.sensor());
    c.preprocess.max_width = 400;
    c
}

/// [`prepare_scene`] with the given settings.
pub fn prepare_scene_with(scene: Scene, n: usize, config: TrackerConfig) -> Prepared {
    let profile = scene.profile;
    let k = profile.intrinsics();
    let bg = scene.render_background();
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

/// A tracker a few frames before a hand passes in front of the body, and the
/// consecutive frames that follow, for timing the frames in which the
/// self-occlusion stage (the optical flow) runs, in sequence with warm buffers.
pub struct Occluded {
    /// The tracker before `frames[0]`.
    pub start: Tracker,
    /// Consecutive frames (depth and intensity) from there.
    pub frames: Vec<geoskel_core::synth::RenderedFrame>,
    /// Their time stamps.
    pub stamps: Vec<i64>,
    /// Whether the flow ran in each (as tracked from `start`).
    pub with_flow: Vec<bool>,
    /// Mean foreground pixels of the frames with flow.
    pub foreground: usize,
}

/// Tracks `scene` (with its intensity) from its start; keeps the tracker 5 frames
/// before the first frame in which the flow runs and the frames from there up to
/// the `n`-th frame with flow.
pub fn prepare_occluded(scene: Scene, n: usize) -> Occluded {
    let config = TrackerConfig::for_sensor(scene.profile.sensor());
    prepare_occluded_with(scene, n, config)
}

/// [`prepare_occluded`] with the given settings.
pub fn prepare_occluded_with(scene: Scene, n: usize, config: TrackerConfig) -> Occluded {
    let k = scene.profile.intrinsics();
    let bg = scene.render_background();
    let mut tracker = Tracker::new(config, k, Some(&bg.depth)).expect("tracker");
    let mut pose = Pose::default();
    let stamp = |i: usize| (i as f64 * 1e9 / k.fps) as i64;
    let total = scene.default_frames();
    // First pass: where the flow starts.
    let mut states = std::collections::VecDeque::new();
    let mut first = None;
    for i in 0..total {
        states.push_back(tracker.clone());
        if states.len() > 5 {
            states.pop_front();
        }
        let fr = scene.render(i);
        tracker
            .track(&fr.depth, Some(fr.intensity_view()), stamp(i), &mut pose)
            .expect("track");
        if pose.timings.flow_us > 0 {
            first = Some(i + 1 - states.len());
            break;
        }
    }
    let first = first.unwrap_or_else(|| panic!("no frame of {scene:?} ran the flow"));
    let start = states.pop_front().expect("state");
    let mut t = start.clone();
    let mut out = Occluded {
        start,
        frames: Vec::new(),
        stamps: Vec::new(),
        with_flow: Vec::new(),
        foreground: 0,
    };
    let (mut count, mut fg) = (0usize, 0usize);
    for i in first..total {
        let fr = scene.render(i);
        t.track(&fr.depth, Some(fr.intensity_view()), stamp(i), &mut pose)
            .expect("track");
        let flow = pose.timings.flow_us > 0;
        out.frames.push(fr);
        out.stamps.push(stamp(i));
        out.with_flow.push(flow);
        if flow {
            count += 1;
            fg += pose.foreground_pixels as usize;
            if count == n {
                break;
            }
        }
    }
    out.foreground = fg / count.max(1);
    out
}
