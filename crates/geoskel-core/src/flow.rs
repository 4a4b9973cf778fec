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
    /// Smoothness weight α, on intensities scaled to 0..1. Default 0.05 (α = 1 on
    /// that scale recovers almost none of a few-pixel motion; 0.1 blurs a moving
    /// forearm into the still body behind it more).
    pub alpha: f32,
    /// Jacobi iterations per pyramid level. Default 10 (measured: on the 18
    /// synthetic self-occlusion sequences 5 to 40 give the same figures, the affine
    /// registration doing the fine work; 40 until session 22, when on the 32 real
    /// Kinect recordings the flow carried the lost feet too and 10 / 20 / 40 gave
    /// 122.6 / 120.8 / 118.7 mm; with the hands only carried, 5 / 10 / 15 / 20 / 30
    /// / 40 give 94.4 / 94.1 / 94.2 / 93.8 / 95.8 / 94.7 mm, and the synthetic
    /// self-occlusion table moves by at most 0.1 mm from 40 to 10).
    pub iterations: usize,
    /// Pyramid levels, coarse to fine, each half the size of the one below (1 = the
    /// full resolution only). Default 3: motions of up to about 10 pixels per frame.
    pub levels: usize,
    /// Width in pixels of the finest level on which the iterations run: levels
    /// wider than this get the flow of the next coarser one, upsampled (as the
    /// "finest scale" of OpenCV's DIS flow). 0 = iterate on every level down to the
    /// full resolution. Default 320: a 640×480 camera's flow is computed at
    /// 320×240, a 204×204 one's at full resolution. The flow only starts the affine
    /// registration of each limb half, which runs on the full-resolution images
    /// (measured: see the README's speed section).
    pub finest_width: usize,
    /// Start from the previous frame's flow when it was computed on the frame pair
    /// just before. Default true.
    pub warm_start: bool,
    /// Low-pass filter the flow components (5×5 binomial, as in the paper). Default
    /// false (measured: it widens the flow's blur across a limb's boundary and
    /// loses hands in occlusion; the inputs are low-pass filtered (3×3) either way).
    pub smooth: bool,
}

impl Default for FlowConfig {
    fn default() -> Self {
        FlowConfig {
            alpha: 0.05,
            iterations: 10,
            levels: 3,
            finest_width: 320,
            warm_start: true,
            smooth: false,
        }
    }
}

/// Buffers of the flow at one resolution: the field itself (warm start) and the
/// per-pixel terms.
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

/// Fills the per-pixel terms of the linearised brightness constancy around the flow
/// already in `flow` (the data term `ex·(u − u₀) + ey·(v − v₀) + et`). Row slices,
/// the region's last column and row clamped as in [`reference::derivatives`] (the same
/// operations in the same order: the same bits as [`reference::prepare`]); compiled
/// for AVX2 where the processor has it.
fn prepare(
    config: &FlowConfig,
    i0: &[f32],
    i1: &[f32],
    roi: Roi,
    linearise: bool,
    flow: &mut Flow,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { prepare_avx2(config, i0, i1, roi, linearise, flow) };
        return;
    }
    prepare_impl(config, i0, i1, roi, linearise, flow);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn prepare_avx2(
    config: &FlowConfig,
    i0: &[f32],
    i1: &[f32],
    roi: Roi,
    linearise: bool,
    flow: &mut Flow,
) {
    prepare_impl(config, i0, i1, roi, linearise, flow);
}

#[inline(always)]
fn prepare_impl(
    config: &FlowConfig,
    i0: &[f32],
    i1: &[f32],
    roi: Roi,
    linearise: bool,
    flow: &mut Flow,
) {
    if roi.is_empty() {
        return;
    }
    let w = flow.width;
    let a2 = config.alpha * config.alpha;
    let Flow {
        u,
        v,
        ex,
        ey,
        et,
        inv,
        ..
    } = flow;
    for y in roi.y0..roi.y1 {
        let y1 = (y + 1).min(roi.y1 - 1);
        let (c, d) = (y * w + roi.x0, y1 * w + roi.x0);
        let n = roi.x1 - roi.x0;
        // Columns x0 .. x1 − 1 read x + 1; the last column reads itself.
        let (a0, a1) = (&i0[c..c + n], &i0[d..d + n]);
        let (b0, b1) = (&i1[c..c + n], &i1[d..d + n]);
        let (u, v) = (&u[c..c + n], &v[c..c + n]);
        let (exr, eyr) = (&mut ex[c..c + n], &mut ey[c..c + n]);
        let (etr, invr) = (&mut et[c..c + n], &mut inv[c..c + n]);
        let term =
            |a00: f32, a10: f32, a01: f32, a11: f32, b00: f32, b10: f32, b01: f32, b11: f32| {
                let ex = 0.25 * ((a10 - a00) + (a11 - a01) + (b10 - b00) + (b11 - b01));
                let ey = 0.25 * ((a01 - a00) + (a11 - a10) + (b01 - b00) + (b11 - b10));
                let et = 0.25 * ((b00 - a00) + (b10 - a10) + (b01 - a01) + (b11 - a11));
                (ex, ey, et)
            };
        let mut put = |j: usize, (gx, gy, gt): (f32, f32, f32)| {
            exr[j] = gx;
            eyr[j] = gy;
            etr[j] = if linearise {
                gt - gx * u[j] - gy * v[j]
            } else {
                gt
            };
            invr[j] = 1.0 / (a2 + gx * gx + gy * gy);
        };
        for j in 0..n - 1 {
            let (a, b, c, d) = (a0[j], a0[j + 1], a1[j], a1[j + 1]);
            put(j, term(a, b, c, d, b0[j], b0[j + 1], b1[j], b1[j + 1]));
        }
        let j = n - 1;
        put(
            j,
            term(a0[j], a0[j], a1[j], a1[j], b0[j], b0[j], b1[j], b1[j]),
        );
    }
}

/// One Jacobi update of pixel `i` from the neighbourhood averages.
#[inline(always)]
fn update(flow_ex: f32, flow_ey: f32, et: f32, inv: f32, ub: f32, vb: f32) -> (f32, f32) {
    let k = (flow_ex * ub + flow_ey * vb + et) * inv;
    (ub - flow_ex * k, vb - flow_ey * k)
}

/// Jacobi iterations of Horn and Schunck's update over `roi`: the neighbourhood
/// average (1/6 for the four edge neighbours, 1/12 for the corners, clamped at the
/// region's border) minus the data term's correction. Interior pixels run on plain
/// row slices (vectorisable); the region's border takes the clamped path. The two
/// buffers of the field take turns as source and destination (no copy between
/// iterations). On x86-64 processors with AVX2 the same code runs compiled for it
/// (twice the lanes, the same IEEE operations: the same bits).
fn iterate(iterations: usize, roi: Roi, flow: &mut Flow) {
    iterate_from(iterations, roi, flow, INTERLEAVE_MIN_PX);
}

/// [`iterate`], interleaving the iterations in regions of at least `min_px` pixels.
fn iterate_from(iterations: usize, roi: Roi, flow: &mut Flow, min_px: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { iterate_avx2(iterations, roi, flow, min_px) };
        return;
    }
    iterate_impl(iterations, roi, flow, min_px);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn iterate_avx2(iterations: usize, roi: Roi, flow: &mut Flow, min_px: usize) {
    iterate_impl(iterations, roi, flow, min_px);
}

#[inline(always)]
fn iterate_impl(iterations: usize, roi: Roi, flow: &mut Flow, min_px: usize) {
    let w = flow.width;
    let Flow {
        u,
        v,
        ex,
        ey,
        et,
        inv,
        u2,
        v2,
        ..
    } = flow;
    let terms = [&ex[..], &ey[..], &et[..], &inv[..]];
    if roi.is_empty() {
        return;
    }
    // Several iterations per pass over the rows, each a row behind the one before:
    // row t of the first, row t − 1 of the second, ... (iteration s + 1 needs rows
    // t − s − 2 ..= t − s of iteration s, all done; iteration s never reads a row
    // that s + 2, writing the same buffer, has overwritten), so that the later
    // ones find their rows still in the L1 cache. The same values as iteration
    // after iteration.
    // (In a small region, whose buffers stay in the L2 cache, one sweep after
    // another: ToF's person box 1.18 → 1.30 ms interleaved.)
    let small = (roi.x1 - roi.x0) * (roi.y1 - roi.y0) < min_px;
    let mut left = iterations - iterations % 2;
    while small && left > 0 {
        sweep(w, roi, terms, (u, v), (u2, v2));
        sweep(w, roi, terms, (u2, v2), (u, v));
        left -= 2;
    }
    while left > 0 {
        let stages = if left >= 8 {
            8
        } else if left >= 4 {
            4
        } else {
            2
        };
        for t in roi.y0..roi.y1 + stages - 1 {
            for s in 0..stages {
                let Some(y) = t.checked_sub(s).filter(|&y| y >= roi.y0 && y < roi.y1) else {
                    continue;
                };
                if s % 2 == 0 {
                    sweep_row(w, roi, terms, (u, v), (u2, v2), y);
                } else {
                    sweep_row(w, roi, terms, (u2, v2), (u, v), y);
                }
            }
        }
        left -= stages;
    }
    if iterations % 2 == 1 {
        sweep(w, roi, terms, (u, v), (u2, v2));
        for y in roi.y0..roi.y1 {
            let r = y * w + roi.x0..y * w + roi.x1;
            u[r.clone()].copy_from_slice(&u2[r.clone()]);
            v[r.clone()].copy_from_slice(&v2[r]);
        }
    }
}

/// The region (pixels) from which [`iterate`] interleaves its iterations: about
/// 1 MB of the eight buffers' rows.
const INTERLEAVE_MIN_PX: usize = 32_768;

