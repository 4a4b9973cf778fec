//! Accuracy on the synthetic recordings without occlusion, both camera profiles and
//! three body sizes: head, hands and feet found and correctly labelled (within 60 mm of
//! their own true extremity point) in at least 98% of the frames after calibration,
//! over each profile's recordings, and in at least 95% of every single recording; the
//! fitted skeleton's mean error over the 16 joints at most 45 mm (Kinect) or 60 mm
//! (time of flight), per recording and overall.

use geoskel_core::eval::Evaluator;
use geoskel_core::pose::PRIMARY;
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::{Pose, TrackState, Tracker, TrackerConfig, LANDMARK_NAMES};
use geoskel_tests::{render_all, run_scene};

fn check_profile(profile: CameraProfile) {
    let bar_m = match profile {
        CameraProfile::Kinect => 0.045,
        CameraProfile::TimeOfFlight => 0.060,
    };
    let (mut joint_sum, mut joint_n) = (0.0f64, 0usize);
    let mut hits = [0usize; 5];
    let mut frames = [0usize; 5];
    let mut report = String::new();
    for body in BodyShape::ALL {
        for motion in Motion::UNOCCLUDED {
            let scene = Scene::new(profile, body, motion);
            let r = run_scene(&scene);
            let e: &Evaluator = &r.eval;
            assert!(
                e.after_calibration > 0,
                "{profile:?} {body:?} {motion:?}: never calibrated"
            );
            let first = r
                .poses
                .iter()
                .position(|p| p.state == TrackState::Tracking)
                .unwrap();
            assert!(
                r.poses[first..]
                    .iter()
                    .all(|p| p.state == TrackState::Tracking),
                "{profile:?} {body:?} {motion:?}: lost the person"
            );
            let je = e.mean_joint_error();
            report.push_str(&format!(
                "{profile:?} {:.2} {motion:?} joints: {:.1} mm\n",
                body.height_m,
                1000.0 * je
            ));
            assert!(
                je <= bar_m,
                "{profile:?} {:.2} m {motion:?}: mean joint error {:.1} mm\n{}",
                body.height_m,
                1000.0 * je,
                e.joint_table()
            );
            joint_sum += e.joint_err_sum.iter().sum::<f64>();
            joint_n += 16 * e.joint_frames;
            for (i, l) in PRIMARY.iter().enumerate() {
                let s = &e.landmarks[*l as usize];
                hits[i] += s.hits;
                frames[i] += s.frames;
                report.push_str(&format!(
                    "{:?} {:.2} {:?} {}: {:.1}%\n",
                    profile,
                    body.height_m,
                    motion,
                    LANDMARK_NAMES[*l as usize],
                    100.0 * s.hit_rate()
                ));
                assert!(
                    s.hit_rate() >= 0.95,
                    "{profile:?} {:.2} m {motion:?} {}: {:.1}% within 60 mm\n{}",
                    body.height_m,
                    LANDMARK_NAMES[*l as usize],
                    100.0 * s.hit_rate(),
                    e.table()
                );
            }
        }
    }
    let overall = joint_sum / joint_n as f64;
    println!(
        "{profile:?} mean joint error {:.1} mm over {} joint positions",
        1000.0 * overall,
        joint_n
    );
    assert!(
        overall <= bar_m,
        "{profile:?}: mean joint error {:.1} mm\n{report}",
        1000.0 * overall
    );
    for (i, l) in PRIMARY.iter().enumerate() {
        let rate = hits[i] as f64 / frames[i] as f64;
        println!(
            "{profile:?} {}: {:.2}% of {} frames",
            LANDMARK_NAMES[*l as usize],
            100.0 * rate,
            frames[i]
        );
        assert!(
            rate >= 0.98,
            "{profile:?} {}: {:.2}% within 60 mm\n{report}",
            LANDMARK_NAMES[*l as usize],
            100.0 * rate
        );
    }
}

#[test]
fn kinect_landmarks_without_occlusion() {
    check_profile(CameraProfile::Kinect);
}

#[test]
fn tof_landmarks_without_occlusion() {
    check_profile(CameraProfile::TimeOfFlight);
}

/// A hand that vanishes for a while (its forearm erased from the depth, as a dropout
/// or the image border would) gets its own label back when it returns, and the other
/// labels never swap meanwhile.
#[test]
fn labels_survive_a_vanishing_hand() {
    let scene = Scene::new(
        CameraProfile::TimeOfFlight,
        BodyShape::AVERAGE,
        Motion::Wave,
    );
    let k = scene.profile.intrinsics();
    let proj = k.projection();
    let frames = render_all(&scene, scene.default_frames());
    let bg = scene.render_background();
    let mut tracker = Tracker::new(TrackerConfig::default(), k, Some(&bg.depth)).unwrap();
    let mut pose = Pose::default();
    let (gone_from, gone_to) = (22, 30);
    let (mut back_ok, mut back_frames) = (0, 0);
    for (i, f) in frames.iter().enumerate() {
        let sk = f.skeleton.as_ref().unwrap();
        let mut depth = f.depth.clone();
        if (gone_from..gone_to).contains(&i) {
            // Erase everything within 0.32 m of the left hand tip.
            let tip = sk.extremities[1];
            for (j, d) in depth.iter_mut().enumerate() {
                let (u, v) = ((j % k.width as usize) as f32, (j / k.width as usize) as f32);
                let p = proj.camera_from_pixel(u, v, *d as f32 * 0.001);
                let dd =
                    ((p[0] - tip[0]).powi(2) + (p[1] - tip[1]).powi(2) + (p[2] - tip[2]).powi(2))
                        .sqrt();
                if dd < 0.32 {
                    *d = 0;
                }
            }
        }
        tracker
            .track(&depth, None, (i as f64 * 1e8) as i64, &mut pose)
            .unwrap();
        if pose.state != TrackState::Tracking {
            continue;
        }
        let err = |l: usize| {
            pose.landmarks[PRIMARY[l] as usize].map(|p| {
                let t = sk.extremities[l];
                ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)).sqrt()
            })
        };
        // Nearest true extremity of each reported landmark: its own, if labelled right.
        let nearest = |l: usize| {
            pose.landmarks[PRIMARY[l] as usize].map(|p| {
                (0..5)
                    .min_by(|&a, &b| {
                        let d = |t: [f32; 3]| {
                            (p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)
                        };
                        d(sk.extremities[a]).total_cmp(&d(sk.extremities[b]))
                    })
                    .unwrap()
            })
        };
        if (gone_from..gone_to).contains(&i) {
            // The erased hand is not reported somewhere else, the others stay put.
            if let Some(e) = err(1) {
                assert!(
                    e < 0.4,
                    "frame {i}: left hand reported {e} m away while erased"
                );
            }
            for l in [0, 2, 3, 4] {
                assert!(
                    err(l).is_some_and(|e| e < 0.15) && nearest(l) == Some(l),
                    "frame {i}: landmark {l} lost or swapped while the left hand was gone"
                );
            }
        } else if i > gone_to {
            for l in 0..5 {
                assert!(
                    nearest(l).is_none_or(|n| n == l),
                    "frame {i}: landmark {l} swapped after the hand came back"
                );
            }
            back_frames += 1;
            back_ok += err(1).is_some_and(|e| e < 0.06) as usize;
        }
    }
    assert!(
        back_frames >= 20,
        "only {back_frames} frames after the hand came back"
    );
    assert!(
        back_ok as f64 >= 0.95 * back_frames as f64,
        "left hand within 60 mm in {back_ok} of {back_frames} frames after it came back"
    );
}
