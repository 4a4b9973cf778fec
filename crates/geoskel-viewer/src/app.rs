//! The window: drawing only. Everything per frame that is not drawing (decoding,
//! tracking, the history) is in [`crate::player`]; the images drawn come from
//! [`crate::render`].

use crate::player::{OpenOptions, Shown};
use crate::render::Base;
use crate::worker::{Cmd, Settings, View, Worker};
use eframe::egui::{
    self, pos2, vec2, Align2, Color32, ColorImage, FontId, Pos2, Rect, Sense, Stroke,
    TextureHandle, TextureOptions,
};
use geoskel_core::io::mcap_out::BONES;
use geoskel_core::pose::{TrackState, LANDMARK_NAMES};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What the viewer does by itself (tests, screenshots, measurements).
#[derive(Debug, Clone, Default)]
pub struct Automation {
    /// Play from the start without waiting for the user.
    pub autoplay: bool,
    /// Save a screenshot here once `screenshot_after` frames have been shown.
    pub screenshot: Option<PathBuf>,
    /// Frames to show before the screenshot.
    pub screenshot_after: usize,
    /// Close after this many frames (after the screenshot, if any) and print the
    /// playback figures.
    pub exit_after: Option<usize>,
    /// The picture settings to start with (the defaults if `None`).
    pub settings: Option<Settings>,
}

/// The orbiting camera of the 3D view.
#[derive(Debug, Clone, Copy)]
struct Orbit {
    yaw: f32,
    pitch: f32,
    distance: f32,
}

impl Default for Orbit {
    fn default() -> Self {
        Orbit {
            yaw: 0.6,
            pitch: 0.25,
            distance: 3.0,
        }
    }
}

/// Playback figures: how often frames were shown and what each cost.
#[derive(Debug, Default)]
struct Playback {
    shown: VecDeque<Instant>,
    /// Wall time of each `ui` pass that showed a new frame (step, images, drawing
    /// commands), microseconds.
    frame_us: Vec<u32>,
    /// The playback thread's decode + track + images time of each frame shown.
    step_us: Vec<u32>,
    /// Frames that went out late (the first few of them).
    late_at: Vec<usize>,
    late_seen: u64,
    started: Option<Instant>,
    frames: u64,
}

impl Playback {
    fn fps(&self) -> f32 {
        match (self.shown.front(), self.shown.back()) {
            (Some(a), Some(b)) if self.shown.len() > 1 => {
                (self.shown.len() - 1) as f32 / (*b - *a).as_secs_f32().max(1e-6)
            }
            _ => 0.0,
        }
    }
    fn percentile_ms(&self, p: f64) -> f64 {
        if self.frame_us.is_empty() {
            return 0.0;
        }
        let mut v = self.frame_us.clone();
        v.sort_unstable();
        v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0
    }
}

/// A minimal file dialog: folders (recordings marked) and `.mcap` files.
#[derive(Debug)]
struct FileDialog {
    open: bool,
    dir: PathBuf,
    typed: String,
    entries: Vec<(String, bool, bool)>,
}

impl FileDialog {
    fn new(dir: PathBuf) -> Self {
        let mut d = FileDialog {
            open: false,
            typed: dir.display().to_string(),
            dir,
            entries: Vec::new(),
        };
        d.refresh();
        d
    }

    fn refresh(&mut self) {
        self.entries.clear();
        if let Ok(rd) = std::fs::read_dir(&self.dir) {
            for e in rd.flatten() {
                let p = e.path();
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with('.') {
                    continue;
                }
                if p.is_dir() {
                    self.entries
                        .push((name, true, p.join("camera.json").is_file()));
                } else if name.to_ascii_lowercase().ends_with(".mcap") {
                    self.entries.push((name, false, true));
                }
            }
        }
        self.entries
            .sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    }

