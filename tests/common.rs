//! Shared helpers of the integration tests and the `evaluate` program: render a
//! synthetic scene, track it, and score the result.

#[path = "fuzz_harness.rs"]
pub mod fuzz;

use geoskel_core::eval::Evaluator;
use geoskel_core::synth::{RenderedFrame, Scene};
use geoskel_core::{Pose, Tracker, TrackerConfig};

/// Renders frames `0..n` of `scene`, on up to two threads (rendering only; tracking
/// stays single-threaded and in order).
pub fn render_all(scene: &Scene, n: usize) -> Vec<RenderedFrame> {
    let threads = std::thread::available_parallelism()
        .map(|p| p.get())
        .unwrap_or(1)
        .clamp(1, 2);
    let mut out: Vec<Option<RenderedFrame>> = (0..n).map(|_| None).collect();
    std::thread::scope(|s| {
        for (t, chunk) in out.chunks_mut(n.div_ceil(threads).max(1)).enumerate() {
            let base = t * n.div_ceil(threads).max(1);
            s.spawn(move || {
                for (i, slot) in chunk.iter_mut().enumerate() {
                    *slot = Some(scene.render(base + i));
                }
            });
        }
    });
    out.into_iter().map(|f| f.expect("rendered")).collect()
}

/// The result of tracking one synthetic sequence.
pub struct SequenceResult {
    /// Accuracy.
    pub eval: Evaluator,
    /// Every pose.
    pub poses: Vec<Pose>,
    /// Frames in which the occlusion stage ran the optical flow.
    pub flow_frames: u64,
}

/// Tracks pre-rendered frames of `scene` with `config`.
pub fn track_frames(
    scene: &Scene,
    frames: &[RenderedFrame],
    config: TrackerConfig,
) -> SequenceResult {
    let k = scene.profile.intrinsics();
    let bg = scene.render_background();
    let mut tracker = Tracker::new(config, k, Some(&bg.depth)).expect("tracker");
    let mut eval = Evaluator::default();
    let mut poses = Vec::with_capacity(frames.len());
    let mut pose = Pose::default();
    for (i, f) in frames.iter().enumerate() {
        let stamp = (i as f64 * 1e9 / k.fps).round() as i64;
        tracker
            .track(&f.depth, Some(f.intensity_view()), stamp, &mut pose)
            .expect("track");
        let sk = f.skeleton.as_ref().expect("skeleton");
        let ext = sk.visible_extremities(&k);
        eval.add(&pose, Some(&sk.joints), Some(&ext));
        eval.add_occlusion(&pose, &sk.joints, &ext, sk.hands_over_body());
        poses.push(pose);
    }
    SequenceResult {
        eval,
        poses,
        flow_frames: tracker.flow_frames(),
    }
}

/// Renders and tracks `scene` for its default length with the default config.
pub fn run_scene(scene: &Scene) -> SequenceResult {
    run_scene_with(scene, TrackerConfig::default())
}

/// Renders and tracks `scene` for its default length with `config`.
pub fn run_scene_with(scene: &Scene, config: TrackerConfig) -> SequenceResult {
    let frames = render_all(scene, scene.default_frames());
    track_frames(scene, &frames, config)
}
