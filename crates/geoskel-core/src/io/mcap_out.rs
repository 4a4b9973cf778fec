//! Writing results as MCAP (FORMATS.md, "MCAP recordings"): the pose stream on
//! `/geoskel/pose` (JSON messages, JSON schema) and a
//! `visualization_msgs/msg/MarkerArray` on `/geoskel/markers` (CDR), stamped like
//! the input, so that Foxglove and RViz draw the skeleton; optionally a copy of the
//! input's messages, so that one file holds both. Also the writing of depth
//! recordings as ROS 2 MCAP (`ros2 bag`'s layout), for the renderer and conversions.

use super::cdr::CdrWriter;
use super::ros::{self, CameraInfo, MarkerSpec};
use super::{write_pose_line, PoseStreamOptions};
use crate::error::{Error, Result};
use crate::pose::{Pose, TrackState};
use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

/// The topic of the pose stream.
pub const POSE_TOPIC: &str = "/geoskel/pose";
/// The topic of the skeleton's markers.
pub const MARKER_TOPIC: &str = "/geoskel/markers";

/// The JSON schema of a pose message (FORMATS.md, "Pose stream").
pub const POSE_JSON_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "geoskel.Pose",
  "description": "One frame's skeleton (FORMATS.md): joints and landmarks in metres in the camera frame (x right, y down, z forward).",
  "type": "object",
  "properties": {
    "frame": {"type": "integer", "description": "0-based index of the input frame"},
    "stamp_ns": {"type": "integer", "description": "the input's time stamp, nanoseconds"},
    "state": {"type": "string", "enum": ["calibrating", "tracking", "lost"]},
    "joints": {"type": ["object", "null"], "additionalProperties": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}},
    "landmarks": {"type": "object", "additionalProperties": {"type": ["array", "null"], "items": {"type": "number"}}},
    "joint_angles": {"type": "array", "items": {"type": "number"}},
    "timings_us": {"type": "object", "additionalProperties": {"type": "integer"}}
  },
  "required": ["frame", "stamp_ns", "state", "joints", "landmarks"]
}"#;

/// Bones drawn between joints (FORMATS.md order).
pub const BONES: [(usize, usize); 15] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (2, 4),
    (4, 5),
    (5, 6),
    (2, 7),
    (7, 8),
    (8, 9),
    (0, 10),
    (10, 11),
    (11, 12),
    (0, 13),
    (13, 14),
    (14, 15),
];

fn mcap_write_error(path: &Path, e: mcap::McapError) -> Error {
    match e {
        mcap::McapError::Io(io) => Error::io(path, io),
        other => Error::io(path, std::io::Error::other(other.to_string())),
    }
}

fn options() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("geoskel ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
}

/// Writes poses (and optionally copies of the input) to an MCAP file.
pub struct PoseMcapWriter {
    path: PathBuf,
    w: mcap::Writer<BufWriter<std::fs::File>>,
    pose_ch: u16,
    marker_ch: u16,
    seq: u32,
    frame_id: String,
    line: String,
    cdr: CdrWriter,
    joints: Vec<[f32; 3]>,
    bones: Vec<[f32; 3]>,
    landmarks: Vec<[f32; 3]>,
    copied: BTreeMap<u16, u16>,
}

impl PoseMcapWriter {
    /// Creates `path`; the markers carry `frame_id` (the depth camera's frame).
    pub fn create(path: &Path, frame_id: &str) -> Result<Self> {
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut w = options()
            .create(BufWriter::new(file))
            .map_err(|e| mcap_write_error(path, e))?;
        let e = |x| mcap_write_error(path, x);
        let ps = w
            .add_schema("geoskel.Pose", "jsonschema", POSE_JSON_SCHEMA.as_bytes())
            .map_err(e)?;
        let pose_ch = w
            .add_channel(ps, POSE_TOPIC, "json", &BTreeMap::new())
            .map_err(e)?;
        let ms = w
            .add_schema(
                "visualization_msgs/msg/MarkerArray",
                "ros2msg",
                ros::marker_array_msgdef().as_bytes(),
            )
            .map_err(e)?;
        let marker_ch = w
            .add_channel(ms, MARKER_TOPIC, "cdr", &BTreeMap::new())
            .map_err(e)?;
        Ok(PoseMcapWriter {
            path: path.to_path_buf(),
            w,
            pose_ch,
            marker_ch,
            seq: 0,
            frame_id: if frame_id.is_empty() {
                "camera_depth_optical_frame".into()
            } else {
                frame_id.to_string()
            },
            line: String::new(),
            cdr: CdrWriter::new(),
            joints: Vec::new(),
            bones: Vec::new(),
            landmarks: Vec::new(),
            copied: BTreeMap::new(),
        })
    }

