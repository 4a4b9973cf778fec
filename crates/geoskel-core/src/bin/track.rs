//! `track RECORDING [--out FILE]`: tracks a recording (a folder or a ROS 2 MCAP file)
//! and writes the pose stream (JSON Lines or MCAP).

use clap::Parser;
use geoskel_core::eval::Evaluator;
use geoskel_core::io::{
    list_topics, write_pose_line, Frame, GroundTruthReader, McapFrames, McapRecording,
    PoseMcapWriter, PoseStreamOptions, Recording, TopicSelect,
};
use geoskel_core::{Error, Pose, Sensor, Tracker, TrackerConfig};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

const BUNDLED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../fixtures/tof_average_wave"
);

/// Track the skeleton of one person in a depth recording.
///
/// RECORDING is a recording folder (FORMATS.md: camera.json, depth/*.png, ...) or a
/// ROS 2 MCAP file as `ros2 bag record -s mcap` writes it (sensor_msgs/msg/Image
/// depth in 16UC1 or 32FC1, the depth camera's sensor_msgs/msg/CameraInfo, optional
/// mono8 / mono16 / rgb8 / bgr8 intensity; chunked, zstd or lz4). Topics are found
/// by type and encoding unless named.
///
/// Examples:
///   track                                   (the bundled fixture)
///   track fixtures/kinect_short_kick --out poses.jsonl
///   track session.mcap --list
///   track session.mcap --out poses.mcap --with-input
///   track session.mcap --depth-topic /depth/image_raw --background-frames 30
///   track fixtures/tof_average_wave --json --quiet
///
/// Exit status: 0 success; 1 an error (nothing or not all was written, see the
/// message); 2 bad command line; 3 the input ended early (a truncated file): every
/// frame before was tracked and written; 130 stopped by Ctrl-C or SIGTERM: the
/// outputs are finished up to the frame in hand.
#[derive(Parser, Debug)]
#[command(name = "track", version, verbatim_doc_comment)]
struct Args {
    /// A recording folder or an .mcap file. Default: the bundled fixture.
    recording: Option<PathBuf>,
    /// Write the pose stream here: `.jsonl` (JSON Lines) or `.mcap` (/geoskel/pose
    /// and /geoskel/markers, for Foxglove and RViz).
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// List the MCAP file's topics (type, encoding, size, messages) and exit.
    #[arg(long)]
    list: bool,
    /// MCAP: the depth topic (sensor_msgs/msg/Image, 16UC1 or 32FC1).
    #[arg(long, value_name = "TOPIC")]
    depth_topic: Option<String>,
    /// MCAP: the intensity topic (mono8, mono16, rgb8, bgr8; pixel-aligned with depth).
    #[arg(long, value_name = "TOPIC")]
    intensity_topic: Option<String>,
    /// MCAP: the depth camera's sensor_msgs/msg/CameraInfo topic.
    #[arg(long, value_name = "TOPIC")]
    camera_info_topic: Option<String>,
    /// MCAP: read no intensity (the flow then runs on depth).
    #[arg(long)]
    no_intensity: bool,
    /// MCAP: intrinsics from this camera.json instead of a CameraInfo topic.
    #[arg(long, value_name = "FILE")]
    camera: Option<PathBuf>,
    /// The background: a 16-bit PNG of the empty scene (depth units of the input).
    #[arg(long, value_name = "PNG", conflicts_with_all = ["background_topic", "background_frames"])]
    background: Option<PathBuf>,
    /// MCAP: the background from the first depth image on this topic.
    #[arg(long, value_name = "TOPIC", conflicts_with = "background_frames")]
    background_topic: Option<String>,
    /// The background as the per-pixel median of the first N frames (before the
    /// person enters); they are tracked as well.
    #[arg(long, value_name = "N")]
    background_frames: Option<usize>,
    /// MCAP output: copy the input's messages too, so that one file holds both.
    #[arg(long)]
    with_input: bool,
    /// The kind of depth sensor, for the settings that suit it: `structured-light`
    /// (Kinect v1, Xtion, RealSense stereo) or `tof` (time of flight: Azure Kinect,
    /// Kinect v2, PMD; filters the flying pixels at depth edges). Default:
    /// structured-light, `tof` for the bundled fixture (a time-of-flight recording).
    #[arg(long, value_name = "KIND", value_parser = parse_sensor)]
    sensor: Option<Sensor>,
    /// Tracker settings as JSON (TrackerConfig; missing fields keep the values of
    /// `--sensor`'s defaults).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The body model as URDF (links named like the 16 joints; default: an average
    /// adult, scaled to the person during calibration).
    #[arg(long, value_name = "URDF")]
    skeleton: Option<PathBuf>,
    /// Turn off the self-occlusion stage (optical flow, segment maps, edge cutting),
    /// for comparison; the same as `"occlusion": {"enabled": false}` in the config.
    #[arg(long)]
    no_flow: bool,
    /// Leave `timings_us` out of the pose stream, so that runs are byte-identical.
    #[arg(long)]
    no_timings: bool,
    /// Print the summary as one JSON object on standard output.
    #[arg(long)]
    json: bool,
    /// Print nothing but errors (and the --json summary, if asked).
    #[arg(long, short)]
    quiet: bool,
    /// No progress line (it is shown only when standard error is a terminal).
    #[arg(long)]
    no_progress: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted(n)) => {
            eprintln!(
                "track: interrupted after {n} frames; every line and message before it is written"
            );
            ExitCode::from(130)
        }
        Ok(Outcome::Truncated(e)) => {
            eprintln!("track: warning: {e}; every frame before it was tracked and written");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("track: error: {e}");
            ExitCode::FAILURE
        }
    }
}

