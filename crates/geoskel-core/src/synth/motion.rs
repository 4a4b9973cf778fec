//! Scripted motions. Each starts with about one second of T-pose facing the camera.

use std::f32::consts::PI;

/// One arm or leg: direction of the upper segment, bend of the lower one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limb {
    /// Raise sideways from hanging down, radians (π/2 = horizontal, π = overhead).
    pub abd: f32,
    /// Raise forward, radians.
    pub flex: f32,
    /// Elbow or knee bend, radians.
    pub bend_angle: f32,
    /// Arms: the direction the forearm bends toward, in the torso frame with x
    /// mirrored per side (+x = outward), y up, z forward. Legs ignore it.
    pub bend: [f32; 3],
}

/// Pose parameters of the synthetic body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyPose {
    /// Pelvis offset in the person's frame: x left, y down (squatting), z forward.
    pub root: [f32; 3],
    /// Turn about the vertical, radians (0 = facing the camera).
    pub yaw: f32,
    /// Forward bend of the torso, radians.
    pub spine_flex: f32,
    /// Sideways bend of the torso, radians.
    pub spine_side: f32,
    /// Head nod, radians.
    pub neck_flex: f32,
    /// Left, right arm.
    pub arms: [Limb; 2],
    /// Left, right leg.
    pub legs: [Limb; 2],
}

const DEG: f32 = PI / 180.0;

impl BodyPose {
    /// Standing with the arms hanging a little away from the body, elbows
    /// slightly bent: how people stand before a camera.
    pub fn arms_down() -> Self {
        let mut p = BodyPose::t_pose();
        let arm = Limb {
            abd: 10.0 * DEG,
            flex: 5.0 * DEG,
            bend_angle: 10.0 * DEG,
            bend: [0.0, 1.0, 0.3],
        };
        p.arms = [arm, arm];
        p
    }

    /// Crouched with the arms hanging: hips flexed 60°, knees bent 110°, the trunk
    /// leaning 20° forward (about a fifth shorter than standing, head to feet): an
    /// upright start measured here is too short for the person standing up.
    pub fn crouched() -> Self {
        let mut p = BodyPose::arms_down();
        let leg = Limb {
            abd: 10.0 * DEG,
            flex: 60.0 * DEG,
            bend_angle: 110.0 * DEG,
            bend: [0.0; 3],
        };
        p.legs = [leg, leg];
        p.spine_flex = 20.0 * DEG;
        p
    }

    /// The T-pose: arms horizontal to the sides, legs slightly apart.
    pub fn t_pose() -> Self {
        let arm = Limb {
            abd: 90.0 * DEG,
            flex: 0.0,
            bend_angle: 0.0,
            bend: [0.0, 1.0, 0.3],
        };
        let leg = Limb {
            abd: 7.0 * DEG,
            ..Limb::default()
        };
        BodyPose {
            arms: [arm, arm],
            legs: [leg, leg],
            ..BodyPose::default()
        }
    }

    fn lerp(&self, o: &BodyPose, t: f32) -> BodyPose {
        let l = |a: f32, b: f32| a + (b - a) * t;
        let limb = |a: &Limb, b: &Limb| a.lerp_limb(b, t);
        BodyPose {
            root: [
                l(self.root[0], o.root[0]),
                l(self.root[1], o.root[1]),
                l(self.root[2], o.root[2]),
            ],
            yaw: l(self.yaw, o.yaw),
            spine_flex: l(self.spine_flex, o.spine_flex),
            spine_side: l(self.spine_side, o.spine_side),
            neck_flex: l(self.neck_flex, o.neck_flex),
            arms: [
                limb(&self.arms[0], &o.arms[0]),
                limb(&self.arms[1], &o.arms[1]),
            ],
            legs: [
                limb(&self.legs[0], &o.legs[0]),
                limb(&self.legs[1], &o.legs[1]),
            ],
        }
    }
}

