//! The self-occlusion stage (Section 3.6) on the synthetic sequences: what it buys
//! over the same tracker without it, and that it stays deterministic.

use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::TrackerConfig;

fn config(flow: bool) -> TrackerConfig {
    let mut c = TrackerConfig::default();
    c.occlusion.enabled = flow;
    c
}

/// [`config`] without the islands' bridges (the graph of Eq. 1 alone).
fn config_no_islands(flow: bool) -> TrackerConfig {
    let mut c = config(flow);
    c.graph.island_max_gap_m = 0.0;
    c
}

/// A hand passing in front of the body, time-of-flight profile, three bodies: the
/// frames in which both hands are found (within 60 mm of their tips) while one is in
/// front of the body. As shipped (flow stage and islands) at least 90% (issue 4's
/// bar), and not fewer than without the flow; and on the graph of Eq. 1 alone (no
/// islands) the flow stage is what finds the hand (30 points more than without).
#[test]
fn flow_finds_hands_in_front_of_the_body() {
    let mut both = [0usize; 4];
    let mut frames = 0usize;
    for body in BodyShape::ALL {
        let scene = Scene::new(CameraProfile::TimeOfFlight, body, Motion::HandFront);
        let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
        let runs = [
            config(true),
            config(false),
            config_no_islands(true),
            config_no_islands(false),
        ]
        .map(|c| geoskel_tests::track_frames(&scene, &rendered, c));
        assert!(runs[0].flow_frames > 0, "{body:?}: the flow never ran");
        assert!(runs[2].flow_frames > 0, "{body:?}: the flow never ran");
        assert_eq!(runs[1].flow_frames, 0);
        for (b, r) in both.iter_mut().zip(&runs) {
            assert_eq!(r.eval.occlusion.frames, runs[0].eval.occlusion.frames);
            *b += r.eval.occlusion.both_hands;
        }
        frames += runs[0].eval.occlusion.frames;
        println!(
            "{:.2} m: both hands in {} / {} occluded frames (flow + islands), {} (islands), \
             {} (flow), {} (neither)",
            body.height_m,
            runs[0].eval.occlusion.both_hands,
            runs[0].eval.occlusion.frames,
            runs[1].eval.occlusion.both_hands,
            runs[2].eval.occlusion.both_hands,
            runs[3].eval.occlusion.both_hands,
        );
    }
    assert!(frames > 100, "only {frames} occluded frames");
    let r = both.map(|b| b as f64 / frames as f64);
    println!(
        "both hands: {:.1}% flow + islands, {:.1}% islands, {:.1}% flow, {:.1}% neither",
        100.0 * r[0],
        100.0 * r[1],
        100.0 * r[2],
        100.0 * r[3]
    );
    assert!(
        r[0] >= 0.9 && r[0] >= r[1],
        "shipped {:.3}, without flow {:.3}",
        r[0],
        r[1]
    );
    assert!(
        r[2] >= r[3] + 0.3,
        "flow alone {:.3}, neither {:.3}",
        r[2],
        r[3]
    );
}

/// Fists punched toward the camera are seen end-on and part from the body in the
/// graph of Eq. 1 (time of flight, 10 fps, 1.75 m): the islands' bridges give both
/// back in at least 95% of the occluded frames, far more than without.
#[test]
fn islands_give_back_fists_punched_at_the_camera() {
    let scene = Scene::new(
        CameraProfile::TimeOfFlight,
        BodyShape::AVERAGE,
        Motion::Punch,
    );
    let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
    let with = geoskel_tests::track_frames(&scene, &rendered, config(true));
    let without = geoskel_tests::track_frames(&scene, &rendered, config_no_islands(true));
    let (a, b) = (
        with.eval.occlusion.both_hands_rate(),
        without.eval.occlusion.both_hands_rate(),
    );
    println!(
        "punch, ToF, 1.75 m: both hands {:.1}% with islands, {:.1}% without",
        100.0 * a,
        100.0 * b
    );
    assert!(with.eval.occlusion.frames > 30);
    assert!(a >= 0.95 && a >= b + 0.1, "with {a:.3}, without {b:.3}");
}

/// Two runs over a sequence in which the flow, the maps, the cuts and the bridges
/// all run give bit-identical poses.
#[test]
fn occlusion_stage_is_deterministic() {
    let scene = Scene::new(
        CameraProfile::TimeOfFlight,
        BodyShape::AVERAGE,
        Motion::ArmsCross,
    );
    let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
    let a = geoskel_tests::track_frames(&scene, &rendered, config(true));
    let b = geoskel_tests::track_frames(&scene, &rendered, config(true));
    assert!(a.flow_frames > 10);
    for (p, q) in a.poses.iter().zip(&b.poses) {
        let mut p = *p;
        let mut q = *q;
        p.timings = Default::default();
        q.timings = Default::default();
        assert!(p == q, "frame {}: {p:?}\n vs {q:?}", p.frame);
    }
}

/// Fists punching toward the camera at 10 fps on the graph of Eq. 1 alone (no
/// islands): the guard hand at the chin never parts from the head as a region of its
/// own, and the carried map's tip is what finds it. Both hands in the occluded
/// frames, with the carried tips and without them.
#[test]
fn carried_tips_find_both_fists_of_a_punch() {
    let scene = Scene::new(
        CameraProfile::TimeOfFlight,
        BodyShape::AVERAGE,
        Motion::Punch,
    );
    let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
    let with = geoskel_tests::track_frames(&scene, &rendered, config_no_islands(true));
    let mut no_tips = config_no_islands(true);
    no_tips.occlusion.carry_tip_band_m = 0.0;
    let without = geoskel_tests::track_frames(&scene, &rendered, no_tips);
    let (a, b) = (
        with.eval.occlusion.both_hands_rate(),
        without.eval.occlusion.both_hands_rate(),
    );
    println!(
        "punch, ToF, 1.75 m: both hands {:.1}% with carried tips, {:.1}% without",
        100.0 * a,
        100.0 * b
    );
    assert!(with.eval.occlusion.frames > 30);
    assert!(a >= 0.7 && a >= b + 0.4, "with {a:.3}, without {b:.3}");
}

