//! The viewer's per-frame logic without a display: the same poses as the tracker
//! run directly, seeking, MCAP input (summary length, background topic, reading
//! again from the start), recorded pose streams, and bad input as messages.

use geoskel_core::io::mcap_out::{DepthMcapWriter, DEFAULT_NAMESPACE};
use geoskel_core::io::{Frame, Recording};
use geoskel_viewer::player::{summary_count, OpenOptions, Player};
use std::path::Path;

mod common;
use common::{fixture, pose_stream, tmp, track_folder};

/// The tracker run directly over a folder: every frame's joints.
fn direct(path: &Path) -> Vec<Option<[[f32; 3]; 16]>> {
    track_folder(path).iter().map(|p| p.joints).collect()
}

fn play_all(p: &mut Player) -> Vec<Option<[[f32; 3]; 16]>> {
    let mut out = vec![p.pose().joints];
    while p.step().unwrap() {
        out.push(p.pose().joints);
    }
    out
}

fn write_mcap(folder: &Path, out: &Path) {
    let rec = Recording::open(folder).unwrap();
    let cam = *rec.camera();
    let file = std::fs::File::create(out).unwrap();
    let mut w =
        DepthMcapWriter::new(std::io::BufWriter::new(file), &cam, DEFAULT_NAMESPACE).unwrap();
    if let Some(bg) = rec.background() {
        w.write_background(rec.stamp_ns(0), bg).unwrap();
    }
    let mut f = Frame::default();
    for i in 0..rec.len() {
        rec.read_frame(i, &mut f).unwrap();
        w.write_frame(f.stamp_ns, &f.depth, f.intensity.as_ref())
            .unwrap();
    }
    use std::io::Write;
    w.finish().unwrap().flush().unwrap();
}

#[test]
fn live_poses_are_the_trackers_bit_for_bit() {
    for name in ["tof_average_wave", "kinect_short_kick"] {
        let path = fixture(name);
        let want = direct(&path);
        let mut p = Player::open(&path, &OpenOptions::default()).unwrap();
        assert_eq!(p.len(), want.len());
        let got = play_all(&mut p);
        assert_eq!(got, want, "{name}");
        assert!(got.iter().filter(|j| j.is_some()).count() > want.len() / 2);
        // Every frame's state and timings are in the history (the plot).
        assert!(p.history().iter().all(Option::is_some));
        // At the end, step says so and stays put.
        assert!(!p.step().unwrap());
        assert_eq!(p.index(), want.len() - 1);
    }
}

#[test]
fn seeking_shows_the_frame_and_tracks_it_after_a_warm_up() {
    let path = fixture("tof_average_wave");
    let rec = Recording::open(&path).unwrap();
    let mut p = Player::open(&path, &OpenOptions::default()).unwrap();
    let mut f = Frame::default();
    let n = rec.len();
    for i in [n - 10, 7, 8, n - 1, 0, 30] {
        p.go_to(i).unwrap();
        assert_eq!(p.index(), i);
        rec.read_frame(i, &mut f).unwrap();
        assert_eq!(p.frame().depth, f.depth, "frame {i}");
    }
    // Past the end: clamped to the last frame.
    p.go_to(10_000).unwrap();
    assert_eq!(p.index(), rec.len() - 1);
    // A jump then a step gives the same pose as stepping there from the jump.
    p.go_to(30).unwrap();
    p.step().unwrap();
    let a = p.pose().joints;
    p.go_to(30).unwrap();
    p.go_to(10).unwrap();
    p.go_to(30).unwrap();
    p.step().unwrap();
    assert_eq!(p.pose().joints, a, "same input, same output");
}

#[test]
fn mcap_recordings_play_like_their_folders() {
    let folder = fixture("tof_average_wave");
    let mcap = tmp("tof.mcap");
    write_mcap(&folder, &mcap);
    let n = Recording::open(&folder).unwrap().len();
    assert_eq!(
        summary_count(&mcap, &format!("{DEFAULT_NAMESPACE}/depth/image_rect_raw")),
        Some(n as u64)
    );
    // The background is found on its topic; a small cache forces reading again from
    // the start when stepping back.
    let opts = OpenOptions {
        mcap_cache_frames: Some(4),
        ..OpenOptions::default()
    };
    let mut p = Player::open(&mcap, &opts).unwrap();
    assert_eq!(p.len(), n);
    let got = play_all(&mut p);
    assert_eq!(got, direct(&folder));
    let rec = Recording::open(&folder).unwrap();
    let mut f = Frame::default();
    for i in [3usize, n - 2, 1, n - 1] {
        p.go_to(i).unwrap();
        rec.read_frame(i, &mut f).unwrap();
        assert_eq!(p.frame().depth, f.depth, "frame {i}");
        assert_eq!(p.frame().intensity, f.intensity, "frame {i}");
    }
}

