//! The one error type of geoskel-core.

use std::path::PathBuf;

/// Everything that can go wrong in geoskel-core, with what was expected and what came.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file the recording format requires is not there.
    #[error("{path}: missing {what}")]
    Missing {
        /// Where it was looked for.
        path: PathBuf,
        /// What it should have been.
        what: &'static str,
    },
    /// A JSON document (camera.json, a line of a JSON Lines file) is malformed.
    #[error("{path}:{line}: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line number (1 for single documents).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A camera parameter is out of range.
    #[error("camera parameter `{field}` must be {expected}, got {got}")]
    Intrinsics {
        /// The field of camera.json / [`crate::Intrinsics`].
        field: &'static str,
        /// The valid range.
        expected: &'static str,
        /// The value given.
        got: f64,
    },
    /// Integer depth whose values are all within a few centimetres: metres stored
    /// in a millimetre image (a 16UC1 image holding 0, 1, 2, 3 ...).
    #[error("{what}: expected depth in units of {unit_m} m (millimetres in 16UC1), got values of at most {max} ({:.3} m) over {pixels} pixels: this looks like metres stored as integers", *max as f64 * unit_m)]
    DepthScale {
        /// The image (file, or topic and frame).
        what: String,
        /// Its largest value.
        max: u16,
        /// Pixels with a measurement.
        pixels: usize,
        /// The depth unit expected, metres.
        unit_m: f64,
    },
    /// An image could not be decoded.
    #[error("{path}: cannot decode image: {message}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// An image has the wrong pixel format.
    #[error("{path}: expected {expected}, got {got}")]
    PixelFormat {
        /// The file.
        path: PathBuf,
        /// The accepted formats.
        expected: &'static str,
        /// The format found.
        got: String,
    },
    /// An image or buffer has the wrong width and height.
    #[error("{what}: expected {}x{} pixels, got {}x{}", expected.0, expected.1, got.0, got.1)]
    FrameSize {
        /// What was being read (a file or a buffer name).
        what: String,
        /// Width and height expected.
        expected: (u32, u32),
        /// Width and height found.
        got: (u32, u32),
    },
    /// A pixel buffer's length does not match its width and height.
    #[error("{what}: expected a buffer of {expected} values, got {got}")]
    BufferLength {
        /// Which buffer.
        what: &'static str,
        /// Values expected (width × height × channels).
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// Two parts of a recording disagree in how many frames they have.
    #[error("{path}: expected {expected} entries (one per depth frame), got {got}")]
    FrameCount {
        /// The file or folder with the wrong count.
        path: PathBuf,
        /// The number of depth frames.
        expected: usize,
        /// The number found.
        got: usize,
    },
    /// A line of a text file (timestamps.txt) could not be parsed.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A recording has no depth frames.
    #[error("{path}: the recording has no depth frames (expected depth/*.png)")]
    Empty {
        /// The recording folder.
        path: PathBuf,
    },
    /// An intensity frame is missing for a depth frame.
    #[error("{path}: expected an intensity frame named {expected}")]
    IntensityName {
        /// The intensity folder.
        path: PathBuf,
        /// The file name expected there.
        expected: String,
    },
    /// A frame index past the end of a recording.
    #[error("frame {index} requested, the recording has {len} frames")]
    FrameIndex {
        /// The index asked for.
        index: usize,
        /// The number of frames.
        len: usize,
    },
    /// A URDF body model cannot be parsed.
    #[error("body model: {message}")]
    Urdf {
        /// The parser's message.
        message: String,
    },
    /// A URDF body model lacks a link the skeleton needs.
    #[error("body model: missing the link `{joint}` (expected links named like the 16 joints of FORMATS.md)")]
    UrdfMissingJoint {
        /// The missing name.
        joint: String,
    },
    /// A URDF body model is not a tree.
    #[error("body model: joint `{joint}` closes a cycle or gives link `{link}` a second parent")]
    UrdfCycle {
        /// The joint that closes the cycle.
        joint: String,
        /// The link with two parents.
        link: String,
    },
    /// A URDF joint of a kind the skeleton cannot use.
    #[error("body model: joint `{joint}` is {kind}; expected revolute, continuous, fixed, or one floating root")]
    UrdfJointType {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// An MCAP recording that cannot be read as the ROS 2 recording FORMATS.md
    /// describes: what was expected and what came, with the topic and the frame
    /// (message index on that topic) where known.
    #[error("{path}{}{}: {message}", topic.as_ref().map(|t| format!(", topic {t}")).unwrap_or_default(), frame.map(|f| format!(", message {f}")).unwrap_or_default())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The topic, where one is concerned.
        topic: Option<String>,
        /// The message's index on that topic (0-based), where one is concerned.
        frame: Option<u64>,
        /// What went wrong, as expected versus found.
        message: String,
    },
    /// An MCAP file that ends early (a recording cut off, or a file still being
    /// written): everything before is read.
    #[error("{path}: the file ends early, after {messages} messages ({message})")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Messages read before the end.
        messages: u64,
        /// The reader's message.
        message: String,
    },
    /// A configuration value is out of range.
    #[error("config `{field}` must be {expected}, got {got}")]
    Config {
        /// The field.
        field: &'static str,
        /// The valid range.
        expected: &'static str,
        /// The value given.
        got: f64,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