    /// Shows the dialog; the path chosen, if one was.
    fn show(&mut self, ctx: &egui::Context) -> Option<PathBuf> {
        let mut chosen = None;
        let mut go: Option<PathBuf> = None;
        let mut open = self.open;
        egui::Window::new("Open a recording")
            .open(&mut open)
            .default_size(vec2(460.0, 420.0))
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    ui.label("Path");
                    let r = ui.text_edit_singleline(&mut self.typed);
                    if ui.button("Open").clicked()
                        || (r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)))
                    {
                        chosen = Some(PathBuf::from(self.typed.trim()));
                    }
                });
                ui.label(
                    "Folders marked ● are recordings; click one, or an .mcap file, to open it.",
                );
                ui.separator();
                egui::ScrollArea::vertical().show(ui, |ui| {
                    if ui.button(".. (up)").clicked() {
                        if let Some(p) = self.dir.parent() {
                            go = Some(p.to_path_buf());
                        }
                    }
                    for (name, is_dir, is_rec) in &self.entries {
                        let label = match (is_dir, is_rec) {
                            (true, true) => format!("[rec] {name}/"),
                            (true, false) => format!("{name}/"),
                            _ => name.clone(),
                        };
                        let r = ui.selectable_label(false, label);
                        if r.clicked() {
                            let p = self.dir.join(name);
                            if *is_rec {
                                chosen = Some(p);
                            } else {
                                go = Some(p);
                            }
                        }
                        if r.secondary_clicked() && *is_dir {
                            go = Some(self.dir.join(name));
                        }
                    }
                });
            });
        self.open = open;
        if let Some(d) = go {
            self.dir = d;
            self.typed = self.dir.display().to_string();
            self.refresh();
        }
        if chosen.is_some() {
            self.open = false;
        }
        chosen
    }
}

/// The 3D view's image and depth buffer, reused frame to frame.
#[derive(Default)]
struct Canvas {
    px: Vec<Color32>,
    z: Vec<f32>,
    tex: Option<TextureHandle>,
}

/// The viewer application.
pub struct ViewerApp {
    canvas: Canvas,
    passes: u64,
    worker: Option<Worker>,
    view: Option<Box<View>>,
    message: Option<String>,
    opts: OpenOptions,
    playing: bool,
    speed: f32,
    looping: bool,
    settings: Settings,
    texture: Option<TextureHandle>,
    texture_seq: u64,
    orbit: Orbit,
    playback: Playback,
    dialog: FileDialog,
    auto: Automation,
    shot: Arc<Mutex<Option<Arc<ColorImage>>>>,
    shot_state: u8,
    pending_open: Option<PathBuf>,
    opening: Option<Worker>,
}

impl ViewerApp {
    /// The app, opening `path` if given (a failure is shown in the window).
    pub fn new(path: Option<&Path>, opts: OpenOptions, auto: Automation) -> Self {
        let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        let mut app = ViewerApp {
            canvas: Canvas::default(),
            passes: 0,
            worker: None,
            view: None,
            message: None,
            opts,
            playing: auto.autoplay,
            speed: 1.0,
            looping: false,
            settings: auto.settings.unwrap_or_default(),
            texture: None,
            texture_seq: 0,
            orbit: Orbit::default(),
            playback: Playback::default(),
            dialog: FileDialog::new(cwd),
            auto,
            shot: Arc::new(Mutex::new(None)),
            shot_state: 0,
            pending_open: path.map(Path::to_path_buf),
            opening: None,
        };
        if app.pending_open.is_none() {
            app.dialog.open = true;
        }
        app
    }

    fn open(&mut self, ctx: &egui::Context, path: &Path) {
        // The recording before stays until the new one has opened.
        self.message = Some(format!("Opening {} …", path.display()));
        let w = Worker::spawn(
            path.to_path_buf(),
            self.opts.clone(),
            self.settings,
            self.playing,
            ctx.clone(),
        );
        self.send(Cmd::Play(false));
        self.opening = Some(w);
    }

    fn send(&self, c: Cmd) {
        if let Some(w) = &self.worker {
            w.send(c);
        }
    }

    /// Takes the newest view from the playback thread; true when it is a new frame.
    fn receive(&mut self) -> bool {
        if let Some(w) = &self.opening {
            match w.latest() {
                None => {}
                Some(Err(e)) => {
                    self.message = Some(format!("Could not open {}: {e}", w.path().display()));
                    self.opening = None;
                    if self.worker.is_some() {
                        self.send(Cmd::Play(self.playing));
                    }
                }
                Some(Ok(v)) => {
                    self.message = None;
                    self.worker = self.opening.take();
                    self.playback = Playback::default();
                    self.texture_seq = 0;
                    self.install(v);
                    self.send(Cmd::Speed(self.speed));
                    self.send(Cmd::Looping(self.looping));
                    return true;
                }
            }
        }
        let Some(w) = &self.worker else {
            return false;
        };
        match w.latest() {
            Some(Ok(v)) => {
                self.install(v);
                true
            }
            Some(Err(e)) => {
                self.message = Some(e);
                false
            }
            None => false,
        }
    }

