//! Depth preprocessing (paper, Section 3.2): median filter, background subtraction,
//! depth range limits and back-projection to 3D points, inside the region of interest
//! that holds the person.

use crate::camera::Projection;

/// Median filter applied to the raw depth before segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
pub enum MedianKernel {
    /// No filtering.
    Off,
    /// 3×3 window.
    K3,
    /// 5×5 window.
    K5,
    /// 5×5 for images wider than [`AUTO_K5_MIN_WIDTH`] pixels (Kinect-class), 3×3
    /// below (time of flight), so that the window spans a few centimetres on the body
    /// either way and does not erode the thin limbs of low-resolution images; none
    /// on an image of blocks (`max_width`), whose depth is a rank filter already.
    Auto,
}

/// Narrowest image that [`MedianKernel::Auto`] filters with 5×5.
pub const AUTO_K5_MIN_WIDTH: usize = 400;

impl MedianKernel {
    /// Half the window side (0, 1 or 2) for images `width` pixels wide.
    pub fn radius(self, width: usize) -> usize {
        match self {
            MedianKernel::Off => 0,
            MedianKernel::K3 => 1,
            MedianKernel::K5 => 2,
            MedianKernel::Auto => {
                if width > AUTO_K5_MIN_WIDTH {
                    2
                } else {
                    1
                }
            }
        }
    }
}

/// Settings of the preprocessing stage.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct PreprocessConfig {
    /// Median window. Default [`MedianKernel::Auto`].
    pub median: MedianKernel,
    /// Nearest accepted depth, metres. Default 0.4.
    pub min_depth_m: f32,
    /// Farthest accepted depth, metres. Default 6.0.
    pub max_depth_m: f32,
    /// A pixel is foreground when it is nearer than the background by more than
    /// `background_tol_m + background_tol_per_m2 × z²` (the z² part follows the
    /// depth quantisation of structured-light cameras). Default 0.03 m.
    pub background_tol_m: f32,
    /// See `background_tol_m`. Default 0.004 per metre².
    pub background_tol_per_m2: f32,
    /// Flying-pixel filter: a pixel whose depth lies between those of two opposite
    /// neighbours, more than this from each, is a mixture of two surfaces (as time-of-
    /// flight cameras produce at depth edges) and is dropped; metres, 0 turns the
    /// filter off. Default 0 (off: the median filter and the choice of interior tip
    /// pixels already cope, and the filter thins grazing surfaces). A pixel on a ramp that continues past the
    /// neighbours (a real surface seen at a grazing angle) is kept.
    pub flying_pixel_jump_m: f32,
    /// The flying-pixel jump is at least this many pixel footprints (z / f). Default 3.
    pub flying_pixel_jump_px: f32,
    /// Frames wider than this many pixels are tracked on blocks of 2 × 2 pixels
    /// (4 × 4, … until at most this wide; [`crate::decimate`]): with 400, a 640×480
    /// camera's frame as 320×240, the resolution the Kinect SDK tracks at, on a
    /// quarter of the nodes (about 4× faster). 0 tracks every frame at its own
    /// resolution. Default 0 (measured on the synthetic Kinect-class suite, 400
    /// against 0: joint error without occlusion 30.2 against 31.3 mm, but both
    /// hands found in 91.0% of the occluded frames against 98.6%, crossed forearms
    /// losing most: README).
    pub max_width: u32,
}

impl Default for PreprocessConfig {
    fn default() -> Self {
        PreprocessConfig {
            median: MedianKernel::Auto,
            min_depth_m: 0.4,
            max_depth_m: 6.0,
            background_tol_m: 0.03,
            background_tol_per_m2: 0.004,
            flying_pixel_jump_m: 0.0,
            flying_pixel_jump_px: 3.0,
            max_width: 0,
        }
    }
}

/// A rectangle of pixels, `x0..x1` × `y0..y1` (exclusive ends).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Roi {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl Roi {
    /// True when the rectangle holds no pixel.
    pub fn is_empty(&self) -> bool {
        self.x0 >= self.x1 || self.y0 >= self.y1
    }
    /// Number of pixels.
    pub fn area(&self) -> usize {
        if self.is_empty() {
            0
        } else {
            (self.x1 - self.x0) * (self.y1 - self.y0)
        }
    }
    /// The rectangle grown by `r` pixels on every side, clipped to `w × h`.
    pub fn expanded(&self, r: usize, w: usize, h: usize) -> Roi {
        if self.is_empty() {
            return *self;
        }
        Roi {
            x0: self.x0.saturating_sub(r),
            y0: self.y0.saturating_sub(r),
            x1: (self.x1 + r).min(w),
            y1: (self.y1 + r).min(h),
        }
    }
    /// The overlap of both (empty when they do not meet).
    pub fn intersection(&self, o: &Roi) -> Roi {
        Roi {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        }
    }
    /// The smallest rectangle holding both.
    pub fn union(&self, o: &Roi) -> Roi {
        if self.is_empty() {
            return *o;
        }
        if o.is_empty() {
            return *self;
        }
        Roi {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }
}

/// The foreground of one frame: filtered depth and 3D points of the person.
///
/// Buffers are full-frame and reused; the depth is zero everywhere off the
/// foreground (each frame clears, row by row, only the span the last one wrote).
#[derive(Debug, Clone)]
pub struct Foreground {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Median-filtered depth in the raw units (scratch of the filter).
    pub filtered: Vec<u16>,
    /// Foreground depth in metres, 0 where not foreground. Written by hand, it
    /// must stay zero outside each row's [`Self::row_span`]: true of a foreground
    /// made by [`Self::new`] and written before any [`Preprocess::run`]; else call
    /// [`Self::refresh_spans`] after writing (zeroing pixels is always allowed).
    pub depth_m: Vec<f32>,
    /// The projection of the frame's pixels: the camera-frame point of foreground
    /// pixel `(x, y)` is `proj.camera_from_pixel(x, y, depth_m)`, [`Self::point_at`],
    /// computed where it is needed rather than stored (a stored copy was 12 bytes a
    /// pixel written and read again past the cache). [`Preprocess::run`] sets it.
    pub proj: Projection,
    /// Bounding box of the foreground pixels (empty when there are none).
    pub roi: Roi,
    /// Number of foreground pixels.
    pub count: usize,
    /// Mean of the foreground points (zero when there are none).
    pub centroid: [f32; 3],
    /// Largest foreground depth, metres (zero when there is none).
    pub max_depth_m: f32,
    /// Lowest and highest camera-frame y of the foreground points, metres (zeros
    /// when there are none): the foreground's vertical extent, kept as the pixels
    /// are found instead of another scan of the box.
    pub y_range_m: [f32; 2],
    /// Per row, the columns `[a, b)` between the first and the last depth the last
    /// frame wrote (`a >= b`: none; the whole row before the first frame), cleared
    /// by the next frame: every depth outside them is zero.
    written: Vec<(u32, u32)>,
    /// The rows of the last frame holding any (`y0 .. y1`; empty: none).
    dirty: Roi,
    /// One bit per pixel of the raw (unfiltered) foreground, rows of
    /// `width.div_ceil(64)` words (scratch of the filter).
    raw_bits: Vec<u64>,
    /// One row of words (scratch).
    near_bits: Vec<u64>,
    /// Division by the width, for [`Self::point`].
    cols: crate::pixel::Columns,
}

impl Foreground {
    /// Buffers for `width × height` frames of a camera with projection `proj`.
    pub fn new(width: usize, height: usize, proj: Projection) -> Self {
        let n = width * height;
        Foreground {
            width,
            height,
            filtered: vec![0; n],
            depth_m: vec![0.0; n],
            proj,
            roi: Roi::default(),
            count: 0,
            centroid: [0.0; 3],
            max_depth_m: 0.0,
            y_range_m: [0.0; 2],
            // Unknown until the first frame: the whole of every row (which that
            // frame clears once).
            written: vec![(0, width as u32); height],
            dirty: Roi {
                x0: 0,
                y0: 0,
                x1: width,
                y1: height,
            },
            raw_bits: vec![0; width.div_ceil(64) * height],
            near_bits: vec![0; width.div_ceil(64)],
            cols: crate::pixel::Columns::new(width),
        }
    }

    /// Notes depths written in columns `a .. b` of row `y`, for the next frame's
    /// clearing.
    #[inline]
    fn wrote(&mut self, a: usize, b: usize, y: usize) {
        let s = &mut self.written[y];
        *s = (s.0.min(a as u32), s.1.max(b as u32));
    }

    /// Columns `[a, b)` of row `y` outside which its depth is zero (`a == b`:
    /// none): after [`Preprocess::run`], from the row's first to its last
    /// foreground pixel (or wider, where pixels were taken off the foreground
    /// since); the whole row before the first run; after
    /// [`Self::refresh_spans`], from its first to its last nonzero depth.
    #[inline]
    pub fn row_span(&self, y: usize) -> (usize, usize) {
        let (a, b) = self.written[y];
        if a < b {
            (a as usize, b as usize)
        } else {
            (0, 0)
        }
    }

