//! The real Kinect recordings of ../shared/data (UTD-MHAD): every frame gives a pose
//! with a truthful state, no error, no panic. They do not start in a T-pose (the
//! people stand with their arms down): the tracker starts from the upright pose; the
//! body centre must be found in every frame with a person.

use geoskel_core::io::{Frame, Recording};
use geoskel_core::{Landmark, Pose, TrackState, Tracker, TrackerConfig};
use std::path::PathBuf;

/// `GEOSKEL_DATA`, else `../shared/data` beside the workspace (where CI puts it).
fn data_dir() -> PathBuf {
    std::env::var_os("GEOSKEL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"))
}

#[test]
fn every_real_recording_tracks_without_error() {
    let root = data_dir().join("utd_mhad");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (set GEOSKEL_DATA to the shared data folder)",
                root.display()
            )
        })
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("camera.json").exists())
        .collect();
    dirs.sort();
    assert!(
        dirs.len() >= 30,
        "expected the 32 UTD-MHAD recordings, found {}",
        dirs.len()
    );
    let mut frames_total = 0;
    let mut tracked = 0;
    for dir in &dirs {
        let rec = Recording::open(dir).unwrap();
        let mut tracker =
            Tracker::new(TrackerConfig::default(), *rec.camera(), rec.background()).unwrap();
        let mut frame = Frame::default();
        let mut pose = Pose::default();
        let mut with_center = 0;
        for i in 0..rec.len() {
            rec.read_frame(i, &mut frame).unwrap();
            tracker
                .track(&frame.depth, None, frame.stamp_ns, &mut pose)
                .unwrap();
            assert_eq!(pose.frame, i as u64);
            assert!(matches!(
                pose.state,
                TrackState::Calibrating | TrackState::Tracking | TrackState::Lost
            ));
            for p in pose.landmarks.iter().flatten() {
                assert!(
                    p.iter().all(|v| v.is_finite()),
                    "{}: frame {i}: non-finite landmark",
                    dir.display()
                );
            }
            if pose.state != TrackState::Tracking {
                assert!(pose.joints.is_none());
            } else {
                tracked += 1;
                let j = pose.joints.expect("a tracking pose has joints");
                assert!(j.iter().flatten().all(|v| v.is_finite()));
            }
            with_center += pose.landmark(Landmark::Center).is_some() as usize;
        }
        assert_eq!(
            with_center,
            rec.len(),
            "{}: body centre missing in some frames",
            dir.display()
        );
        frames_total += rec.len();
    }
    assert!(frames_total > 2000);
    // Started upright, without a T-pose (measured: 87.4% of 2,282 frames; the rest
    // is the 0.3 s hold at the start of each recording).
    let rate = tracked as f64 / frames_total as f64;
    println!(
        "tracked {tracked} of {frames_total} frames ({:.1}%)",
        100.0 * rate
    );
    assert!(rate > 0.8, "tracked only {:.1}%", 100.0 * rate);
}

