//! `track RECORDING [--out FILE]`: tracks a recording and writes the pose stream.

use clap::Parser;
use geoskel_core::eval::Evaluator;
use geoskel_core::io::{write_pose_line, Frame, GroundTruthReader, PoseStreamOptions, Recording};
use geoskel_core::{Pose, Tracker, TrackerConfig};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

const BUNDLED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../fixtures/tof_average_wave"
);

/// Track the skeleton of one person in a depth recording.
///
/// Examples:
///   track fixtures/kinect_short_kick --out poses.jsonl
///   track fixtures/tof_average_wave --skeleton my_body.urdf
///   track            (runs on the bundled fixture)
#[derive(Parser, Debug)]
#[command(name = "track", version, verbatim_doc_comment)]
struct Args {
    /// A recording folder (FORMATS.md). Default: the bundled fixture.
    recording: Option<PathBuf>,
    /// Write the pose stream here (JSON Lines, `.jsonl`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Tracker settings as JSON (TrackerConfig; missing fields keep their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The body model as URDF (links named like the 16 joints; default: an average
    /// adult, scaled to the person during calibration).
    #[arg(long)]
    skeleton: Option<PathBuf>,
    /// Turn off the self-occlusion stage (optical flow, segment maps, edge cutting),
    /// for comparison; the same as `"occlusion": {"enabled": false}` in the config.
    #[arg(long)]
    no_flow: bool,
    /// Leave `timings_us` out of the pose stream, so that runs are byte-identical.
    #[arg(long)]
    no_timings: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("track: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let path = args
        .recording
        .clone()
        .unwrap_or_else(|| PathBuf::from(BUNDLED));
    let rec = Recording::open(&path)?;
    let mut config: TrackerConfig = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => TrackerConfig::default(),
    };
    if args.no_flow {
        config.occlusion.enabled = false;
    }
    let model = match &args.skeleton {
        Some(p) => geoskel_core::skeleton::SkeletonModel::from_urdf_file(p)
            .map_err(|e| format!("{}: {e}", p.display()))?,
        None => geoskel_core::skeleton::SkeletonModel::default_body(),
    };
    let mut tracker = Tracker::with_model(config, *rec.camera(), rec.background(), model)?;
    if let Some(out) = &args.out {
        let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext != "jsonl" {
            return Err(format!(
                "{}: expected an output file ending in .jsonl, got {:?}",
                out.display(),
                ext
            )
            .into());
        }
    }
    let mut writer = match &args.out {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).map_err(|e| format!("{}: {e}", p.display()))?,
        )),
        None => None,
    };
    let mut gt = match rec.groundtruth_path() {
        Some(p) => Some(GroundTruthReader::open(&p)?),
        None => None,
    };
    let opts = PoseStreamOptions {
        timings: !args.no_timings,
    };
    let mut frame = Frame::default();
    let mut pose = Pose::default();
    let mut line = String::new();
    let mut eval = Evaluator::default();
    let mut times = Vec::with_capacity(rec.len());
    for i in 0..rec.len() {
        rec.read_frame(i, &mut frame)?;
        tracker.track(
            &frame.depth,
            frame.intensity.as_ref().map(|b| b.view()),
            frame.stamp_ns,
            &mut pose,
        )?;
        times.push(pose.timings.total_us);
        if let Some(w) = writer.as_mut() {
            line.clear();
            write_pose_line(&mut line, &pose, opts);
            w.write_all(line.as_bytes())?;
        }
        if let Some(g) = gt.as_mut() {
            if let Some(entry) = g.for_frame(i as u64)? {
                eval.add(&pose, entry.joints.as_ref(), entry.extremities.as_ref());
            }
        } else {
            eval.add(&pose, None, None);
        }
    }
    if let Some(mut w) = writer {
        w.flush()?;
    }
    if !args.quiet {
        times.sort_unstable();
        let pct = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
        println!("recording      {}", path.display());
        println!("frames         {}", eval.frames);
        println!(
            "tracked        {:.1}% ({} frames)",
            100.0 * eval.tracked_fraction(),
            eval.tracked
        );
        println!(
            "time per frame median {:.2} ms, 95th percentile {:.2} ms",
            pct(0.5),
            pct(0.95)
        );
        if tracker.config().occlusion.enabled {
            println!(
                "optical flow   on {}, ran in {} frames (a lost limb)",
                tracker.flow_source().as_str(),
                tracker.flow_frames()
            );
        } else {
            println!("optical flow   off (--no-flow)");
        }
        if let Some(m) = tracker.measures() {
            println!(
                "person         height {:.2} m, span {:.2} m, tau {:.3} m",
                m.height_m, m.span_m, m.tau_m
            );
        }
        if gt.is_some() && eval.after_calibration > 0 {
            println!(
                "landmark errors after calibration ({} frames):",
                eval.after_calibration
            );
            print!("{}", eval.table());
            if eval.joint_frames > 0 {
                println!("skeleton joint errors:");
                print!("{}", eval.joint_table());
            }
        } else if gt.is_some() {
            println!("landmark errors: none (never left calibration)");
        }
    }
    Ok(())
}
