//! Hostile input and long runs (issue 10): random frames never make `track` panic or
//! emit a non-finite number; limits each give a typed error or a documented
//! behaviour; a recording replayed 100 times through one `Tracker` gives the same
//! output each pass, in flat memory, without allocating.

use geoskel_core::io::{check_depth_scale, Recording};
use geoskel_core::pose::MAX_DOFS;
use geoskel_core::skeleton::SkeletonModel;
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, RenderedFrame, Scene};
use geoskel_core::{Error, Intensity, Intrinsics, Pose, TrackState, Tracker, TrackerConfig};
use geoskel_tests::counting::{self, Counting};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The invariants every pose keeps, whatever came in: `tracking` with sixteen finite
/// joints, or another state; every number finite.
fn check_pose(p: &Pose) -> Result<(), String> {
    let finite3 = |q: &[f32; 3]| q.iter().all(|v| v.is_finite());
    match (p.state, p.joints) {
        (TrackState::Tracking, Some(j)) => {
            if !j.iter().all(finite3) {
                return Err(format!("non-finite joint: {j:?}"));
            }
        }
        (TrackState::Tracking, None) => return Err("tracking without joints".into()),
        (_, Some(j)) if !j.iter().all(finite3) => {
            return Err(format!("non-finite joint while {:?}", p.state))
        }
        _ => {}
    }
    for (k, l) in p.landmarks.iter().enumerate() {
        if let Some(q) = l {
            if !finite3(q) {
                return Err(format!("landmark {k} not finite: {q:?}"));
            }
        }
    }
    if !p.angles().iter().all(|a| a.is_finite()) {
        return Err(format!("non-finite joint angle: {:?}", p.angles()));
    }
    if p.dofs > MAX_DOFS || !p.fit_rms_m.is_finite() {
        return Err(format!("dofs {} fit rms {}", p.dofs, p.fit_rms_m));
    }
    Ok(())
}

/// A frame made of random rectangles of random depth (people, walls, holes, noise).
fn blocks(w: usize, h: usize, seed: &[(u8, u8, u8, u8, u16)], noise: &[u16]) -> Vec<u16> {
    let mut d = vec![0u16; w * h];
    for &(x, y, bw, bh, z) in seed {
        let (x0, y0) = (x as usize * w / 256, y as usize * h / 256);
        let (x1, y1) = (
            (x0 + bw as usize * w / 256).min(w),
            (y0 + bh as usize * h / 256).min(h),
        );
        for yy in y0..y1 {
            for xx in x0..x1 {
                d[yy * w + xx] = z;
            }
        }
    }
    for (i, &n) in noise.iter().enumerate() {
        let k = (n as usize * 7919 + i * 104_729) % d.len();
        d[k] = n;
    }
    d
}

