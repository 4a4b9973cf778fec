//! A 640×480 frame tracked on 320×240 blocks of 2×2 pixels (`preprocess.max_width`
//! 400; the default 0 tracks every pixel): the block image's camera, its accuracy
//! against tracking every pixel, odd sizes, and input checked at the camera's own
//! size.

use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::{Error, Intensity, Pose, Tracker, TrackerConfig};

fn blocks() -> TrackerConfig {
    let mut c = TrackerConfig::default();
    c.preprocess.max_width = 400;
    c
}

#[test]
fn a_vga_frame_is_tracked_on_blocks_as_well_as_on_every_pixel() {
    let k = CameraProfile::Kinect.intrinsics();
    let t = Tracker::new(blocks(), k, None).unwrap();
    assert_eq!(t.block_side(), 2);
    assert_eq!((t.camera().width, t.camera().height), (640, 480));
    let b = t.block_camera();
    assert_eq!((b.width, b.height), (320, 240));
    assert_eq!(b.fx, k.fx / 2.0);
    assert_eq!(b.cx, (k.cx - 0.5) / 2.0);
    assert_eq!(t.foreground().width, 320);
    let full = Tracker::new(TrackerConfig::default(), k, None).unwrap();
    assert_eq!(full.block_side(), 1);
    assert_eq!(full.foreground().width, 640);
    // A time-of-flight camera (204 wide) is never halved.
    let tof = Tracker::new(blocks(), CameraProfile::TimeOfFlight.intrinsics(), None).unwrap();
    assert_eq!(tof.block_side(), 1);

    for (body, motion) in [
        (BodyShape::AVERAGE, Motion::Wave),
        (BodyShape::TALL, Motion::Kick),
    ] {
        let scene = Scene::new(CameraProfile::Kinect, body, motion);
        let frames = geoskel_tests::render_all(&scene, scene.default_frames());
        let on_blocks = geoskel_tests::track_frames(&scene, &frames, blocks());
        let every = geoskel_tests::track_frames(&scene, &frames, TrackerConfig::default());
        let (eb, ef) = (
            1000.0 * on_blocks.eval.mean_joint_error(),
            1000.0 * every.eval.mean_joint_error(),
        );
        assert!(
            on_blocks.eval.tracked_fraction() >= every.eval.tracked_fraction() - 0.01,
            "{motion:?}: tracked {} on blocks, {} on every pixel",
            on_blocks.eval.tracked_fraction(),
            every.eval.tracked_fraction()
        );
        // Measured: 24.9 against 29.6 mm (wave, 1.75 m) and 36.1 against 38.5 mm
        // (kick, 1.95 m).
        assert!(
            eb <= ef + 3.0 && eb < 45.0,
            "{motion:?}: {eb:.1} mm on blocks, {ef:.1} mm on every pixel"
        );
        assert!(
            on_blocks.eval.min_primary_hit_rate() >= 0.98,
            "{motion:?}: a primary landmark found in {:.1}% of the frames",
            100.0 * on_blocks.eval.min_primary_hit_rate()
        );
    }
}

#[test]
fn odd_sizes_drop_the_last_row_and_column_of_pixels() {
    let mut k = CameraProfile::Kinect.intrinsics();
    k.width = 641;
    k.height = 481;
    let mut t = Tracker::new(blocks(), k, None).unwrap();
    assert_eq!(
        (t.block_camera().width, t.block_camera().height),
        (320, 240)
    );
    let mut pose = Pose::default();
    // A flat wall at 2 m, then nothing valid: both tracked without a person.
    for depth in [vec![2000u16; 641 * 481], vec![0u16; 641 * 481]] {
        t.track(&depth, None, 0, &mut pose).unwrap();
        assert!(pose.joints.is_none());
    }
}

#[test]
fn input_is_checked_at_the_cameras_own_size() {
    let k = CameraProfile::Kinect.intrinsics();
    let mut t = Tracker::new(blocks(), k, None).unwrap();
    let mut pose = Pose::default();
    // The block image's size is not the camera's.
    match t.track(&vec![0u16; 320 * 240], None, 0, &mut pose) {
        Err(Error::BufferLength {
            what: "depth",
            expected: 307_200,
            got: 76_800,
        }) => {}
        other => panic!("expected a depth length error, got {other:?}"),
    }
    let depth = vec![0u16; 640 * 480];
    let gray = vec![0u8; 320 * 240];
    match t.track(&depth, Some(Intensity::Gray8(&gray)), 0, &mut pose) {
        Err(Error::BufferLength {
            what: "intensity",
            expected: 307_200,
            got: 76_800,
        }) => {}
        other => panic!("expected an intensity length error, got {other:?}"),
    }
    let rgb = vec![0u8; 3 * 640 * 480];
    t.track(&depth, Some(Intensity::Rgb8(&rgb)), 0, &mut pose)
        .unwrap();
    // A background of the block image's size is refused too.
    match Tracker::new(blocks(), k, Some(&vec![0u16; 320 * 240])) {
        Err(Error::BufferLength {
            what: "background", ..
        }) => {}
        other => panic!("expected a background length error, got {:?}", other.err()),
    }
}

#[test]
fn on_blocks_the_flow_stage_still_finds_a_hand_in_front_of_the_body() {
    // Measured: both hands in 136 of the 136 occluded frames, as on every pixel.
    let scene = Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, Motion::HandFront);
    let frames = geoskel_tests::render_all(&scene, scene.default_frames());
    let r = geoskel_tests::track_frames(&scene, &frames, blocks());
    let o = &r.eval.occlusion;
    assert!(r.flow_frames > 0, "the flow never ran");
    assert!(o.frames > 100, "only {} occluded frames", o.frames);
    assert!(
        o.both_hands_rate() >= 0.95,
        "both hands in {} of {} occluded frames",
        o.both_hands,
        o.frames
    );
}
