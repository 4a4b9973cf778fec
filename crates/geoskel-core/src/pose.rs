//! The tracker's output for one frame, in the terms of FORMATS.md.

/// The sixteen joints, in the order of FORMATS.md.
pub const JOINT_NAMES: [&str; 16] = [
    "pelvis",
    "spine",
    "neck",
    "head",
    "left_shoulder",
    "left_elbow",
    "left_hand",
    "right_shoulder",
    "right_elbow",
    "right_hand",
    "left_hip",
    "left_knee",
    "left_foot",
    "right_hip",
    "right_knee",
    "right_foot",
];

/// The eleven anatomical landmarks, in the order of FORMATS.md.
pub const LANDMARK_NAMES: [&str; 11] = [
    "center",
    "head",
    "left_hand",
    "right_hand",
    "left_foot",
    "right_foot",
    "chest",
    "left_elbow",
    "right_elbow",
    "left_knee",
    "right_knee",
];

/// Index of a landmark in [`LANDMARK_NAMES`] and [`Pose::landmarks`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Landmark {
    Center = 0,
    Head = 1,
    LeftHand = 2,
    RightHand = 3,
    LeftFoot = 4,
    RightFoot = 5,
    Chest = 6,
    LeftElbow = 7,
    RightElbow = 8,
    LeftKnee = 9,
    RightKnee = 10,
}

/// The five primary extremities, in the order of landmarks 1..=5.
pub const PRIMARY: [Landmark; 5] = [
    Landmark::Head,
    Landmark::LeftHand,
    Landmark::RightHand,
    Landmark::LeftFoot,
    Landmark::RightFoot,
];

/// Index of a joint in [`JOINT_NAMES`].
pub mod joint {
    #![allow(missing_docs)]
    pub const PELVIS: usize = 0;
    pub const SPINE: usize = 1;
    pub const NECK: usize = 2;
    pub const HEAD: usize = 3;
    pub const LEFT_SHOULDER: usize = 4;
    pub const LEFT_ELBOW: usize = 5;
    pub const LEFT_HAND: usize = 6;
    pub const RIGHT_SHOULDER: usize = 7;
    pub const RIGHT_ELBOW: usize = 8;
    pub const RIGHT_HAND: usize = 9;
    pub const LEFT_HIP: usize = 10;
    pub const LEFT_KNEE: usize = 11;
    pub const LEFT_FOOT: usize = 12;
    pub const RIGHT_HIP: usize = 13;
    pub const RIGHT_KNEE: usize = 14;
    pub const RIGHT_FOOT: usize = 15;
}

/// What the tracker is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrackState {
    /// Waiting for the initial pose (a T-pose, facing the camera).
    #[default]
    Calibrating,
    /// Tracking the person.
    Tracking,
    /// The person was tracked and then lost; waiting to find them again.
    Lost,
}

impl TrackState {
    /// The name used in the pose stream.
    pub fn as_str(self) -> &'static str {
        match self {
            TrackState::Calibrating => "calibrating",
            TrackState::Tracking => "tracking",
            TrackState::Lost => "lost",
        }
    }
}

/// Wall time of each stage, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Timings {
    /// Median filter, background subtraction, 3D points.
    pub preprocess_us: u32,
    /// Graph construction.
    pub graph_us: u32,
    /// Dijkstra.
    pub geodesic_us: u32,
    /// Landmark detection and labelling (and calibration).
    pub landmarks_us: u32,
    /// Optical flow and occlusion handling.
    pub flow_us: u32,
    /// Skeleton fitting.
    pub ik_us: u32,
    /// The whole frame.
    pub total_us: u32,
}

impl Timings {
    /// Each stage with its name as the pose stream writes it (`timings_us`), the
    /// whole frame last.
    pub fn stages(&self) -> [(&'static str, u32); 7] {
        [
            ("preprocess", self.preprocess_us),
            ("graph", self.graph_us),
            ("geodesic", self.geodesic_us),
            ("landmarks", self.landmarks_us),
            ("flow", self.flow_us),
            ("ik", self.ik_us),
            ("total", self.total_us),
        ]
    }
}

/// Most degrees of freedom a body model may have (the length of
/// [`Pose::joint_angles`]).
pub const MAX_DOFS: usize = 64;

/// The result of tracking one frame. Plain data; no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// 0-based index of the input frame.
    pub frame: u64,
    /// The input's time stamp, nanoseconds.
    pub stamp_ns: i64,
    /// Tracker state after this frame.
    pub state: TrackState,
    /// The landmarks in camera coordinates (metres), `None` where not found.
    pub landmarks: [Option<[f32; 3]>; 11],
    /// The fitted joints, metres, camera frame (`None` unless tracking).
    pub joints: Option<[[f32; 3]; 16]>,
    /// The fitted pose vector q (`joint_angles[..dofs]`), in the order of the body
    /// model's degrees of freedom; `dofs` is 0 when there is no fit.
    pub joint_angles: [f32; MAX_DOFS],
    /// Number of valid entries of `joint_angles`.
    pub dofs: usize,
    /// Root-mean-square distance of the fit's targets from its joints, metres.
    pub fit_rms_m: f32,
    /// Targets the fit dropped as out of the body's reach this frame.
    pub rejected_targets: u32,
    /// Per-stage wall time.
    pub timings: Timings,
    /// Number of foreground pixels.
    pub foreground_pixels: u32,
}

impl Default for Pose {
    fn default() -> Self {
        Pose {
            frame: 0,
            stamp_ns: 0,
            state: TrackState::default(),
            landmarks: [None; 11],
            joints: None,
            joint_angles: [0.0; MAX_DOFS],
            dofs: 0,
            fit_rms_m: 0.0,
            rejected_targets: 0,
            timings: Timings::default(),
            foreground_pixels: 0,
        }
    }
}

impl Pose {
    /// The fitted pose vector (empty when there is no fit).
    pub fn angles(&self) -> &[f32] {
        &self.joint_angles[..self.dofs]
    }

    /// The landmark `l`.
    pub fn landmark(&self, l: Landmark) -> Option<[f32; 3]> {
        self.landmarks[l as usize]
    }
}