    /// Recomputes every row's [`Self::row_span`] from the depth (from its first
    /// to its last nonzero value): for depth written by hand outside the spans
    /// after a [`Preprocess::run`]. The next run clears those spans.
    pub fn refresh_spans(&mut self) {
        let w = self.width;
        for (y, span) in self.written.iter_mut().enumerate() {
            let row = &self.depth_m[y * w..(y + 1) * w];
            *span = match row.iter().position(|&z| z != 0.0) {
                Some(a) => {
                    let b = row.iter().rposition(|&z| z != 0.0).map_or(a, |b| b) + 1;
                    (a as u32, b as u32)
                }
                None => (u32::MAX, 0),
            };
        }
        self.dirty = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: self.height,
        };
    }

    /// True when pixel `i` is foreground.
    #[inline]
    pub fn is_fg(&self, i: usize) -> bool {
        self.depth_m[i] > 0.0
    }

    /// The camera-frame point of pixel `(x, y)` at its depth (meaningful on the
    /// foreground): the same operations, so the same bits, as the preprocessing's
    /// back-projection.
    #[inline]
    pub fn point_at(&self, x: usize, y: usize) -> [f32; 3] {
        self.proj
            .camera_from_pixel(x as f32, y as f32, self.depth_m[y * self.width + x])
    }

    /// [`Self::point_at`] of pixel index `i` (`y × width + x`).
    #[inline]
    pub fn point(&self, i: usize) -> [f32; 3] {
        let (x, y) = self.cols.xy(i);
        self.point_at(x, y)
    }
}

/// A min/max comparator network, applied lane-wise.
#[derive(Debug, Clone)]
pub struct SelectionNetwork {
    pairs: Vec<(u8, u8)>,
    n: usize,
}

impl SelectionNetwork {
    /// A network whose wire `n / 2` ends with the median of `n` inputs: Batcher's
    /// odd–even merge sort, restricted to `n` wires and pruned to the comparators the
    /// median depends on.
    pub fn median(n: usize) -> Self {
        assert!((1..=64).contains(&n));
        let mut p = 1usize;
        while p < n {
            p <<= 1;
        }
        let mut pairs = Vec::new();
        // Batcher's odd-even merge sort, iterative form.
        let mut k = 1;
        while k < p {
            let mut j = k;
            while j >= 1 {
                let mut i = j % k;
                while i + j < p {
                    for l in 0..j.min(p - i - j) {
                        let a = i + l;
                        let b = i + l + j;
                        if a / (2 * k) == b / (2 * k) && b < n {
                            pairs.push((a as u8, b as u8));
                        }
                    }
                    i += 2 * j;
                }
                j /= 2;
            }
            k *= 2;
        }
        // Keep only comparators that can influence the median wire.
        let mut needed = vec![false; n];
        needed[n / 2] = true;
        let mut kept = Vec::new();
        for &(a, b) in pairs.iter().rev() {
            if needed[a as usize] || needed[b as usize] {
                needed[a as usize] = true;
                needed[b as usize] = true;
                kept.push((a, b));
            }
        }
        kept.reverse();
        SelectionNetwork { pairs: kept, n }
    }

    /// The comparators, in order: each leaves the smaller value on its first wire.
    pub fn pairs(&self) -> &[(u8, u8)] {
        &self.pairs
    }

    /// Number of comparators.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True for a network without comparators.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Applies the network to `LANES` independent inputs at once.
    #[inline(always)]
    fn apply<T: Ord + Copy, const LANES: usize>(&self, v: &mut [[T; LANES]]) {
        for &(a, b) in &self.pairs {
            let (a, b) = (a as usize, b as usize);
            let (lo, hi) = if a < b {
                let (x, y) = v.split_at_mut(b);
                (&mut x[a], &mut y[0])
            } else {
                let (x, y) = v.split_at_mut(a);
                (&mut y[0], &mut x[b])
            };
            for l in 0..LANES {
                let mn = lo[l].min(hi[l]);
                let mx = lo[l].max(hi[l]);
                lo[l] = mn;
                hi[l] = mx;
            }
        }
    }
}

const LANES: usize = 32;

/// Compare–exchange of wires `a` and `b`, lane by lane (the smaller to `a`).
#[inline(always)]
fn cx<const N: usize>(v: &mut [[i16; LANES]; N], a: usize, b: usize) {
    let (x, y) = (v[a], v[b]);
    let mut lo = [0i16; LANES];
    let mut hi = [0i16; LANES];
    for l in 0..LANES {
        lo[l] = x[l].min(y[l]);
        hi[l] = x[l].max(y[l]);
    }
    v[a] = lo;
    v[b] = hi;
}

/// The comparators of the 3×3 and 5×5 median networks ([`SelectionNetwork::median`]
/// of 9 and 25, checked in the tests), handed to macro `$m` after its arguments, so
/// that each instruction set expands them into straight-line code with constant
/// wires (which then live in registers).
macro_rules! median9_pairs {
    ($m:ident!($($args:tt)*)) => {
        $m!($($args)* [
            (0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (1, 2), (5, 6),
            (0, 4), (1, 5), (2, 6), (3, 7), (2, 4), (3, 5), (1, 2), (3, 4), (5, 6), (0, 8),
            (4, 8), (2, 4), (3, 5), (3, 4)
        ])
    };
}

macro_rules! median25_pairs {
    ($m:ident!($($args:tt)*)) => {
        $m!($($args)* [
            (0, 1), (2, 3), (4, 5), (6, 7), (8, 9), (10, 11), (12, 13), (14, 15), (16, 17),
            (18, 19), (20, 21), (22, 23), (0, 2), (1, 3), (4, 6), (5, 7), (8, 10), (9, 11),
            (12, 14), (13, 15), (16, 18), (17, 19), (20, 22), (21, 23), (1, 2), (5, 6),
            (9, 10), (13, 14), (17, 18), (21, 22), (0, 4), (1, 5), (2, 6), (3, 7), (8, 12),
            (9, 13), (10, 14), (11, 15), (16, 20), (17, 21), (18, 22), (19, 23), (2, 4),
            (3, 5), (10, 12), (11, 13), (18, 20), (19, 21), (1, 2), (3, 4), (5, 6),
            (9, 10), (11, 12), (13, 14), (17, 18), (19, 20), (21, 22), (0, 8), (1, 9),
            (2, 10), (3, 11), (4, 12), (5, 13), (6, 14), (7, 15), (16, 24), (4, 8), (5, 9),
            (6, 10), (7, 11), (20, 24), (2, 4), (3, 5), (6, 8), (7, 9), (10, 12), (11, 13),
            (18, 20), (19, 21), (22, 24), (1, 2), (3, 4), (5, 6), (7, 8), (9, 10),
            (11, 12), (13, 14), (17, 18), (19, 20), (21, 22), (23, 24), (0, 16), (1, 17),
            (2, 18), (3, 19), (4, 20), (5, 21), (6, 22), (7, 23), (8, 24), (8, 16),
            (9, 17), (10, 18), (11, 19), (12, 20), (13, 21), (6, 10), (7, 11), (12, 16),
            (13, 17), (10, 12), (11, 13), (11, 12)
        ])
    };
}

/// A network's comparators as a table.
macro_rules! pair_table {
    ([$(($a:literal, $b:literal)),* $(,)?]) => {
        &[$(($a, $b)),*]
    };
}

/// The network applied to wires `$v` with `cx`.
macro_rules! apply_network {
    ($v:ident, [$(($a:literal, $b:literal)),* $(,)?]) => {
        $(cx($v, $a, $b);)*
    };
}

#[allow(dead_code)]
const MEDIAN9: &[(u8, u8)] = median9_pairs!(pair_table!());
#[allow(dead_code)]
const MEDIAN25: &[(u8, u8)] = median25_pairs!(pair_table!());

#[inline(always)]
fn median9(v: &mut [[i16; LANES]; 9]) {
    median9_pairs!(apply_network!(v,));
}

#[inline(always)]
fn median25(v: &mut [[i16; LANES]; 25]) {
    median25_pairs!(apply_network!(v,));
}

/// Median filter of a 16-bit image inside `roi`, borders replicated; writes `out` only
/// inside `roi`. All window samples count, zeros ("no measurement") included, as in
/// OpenCV's `medianBlur`, so isolated pixels vanish and small holes close.
///
/// On x86-64 processors with AVX2 the same code runs compiled for it (twice the
/// lanes per instruction); integer minima and maxima make the result identical.
pub fn median_filter(
    net: &SelectionNetwork,
    radius: usize,
    src: &[u16],
    width: usize,
    height: usize,
    roi: Roi,
    out: &mut [u16],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512bw") {
            // SAFETY: the processor has AVX-512BW (checked just above).
            unsafe { median_filter_avx512(net, radius, src, width, height, roi, out) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { median_filter_avx2(net, radius, src, width, height, roi, out) };
            return;
        }
    }
    median_filter_impl(net, radius, src, width, height, roi, out);
}

