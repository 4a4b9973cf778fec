//! The playback thread: owns the [`Player`], keeps the playback clock, and hands the
//! window finished [`View`]s (image, point cloud, pose, timings), so that decoding
//! and tracking the next frame overlap with drawing this one.

use crate::player::{OpenOptions, Player, Shown};
use crate::render::{self, Base, Overlays};
use eframe::egui::{self, Color32};
use geoskel_core::camera::Intrinsics;
use geoskel_core::{Timings, TrackState};
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How frames are turned into pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Depth or intensity under the overlays.
    pub base: Base,
    /// The tracker's buffers laid over it.
    pub overlays: Overlays,
    /// Depth colour map limits, metres.
    pub near_far: (f32, f32),
    /// Points of the 3D view at most.
    pub cloud_points: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            base: Base::Depth,
            overlays: Overlays {
                dim_background: true,
                ..Overlays::default()
            },
            near_far: (0.5, 4.5),
            cloud_points: 6_000,
        }
    }
}

/// What the window asks of the playback thread.
#[derive(Debug)]
pub enum Cmd {
    /// Play or pause.
    Play(bool),
    /// Playback speed, times the recording's rate.
    Speed(f32),
    /// Start again at the end.
    Looping(bool),
    /// Show frame `i`.
    Seek(usize),
    /// Pause and show the next frame.
    Step,
    /// Track live (or show the recorded poses).
    Live(bool),
    /// New picture settings: the frame is drawn again.
    Settings(Settings),
    /// A view the window is done with, for reuse.
    Recycle(Box<View>),
}

/// One frame, ready to draw.
#[derive(Debug, Clone)]
pub struct View {
    /// Counts the views sent.
    pub seq: u64,
    /// The frame's index.
    pub index: usize,
    /// Frames in the recording.
    pub len: usize,
    /// The recording's intrinsics.
    pub camera: Intrinsics,
    /// The image, `width × height`.
    pub pixels: Vec<Color32>,
    /// Camera-frame points and their colours, for the 3D view.
    pub cloud: Vec<([f32; 3], Color32)>,
    /// Pose, state and timings.
    pub shown: Option<Shown>,
    /// Decoding and tracking this frame, microseconds.
    pub step_us: u32,
    /// Drawing the image and the cloud, microseconds.
    pub render_us: u32,
    /// Foreground pixels (live tracking).
    pub foreground: usize,
    /// The frame has an intensity image.
    pub has_intensity: bool,
    /// Tracking live.
    pub live: bool,
    /// A recorded pose stream is loaded.
    pub has_recorded: bool,
    /// Playing (false once the end is reached without looping).
    pub playing: bool,
    /// Frames shown later than the clock wanted them.
    pub late: u64,
    /// The last error met, if any.
    pub error: Option<String>,
    /// The settings the picture was drawn with.
    pub settings: Option<Settings>,
}

impl Default for View {
    fn default() -> Self {
        View {
            seq: 0,
            index: 0,
            len: 0,
            camera: Intrinsics {
                width: 1,
                height: 1,
                fx: 1.0,
                fy: 1.0,
                cx: 0.0,
                cy: 0.0,
                depth_unit_m: 0.001,
                fps: 30.0,
            },
            pixels: Vec::new(),
            cloud: Vec::new(),
            shown: None,
            step_us: 0,
            render_us: 0,
            foreground: 0,
            has_intensity: false,
            live: false,
            has_recorded: false,
            playing: false,
            late: 0,
            error: None,
            settings: None,
        }
    }
}

/// State and timings of every frame shown so far (the plot).
pub type History = Arc<Mutex<Vec<Option<(TrackState, Timings)>>>>;

/// The window's end of a playback thread.
pub struct Worker {
    tx: Sender<Cmd>,
    rx: Receiver<Result<Box<View>, String>>,
    history: History,
    path: PathBuf,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Opens `path` on a new thread; the first message is the first frame's view or
    /// why the recording could not be opened. `ctx` is asked to repaint on each view.
    pub fn spawn(
        path: PathBuf,
        opts: OpenOptions,
        settings: Settings,
        play: bool,
        ctx: egui::Context,
    ) -> Worker {
        let (tx, cmd_rx) = mpsc::channel();
        let (view_tx, rx) = mpsc::channel();
        let history: History = Arc::new(Mutex::new(Vec::new()));
        let h = history.clone();
        let p = path.clone();
        let thread = std::thread::Builder::new()
            .name("geoskel-playback".into())
            .spawn(move || run(p, opts, settings, play, ctx, cmd_rx, view_tx, h))
            .ok();
        Worker {
            tx,
            rx,
            history,
            path,
            thread,
        }
    }

