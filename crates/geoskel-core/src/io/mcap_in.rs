//! ROS 2 recordings in MCAP (`ros2 bag record -s mcap`), read as a stream: chunked or
//! not, zstd- or lz4-compressed, never the whole file in memory. Depth and intensity
//! topics are found by message type and encoding (or named), the intrinsics come from
//! the depth camera's `sensor_msgs/msg/CameraInfo`, and intensity is paired with depth
//! by time stamp (nearest, within half a frame period).

use super::ros::{self, CameraInfo};
use super::{Frame, IntensityBuf};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use std::collections::{BTreeMap, VecDeque};
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// ROS 2 type names.
pub const IMAGE: &str = "sensor_msgs/msg/Image";
/// See [`IMAGE`].
pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";

/// Which topics to read; `None` = find them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicSelect {
    /// The depth images (`sensor_msgs/msg/Image`, 16UC1 or 32FC1).
    pub depth: Option<String>,
    /// The intensity images (mono8, mono16, rgb8, bgr8), pixel-aligned with depth.
    pub intensity: Option<String>,
    /// Leave intensity out even where a topic is found.
    pub no_intensity: bool,
    /// The depth camera's `sensor_msgs/msg/CameraInfo`.
    pub camera_info: Option<String>,
    /// Intrinsics given instead of a CameraInfo (a `camera.json`).
    pub camera: Option<Intrinsics>,
}

/// What a recording holds on one topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Message type (schema name).
    pub schema: String,
    /// Message encoding (`cdr` for ROS 2).
    pub message_encoding: String,
    /// Messages seen.
    pub messages: u64,
    /// For images: the encoding and size of the first message.
    pub image: Option<(String, u32, u32)>,
    /// First and last log time, nanoseconds.
    pub time_ns: (u64, u64),
}

/// A file that counts the bytes read from it (for progress).
struct Counted {
    file: std::fs::File,
    read: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl std::io::Read for Counted {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.file.read(buf)?;
        self.read
            .fetch_add(n as u64, std::sync::atomic::Ordering::Relaxed);
        Ok(n)
    }
}

type Stream = mcap::io::MessageReader<BufReader<Counted>>;

/// The largest MCAP record read: an image of the largest side geoskel takes, at
/// 4 bytes a pixel (32FC1), and room for its header.
pub const MAX_RECORD: usize = (crate::camera::MAX_IMAGE_SIDE as usize).pow(2) * 4 + (1 << 20);

fn open_stream(path: &Path) -> Result<Stream> {
    Ok(open_counted(path)?.0)
}

fn open_counted(path: &Path) -> Result<(Stream, std::sync::Arc<std::sync::atomic::AtomicU64>)> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut magic = [0u8; 8];
    use std::io::Read;
    let n = (&file).read(&mut magic).map_err(|e| Error::io(path, e))?;
    if n < 8 || &magic != b"\x89MCAP0\r\n" {
        return Err(Error::Mcap {
            path: path.to_path_buf(),
            topic: None,
            frame: None,
            message: format!(
                "expected an MCAP file (starting with the bytes 89 4D 43 41 50 30 0D 0A), got {}",
                if n == 0 {
                    "an empty file".to_string()
                } else {
                    format!("{:02X?}", &magic[..n])
                }
            ),
        });
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let read = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let counted = Counted {
        file,
        read: read.clone(),
    };
    Ok((
        mcap::io::MessageReader::new_with_options(
            BufReader::with_capacity(1 << 16, counted),
            // A record's length comes from the file: without a limit a damaged or
            // hostile file asks for any amount of memory (and aborts the process).
            mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(MAX_RECORD),
        ),
        read,
    ))
}

fn mcap_error(path: &Path, messages: u64, e: mcap::McapError) -> Error {
    use mcap::McapError as M;
    match e {
        M::UnexpectedEof | M::UnexpectedEoc => Error::Truncated {
            path: path.to_path_buf(),
            messages,
            message: e.to_string(),
        },
        M::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => Error::Truncated {
            path: path.to_path_buf(),
            messages,
            message: io.to_string(),
        },
        other => Error::Mcap {
            path: path.to_path_buf(),
            topic: None,
            frame: None,
            message: format!("not a readable MCAP file after {messages} messages: {other}"),
        },
    }
}

