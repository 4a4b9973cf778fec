//! `Tracker::track` allocates nothing after the first frame, in every state:
//! calibrating, tracking, lost (no person) and back, also on a clone of the tracker.

use geoskel_core::ik::{IkConfig, IkSolver};
use geoskel_core::skeleton::{SkeletonModel, ROOT_DOFS};
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, RenderedFrame, Scene};
use geoskel_core::{Pose, TrackState, Tracker, TrackerConfig};
use geoskel_tests::counting::{self, Counting};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn track_allocates_nothing_after_the_first_frame() {
    // Each profile as tracked by default (every pixel), and the Kinect-class one as
    // 2×2 blocks too (`preprocess.max_width` 400).
    let blocks = {
        let mut c = TrackerConfig::default();
        c.preprocess.max_width = 400;
        c
    };
    let runs = [
        (CameraProfile::Kinect, TrackerConfig::default()),
        (CameraProfile::Kinect, blocks),
        (CameraProfile::TimeOfFlight, TrackerConfig::default()),
    ];
    for (profile, config) in runs {
        // A hand passing in front of the body: the occlusion stage (flow, maps,
        // cuts, bridges) runs.
        let scene = Scene::new(profile, BodyShape::AVERAGE, Motion::HandFront);
        let k = profile.intrinsics();
        let fps = k.fps as usize;
        let bg = scene.render_background();
        // Calibration, tracking, an empty room (lost), the person back in the T-pose.
        let mut frames: Vec<RenderedFrame> = geoskel_tests::render_all(&scene, 3 * fps);
        frames.extend(std::iter::repeat_n(bg.clone(), fps));
        frames.extend(geoskel_tests::render_all(&scene, fps / 2));
        let mut tracker = Tracker::new(config, k, Some(&bg.depth)).unwrap();
        let mut pose = Pose::default();
        let mut states = Vec::with_capacity(frames.len());
        tracker
            .track(
                &frames[0].depth,
                Some(frames[0].intensity_view()),
                0,
                &mut pose,
            )
            .unwrap();
        // A copy of the tracker (the benchmarks, a caller keeping a state to
        // return to) owns full-sized buffers as well.
        let mut tracker = tracker.clone();
        counting::start();
        for (i, f) in frames.iter().enumerate().skip(1) {
            let stamp = (i as f64 * 1e9 / k.fps) as i64;
            tracker
                .track(&f.depth, Some(f.intensity_view()), stamp, &mut pose)
                .unwrap();
            states.push(pose.state);
        }
        counting::set(false);
        assert!(
            tracker.flow_frames() > 0,
            "{profile:?}: the occlusion stage never ran"
        );
        let n = counting::count();
        assert_eq!(
            n,
            0,
            "{profile:?}: {n} allocations in {} tracked frames",
            frames.len() - 1
        );
        for s in [
            TrackState::Calibrating,
            TrackState::Tracking,
            TrackState::Lost,
        ] {
            assert!(
                states.contains(&s),
                "{profile:?}: state {s:?} never reached: {states:?}"
            );
        }
        assert_eq!(
            *states.last().unwrap(),
            TrackState::Tracking,
            "{profile:?}: not tracking again after the person came back"
        );
    }

    // The Gauss–Newton fit, warm-started frame after frame, allocates nothing either.
    let model = SkeletonModel::default_body();
    let d = model.dofs();
    let mut solver = IkSolver::new(model.clone(), IkConfig::default());
    let mut q = vec![0.0; d];
    q[2] = 2.5;
    let mut kin = model.kinematics();
    let mut targets = [None; 16];
    let mut q_prev = q.clone();
    let mut truth = q.clone();
    counting::start();
    for frame in 0..50 {
        truth.copy_from_slice(&q_prev);
        truth[ROOT_DOFS + (frame % (d - ROOT_DOFS))] += 0.05;
        model.forward(&truth, &mut kin);
        for (j, t) in targets.iter_mut().enumerate() {
            *t = (j % 5 != 4).then(|| kin.pos[model.joint_node(j)]);
        }
        solver.solve(&targets, &[1.0; 16], &q_prev, &mut q);
        q_prev.copy_from_slice(&q);
    }
    counting::set(false);
    assert_eq!(counting::count(), 0, "the IK fit allocated");
}
