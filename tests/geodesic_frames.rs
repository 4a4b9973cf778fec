//! The radix-heap Dijkstra of the tracker against a binary-heap Dijkstra on the
//! graphs of rendered frames: the same distances, bit for bit.

use geoskel_core::geodesic::{reference, Csr};
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::{Pose, Tracker, TrackerConfig};

#[test]
fn radix_heap_matches_binary_heap_on_rendered_frames() {
    let mut checked = 0;
    // Each profile as tracked by default (every pixel), and the Kinect-class one as
    // 2×2 blocks too (`preprocess.max_width` 400).
    let blocks = || {
        let mut c = TrackerConfig::default();
        c.preprocess.max_width = 400;
        c
    };
    let runs = [
        (CameraProfile::Kinect, TrackerConfig::default()),
        (CameraProfile::Kinect, blocks()),
        (CameraProfile::TimeOfFlight, TrackerConfig::default()),
    ];
    for (profile, config) in runs {
        for (body, motion) in [
            (BodyShape::SHORT, Motion::Wave),
            (BodyShape::TALL, Motion::Squat),
            (BodyShape::AVERAGE, Motion::ArmsCross),
        ] {
            let scene = Scene::new(profile, body, motion);
            let bg = scene.render_background();
            let mut tracker =
                Tracker::new(config.clone(), profile.intrinsics(), Some(&bg.depth)).unwrap();
            let mut pose = Pose::default();
            for frame in [0, 40, 55] {
                let f = scene.render(frame);
                tracker.track(&f.depth, None, 0, &mut pose).unwrap();
                let src = tracker.center_pixel().expect("a person is in view") as usize;
                let csr = Csr::from_grid(tracker.graph());
                let want = reference::dijkstra(&csr, src);
                let map = tracker.geodesic();
                let roi = tracker.graph().roi;
                let w = tracker.graph().width;
                let mut reached = 0;
                for y in roi.y0..roi.y1 {
                    for x in roi.x0..roi.x1 {
                        let i = y * w + x;
                        assert_eq!(
                            map.dist[i].to_bits(),
                            want[i].to_bits(),
                            "pixel ({x}, {y}) of {profile:?} {motion:?} frame {frame}"
                        );
                        reached += want[i].is_finite() as usize;
                    }
                }
                assert_eq!(reached, map.settled);
                assert!(reached > 2000, "only {reached} pixels reached");
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 27);
}