/// One Jacobi iteration from the field `(u, v)` into `(u2, v2)` over `roi`.
#[inline(always)]
fn sweep(
    w: usize,
    roi: Roi,
    terms: [&[f32]; 4],
    (u, v): (&[f32], &[f32]),
    (u2, v2): (&mut [f32], &mut [f32]),
) {
    for y in roi.y0..roi.y1 {
        sweep_row(w, roi, terms, (u, v), (&mut *u2, &mut *v2), y);
    }
}

/// Row `y` of one Jacobi iteration from `(u, v)` into `(u2, v2)` over `roi`.
#[inline(always)]
fn sweep_row(
    w: usize,
    roi: Roi,
    [ex, ey, et, inv]: [&[f32]; 4],
    (u, v): (&[f32], &[f32]),
    (u2, v2): (&mut [f32], &mut [f32]),
    y: usize,
) {
    {
        let ym = if y > roi.y0 { y - 1 } else { y };
        let yp = if y + 1 < roi.y1 { y + 1 } else { y };
        #[inline(always)]
        fn border(f: &[f32], w: usize, roi: Roi, x: usize, [ym, y, yp]: [usize; 3]) -> f32 {
            let xm = if x > roi.x0 { x - 1 } else { x };
            let xp = if x + 1 < roi.x1 { x + 1 } else { x };
            let g = |xx: usize, yy: usize| f[yy * w + xx];
            (g(xm, y) + g(xp, y) + g(x, ym) + g(x, yp)) * (1.0 / 6.0)
                + (g(xm, ym) + g(xp, ym) + g(xm, yp) + g(xp, yp)) * (1.0 / 12.0)
        }
        let rows = [ym, y, yp];
        let row = y * w;
        let edge_cols = if roi.x1 - roi.x0 >= 2 {
            [roi.x0, roi.x1 - 1]
        } else {
            [roi.x0, roi.x0]
        };
        for x in edge_cols {
            let i = row + x;
            let (ub, vb) = (border(u, w, roi, x, rows), border(v, w, roi, x, rows));
            let (a, b) = update(ex[i], ey[i], et[i], inv[i], ub, vb);
            u2[i] = a;
            v2[i] = b;
        }
        if roi.x1 - roi.x0 < 3 {
            return;
        }
        // Interior columns x0+1 .. x1-1.
        let (a, b) = (roi.x0 + 1, roi.x1 - 1);
        let n = b - a;
        let (um, uc, up) = (
            &u[ym * w + a - 1..],
            &u[row + a - 1..],
            &u[yp * w + a - 1..],
        );
        let (vm, vc, vp) = (
            &v[ym * w + a - 1..],
            &v[row + a - 1..],
            &v[yp * w + a - 1..],
        );
        let (um, uc, up) = (&um[..n + 2], &uc[..n + 2], &up[..n + 2]);
        let (vm, vc, vp) = (&vm[..n + 2], &vc[..n + 2], &vp[..n + 2]);
        let exr = &ex[row + a..row + b];
        let eyr = &ey[row + a..row + b];
        let etr = &et[row + a..row + b];
        let invr = &inv[row + a..row + b];
        let (u2r, v2r) = (&mut u2[row + a..row + b], &mut v2[row + a..row + b]);
        for k in 0..n {
            let ub = (uc[k] + uc[k + 2] + um[k + 1] + up[k + 1]) * (1.0 / 6.0)
                + (um[k] + um[k + 2] + up[k] + up[k + 2]) * (1.0 / 12.0);
            let vb = (vc[k] + vc[k + 2] + vm[k + 1] + vp[k + 1]) * (1.0 / 6.0)
                + (vm[k] + vm[k + 2] + vp[k] + vp[k + 2]) * (1.0 / 12.0);
            let (x, y) = update(exr[k], eyr[k], etr[k], invr[k], ub, vb);
            u2r[k] = x;
            v2r[k] = y;
        }
    }
}

/// Horn–Schunck flow from `i0` to `i1` (intensities, `width × height`) inside `roi`,
/// one resolution, starting from the flow in `flow` (warm start); pixels outside
/// `roi` are untouched. This is the textbook method (derivatives of the two images
/// as given); [`FlowPyramid`] adds warping and levels.
pub fn horn_schunck(config: &FlowConfig, i0: &[f32], i1: &[f32], roi: Roi, flow: &mut Flow) {
    if roi.is_empty() {
        return;
    }
    prepare(config, i0, i1, roi, false, flow);
    iterate(config.iterations, roi, flow);
}

/// One pyramid level: images, the image of frame 1 warped by the current flow, and
/// the flow buffers.
#[derive(Debug, Clone)]
struct Level {
    i0: Vec<f32>,
    i1: Vec<f32>,
    warped: Vec<f32>,
    flow: Flow,
}

/// Coarse-to-fine Horn–Schunck with warping: at each level, from the coarsest, frame
/// 1 is warped toward frame 0 by the flow so far and the linearised problem solved
/// for the whole flow; the result is doubled and carried to the next finer level.
/// Every buffer is sized at construction.
#[derive(Debug, Clone)]
pub struct FlowPyramid {
    width: usize,
    height: usize,
    levels: Vec<Level>,
    /// The region of the last flow (full resolution), for the warm start.
    last_roi: Roi,
    fresh: bool,
}

impl FlowPyramid {
    /// Buffers for `width × height` images and up to `max_levels` levels.
    pub fn new(width: usize, height: usize, max_levels: usize) -> Self {
        let mut levels = Vec::new();
        let (mut w, mut h) = (width, height);
        for _ in 0..max_levels.max(1) {
            let n = w * h;
            levels.push(Level {
                i0: vec![0.0; n],
                i1: vec![0.0; n],
                warped: vec![0.0; n],
                flow: Flow::new(w, h),
            });
            if w < 16 || h < 16 {
                break;
            }
            w = w.div_ceil(2);
            h = h.div_ceil(2);
        }
        FlowPyramid {
            width,
            height,
            levels,
            last_roi: Roi::default(),
            fresh: false,
        }
    }

    /// The full-resolution flow of the last [`FlowPyramid::compute`].
    pub fn field(&self) -> &Flow {
        &self.levels[0].flow
    }

    /// The two full-resolution images of the last [`FlowPyramid::compute`], low-pass
    /// filtered (valid inside its region).
    pub fn images(&self) -> (&[f32], &[f32]) {
        (&self.levels[0].i0, &self.levels[0].i1)
    }

    /// The region of the last [`FlowPyramid::compute`].
    pub fn region(&self) -> Roi {
        self.last_roi
    }

    /// Marks the last flow as stale (a frame went by without flow), so the next
    /// computation starts from zero.
    pub fn mark_stale(&mut self) {
        self.fresh = false;
    }

    /// Flow from `i0` to `i1` (full resolution, intensities in 0..1) inside `roi`;
    /// outside `roi` the field is zero.
    pub fn compute(&mut self, config: &FlowConfig, i0: &[f32], i1: &[f32], roi: Roi) {
        let (w, h) = (self.width, self.height);
        let roi = Roi {
            x0: roi.x0.min(w),
            y0: roi.y0.min(h),
            x1: roi.x1.min(w),
            y1: roi.y1.min(h),
        };
        let warm = config.warm_start && self.fresh;
        // Level 0: the inputs, low-pass filtered (3×3 binomial) against noise.
        {
            let l0 = &mut self.levels[0];
            smooth3(i0, w, roi, &mut l0.warped, &mut l0.i0);
            smooth3(i1, w, roi, &mut l0.warped, &mut l0.i1);
            let f = &mut l0.flow;
            let last = self.last_roi;
            if warm {
                // Keep last flow where it was computed, zero elsewhere.
                clear_outside(f, roi, last);
            }
            clear_outside(f, last, roi);
        }
        // Pyramid of images (and of the warm-start flow).
        let mut n_levels = 1;
        let mut rois = [Roi::default(); 8];
        rois[0] = roi;
        let max_levels = config.levels.clamp(1, self.levels.len().min(8));
        while n_levels < max_levels {
            let r = rois[n_levels - 1];
            let half = Roi {
                x0: r.x0 / 2,
                y0: r.y0 / 2,
                x1: r.x1.div_ceil(2),
                y1: r.y1.div_ceil(2),
            };
            if half.x1 - half.x0 < 8 || half.y1 - half.y0 < 8 {
                break;
            }
            let (lo, hi) = self.levels.split_at_mut(n_levels);
            let (src, dst) = (&lo[n_levels - 1], &mut hi[0]);
            let (sw, sh) = (src.flow.width, src.flow.height);
            let dw = dst.flow.width;
            downsample(&src.i0, sw, sh, r, half, dw, &mut dst.i0, 1.0);
            downsample(&src.i1, sw, sh, r, half, dw, &mut dst.i1, 1.0);
            if warm {
                downsample(&src.flow.u, sw, sh, r, half, dw, &mut dst.flow.u, 0.5);
                downsample(&src.flow.v, sw, sh, r, half, dw, &mut dst.flow.v, 0.5);
            }
            rois[n_levels] = half;
            n_levels += 1;
        }
        if !warm {
            let r = rois[n_levels - 1];
            let f = &mut self.levels[n_levels - 1].flow;
            for y in r.y0..r.y1 {
                f.u[y * f.width + r.x0..y * f.width + r.x1].fill(0.0);
                f.v[y * f.width + r.x0..y * f.width + r.x1].fill(0.0);
            }
        }
        // The finest level iterated on: the first no wider than `finest_width`
        // (the coarsest built, if none is).
        let finest = if config.finest_width == 0 {
            0
        } else {
            (0..n_levels)
                .find(|&l| self.levels[l].flow.width <= config.finest_width)
                .unwrap_or(n_levels - 1)
        };
        for l in (0..n_levels).rev() {
            let r = rois[l];
            if l + 1 < n_levels {
                let (lo, hi) = self.levels.split_at_mut(l + 1);
                upsample(&hi[0].flow, rois[l + 1], r, &mut lo[l].flow);
            }
            if l < finest {
                continue;
            }
            let lv = &mut self.levels[l];
            warp(&lv.i1, &lv.flow, r, &mut lv.warped);
            prepare(config, &lv.i0, &lv.warped, r, true, &mut lv.flow);
            iterate(config.iterations, r, &mut lv.flow);
        }
        if config.smooth {
            let f = &mut self.levels[0].flow;
            let Flow { u, v, u2, .. } = f;
            smooth5(u, w, roi, u2);
            smooth5(v, w, roi, u2);
        }
        self.last_roi = roi;
        self.fresh = true;
    }
}