/// The ToF wave, rendered once for every case.
fn wave() -> (Intrinsics, &'static RenderedFrame, &'static [RenderedFrame]) {
    static W: std::sync::OnceLock<(RenderedFrame, Vec<RenderedFrame>)> = std::sync::OnceLock::new();
    let (bg, frames) = W.get_or_init(|| {
        let scene = Scene::new(
            CameraProfile::TimeOfFlight,
            BodyShape::AVERAGE,
            Motion::Wave,
        );
        (
            scene.render_background(),
            (0..50).map(|i| scene.render(i)).collect(),
        )
    });
    (CameraProfile::TimeOfFlight.intrinsics(), bg, frames)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Arbitrary intrinsics (valid), arbitrary frames: never a panic, never a
    /// non-finite number, always a pose that keeps the invariants.
    #[test]
    fn random_frames_never_panic_or_emit_non_finite_values(
        w in 3u32..96, h in 3u32..72,
        f in 1.0f64..3000.0, cxf in -0.5f64..1.5, cyf in -0.5f64..1.5,
        unit in prop_oneof![Just(0.001f64), Just(0.0001), Just(0.01)],
        frames in proptest::collection::vec(
            (proptest::collection::vec((any::<u8>(), any::<u8>(), any::<u8>(), any::<u8>(), any::<u16>()), 0..6),
             proptest::collection::vec(any::<u16>(), 0..200),
             any::<bool>()),
            1..6),
        with_bg in any::<bool>(),
    ) {
        let cam = Intrinsics {
            width: w, height: h, fx: f, fy: f,
            cx: cxf * w as f64, cy: cyf * h as f64,
            depth_unit_m: unit, fps: 30.0,
        };
        let n = (w * h) as usize;
        let bg = with_bg.then(|| blocks(w as usize, h as usize, &[(0, 0, 255, 255, 4000)], &[]));
        let mut t = Tracker::new(TrackerConfig::default(), cam, bg.as_deref()).unwrap();
        let mut pose = Pose::default();
        for (i, (rects, noise, gray)) in frames.iter().enumerate() {
            let d = blocks(w as usize, h as usize, rects, noise);
            let g: Vec<u8> = d.iter().map(|&v| (v >> 8) as u8).collect();
            let int = gray.then_some(Intensity::Gray8(&g));
            t.track(&d, int, i as i64 * 33_333_333, &mut pose).unwrap();
            prop_assert!(check_pose(&pose).is_ok(), "frame {}: {:?}", i, check_pose(&pose));
            prop_assert_eq!(d.len(), n);
        }
    }

    /// A real person with garbage frames between: the invariants hold throughout.
    #[test]
    fn a_person_interleaved_with_garbage_keeps_the_invariants(
        garbage in proptest::collection::vec(
            (proptest::collection::vec((any::<u8>(), any::<u8>(), any::<u8>(), any::<u8>(), 500u16..6000), 0..5),
             proptest::collection::vec(any::<u16>(), 0..2000)),
            1..4),
        at in 12usize..40,
    ) {
        let (k, bg, rendered) = wave();
        let mut t = Tracker::new(TrackerConfig::default(), k, Some(&bg.depth)).unwrap();
        let mut pose = Pose::default();
        let mut i = 0;
        for f in 0..50 {
            if f == at {
                for (rects, noise) in &garbage {
                    let d = blocks(k.width as usize, k.height as usize, rects, noise);
                    t.track(&d, None, i * 33_333_333, &mut pose).unwrap();
                    prop_assert!(check_pose(&pose).is_ok(), "garbage: {:?}", check_pose(&pose));
                    i += 1;
                }
            }
            let r = &rendered[f];
            t.track(&r.depth, Some(r.intensity_view()), i * 33_333_333, &mut pose).unwrap();
            prop_assert!(check_pose(&pose).is_ok(), "frame {}: {:?}", f, check_pose(&pose));
            i += 1;
        }
    }
}

#[test]
fn frames_of_the_wrong_size_are_refused_and_change_nothing() {
    let k = CameraProfile::TimeOfFlight.intrinsics();
    let mut t = Tracker::new(TrackerConfig::default(), k, None).unwrap();
    let mut pose = Pose::default();
    let n = k.pixels();
    for bad in [0, 1, n - 1, n + 1, 4 * n] {
        let e = t.track(&vec![1000; bad], None, 0, &mut pose).unwrap_err();
        assert!(
            matches!(e, Error::BufferLength { what: "depth", expected, got } if expected == n && got == bad),
            "{e}"
        );
    }
    let d = vec![1000u16; n];
    let g = vec![0u8; n + 3];
    let e = t
        .track(&d, Some(Intensity::Gray8(&g)), 0, &mut pose)
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::BufferLength {
                what: "intensity",
                ..
            }
        ),
        "{e}"
    );
    let rgb = vec![0u8; n];
    let e = t
        .track(&d, Some(Intensity::Rgb8(&rgb)), 0, &mut pose)
        .unwrap_err();
    assert!(
        matches!(e, Error::BufferLength { expected, .. } if expected == 3 * n),
        "{e}"
    );
    // A background of another size is refused when the tracker is made.
    let e = Tracker::new(TrackerConfig::default(), k, Some(&d[..n / 2]))
        .err()
        .unwrap();
    assert!(matches!(e, Error::BufferLength { .. }), "{e}");
}