    /// The recording's path.
    pub fn path(&self) -> &PathBuf {
        &self.path
    }

    /// Sends a command (ignored once the thread has ended).
    pub fn send(&self, c: Cmd) {
        let _ = self.tx.send(c);
    }

    /// The newest message, if one came since the last call (older ones recycled).
    pub fn latest(&self) -> Option<Result<Box<View>, String>> {
        let mut last: Option<Result<Box<View>, String>> = None;
        loop {
            match self.rx.try_recv() {
                Ok(m) => {
                    if let Some(Ok(old)) = last.replace(m) {
                        self.send(Cmd::Recycle(old));
                    }
                }
                Err(mpsc::TryRecvError::Empty) => break,
                Err(mpsc::TryRecvError::Disconnected) => {
                    // Ended without a word: it can only have panicked.
                    if last.is_none() && self.thread.as_ref().is_some_and(|t| t.is_finished()) {
                        last = Some(Err(format!(
                            "{}: the playback thread stopped unexpectedly",
                            self.path.display()
                        )));
                    }
                    break;
                }
            }
        }
        last
    }

    /// The per-frame history.
    pub fn history(&self) -> &History {
        &self.history
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Closing the command channel ends the thread.
        let (tx, _) = mpsc::channel();
        drop(std::mem::replace(&mut self.tx, tx));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Draws the player's frame into `v`.
pub fn render_view(p: &Player, s: &Settings, v: &mut View) {
    let t0 = Instant::now();
    let c = *p.camera();
    let f = p.frame();
    v.index = p.index();
    v.len = p.len();
    v.camera = c;
    v.pixels.resize(c.pixels(), Color32::BLACK);
    match (&f.intensity, s.base) {
        (Some(i), Base::Intensity) => render::intensity_to_rgba(i, &mut v.pixels),
        _ => render::depth_to_rgba(
            &f.depth,
            c.depth_unit_m as f32,
            s.near_far.0,
            s.near_far.1,
            &mut v.pixels,
        ),
    }
    let (near, far) = s.near_far;
    let colour = |z: f32| render::turbo((z - near) / (far - near).max(1e-3));
    v.cloud.clear();
    if p.live() {
        render::overlay(p.tracker(), s.overlays, &mut v.pixels);
        let fg = p.tracker().foreground();
        v.foreground = fg.count;
        let stride = ((fg.count as f32 / s.cloud_points.max(1) as f32)
            .sqrt()
            .ceil() as usize)
            .max(1);
        for y in (fg.roi.y0..fg.roi.y1).step_by(stride) {
            for x in (fg.roi.x0..fg.roi.x1).step_by(stride) {
                let i = y * fg.width + x;
                let z = fg.depth_m[i];
                if z > 0.0 {
                    v.cloud.push((fg.point(i), colour(z)));
                }
            }
        }
    } else {
        // No tracker buffers: the depth image within the colour map's limits.
        v.foreground = 0;
        let proj = c.projection();
        let (w, h) = (c.width as usize, c.height as usize);
        let stride = ((w * h) as f32 / (4 * s.cloud_points.max(1)) as f32)
            .sqrt()
            .ceil()
            .max(1.0) as usize;
        for y in (0..h).step_by(stride) {
            for x in (0..w).step_by(stride) {
                let z = f.depth[y * w + x] as f32 * c.depth_unit_m as f32;
                if z > near && z < far {
                    v.cloud
                        .push((proj.camera_from_pixel(x as f32, y as f32, z), colour(z)));
                }
            }
        }
    }
    v.shown = Some(p.shown());
    v.step_us = p.step_us();
    v.has_intensity = f.intensity.is_some();
    v.live = p.live();
    v.has_recorded = p.has_recorded();
    v.error = p.error().map(str::to_string);
    v.settings = Some(*s);
    v.render_us = t0.elapsed().as_micros().min(u32::MAX as u128) as u32;
}

#[allow(clippy::too_many_arguments)]
fn run(
    path: PathBuf,
    opts: OpenOptions,
    mut settings: Settings,
    mut playing: bool,
    ctx: egui::Context,
    rx: Receiver<Cmd>,
    tx: Sender<Result<Box<View>, String>>,
    history: History,
) {
    let mut player = match Player::open(&path, &opts) {
        Ok(p) => p,
        Err(e) => {
            let _ = tx.send(Err(e));
            ctx.request_repaint();
            return;
        }
    };
    let mut spare: Vec<Box<View>> = Vec::new();
    let mut seq = 0u64;
    let mut speed = 1.0f32;
    let mut looping = false;
    let mut late = 0u64;
    let mut next_due: Option<Instant> = None;
    // A frame already decoded and tracked, waiting for its time.
    let mut pending: Option<Box<View>> = None;
    let sync_history = |p: &Player| {
        if let Ok(mut h) = history.lock() {
            h.clear();
            h.extend_from_slice(p.history());
        }
    };
    let post = |v: Box<View>, seq: &mut u64| {
        let mut v = v;
        *seq += 1;
        v.seq = *seq;
        let ok = tx.send(Ok(v)).is_ok();
        ctx.request_repaint();
        ok
    };
    let make = |p: &Player, s: &Settings, spare: &mut Vec<Box<View>>, playing, late| {
        let mut v = spare.pop().unwrap_or_default();
        render_view(p, s, &mut v);
        v.playing = playing;
        v.late = late;
        v
    };
    sync_history(&player);
    let v = make(&player, &settings, &mut spare, playing, late);
    if !post(v, &mut seq) {
        return;
    }
    loop {
        if playing && pending.is_none() {
            match player.step() {
                Ok(true) => {}
                Ok(false) if looping => {
                    let _ = player.go_to(0);
                }
                Ok(false) | Err(_) => playing = false,
            }
            if playing {
                sync_history(&player);
                pending = Some(make(&player, &settings, &mut spare, playing, late));
            } else {
                // The end (or an error): say so with the frame as it is.
                let v = make(&player, &settings, &mut spare, playing, late);
                if !post(v, &mut seq) {
                    return;
                }
                next_due = None;
            }
        }
        let period = Duration::from_secs_f64(1.0 / (player.camera().fps * speed as f64).max(0.1));
        let cmd = if playing && pending.is_some() {
            let due = *next_due.get_or_insert_with(Instant::now);
            rx.recv_timeout(due.saturating_duration_since(Instant::now()))
        } else {
            rx.recv().map_err(|_| RecvTimeoutError::Disconnected)
        };
        match cmd {
            Err(RecvTimeoutError::Disconnected) => return,
            Err(RecvTimeoutError::Timeout) => {
                if let Some(v) = pending.take() {
                    let now = Instant::now();
                    let due = next_due.unwrap_or(now);
                    let mut v = v;
                    // More than a period behind the clock: late, and the clock waits.
                    if now > due + period {
                        late += 1;
                        next_due = Some(now + period / 2);
                    } else {
                        next_due = Some(due + period);
                    }
                    v.late = late;
                    if !post(v, &mut seq) {
                        return;
                    }
                }
            }
            Ok(c) => {
                let mut redraw = false;
                match c {
                    Cmd::Recycle(v) => spare.push(v),
                    Cmd::Play(on) => {
                        // Play at the last frame starts again from the first.
                        if on && !playing && player.index() + 1 >= player.len() {
                            let _ = player.go_to(0);
                            redraw = true;
                        }
                        playing = on;
                        next_due = None;
                        if !on {
                            if let Some(v) = pending.take() {
                                spare.push(v);
                                redraw = true;
                            }
                        }
                        redraw |= !on;
                    }
                    Cmd::Speed(s) => {
                        speed = s.clamp(0.01, 100.0);
                        next_due = None;
                    }
                    Cmd::Looping(l) => looping = l,
                    Cmd::Seek(i) => {
                        if let Some(v) = pending.take() {
                            spare.push(v);
                        }
                        let _ = player.go_to(i);
                        next_due = None;
                        redraw = true;
                    }
                    Cmd::Step => {
                        playing = false;
                        if let Some(v) = pending.take() {
                            // Already one ahead: that is the next frame.
                            spare.push(v);
                        } else {
                            let _ = player.step();
                        }
                        redraw = true;
                    }
                    Cmd::Live(l) => {
                        if let Some(v) = pending.take() {
                            spare.push(v);
                        }
                        let _ = player.set_live(l);
                        redraw = true;
                    }
                    Cmd::Settings(s) => {
                        settings = s;
                        redraw = pending.is_none();
                        if let Some(v) = pending.take() {
                            // Drawn again with the new settings when due.
                            pending = Some({
                                spare.push(v);
                                make(&player, &settings, &mut spare, playing, late)
                            });
                        }
                    }
                }
                if redraw {
                    sync_history(&player);
                    let v = make(&player, &settings, &mut spare, playing, late);
                    if !post(v, &mut seq) {
                        return;
                    }
                }
            }
        }
    }
}
