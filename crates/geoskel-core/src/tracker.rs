//! The per-frame pipeline, top to bottom.

use std::time::Instant;

use crate::calibration::{
    self, BodyMeasures, CalibrationConfig, TPoseObservation, MAX_CALIBRATION_FRAMES,
};
use crate::camera::{Intrinsics, Projection};
use crate::error::{Error, Result};
use crate::fit::FitConfig;
use crate::flow::FlowPyramid;
use crate::geodesic::{geodesic_fast, geodesic_update_fast, BucketQueue, GeodesicMap, RadixHeap};
use crate::graph::{build_graph, Graph, GraphConfig};
use crate::ik::{IkConfig, IkSolver};
use crate::landmarks::{
    assign_labels, find_extremities, section_centroid, split_found, walk_to, within_reach,
    ComponentScratch, Extremities, LabelTracks, LandmarkConfig,
};
use crate::occlusion::{FlowSource, GrayImage, OcclusionConfig, SegmentMaps};
use crate::pose::{joint, Landmark, Pose, TrackState, MAX_DOFS, PRIMARY};
use crate::preprocess::{Foreground, Preprocess, PreprocessConfig, Roi};
use crate::skeleton::SkeletonModel;

/// τ multipliers tried when the person's τ leaves limbs joined.
const RETRY_TAU_FACTORS: [f32; 2] = [1.12, 1.25];

/// The head's tip lies at least this fraction of the height above the centre
/// point (standing: about 0.45; bent well forward still above 0.15).
const HEAD_MIN_RISE: f32 = 0.15;

/// Shoulder rotation of the arms-down start and of the rest pose unobserved arms
/// relax to, radians (arms hanging about 7° from the body).
const ARMS_DOWN_RAD: f64 = 1.45;

/// Every setting of the tracker, one struct per stage.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct TrackerConfig {
    /// Median filter, segmentation.
    pub preprocess: PreprocessConfig,
    /// Which of several people (or objects) in view is tracked.
    pub person: crate::person::PersonConfig,
    /// The graph of Eq. 1.
    pub graph: GraphConfig,
    /// Landmark detection and labelling.
    pub landmarks: LandmarkConfig,
    /// T-pose calibration.
    pub calibration: CalibrationConfig,
    /// Tracking-state rules.
    pub state: StateConfig,
    /// Landmark-to-joint correction of the skeleton fit.
    pub fit: FitConfig,
    /// The Gauss–Newton skeleton fit.
    pub ik: IkConfig,
    /// Self-occlusion: optical flow, segment maps, edge cutting.
    pub occlusion: OcclusionConfig,
}

/// The kind of depth sensor, for the settings that suit it
/// ([`TrackerConfig::for_sensor`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sensor {
    /// Structured light (Kinect v1, Xtion, RealSense D4xx's stereo): depth
    /// quantised, no mixed pixels at depth edges. The default settings.
    #[default]
    StructuredLight,
    /// Time of flight (Azure Kinect, Kinect v2, PMD, SwissRanger): a pixel across a
    /// depth edge mixes the near and the far surface ("flying pixels"), and chains
    /// of them join a silhouette to what lies behind it. The flying-pixel filter is
    /// on at 6 cm (`preprocess.flying_pixel_jump_m`).
    TimeOfFlight,
}

impl Sensor {
    /// Every kind.
    pub const ALL: [Sensor; 2] = [Sensor::StructuredLight, Sensor::TimeOfFlight];

    /// The name used on the command line: `structured-light` or `tof`.
    pub fn name(self) -> &'static str {
        match self {
            Sensor::StructuredLight => "structured-light",
            Sensor::TimeOfFlight => "tof",
        }
    }

    /// The kind of that name (see [`Sensor::name`]).
    pub fn from_name(name: &str) -> Option<Sensor> {
        Sensor::ALL.into_iter().find(|s| s.name() == name)
    }
}

impl TrackerConfig {
    /// The default settings for `sensor`. Measured on the synthetic time-of-flight
    /// sequences (204×204, flying pixels at depth edges), the flying-pixel filter at
    /// 6 cm took the joint error of all occluded frames from 57.6 to 54.1 mm (both
    /// hands found 81.1 → 84.6%) and lowered it in 13 of the 15 sequences without
    /// occlusion (by up to 2.9 mm, at most 0.1 mm higher in the other two); on the
    /// structured-light sequences the same filter removes real surface seen at a
    /// grazing angle and loses hands (arms_cross 1.75 m 100 → 28%). The hand lock
    /// (`landmarks.hand_lock_m` 0.1) took both hands in the ToF occluded frames from
    /// 86.0 to 90.0% (see that field).
    pub fn for_sensor(sensor: Sensor) -> TrackerConfig {
        let mut c = TrackerConfig::default();
        if sensor == Sensor::TimeOfFlight {
            c.preprocess.flying_pixel_jump_m = 0.06;
            c.landmarks.hand_lock_m = 0.1;
        }
        c
    }

    /// These settings with the fields of the JSON object `overrides` replaced,
    /// objects merged field by field (`{"fit": {"facing_weight": 0}}` changes one
    /// field of `fit`); the result is validated when a tracker is built from it.
    /// `source` names the document in errors (a file, an environment variable).
    #[cfg(feature = "io")]
    pub fn with_json_overrides(
        &self,
        overrides: &str,
        source: &std::path::Path,
    ) -> Result<TrackerConfig> {
        fn merge(base: &mut serde_json::Value, over: serde_json::Value) {
            match (base, over) {
                (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
                    for (k, v) in o {
                        match b.get_mut(&k) {
                            Some(slot) => merge(slot, v),
                            None => {
                                b.insert(k, v);
                            }
                        }
                    }
                }
                (slot, v) => *slot = v,
            }
        }
        let bad = |e: serde_json::Error| Error::Json {
            path: source.to_path_buf(),
            line: e.line().max(1),
            message: e.to_string(),
        };
        let over: serde_json::Value = serde_json::from_str(overrides).map_err(bad)?;
        let mut base = serde_json::to_value(self).map_err(bad)?;
        merge(&mut base, over);
        serde_json::from_value(base).map_err(bad)
    }
}

/// When the tracker declares a person present or lost.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct StateConfig {
    /// Smallest foreground surface taken for a person, m². Default 0.12.
    pub min_person_area_m2: f32,
    /// A tracked person with fewer than two primary landmarks for this long is lost,
    /// seconds. Default 0.5.
    pub lost_after_s: f32,
    /// A fitted torso leaning farther than this from upright (camera −y) is no
    /// person standing or bending before the camera: the frame is reported lost
    /// and tracking starts again, degrees. Default 60.
    pub max_torso_tilt_deg: f32,
    /// The same for a fit whose targets are farther than this from their joints,
    /// root mean square, metres. Default 0.12.
    pub max_fit_rms_m: f32,
}

impl Default for StateConfig {
    fn default() -> Self {
        StateConfig {
            min_person_area_m2: 0.12,
            lost_after_s: 0.5,
            max_torso_tilt_deg: 60.0,
            max_fit_rms_m: 0.12,
        }
    }
}

/// Why a fitted pose was judged no person facing the camera (see
/// [`StateConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Implausible {
    /// No pose has failed.
    #[default]
    None,
    /// The torso leans beyond `max_torso_tilt_deg`.
    TorsoTilt,
    /// The head is not above the neck.
    HeadBelowNeck,
    /// The left shoulder is on the right: turned away or twisted.
    FacingAway,
    /// The fit's residual exceeds `max_fit_rms_m`.
    Residual,
}

/// An intensity image, pixel-aligned with the depth.
#[derive(Debug, Clone, Copy)]
pub enum Intensity<'a> {
    /// 8-bit gray.
    Gray8(&'a [u8]),
    /// 16-bit gray (e.g. a time-of-flight amplitude).
    Gray16(&'a [u16]),
    /// 8-bit RGB, interleaved.
    Rgb8(&'a [u8]),
}

impl Intensity<'_> {
    fn values(&self) -> (usize, usize) {
        match self {
            Intensity::Gray8(v) => (v.len(), 1),
            Intensity::Gray16(v) => (v.len(), 1),
            Intensity::Rgb8(v) => (v.len(), 3),
        }
    }
}

/// The skeleton tracker.
///
/// `Tracker` is reusable scratch: [`Tracker::new`] sizes every buffer for the camera's
/// resolution, and [`Tracker::track`] only reads and writes those buffers, so tracking
/// allocates nothing per frame.
///
/// ```
/// use geoskel_core::{Intrinsics, Pose, Tracker, TrackerConfig};
/// let camera = Intrinsics { width: 64, height: 48, fx: 57.5, fy: 57.5, cx: 31.5, cy: 23.5,
///                           depth_unit_m: 0.001, fps: 30.0 };
/// let mut tracker = Tracker::new(TrackerConfig::default(), camera, None)?;
/// let depth = vec![0u16; 64 * 48]; // an empty room
/// let mut pose = Pose::default();
/// for frame in 0..3 {
///     tracker.track(&depth, None, frame * 33_333_333, &mut pose)?;
///     assert_eq!(pose.state.as_str(), "calibrating");
/// }
/// # Ok::<(), geoskel_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    /// The camera it was made for.
    input_camera: Intrinsics,
    /// The camera of the image it tracks on: `input_camera`'s blocks
    /// ([`crate::decimate`]), or the same.
    camera: Intrinsics,
    /// The input halved into blocks, when the camera is wider than
    /// `preprocess.max_width`.
    halver: crate::decimate::Halver,
    proj: Projection,
    pre: Preprocess,
    fg: Foreground,
    select: crate::person::PersonSelect,
    graph: Graph,
    heap: RadixHeap,
    buckets: BucketQueue,
    map: GeodesicMap,
    islands: crate::islands::Islands,
    comps: ComponentScratch,
    ext: Extremities,
    state: TrackState,
    frame: u64,
    last_stamp: Option<i64>,
    center_node: Option<u32>,
    obs: [TPoseObservation; MAX_CALIBRATION_FRAMES],
    obs_len: usize,
    /// Upright (not T-pose) observations, for a start without a T-pose.
    up_obs: [TPoseObservation; MAX_CALIBRATION_FRAMES],
    up_len: usize,
    /// The next fit starts with the arms down (an upright start) instead of the
    /// T-pose.
    arms_down_start: bool,
    /// Degrees of freedom of the shoulders' rotation about the camera axis (left,
    /// right), for the arms-down start.
    shoulder_z_dofs: [Option<(usize, f64)>; 2],
    /// Per limb (left arm, right arm, left leg, right leg): its degrees of freedom
    /// (those named after its shoulder or elbow, hip or knee), `[start, end)` runs.
    limb_dofs: [[usize; 8]; 4],
    limb_dof_len: [usize; 4],
    /// Frames left in which an upright start keeps measuring the height.
    refine_frames: u32,
    /// Frames whose fit failed the plausibility check, and the last reason.
    implausible_frames: u64,
    /// Times the person was measured again, taller upright than measured (lost and
    /// seen again, or found so by the height probe).
    regrown: u64,
    /// Consecutive height probes (`probe_height`) that found the person taller.
    taller_probes: u32,
    /// The foreground's vertical extent when the last height probe's sweep found
    /// the person no taller (metres; 0 after a taller one), and the frame it ran.
    probe_extent: f32,
    probe_frame: u64,
    /// The next upright start follows a height probe (`probe_height`).
    probe_restart: bool,
    last_implausible: Implausible,
    measures: Option<BodyMeasures>,
    tracks: LabelTracks,
    weak_since_s: f32,
    ik: IkSolver,
    /// Head centre to mid-ankle of the model at scale 1, zero pose, metres.
    model_height: f64,
    q: Vec<f64>,
    q_prev: Vec<f64>,
    kin_scratch: crate::skeleton::Kinematics,
    fit_ready: bool,
    gray_prev: GrayImage,
    gray_cur: GrayImage,
    gray_roi_prev: Roi,
    gray_roi_cur: Roi,
    source_prev: FlowSource,
    source_cur: FlowSource,
    scale16: Option<f32>,
    pyramid: FlowPyramid,
    /// The pixels of the limb half being registered (affine refinement).
    part_pixels: crate::flow::PartPixels,
    maps: SegmentMaps,
    flow_us: u32,
    flow_frames: u64,
    /// Per limb: its region's extent beyond τ when last found, metres.
    last_extent: [f32; 4],
    /// Per foot, the leg's cross-section above its tip this frame (ankle depth).
    shins: [Option<[f32; 3]>; 2],
    /// Per limb: the longest its region has been seen beyond τ (a straight limb),
    /// metres; 0 before it has been seen.
    full_extent: [f32; 4],
    /// Per limb: the image position of its tip in the last frame it was found or
    /// carried, pixels.
    tip_px: [Option<[f32; 2]>; 4],
    /// Per limb: the tip's image motion over the last frame pair, pixels per frame
    /// (the start of the next registration where the flow's own estimate is off).
    tip_motion: [[f32; 2]; 4],
}