#[test]
fn absurd_intrinsics_are_refused_naming_the_field() {
    let good = CameraProfile::Kinect.intrinsics();
    let cases: Vec<(&str, Intrinsics)> = vec![
        ("fx", Intrinsics { fx: 0.0, ..good }),
        ("fx", Intrinsics { fx: -575.8, ..good }),
        (
            "fx",
            Intrinsics {
                fx: f64::NAN,
                ..good
            },
        ),
        (
            "fy",
            Intrinsics {
                fy: f64::INFINITY,
                ..good
            },
        ),
        (
            "cx",
            Intrinsics {
                cx: f64::NAN,
                ..good
            },
        ),
        ("width", Intrinsics { width: 0, ..good }),
        (
            "height",
            Intrinsics {
                height: 100_000,
                ..good
            },
        ),
        (
            "depth_unit_m",
            Intrinsics {
                depth_unit_m: 0.0,
                ..good
            },
        ),
        (
            "depth_unit_m",
            Intrinsics {
                depth_unit_m: -0.001,
                ..good
            },
        ),
        (
            "fps",
            Intrinsics {
                fps: f64::NAN,
                ..good
            },
        ),
    ];
    for (field, k) in cases {
        let e = Tracker::new(TrackerConfig::default(), k, None)
            .err()
            .unwrap();
        match &e {
            Error::Intrinsics { field: f, .. } => assert_eq!(*f, field, "{e}"),
            other => panic!("{field}: expected an intrinsics error, got {other}"),
        }
    }
}

#[test]
fn urdfs_with_a_cycle_or_a_missing_joint_are_refused() {
    let body = geoskel_core::skeleton::DEFAULT_BODY_URDF;
    // A missing joint: the left knee's joint removed.
    let start = body
        .find("<joint name=\"left_knee_joint\"")
        .expect("left_knee_joint");
    let end = start + body[start..].find("</joint>").unwrap() + "</joint>".len();
    let missing = format!("{}{}", &body[..start], &body[end..]);
    let e = SkeletonModel::from_urdf_str(&missing)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("left_knee") || e.contains("left_shin"), "{e}");
    // A cycle: a joint making the pelvis a child of the head.
    let cycle = body.replace(
        "</robot>",
        "<joint name=\"loop\" type=\"fixed\"><parent link=\"head\"/><child link=\"pelvis\"/></joint></robot>",
    );
    let e = SkeletonModel::from_urdf_str(&cycle)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.to_lowercase().contains("cycle") || e.contains("two parents") || e.contains("root"),
        "{e}"
    );
    // Not XML at all, and an empty robot.
    assert!(SkeletonModel::from_urdf_str("<robot").is_err());
    assert!(SkeletonModel::from_urdf_str("<robot name=\"x\"></robot>").is_err());
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("geoskel-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn depth_in_metres_in_a_millimetre_image_is_refused() {
    // The check itself: metres (0..4) in 16UC1 refused, real depth and sparse
    // images passed.
    let metres: Vec<u16> = (0..10_000).map(|i| (i % 5) as u16).collect();
    let e = check_depth_scale(|| "frame".into(), &metres, 0.001).unwrap_err();
    assert!(e.to_string().contains("looks like metres"), "{e}");
    let mm: Vec<u16> = (0..10_000).map(|i| 800 + (i % 3000) as u16).collect();
    check_depth_scale(|| "frame".into(), &mm, 0.001).unwrap();
    check_depth_scale(|| "frame".into(), &metres[..50], 0.001).unwrap();
    // Through the folder reader: a copy of the ToF fixture with its depth divided
    // by 1000 is refused at its first frame, naming the file.
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/tof_average_wave");
    let dst = tmp("metres");
    std::fs::create_dir_all(dst.join("depth")).unwrap();
    std::fs::copy(src.join("camera.json"), dst.join("camera.json")).unwrap();
    let mut v = Vec::new();
    let (w, h) = geoskel_core::io::read_png_u16(&src.join("depth/000000.png"), &mut v).unwrap();
    for x in &mut v {
        *x /= 1000;
    }
    geoskel_core::io::write_png_u16(&dst.join("depth/000000.png"), w, h, &v).unwrap();
    let rec = Recording::open(&dst).unwrap();
    let mut f = geoskel_core::io::Frame::default();
    let e = rec.read_frame(0, &mut f).unwrap_err();
    assert!(matches!(e, Error::DepthScale { .. }), "{e}");
    assert!(e.to_string().contains("000000.png"), "{e}");
}

fn statm_rss_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = s.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4
}