    fn install(&mut self, v: Box<View>) {
        if let Some(old) = self.view.replace(v) {
            self.send(Cmd::Recycle(old));
        }
        if let Some(v) = &self.view {
            if !v.playing && self.playing {
                self.playing = false;
            }
        }
    }

    fn update_texture(&mut self, ctx: &egui::Context) {
        let Some(v) = self.view.as_ref() else {
            return;
        };
        if self.texture_seq == v.seq && self.texture.is_some() {
            return;
        }
        let c = v.camera;
        let img = ColorImage::new([c.width as usize, c.height as usize], v.pixels.clone());
        match &mut self.texture {
            // Created once, updated in place.
            Some(t) if t.size() == img.size => t.set_partial([0, 0], img, TextureOptions::NEAREST),
            Some(t) => t.set(img, TextureOptions::NEAREST),
            None => self.texture = Some(ctx.load_texture("frame", img, TextureOptions::NEAREST)),
        }
        self.texture_seq = v.seq;
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        let before = self.settings;
        let mut live_toggle: Option<bool> = None;
        ui.horizontal_wrapped(|ui| {
            if ui.button("Open…").clicked() {
                self.dialog.open = true;
                self.dialog.refresh();
            }
            match &self.worker {
                Some(w) => ui.monospace(w.path().display().to_string()),
                None => ui.label("no recording"),
            };
            ui.separator();
            let s = &mut self.settings;
            ui.selectable_value(&mut s.base, Base::Depth, "Depth");
            ui.selectable_value(&mut s.base, Base::Intensity, "Intensity");
            ui.separator();
            ui.checkbox(&mut s.overlays.geodesic, "Geodesic map");
            ui.checkbox(&mut s.overlays.segments, "Segment maps");
            ui.checkbox(&mut s.overlays.flow, "Optical flow");
            ui.checkbox(&mut s.overlays.dim_background, "Dim background");
            ui.separator();
            ui.add(
                egui::DragValue::new(&mut s.near_far.0)
                    .speed(0.05)
                    .range(0.0..=10.0)
                    .prefix("near ")
                    .suffix(" m"),
            );
            ui.add(
                egui::DragValue::new(&mut s.near_far.1)
                    .speed(0.05)
                    .range(0.1..=12.0)
                    .prefix("far ")
                    .suffix(" m"),
            );
            if let Some(v) = &self.view {
                if v.has_recorded {
                    ui.separator();
                    let mut live = v.live;
                    if ui.checkbox(&mut live, "Track live").changed() {
                        live_toggle = Some(live);
                    }
                }
            }
        });
        if self.settings != before {
            self.send(Cmd::Settings(self.settings));
        }
        if let Some(l) = live_toggle {
            self.send(Cmd::Live(l));
        }
    }

    fn transport(&mut self, ui: &mut egui::Ui) {
        let Some(v) = self.view.as_ref() else {
            return;
        };
        let (index, len) = (v.index, v.len.max(1));
        let mut cmds = Vec::new();
        ui.horizontal(|ui| {
            if ui.button("|<").on_hover_text("first frame").clicked() {
                cmds.push(Cmd::Seek(0));
            }
            if ui.button("<").on_hover_text("previous frame").clicked() {
                self.playing = false;
                cmds.push(Cmd::Play(false));
                cmds.push(Cmd::Seek(index.saturating_sub(1)));
            }
            let label = if self.playing { "Pause" } else { "Play" };
            if ui
                .add(egui::Button::new(label).min_size(vec2(56.0, 0.0)))
                .clicked()
            {
                self.playing = !self.playing;
                cmds.push(Cmd::Play(self.playing));
            }
            if ui.button(">").on_hover_text("next frame").clicked() {
                self.playing = false;
                cmds.push(Cmd::Step);
            }
            let speed = self.speed;
            egui::ComboBox::from_id_salt("speed")
                .selected_text(format!("{}×", self.speed))
                .width(60.0)
                .show_ui(ui, |ui| {
                    for s in [0.1f32, 0.25, 0.5, 1.0, 2.0, 4.0] {
                        ui.selectable_value(&mut self.speed, s, format!("{s}×"));
                    }
                });
            if self.speed != speed {
                cmds.push(Cmd::Speed(self.speed));
            }
            if ui.checkbox(&mut self.looping, "Loop").changed() {
                cmds.push(Cmd::Looping(self.looping));
            }
            let mut i = index;
            ui.spacing_mut().slider_width = (ui.available_width() - 120.0).max(100.0);
            if ui
                .add(egui::Slider::new(&mut i, 0..=len - 1).text("frame"))
                .changed()
            {
                cmds.push(Cmd::Seek(i));
            }
        });
        for c in cmds {
            self.send(c);
        }
    }

