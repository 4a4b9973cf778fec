//! Ray casting of the body and the scene through a camera model with its noise.

use super::body::{
    self, add, dot, normalize, scale, sub, BodyShape, Part, Placement, Prim, Shape, Skeleton, V3,
};
use super::motion::{BodyPose, Motion};
use crate::camera::Intrinsics;

/// The two camera models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CameraProfile {
    /// Kinect-class structured light: 640×480, f ≈ 575 px, 30 fps; depth quantised in
    /// disparity (steps growing with z²), dropouts along depth edges; RGB intensity.
    Kinect,
    /// Time of flight: 204×204, 40° field of view, 10 fps; Gaussian noise growing with
    /// z², flying pixels at depth edges; a 16-bit amplitude image.
    TimeOfFlight,
}

impl CameraProfile {
    /// Both profiles.
    pub const ALL: [CameraProfile; 2] = [CameraProfile::Kinect, CameraProfile::TimeOfFlight];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            CameraProfile::Kinect => "kinect",
            CameraProfile::TimeOfFlight => "tof",
        }
    }

    /// The profile named `name` (`kinect` or `tof`).
    pub fn from_name(name: &str) -> Option<Self> {
        CameraProfile::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The kind of sensor it renders, for [`crate::TrackerConfig::for_sensor`].
    pub fn sensor(self) -> crate::Sensor {
        match self {
            CameraProfile::Kinect => crate::Sensor::StructuredLight,
            CameraProfile::TimeOfFlight => crate::Sensor::TimeOfFlight,
        }
    }

    /// Its intrinsics.
    pub fn intrinsics(self) -> Intrinsics {
        match self {
            CameraProfile::Kinect => Intrinsics {
                width: 640,
                height: 480,
                fx: 575.8,
                fy: 575.8,
                cx: 319.5,
                cy: 239.5,
                depth_unit_m: 0.001,
                fps: 30.0,
            },
            CameraProfile::TimeOfFlight => {
                let f = 102.0 / (20.0f64.to_radians()).tan();
                Intrinsics {
                    width: 204,
                    height: 204,
                    fx: f,
                    fy: f,
                    cx: 101.5,
                    cy: 101.5,
                    depth_unit_m: 0.001,
                    fps: 10.0,
                }
            }
        }
    }
}

/// A scene: camera, person, motion, and where the person stands.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Camera model.
    pub profile: CameraProfile,
    /// The person.
    pub body: BodyShape,
    /// What the person does.
    pub motion: Motion,
    /// Camera height above the floor, metres (default 0.55 × body height for Kinect,
    /// 0.6 × for ToF).
    pub camera_height_m: f32,
    /// Distance of the person, metres (default so that the whole body is in view).
    pub distance_m: f32,
    /// Downward tilt of the camera, radians (default 0 for Kinect, 4° for ToF).
    pub pitch_rad: f32,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Render the sensor noise (off: ideal depth).
    pub noise: bool,
    /// Start standing with the arms hanging instead of the T-pose (the motion
    /// blends in from that pose as it does from the T-pose).
    pub start_upright: bool,
    /// Start crouched with the arms hanging ([`BodyPose::crouched`]; before
    /// `start_upright`), then the motion blends in from there.
    pub start_crouched: bool,
    /// The person is out of view over this time span, seconds from the start:
    /// frames in it show the empty scene (`skeleton` is `None`).
    pub absent_s: Option<(f32, f32)>,
    /// Sideways offset of the person from the camera's axis, metres (+x: the
    /// image's right). Default 0.
    pub x_m: f32,
}

impl Scene {
    /// A scene with the default placement for the profile and body.
    pub fn new(profile: CameraProfile, body: BodyShape, motion: Motion) -> Scene {
        let h = body.height_m;
        // Far enough for the whole body (and raised arms) in the field of view.
        let (distance_m, camera_height_m, pitch_deg) = match profile {
            CameraProfile::Kinect => (1.6 * h, 0.55 * h, 0.0f32),
            CameraProfile::TimeOfFlight => (1.7 * h, 0.6 * h, 4.0),
        };
        Scene {
            profile,
            body,
            motion,
            camera_height_m,
            distance_m,
            pitch_rad: pitch_deg.to_radians(),
            seed: 7,
            noise: true,
            start_upright: false,
            start_crouched: false,
            absent_s: None,
            x_m: 0.0,
        }
    }