#[test]
fn soak_a_recording_replayed_100_times_gives_the_same_output_in_flat_memory() {
    // Resident memory is the process's: the other tests of this binary, run in
    // parallel threads, would move it. So the soak runs in a process of its own
    // (this test binary again, this test only), and this test checks its outcome.
    const CHILD: &str = "GEOSKEL_SOAK_CHILD";
    if std::env::var_os(CHILD).is_none() {
        let name = "soak_a_recording_replayed_100_times_gives_the_same_output_in_flat_memory";
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([name, "--exact", "--test-threads=1", "--nocapture"])
            .env(CHILD, "1")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned()
            + &String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success(),
            "the soak's own process failed:\n{text}"
        );
        assert!(text.contains("1 passed"), "the soak did not run:\n{text}");
        return;
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/tof_average_wave");
    let rec = Recording::open(&path).unwrap();
    let mut frames = Vec::new();
    for i in 0..rec.len() {
        let mut f = geoskel_core::io::Frame::default();
        rec.read_frame(i, &mut f).unwrap();
        frames.push(f);
    }
    let mut t = Tracker::new(TrackerConfig::default(), *rec.camera(), rec.background()).unwrap();
    let mut pose = Pose::default();
    let mut first: Vec<Pose> = Vec::with_capacity(frames.len());
    let mut last: Vec<Pose> = vec![Pose::default(); frames.len()];
    let mut rss = Vec::new();
    for pass in 0..100 {
        // Each pass is a new recording for the tracker: reset, then every frame.
        t.reset();
        if pass == 1 {
            counting::start();
        }
        for (i, f) in frames.iter().enumerate() {
            t.track(
                &f.depth,
                f.intensity.as_ref().map(|b| b.view()),
                f.stamp_ns,
                &mut pose,
            )
            .unwrap();
            if pass == 0 {
                first.push(pose);
            } else {
                last[i] = pose;
            }
        }
        if pass > 0 {
            counting::set(false);
            for (i, (a, b)) in first.iter().zip(&last).enumerate() {
                let (mut a, mut b) = (*a, *b);
                a.timings = Default::default();
                b.timings = Default::default();
                // The input's index keeps counting across a reset (documented).
                assert_eq!(b.frame, a.frame + (pass * frames.len()) as u64);
                b.frame = a.frame;
                assert_eq!(a, b, "pass {pass}, frame {i}: not the first pass's pose");
            }
            counting::set(true);
        }
        if pass % 10 == 9 {
            counting::set(false);
            rss.push(statm_rss_kb());
            counting::set(true);
        }
    }
    counting::set(false);
    let allocs = counting::count();
    assert_eq!(
        allocs,
        0,
        "{allocs} allocations in 99 passes of {} frames",
        frames.len()
    );
    let tracked = first
        .iter()
        .filter(|p| p.state == TrackState::Tracking)
        .count();
    assert!(
        tracked > frames.len() / 2,
        "{tracked} of {} tracked",
        frames.len()
    );
    // Resident memory after pass 10 and after pass 100: flat (within 1 MB).
    let (a, b) = (rss[0], *rss.last().unwrap());
    assert!(
        b <= a + 1024,
        "resident memory grew from {a} kB to {b} kB: {rss:?}"
    );
    eprintln!(
        "soak: {} frames × 100 passes, resident {rss:?} kB",
        frames.len()
    );
}

/// The fuzz targets' kept corpus and every crash input kept as a regression, run
/// through the targets' bodies: none may panic.
#[test]
fn the_fuzz_corpus_and_regressions_replay_cleanly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz");
    let targets: [(&str, fn(&[u8])); 4] = [
        ("mcap_reader", geoskel_tests::fuzz::mcap_reader),
        ("folder_reader", geoskel_tests::fuzz::folder_reader),
        ("urdf", geoskel_tests::fuzz::urdf),
        ("track", geoskel_tests::fuzz::track),
    ];
    for (name, run) in targets {
        let mut n = 0;
        for dir in ["corpus", "regressions"] {
            let Ok(rd) = std::fs::read_dir(root.join(dir).join(name)) else {
                continue;
            };
            let mut files: Vec<PathBuf> = rd.map(|e| e.unwrap().path()).collect();
            files.sort();
            for f in files {
                let data = std::fs::read(&f).unwrap();
                let r = std::panic::catch_unwind(|| run(&data));
                assert!(r.is_ok(), "{name}: {} panicked", f.display());
                n += 1;
            }
        }
        assert!(n > 0, "{name}: no corpus in {}", root.display());
    }
}