    fn side(&mut self, ui: &mut egui::Ui, frame_cpu_ms: Option<f32>) {
        let Some(v) = self.view.as_ref() else {
            return;
        };
        let Some(s) = v.shown else {
            return;
        };
        let (txt, col) = match s.state {
            TrackState::Tracking => ("tracking", Color32::from_rgb(90, 220, 90)),
            TrackState::Calibrating => ("calibrating", Color32::from_rgb(230, 200, 60)),
            TrackState::Lost => ("lost", Color32::from_rgb(240, 90, 80)),
        };
        ui.heading("Tracker");
        ui.horizontal(|ui| {
            ui.label("state");
            ui.colored_label(col, egui::RichText::new(txt).strong());
        });
        ui.label(format!(
            "frame {} / {}   {}",
            v.index,
            v.len,
            if v.live { "live" } else { "recorded poses" }
        ));
        let c = v.camera;
        ui.label(format!(
            "{}×{} at {:.0} fps, {}",
            c.width,
            c.height,
            c.fps,
            if v.has_intensity {
                "with intensity"
            } else {
                "no intensity (flow on depth)"
            }
        ));
        if v.live {
            ui.label(format!("foreground {} px", v.foreground));
        }
        ui.separator();
        ui.label(egui::RichText::new("This frame, ms").strong());
        if let Some(t) = s.timings {
            egui::Grid::new("timings").num_columns(2).show(ui, |ui| {
                for (k, (name, us)) in t.stages().iter().enumerate() {
                    ui.colored_label(STAGE_COLORS[k], *name);
                    ui.monospace(format!("{:7.2}", *us as f32 / 1000.0));
                    ui.end_row();
                }
            });
        } else {
            ui.label("no timings");
        }
        ui.separator();
        ui.label(egui::RichText::new("Viewer, ms").strong());
        egui::Grid::new("viewer").num_columns(2).show(ui, |ui| {
            ui.label("decode + track");
            ui.monospace(format!("{:7.2}", v.step_us as f32 / 1000.0));
            ui.end_row();
            ui.label("images");
            ui.monospace(format!("{:7.2}", v.render_us as f32 / 1000.0));
            ui.end_row();
            if let Some(ms) = frame_cpu_ms {
                ui.label("window (CPU)");
                ui.monospace(format!("{ms:7.2}"));
                ui.end_row();
            }
        });
        ui.monospace(format!(
            "shown {:5.1} fps of {:.0}",
            self.playback.fps(),
            c.fps * self.speed as f64
        ));
        ui.monospace(format!("late frames {}", v.late));
        if let Some(e) = &v.error {
            ui.separator();
            ui.colored_label(Color32::from_rgb(240, 90, 80), e);
        }
    }

