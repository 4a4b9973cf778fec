//! Horn–Schunck optical flow (used by the self-occlusion stage of Section 3.6).
//!
//! Single precision, Jacobi iterations over a region of interest, warm start from the
//! flow already in the buffers. The fast kernel sweeps rows with precomputed
//! derivative terms; [`reference::horn_schunck`] is the textbook version it is tested
//! against.

use crate::preprocess::Roi;

/// Settings of the flow.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct FlowConfig {
    /// Smoothness weight α, on intensities scaled to 0..1. Default 0.1 (α = 1 on that
    /// scale recovers almost none of a few-pixel motion).
    pub alpha: f32,
    /// Jacobi iterations per frame. Default 100.
    pub iterations: usize,
}

impl Default for FlowConfig {
    fn default() -> Self {
        FlowConfig {
            alpha: 0.1,
            iterations: 100,
        }
    }
}

/// Buffers of the flow: the field itself (warm start) and the per-pixel terms.
#[derive(Debug, Clone)]
pub struct Flow {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Horizontal flow, pixels per frame.
    pub u: Vec<f32>,
    /// Vertical flow, pixels per frame.
    pub v: Vec<f32>,
    ex: Vec<f32>,
    ey: Vec<f32>,
    et: Vec<f32>,
    inv: Vec<f32>,
    u2: Vec<f32>,
    v2: Vec<f32>,
}

impl Flow {
    /// Zero flow for `width × height` images.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        Flow {
            width,
            height,
            u: vec![0.0; n],
            v: vec![0.0; n],
            ex: vec![0.0; n],
            ey: vec![0.0; n],
            et: vec![0.0; n],
            inv: vec![0.0; n],
            u2: vec![0.0; n],
            v2: vec![0.0; n],
        }
    }
}

/// Horn and Schunck's derivative estimates at pixel `(x, y)`: averages of the first
/// differences over the 2×2×2 cube (clamped at the border).
#[inline]
fn derivatives(i0: &[f32], i1: &[f32], w: usize, h: usize, x: usize, y: usize) -> (f32, f32, f32) {
    let x1 = (x + 1).min(w - 1);
    let y1 = (y + 1).min(h - 1);
    let a = |img: &[f32], xx: usize, yy: usize| img[yy * w + xx];
    let ex = 0.25
        * ((a(i0, x1, y) - a(i0, x, y))
            + (a(i0, x1, y1) - a(i0, x, y1))
            + (a(i1, x1, y) - a(i1, x, y))
            + (a(i1, x1, y1) - a(i1, x, y1)));
    let ey = 0.25
        * ((a(i0, x, y1) - a(i0, x, y))
            + (a(i0, x1, y1) - a(i0, x1, y))
            + (a(i1, x, y1) - a(i1, x, y))
            + (a(i1, x1, y1) - a(i1, x1, y)));
    let et = 0.25
        * ((a(i1, x, y) - a(i0, x, y))
            + (a(i1, x1, y) - a(i0, x1, y))
            + (a(i1, x, y1) - a(i0, x, y1))
            + (a(i1, x1, y1) - a(i0, x1, y1)));
    (ex, ey, et)
}

/// The Laplacian-style neighbourhood average of Horn and Schunck (1/6 for the four
/// edge neighbours, 1/12 for the corners), over the region, clamped at its border.
#[inline]
fn average(f: &[f32], w: usize, roi: Roi, x: usize, y: usize) -> f32 {
    let xm = if x > roi.x0 { x - 1 } else { x };
    let xp = if x + 1 < roi.x1 { x + 1 } else { x };
    let ym = if y > roi.y0 { y - 1 } else { y };
    let yp = if y + 1 < roi.y1 { y + 1 } else { y };
    let g = |xx: usize, yy: usize| f[yy * w + xx];
    (g(xm, y) + g(xp, y) + g(x, ym) + g(x, yp)) * (1.0 / 6.0)
        + (g(xm, ym) + g(xp, ym) + g(xm, yp) + g(xp, yp)) * (1.0 / 12.0)
}