    /// Whether the person is in view at frame `index`.
    pub fn present(&self, index: usize) -> bool {
        let t = index as f32 / self.profile.intrinsics().fps as f32;
        !matches!(self.absent_s, Some((a, b)) if t >= a && t < b)
    }

    /// Number of frames of the scripted sequence (its natural length).
    pub fn default_frames(&self) -> usize {
        let secs = Motion::T_POSE_S + 5.0;
        (secs as f64 * self.profile.intrinsics().fps).round() as usize
    }

    fn placement(&self) -> Placement {
        Placement {
            camera_height_m: self.camera_height_m,
            x_m: self.x_m,
            z_m: self.distance_m,
            pitch_rad: self.pitch_rad,
        }
    }

    /// The skeleton at frame `index`.
    pub fn skeleton(&self, index: usize) -> Skeleton {
        let t = index as f32 / self.profile.intrinsics().fps as f32;
        let pose = if self.start_crouched {
            self.motion.pose_from(t, &BodyPose::crouched())
        } else if self.start_upright {
            self.motion.pose_from(t, &BodyPose::arms_down())
        } else {
            self.motion.pose(t)
        };
        body::build(&self.body, &pose, &self.placement())
    }

    /// Renders frame `index` (with the person).
    pub fn render(&self, index: usize) -> RenderedFrame {
        if !self.present(index) {
            return self.render_impl(None, index as u64 + 1);
        }
        let sk = self.skeleton(index);
        self.render_impl(Some(&sk), index as u64 + 1)
    }

    /// Renders the empty scene (the background image).
    pub fn render_background(&self) -> RenderedFrame {
        self.render_impl(None, 0)
    }

