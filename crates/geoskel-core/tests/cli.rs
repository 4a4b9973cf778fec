//! The `track` command: output format, determinism, exit codes. (Here rather than in
//! the top-level tests crate because cargo builds a binary for its own package's
//! integration tests only.)

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `track` binary built beside this test (cargo builds the workspace's binaries
/// for its integration tests).
fn track() -> Command {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let bin = dir.join(format!("track{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "expected the track binary at {}",
        bin.display()
    );
    Command::new(bin)
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("geoskel-cli-{}-{name}", std::process::id()))
}

#[test]
fn pose_stream_follows_formats_md() {
    let out = tmp("poses.jsonl");
    let st = track()
        .arg(fixture("tof_average_wave"))
        .arg("--out")
        .arg(&out)
        .arg("-q")
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 50, "one line per input frame");
    let mut tracking = 0;
    for (i, l) in lines.iter().enumerate() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        assert_eq!(v["frame"], i);
        assert_eq!(v["stamp_ns"], i as u64 * 100_000_000);
        let state = v["state"].as_str().unwrap();
        assert!(["calibrating", "tracking", "lost"].contains(&state));
        tracking += (state == "tracking") as usize;
        let lm = v["landmarks"].as_object().unwrap();
        assert_eq!(lm.len(), 11);
        for name in geoskel_core::LANDMARK_NAMES {
            let p = &lm[name];
            assert!(
                p.is_null()
                    || p.as_array()
                        .unwrap()
                        .iter()
                        .all(|x| x.as_f64().unwrap().is_finite())
            );
        }
        for k in [
            "preprocess",
            "graph",
            "geodesic",
            "landmarks",
            "flow",
            "ik",
            "total",
        ] {
            assert!(v["timings_us"][k].is_u64(), "timings_us.{k}");
        }
    }
    assert!(tracking >= 40, "only {tracking} frames tracked");
}

#[test]
fn two_runs_write_identical_files() {
    for fx in ["tof_average_wave", "kinect_short_kick"] {
        let (a, b) = (tmp(&format!("{fx}-a.jsonl")), tmp(&format!("{fx}-b.jsonl")));
        for o in [&a, &b] {
            assert!(track()
                .arg(fixture(fx))
                .arg("--out")
                .arg(o)
                .args(["--no-timings", "-q"])
                .status()
                .unwrap()
                .success());
        }
        let (x, y) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert!(!x.is_empty());
        assert!(x == y, "{fx}: the two runs differ");
        // With timings, everything but the timings is the same too.
        let c = tmp(&format!("{fx}-c.jsonl"));
        assert!(track()
            .arg(fixture(fx))
            .arg("--out")
            .arg(&c)
            .arg("-q")
            .status()
            .unwrap()
            .success());
        let strip = |t: &str| {
            t.lines()
                .map(|l| l.split(", \"timings_us\"").next().unwrap().to_string() + "}")
                .collect::<Vec<_>>()
        };
        let with = std::fs::read_to_string(&c).unwrap();
        let without: Vec<String> = String::from_utf8(x)
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        assert_eq!(strip(&with), without);
    }
}

#[test]
fn default_run_uses_the_bundled_fixture_and_prints_a_summary() {
    let o = track().output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8(o.stdout).unwrap();
    for want in [
        "frames         50",
        "tracked",
        "time per frame median",
        "head",
        "left_hand",
        "optical flow   on 16-bit gray (amplitude)",
    ] {
        assert!(s.contains(want), "summary lacks {want:?}:\n{s}");
    }
}

#[test]
fn no_flow_turns_the_occlusion_stage_off() {
    let o = track().arg("--no-flow").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(s.contains("optical flow   off (--no-flow)"), "{s}");
}