enum Outcome {
    Done,
    Interrupted(u64),
    Truncated(Error),
}

type BoxError = Box<dyn std::error::Error>;

enum Source {
    Folder(Recording, usize),
    Mcap(Box<McapFrames>),
}

impl Source {
    fn next(
        &mut self,
        frame: &mut Frame,
        on_message: &mut dyn FnMut(&mcap::Message) -> geoskel_core::error::Result<()>,
    ) -> geoskel_core::error::Result<bool> {
        match self {
            Source::Folder(rec, i) => {
                if *i >= rec.len() {
                    return Ok(false);
                }
                rec.read_frame(*i, frame)?;
                *i += 1;
                Ok(true)
            }
            Source::Mcap(f) => f.next_frame_with(frame, on_message),
        }
    }
}

enum Input {
    Folder(Recording),
    Mcap(McapRecording),
}

impl Input {
    fn camera(&self) -> &geoskel_core::camera::Intrinsics {
        match self {
            Input::Folder(r) => r.camera(),
            Input::Mcap(r) => r.camera(),
        }
    }
    fn source(&self) -> geoskel_core::error::Result<Source> {
        Ok(match self {
            Input::Folder(r) => Source::Folder(r.clone(), 0),
            Input::Mcap(r) => Source::Mcap(Box::new(r.frames()?)),
        })
    }
}

fn parse_sensor(s: &str) -> Result<Sensor, String> {
    Sensor::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = Sensor::ALL.iter().map(|k| k.name()).collect();
        format!("expected one of {}, got `{s}`", names.join(", "))
    })
}

fn read_json<T: serde::de::DeserializeOwned>(p: &Path) -> Result<T, BoxError> {
    let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?)
}

/// Frame times in 10 µs bins up to 100 ms, then 1 ms bins up to 10 s, for
/// percentiles in constant memory.
struct Histogram {
    bins: Vec<u64>,
    n: u64,
}