fn note(map: &mut BTreeMap<String, TopicInfo>, m: &mcap::Message) {
    let schema = m
        .channel
        .schema
        .as_ref()
        .map(|s| s.name.clone())
        .unwrap_or_default();
    let e = map
        .entry(m.channel.topic.clone())
        .or_insert_with(|| TopicInfo {
            topic: m.channel.topic.clone(),
            schema: schema.clone(),
            message_encoding: m.channel.message_encoding.clone(),
            messages: 0,
            image: None,
            time_ns: (m.log_time, m.log_time),
        });
    e.messages += 1;
    e.time_ns.0 = e.time_ns.0.min(m.log_time);
    e.time_ns.1 = e.time_ns.1.max(m.log_time);
    if e.image.is_none() && schema == IMAGE && m.channel.message_encoding == "cdr" {
        if let Ok(img) = ros::parse_image(&m.data) {
            e.image = Some((img.encoding.to_string(), img.width, img.height));
        }
    }
}

/// Every topic of the file, by a full streaming pass (for `track --list`). A file
/// that ends early lists what came before, and says so in the error it returns
/// alongside.
pub fn list_topics(path: &Path) -> Result<(Vec<TopicInfo>, Option<Error>)> {
    let mut map = BTreeMap::new();
    let mut n = 0u64;
    let mut err = None;
    for m in open_stream(path)? {
        match m {
            Ok(m) => {
                note(&mut map, &m);
                n += 1;
            }
            Err(e) => {
                err = Some(mcap_error(path, n, e));
                break;
            }
        }
    }
    Ok((map.into_values().collect(), err))
}

/// An MCAP recording, opened: its topics chosen and its intrinsics read.
#[derive(Debug, Clone)]
pub struct McapRecording {
    path: PathBuf,
    depth_topic: String,
    intensity_topic: Option<String>,
    info_topic: Option<String>,
    camera: Intrinsics,
    frame_id: String,
    undistort: Option<Vec<u32>>,
    background: Option<Vec<u16>>,
    topics: Vec<TopicInfo>,
    depth_messages: u64,
}

/// Messages read to find the topics (ros2 bag writes every topic within its first
/// seconds).
const DISCOVERY_MESSAGES: u64 = 2000;
/// ... or this much log time, nanoseconds.
const DISCOVERY_NS: u64 = 3_000_000_000;

fn is_depth_encoding(e: &str) -> bool {
    matches!(e, "16UC1" | "32FC1")
}
fn is_intensity_encoding(e: &str) -> bool {
    matches!(e, "mono8" | "8UC1" | "mono16" | "rgb8" | "bgr8")
}

