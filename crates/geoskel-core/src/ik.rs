//! Dense Gauss–Newton inverse kinematics (paper, Section 3.7, Eq. 8) with
//! Levenberg–Marquardt damping, a weak prior toward the previous pose and a joint-limit
//! penalty that grows polynomially near the limits; the normal equations are solved
//! with faer's Cholesky factorisation, in place, in buffers sized at construction.

use crate::skeleton::{Kinematics, SkeletonModel, ROOT_DOFS};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{
    cholesky_in_place, cholesky_in_place_scratch, LltRegularization,
};
use faer::linalg::cholesky::llt::solve::solve_in_place_with_conj;
use faer::reborrow::Reborrow;
use faer::{Conj, MatMut, Par};

/// Settings of the fit.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct IkConfig {
    /// Most Gauss–Newton iterations per frame. Default 12.
    pub max_iterations: usize,
    /// Stop when no angle moves by more than this (radians; metres for the root
    /// position). Default 1e-5.
    pub step_tolerance: f64,
    /// Stop when an iteration lowers the objective by less than this fraction of
    /// it (0 turns the test off). Default 1e-4: near the minimum the damped steps
    /// creep (on the benchmark's fit, iterations 6–12 moved the targets' RMS by
    /// 0.01 mm).
    pub cost_tolerance: f64,
    /// Initial Levenberg–Marquardt damping (relative to the normal matrix's diagonal).
    /// Default 1e-3.
    pub damping: f64,
    /// Weight of the prior toward the previous pose for joint angles, m² per rad²
    /// (a deviation of 1 rad costs like a landmark this many metres² off). Default 0.0025.
    pub prior_angle: f64,
    /// The same for the root position, per m². Default 0.01.
    pub prior_position: f64,
    /// Width of the band inside each limit where the penalty grows, radians. Default 0.15.
    pub limit_margin_rad: f64,
    /// Weight of the limit penalty at the limit itself, m². Default 0.05.
    pub limit_weight: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            max_iterations: 12,
            step_tolerance: 1e-5,
            cost_tolerance: 1e-4,
            damping: 1e-3,
            prior_angle: 0.0025,
            prior_position: 0.01,
            limit_margin_rad: 0.15,
            limit_weight: 0.05,
        }
    }
}

/// What one fit did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IkReport {
    /// Iterations run.
    pub iterations: usize,
    /// Final value of the objective.
    pub cost: f64,
    /// Root-mean-square distance of the targets from their effectors, each squared
    /// distance weighted by its target's weight, metres.
    pub rms_m: f64,
}

/// An observed facing: the line from joint `a` to joint `b` (the shoulders, say)
/// should lie in the plane normal to `normal` (the torso's surface normal measured
/// on the depth image), with `weight` per m² of `normal · (p_b − p_a) − offset`.
/// With `a == b` it is a plane for one joint: `normal · p_a = offset` (the pelvis at
/// a depth behind the visible surface, say).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Facing {
    /// First joint.
    pub a: usize,
    /// Second joint.
    pub b: usize,
    /// Unit normal, camera frame.
    pub normal: [f64; 3],
    /// Weight.
    pub weight: f64,
    /// Wanted value of the projection, metres (0 for a facing).
    pub offset: f64,
}

/// At most this many facing constraints per fit.
pub const MAX_FACINGS: usize = 5;

/// The solver: the model and every buffer the fit needs.
pub struct IkSolver {
    model: SkeletonModel,
    config: IkConfig,
    kin: Kinematics,
    facings: [Option<Facing>; MAX_FACINGS],
    jac: Vec<f64>,
    jac_b: Vec<f64>,
    /// Normal matrix (symmetric, both triangles).
    h: Vec<f64>,
    /// Its damped copy, factored in place.
    factor: Vec<f64>,
    g: Vec<f64>,
    step: Vec<f64>,
    q_try: Vec<f64>,
    /// Columns of a Jacobian row that are not zero (scratch).
    nz: crate::buf::Buf<usize>,
    mem: MemBuffer,
}

impl Clone for IkSolver {
    fn clone(&self) -> Self {
        let mut c = IkSolver::new(self.model.clone(), self.config.clone());
        c.kin = self.kin.clone();
        c
    }
}

