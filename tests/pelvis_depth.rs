//! The pelvis's depth behind the visible surface at the centre point
//! (`fit.pelvis_depth`, `fit.pelvis_depth_weight`): without it nothing in the fit
//! holds the pelvis's depth but the legs, whose targets (the feet's tips on the floor,
//! the knees' sections) let it drift back; the whole torso pitched.

use geoskel_core::pose::joint;
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::TrackerConfig;

/// Over the tracked frames: the pelvis's mean error, and its mean signed error along
/// the viewing ray (positive: too deep), millimetres.
fn pelvis_errors(scene: &Scene, config: TrackerConfig) -> (f64, f64) {
    let frames = geoskel_tests::render_all(scene, scene.default_frames());
    let r = geoskel_tests::track_frames(scene, &frames, config);
    let (mut err, mut along, mut n) = (0.0f64, 0.0f64, 0usize);
    for (p, f) in r.poses.iter().zip(&frames) {
        let (Some(j), Some(sk)) = (p.joints, f.skeleton.as_ref()) else {
            continue;
        };
        let (a, t) = (j[joint::PELVIS], sk.joints[joint::PELVIS]);
        let d: [f64; 3] = std::array::from_fn(|c| (a[c] - t[c]) as f64);
        let len = t.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        err += d.iter().map(|v| v * v).sum::<f64>().sqrt();
        along += (0..3).map(|c| d[c] * t[c] as f64 / len).sum::<f64>();
        n += 1;
    }
    assert!(n > 0, "{:?}: no tracked frame", scene.motion);
    (1000.0 * err / n as f64, 1000.0 * along / n as f64)
}

#[test]
fn the_pelvis_sits_at_its_depth_behind_the_belly() {
    for (profile, motion) in [
        // (Kinect Wave until session 23: the shoulders' depth behind the surface
        // now holds the torso there, 14.7 mm with against 15.3 mm without.)
        (CameraProfile::Kinect, Motion::Squat),
        (CameraProfile::Kinect, Motion::StepSideways),
        (CameraProfile::TimeOfFlight, Motion::Squat),
    ] {
        let scene = Scene::new(profile, BodyShape::AVERAGE, motion);
        let mut off = TrackerConfig::for_sensor(profile.sensor());
        off.fit.pelvis_depth_weight = 0.0;
        let (e_on, z_on) = pelvis_errors(&scene, TrackerConfig::for_sensor(profile.sensor()));
        let (e_off, z_off) = pelvis_errors(&scene, off);
        println!(
            "{profile:?} {motion:?}: pelvis {e_on:.1} mm, {z_on:+.1} mm along the ray \
             (without: {e_off:.1} mm, {z_off:+.1} mm)"
        );
        assert!(
            z_on.abs() <= 15.0,
            "{motion:?}: the pelvis {z_on:+.1} mm deep"
        );
        assert!(
            e_on <= e_off - 5.0,
            "{motion:?}: pelvis {e_on:.1} mm against {e_off:.1} mm without"
        );
    }
}