#[test]
fn failures_exit_nonzero_with_a_message() {
    let o = track().arg("/nonexistent/rec").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(
        e.contains("/nonexistent/rec")
            && e.contains("missing recording (expected a recording folder or an .mcap file)"),
        "{e}"
    );

    let o = track()
        .arg(fixture("tof_average_wave"))
        .args(["--out", "/tmp/x.csv"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8(o.stderr).unwrap().contains(".jsonl"));

    let o = track().arg("--no-such-flag").output().unwrap();
    assert_eq!(o.status.code(), Some(2));

    // MCAP magic, then a record claiming a length of exabytes: refused, not an
    // abort on the allocation (found by the viewer's tests).
    let bad = tmp("huge-record.mcap");
    std::fs::write(&bad, b"\x89MCAP0\r\nthis is not an mcap file").unwrap();
    let o = track().arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(
        e.contains("not a readable MCAP file") && e.contains("exceeds limit"),
        "{e}"
    );
}

#[test]
fn a_bad_body_model_is_refused_with_the_joint_named() {
    let urdf = tmp("bad.urdf");
    let text = geoskel_core::skeleton::DEFAULT_BODY_URDF.replace("<link name=\"left_knee\"/>", "");
    std::fs::write(&urdf, text).unwrap();
    let o = track()
        .arg(fixture("tof_average_wave"))
        .arg("--skeleton")
        .arg(&urdf)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("bad.urdf") && e.contains("left_knee"), "{e}");
    // The default model written out and read back gives the same poses.
    let good = tmp("good.urdf");
    std::fs::write(&good, geoskel_core::skeleton::DEFAULT_BODY_URDF).unwrap();
    let (a, b) = (tmp("skel-a.jsonl"), tmp("skel-b.jsonl"));
    assert!(track()
        .arg(fixture("tof_average_wave"))
        .arg("--skeleton")
        .arg(&good)
        .arg("--out")
        .arg(&a)
        .args(["--no-timings", "-q"])
        .status()
        .unwrap()
        .success());
    assert!(track()
        .arg(fixture("tof_average_wave"))
        .arg("--out")
        .arg(&b)
        .args(["--no-timings", "-q"])
        .status()
        .unwrap()
        .success());
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

fn bin(name: &str) -> Command {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    Command::new(dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX)))
}

fn json_summary(args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let o = track().args(args).arg("--json").arg("-q").output().unwrap();
    assert!(
        o.status.success(),
        "track {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Folder -> MCAP -> folder keeps every pixel and stamp; tracking the MCAP (with
/// its background topic) gives the folder's poses.
#[test]
fn convert_round_trip_and_mcap_tracking_match_the_folder() {
    let mcap = tmp("rt.mcap");
    let back = tmp("rt-folder");
    let src = fixture("tof_average_wave");
    assert!(bin("convert")
        .arg(&src)
        .arg(&mcap)
        .status()
        .unwrap()
        .success());
    assert!(bin("convert")
        .arg(&mcap)
        .arg(&back)
        .args(["--background-topic", "/camera/camera/depth/background"])
        .status()
        .unwrap()
        .success());
    for name in ["000000.png", "000049.png"] {
        let mut a = Vec::new();
        let mut b = Vec::new();
        geoskel_core::io::read_png_u16(&src.join("depth").join(name), &mut a).unwrap();
        geoskel_core::io::read_png_u16(&back.join("depth").join(name), &mut b).unwrap();
        assert_eq!(a, b, "{name}");
    }
    assert_eq!(
        std::fs::read_to_string(src.join("timestamps.txt")).unwrap(),
        std::fs::read_to_string(back.join("timestamps.txt")).unwrap()
    );
    let a = tmp("rt-a.jsonl");
    let b = tmp("rt-b.jsonl");
    for (input, out, extra) in [
        (&src, &a, vec![]),
        (
            &mcap,
            &b,
            vec!["--background-topic", "/camera/camera/depth/background"],
        ),
    ] {
        let st = track()
            .arg(input)
            .arg("--out")
            .arg(out)
            .args(["--no-timings", "-q"])
            .args(extra)
            .status()
            .unwrap();
        assert!(st.success());
    }
    assert_eq!(
        std::fs::read_to_string(&a).unwrap(),
        std::fs::read_to_string(&b).unwrap()
    );
    let _ = std::fs::remove_dir_all(&back);
    for f in [&mcap, &a, &b] {
        let _ = std::fs::remove_file(f);
    }
}

/// A ten-minute recording at 30 fps (the ToF fixture looped, 18,000 frames, no
/// intensity) is streamed in constant memory: its peak resident memory is that of a
/// one-minute one, within 8 MB. Prints both.
#[test]
fn ten_minutes_at_30_fps_in_constant_memory() {
    let folder = tmp("loop-folder");
    let src = fixture("tof_average_wave");
    // The fixture without its intensity, at 30 fps.
    std::fs::create_dir_all(folder.join("depth")).unwrap();
    for e in std::fs::read_dir(src.join("depth")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), folder.join("depth").join(e.file_name())).unwrap();
    }
    std::fs::copy(src.join("background.png"), folder.join("background.png")).unwrap();
    let mut cam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src.join("camera.json")).unwrap()).unwrap();
    cam["fps"] = 30.0.into();
    std::fs::write(folder.join("camera.json"), cam.to_string()).unwrap();
    let n = std::fs::read_dir(folder.join("depth")).unwrap().count();
    let mut rss = Vec::new();
    for minutes in [1usize, 10] {
        let repeat = (minutes * 60 * 30).div_ceil(n);
        let mcap = tmp(&format!("loop-{minutes}.mcap"));
        assert!(bin("convert")
            .arg(&folder)
            .arg(&mcap)
            .args(["--repeat", &repeat.to_string()])
            .status()
            .unwrap()
            .success());
        let s = json_summary(&[
            mcap.as_os_str(),
            "--background-topic".as_ref(),
            "/camera/camera/depth/background".as_ref(),
        ]);
        let _ = std::fs::remove_file(&mcap);
        assert_eq!(s["frames"].as_u64().unwrap() as usize, repeat * n);
        let kb = s["peak_rss_kb"].as_u64().unwrap();
        eprintln!(
            "{minutes} min ({} frames, {:.0} s of tracking): peak RSS {:.1} MB, tracked {:.1}%",
            repeat * n,
            s["wall_time_s"].as_f64().unwrap(),
            kb as f64 / 1024.0,
            100.0 * s["tracked_fraction"].as_f64().unwrap()
        );
        rss.push(kb);
    }
    let _ = std::fs::remove_dir_all(&folder);
    assert!(
        rss[1] <= rss[0] + 8 * 1024,
        "peak RSS grew with the recording: {} kB for 1 min, {} kB for 10 min",
        rss[0],
        rss[1]
    );
}

