//! The body model (paper, Section 3.7): a kinematic tree read from URDF, forward
//! kinematics and the analytic Jacobian of joint positions.
//!
//! The tree's root link `pelvis` is floating: the pose vector `q` starts with its
//! position (3, metres, camera frame) and orientation (3 Euler angles about the camera's
//! x, y, z, applied as `Rx · Ry · Rz`), followed by one angle per revolute URDF joint in
//! the order of the file. Links named like the 16 joints of FORMATS.md give the output
//! joints. The default model ([`SkeletonModel::default_body`]) is an average adult of
//! 1.75 m whose zero pose is a T-pose facing the camera: 6 + 25 = 31 degrees of freedom
//! (three at the lower back, upper back, neck, each shoulder and hip; one at each elbow
//! and knee).

use crate::error::{Error, Result};
use crate::pose::JOINT_NAMES;

/// The default body model, URDF.
pub const DEFAULT_BODY_URDF: &str = include_str!("../models/body.urdf");

/// Degrees of freedom of the floating root.
pub const ROOT_DOFS: usize = 6;

type V3 = [f64; 3];
type M3 = [[f64; 3]; 3];

#[derive(Debug, Clone, PartialEq)]
enum Kind {
    Root,
    Fixed,
    Revolute { dof: usize, axis: V3 },
}

#[derive(Debug, Clone, PartialEq)]
struct Node {
    link: String,
    parent: usize,
    /// Offset from the parent frame at the zero pose (scaled by `scale`).
    origin: V3,
    /// Fixed rotation from the parent frame (URDF rpy).
    rot: M3,
    kind: Kind,
}

/// A kinematic tree of revolute joints on a floating root.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonModel {
    nodes: Vec<Node>,
    /// `ancestor[e * n + j]`: node `j` lies on the path from the root to node `e`.
    ancestor: Vec<bool>,
    dof_names: Vec<String>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    dof_node: Vec<usize>,
    joint_nodes: [usize; 16],
    scale: Vec<f64>,
}

/// World frames of every node, the output of forward kinematics.
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Rotation of each node's frame.
    pub rot: Vec<M3>,
    /// Position of each node's origin, metres, camera frame.
    pub pos: Vec<V3>,
    /// World axis of each degree of freedom (root translations: unit vectors).
    pub axis: Vec<V3>,
}

