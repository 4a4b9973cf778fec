//! `convert IN OUT`: recording folder to ROS 2 MCAP, or MCAP to recording folder.

use clap::Parser;
use geoskel_core::io::{
    write_png_gray8, write_png_rgb8, write_png_u16, DepthMcapWriter, Frame, IntensityBuf,
    McapRecording, Recording, TopicSelect,
};
use geoskel_core::Error;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Convert between recording folders (FORMATS.md) and ROS 2 MCAP files.
///
/// A folder becomes an MCAP file as realsense-ros and `ros2 bag record -s mcap` would
/// write it: 16UC1 depth (millimetres) on /camera/camera/depth/image_rect_raw with its
/// sensor_msgs/msg/CameraInfo, intensity on /camera/camera/infra1/image_rect_raw
/// (mono8, mono16 or rgb8), the background once on /camera/camera/depth/background,
/// zstd-compressed chunks. An MCAP file becomes a folder: camera.json, depth/*.png,
/// intensity/*.png, timestamps.txt (and background.png with --background-topic).
///
/// Examples:
///   convert fixtures/tof_average_wave wave.mcap
///   convert session.mcap session/ --depth-topic /depth/image_raw
///   convert fixtures/tof_average_wave long.mcap --repeat 120   (a 10-minute loop)
#[derive(Parser, Debug)]
#[command(name = "convert", version, verbatim_doc_comment)]
struct Args {
    /// A recording folder or an .mcap file.
    input: PathBuf,
    /// An .mcap file (from a folder) or a folder to create (from an .mcap file).
    output: PathBuf,
    /// Folder to MCAP: write the frames this many times over, stamps running on.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// MCAP: the depth topic.
    #[arg(long, value_name = "TOPIC")]
    depth_topic: Option<String>,
    /// MCAP: the intensity topic.
    #[arg(long, value_name = "TOPIC")]
    intensity_topic: Option<String>,
    /// MCAP: the depth camera's CameraInfo topic.
    #[arg(long, value_name = "TOPIC")]
    camera_info_topic: Option<String>,
    /// MCAP to folder: the background from the first image on this topic.
    #[arg(long, value_name = "TOPIC")]
    background_topic: Option<String>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    match run(&a) {
        Ok(n) => {
            println!("wrote {n} frames to {}", a.output.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("convert: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(a: &Args) -> Result<usize, Box<dyn std::error::Error>> {
    if a.input.is_dir() {
        if a.output.extension().and_then(|e| e.to_str()) != Some("mcap") {
            return Err(format!(
                "{}: expected an output file ending in .mcap for a folder input",
                a.output.display()
            )
            .into());
        }
        folder_to_mcap(a)
    } else if a.input.is_file() {
        mcap_to_folder(a)
    } else {
        Err(Box::new(Error::Missing {
            path: a.input.clone(),
            what: "input (expected a recording folder or an .mcap file)",
        }))
    }
}

fn to_mm(v: &mut [u16], unit_m: f64) {
    if unit_m != 0.001 {
        for x in v.iter_mut() {
            *x = ((*x as f64) * unit_m * 1000.0).round().min(65535.0) as u16;
        }
    }
}

fn folder_to_mcap(a: &Args) -> Result<usize, Box<dyn std::error::Error>> {
    let rec = Recording::open(&a.input)?;
    let cam = *rec.camera();
    let file = std::fs::File::create(&a.output).map_err(|e| Error::io(&a.output, e))?;
    let mut w = DepthMcapWriter::new(
        std::io::BufWriter::new(file),
        &cam,
        geoskel_core::io::mcap_out::DEFAULT_NAMESPACE,
    )?;
    if let Some(bg) = rec.background() {
        let mut bg = bg.to_vec();
        to_mm(&mut bg, cam.depth_unit_m);
        w.write_background(rec.stamp_ns(0), &bg)?;
    }
    let period = if rec.len() > 1 {
        rec.stamp_ns(rec.len() - 1) - rec.stamp_ns(0) + (1e9 / cam.fps).round() as i64
    } else {
        (1e9 / cam.fps).round() as i64
    };
    let mut frame = Frame::default();
    let mut n = 0;
    for r in 0..a.repeat.max(1) {
        for i in 0..rec.len() {
            rec.read_frame(i, &mut frame)?;
            to_mm(&mut frame.depth, cam.depth_unit_m);
            let stamp = frame.stamp_ns + r as i64 * period;
            w.write_frame(stamp, &frame.depth, frame.intensity.as_ref())?;
            n += 1;
        }
    }
    let mut inner = w.finish()?;
    inner.flush().map_err(|e| Error::io(&a.output, e))?;
    Ok(n)
}

fn mcap_to_folder(a: &Args) -> Result<usize, Box<dyn std::error::Error>> {
    let sel = TopicSelect {
        depth: a.depth_topic.clone(),
        intensity: a.intensity_topic.clone(),
        camera_info: a.camera_info_topic.clone(),
        ..TopicSelect::default()
    };
    let mut rec = McapRecording::open(&a.input, &sel)?;
    let out: &Path = &a.output;
    std::fs::create_dir_all(out.join("depth")).map_err(|e| Error::io(out, e))?;
    let cam = *rec.camera();
    std::fs::write(
        out.join("camera.json"),
        serde_json::to_string_pretty(&cam)? + "\n",
    )
    .map_err(|e| Error::io(out.join("camera.json"), e))?;
    if let Some(t) = &a.background_topic {
        rec.background_from_topic(t)?;
        write_png_u16(
            &out.join("background.png"),
            cam.width,
            cam.height,
            rec.background().unwrap(),
        )?;
    }
    let mut frames = rec.frames()?;
    let mut frame = Frame::default();
    let mut stamps = String::new();
    let mut n = 0;
    while frames.next_frame(&mut frame)? {
        let name = format!("{:06}.png", frame.index);
        write_png_u16(
            &out.join("depth").join(&name),
            cam.width,
            cam.height,
            &frame.depth,
        )?;
        if rec.intensity_topic().is_some() {
            let dir = out.join("intensity");
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            let p = dir.join(&name);
            match &frame.intensity {
                Some(IntensityBuf::Gray8(v)) => write_png_gray8(&p, cam.width, cam.height, v)?,
                Some(IntensityBuf::Gray16(v)) => write_png_u16(&p, cam.width, cam.height, v)?,
                Some(IntensityBuf::Rgb8(v)) => write_png_rgb8(&p, cam.width, cam.height, v)?,
                None => {
                    return Err(format!(
                        "{}: depth frame {} has no intensity image within half a frame period; a folder needs one per frame",
                        a.input.display(),
                        frame.index
                    )
                    .into())
                }
            }
        }
        stamps.push_str(&format!("{}\n", frame.stamp_ns));
        n += 1;
    }
    std::fs::write(out.join("timestamps.txt"), stamps)
        .map_err(|e| Error::io(out.join("timestamps.txt"), e))?;
    Ok(n)
}