impl Tracker {
    /// A tracker for `camera`, with an optional background depth image (raw units,
    /// `width × height`).
    ///
    /// Fails with [`Error::Intrinsics`] for bad intrinsics, [`Error::BufferLength`]
    /// for a background of the wrong size and [`Error::Config`] for a bad setting.
    pub fn new(
        config: TrackerConfig,
        camera: Intrinsics,
        background: Option<&[u16]>,
    ) -> Result<Self> {
        Self::with_model(config, camera, background, SkeletonModel::default_body())
    }

    /// [`Tracker::new`] with the user's body model (see [`SkeletonModel::from_urdf_file`]).
    ///
    /// Fails as [`Tracker::new`], and with [`Error::Config`] for a model of more than
    /// [`MAX_DOFS`] degrees of freedom.
    pub fn with_model(
        config: TrackerConfig,
        camera: Intrinsics,
        background: Option<&[u16]>,
        model: SkeletonModel,
    ) -> Result<Self> {
        camera.validate()?;
        if model.dofs() > MAX_DOFS {
            return Err(Error::Config {
                field: "skeleton",
                expected: "a body model of at most 64 degrees of freedom",
                got: model.dofs() as f64,
            });
        }
        // Per arm, the shoulder rotation (and its sign) that lowers the hand most:
        // the arms-down start of an upright initialisation.
        let shoulder_z_dofs: [Option<(usize, f64)>; 2] = {
            let mut k = model.kinematics();
            let mut q = vec![0.0; model.dofs()];
            std::array::from_fn(|side| {
                let (name, hand, shoulder) = if side == 0 {
                    ("left_shoulder", joint::LEFT_HAND, joint::LEFT_SHOULDER)
                } else {
                    ("right_shoulder", joint::RIGHT_HAND, joint::RIGHT_SHOULDER)
                };
                let mut best: Option<(usize, f64, f32)> = None;
                for d in 0..model.dofs() {
                    if !model.dof_names()[d].contains(name) {
                        continue;
                    }
                    for sign in [1.0, -1.0] {
                        q.fill(0.0);
                        q[d] = sign * ARMS_DOWN_RAD;
                        model.forward(&q, &mut k);
                        let j = model.joints(&k);
                        let drop = j[hand][1] - j[shoulder][1];
                        if best.map(|b| drop > b.2).unwrap_or(true) {
                            best = Some((d, q[d], drop));
                        }
                    }
                }
                best.filter(|b| b.2 > 0.0).map(|b| (b.0, b.1))
            })
        };
        let mut limb_dofs = [[0usize; 8]; 4];
        let mut limb_dof_len = [0usize; 4];
        for (k, names) in [
            ["left_shoulder", "left_elbow"],
            ["right_shoulder", "right_elbow"],
            ["left_hip", "left_knee"],
            ["right_hip", "right_knee"],
        ]
        .iter()
        .enumerate()
        {
            for (d, n) in model.dof_names().iter().enumerate() {
                if names.iter().any(|p| n.contains(p)) && limb_dof_len[k] < 8 {
                    limb_dofs[k][limb_dof_len[k]] = d;
                    limb_dof_len[k] += 1;
                }
            }
        }
        let model_height = {
            let mut k = model.kinematics();
            model.forward(&vec![0.0; model.dofs()], &mut k);
            let j = model.joints(&k);
            let head = j[joint::HEAD];
            let (a, b) = (j[joint::LEFT_FOOT], j[joint::RIGHT_FOOT]);
            let mid = [
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (a[2] + b[2]),
            ];
            (((head[0] - mid[0]).powi(2) + (head[1] - mid[1]).powi(2) + (head[2] - mid[2]).powi(2))
                as f64)
                .sqrt()
                .max(0.1)
        };
        let d = model.dofs();
        let kin_scratch = model.kinematics();
        validate_config(&config)?;
        if let Some(bg) = background {
            if bg.len() != camera.pixels() {
                return Err(Error::BufferLength {
                    what: "background",
                    expected: camera.pixels(),
                    got: bg.len(),
                });
            }
        }
        let input_camera = camera;
        let side =
            crate::decimate::block_side(camera.width, camera.height, config.preprocess.max_width);
        let mut halver =
            crate::decimate::Halver::new(camera.width as usize, camera.height as usize, side);
        let camera = crate::decimate::block_intrinsics(&input_camera, side);
        let background_blocks: Option<Vec<u16>> = match background {
            Some(bg) if side > 1 => Some(halver.halve(bg, None).0.to_vec()),
            _ => None,
        };
        let background = background_blocks.as_deref().or(background);
        let (w, h) = (camera.width as usize, camera.height as usize);
        let n = w * h;
        let proj = camera.projection();
        // On blocks, `Auto` filters nothing: a block's depth (the second nearest of
        // four) is a rank filter already, and a 3×3 median of blocks spans 6×6
        // pixels (measured: both hands in the synthetic Kinect-class occluded
        // frames 86.4% with it, 91.0% without).
        let mut pre_config = config.preprocess.clone();
        if side > 1 && pre_config.median == crate::preprocess::MedianKernel::Auto {
            pre_config.median = crate::preprocess::MedianKernel::Off;
        }
        let pre = Preprocess::new(
            pre_config,
            w,
            h,
            camera.depth_unit_m as f32,
            proj,
            background,
        );
        Ok(Tracker {
            pre,
            proj,
            fg: Foreground::new(w, h, proj),
            select: crate::person::PersonSelect::new(w, h),
            graph: Graph::new(w, h),
            heap: RadixHeap::new(n),
            buckets: BucketQueue::new(n),
            map: GeodesicMap::new(n),
            islands: crate::islands::Islands::new(w, h),
            comps: ComponentScratch::new(n),
            ext: Extremities::default(),
            state: TrackState::Calibrating,
            frame: 0,
            last_stamp: None,
            center_node: None,
            obs: [TPoseObservation::default(); MAX_CALIBRATION_FRAMES],
            up_obs: [TPoseObservation::default(); MAX_CALIBRATION_FRAMES],
            up_len: 0,
            arms_down_start: false,
            shoulder_z_dofs,
            limb_dofs,
            limb_dof_len,
            refine_frames: 0,
            implausible_frames: 0,
            regrown: 0,
            taller_probes: 0,
            probe_extent: 0.0,
            probe_frame: 0,
            probe_restart: false,
            last_implausible: Implausible::None,
            obs_len: 0,
            measures: None,
            tracks: LabelTracks::default(),
            weak_since_s: 0.0,
            ik: IkSolver::new(model, config.ik.clone()),
            model_height,
            q: vec![0.0; d],
            q_prev: vec![0.0; d],
            kin_scratch,
            fit_ready: false,
            gray_prev: GrayImage::new(w, h),
            gray_cur: GrayImage::new(w, h),
            gray_roi_prev: Roi::default(),
            gray_roi_cur: Roi::default(),
            source_prev: FlowSource::None,
            source_cur: FlowSource::None,
            scale16: None,
            pyramid: FlowPyramid::new(w, h, config.occlusion.flow.levels.clamp(1, 8)),
            part_pixels: crate::flow::PartPixels::with_capacity(w * h),
            maps: SegmentMaps::new(w, h),
            flow_us: 0,
            flow_frames: 0,
            last_extent: [0.0; 4],
            shins: [None; 2],
            tip_px: [None; 4],
            tip_motion: [[0.0; 2]; 4],
            full_extent: [0.0; 4],
            config,
            input_camera,
            camera,
            halver,
        })
    }

    /// The camera it was made for.
    #[allow(clippy::misnamed_getters)] // the camera it was made for, not the block image's
    pub fn camera(&self) -> &Intrinsics {
        &self.input_camera
    }

    /// The camera of the image it tracks on, whose pixels index every buffer it
    /// shows ([`Tracker::foreground`], [`Tracker::graph`], …): [`Tracker::camera`]'s
    /// blocks of [`Tracker::block_side`] pixels a side.
    pub fn block_camera(&self) -> &Intrinsics {
        &self.camera
    }

