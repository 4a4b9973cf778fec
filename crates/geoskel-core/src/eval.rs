//! Accuracy against ground truth: landmark hit rates and errors.

use crate::pose::{joint, Landmark, Pose, TrackState, LANDMARK_NAMES, PRIMARY};

/// A primary landmark counts as found when it lies within this distance of its own
/// true extremity point, metres.
pub const HIT_RADIUS_M: f32 = 0.06;

/// The joint each landmark is compared with when no extremity points are known.
pub const LANDMARK_JOINT: [usize; 11] = [
    joint::SPINE,
    joint::HEAD,
    joint::LEFT_HAND,
    joint::RIGHT_HAND,
    joint::LEFT_FOOT,
    joint::RIGHT_FOOT,
    joint::SPINE,
    joint::LEFT_ELBOW,
    joint::RIGHT_ELBOW,
    joint::LEFT_KNEE,
    joint::RIGHT_KNEE,
];

/// Running statistics of one landmark.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LandmarkStats {
    /// Frames evaluated (after calibration).
    pub frames: usize,
    /// Frames in which the landmark was reported.
    pub detected: usize,
    /// Frames in which it was within [`HIT_RADIUS_M`] of its true extremity
    /// (primary landmarks with extremity ground truth only).
    pub hits: usize,
    /// Sum of errors of reported landmarks, metres.
    pub err_sum: f64,
    /// Reference used: true extremity (true) or the corresponding joint (false).
    pub vs_extremity: bool,
}

impl LandmarkStats {
    /// Fraction of frames with a hit.
    pub fn hit_rate(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.hits as f64 / self.frames as f64
        }
    }
    /// Mean error of the reported landmarks, metres.
    pub fn mean_err(&self) -> f64 {
        if self.detected == 0 {
            f64::NAN
        } else {
            self.err_sum / self.detected as f64
        }
    }
}

/// Accumulates accuracy over a sequence.
#[derive(Debug, Clone, Default)]
pub struct Evaluator {
    /// Frames seen.
    pub frames: usize,
    /// Frames in the tracking state.
    pub tracked: usize,
    /// Frames since the first tracking frame.
    pub after_calibration: usize,
    /// Per landmark, in [`LANDMARK_NAMES`] order.
    pub landmarks: [LandmarkStats; 11],
    /// Sum of fitted-joint errors per joint (frames with a fit and ground truth), metres.
    pub joint_err_sum: [f64; 16],
    /// Sum of fitted minus true joint positions per joint (the mean offset), metres.
    pub joint_offset_sum: [[f64; 3]; 16],
    /// Frames with a fit and ground-truth joints.
    pub joint_frames: usize,
    /// Self-occlusion frames (a hand in front of the body), after calibration.
    pub occlusion: OcclusionStats,
    started: bool,
}

/// Figures over the frames of self-occlusion (see [`Evaluator::add_occlusion`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OcclusionStats {
    /// Frames with a hand in front of the body (after calibration).
    pub frames: usize,
    /// Of those, frames with both hands within [`HIT_RADIUS_M`] of their tips.
    pub both_hands: usize,
    /// Per hand (left, right): frames it was in front of the body, and found there.
    pub hand_frames: [usize; 2],
    /// Per hand: frames found within [`HIT_RADIUS_M`] while in front of the body.
    pub hand_hits: [usize; 2],
    /// Sum over those frames of the mean error of the 16 fitted joints, metres.
    pub joint_err_sum: f64,
    /// Occlusion frames with a fit.
    pub joint_frames: usize,
}