fn mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}
fn mv(a: &M3, v: V3) -> V3 {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}
const I3: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Rotation about the unit `axis` by `a` (Rodrigues).
fn axis_angle(axis: V3, a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    let t = 1.0 - c;
    let [x, y, z] = axis;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

fn rpy(r: V3) -> M3 {
    // URDF: R = Rz(yaw) Ry(pitch) Rx(roll).
    mul(
        &axis_angle([0.0, 0.0, 1.0], r[2]),
        &mul(
            &axis_angle([0.0, 1.0, 0.0], r[1]),
            &axis_angle([1.0, 0.0, 0.0], r[0]),
        ),
    )
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl SkeletonModel {
    /// The default body (an average adult of 1.75 m).
    pub fn default_body() -> SkeletonModel {
        Self::from_urdf_str(DEFAULT_BODY_URDF).expect("the bundled body model is valid")
    }

    /// Reads a URDF file.
    ///
    /// Fails with [`Error::Io`] if it cannot be read, else as [`Self::from_urdf_str`].
    pub fn from_urdf_file(path: &std::path::Path) -> Result<SkeletonModel> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_urdf_str(&text)
    }

    /// Builds the model from URDF text.
    ///
    /// Fails with [`Error::Urdf`] for malformed XML, [`Error::UrdfCycle`] naming the
    /// joint when the links do not form a tree, [`Error::UrdfJointType`] for prismatic or
    /// planar joints or a second floating one, and [`Error::UrdfMissingJoint`] naming the
    /// first of the 16 FORMATS.md joints that has no link.
    pub fn from_urdf_str(text: &str) -> Result<SkeletonModel> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| Error::Urdf {
            message: e.to_string(),
        })?;
        let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        // Parent of each child link, refusing second parents.
        let mut parent_joint: std::collections::BTreeMap<&str, usize> =
            std::collections::BTreeMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            if parent_joint.insert(j.child.link.as_str(), i).is_some() {
                return Err(Error::UrdfCycle {
                    joint: j.name.clone(),
                    link: j.child.link.clone(),
                });
            }
        }
        // Every chain upwards must end without revisiting a link.
        for j in &robot.joints {
            let mut link = j.child.link.as_str();
            let mut steps = 0;
            while let Some(&pj) = parent_joint.get(link) {
                link = robot.joints[pj].parent.link.as_str();
                steps += 1;
                if steps > robot.joints.len() {
                    return Err(Error::UrdfCycle {
                        joint: j.name.clone(),
                        link: j.child.link.clone(),
                    });
                }
            }
        }
        for name in JOINT_NAMES {
            if !links.iter().any(|l| l == name) {
                return Err(Error::UrdfMissingJoint {
                    joint: name.to_string(),
                });
            }
        }
        // Nodes in depth-first order from the pelvis.
        let mut nodes = vec![Node {
            link: "pelvis".into(),
            parent: 0,
            origin: [0.0; 3],
            rot: I3,
            kind: Kind::Root,
        }];
        let mut dof_names: Vec<String> = [
            "root_x", "root_y", "root_z", "root_rx", "root_ry", "root_rz",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let mut lower = vec![f64::NEG_INFINITY; ROOT_DOFS];
        let mut upper = vec![f64::INFINITY; ROOT_DOFS];
        let mut dof_node = vec![0usize; ROOT_DOFS];
        let mut stack = vec![0usize];
        while let Some(ni) = stack.pop() {
            let link = nodes[ni].link.clone();
            // Children in file order (pushed reversed so the first is handled first).
            let kids: Vec<&urdf_rs::Joint> = robot
                .joints
                .iter()
                .filter(|j| j.parent.link == link)
                .collect();
            let mut new = Vec::new();
            for j in kids {
                let kind = match j.joint_type {
                    urdf_rs::JointType::Fixed => Kind::Fixed,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        let a = [j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]];
                        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                        if n.is_nan() || n <= 1e-9 {
                            return Err(Error::Urdf {
                                message: format!("joint `{}` has a zero axis", j.name),
                            });
                        }
                        let dof = dof_names.len();
                        dof_names.push(j.name.clone());
                        if matches!(j.joint_type, urdf_rs::JointType::Revolute) {
                            lower.push(j.limit.lower);
                            upper.push(j.limit.upper);
                        } else {
                            lower.push(f64::NEG_INFINITY);
                            upper.push(f64::INFINITY);
                        }
                        dof_node.push(nodes.len() + new.len());
                        Kind::Revolute {
                            dof,
                            axis: [a[0] / n, a[1] / n, a[2] / n],
                        }
                    }
                    ref other => {
                        return Err(Error::UrdfJointType {
                            joint: j.name.clone(),
                            kind: format!("{other:?}").to_lowercase(),
                        })
                    }
                };
                let o = &j.origin;
                new.push(Node {
                    link: j.child.link.clone(),
                    parent: ni,
                    origin: [o.xyz[0], o.xyz[1], o.xyz[2]],
                    rot: rpy([o.rpy[0], o.rpy[1], o.rpy[2]]),
                    kind,
                });
            }
            let base = nodes.len();
            nodes.extend(new);
            for k in (base..nodes.len()).rev() {
                stack.push(k);
            }
        }
        let mut joint_nodes = [0usize; 16];
        for (i, name) in JOINT_NAMES.iter().enumerate() {
            joint_nodes[i] =
                nodes
                    .iter()
                    .position(|n| n.link == *name)
                    .ok_or(Error::UrdfMissingJoint {
                        joint: name.to_string(),
                    })?;
        }
        // A floating joint is allowed only as the root's (world → pelvis).
        for j in &robot.joints {
            if matches!(j.joint_type, urdf_rs::JointType::Floating) && j.child.link != "pelvis" {
                return Err(Error::UrdfJointType {
                    joint: j.name.clone(),
                    kind: "floating".into(),
                });
            }
        }
        let n = nodes.len();
        let mut ancestor = vec![false; n * n];
        for e in 0..n {
            let mut k = e;
            loop {
                ancestor[e * n + k] = true;
                if k == 0 {
                    break;
                }
                k = nodes[k].parent;
            }
        }
        Ok(SkeletonModel {
            scale: vec![1.0; n],
            nodes,
            ancestor,
            dof_names,
            lower,
            upper,
            dof_node,
            joint_nodes,
        })
    }

    /// Number of degrees of freedom (the length of `q`).
    pub fn dofs(&self) -> usize {
        self.dof_names.len()
    }
    /// Names of the degrees of freedom, in the order of `q`.
    pub fn dof_names(&self) -> &[String] {
        &self.dof_names
    }
    /// Lower limits (−∞ for the root and continuous joints).
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }
    /// Upper limits.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }
    /// Number of frames (links) in the tree.
    pub fn nodes(&self) -> usize {
        self.nodes.len()
    }
    /// The node of FORMATS.md joint `j`.
    pub fn joint_node(&self, j: usize) -> usize {
        self.joint_nodes[j]
    }
    /// The node that degree of freedom `d` moves (the pelvis for the root).
    pub fn dof_node(&self, d: usize) -> usize {
        self.dof_node[d]
    }
    /// Length of the offset of node `k` from its parent at scale 1, metres.
    pub fn offset_length(&self, k: usize) -> f64 {
        let o = self.nodes[k].origin;
        (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt()
    }
    /// Scales the offset of node `k` (calibration of segment lengths to a person).
    pub fn set_scale(&mut self, k: usize, s: f64) {
        self.scale[k] = s;
    }
    /// Scales every offset by `s` (a person of another height).
    pub fn scale_all(&mut self, s: f64) {
        self.scale.iter_mut().for_each(|x| *x = s);
    }

    /// Buffers for [`Self::forward`].
    pub fn kinematics(&self) -> Kinematics {
        Kinematics {
            rot: vec![I3; self.nodes.len()],
            pos: vec![[0.0; 3]; self.nodes.len()],
            axis: vec![[0.0; 3]; self.dofs()],
        }
    }

    /// Forward kinematics of pose `q` into `k`. No allocation.
    pub fn forward(&self, q: &[f64], k: &mut Kinematics) {
        debug_assert_eq!(q.len(), self.dofs());
        // Root: translation, then Rx(q3) Ry(q4) Rz(q5).
        let rx = axis_angle([1.0, 0.0, 0.0], q[3]);
        let rxy = mul(&rx, &axis_angle([0.0, 1.0, 0.0], q[4]));
        let r = mul(&rxy, &axis_angle([0.0, 0.0, 1.0], q[5]));
        k.axis[0] = [1.0, 0.0, 0.0];
        k.axis[1] = [0.0, 1.0, 0.0];
        k.axis[2] = [0.0, 0.0, 1.0];
        k.axis[3] = [1.0, 0.0, 0.0];
        k.axis[4] = [rx[0][1], rx[1][1], rx[2][1]];
        k.axis[5] = [rxy[0][2], rxy[1][2], rxy[2][2]];
        k.rot[0] = r;
        k.pos[0] = [q[0], q[1], q[2]];
        for i in 1..self.nodes.len() {
            let nd = &self.nodes[i];
            let pr = k.rot[nd.parent];
            let pp = k.pos[nd.parent];
            let s = self.scale[i];
            let o = mv(&pr, [nd.origin[0] * s, nd.origin[1] * s, nd.origin[2] * s]);
            k.pos[i] = [pp[0] + o[0], pp[1] + o[1], pp[2] + o[2]];
            let base = mul(&pr, &nd.rot);
            k.rot[i] = match nd.kind {
                Kind::Revolute { dof, axis } => {
                    k.axis[dof] = mv(&base, axis);
                    mul(&base, &axis_angle(axis, q[dof]))
                }
                _ => base,
            };
        }
    }

    /// The 16 FORMATS.md joints of the last [`Self::forward`].
    pub fn joints(&self, k: &Kinematics) -> [[f32; 3]; 16] {
        let mut out = [[0.0f32; 3]; 16];
        for (o, &n) in out.iter_mut().zip(&self.joint_nodes) {
            let p = k.pos[n];
            *o = [p[0] as f32, p[1] as f32, p[2] as f32];
        }
        out
    }

    /// The Jacobian of the world position of `point` (fixed in node `e`'s frame,
    /// given in world coordinates `p`) with respect to `q`, into `jac` (3 rows ×
    /// dofs, row major). No allocation.
    pub fn point_jacobian(&self, k: &Kinematics, e: usize, p: V3, jac: &mut [f64]) {
        let n = self.nodes.len();
        let d = self.dofs();
        debug_assert_eq!(jac.len(), 3 * d);
        jac.fill(0.0);
        for c in 0..3 {
            jac[c * d + c] = 1.0;
        }
        let root = k.pos[0];
        for dof in 3..d {
            let node = self.dof_node[dof];
            if !self.ancestor[e * n + node] {
                continue;
            }
            let w = k.axis[dof];
            let o = if dof < ROOT_DOFS { root } else { k.pos[node] };
            let col = cross(w, [p[0] - o[0], p[1] - o[1], p[2] - o[2]]);
            for c in 0..3 {
                jac[c * d + dof] = col[c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = r#"<robot name="t">
      <link name="world"/><link name="pelvis"/><link name="a"/><link name="b"/>
      <joint name="root" type="floating"><parent link="world"/><child link="pelvis"/></joint>
      <joint name="j1" type="revolute"><parent link="pelvis"/><child link="a"/>
        <origin xyz="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    </robot>"#;

    fn with_all_joints(extra: &str) -> String {
        let mut s = String::from(r#"<robot name="t"><link name="pelvis"/>"#);
        for n in JOINT_NAMES.iter().skip(1) {
            s.push_str(&format!(r#"<link name="{n}"/><joint name="{n}_j" type="fixed"><parent link="pelvis"/><child link="{n}"/><origin xyz="0 0.1 0"/></joint>"#));
        }
        s.push_str(extra);
        s.push_str("</robot>");
        s
    }

    #[test]
    fn default_body_has_31_dofs_and_all_joints() {
        let m = SkeletonModel::default_body();
        assert_eq!(m.dofs(), 31);
        let mut k = m.kinematics();
        let q = vec![0.0; 31];
        m.forward(&q, &mut k);
        let j = m.joints(&k);
        // Zero pose: a T-pose, left hand at +x, head up (-y), feet down.
        use crate::pose::joint::*;
        assert!(j[LEFT_HAND][0] > 0.7 && j[RIGHT_HAND][0] < -0.7);
        assert!(j[HEAD][1] < -0.6 && j[LEFT_FOOT][1] > 0.8);
        assert!((j[SPINE][1] - 0.5 * (j[PELVIS][1] + j[NECK][1])).abs() < 1e-6);
    }

    #[test]
    fn forward_kinematics_matches_a_hand_computed_pose() {
        // Errors of the missing FORMATS links aside, the two-link arm: pelvis at (1,2,3),
        // j1 = 90° about z, j2 = -90°: b = pelvis + Rz(90°)·(1,0,0) = (1,3,3).
        let m = SkeletonModel::from_urdf_str(&with_all_joints("")).unwrap();
        assert_eq!(m.dofs(), 6);
        let text = TWO_LINK.replace("</robot>", "");
        let mut s = text.clone();
        for n in JOINT_NAMES.iter().skip(1) {
            s.push_str(&format!(r#"<link name="{n}"/><joint name="{n}_j" type="fixed"><parent link="b"/><child link="{n}"/><origin xyz="0 0 1"/></joint>"#));
        }
        s.push_str("</robot>");
        let m = SkeletonModel::from_urdf_str(&s).unwrap();
        assert_eq!(m.dofs(), 8);
        let mut k = m.kinematics();
        let mut q = vec![0.0; 8];
        q[0..3].copy_from_slice(&[1.0, 2.0, 3.0]);
        q[6] = std::f64::consts::FRAC_PI_2;
        q[7] = -std::f64::consts::FRAC_PI_2;
        m.forward(&q, &mut k);
        let b = m.nodes.iter().position(|n| n.link == "b").unwrap();
        let p = k.pos[b];
        for (got, want) in p.iter().zip([1.0, 3.0, 3.0]) {
            assert!((got - want).abs() < 1e-12, "{p:?}");
        }
        // b's frame is back to the identity orientation; the head hangs 1 above along z.
        let head = m.joint_node(crate::pose::joint::HEAD);
        let h = k.pos[head];
        assert!(
            (h[0] - 1.0).abs() < 1e-12 && (h[1] - 3.0).abs() < 1e-12 && (h[2] - 4.0).abs() < 1e-12,
            "{h:?}"
        );
        // Root rotation: 90° about z turns the whole chain.
        q[5] = std::f64::consts::FRAC_PI_2;
        m.forward(&q, &mut k);
        let p = k.pos[b];
        assert!(
            (p[0] - 0.0).abs() < 1e-12 && (p[1] - 2.0).abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = SkeletonModel::default_body();
        let d = m.dofs();
        let mut k = m.kinematics();
        let mut s = 12345u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..20 {
            let q: Vec<f64> = (0..d)
                .map(|i| if i < 3 { 2.0 * rnd() } else { 1.5 * rnd() })
                .collect();
            m.forward(&q, &mut k);
            for j in 0..16 {
                let e = m.joint_node(j);
                let p = k.pos[e];
                let mut jac = vec![0.0; 3 * d];
                m.point_jacobian(&k, e, p, &mut jac);
                let mut k2 = m.kinematics();
                let h = 1e-6;
                for dof in 0..d {
                    let mut qp = q.clone();
                    qp[dof] += h;
                    m.forward(&qp, &mut k2);
                    let pp = k2.pos[e];
                    let mut qm = q.clone();
                    qm[dof] -= h;
                    m.forward(&qm, &mut k2);
                    let pm = k2.pos[e];
                    for c in 0..3 {
                        let fd = (pp[c] - pm[c]) / (2.0 * h);
                        assert!(
                            (fd - jac[c * d + dof]).abs() < 1e-6,
                            "joint {j} dof {dof} axis {c}: {fd} vs {}",
                            jac[c * d + dof]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn bad_models_are_refused_with_the_joint_named() {
        let missing = with_all_joints("").replace(r#"<link name="left_knee"/>"#, "").replace(
            r#"<joint name="left_knee_j" type="fixed"><parent link="pelvis"/><child link="left_knee"/><origin xyz="0 0.1 0"/></joint>"#,
            "",
        );
        match SkeletonModel::from_urdf_str(&missing) {
            Err(Error::UrdfMissingJoint { joint }) => assert_eq!(joint, "left_knee"),
            other => panic!("{other:?}"),
        }
        let cycle = with_all_joints(
            r#"<joint name="loop" type="fixed"><parent link="head"/><child link="neck"/></joint>"#,
        );
        match SkeletonModel::from_urdf_str(&cycle) {
            Err(Error::UrdfCycle { joint, .. }) => assert_eq!(joint, "loop"),
            other => panic!("{other:?}"),
        }
        let prismatic = with_all_joints(
            r#"<link name="x"/><joint name="slide" type="prismatic"><parent link="head"/><child link="x"/><axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>"#,
        );
        assert!(
            matches!(SkeletonModel::from_urdf_str(&prismatic), Err(Error::UrdfJointType { ref joint, .. }) if joint == "slide")
        );
        assert!(matches!(
            SkeletonModel::from_urdf_str("<robot"),
            Err(Error::Urdf { .. })
        ));
    }
}
