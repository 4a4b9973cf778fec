//! The synthetic body: proportions, forward kinematics and the shapes to ray cast.

use super::motion::BodyPose;

/// Body proportions (anthropometric fractions of height after Drillis and Contini).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyShape {
    /// Standing height, metres.
    pub height_m: f32,
    /// Girth multiplier for limb and torso radii (1 = average).
    pub girth: f32,
}

impl BodyShape {
    /// Short, slim person (1.50 m).
    pub const SHORT: BodyShape = BodyShape {
        height_m: 1.50,
        girth: 0.9,
    };
    /// Average adult (1.75 m).
    pub const AVERAGE: BodyShape = BodyShape {
        height_m: 1.75,
        girth: 1.0,
    };
    /// Tall, broad person (1.95 m).
    pub const TALL: BodyShape = BodyShape {
        height_m: 1.95,
        girth: 1.1,
    };
    /// The three above.
    pub const ALL: [BodyShape; 3] = [Self::SHORT, Self::AVERAGE, Self::TALL];
}

pub(crate) type V3 = [f32; 3];

#[inline]
pub(crate) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub(crate) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(crate) fn scale(a: V3, s: f32) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub(crate) fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub(crate) fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub(crate) fn norm(a: V3) -> f32 {
    dot(a, a).sqrt()
}
#[inline]
pub(crate) fn normalize(a: V3) -> V3 {
    let n = norm(a);
    if n > 1e-9 {
        scale(a, 1.0 / n)
    } else {
        [0.0, 0.0, 0.0]
    }
}

/// Rotation matrix, rows.
pub(crate) type M3 = [V3; 3];

pub(crate) fn mat_vec(m: &M3, v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
pub(crate) fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}
pub(crate) fn rot_x(a: f32) -> M3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}
pub(crate) fn rot_y(a: f32) -> M3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}
pub(crate) fn rot_z(a: f32) -> M3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}
/// Rodrigues: rotate `v` about unit `axis` by `a`.
pub(crate) fn rotate(v: V3, axis: V3, a: f32) -> V3 {
    let (s, c) = a.sin_cos();
    add(
        add(scale(v, c), scale(cross(axis, v), s)),
        scale(axis, dot(axis, v) * (1.0 - c)),
    )
}

/// Which part of the body a shape belongs to (for colour and texture).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Part {
    Torso,
    Head,
    Arm,
    Hand,
    Leg,
    Foot,
}

/// A shape to ray cast, in camera coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Shape {
    Capsule { a: V3, b: V3, r: f32 },
    Ellipsoid { c: V3, axes: M3, radii: V3 },
}

/// A shape with its part and a frame in which its texture is fixed.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prim {
    pub shape: Shape,
    pub part: Part,
    /// Texture frame: origin and rows of the rotation camera → part.
    pub tex_origin: V3,
    pub tex_rot: M3,
    pub seed: u32,
}

/// The skeleton of one frame, in camera coordinates.
#[derive(Debug, Clone)]
pub struct Skeleton {
    /// The 16 joints of FORMATS.md.
    pub joints: [[f32; 3]; 16],
    /// True extremity points: head top, left hand tip, right hand tip, left toe tip,
    /// right toe tip.
    pub extremities: [[f32; 3]; 5],
    pub(crate) prims: Vec<Prim>,
}

impl Skeleton {
    /// The extremities, `None` where one projects outside `camera`'s image (with a
    /// margin of 3 pixels) or lies behind it.
    pub fn visible_extremities(&self, camera: &crate::Intrinsics) -> [Option<[f32; 3]>; 5] {
        let p = camera.projection();
        let m = 3.0;
        self.extremities.map(|e| {
            p.pixel_from_camera(e)
                .filter(|uv| {
                    uv[0] >= m
                        && uv[1] >= m
                        && uv[0] <= camera.width as f32 - 1.0 - m
                        && uv[1] <= camera.height as f32 - 1.0 - m
                })
                .map(|_| e)
        })
    }
}

/// Where the person stands: floor under the camera at `camera_height_m`, the person's
/// floor point at `(x, z)` in camera coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Camera height above the floor, metres.
    pub camera_height_m: f32,
    /// Lateral position of the person, metres.
    pub x_m: f32,
    /// Distance of the person, metres.
    pub z_m: f32,
    /// Downward tilt of the camera, radians.
    pub pitch_rad: f32,
}

