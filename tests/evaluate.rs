//! Prints the accuracy tables of the README: every scripted motion, both camera
//! profiles, three body sizes.
//!
//! `cargo run --release -p geoskel-tests --bin evaluate [-- MOTION...]`

use geoskel_core::pose::{Landmark, PRIMARY};
use geoskel_core::synth::{BodyShape, CameraProfile, Motion, Scene};
use geoskel_core::LANDMARK_NAMES;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(|a| a == "--frames").unwrap_or(false) {
        // evaluate --frames PROFILE BODY MOTION: per-frame errors of one sequence.
        let profile = CameraProfile::from_name(&args[1]).expect("profile");
        let body = match args[2].as_str() {
            "short" => BodyShape::SHORT,
            "tall" => BodyShape::TALL,
            _ => BodyShape::AVERAGE,
        };
        let scene = Scene::new(profile, body, Motion::from_name(&args[3]).expect("motion"));
        let frames = geoskel_tests::render_all(&scene, scene.default_frames());
        let mut cfg = config_for(profile.sensor());
        if std::env::var_os("GEOSKEL_EVAL_NO_FLOW").is_some() {
            cfg.occlusion.enabled = false;
        }
        let r = geoskel_tests::track_frames(&scene, &frames, cfg);
        if let Some(path) = std::env::var_os("GEOSKEL_EVAL_DUMP") {
            let mut out = std::io::BufWriter::new(std::fs::File::create(path).expect("dump file"));
            for (p, f) in r.poses.iter().zip(&frames) {
                let truth = f.skeleton.as_ref().map(|sk| sk.joints);
                dump_line(&mut out, scene.motion.name(), p, truth);
            }
        }
        for (p, f) in r.poses.iter().zip(&frames) {
            let sk = f.skeleton.as_ref().unwrap();
            let over = sk.hands_over_body();
            let mut line = format!(
                "{:3} {:<11} {}{}",
                p.frame,
                p.state.as_str(),
                if over[0] { "L" } else { "." },
                if over[1] { "R" } else { "." }
            );
            for (i, l) in PRIMARY.iter().enumerate() {
                let e = p.landmarks[*l as usize].map(|q| {
                    let t = sk.extremities[i];
                    (((q[0] - t[0]).powi(2) + (q[1] - t[1]).powi(2) + (q[2] - t[2]).powi(2)).sqrt()
                        * 1000.0) as i32
                });
                line.push_str(&format!(
                    " {:>5}",
                    e.map(|v| v.to_string()).unwrap_or("-".into())
                ));
                if std::env::var_os("GEOSKEL_EVAL_OFFSETS").is_some() {
                    if let Some(q) = p.landmarks[*l as usize] {
                        let t = sk.extremities[i];
                        line.push_str(&format!(
                            "({:.0},{:.0},{:.0})",
                            1000.0 * (q[0] - t[0]),
                            1000.0 * (q[1] - t[1]),
                            1000.0 * (q[2] - t[2])
                        ));
                    }
                }
            }
            if std::env::var_os("GEOSKEL_EVAL_ARMS").is_some() {
                // Per arm: the elbow landmark and the true elbow (x from the true pelvis),
                // the true hand tip and the hand landmark (x from the pelvis, y, z), the
                // fitted elbows (x), mm.
                use geoskel_core::pose::joint;
                let px = sk.joints[joint::PELVIS][0];
                for (lm, j) in [
                    (Landmark::LeftElbow, joint::LEFT_ELBOW),
                    (Landmark::RightElbow, joint::RIGHT_ELBOW),
                ] {
                    let t = sk.joints[j][0] - px;
                    match p.landmarks[lm as usize] {
                        Some(q) => line.push_str(&format!(
                            " e{:+.0}/{:+.0}",
                            1000.0 * (q[0] - px),
                            1000.0 * t
                        )),
                        None => line.push_str(&format!(" e-/{:+.0}", 1000.0 * t)),
                    }
                }
                for (i, lm) in [(1usize, Landmark::LeftHand), (2, Landmark::RightHand)] {
                    let t = sk.extremities[i];
                    line.push_str(&format!(
                        " T({:+.0},{:+.0},{:+.0})",
                        1000.0 * (t[0] - px),
                        1000.0 * t[1],
                        1000.0 * t[2]
                    ));
                    if let Some(q) = p.landmarks[lm as usize] {
                        line.push_str(&format!(
                            "L({:+.0},{:+.0},{:+.0})",
                            1000.0 * (q[0] - px),
                            1000.0 * q[1],
                            1000.0 * q[2]
                        ));
                    }
                }
                if let Some(js) = p.joints {
                    for j in [joint::LEFT_ELBOW, joint::RIGHT_ELBOW] {
                        line.push_str(&format!(" f{:+.0}", 1000.0 * (js[j][0] - px)));
                    }
                }
            }
            println!("{line}");
        }
        println!("flow ran in {} frames", r.flow_frames);
        let mut fl: Vec<u32> = r
            .poses
            .iter()
            .map(|p| p.timings.flow_us)
            .filter(|&t| t > 0)
            .collect();
        let mut tot: Vec<u32> = r
            .poses
            .iter()
            .filter(|p| p.timings.flow_us > 0)
            .map(|p| p.timings.total_us)
            .collect();
        fl.sort_unstable();
        tot.sort_unstable();
        if !fl.is_empty() {
            println!(
                "flow stage median {} us, frame total median {} us (frames with flow)",
                fl[fl.len() / 2],
                tot[tot.len() / 2]
            );
        }
        print!("{}", r.eval.table());
        print!("{}", r.eval.joint_table());
        return;
    }
    if args.first().map(|a| a == "--compare").unwrap_or(false) {
        compare(&args[1..]);
        return;
    }
    if args.first().map(|a| a == "--real").unwrap_or(false) {
        real(args.get(1).map(String::as_str));
        return;
    }
    if args.first().map(|a| a == "--occlusion").unwrap_or(false) {
        occlusion_table();
        return;
    }
    let motions: Vec<Motion> = if args.is_empty() {
        Motion::ALL.to_vec()
    } else {
        args.iter().filter_map(|a| Motion::from_name(a)).collect()
    };
    println!("| profile | body | motion | tracked | head | left hand | right hand | left foot | right foot | primary mean error | secondary mean error | joint error (16) |");
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let profiles: Vec<CameraProfile> = match std::env::var("GEOSKEL_EVAL_PROFILE") {
        Ok(p) => CameraProfile::from_name(&p).into_iter().collect(),
        Err(_) => CameraProfile::ALL.to_vec(),
    };
    // Per profile and landmark, over the motions without occlusion.
    let mut agg: Vec<(CameraProfile, [geoskel_core::eval::LandmarkStats; 11])> = Vec::new();
    for profile in profiles {
        let mut sums = [geoskel_core::eval::LandmarkStats::default(); 11];
        for body in BodyShape::ALL {
            for &motion in &motions {
                let scene = Scene::new(profile, body, motion);
                let r = geoskel_tests::run_scene_with(&scene, config_for(profile.sensor()));
                let e = &r.eval;
                if Motion::UNOCCLUDED.contains(&motion) {
                    for (a, b) in sums.iter_mut().zip(&e.landmarks) {
                        a.frames += b.frames;
                        a.detected += b.detected;
                        a.hits += b.hits;
                        a.err_sum += b.err_sum;
                        a.vs_extremity = b.vs_extremity;
                    }
                }
                let mut cells = Vec::new();
                let mut perr = 0.0;
                for l in PRIMARY {
                    let s = &e.landmarks[l as usize];
                    cells.push(format!("{:.1}%", 100.0 * s.hit_rate()));
                    perr += s.mean_err() / 5.0;
                }
                let serr: f64 = (6..11).map(|l| e.landmarks[l].mean_err()).sum::<f64>() / 5.0;
                println!(
                    "| {} | {:.2} m | {} | {:.1}% | {} | {:.1} mm | {:.1} mm | {:.1} mm |",
                    profile.name(),
                    body.height_m,
                    motion.name(),
                    100.0 * e.tracked_fraction(),
                    cells.join(" | "),
                    1000.0 * perr,
                    1000.0 * serr,
                    1000.0 * e.mean_joint_error()
                );
                if std::env::var_os("GEOSKEL_EVAL_VERBOSE").is_some() {
                    for (l, n) in LANDMARK_NAMES.iter().enumerate() {
                        let s = &e.landmarks[l];
                        eprintln!(
                            "   {n:<12} det {:>5.1}% hit {:>5.1}% err {:.1} mm",
                            100.0 * s.detected as f64 / s.frames.max(1) as f64,
                            100.0 * s.hit_rate(),
                            1000.0 * s.mean_err()
                        );
                    }
                }
            }
        }
        agg.push((profile, sums));
    }
    println!();
    println!("Per landmark, motions without occlusion, three bodies:");
    println!();
    println!(
        "| profile | landmark | compared with | frames | detected | within 60 mm | mean error |"
    );
    println!("|---|---|---|---:|---:|---:|---:|");
    for (profile, sums) in &agg {
        for (l, name) in LANDMARK_NAMES.iter().enumerate() {
            let st = &sums[l];
            if st.frames == 0 {
                continue;
            }
            let (reference, hit) = if st.vs_extremity {
                ("true extremity", format!("{:.1}%", 100.0 * st.hit_rate()))
            } else {
                (
                    if l == 0 || l == 6 {
                        "spine joint"
                    } else {
                        "joint centre"
                    },
                    "-".to_string(),
                )
            };
            println!(
                "| {} | {name} | {reference} | {} | {:.1}% | {hit} | {:.1} mm |",
                profile.name(),
                st.frames,
                100.0 * st.detected as f64 / st.frames as f64,
                1000.0 * st.mean_err()
            );
        }
    }
}