/// Horn–Schunck flow from `i0` to `i1` (intensities, `width × height`) inside `roi`,
/// starting from the flow in `flow` (warm start); pixels outside `roi` are untouched.
pub fn horn_schunck(config: &FlowConfig, i0: &[f32], i1: &[f32], roi: Roi, flow: &mut Flow) {
    let (w, h) = (flow.width, flow.height);
    if roi.is_empty() {
        return;
    }
    let a2 = config.alpha * config.alpha;
    for y in roi.y0..roi.y1 {
        for x in roi.x0..roi.x1 {
            let i = y * w + x;
            let (ex, ey, et) = derivatives(i0, i1, w, h, x, y);
            flow.ex[i] = ex;
            flow.ey[i] = ey;
            flow.et[i] = et;
            flow.inv[i] = 1.0 / (a2 + ex * ex + ey * ey);
        }
    }
    for _ in 0..config.iterations {
        for y in roi.y0..roi.y1 {
            for x in roi.x0..roi.x1 {
                let i = y * w + x;
                let ub = average(&flow.u, w, roi, x, y);
                let vb = average(&flow.v, w, roi, x, y);
                let (ex, ey) = (flow.ex[i], flow.ey[i]);
                let k = (ex * ub + ey * vb + flow.et[i]) * flow.inv[i];
                flow.u2[i] = ub - ex * k;
                flow.v2[i] = vb - ey * k;
            }
        }
        for y in roi.y0..roi.y1 {
            let r = y * w + roi.x0..y * w + roi.x1;
            flow.u[r.clone()].copy_from_slice(&flow.u2[r.clone()]);
            flow.v[r.clone()].copy_from_slice(&flow.v2[r]);
        }
    }
}

