//! Starts without a T-pose and recovery after the person leaves, on synthetic
//! sequences with ground truth (issue 5): the fraction of frames tracked, the time
//! to recover and the joint error.

use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::{Pose, TrackState, Tracker, TrackerConfig};

struct Run {
    frames: usize,
    /// Frames in view (the person present).
    present: usize,
    /// Of those, tracked.
    tracked: usize,
    /// Mean joint error over tracked frames, metres.
    joint_err: f64,
    /// Frames from the person's return to the first tracking frame.
    recover_frames: Option<usize>,
    /// Tracking frames while the person was away (must be none).
    tracked_absent: usize,
    /// Mean joint error over the tracked frames after the return, metres.
    joint_err_after: f64,
    /// Per frame, the mean joint error when tracked, metres.
    per_frame: Vec<Option<f64>>,
}

impl Run {
    /// Mean joint error over the tracked frames from frame `from` on, and how many.
    fn error_from(&self, from: usize) -> (f64, usize) {
        let v: Vec<f64> = self.per_frame[from..].iter().flatten().copied().collect();
        (v.iter().sum::<f64>() / v.len().max(1) as f64, v.len())
    }
}

fn run(scene: &Scene, seconds: f32) -> Run {
    run_with(scene, seconds, TrackerConfig::default()).0
}