/// Zeroes the flow inside `old` but outside `new` (so that the field is zero outside
/// the latest region), a row's spans at a time.
fn clear_outside(f: &mut Flow, old: Roi, new: Roi) {
    let w = f.width;
    for y in old.y0..old.y1 {
        let row = y * w;
        let mut zero = |a: usize, b: usize| {
            if a < b {
                f.u[row + a..row + b].fill(0.0);
                f.v[row + a..row + b].fill(0.0);
            }
        };
        if y < new.y0 || y >= new.y1 || new.is_empty() {
            zero(old.x0, old.x1);
        } else {
            zero(old.x0, old.x1.min(new.x0));
            zero(old.x0.max(new.x1), old.x1);
        }
    }
}

/// 2×2 mean of `src` (inside `r`) into `dst` (inside `half`), times `scale`.
#[allow(clippy::too_many_arguments)]
fn downsample(
    src: &[f32],
    sw: usize,
    _sh: usize,
    r: Roi,
    half: Roi,
    dw: usize,
    dst: &mut [f32],
    scale: f32,
) {
    for y in half.y0..half.y1 {
        let (ya, yb) = ((2 * y).max(r.y0), (2 * y + 1).min(r.y1 - 1));
        for x in half.x0..half.x1 {
            let (xa, xb) = ((2 * x).max(r.x0), (2 * x + 1).min(r.x1 - 1));
            let s = src[ya * sw + xa] + src[ya * sw + xb] + src[yb * sw + xa] + src[yb * sw + xb];
            dst[y * dw + x] = 0.25 * s * scale;
        }
    }
}

/// The coarse flow, doubled, onto the finer level (nearest coarse pixel).
fn upsample(coarse: &Flow, rc: Roi, r: Roi, fine: &mut Flow) {
    let (cw, fw) = (coarse.width, fine.width);
    for y in r.y0..r.y1 {
        let cy = (y / 2).clamp(rc.y0, rc.y1 - 1);
        let (cu, cv) = (&coarse.u[cy * cw..][..cw], &coarse.v[cy * cw..][..cw]);
        let span = y * fw + r.x0..y * fw + r.x1;
        let (fu, fv) = (&mut fine.u[span.clone()], &mut fine.v[span]);
        for (j, (a, b)) in fu.iter_mut().zip(fv.iter_mut()).enumerate() {
            let cx = ((r.x0 + j) / 2).clamp(rc.x0, rc.x1 - 1);
            *a = 2.0 * cu[cx];
            *b = 2.0 * cv[cx];
        }
    }
}

/// `out(x) = i1(x + flow(x))`, bilinear, sampling clamped to `r`. On x86-64 with
/// AVX2, eight pixels at a time with gathered samples: the same operations in the
/// same order as [`reference::warp`], so the same bits for every finite flow (a
/// NaN flow samples the region's corner instead of giving NaN).
fn warp(i1: &[f32], flow: &Flow, r: Roi, out: &mut [f32]) {
    if r.is_empty() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { warp_avx2(i1, flow, r, out) };
        return;
    }
    reference::warp(i1, flow, r, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn warp_avx2(i1: &[f32], flow: &Flow, r: Roi, out: &mut [f32]) {
    use std::arch::x86_64::*;
    let w = flow.width;
    // Every gathered index lies in the region (sampling is clamped to it).
    assert!(r.y1 * w <= i1.len() && r.y1 * w <= out.len() && r.y1 * w <= flow.u.len());
    assert!(r.y1 * w <= flow.v.len() && r.x1 <= w && r.y1 * w < i32::MAX as usize);
    let (xmax, ymax) = ((r.x1 - 1) as f32, (r.y1 - 1) as f32);
    let (lo_x, hi_x) = (_mm256_set1_ps(r.x0 as f32), _mm256_set1_ps(xmax));
    let (lo_y, hi_y) = (_mm256_set1_ps(r.y0 as f32), _mm256_set1_ps(ymax));
    let (last_x, last_y) = (
        _mm256_set1_epi32(r.x1 as i32 - 1),
        _mm256_set1_epi32(r.y1 as i32 - 1),
    );
    let (one_i, one) = (_mm256_set1_epi32(1), _mm256_set1_ps(1.0));
    let wv = _mm256_set1_epi32(w as i32);
    let lanes = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let base = i1.as_ptr();
    for y in r.y0..r.y1 {
        let yf = _mm256_set1_ps(y as f32);
        let mut x = r.x0;
        while x + 8 <= r.x1 {
            let i = y * w + x;
            // SAFETY: i + 8 ≤ y·w + x1 ≤ the buffers' length (asserted); the
            // gathered indices are those of pixels inside `r` (clamped), below
            // r.y1·w ≤ i1.len().
            unsafe {
                let xf = _mm256_add_ps(_mm256_set1_ps(x as f32), lanes);
                let u = _mm256_loadu_ps(flow.u.as_ptr().add(i));
                let v = _mm256_loadu_ps(flow.v.as_ptr().add(i));
                // `clamp`: below the low bound gives it, above the high one gives it.
                let sx = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(xf, u), lo_x), hi_x);
                let sy = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(yf, v), lo_y), hi_y);
                let x0 = _mm256_cvttps_epi32(sx);
                let y0 = _mm256_cvttps_epi32(sy);
                let ax = _mm256_sub_ps(sx, _mm256_cvtepi32_ps(x0));
                let ay = _mm256_sub_ps(sy, _mm256_cvtepi32_ps(y0));
                let x1 = _mm256_min_epi32(_mm256_add_epi32(x0, one_i), last_x);
                let y1 = _mm256_min_epi32(_mm256_add_epi32(y0, one_i), last_y);
                let (r0, r1) = (_mm256_mullo_epi32(y0, wv), _mm256_mullo_epi32(y1, wv));
                let g = |row: __m256i, col: __m256i| {
                    _mm256_i32gather_ps::<4>(base, _mm256_add_epi32(row, col))
                };
                let (bx, by) = (_mm256_sub_ps(one, ax), _mm256_sub_ps(one, ay));
                let top = _mm256_add_ps(_mm256_mul_ps(g(r0, x0), bx), _mm256_mul_ps(g(r0, x1), ax));
                let bot = _mm256_add_ps(_mm256_mul_ps(g(r1, x0), bx), _mm256_mul_ps(g(r1, x1), ax));
                let o = _mm256_add_ps(_mm256_mul_ps(top, by), _mm256_mul_ps(bot, ay));
                _mm256_storeu_ps(out.as_mut_ptr().add(i), o);
            }
            x += 8;
        }
        if x < r.x1 {
            let tail = Roi {
                x0: x,
                y0: y,
                x1: r.x1,
                y1: y + 1,
            };
            reference::warp_span(i1, flow, r, tail, out);
        }
    }
}

/// 3×3 binomial filter of `src` inside `r` into `dst` (`tmp` holds the row pass),
/// the region's border clamped: row slices, the same bits as
/// [`reference::smooth3`]; compiled for AVX2 where the processor has it.
fn smooth3(src: &[f32], w: usize, r: Roi, tmp: &mut [f32], dst: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { smooth3_avx2(src, w, r, tmp, dst) };
        return;
    }
    smooth3_impl(src, w, r, tmp, dst);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn smooth3_avx2(src: &[f32], w: usize, r: Roi, tmp: &mut [f32], dst: &mut [f32]) {
    smooth3_impl(src, w, r, tmp, dst);
}

#[inline(always)]
fn smooth3_impl(src: &[f32], w: usize, r: Roi, tmp: &mut [f32], dst: &mut [f32]) {
    if r.is_empty() {
        return;
    }
    let n = r.x1 - r.x0;
    let f = |a: f32, b: f32, c: f32| 0.25 * a + 0.5 * b + 0.25 * c;
    for y in r.y0..r.y1 {
        let o = y * w + r.x0;
        let (s, t) = (&src[o..o + n], &mut tmp[o..o + n]);
        if n == 1 {
            t[0] = f(s[0], s[0], s[0]);
            continue;
        }
        t[0] = f(s[0], s[0], s[1]);
        for j in 1..n - 1 {
            t[j] = f(s[j - 1], s[j], s[j + 1]);
        }
        t[n - 1] = f(s[n - 2], s[n - 1], s[n - 1]);
    }
    for y in r.y0..r.y1 {
        let ym = if y > r.y0 { y - 1 } else { y };
        let yp = if y + 1 < r.y1 { y + 1 } else { y };
        let (om, o, op) = (ym * w + r.x0, y * w + r.x0, yp * w + r.x0);
        let (a, b, c) = (&tmp[om..om + n], &tmp[o..o + n], &tmp[op..op + n]);
        let d = &mut dst[o..o + n];
        for j in 0..n {
            d[j] = f(a[j], b[j], c[j]);
        }
    }
}