/// Plain reference implementations, for tests and benchmarks.
pub mod reference {
    /// Textbook Jacobi Horn–Schunck on the whole image (allocates), borders clamped.
    pub fn horn_schunck(
        alpha: f32,
        iterations: usize,
        i0: &[f32],
        i1: &[f32],
        w: usize,
        h: usize,
        u0: &[f32],
        v0: &[f32],
    ) -> (Vec<f32>, Vec<f32>) {
        let mut u = u0.to_vec();
        let mut v = v0.to_vec();
        let at = |img: &[f32], x: usize, y: usize| img[y.min(h - 1) * w + x.min(w - 1)];
        let mut d = vec![(0.0f32, 0.0f32, 0.0f32); w * h];
        for y in 0..h {
            for x in 0..w {
                let ex = 0.25
                    * ((at(i0, x + 1, y) - at(i0, x, y))
                        + (at(i0, x + 1, y + 1) - at(i0, x, y + 1))
                        + (at(i1, x + 1, y) - at(i1, x, y))
                        + (at(i1, x + 1, y + 1) - at(i1, x, y + 1)));
                let ey = 0.25
                    * ((at(i0, x, y + 1) - at(i0, x, y))
                        + (at(i0, x + 1, y + 1) - at(i0, x + 1, y))
                        + (at(i1, x, y + 1) - at(i1, x, y))
                        + (at(i1, x + 1, y + 1) - at(i1, x + 1, y)));
                let et = 0.25
                    * ((at(i1, x, y) - at(i0, x, y))
                        + (at(i1, x + 1, y) - at(i0, x + 1, y))
                        + (at(i1, x, y + 1) - at(i0, x, y + 1))
                        + (at(i1, x + 1, y + 1) - at(i0, x + 1, y + 1)));
                d[y * w + x] = (ex, ey, et);
            }
        }
        for _ in 0..iterations {
            let (pu, pv) = (u.clone(), v.clone());
            for y in 0..h {
                for x in 0..w {
                    let xm = x.saturating_sub(1);
                    let ym = y.saturating_sub(1);
                    let (xp, yp) = ((x + 1).min(w - 1), (y + 1).min(h - 1));
                    let avg = |f: &[f32]| {
                        (f[y * w + xm] + f[y * w + xp] + f[ym * w + x] + f[yp * w + x])
                            * (1.0 / 6.0)
                            + (f[ym * w + xm] + f[ym * w + xp] + f[yp * w + xm] + f[yp * w + xp])
                                * (1.0 / 12.0)
                    };
                    let (ub, vb) = (avg(&pu), avg(&pv));
                    let (ex, ey, et) = d[y * w + x];
                    let k = (ex * ub + ey * vb + et) / (alpha * alpha + ex * ex + ey * ey);
                    u[y * w + x] = ub - ex * k;
                    v[y * w + x] = vb - ey * k;
                }
            }
        }
        (u, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn texture(w: usize, h: usize, dx: f32, dy: f32) -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - dx, (i / w) as f32 - dy);
                0.5 + 0.2 * (x * 0.31).sin() * (y * 0.23).cos()
                    + 0.15 * (x * 0.11 + y * 0.17).sin()
                    + 0.1 * ((x - y) * 0.21).cos()
            })
            .collect()
    }

    proptest! {
        #[test]
        fn fast_kernel_matches_reference(w in 2usize..24, h in 2usize..20, seed in any::<u64>(), iters in 0usize..8) {
            let mut s = seed | 1;
            let mut rnd = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 40) as f32 / (1u64 << 24) as f32 };
            let i0: Vec<f32> = (0..w * h).map(|_| rnd()).collect();
            let i1: Vec<f32> = (0..w * h).map(|_| rnd()).collect();
            let u0: Vec<f32> = (0..w * h).map(|_| rnd() - 0.5).collect();
            let v0: Vec<f32> = (0..w * h).map(|_| rnd() - 0.5).collect();
            let cfg = FlowConfig { alpha: 0.1, iterations: iters };
            let mut f = Flow::new(w, h);
            f.u.copy_from_slice(&u0);
            f.v.copy_from_slice(&v0);
            horn_schunck(&cfg, &i0, &i1, Roi { x0: 0, y0: 0, x1: w, y1: h }, &mut f);
            let (u, v) = reference::horn_schunck(0.1, iters, &i0, &i1, w, h, &u0, &v0);
            for i in 0..w * h {
                prop_assert!((f.u[i] - u[i]).abs() <= 1e-5 * (1.0 + u[i].abs()), "u[{}] {} vs {}", i, f.u[i], u[i]);
                prop_assert!((f.v[i] - v[i]).abs() <= 1e-5 * (1.0 + v[i].abs()), "v[{}] {} vs {}", i, f.v[i], v[i]);
            }
        }
    }

    #[test]
    fn recovers_a_known_translation() {
        let (w, h) = (96, 80);
        let (dx, dy) = (0.8f32, -0.5f32);
        let i0 = texture(w, h, 0.0, 0.0);
        let i1 = texture(w, h, dx, dy);
        let mut f = Flow::new(w, h);
        horn_schunck(
            &FlowConfig {
                alpha: 0.1,
                iterations: 200,
            },
            &i0,
            &i1,
            Roi {
                x0: 0,
                y0: 0,
                x1: w,
                y1: h,
            },
            &mut f,
        );
        let mut epe = 0.0;
        let mut n = 0;
        for y in 10..h - 10 {
            for x in 10..w - 10 {
                let i = y * w + x;
                epe += ((f.u[i] - dx).powi(2) + (f.v[i] - dy).powi(2)).sqrt();
                n += 1;
            }
        }
        let epe = epe / n as f32;
        println!("mean end-point error {epe:.4} px");
        assert!(
            epe < 0.15,
            "mean end-point error {epe} px for a ({dx}, {dy}) px motion"
        );
    }
}