impl Histogram {
    fn new() -> Self {
        Histogram {
            bins: vec![0; 10_000 + 9_901],
            n: 0,
        }
    }
    fn add(&mut self, us: u32) {
        let b = if us < 100_000 {
            (us / 10) as usize
        } else {
            (10_000 + (us - 100_000) / 1000) as usize
        };
        let b = b.min(self.bins.len() - 1);
        self.bins[b] += 1;
        self.n += 1;
    }
    fn bin_ms(i: usize) -> f64 {
        if i < 10_000 {
            i as f64 * 0.01
        } else {
            100.0 + (i - 10_000) as f64
        }
    }
    fn percentile_ms(&self, p: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let target = ((self.n - 1) as f64 * p).round() as u64;
        let mut acc = 0;
        for (i, &c) in self.bins.iter().enumerate() {
            acc += c;
            if acc > target {
                return Self::bin_ms(i);
            }
        }
        Self::bin_ms(self.bins.len() - 1)
    }
}

/// The MCAP topics (and intrinsics) the flags name.
fn topic_select(args: &Args) -> Result<TopicSelect, BoxError> {
    Ok(TopicSelect {
        depth: args.depth_topic.clone(),
        intensity: args.intensity_topic.clone(),
        no_intensity: args.no_intensity,
        camera_info: args.camera_info_topic.clone(),
        camera: match &args.camera {
            Some(p) => Some(read_json(p)?),
            None => None,
        },
    })
}

