//! `geoskel-viewer <recording.mcap | folder> [--poses poses.jsonl]`

use clap::Parser;
use geoskel_core::io::TopicSelect;
use geoskel_viewer::{Automation, OpenOptions, ViewerApp};
use std::path::PathBuf;
use std::process::ExitCode;

/// Replays a depth recording and shows what the geoskel tracker sees.
#[derive(Parser, Debug)]
#[command(name = "geoskel-viewer", version)]
struct Args {
    /// A recording folder or a ROS 2 .mcap file (or open one from the window).
    recording: Option<PathBuf>,
    /// Show this pose stream (.jsonl, as `track --out` writes it) instead of tracking
    /// live; live tracking can still be switched on in the window.
    #[arg(long)]
    poses: Option<PathBuf>,
    /// Tracker settings (TrackerConfig JSON).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Turn the optical-flow disambiguation off.
    #[arg(long)]
    no_flow: bool,
    /// MCAP depth topic (found by type if not given).
    #[arg(long)]
    depth_topic: Option<String>,
    /// MCAP intensity topic (found by type if not given).
    #[arg(long)]
    intensity_topic: Option<String>,
    /// MCAP CameraInfo topic (found by type if not given).
    #[arg(long)]
    camera_info_topic: Option<String>,
    /// The empty scene as a 16-bit PNG.
    #[arg(long, conflicts_with_all = ["background_topic", "background_frames"])]
    background: Option<PathBuf>,
    /// The empty scene's MCAP topic (default: an Image topic ending in /background).
    #[arg(long, conflicts_with = "background_frames")]
    background_topic: Option<String>,
    /// The empty scene as the per-pixel median of the first N frames.
    #[arg(long)]
    background_frames: Option<usize>,
    /// Overlays to start with, comma-separated: geodesic, segments, flow, nodim.
    #[arg(long, value_delimiter = ',')]
    overlay: Vec<String>,
    /// Show the intensity image under the overlays (depth otherwise).
    #[arg(long)]
    intensity: bool,
    /// Start playing at once.
    #[arg(long)]
    play: bool,
    /// Play, save a screenshot (PNG) after --after frames, and close.
    #[arg(long)]
    screenshot: Option<PathBuf>,
    /// Frames shown before the screenshot.
    #[arg(long, default_value_t = 10)]
    after: usize,
    /// Play this many frames, print the playback figures (fps shown, frame time,
    /// late frames) and close.
    #[arg(long)]
    exit_after: Option<usize>,
    /// Window size, pixels.
    #[arg(long, default_value_t = 1280.0)]
    width: f32,
    /// Window size, pixels.
    #[arg(long, default_value_t = 800.0)]
    height: f32,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let opts = OpenOptions {
        poses: args.poses.clone(),
        config: args.config.clone(),
        no_flow: args.no_flow,
        topics: TopicSelect {
            depth: args.depth_topic.clone(),
            intensity: args.intensity_topic.clone(),
            camera_info: args.camera_info_topic.clone(),
            ..TopicSelect::default()
        },
        background_png: args.background.clone(),
        background_topic: args.background_topic.clone(),
        background_frames: args.background_frames,
        mcap_cache_frames: None,
    };
    let mut settings = geoskel_viewer::worker::Settings::default();
    for o in &args.overlay {
        match o.as_str() {
            "geodesic" => settings.overlays.geodesic = true,
            "segments" => settings.overlays.segments = true,
            "flow" => settings.overlays.flow = true,
            "nodim" => settings.overlays.dim_background = false,
            other => {
                eprintln!("geoskel-viewer: error: --overlay: expected geodesic, segments, flow or nodim, got {other:?}");
                return ExitCode::from(2);
            }
        }
    }
    if args.intensity {
        settings.base = geoskel_viewer::render::Base::Intensity;
    }
    let auto = Automation {
        settings: Some(settings),
        autoplay: args.play || args.screenshot.is_some() || args.exit_after.is_some(),
        screenshot: args.screenshot.clone(),
        screenshot_after: args.after,
        exit_after: args.exit_after,
    };
    let native = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("geoskel viewer")
            .with_inner_size([args.width, args.height])
            .with_drag_and_drop(true),
        renderer: eframe::Renderer::Glow,
        // No per-pixel noise: cheaper on a software rasteriser, exact colours for tests.
        dithering: false,
        ..Default::default()
    };
    let path = args.recording.clone();
    let r = eframe::run_native(
        "geoskel viewer",
        native,
        Box::new(move |_cc| Ok(Box::new(ViewerApp::new(path.as_deref(), opts, auto)))),
    );
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("geoskel-viewer: error: {e} (is there a display? set DISPLAY, or run under xvfb-run)");
            ExitCode::FAILURE
        }
    }
}