#[test]
fn a_truncated_mcap_plays_what_it_has_and_says_why_it_ends() {
    let folder = fixture("tof_average_wave");
    let full = tmp("full.mcap");
    write_mcap(&folder, &full);
    let bytes = std::fs::read(&full).unwrap();
    let cut = tmp("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let mut p = Player::open(&cut, &OpenOptions::default()).unwrap();
    let mut shown = 1;
    loop {
        match p.step() {
            Ok(true) => shown += 1,
            Ok(false) => break,
            Err(e) => panic!("stepping a truncated file: {e}"),
        }
    }
    let n = Recording::open(&folder).unwrap().len();
    assert!(shown > 3 && shown < n, "{shown} of {n}");
    assert_eq!(p.len(), shown, "the length found while reading");
    // Going past the end is refused by clamping; the reason is kept.
    p.go_to(n).unwrap();
    assert_eq!(p.index(), shown - 1);
}

#[test]
fn recorded_pose_streams_are_shown_and_live_tracking_can_be_switched_on() {
    let path = fixture("tof_average_wave");
    let want = direct(&path);
    // A pose stream as `track --out` writes it.
    let text = pose_stream(&path);
    let poses = tmp("poses.jsonl");
    std::fs::write(&poses, &text).unwrap();
    let opts = OpenOptions {
        poses: Some(poses),
        ..OpenOptions::default()
    };
    let mut p = Player::open(&path, &opts).unwrap();
    assert!(!p.live() && p.has_recorded());
    for (i, w) in want.iter().enumerate() {
        p.go_to(i).unwrap();
        let s = p.shown();
        match (s.joints, w) {
            (Some(a), Some(b)) => {
                for k in 0..16 {
                    for c in 0..3 {
                        // The stream rounds to 0.1 mm.
                        assert!((a[k][c] - b[k][c]).abs() < 1e-4, "frame {i}");
                    }
                }
            }
            (None, None) => {}
            other => panic!("frame {i}: {other:?}"),
        }
        assert!(s.timings.is_some());
    }
    // Live from here: a jump for the tracker (reset, then a warm-up), the same
    // result each time.
    p.set_live(true).unwrap();
    assert!(p.live());
    let a = p.pose().joints;
    assert!(a.is_some());
    p.set_live(false).unwrap();
    p.set_live(true).unwrap();
    assert_eq!(p.pose().joints, a);
}

#[test]
fn bad_input_is_a_message_naming_the_problem() {
    let missing = tmp("nothing-here");
    let e = Player::open(&missing, &OpenOptions::default())
        .err()
        .unwrap();
    assert!(e.contains("no such file"), "{e}");
    let not_mcap = tmp("text.mcap");
    std::fs::write(&not_mcap, "hello").unwrap();
    let e = Player::open(&not_mcap, &OpenOptions::default())
        .err()
        .unwrap();
    assert!(e.to_lowercase().contains("mcap"), "{e}");
    let empty_dir = tmp("empty-folder");
    std::fs::create_dir_all(&empty_dir).unwrap();
    let e = Player::open(&empty_dir, &OpenOptions::default())
        .err()
        .unwrap();
    assert!(e.contains("camera.json"), "{e}");
    let bad_poses = tmp("bad.jsonl");
    std::fs::write(&bad_poses, "{\"frame\": 0, \"state\": \"asleep\"}\n").unwrap();
    let opts = OpenOptions {
        poses: Some(bad_poses),
        ..OpenOptions::default()
    };
    let e = Player::open(&fixture("tof_average_wave"), &opts)
        .err()
        .unwrap();
    assert!(e.contains("line 1") && e.contains("asleep"), "{e}");
    let opts = OpenOptions {
        background_png: Some(fixture("kinect_short_kick").join("background.png")),
        ..OpenOptions::default()
    };
    let e = Player::open(&fixture("tof_average_wave"), &opts)
        .err()
        .unwrap();
    assert!(e.contains("expected a background of 204x204"), "{e}");
}