/// 5×5 binomial low-pass of `f` inside `r`, in place (`tmp` holds the row pass).
fn smooth5(f: &mut [f32], w: usize, r: Roi, tmp: &mut [f32]) {
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    for y in r.y0..r.y1 {
        for x in r.x0..r.x1 {
            let mut s = 0.0;
            for (k, &c) in K.iter().enumerate() {
                let xx = (x as isize + k as isize - 2).clamp(r.x0 as isize, r.x1 as isize - 1);
                s += c * f[y * w + xx as usize];
            }
            tmp[y * w + x] = s;
        }
    }
    for y in r.y0..r.y1 {
        for x in r.x0..r.x1 {
            let mut s = 0.0;
            for (k, &c) in K.iter().enumerate() {
                let yy = (y as isize + k as isize - 2).clamp(r.y0 as isize, r.y1 as isize - 1);
                s += c * tmp[yy as usize * w + x];
            }
            f[y * w + x] = s;
        }
    }
}

/// An affine motion `x' = x + t + M (x − c)` of an image region about its centre
/// `c`: `[tx, m00, m01, ty, m10, m11]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    /// The parameters.
    pub p: [f32; 6],
    /// The centre the linear part acts about.
    pub c: [f32; 2],
}

impl Affine {
    /// The displacement of pixel `(x, y)`.
    #[inline]
    pub fn displacement(&self, x: f32, y: f32) -> (f32, f32) {
        let (dx, dy) = (x - self.c[0], y - self.c[1]);
        let p = &self.p;
        (p[0] + p[1] * dx + p[2] * dy, p[3] + p[4] * dx + p[5] * dy)
    }
}

/// Direct affine registration (Lucas–Kanade, Gauss–Newton with Huber weights) of
/// the pixels `inside(i)` of `roi` from `i0` to `i1`, starting from the translation
/// `init`: the motion of one rigid-looking part (a forearm and hand) from its own
/// pixels alone, where a dense flow's smoothness would blend it with the still body
/// behind. Returns `None` without enough pixels or texture, or when the fit does
/// not lower the residual.
pub fn affine_register(
    i0: &[f32],
    i1: &[f32],
    width: usize,
    roi: Roi,
    inside: impl Fn(usize) -> bool,
    init: (f32, f32),
    iterations: usize,
) -> Option<Affine> {
    affine_register_cost(i0, i1, width, roi, inside, init, iterations).map(|r| r.0)
}

/// [`affine_register`], also returning the final mean robust (Huber) residual, so
/// that fits from different starts can be compared.
pub fn affine_register_cost(
    i0: &[f32],
    i1: &[f32],
    width: usize,
    roi: Roi,
    inside: impl Fn(usize) -> bool,
    init: (f32, f32),
    iterations: usize,
) -> Option<(Affine, f64)> {
    let mut part = PartPixels::with_capacity(roi.area());
    part.gather(width, roi, roi, inside);
    affine_register_part(i0, i1, width, roi, &part, init, iterations)
}

/// The pixels of one part of an image region (a limb's half), gathered once in
/// raster order for [`affine_register_part`], which then visits only them (instead
/// of testing every pixel of the region in each of its passes). Capacity fixed at
/// construction (and kept by `clone`).
#[derive(Debug, Default)]
pub struct PartPixels {
    index: Vec<u32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    sum: [f64; 2],
    /// One past the largest pixel index gathered (0 when none).
    end: usize,
}

impl Clone for PartPixels {
    fn clone(&self) -> Self {
        // `Vec::clone` keeps only the length: a cloned tracker would allocate.
        let mut c = PartPixels::with_capacity(self.index.capacity());
        c.index.extend_from_slice(&self.index);
        c.xs.extend_from_slice(&self.xs);
        c.ys.extend_from_slice(&self.ys);
        c.sum = self.sum;
        c.end = self.end;
        c
    }
}

impl PartPixels {
    /// Room for `n` pixels (a frame's).
    pub fn with_capacity(n: usize) -> Self {
        PartPixels {
            index: Vec::with_capacity(n),
            xs: Vec::with_capacity(n),
            ys: Vec::with_capacity(n),
            sum: [0.0; 2],
            end: 0,
        }
    }

    /// Number of pixels gathered.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// True when none.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Gathers the pixels of `roi`'s interior (its one-pixel border left out) that
    /// lie inside `bounds` and are `inside`, in raster order.
    pub fn gather(&mut self, width: usize, roi: Roi, bounds: Roi, inside: impl Fn(usize) -> bool) {
        self.index.clear();
        self.xs.clear();
        self.ys.clear();
        self.sum = [0.0; 2];
        self.end = 0;
        if roi.x1 < roi.x0 + 3 || roi.y1 < roi.y0 + 3 {
            return;
        }
        let (x0, y0) = ((roi.x0 + 1).max(bounds.x0), (roi.y0 + 1).max(bounds.y0));
        let (x1, y1) = ((roi.x1 - 1).min(bounds.x1), (roi.y1 - 1).min(bounds.y1));
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * width + x;
                if inside(i) {
                    self.sum[0] += x as f64;
                    self.sum[1] += y as f64;
                    self.index.push(i as u32);
                    self.xs.push(x as f32);
                    self.ys.push(y as f32);
                    self.end = i + 1;
                }
            }
        }
    }
}

impl PartPixels {
    /// Keeps only the gathered pixels `(x, y)` for which `keep` holds, in their
    /// order: the same as gathering with that condition added.
    pub fn retain(&mut self, keep: impl Fn(usize, usize) -> bool) {
        let mut n = 0;
        self.sum = [0.0; 2];
        self.end = 0;
        for k in 0..self.index.len() {
            let (x, y) = (self.xs[k], self.ys[k]);
            if keep(x as usize, y as usize) {
                self.index[n] = self.index[k];
                self.xs[n] = x;
                self.ys[n] = y;
                self.sum[0] += x as f64;
                self.sum[1] += y as f64;
                self.end = self.index[n] as usize + 1;
                n += 1;
            }
        }
        self.index.truncate(n);
        self.xs.truncate(n);
        self.ys.truncate(n);
    }
}

/// [`affine_register_cost`] over the pixels of `part` (gathered from `roi`).
pub fn affine_register_part(
    i0: &[f32],
    i1: &[f32],
    width: usize,
    roi: Roi,
    part: &PartPixels,
    init: (f32, f32),
    iterations: usize,
) -> Option<(Affine, f64)> {
    let w = width;
    if roi.x1 < roi.x0 + 3 || roi.y1 < roi.y0 + 3 {
        return None;
    }
    let n = part.len();
    if n < 30 {
        return None;
    }
    let [cx, cy] = part.sum;
    let c = [(cx / n as f64) as f32, (cy / n as f64) as f32];
    let mut a = Affine {
        p: [init.0, 0.0, 0.0, init.1, 0.0, 0.0],
        c,
    };
    // Warped positions stay where the image and its central differences (±1 px)
    // can be sampled bilinearly: x + 1 ≤ x1 − 2.
    if roi.x1 < roi.x0 + 5 || roi.y1 < roi.y0 + 5 {
        return None;
    }
    let (xmax, ymax) = ((roi.x1 - 3) as f32, (roi.y1 - 3) as f32);
    let (xmin, ymin) = ((roi.x0 + 1) as f32, (roi.y0 + 1) as f32);
    let passes = Passes {
        part,
        i0,
        i1,
        width: w,
        bounds: [xmin, ymin, xmax, ymax],
    };
    let cost_of = |a: &Affine| -> (f64, usize) {
        let (cost, m) = passes.cost(a);
        (cost / m.max(1) as f64, m)
    };
    let (start_cost, _) = cost_of(&a);
    let mut cost = start_cost;
    for _ in 0..iterations {
        let (mut hm, g, m) = passes.normal(&a);
        if m < 30 {
            return None;
        }
        for p in 0..6 {
            for q in 0..p {
                hm[p][q] = hm[q][p];
            }
        }
        // Levenberg damping relative to the diagonal.
        let mut step = [0.0f64; 6];
        let mut improved = false;
        for lambda in [1e-3, 1e-1, 1.0] {
            let mut h = hm;
            for p in 0..6 {
                h[p][p] += lambda * hm[p][p] + 1e-9;
            }
            let Some(s) = solve6(h, g) else { continue };
            let mut trial = a;
            for p in 0..6 {
                trial.p[p] -= s[p] as f32;
            }
            let (tc, tm) = cost_of(&trial);
            if tm >= 30 && tc < cost {
                a = trial;
                cost = tc;
                step = s;
                improved = true;
                break;
            }
        }
        if !improved || step.iter().map(|v| v.abs()).fold(0.0, f64::max) < 1e-3 {
            break;
        }
    }
    if !(cost < start_cost) || a.p.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some((a, cost))
}

/// Huber's threshold of the registration's residuals (intensities in 0..1).
const HUBER: f32 = 0.03;

/// The two passes of [`affine_register_part`] over a part's pixels: the robust cost
/// and the Gauss–Newton normal equations at an affine motion. Each visits the pixels
/// whose warped position stays where the image and its central differences (±1 px)
/// can be sampled bilinearly (`bounds`: x and y from, x and y to). On x86-64 with
/// AVX2 the positions, samples and residuals of eight pixels are computed at once
/// (gathered samples, the same IEEE operations as the plain path, lane by lane), and
/// the sums taken four pixels at once into the four lanes of [`Lanes`], where the
/// plain path adds them one by one: the same bits as [`Passes::cost_plain`] and
/// [`Passes::normal_plain`].
struct Passes<'a> {
    part: &'a PartPixels,
    i0: &'a [f32],
    i1: &'a [f32],
    width: usize,
    bounds: [f32; 4],
}

/// The robust cost's term of one residual.
#[inline(always)]
fn huber_cost(r: f32) -> f64 {
    let r = r.abs();
    if r <= HUBER {
        0.5 * (r * r) as f64
    } else {
        (HUBER * (r - 0.5 * HUBER)) as f64
    }
}