/// [`median_filter`] compiled for AVX-512BW: a wire of 32 lanes is one register,
/// and the 25 wires of the 5×5 network all stay in registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512bw")]
unsafe fn median_filter_avx512(
    net: &SelectionNetwork,
    radius: usize,
    src: &[u16],
    width: usize,
    height: usize,
    roi: Roi,
    out: &mut [u16],
) {
    if roi.is_empty() {
        return;
    }
    // SAFETY (both): AVX-512BW is enabled in this function.
    match radius {
        1 => unsafe { median3_avx512(src, width, height, roi, out) },
        2 => unsafe { median5_avx512(src, width, height, roi, out) },
        _ => median_filter_impl(net, radius, src, width, height, roi, out),
    }
}

/// Compare–exchanges of 32 unsigned 16-bit lanes in `__m512i` wires.
#[cfg(target_arch = "x86_64")]
macro_rules! apply_network_512 {
    ($v:ident, [$(($a:literal, $b:literal)),* $(,)?]) => {
        $({
            let (x, y) = ($v[$a], $v[$b]);
            $v[$a] = _mm512_min_epu16(x, y);
            $v[$b] = _mm512_max_epu16(x, y);
        })*
    };
}

/// `[f(k₀), f(k₁), …]` written out, one wire per constant index.
#[cfg(target_arch = "x86_64")]
macro_rules! wires {
    ($f:ident; $($k:literal)*) => {
        [$($f($k)),*]
    };
}