impl OcclusionStats {
    /// Fraction of occlusion frames with both hands found.
    pub fn both_hands_rate(&self) -> f64 {
        self.both_hands as f64 / self.frames.max(1) as f64
    }
    /// Mean joint error over the occlusion frames, metres.
    pub fn mean_joint_error(&self) -> f64 {
        self.joint_err_sum / self.joint_frames as f64
    }
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl Evaluator {
    /// Adds a frame with its ground truth (either part may be missing).
    ///
    /// Primary landmarks are scored against `extremities` where given (an extremity
    /// of `None`, out of the camera's view, is not scored), else against the joints.
    pub fn add(
        &mut self,
        pose: &Pose,
        joints: Option<&[[f32; 3]; 16]>,
        extremities: Option<&[Option<[f32; 3]>; 5]>,
    ) {
        self.frames += 1;
        if pose.state == TrackState::Tracking {
            self.tracked += 1;
            self.started = true;
        }
        if !self.started {
            return;
        }
        self.after_calibration += 1;
        if let (Some(f), Some(j)) = (pose.joints.as_ref(), joints) {
            self.joint_frames += 1;
            for k in 0..16 {
                self.joint_err_sum[k] += dist(f[k], j[k]) as f64;
                for c in 0..3 {
                    self.joint_offset_sum[k][c] += (f[k][c] - j[k][c]) as f64;
                }
            }
        }
        for l in 0..11 {
            let s = &mut self.landmarks[l];
            let primary = (1..=5).contains(&l);
            let reference = match (primary, extremities, joints) {
                (true, Some(e), _) => {
                    s.vs_extremity = true;
                    e[l - 1]
                }
                (_, _, Some(j)) => Some(j[LANDMARK_JOINT[l]]),
                _ => None,
            };
            let Some(r) = reference else { continue };
            s.frames += 1;
            if let Some(p) = pose.landmarks[l] {
                let e = dist(p, r);
                s.detected += 1;
                s.err_sum += e as f64;
                if primary && s.vs_extremity && e <= HIT_RADIUS_M {
                    s.hits += 1;
                }
            }
        }
    }

    /// Adds the self-occlusion figures of a frame already given to
    /// [`Evaluator::add`]: `over_body` says which hands (left, right) lie in front of
    /// the body; such a frame counts when tracking has started.
    pub fn add_occlusion(
        &mut self,
        pose: &Pose,
        joints: &[[f32; 3]; 16],
        extremities: &[Option<[f32; 3]>; 5],
        over_body: [bool; 2],
    ) {
        if !self.started || !(over_body[0] || over_body[1]) {
            return;
        }
        let o = &mut self.occlusion;
        o.frames += 1;
        let hit = |k: usize| match (pose.landmarks[PRIMARY[k] as usize], extremities[k]) {
            (Some(p), Some(t)) => dist(p, t) <= HIT_RADIUS_M,
            _ => false,
        };
        let (l, r) = (hit(1), hit(2));
        if l && r {
            o.both_hands += 1;
        }
        for (h, (&over, ok)) in over_body.iter().zip([l, r]).enumerate() {
            if over {
                o.hand_frames[h] += 1;
                o.hand_hits[h] += ok as usize;
            }
        }
        if let Some(f) = pose.joints.as_ref() {
            o.joint_frames += 1;
            o.joint_err_sum += (0..16).map(|k| dist(f[k], joints[k]) as f64).sum::<f64>() / 16.0;
        }
    }

    /// Mean error of fitted joint `k`, metres (NaN without fits).
    pub fn joint_error(&self, k: usize) -> f64 {
        self.joint_err_sum[k] / self.joint_frames as f64
    }

    /// Mean offset (fitted minus true) of joint `k`, metres (NaN without fits).
    pub fn joint_offset(&self, k: usize) -> [f64; 3] {
        self.joint_offset_sum[k].map(|v| v / self.joint_frames as f64)
    }

    /// Mean error over the 16 fitted joints, metres (NaN without fits).
    pub fn mean_joint_error(&self) -> f64 {
        self.joint_err_sum.iter().sum::<f64>() / (16.0 * self.joint_frames as f64)
    }

    /// A table of the per-joint errors.
    pub fn joint_table(&self) -> String {
        let mut s = String::from("joint            mean error\n");
        for (k, name) in crate::pose::JOINT_NAMES.iter().enumerate() {
            s.push_str(&format!(
                "{name:<16} {:>7.1} mm\n",
                1000.0 * self.joint_error(k)
            ));
        }
        s.push_str(&format!(
            "{:<16} {:>7.1} mm over {} frames\n",
            "all 16",
            1000.0 * self.mean_joint_error(),
            self.joint_frames
        ));
        s
    }

    /// Fraction of frames tracked.
    pub fn tracked_fraction(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.tracked as f64 / self.frames as f64
        }
    }

    /// The primary landmarks' smallest hit rate.
    pub fn min_primary_hit_rate(&self) -> f64 {
        PRIMARY
            .iter()
            .map(|&l| self.landmarks[l as usize].hit_rate())
            .fold(1.0, f64::min)
    }

    /// A table of the per-landmark figures.
    pub fn table(&self) -> String {
        let mut s =
            String::from("landmark       reference   frames  detected  within 60 mm  mean error\n");
        for (l, name) in LANDMARK_NAMES.iter().enumerate() {
            let st = &self.landmarks[l];
            if st.frames == 0 {
                continue;
            }
            let reference = if st.vs_extremity {
                "extremity"
            } else {
                "joint"
            };
            let hit = if st.vs_extremity {
                format!("{:>11.1}%", 100.0 * st.hit_rate())
            } else {
                format!("{:>12}", "-")
            };
            s.push_str(&format!(
                "{name:<14} {reference:<10} {:>7} {:>8.1}% {hit} {:>8.1} mm\n",
                st.frames,
                100.0 * st.detected as f64 / st.frames as f64,
                1000.0 * st.mean_err()
            ));
        }
        s
    }
}

/// Landmark `l`'s statistics.
impl std::ops::Index<Landmark> for Evaluator {
    type Output = LandmarkStats;
    fn index(&self, l: Landmark) -> &LandmarkStats {
        &self.landmarks[l as usize]
    }
}
