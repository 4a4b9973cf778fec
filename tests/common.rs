//! Shared helpers of the integration tests and the `evaluate` program: render a
//! synthetic scene, track it, and score the result.

#[path = "fuzz_harness.rs"]
pub mod fuzz;

/// A global allocator that counts the allocations of the threads that ask for it
/// (tests run side by side): `#[global_allocator] static A: Counting = Counting;`,
/// then [`counting::start`], [`counting::set`], [`counting::count`].
pub mod counting {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// The allocator.
    pub struct Counting;

    thread_local! {
        static ON: Cell<bool> = const { Cell::new(false) };
    }
    static ALLOCS: AtomicUsize = AtomicUsize::new(0);

    fn note() {
        if ON.with(Cell::get) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
    }

    // SAFETY: every call is forwarded unchanged to the system allocator.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            note();
            // SAFETY: as the caller promised.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: as the caller promised.
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            note();
            // SAFETY: as the caller promised.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    /// Zero the count and count this thread's allocations from now.
    pub fn start() {
        ALLOCS.store(0, Ordering::SeqCst);
        set(true);
    }

    /// Count this thread's allocations (or stop).
    pub fn set(on: bool) {
        ON.with(|c| c.set(on));
    }

    /// Allocations counted since [`start`].
    pub fn count() -> usize {
        ALLOCS.load(Ordering::SeqCst)
    }
}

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
    // (The evaluation's depth-only runs: no intensity image.)
    let depth_only = std::env::var_os("GEOSKEL_EVAL_NO_INTENSITY").is_some();
    for (i, f) in frames.iter().enumerate() {
        let stamp = (i as f64 * 1e9 / k.fps).round() as i64;
        let intensity = (!depth_only).then(|| f.intensity_view());
        tracker
            .track(&f.depth, intensity, stamp, &mut pose)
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
