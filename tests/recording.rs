//! The recording-folder reader: a clear, typed error for each kind of bad input, and
//! the tracker's errors for buffers of the wrong size.

use geoskel_core::io::{Frame, GroundTruthReader, Recording};
use geoskel_core::{Error, Intensity, Intrinsics, Pose, Tracker, TrackerConfig};
use std::path::{Path, PathBuf};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/tof_average_wave")
}

/// A copy of the ToF fixture (first `n` frames) in a fresh temporary folder.
fn copy_fixture(name: &str, n: usize) -> PathBuf {
    let src = fixture();
    let dst = std::env::temp_dir().join(format!("geoskel-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    for d in ["depth", "intensity"] {
        std::fs::create_dir_all(dst.join(d)).unwrap();
        for i in 0..n {
            let f = format!("{i:06}.png");
            std::fs::copy(src.join(d).join(&f), dst.join(d).join(&f)).unwrap();
        }
    }
    for f in ["camera.json", "background.png"] {
        std::fs::copy(src.join(f), dst.join(f)).unwrap();
    }
    let ts: Vec<&str> = include_str!("../fixtures/tof_average_wave/timestamps.txt")
        .lines()
        .take(n)
        .collect();
    std::fs::write(dst.join("timestamps.txt"), ts.join("\n") + "\n").unwrap();
    let gt: Vec<&str> = include_str!("../fixtures/tof_average_wave/groundtruth.jsonl")
        .lines()
        .take(n)
        .collect();
    std::fs::write(dst.join("groundtruth.jsonl"), gt.join("\n") + "\n").unwrap();
    dst
}

fn read_all(dir: &Path) -> Result<usize, Error> {
    let rec = Recording::open(dir)?;
    let mut f = Frame::default();
    for i in 0..rec.len() {
        rec.read_frame(i, &mut f)?;
    }
    Ok(rec.len())
}

#[test]
fn the_fixture_reads_and_tracks() {
    let rec = Recording::open(fixture()).unwrap();
    assert_eq!(rec.len(), 50);
    assert!(rec.has_intensity());
    assert_eq!((rec.camera().width, rec.camera().height), (204, 204));
    let mut f = Frame::default();
    rec.read_frame(3, &mut f).unwrap();
    assert_eq!(f.depth.len(), 204 * 204);
    assert_eq!(f.stamp_ns, 300_000_000);
    assert!(matches!(
        f.intensity,
        Some(geoskel_core::io::IntensityBuf::Gray16(_))
    ));
    let mut gt = GroundTruthReader::open(&rec.groundtruth_path().unwrap()).unwrap();
    let e = gt.for_frame(3).unwrap().unwrap();
    assert_eq!(e.frame, 3);
    assert!(e.joints.is_some() && e.extremities.is_some());
}

#[test]
fn missing_folder_and_files() {
    let e = Recording::open("/nonexistent/recording").unwrap_err();
    assert!(
        matches!(
            e,
            Error::Missing {
                what: "recording folder",
                ..
            }
        ),
        "{e}"
    );

    let d = copy_fixture("nocam", 2);
    std::fs::remove_file(d.join("camera.json")).unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(
        matches!(e, Error::Missing { .. }) && e.to_string().contains("camera.json"),
        "{e}"
    );

    let d = copy_fixture("nodepth", 2);
    std::fs::remove_dir_all(d.join("depth")).unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(
        matches!(e, Error::Missing { .. }) && e.to_string().contains("depth"),
        "{e}"
    );

    let d = copy_fixture("empty", 0);
    let e = Recording::open(&d).unwrap_err();
    assert!(matches!(e, Error::Empty { .. }), "{e}");
}

#[test]
fn corrupt_camera_json() {
    let d = copy_fixture("badjson", 2);
    std::fs::write(d.join("camera.json"), "{\"width\": 204, \"height\": ").unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(matches!(e, Error::Json { .. }), "{e}");

    std::fs::write(
        d.join("camera.json"),
        r#"{"width": 204, "height": 204, "fx": 0, "fy": 280, "cx": 101.5, "cy": 101.5}"#,
    )
    .unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(matches!(e, Error::Intrinsics { field: "fx", .. }), "{e}");
    assert!(e.to_string().contains("fx"), "{e}");

    std::fs::write(
        d.join("camera.json"),
        r#"{"width": 204, "fx": 280, "fy": 280, "cx": 101.5, "cy": 101.5}"#,
    )
    .unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(
        matches!(e, Error::Json { .. }) && e.to_string().contains("height"),
        "{e}"
    );
}

#[test]
fn wrong_and_corrupt_images() {
    // Not a PNG at all.
    let d = copy_fixture("garbage", 2);
    std::fs::write(d.join("depth/000001.png"), b"this is not a png").unwrap();
    let e = read_all(&d).unwrap_err();
    assert!(
        matches!(e, Error::Decode { .. }) && e.to_string().contains("000001.png"),
        "{e}"
    );

    // A truncated PNG.
    let d = copy_fixture("truncated", 2);
    let bytes = std::fs::read(d.join("depth/000000.png")).unwrap();
    std::fs::write(d.join("depth/000000.png"), &bytes[..bytes.len() / 2]).unwrap();
    let e = read_all(&d).unwrap_err();
    assert!(matches!(e, Error::Decode { .. }), "{e}");

    // 8-bit gray depth.
    let d = copy_fixture("eightbit", 2);
    geoskel_core::io::write_png_gray8(&d.join("depth/000001.png"), 204, 204, &vec![7u8; 204 * 204])
        .unwrap();
    let e = read_all(&d).unwrap_err();
    match &e {
        Error::PixelFormat { expected, got, .. } => {
            assert!(expected.contains("16-bit"), "{e}");
            assert!(got.contains("8-bit"), "{e}");
        }
        other => panic!("expected PixelFormat, got {other}"),
    }

    // Depth of the wrong size.
    let d = copy_fixture("size", 2);
    geoskel_core::io::write_png_u16(&d.join("depth/000000.png"), 100, 80, &vec![1000u16; 8000])
        .unwrap();
    let e = read_all(&d).unwrap_err();
    assert!(
        matches!(
            e,
            Error::FrameSize {
                expected: (204, 204),
                got: (100, 80),
                ..
            }
        ),
        "{e}"
    );

    // Background of the wrong size.
    let d = copy_fixture("bgsize", 2);
    geoskel_core::io::write_png_u16(&d.join("background.png"), 10, 10, &[0u16; 100]).unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(
        matches!(e, Error::FrameSize { got: (10, 10), .. })
            && e.to_string().contains("background.png"),
        "{e}"
    );

    // Intensity missing for a frame.
    let d = copy_fixture("nointensity", 3);
    std::fs::remove_file(d.join("intensity/000002.png")).unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(
        matches!(e, Error::IntensityName { ref expected, .. } if expected == "000002.png"),
        "{e}"
    );
}

#[test]
fn bad_timestamps_and_ground_truth() {
    let d = copy_fixture("ts", 3);
    std::fs::write(d.join("timestamps.txt"), "0\n100000000\n").unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(
        matches!(
            e,
            Error::FrameCount {
                expected: 3,
                got: 2,
                ..
            }
        ),
        "{e}"
    );

    std::fs::write(d.join("timestamps.txt"), "0\n1.5e8\n200000000\n").unwrap();
    let e = Recording::open(&d).unwrap_err();
    assert!(matches!(e, Error::Parse { line: 2, .. }), "{e}");

    std::fs::write(
        d.join("groundtruth.jsonl"),
        "{\"frame\": 0, \"joints\": {\"pelvis\": [0, 0, 1]}}\n",
    )
    .unwrap();
    let mut gt = GroundTruthReader::open(&d.join("groundtruth.jsonl")).unwrap();
    let e = gt.next_entry().unwrap_err();
    assert!(
        matches!(e, Error::Json { line: 1, .. }) && e.to_string().contains("spine"),
        "{e}"
    );

    std::fs::write(
        d.join("groundtruth.jsonl"),
        "{\"frame\": 0, \"joints\": null}\nnot json\n",
    )
    .unwrap();
    let mut gt = GroundTruthReader::open(&d.join("groundtruth.jsonl")).unwrap();
    assert!(gt.next_entry().unwrap().unwrap().joints.is_none());
    assert!(matches!(
        gt.next_entry().unwrap_err(),
        Error::Json { line: 2, .. }
    ));
}

#[test]
fn tracker_refuses_wrong_buffers_and_intrinsics() {
    let k = Intrinsics {
        width: 64,
        height: 48,
        fx: 57.0,
        fy: 57.0,
        cx: 31.5,
        cy: 23.5,
        depth_unit_m: 0.001,
        fps: 30.0,
    };
    let mut t = Tracker::new(TrackerConfig::default(), k, None).unwrap();
    let mut pose = Pose::default();
    let e = t.track(&[0u16; 10], None, 0, &mut pose).unwrap_err();
    assert!(
        matches!(
            e,
            Error::BufferLength {
                what: "depth",
                expected: 3072,
                got: 10
            }
        ),
        "{e}"
    );
    let depth = vec![0u16; 64 * 48];
    let e = t
        .track(&depth, Some(Intensity::Rgb8(&[0u8; 64 * 48])), 0, &mut pose)
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::BufferLength {
                what: "intensity",
                expected: 9216,
                ..
            }
        ),
        "{e}"
    );
    // Still usable afterwards.
    t.track(&depth, None, 0, &mut pose).unwrap();
    let e = Tracker::new(TrackerConfig::default(), k, Some(&[0u16; 5])).unwrap_err();
    assert!(
        matches!(
            e,
            Error::BufferLength {
                what: "background",
                ..
            }
        ),
        "{e}"
    );
    for bad in [0.0, -1.0, f64::NAN] {
        let e =
            Tracker::new(TrackerConfig::default(), Intrinsics { fx: bad, ..k }, None).unwrap_err();
        assert!(matches!(e, Error::Intrinsics { field: "fx", .. }), "{e}");
    }
    let mut c = TrackerConfig::default();
    c.graph.delta_m = f32::NAN;
    assert!(matches!(
        Tracker::new(c, k, None).unwrap_err(),
        Error::Config {
            field: "graph.delta_m",
            ..
        }
    ));
}

#[test]
fn nan_like_and_saturated_depth_is_no_measurement() {
    // 65535 is "no measurement": a frame of it is an empty room, not a wall.
    let k = Intrinsics {
        width: 64,
        height: 48,
        fx: 57.0,
        fy: 57.0,
        cx: 31.5,
        cy: 23.5,
        depth_unit_m: 0.001,
        fps: 30.0,
    };
    let mut t = Tracker::new(TrackerConfig::default(), k, None).unwrap();
    let mut pose = Pose::default();
    t.track(&vec![u16::MAX; 64 * 48], None, 0, &mut pose)
        .unwrap();
    assert_eq!(pose.foreground_pixels, 0);
    assert_eq!(pose.landmarks, [None; 11]);
}