    /// The side of the blocks it tracks on, pixels (1: every pixel;
    /// `preprocess.max_width`).
    pub fn block_side(&self) -> usize {
        self.halver.side()
    }
    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }
    /// The current state.
    pub fn state(&self) -> TrackState {
        self.state
    }
    /// The person's measures, once calibrated.
    pub fn measures(&self) -> Option<&BodyMeasures> {
        self.measures.as_ref()
    }
    /// The last frame's foreground (read-only view of the tracker's buffer).
    pub fn foreground(&self) -> &Foreground {
        &self.fg
    }
    /// The last frame's graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }
    /// The last frame's geodesic distance map from the centre.
    pub fn geodesic(&self) -> &GeodesicMap {
        &self.map
    }
    /// The pixel of the last frame's centre point.
    pub fn center_pixel(&self) -> Option<u32> {
        self.center_node
    }
    /// The limbs' body-segment maps (left hand, right hand, left foot, right foot).
    pub fn segment_maps(&self) -> &SegmentMaps {
        &self.maps
    }
    /// The last optical flow field (full resolution; zero outside its region).
    pub fn flow(&self) -> &crate::flow::Flow {
        self.pyramid.field()
    }
    /// What the optical flow runs on (from the last frame's intensity, or the depth).
    pub fn flow_source(&self) -> FlowSource {
        self.source_prev
    }
    /// Frames in which the occlusion stage ran the optical flow.
    pub fn flow_frames(&self) -> u64 {
        self.flow_frames
    }

    fn margin_px(&self) -> usize {
        (self.camera.width as usize / 16).max(8)
    }

    /// Forgets the person: back to calibrating.
    pub fn reset(&mut self) {
        self.state = TrackState::Calibrating;
        self.obs_len = 0;
        self.up_len = 0;
        self.measures = None;
        self.weak_since_s = 0.0;
        self.taller_probes = 0;
        self.probe_extent = 0.0;
        self.last_stamp = None;
        self.maps.clear_all();
        self.tip_px = [None; 4];
        self.source_prev = FlowSource::None;
        self.pyramid.mark_stale();
    }

    /// Tracks one frame: `depth` in the camera's depth units, `width × height`, row
    /// major; `intensity` pixel-aligned with it. Writes the result to `out`.
    ///
    /// Fails with [`Error::BufferLength`] when a buffer does not match the camera's
    /// size; the tracker's state is then unchanged.
    pub fn track(
        &mut self,
        depth: &[u16],
        intensity: Option<Intensity<'_>>,
        stamp_ns: i64,
        out: &mut Pose,
    ) -> Result<()> {
        let n = self.input_camera.pixels();
        if depth.len() != n {
            return Err(Error::BufferLength {
                what: "depth",
                expected: n,
                got: depth.len(),
            });
        }
        if let Some(i) = intensity {
            let (len, ch) = i.values();
            if len != n * ch {
                return Err(Error::BufferLength {
                    what: "intensity",
                    expected: n * ch,
                    got: len,
                });
            }
        }
        if self.halver.side() <= 1 {
            return self.track_blocks(depth, intensity, stamp_ns, out);
        }
        // The blocks, in the halver's buffers, lent out for the frame (moving a
        // buffer allocates nothing).
        let t0 = Instant::now();
        let mut hv = std::mem::replace(&mut self.halver, crate::decimate::Halver::empty());
        let blocks = hv.halve(depth, intensity);
        let r = self.track_blocks(blocks.0, blocks.1, stamp_ns, out);
        let us = t0.elapsed().as_micros() as u32;
        self.halver = hv;
        // The halving counts as preprocessing.
        out.timings.preprocess_us += us.saturating_sub(out.timings.total_us);
        out.timings.total_us = us;
        r
    }

    /// [`Tracker::track`] on the image of blocks (sizes checked).
    fn track_blocks(
        &mut self,
        depth: &[u16],
        intensity: Option<Intensity<'_>>,
        stamp_ns: i64,
        out: &mut Pose,
    ) -> Result<()> {
        let t0 = Instant::now();
        let dt_s = match self.last_stamp {
            Some(p) if stamp_ns > p => ((stamp_ns - p) as f64 * 1e-9).min(1.0) as f32,
            _ => (1.0 / self.camera.fps) as f32,
        };
        self.last_stamp = Some(stamp_ns);
        *out = Pose {
            frame: self.frame,
            stamp_ns,
            ..Pose::default()
        };
        self.frame += 1;

        let flows_before = self.flow_frames;
        // 1. Preprocessing.
        self.pre.run(depth, &mut self.fg);
        // One person: near where the tracked one was, else nearest the centre.
        let w = self.fg.width;
        let target = match (self.state, self.center_node) {
            (TrackState::Tracking, Some(c)) => {
                Some([(c as usize % w) as f32, (c as usize / w) as f32])
            }
            _ => None,
        };
        self.select
            .run(&self.config.person, &self.proj, target, &mut self.fg);
        let t1 = Instant::now();
        out.foreground_pixels = self.fg.count as u32;
        let z = self.fg.centroid[2];
        let area = self.fg.count as f32 * z * z * self.proj.inv_fx * self.proj.inv_fy;
        let person = self.fg.count > 0 && area >= self.config.state.min_person_area_m2;
        self.flow_us = 0;
        if person && self.config.occlusion.enabled {
            let (w, h) = (self.fg.width, self.fg.height);
            let m = self.margin_px();
            let roi = self.fg.roi.expanded(m, w, h);
            self.source_cur = self.gray_cur.write(
                intensity,
                &self.fg,
                roi,
                &mut self.scale16,
                self.config.occlusion.depth_weight,
            );
            self.gray_roi_cur = roi;
        } else {
            self.source_cur = FlowSource::None;
            self.gray_roi_cur = Roi::default();
        }

        // 2. Graph.
        build_graph(
            &self.config.graph,
            &self.fg,
            self.proj.inv_fx.max(self.proj.inv_fy),
            &mut self.graph,
        );
        let t2 = Instant::now();

        // 3. Geodesic distances from the point nearest the centroid.
        self.center_node = if person {
            self.nearest_to_centroid([false; 4])
        } else {
            None
        };
        if let Some(c) = self.center_node {
            self.geodesics_from(c);
            self.join_islands();
        } else {
            self.map.clear();
        }
        let t3 = Instant::now();
        // 4. Landmarks, by state.
        match self.center_node {
            None => {
                self.obs_len = 0;
                self.up_len = 0;
                if self.state == TrackState::Tracking {
                    self.state = TrackState::Lost;
                }
            }
            Some(c) => {
                let center = self.fg.point(c as usize);
                out.landmarks[Landmark::Center as usize] = Some(center);
                match self.state {
                    TrackState::Calibrating | TrackState::Lost => self.seek_tpose(center, out),
                    TrackState::Tracking => self.track_landmarks(center, dt_s, out),
                }
            }
        }
        let t4 = Instant::now();
        // 6. Skeleton fit, and whether it is a body at all.
        if self.state == TrackState::Tracking {
            self.fit_skeleton(out);
            if let Some(why) = self.check_plausible(out) {
                // An honest "lost" instead of a wrong skeleton; the next upright
                // frame starts again.
                self.state = TrackState::Lost;
                self.fit_ready = false;
                self.implausible_frames += 1;
                self.last_implausible = why;
                out.joints = None;
                out.dofs = 0;
                for l in 1..out.landmarks.len() {
                    out.landmarks[l] = None;
                }
            }
            if self.state == TrackState::Tracking {
                self.probe_height(out);
            }
        } else {
            self.fit_ready = false;
        }
        let t5 = Instant::now();
        if self.state != TrackState::Tracking {
            self.maps.clear_all();
            self.tip_px = [None; 4];
        }
        if self.flow_frames == flows_before {
            // The warm start only carries over between consecutive frame pairs.
            self.pyramid.mark_stale();
        }
        // The frame's gray image becomes the previous one.
        std::mem::swap(&mut self.gray_prev, &mut self.gray_cur);
        self.gray_roi_prev = self.gray_roi_cur;
        self.source_prev = self.source_cur;
        out.state = self.state;
        let us = |a: Instant, b: Instant| (b - a).as_micros().min(u32::MAX as u128) as u32;
        out.timings.preprocess_us = us(t0, t1);
        out.timings.graph_us = us(t1, t2);
        out.timings.geodesic_us = us(t2, t3);
        out.timings.landmarks_us = us(t3, t4).saturating_sub(self.flow_us);
        out.timings.flow_us = self.flow_us;
        out.timings.ik_us = us(t4, t5);
        out.timings.total_us = us(t0, Instant::now());
        Ok(())
    }

    /// The point `c` of Eq. 3: the interior foreground pixel (one with all eight
    /// edges, never a stray pixel) nearest, in the image, to where the centroid
    /// projects. The centroid lies inside the body, behind the surface; choosing by
    /// image position keeps `c` from jumping over the surface from frame to frame.
    ///
    /// Pixels in the segment maps of `exclude` are passed over (a lost hand in front
    /// of the belly is no body centre).
    /// Geodesic distances from pixel `c` over the current graph, into `map`.
    fn geodesics_from(&mut self, c: u32) {
        geodesic_fast(
            &self.graph,
            c as usize,
            &mut self.buckets,
            &mut self.heap,
            &mut self.map,
        );
    }

    /// Joins the parts of the person the graph left unconnected by their shortest
    /// gaps ([`crate::islands`]) and brings the distances up to date over the new
    /// bridges ([`geodesic_update`]); islands reached only
    /// through others come in the next of up to three rounds.
    fn join_islands(&mut self) {
        if !(self.config.graph.island_max_gap_m > 0.0) {
            return;
        }
        for _ in 0..3 {
            // Too few unreached pixels to make one island of the smallest size (each
            // covers at most z² / (fx fy), z the deepest foreground pixel's depth):
            // nothing to look for.
            let zmax = self.fg.max_depth_m;
            let unreached = self.fg.count.saturating_sub(self.map.settled) as f32;
            let most = unreached * zmax * zmax * self.proj.inv_fx * self.proj.inv_fy;
            let g = &self.config.graph;
            let least = if g.island_limb_hints {
                g.island_min_area_m2.min(g.island_limb_min_area_m2)
            } else {
                g.island_min_area_m2
            };
            if most * 1.01 < least || unreached == 0.0 {
                return;
            }
            let inv = (self.proj.inv_fx, self.proj.inv_fy);
            // The limbs' maps of the last frame: a piece of a limb comes back to
            // its own limb.
            let hints: [Option<&[u16]>; 4] = std::array::from_fn(|k| {
                let m = &self.maps.maps[k];
                (self.config.graph.island_limb_hints && m.valid).then_some(&m.values[..])
            });
            let first = self.graph.bridges.len();
            let n = self.islands.bridge_hinted(
                &mut self.graph,
                &self.fg,
                &self.map,
                inv,
                &self.config.graph,
                hints,
            );
            if n == 0 {
                return;
            }
            // The distances from the centre again, over the new bridges only (the
            // same as a run from scratch; a full run should the update decline).
            if !geodesic_update_fast(
                &self.graph,
                first,
                &mut self.buckets,
                &mut self.heap,
                &mut self.map,
            ) {
                if let Some(c) = self.center_node {
                    self.geodesics_from(c);
                }
            }
        }
    }

    fn nearest_to_centroid(&self, exclude: [bool; 4]) -> Option<u32> {
        let fg = &self.fg;
        let [cu, cv] = self.proj.pixel_from_camera(fg.centroid)?;
        let roi = fg.roi;
        if roi.is_empty() || !(cu.is_finite() && cv.is_finite()) {
            return None;
        }
        // Rows outward from the centroid's, each searched only as wide as can
        // still beat the best so far; the best is the least (distance², index),
        // as a raster scan keeping the first of equals would find it.
        let yc = (cv.round().max(roi.y0 as f32) as usize).min(roi.y1 - 1);
        let mut best: Option<(f32, usize)> = None;
        let beats = |d: f32, i: usize, best: &Option<(f32, usize)>| match *best {
            None => true,
            Some((bd, bi)) => d < bd || (d == bd && i < bi),
        };
        for k in 0.. {
            let rows = [yc.checked_sub(k), Some(yc + k)];
            let mut any = false;
            for y in rows.into_iter().flatten().take(if k == 0 { 1 } else { 2 }) {
                if y < roi.y0 || y >= roi.y1 {
                    continue;
                }
                any = true;
                let dv = y as f32 - cv;
                let (x0, x1) = match best {
                    None => (roi.x0, roi.x1),
                    Some((bd, _)) => {
                        let room = bd - dv * dv;
                        if room < 0.0 {
                            continue;
                        }
                        let r = room.sqrt() + 1.0;
                        let a = (cu - r).floor().max(roi.x0 as f32) as usize;
                        let b = ((cu + r).ceil() as usize + 1).min(roi.x1);
                        (a.max(roi.x0), b)
                    }
                };
                for x in x0..x1 {
                    let i = y * fg.width + x;
                    if !fg.is_fg(i) || self.graph.mask(i) != 0xFF {
                        continue;
                    }
                    if exclude != [false; 4] && self.maps.covers(exclude, i) {
                        continue;
                    }
                    let du = x as f32 - cu;
                    let d = du * du + dv * dv;
                    if beats(d, i, &best) {
                        best = Some((d, i));
                    }
                }
            }
            if !any && (k > yc.saturating_sub(roi.y0) && yc + k >= roi.y1) {
                break;
            }
            // Rows farther out on either side lie farther than the next ones.
            if let Some((bd, _)) = best {
                let next = [yc.checked_sub(k + 1), Some(yc + k + 1)]
                    .into_iter()
                    .flatten()
                    .filter(|&y| y >= roi.y0 && y < roi.y1)
                    .map(|y| (y as f32 - cv) * (y as f32 - cv))
                    .fold(f32::INFINITY, f32::min);
                if next > bd {
                    break;
                }
            }
        }
        best.map(|(_, i)| i as u32)
    }

    fn extremities_at(&mut self, tau: f32) {
        self.extremities_split(tau, false);
    }

    /// [`Tracker::extremities_at`], splitting regions that hold several peaks when
    /// `split` is set.
    fn extremities_split(&mut self, tau: f32, split: bool) {
        let inv = (self.proj.inv_fx, self.proj.inv_fy);
        find_extremities(
            &self.config.landmarks,
            &self.fg,
            &self.graph,
            &self.map,
            tau,
            inv,
            split,
            &mut self.comps,
            &mut self.ext,
        );
    }

    /// Looks for the T-pose by sweeping τ; calibrates after it has been held.
    fn seek_tpose(&mut self, center: [f32; 3], out: &mut Pose) {
        let cc = self.config.calibration.clone();
        if self.probe_restart && cc.upright {
            // Measured again in mid-motion (the height probe): arms held out are
            // no T-pose held for calibration.
            self.seek_upright(center, out);
            return;
        }
        let max_d = self.map.max_dist();
        let mut tau = cc.tau_min_m;
        let mut low = None;
        let mut high = 0.0;
        let mut labels_at_low = None;
        let mut ext_at_low = Extremities::default();
        let top = cc.tau_max_m.min(max_d - self.config.landmarks.min_extent_m);
        while tau <= top {
            self.extremities_at(tau);
            let lab = calibration::tpose_labels(&cc, &self.ext, center);
            match (lab, low) {
                (Some(l), None) => {
                    low = Some(tau);
                    high = tau;
                    labels_at_low = Some(l);
                    ext_at_low = self.ext;
                }
                (Some(_), Some(_)) => high = tau,
                (None, Some(_)) => break,
                (None, None) => {}
            }
            tau += cc.tau_step_m;
        }
        let (Some(low), Some(lab)) = (low, labels_at_low) else {
            self.obs_len = 0;
            if cc.upright {
                self.seek_upright(center, out);
            }
            return;
        };
        self.up_len = 0;
        let mut pos = [[0.0f32; 3]; 5];
        for l in 0..5 {
            pos[l] = ext_at_low.items[lab[l]].pos;
            out.landmarks[PRIMARY[l] as usize] = Some(pos[l]);
        }
        let feet = mid(pos[3], pos[4]);
        let axis = sub(pos[0], feet);
        let height = norm(axis);
        let ob = TPoseObservation {
            tau_low: low,
            tau_high: high,
            height_m: height,
            span_m: norm(sub(pos[1], pos[2])),
            center_height_m: dot(sub(center, feet), axis) / height.max(1e-6),
            pos,
        };
        if self.state == TrackState::Lost && self.measures.is_some() {
            // Known person back in the T-pose: resume.
            self.tracks = LabelTracks::start(center, pos);
            self.tracks.head_min_rise_m =
                HEAD_MIN_RISE * self.measures.map(|m| m.height_m).unwrap_or(0.0);
            self.state = TrackState::Tracking;
            self.weak_since_s = 0.0;
            self.secondary(&ext_at_low, lab.map(Some), out);
            return;
        }
        if self.obs_len < MAX_CALIBRATION_FRAMES {
            self.obs[self.obs_len] = ob;
            self.obs_len += 1;
        }
        let need = ((cc.hold_s as f64 * self.camera.fps).ceil() as usize)
            .clamp(cc.min_frames.max(1), MAX_CALIBRATION_FRAMES);
        if self.obs_len >= need {
            let m = calibration::measure(&cc, &self.obs[..self.obs_len]);
            self.measures = Some(m);
            self.full_extent = [0.0; 4];
            // Segment lengths to the person: head centre to ankles is 0.896 of height.
            let s = 0.896 * m.height_m as f64 / self.model_height;
            self.calibrate_model(s, &m);
            self.fit_ready = false;
            self.tracks = LabelTracks::start(center, pos);
            self.tracks.head_min_rise_m =
                HEAD_MIN_RISE * self.measures.map(|m| m.height_m).unwrap_or(0.0);
            self.state = TrackState::Tracking;
            self.weak_since_s = 0.0;
            self.obs_len = 0;
            self.secondary(&ext_at_low, lab.map(Some), out);
        }
    }

    /// The upright start's sweep: the lowest τ (from 0.2 m, in steps of two
    /// `calibration.tau_step_m`) at which the extremities show an upright person
    /// ([`calibration::upright_labels`]), with those labels; `self.ext` holds that
    /// τ's extremities.
    fn upright_sweep(&mut self, center: [f32; 3]) -> Option<(f32, [Option<usize>; 5])> {
        let cc = &self.config.calibration;
        let top = cc
            .tau_max_m
            .min(self.map.max_dist() - self.config.landmarks.min_extent_m);
        let step = 2.0 * cc.tau_step_m.max(0.005);
        let mut tau = cc.tau_min_m.max(0.2);
        while tau <= top {
            self.extremities_at(tau);
            if let Some(l) = calibration::upright_labels(&self.ext, center) {
                return Some((tau, l));
            }
            tau += step;
        }
        None
    }

    /// Looks for an upright person facing the camera (head up, two feet down, arms
    /// anywhere) by sweeping τ; starts tracking after the pose has been seen for the
    /// hold time, with measures from the height (the arm span from anthropometry),
    /// or at once for a person already measured.
    fn seek_upright(&mut self, center: [f32; 3], out: &mut Pose) {
        let cc = self.config.calibration.clone();
        let Some((tau, lab)) = self.upright_sweep(center) else {
            self.up_len = 0;
            return;
        };
        let ext = self.ext;
        let p = |l: usize| lab[l].map(|i| ext.items[i].pos);
        let head = p(0).unwrap_or(center);
        // One foot may be missing (legs together): the other stands for both.
        let (lf, rf) = match (p(3), p(4)) {
            (Some(a), Some(b)) => (a, b),
            (Some(a), None) | (None, Some(a)) => (a, a),
            (None, None) => (center, center),
        };
        let feet = mid(lf, rf);
        let axis = sub(head, feet);
        let height = norm(axis);
        let center_height = dot(sub(center, feet), axis) / height.max(1e-6);
        if !(height > 0.8 && height < 2.5) {
            self.up_len = 0;
            return;
        }
        // Where a hand is no region of its own: hanging beside the thigh.
        let full = height / cc.tpose_extent_fraction;
        let guess = |side: f32| {
            let down = (center_height - 0.38 * full).max(0.0);
            // Along the body axis (up = toward the head) and sideways.
            let u = [axis[0] / height, axis[1] / height, axis[2] / height];
            [
                center[0] + side * 0.12 * full - u[0] * down,
                center[1] - u[1] * down,
                center[2] - u[2] * down,
            ]
        };
        let pos = [
            head,
            p(1).unwrap_or_else(|| guess(1.0)),
            p(2).unwrap_or_else(|| guess(-1.0)),
            lf,
            rf,
        ];
        for l in 0..5 {
            if lab[l].is_some() {
                out.landmarks[PRIMARY[l] as usize] = Some(pos[l]);
            }
        }
        let ob = TPoseObservation {
            tau_low: tau,
            tau_high: tau,
            height_m: height,
            span_m: 0.0,
            center_height_m: center_height,
            pos,
        };
        let start = |t: &mut Self| {
            t.tracks = LabelTracks::start(center, pos);
            t.tracks.head_min_rise_m =
                HEAD_MIN_RISE * t.measures.map(|m| m.height_m).unwrap_or(0.0);
            // A hand not seen at the start may be anywhere: the widest gate.
            for l in 1..3 {
                if lab[l].is_none() {
                    t.tracks.age[l] = 100;
                }
            }
            t.state = TrackState::Tracking;
            t.weak_since_s = 0.0;
            // (Not after the height probe: measured again in mid-motion, the
            // arms are not known to hang.)
            t.arms_down_start = !std::mem::take(&mut t.probe_restart);
            t.fit_ready = false;
        };
        let taller = match self.measures {
            Some(m) => {
                cc.regrow_ratio > 0.0
                    && height > (1.0 + cc.regrow_ratio) * m.height_m * cc.tpose_extent_fraction
            }
            None => false,
        };
        if taller && self.state == TrackState::Lost {
            // Taller upright than measured: measured sitting or crouched (nobody
            // grows). Measured again from here.
            self.measures = None;
            self.up_len = 0;
            self.regrown += 1;
        }
        if self.state == TrackState::Lost && self.measures.is_some() {
            // A known person back, upright: resume.
            start(self);
            self.up_len = 0;
            self.secondary(&ext, lab, out);
            return;
        }
        if self.up_len < MAX_CALIBRATION_FRAMES {
            self.up_obs[self.up_len] = ob;
            self.up_len += 1;
        }
        let need = ((cc.upright_hold_s as f64 * self.camera.fps).ceil() as usize)
            .clamp(1, MAX_CALIBRATION_FRAMES);
        if self.up_len >= need {
            let m = calibration::measure_upright(&cc, &self.up_obs[..self.up_len]);
            self.refine_frames = (cc.upright_refine_s as f64 * self.camera.fps).ceil() as u32;
            self.measures = Some(m);
            self.full_extent = [0.0; 4];
            let s = 0.896 * m.height_m as f64 / self.model_height;
            self.calibrate_model(s, &m);
            start(self);
            self.secondary(&ext, lab, out);
        }
    }

    fn track_landmarks(&mut self, center: [f32; 3], dt_s: f32, out: &mut Pose) {
        self.shins = [None; 2];
        let Some(m) = self.measures else {
            self.state = TrackState::Calibrating;
            return;
        };
        let mut lab = self.detect(m.tau_m, center, dt_s);
        let mut center = center;
        // Section 3.6: lost limbs with a map are carried by the flow and cut free.
        // A limb whose region suddenly got much shorter has likely been joined to
        // the body partway (a forearm over the belly: the "hand" is then the
        // elbow); it is treated as lost too.
        let ratio = self.config.occlusion.shrink_ratio;
        let suspect: [bool; 4] = std::array::from_fn(|k| match lab[k + 1] {
            Some(d) => {
                let e = self.ext.items[d].dist - self.ext.items[d].base;
                self.maps.maps[k].valid && e < ratio * self.last_extent[k]
            }
            None => false,
        });
        // (Feet only with `occlusion.carry_feet`.)
        let feet = self.config.occlusion.carry_feet;
        let lost: [bool; 4] = std::array::from_fn(|k| {
            (k < 2 || feet) && (lab[k + 1].is_none() && self.maps.maps[k].valid || suspect[k])
        });
        let mut recovered = [false; 4];
        let mut carried: [Option<(u32, [f32; 3])>; 4] = [None; 4];
        if self.config.occlusion.enabled && lost.iter().any(|&l| l) {
            let first = self.ext;
            let first_lab = lab;
            if let Some((c, mut l)) = self.disocclude(lost, m.tau_m, dt_s) {
                // A limb found again must hang on the body at its root.
                for k in 0..4 {
                    if let (true, Some(d)) = (lost[k], l[k + 1]) {
                        // ... and end inside its carried map (else the label went
                        // to another region).
                        let e = self.ext.items[d];
                        let inside = self.maps.maps[k].values[e.node as usize] != 0;
                        let gap = self
                            .maps
                            .root_gap(&self.graph, &self.map, e.node, self.ext.tau);
                        if !inside || gap > self.config.occlusion.root_band_m {
                            l[k + 1] = None;
                        }
                    }
                }
                // The lost limbs from this pass, the rest as first found.
                let second = self.ext;
                let mut merged = Extremities {
                    tau: second.tau,
                    ..Extremities::default()
                };
                for j in 0..5 {
                    // (A label the first pass missed, the head joined to a forearm
                    // across the neck say, is taken from the second where found.)
                    // A label whose first region ends inside another lost limb's
                    // carried map had taken that limb's tip (a hand behind the
                    // other forearm, bridged to it): the cut graph's is taken.
                    let in_other = j >= 1
                        && self.config.occlusion.relabel_from_cut
                        && first_lab[j].is_some_and(|d| {
                            let node = first.items[d].node as usize;
                            (0..4).any(|k| {
                                k != j - 1 && lost[k] && self.maps.maps[k].values[node] != 0
                            })
                        });
                    let closer = || match (first_lab[j], l[j]) {
                        (Some(a), Some(b)) => {
                            let o = self.tracks.predicted(j);
                            let p = [c[0] + o[0], c[1] + o[1], c[2] + o[2]];
                            let d1 = norm(sub(first.items[a].pos, p));
                            d1 > self.config.landmarks.gate_m
                                && norm(sub(second.items[b].pos, p)) < d1
                        }
                        _ => false,
                    };
                    let from_second =
                        (j >= 1 && lost[j - 1]) || first_lab[j].is_none() || in_other && closer();
                    let (src, mut d) = if from_second {
                        (&second, l[j])
                    } else {
                        (&first, first_lab[j])
                    };
                    // Never one region under two labels.
                    if let Some(di) = d {
                        let p = src.items[di].pos;
                        if merged.items[..merged.len]
                            .iter()
                            .any(|e| norm(sub(e.pos, p)) < 0.05)
                        {
                            d = None;
                        }
                    }
                    lab[j] = d.map(|d| {
                        merged.items[merged.len] = src.items[d];
                        merged.len += 1;
                        merged.len - 1
                    });
                }
                self.ext = merged;
                for k in 0..4 {
                    recovered[k] = lost[k] && lab[k + 1].is_some();
                }
                // Lost limbs not found again: the carried map's distal end.
                let band = (self.config.occlusion.carry_tip_band_m * 1000.0) as u16;
                if band > 0 {
                    for k in 0..4 {
                        if lost[k] && lab[k + 1].is_none() && self.maps.maps[k].valid {
                            // Within the limb's reach (a hand's not at a shoulder;
                            // the head's exclusion is for regions found, a hand's
                            // map carried before the face is its own: arms crossed
                            // up there, ToF 1.75 m arms_cross 51.5 vs 42.4% with
                            // it), and not on another label's region (a map carried
                            // onto the head).
                            let ok = |p: [f32; 3]| {
                                let reach = within_reach(
                                    &self.config.landmarks,
                                    &self.tracks,
                                    k + 1,
                                    p,
                                    None,
                                );
                                let apart = (0..5).all(|j| match lab[j] {
                                    Some(d) => norm(sub(self.ext.items[d].pos, p)) >= 0.1,
                                    None => true,
                                });
                                reach && apart
                            };
                            carried[k] = self.maps.tip(k, &self.fg, band).filter(|t| ok(t.1));
                        }
                    }
                }
                center = c;
                out.landmarks[Landmark::Center as usize] = Some(c);
            }
        }
        // The maps of the limbs found this frame, from their regions (Eq. 5).
        for k in 0..4 {
            match lab[k + 1] {
                Some(d) => {
                    let e = self.ext.items[d];
                    self.last_extent[k] = e.dist - e.base;
                    if !recovered[k] {
                        self.full_extent[k] = self.full_extent[k].max(self.last_extent[k]);
                    }
                    // The detection's own region where it still holds (the same
                    // map, without searching the graph again).
                    match self.comps.region(&e, &self.graph, &self.map) {
                        Some(r) => {
                            self.maps
                                .build_from(k, &self.graph, &self.map, e.node, e.base, r)
                        }
                        None => self.maps.build(k, &self.graph, &self.map, e.node, e.base),
                    }
                }
                None => {
                    let mm = &mut self.maps.maps[k];
                    mm.missing_frames = mm.missing_frames.saturating_add(1);
                    let limit = self.config.occlusion.max_missing_s as f64 * self.camera.fps;
                    if mm.missing_frames as f64 > limit {
                        mm.clear(self.camera.width as usize);
                    }
                }
            }
        }
        // The tips' image motion, for the next registration's start.
        let w = self.fg.width;
        for k in 0..4 {
            let node = match (lab[k + 1], carried[k]) {
                (Some(d), _) => Some(self.ext.items[d].node),
                (None, Some((n, _))) => Some(n),
                _ => None,
            };
            let px = node.map(|n| [(n as usize % w) as f32, (n as usize / w) as f32]);
            self.tip_motion[k] = match (px, self.tip_px[k]) {
                (Some(a), Some(b)) => [a[0] - b[0], a[1] - b[1]],
                _ => [0.0; 2],
            };
            self.tip_px[k] = px;
        }
        let mut found = 0;
        for l in 0..5 {
            match lab[l] {
                Some(d) => {
                    let p = self.ext.items[d].pos;
                    self.tracks.update(l, sub(p, center), true);
                    out.landmarks[PRIMARY[l] as usize] = Some(p);
                    found += 1;
                }
                None => match (l, l.checked_sub(1).and_then(|k| carried[k])) {
                    (1.., Some((_, p))) => {
                        self.tracks.update(l, sub(p, center), false);
                        out.landmarks[PRIMARY[l] as usize] = Some(p);
                    }
                    _ => self.tracks.miss(l),
                },
            }
        }
        if found < 2 {
            self.weak_since_s += dt_s;
            if self.weak_since_s >= self.config.state.lost_after_s {
                self.state = TrackState::Lost;
                return;
            }
        } else {
            self.weak_since_s = 0.0;
        }
        if self.refine_frames > 0 {
            self.refine_frames -= 1;
            self.refine_height(center, &lab);
        }
        let ext = self.ext;
        // A limb found through the occlusion stage gives its tip only: the path back
        // from it to the elbow or knee runs through a carried map whose inner end
        // need not be the limb's (the fit places the elbow from the hand and the
        // shoulder instead).
        let mut sec = lab;
        for k in 0..4 {
            if recovered[k] && !self.config.occlusion.recovered_secondary {
                sec[k + 1] = None;
            }
        }
        self.secondary(&ext, sec, out);
    }

    /// Extremities at τ (retrying a slightly larger τ where limbs stay joined) and
    /// their labels.
    fn detect(&mut self, tau: f32, center: [f32; 3], dt_s: f32) -> [Option<usize>; 5] {
        // Eq. 4's regions at the person's τ; where limbs stay joined (fewer than five
        // regions), a slightly larger τ may still part them.
        self.extremities_at(tau);
        if self.ext.len < 5 {
            let first = self.ext;
            let mut best = self.ext;
            // Regions holding two limbs split at their saddles (those just found,
            // not flooded again) ...
            if self.config.landmarks.split_prominence_m > 0.0 {
                let inv = (self.proj.inv_fx, self.proj.inv_fy);
                if !split_found(
                    &self.config.landmarks,
                    &self.fg,
                    &self.graph,
                    &self.map,
                    inv,
                    &first,
                    &mut self.comps,
                    &mut self.ext,
                ) {
                    self.extremities_split(tau, true);
                }
                if self.ext.len > best.len {
                    best = self.ext;
                }
            }
            // ... or limbs parted by a larger τ.
            for f in RETRY_TAU_FACTORS {
                self.extremities_at(tau * f);
                if self.ext.len > best.len {
                    best = self.ext;
                }
            }
            self.ext = if best.len > first.len { best } else { first };
        }
        assign_labels(
            &self.config.landmarks,
            &self.ext,
            center,
            &self.tracks,
            dt_s,
        )
    }

    /// The occlusion pass for the `lost` limbs: optical flow from the previous
    /// frame, each lost limb's map carried by it (Eq. 6) and its edges to the rest
    /// cut (Eq. 7), then geodesic distances and landmarks again. Returns the new
    /// centre and labels, or `None` when there is no flow to be had (no previous
    /// image of the same kind).
    fn disocclude(
        &mut self,
        lost: [bool; 4],
        tau: f32,
        dt_s: f32,
    ) -> Option<([f32; 3], [Option<usize>; 5])> {
        let t0 = Instant::now();
        if self.source_prev == FlowSource::None || self.source_prev != self.source_cur {
            return None;
        }
        let reach = (0..4)
            .filter(|&k| lost[k])
            .map(|k| self.tip_motion[k][0].abs().max(self.tip_motion[k][1].abs()))
            .fold(0.0f32, f32::max);
        let margin = self.margin_px() + (1.5 * reach).min(self.fg.width as f32 / 4.0) as usize;
        let region = self.maps.flow_region(lost, margin);
        let roi = region
            .intersection(&self.gray_roi_prev)
            .intersection(&self.gray_roi_cur);
        if roi.x1 < roi.x0 + 8 || roi.y1 < roi.y0 + 8 {
            return None;
        }
        self.pyramid.compute(
            &self.config.occlusion.flow,
            &self.gray_prev.values,
            &self.gray_cur.values,
            roi,
        );
        self.flow_frames += 1;
        let oc = self.config.occlusion.clone();
        let first_bridge = self.graph.bridges.len();
        for k in 0..4 {
            if !lost[k] {
                continue;
            }
            if oc.affine_refine {
                self.propagate_affine(k);
            } else {
                self.maps.propagate(k, self.pyramid.field(), &self.fg);
            }
            if oc.extend_radius_m > 0.0 && self.full_extent[k] > 0.0 {
                let full = 1 + (self.full_extent[k] * 1000.0).min(65000.0) as u16;
                self.maps
                    .extend(k, &self.graph, &self.fg, full, oc.extend_radius_m);
            }
            self.maps.cut(k, &mut self.graph, oc.root_band_m);
        }
        if oc.max_bridge_m > 0.0 {
            let inv_f = self.proj.inv_fx.max(self.proj.inv_fy);
            self.maps
                .bridge(lost, &mut self.graph, &self.fg, inv_f, oc.max_bridge_m);
        }
        let t1 = Instant::now();
        let c = self.nearest_to_centroid(lost)?;
        // From the same centre, only what the cuts and bridges changed.
        if !(self.center_node == Some(c)
            && geodesic_update_fast(
                &self.graph,
                first_bridge,
                &mut self.buckets,
                &mut self.heap,
                &mut self.map,
            ))
        {
            self.center_node = Some(c);
            self.geodesics_from(c);
        }
        let center = self.fg.point(c as usize);
        let lab = self.detect(tau, center, dt_s);
        // Flow, maps and cuts count as the flow stage; the second Dijkstra and
        // detection stay in the landmarks stage's time.
        self.flow_us = (t1 - t0).as_micros().min(u32::MAX as u128) as u32;
        Some((center, lab))
    }

    /// Moves limb `k`'s map by the affine motions of its distal and proximal halves,
    /// each registered on its own pixels from the flow's mean over it (the flow
    /// itself where a registration fails).
    fn propagate_affine(&mut self, k: usize) {
        let w = self.fg.width;
        let split = 1 + (self.maps.max_value(k).saturating_sub(1)) / 2;
        let flow = self.pyramid.field();
        let (i0, i1) = self.pyramid.images();
        let roi = self.pyramid.region();
        let map = &self.maps.maps[k];
        let mut fits = [None; 2];
        for (part, fit) in fits.iter_mut().enumerate() {
            let inside = |i: usize| {
                let v = map.values[i];
                v != 0 && ((v >= split) == (part == 0))
            };
            let (mut su, mut sv, mut n) = (0.0f64, 0.0f64, 0usize);
            let b = map.bbox;
            for y in b.y0..b.y1 {
                for x in b.x0..b.x1 {
                    let i = y * w + x;
                    if inside(i) {
                        su += flow.u[i] as f64;
                        sv += flow.v[i] as f64;
                        n += 1;
                    }
                }
            }
            if n == 0 {
                continue;
            }
            let mean = ((su / n as f64) as f32, (sv / n as f64) as f32);
            // From the flow's mean, and from the tip's last motion (fast limbs move
            // farther than the pyramid reaches); the better fit wins.
            let mv = self.tip_motion[k];
            let mut best: Option<(crate::flow::Affine, f64)> = None;
            self.part_pixels.gather(w, roi, map.bbox, inside);
            // A large part: half its pixels (a checkerboard) are plenty for six
            // parameters, at half the cost.
            let most = self.config.occlusion.affine_max_pixels;
            if most > 0 && self.part_pixels.len() > most {
                self.part_pixels.retain(|x, y| (x + y) % 2 == 0);
            }
            for init in [mean, (mv[0], mv[1])] {
                if best.is_some() && (init.0 - mean.0).abs() + (init.1 - mean.1).abs() < 1.0 {
                    continue;
                }
                let r =
                    crate::flow::affine_register_part(i0, i1, w, roi, &self.part_pixels, init, 15);
                if let Some(r) = r {
                    if best.map(|b| r.1 < b.1).unwrap_or(true) {
                        best = Some(r);
                    }
                }
            }
            *fit = best.map(|b| b.0);
        }
        self.maps.propagate_with(k, &self.fg, |x, y, i, v| {
            let part = if v >= split { 0 } else { 1 };
            match &fits[part] {
                Some(a) => a.displacement(x as f32, y as f32),
                None => (flow.u[i], flow.v[i]),
            }
        });
    }

    /// The height observation of this frame's labels: head and both feet found,
    /// the head straight above the feet (within 15°) and the feet apart by less
    /// than half the height; `None` otherwise.
    fn upright_observation(
        &self,
        center: [f32; 3],
        lab: &[Option<usize>; 5],
    ) -> Option<TPoseObservation> {
        let p = |l: usize| lab[l].map(|i| self.ext.items[i].pos);
        let (Some(head), Some(lf), Some(rf)) = (p(0), p(3), p(4)) else {
            return None;
        };
        let feet = mid(lf, rf);
        let axis = sub(head, feet);
        let height = norm(axis);
        if !(-axis[1] >= 0.966 * height) || norm(sub(lf, rf)) > 0.5 * height {
            return None;
        }
        Some(TPoseObservation {
            tau_low: 0.0,
            tau_high: 0.0,
            height_m: height,
            span_m: 0.0,
            center_height_m: dot(sub(center, feet), axis) / height.max(1e-6),
            pos: [head, lf, rf, lf, rf],
        })
    }

    /// The body measures become `m`: the model rescaled, the pose kept.
    fn rescale(&mut self, m: BodyMeasures) {
        self.measures = Some(m);
        // (calibrate_model zeroes `q`; the pose is kept in `q_prev`, which the
        // fit overwrites anyway.)
        self.q_prev.copy_from_slice(&self.q);
        let s = 0.896 * m.height_m as f64 / self.model_height;
        self.calibrate_model(s, &m);
        self.q.copy_from_slice(&self.q_prev);
        self.tracks.head_min_rise_m = HEAD_MIN_RISE * m.height_m;
    }

    /// Every `calibration.regrow_probe_s` while tracking (after the refinement): is
    /// the person, seen as the upright start sees one (head and feet by geometry,
    /// over a sweep of τ), taller than measured by more than
    /// `calibration.regrow_ratio`? The labels cannot tell: a model too small for
    /// the person (measured crouched) keeps the real head out of its reach, and at
    /// its τ the head may not even be a region. Two such probes in a row and the
    /// person is measured again (lost for this frame; the next upright frame starts
    /// anew). Runs after the fit: the sweep reuses this frame's extremity buffers.
    fn probe_height(&mut self, out: &mut Pose) {
        /// See `probe_extent`: metres, and seconds.
        const PROBE_GROWTH_M: f32 = 0.03;
        const PROBE_REPEAT_S: f64 = 1.0;
        let cc = &self.config.calibration;
        let (Some(m), Some(center)) = (self.measures, out.landmarks[Landmark::Center as usize])
        else {
            return;
        };
        let every = ((cc.regrow_probe_s as f64 * self.camera.fps).round() as u64).max(1);
        if !(cc.regrow_ratio > 0.0) || self.refine_frames > 0 || self.frame % every != 0 {
            return;
        }
        // Cheap test first: the foreground's vertical extent must exceed the
        // measured height by the ratio (a taller person upright does).
        let need = (1.0 + cc.regrow_ratio) * m.height_m * cc.tpose_extent_fraction;
        let extent = self.fg_vertical_extent();
        if !(extent > need) {
            self.taller_probes = 0;
            self.probe_extent = 0.0;
            return;
        }
        // The sweep (about 1 ms on a ToF frame) again only where the extent grew by
        // PROBE_GROWTH_M since it last found the person no taller, or
        // PROBE_REPEAT_S later: an arm raised overhead keeps the extent up without
        // the person being taller, and was swept every probe.
        let repeat = (PROBE_REPEAT_S * self.camera.fps).round() as u64;
        if self.probe_extent > 0.0
            && extent <= self.probe_extent + PROBE_GROWTH_M
            && self.frame < self.probe_frame + repeat
        {
            return;
        }
        let height = self
            .upright_sweep(center)
            .and_then(|(_, l)| self.upright_observation(center, &l))
            .map(|o| o.height_m);
        if height.is_some_and(|h| h > need) {
            self.taller_probes += 1;
            self.probe_extent = 0.0;
        } else {
            self.taller_probes = 0;
            self.probe_extent = extent;
            self.probe_frame = self.frame;
        }
        if self.taller_probes >= 2 {
            self.taller_probes = 0;
            self.measures = None;
            self.up_len = 0;
            self.regrown += 1;
            self.probe_restart = true;
            self.state = TrackState::Lost;
            self.fit_ready = false;
            // This frame's fit, of the wrong size, is not reported.
            out.joints = None;
            out.dofs = 0;
            for l in 1..out.landmarks.len() {
                out.landmarks[l] = None;
            }
        }
    }

    /// Top to bottom of the foreground's points along the camera's y axis, metres
    /// (kept by the preprocessing and the person selection as they find the
    /// pixels).
    fn fg_vertical_extent(&self) -> f32 {
        let [lo, hi] = self.fg.y_range_m;
        (hi - lo).max(0.0)
    }

    /// After an upright start: another height observation where head and feet are
    /// found with the body upright, and the model rescaled to the median so far
    /// (keeping the pose).
    fn refine_height(&mut self, center: [f32; 3], lab: &[Option<usize>; 5]) {
        let Some(ob) = self.upright_observation(center, lab) else {
            return;
        };
        if self.up_len >= MAX_CALIBRATION_FRAMES {
            return;
        }
        self.up_obs[self.up_len] = ob;
        self.up_len += 1;
        let cc = self.config.calibration.clone();
        let m = calibration::measure_upright(&cc, &self.up_obs[..self.up_len]);
        let Some(old) = self.measures else { return };
        if (m.height_m - old.height_m).abs() > 0.005 * old.height_m {
            self.rescale(m);
        }
    }

    /// Checks the fitted pose against what a person facing the camera can be:
    /// the torso within `state.max_torso_tilt_deg` of upright, the head above the
    /// neck, the left shoulder on the image's person-left (+x), and the fit's RMS
    /// residual under `state.max_fit_rms_m`.
    fn check_plausible(&self, out: &Pose) -> Option<Implausible> {
        let j = out.joints?;
        let sc = &self.config.state;
        let up = sub(j[joint::NECK], j[joint::PELVIS]);
        let len = norm(up);
        // Camera y points down.
        let cos = -up[1] / len.max(1e-6);
        if !(cos >= sc.max_torso_tilt_deg.to_radians().cos()) {
            return Some(Implausible::TorsoTilt);
        }
        if !(j[joint::HEAD][1] < j[joint::NECK][1]) {
            return Some(Implausible::HeadBelowNeck);
        }
        if !(j[joint::LEFT_SHOULDER][0] > j[joint::RIGHT_SHOULDER][0]) {
            return Some(Implausible::FacingAway);
        }
        if !(out.fit_rms_m <= sc.max_fit_rms_m) {
            return Some(Implausible::Residual);
        }
        None
    }

    /// Connected parts of the last frame's foreground (see [`crate::person`]).
    pub fn person_parts(&self) -> usize {
        self.select.last_parts
    }

    /// Foreground pixels the last frame's person selection dropped.
    pub fn person_dropped(&self) -> usize {
        self.select.last_dropped
    }

    /// How often the person was measured again, seen upright taller than measured
    /// (`calibration.regrow_ratio`): when back after being lost, or by the height
    /// probe while tracking (`calibration.regrow_probe_s`).
    pub fn regrown(&self) -> u64 {
        self.regrown
    }

    /// Frames whose fit failed the plausibility check (and were reported lost),
    /// and the last reason.
    pub fn implausible_frames(&self) -> (u64, Implausible) {
        (self.implausible_frames, self.last_implausible)
    }

    /// Scales the body model to the person: every segment by `s` (from the height),
    /// then the arms so that the model's hand-tip span equals the measured one.
    fn calibrate_model(&mut self, s: f64, m: &BodyMeasures) {
        // The zero pose in `q` (the fit restarts after calibration anyway).
        self.q.fill(0.0);
        let model = self.ik.model_mut();
        model.scale_all(s);
        model.forward(&self.q, &mut self.kin_scratch);
        let j = model.joints(&self.kin_scratch);
        let d = |a: [f32; 3], b: [f32; 3]| {
            (((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)) as f64).sqrt()
        };
        let shoulder = d(j[joint::LEFT_SHOULDER], j[joint::NECK]);
        let arm = d(j[joint::LEFT_SHOULDER], j[joint::LEFT_ELBOW])
            + d(j[joint::LEFT_ELBOW], j[joint::LEFT_HAND]);
        let tip = self.config.fit.hand_tip_to_palm as f64 * m.height_m as f64;
        let a = ((0.5 * m.span_m as f64 - shoulder - tip) / arm.max(0.1)).clamp(0.8, 1.25);
        for jj in [
            joint::LEFT_ELBOW,
            joint::LEFT_HAND,
            joint::RIGHT_ELBOW,
            joint::RIGHT_HAND,
        ] {
            let node = model.joint_node(jj);
            model.set_scale(node, s * a);
        }
    }

    /// How upright the person stands, for the pelvis's depth behind the centre
    /// point: 1 while the foreground's vertical extent is at least 0.9 of the
    /// person's standing extent, 0 at 0.8 and below (seated, crouched or bent over:
    /// the centre point lies on the lap or the back, not on the belly in front of
    /// the pelvis), linear between.
    fn standing_tall(&self, height_m: f32) -> f64 {
        let full = height_m * self.config.calibration.tpose_extent_fraction;
        let r = self.fg_vertical_extent() / full.max(1e-6);
        ((r - 0.8) / 0.1).clamp(0.0, 1.0) as f64
    }

    /// Fits the skeleton to this frame's landmarks (warm start and prior: the previous
    /// fit; on the first frame, the T-pose at the centre).
    fn fit_skeleton(&mut self, out: &mut Pose) {
        let Some(m) = self.measures else { return };
        let mut targets = crate::fit::targets(&self.config.fit, &m, &out.landmarks, &self.shins);
        let mut weights = [1.0f64; 16];
        // The visible surface's depth at the pixel of a joint `behind` it: within
        // 0.02 H of that pixel, from three times `behind` in front of the joint to
        // `behind` behind it (nearer, an arm held in front is left out).
        let surface = |p: [f64; 3], behind: f32| {
            crate::fit::surface_depth(
                &self.fg.depth_m,
                self.fg.width,
                self.fg.height,
                &self.proj,
                p,
                0.02 * m.height_m,
                3.0 * behind,
                behind,
            )
        };
        // The head's centre behind the face seen at its pixel (the top's own depth
        // is the face's on a structured-light sensor, or farther back on others).
        let hd = self.config.fit.head_depth * m.height_m;
        if let (Some(t), true) = (
            targets[joint::HEAD],
            hd > 0.0 && self.config.fit.surface_correction,
        ) {
            if let Some(z) = surface(t, hd) {
                targets[joint::HEAD] = Some([t[0], t[1], z as f64 + hd as f64]);
            }
        }
        let fw = self.config.fit.facing_weight as f64;
        let pw = self.config.fit.pelvis_depth_weight as f64;
        let normals = match (
            out.landmarks[Landmark::Center as usize],
            fw > 0.0 || pw > 0.0,
        ) {
            (Some(c), true) => crate::landmarks::torso_normals(
                &self.fg,
                &self.map,
                c,
                self.config.fit.facing_torso_dist * m.height_m,
                50,
            ),
            _ => [None; 2],
        };
        let mut facings = [None; crate::ik::MAX_FACINGS];
        if fw > 0.0 {
            let f = |a, b, n: Option<[f32; 3]>| {
                n.map(|n| crate::ik::Facing {
                    a,
                    b,
                    normal: n.map(f64::from),
                    weight: fw,
                    offset: 0.0,
                })
            };
            facings[0] = f(joint::LEFT_SHOULDER, joint::RIGHT_SHOULDER, normals[0]);
            facings[1] = f(joint::LEFT_HIP, joint::RIGHT_HIP, normals[1]);
        }
        // The pelvis at its depth behind the visible surface at the centre point,
        // along that point's viewing ray, where the surface below the centre faces
        // the camera (standing: the belly; not the lap of a seated person, nor the
        // back of one bent over).
        if let (Some(c), Some(nb), true) = (
            out.landmarks[Landmark::Center as usize],
            normals[1],
            pw > 0.0,
        ) {
            let r = crate::fit::ray(c);
            let cos = (0..3).map(|i| r[i] * nb[i] as f64).sum::<f64>().abs();
            let (c35, c55) = (35f64.to_radians().cos(), 55f64.to_radians().cos());
            let mut pw = pw * ((cos - c55) / (c35 - c55)).clamp(0.0, 1.0);
            // (The extent's scan of the person's box only where it can matter.)
            if pw > 0.0 {
                pw *= self.standing_tall(m.height_m);
            }
            let depth = (self.config.fit.pelvis_depth * m.height_m) as f64;
            facings[2] = (pw > 0.0).then(|| crate::ik::Facing {
                a: joint::PELVIS,
                b: joint::PELVIS,
                normal: r,
                weight: pw,
                offset: (0..3).map(|i| r[i] * c[i] as f64).sum::<f64>() + depth,
            });
        }
        // Each shoulder at its depth behind the surface seen at its pixel in the
        // last fit.
        // The last frame's fitted joints (the weak targets below use them too).
        let prev = self
            .fit_ready
            .then(|| self.ik.model().joints(self.ik.kinematics()));
        let sdw = self.config.fit.shoulder_depth_weight as f64;
        if let (true, Some(j)) = (sdw > 0.0 && self.config.fit.surface_correction, prev) {
            let sd = self.config.fit.shoulder_depth * m.height_m;
            for (k, s) in [joint::LEFT_SHOULDER, joint::RIGHT_SHOULDER]
                .into_iter()
                .enumerate()
            {
                let p = j[s].map(f64::from);
                facings[3 + k] = surface(p, sd).filter(|_| p[2] > 0.0).map(|z| {
                    let r = crate::fit::ray(j[s]);
                    let at = (z as f64 / p[2]) * (0..3).map(|i| r[i] * p[i]).sum::<f64>();
                    crate::ik::Facing {
                        a: s,
                        b: s,
                        normal: r,
                        weight: sdw,
                        offset: at + sd as f64,
                    }
                });
            }
        }
        self.ik.set_facings(facings);
        if !self.fit_ready {
            self.q.fill(0.0);
            let c = out.landmarks[Landmark::Center as usize].unwrap_or([0.0, 0.0, 2.5]);
            // The pelvis lies a little below and behind the centre point.
            self.q[0] = c[0] as f64;
            self.q[1] = c[1] as f64 + 0.05 * m.height_m as f64;
            self.q[2] = c[2] as f64 + 0.08;
            if std::mem::take(&mut self.arms_down_start) {
                for (d, v) in self.shoulder_z_dofs.into_iter().flatten() {
                    self.q[d] = v;
                }
            }
            self.q_prev.copy_from_slice(&self.q);
            for _ in 0..4 {
                self.ik.solve(&targets, &weights, &self.q_prev, &mut self.q);
                self.q_prev.copy_from_slice(&self.q);
            }
            self.fit_ready = true;
        }
        self.q_prev.copy_from_slice(&self.q);
        // A limb with neither its tip nor its middle joint observed drifts with
        // the prior alone; its prior relaxes toward the rest pose (arms down, legs
        // straight) instead.
        let relax = self.config.fit.unobserved_relax_per_s as f64 / self.camera.fps;
        if relax > 0.0 {
            let ends = [
                (joint::LEFT_HAND, joint::LEFT_ELBOW),
                (joint::RIGHT_HAND, joint::RIGHT_ELBOW),
                (joint::LEFT_FOOT, joint::LEFT_KNEE),
                (joint::RIGHT_FOOT, joint::RIGHT_KNEE),
            ];
            let a = relax.min(1.0);
            for (k, (tip, mid)) in ends.into_iter().enumerate() {
                if targets[tip].is_some() || targets[mid].is_some() {
                    continue;
                }
                for &d in &self.limb_dofs[k][..self.limb_dof_len[k]] {
                    let rest = match self.shoulder_z_dofs.get(k) {
                        Some(Some((sd, v))) if *sd == d => *v,
                        _ => 0.0,
                    };
                    self.q_prev[d] += a * (rest - self.q_prev[d]);
                }
            }
        }
        // Weak targets from the last fit for limbs seen at neither end nor middle
        // (they count in the RMS by their weight and are never rejected).
        let hang = self.config.fit.unobserved_hang_weight as f64;
        let plant = self.config.fit.unobserved_foot_weight as f64;
        let mut hanging = [false; 16];
        // (The first fit just run, where there was no last frame's.)
        let last = (hang > 0.0 || plant > 0.0)
            .then(|| prev.unwrap_or_else(|| self.ik.model().joints(self.ik.kinematics())));
        // An arm seen neither at its hand nor at its elbow most likely hangs: weak
        // targets straight down from its shoulder in the last fit.
        if let (true, Some(j)) = (hang > 0.0, last) {
            for (k, (s, e, h)) in [
                (
                    0,
                    (joint::LEFT_SHOULDER, joint::LEFT_ELBOW, joint::LEFT_HAND),
                ),
                (
                    1,
                    (joint::RIGHT_SHOULDER, joint::RIGHT_ELBOW, joint::RIGHT_HAND),
                ),
            ] {
                if targets[e].is_some() || targets[h].is_some() {
                    continue;
                }
                // An arm whose map the flow carries was lost in front of the body
                // a moment ago: it hangs only where the silhouette shows it beside
                // the body at both rows, its axis not inward of the shoulder.
                let carried = self.maps.maps[k].valid;
                let upper = norm(sub(j[e], j[s])) as f64;
                let fore = norm(sub(j[h], j[e])) as f64;
                let top = j[s].map(f64::from);
                let down = [
                    [top[0], top[1] + upper, top[2]],
                    [top[0], top[1] + upper + fore, top[2]],
                ];
                let fc = &self.config.fit;
                let sw = fc.hang_silhouette_weight as f64;
                // The person's left arm (k = 0) on the camera's +x side.
                let outward = if k == 0 { 1.0 } else { -1.0 };
                let inward = if carried { 0.0 } else { 0.025 * m.height_m };
                let side = down.map(|d| {
                    if sw > 0.0 {
                        crate::fit::beside_body(
                            &self.fg.depth_m,
                            self.fg.width,
                            self.fg.height,
                            &self.proj,
                            d,
                            outward,
                            fc.arm_radius * m.height_m,
                            fc.elbow_depth * m.height_m,
                            0.2 * m.height_m,
                            inward,
                        )
                    } else {
                        None
                    }
                });
                if carried && !(side[0].is_some() && side[1].is_some()) {
                    continue;
                }
                for (b, (d, sd)) in [e, h].into_iter().zip(down.into_iter().zip(side)) {
                    (targets[b], weights[b]) = match sd {
                        Some(p) => (Some(p), sw),
                        None => (Some(d), hang),
                    };
                }
                hanging[e] = true;
                hanging[h] = true;
            }
        }
        // A leg seen neither at its foot nor at its knee most likely stands where
        // it stood: weak targets at its foot and knee in the last fit.
        if let (true, Some(j)) = (plant > 0.0, last) {
            for (f, kn) in [
                (joint::LEFT_FOOT, joint::LEFT_KNEE),
                (joint::RIGHT_FOOT, joint::RIGHT_KNEE),
            ] {
                if targets[f].is_some() || targets[kn].is_some() {
                    continue;
                }
                for b in [f, kn] {
                    targets[b] = Some(j[b].map(f64::from));
                    weights[b] = plant;
                    hanging[b] = true;
                }
            }
        }
        let mut rep = self.ik.solve(&targets, &weights, &self.q_prev, &mut self.q);
        // A target the body cannot reach with its limbs (a hand label on the wrong
        // region, say) is dropped and the fit run again, the worst first.
        let reject = self.config.fit.reject_residual_m as f64;
        for _ in 0..2 {
            if !(reject > 0.0) {
                break;
            }
            let j = self.ik.model().joints(self.ik.kinematics());
            let mut worst = (reject, None);
            for (k, t) in targets.iter().enumerate() {
                if let (Some(t), false) = (t, hanging[k]) {
                    let r = ((j[k][0] as f64 - t[0]).powi(2)
                        + (j[k][1] as f64 - t[1]).powi(2)
                        + (j[k][2] as f64 - t[2]).powi(2))
                    .sqrt();
                    if r > worst.0 {
                        worst = (r, Some(k));
                    }
                }
            }
            let Some(k) = worst.1 else { break };
            targets[k] = None;
            out.rejected_targets += 1;
            rep = self.ik.solve(&targets, &weights, &self.q_prev, &mut self.q);
        }
        let joints = self.ik.model().joints(self.ik.kinematics());
        out.joints = Some(joints);
        // Where each label's limb joins the body, and how far its tip reaches, for
        // the next frame's labelling (with room for the body's own motion).
        let slack = self.config.landmarks.reach_slack_m;
        if slack > 0.0 {
            let d = |a: usize, b: usize| norm(sub(joints[a], joints[b]));
            let tip = (self.config.fit.hand_tip_to_palm + 0.02) * m.height_m;
            let chains = [
                (joint::NECK, d(joint::NECK, joint::HEAD) + 0.12 * m.height_m),
                (
                    joint::LEFT_SHOULDER,
                    d(joint::LEFT_SHOULDER, joint::LEFT_ELBOW)
                        + d(joint::LEFT_ELBOW, joint::LEFT_HAND)
                        + tip,
                ),
                (
                    joint::RIGHT_SHOULDER,
                    d(joint::RIGHT_SHOULDER, joint::RIGHT_ELBOW)
                        + d(joint::RIGHT_ELBOW, joint::RIGHT_HAND)
                        + tip,
                ),
                (
                    joint::LEFT_HIP,
                    d(joint::LEFT_HIP, joint::LEFT_KNEE)
                        + d(joint::LEFT_KNEE, joint::LEFT_FOOT)
                        + 0.15 * m.height_m,
                ),
                (
                    joint::RIGHT_HIP,
                    d(joint::RIGHT_HIP, joint::RIGHT_KNEE)
                        + d(joint::RIGHT_KNEE, joint::RIGHT_FOOT)
                        + 0.15 * m.height_m,
                ),
            ];
            for (l, (a, r)) in chains.into_iter().enumerate() {
                self.tracks.reach[l] = Some((joints[a], r + slack));
            }
        }
        out.dofs = self.q.len();
        for (o, &v) in out.joint_angles.iter_mut().zip(&self.q) {
            *o = v as f32;
        }
        out.fit_rms_m = rep.rms_m as f32;
    }

    /// Chest, elbows and knees at the person's geodesic distances from the centre,
    /// hands and feet.
    fn secondary(&mut self, ext: &Extremities, lab: [Option<usize>; 5], out: &mut Pose) {
        let Some(m) = self.measures else { return };
        let lc = &self.config.landmarks;
        let f = (self.proj.fx, self.proj.fy);
        let find = |e: usize, back: f32, radius: f32| {
            let x = &ext.items[e];
            let node = walk_to(&self.map, x.node, x.dist - back);
            section_centroid(&self.fg, &self.map, node, lc.section_band_m, radius, f)
        };
        let r = lc.limb_section_radius_m;
        let pairs = [
            (1, Landmark::LeftElbow, m.hand_to_elbow_m),
            (2, Landmark::RightElbow, m.hand_to_elbow_m),
            (3, Landmark::LeftKnee, m.foot_to_knee_m),
            (4, Landmark::RightKnee, m.foot_to_knee_m),
        ];
        for (l, lm, back) in pairs {
            if let Some(e) = lab[l] {
                out.landmarks[lm as usize] = Some(find(e, back, r));
            }
        }
        let up = self.config.fit.ankle_section_up * m.height_m;
        for (s, l) in [3, 4].into_iter().enumerate() {
            self.shins[s] = match (lab[l], up > 0.0) {
                (Some(e), true) => Some(find(e, up, r)),
                _ => None,
            };
        }
        if let Some(e) = lab[0] {
            let x = &ext.items[e];
            let node = match (out.landmarks[Landmark::Center as usize], lc.chest_straight) {
                (Some(c), true) => crate::landmarks::walk_within(
                    &self.map,
                    &self.fg,
                    x.node,
                    c,
                    m.center_to_chest_m,
                ),
                _ => walk_to(&self.map, x.node, m.center_to_chest_m),
            };
            out.landmarks[Landmark::Chest as usize] = Some(section_centroid(
                &self.fg,
                &self.map,
                node,
                lc.section_band_m,
                lc.torso_section_radius_m,
                f,
            ));
        }
    }
}