    fn render_impl(&self, sk: Option<&Skeleton>, frame_seed: u64) -> RenderedFrame {
        let k = self.profile.intrinsics();
        let (w, h) = (k.width as usize, k.height as usize);
        let mut z = vec![0.0f32; w * h];
        let mut albedo = vec![0.0f32; w * h];
        let mut shade = vec![0.0f32; w * h];
        let mut color = vec![[0.0f32; 3]; w * h];
        let prims: &[Prim] = sk.map(|s| s.prims.as_slice()).unwrap_or(&[]);
        // Screen-space bounding rectangle of each shape.
        let mut rects: Vec<[f32; 4]> = Vec::with_capacity(prims.len());
        for p in prims {
            let (c, r) = match p.shape {
                Shape::Capsule { a, b, r } => {
                    (scale(add(a, b), 0.5), 0.5 * body::norm(sub(a, b)) + r)
                }
                Shape::Ellipsoid { c, radii, .. } => (c, radii[0].max(radii[1]).max(radii[2])),
            };
            if c[2] - r <= 0.05 {
                rects.push([
                    f32::NEG_INFINITY,
                    f32::NEG_INFINITY,
                    f32::INFINITY,
                    f32::INFINITY,
                ]);
                continue;
            }
            let zn = c[2] - r;
            let ru = r * k.fx as f32 / zn;
            let rv = r * k.fy as f32 / zn;
            let uc = k.fx as f32 * c[0] / c[2] + k.cx as f32;
            let vc = k.fy as f32 * c[1] / c[2] + k.cy as f32;
            rects.push([uc - ru - 2.0, vc - rv - 2.0, uc + ru + 2.0, vc + rv + 2.0]);
        }
        let floor_y = self.camera_height_m;
        let (sp, cp) = self.pitch_rad.sin_cos();
        let to_cam = |v: V3| -> V3 { [v[0], cp * v[1] - sp * v[2], sp * v[1] + cp * v[2]] };
        let wall_z = self.distance_m + 1.6;
        for v in 0..h {
            for u in 0..w {
                let d = normalize([
                    (u as f32 - k.cx as f32) / k.fx as f32,
                    (v as f32 - k.cy as f32) / k.fy as f32,
                    1.0,
                ]);
                // The same ray in the level frame of the room (undo the pitch).
                let dl = [d[0], cp * d[1] + sp * d[2], -sp * d[1] + cp * d[2]];
                // Background: wall, floor, cabinet.
                let mut best_t = f32::INFINITY;
                let mut hit = Hit::default();
                let t_wall = wall_z / dl[2];
                if t_wall > 0.0 {
                    best_t = t_wall;
                    let p = scale(dl, t_wall);
                    hit = Hit {
                        n: to_cam([0.0, 0.0, -1.0]),
                        albedo: 0.55 + 0.25 * tex3(p, 11),
                        color: [0.8, 0.78, 0.7],
                    };
                }
                if dl[1] > 1e-6 {
                    let t = floor_y / dl[1];
                    if t < best_t {
                        best_t = t;
                        let p = scale(dl, t);
                        hit = Hit {
                            n: to_cam([0.0, -1.0, 0.0]),
                            albedo: 0.35 + 0.2 * tex3(p, 12),
                            color: [0.55, 0.45, 0.35],
                        };
                    }
                }
                let cab_min = [
                    -1.6 - 0.25 * self.distance_m,
                    floor_y - 1.0,
                    self.distance_m + 0.6,
                ];
                let cab_max = [
                    -0.9 - 0.25 * self.distance_m,
                    floor_y,
                    self.distance_m + 1.2,
                ];
                if let Some((t, n)) = ray_box(dl, cab_min, cab_max) {
                    if t < best_t {
                        best_t = t;
                        let p = scale(dl, t);
                        hit = Hit {
                            n: to_cam(n),
                            albedo: 0.5 + 0.3 * tex3(p, 13),
                            color: [0.4, 0.5, 0.6],
                        };
                    }
                }
                let (uf, vf) = (u as f32, v as f32);
                for (p, rc) in prims.iter().zip(&rects) {
                    if uf < rc[0] || uf > rc[2] || vf < rc[1] || vf > rc[3] {
                        continue;
                    }
                    {
                        if let Some((t, n)) = ray_prim(d, &p.shape) {
                            if t < best_t {
                                best_t = t;
                                let x = scale(d, t);
                                let local = super::body::mat_vec(&p.tex_rot, sub(x, p.tex_origin));
                                let (base, c) = part_look(p.part);
                                hit = Hit {
                                    n,
                                    albedo: base * (0.6 + 0.4 * tex3(local, p.seed)),
                                    color: c,
                                };
                            }
                        }
                    }
                }
                let i = v * w + u;
                if best_t.is_finite() {
                    z[i] = best_t * d[2];
                    albedo[i] = hit.albedo;
                    shade[i] = 0.25 + 0.75 * (-dot(hit.n, d)).max(0.0);
                    color[i] = hit.color;
                }
            }
        }
        let mut rng = Rng::new(
            self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ frame_seed.wrapping_mul(0xD1B5_4A32_D192_ED03),
        );
        let zt = z.clone();
        let edge = |i: usize| -> (bool, f32, f32) {
            let (x, y) = (i % w, i / w);
            let mut near = zt[i];
            let mut far = zt[i];
            for (dx, dy) in [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)] {
                let (xx, yy) = (x as isize + dx, y as isize + dy);
                if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                    continue;
                }
                let o = zt[yy as usize * w + xx as usize];
                near = near.min(o);
                far = far.max(o);
            }
            (far - near > 0.1, near, far)
        };
        let mut depth = vec![0u16; w * h];
        let mut intensity = match self.profile {
            CameraProfile::Kinect => IntensityImage::Rgb8(vec![0; w * h * 3]),
            CameraProfile::TimeOfFlight => IntensityImage::Gray16(vec![0; w * h]),
        };
        for i in 0..w * h {
            let mut zi = z[i];
            if zi <= 0.0 {
                continue;
            }
            let light = albedo[i] * shade[i];
            if self.noise {
                match self.profile {
                    CameraProfile::Kinect => {
                        let (is_edge, _, _) = edge(i);
                        if (is_edge && rng.uniform() < 0.5) || rng.uniform() < 0.002 {
                            zi = 0.0;
                        } else {
                            // Disparity in 1/8 pixel steps, baseline 7.5 cm.
                            let fb = k.fx as f32 * 0.075;
                            let disp = fb / zi + 0.02 * rng.gauss();
                            let q = (disp * 8.0).round() / 8.0;
                            zi = if q > 0.0 { fb / q } else { 0.0 };
                        }
                    }
                    CameraProfile::TimeOfFlight => {
                        // A flying pixel mixes the near and the far surface; it is the
                        // pixel on the far side of a depth edge that sees both.
                        let (is_edge, near, far) = edge(i);
                        if is_edge && zi > near + 0.1 && rng.uniform() < 0.7 {
                            zi = near + rng.uniform() * (far - near);
                        }
                        let sigma = 0.004 + 0.0015 * zi * zi;
                        zi += sigma * rng.gauss();
                    }
                }
            }
            depth[i] = if zi > 0.0 {
                (zi * 1000.0).round().clamp(0.0, 65534.0) as u16
            } else {
                0
            };
            match &mut intensity {
                IntensityImage::Rgb8(rgb) => {
                    for c in 0..3 {
                        let n = if self.noise { 0.004 * rng.gauss() } else { 0.0 };
                        rgb[3 * i + c] = ((light * color[i][c] + n) * 255.0)
                            .round()
                            .clamp(0.0, 255.0) as u8;
                    }
                }
                IntensityImage::Gray16(a) => {
                    let amp = light / (z[i] * z[i]).max(0.01) * 4.0;
                    let n = if self.noise { 0.005 * rng.gauss() } else { 0.0 };
                    a[i] = ((amp.min(1.0) + n) * 65535.0).round().clamp(0.0, 65535.0) as u16;
                }
            }
        }
        RenderedFrame {
            intrinsics: k,
            depth,
            intensity,
            skeleton: sk.cloned(),
        }
    }
}