/// The sums of the normal equations (upper triangle of `H` row by row, then `g`)
/// and of the cost, each in four lanes: pixel `k` of a part is added to lane
/// `k mod 4`, in the order of `k`, and the lanes are summed at the end, ((0 + 1) +
/// 2) + 3. The vector passes add four pixels at once; the plain ones one by one
/// into the same lanes: the same bits.
#[derive(Clone, Copy)]
struct Lanes<const N: usize> {
    sums: [[f64; 4]; N],
}

/// The normal equations' 21 + 6 sums.
type NormalLanes = Lanes<27>;

impl<const N: usize> Lanes<N> {
    fn new() -> Self {
        Lanes {
            sums: [[0.0; 4]; N],
        }
    }

    fn total(&self, e: usize) -> f64 {
        let l = &self.sums[e];
        ((l[0] + l[1]) + l[2]) + l[3]
    }
}

impl NormalLanes {
    /// `H` (upper triangle) and `g`.
    fn finish(&self) -> ([[f64; 6]; 6], [f64; 6]) {
        let (mut hm, mut g) = ([[0.0f64; 6]; 6], [0.0f64; 6]);
        let mut e = 0;
        for p in 0..6 {
            for q in p..6 {
                hm[p][q] = self.total(e);
                e += 1;
            }
        }
        for (p, gp) in g.iter_mut().enumerate() {
            *gp = self.total(21 + p);
        }
        (hm, g)
    }
}

/// The Huber weight of a residual.
#[inline(always)]
fn huber_weight(r: f32) -> f64 {
    if r.abs() <= HUBER {
        1.0
    } else {
        (HUBER / r.abs()) as f64
    }
}

/// Adds one pixel's Jacobian row (from the gradient `gx, gy` at offset `ux, uy`
/// from the centre) and residual `r` to lane `l` of the normal equations,
/// Huber-weighted.
#[inline(always)]
fn accumulate(acc: &mut NormalLanes, l: usize, [gx, gy, ux, uy]: [f32; 4], r: f32) {
    let j = [gx, gx * ux, gx * uy, gy, gy * ux, gy * uy].map(|v| v as f64);
    let wgt = huber_weight(r);
    let mut e = 0;
    for p in 0..6 {
        let wj = wgt * j[p];
        for q in p..6 {
            acc.sums[e][l] += wj * j[q];
            e += 1;
        }
    }
    for p in 0..6 {
        acc.sums[21 + p][l] += (wgt * j[p]) * r as f64;
    }
}