/// The settings for `sensor` (`track --sensor`), with the fields of the JSON file
/// named by `GEOSKEL_EVAL_CONFIG` replaced.
fn config_for(sensor: geoskel_core::Sensor) -> geoskel_core::TrackerConfig {
    let base = geoskel_core::TrackerConfig::for_sensor(sensor);
    match std::env::var("GEOSKEL_EVAL_CONFIG") {
        Ok(p) => {
            let text = std::fs::read_to_string(&p).expect("config");
            base.with_json_overrides(&text, std::path::Path::new(&p))
                .expect("config json")
        }
        Err(_) => base,
    }
}

/// The real recordings' settings: a Kinect v1 (structured light).
fn config() -> geoskel_core::TrackerConfig {
    config_for(geoskel_core::Sensor::StructuredLight)
}

/// The self-occlusion table: every occluded motion, both profiles, three bodies,
/// with and without the flow stage.
fn occlusion_table() {
    println!("| profile | body | motion | flow | occluded frames | both hands | left hand | right hand | joint error, occluded frames | joint error, whole sequence |");
    println!("|---|---|---|---|---:|---:|---:|---:|---:|---:|");
    let profiles: Vec<CameraProfile> = match std::env::var("GEOSKEL_EVAL_PROFILE") {
        Ok(p) => CameraProfile::from_name(&p).into_iter().collect(),
        Err(_) => CameraProfile::ALL.to_vec(),
    };
    for profile in profiles {
        let mut tot = [(0usize, 0usize, 0.0f64, 0usize); 2];
        for body in BodyShape::ALL {
            for motion in Motion::OCCLUDED {
                let scene = Scene::new(profile, body, motion);
                let frames = geoskel_tests::render_all(&scene, scene.default_frames());
                for (fi, flow) in [true, false].into_iter().enumerate() {
                    let mut cfg = config_for(profile.sensor());
                    cfg.occlusion.enabled = flow;
                    let r = geoskel_tests::track_frames(&scene, &frames, cfg);
                    let o = &r.eval.occlusion;
                    let pct = |a: usize, b: usize| {
                        if b == 0 {
                            "-".to_string()
                        } else {
                            format!("{:.1}%", 100.0 * a as f64 / b as f64)
                        }
                    };
                    println!(
                        "| {} | {:.2} m | {} | {} | {} | {} | {} | {} | {:.1} mm | {:.1} mm |",
                        profile.name(),
                        body.height_m,
                        motion.name(),
                        if flow { "on" } else { "off" },
                        o.frames,
                        pct(o.both_hands, o.frames),
                        pct(o.hand_hits[0], o.hand_frames[0]),
                        pct(o.hand_hits[1], o.hand_frames[1]),
                        1000.0 * o.mean_joint_error(),
                        1000.0 * r.eval.mean_joint_error()
                    );
                    let t = &mut tot[fi];
                    t.0 += o.frames;
                    t.1 += o.both_hands;
                    t.2 += o.joint_err_sum;
                    t.3 += o.joint_frames;
                }
            }
        }
        for (fi, t) in tot.iter().enumerate() {
            println!(
                "| {} | all | all | {} | {} | {:.1}% | | | {:.1} mm | |",
                profile.name(),
                if fi == 0 { "on" } else { "off" },
                t.0,
                100.0 * t.1 as f64 / t.0.max(1) as f64,
                1000.0 * t.2 / t.3.max(1) as f64
            );
        }
    }
}