fn validate_config(c: &TrackerConfig) -> Result<()> {
    let check = |field, v: f32, zero_ok: bool| {
        if v.is_finite() && (v > 0.0 || zero_ok && v == 0.0) {
            Ok(())
        } else {
            Err(Error::Config {
                field,
                expected: if zero_ok {
                    "a finite value >= 0"
                } else {
                    "a finite value > 0"
                },
                got: v as f64,
            })
        }
    };
    let pos = |field, v| check(field, v, false);
    let non_neg = |field, v| check(field, v, true);
    pos("graph.delta_m", c.graph.delta_m)?;
    pos("preprocess.max_depth_m", c.preprocess.max_depth_m)?;
    pos("calibration.tau_step_m", c.calibration.tau_step_m)?;
    pos("calibration.tau_max_m", c.calibration.tau_max_m)?;
    non_neg("graph.island_max_gap_m", c.graph.island_max_gap_m)?;
    non_neg("graph.island_min_area_m2", c.graph.island_min_area_m2)?;
    non_neg(
        "graph.island_limb_min_area_m2",
        c.graph.island_limb_min_area_m2,
    )?;
    non_neg(
        "graph.island_limb_axis_weight",
        c.graph.island_limb_axis_weight,
    )?;
    non_neg(
        "graph.island_limb_front_margin_m",
        c.graph.island_limb_front_margin_m,
    )?;
    non_neg("graph.island_slack_m", c.graph.island_slack_m)?;
    non_neg("fit.unobserved_hang_weight", c.fit.unobserved_hang_weight)?;
    non_neg("fit.hang_silhouette_weight", c.fit.hang_silhouette_weight)?;
    non_neg("fit.arm_radius", c.fit.arm_radius)?;
    non_neg("fit.head_depth", c.fit.head_depth)?;
    non_neg("fit.shoulder_depth", c.fit.shoulder_depth)?;
    non_neg("fit.shoulder_depth_weight", c.fit.shoulder_depth_weight)?;
    non_neg("fit.unobserved_foot_weight", c.fit.unobserved_foot_weight)?;
    non_neg("fit.pelvis_depth", c.fit.pelvis_depth)?;
    non_neg("fit.pelvis_depth_weight", c.fit.pelvis_depth_weight)?;
    non_neg(
        "landmarks.hand_front_of_other_shoulder_m",
        c.landmarks.hand_front_of_other_shoulder_m,
    )?;
    non_neg("landmarks.hand_lock_m", c.landmarks.hand_lock_m)?;
    non_neg("calibration.regrow_ratio", c.calibration.regrow_ratio)?;
    non_neg("calibration.regrow_probe_s", c.calibration.regrow_probe_s)?;
    if !(c.landmarks.hand_lock_ratio.is_finite() && c.landmarks.hand_lock_ratio >= 1.0) {
        return Err(Error::Config {
            field: "landmarks.hand_lock_ratio",
            expected: "a finite value >= 1",
            got: c.landmarks.hand_lock_ratio as f64,
        });
    }
    if !(1..=crate::islands::MAX_ANCHORS).contains(&c.graph.island_attachments) {
        return Err(Error::Config {
            field: "graph.island_attachments",
            expected: "1, 2 or 3",
            got: c.graph.island_attachments as f64,
        });
    }
    if !(c.preprocess.min_depth_m >= 0.0 && c.preprocess.min_depth_m < c.preprocess.max_depth_m) {
        return Err(Error::Config {
            field: "preprocess.min_depth_m",
            expected: "at least 0 and below max_depth_m",
            got: c.preprocess.min_depth_m as f64,
        });
    }
    Ok(())
}

