//! The self-occlusion stage (Section 3.6) on the synthetic sequences: what it buys
//! over the same tracker without it, and that it stays deterministic.

use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::TrackerConfig;

fn config(flow: bool) -> TrackerConfig {
    let mut c = TrackerConfig::default();
    c.occlusion.enabled = flow;
    c
}

/// A hand passing in front of the body, time-of-flight profile, three bodies: the
/// frames in which both hands are found (within 60 mm of their tips) while one is in
/// front of the body, with the flow stage and without.
#[test]
fn flow_finds_hands_in_front_of_the_body() {
    let (mut on, mut off, mut frames) = (0usize, 0usize, 0usize);
    for body in BodyShape::ALL {
        let scene = Scene::new(CameraProfile::TimeOfFlight, body, Motion::HandFront);
        let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
        let with = geoskel_tests::track_frames(&scene, &rendered, config(true));
        let without = geoskel_tests::track_frames(&scene, &rendered, config(false));
        assert!(with.flow_frames > 0, "{body:?}: the flow never ran");
        assert_eq!(without.flow_frames, 0);
        assert_eq!(with.eval.occlusion.frames, without.eval.occlusion.frames);
        frames += with.eval.occlusion.frames;
        on += with.eval.occlusion.both_hands;
        off += without.eval.occlusion.both_hands;
        println!(
            "{:.2} m: both hands in {} / {} occluded frames with flow, {} without",
            body.height_m,
            with.eval.occlusion.both_hands,
            with.eval.occlusion.frames,
            without.eval.occlusion.both_hands
        );
    }
    assert!(frames > 100, "only {frames} occluded frames");
    let (r_on, r_off) = (on as f64 / frames as f64, off as f64 / frames as f64);
    println!(
        "both hands: {:.1}% with flow, {:.1}% without",
        100.0 * r_on,
        100.0 * r_off
    );
    assert!(
        r_on >= r_off + 0.3 && r_on >= 0.8,
        "with flow {r_on:.3}, without {r_off:.3}"
    );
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

/// Fists punching toward the camera at 10 fps: the guard hand at the chin never parts
/// from the head as a region of its own, and the carried map's tip is what finds it.
/// Both hands in the occluded frames, with the carried tips and without them.
#[test]
fn carried_tips_find_both_fists_of_a_punch() {
    let scene = Scene::new(
        CameraProfile::TimeOfFlight,
        BodyShape::AVERAGE,
        Motion::Punch,
    );
    let rendered = geoskel_tests::render_all(&scene, scene.default_frames());
    let with = geoskel_tests::track_frames(&scene, &rendered, config(true));
    let mut no_tips = config(true);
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