/// [`run`] with `config`; also how often the tracker measured the person again.
fn run_with(scene: &Scene, seconds: f32, config: TrackerConfig) -> (Run, u64) {
    let k = scene.profile.intrinsics();
    let n = (seconds as f64 * k.fps).round() as usize;
    let bg = scene.render_background();
    let mut t = Tracker::new(config, k, Some(&bg.depth)).unwrap();
    let mut pose = Pose::default();
    let mut r = Run {
        frames: n,
        present: 0,
        tracked: 0,
        joint_err: 0.0,
        recover_frames: None,
        tracked_absent: 0,
        joint_err_after: 0.0,
        per_frame: vec![None; n],
    };
    let (mut err_a, mut err_an) = (0.0f64, 0usize);
    let (mut err, mut err_n) = (0.0f64, 0usize);
    let mut returned_at = None;
    let mut was_present = true;
    for i in 0..n {
        let f = scene.render(i);
        t.track(
            &f.depth,
            Some(f.intensity_view()),
            (i as f64 * 1e9 / k.fps) as i64,
            &mut pose,
        )
        .unwrap();
        let present = scene.present(i);
        if present && !was_present {
            returned_at = Some(i);
        }
        was_present = present;
        let tracking = pose.state == TrackState::Tracking;
        if std::env::var_os("GEOSKEL_VERBOSE").is_some() {
            if let (Some(sk), Some(j)) = (f.skeleton.as_ref(), pose.joints) {
                let e: Vec<i32> = (0..16)
                    .map(|q| {
                        let (a, b) = (j[q], sk.joints[q]);
                        (1000.0
                            * ((a[0] - b[0]).powi(2)
                                + (a[1] - b[1]).powi(2)
                                + (a[2] - b[2]).powi(2))
                            .sqrt()) as i32
                    })
                    .collect();
                let lm: String = pose
                    .landmarks
                    .iter()
                    .map(|l| if l.is_some() { 'x' } else { '.' })
                    .collect();
                println!("{i} {} {lm} {e:?}", pose.state.as_str());
            } else {
                println!("{i} {}", pose.state.as_str());
            }
        }
        if !present {
            r.tracked_absent += tracking as usize;
            continue;
        }
        r.present += 1;
        if tracking {
            r.tracked += 1;
            if let (Some(ret), None) = (returned_at, r.recover_frames) {
                r.recover_frames = Some(i - ret);
            }
            let sk = f.skeleton.as_ref().unwrap();
            let j = pose.joints.unwrap();
            let before = err;
            for (a, b) in j.iter().zip(&sk.joints) {
                let e = (((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                    as f64)
                    .sqrt();
                err += e;
                if returned_at.is_some() {
                    err_a += e;
                    err_an += 1;
                }
            }
            err_n += 16;
            r.per_frame[i] = Some((err - before) / 16.0);
        }
    }
    r.joint_err = err / err_n.max(1) as f64;
    r.joint_err_after = err_a / err_an.max(1) as f64;
    (r, t.regrown())
}

/// Standing with the arms down at the start, then the scripted motion: tracking
/// starts from the upright pose, both camera profiles' ToF, three bodies.
#[test]
fn starts_without_a_t_pose() {
    let (mut present, mut tracked, mut err, mut runs) = (0, 0, 0.0, 0);
    for body in BodyShape::ALL {
        for motion in [Motion::Wave, Motion::StepSideways, Motion::Squat] {
            let mut scene = Scene::new(CameraProfile::TimeOfFlight, body, motion);
            scene.start_upright = true;
            let r = run(&scene, 6.0);
            println!(
                "upright start, ToF, {:.2} m {}: tracked {} / {} frames, joint error {:.1} mm",
                body.height_m,
                motion.name(),
                r.tracked,
                r.present,
                1000.0 * r.joint_err
            );
            assert!(
                r.tracked as f64 >= 0.9 * r.present as f64,
                "{}",
                motion.name()
            );
            present += r.present;
            tracked += r.tracked;
            err += r.joint_err;
            runs += 1;
        }
    }
    let err = err / runs as f64;
    println!(
        "upright starts: tracked {:.1}% of frames, mean joint error {:.1} mm",
        100.0 * tracked as f64 / present as f64,
        1000.0 * err
    );
    assert!(err < 0.09, "mean joint error {:.1} mm", 1000.0 * err);
}

/// The person walks out of view for a second and comes back: never `tracking`
/// while away, tracking again within a second of the return.
#[test]
fn recovers_when_the_person_comes_back() {
    for (profile, upright) in [
        (CameraProfile::TimeOfFlight, false),
        (CameraProfile::TimeOfFlight, true),
    ] {
        let mut scene = Scene::new(profile, BodyShape::AVERAGE, Motion::Wave);
        scene.start_upright = upright;
        scene.absent_s = Some((2.5, 3.5));
        let r = run(&scene, 6.0);
        let fps = profile.intrinsics().fps;
        println!(
            "{} leave and return ({} start): tracked {} / {} frames in view, recovered after {:?} frames, joint error {:.1} mm ({:.1} mm after the return)",
            profile.name(),
            if upright { "upright" } else { "T-pose" },
            r.tracked,
            r.present,
            r.recover_frames,
            1000.0 * r.joint_err,
            1000.0 * r.joint_err_after
        );
        assert_eq!(r.tracked_absent, 0, "tracking an empty room");
        let rec = r.recover_frames.expect("never recovered");
        assert!((rec as f64) < fps, "recovered after {rec} frames");
        // (Measured: 53 / 56 mm after the return, 26–37 mm before it.)
        assert!(
            r.joint_err_after < 0.08,
            "{:.1} mm after the return",
            1000.0 * r.joint_err_after
        );
        assert!(r.frames > r.present);
    }
}

/// Two people in view: the one nearest the image centre is tracked, the other
/// (1.3 m to the side, stepping about) ignored; the poses match those of the first
/// person alone.
#[test]
fn tracks_the_person_nearest_the_centre_of_two() {
    use geoskel_core::synth::IntensityImage;
    let profile = CameraProfile::TimeOfFlight;
    let k = profile.intrinsics();
    let main = Scene::new(profile, BodyShape::AVERAGE, Motion::Wave);
    let mut other = Scene::new(profile, BodyShape::TALL, Motion::StepSideways);
    other.x_m = -1.3;
    other.distance_m = main.distance_m + 0.6;
    let bg = main.render_background();
    let cfg = TrackerConfig::default();
    let mut alone = Tracker::new(cfg.clone(), k, Some(&bg.depth)).unwrap();
    let mut both = Tracker::new(cfg.clone(), k, Some(&bg.depth)).unwrap();
    let mut no_select = {
        let mut c = cfg.clone();
        c.person.enabled = false;
        Tracker::new(c, k, Some(&bg.depth)).unwrap()
    };
    let (mut pa, mut pb, mut pc) = (Pose::default(), Pose::default(), Pose::default());
    let (mut diff, mut n, mut both_tracked, mut err_no_select) = (0.0f64, 0usize, 0usize, 0.0f64);
    let frames = 50;
    for i in 0..frames {
        let a = main.render(i);
        let b = other.render(i);
        // The nearer surface of the two renders, pixel by pixel.
        let mut depth = a.depth.clone();
        let mut inten = a.intensity.clone();
        for j in 0..depth.len() {
            let (da, db) = (a.depth[j], b.depth[j]);
            if db != 0 && (da == 0 || db < da) {
                depth[j] = db;
                if let (IntensityImage::Gray16(x), IntensityImage::Gray16(y)) =
                    (&mut inten, &b.intensity)
                {
                    x[j] = y[j];
                }
            }
        }
        let composite = geoskel_core::synth::RenderedFrame {
            depth,
            intensity: inten,
            ..a.clone()
        };
        let stamp = (i as f64 * 1e9 / k.fps) as i64;
        alone
            .track(&a.depth, Some(a.intensity_view()), stamp, &mut pa)
            .unwrap();
        both.track(
            &composite.depth,
            Some(composite.intensity_view()),
            stamp,
            &mut pb,
        )
        .unwrap();
        no_select
            .track(
                &composite.depth,
                Some(composite.intensity_view()),
                stamp,
                &mut pc,
            )
            .unwrap();
        if let (Some(ja), Some(jb)) = (pa.joints, pb.joints) {
            both_tracked += 1;
            for (x, y) in ja.iter().zip(&jb) {
                diff += (((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2))
                    as f64)
                    .sqrt();
                n += 1;
            }
        }
        if let (Some(ja), Some(jc)) = (pa.joints, pc.joints) {
            for (x, y) in ja.iter().zip(&jc) {
                err_no_select += (((x[0] - y[0]).powi(2)
                    + (x[1] - y[1]).powi(2)
                    + (x[2] - y[2]).powi(2)) as f64)
                    .sqrt();
            }
        }
    }
    let (parts, dropped) = (both.person_parts(), both.person_dropped());
    let diff = diff / n.max(1) as f64;
    println!(
        "two people: tracked {both_tracked} / {frames} frames, mean joint difference from the person alone {:.2} mm (without selection: {:.1} mm summed over frames); last frame {parts} parts, {dropped} pixels dropped",
        1000.0 * diff,
        1000.0 * err_no_select
    );
    assert!(both_tracked as f64 >= 0.9 * frames as f64);
    assert!(diff < 0.01, "{:.1} mm from the person alone", 1000.0 * diff);
    assert!(parts >= 2 && dropped > 100);
}

/// Crouched at the start (arms hanging, about a fifth shorter than standing), then
/// standing up into the motion: the upright start measures the crouched height and
/// the tracker goes on tracking, with a model too small and labels astray, never
/// lost. The height probe (`calibration.regrow_probe_s`) sees the person standing,
/// taller by more than `calibration.regrow_ratio`, and has the person measured
/// again (by the upright start: arms held out in mid-motion are no T-pose held
/// for calibration), and the error from 2.5 s on is within 15 mm of a standing
/// start's.
#[test]
fn a_crouched_start_is_measured_again_standing() {
    // Measured, from 2.5 s: wave 28.1 / 30.1 / 35.8 mm (standing start 22.9 / 26.2
    // / 32.7; without 181.5 / 255.7 / 362.2); step_sideways 34.9 / 38.5 / 47.4 mm
    // (standing start 31.1 / 34.9 / 42.2; without 162.0 / 191.6 / 216.7).
    for motion in [Motion::Wave, Motion::StepSideways] {
        for body in [BodyShape::SHORT, BodyShape::AVERAGE, BodyShape::TALL] {
            let mut scene = Scene::new(CameraProfile::TimeOfFlight, body, motion);
            scene.start_crouched = true;
            let (r, regrown) = run_with(&scene, 4.0, TrackerConfig::default());
            let mut off = TrackerConfig::default();
            off.calibration.regrow_ratio = 0.0;
            let (r0, regrown0) = run_with(&scene, 4.0, off);
            // The same motion from a standing start, for reference.
            scene.start_crouched = false;
            scene.start_upright = true;
            let (up, _) = run_with(&scene, 4.0, TrackerConfig::default());
            // From 2.5 s: standing since 1.6 s (the end of the blend).
            let from = (2.5 * scene.profile.intrinsics().fps) as usize;
            let (e, n) = r.error_from(from);
            let (e0, _) = r0.error_from(from);
            let (eu, _) = up.error_from(from);
            println!(
                "crouched start, ToF, {:.2} m {}: measured again {regrown} times; tracked {} / {} frames; from 2.5 s {n} frames tracked, joint error {:.1} mm (without: {:.1} mm; from a standing start {:.1} mm)",
                body.height_m,
                motion.name(),
                r.tracked,
                r.present,
                1000.0 * e,
                1000.0 * e0,
                1000.0 * eu
            );
            assert_eq!(regrown0, 0);
            assert!(regrown >= 1, "never measured again");
            assert_eq!(n, r.frames - from, "not tracked in every frame from 2.5 s");
            assert!(
                e0 - e >= 0.04,
                "{:.0} vs {:.0} mm without",
                1000.0 * e,
                1000.0 * e0
            );
            assert!(
                e <= eu + 0.015,
                "{:.0} vs {:.0} mm from a standing start",
                1000.0 * e,
                1000.0 * eu
            );
        }
    }
}