#[inline]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
fn mid(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        0.5 * (a[0] + b[0]),
        0.5 * (a[1] + b[1]),
        0.5 * (a[2] + b[2]),
    ]
}
#[inline]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
fn norm(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}

#[cfg(all(test, feature = "synth"))]
mod tests {
    use super::*;
    use crate::synth::{BodyShape, CameraProfile, Motion, Scene};

    impl Tracker {
        /// [`Tracker::nearest_to_centroid`] as a plain raster scan keeping the first
        /// of equal distances.
        fn nearest_reference(&self, exclude: [bool; 4]) -> Option<u32> {
            let fg = &self.fg;
            let [cu, cv] = self.proj.pixel_from_camera(fg.centroid)?;
            let roi = fg.roi;
            let mut best = None;
            let mut best_d = f32::INFINITY;
            for y in roi.y0..roi.y1 {
                for x in roi.x0..roi.x1 {
                    let i = y * fg.width + x;
                    if !fg.is_fg(i) || self.graph.mask(i) != 0xFF {
                        continue;
                    }
                    if exclude != [false; 4] && self.maps.covers(exclude, i) {
                        continue;
                    }
                    let (du, dv) = (x as f32 - cu, y as f32 - cv);
                    let d = du * du + dv * dv;
                    if d < best_d {
                        best_d = d;
                        best = Some(i as u32);
                    }
                }
            }
            best
        }
    }