    fn image_view(&self, ui: &mut egui::Ui, rect: Rect) {
        let (Some(v), Some(tex)) = (self.view.as_ref(), self.texture.as_ref()) else {
            return;
        };
        let c = v.camera;
        let proj = c.projection();
        let (w, h) = (c.width as f32, c.height as f32);
        let scale = (rect.width() / w).min(rect.height() / h);
        let r = Rect::from_center_size(rect.center(), vec2(w * scale, h * scale));
        let painter = ui.painter_at(rect);
        painter.image(
            tex.id(),
            r,
            Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0)),
            Color32::WHITE,
        );
        let to_screen = |q: [f32; 3]| -> Option<Pos2> {
            let px = proj.pixel_from_camera(q)?;
            Some(r.min + vec2(px[0] + 0.5, px[1] + 0.5) * scale)
        };
        if let Some(s) = &v.shown {
            draw_skeleton_2d(&painter, s, &to_screen);
        }
    }

    fn cloud_view(&mut self, ui: &mut egui::Ui, rect: Rect) {
        let resp = ui.allocate_rect(rect, Sense::drag());
        if resp.dragged() {
            let d = resp.drag_delta();
            self.orbit.yaw += d.x * 0.01;
            self.orbit.pitch = (self.orbit.pitch + d.y * 0.01).clamp(-1.5, 1.5);
        }
        if resp.hovered() {
            let z = ui.input(|i| i.smooth_scroll_delta.y);
            self.orbit.distance = (self.orbit.distance * (-z * 0.002).exp()).clamp(0.5, 15.0);
        }
        if resp.double_clicked() {
            self.orbit = Orbit::default();
        }
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_gray(18));
        let Some(v) = self.view.as_ref() else {
            return;
        };
        let s = v.shown;
        let joints = s.and_then(|s| s.joints);
        // Orbit about the pelvis, or the points' mean.
        let target = match joints {
            Some(j) => j[0],
            None if !v.cloud.is_empty() => {
                let n = v.cloud.len() as f32;
                let mut m = [0f32; 3];
                for (q, _) in &v.cloud {
                    for k in 0..3 {
                        m[k] += q[k] / n;
                    }
                }
                m
            }
            None => [0.0, 0.0, 2.5],
        };
        let o = self.orbit;
        let (sy, cy, sp, cp) = (o.yaw.sin(), o.yaw.cos(), o.pitch.sin(), o.pitch.cos());
        let f = rect.height().min(rect.width()) * 0.9;
        let center = rect.center();
        let project_d = |q: [f32; 3]| -> Option<(Pos2, f32)> {
            let (x, y, z) = (q[0] - target[0], q[1] - target[1], q[2] - target[2]);
            // Yaw about the vertical (the camera's y, pointing down), then pitch.
            let (x1, z1) = (cy * x - sy * z, sy * x + cy * z);
            let (y2, z2) = (cp * y - sp * z1, sp * y + cp * z1);
            let depth = o.distance + z2;
            if depth < 0.1 {
                return None;
            }
            Some((center + vec2(x1, y2) * (f / depth), depth))
        };
        let project = |q: [f32; 3]| project_d(q).map(|p| p.0);
        for (axis, col) in [
            ([0.3, 0.0, 0.0], Color32::from_rgb(200, 60, 60)),
            ([0.0, 0.3, 0.0], Color32::from_rgb(60, 200, 60)),
            ([0.0, 0.0, 0.3], Color32::from_rgb(60, 100, 230)),
        ] {
            let b = [
                target[0] + axis[0],
                target[1] + axis[1],
                target[2] + axis[2],
            ];
            if let (Some(pa), Some(pb)) = (project(target), project(b)) {
                painter.line_segment([pa, pb], Stroke::new(1.0, col));
            }
        }
        // The points splatted into an image here (with a depth test), drawn as one
        // texture: thousands of tiny triangles cost a software rasteriser far more.
        let ppp = ui.ctx().pixels_per_point();
        let cw = (rect.width() * ppp).max(1.0) as usize;
        let ch = (rect.height() * ppp).max(1.0) as usize;
        let canvas = &mut self.canvas;
        canvas.px.clear();
        canvas.px.resize(cw * ch, Color32::from_gray(18));
        canvas.z.clear();
        canvas.z.resize(cw * ch, f32::INFINITY);
        let r = (1.6 * ppp).round().max(1.0) as isize;
        for &(q, col) in &v.cloud {
            let Some((pq, d)) = project_d(q) else {
                continue;
            };
            let x0 = ((pq.x - rect.left()) * ppp) as isize - r / 2;
            let y0 = ((pq.y - rect.top()) * ppp) as isize - r / 2;
            for y in y0.max(0)..(y0 + r).min(ch as isize) {
                for x in x0.max(0)..(x0 + r).min(cw as isize) {
                    let i = y as usize * cw + x as usize;
                    if d < canvas.z[i] {
                        canvas.z[i] = d;
                        canvas.px[i] = col;
                    }
                }
            }
        }
        let img = ColorImage::new([cw, ch], canvas.px.clone());
        match &mut canvas.tex {
            Some(t) => t.set(img, TextureOptions::NEAREST),
            None => canvas.tex = Some(ui.ctx().load_texture("cloud", img, TextureOptions::NEAREST)),
        }
        if let Some(t) = &canvas.tex {
            painter.image(
                t.id(),
                rect,
                Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0)),
                Color32::WHITE,
            );
        }
        if let Some(j) = joints {
            for (a, b) in BONES {
                if let (Some(pa), Some(pb)) = (project(j[a]), project(j[b])) {
                    painter.line_segment([pa, pb], Stroke::new(3.0, BONE_COLOR));
                }
            }
            for q in j {
                if let Some(pq) = project(q) {
                    painter.circle_filled(pq, 4.0, JOINT_COLOR);
                }
            }
        }
        painter.text(
            rect.left_top() + vec2(6.0, 4.0),
            Align2::LEFT_TOP,
            "3D: drag to orbit, scroll to zoom, double-click to reset",
            FontId::proportional(12.0),
            Color32::from_gray(160),
        );
    }

    fn plot(&self, ui: &mut egui::Ui) {
        let (Some(v), Some(w)) = (self.view.as_ref(), self.worker.as_ref()) else {
            return;
        };
        let (rect, _) = ui.allocate_exact_size(vec2(ui.available_width(), 110.0), Sense::hover());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, Color32::from_gray(24));
        let cols = (rect.width() as usize).max(1);
        let n = v.len.max(1);
        // Per pixel column, the largest value of each stage over its frames.
        let mut series = vec![vec![f32::NAN; cols]; 7];
        let budget = 1000.0 / v.camera.fps as f32;
        let mut top = budget;
        if let Ok(h) = w.history().lock() {
            for (i, e) in h.iter().enumerate() {
                let Some((_, t)) = e else { continue };
                let c = (i * cols / n).min(cols - 1);
                for (k, (_, us)) in t.stages().iter().enumerate() {
                    let ms = *us as f32 / 1000.0;
                    let x = &mut series[k][c];
                    *x = if x.is_nan() { ms } else { x.max(ms) };
                    top = top.max(ms);
                }
            }
        }
        let y_of = |ms: f32| rect.bottom() - 4.0 - (ms / top) * (rect.height() - 18.0);
        painter.line_segment(
            [
                pos2(rect.left(), y_of(budget)),
                pos2(rect.right(), y_of(budget)),
            ],
            Stroke::new(1.0, Color32::from_gray(90)),
        );
        let gap = (cols / n).max(1) + 1;
        for (k, s) in series.iter().enumerate().rev() {
            let mut prev: Option<(usize, Pos2)> = None;
            for (c, &x) in s.iter().enumerate() {
                if x.is_nan() {
                    continue;
                }
                let q = pos2(rect.left() + c as f32 + 0.5, y_of(x));
                match prev {
                    Some((pc, a)) if c - pc <= gap => {
                        painter.line_segment([a, q], Stroke::new(1.0, STAGE_COLORS[k]));
                    }
                    _ => {
                        painter.circle_filled(q, 1.0, STAGE_COLORS[k]);
                    }
                }
                prev = Some((c, q));
            }
        }
        let x = rect.left() + (v.index as f32 + 0.5) / n as f32 * rect.width();
        painter.line_segment(
            [pos2(x, rect.top()), pos2(x, rect.bottom())],
            Stroke::new(1.0, Color32::WHITE),
        );
        painter.text(
            rect.left_top() + vec2(4.0, 2.0),
            Align2::LEFT_TOP,
            format!(
                "per-stage time over the recording, ms (top {top:.1}; gray line: the frame period {budget:.1} ms)"
            ),
            FontId::proportional(11.0),
            Color32::from_gray(170),
        );
    }

    fn automate(&mut self, ctx: &egui::Context) {
        let wants = self.auto.screenshot.is_some() || self.auto.exit_after.is_some();
        if !wants || self.shot_state == 3 {
            return;
        }
        let idle = self.opening.is_none() && self.pending_open.is_none();
        if self.view.is_none() {
            if !idle {
                return; // still opening
            }
            if let Some(m) = &self.message {
                // Nothing to show: say why and close rather than hang a test.
                println!("viewer: {m}");
                self.shot_state = 3;
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                return;
            }
        }
        // With a recording, frames shown; without (the file dialog), window passes.
        let shown = match self.view {
            Some(_) => self.playback.frames as usize,
            None => self.passes as usize / 3,
        };
        let at_end = !self.playing;
        let index = self.view.as_ref().map(|v| v.index);
        if let Some(path) = self.auto.screenshot.clone() {
            match self.shot_state {
                0 if shown >= self.auto.screenshot_after || (at_end && shown > 0) => {
                    // Stop where we are so that the picture is of this frame.
                    if self.auto.exit_after.is_none() {
                        self.playing = false;
                        self.send(Cmd::Play(false));
                    }
                    let slot = self.shot.clone();
                    let c2 = ctx.clone();
                    ctx.request_screenshot(move |img| {
                        if let Ok(mut s) = slot.lock() {
                            *s = Some(img);
                        }
                        c2.request_repaint();
                    });
                    self.shot_state = 1;
                }
                1 => {
                    let img = self.shot.lock().ok().and_then(|mut s| s.take());
                    if let Some(img) = img {
                        let [w, h] = img.size;
                        let rgb: Vec<u8> = img
                            .pixels
                            .iter()
                            .flat_map(|c| [c.r(), c.g(), c.b()])
                            .collect();
                        match geoskel_core::io::write_png_rgb8(&path, w as u32, h as u32, &rgb) {
                            Ok(()) => println!(
                                "viewer: screenshot {} ({w}x{h}) after {shown} frames, at frame {}",
                                path.display(),
                                index.map_or("none".to_string(), |i| i.to_string())
                            ),
                            Err(e) => println!("viewer: could not save the screenshot: {e}"),
                        }
                        self.shot_state = 2;
                    }
                }
                _ => {}
            }
            ctx.request_repaint();
        }
        let shot_done = self.auto.screenshot.is_none() || self.shot_state >= 2;
        let frames_done = match self.auto.exit_after {
            Some(n) => shown >= n || at_end,
            None => true,
        };
        if !(shot_done && frames_done) {
            return;
        }
        self.shot_state = 3;
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        let Some(v) = self.view.as_ref() else {
            println!("viewer: no recording opened");
            return;
        };
        let secs = self
            .playback
            .started
            .map_or(0.0, |s| s.elapsed().as_secs_f64());
        let mut tm: Vec<u32> = self
            .worker
            .as_ref()
            .and_then(|w| {
                w.history()
                    .lock()
                    .ok()
                    .map(|h| h.iter().flatten().map(|(_, t)| t.total_us).collect())
            })
            .unwrap_or_default();
        tm.sort_unstable();
        let med = tm.get(tm.len() / 2).copied().unwrap_or(0) as f64 / 1000.0;
        let mut st = self.playback.step_us.clone();
        st.sort_unstable();
        let step_med = st.get(st.len() / 2).copied().unwrap_or(0) as f64 / 1000.0;
        println!(
            "viewer: {} frames in {:.2} s = {:.1} fps shown (recording {:.1} fps × {}); late frames {} (at {:?}); window passes {}; per frame: tracker median {:.2} ms, decode + track + images median {:.2} ms, window pass median {:.2} ms, p95 {:.2} ms",
            shown,
            secs,
            if secs > 0.0 { shown.saturating_sub(1) as f64 / secs } else { 0.0 },
            v.camera.fps,
            self.speed,
            v.late,
            self.playback.late_at,
            self.passes,
            med,
            step_med,
            self.playback.percentile_ms(0.5),
            self.playback.percentile_ms(0.95),
        );
    }
}