/// A recording of a million frames (a 16×12 camera looking at an empty room, the
/// frame looped by `convert --repeat`: the reader, the tracker's no-person path and
/// the writer, a million times; the ten-minute test above covers a tracked person)
/// is read in constant memory with its output streamed: a million complete JSON
/// lines, and the peak resident memory of a thousand-frame run within 4 MB.
#[test]
fn a_million_frames_in_constant_memory_with_the_output_streamed() {
    let folder = tmp("million-folder");
    std::fs::create_dir_all(folder.join("depth")).unwrap();
    std::fs::write(
        folder.join("camera.json"),
        r#"{"width": 16, "height": 12, "fx": 14.0, "fy": 14.0, "cx": 7.5, "cy": 5.5, "depth_unit_m": 0.001, "fps": 30}"#,
    )
    .unwrap();
    // Out of range everywhere but a few pixels: nobody there.
    let mut d = vec![0u16; 16 * 12];
    d[5] = 9000;
    geoskel_core::io::write_png_u16(&folder.join("depth/000000.png"), 16, 12, &d).unwrap();
    let mut rss = Vec::new();
    for n in [1_000u64, 1_000_000] {
        let mcap = tmp(&format!("million-{n}.mcap"));
        let out = tmp(&format!("million-{n}.jsonl"));
        assert!(bin("convert")
            .arg(&folder)
            .arg(&mcap)
            .args(["--repeat", &n.to_string()])
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap()
            .success());
        let s = json_summary(&[
            mcap.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--no-timings".as_ref(),
        ]);
        assert_eq!(s["frames"].as_u64(), Some(n));
        // Every line complete, one per frame, in order (read as a stream).
        use std::io::BufRead;
        let mut lines = 0u64;
        for l in std::io::BufReader::new(std::fs::File::open(&out).unwrap()).lines() {
            let l = l.unwrap();
            if lines % 99_991 == 0 {
                let v: serde_json::Value = serde_json::from_str(&l).unwrap();
                assert_eq!(v["frame"].as_u64(), Some(lines));
            }
            lines += 1;
        }
        assert_eq!(lines, n);
        let kb = s["peak_rss_kb"].as_u64().unwrap();
        eprintln!(
            "{n} frames: {:.1} s, peak RSS {:.1} MB, output {} MB",
            s["wall_time_s"].as_f64().unwrap(),
            kb as f64 / 1024.0,
            std::fs::metadata(&out).unwrap().len() >> 20
        );
        rss.push(kb);
        let _ = std::fs::remove_file(&mcap);
        let _ = std::fs::remove_file(&out);
    }
    assert!(
        rss[1] <= rss[0] + 4096,
        "peak RSS grew from {} kB (1,000 frames) to {} kB (1,000,000)",
        rss[0],
        rss[1]
    );
}