impl McapRecording {
    /// Opens `path`, reading its first seconds to find the topics and the intrinsics.
    ///
    /// Fails with [`Error::Io`] (no file), [`Error::Mcap`] (not an MCAP, not ROS 2
    /// CDR, no depth topic or several without a choice, an unknown encoding, depth and
    /// intensity of different sizes, no CameraInfo, a distortion model geoskel does not
    /// know), or [`Error::Truncated`] when the file ends before a depth frame.
    pub fn open(path: impl AsRef<Path>, sel: &TopicSelect) -> Result<McapRecording> {
        let path = path.as_ref().to_path_buf();
        let err = |topic: Option<&str>, message: String| Error::Mcap {
            path: path.clone(),
            topic: topic.map(str::to_string),
            frame: None,
            message,
        };
        let mut map = BTreeMap::new();
        let mut infos: BTreeMap<String, CameraInfo> = BTreeMap::new();
        let mut n = 0u64;
        let mut first = None;
        let mut truncated = None;
        for m in open_stream(&path)? {
            let m = match m {
                Ok(m) => m,
                Err(e) => {
                    truncated = Some(mcap_error(&path, n, e));
                    break;
                }
            };
            n += 1;
            note(&mut map, &m);
            let schema = m.channel.schema.as_ref().map(|s| s.name.as_str());
            if schema == Some(CAMERA_INFO) && !infos.contains_key(&m.channel.topic) {
                if let Ok(i) = ros::parse_camera_info(&m.data) {
                    infos.insert(m.channel.topic.clone(), i);
                }
            }
            let t0 = *first.get_or_insert(m.log_time);
            if n >= DISCOVERY_MESSAGES || m.log_time.saturating_sub(t0) > DISCOVERY_NS {
                break;
            }
        }
        let topics: Vec<TopicInfo> = map.into_values().collect();
        if topics.is_empty() {
            return Err(truncated.unwrap_or_else(|| {
                err(
                    None,
                    "expected a ROS 2 recording with depth images, got an MCAP file without messages"
                        .into(),
                )
            }));
        }
        let images: Vec<&TopicInfo> = topics.iter().filter(|t| t.schema == IMAGE).collect();
        let listing = || {
            topics
                .iter()
                .map(|t| match &t.image {
                    Some((e, w, h)) => format!("{} ({}, {e}, {w}x{h})", t.topic, t.schema),
                    None => format!("{} ({})", t.topic, t.schema),
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        // The depth topic.
        let depth = match &sel.depth {
            Some(name) => {
                let t = topics.iter().find(|t| &t.topic == name).ok_or_else(|| {
                    err(
                        Some(name),
                        format!(
                            "expected this depth topic in the file, found only: {}",
                            listing()
                        ),
                    )
                })?;
                if t.schema != IMAGE {
                    return Err(err(
                        Some(name),
                        format!("expected messages of type {IMAGE}, got {}", t.schema),
                    ));
                }
                t
            }
            None => {
                // (A topic named "background" holds the empty scene, not the stream.)
                let cands: Vec<&&TopicInfo> = images
                    .iter()
                    .filter(|t| t.image.as_ref().is_some_and(|i| is_depth_encoding(&i.0)))
                    .filter(|t| !t.topic.to_ascii_lowercase().contains("background"))
                    .collect();
                let named: Vec<&&&TopicInfo> =
                    cands.iter().filter(|t| t.topic.contains("depth")).collect();
                match (cands.len(), named.len()) {
                    (0, _) => {
                        return Err(err(
                            None,
                            format!(
                            "expected a depth topic ({IMAGE}, encoding 16UC1 or 32FC1), found: {}",
                            listing()
                        ),
                        ))
                    }
                    (1, _) => cands[0],
                    (_, 1) => named[0],
                    _ => {
                        return Err(err(
                            None,
                            format!(
                                "found several depth topics, name one with --depth-topic: {}",
                                cands
                                    .iter()
                                    .map(|t| t.topic.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        ))
                    }
                }
            }
        };
        let depth_topic = depth.topic.clone();
        if depth.message_encoding != "cdr" {
            return Err(err(
                Some(&depth_topic),
                format!(
                    "expected CDR-encoded ROS 2 messages, got message encoding {:?}",
                    depth.message_encoding
                ),
            ));
        }
        let (denc, dw, dh) = depth.image.clone().ok_or_else(|| {
            err(
                Some(&depth_topic),
                "expected sensor_msgs/msg/Image messages in CDR, could not decode the first".into(),
            )
        })?;
        if !is_depth_encoding(&denc) {
            return Err(err(
                Some(&depth_topic),
                format!(
                    "expected depth encoded 16UC1 (millimetres) or 32FC1 (metres), got {denc:?}"
                ),
            ));
        }
        // The intensity topic.
        let intensity_topic = if sel.no_intensity {
            None
        } else {
            match &sel.intensity {
                Some(name) => {
                    let t = topics.iter().find(|t| &t.topic == name).ok_or_else(|| {
                        err(
                            Some(name),
                            format!(
                                "expected this intensity topic in the file, found only: {}",
                                listing()
                            ),
                        )
                    })?;
                    let Some((e, w, h)) = &t.image else {
                        return Err(err(
                            Some(name),
                            format!("expected messages of type {IMAGE}, got {}", t.schema),
                        ));
                    };
                    if !is_intensity_encoding(e) {
                        return Err(err(
                            Some(name),
                            format!(
                                "expected intensity encoded mono8, mono16, rgb8 or bgr8, got {e:?}"
                            ),
                        ));
                    }
                    if (*w, *h) != (dw, dh) {
                        return Err(err(
                            Some(name),
                            format!(
                                "expected intensity of the depth's size {dw}x{dh} (pixel-aligned), got {w}x{h}"
                            ),
                        ));
                    }
                    Some(name.clone())
                }
                None => images
                    .iter()
                    .filter(|t| {
                        let lower = t.topic.to_ascii_lowercase();
                        t.topic != depth_topic
                            && t.image.as_ref().is_some_and(|(e, w, h)| {
                                is_intensity_encoding(e) && (*w, *h) == (dw, dh)
                            })
                            && ["ir", "infra", "amplitude", "intensity"].iter().any(|k| {
                                lower
                                    .split(|c: char| !c.is_ascii_alphanumeric())
                                    .any(|p| p.starts_with(k))
                            })
                    })
                    .map(|t| t.topic.clone())
                    .next(),
            }
        };
        // The intrinsics.
        let parent = depth_topic.rsplit_once('/').map(|p| p.0).unwrap_or("");
        let info_topic = match (&sel.camera_info, &sel.camera) {
            (Some(name), _) => {
                if !topics.iter().any(|t| &t.topic == name) {
                    return Err(err(
                        Some(name),
                        format!(
                            "expected this camera info topic in the file, found only: {}",
                            listing()
                        ),
                    ));
                }
                Some(name.clone())
            }
            (None, Some(_)) => None,
            (None, None) => {
                let cands: Vec<&TopicInfo> =
                    topics.iter().filter(|t| t.schema == CAMERA_INFO).collect();
                let same_ns: Vec<&&TopicInfo> = cands
                    .iter()
                    .filter(|t| t.topic.rsplit_once('/').map(|p| p.0).unwrap_or("") == parent)
                    .collect();
                match (cands.len(), same_ns.len()) {
                    (_, 1) => Some(same_ns[0].topic.clone()),
                    (1, _) => Some(cands[0].topic.clone()),
                    (0, _) => {
                        return Err(err(
                            None,
                            format!(
                                "expected a {CAMERA_INFO} topic for the depth camera (or --camera camera.json), found: {}",
                                listing()
                            ),
                        ))
                    }
                    _ => {
                        return Err(err(
                            None,
                            format!(
                                "found several {CAMERA_INFO} topics and none beside {depth_topic}; name one with --camera-info-topic: {}",
                                cands.iter().map(|t| t.topic.as_str()).collect::<Vec<_>>().join(", ")
                            ),
                        ))
                    }
                }
            }
        };
        let dinfo = &topics.iter().find(|t| t.topic == depth_topic).unwrap();
        // (Rounded to 1/1000 fps: stamps in whole nanoseconds of a 30 fps camera
        // give 30.0000003.)
        let fps = if dinfo.messages >= 2 && dinfo.time_ns.1 > dinfo.time_ns.0 {
            let f = (dinfo.messages - 1) as f64 * 1e9 / (dinfo.time_ns.1 - dinfo.time_ns.0) as f64;
            (f * 1000.0).round() / 1000.0
        } else {
            30.0
        };
        let (camera, undistort, frame_id) = match (&info_topic, &sel.camera) {
            (Some(t), _) => {
                let info = infos.get(t).ok_or_else(|| {
                    err(
                        Some(t),
                        format!("expected {CAMERA_INFO} messages in CDR on this topic, could not decode any"),
                    )
                })?;
                if (info.width, info.height) != (dw, dh) {
                    return Err(err(
                        Some(t),
                        format!(
                            "expected the camera info of the {dw}x{dh} depth images, got one for {}x{}",
                            info.width, info.height
                        ),
                    ));
                }
                let cam = Intrinsics {
                    width: dw,
                    height: dh,
                    fx: info.k[0],
                    fy: info.k[4],
                    cx: info.k[2],
                    cy: info.k[5],
                    depth_unit_m: 0.001,
                    fps,
                };
                cam.validate().map_err(|e| err(Some(t), format!("{e}")))?;
                let map = ros::undistort_map(info).map_err(|m| err(Some(t), m))?;
                (cam, map, info.frame_id.clone())
            }
            (None, Some(c)) => {
                if (c.width, c.height) != (dw, dh) {
                    return Err(err(
                        Some(&depth_topic),
                        format!(
                            "expected depth images of the camera's {}x{}, got {dw}x{dh}",
                            c.width, c.height
                        ),
                    ));
                }
                let mut c = *c;
                c.depth_unit_m = 0.001;
                (c, None, String::new())
            }
            (None, None) => unreachable!(),
        };
        Ok(McapRecording {
            path,
            depth_messages: dinfo.messages,
            depth_topic,
            intensity_topic,
            info_topic,
            camera,
            frame_id,
            undistort,
            background: None,
            topics,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// The intrinsics (depth in millimetres).
    pub fn camera(&self) -> &Intrinsics {
        &self.camera
    }
    /// The depth topic read.
    pub fn depth_topic(&self) -> &str {
        &self.depth_topic
    }
    /// The intensity topic read, if any.
    pub fn intensity_topic(&self) -> Option<&str> {
        self.intensity_topic.as_deref()
    }
    /// The camera info topic read, if any.
    pub fn camera_info_topic(&self) -> Option<&str> {
        self.info_topic.as_deref()
    }
    /// The depth camera's frame id (for the output markers).
    pub fn frame_id(&self) -> &str {
        &self.frame_id
    }
    /// Whether images are undistorted (the CameraInfo has distortion).
    pub fn undistorts(&self) -> bool {
        self.undistort.is_some()
    }
    /// The topics seen while opening.
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }
    /// Depth messages seen while opening (all of them for short files).
    pub fn depth_messages_seen(&self) -> u64 {
        self.depth_messages
    }
    /// The background depth, if set.
    pub fn background(&self) -> Option<&[u16]> {
        self.background.as_deref()
    }
    /// Sets the background (millimetres, the camera's size).
    pub fn set_background(&mut self, bg: Vec<u16>) -> Result<()> {
        let n = self.camera.pixels();
        if bg.len() != n {
            return Err(Error::BufferLength {
                what: "background",
                expected: n,
                got: bg.len(),
            });
        }
        self.background = Some(bg);
        Ok(())
    }

    /// A depth image of this camera as it came (a background PNG, say), undistorted
    /// like the frames are.
    pub fn undistort_depth(&self, v: Vec<u16>) -> Vec<u16> {
        match &self.undistort {
            Some(map) => remap(&v, map),
            None => v,
        }
    }

    /// Takes the background from the first message on `topic` (a depth image).
    pub fn background_from_topic(&mut self, topic: &str) -> Result<()> {
        let mut n = 0;
        for m in open_stream(&self.path)? {
            let m = m.map_err(|e| mcap_error(&self.path, n, e))?;
            n += 1;
            if m.channel.topic != topic {
                continue;
            }
            let e = |message: String| Error::Mcap {
                path: self.path.clone(),
                topic: Some(topic.to_string()),
                frame: Some(0),
                message,
            };
            let img = ros::parse_image(&m.data).map_err(|c| e(c.to_string()))?;
            if (img.width, img.height) != (self.camera.width, self.camera.height) {
                return Err(e(format!(
                    "expected a background of the depth's size {}x{}, got {}x{}",
                    self.camera.width, self.camera.height, img.width, img.height
                )));
            }
            let mut v = Vec::new();
            img.depth_mm(&mut v).map_err(e)?;
            if let Some(map) = &self.undistort {
                v = remap(&v, map);
            }
            self.background = Some(v);
            return Ok(());
        }
        Err(Error::Mcap {
            path: self.path.clone(),
            topic: Some(topic.to_string()),
            frame: None,
            message: "expected a background depth image on this topic, found no message".into(),
        })
    }

    /// The frames, from the start of the file.
    pub fn frames(&self) -> Result<McapFrames> {
        let (reader, bytes_read) = open_counted(&self.path)?;
        let file_len = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        Ok(McapFrames {
            rec: self.clone_meta(),
            reader,
            bytes_read,
            file_len,
            messages: 0,
            depth_index: 0,
            intensity_index: 0,
            pending: None,
            spare: Vec::new(),
            ring: VecDeque::new(),
            error: None,
            done: false,
        })
    }

    fn clone_meta(&self) -> McapRecording {
        McapRecording {
            topics: Vec::new(),
            ..self.clone()
        }
    }
}

fn remap<T: Copy + Default>(src: &[T], map: &[u32]) -> Vec<T> {
    map.iter()
        .map(|&i| src.get(i as usize).copied().unwrap_or_default())
        .collect()
}

struct Pending {
    stamp_ns: i64,
    log_time: u64,
    index: usize,
    depth: Vec<u16>,
}

/// The frames of an MCAP recording, streamed in file order.
pub struct McapFrames {
    rec: McapRecording,
    reader: Stream,
    bytes_read: std::sync::Arc<std::sync::atomic::AtomicU64>,
    file_len: u64,
    messages: u64,
    depth_index: usize,
    intensity_index: u64,
    pending: Option<Pending>,
    spare: Vec<u16>,
    ring: VecDeque<(i64, IntensityBuf)>,
    error: Option<Error>,
    done: bool,
}

/// Intensity images kept for pairing.
const RING: usize = 4;

impl McapFrames {
    /// Messages read so far (all topics).
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// The fraction of the file read so far, 0 to 1 (for progress).
    pub fn progress(&self) -> f64 {
        let r = self.bytes_read.load(std::sync::atomic::Ordering::Relaxed);
        if self.file_len == 0 {
            return 1.0;
        }
        (r as f64 / self.file_len as f64).min(1.0)
    }

    /// The next frame into `frame`; `Ok(false)` at the end. `on_message` sees every
    /// message of the file in order as it is read (to copy the input to an output).
    /// Frames come one depth message behind the reading (the intensity stamped
    /// nearest to a depth image may come after it).
    ///
    /// Fails with [`Error::Mcap`] naming topic and message for a message that cannot
    /// be decoded, and with [`Error::Truncated`] (after the last complete frame) when
    /// the file ends early.
    pub fn next_frame_with(
        &mut self,
        frame: &mut Frame,
        on_message: &mut dyn FnMut(&mcap::Message) -> Result<()>,
    ) -> Result<bool> {
        loop {
            if self.done {
                if let Some(p) = self.pending.take() {
                    self.emit(p, frame);
                    return Ok(true);
                }
                return match self.error.take() {
                    Some(e) => Err(e),
                    None => Ok(false),
                };
            }
            let m = match self.reader.next() {
                None => {
                    self.done = true;
                    continue;
                }
                Some(Err(e)) => {
                    self.error = Some(mcap_error(&self.rec.path, self.messages, e));
                    self.done = true;
                    continue;
                }
                Some(Ok(m)) => m,
            };
            self.messages += 1;
            on_message(&m)?;
            let topic = m.channel.topic.as_str();
            if topic == self.rec.depth_topic {
                let index = self.depth_index;
                self.depth_index += 1;
                let mut buf = std::mem::take(&mut self.spare);
                self.decode_depth(&m, index, &mut buf)?;
                let p = Pending {
                    stamp_ns: ros::parse_image(&m.data).map(|i| i.stamp_ns).unwrap_or(0),
                    log_time: m.log_time,
                    index,
                    depth: buf,
                };
                if let Some(prev) = self.pending.replace(p) {
                    self.emit(prev, frame);
                    return Ok(true);
                }
            } else if Some(topic) == self.rec.intensity_topic.as_deref() {
                let index = self.intensity_index;
                self.intensity_index += 1;
                let e = |message: String| Error::Mcap {
                    path: self.rec.path.clone(),
                    topic: Some(topic.to_string()),
                    frame: Some(index),
                    message,
                };
                let img = ros::parse_image(&m.data).map_err(|c| e(c.to_string()))?;
                if (img.width, img.height) != (self.rec.camera.width, self.rec.camera.height) {
                    return Err(e(format!(
                        "expected intensity of the depth's size {}x{}, got {}x{}",
                        self.rec.camera.width, self.rec.camera.height, img.width, img.height
                    )));
                }
                let mut buf = if self.ring.len() >= RING {
                    self.ring.pop_front().unwrap().1
                } else {
                    IntensityBuf::Gray8(Vec::new())
                };
                img.intensity(&mut buf).map_err(e)?;
                if let Some(map) = &self.rec.undistort {
                    buf = match buf {
                        IntensityBuf::Gray8(v) => IntensityBuf::Gray8(remap(&v, map)),
                        IntensityBuf::Gray16(v) => IntensityBuf::Gray16(remap(&v, map)),
                        IntensityBuf::Rgb8(v) => {
                            let px: Vec<[u8; 3]> =
                                v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
                            IntensityBuf::Rgb8(remap(&px, map).into_iter().flatten().collect())
                        }
                    };
                }
                self.ring.push_back((img.stamp_ns, buf));
            }
        }
    }

    /// [`Self::next_frame_with`] without looking at the messages.
    pub fn next_frame(&mut self, frame: &mut Frame) -> Result<bool> {
        self.next_frame_with(frame, &mut |_| Ok(()))
    }

    fn decode_depth(&self, m: &mcap::Message, index: usize, out: &mut Vec<u16>) -> Result<()> {
        let e = |message: String| Error::Mcap {
            path: self.rec.path.clone(),
            topic: Some(self.rec.depth_topic.clone()),
            frame: Some(index as u64),
            message,
        };
        let img = ros::parse_image(&m.data).map_err(|c| e(c.to_string()))?;
        if (img.width, img.height) != (self.rec.camera.width, self.rec.camera.height) {
            return Err(e(format!(
                "expected depth of {}x{} pixels (as the camera info says), got {}x{}",
                self.rec.camera.width, self.rec.camera.height, img.width, img.height
            )));
        }
        if !is_depth_encoding(img.encoding) {
            return Err(e(format!(
                "expected depth encoded 16UC1 (millimetres) or 32FC1 (metres), got {:?}",
                img.encoding
            )));
        }
        img.depth_mm(out).map_err(e)?;
        if index == 0 && img.encoding == "16UC1" {
            super::check_depth_scale(
                || {
                    format!(
                        "{}: topic {} frame 0",
                        self.rec.path.display(),
                        self.rec.depth_topic
                    )
                },
                out,
                0.001,
            )?;
        }
        if let Some(map) = &self.rec.undistort {
            *out = remap(out, map);
        }
        Ok(())
    }

    fn emit(&mut self, p: Pending, frame: &mut Frame) {
        let half = (0.5e9 / self.rec.camera.fps.max(1.0)) as i64;
        frame.index = p.index;
        frame.stamp_ns = p.stamp_ns;
        frame.log_time_ns = p.log_time as i64;
        self.spare = std::mem::replace(&mut frame.depth, p.depth);
        let best = self
            .ring
            .iter()
            .enumerate()
            .map(|(i, (s, _))| (i, (s - p.stamp_ns).abs()))
            .filter(|&(_, d)| d <= half)
            .min_by_key(|&(_, d)| d);
        frame.intensity = best.map(|(i, _)| self.ring[i].1.clone());
    }
}