fn run(args: &Args) -> Result<Outcome, BoxError> {
    let path = args
        .recording
        .clone()
        .unwrap_or_else(|| PathBuf::from(BUNDLED));
    if !path.exists() {
        return Err(Box::new(Error::Missing {
            path: path.clone(),
            what: "recording (expected a recording folder or an .mcap file)",
        }));
    }
    let mcap_input = path.is_file();
    if args.list {
        if !mcap_input {
            return Err(format!(
                "{}: --list reads MCAP files; this is a folder",
                path.display()
            )
            .into());
        }
        let (topics, err) = list_topics(&path)?;
        println!("{}", path.display());
        for t in &topics {
            let img = match &t.image {
                Some((e, w, h)) => format!("  {e} {w}x{h}"),
                None => String::new(),
            };
            let secs = (t.time_ns.1 - t.time_ns.0) as f64 / 1e9;
            let hz = if t.messages > 1 && secs > 0.0 {
                format!("  {:.1} Hz", (t.messages - 1) as f64 / secs)
            } else {
                String::new()
            };
            println!(
                "  {}  {} [{}]  {} messages{hz}{img}",
                t.topic, t.schema, t.message_encoding, t.messages
            );
        }
        let sel = topic_select(args)?;
        match McapRecording::open(&path, &sel) {
            Ok(r) => {
                println!("depth          {}", r.depth_topic());
                println!(
                    "intensity      {}",
                    r.intensity_topic().unwrap_or("none (flow on depth)")
                );
                println!(
                    "camera info    {}{}",
                    r.camera_info_topic().unwrap_or("from --camera"),
                    if r.undistorts() {
                        " (distortion undone)"
                    } else {
                        ""
                    }
                );
                let c = r.camera();
                println!(
                    "intrinsics     {}x{} fx {:.2} fy {:.2} cx {:.2} cy {:.2}, {:.1} fps",
                    c.width, c.height, c.fx, c.fy, c.cx, c.cy, c.fps
                );
            }
            Err(e) => println!("not trackable as it is: {e}"),
        }
        return Ok(match err {
            Some(e) => Outcome::Truncated(e),
            None => Outcome::Done,
        });
    }
    let mut input = if mcap_input {
        let sel = topic_select(args)?;
        Input::Mcap(McapRecording::open(&path, &sel)?)
    } else {
        for (flag, set) in [
            ("--depth-topic", args.depth_topic.is_some()),
            ("--intensity-topic", args.intensity_topic.is_some()),
            ("--camera-info-topic", args.camera_info_topic.is_some()),
            ("--background-topic", args.background_topic.is_some()),
            ("--with-input", args.with_input),
        ] {
            if set {
                return Err(format!(
                    "{}: {flag} applies to MCAP input; this is a recording folder",
                    path.display()
                )
                .into());
            }
        }
        Input::Folder(Recording::open(&path)?)
    };
    let sensor = args.sensor.unwrap_or(if args.recording.is_none() {
        Sensor::TimeOfFlight
    } else {
        Sensor::StructuredLight
    });
    let base = TrackerConfig::for_sensor(sensor);
    let mut config: TrackerConfig = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            base.with_json_overrides(&text, p)?
        }
        None => base,
    };
    if args.no_flow {
        config.occlusion.enabled = false;
    }
    let model = match &args.skeleton {
        Some(p) => geoskel_core::skeleton::SkeletonModel::from_urdf_file(p)
            .map_err(|e| format!("{}: {e}", p.display()))?,
        None => geoskel_core::skeleton::SkeletonModel::default_body(),
    };
    // The output, checked before any work.
    let out_kind = match &args.out {
        Some(out) => {
            let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
            match ext {
                "jsonl" => Some(false),
                "mcap" => Some(true),
                _ => {
                    return Err(format!(
                        "{}: expected an output file ending in .jsonl or .mcap, got {:?}",
                        out.display(),
                        ext
                    )
                    .into())
                }
            }
        }
        None => None,
    };
    if args.with_input && out_kind != Some(true) {
        return Err("--with-input needs an .mcap output (--out FILE.mcap)".into());
    }
    // The background.
    let camera = *input.camera();
    let mut background: Option<Vec<u16>> = match &input {
        Input::Folder(r) => r.background().map(<[u16]>::to_vec),
        Input::Mcap(r) => r.background().map(<[u16]>::to_vec),
    };
    if let Some(png) = &args.background {
        let mut v = Vec::new();
        let (w, h) = geoskel_core::io::read_png_u16(png, &mut v)?;
        if (w, h) != (camera.width, camera.height) {
            return Err(Box::new(Error::FrameSize {
                what: png.display().to_string(),
                expected: (camera.width, camera.height),
                got: (w, h),
            }));
        }
        // (Taken in the camera's own image, distortion and all, like the topic.)
        background = Some(match &input {
            Input::Mcap(r) => r.undistort_depth(v),
            Input::Folder(_) => v,
        });
    }
    if let (Some(t), Input::Mcap(r)) = (&args.background_topic, &mut input) {
        r.background_from_topic(t)?;
        background = r.background().map(<[u16]>::to_vec);
    }
    if let Some(n) = args.background_frames {
        if n == 0 {
            return Err("--background-frames: expected at least 1 frame, got 0".into());
        }
        let mut src = input.source()?;
        let mut frames = Vec::with_capacity(n);
        let mut f = Frame::default();
        while frames.len() < n && src.next(&mut f, &mut |_| Ok(()))? {
            frames.push(std::mem::take(&mut f.depth));
        }
        if frames.is_empty() {
            return Err(format!("{}: no frames to take a background from", path.display()).into());
        }
        background = Some(geoskel_core::io::median_background(&frames));
    }
    let mut tracker = Tracker::with_model(config, camera, background.as_deref(), model)?;
    let opts = PoseStreamOptions {
        timings: !args.no_timings,
    };
    // Writers.
    let mut jsonl = None;
    let mut mcap_out = None;
    if let (Some(out), Some(is_mcap_out)) = (&args.out, out_kind) {
        if is_mcap_out {
            let fid = match &input {
                Input::Mcap(r) => r.frame_id().to_string(),
                Input::Folder(_) => String::new(),
            };
            mcap_out = Some(PoseMcapWriter::create(out, &fid)?);
        } else {
            jsonl = Some(LineSink::new(
                std::fs::File::create(out).map_err(|e| Error::io(out, e))?,
            ));
        }
    }
    let mut gt = match &input {
        Input::Folder(r) => match r.groundtruth_path() {
            Some(p) => Some(GroundTruthReader::open(&p)?),
            None => None,
        },
        Input::Mcap(_) => None,
    };
    let total = match &input {
        Input::Folder(r) => Some(r.len()),
        Input::Mcap(_) => None,
    };
    let progress = !args.quiet && !args.no_progress && std::io::stderr().is_terminal();
    let mut src = input.source()?;
    let mut frame = Frame::default();
    let mut pose = Pose::default();
    let mut line = String::new();
    let mut eval = Evaluator::default();
    let mut times = Histogram::new();
    let started = Instant::now();
    let mut last_progress = Instant::now();
    let mut truncated = None;
    let copy = args.with_input;
    let mut intensity_frames = 0u64;
    // Ctrl-C and SIGTERM end the loop after the frame in hand; the outputs are then
    // finished as at the end of the recording.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())
            .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
    }
    let mut interrupted = false;
    let mut last_mcap_flush = Instant::now();
    loop {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let more = {
            let mut on_message = |m: &mcap::Message| -> geoskel_core::error::Result<()> {
                if copy {
                    if let Some(w) = mcap_out.as_mut() {
                        w.copy(m)?;
                    }
                }
                Ok(())
            };
            match src.next(&mut frame, &mut on_message) {
                Ok(m) => m,
                Err(e @ Error::Truncated { .. }) => {
                    truncated = Some(e);
                    false
                }
                Err(e) => return Err(Box::new(e)),
            }
        };
        if !more {
            break;
        }
        tracker.track(
            &frame.depth,
            frame.intensity.as_ref().map(|b| b.view()),
            frame.stamp_ns,
            &mut pose,
        )?;
        pose.frame = frame.index as u64;
        intensity_frames += u64::from(frame.intensity.is_some());
        times.add(pose.timings.total_us);
        if let Some(w) = jsonl.as_mut() {
            line.clear();
            write_pose_line(&mut line, &pose, opts);
            w.push(&line)
                .map_err(|e| Error::io(args.out.as_ref().unwrap(), e))?;
        }
        if let Some(w) = mcap_out.as_mut() {
            w.write(&pose, frame.log_time_ns.max(0) as u64, opts)?;
            // A finished chunk at least every second: killed, the file still reads up
            // to there.
            if last_mcap_flush.elapsed() >= FLUSH_EVERY {
                w.flush()?;
                last_mcap_flush = Instant::now();
            }
        }

        match gt.as_mut() {
            Some(g) => {
                if let Some(entry) = g.for_frame(frame.index as u64)? {
                    eval.add(&pose, entry.joints.as_ref(), entry.extremities.as_ref());
                } else {
                    eval.add(&pose, None, None);
                }
            }
            None => eval.add(&pose, None, None),
        }
        if progress && last_progress.elapsed().as_millis() >= 200 {
            last_progress = Instant::now();
            let done = eval.frames;
            let fps = done as f64 / started.elapsed().as_secs_f64().max(1e-9);
            let frac = match (&src, total) {
                (Source::Mcap(f), _) => f.progress(),
                (_, Some(t)) => done as f64 / t.max(1) as f64,
                _ => 0.0,
            };
            let bar: String = (0..30)
                .map(|i| if (i as f64) < frac * 30.0 { '#' } else { '.' })
                .collect();
            eprint!(
                "\r  [{bar}] {:3.0}%  frame {done}{}  {fps:.0} frames/s ",
                100.0 * frac,
                total.map(|t| format!("/{t}")).unwrap_or_default()
            );
        }
    }
    if progress {
        eprint!("\r{:60}\r", "");
    }
    if let Some(mut w) = jsonl {
        w.flush_now()
            .map_err(|e| Error::io(args.out.as_ref().unwrap(), e))?;
    }
    if let Some(w) = mcap_out {
        w.finish()?;
    }
    if eval.frames == 0 && truncated.is_none() {
        return Err(format!("{}: the recording has no depth frames", path.display()).into());
    }
    let (input_kind, depth_topic, intensity_topic) = match &input {
        Input::Folder(r) => (
            "folder",
            None,
            r.has_intensity().then(|| "intensity/".to_string()),
        ),
        Input::Mcap(r) => (
            "mcap",
            Some(r.depth_topic().to_string()),
            r.intensity_topic().map(str::to_string),
        ),
    };
    let flow = if tracker.config().occlusion.enabled {
        format!(
            "on {}, ran in {} frames (a lost limb)",
            tracker.flow_source().as_str(),
            tracker.flow_frames()
        )
    } else {
        "off (--no-flow)".to_string()
    };
    let peak_rss_kb = peak_rss_kb();
    if args.json {
        let m = tracker.measures();
        let summary = serde_json::json!({
            "recording": path.display().to_string(),
            "input": input_kind,
            "sensor": sensor.name(),
            "depth_topic": depth_topic,
            "intensity": intensity_topic,
            "intensity_frames": intensity_frames,
            "frames": eval.frames,
            "tracked_frames": eval.tracked,
            "tracked_fraction": eval.tracked_fraction(),
            "final_state": pose.state.as_str(),
            "time_per_frame_ms": {"median": times.percentile_ms(0.5), "p95": times.percentile_ms(0.95)},
            "wall_time_s": started.elapsed().as_secs_f64(),
            "flow": flow,
            "person": m.map(|m| serde_json::json!({"height_m": m.height_m, "span_m": m.span_m, "tau_m": m.tau_m})),
            "mean_joint_error_m": (eval.joint_frames > 0).then(|| eval.mean_joint_error()),
            "output": args.out.as_ref().map(|p| p.display().to_string()),
            "truncated": truncated.as_ref().map(|e| e.to_string()),
            "interrupted": interrupted,
            "peak_rss_kb": peak_rss_kb,
        });
        println!("{summary}");
    } else if !args.quiet {
        println!("recording      {}", path.display());
        println!("sensor         {} (--sensor)", sensor.name());
        if let Some(t) = &depth_topic {
            println!("depth topic    {t}");
            match &intensity_topic {
                Some(i) => println!(
                    "intensity      {i}, paired with {intensity_frames} of the depth frames"
                ),
                None => println!("intensity      none"),
            }
        }
        println!("frames         {}", eval.frames);
        println!(
            "tracked        {:.1}% ({} frames), last state {}",
            100.0 * eval.tracked_fraction(),
            eval.tracked,
            pose.state.as_str()
        );
        println!(
            "time per frame median {:.2} ms, 95th percentile {:.2} ms",
            times.percentile_ms(0.5),
            times.percentile_ms(0.95)
        );
        println!("optical flow   {flow}");
        if let Some(m) = tracker.measures() {
            println!(
                "person         height {:.2} m, span {:.2} m, tau {:.3} m",
                m.height_m, m.span_m, m.tau_m
            );
        }
        if let Some(kb) = peak_rss_kb {
            println!("peak memory    {:.1} MB", kb as f64 / 1024.0);
        }
        if let Some(o) = &args.out {
            println!("written        {}", o.display());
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
    if interrupted {
        return Ok(Outcome::Interrupted(eval.frames as u64));
    }
    Ok(match truncated {
        Some(e) => Outcome::Truncated(e),
        None => Outcome::Done,
    })
}

/// How often buffered output reaches the file at the latest.
const FLUSH_EVERY: std::time::Duration = std::time::Duration::from_secs(1);

/// JSON Lines to a file in whole lines only: lines are gathered and written together
/// (one `write` of complete lines, at 64 kB or each second), so that however the
/// process ends, the file ends at the end of a line.
struct LineSink {
    file: std::fs::File,
    buf: Vec<u8>,
    last: Instant,
}

impl LineSink {
    fn new(file: std::fs::File) -> Self {
        LineSink {
            file,
            buf: Vec::with_capacity(1 << 17),
            last: Instant::now(),
        }
    }
    fn push(&mut self, line: &str) -> std::io::Result<()> {
        self.buf.extend_from_slice(line.as_bytes());
        if self.buf.len() >= 1 << 16 || self.last.elapsed() >= FLUSH_EVERY {
            self.flush_now()?;
        }
        Ok(())
    }
    fn flush_now(&mut self) -> std::io::Result<()> {
        self.file.write_all(&self.buf)?;
        self.buf.clear();
        self.last = Instant::now();
        Ok(())
    }
}

/// Peak resident memory of this process (Linux `VmHWM`), kB.
fn peak_rss_kb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}
