//! The frames of a synthetic sequence, rendered once to a file and tracked from
//! it, for counting instructions: the renderer is far slower than the tracker
//! under valgrind, and instruction counts do not drift with the machine's load as
//! times do.
//!
//! `cargo run --release -p geoskel-benches --example replay -- write FILE [distance_m] [flow_frames]`
//! renders the Kinect profile's hand passing in front of the body (the average
//! person, 2 m) up to its `flow_frames`-th frame with the optical flow (default 5);
//! `... replay -- track FILE` tracks them in order and prints the flow frames' and
//! all frames' mean times; `... replay -- loop FILE [seconds]` then tracks the
//! flow frames again and again, each from its state before it, for that many
//! seconds (default 20: for `perf record -e cpu-clock`) and prints their mean
//! stage times; `... replay -- seq FILE [repeats]` tracks the whole sequence
//! that many times (default 10) from the same start and prints the median time of
//! its flow frames and of its other tracked frames. Under callgrind:
//! `valgrind --tool=callgrind --toggle-collect='geoskel_core::tracker::Tracker::track' target/release/examples/replay track FILE`.

use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::{Intensity, Pose, Tracker, TrackerConfig};
use std::io::{Read, Write};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let usage =
        "usage: replay write FILE [distance_m] [flow_frames] | replay track FILE | replay loop FILE [seconds] | replay seq FILE [repeats]";
    let (Some(mode), Some(file)) = (a.first(), a.get(1)) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let mut scene = Scene::new(CameraProfile::Kinect, BodyShape::AVERAGE, Motion::HandFront);
    match mode.as_str() {
        "write" => {
            scene.distance_m = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(2.0);
            let want: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(5);
            let k = scene.profile.intrinsics();
            let bg = scene.render_background();
            let mut tracker = Tracker::new(TrackerConfig::default(), k, Some(&bg.depth)).unwrap();
            let mut pose = Pose::default();
            let mut out = std::io::BufWriter::new(std::fs::File::create(file).unwrap());
            out.write_all(&scene.distance_m.to_le_bytes()).unwrap();
            let px = |o: &mut dyn Write, v: &[u16]| {
                for d in v {
                    o.write_all(&d.to_le_bytes()).unwrap();
                }
            };
            px(&mut out, &bg.depth);
            let mut flows = 0;
            for i in 0..scene.default_frames() {
                let fr = scene.render(i);
                let stamp = (i as f64 * 1e9 / k.fps) as i64;
                tracker
                    .track(&fr.depth, Some(fr.intensity_view()), stamp, &mut pose)
                    .unwrap();
                let Intensity::Rgb8(rgb) = fr.intensity_view() else {
                    panic!("the Kinect profile renders RGB");
                };
                out.write_all(&stamp.to_le_bytes()).unwrap();
                px(&mut out, &fr.depth);
                out.write_all(rgb).unwrap();
                flows += (pose.timings.flow_us > 0) as usize;
                if flows == want {
                    break;
                }
            }
            eprintln!("{} frames with the flow written", flows);
        }
        "track" | "loop" | "seq" => {
            let mut bytes = Vec::new();
            std::fs::File::open(file)
                .unwrap()
                .read_to_end(&mut bytes)
                .unwrap();
            scene.distance_m = f32::from_le_bytes(bytes[..4].try_into().unwrap());
            let k = scene.profile.intrinsics();
            let n = k.pixels();
            let u16s = |b: &[u8]| -> Vec<u16> {
                b.chunks_exact(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]))
                    .collect()
            };
            let bg = u16s(&bytes[4..4 + 2 * n]);
            let mut tracker = Tracker::new(TrackerConfig::default(), k, Some(&bg)).unwrap();
            let mut pose = Pose::default();
            let frame_len = 8 + 2 * n + 3 * n;
            // The frames listed in `GEOSKEL_COLLECT` ("85,93") are tracked through
            // `collected` (for callgrind's --toggle-collect=collected).
            let listed: Vec<usize> = std::env::var("GEOSKEL_COLLECT")
                .unwrap_or_default()
                .split(',')
                .filter_map(|s| s.trim().parse().ok())
                .collect();
            let (mut all, mut flow, mut frames, mut flows) = (0u64, 0u64, 0u64, 0u64);
            let mut with_flow = Vec::new();
            // `loop`: each flow frame's tracker state before it, with its input.
            let mut kept = Vec::new();
            // `seq`: the tracker before the first frame and every frame's input.
            let start = tracker.clone();
            let mut inputs = Vec::new();
            for (i, f) in bytes[4 + 2 * n..].chunks_exact(frame_len).enumerate() {
                let stamp = i64::from_le_bytes(f[..8].try_into().unwrap());
                let depth = u16s(&f[8..8 + 2 * n]);
                let rgb = &f[8 + 2 * n..];
                if mode == "seq" {
                    inputs.push((depth.clone(), rgb, stamp));
                }
                let before = (mode == "loop").then(|| tracker.clone());
                if listed.contains(&i) {
                    collected(&mut tracker, &depth, rgb, stamp, &mut pose);
                } else {
                    tracker
                        .track(&depth, Some(Intensity::Rgb8(rgb)), stamp, &mut pose)
                        .unwrap();
                }
                let us = pose.timings.total_us as u64;
                all += us;
                frames += 1;
                if pose.timings.flow_us > 0 {
                    flow += us;
                    flows += 1;
                    with_flow.push(i);
                    if let Some(b) = before {
                        kept.push((b, depth, rgb, stamp));
                    }
                }
            }
            if mode == "seq" {
                // The whole sequence again and again from the same start: each
                // frame's time, the flow frames' and the others' medians.
                let repeats: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
                let (mut tf, mut to) = (Vec::new(), Vec::new());
                for _ in 0..repeats {
                    let mut t = start.clone();
                    for (depth, rgb, stamp) in &inputs {
                        let t0 = std::time::Instant::now();
                        t.track(depth, Some(Intensity::Rgb8(rgb)), *stamp, &mut pose)
                            .unwrap();
                        let dt = t0.elapsed().as_secs_f64() * 1e3;
                        if pose.timings.flow_us > 0 {
                            tf.push(dt);
                        } else if pose.state == geoskel_core::TrackState::Tracking {
                            to.push(dt);
                        }
                    }
                }
                let med = |v: &mut Vec<f64>| {
                    v.sort_by(|a, b| a.total_cmp(b));
                    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
                };
                println!(
                    "median ms: flow frames {:.3} ({}), other tracked frames {:.3} ({})",
                    med(&mut tf),
                    tf.len(),
                    med(&mut to),
                    to.len()
                );
            }
            if mode == "loop" && !kept.is_empty() {
                // The flow frames again and again from their states, for a
                // sampling profiler: only flow frames (and the states' copies) run.
                let secs: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(20.0);
                let t0 = std::time::Instant::now();
                let mut t = kept[0].0.clone();
                let (mut runs, mut sum) = (0u64, [0u64; 7]);
                while t0.elapsed().as_secs_f64() < secs {
                    for (b, depth, rgb, stamp) in &kept {
                        t.clone_from(b);
                        t.track(depth, Some(Intensity::Rgb8(rgb)), *stamp, &mut pose)
                            .unwrap();
                        for (s, (_, us)) in sum.iter_mut().zip(pose.timings.stages()) {
                            *s += us as u64;
                        }
                        runs += 1;
                    }
                }
                let names = pose.timings.stages().map(|(n, _)| n);
                for (n, s) in names.iter().zip(sum) {
                    println!("{n:>10}: {:.3} ms", s as f64 / runs as f64 / 1000.0);
                }
            }
            println!("frames with the flow: {with_flow:?}");
            println!(
                "{frames} frames, {flows} with the flow; mean ms: all {:.2}, flow frames {:.2}",
                all as f64 / frames.max(1) as f64 / 1000.0,
                flow as f64 / flows.max(1) as f64 / 1000.0
            );
        }
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    }
}

/// One frame tracked, out of line: what callgrind counts with
/// `--toggle-collect=collected`.
#[inline(never)]
fn collected(tracker: &mut Tracker, depth: &[u16], rgb: &[u8], stamp: i64, pose: &mut Pose) {
    tracker
        .track(depth, Some(Intensity::Rgb8(rgb)), stamp, pose)
        .unwrap();
}
