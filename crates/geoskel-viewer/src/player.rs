//! The viewer's per-frame logic, apart from any drawing: a recording (folder or
//! MCAP) opened for random access, the tracker run live on the frame shown (or a
//! recorded pose stream), and the per-frame history for the timings plot.

use crate::poses::PoseStream;
use geoskel_core::camera::Intrinsics;
use geoskel_core::io::{Frame, IntensityBuf, McapFrames, McapRecording, Recording, TopicSelect};
use geoskel_core::pose::Pose;
use geoskel_core::{Timings, TrackState, Tracker, TrackerConfig};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How a recording is opened.
#[derive(Debug, Clone, Default)]
pub struct OpenOptions {
    /// A recorded pose stream to show instead of tracking live.
    pub poses: Option<PathBuf>,
    /// Tracker settings (a `TrackerConfig` JSON file); the defaults otherwise.
    pub config: Option<PathBuf>,
    /// Turn the optical-flow disambiguation off.
    pub no_flow: bool,
    /// MCAP topics, when they should not be found by type.
    pub topics: TopicSelect,
    /// The empty scene as a 16-bit PNG (instead of the recording's own).
    pub background_png: Option<PathBuf>,
    /// The empty scene's topic of an MCAP file. Without one (and without a PNG),
    /// a `sensor_msgs/msg/Image` topic whose name ends in `/background` is used.
    pub background_topic: Option<String>,
    /// The empty scene as the per-pixel median of the first N frames.
    pub background_frames: Option<usize>,
    /// Decoded MCAP frames kept for stepping back (default: 256 MB worth).
    pub mcap_cache_frames: Option<usize>,
}

/// Frames tracked before the one sought, after a jump, so that the tracker starts
/// from a settled state (about half a second at 30 fps).
pub const WARMUP_FRAMES: usize = 15;

/// Decoded MCAP frames kept for stepping back without re-reading the file.
const MCAP_CACHE_BYTES: usize = 256 << 20;

#[allow(clippy::large_enum_variant)]
enum Source {
    Folder(Recording, Frame),
    Mcap(Box<McapSource>),
}

struct McapSource {
    rec: McapRecording,
    stream: Option<McapFrames>,
    /// Index of the next frame the stream gives.
    next: usize,
    /// The most recent frames read, `cache[0]` being frame `cache_first`.
    cache: VecDeque<Frame>,
    cache_first: usize,
    cache_cap: usize,
    /// The stream ended (cleanly or not) after `next` frames.
    ended: bool,
    /// Why it ended early, when it did.
    end_error: Option<String>,
}

impl McapSource {
    /// Reads up to frame `i`; its slot in the cache.
    fn fetch(&mut self, i: usize) -> Result<usize, String> {
        if i >= self.cache_first && i < self.next {
            return Ok(i - self.cache_first);
        }
        if i >= self.next && self.ended {
            return Err(self.past_end(i));
        }
        if i < self.cache_first || self.stream.is_none() {
            // Behind the cache (or not started): read again from the start.
            self.stream = Some(self.rec.frames().map_err(|e| e.to_string())?);
            self.next = 0;
            self.cache.clear();
            self.cache_first = 0;
            self.ended = false;
            self.end_error = None;
        }
        while i >= self.next {
            let Some(stream) = self.stream.as_mut() else {
                return Err(self.past_end(i));
            };
            let mut f = if self.cache.len() >= self.cache_cap {
                self.cache_first += 1;
                self.cache.pop_front().unwrap_or_default()
            } else {
                Frame::default()
            };
            match stream.next_frame(&mut f) {
                Ok(true) => {
                    self.cache.push_back(f);
                    self.next += 1;
                }
                Ok(false) => {
                    self.ended = true;
                    return Err(self.past_end(i));
                }
                Err(e) => {
                    self.ended = true;
                    self.end_error = Some(e.to_string());
                    return Err(self.past_end(i));
                }
            }
        }
        Ok(i - self.cache_first)
    }

    fn past_end(&self, i: usize) -> String {
        match &self.end_error {
            Some(e) => format!(
                "frame {i}: the recording ends after {} frames: {e}",
                self.next
            ),
            None => format!("frame {i}: the recording has {} frames", self.next),
        }
    }
}

