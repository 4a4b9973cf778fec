//! `synth`: renders synthetic recordings (folders of FORMATS.md, or ROS 2 MCAP).

use clap::Parser;
use geoskel_core::synth::{
    write_recording_with, BodyShape, CameraProfile, IntensityFormat, Motion, Scene,
};
use std::path::PathBuf;
use std::process::ExitCode;

/// Render a synthetic person performing a scripted motion into a recording folder, or
/// into a ROS 2 MCAP file when OUT ends in .mcap (realsense-ros's topics; the empty
/// scene on /camera/camera/depth/background; no ground truth).
///
/// Examples:
///   synth --profile tof --body average --motion wave --frames 60 out/tof_wave
///   synth --profile kinect --motion punch out/kinect_punch.mcap
#[derive(Parser, Debug)]
#[command(name = "synth", version, verbatim_doc_comment)]
struct Args {
    /// Output folder (created), or an .mcap file.
    out: PathBuf,
    /// Camera profile: kinect or tof.
    #[arg(long, default_value = "kinect")]
    profile: String,
    /// Body: short, average or tall.
    #[arg(long, default_value = "average")]
    body: String,
    /// Motion: wave, arms_raised, hand_front, arms_cross, punch, kick, squat, step_sideways.
    #[arg(long, default_value = "wave")]
    motion: String,
    /// Number of frames (default: one second of T-pose and five of motion).
    #[arg(long)]
    frames: Option<usize>,
    /// Intensity images: native (RGB / 16-bit amplitude), gray8 or none.
    #[arg(long, default_value = "native")]
    intensity: String,
    /// Noise seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let Some(profile) = CameraProfile::from_name(&a.profile) else {
        eprintln!(
            "synth: error: unknown profile {:?}, expected kinect or tof",
            a.profile
        );
        return ExitCode::FAILURE;
    };
    let body = match a.body.as_str() {
        "short" => BodyShape::SHORT,
        "average" => BodyShape::AVERAGE,
        "tall" => BodyShape::TALL,
        other => {
            eprintln!("synth: error: unknown body {other:?}, expected short, average or tall");
            return ExitCode::FAILURE;
        }
    };
    let Some(motion) = Motion::from_name(&a.motion) else {
        eprintln!("synth: error: unknown motion {:?}", a.motion);
        return ExitCode::FAILURE;
    };
    let intensity = match a.intensity.as_str() {
        "native" => IntensityFormat::Native,
        "gray8" => IntensityFormat::Gray8,
        "none" => IntensityFormat::None,
        other => {
            eprintln!(
                "synth: error: unknown intensity format {other:?}, expected native, gray8 or none"
            );
            return ExitCode::FAILURE;
        }
    };
    let mut scene = Scene::new(profile, body, motion);
    scene.seed = a.seed;
    let frames = a.frames.unwrap_or_else(|| scene.default_frames());
    let written = if a.out.extension().and_then(|e| e.to_str()) == Some("mcap") {
        geoskel_core::synth::write_mcap(&scene, frames, &a.out, intensity)
    } else {
        write_recording_with(&scene, frames, &a.out, intensity)
    };
    match written {
        Ok(r) => {
            println!("wrote {} frames to {}", r.frames, a.out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("synth: error: {e}");
            ExitCode::FAILURE
        }
    }
}