/// Forearms crossed in front of the face, the right one in front (Kinect-class,
/// the 1.50 m and 1.75 m bodies): the hand behind is cut off its own forearm by the
/// one in front, and the islands' limb hints join it back to its own arm. Both
/// hands in at least 95% of the occluded frames with the hints, and at least 20
/// points fewer without them (the hand joined to the arm in front), both without the
/// hand lock (`landmarks.hand_lock_m`, on by default since session 19), which mends
/// the same swap at the labelling (with the lock and no hints: 97.9% for the 1.50 m
/// body); with both, as by default, at least 95% too.
#[test]
fn limb_hints_keep_the_hand_behind_crossed_forearms() {
    for body in [BodyShape::SHORT, BodyShape::AVERAGE] {
        let scene = Scene::new(CameraProfile::Kinect, body, Motion::ArmsCross);
        let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
        let both = geoskel_tests::track_frames(&scene, &rendered, config(true));
        assert!(
            both.eval.occlusion.both_hands_rate() >= 0.95,
            "{:.2} m, hints and lock: {:.3}",
            body.height_m,
            both.eval.occlusion.both_hands_rate()
        );
        let mut hints = config(true);
        hints.landmarks.hand_lock_m = 0.0;
        let with = geoskel_tests::track_frames(&scene, &rendered, hints.clone());
        let mut off = hints;
        off.graph.island_limb_hints = false;
        let without = geoskel_tests::track_frames(&scene, &rendered, off);
        let (a, b) = (
            with.eval.occlusion.both_hands_rate(),
            without.eval.occlusion.both_hands_rate(),
        );
        println!(
            "arms_cross, Kinect, {:.2} m: both hands {:.1}% with limb hints, {:.1}% without",
            body.height_m,
            100.0 * a,
            100.0 * b
        );
        assert!(with.eval.occlusion.frames > 80);
        assert!(a >= 0.95 && a >= b + 0.2, "with {a:.3}, without {b:.3}");
    }
}

/// The time-of-flight settings (`track --sensor tof`: the flying-pixel filter on) on
/// the hand passing in front of the body, three bodies: the joint error over the
/// sequence drops in every one (measured 42.2 / 45.6 / 50.6 mm with the default
/// settings, 38.7 / 39.9 / 44.8 mm with the sensor's), and the hands are found as
/// often.
#[test]
fn time_of_flight_settings_drop_the_flying_pixels() {
    use geoskel_core::Sensor;
    for body in BodyShape::ALL {
        let scene = Scene::new(CameraProfile::TimeOfFlight, body, Motion::HandFront);
        let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
        let plain = geoskel_tests::track_frames(&scene, &rendered, TrackerConfig::default());
        let tof = geoskel_tests::track_frames(
            &scene,
            &rendered,
            TrackerConfig::for_sensor(Sensor::TimeOfFlight),
        );
        let (a, b) = (plain.eval.mean_joint_error(), tof.eval.mean_joint_error());
        println!(
            "{body:?}: {:.1} mm default, {:.1} mm tof",
            1000.0 * a,
            1000.0 * b
        );
        assert!(
            b < a - 0.001,
            "{body:?}: {:.1} vs {:.1} mm",
            1000.0 * b,
            1000.0 * a
        );
        let (o, p) = (&tof.eval.occlusion, &plain.eval.occlusion);
        assert!(
            o.both_hands >= p.both_hands,
            "{body:?}: both hands {} vs {}",
            o.both_hands,
            p.both_hands
        );
    }
}

/// Forearms crossing in front of the face at 10 fps (time-of-flight settings),
/// three bodies: the hand lock (`landmarks.hand_lock_m`) keeps a crossed hand on the
/// candidate at its expected place, whose region joins the body on the other side
/// (through the other forearm). Measured: both hands in 23 / 19 / 24 of the 33 / 33
/// / 35 occluded frames with it, 13 / 20 / 19 without.
#[test]
fn the_hand_lock_keeps_crossed_hands_apart_at_10_fps() {
    use geoskel_core::Sensor;
    let (mut with, mut without, mut frames) = (0usize, 0usize, 0usize);
    for body in BodyShape::ALL {
        let scene = Scene::new(CameraProfile::TimeOfFlight, body, Motion::ArmsCross);
        let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
        let on = TrackerConfig::for_sensor(Sensor::TimeOfFlight);
        assert!(on.landmarks.hand_lock_m > 0.0);
        let mut off = on.clone();
        off.landmarks.hand_lock_m = 0.0;
        let a = geoskel_tests::track_frames(&scene, &rendered, on);
        let b = geoskel_tests::track_frames(&scene, &rendered, off);
        assert_eq!(a.eval.occlusion.frames, b.eval.occlusion.frames);
        println!(
            "{body:?}: both hands {} with the lock, {} without, of {}",
            a.eval.occlusion.both_hands, b.eval.occlusion.both_hands, a.eval.occlusion.frames
        );
        with += a.eval.occlusion.both_hands;
        without += b.eval.occlusion.both_hands;
        frames += a.eval.occlusion.frames;
    }
    assert!(frames > 90, "only {frames} occluded frames");
    assert!(
        with >= without + 10,
        "both hands {with} with the lock, {without} without, of {frames}"
    );
}