/// `--compare CONFIG.json...`: the occlusion figures of several configurations on
/// the same rendered sequences (each sequence rendered once).
fn compare(paths: &[String]) {
    let configs: Vec<geoskel_core::TrackerConfig> = paths
        .iter()
        .map(|p| serde_json::from_str(&std::fs::read_to_string(p).expect("config")).expect("json"))
        .collect();
    let profiles: Vec<CameraProfile> = match std::env::var("GEOSKEL_EVAL_PROFILE") {
        Ok(p) => CameraProfile::from_name(&p).into_iter().collect(),
        Err(_) => CameraProfile::ALL.to_vec(),
    };
    for profile in profiles {
        let mut tot = vec![(0usize, 0usize, 0.0f64, 0usize); configs.len()];
        for body in BodyShape::ALL {
            for motion in Motion::OCCLUDED {
                let scene = Scene::new(profile, body, motion);
                let frames = geoskel_tests::render_all(&scene, scene.default_frames());
                let mut line = format!(
                    "{} {:.2} {:<11}",
                    profile.name(),
                    body.height_m,
                    motion.name()
                );
                for (ci, cfg) in configs.iter().enumerate() {
                    let r = geoskel_tests::track_frames(&scene, &frames, cfg.clone());
                    let o = &r.eval.occlusion;
                    line.push_str(&format!(
                        " | {:>5.1}% {:>5.1} mm",
                        100.0 * o.both_hands_rate(),
                        1000.0 * o.mean_joint_error()
                    ));
                    let t = &mut tot[ci];
                    t.0 += o.frames;
                    t.1 += o.both_hands;
                    t.2 += o.joint_err_sum;
                    t.3 += o.joint_frames;
                }
                println!("{line}");
            }
        }
        let mut line = format!("{} all  {:<11}", profile.name(), "");
        for t in &tot {
            line.push_str(&format!(
                " | {:>5.1}% {:>5.1} mm",
                100.0 * t.1 as f64 / t.0.max(1) as f64,
                1000.0 * t.2 / t.3.max(1) as f64
            ));
        }
        println!("{line}");
    }
}