/// Messages on `topic` as the file's summary counts them (`None` for a file
/// without a summary or statistics, or one whose end is damaged).
pub fn summary_count(path: &Path, topic: &str) -> Option<u64> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::{Read, Seek};
    let mut file = std::fs::File::open(path).ok()?;
    let size = file.metadata().ok()?.len();
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(geoskel_core::io::mcap_in::MAX_RECORD),
    );
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).ok()?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => reader.notify_seeked(file.seek(to).ok()?),
        }
    }
    let summary = reader.finish()?;
    let stats = summary.stats.as_ref()?;
    let ids: Vec<u16> = summary
        .channels
        .iter()
        .filter(|(_, c)| c.topic == topic)
        .map(|(&id, _)| id)
        .collect();
    if ids.is_empty() {
        return None;
    }
    Some(
        ids.iter()
            .map(|id| stats.channel_message_counts.get(id).copied().unwrap_or(0))
            .sum(),
    )
}

/// What is shown for one frame, live or recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shown {
    /// The tracker's state.
    pub state: TrackState,
    /// The fitted joints, metres, camera frame.
    pub joints: Option<[[f32; 3]; 16]>,
    /// The landmarks.
    pub landmarks: [Option<[f32; 3]>; 11],
    /// The per-stage times of this frame.
    pub timings: Option<Timings>,
}

/// A recording being replayed.
pub struct Player {
    path: PathBuf,
    source: Source,
    camera: Intrinsics,
    len: usize,
    len_known: bool,
    tracker: Tracker,
    pose: Pose,
    recorded: Option<PoseStream>,
    live: bool,
    index: Option<usize>,
    last_tracked: Option<usize>,
    current: Frame,
    history: Vec<Option<(TrackState, Timings)>>,
    step_us: u32,
    error: Option<String>,
}

fn copy_frame(dst: &mut Frame, src: &Frame) {
    dst.index = src.index;
    dst.stamp_ns = src.stamp_ns;
    dst.log_time_ns = src.log_time_ns;
    dst.depth.clear();
    dst.depth.extend_from_slice(&src.depth);
    match (&mut dst.intensity, &src.intensity) {
        (Some(IntensityBuf::Gray8(d)), Some(IntensityBuf::Gray8(s)))
        | (Some(IntensityBuf::Rgb8(d)), Some(IntensityBuf::Rgb8(s))) => {
            d.clear();
            d.extend_from_slice(s);
        }
        (Some(IntensityBuf::Gray16(d)), Some(IntensityBuf::Gray16(s))) => {
            d.clear();
            d.extend_from_slice(s);
        }
        (d, s) => *d = s.clone(),
    }
}