/// Builds the skeleton and shapes of `shape` in `pose`.
pub(crate) fn build(shape: &BodyShape, pose: &BodyPose, place: &Placement) -> Skeleton {
    let h = shape.height_m;
    let g = shape.girth;
    // Segment lengths (fractions of height).
    let l_ua = 0.186 * h;
    let l_fa = 0.146 * h;
    let l_hand = 0.108 * h;
    let l_th = 0.245 * h;
    let l_sh = 0.246 * h;
    let ankle_h = 0.039 * h;
    let foot_len = 0.152 * h;
    let sw = 0.105 * h;
    let hw = 0.055 * h;
    let neck_h = 0.288 * h;
    // Person-local frame: X = left, Y = up, Z = forward.
    let yaw = rot_y(pose.yaw);
    let torso = mat_mul(
        &yaw,
        &mat_mul(&rot_x(-pose.spine_flex), &rot_z(pose.spine_side)),
    );
    let pelvis0: V3 = [
        pose.root[0],
        l_th + l_sh + ankle_h - pose.root[1],
        pose.root[2],
    ];
    let mut local = LocalSkeleton {
        pelvis: pelvis0,
        ..LocalSkeleton::default()
    };
    local.neck = add(pelvis0, mat_vec(&torso, [0.0, neck_h, 0.0]));
    local.shoulder[0] = add(local.neck, mat_vec(&torso, [sw, 0.0, 0.0]));
    local.shoulder[1] = add(local.neck, mat_vec(&torso, [-sw, 0.0, 0.0]));
    let head_rot = mat_mul(&torso, &rot_x(-pose.neck_flex));
    local.head = add(local.neck, mat_vec(&head_rot, [0.0, 0.117 * h, 0.01 * h]));
    local.head_up = mat_vec(&head_rot, [0.0, 1.0, 0.0]);
    local.hip[0] = add(pelvis0, mat_vec(&yaw, [hw, 0.0, 0.0]));
    local.hip[1] = add(pelvis0, mat_vec(&yaw, [-hw, 0.0, 0.0]));
    for s in 0..2 {
        let sign = if s == 0 { 1.0 } else { -1.0 };
        let arm = &pose.arms[s];
        let d = limb_dir(sign, arm.abd, arm.flex);
        let d = mat_vec(&torso, d);
        let elbow = add(local.shoulder[s], scale(d, l_ua));
        let b = mat_vec(&torso, [sign * arm.bend[0], arm.bend[1], arm.bend[2]]);
        let mut axis = normalize(cross(d, b));
        if norm(axis) < 0.5 {
            axis = mat_vec(&torso, [0.0, 0.0, 1.0]);
        }
        let fd = rotate(d, axis, arm.bend_angle);
        let wrist = add(elbow, scale(fd, l_fa));
        local.elbow[s] = elbow;
        local.wrist[s] = wrist;
        local.hand_dir[s] = fd;
        local.upper_dir[s] = d;
        let leg = &pose.legs[s];
        let td = mat_vec(&yaw, limb_dir(sign, leg.abd, leg.flex));
        let knee = add(local.hip[s], scale(td, l_th));
        let lateral = mat_vec(&yaw, [1.0, 0.0, 0.0]);
        let kaxis = normalize(sub(lateral, scale(td, dot(lateral, td))));
        // Rotating about +X by a positive angle takes a downward vector backwards.
        let sd = rotate(td, kaxis, leg.bend_angle);
        let ankle = add(knee, scale(sd, l_sh));
        // Feet stay flat (the ankle flexes), pointing forward.
        let fdir = mat_vec(&yaw, [0.0, 0.0, 1.0]);
        local.knee[s] = knee;
        local.ankle[s] = ankle;
        local.shank_dir[s] = sd;
        local.foot_dir[s] = fdir;
    }
    // Keep the lower foot on the floor.
    let sole = |s: usize| local.ankle[s][1] - ankle_h;
    let lift = -sole(0).min(sole(1));
    local.translate([0.0, lift, 0.0]);

    // To camera coordinates: local (X left, Y up, Z forward, facing the camera) →
    // optical (x right, y down, z forward): x = X, y = cam_h - Y, z = dist - Z.
    // Then the camera's downward pitch: camera = R · level.
    let (sp, cp) = place.pitch_rad.sin_cos();
    let pitch = |v: V3| -> V3 { [v[0], cp * v[1] - sp * v[2], sp * v[1] + cp * v[2]] };
    let cam = |p: V3| -> V3 {
        pitch([
            p[0] + place.x_m,
            place.camera_height_m - p[1],
            place.z_m - p[2],
        ])
    };
    let cdir = |v: V3| -> V3 { pitch([v[0], -v[1], -v[2]]) };
    let torso_c: M3 = {
        // Columns of the torso frame in camera coordinates, as rows of cam → part.
        let x = cdir(mat_vec(&torso, [1.0, 0.0, 0.0]));
        let y = cdir(mat_vec(&torso, [0.0, 1.0, 0.0]));
        let z = cdir(mat_vec(&torso, [0.0, 0.0, 1.0]));
        [x, y, z]
    };
    let mut j = [[0.0f32; 3]; 16];
    use crate::pose::joint::*;
    j[PELVIS] = cam(local.pelvis);
    j[NECK] = cam(local.neck);
    j[SPINE] = scale(add(j[PELVIS], j[NECK]), 0.5);
    j[HEAD] = cam(local.head);
    j[LEFT_SHOULDER] = cam(local.shoulder[0]);
    j[RIGHT_SHOULDER] = cam(local.shoulder[1]);
    j[LEFT_ELBOW] = cam(local.elbow[0]);
    j[RIGHT_ELBOW] = cam(local.elbow[1]);
    j[LEFT_HAND] = cam(add(local.wrist[0], scale(local.hand_dir[0], 0.4 * l_hand)));
    j[RIGHT_HAND] = cam(add(local.wrist[1], scale(local.hand_dir[1], 0.4 * l_hand)));
    j[LEFT_HIP] = cam(local.hip[0]);
    j[RIGHT_HIP] = cam(local.hip[1]);
    j[LEFT_KNEE] = cam(local.knee[0]);
    j[RIGHT_KNEE] = cam(local.knee[1]);
    j[LEFT_FOOT] = cam(local.ankle[0]);
    j[RIGHT_FOOT] = cam(local.ankle[1]);

    let mut prims = Vec::with_capacity(24);
    let mut seed = 1u32;
    let mut push = |shape: Shape, part: Part, origin: V3, rot: M3| {
        prims.push(Prim {
            shape,
            part,
            tex_origin: origin,
            tex_rot: rot,
            seed,
        });
        seed += 1;
    };
    // Torso: chest and abdomen ellipsoids, in the torso frame.
    let chest_c = cam(add(local.pelvis, mat_vec(&torso, [0.0, 0.19 * h, 0.0])));
    let belly_c = cam(add(local.pelvis, mat_vec(&torso, [0.0, 0.03 * h, 0.0])));
    push(
        Shape::Ellipsoid {
            c: chest_c,
            axes: torso_c,
            radii: [0.118 * h * g, 0.135 * h, 0.068 * h * g],
        },
        Part::Torso,
        j[SPINE],
        torso_c,
    );
    push(
        Shape::Ellipsoid {
            c: belly_c,
            axes: torso_c,
            radii: [0.1 * h * g, 0.11 * h, 0.062 * h * g],
        },
        Part::Leg,
        j[PELVIS],
        torso_c,
    );
    // Neck and head.
    push(
        Shape::Capsule {
            a: j[NECK],
            b: j[HEAD],
            r: 0.03 * h * g,
        },
        Part::Head,
        j[HEAD],
        torso_c,
    );
    let hu = cdir(local.head_up);
    let hx = torso_c[0];
    let hz = normalize(cross(hx, hu));
    let head_axes = [hx, hu, hz];
    let head_radii = [0.05 * h, 0.066 * h, 0.057 * h];
    push(
        Shape::Ellipsoid {
            c: j[HEAD],
            axes: head_axes,
            radii: head_radii,
        },
        Part::Head,
        j[HEAD],
        head_axes,
    );
    let head_top = visible_top(j[HEAD], &head_axes, head_radii, hu);
    let mut ext = [head_top, [0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]];
    for s in 0..2 {
        let sh = cam(local.shoulder[s]);
        let el = cam(local.elbow[s]);
        let wr = cam(local.wrist[s]);
        let hd = cdir(local.hand_dir[s]);
        let r_ua = 0.026 * h * g;
        let r_fa = 0.021 * h * g;
        let r_hand = 0.014 * h * g;
        push(
            Shape::Ellipsoid {
                c: sh,
                axes: torso_c,
                radii: [0.032 * h * g, 0.032 * h * g, 0.032 * h * g],
            },
            Part::Torso,
            j[SPINE],
            torso_c,
        );
        push(
            Shape::Capsule {
                a: sh,
                b: el,
                r: r_ua,
            },
            Part::Arm,
            sh,
            torso_c,
        );
        push(
            Shape::Capsule {
                a: el,
                b: wr,
                r: r_fa,
            },
            Part::Arm,
            el,
            torso_c,
        );
        let tip = add(wr, scale(hd, l_hand));
        push(
            Shape::Capsule {
                a: wr,
                b: sub(tip, scale(hd, r_hand)),
                r: r_hand,
            },
            Part::Hand,
            wr,
            torso_c,
        );
        ext[1 + s] = tip;
        let hip = cam(local.hip[s]);
        let kn = cam(local.knee[s]);
        let an = cam(local.ankle[s]);
        let r_th = 0.04 * h * g;
        let r_sh = 0.028 * h * g;
        let r_ft = 0.02 * h;
        push(
            Shape::Capsule {
                a: hip,
                b: kn,
                r: r_th,
            },
            Part::Leg,
            hip,
            torso_c,
        );
        push(
            Shape::Capsule {
                a: kn,
                b: an,
                r: r_sh,
            },
            Part::Leg,
            kn,
            torso_c,
        );
        let fd = cdir(local.foot_dir[s]);
        // Below the ankle (camera y is down).
        let base = add(an, [0.0, ankle_h - r_ft, 0.0]);
        let heel = sub(base, scale(fd, 0.2 * foot_len));
        let toe = add(base, scale(fd, 0.8 * foot_len - r_ft));
        push(
            Shape::Capsule {
                a: heel,
                b: toe,
                r: r_ft,
            },
            Part::Foot,
            an,
            torso_c,
        );
        ext[3 + s] = add(toe, scale(fd, r_ft));
    }
    Skeleton {
        joints: j,
        extremities: ext,
        prims,
    }
}