/// `--real [DIR]`: every recording folder under DIR (default ../shared/data/utd_mhad)
/// tracked against its ground truth: per recording the fraction tracked and the mean
/// joint error, then per joint the mean error and mean offset over all recordings.
fn real(dir: Option<&str>) {
    use geoskel_core::eval::Evaluator;
    use geoskel_core::io::{Frame, GroundTruthReader, Recording};
    let root = std::path::PathBuf::from(dir.unwrap_or(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/utd_mhad"
    )));
    let mut dirs: Vec<_> = std::fs::read_dir(&root)
        .expect("data folder")
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("camera.json").exists())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        eprintln!(
            "evaluate --real: no recording folders (with camera.json) under {}",
            root.display()
        );
        std::process::exit(2);
    }
    let mut dump = std::env::var_os("GEOSKEL_EVAL_DUMP")
        .map(|p| std::io::BufWriter::new(std::fs::File::create(p).expect("dump file")));
    let mut all = Evaluator::default();
    // Per recording, per tracked frame with ground truth: fitted minus true joints.
    let mut diffs: Vec<Vec<[[f32; 3]; 16]>> = Vec::new();
    // Per recording, per frame: the fitted and the true joints (for the timing).
    type Joints = Option<[[f32; 3]; 16]>;
    let mut series: Vec<Vec<(Joints, Joints)>> = Vec::new();
    let mut rows = Vec::new();
    for d in &dirs {
        let rec = match Recording::open(d) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("evaluate --real: {}: {e}", d.display());
                std::process::exit(2);
            }
        };
        let mut t =
            geoskel_core::Tracker::new(config(), *rec.camera(), rec.background()).expect("tracker");
        let mut gt = rec
            .groundtruth_path()
            .map(|p| GroundTruthReader::open(&p).expect("ground truth"));
        let mut ev = Evaluator::default();
        let mut dv = Vec::new();
        let mut ser = Vec::new();
        let mut frame = Frame::default();
        let mut pose = geoskel_core::Pose::default();
        for i in 0..rec.len() {
            rec.read_frame(i, &mut frame).expect("frame");
            let inten = frame.intensity.as_ref().map(|x| x.view());
            t.track(&frame.depth, inten, frame.stamp_ns, &mut pose)
                .expect("track");
            let entry = gt
                .as_mut()
                .and_then(|g| g.for_frame(i as u64).expect("ground truth"));
            let j = entry.as_ref().and_then(|e| e.joints.as_ref());
            ev.add(&pose, j, None);
            all.add(&pose, j, None);
            ser.push((pose.joints, j.copied()));
            if let (Some(f), Some(g)) = (pose.joints, j) {
                dv.push(std::array::from_fn(|k| {
                    std::array::from_fn(|c| f[k][c] - g[k][c])
                }));
            }
            if let Some(out) = dump.as_mut() {
                dump_line(
                    out,
                    &d.file_name().unwrap().to_string_lossy(),
                    &pose,
                    j.copied(),
                );
            }
            if std::env::var_os("GEOSKEL_EVAL_VERBOSE").is_some() {
                let e = match (pose.joints, j) {
                    (Some(f), Some(g)) => {
                        (0..16)
                            .map(|k| {
                                ((f[k][0] - g[k][0]).powi(2)
                                    + (f[k][1] - g[k][1]).powi(2)
                                    + (f[k][2] - g[k][2]).powi(2))
                                .sqrt()
                            })
                            .sum::<f32>()
                            / 16.0
                    }
                    _ => f32::NAN,
                };
                println!(
                    "  {i} {} rms {:.0} mm err {:.0} mm",
                    pose.state.as_str(),
                    1000.0 * pose.fit_rms_m,
                    1000.0 * e
                );
            }
        }
        rows.push((
            d.file_name().unwrap().to_string_lossy().to_string(),
            ev.frames,
            ev.tracked_fraction(),
            ev.mean_joint_error(),
        ));
        diffs.push(dv);
        series.push(ser);
    }
    // The ground truth's joints follow the SDK's conventions, not ours (its head
    // sits higher, its hips higher and nearer the surface): the error once each
    // joint's mean offset is removed, that offset taken from the *other* recordings
    // (leave one out), so that no recording is corrected with its own truth.
    let sum_of = |v: &[[[f32; 3]; 16]]| {
        let mut s = [[0.0f64; 3]; 16];
        for d in v {
            for k in 0..16 {
                for c in 0..3 {
                    s[k][c] += d[k][c] as f64;
                }
            }
        }
        s
    };
    let total = sum_of(&diffs.concat());
    let n_total: usize = diffs.iter().map(Vec::len).sum();
    let mut corrected_all = (0.0f64, 0usize);
    let corrected: Vec<f64> = diffs
        .iter()
        .map(|v| {
            let own = sum_of(v);
            let n = (n_total - v.len()).max(1) as f64;
            let mut e = 0.0f64;
            for d in v {
                for k in 0..16 {
                    let r: f64 = (0..3)
                        .map(|c| (d[k][c] as f64 - (total[k][c] - own[k][c]) / n).powi(2))
                        .sum();
                    e += r.sqrt();
                }
            }
            corrected_all.0 += e;
            corrected_all.1 += 16 * v.len();
            e / (16 * v.len()).max(1) as f64
        })
        .collect();
    println!("| recording | frames | tracked | joint error | joint error, SDK offsets removed (leave one out) |");
    println!("|---|---:|---:|---:|---:|");
    for (r, c) in rows.iter().zip(&corrected) {
        println!(
            "| {} | {} | {:.1}% | {:.1} mm | {:.1} mm |",
            r.0,
            r.1,
            100.0 * r.2,
            1000.0 * r.3,
            1000.0 * c
        );
    }
    println!(
        "| all {} | {} | {:.1}% | {:.1} mm | {:.1} mm |",
        dirs.len(),
        all.frames,
        100.0 * all.tracked_fraction(),
        1000.0 * all.mean_joint_error(),
        1000.0 * corrected_all.0 / corrected_all.1.max(1) as f64
    );
    // The timing of the ground truth: our frame i against the SDK's skeleton of
    // frame i - k (a skeleton that leads the depth frames shows its least error at
    // k > 0; the contract, and every figure above, is k = 0).
    println!();
    println!("| SDK skeleton of frame i - k, k = | 0 | 1 | 2 | 3 |");
    println!("|---|---:|---:|---:|---:|");
    let mut line = "| mean joint error, tracked frames |".to_string();
    for k in 0..4usize {
        let (mut e, mut n) = (0.0f64, 0usize);
        for v in &series {
            for i in k..v.len() {
                if let (Some(f), Some(g)) = (v[i].0, v[i - k].1) {
                    for j in 0..16 {
                        e += (0..3)
                            .map(|c| ((f[j][c] - g[j][c]) as f64).powi(2))
                            .sum::<f64>()
                            .sqrt();
                    }
                    n += 16;
                }
            }
        }
        line.push_str(&format!(" {:.1} mm |", 1000.0 * e / n.max(1) as f64));
    }
    println!("{line}");
    println!();
    println!("| joint | mean error | mean offset x | y | z |");
    println!("|---|---:|---:|---:|---:|");
    for (k, name) in geoskel_core::pose::JOINT_NAMES.iter().enumerate() {
        let o = all.joint_offset(k);
        println!(
            "| {name} | {:.1} mm | {:+.1} | {:+.1} | {:+.1} |",
            1000.0 * all.joint_error(k),
            1000.0 * o[0],
            1000.0 * o[1],
            1000.0 * o[2]
        );
    }
}

/// One line of `GEOSKEL_EVAL_DUMP` (JSON Lines, for analysis outside): the
/// sequence, the frame, the state, the fitted and the true joints (`null` where
/// none) and the eleven landmarks, metres, camera frame.
fn dump_line(
    out: &mut impl std::io::Write,
    rec: &str,
    pose: &geoskel_core::Pose,
    truth: Option<[[f32; 3]; 16]>,
) {
    let js = |v: Option<[[f32; 3]; 16]>| v.map_or("null".to_string(), |a| format!("{a:?}"));
    let lm: Vec<String> = pose
        .landmarks
        .iter()
        .map(|l| l.map_or("null".to_string(), |a| format!("{a:?}")))
        .collect();
    writeln!(
        out,
        "{{\"rec\":\"{rec}\",\"i\":{},\"state\":\"{}\",\"flow_us\":{},\"rejected\":{},\"fit\":{},\"gt\":{},\"lm\":[{}]}}",
        pose.frame,
        pose.state.as_str(),
        pose.timings.flow_us,
        pose.rejected_targets,
        js(pose.joints),
        js(truth),
        lm.join(",")
    )
    .expect("dump file");
}