    /// A limb's map made from the detection's own region is the map the search of
    /// the graph makes, region for region, frame after frame (hands crossing and
    /// passing in front of the body included); and the region is not offered once
    /// the graph or the distances changed, nor for a detection from an earlier call.
    #[test]
    fn maps_from_the_detections_regions_are_the_searched_ones() {
        let mut compared = 0;
        let mut refused = 0;
        for (profile, motion) in [
            (CameraProfile::Kinect, Motion::ArmsCross),
            (CameraProfile::TimeOfFlight, Motion::HandFront),
        ] {
            let scene = Scene::new(profile, BodyShape::AVERAGE, motion);
            let k = profile.intrinsics();
            let bg = scene.render_background();
            let mut t = Tracker::new(TrackerConfig::default(), k, Some(&bg.depth)).unwrap();
            let mut pose = Pose::default();
            let dt = 1e9 / k.fps;
            for i in 0..scene.default_frames() {
                let f = scene.render(i);
                t.track(
                    &f.depth,
                    Some(f.intensity_view()),
                    (i as f64 * dt) as i64,
                    &mut pose,
                )
                .unwrap();
                let Some(m) = t.measures else { continue };
                t.extremities_at(m.tau_m);
                let older = t.ext;
                for e in t.ext.as_slice() {
                    let Some(r) = t.comps.region(e, &t.graph, &t.map) else {
                        continue;
                    };
                    let (mut a, mut b) = (t.maps.clone(), t.maps.clone());
                    a.build(0, &t.graph, &t.map, e.node, e.base);
                    b.build_from(0, &t.graph, &t.map, e.node, e.base, r);
                    assert_eq!(a.maps[0].bbox, b.maps[0].bbox, "frame {i}");
                    assert!(a.maps[0].values == b.maps[0].values, "frame {i}");
                    compared += 1;
                }
                // Another call, then a changed graph: the old regions are gone.
                t.extremities_at(1.1 * m.tau_m);
                assert!(older
                    .as_slice()
                    .iter()
                    .all(|e| t.comps.region(e, &t.graph, &t.map).is_none()));
                if let Some(e) = t.ext.as_slice().first().copied() {
                    if t.comps.region(&e, &t.graph, &t.map).is_some() {
                        let u = e.node as usize;
                        let kk = (0..8).find(|&kk| t.graph.weights[u][kk] != crate::graph::NO_EDGE);
                        if let Some(kk) = kk {
                            t.graph.cut(u, kk);
                            assert!(t.comps.region(&e, &t.graph, &t.map).is_none());
                            refused += 1;
                        }
                    }
                }
                // (The next frame builds the graph anew.)
            }
        }
        assert!(
            compared > 500 && refused > 100,
            "{compared} compared, {refused} refused"
        );
    }