/// The `SIDE × SIDE` median in explicit AVX-512BW registers: 32 outputs per
/// block, every wire a register; blocks at the image's left or right edge (whose
/// windows leave it) go the portable way.
#[cfg(target_arch = "x86_64")]
macro_rules! median_avx512 {
    ($name:ident, $side:literal, $n:literal, $pairs:ident, $portable:ty, [$($k:literal)*]) => {
        #[target_feature(enable = "avx512bw")]
        unsafe fn $name(src: &[u16], width: usize, height: usize, roi: Roi, out: &mut [u16]) {
            use std::arch::x86_64::*;
            const R: usize = $side / 2;
            for y in roi.y0..roi.y1 {
                let mut rows = [0usize; $side];
                for (dy, r) in rows.iter_mut().enumerate() {
                    let yy = (y as isize + dy as isize - R as isize).clamp(0, height as isize - 1);
                    *r = yy as usize * width;
                }
                let mut x = roi.x0;
                while x < roi.x1 {
                    let n = LANES.min(roi.x1 - x);
                    // A block reaching past the right edge is computed shifted
                    // left as far as it must (every window inside the row), and
                    // stored in its lanes only.
                    let fits = x >= R && x + n + R <= width && width >= LANES + 2 * R;
                    if !fits {
                        let block = Roi {
                            x0: x,
                            y0: y,
                            x1: x + n,
                            y1: y + 1,
                        };
                        median_strips::<$side, $n, $portable>(src, width, height, block, out);
                        x += LANES;
                        continue;
                    }
                    let xs = x.min(width - R - LANES);
                    let shift = x - xs;
                    // SAFETY: rows are inside the image and x − R .. x + LANES + R
                    // inside the row (checked above).
                    let load = |k: usize| unsafe {
                        let at = rows[k / $side] + xs + k % $side - R;
                        _mm512_loadu_si512(src.as_ptr().add(at) as *const _)
                    };
                    // (Each wire by its own constant, so that all stay registers.)
                    let mut v: [__m512i; $n] = wires!(load; $($k)*);
                    $pairs!(apply_network_512!(v,));
                    let o = y * width + xs;
                    let mask = (if n == LANES {
                        u32::MAX
                    } else {
                        (1u32 << n) - 1
                    }) << shift;
                    assert!(o + shift + n <= out.len());
                    // SAFETY: the masked lanes o + shift .. o + shift + n lie inside
                    // `out` (and no other lane is written).
                    unsafe {
                        _mm512_mask_storeu_epi16(out.as_mut_ptr().add(o) as *mut _, mask, v[$n / 2])
                    };
                    x += LANES;
                }
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
median_avx512!(median3_avx512, 3, 9, median9_pairs, Median9, [0 1 2 3 4 5 6 7 8]);
#[cfg(target_arch = "x86_64")]
median_avx512!(
    median5_avx512,
    5,
    25,
    median25_pairs,
    Median25,
    [0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24]
);

/// [`median_filter`] compiled for AVX2: a wire of 16 lanes is one `__m256i`
/// register (the portable code's 32-lane wires take two each, and the 5×5
/// network's 25 wires then spill far more).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn median_filter_avx2(
    net: &SelectionNetwork,
    radius: usize,
    src: &[u16],
    width: usize,
    height: usize,
    roi: Roi,
    out: &mut [u16],
) {
    if roi.is_empty() {
        return;
    }
    // SAFETY (both): AVX2 is enabled in this function.
    match radius {
        1 => unsafe { median3_avx2(src, width, height, roi, out) },
        2 => unsafe { median5_avx2(src, width, height, roi, out) },
        _ => median_filter_impl(net, radius, src, width, height, roi, out),
    }
}

/// Compare–exchanges of 16 unsigned 16-bit lanes in `__m256i` wires.
#[cfg(target_arch = "x86_64")]
macro_rules! apply_network_256 {
    ($v:ident, [$(($a:literal, $b:literal)),* $(,)?]) => {
        $({
            let (x, y) = ($v[$a], $v[$b]);
            $v[$a] = _mm256_min_epu16(x, y);
            $v[$b] = _mm256_max_epu16(x, y);
        })*
    };
}

/// Lanes of a `__m256i` wire.
#[cfg(target_arch = "x86_64")]
const LANES_256: usize = 16;

/// The `SIDE × SIDE` median in explicit AVX2 registers: 16 outputs per block,
/// every wire a register; blocks whose windows leave the image, and a last block
/// narrower than 16 (AVX2 has no 16-bit masked store), go the portable way.
#[cfg(target_arch = "x86_64")]
macro_rules! median_avx2 {
    ($name:ident, $side:literal, $n:literal, $pairs:ident, $portable:ty, [$($k:literal)*]) => {
        #[target_feature(enable = "avx2")]
        unsafe fn $name(src: &[u16], width: usize, height: usize, roi: Roi, out: &mut [u16]) {
            use std::arch::x86_64::*;
            const R: usize = $side / 2;
            for y in roi.y0..roi.y1 {
                let mut rows = [0usize; $side];
                for (dy, r) in rows.iter_mut().enumerate() {
                    let yy = (y as isize + dy as isize - R as isize).clamp(0, height as isize - 1);
                    *r = yy as usize * width;
                }
                let mut x = roi.x0;
                while x < roi.x1 {
                    let n = LANES_256.min(roi.x1 - x);
                    let fits = n == LANES_256 && x >= R && x + LANES_256 + R <= width;
                    if !fits {
                        let block = Roi {
                            x0: x,
                            y0: y,
                            x1: x + n,
                            y1: y + 1,
                        };
                        median_strips::<$side, $n, $portable>(src, width, height, block, out);
                        x += n;
                        continue;
                    }
                    // SAFETY: rows are inside the image and x − R .. x + 16 + R
                    // inside the row (checked above).
                    let load = |k: usize| unsafe {
                        let at = rows[k / $side] + x + k % $side - R;
                        _mm256_loadu_si256(src.as_ptr().add(at) as *const __m256i)
                    };
                    // (Each wire by its own constant, so that all stay registers.)
                    let mut v: [__m256i; $n] = wires!(load; $($k)*);
                    $pairs!(apply_network_256!(v,));
                    let o = y * width + x;
                    assert!(o + LANES_256 <= out.len());
                    // SAFETY: o .. o + 16 lies inside `out` and inside `roi`'s row.
                    unsafe { _mm256_storeu_si256(out.as_mut_ptr().add(o) as *mut __m256i, v[$n / 2]) };
                    x += LANES_256;
                }
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
median_avx2!(median3_avx2, 3, 9, median9_pairs, Median9, [0 1 2 3 4 5 6 7 8]);
#[cfg(target_arch = "x86_64")]
median_avx2!(
    median5_avx2,
    5,
    25,
    median25_pairs,
    Median25,
    [0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24]
);

#[inline(always)]
fn median_filter_impl(
    net: &SelectionNetwork,
    radius: usize,
    src: &[u16],
    width: usize,
    height: usize,
    roi: Roi,
    out: &mut [u16],
) {
    let side = 2 * radius + 1;
    debug_assert_eq!(net.n, side * side);
    if roi.is_empty() {
        return;
    }
    match radius {
        0 => {
            for y in roi.y0..roi.y1 {
                let r = y * width;
                out[r + roi.x0..r + roi.x1].copy_from_slice(&src[r + roi.x0..r + roi.x1]);
            }
        }
        1 => median_strips::<3, 9, Median9>(src, width, height, roi, out),
        2 => median_strips::<5, 25, Median25>(src, width, height, roi, out),
        // (The kernels are 1×1, 3×3 and 5×5.)
        _ => {
            let mut lanes = vec![[0i16; LANES]; side * side];
            generic_strips(net, radius, src, width, height, roi, out, &mut lanes);
        }
    }
}

/// A straight-line median network of `N` wires.
trait Network<const N: usize> {
    fn apply(v: &mut [[i16; LANES]; N]);
}

struct Median9;
impl Network<9> for Median9 {
    #[inline(always)]
    fn apply(v: &mut [[i16; LANES]; 9]) {
        median9(v)
    }
}

struct Median25;
impl Network<25> for Median25 {
    #[inline(always)]
    fn apply(v: &mut [[i16; LANES]; 25]) {
        median25(v)
    }
}

/// The median of every `SIDE × SIDE` window in `roi`, `LANES` outputs at a time
/// through the straight-line network `M` (inlined, so compiled for the caller's
/// instruction set).
#[inline(always)]
fn median_strips<const SIDE: usize, const N: usize, M: Network<N>>(
    src: &[u16],
    width: usize,
    height: usize,
    roi: Roi,
    out: &mut [u16],
) {
    let radius = SIDE / 2;
    // Lanes hold `value ^ 0x8000` as i16: the order of u16 values maps onto signed
    // order, whose min / max the baseline x86-64 vector instructions have.
    let mut lanes = [[0i16; LANES]; N];
    let clamp_x = |x: isize| x.clamp(0, width as isize - 1) as usize;
    let bias = |v: u16| (v ^ 0x8000) as i16;
    for y in roi.y0..roi.y1 {
        let mut rows = [0usize; SIDE];
        for (dy, r) in rows.iter_mut().enumerate() {
            let yy = (y as isize + dy as isize - radius as isize).clamp(0, height as isize - 1);
            *r = yy as usize * width;
        }
        let mut x = roi.x0;
        while x < roi.x1 {
            let n = LANES.min(roi.x1 - x);
            let interior = x >= radius && x + LANES + radius <= width;
            for dy in 0..SIDE {
                let row = &src[rows[dy]..rows[dy] + width];
                for dx in 0..SIDE {
                    let lane = &mut lanes[dy * SIDE + dx];
                    if interior {
                        let start = x + dx - radius;
                        for (v, &s) in lane.iter_mut().zip(&row[start..start + LANES]) {
                            *v = bias(s);
                        }
                    } else {
                        for (l, v) in lane.iter_mut().enumerate() {
                            let xx =
                                clamp_x(x as isize + l as isize + dx as isize - radius as isize);
                            *v = bias(row[xx]);
                        }
                    }
                }
            }
            M::apply(&mut lanes);
            let m = &lanes[N / 2];
            let o = y * width + x;
            for (d, &v) in out[o..o + n].iter_mut().zip(&m[..n]) {
                *d = (v as u16) ^ 0x8000;
            }
            x += LANES;
        }
    }
}

/// [`median_strips`] for any window, through `net` at run time.
#[allow(clippy::too_many_arguments)]
fn generic_strips(
    net: &SelectionNetwork,
    radius: usize,
    src: &[u16],
    width: usize,
    height: usize,
    roi: Roi,
    out: &mut [u16],
    lanes: &mut [[i16; LANES]],
) {
    let side = 2 * radius + 1;
    let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
    for y in roi.y0..roi.y1 {
        let mut x = roi.x0;
        while x < roi.x1 {
            let n = LANES.min(roi.x1 - x);
            for dy in 0..side {
                let row = clamp(y as isize + dy as isize - radius as isize, height) * width;
                for dx in 0..side {
                    for (l, v) in lanes[dy * side + dx].iter_mut().enumerate() {
                        let xx = clamp(
                            x as isize + l as isize + dx as isize - radius as isize,
                            width,
                        );
                        *v = (src[row + xx] ^ 0x8000) as i16;
                    }
                }
            }
            net.apply(lanes);
            let m = &lanes[net.n / 2];
            let o = y * width + x;
            for (d, &v) in out[o..o + n].iter_mut().zip(&m[..n]) {
                *d = (v as u16) ^ 0x8000;
            }
            x += LANES;
        }
    }
}

/// `out[k]` = OR of `bits` rows `y - r ..= y + r` (clamped), word `k`.
#[inline]
fn vertical_or(bits: &[u64], words: usize, y: usize, r: usize, h: usize, out: &mut [u64]) {
    let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
    out[..words].fill(0);
    for yy in a..=b {
        for (o, &v) in out[..words]
            .iter_mut()
            .zip(&bits[yy * words..(yy + 1) * words])
        {
            *o |= v;
        }
    }
}

/// Sets every bit within `r` places of a set bit (a horizontal dilation of a row of
/// bits, across word boundaries).
fn widen_bits(bits: &mut [u64], r: usize) {
    for _ in 0..r {
        let mut carry_in = 0u64;
        for k in 0..bits.len() {
            let v = bits[k];
            let next = bits.get(k + 1).copied().unwrap_or(0);
            bits[k] = v | (v << 1) | carry_in | (v >> 1) | (next << 63);
            carry_in = v >> 63;
        }
    }
}

/// Whether any bit in `[a, b)` is set (`b` clamped to the mask's end).
#[inline]
pub(crate) fn any_bit(bits: &[u64], a: usize, b: usize) -> bool {
    let b = b.min(bits.len() * 64);
    if a >= b {
        return false;
    }
    let (wa, wb) = (a / 64, (b - 1) / 64);
    let ma = u64::MAX << (a % 64);
    let mb = u64::MAX >> (63 - (b - 1) % 64);
    if wa == wb {
        return bits[wa] & ma & mb != 0;
    }
    bits[wa] & ma != 0 || bits[wb] & mb != 0 || bits[wa + 1..wb].iter().any(|&v| v != 0)
}

/// [`median_filter`] only where a raw foreground pixel (`raw_bits`, one bit per
/// pixel, rows of `width.div_ceil(64)` words) lies within the window: elsewhere the
/// median of a window of background cannot be foreground, and the output is left
/// alone (never read there). `near` is scratch of one row's words.
#[allow(clippy::too_many_arguments)]
pub fn median_filter_near(
    net: &SelectionNetwork,
    radius: usize,
    src: &[u16],
    width: usize,
    height: usize,
    roi: Roi,
    raw_bits: &[u64],
    near: &mut [u64],
    out: &mut [u16],
) {
    if roi.is_empty() {
        return;
    }
    let words = width.div_ceil(64);
    for y in roi.y0..roi.y1 {
        vertical_or(raw_bits, words, y, radius, height, near);
        // Runs of blocks that need filtering, each filtered as one strip.
        let mut x = roi.x0;
        while x < roi.x1 {
            let end = (x + LANES).min(roi.x1);
            if any_bit(near, x.saturating_sub(radius), end + radius) {
                let mut run_end = end;
                while run_end < roi.x1 {
                    let e = (run_end + LANES).min(roi.x1);
                    if !any_bit(near, run_end.saturating_sub(radius), e + radius) {
                        break;
                    }
                    run_end = e;
                }
                let strip = Roi {
                    x0: x,
                    y0: y,
                    x1: run_end,
                    y1: y + 1,
                };
                median_filter(net, radius, src, width, height, strip, out);
                x = run_end;
            } else {
                x = end;
            }
        }
    }
}

/// Raw foreground bits of one row: bit `j` of word `k` set when pixel `64 k + j` (not
/// the row's first or last) has `lowest <= row[x] <= lim[x]`. With AVX2, 32 pixels
/// per comparison; otherwise (and for a last partial word) [`foreground_word_plain`].
fn foreground_row(row: &[u16], lim: &[u16], lowest: u16, bits: &mut [u64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { foreground_row_avx2(row, lim, lowest, bits) };
        return;
    }
    for (k, word) in bits.iter_mut().enumerate() {
        *word = foreground_word_plain(row, lim, lowest, k);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn foreground_row_avx2(row: &[u16], lim: &[u16], lowest: u16, bits: &mut [u64]) {
    let w = row.len();
    for (k, word) in bits.iter_mut().enumerate() {
        *word = if k * 64 + 64 <= w {
            let mut keep = u64::MAX;
            if k == 0 {
                keep &= !1;
            }
            if k * 64 + 64 == w {
                keep &= !(1u64 << 63);
            }
            // SAFETY: AVX2 is enabled here; both slices are 64 long.
            let m = unsafe {
                foreground_word_avx2(&row[k * 64..k * 64 + 64], &lim[k * 64..k * 64 + 64], lowest)
            };
            m & keep
        } else {
            foreground_word_plain(row, lim, lowest, k)
        };
    }
}

/// Word `k` of [`foreground_row`], one pixel at a time (the reference, and the path without
/// AVX2 or for a row's last partial word).
fn foreground_word_plain(row: &[u16], lim: &[u16], lowest: u16, k: usize) -> u64 {
    let w = row.len();
    let (a, b) = ((k * 64).max(1), (k * 64 + 64).min(w - 1));
    let mut m = 0u64;
    if a < b {
        for (j, (&d, &l)) in row[a..b].iter().zip(&lim[a..b]).enumerate() {
            m |= (((d >= lowest) & (d <= l)) as u64) << (a - k * 64 + j);
        }
    }
    m
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn foreground_word_avx2(row: &[u16], lim: &[u16], lowest: u16) -> u64 {
    use std::arch::x86_64::*;
    debug_assert!(row.len() >= 64 && lim.len() >= 64);
    let lo = _mm256_set1_epi16(lowest as i16);
    let mut m = 0u64;
    for half in 0..2 {
        let mut ok = [_mm256_setzero_si256(); 2];
        for (q, o) in ok.iter_mut().enumerate() {
            let off = half * 32 + q * 16;
            // SAFETY: off + 16 <= 64 <= both lengths; unaligned loads.
            let (d, l) = unsafe {
                (
                    _mm256_loadu_si256(row.as_ptr().add(off) as *const __m256i),
                    _mm256_loadu_si256(lim.as_ptr().add(off) as *const __m256i),
                )
            };
            // d >= lowest: max(d, lowest) == d; d <= l: min(d, l) == d (unsigned).
            let ge = _mm256_cmpeq_epi16(_mm256_max_epu16(d, lo), d);
            let le = _mm256_cmpeq_epi16(_mm256_min_epu16(d, l), d);
            *o = _mm256_and_si256(ge, le);
        }
        // 16-bit lanes to bytes (packs works within 128-bit halves: reorder).
        let bytes = _mm256_permute4x64_epi64(_mm256_packs_epi16(ok[0], ok[1]), 0b11_01_10_00);
        let bits = _mm256_movemask_epi8(bytes) as u32 as u64;
        m |= bits << (32 * half);
    }
    m
}

/// The preprocessing stage: owns its configuration, the filter network and the
/// (filtered) background.
#[derive(Debug, Clone)]
pub struct Preprocess {
    config: PreprocessConfig,
    net: SelectionNetwork,
    width: usize,
    height: usize,
    unit_m: f32,
    inv_f: f32,
    proj: Projection,
    /// Filtered background in metres (0 = unknown), empty when there is none.
    background_m: Vec<f32>,
    /// Per pixel, the largest raw depth that is foreground there (the test of
    /// `is_foreground` as one integer comparison; 0 = never), with
    /// `lowest_raw` the smallest.
    fg_max_raw: Vec<u16>,
    lowest_raw: u16,
    /// Pass 2 one pixel at a time (the reference path, for tests).
    pub(crate) plain: bool,
}

impl Preprocess {
    /// Sets up the stage for `width × height` frames with depth unit `unit_m`.
    /// `background` (raw units, `width × height`) is median-filtered once here.
    pub fn new(
        config: PreprocessConfig,
        width: usize,
        height: usize,
        unit_m: f32,
        proj: Projection,
        background: Option<&[u16]>,
    ) -> Self {
        let r = config.median.radius(width);
        let net = SelectionNetwork::median((2 * r + 1) * (2 * r + 1));
        let background_m = match background {
            Some(bg) => {
                let mut f = vec![0u16; width * height];
                let all = Roi {
                    x0: 0,
                    y0: 0,
                    x1: width,
                    y1: height,
                };
                median_filter(&net, r, bg, width, height, all, &mut f);
                f.iter()
                    .map(|&d| {
                        if d == 0 || d == u16::MAX {
                            0.0
                        } else {
                            d as f32 * unit_m
                        }
                    })
                    .collect()
            }
            None => Vec::new(),
        };
        let inv_f = proj.inv_fx.max(proj.inv_fy);
        let mut p = Preprocess {
            config,
            net,
            width,
            height,
            unit_m,
            inv_f,
            proj,
            background_m,
            fg_max_raw: Vec::new(),
            lowest_raw: 1,
            plain: false,
        };
        // The foreground test is monotone in depth (near enough, not beyond the
        // background's margin): its bounds in raw units, found by bisection on the
        // same floating-point test.
        let test = |p: &Preprocess, i: usize, d: u16| {
            d != 0 && d != u16::MAX && p.is_foreground(i, d as f32 * unit_m)
        };
        let mut lo = 1u16;
        let mut hi = u16::MAX - 1;
        // Smallest d with z >= min_depth (the test at a pixel without background).
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if (mid as f32 * unit_m) >= p.config.min_depth_m {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        p.lowest_raw = lo;
        let lowest = lo;
        let mut max_raw = vec![0u16; width * height];
        for (i, m) in max_raw.iter_mut().enumerate() {
            if !test(&p, i, lowest) {
                *m = 0;
                continue;
            }
            let (mut a, mut b) = (lowest, u16::MAX - 1);
            while a < b {
                let mid = a + (b - a).div_ceil(2);
                if test(&p, i, mid) {
                    a = mid;
                } else {
                    b = mid - 1;
                }
            }
            *m = a;
        }
        p.fg_max_raw = max_raw;
        p
    }

    /// Whether raw depth `d` at pixel `i` is foreground: [`Self::is_foreground`]'s
    /// answer for `d × unit`, as two integer comparisons.
    #[inline]
    fn is_foreground_raw(&self, i: usize, d: u16) -> bool {
        d >= self.lowest_raw && d <= self.fg_max_raw[i]
    }

    /// The configuration.
    pub fn config(&self) -> &PreprocessConfig {
        &self.config
    }

    #[inline]
    fn is_foreground(&self, i: usize, z: f32) -> bool {
        let c = &self.config;
        if !(z >= c.min_depth_m && z <= c.max_depth_m) {
            return false;
        }
        if self.background_m.is_empty() {
            return true;
        }
        let b = self.background_m[i];
        b == 0.0 || b - z > c.background_tol_m + c.background_tol_per_m2 * z * z
    }

    /// True when filtered pixel `(x, y)` (raw value `d`) sits on a ramp between two
    /// opposite neighbours, far from both: a flying pixel. Needs it off the border.
    #[inline]
    fn is_flying(&self, f: &[u16], (x, y): (usize, usize), d: u16) -> bool {
        let jump = self.config.flying_pixel_jump_m;
        if jump <= 0.0 {
            return false;
        }
        let w = self.width;
        let i = y * w + x;
        if x < 2 || y < 2 || x + 2 >= w || y + 2 >= self.height {
            return false;
        }
        // The jump grows with the pixel footprint, so that steep but real surfaces
        // (seen at grazing angles) are not taken for mixtures.
        let z = d as f32 * self.unit_m;
        let t = (jump.max(self.config.flying_pixel_jump_px * z * self.inv_f) / self.unit_m) as i32;
        let d = d as i32;
        let valid = |v: u16| v != 0 && v != u16::MAX;
        for s in [1, w, w + 1, w - 1] {
            let (za, zb) = (f[i - s], f[i + s]);
            if !valid(za) || !valid(zb) {
                continue;
            }
            let (da, db) = (za as i32 - d, d - zb as i32);
            if (da > t && db > t) || (da < -t && db < -t) {
                // A step between two flat sides, not a ramp that goes on.
                let (zaa, zbb) = (f[i - 2 * s], f[i + 2 * s]);
                let flat_a = !valid(zaa) || (zaa as i32 - za as i32).abs() <= t;
                let flat_b = !valid(zbb) || (zb as i32 - zbb as i32).abs() <= t;
                if flat_a && flat_b {
                    return true;
                }
            }
        }
        false
    }

    /// Segments `depth` (raw units, `width × height`) into `out`.
    ///
    /// The outermost ring of pixels is never foreground, so that every foreground
    /// pixel has eight neighbours inside the image.
    pub fn run(&self, depth: &[u16], out: &mut Foreground) {
        let (w, h) = (self.width, self.height);
        debug_assert_eq!(depth.len(), w * h);
        out.proj = self.proj;
        // Clear what the previous frame wrote.
        let dirty = out.dirty;
        if !dirty.is_empty() {
            for y in dirty.y0..dirty.y1 {
                let (a, b) = std::mem::replace(&mut out.written[y], (u32::MAX, 0));
                if a < b {
                    out.depth_m[y * w + a as usize..y * w + b as usize].fill(0.0);
                }
            }
        }
        // Pass 1: bounding box of the raw foreground.
        let mut raw = Roi {
            x0: usize::MAX,
            y0: usize::MAX,
            x1: 0,
            y1: 0,
        };
        let words = w.div_ceil(64);
        let lowest = self.lowest_raw;
        for y in 1..h - 1 {
            let row = &depth[y * w..y * w + w];
            let lim = &self.fg_max_raw[y * w..y * w + w];
            let bits = &mut out.raw_bits[y * words..(y + 1) * words];
            let mut first = usize::MAX;
            let mut last = 0;
            foreground_row(row, lim, lowest, bits);
            for (k, &m) in bits.iter().enumerate() {
                if m != 0 {
                    first = first.min(k * 64 + m.trailing_zeros() as usize);
                    last = k * 64 + 63 - m.leading_zeros() as usize;
                }
            }
            if first != usize::MAX {
                raw.x0 = raw.x0.min(first);
                raw.x1 = raw.x1.max(last + 1);
                raw.y0 = raw.y0.min(y);
                raw.y1 = y + 1;
            }
        }
        out.roi = Roi::default();
        out.count = 0;
        out.centroid = [0.0; 3];
        out.max_depth_m = 0.0;
        out.y_range_m = [0.0; 2];
        if raw.x0 == usize::MAX {
            out.dirty = Roi::default();
            return;
        }
        let r = self.config.median.radius(w);
        let work = raw.expanded(r, w, h);
        // Rows 0 and h - 1 are never foreground: their bits stay clear.
        out.raw_bits[..words].fill(0);
        out.raw_bits[(h - 1) * words..h * words].fill(0);
        median_filter_near(
            &self.net,
            r,
            depth,
            w,
            h,
            work,
            &out.raw_bits,
            &mut out.near_bits,
            &mut out.filtered,
        );
        // Pass 2: foreground on the filtered depth, inside the ring-free interior.
        let inner = Roi {
            x0: work.x0.max(1),
            y0: work.y0.max(1),
            x1: work.x1.min(w - 1),
            y1: work.y1.min(h - 1),
        };
        let mut stats = Stats::new();
        #[cfg(target_arch = "x86_64")]
        let fast = !self.plain && std::arch::is_x86_feature_detected!("avx2");
        for y in inner.y0..inner.y1 {
            // Only near raw foreground (within the median's window) was filtered:
            // the raw bits of rows y − r ..= y + r, widened by r columns, then their
            // set bits inside the region, in order.
            vertical_or(&out.raw_bits, words, y, r, h, &mut out.near_bits);
            widen_bits(&mut out.near_bits[..words], r);
            for k in inner.x0 / 64..inner.x1.div_ceil(64) {
                let mut m = out.near_bits[k];
                let base = k * 64;
                if base < inner.x0 {
                    m &= u64::MAX << (inner.x0 - base);
                }
                if inner.x1 < base + 64 {
                    m &= (1u64 << (inner.x1 - base)) - 1;
                }
                #[cfg(target_arch = "x86_64")]
                if fast {
                    // SAFETY: AVX2 was detected.
                    unsafe { self.word_avx2(out, (base, y), m, &mut stats) };
                    continue;
                }
                self.block_plain(out, (base, y), m, &mut stats);
            }
        }
        out.dirty = inner;
        stats.store(out);
    }

    /// Pass 2 for the pixels `(x0 + b, y)` of the set bits `b` of `lanes`, one at a
    /// time: the reference for [`Self::block_avx2`].
    #[inline]
    fn block_plain(
        &self,
        out: &mut Foreground,
        (x0, y): (usize, usize),
        mut lanes: u64,
        stats: &mut Stats,
    ) {
        let w = self.width;
        while lanes != 0 {
            let x = x0 + lanes.trailing_zeros() as usize;
            lanes &= lanes - 1;
            let i = y * w + x;
            let d = out.filtered[i];
            if !self.is_foreground_raw(i, d) || self.is_flying(&out.filtered, (x, y), d) {
                continue;
            }
            let z = d as f32 * self.unit_m;
            out.depth_m[i] = z;
            out.wrote(x, x + 1, y);
            let p = self.proj.camera_from_pixel(x as f32, y as f32, z);
            stats.add(x, y, p);
        }
    }

    /// Pass 2 for word `m` of a row's pixels to test (`base` its first column):
    /// [`Self::block_avx2`] for each eight of them holding any, [`Self::block_plain`]
    /// near the frame's edge; then the row's box and ranges once.
    ///
    /// # Safety
    /// AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn word_avx2(
        &self,
        out: &mut Foreground,
        (base, y): (usize, usize),
        m: u64,
        stats: &mut Stats,
    ) {
        use std::arch::x86_64::*;
        let w = self.width;
        // The farthest a block reads from its first pixel (the flying-pixel test's
        // second neighbour, two rows and two columns away).
        let reach = 2 * w + 2;
        let mut acc = Ranges(
            _mm256_setzero_ps(),
            _mm256_set1_ps(f32::INFINITY),
            _mm256_set1_ps(f32::NEG_INFINITY),
        );
        let (mut first, mut last) = (usize::MAX, 0);
        for j in 0..8 {
            let lanes = (m >> (8 * j)) as u8;
            if lanes == 0 {
                continue;
            }
            let x0 = base + 8 * j;
            let i0 = y * w + x0;
            if i0 >= reach && i0 + reach + 8 <= w * self.height {
                // SAFETY: AVX2 is enabled here; every load lies within i0 ± reach
                // (+ 8) of the frame, checked just above.
                let keep = unsafe { self.block_avx2(out, (x0, y), lanes, stats, &mut acc) };
                if keep != 0 {
                    first = first.min(x0 + keep.trailing_zeros() as usize);
                    last = x0 + 31 - keep.leading_zeros() as usize;
                }
            } else {
                // (The plain block keeps its own box and ranges.)
                self.block_plain(out, (x0, y), lanes as u64, stats);
            }
        }
        if first != usize::MAX {
            out.wrote(first, last + 1, y);
            stats.add_span(first, last + 1, y);
            // Depth and height ranges: min and max do not depend on the order (no
            // NaN, no −0 among these values).
            stats.zmax = stats.zmax.max(hmax(acc.0));
            stats.ylo = stats.ylo.min(hmin(acc.1));
            stats.yhi = stats.yhi.max(hmax(acc.2));
        }
    }

    /// [`Self::block_plain`] for eight pixels `x0 .. x0 + 8` of row `y` at once (the
    /// set bits of `lanes`): the foreground test, the flying-pixel test and the
    /// back-projection in eight lanes, the same operations in the same order on
    /// each; then the accepted pixels' points and sums one by one, in order.
    ///
    /// # Safety
    /// AVX2; `i0 = y × width + x0` with `i0 ≥ 2 × width + 2` and
    /// `i0 + 2 × width + 10 ≤ width × height`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn block_avx2(
        &self,
        out: &mut Foreground,
        (x0, y): (usize, usize),
        lanes: u8,
        stats: &mut Stats,
        acc: &mut Ranges,
    ) -> u32 {
        use std::arch::x86_64::*;
        let (w, h) = (self.width, self.height);
        let i0 = y * w + x0;
        let f = out.filtered.as_ptr();
        // SAFETY (all loads): within i0 − 2w − 2 ..= i0 + 2w + 10 of the frame, as
        // the caller guarantees; eight u16 each, unaligned.
        let load = |i: usize| unsafe {
            _mm256_cvtepu16_epi32(_mm_loadu_si128(f.add(i) as *const __m128i))
        };
        let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        let near = _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(lanes as i32), bit), bit);
        let d = load(i0);
        // SAFETY: fg_max_raw is width × height long, like the frame.
        let lim = unsafe {
            _mm256_cvtepu16_epi32(_mm_loadu_si128(
                self.fg_max_raw.as_ptr().add(i0) as *const __m128i
            ))
        };
        // is_foreground_raw: lowest <= d <= lim.
        let bad = _mm256_or_si256(
            _mm256_cmpgt_epi32(_mm256_set1_epi32(self.lowest_raw as i32), d),
            _mm256_cmpgt_epi32(d, lim),
        );
        let mut ok = _mm256_andnot_si256(bad, near);
        if _mm256_movemask_ps(_mm256_castsi256_ps(ok)) == 0 {
            return 0;
        }
        let unit = _mm256_set1_ps(self.unit_m);
        let z = _mm256_mul_ps(_mm256_cvtepi32_ps(d), unit);
        let xs = _mm256_add_epi32(
            _mm256_set1_epi32(x0 as i32),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        );
        let jump = self.config.flying_pixel_jump_m;
        if jump > 0.0 && y >= 2 && y + 2 < h {
            // is_flying, lane by lane: t = max(jump, px × z × 1/f) / unit, truncated
            // (clamped first: any t past the largest depth step tests the same).
            let thr = _mm256_div_ps(
                _mm256_max_ps(
                    _mm256_set1_ps(jump),
                    _mm256_mul_ps(
                        _mm256_mul_ps(_mm256_set1_ps(self.config.flying_pixel_jump_px), z),
                        _mm256_set1_ps(self.inv_f),
                    ),
                ),
                unit,
            );
            let t = _mm256_cvttps_epi32(_mm256_min_ps(thr, _mm256_set1_ps(1.0e6)));
            let neg_t = _mm256_sub_epi32(_mm256_setzero_si256(), t);
            let zero = _mm256_setzero_si256();
            let max = _mm256_set1_epi32(u16::MAX as i32);
            let invalid = |v: __m256i| {
                _mm256_or_si256(_mm256_cmpeq_epi32(v, zero), _mm256_cmpeq_epi32(v, max))
            };
            let mut fly = zero;
            for s in [1, w, w + 1, w - 1] {
                let (za, zb) = (load(i0 - s), load(i0 + s));
                let (zaa, zbb) = (load(i0 - 2 * s), load(i0 + 2 * s));
                let (da, db) = (_mm256_sub_epi32(za, d), _mm256_sub_epi32(d, zb));
                let step = _mm256_or_si256(
                    _mm256_and_si256(_mm256_cmpgt_epi32(da, t), _mm256_cmpgt_epi32(db, t)),
                    _mm256_and_si256(_mm256_cmpgt_epi32(neg_t, da), _mm256_cmpgt_epi32(neg_t, db)),
                );
                // Not flat on a side: its second neighbour valid and more than t
                // from the first.
                let bent_a = _mm256_andnot_si256(
                    invalid(zaa),
                    _mm256_cmpgt_epi32(_mm256_abs_epi32(_mm256_sub_epi32(zaa, za)), t),
                );
                let bent_b = _mm256_andnot_si256(
                    invalid(zbb),
                    _mm256_cmpgt_epi32(_mm256_abs_epi32(_mm256_sub_epi32(zb, zbb)), t),
                );
                let hit = _mm256_andnot_si256(
                    _mm256_or_si256(
                        _mm256_or_si256(invalid(za), invalid(zb)),
                        _mm256_or_si256(bent_a, bent_b),
                    ),
                    step,
                );
                fly = _mm256_or_si256(fly, hit);
            }
            // Only off the border: 2 <= x < w − 2.
            let inside = _mm256_and_si256(
                _mm256_cmpgt_epi32(xs, _mm256_set1_epi32(1)),
                _mm256_cmpgt_epi32(_mm256_set1_epi32(w as i32 - 2), xs),
            );
            ok = _mm256_andnot_si256(_mm256_and_si256(fly, inside), ok);
        }
        let keep = _mm256_movemask_ps(_mm256_castsi256_ps(ok)) as u32;
        if keep == 0 {
            return 0;
        }
        let p = &self.proj;
        let px = _mm256_mul_ps(
            _mm256_mul_ps(
                _mm256_sub_ps(_mm256_cvtepi32_ps(xs), _mm256_set1_ps(p.cx)),
                z,
            ),
            _mm256_set1_ps(p.inv_fx),
        );
        let py = _mm256_mul_ps(
            _mm256_mul_ps(_mm256_set1_ps(y as f32 - p.cy), z),
            _mm256_set1_ps(p.inv_fy),
        );
        // SAFETY: lanes up to i0 + 8 <= width × height (the caller's bound); only
        // the accepted ones are written.
        unsafe { _mm256_maskstore_ps(out.depth_m.as_mut_ptr().add(i0), ok, z) };
        let (mut zd, mut xd, mut yd) = ([0.0f64; 8], [0.0f64; 8], [0.0f64; 8]);
        // SAFETY: eight f64 each, unaligned stores.
        unsafe {
            for (v, d) in [(z, &mut zd), (px, &mut xd), (py, &mut yd)] {
                _mm256_storeu_pd(d.as_mut_ptr(), _mm256_cvtps_pd(_mm256_castps256_ps128(v)));
                _mm256_storeu_pd(
                    d.as_mut_ptr().add(4),
                    _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v)),
                );
            }
        }
        // The sums of the pixels kept, in order (the sums' order fixes their bits).
        if keep == 0xff {
            for l in 0..8 {
                stats.sum[0] += xd[l];
                stats.sum[1] += yd[l];
                stats.sum[2] += zd[l];
            }
        } else {
            let mut k = keep;
            while k != 0 {
                let l = k.trailing_zeros() as usize;
                k &= k - 1;
                stats.sum[0] += xd[l];
                stats.sum[1] += yd[l];
                stats.sum[2] += zd[l];
            }
        }
        stats.count += keep.count_ones() as usize;
        let okf = _mm256_castsi256_ps(ok);
        acc.0 = _mm256_max_ps(acc.0, _mm256_blendv_ps(_mm256_setzero_ps(), z, okf));
        acc.1 = _mm256_min_ps(
            acc.1,
            _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), py, okf),
        );
        acc.2 = _mm256_max_ps(
            acc.2,
            _mm256_blendv_ps(_mm256_set1_ps(f32::NEG_INFINITY), py, okf),
        );
        keep
    }
}

/// Per lane, the largest depth and the smallest and largest height kept so far
/// in a row's fast blocks.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Ranges(
    std::arch::x86_64::__m256,
    std::arch::x86_64::__m256,
    std::arch::x86_64::__m256,
);

/// The largest of eight lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn hmax(v: std::arch::x86_64::__m256) -> f32 {
    use std::arch::x86_64::*;
    let m = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
    _mm_cvtss_f32(_mm_max_ss(m, _mm_shuffle_ps(m, m, 1)))
}

/// The smallest of eight lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn hmin(v: std::arch::x86_64::__m256) -> f32 {
    use std::arch::x86_64::*;
    let m = _mm_min_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    let m = _mm_min_ps(m, _mm_movehl_ps(m, m));
    _mm_cvtss_f32(_mm_min_ss(m, _mm_shuffle_ps(m, m, 1)))
}