const BONE_COLOR: Color32 = Color32::from_rgb(255, 230, 0);
const JOINT_COLOR: Color32 = Color32::from_rgb(255, 40, 40);
const LANDMARK_COLOR: Color32 = Color32::from_rgb(255, 255, 255);

const STAGE_COLORS: [Color32; 7] = [
    Color32::from_rgb(120, 170, 255),
    Color32::from_rgb(120, 230, 160),
    Color32::from_rgb(255, 200, 80),
    Color32::from_rgb(230, 120, 230),
    Color32::from_rgb(100, 220, 230),
    Color32::from_rgb(255, 120, 100),
    Color32::WHITE,
];

fn draw_skeleton_2d(
    painter: &egui::Painter,
    s: &Shown,
    to_screen: &dyn Fn([f32; 3]) -> Option<Pos2>,
) {
    if let Some(j) = s.joints {
        for (a, b) in BONES {
            if let (Some(pa), Some(pb)) = (to_screen(j[a]), to_screen(j[b])) {
                painter.line_segment([pa, pb], Stroke::new(3.0, BONE_COLOR));
            }
        }
        for q in j {
            if let Some(pq) = to_screen(q) {
                painter.circle_filled(pq, 4.0, JOINT_COLOR);
            }
        }
    }
    for (k, l) in s.landmarks.iter().enumerate() {
        let Some(q) = l.and_then(to_screen) else {
            continue;
        };
        painter.rect_stroke(
            Rect::from_center_size(q, vec2(8.0, 8.0)),
            0.0,
            Stroke::new(1.5, LANDMARK_COLOR),
            egui::StrokeKind::Middle,
        );
        painter.text(
            q + vec2(6.0, -6.0),
            Align2::LEFT_BOTTOM,
            LANDMARK_NAMES[k],
            FontId::proportional(11.0),
            LANDMARK_COLOR,
        );
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let t0 = Instant::now();
        self.passes += 1;
        let ctx = ui.ctx().clone();
        if let Some(p) = self.pending_open.take() {
            self.open(&ctx, &p);
        }
        // Files dropped on the window.
        let dropped = ctx.input(|i| {
            i.raw.dropped_files.iter().find_map(|f| {
                let p = f.path();
                (!p.as_os_str().is_empty()).then(|| p.to_path_buf())
            })
        });
        if let Some(p) = dropped {
            self.open(&ctx, &p);
        }
        if let Some(p) = self.dialog.show(&ctx) {
            self.open(&ctx, &p);
        }
        let new_frame = self.receive();
        if new_frame {
            let pb = &mut self.playback;
            pb.started.get_or_insert(t0);
            pb.frames += 1;
            pb.shown.push_back(t0);
            while pb.shown.len() > 2 && (t0 - pb.shown[0]).as_secs_f32() > 1.0 {
                pb.shown.pop_front();
            }
            if let Some(v) = &self.view {
                pb.step_us.push(v.step_us + v.render_us);
                if v.late > pb.late_seen {
                    pb.late_seen = v.late;
                    if pb.late_at.len() < 20 {
                        pb.late_at.push(v.index);
                    }
                }
            }
        }
        self.update_texture(&ctx);
        let cpu_ms = frame.info().cpu_usage.map(|s| s * 1000.0);
        egui::Panel::top("controls").show(ui, |ui| self.controls(ui));
        egui::Panel::bottom("transport").show(ui, |ui| {
            self.transport(ui);
            self.plot(ui);
        });
        egui::Panel::right("side")
            .default_size(270.0)
            .show(ui, |ui| self.side(ui, cpu_ms));
        egui::CentralPanel::default().show(ui, |ui| {
            if let Some(m) = &self.message {
                ui.colored_label(Color32::from_rgb(240, 90, 80), m);
            }
            if self.view.is_none() {
                ui.label("Open a recording (a folder with camera.json, or a ROS 2 .mcap file): the Open button, or drop it on the window.");
                return;
            }
            let full = ui.available_rect_before_wrap();
            let (a, b) = if full.width() > full.height() * 1.2 {
                let mid = full.left() + full.width() * 0.55;
                (
                    Rect::from_min_max(full.min, pos2(mid - 2.0, full.bottom())),
                    Rect::from_min_max(pos2(mid + 2.0, full.top()), full.max),
                )
            } else {
                let mid = full.top() + full.height() * 0.55;
                (
                    Rect::from_min_max(full.min, pos2(full.right(), mid - 2.0)),
                    Rect::from_min_max(pos2(full.left(), mid + 2.0), full.max),
                )
            };
            self.image_view(ui, a);
            self.cloud_view(ui, b);
        });
        if new_frame {
            let us = t0.elapsed().as_micros().min(u32::MAX as u128) as u32;
            self.playback.frame_us.push(us);
        }
        self.automate(&ctx);
    }
}