impl Passes<'_> {
    /// Bilinear sample of `img` at a position inside the bounds (non-negative:
    /// truncation is the floor).
    #[inline(always)]
    fn sample(&self, img: &[f32], sx: f32, sy: f32) -> f32 {
        let w = self.width;
        let (x0, y0) = (sx as usize, sy as usize);
        let (ax, ay) = (sx - x0 as f32, sy - y0 as f32);
        let t = img[y0 * w + x0] * (1.0 - ax) + img[y0 * w + x0 + 1] * ax;
        let b = img[(y0 + 1) * w + x0] * (1.0 - ax) + img[(y0 + 1) * w + x0 + 1] * ax;
        t * (1.0 - ay) + b * ay
    }

    /// Calls `f(k, x, y, sx, sy)` for pixel `k` of the part if its warped position
    /// `(sx, sy)` lies within the bounds.
    #[inline(always)]
    fn visit(&self, a: &Affine, k: usize, mut f: impl FnMut(usize, f32, f32, f32, f32)) {
        let [xmin, ymin, xmax, ymax] = self.bounds;
        let (xf, yf) = (self.part.xs[k], self.part.ys[k]);
        let (dx, dy) = a.displacement(xf, yf);
        let (sx, sy) = (xf + dx, yf + dy);
        if sx >= xmin && sy >= ymin && sx <= xmax && sy <= ymax {
            f(self.part.index[k] as usize, xf, yf, sx, sy);
        }
    }

    /// The residual of the pixel `i` of frame 0 at `(sx, sy)` in frame 1.
    #[inline(always)]
    fn residual(&self, i: usize, sx: f32, sy: f32) -> f32 {
        self.sample(self.i1, sx, sy) - self.i0[i]
    }

    /// Gradient of frame 1 at `(sx, sy)` (central differences of samples).
    #[inline(always)]
    fn gradient(&self, sx: f32, sy: f32) -> (f32, f32) {
        let gx = 0.5 * (self.sample(self.i1, sx + 1.0, sy) - self.sample(self.i1, sx - 1.0, sy));
        let gy = 0.5 * (self.sample(self.i1, sx, sy + 1.0) - self.sample(self.i1, sx, sy - 1.0));
        (gx, gy)
    }

    /// Sum of the robust cost over the pixels visited, and their number.
    fn cost(&self, a: &Affine) -> (f64, usize) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.cost_avx2(a) };
        }
        let mut acc = Lanes::<1>::new();
        let m = self.cost_plain(a, 0, &mut acc);
        (acc.total(0), m)
    }

    /// [`Passes::cost`] pixel by pixel, from the part's pixel `from` on, into the
    /// lanes; returns the number of pixels visited.
    fn cost_plain(&self, a: &Affine, from: usize, acc: &mut Lanes<1>) -> usize {
        let mut m = 0usize;
        for k in from..self.part.len() {
            self.visit(a, k, |i, _, _, sx, sy| {
                acc.sums[0][k % 4] += huber_cost(self.residual(i, sx, sy));
                m += 1;
            });
        }
        m
    }

    /// The normal equations (upper triangle of `H`, and `g`) over the pixels
    /// visited, and their number.
    fn normal(&self, a: &Affine) -> ([[f64; 6]; 6], [f64; 6], usize) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.normal_avx2(a) };
        }
        let mut acc = NormalLanes::new();
        let m = self.normal_plain(a, 0, &mut acc);
        let (hm, g) = acc.finish();
        (hm, g, m)
    }

    /// [`Passes::normal`] pixel by pixel, from the part's pixel `from` on, into the
    /// lanes; returns the number of pixels visited.
    fn normal_plain(&self, a: &Affine, from: usize, acc: &mut NormalLanes) -> usize {
        let mut m = 0;
        let c = a.c;
        for k in from..self.part.len() {
            self.visit(a, k, |i, x, y, sx, sy| {
                let r = self.residual(i, sx, sy);
                let (gx, gy) = self.gradient(sx, sy);
                accumulate(acc, k % 4, [gx, gy, x - c[0], y - c[1]], r);
                m += 1;
            });
        }
        m
    }

    /// The positions of pixels `k .. k + 8`, warped by `a`, and the lanes whose
    /// position lies within the bounds.
    ///
    /// # Safety
    /// AVX2; `k + 8` at most the part's length.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn positions8(
        &self,
        a: &Affine,
        k: usize,
    ) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256, i32) {
        use std::arch::x86_64::*;
        let [xmin, ymin, xmax, ymax] = self.bounds;
        let p = &a.p;
        // SAFETY: k + 8 ≤ len (the caller's contract).
        let (xf, yf) = unsafe {
            (
                _mm256_loadu_ps(self.part.xs.as_ptr().add(k)),
                _mm256_loadu_ps(self.part.ys.as_ptr().add(k)),
            )
        };
        let s = _mm256_set1_ps;
        let dx = _mm256_sub_ps(xf, s(a.c[0]));
        let dy = _mm256_sub_ps(yf, s(a.c[1]));
        // (p0 + p1 dx) + p2 dy, as `Affine::displacement` evaluates it.
        let mx = _mm256_add_ps(
            _mm256_add_ps(s(p[0]), _mm256_mul_ps(s(p[1]), dx)),
            _mm256_mul_ps(s(p[2]), dy),
        );
        let my = _mm256_add_ps(
            _mm256_add_ps(s(p[3]), _mm256_mul_ps(s(p[4]), dx)),
            _mm256_mul_ps(s(p[5]), dy),
        );
        let (sx, sy) = (_mm256_add_ps(xf, mx), _mm256_add_ps(yf, my));
        let inside = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(sx, s(xmin)),
                _mm256_cmp_ps::<_CMP_GE_OQ>(sy, s(ymin)),
            ),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LE_OQ>(sx, s(xmax)),
                _mm256_cmp_ps::<_CMP_LE_OQ>(sy, s(ymax)),
            ),
        );
        (sx, sy, _mm256_movemask_ps(inside))
    }

    /// Bilinear samples of `img` at eight positions; lanes off `mask` (all bits
    /// set where on) read pixel 0 instead and are to be ignored.
    ///
    /// # Safety
    /// AVX2; the positions of the lanes on `mask` lie within the bounds, and `img`
    /// holds at least `width + 2` values.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn sample8(
        &self,
        img: &[f32],
        sx: std::arch::x86_64::__m256,
        sy: std::arch::x86_64::__m256,
        mask: std::arch::x86_64::__m256i,
    ) -> std::arch::x86_64::__m256 {
        use std::arch::x86_64::*;
        let x0 = _mm256_cvttps_epi32(sx);
        let y0 = _mm256_cvttps_epi32(sy);
        let ax = _mm256_sub_ps(sx, _mm256_cvtepi32_ps(x0));
        let ay = _mm256_sub_ps(sy, _mm256_cvtepi32_ps(y0));
        let w = _mm256_set1_epi32(self.width as i32);
        let one = _mm256_set1_epi32(1);
        let i00 = _mm256_and_si256(_mm256_add_epi32(_mm256_mullo_epi32(y0, w), x0), mask);
        let i10 = _mm256_add_epi32(i00, one);
        let i01 = _mm256_add_epi32(i00, w);
        let i11 = _mm256_add_epi32(i01, one);
        let base = img.as_ptr();
        // SAFETY: lanes on the mask index pixels of the bounds' neighbourhood,
        // inside the image (the registration's region); lanes off it index 0, 1,
        // w and w + 1 (the caller's contract).
        let (g00, g10, g01, g11) = unsafe {
            (
                _mm256_i32gather_ps::<4>(base, i00),
                _mm256_i32gather_ps::<4>(base, i10),
                _mm256_i32gather_ps::<4>(base, i01),
                _mm256_i32gather_ps::<4>(base, i11),
            )
        };
        let one_f = _mm256_set1_ps(1.0);
        let bx = _mm256_sub_ps(one_f, ax);
        let t = _mm256_add_ps(_mm256_mul_ps(g00, bx), _mm256_mul_ps(g10, ax));
        let b = _mm256_add_ps(_mm256_mul_ps(g01, bx), _mm256_mul_ps(g11, ax));
        _mm256_add_ps(
            _mm256_mul_ps(t, _mm256_sub_ps(one_f, ay)),
            _mm256_mul_ps(b, ay),
        )
    }

    /// The lanes of `bits` (a movemask) as a vector mask.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    fn lane_mask(bits: i32) -> std::arch::x86_64::__m256i {
        use std::arch::x86_64::*;
        let lanes = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(bits), lanes), lanes)
    }

    /// The residuals of pixels `k .. k + 8` at positions `sx, sy` (lanes on `mask`).
    ///
    /// # Safety
    /// As [`Passes::sample8`], and `k + 8` at most the part's length.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn residual8(
        &self,
        k: usize,
        sx: std::arch::x86_64::__m256,
        sy: std::arch::x86_64::__m256,
        mask: std::arch::x86_64::__m256i,
    ) -> std::arch::x86_64::__m256 {
        use std::arch::x86_64::*;
        // SAFETY: k + 8 ≤ len; the part's indices are pixels of the image, and
        // lanes off the mask read pixel 0 (the caller's contract).
        unsafe {
            let idx = _mm256_and_si256(
                _mm256_loadu_si256(self.part.index.as_ptr().add(k) as *const __m256i),
                mask,
            );
            let v0 = _mm256_i32gather_ps::<4>(self.i0.as_ptr(), idx);
            _mm256_sub_ps(self.sample8(self.i1, sx, sy, mask), v0)
        }
    }

    /// [`Passes::cost`] eight pixels at a time.
    ///
    /// # Safety
    /// AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn cost_avx2(&self, a: &Affine) -> (f64, usize) {
        use std::arch::x86_64::*;
        let n = self.part.len();
        self.check();
        let mut m = 0usize;
        let mut k = 0;
        let mut acc = _mm256_setzero_pd();
        let huber = _mm256_set1_ps(HUBER);
        let half_huber = _mm256_set1_ps(0.5 * HUBER);
        let half = _mm256_set1_pd(0.5);
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
        while k + 8 <= n {
            // SAFETY: k + 8 ≤ n; sampled lanes lie within the bounds (`check`).
            unsafe {
                let (sx, sy, bits) = self.positions8(a, k);
                if bits != 0 {
                    let mask = Self::lane_mask(bits);
                    let r = _mm256_and_ps(self.residual8(k, sx, sy, mask), abs_mask);
                    // `huber_cost` lane by lane: half the square (the square in
                    // f32, the half in f64) or the linear part (in f32); lanes off
                    // the mask add zero.
                    let quad = _mm256_cmp_ps::<_CMP_LE_OQ>(r, huber);
                    let on = _mm256_castsi256_ps(mask);
                    let sq = _mm256_and_ps(_mm256_and_ps(_mm256_mul_ps(r, r), quad), on);
                    let lin = _mm256_mul_ps(huber, _mm256_sub_ps(r, half_huber));
                    let lin = _mm256_and_ps(_mm256_andnot_ps(quad, lin), on);
                    let lo = |v: __m256| _mm256_cvtps_pd(_mm256_castps256_ps128(v));
                    let hi = |v: __m256| _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v));
                    // One of the two terms is zero in each lane.
                    let c0 = _mm256_add_pd(_mm256_mul_pd(half, lo(sq)), lo(lin));
                    let c1 = _mm256_add_pd(_mm256_mul_pd(half, hi(sq)), hi(lin));
                    // Pixels k .. k + 4, then k + 4 .. k + 8: lane k mod 4 in order.
                    acc = _mm256_add_pd(_mm256_add_pd(acc, c0), c1);
                    m += bits.count_ones() as usize;
                }
            }
            k += 8;
        }
        let mut lanes = Lanes::<1>::new();
        // SAFETY: four f64 into a [f64; 4].
        unsafe { _mm256_storeu_pd(lanes.sums[0].as_mut_ptr(), acc) };
        m += self.cost_plain(a, k, &mut lanes);
        (lanes.total(0), m)
    }

    /// [`Passes::normal`] eight pixels at a time.
    ///
    /// # Safety
    /// AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn normal_avx2(&self, a: &Affine) -> ([[f64; 6]; 6], [f64; 6], usize) {
        use std::arch::x86_64::*;
        let n = self.part.len();
        self.check();
        let mut acc = [_mm256_setzero_pd(); 27];
        let mut m = 0usize;
        let mut k = 0;
        let c = a.c;
        let half = _mm256_set1_ps(0.5);
        let one = _mm256_set1_ps(1.0);
        let huber = _mm256_set1_ps(HUBER);
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
        let (cx, cy) = (_mm256_set1_ps(c[0]), _mm256_set1_ps(c[1]));
        while k + 8 <= n {
            // SAFETY: k + 8 ≤ n; sampled lanes lie within the bounds (`check`),
            // and so do their neighbours ±1 px.
            unsafe {
                let (sx, sy, bits) = self.positions8(a, k);
                if bits != 0 {
                    let mask = Self::lane_mask(bits);
                    let on = _mm256_castsi256_ps(mask);
                    let r = _mm256_and_ps(self.residual8(k, sx, sy, mask), on);
                    let s = |x, y| self.sample8(self.i1, x, y, mask);
                    let ddx =
                        _mm256_sub_ps(s(_mm256_add_ps(sx, one), sy), s(_mm256_sub_ps(sx, one), sy));
                    let ddy =
                        _mm256_sub_ps(s(sx, _mm256_add_ps(sy, one)), s(sx, _mm256_sub_ps(sy, one)));
                    let gx = _mm256_and_ps(_mm256_mul_ps(half, ddx), on);
                    let gy = _mm256_and_ps(_mm256_mul_ps(half, ddy), on);
                    let ux = _mm256_sub_ps(_mm256_loadu_ps(self.part.xs.as_ptr().add(k)), cx);
                    let uy = _mm256_sub_ps(_mm256_loadu_ps(self.part.ys.as_ptr().add(k)), cy);
                    let j = [
                        gx,
                        _mm256_mul_ps(gx, ux),
                        _mm256_mul_ps(gx, uy),
                        gy,
                        _mm256_mul_ps(gy, ux),
                        _mm256_mul_ps(gy, uy),
                    ];
                    // The Huber weight: 1, or HUBER / |r| (in f32); zero off the
                    // mask.
                    let ar = _mm256_and_ps(r, abs_mask);
                    let quad = _mm256_cmp_ps::<_CMP_LE_OQ>(ar, huber);
                    let wgt = _mm256_blendv_ps(_mm256_div_ps(huber, ar), one, quad);
                    let wgt = _mm256_and_ps(wgt, on);
                    let lo = |v: __m256| _mm256_cvtps_pd(_mm256_castps256_ps128(v));
                    let hi = |v: __m256| _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v));
                    // Pixels k .. k + 4, then k + 4 .. k + 8: lane k mod 4 in order.
                    for half_of in [lo, hi] {
                        let jd = j.map(half_of);
                        let (w, rd) = (half_of(wgt), half_of(r));
                        let mut e = 0;
                        for p in 0..6 {
                            let wj = _mm256_mul_pd(w, jd[p]);
                            for q in p..6 {
                                acc[e] = _mm256_add_pd(acc[e], _mm256_mul_pd(wj, jd[q]));
                                e += 1;
                            }
                        }
                        for p in 0..6 {
                            let wj = _mm256_mul_pd(w, jd[p]);
                            acc[21 + p] = _mm256_add_pd(acc[21 + p], _mm256_mul_pd(wj, rd));
                        }
                    }
                    m += bits.count_ones() as usize;
                }
            }
            k += 8;
        }
        let mut lanes = NormalLanes::new();
        for (e, v) in acc.iter().enumerate() {
            // SAFETY: four f64 into a [f64; 4].
            unsafe { _mm256_storeu_pd(lanes.sums[e].as_mut_ptr(), *v) };
        }
        m += self.normal_plain(a, k, &mut lanes);
        let (hm, g) = lanes.finish();
        (hm, g, m)
    }

    /// What the vector passes rely on: the bounds' neighbourhood (±1 px, and the
    /// bilinear sample's +1) inside both images, and indices that fit in `i32`.
    fn check(&self) {
        let [xmin, ymin, xmax, ymax] = self.bounds;
        let w = self.width;
        assert!(xmin >= 1.0 && ymin >= 1.0 && xmax >= xmin && ymax >= ymin);
        let last = (ymax as usize + 2) * w + xmax as usize + 2;
        assert!(last < self.i0.len() && last < self.i1.len() && last < i32::MAX as usize);
        assert!(
            self.part.xs.len() == self.part.index.len()
                && self.part.ys.len() == self.part.index.len()
        );
        assert!(self.part.end <= self.i0.len());
    }
}

/// Solves the symmetric positive definite 6×6 system `h x = g` (Cholesky).
fn solve6(mut h: [[f64; 6]; 6], g: [f64; 6]) -> Option<[f64; 6]> {
    for j in 0..6 {
        let mut d = h[j][j];
        for k in 0..j {
            d -= h[j][k] * h[j][k];
        }
        if !(d > 0.0) {
            return None;
        }
        let d = d.sqrt();
        h[j][j] = d;
        for i in j + 1..6 {
            let mut s = h[i][j];
            for k in 0..j {
                s -= h[i][k] * h[j][k];
            }
            h[i][j] = s / d;
        }
    }
    let mut y = [0.0; 6];
    for i in 0..6 {
        let mut s = g[i];
        for k in 0..i {
            s -= h[i][k] * y[k];
        }
        y[i] = s / h[i][i];
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in i + 1..6 {
            s -= h[k][i] * x[k];
        }
        x[i] = s / h[i][i];
    }
    Some(x)
}