/// Box, count and centroid of foreground pixels, accumulated as they are found.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stats {
    roi: Roi,
    sum: [f64; 3],
    count: usize,
    zmax: f32,
    ylo: f32,
    yhi: f32,
}

impl Stats {
    pub(crate) fn new() -> Stats {
        Stats {
            roi: Roi {
                x0: usize::MAX,
                y0: usize::MAX,
                x1: 0,
                y1: 0,
            },
            sum: [0.0; 3],
            count: 0,
            zmax: 0.0,
            ylo: f32::INFINITY,
            yhi: f32::NEG_INFINITY,
        }
    }

    /// The box's part of [`Self::add`] for pixels `x0 .. x1` of row `y`.
    #[inline]
    fn add_span(&mut self, x0: usize, x1: usize, y: usize) {
        self.roi.x0 = self.roi.x0.min(x0);
        self.roi.x1 = self.roi.x1.max(x1);
        self.roi.y0 = self.roi.y0.min(y);
        self.roi.y1 = self.roi.y1.max(y + 1);
    }

    #[inline]
    pub(crate) fn add(&mut self, x: usize, y: usize, p: [f32; 3]) {
        self.sum[0] += p[0] as f64;
        self.sum[1] += p[1] as f64;
        self.sum[2] += p[2] as f64;
        self.count += 1;
        self.zmax = self.zmax.max(p[2]);
        self.ylo = self.ylo.min(p[1]);
        self.yhi = self.yhi.max(p[1]);
        self.roi.x0 = self.roi.x0.min(x);
        self.roi.x1 = self.roi.x1.max(x + 1);
        self.roi.y0 = self.roi.y0.min(y);
        self.roi.y1 = self.roi.y1.max(y + 1);
    }