impl Player {
    /// Opens a recording folder or an `.mcap` file.
    ///
    /// Fails with a message naming the file and what was wrong (the core's typed
    /// errors, rendered), never a panic.
    pub fn open(path: &Path, opts: &OpenOptions) -> Result<Player, String> {
        if !path.exists() {
            return Err(format!(
                "{}: no such file or folder (expected a recording folder or an .mcap file)",
                path.display()
            ));
        }
        let (source, camera, background, len, len_known) = if path.is_dir() {
            let rec = Recording::open(path).map_err(|e| e.to_string())?;
            let cam = *rec.camera();
            let bg = rec.background().map(<[u16]>::to_vec);
            let n = rec.len();
            (Source::Folder(rec, Frame::default()), cam, bg, n, true)
        } else {
            let mut rec = McapRecording::open(path, &opts.topics).map_err(|e| e.to_string())?;
            let topic = opts.background_topic.clone().or_else(|| {
                (opts.background_png.is_none() && opts.background_frames.is_none())
                    .then(|| {
                        rec.topics()
                            .iter()
                            .find(|t| {
                                t.topic.ends_with("/background")
                                    && t.schema == "sensor_msgs/msg/Image"
                                    && t.topic != rec.depth_topic()
                            })
                            .map(|t| t.topic.clone())
                    })
                    .flatten()
            });
            if let Some(t) = topic {
                rec.background_from_topic(&t).map_err(|e| e.to_string())?;
            }
            let cam = *rec.camera();
            let bg = rec.background().map(<[u16]>::to_vec);
            let n = summary_count(path, rec.depth_topic()).unwrap_or(0) as usize;
            let frame_bytes = (cam.pixels() * 2).max(1);
            let src = McapSource {
                rec,
                stream: None,
                next: 0,
                cache: VecDeque::new(),
                cache_first: 0,
                cache_cap: opts
                    .mcap_cache_frames
                    .unwrap_or(MCAP_CACHE_BYTES / frame_bytes)
                    .clamp(2, 4096),
                ended: false,
                end_error: None,
            };
            (Source::Mcap(Box::new(src)), cam, bg, n, n > 0)
        };
        let mut background = background;
        if let Some(png) = &opts.background_png {
            let mut v = Vec::new();
            let (w, h) = geoskel_core::io::read_png_u16(png, &mut v).map_err(|e| e.to_string())?;
            if (w, h) != (camera.width, camera.height) {
                return Err(format!(
                    "{}: expected a background of {}x{} pixels, got {w}x{h}",
                    png.display(),
                    camera.width,
                    camera.height
                ));
            }
            background = Some(match &source {
                Source::Mcap(m) => m.rec.undistort_depth(v),
                Source::Folder(..) => v,
            });
        }
        let mut source = source;
        if let Some(n) = opts.background_frames {
            if n == 0 {
                return Err("background frames: expected at least 1 frame, got 0".into());
            }
            let mut frames = Vec::with_capacity(n);
            for i in 0..n.min(len.max(n)) {
                let f = match &mut source {
                    Source::Folder(rec, scratch) => {
                        if i >= rec.len() {
                            break;
                        }
                        rec.read_frame(i, scratch).map_err(|e| e.to_string())?;
                        &*scratch
                    }
                    Source::Mcap(m) => match m.fetch(i) {
                        Ok(slot) => &m.cache[slot],
                        Err(_) => break,
                    },
                };
                frames.push(f.depth.clone());
            }
            if frames.is_empty() {
                return Err(format!(
                    "{}: no frames to take a background from",
                    path.display()
                ));
            }
            background = Some(geoskel_core::io::median_background(&frames));
        }
        let mut config: TrackerConfig = match &opts.config {
            Some(p) => {
                let text =
                    std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
                serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?
            }
            None => TrackerConfig::default(),
        };
        if opts.no_flow {
            config.occlusion.enabled = false;
        }
        let tracker =
            Tracker::new(config, camera, background.as_deref()).map_err(|e| e.to_string())?;
        let recorded = match &opts.poses {
            Some(p) => Some(PoseStream::read(p)?),
            None => None,
        };
        let live = recorded.is_none();
        let mut p = Player {
            path: path.to_path_buf(),
            source,
            camera,
            len,
            len_known,
            tracker,
            pose: Pose::default(),
            recorded,
            live,
            index: None,
            last_tracked: None,
            current: Frame::default(),
            history: vec![None; len],
            step_us: 0,
            error: None,
        };
        if len == 0 && len_known {
            return Err(format!("{}: the recording has no frames", path.display()));
        }
        p.go_to(0)?;
        Ok(p)
    }

    /// The file or folder opened.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The camera's intrinsics.
    pub fn camera(&self) -> &Intrinsics {
        &self.camera
    }

    /// Frames in the recording (for an MCAP file without a summary, those read so
    /// far plus one until its end is reached).
    pub fn len(&self) -> usize {
        if self.len_known {
            self.len
        } else {
            self.len + 1
        }
    }

    /// True for a recording without frames (never, for one that opened).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The frame shown.
    pub fn index(&self) -> usize {
        self.index.unwrap_or(0)
    }

    /// The frame shown: depth and intensity as decoded.
    pub fn frame(&self) -> &Frame {
        &self.current
    }

    /// The tracker, whose buffers (foreground, geodesic map, segment maps, flow)
    /// describe the frame shown when tracking live.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The last live pose.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// Whether the tracker runs on each frame (else the recorded poses are shown).
    pub fn live(&self) -> bool {
        self.live
    }

    /// A recorded pose stream was given.
    pub fn has_recorded(&self) -> bool {
        self.recorded.is_some()
    }

    /// Switches between live tracking and the recorded poses; the frame is shown
    /// again in the new mode.
    pub fn set_live(&mut self, live: bool) -> Result<(), String> {
        let live = live || self.recorded.is_none();
        if live != self.live {
            self.live = live;
            self.last_tracked = None;
            let i = self.index();
            self.index = None;
            self.go_to(i)?;
        }
        Ok(())
    }

    /// The last error met while stepping (shown in the window), if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Wall time of the last step (decoding and tracking), microseconds.
    pub fn step_us(&self) -> u32 {
        self.step_us
    }

