//! Moments of 3D point sets and their principal axes, shared by the stages that
//! measure a piece's shape: the torso's normals ([`crate::landmarks::torso_normals`]),
//! an island's axis ([`crate::islands`]) and a limb's distal axis
//! ([`crate::occlusion`]).

/// A 3×3 symmetric matrix, rows of columns.
pub type Sym3 = [[f64; 3]; 3];

/// Count, sums and sums of products of 3D points, accumulated in `f64`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    /// Number of points.
    pub n: f64,
    /// Σx, Σy, Σz.
    pub sum: [f64; 3],
    /// Σxx, Σxy, Σxz, Σyy, Σyz, Σzz.
    pub prod: [f64; 6],
}

impl Moments {
    /// Adds one point.
    #[inline]
    pub fn add(&mut self, v: [f64; 3]) {
        self.n += 1.0;
        for (s, x) in self.sum.iter_mut().zip(v) {
            *s += x;
        }
        self.prod[0] += v[0] * v[0];
        self.prod[1] += v[0] * v[1];
        self.prod[2] += v[0] * v[2];
        self.prod[3] += v[1] * v[1];
        self.prod[4] += v[1] * v[2];
        self.prod[5] += v[2] * v[2];
    }

    /// The points' mean (NaN when there are none).
    pub fn mean(&self) -> [f64; 3] {
        self.sum.map(|s| s / self.n)
    }

    /// The points' covariance (divided by the count, NaN when there are none).
    pub fn covariance(&self) -> Sym3 {
        let m = self.mean();
        let c = |s: f64, i: usize, k: usize| s / self.n - m[i] * m[k];
        let p = &self.prod;
        [
            [c(p[0], 0, 0), c(p[1], 0, 1), c(p[2], 0, 2)],
            [c(p[1], 0, 1), c(p[3], 1, 1), c(p[4], 1, 2)],
            [c(p[2], 0, 2), c(p[4], 1, 2), c(p[5], 2, 2)],
        ]
    }
}

/// `m · v`.
#[inline]
pub fn apply(m: &Sym3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

/// The unit eigenvector of the largest eigenvalue of the positive semi-definite `cov`,
/// by 30 steps of power iteration from `start`, or `None` if the iteration vanishes
/// (a zero or non-finite matrix, or a start orthogonal to every eigenvector with a
/// non-zero eigenvalue). Its sign is that of the iteration; callers orient it.
pub fn principal_axis(cov: &Sym3, start: [f64; 3]) -> Option<[f64; 3]> {
    let mut u = start;
    for _ in 0..30 {
        let v = apply(cov, u);
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(l > 0.0) {
            return None;
        }
        u = [v[0] / l, v[1] / l, v[2] / l];
    }
    Some(u)
}

/// The points' variance along the unit vector `u`: `uᵀ · cov · u`.
pub fn variance_along(cov: &Sym3, u: [f64; 3]) -> f64 {
    let v = apply(cov, u);
    (0..3).map(|i| u[i] * v[i]).sum::<f64>()
}

/// The points' total variance: the trace of `cov`.
pub fn total_variance(cov: &Sym3) -> f64 {
    cov[0][0] + cov[1][1] + cov[2][2]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points spread along a known direction with a little spread across it.
    fn line(dir: [f64; 3], across: [f64; 3]) -> Moments {
        let mut m = Moments::default();
        for i in 0..200 {
            let t = i as f64 * 0.01 - 1.0;
            let s = ((i * 37) % 11) as f64 * 0.002 - 0.01;
            m.add([0, 1, 2].map(|d| 0.5 + t * dir[d] + s * across[d]));
        }
        m
    }

    #[test]
    fn the_covariance_is_the_two_pass_one() {
        let m = line([0.6, 0.8, 0.0], [0.0, 0.0, 1.0]);
        let mean = m.mean();
        let mut two_pass = [[0.0; 3]; 3];
        for i in 0..200 {
            let t = i as f64 * 0.01 - 1.0;
            let s = ((i * 37) % 11) as f64 * 0.002 - 0.01;
            let p = [0.5 + 0.6 * t, 0.5 + 0.8 * t, 0.5 + s];
            for r in 0..3 {
                for c in 0..3 {
                    two_pass[r][c] += (p[r] - mean[r]) * (p[c] - mean[c]) / 200.0;
                }
            }
        }
        let cov = m.covariance();
        for r in 0..3 {
            for c in 0..3 {
                assert!((cov[r][c] - two_pass[r][c]).abs() < 1e-12, "{r} {c}");
                assert_eq!(cov[r][c], cov[c][r]);
            }
        }
    }

    #[test]
    fn the_principal_axis_is_the_lines_direction() {
        let dir = [0.0, 0.6, -0.8];
        let cov = line(dir, [1.0, 0.0, 0.0]).covariance();
        let u = principal_axis(&cov, [1.0, 0.7, 0.3]).unwrap();
        let dot = (0..3).map(|i| u[i] * dir[i]).sum::<f64>();
        assert!(dot.abs() > 0.9999, "{u:?}");
        // Nearly all the spread is along it, almost none across.
        let total = total_variance(&cov);
        assert!(variance_along(&cov, u) > 0.99 * total);
        assert!(variance_along(&cov, [1.0, 0.0, 0.0]) < 0.01 * total);
        // It agrees with a full eigen-decomposition.
        let e = nalgebra::SymmetricEigen::new(nalgebra::Matrix3::from_fn(|r, c| cov[r][c]));
        let k = e.eigenvalues.imax();
        let v = e.eigenvectors.column(k);
        assert!((0..3).map(|i| u[i] * v[i]).sum::<f64>().abs() > 0.9999);
    }

    #[test]
    fn a_degenerate_set_has_no_axis() {
        assert_eq!(principal_axis(&[[0.0; 3]; 3], [1.0, 1.0, 1.0]), None);
        let nan = [[f64::NAN; 3]; 3];
        assert_eq!(principal_axis(&nan, [1.0, 1.0, 1.0]), None);
        assert!(Moments::default().covariance()[0][0].is_nan());
    }
}