/// An intensity image as rendered.
#[derive(Debug, Clone, PartialEq)]
pub enum IntensityImage {
    /// 8-bit RGB.
    Rgb8(Vec<u8>),
    /// 16-bit gray (amplitude).
    Gray16(Vec<u16>),
}

/// One rendered frame with its ground truth.
#[derive(Debug, Clone)]
pub struct RenderedFrame {
    /// The camera.
    pub intrinsics: Intrinsics,
    /// Depth in millimetres (0 = no measurement).
    pub depth: Vec<u16>,
    /// The aligned intensity image.
    pub intensity: IntensityImage,
    /// Ground truth (none for the background).
    pub skeleton: Option<Skeleton>,
}

impl RenderedFrame {
    /// A view of the intensity for the tracker.
    pub fn intensity_view(&self) -> crate::Intensity<'_> {
        match &self.intensity {
            IntensityImage::Rgb8(v) => crate::Intensity::Rgb8(v),
            IntensityImage::Gray16(v) => crate::Intensity::Gray16(v),
        }
    }
}

#[derive(Default, Clone, Copy)]
struct Hit {
    n: V3,
    albedo: f32,
    color: V3,
}

fn part_look(p: Part) -> (f32, V3) {
    match p {
        Part::Torso => (0.8, [0.3, 0.45, 0.8]),
        Part::Arm => (0.8, [0.35, 0.5, 0.85]),
        Part::Head | Part::Hand => (0.9, [0.9, 0.72, 0.6]),
        Part::Leg => (0.6, [0.25, 0.25, 0.35]),
        Part::Foot => (0.5, [0.2, 0.15, 0.1]),
    }
}

/// Smooth procedural texture in 0..1, fixed to the coordinates it is given.
fn tex3(p: V3, seed: u32) -> f32 {
    let s = seed as f32;
    let a = (p[0] * 61.0 + s * 1.7).sin() * (p[1] * 47.0 + s * 0.3).sin();
    let b = (p[1] * 83.0 - p[2] * 29.0 + s * 2.1).sin();
    let c = (p[0] * 37.0 + p[2] * 71.0 - s).sin() * (p[1] * 23.0 + s * 0.7).cos();
    (0.5 + 0.25 * a + 0.15 * b + 0.1 * c).clamp(0.0, 1.0)
}

impl super::body::Skeleton {
    /// For each hand (left, right): does the hand or the forearm lie in front of the
    /// torso, the head or a leg, as the camera sees it (the ray through its tip, its
    /// joint or the middle of the forearm meets one of them behind it)? These are
    /// the frames of self-occlusion.
    pub fn hands_over_body(&self) -> [bool; 2] {
        use crate::pose::joint;
        let sides = [
            (1, joint::LEFT_HAND, joint::LEFT_ELBOW),
            (2, joint::RIGHT_HAND, joint::RIGHT_ELBOW),
        ];
        sides.map(|(e, hand, elbow)| {
            let (hj, ej) = (self.joints[hand], self.joints[elbow]);
            let fore = scale(add(hj, ej), 0.5);
            [self.extremities[e], hj, fore].iter().any(|&x| {
                let r = super::body::norm(x);
                if r <= 0.0 {
                    return false;
                }
                let d = scale(x, 1.0 / r);
                self.prims.iter().any(|p| {
                    matches!(
                        p.part,
                        super::body::Part::Torso | super::body::Part::Head | super::body::Part::Leg
                    ) && ray_prim(d, &p.shape).is_some_and(|(t, _)| t > r)
                })
            })
        })
    }
}