/// The scripted motions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Motion {
    /// Right hand waving above the shoulder.
    Wave,
    /// Both arms raised overhead and lowered again.
    ArmsRaised,
    /// The right hand passing in front of the torso (self-occlusion).
    HandFront,
    /// Forearms crossing in front of the chest (self-occlusion).
    ArmsCross,
    /// Punches toward the camera from a guard (self-occlusion).
    Punch,
    /// Kicks of the right leg, forward and out.
    Kick,
    /// Squats with the arms held out.
    Squat,
    /// Steps sideways and back.
    StepSideways,
}

impl Motion {
    /// Every motion.
    pub const ALL: [Motion; 8] = [
        Motion::Wave,
        Motion::ArmsRaised,
        Motion::HandFront,
        Motion::ArmsCross,
        Motion::Punch,
        Motion::Kick,
        Motion::Squat,
        Motion::StepSideways,
    ];
    /// The motions without self-occlusion.
    pub const UNOCCLUDED: [Motion; 5] = [
        Motion::Wave,
        Motion::ArmsRaised,
        Motion::Kick,
        Motion::Squat,
        Motion::StepSideways,
    ];
    /// The motions with self-occlusion.
    pub const OCCLUDED: [Motion; 3] = [Motion::HandFront, Motion::ArmsCross, Motion::Punch];