    /// The outward search finds the raster scan's pixel, frame after frame, with and
    /// without limbs' maps excluded, in both camera profiles.
    #[test]
    fn centre_search_matches_the_raster_scan() {
        for (profile, motion) in [
            (CameraProfile::Kinect, Motion::HandFront),
            (CameraProfile::TimeOfFlight, Motion::Wave),
        ] {
            let scene = Scene::new(profile, BodyShape::AVERAGE, motion);
            let k = profile.intrinsics();
            let bg = scene.render_background();
            let mut t = Tracker::new(TrackerConfig::default(), k, Some(&bg.depth)).unwrap();
            let mut pose = Pose::default();
            let mut checked = 0;
            for i in (0..120).step_by(3) {
                let f = scene.render(i);
                t.track(&f.depth, None, i as i64 * 33_333_333, &mut pose)
                    .unwrap();
                for ex in [
                    [false; 4],
                    [true, false, false, false],
                    [false, true, true, false],
                ] {
                    assert_eq!(
                        t.nearest_to_centroid(ex),
                        t.nearest_reference(ex),
                        "frame {i}"
                    );
                    checked += 1;
                }
            }
            assert!(checked > 100);
            assert!(t.nearest_to_centroid([false; 4]).is_some());
        }
    }
}

#[cfg(all(test, feature = "io"))]
mod config_tests {
    use super::*;