    /// Copies one input message (its channel and schema added on first sight, under
    /// ids of this file's own).
    pub fn copy(&mut self, m: &mcap::Message) -> Result<()> {
        let e = |x| mcap_write_error(&self.path, x);
        let ch = match self.copied.get(&m.channel.id) {
            Some(&c) => c,
            None => {
                let schema = match &m.channel.schema {
                    Some(s) => self
                        .w
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(e)?,
                    None => 0,
                };
                let c = self
                    .w
                    .add_channel(
                        schema,
                        &m.channel.topic,
                        &m.channel.message_encoding,
                        &m.channel.metadata,
                    )
                    .map_err(e)?;
                self.copied.insert(m.channel.id, c);
                c
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        self.w.write_to_known_channel(&header, &m.data).map_err(e)
    }

    /// Ends the current chunk and writes everything so far to the file (a reader
    /// then reads up to here even if the process dies before [`Self::finish`]).
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| mcap_write_error(&self.path, e))
    }

    /// Writes one frame's pose and markers at `log_time_ns` (the input depth
    /// message's), the markers stamped with the pose's `stamp_ns`.
    pub fn write(&mut self, pose: &Pose, log_time_ns: u64, opts: PoseStreamOptions) -> Result<()> {
        self.line.clear();
        write_pose_line(&mut self.line, pose, opts);
        let json = self.line.trim_end().as_bytes();
        let header = mcap::records::MessageHeader {
            channel_id: self.pose_ch,
            sequence: self.seq,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let e = |x| mcap_write_error(&self.path, x);
        self.w.write_to_known_channel(&header, json).map_err(e)?;
        // Markers: joints, bones, landmarks; a DELETEALL while not tracking.
        self.joints.clear();
        self.bones.clear();
        self.landmarks.clear();
        let tracking = pose.state == TrackState::Tracking && pose.joints.is_some();
        if let (true, Some(j)) = (tracking, pose.joints) {
            self.joints.extend_from_slice(&j);
            for (a, b) in BONES {
                self.bones.push(j[a]);
                self.bones.push(j[b]);
            }
        }
        self.landmarks.extend(pose.landmarks.iter().flatten());
        let sphere = |ns, id, scale: f64, color, points| MarkerSpec {
            ns,
            id,
            kind: 7,
            action: 0,
            scale: [scale; 3],
            color,
            points,
        };
        let drawn = [
            sphere(
                "geoskel/joints",
                0,
                0.05,
                [0.1, 0.9, 0.2, 1.0],
                &self.joints,
            ),
            MarkerSpec {
                ns: "geoskel/bones",
                id: 1,
                kind: 5,
                action: 0,
                scale: [0.02, 0.0, 0.0],
                color: [0.9, 0.9, 0.1, 1.0],
                points: &self.bones,
            },
            sphere(
                "geoskel/landmarks",
                2,
                0.03,
                [0.9, 0.2, 0.9, 1.0],
                &self.landmarks,
            ),
        ];
        let clear = [MarkerSpec {
            action: 3,
            ..sphere("geoskel", 0, 1.0, [0.0; 4], &[])
        }];
        let specs: &[MarkerSpec] = if tracking { &drawn } else { &clear };
        ros::write_marker_array(&mut self.cdr, pose.stamp_ns, &self.frame_id, specs);
        let header = mcap::records::MessageHeader {
            channel_id: self.marker_ch,
            ..header
        };
        self.w
            .write_to_known_channel(&header, self.cdr.as_bytes())
            .map_err(|x| mcap_write_error(&self.path, x))?;
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Finishes the file (summary, footer) and flushes it.
    pub fn finish(mut self) -> Result<()> {
        self.w
            .finish()
            .map_err(|e| mcap_write_error(&self.path, e))?;
        let mut inner = self.w.into_inner();
        inner.flush().map_err(|e| Error::io(&self.path, e))?;
        Ok(())
    }
}

/// Writes a depth recording as ROS 2 MCAP: 16UC1 depth on
/// `{ns}/depth/image_rect_raw`, its CameraInfo on `{ns}/depth/camera_info`, mono8 /
/// mono16 / rgb8 intensity on `{ns}/infra1/image_rect_raw`, as realsense-ros names
/// them (with `ns` = `/camera/camera`).
pub struct DepthMcapWriter<W: Write + Seek> {
    w: mcap::Writer<W>,
    namespace: String,
    image_schema: u16,
    depth_ch: u16,
    info_ch: u16,
    intensity_ch: u16,
    info: CameraInfo,
    seq: u32,
    cdr: CdrWriter,
    bytes: Vec<u8>,
}

/// realsense-ros's namespace.
pub const DEFAULT_NAMESPACE: &str = "/camera/camera";

impl<W: Write + Seek> DepthMcapWriter<W> {
    /// Starts the file with the camera's intrinsics.
    pub fn new(
        w: W,
        camera: &crate::camera::Intrinsics,
        namespace: &str,
    ) -> mcap::McapResult<Self> {
        let mut w = options().create(w)?;
        let img = w.add_schema(IMAGE_TYPE, "ros2msg", ros::image_msgdef().as_bytes())?;
        let inf = w.add_schema(
            "sensor_msgs/msg/CameraInfo",
            "ros2msg",
            ros::camera_info_msgdef().as_bytes(),
        )?;
        let meta = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
        let depth_ch = w.add_channel(
            img,
            &format!("{namespace}/depth/image_rect_raw"),
            "cdr",
            &meta,
        )?;
        let info_ch =
            w.add_channel(inf, &format!("{namespace}/depth/camera_info"), "cdr", &meta)?;
        let intensity_ch = w.add_channel(
            img,
            &format!("{namespace}/infra1/image_rect_raw"),
            "cdr",
            &meta,
        )?;
        Ok(DepthMcapWriter {
            w,
            namespace: namespace.to_string(),
            image_schema: img,
            depth_ch,
            info_ch,
            intensity_ch,
            info: CameraInfo {
                stamp_ns: 0,
                frame_id: "camera_depth_optical_frame".into(),
                height: camera.height,
                width: camera.width,
                distortion_model: "plumb_bob".into(),
                d: vec![0.0; 5],
                k: [
                    camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0,
                ],
            },
            seq: 0,
            cdr: CdrWriter::new(),
            bytes: Vec::new(),
        })
    }

    fn put(&mut self, ch: u16, t: u64) -> mcap::McapResult<()> {
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: self.seq,
            log_time: t,
            publish_time: t,
        };
        self.w.write_to_known_channel(&h, self.cdr.as_bytes())
    }

    /// Writes one frame: depth in millimetres (`depth_unit_m` 0.001), its camera info,
    /// and the intensity if any, all stamped `stamp_ns`.
    pub fn write_frame(
        &mut self,
        stamp_ns: i64,
        depth_mm: &[u16],
        intensity: Option<&super::IntensityBuf>,
    ) -> mcap::McapResult<()> {
        let t = stamp_ns.max(0) as u64;
        self.info.stamp_ns = stamp_ns;
        ros::write_camera_info(&mut self.cdr, &self.info);
        self.put(self.info_ch, t)?;
        self.depth_bytes(depth_mm);
        self.put_image(self.depth_ch, stamp_ns, "16UC1", 2)?;
        if let Some(i) = intensity {
            use super::IntensityBuf as I;
            self.bytes.clear();
            let (enc, bpp) = match i {
                I::Gray8(v) => {
                    self.bytes.extend_from_slice(v);
                    ("mono8", 1)
                }
                I::Gray16(v) => {
                    self.bytes.extend(v.iter().flat_map(|x| x.to_le_bytes()));
                    ("mono16", 2)
                }
                I::Rgb8(v) => {
                    self.bytes.extend_from_slice(v);
                    ("rgb8", 3)
                }
            };
            self.put_image(self.intensity_ch, stamp_ns, enc, bpp)?;
        }
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Depth in millimetres into the image buffer, little-endian.
    fn depth_bytes(&mut self, depth_mm: &[u16]) {
        self.bytes.clear();
        self.bytes
            .extend(depth_mm.iter().flat_map(|v| v.to_le_bytes()));
    }

    /// The image buffer as a `sensor_msgs/msg/Image` of the camera's size on `ch`.
    fn put_image(
        &mut self,
        ch: u16,
        stamp_ns: i64,
        encoding: &str,
        bytes_per_pixel: u32,
    ) -> mcap::McapResult<()> {
        let (w, h) = (self.info.width, self.info.height);
        ros::write_image(
            &mut self.cdr,
            stamp_ns,
            &self.info.frame_id,
            w,
            h,
            encoding,
            bytes_per_pixel * w,
            &self.bytes,
        );
        self.put(ch, stamp_ns.max(0) as u64)
    }

    /// Writes the empty scene's depth (millimetres) once, on `{ns}/depth/background`
    /// (for `track --background-topic`).
    pub fn write_background(&mut self, stamp_ns: i64, depth_mm: &[u16]) -> mcap::McapResult<()> {
        let meta = BTreeMap::new();
        let ch = self.w.add_channel(
            self.image_schema,
            &format!("{}/depth/background", self.namespace),
            "cdr",
            &meta,
        )?;
        self.depth_bytes(depth_mm);
        self.put_image(ch, stamp_ns, "16UC1", 2)
    }

    /// Finishes the file.
    pub fn finish(mut self) -> mcap::McapResult<W> {
        self.w.finish()?;
        Ok(self.w.into_inner())
    }
}

const IMAGE_TYPE: &str = "sensor_msgs/msg/Image";