/// The highest point, along `up`, of the ellipsoid's occluding contour as seen from
/// the camera at the origin: the top of the head the camera can see (the crown itself
/// is hidden from a camera below it).
fn visible_top(c: V3, axes: &M3, radii: V3, up: V3) -> V3 {
    // In the unit-sphere frame q = diag(1/r) axes (p - c), the contour seen from o is
    // the circle q·o = 1 on |q| = 1; maximise g·q with g = diag(r) axes up.
    let o = [
        -dot(axes[0], c) / radii[0],
        -dot(axes[1], c) / radii[1],
        -dot(axes[2], c) / radii[2],
    ];
    let g = [
        dot(axes[0], up) * radii[0],
        dot(axes[1], up) * radii[1],
        dot(axes[2], up) * radii[2],
    ];
    let oo = dot(o, o);
    if oo <= 1.0 {
        return add(c, scale(up, radii[1]));
    }
    let centre = scale(o, 1.0 / oo);
    let gp = normalize(sub(g, scale(o, dot(g, o) / oo)));
    let q = add(centre, scale(gp, (1.0 - 1.0 / oo).sqrt()));
    // Back to camera coordinates: p = c + Σ axes[i] r_i q_i.
    add(
        c,
        add(
            add(
                scale(axes[0], radii[0] * q[0]),
                scale(axes[1], radii[1] * q[1]),
            ),
            scale(axes[2], radii[2] * q[2]),
        ),
    )
}

fn limb_dir(sign: f32, abd: f32, flex: f32) -> V3 {
    [
        sign * abd.sin() * flex.cos(),
        -abd.cos() * flex.cos(),
        flex.sin(),
    ]
}

#[derive(Default)]
struct LocalSkeleton {
    pelvis: V3,
    neck: V3,
    head: V3,
    head_up: V3,
    shoulder: [V3; 2],
    elbow: [V3; 2],
    wrist: [V3; 2],
    hand_dir: [V3; 2],
    upper_dir: [V3; 2],
    hip: [V3; 2],
    knee: [V3; 2],
    ankle: [V3; 2],
    shank_dir: [V3; 2],
    foot_dir: [V3; 2],
}

impl LocalSkeleton {
    fn translate(&mut self, t: V3) {
        for p in [&mut self.pelvis, &mut self.neck, &mut self.head] {
            *p = add(*p, t);
        }
        for s in 0..2 {
            for p in [
                &mut self.shoulder[s],
                &mut self.elbow[s],
                &mut self.wrist[s],
                &mut self.hip[s],
                &mut self.knee[s],
                &mut self.ankle[s],
            ] {
                *p = add(*p, t);
            }
        }
    }
}