/// Plain reference implementations, for tests and benchmarks.
pub mod reference {
    /// [`super::warp`] pixel by pixel: `out(x) = i1(x + flow(x))`, bilinear,
    /// sampling clamped to `r`.
    pub fn warp(i1: &[f32], flow: &super::Flow, r: super::Roi, out: &mut [f32]) {
        warp_span(i1, flow, r, r, out);
    }

    /// [`warp`] of the pixels of `span` (inside `r`), sampling clamped to `r`.
    pub(super) fn warp_span(
        i1: &[f32],
        flow: &super::Flow,
        r: super::Roi,
        span: super::Roi,
        out: &mut [f32],
    ) {
        let w = flow.width;
        let (xmax, ymax) = ((r.x1 - 1) as f32, (r.y1 - 1) as f32);
        for y in span.y0..span.y1 {
            for x in span.x0..span.x1 {
                let i = y * w + x;
                let sx = (x as f32 + flow.u[i]).clamp(r.x0 as f32, xmax);
                let sy = (y as f32 + flow.v[i]).clamp(r.y0 as f32, ymax);
                // Non-negative (clamped to the region): truncation is the floor, one
                // instruction where `floor` is a library call without SSE4.1.
                let (x0, y0) = (sx as usize, sy as usize);
                let (ax, ay) = (sx - x0 as f32, sy - y0 as f32);
                let (x1, y1) = ((x0 + 1).min(r.x1 - 1), (y0 + 1).min(r.y1 - 1));
                let top = i1[y0 * w + x0] * (1.0 - ax) + i1[y0 * w + x1] * ax;
                let bot = i1[y1 * w + x0] * (1.0 - ax) + i1[y1 * w + x1] * ax;
                out[i] = top * (1.0 - ay) + bot * ay;
            }
        }
    }