impl std::fmt::Debug for IkSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IkSolver")
            .field("dofs", &self.model.dofs())
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl IkSolver {
    /// A solver for `model`.
    pub fn new(model: SkeletonModel, config: IkConfig) -> Self {
        let d = model.dofs();
        let req = cholesky_in_place_scratch::<f64>(d, Par::Seq, Default::default());
        IkSolver {
            kin: model.kinematics(),
            facings: [None; MAX_FACINGS],
            jac: vec![0.0; 3 * d],
            jac_b: vec![0.0; 3 * d],
            h: vec![0.0; d * d],
            factor: vec![0.0; d * d],
            g: vec![0.0; d],
            step: vec![0.0; d],
            q_try: vec![0.0; d],
            nz: crate::buf::Buf::with_capacity(d),
            mem: MemBuffer::new(req),
            model,
            config,
        }
    }

    /// The body model.
    pub fn model(&self) -> &SkeletonModel {
        &self.model
    }
    /// The body model, to calibrate its segment lengths.
    pub fn model_mut(&mut self) -> &mut SkeletonModel {
        &mut self.model
    }
    /// The configuration.
    pub fn config(&self) -> &IkConfig {
        &self.config
    }
    /// The kinematics of the last fitted pose.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// Facing constraints for the following fits (`None`: none), kept until changed.
    pub fn set_facings(&mut self, facings: [Option<Facing>; MAX_FACINGS]) {
        self.facings = facings;
    }

    /// The residual `normal · (p_b − p_a) − offset` of facing `f` at the current
    /// kinematics (`normal · p_a − offset` for one joint).
    fn facing_residual(&self, f: &Facing) -> f64 {
        let pb = self.kin.pos[self.model.joint_node(f.b)];
        let pa = if f.a == f.b {
            [0.0; 3]
        } else {
            self.kin.pos[self.model.joint_node(f.a)]
        };
        (0..3).map(|c| f.normal[c] * (pb[c] - pa[c])).sum::<f64>() - f.offset
    }

    fn limit_residual(&self, j: usize, q: f64) -> (f64, f64) {
        let (lo, hi) = (self.model.lower()[j], self.model.upper()[j]);
        let m = self.config.limit_margin_rad;
        let s = self.config.limit_weight.sqrt();
        let e = if q > hi - m {
            q - (hi - m)
        } else if q < lo + m {
            q - (lo + m)
        } else {
            return (0.0, 0.0);
        };
        // r = s (e/m)²: the cost r² grows with the fourth power inside the band.
        (s * e * e.abs() / (m * m), 2.0 * s * e.abs() / (m * m))
    }

    fn prior_weight(&self, j: usize) -> f64 {
        if j < 3 {
            self.config.prior_position
        } else {
            self.config.prior_angle
        }
    }

    /// Objective at `q` (and the kinematics of `q` left in `self.kin`).
    fn cost(
        &mut self,
        q: &[f64],
        q_prev: &[f64],
        targets: &[Option<[f64; 3]>; 16],
        weights: &[f64; 16],
    ) -> (f64, f64) {
        self.model.forward(q, &mut self.kin);
        let mut c = 0.0;
        let mut sq = 0.0;
        let mut n = 0.0;
        for j in 0..16 {
            if let Some(t) = targets[j] {
                let p = self.kin.pos[self.model.joint_node(j)];
                let d2 = (p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2);
                c += weights[j] * d2;
                sq += weights[j] * d2;
                n += weights[j];
            }
        }
        for f in self.facings.iter().flatten() {
            c += f.weight * self.facing_residual(f).powi(2);
        }
        for j in 0..q.len() {
            c += self.prior_weight(j) * (q[j] - q_prev[j]).powi(2);
            if j >= ROOT_DOFS {
                c += self.limit_residual(j, q[j]).0.powi(2);
            }
        }
        (c, if n > 0.0 { (sq / n).sqrt() } else { 0.0 })
    }

    /// Fits `q` (warm-started from its contents) to the joint `targets` (camera frame,
    /// metres; `None` where missing) with per-joint `weights` and the prior `q_prev`.
    /// Angles stay within the model's limits; the result is always finite. No
    /// allocation.
    pub fn solve(
        &mut self,
        targets: &[Option<[f64; 3]>; 16],
        weights: &[f64; 16],
        q_prev: &[f64],
        q: &mut [f64],
    ) -> IkReport {
        let d = self.model.dofs();
        assert!(
            q.len() == d && q_prev.len() == d,
            "pose vectors of {d} values expected"
        );
        for j in 0..d {
            if !q[j].is_finite() {
                q[j] = q_prev[j];
            }
            q[j] = q[j].clamp(self.model.lower()[j], self.model.upper()[j]);
        }
        let (mut cost, mut rms) = self.cost(q, q_prev, targets, weights);
        let mut mu = self.config.damping;
        let mut it = 0;
        while it < self.config.max_iterations {
            it += 1;
            self.normal_equations(q, q_prev, targets, weights);
            let mut accepted = false;
            let mut small = false;
            for _ in 0..8 {
                if !self.damped_step(mu) {
                    mu *= 10.0;
                    continue;
                }
                let mut max_step = 0.0f64;
                for j in 0..d {
                    self.q_try[j] =
                        (q[j] + self.step[j]).clamp(self.model.lower()[j], self.model.upper()[j]);
                    max_step = max_step.max((self.q_try[j] - q[j]).abs());
                }
                let qt = std::mem::take(&mut self.q_try);
                let (c_try, rms_try) = self.cost(&qt, q_prev, targets, weights);
                self.q_try = qt;
                if c_try.is_finite() && c_try <= cost {
                    q.copy_from_slice(&self.q_try);
                    small = max_step < self.config.step_tolerance
                        || cost - c_try <= self.config.cost_tolerance * cost;
                    cost = c_try;
                    rms = rms_try;
                    mu = (mu / 3.0).max(1e-12);
                    accepted = true;
                    break;
                }
                mu *= 4.0;
            }
            if !accepted {
                // Kinematics back at the current q (an accepted step left them
                // there already).
                self.model.forward(q, &mut self.kin);
            }
            if !accepted || small {
                break;
            }
        }
        IkReport {
            iterations: it,
            cost,
            rms_m: rms,
        }
    }

    /// Gauss–Newton normal matrix `h` and gradient `g` at `q` (kinematics of `q`).
    fn normal_equations(
        &mut self,
        q: &[f64],
        q_prev: &[f64],
        targets: &[Option<[f64; 3]>; 16],
        weights: &[f64; 16],
    ) {
        let d = self.model.dofs();
        self.h.fill(0.0);
        self.g.fill(0.0);
        for j in 0..16 {
            let Some(t) = targets[j] else { continue };
            let w = weights[j];
            let node = self.model.joint_node(j);
            let p = self.kin.pos[node];
            self.model.point_jacobian(&self.kin, node, p, &mut self.jac);
            let r = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
            for c in 0..3 {
                let row = &self.jac[c * d..c * d + d];
                accumulate_row(row, w, r[c], &mut self.nz, &mut self.h, &mut self.g);
            }
        }
        for k in 0..MAX_FACINGS {
            let Some(f) = self.facings[k] else { continue };
            let r = self.facing_residual(&f);
            let (na, nb) = (self.model.joint_node(f.a), self.model.joint_node(f.b));
            let (pa, pb) = (self.kin.pos[na], self.kin.pos[nb]);
            // For one joint (`a == b`), `p_a` is the origin.
            let one = f.a == f.b;
            self.model
                .point_jacobian(&self.kin, nb, pb, &mut self.jac_b);
            if !one {
                self.model.point_jacobian(&self.kin, na, pa, &mut self.jac);
            }
            // The residual's gradient row, into the first row of `jac`.
            for a in 0..d {
                let mut v = 0.0;
                for c in 0..3 {
                    let ja = if one { 0.0 } else { self.jac[c * d + a] };
                    v += f.normal[c] * (self.jac_b[c * d + a] - ja);
                }
                self.jac[a] = v;
            }
            accumulate_row(
                &self.jac[..d],
                f.weight,
                r,
                &mut self.nz,
                &mut self.h,
                &mut self.g,
            );
        }
        for a in 0..d {
            let pw = self.prior_weight(a);
            self.h[a * d + a] += pw;
            self.g[a] += pw * (q[a] - q_prev[a]);
            if a >= ROOT_DOFS {
                let (r, dr) = self.limit_residual(a, q[a]);
                self.h[a * d + a] += dr * dr;
                self.g[a] += r * dr;
            }
        }
        for a in 0..d {
            for b in 0..a {
                self.h[a * d + b] = self.h[b * d + a];
            }
        }
    }

    /// Solves `(H + μ diag H) Δ = −g` into `step` by Cholesky; false if the damped
    /// matrix is not positive definite.
    fn damped_step(&mut self, mu: f64) -> bool {
        let d = self.model.dofs();
        self.factor.copy_from_slice(&self.h);
        for i in 0..d {
            let di = self.h[i * d + i];
            self.factor[i * d + i] = di + mu * di.max(1e-9);
        }
        let l = MatMut::from_column_major_slice_mut(&mut self.factor, d, d);
        let stack = MemStack::new(&mut self.mem);
        if cholesky_in_place(
            l,
            LltRegularization::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .is_err()
        {
            return false;
        }
        for i in 0..d {
            self.step[i] = -self.g[i];
        }
        let l = MatMut::from_column_major_slice_mut(&mut self.factor, d, d);
        let rhs = MatMut::from_column_major_slice_mut(&mut self.step, d, 1);
        let stack = MemStack::new(&mut self.mem);
        solve_in_place_with_conj(l.rb(), Conj::No, rhs, Par::Seq, stack);
        self.step.iter().all(|v| v.is_finite())
    }
}

/// Adds residual row `row` (weight `w`, residual `r`) to the upper triangle of `h`
/// and to `g`: `h[a][b] += w row[a] row[b]` for `b >= a`, `g[a] += w row[a] r`. Only
/// the non-zero columns (a limb's chain) are visited: the skipped terms are zeros,
/// whose sums would leave every entry as it is, so the result is the same bits.
#[inline]
fn accumulate_row(row: &[f64], w: f64, r: f64, nz: &mut Vec<usize>, h: &mut [f64], g: &mut [f64]) {
    let d = row.len();
    nz.clear();
    nz.extend((0..d).filter(|&a| row[a] != 0.0));
    for (i, &a) in nz.iter().enumerate() {
        let ja = row[a];
        g[a] += w * ja * r;
        let ha = &mut h[a * d..a * d + d];
        for &b in &nz[i..] {
            ha[b] += w * ja * row[b];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::joint::*;

    /// The paper's effectors: hands, elbows, feet, knees, head, pelvis, one spine joint.
    const EFFECTORS: [usize; 11] = [
        LEFT_HAND,
        RIGHT_HAND,
        LEFT_ELBOW,
        RIGHT_ELBOW,
        LEFT_FOOT,
        RIGHT_FOOT,
        LEFT_KNEE,
        RIGHT_KNEE,
        HEAD,
        PELVIS,
        SPINE,
    ];

    /// The sparse accumulation gives the dense loop's bits.
    #[test]
    fn sparse_rows_accumulate_like_dense_ones() {
        let mut next = rng(7);
        let d = 31;
        let (mut h, mut g) = (vec![0.0; d * d], vec![0.0; d]);
        let (mut h2, mut g2) = (vec![0.0; d * d], vec![0.0; d]);
        let mut nz = Vec::with_capacity(d);
        for _ in 0..40 {
            let row: Vec<f64> = (0..d)
                .map(|_| {
                    let v = 2.0 * next() - 1.0;
                    if v.abs() < 0.6 {
                        0.0
                    } else if v < -0.95 {
                        -0.0
                    } else {
                        v
                    }
                })
                .collect();
            let (w, r) = (next(), 2.0 * next() - 1.0);
            accumulate_row(&row, w, r, &mut nz, &mut h, &mut g);
            for a in 0..d {
                let ja = row[a];
                if ja == 0.0 {
                    continue;
                }
                g2[a] += w * ja * r;
                for b in a..d {
                    h2[a * d + b] += w * ja * row[b];
                }
            }
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&h), bits(&h2));
        assert_eq!(bits(&g), bits(&g2));
    }

    fn rng(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed | 1;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A random pose well inside the limits, the person 2.5 m away facing the camera.
    fn random_pose(m: &SkeletonModel, r: &mut impl FnMut() -> f64) -> Vec<f64> {
        let mut q = vec![0.0; m.dofs()];
        q[0] = 0.3 * (r() - 0.5);
        q[1] = 0.2 * (r() - 0.5);
        q[2] = 2.5 + 0.3 * (r() - 0.5);
        for j in 3..ROOT_DOFS {
            q[j] = 0.4 * (r() - 0.5);
        }
        for j in ROOT_DOFS..m.dofs() {
            let (lo, hi) = (m.lower()[j], m.upper()[j]);
            let mid = 0.5 * (lo + hi);
            q[j] = mid + 0.6 * (hi - lo) * (r() - 0.5);
        }
        q
    }

    fn targets_of(m: &SkeletonModel, q: &[f64], which: &[usize]) -> [Option<[f64; 3]>; 16] {
        let mut k = m.kinematics();
        m.forward(q, &mut k);
        let mut t = [None; 16];
        for &j in which {
            t[j] = Some(k.pos[m.joint_node(j)]);
        }
        t
    }

    /// The gradient of the normal equations (with facings, targets, prior and limit
    /// penalty) is half the objective's, by central differences.
    #[test]
    fn facing_gradient_matches_finite_differences() {
        let m = SkeletonModel::default_body();
        let mut s = IkSolver::new(m.clone(), IkConfig::default());
        let mut r = rng(7);
        for _ in 0..5 {
            let q = random_pose(&m, &mut r);
            let prev = random_pose(&m, &mut r);
            let t = targets_of(&m, &prev, &[HEAD, LEFT_HAND, SPINE]);
            let n = [r() - 0.5, r() - 0.5, -1.0];
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let n = [n[0] / l, n[1] / l, n[2] / l];
            s.set_facings([
                Some(Facing {
                    a: LEFT_SHOULDER,
                    b: RIGHT_SHOULDER,
                    normal: n,
                    weight: 1.5,
                    offset: 0.0,
                }),
                Some(Facing {
                    a: LEFT_HIP,
                    b: RIGHT_HIP,
                    normal: [0.0, 0.0, -1.0],
                    weight: 0.7,
                    offset: 0.0,
                }),
                Some(Facing {
                    a: PELVIS,
                    b: PELVIS,
                    normal: [0.1, -0.2, 0.97],
                    weight: 2.0,
                    offset: 2.4,
                }),
                Some(Facing {
                    a: LEFT_SHOULDER,
                    b: LEFT_SHOULDER,
                    normal: [0.05, -0.1, 0.99],
                    weight: 1.0,
                    offset: 2.3,
                }),
                Some(Facing {
                    a: RIGHT_SHOULDER,
                    b: RIGHT_SHOULDER,
                    normal: [-0.05, -0.1, 0.99],
                    weight: 1.5,
                    offset: 2.35,
                }),
            ]);
            let w = [1.0; 16];
            s.cost(&q, &prev, &t, &w);
            s.normal_equations(&q, &prev, &t, &w);
            let g = s.g.clone();
            for a in 0..m.dofs() {
                let h = 1e-6;
                let mut qp = q.clone();
                qp[a] += h;
                let mut qm = q.clone();
                qm[a] -= h;
                let fd = (s.cost(&qp, &prev, &t, &w).0 - s.cost(&qm, &prev, &t, &w).0) / (2.0 * h);
                assert!(
                    (0.5 * fd - g[a]).abs() < 1e-5 * (1.0 + g[a].abs()),
                    "dof {a}: {} vs {}",
                    0.5 * fd,
                    g[a]
                );
            }
            // And the fit turns the shoulders into the plane.
            let mut q2 = q.clone();
            s.set_facings([
                Some(Facing {
                    a: LEFT_SHOULDER,
                    b: RIGHT_SHOULDER,
                    normal: n,
                    weight: 100.0,
                    offset: 0.0,
                }),
                None,
                None,
                None,
                None,
            ]);
            s.solve(&t, &w, &q, &mut q2);
            assert!(s.facing_residual(&s.facings[0].unwrap()).abs() < 0.01);
        }
    }

    #[test]
    fn recovers_a_random_pose_from_exact_effectors() {
        let m = SkeletonModel::default_body();
        let cfg = IkConfig {
            max_iterations: 200,
            prior_angle: 1e-8,
            prior_position: 1e-8,
            limit_weight: 1e-6,
            ..IkConfig::default()
        };
        let mut s = IkSolver::new(m.clone(), cfg);
        let mut r = rng(99);
        for trial in 0..10 {
            let truth = random_pose(&m, &mut r);
            let t = targets_of(&m, &truth, &EFFECTORS);
            // Start from a perturbed version of the truth, as a warm start would be.
            let mut q: Vec<f64> = truth
                .iter()
                .enumerate()
                .map(|(j, v)| v + if j < 3 { 0.05 } else { 0.15 } * (r() - 0.5))
                .collect();
            let prior = q.clone();
            let rep = s.solve(&t, &[1.0; 16], &prior, &mut q);
            let mut k = m.kinematics();
            m.forward(&q, &mut k);
            for &j in &EFFECTORS {
                let p = k.pos[m.joint_node(j)];
                let e = t[j].unwrap();
                let err =
                    ((p[0] - e[0]).powi(2) + (p[1] - e[1]).powi(2) + (p[2] - e[2]).powi(2)).sqrt();
                assert!(
                    err < 1e-3,
                    "trial {trial}: joint {j} off by {err} m after {} iterations",
                    rep.iterations
                );
            }
        }
    }

    #[test]
    fn joint_limits_hold_for_unreachable_targets() {
        let m = SkeletonModel::default_body();
        let mut s = IkSolver::new(m.clone(), IkConfig::default());
        let q0 = {
            let mut q = vec![0.0; m.dofs()];
            q[2] = 2.5;
            q
        };
        let mut t = targets_of(&m, &q0, &EFFECTORS);
        // Hands behind the back and feet above the head.
        t[LEFT_HAND] = Some([-0.5, 0.0, 3.2]);
        t[RIGHT_HAND] = Some([0.5, 0.0, 3.2]);
        t[LEFT_FOOT] = Some([0.3, -1.5, 2.5]);
        let mut q = q0.clone();
        s.solve(&t, &[1.0; 16], &q0, &mut q);
        for j in ROOT_DOFS..m.dofs() {
            assert!(
                q[j] >= m.lower()[j] - 1e-12 && q[j] <= m.upper()[j] + 1e-12,
                "{} = {} outside [{}, {}]",
                m.dof_names()[j],
                q[j],
                m.lower()[j],
                m.upper()[j]
            );
        }
        assert!(q.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn missing_landmarks_stay_finite_and_near_the_prior() {
        let m = SkeletonModel::default_body();
        let mut s = IkSolver::new(m.clone(), IkConfig::default());
        let mut r = rng(7);
        let prior = random_pose(&m, &mut r);
        // Three effectors missing (left hand, left elbow, right foot); the rest move 2 cm.
        let present: Vec<usize> = EFFECTORS
            .iter()
            .copied()
            .filter(|&j| ![LEFT_HAND, LEFT_ELBOW, RIGHT_FOOT].contains(&j))
            .collect();
        let mut t = targets_of(&m, &prior, &present);
        for p in t.iter_mut().flatten() {
            p[0] += 0.02;
        }
        let mut q = prior.clone();
        let rep = s.solve(&t, &[1.0; 16], &prior, &mut q);
        assert!(q.iter().all(|v| v.is_finite()) && rep.cost.is_finite());
        let mut k0 = m.kinematics();
        let mut k1 = m.kinematics();
        m.forward(&prior, &mut k0);
        m.forward(&q, &mut k1);
        for j in [LEFT_HAND, LEFT_ELBOW, RIGHT_FOOT] {
            let (a, b) = (k0.pos[m.joint_node(j)], k1.pos[m.joint_node(j)]);
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            assert!(d < 0.06, "missing joint {j} moved {d} m from the prior");
        }
        // Nothing at all: the prior itself.
        let mut q2 = prior.clone();
        s.solve(&[None; 16], &[1.0; 16], &prior, &mut q2);
        assert!(q2.iter().zip(&prior).all(|(a, b)| (a - b).abs() < 1e-9));
        // NaN in the warm start is replaced by the prior.
        let mut q3 = prior.clone();
        q3[10] = f64::NAN;
        s.solve(&t, &[1.0; 16], &prior, &mut q3);
        assert!(q3.iter().all(|v| v.is_finite()));
    }
}