/// Mean distance of the fitted joints against the SDK's, metres, and how many were
/// counted: the recording `name` tracked with `config`, and in every tracked frame
/// with ground truth the joints `pick` names for that frame's pose.
fn mean_joint_error(
    name: &str,
    config: TrackerConfig,
    pick: impl Fn(&Pose) -> Vec<usize>,
) -> (f64, usize) {
    use geoskel_core::io::GroundTruthReader;
    let dir = data_dir().join("utd_mhad").join(name);
    let rec = Recording::open(&dir).unwrap();
    let mut tracker = Tracker::new(config, *rec.camera(), rec.background()).unwrap();
    let mut gt = GroundTruthReader::open(&rec.groundtruth_path().unwrap()).unwrap();
    let (mut frame, mut pose) = (Frame::default(), Pose::default());
    let (mut sum, mut n) = (0.0f64, 0usize);
    for i in 0..rec.len() {
        rec.read_frame(i, &mut frame).unwrap();
        tracker
            .track(&frame.depth, None, frame.stamp_ns, &mut pose)
            .unwrap();
        let truth = gt.for_frame(i as u64).unwrap().and_then(|e| e.joints);
        let (Some(j), Some(t)) = (pose.joints, truth) else {
            continue;
        };
        for k in pick(&pose) {
            sum += (0..3)
                .map(|c| ((j[k][c] - t[k][c]) as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            n += 1;
        }
    }
    (sum / n.max(1) as f64, n)
}

/// Mean error of the fitted left hand against the SDK's over the tracked frames
/// without a left-hand landmark, metres, for the recording `name`.
fn idle_left_hand_error(name: &str, hang: f32) -> (f64, usize) {
    let mut config = TrackerConfig::default();
    config.fit.unobserved_hang_weight = hang;
    mean_joint_error(name, config, |pose| {
        if pose.landmark(Landmark::LeftHand).is_none() {
            vec![geoskel_core::pose::joint::LEFT_HAND]
        } else {
            vec![]
        }
    })
}

/// In these recordings the right hand acts and the left one hangs at the side,
/// joined to the body in the depth image: it gets no landmark, and the fit hangs
/// it from the shoulder (`fit.unobserved_hang_weight`) instead of letting it
/// swing with the fitted spine.
#[test]
fn an_unseen_idle_arm_hangs_at_the_side() {
    // Measured (session 22, along the silhouette, feet not carried): a9 51 vs 262
    // mm, a11 67 vs 249, a19 37 vs 228 (66-81 frames each; session 21: a9 84 vs 253,
    // a11 96 vs 222, a19 68 vs 189).
    for name in ["a9_s1_t1", "a11_s1_t1", "a19_s1_t1"] {
        let (with, n) = idle_left_hand_error(name, 0.1);
        let (without, _) = idle_left_hand_error(name, 0.0);
        println!(
            "{name}: idle left hand {:.0} mm with the hanging targets, {:.0} mm without ({n} frames)",
            1000.0 * with,
            1000.0 * without
        );
        assert!(
            n >= 40,
            "{name}: only {n} frames without a left-hand landmark"
        );
        assert!(with <= 0.12, "{name}: {:.0} mm", 1000.0 * with);
        assert!(
            without - with >= 0.08,
            "{name}: {:.0} vs {:.0} mm",
            1000.0 * with,
            1000.0 * without
        );
    }
}

/// Mean error of the fitted hands and elbows against the SDK's over the tracked
/// frames in which that arm has neither a hand nor an elbow landmark, metres, and
/// the number of joints counted, for the recording `name` with
/// `fit.hang_silhouette_weight` = `weight`.
fn idle_arm_error(name: &str, weight: f32) -> (f64, usize) {
    use geoskel_core::pose::joint;
    let mut config = TrackerConfig::default();
    config.fit.hang_silhouette_weight = weight;
    mean_joint_error(name, config, |pose| {
        [
            (
                Landmark::LeftHand,
                Landmark::LeftElbow,
                joint::LEFT_HAND,
                joint::LEFT_ELBOW,
            ),
            (
                Landmark::RightHand,
                Landmark::RightElbow,
                joint::RIGHT_HAND,
                joint::RIGHT_ELBOW,
            ),
        ]
        .into_iter()
        .filter(|&(h, e, _, _)| pose.landmark(h).is_none() && pose.landmark(e).is_none())
        .flat_map(|(_, _, jh, je)| [jh, je])
        .collect()
    })
}

/// An idle arm joined to the body hangs along the silhouette's side, not straight
/// below a fitted shoulder that the spine's lean can carry inward
/// (`fit.hang_silhouette_weight`): the hand and elbow targets at the person's
/// outermost foreground column at their rows, inward by the arm's radius.
#[test]
fn an_idle_arm_follows_the_silhouette() {
    // Measured (session 22), hands and elbows of unseen arms: a3 53 vs 78 mm,
    // a10 52 vs 87, a19 47 vs 78, a23 75 vs 113 (154-352 joints each).
    for name in ["a3_s1_t1", "a10_s1_t1", "a19_s1_t1", "a23_s1_t1"] {
        let (with, n) = idle_arm_error(name, 0.1);
        let (without, _) = idle_arm_error(name, 0.0);
        println!(
            "{name}: idle arms {:.0} mm along the silhouette, {:.0} mm below the shoulder ({n} joints)",
            1000.0 * with,
            1000.0 * without
        );
        assert!(n >= 80, "{name}: only {n} idle arm joints");
        assert!(
            without - with >= 0.02,
            "{name}: {:.0} vs {:.0} mm",
            1000.0 * with,
            1000.0 * without
        );
    }
}

/// Mean error of the fitted feet and knees against the SDK's over all tracked
/// frames, metres, for the recording `name` with `occlusion.carry_feet` = `carry`.
fn legs_error(name: &str, carry: bool) -> (f64, usize) {
    use geoskel_core::pose::joint;
    let mut config = TrackerConfig::default();
    config.occlusion.carry_feet = carry;
    mean_joint_error(name, config, |_| {
        vec![
            joint::LEFT_FOOT,
            joint::RIGHT_FOOT,
            joint::LEFT_KNEE,
            joint::RIGHT_KNEE,
        ]
    })
}

/// The flow stage carries lost hands only (`occlusion.carry_feet` off): a foot
/// lost with the feet together or behind the other leg, carried by the depth's
/// flow, was found again on the floor behind the shoe.
#[test]
fn lost_feet_are_not_carried_onto_the_floor() {
    // Measured (session 22), feet and knees: a3 59 vs 104 mm, a23 58 vs 86, a27
    // 74 vs 94, a6 76 vs 101 (with the carried feet; 272-400 joints each).
    for name in ["a3_s1_t1", "a23_s1_t1", "a27_s1_t1", "a6_s1_t1"] {
        let (off, n) = legs_error(name, false);
        let (on, _) = legs_error(name, true);
        println!(
            "{name}: feet and knees {:.0} mm with hands only carried, {:.0} mm with feet carried too ({n} joints)",
            1000.0 * off,
            1000.0 * on
        );
        assert!(n >= 200, "{name}: only {n} leg joints");
        assert!(
            on - off >= 0.015,
            "{name}: {:.0} vs {:.0} mm",
            1000.0 * off,
            1000.0 * on
        );
    }
}

/// Mean error of the fitted feet against the SDK's ankles over the tracked frames in
/// which that leg has neither a foot nor a knee landmark, metres, and the number of
/// such (frame, foot) pairs, for the recording `name` with
/// `fit.unobserved_foot_weight` = `weight`.
fn unseen_foot_error(name: &str, weight: f32) -> (f64, usize) {
    feet_error(name, weight, true, true)
}

/// Mean error of the fitted feet against the SDK's ankles, metres, and the number of
/// (frame, foot) pairs counted: over the frames in which that leg has neither a foot
/// nor a knee landmark when `unseen_only`, else over all tracked frames.
fn feet_error(name: &str, weight: f32, on_shank: bool, unseen_only: bool) -> (f64, usize) {
    use geoskel_core::pose::joint;
    let mut config = TrackerConfig::default();
    config.fit.unobserved_foot_weight = weight;
    config.fit.ankle_on_shank = on_shank;
    mean_joint_error(name, config, |pose| {
        [
            (Landmark::LeftFoot, Landmark::LeftKnee, joint::LEFT_FOOT),
            (Landmark::RightFoot, Landmark::RightKnee, joint::RIGHT_FOOT),
        ]
        .into_iter()
        .filter(|&(foot, knee, _)| {
            !unseen_only || pose.landmark(foot).is_none() && pose.landmark(knee).is_none()
        })
        .map(|(_, _, k)| k)
        .collect()
    })
}

/// With the feet together both legs make one region and one foot goes unseen; the
/// fit holds that leg at its last fitted foot and knee
/// (`fit.unobserved_foot_weight`) instead of letting it swing with the pelvis.
#[test]
fn an_unseen_foot_stays_planted() {
    // Measured (session 22, feet not carried): a9 76 vs 438 mm, a13 53 vs 136, a14
    // 67 vs 172, a19 56 vs 258, a22 70 vs 282 (60-86 foot-frames each; session 21,
    // feet carried: a9 71 vs 200, a13 94 vs 166, a14 97 vs 159, a19 77 vs 277, a22
    // 113 vs 173, 28-50 foot-frames).
    for name in [
        "a9_s1_t1",
        "a13_s1_t1",
        "a14_s1_t1",
        "a19_s1_t1",
        "a22_s1_t1",
    ] {
        let (with, n) = unseen_foot_error(name, 0.3);
        let (without, _) = unseen_foot_error(name, 0.0);
        println!(
            "{name}: unseen feet {:.0} mm planted, {:.0} mm without ({n} foot-frames)",
            1000.0 * with,
            1000.0 * without
        );
        assert!(n >= 15, "{name}: only {n} unseen foot-frames");
        assert!(with <= 0.13, "{name}: {:.0} mm", 1000.0 * with);
        assert!(
            without - with >= 0.04,
            "{name}: {:.0} vs {:.0} mm",
            1000.0 * with,
            1000.0 * without
        );
    }
}

/// The ankle target on the shank's axis (`fit.ankle_on_shank`) instead of below
/// the foot's farthest point, which flips between toe and heel on these feet.
#[test]
fn the_ankle_follows_the_shank() {
    // Measured (session 22, feet not carried): a9 65 vs 111 mm, a10 69 vs 102, a13
    // 54 vs 84, a18 56 vs 85 (session 21: a9 82 vs 121, a10 83 vs 103, a13 71 vs 89,
    // a18 87 vs 118).
    let (mut on, mut off) = (0.0, 0.0);
    for name in ["a9_s1_t1", "a10_s1_t1", "a13_s1_t1", "a18_s1_t1"] {
        let (a, n) = feet_error(name, 0.3, true, false);
        let (b, _) = feet_error(name, 0.3, false, false);
        println!(
            "{name}: feet {:.0} mm on the shank, {:.0} mm below the tip ({n} foot-frames)",
            1000.0 * a,
            1000.0 * b
        );
        on += a / 4.0;
        off += b / 4.0;
    }
    assert!(
        off - on >= 0.015,
        "feet {:.0} mm on the shank, {:.0} below the tip",
        1000.0 * on,
        1000.0 * off
    );
}

/// Tracked frames and mean joint error (16 joints, metres, against the SDK's) of
/// the recording `name`, and how often the tracker measured the person again.
fn recording_error(name: &str, config: TrackerConfig) -> (usize, usize, f64, u64) {
    use geoskel_core::io::GroundTruthReader;
    let dir = data_dir().join("utd_mhad").join(name);
    let rec = Recording::open(&dir).unwrap();
    let mut tracker = Tracker::new(config, *rec.camera(), rec.background()).unwrap();
    let mut gt = GroundTruthReader::open(&rec.groundtruth_path().unwrap()).unwrap();
    let (mut frame, mut pose) = (Frame::default(), Pose::default());
    let (mut sum, mut n, mut tracked) = (0.0f64, 0usize, 0usize);
    for i in 0..rec.len() {
        rec.read_frame(i, &mut frame).unwrap();
        tracker
            .track(&frame.depth, None, frame.stamp_ns, &mut pose)
            .unwrap();
        tracked += (pose.state == TrackState::Tracking) as usize;
        let truth = gt.for_frame(i as u64).unwrap().and_then(|e| e.joints);
        if let (Some(j), Some(t)) = (pose.joints, truth) {
            for k in 0..16 {
                sum += (0..3)
                    .map(|c| ((j[k][c] - t[k][c]) as f64).powi(2))
                    .sum::<f64>()
                    .sqrt();
            }
            n += 16;
        }
    }
    (rec.len(), tracked, sum / n.max(1) as f64, tracker.regrown())
}

/// UTD-MHAD's "sit to stand": the person is seated in the first frames, and the
/// upright start measures the seated height (about 1.1 m head to ankles instead of
/// 1.5). Standing, the small model cannot reach; the fit fails and the person is
/// lost. Seen upright again and taller than measured by more than
/// `calibration.regrow_ratio`, the person is measured again instead of resumed.
#[test]
fn a_person_measured_seated_is_measured_again_standing() {
    // Measured (session 19, with the pelvis depth and the hand lock): a24_s1
    // 98.8 mm, 98.0% tracked (275 mm, 84% without); a24_s5 126.6 mm, 96.2% (236 mm,
    // 87%). Session 17: 119.0 / 124.7 mm.
    for name in ["a24_s1_t1", "a24_s5_t2"] {
        let (frames, tracked, with, regrown) = recording_error(name, TrackerConfig::default());
        let mut off = TrackerConfig::default();
        off.calibration.regrow_ratio = 0.0;
        let (_, tracked_off, without, regrown_off) = recording_error(name, off);
        println!(
            "{name}: measured again {regrown} times; {tracked} / {frames} frames tracked, {:.0} mm (without: {tracked_off}, {:.0} mm)",
            1000.0 * with,
            1000.0 * without
        );
        assert_eq!(regrown_off, 0);
        assert!(regrown >= 1, "{name}: never measured again");
        assert!(
            tracked as f64 >= 0.95 * frames as f64,
            "{name}: tracked {tracked} of {frames}"
        );
        assert!(with <= 0.14, "{name}: {:.0} mm", 1000.0 * with);
        assert!(
            without - with >= 0.08,
            "{name}: {:.0} vs {:.0} mm",
            1000.0 * with,
            1000.0 * without
        );
    }
}

/// UTD-MHAD's "swipe left": the right hand sweeps across the body to the person's
/// left. Its region then joins the body left of the midline and pays the side
/// penalty; without the hand lock (`landmarks.hand_lock_m`) the left hand's label
/// took it (the left hand, unseen at the hip, had no region of its own) and the fit
/// raised the left arm. Counted: hand labels within 0.15 m of the *other* hand of
/// the SDK's skeleton and more than 0.25 m from their own. Measured: 0 with the
/// lock, 7 without (of about 25 labels).
#[test]
fn a_hand_swept_across_the_body_keeps_its_label() {
    use geoskel_core::io::GroundTruthReader;
    let swapped = |config: TrackerConfig| {
        let dir = data_dir().join("utd_mhad").join("a1_s1_t1");
        let rec = Recording::open(&dir).unwrap();
        let mut tracker = Tracker::new(config, *rec.camera(), rec.background()).unwrap();
        let mut gt = GroundTruthReader::open(&rec.groundtruth_path().unwrap()).unwrap();
        let (mut frame, mut pose) = (Frame::default(), Pose::default());
        let d =
            |a: [f32; 3], b: [f32; 3]| (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f32>().sqrt();
        let mut n = 0;
        for i in 0..rec.len() {
            rec.read_frame(i, &mut frame).unwrap();
            tracker
                .track(&frame.depth, None, frame.stamp_ns, &mut pose)
                .unwrap();
            let Some(t) = gt.for_frame(i as u64).unwrap().and_then(|e| e.joints) else {
                continue;
            };
            use geoskel_core::pose::joint;
            for (l, own, other) in [
                (Landmark::LeftHand, joint::LEFT_HAND, joint::RIGHT_HAND),
                (Landmark::RightHand, joint::RIGHT_HAND, joint::LEFT_HAND),
            ] {
                if let Some(p) = pose.landmarks[l as usize] {
                    n += (d(p, t[other]) < 0.15 && d(p, t[own]) > 0.25) as usize;
                }
            }
        }
        n
    };
    let on = TrackerConfig::default();
    assert!(on.landmarks.hand_lock_m > 0.0);
    let mut off = on.clone();
    off.landmarks.hand_lock_m = 0.0;
    let (a, b) = (swapped(on), swapped(off));
    println!("a1_s1_t1: {a} swapped hand labels with the hand lock, {b} without");
    assert!(a <= 1 && b >= a + 4, "{a} with the lock, {b} without");
}

/// Mean error of the fitted head, neck and shoulders against the SDK's over all
/// tracked frames, metres, for the recording `name`, with or without the head's
/// and the shoulders' depths from the surface seen at their pixels
/// (`fit.head_depth`, `fit.shoulder_depth_weight`).
fn upper_body_error(name: &str, surface_depths: bool) -> (f64, usize) {
    use geoskel_core::pose::joint;
    let mut config = TrackerConfig::default();
    if !surface_depths {
        config.fit.head_depth = 0.0;
        config.fit.shoulder_depth_weight = 0.0;
    }
    mean_joint_error(name, config, |_| {
        vec![
            joint::HEAD,
            joint::NECK,
            joint::LEFT_SHOULDER,
            joint::RIGHT_SHOULDER,
        ]
    })
}

/// The head's centre behind the face and each shoulder behind the surface seen at
/// its pixel: before session 23 the head's depth came from its top, which the
/// structured-light sensor reports at the face's depth (the top lies on the
/// silhouette's edge), and nothing held the shoulders' depth; the fitted shoulders
/// lay 4–16 mm behind the surface (the SDK's 72–79 mm).
#[test]
fn the_head_and_shoulders_sit_behind_the_surface() {
    // Measured (session 23), head, neck and shoulders: a3 81 vs 108 mm, a10 81 vs
    // 100, a19 77 vs 92, a27 112 vs 120, a5 81 vs 98 (272-400 joints each).
    for name in [
        "a3_s1_t1",
        "a10_s1_t1",
        "a19_s1_t1",
        "a27_s1_t1",
        "a5_s1_t1",
    ] {
        let (with, n) = upper_body_error(name, true);
        let (without, _) = upper_body_error(name, false);
        println!(
            "{name}: head, neck and shoulders {:.0} mm with their depths from the surface, {:.0} mm without ({n} joints)",
            1000.0 * with,
            1000.0 * without
        );
        assert!(n >= 150, "{name}: only {n} joints");
        assert!(
            without - with >= 0.005,
            "{name}: {:.0} vs {:.0} mm",
            1000.0 * with,
            1000.0 * without
        );
    }
}