    /// A sensor's settings with a JSON document's fields over them: objects are
    /// merged field by field; a malformed document or a wrong type is an error
    /// naming its source.
    #[test]
    fn sensor_settings_take_json_overrides_field_by_field() {
        let tof = TrackerConfig::for_sensor(Sensor::TimeOfFlight);
        assert!(tof.preprocess.flying_pixel_jump_m > 0.0);
        assert_eq!(
            TrackerConfig::for_sensor(Sensor::StructuredLight),
            TrackerConfig::default()
        );
        let src = std::path::Path::new("settings.json");
        let c = tof
            .with_json_overrides(
                r#"{"fit": {"facing_weight": 0.5}, "preprocess": {"min_depth_m": 0.6}}"#,
                src,
            )
            .unwrap();
        assert_eq!(c.fit.facing_weight, 0.5);
        assert_eq!(c.preprocess.min_depth_m, 0.6);
        // The fields not named keep the sensor's values, bit for bit.
        assert_eq!(
            c.preprocess.flying_pixel_jump_m,
            tof.preprocess.flying_pixel_jump_m
        );
        assert_eq!(c.fit.reject_residual_m, tof.fit.reject_residual_m);
        assert_eq!(tof.with_json_overrides("{}", src).unwrap(), tof);
        for bad in [
            "{\"fit\": ",
            r#"{"fit": {"facing_weight": "high"}}"#,
            "[1, 2]",
        ] {
            match tof.with_json_overrides(bad, src) {
                Err(Error::Json { path, .. }) => assert_eq!(path, src),
                other => panic!("{bad}: {other:?}"),
            }
        }
        for s in Sensor::ALL {
            assert_eq!(Sensor::from_name(s.name()), Some(s));
        }
        assert_eq!(Sensor::from_name("sonar"), None);
    }
}