fn ray_prim(d: V3, s: &Shape) -> Option<(f32, V3)> {
    match *s {
        Shape::Capsule { a, b, r } => ray_capsule(d, a, b, r),
        Shape::Ellipsoid { c, axes, radii } => {
            // Into the unit-sphere frame.
            let o = sub([0.0; 3], c);
            let ol = [
                dot(axes[0], o) / radii[0],
                dot(axes[1], o) / radii[1],
                dot(axes[2], o) / radii[2],
            ];
            let dl = [
                dot(axes[0], d) / radii[0],
                dot(axes[1], d) / radii[1],
                dot(axes[2], d) / radii[2],
            ];
            let aa = dot(dl, dl);
            let bb = dot(ol, dl);
            let cc = dot(ol, ol) - 1.0;
            let disc = bb * bb - aa * cc;
            if disc < 0.0 {
                return None;
            }
            let t = (-bb - disc.sqrt()) / aa;
            if t <= 0.0 {
                return None;
            }
            let pl = add(ol, scale(dl, t));
            let nl = [pl[0] / radii[0], pl[1] / radii[1], pl[2] / radii[2]];
            let n = normalize(add(
                add(scale(axes[0], nl[0]), scale(axes[1], nl[1])),
                scale(axes[2], nl[2]),
            ));
            Some((t, n))
        }
    }
}

/// Ray from the origin along unit `d` against the capsule from `a` to `b`, radius `r`.
fn ray_capsule(d: V3, a: V3, b: V3, r: f32) -> Option<(f32, V3)> {
    let ba = sub(b, a);
    let oa = sub([0.0; 3], a);
    let baba = dot(ba, ba);
    let bard = dot(ba, d);
    let baoa = dot(ba, oa);
    let rdoa = dot(d, oa);
    let oaoa = dot(oa, oa);
    let aa = baba - bard * bard;
    let bb = baba * rdoa - baoa * bard;
    let cc = baba * oaoa - baoa * baoa - r * r * baba;
    let h = bb * bb - aa * cc;
    if h >= 0.0 && aa > 1e-12 {
        let t = (-bb - h.sqrt()) / aa;
        let y = baoa + t * bard;
        if y > 0.0 && y < baba && t > 0.0 {
            let p = scale(d, t);
            let q = add(a, scale(ba, y / baba));
            return Some((t, normalize(sub(p, q))));
        }
    }
    // Caps.
    let mut best: Option<(f32, V3)> = None;
    for c in [a, b] {
        let oc = sub([0.0; 3], c);
        let bb = dot(oc, d);
        let cc = dot(oc, oc) - r * r;
        let h = bb * bb - cc;
        if h > 0.0 {
            let t = -bb - h.sqrt();
            if t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, normalize(sub(scale(d, t), c))));
            }
        }
    }
    best
}

fn ray_box(d: V3, lo: V3, hi: V3) -> Option<(f32, V3)> {
    let mut t0 = 0.0f32;
    let mut t1 = f32::INFINITY;
    let mut n = [0.0; 3];
    for a in 0..3 {
        if d[a].abs() < 1e-9 {
            if 0.0 < lo[a] || 0.0 > hi[a] {
                return None;
            }
            continue;
        }
        let (mut ta, mut tb) = (lo[a] / d[a], hi[a] / d[a]);
        let mut na = [0.0; 3];
        na[a] = -d[a].signum();
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        if ta > t0 {
            t0 = ta;
            n = na;
        }
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    (t0 > 0.0).then_some((t0, n))
}

/// SplitMix64 with Box–Muller: deterministic noise.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn gauss(&mut self) -> f32 {
        let u1 = self.uniform().max(1e-7);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f32::consts::PI * u2).cos()
    }
}