    /// Horn and Schunck's derivative estimates at pixel `(x, y)`: averages of the first
    /// differences over the 2×2×2 cube (clamped at the region's border).
    #[inline]
    pub fn derivatives(
        i0: &[f32],
        i1: &[f32],
        w: usize,
        roi: super::Roi,
        x: usize,
        y: usize,
    ) -> (f32, f32, f32) {
        let x1 = (x + 1).min(roi.x1 - 1);
        let y1 = (y + 1).min(roi.y1 - 1);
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

    /// [`super::smooth3`] pixel by pixel: 3×3 binomial filter of `src` inside `r` into `dst` (`tmp` holds the row pass).
    pub fn smooth3(src: &[f32], w: usize, r: super::Roi, tmp: &mut [f32], dst: &mut [f32]) {
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let xm = if x > r.x0 { x - 1 } else { x };
                let xp = if x + 1 < r.x1 { x + 1 } else { x };
                tmp[y * w + x] =
                    0.25 * src[y * w + xm] + 0.5 * src[y * w + x] + 0.25 * src[y * w + xp];
            }
        }
        for y in r.y0..r.y1 {
            let ym = if y > r.y0 { y - 1 } else { y };
            let yp = if y + 1 < r.y1 { y + 1 } else { y };
            for x in r.x0..r.x1 {
                dst[y * w + x] =
                    0.25 * tmp[ym * w + x] + 0.5 * tmp[y * w + x] + 0.25 * tmp[yp * w + x];
            }
        }
    }

    /// [`super::prepare`] pixel by pixel (the terms of of the linearised brightness constancy around the flow
    /// the linearised brightness constancy, `ex·(u − u₀) + ey·(v − v₀) + et`).
    pub fn prepare(
        config: &super::FlowConfig,
        i0: &[f32],
        i1: &[f32],
        roi: super::Roi,
        linearise: bool,
        flow: &mut super::Flow,
    ) {
        let w = flow.width;
        let a2 = config.alpha * config.alpha;
        for y in roi.y0..roi.y1 {
            for x in roi.x0..roi.x1 {
                let i = y * w + x;
                let (ex, ey, et) = derivatives(i0, i1, w, roi, x, y);
                flow.ex[i] = ex;
                flow.ey[i] = ey;
                flow.et[i] = if linearise {
                    et - ex * flow.u[i] - ey * flow.v[i]
                } else {
                    et
                };
                flow.inv[i] = 1.0 / (a2 + ex * ex + ey * ey);
            }
        }
    }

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
        /// Iterations interleaved row by row (two, four or eight to a pass) give
        /// the values of one sweep after another, bit for bit, inside any region
        /// (pixels outside it untouched).
        #[test]
        fn interleaved_iterations_match_one_by_one(w in 1usize..30, h in 1usize..30,
                                                  corners in any::<[u8; 4]>(),
                                                  seed in any::<u64>(), iters in 0usize..24) {
            let mut s = seed | 1;
            let mut rnd = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 40) as f32 / (1u64 << 24) as f32 };
            let (xa, xb) = (corners[0] as usize % w, corners[1] as usize % w);
            let (ya, yb) = (corners[2] as usize % h, corners[3] as usize % h);
            let roi = Roi { x0: xa.min(xb), y0: ya.min(yb), x1: xa.max(xb) + 1, y1: ya.max(yb) + 1 };
            let mut f = Flow::new(w, h);
            for b in [&mut f.u, &mut f.v, &mut f.ex, &mut f.ey, &mut f.et, &mut f.u2, &mut f.v2] {
                b.iter_mut().for_each(|x| *x = rnd() - 0.5);
            }
            f.inv.iter_mut().for_each(|x| *x = 1.0 / (0.01 + rnd()));
            let mut g = f.clone();
            // Interleaved in any region, against one whole sweep after another (the
            // order below the size limit).
            iterate_from(iters, roi, &mut f, 0);
            iterate_from(iters, roi, &mut g, usize::MAX);
            let bits = |b: &[f32]| b.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&f.u), bits(&g.u));
            prop_assert_eq!(bits(&f.v), bits(&g.v));
        }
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
            let cfg = FlowConfig { alpha: 0.1, iterations: iters, ..FlowConfig::default() };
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

    proptest! {
        #[test]
        fn pyramid_kernels_match_their_references_bit_for_bit(
            w in 1usize..40,
            h in 1usize..24,
            corners in any::<[u8; 4]>(),
            seed in any::<u64>(),
            reach in 0.0f32..12.0,
        ) {
            let mut s = seed | 1;
            let mut rnd = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 40) as f32 / (1u64 << 24) as f32 };
            let (xa, xb) = (corners[0] as usize % w, corners[1] as usize % w);
            let (ya, yb) = (corners[2] as usize % h, corners[3] as usize % h);
            let roi = Roi { x0: xa.min(xb), y0: ya.min(yb), x1: xa.max(xb) + 1, y1: ya.max(yb) + 1 };
            let i0: Vec<f32> = (0..w * h).map(|_| rnd()).collect();
            let i1: Vec<f32> = (0..w * h).map(|_| rnd()).collect();
            let mut f = Flow::new(w, h);
            for k in 0..w * h {
                // Flows reaching past the region's border, which sampling clamps.
                f.u[k] = (rnd() - 0.5) * 2.0 * reach;
                f.v[k] = (rnd() - 0.5) * 2.0 * reach;
            }
            let cfg = FlowConfig { alpha: 0.05 + rnd(), ..FlowConfig::default() };
            let bits = |a: &[f32]| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            let (mut out, mut want) = (vec![0.5f32; w * h], vec![0.5f32; w * h]);
            warp(&i1, &f, roi, &mut out);
            reference::warp(&i1, &f, roi, &mut want);
            prop_assert_eq!(bits(&out), bits(&want), "warp");
            let mut tmp = vec![0.0f32; w * h];
            smooth3(&i0, w, roi, &mut tmp, &mut out);
            reference::smooth3(&i0, w, roi, &mut tmp, &mut want);
            prop_assert_eq!(bits(&out), bits(&want), "smooth3");
            for linearise in [false, true] {
                let (mut a, mut b) = (f.clone(), f.clone());
                prepare(&cfg, &i0, &i1, roi, linearise, &mut a);
                reference::prepare(&cfg, &i0, &i1, roi, linearise, &mut b);
                for (x, y) in [(&a.ex, &b.ex), (&a.ey, &b.ey), (&a.et, &b.et), (&a.inv, &b.inv)] {
                    prop_assert_eq!(bits(x), bits(y), "prepare, linearise {}", linearise);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn registration_passes_match_the_plain_ones_bit_for_bit(
            w in 6usize..48,
            h in 6usize..32,
            seed in any::<u64>(),
            keep in 0.2f64..1.0,
            motion in any::<[i8; 6]>(),
        ) {
            let mut s = seed | 1;
            let mut rnd = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 40) as f32 / (1u64 << 24) as f32 };
            let i0: Vec<f32> = (0..w * h).map(|_| rnd()).collect();
            let i1: Vec<f32> = (0..w * h).map(|_| rnd()).collect();
            let inside: Vec<bool> = (0..w * h).map(|_| (rnd() as f64) < keep).collect();
            let roi = Roi { x0: 0, y0: 0, x1: w, y1: h };
            let mut part = PartPixels::with_capacity(w * h);
            part.gather(w, roi, roi, |i| inside[i]);
            // Motions that carry some pixels out of the bounds, and fractional ones.
            let a = Affine {
                p: [
                    motion[0] as f32 / 16.0,
                    motion[1] as f32 / 256.0,
                    motion[2] as f32 / 256.0,
                    motion[3] as f32 / 16.0,
                    motion[4] as f32 / 256.0,
                    motion[5] as f32 / 256.0,
                ],
                c: [w as f32 / 2.0 + rnd(), h as f32 / 2.0 - rnd()],
            };
            let passes = Passes {
                part: &part,
                i0: &i0,
                i1: &i1,
                width: w,
                bounds: [1.0, 1.0, (w - 3) as f32, (h - 3) as f32],
            };
            let (c, m) = passes.cost(&a);
            let mut lanes = Lanes::<1>::new();
            let mp = passes.cost_plain(&a, 0, &mut lanes);
            prop_assert_eq!((c.to_bits(), m), (lanes.total(0).to_bits(), mp));
            let (hm, g, m) = passes.normal(&a);
            let mut lanes = NormalLanes::new();
            let mp = passes.normal_plain(&a, 0, &mut lanes);
            let (hp, gp) = lanes.finish();
            prop_assert_eq!(m, mp);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&g), bits(&gp));
            for p in 0..6 {
                prop_assert_eq!(bits(&hm[p]), bits(&hp[p]));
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
                ..FlowConfig::default()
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

    fn mean_epe(f: &Flow, dx: f32, dy: f32, r: Roi) -> f32 {
        let mut epe = 0.0;
        let mut n = 0;
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let i = y * f.width + x;
                epe += ((f.u[i] - dx).powi(2) + (f.v[i] - dy).powi(2)).sqrt();
                n += 1;
            }
        }
        epe / n as f32
    }

    #[test]
    fn pyramid_recovers_large_translations() {
        let (w, h) = (160, 120);
        let full = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let inner = Roi {
            x0: 24,
            y0: 24,
            x1: w - 24,
            y1: h - 24,
        };
        let mut p = FlowPyramid::new(w, h, 4);
        // Iterated down to the full resolution; then only down to half the width:
        // about twice the end-point error (0.17-0.35 px here), and the
        // full-resolution field is the half-width one upsampled, nothing more.
        for (finest_width, tolerance) in [(0, 0.1f32), (w / 2, 0.2)] {
            for &(dx, dy) in &[(0.0f32, 0.0f32), (0.6, -0.4), (3.5, 1.5), (-7.0, 4.0)] {
                let i0 = texture(w, h, 0.0, 0.0);
                let i1 = texture(w, h, dx, dy);
                p.mark_stale();
                p.compute(
                    &FlowConfig {
                        levels: 4,
                        finest_width,
                        ..FlowConfig::default()
                    },
                    &i0,
                    &i1,
                    full,
                );
                let epe = mean_epe(p.field(), dx, dy, inner);
                println!("({dx}, {dy}) px, finest width {finest_width}: mean end-point error {epe:.3} px");
                assert!(
                    epe < tolerance * (1.0 + (dx * dx + dy * dy).sqrt()),
                    "({dx}, {dy}), finest width {finest_width}: EPE {epe}"
                );
                if finest_width == 0 {
                    continue;
                }
                let half = &p.levels[1].flow;
                for y in 0..h {
                    for x in 0..w {
                        let j = (y / 2) * half.width + x / 2;
                        assert_eq!(p.field().u[y * w + x], 2.0 * half.u[j]);
                        assert_eq!(p.field().v[y * w + x], 2.0 * half.v[j]);
                    }
                }
            }
        }
        // One level cannot follow 7 pixels: the pyramid is what makes it work.
        let i0 = texture(w, h, 0.0, 0.0);
        let i1 = texture(w, h, -7.0, 4.0);
        p.mark_stale();
        p.compute(
            &FlowConfig {
                levels: 1,
                ..FlowConfig::default()
            },
            &i0,
            &i1,
            full,
        );
        assert!(mean_epe(p.field(), -7.0, 4.0, inner) > 2.0);
    }

    #[test]
    fn pyramid_stays_inside_its_region_and_is_deterministic() {
        let (w, h) = (120, 100);
        let roi = Roi {
            x0: 30,
            y0: 20,
            x1: 90,
            y1: 80,
        };
        let i0 = texture(w, h, 0.0, 0.0);
        let i1 = texture(w, h, 2.0, -1.0);
        let full = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        // The whole image, then the region: the warm start must not leak outside.
        let run = || {
            let mut p = FlowPyramid::new(w, h, 3);
            p.compute(&FlowConfig::default(), &i0, &i1, full);
            p.compute(&FlowConfig::default(), &i0, &i1, roi);
            p
        };
        let p = run();
        let f = p.field();
        for y in 0..h {
            for x in 0..w {
                let inside = x >= roi.x0 && x < roi.x1 && y >= roi.y0 && y < roi.y1;
                if !inside {
                    assert_eq!((f.u[y * w + x], f.v[y * w + x]), (0.0, 0.0), "({x}, {y})");
                }
            }
        }
        let (u, v) = (f.u.clone(), f.v.clone());
        let q = run();
        assert_eq!(u, q.field().u);
        assert_eq!(v, q.field().v);
        let inner = Roi {
            x0: 40,
            y0: 30,
            x1: 80,
            y1: 70,
        };
        assert!(mean_epe(f, 2.0, -1.0, inner) < 0.3);
    }

    #[test]
    fn affine_registration_recovers_a_region_moving_over_a_still_background() {
        let (w, h) = (120, 100);
        // A textured disc moving by (4.3, -2.6) px over a still, differently textured
        // background.
        let (cx, cy, r) = (60.0f32, 50.0f32, 18.0f32);
        let (dx, dy) = (4.3f32, -2.6f32);
        let bg = texture(w, h, 0.0, 0.0);
        let fgt = |x: f32, y: f32| 0.5 + 0.3 * (x * 0.5).sin() * (y * 0.4).cos();
        let mut i0 = bg.clone();
        let mut i1 = bg.clone();
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f32, y as f32);
                if (xf - cx).powi(2) + (yf - cy).powi(2) < r * r {
                    i0[y * w + x] = fgt(xf, yf);
                }
                if (xf - dx - cx).powi(2) + (yf - dy - cy).powi(2) < r * r {
                    i1[y * w + x] = fgt(xf - dx, yf - dy);
                }
            }
        }
        let inside = |i: usize| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            (x - cx).powi(2) + (y - cy).powi(2) < (r - 2.0).powi(2)
        };
        let roi = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let a = affine_register(&i0, &i1, w, roi, inside, (2.0, -1.0), 30).expect("fit");
        let (ex, ey) = a.displacement(cx, cy);
        println!("affine {:?}", a.p);
        assert!((ex - dx).abs() < 0.1 && (ey - dy).abs() < 0.1, "{ex} {ey}");
        // Gathering the part's pixels from its box only gives the same fit, bit
        // for bit (also a box reaching past the region; not one cutting through
        // the part).
        let full = affine_register_cost(&i0, &i1, w, roi, inside, (2.0, -1.0), 30);
        let mut part = PartPixels::with_capacity(w * h);
        for (b, same) in [
            (
                Roi {
                    x0: 40,
                    y0: 30,
                    x1: 80,
                    y1: 70,
                },
                true,
            ),
            (
                Roi {
                    x0: 30,
                    y0: 20,
                    x1: 200,
                    y1: 200,
                },
                true,
            ),
            (
                Roi {
                    x0: 60,
                    y0: 30,
                    x1: 80,
                    y1: 70,
                },
                false,
            ),
        ] {
            part.gather(w, roi, b, inside);
            let within = affine_register_part(&i0, &i1, w, roi, &part, (2.0, -1.0), 30);
            assert_eq!(within == full, same, "{b:?}");
        }
        // Half the pixels (a checkerboard, as the tracker registers a large limb
        // half): another fit, as close to the motion.
        part.gather(w, roi, roi, |i| inside(i) && (i % w + i / w) % 2 == 0);
        let all = part.len();
        // Thinning a whole gather in place gives the same pixels (and fit).
        let mut thinned = PartPixels::with_capacity(w * h);
        thinned.gather(w, roi, roi, inside);
        thinned.retain(|x, y| (x + y) % 2 == 0);
        assert_eq!(
            affine_register_part(&i0, &i1, w, roi, &thinned, (2.0, -1.0), 30),
            affine_register_part(&i0, &i1, w, roi, &part, (2.0, -1.0), 30)
        );
        assert_eq!(
            (thinned.index.clone(), thinned.sum, thinned.end),
            (part.index.clone(), part.sum, part.end)
        );
        let (b, _) = affine_register_part(&i0, &i1, w, roi, &part, (2.0, -1.0), 30).expect("fit");
        part.gather(w, roi, roi, inside);
        assert!(
            (2 * all).abs_diff(part.len()) <= part.len() / 50,
            "{all} of {}",
            part.len()
        );
        assert_ne!(a.p, b.p);
        let (ex, ey) = b.displacement(cx, cy);
        println!("affine on half the pixels {:?}", b.p);
        assert!((ex - dx).abs() < 0.1 && (ey - dy).abs() < 0.1, "{ex} {ey}");
    }

    /// Regression (a real recording): a region at the image's bottom-right corner,
    /// moving out of it, the region being the whole image: the warped samples and
    /// their central differences stay inside the images.
    #[test]
    fn affine_registration_at_the_image_corner_stays_inside() {
        let (w, h) = (40, 30);
        let i0 = texture(w, h, 0.0, 0.0);
        let i1 = texture(w, h, 1.7, 1.3);
        let roi = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let inside = |i: usize| i % w >= w - 12 && i / w >= h - 10;
        for init in [(0.0, 0.0), (3.0, 3.0), (-3.0, 8.0), (50.0, 50.0)] {
            let _ = affine_register(&i0, &i1, w, roi, inside, init, 10);
        }
        // Too small a region is refused, not sampled.
        let tiny = Roi {
            x0: 0,
            y0: 0,
            x1: 4,
            y1: 4,
        };
        assert!(affine_register(&i0, &i1, w, tiny, |_| true, (0.0, 0.0), 5).is_none());
    }
}