    /// Sets `fg`'s box, count, centroid, depth and height ranges (empty ones
    /// without pixels).
    pub(crate) fn store(self, fg: &mut Foreground) {
        if self.count == 0 {
            fg.roi = Roi::default();
            fg.count = 0;
            fg.centroid = [0.0; 3];
            fg.max_depth_m = 0.0;
            fg.y_range_m = [0.0; 2];
            return;
        }
        let n = self.count as f64;
        fg.roi = self.roi;
        fg.count = self.count;
        fg.max_depth_m = self.zmax;
        fg.y_range_m = [self.ylo, self.yhi];
        fg.centroid = self.sum.map(|v| (v / n) as f32);
    }
}

/// Plain reference implementations, for tests and benchmarks.
pub mod reference {
    /// Median of the `(2r+1)²` window around every pixel by sorting, borders replicated.
    pub fn median_filter(src: &[u16], width: usize, height: usize, radius: usize) -> Vec<u16> {
        let mut out = vec![0u16; width * height];
        let mut win = Vec::new();
        let r = radius as isize;
        for y in 0..height as isize {
            for x in 0..width as isize {
                win.clear();
                for dy in -r..=r {
                    for dx in -r..=r {
                        let yy = (y + dy).clamp(0, height as isize - 1) as usize;
                        let xx = (x + dx).clamp(0, width as isize - 1) as usize;
                        win.push(src[yy * width + xx]);
                    }
                }
                win.sort_unstable();
                out[y as usize * width + x as usize] = win[win.len() / 2];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn straight_line_networks_are_the_generated_ones() {
        assert_eq!(MEDIAN9, SelectionNetwork::median(9).pairs());
        assert_eq!(MEDIAN25, SelectionNetwork::median(25).pairs());
    }

    #[test]
    fn network_sizes_are_small() {
        assert!(SelectionNetwork::median(9).len() <= 25);
        assert!(SelectionNetwork::median(25).len() <= 160);
    }

    #[test]
    fn network_selects_median_exhaustively_on_zero_one_inputs() {
        // 0-1 principle: a comparator network selects correctly on all inputs iff on
        // all 0-1 inputs.
        let net = SelectionNetwork::median(9);
        for bits in 0u32..(1 << 9) {
            let mut v = [[0u16; 1]; 9];
            for (i, x) in v.iter_mut().enumerate() {
                x[0] = ((bits >> i) & 1) as u16;
            }
            let ones = bits.count_ones();
            net.apply(&mut v);
            assert_eq!(v[4][0], (ones >= 5) as u16);
        }
    }

    proptest! {
        /// `any_bit` equals a bit-by-bit look at `[a, b)`, `b` clamped to the mask
        /// (ranges within a word, across words, empty, and past the end).
        #[test]
        fn any_bit_matches_a_bit_loop(words in proptest::collection::vec(
                                          prop_oneof![Just(0u64), any::<u64>(),
                                                      (0u32..64).prop_map(|k| 1u64 << k)], 1..5),
                                      a in 0usize..330, len in 0usize..200) {
            let b = a + len;
            let want = (a..b.min(words.len() * 64)).any(|i| words[i / 64] >> (i % 64) & 1 != 0);
            prop_assert_eq!(any_bit(&words, a, b), want);
        }
    }

    proptest! {
        /// The box, count, centroid, deepest depth and vertical range kept while
        /// the pixels are found equal a scan of the foreground found (twice: the
        /// second frame's stale pixels cleared).
        #[test]
        fn the_foreground_summary_matches_a_scan(w in 4usize..40, h in 4usize..30,
                                                  seed in any::<u64>(), holes in 1u64..6) {
            let k = crate::camera::Intrinsics { width: w as u32, height: h as u32, fx: 30.0,
                fy: 30.0, cx: w as f64 / 2.0, cy: h as f64 / 2.0, depth_unit_m: 0.001,
                fps: 30.0 };
            let pre = Preprocess::new(PreprocessConfig::default(), w, h, 0.001, k.projection(), None);
            let mut fg = Foreground::new(w, h, k.projection());
            let mut s = seed | 1;
            for _ in 0..2 {
                let depth: Vec<u16> = (0..w * h).map(|_| {
                    s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                    if s % (holes + 1) == 0 { 0 } else { 1500 + (s >> 40) as u16 % 900 }
                }).collect();
                pre.run(&depth, &mut fg);
                let fgs: Vec<usize> = (0..w * h).filter(|&i| fg.is_fg(i)).collect();
                prop_assert_eq!(fg.count, fgs.len());
                // Each row's span is its first to last foreground pixel, and the
                // depth is zero outside it.
                for y in 0..h {
                    let row = &fg.depth_m[y * w..(y + 1) * w];
                    let span = match row.iter().position(|&z| z > 0.0) {
                        Some(a) => (a, row.iter().rposition(|&z| z > 0.0).unwrap() + 1),
                        None => (0, 0),
                    };
                    prop_assert_eq!(fg.row_span(y), span, "row {}", y);
                    prop_assert!(row.iter().all(|&z| z >= 0.0));
                }
                if fgs.is_empty() {
                    prop_assert_eq!(fg.y_range_m, [0.0, 0.0]);
                    continue;
                }
                let ys = fgs.iter().map(|&i| fg.point(i)[1]);
                let lo = ys.clone().fold(f32::INFINITY, f32::min);
                let hi = ys.fold(f32::NEG_INFINITY, f32::max);
                prop_assert_eq!(fg.y_range_m, [lo, hi]);
                let zmax = fgs.iter().map(|&i| fg.depth_m[i]).fold(0.0, f32::max);
                prop_assert_eq!(fg.max_depth_m, zmax);
                let x0 = fgs.iter().map(|&i| i % w).min().unwrap();
                let x1 = fgs.iter().map(|&i| i % w + 1).max().unwrap();
                prop_assert_eq!((fg.roi.x0, fg.roi.x1, fg.roi.y0, fg.roi.y1),
                                (x0, x1, fgs[0] / w, fgs[fgs.len() - 1] / w + 1));
            }
        }

        /// The fast pass 2 (eight pixels at a time) gives what the plain one does,
        /// bit for bit: filtered depths, depths, points, box, count, centroid and
        /// ranges, over two frames into one `Foreground` (the first one's pixels
        /// cleared), with and without flying-pixel removal and a background.
        #[test]
        fn fast_pass_matches_the_plain_one(w in 4usize..150, h in 4usize..40,
                                           seed in any::<u64>(), kernel in 0usize..3,
                                           jump in prop_oneof![Just(0.0f32), 0.01f32..0.1],
                                           jump_px in 0.0f32..6.0, with_bg in any::<bool>()) {
            let mut s = seed | 1;
            let mut rnd = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let k = crate::camera::Intrinsics { width: w as u32, height: h as u32, fx: 40.0,
                fy: 41.0, cx: w as f64 / 2.0 - 0.5, cy: h as f64 / 2.0 + 0.25,
                depth_unit_m: 0.001, fps: 30.0 };
            let config = PreprocessConfig {
                median: [MedianKernel::Off, MedianKernel::K3, MedianKernel::K5][kernel],
                flying_pixel_jump_m: jump,
                flying_pixel_jump_px: jump_px,
                ..PreprocessConfig::default()
            };
            let (cw, ch) = (2 + (rnd() % 9) as usize, 2 + (rnd() % 7) as usize);
            let bg: Vec<u16> = (0..w * h).map(|_| 3000 + (rnd() % 200) as u16).collect();
            let frame = |rnd: &mut dyn FnMut() -> u64| -> Vec<u16> {
                (0..w * h).map(|i| {
                    let (x, y) = (i % w, i / w);
                    let layer = [900u16, 1500, 2200, 3100][(x / cw + y / ch + (x * y) % 3) % 4];
                    match rnd() % 24 {
                        0 => 0,
                        1 => u16::MAX,
                        2 => 1200 + (rnd() % 900) as u16,
                        _ => layer + (rnd() % 12) as u16,
                    }
                }).collect()
            };
            let proj = k.projection();
            let mut fast = Preprocess::new(config.clone(), w, h, 0.001, proj,
                                           with_bg.then_some(&bg[..]));
            let mut plain = fast.clone();
            plain.plain = true;
            fast.plain = false;
            let (mut a, mut b) = (Foreground::new(w, h, proj), Foreground::new(w, h, proj));
            for _ in 0..2 {
                let depth = frame(&mut rnd);
                fast.run(&depth, &mut a);
                plain.run(&depth, &mut b);
                prop_assert_eq!(&a.filtered, &b.filtered);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(&a.depth_m), bits(&b.depth_m));
                prop_assert_eq!((a.roi.x0, a.roi.x1, a.roi.y0, a.roi.y1),
                                (b.roi.x0, b.roi.x1, b.roi.y0, b.roi.y1));
                prop_assert_eq!(a.count, b.count);
                prop_assert_eq!(a.centroid.map(f32::to_bits), b.centroid.map(f32::to_bits));
                prop_assert_eq!(a.max_depth_m.to_bits(), b.max_depth_m.to_bits());
                prop_assert_eq!(a.y_range_m.map(f32::to_bits), b.y_range_m.map(f32::to_bits));
            }
        }

        #[test]
        fn foreground_words_match_the_plain_test(
            w in 2usize..300, seed in any::<u64>(), lowest in 0u16..3000,
        ) {
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let row: Vec<u16> = (0..w).map(|_| match rnd() % 8 {
                0 => 0, 1 => u16::MAX, 2 => lowest, _ => (rnd() % 6000) as u16,
            }).collect();
            let lim: Vec<u16> = row.iter().map(|&d| match rnd() % 4 {
                0 => d, 1 => d.saturating_sub(1), 2 => 0, _ => (rnd() % 6000) as u16,
            }).collect();
            let mut fast = vec![0u64; w.div_ceil(64)];
            foreground_row(&row, &lim, lowest, &mut fast);
            for (k, &m) in fast.iter().enumerate() {
                prop_assert_eq!(m, foreground_word_plain(&row, &lim, lowest, k), "word {}", k);
            }
        }

        #[test]
        fn median_matches_sort_reference(
            w in 3usize..120, h in 3usize..30, k5 in any::<bool>(), seed in any::<u64>(),
            zeros in 0.0f64..0.5,
        ) {
            let mut s = seed | 1;
            let src: Vec<u16> = (0..w * h).map(|_| {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                if (s % 1000) as f64 / 1000.0 < zeros { 0 } else { (s >> 20) as u16 % 5000 }
            }).collect();
            let r = if k5 { 2 } else { 1 };
            let net = SelectionNetwork::median((2 * r + 1) * (2 * r + 1));
            let mut out = vec![0u16; w * h];
            let all = Roi { x0: 0, y0: 0, x1: w, y1: h };
            median_filter(&net, r, &src, w, h, all, &mut out);
            let want = reference::median_filter(&src, w, h, r);
            prop_assert_eq!(&out, &want);
            // Every instruction set's version, not only the one this processor picks.
            let mut plain = vec![0u16; w * h];
            median_filter_impl(&net, r, &src, w, h, all, &mut plain);
            prop_assert_eq!(&plain, &want, "portable");
            let mut lanes = vec![[0i16; LANES]; (2 * r + 1) * (2 * r + 1)];
            let mut generic = vec![0u16; w * h];
            generic_strips(&net, r, &src, w, h, all, &mut generic, &mut lanes);
            prop_assert_eq!(&generic, &want, "run-time network");
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    let mut v = vec![0u16; w * h];
                    // SAFETY: AVX2 is present (checked).
                    unsafe { median_filter_avx2(&net, r, &src, w, h, all, &mut v) };
                    prop_assert_eq!(&v, &want, "avx2");
                }
                if std::arch::is_x86_feature_detected!("avx512bw") {
                    let mut v = vec![0u16; w * h];
                    // SAFETY: AVX-512BW is present (checked).
                    unsafe { median_filter_avx512(&net, r, &src, w, h, all, &mut v) };
                    prop_assert_eq!(&v, &want, "avx512");
                }
            }
        }
    }
}