    /// Its name (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Motion::Wave => "wave",
            Motion::ArmsRaised => "arms_raised",
            Motion::HandFront => "hand_front",
            Motion::ArmsCross => "arms_cross",
            Motion::Punch => "punch",
            Motion::Kick => "kick",
            Motion::Squat => "squat",
            Motion::StepSideways => "step_sideways",
        }
    }

    /// The motion named `name`.
    pub fn from_name(name: &str) -> Option<Motion> {
        Motion::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Seconds of T-pose at the start.
    pub const T_POSE_S: f32 = 1.0;
    /// Seconds of blending from the T-pose into the motion.
    pub const BLEND_S: f32 = 0.6;

    /// The pose at time `t` seconds.
    pub fn pose(self, t: f32) -> BodyPose {
        self.pose_from(t, &BodyPose::t_pose())
    }

    /// The pose at time `t` seconds, starting from `start` instead of the T-pose.
    pub fn pose_from(self, t: f32, start: &BodyPose) -> BodyPose {
        let tp = *start;
        if t <= Self::T_POSE_S {
            return tp;
        }
        let tm = t - Self::T_POSE_S;
        let m = self.motion_pose(tm);
        if tm < Self::BLEND_S {
            let s = tm / Self::BLEND_S;
            tp.lerp(&m, s * s * (3.0 - 2.0 * s))
        } else {
            m
        }
    }

    fn motion_pose(self, t: f32) -> BodyPose {
        let mut p = BodyPose::t_pose();
        // A cycle that starts at 0 and varies smoothly in 0..1.
        let cyc = |period: f32| 0.5 - 0.5 * (2.0 * PI * t / period).cos();
        let arm = |abd: f32, flex: f32, bend_angle: f32, bend: [f32; 3]| Limb {
            abd: abd * DEG,
            flex: flex * DEG,
            bend_angle: bend_angle * DEG,
            bend,
        };
        match self {
            Motion::Wave => {
                p.arms[1] = arm(145.0, 10.0, 25.0 + 35.0 * cyc(0.8), [1.0, 0.0, 0.2]);
                p.arms[0] = arm(45.0, 10.0, 10.0, [0.0, 0.0, 1.0]);
            }
            Motion::ArmsRaised => {
                let a = 90.0 + 40.0 * cyc(2.4);
                p.arms[0] = arm(a, 5.0, 10.0, [0.0, 1.0, 0.5]);
                p.arms[1] = arm(a, 5.0, 10.0, [0.0, 1.0, 0.5]);
            }
            Motion::HandFront => {
                // The right hand sweeps across the torso and back.
                let s = cyc(3.0);
                p.arms[1] = arm(
                    30.0 - 20.0 * s,
                    45.0 + 20.0 * s,
                    60.0 + 50.0 * s,
                    [-1.0, 0.3, 1.0],
                );
                p.arms[0] = arm(50.0, 10.0, 10.0, [0.0, 0.0, 1.0]);
            }
            Motion::ArmsCross => {
                // The forearms cross in front of the face, the right one in front:
                // its elbow bends 25° less, which keeps the two arms' centre lines
                // at least 10 cm apart (mirror-image arms would pass through each
                // other at the wrists).
                let s = cyc(3.0);
                let a = |straighter: f32| {
                    arm(
                        60.0 - 55.0 * s,
                        60.0 + 20.0 * s,
                        20.0 - straighter + 85.0 * s,
                        [-1.0, 0.6, 1.0],
                    )
                };
                p.arms = [a(0.0), a(25.0)];
            }
            Motion::Punch => {
                let guard = arm(15.0, 55.0, 115.0, [-0.3, 1.0, 0.6]);
                let reach = arm(12.0, 85.0, 5.0, [-0.3, 1.0, 0.6]);
                let sl = cyc(1.6);
                let sr = 0.5 - 0.5 * (2.0 * PI * t / 1.6 + PI * (t > 0.8) as i32 as f32).cos();
                p.arms[0] = guard.lerp_limb(&reach, sl);
                p.arms[1] = guard.lerp_limb(&reach, if t > 0.8 { sr } else { 0.0 });
            }
            Motion::Kick => {
                let s = cyc(2.0);
                p.legs[1] = Limb {
                    abd: (7.0 + 20.0 * s) * DEG,
                    flex: 45.0 * s * DEG,
                    bend_angle: (10.0 + 30.0 * (1.0 - s) * s * 4.0 / 4.0) * DEG,
                    bend: [0.0; 3],
                };
                p.arms[0] = arm(60.0, 0.0, 10.0, [0.0, 1.0, 0.3]);
                p.arms[1] = arm(60.0, 0.0, 10.0, [0.0, 1.0, 0.3]);
            }
            Motion::Squat => {
                let s = cyc(2.5);
                let leg = Limb {
                    abd: 12.0 * DEG,
                    flex: 40.0 * s * DEG,
                    bend_angle: 80.0 * s * DEG,
                    bend: [0.0; 3],
                };
                p.legs = [leg, leg];
                p.spine_flex = 15.0 * s * DEG;
                p.arms[0] = arm(80.0, 10.0 + 20.0 * s, 10.0, [0.0, 1.0, 0.3]);
                p.arms[1] = arm(80.0, 10.0 + 20.0 * s, 10.0, [0.0, 1.0, 0.3]);
            }
            Motion::StepSideways => {
                let s = (2.0 * PI * t / 3.0).sin();
                p.root[0] = 0.15 * s;
                let phase = (2.0 * PI * t / 1.5).sin().max(0.0);
                p.legs[0].abd = (7.0 + 12.0 * phase * (s >= 0.0) as i32 as f32) * DEG;
                p.legs[1].abd = (7.0 + 12.0 * phase * (s < 0.0) as i32 as f32) * DEG;
                p.arms[0] = arm(45.0, 5.0, 15.0, [0.0, 1.0, 0.3]);
                p.arms[1] = arm(45.0, 5.0, 15.0, [0.0, 1.0, 0.3]);
            }
        }
        p
    }
}

impl Limb {
    fn lerp_limb(&self, o: &Limb, t: f32) -> Limb {
        let l = |a: f32, b: f32| a + (b - a) * t;
        Limb {
            abd: l(self.abd, o.abd),
            flex: l(self.flex, o.flex),
            bend_angle: l(self.bend_angle, o.bend_angle),
            bend: [
                l(self.bend[0], o.bend[0]),
                l(self.bend[1], o.bend[1]),
                l(self.bend[2], o.bend[2]),
            ],
        }
    }
}