    /// State and timings of every frame shown so far (for the plot).
    pub fn history(&self) -> &[Option<(TrackState, Timings)>] {
        &self.history
    }

    /// What to draw for the frame shown.
    pub fn shown(&self) -> Shown {
        if self.live {
            Shown {
                state: self.pose.state,
                joints: self.pose.joints,
                landmarks: self.pose.landmarks,
                timings: Some(self.pose.timings),
            }
        } else {
            match self.recorded.as_ref().and_then(|r| r.get(self.index())) {
                Some(r) => Shown {
                    state: r.state,
                    joints: r.joints,
                    landmarks: r.landmarks,
                    timings: r.timings,
                },
                None => Shown {
                    state: TrackState::Lost,
                    joints: None,
                    landmarks: [None; 11],
                    timings: None,
                },
            }
        }
    }

    fn fetch(&mut self, i: usize) -> Result<(), String> {
        let f: &Frame = match &mut self.source {
            Source::Folder(rec, scratch) => {
                rec.read_frame(i, scratch).map_err(|e| e.to_string())?;
                scratch
            }
            Source::Mcap(m) => {
                let r = m.fetch(i);
                if m.ended && (!self.len_known || m.next < self.len) {
                    // The end found while reading (the summary may have promised more).
                    self.len = m.next;
                    self.len_known = true;
                    self.history.truncate(self.len);
                }
                &m.cache[r?]
            }
        };
        copy_frame(&mut self.current, f);
        if !self.len_known && i >= self.len {
            self.len = i + 1;
        }
        if self.history.len() < self.len {
            self.history.resize(self.len, None);
        }
        Ok(())
    }

    fn track_current(&mut self) -> Result<(), String> {
        let intensity = self.current.intensity.as_ref().map(IntensityBuf::view);
        self.tracker
            .track(
                &self.current.depth,
                intensity,
                self.current.stamp_ns,
                &mut self.pose,
            )
            .map_err(|e| format!("frame {}: {e}", self.current.index))?;
        let i = self.current.index;
        self.last_tracked = Some(i);
        if let Some(h) = self.history.get_mut(i) {
            *h = Some((self.pose.state, self.pose.timings));
        }
        Ok(())
    }

    /// Shows frame `i` (clamped to the recording): decodes it and, when tracking
    /// live, tracks it — after the frame before it, or after a reset and
    /// [`WARMUP_FRAMES`] frames when jumping.
    pub fn go_to(&mut self, i: usize) -> Result<(), String> {
        let t0 = Instant::now();
        let r = self.go_to_inner(i);
        self.step_us = t0.elapsed().as_micros().min(u32::MAX as u128) as u32;
        match &r {
            Ok(()) => self.error = None,
            Err(e) => self.error = Some(e.clone()),
        }
        r
    }

    fn go_to_inner(&mut self, i: usize) -> Result<(), String> {
        let i = i.min(self.len().saturating_sub(1));
        if self.index == Some(i) && (!self.live || self.last_tracked == Some(i)) {
            return Ok(());
        }
        if !self.live {
            self.fetch(i)?;
            if let Some(r) = self.recorded.as_ref().and_then(|r| r.get(i)) {
                if let (Some(t), Some(h)) = (r.timings, self.history.get_mut(i)) {
                    *h = Some((r.state, t));
                }
            }
            self.index = Some(i);
            return Ok(());
        }
        let from = match self.last_tracked {
            Some(l) if l + 1 == i => i,
            _ => {
                self.tracker.reset();
                i.saturating_sub(WARMUP_FRAMES)
            }
        };
        for k in from..=i {
            self.fetch(k)?;
            self.track_current()?;
        }
        self.index = Some(i);
        Ok(())
    }

    /// Shows the next frame; `Ok(false)` at the end of the recording.
    pub fn step(&mut self) -> Result<bool, String> {
        let next = self.index.map_or(0, |i| i + 1);
        if self.len_known && next >= self.len {
            return Ok(false);
        }
        match self.go_to(next) {
            Ok(()) => Ok(self.index == Some(next)),
            Err(e) if self.len_known && next >= self.len => {
                // The end of an MCAP file found while reading.
                self.error = None;
                let _ = e;
                Ok(false)
            }
            Err(e) => Err(e),
        }
    }
}
