//! The surface graph of Eq. 1: 8-neighbour pixels joined where their 3D distance is
//! under δ, weighted by that distance.
//!
//! The graph is stored on the implicit pixel grid: pixel `i` has eight candidate
//! neighbours found by index arithmetic, and `weights[i][k]` is the edge weight to
//! neighbour `k` ([`NEIGHBOURS`]) or [`NO_EDGE`]. Edges are symmetric:
//! `weights[i][k] == weights[j][7 - k]` for `j` the `k`-th neighbour of `i`.

use crate::camera::Projection;
use crate::preprocess::{Foreground, Roi};

/// Weight of a missing edge.
pub const NO_EDGE: f32 = f32::INFINITY;

/// The eight neighbour offsets `(dx, dy)`; neighbour `7 - k` is the opposite of `k`.
pub const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Settings of the graph stage.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct GraphConfig {
    /// δ of Eq. 1: the largest 3D distance of an edge, metres. Default 0.05.
    pub delta_m: f32,
    /// δ is at least this many pixel footprints at the pair's depth
    /// (`delta_px × (z₁ + z₂) / 2 / f`), so that surfaces seen at grazing angles by
    /// low-resolution cameras stay connected. 0 gives Eq. 1's fixed δ. Default 5.
    pub delta_px: f32,
    /// δ is at least this × z² (z the pair's mean depth, metres): a structured-light
    /// camera's depth comes in steps growing with z² (1/8 pixel of disparity: about
    /// 0.003 z² for a Kinect), and a surface seen beyond 3.5 m would otherwise fall
    /// apart into terraces one step apart. 0 turns it off. Default 0.0045.
    pub delta_per_m2: f32,
    /// Parts of the person the graph leaves unconnected (a limb seen end-on, the
    /// head behind raised forearms) are joined to the rest by their shortest 3D gap
    /// up to this length, metres ([`crate::islands`]); 0 turns it off. Default 0.25.
    pub island_max_gap_m: f32,
    /// Smallest island joined, m² of surface as seen. Default 0.003 (a fist seen
    /// end-on is about 0.005).
    pub island_min_area_m2: f32,
    /// An island is joined wherever its border comes within this much of its
    /// shortest gap (along the whole line where it is attached), metres. Default 0.03.
    pub island_slack_m: f32,
    /// Separate places (15 cm apart on the island) an island may be attached at,
    /// 1–3. Default 1: two (crossed forearms joined at both elbows) was measured
    /// and is worse on a hand swept in front of the body (README).
    pub island_attachments: usize,
    /// An island lying mostly inside one limb's map of the last frame is joined to
    /// that limb where it can be (within the gap), and to the nearest part
    /// otherwise ([`crate::islands::Islands::bridge_hinted`]). Default true.
    pub island_limb_hints: bool,
    /// Smallest island joined when it lies at least half inside a limb's map of the
    /// last frame (a piece of a known limb, such as a small fist seen end-on at 10
    /// fps, rather than a speck), m² of surface as seen. Default 0.001.
    pub island_limb_min_area_m2: f32,
    /// Such an island, when elongated (its main axis holds 70% of its points'
    /// spread: a hand and wrist cut off the forearm by the other forearm), is
    /// joined to the target that minimises the 3D gap plus this × the target's
    /// distance from the island's axis (its forearm goes on along it; the forearm
    /// that cut it crosses it), and not to a target more than
    /// `island_limb_front_margin_m` in front of it. 0 turns the rule off.
    /// Default 2.
    pub island_limb_axis_weight: f32,
    /// See `island_limb_axis_weight`, metres. Default 0.03.
    pub island_limb_front_margin_m: f32,
}

impl Default for GraphConfig {
    fn default() -> Self {
        GraphConfig {
            delta_m: 0.05,
            delta_px: 5.0,
            delta_per_m2: 0.0045,
            island_max_gap_m: 0.25,
            island_min_area_m2: 0.003,
            island_slack_m: 0.03,
            island_attachments: 1,
            island_limb_hints: true,
            island_limb_min_area_m2: 0.001,
            island_limb_axis_weight: 2.0,
            island_limb_front_margin_m: 0.03,
        }
    }
}

impl GraphConfig {
    /// The δ for two points at depths `za`, `zb`, with `inv_f` = 1 / the smaller focal
    /// length.
    #[inline]
    pub fn delta_at(&self, za: f32, zb: f32, inv_f: f32) -> f32 {
        let z = 0.5 * (za + zb);
        self.delta_m
            .max(self.delta_px * z * inv_f)
            .max(self.delta_per_m2 * z * z)
    }
}

/// The graph of one frame, on the pixel grid.
#[derive(Debug, Clone)]
pub struct Graph {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Index offsets of the eight neighbours.
    pub offsets: [isize; 8],
    /// Edge weights per pixel and neighbour, metres; [`NO_EDGE`] where none. Valid
    /// for the graph's foreground pixels only: those off it may hold any values
    /// (what an earlier frame left), but no foreground pixel has an edge to them.
    pub weights: Vec<[f32; 8]>,
    /// Per pixel, bit `k` set where it has its edge `k` (`weights` not
    /// [`NO_EDGE`]): what the floods over the graph read, a byte a pixel instead
    /// of 32 (see [`Graph::mask`]).
    mask: Vec<u8>,
    /// Region whose weights are valid (the foreground's region of interest).
    pub roi: Roi,
    /// Per row of the region, the columns `[a, b)` that hold all its foreground
    /// pixels (the foreground's [`Foreground::row_span`] inside the region; the
    /// whole row for a graph not built from a foreground): what a run of
    /// Dijkstra can reach there, but by bridges.
    spans: Vec<(u32, u32)>,
    /// Number of directed edges (twice the undirected ones), bridges not counted.
    pub edges: usize,
    /// First bridge of each pixel (an index into `bridges`), [`NO_BRIDGE`] if none.
    pub bridge_head: Vec<u32>,
    /// Extra edges beyond the eight neighbours (see [`Graph::add_bridge`]), as
    /// singly linked lists per pixel; capacity fixed at construction.
    pub bridges: crate::buf::Buf<Bridge>,
    bridged: crate::buf::Buf<u32>,
    /// Row scratch of [`build_graph`]: the x, y, z of three image rows (above, this,
    /// below) and one row of each direction's weights.
    rows: Box<RowScratch>,
    /// The lightest and the heaviest edge (bridges included), metres; `INFINITY` and
    /// 0 without edges. Cuts only remove edges, so these stay bounds.
    pub weight_range: (f32, f32),
    /// The edges removed by [`Graph::cut`] since the graph was built, as `8 i + k`
    /// (pixel, direction), `cut_log[..cut_len]`; fixed length, so that clones do
    /// not allocate.
    cut_log: Vec<u32>,
    cut_len: usize,
    /// More cuts than `cut_log` holds were made (the log is incomplete).
    cut_overflow: bool,
    /// Changes so far (builds, cuts, bridges made or cleared): what was computed on
    /// the graph is known to still hold while this stays the same.
    version: u64,
}

/// No bridge.
pub const NO_BRIDGE: u32 = u32::MAX;

/// An extra directed edge: where to, its weight, and the pixel's next bridge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bridge {
    /// Target pixel.
    pub to: u32,
    /// Weight, metres.
    pub weight: f32,
    /// The next bridge of the same pixel, or [`NO_BRIDGE`].
    pub next: u32,
}

impl Graph {
    /// An empty graph for `width × height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        let w = width as isize;
        let mut offsets = [0isize; 8];
        for (o, &(dx, dy)) in offsets.iter_mut().zip(NEIGHBOURS.iter()) {
            *o = dy * w + dx;
        }
        Graph {
            width,
            height,
            offsets,
            weights: vec![[NO_EDGE; 8]; width * height],
            mask: vec![0; width * height],
            roi: Roi::default(),
            spans: vec![(0, width as u32); height],
            edges: 0,
            bridge_head: vec![NO_BRIDGE; width * height],
            bridges: crate::buf::Buf::with_capacity(Self::MAX_BRIDGES),
            bridged: crate::buf::Buf::with_capacity(Self::MAX_BRIDGES),
            rows: Box::new(RowScratch::new(width)),
            weight_range: (f32::INFINITY, 0.0),
            cut_log: vec![0; (width * height / 4).max(64)],
            cut_len: 0,
            cut_overflow: false,
            version: 0,
        }
    }

    /// Most bridges a frame may hold.
    pub const MAX_BRIDGES: usize = 1 << 15;

    /// Adds an undirected bridge of `weight` between pixels `a` and `b` (edges
    /// across a gap, as over a limb that hides the body behind it); returns false
    /// when the bridges are full.
    pub fn add_bridge(&mut self, a: usize, b: usize, weight: f32) -> bool {
        self.version += 1;
        if self.bridges.len() + 2 > Self::MAX_BRIDGES {
            return false;
        }
        self.weight_range = (
            self.weight_range.0.min(weight),
            self.weight_range.1.max(weight),
        );
        for (u, v) in [(a, b), (b, a)] {
            let head = self.bridge_head[u];
            if head == NO_BRIDGE {
                self.bridged.push(u as u32);
            }
            self.bridge_head[u] = self.bridges.len() as u32;
            self.bridges.push(Bridge {
                to: v as u32,
                weight,
                next: head,
            });
        }
        true
    }

    /// Empties it for a new frame over `fg`'s region (no edges, no bridges) and
    /// returns that region.
    fn start(&mut self, fg: &Foreground) -> Roi {
        self.version += 1;
        self.clear_bridges();
        self.cut_len = 0;
        self.cut_overflow = false;
        self.roi = fg.roi;
        let r = fg.roi;
        for y in r.y0..r.y1 {
            let (a, b) = fg.row_span(y);
            let (a, b) = (a.clamp(r.x0, r.x1), b.clamp(r.x0, r.x1));
            self.spans[y] = (a as u32, b.max(a) as u32);
        }
        self.edges = 0;
        self.weight_range = (f32::INFINITY, 0.0);
        fg.roi
    }

    /// Columns `[a, b)` of row `y` (inside the region) that hold all its
    /// foreground pixels: no grid edge reaches a pixel of the row outside them.
    #[inline]
    pub fn row_span(&self, y: usize) -> (usize, usize) {
        let (a, b) = self.spans[y];
        (a as usize, b as usize)
    }

    /// The edges removed by [`Graph::cut`] since the graph was built, as (pixel,
    /// direction), or `None` when there were more than the log holds.
    pub fn cuts(&self) -> Option<impl Iterator<Item = (usize, usize)> + '_> {
        (!self.cut_overflow).then(|| {
            self.cut_log[..self.cut_len]
                .iter()
                .map(|&c| (c as usize / 8, c as usize % 8))
        })
    }

    /// The edges of pixel `u`, grid edges and bridges: (neighbour, weight).
    pub fn links(&self, u: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let ws = &self.weights[u];
        let grid = (0..8)
            .filter(move |&k| ws[k] != NO_EDGE)
            .map(move |k| (self.neighbour(u, k), ws[k]));
        let mut b = self.bridge_head[u];
        let bridges = std::iter::from_fn(move || {
            (b != NO_BRIDGE).then(|| {
                let br = self.bridges[b as usize];
                b = br.next;
                (br.to as usize, br.weight)
            })
        });
        grid.chain(bridges)
    }

    /// The number of changes made to the graph through its methods so far (see
    /// [`crate::landmarks::ComponentScratch::region`]).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Number of undirected bridges.
    pub fn bridge_count(&self) -> usize {
        self.bridges.len() / 2
    }

    /// Removes every bridge.
    pub fn clear_bridges(&mut self) {
        self.version += 1;
        for &u in &self.bridged {
            self.bridge_head[u as usize] = NO_BRIDGE;
        }
        self.bridged.clear();
        self.bridges.clear();
    }

    /// The edges pixel `i` has, bit `k` for its edge to neighbour `k`, as its
    /// weights tell ([`edge_mask`]); like them, valid for the graph's foreground
    /// pixels only.
    #[inline(always)]
    pub fn mask(&self, i: usize) -> u8 {
        self.mask[i]
    }

    /// Every pixel's edge mask ([`Graph::mask`]), for loops that read many.
    #[inline]
    pub(crate) fn masks(&self) -> &[u8] {
        &self.mask
    }
}

/// `visit(k)` for the eight directions in order, written out: inlined, each call's
/// bit and offset are constants (a `for k in 0..8` loop around a flood's tests is
/// left a loop by the compiler, twice the instructions).
#[inline(always)]
pub(crate) fn each_direction(mut visit: impl FnMut(usize)) {
    visit(0);
    visit(1);
    visit(2);
    visit(3);
    visit(4);
    visit(5);
    visit(6);
    visit(7);
}

impl Graph {
    /// The `k`-th neighbour of pixel `i` (caller guarantees it is inside the image).
    #[inline]
    pub fn neighbour(&self, i: usize, k: usize) -> usize {
        (i as isize + self.offsets[k]) as usize
    }

    /// Removes the edge between `i` and its `k`-th neighbour, both directions.
    #[inline]
    pub fn cut(&mut self, i: usize, k: usize) {
        self.version += 1;
        let j = self.neighbour(i, k);
        if self.weights[i][k] != NO_EDGE {
            self.edges -= 2;
            if self.cut_len < self.cut_log.len() && i < (u32::MAX / 8) as usize {
                self.cut_log[self.cut_len] = (8 * i + k) as u32;
                self.cut_len += 1;
            } else {
                self.cut_overflow = true;
            }
        }
        self.weights[i][k] = NO_EDGE;
        self.weights[j][7 - k] = NO_EDGE;
        self.mask[i] &= !(1 << k);
        self.mask[j] &= !(1 << (7 - k));
    }
}

#[inline]
fn dist3(a: [f32; 3], b: [f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Per-row buffers of [`build_graph`], structure of arrays so that the distance loops
/// run over contiguous lanes.
#[derive(Debug, Clone)]
struct RowScratch {
    /// x, y, z of rows y and y + 1 (each `width + 2` long, shifted by one so that
    /// x − 1 and x + 1 stay inside).
    xyz: [[Vec<f32>; 3]; 2],
    /// This row's weights toward the four neighbours right and below
    /// (`FORWARD`), at index `j + 1` for pixel `x0 + j`; `NO_EDGE` where none.
    fw: [Vec<f32>; 4],
    /// The previous row's weights toward its three neighbours below (directions
    /// 5, 6, 7): the current row's edges upward. `NO_EDGE` outside `prev_run`.
    up: [Vec<f32>; 3],
    /// The previous row's run of foreground, `[a, b)` in `j`.
    prev_run: (usize, usize),
}

/// The directions computed per row (right, down-left, down, down-right); the other
/// four are the same edges seen from the other end.
const FORWARD: [usize; 4] = [4, 5, 6, 7];

impl RowScratch {
    fn new(width: usize) -> Self {
        let row = || vec![0.0f32; width + 2];
        let none = || vec![NO_EDGE; width + 2];
        RowScratch {
            xyz: std::array::from_fn(|_| [row(), row(), row()]),
            fw: std::array::from_fn(|_| none()),
            up: std::array::from_fn(|_| none()),
            prev_run: (0, 0),
        }
    }
}

/// Builds the graph of Eq. 1 over the foreground in one pass over its region.
///
/// Every foreground pixel gets all eight weights (missing edges as [`NO_EDGE`]);
/// pixels outside the foreground are never read by later stages (those between a
/// row's first and last foreground pixel may get eight `NO_EDGE`s). Row by row: the
/// two rows' points copied into coordinate rows, the distances and δ tests toward the
/// four neighbours right and below as one vectorisable loop each (the other four
/// are the same edges, from the row before or the pixel to the left), then the
/// weights gathered per pixel (the same floating-point operations as
/// [`build_graph_reference`], whose differences only change sign, so the same bits).
///
/// On x86-64 processors with AVX2 the same code runs compiled for it (twice the
/// lanes; the same IEEE operations, so the same bits).
pub fn build_graph(config: &GraphConfig, fg: &Foreground, inv_f: f32, graph: &mut Graph) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { build_graph_avx2(config, fg, inv_f, graph) };
        return;
    }
    build_graph_impl::<false>(config, fg, inv_f, graph);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn build_graph_avx2(config: &GraphConfig, fg: &Foreground, inv_f: f32, graph: &mut Graph) {
    build_graph_impl::<true>(config, fg, inv_f, graph);
}

/// The eight weights of pixels `x0 + j .. x0 + j + 8` of row `y` from the rows of
/// direction weights (`rows[k][j + i]`: weight `k` of pixel `j + i`), as one 8×8
/// transpose, into `out[0..8]`, and their edge masks ([`edge_mask`]) into
/// `masks[0..8]`, from the transposed registers (not read back from `out`).
///
/// # Safety
/// The processor has AVX2; every `rows[k]` holds 8 values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn transpose8(rows: [&[f32]; 8], out: &mut [[f32; 8]], masks: &mut [u8]) {
    use std::arch::x86_64::*;
    assert!(out.len() >= 8 && masks.len() >= 8 && rows.iter().all(|r| r.len() >= 8));
    // SAFETY: every row holds 8 values, `out` and `masks` 8 pixels (asserted).
    unsafe {
        let r: [__m256; 8] = std::array::from_fn(|k| _mm256_loadu_ps(rows[k].as_ptr()));
        let t0 = _mm256_unpacklo_ps(r[0], r[1]);
        let t1 = _mm256_unpackhi_ps(r[0], r[1]);
        let t2 = _mm256_unpacklo_ps(r[2], r[3]);
        let t3 = _mm256_unpackhi_ps(r[2], r[3]);
        let t4 = _mm256_unpacklo_ps(r[4], r[5]);
        let t5 = _mm256_unpackhi_ps(r[4], r[5]);
        let t6 = _mm256_unpacklo_ps(r[6], r[7]);
        let t7 = _mm256_unpackhi_ps(r[6], r[7]);
        let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
        let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
        let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
        let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
        let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
        let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
        let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
        let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
        let px = [
            _mm256_permute2f128_ps::<0x20>(u0, u4),
            _mm256_permute2f128_ps::<0x20>(u1, u5),
            _mm256_permute2f128_ps::<0x20>(u2, u6),
            _mm256_permute2f128_ps::<0x20>(u3, u7),
            _mm256_permute2f128_ps::<0x31>(u0, u4),
            _mm256_permute2f128_ps::<0x31>(u1, u5),
            _mm256_permute2f128_ps::<0x31>(u2, u6),
            _mm256_permute2f128_ps::<0x31>(u3, u7),
        ];
        let o = out.as_mut_ptr() as *mut f32;
        let none = _mm256_set1_ps(NO_EDGE);
        for (i, v) in px.into_iter().enumerate() {
            _mm256_storeu_ps(o.add(8 * i), v);
            // NEQ_UQ is `!=`: edge_mask's test.
            *masks.get_unchecked_mut(i) =
                _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NEQ_UQ>(v, none)) as u8;
        }
    }
}

/// The camera-frame x and y of row `y`'s pixels `x0 .. x0 + zs.len()` at depths
/// `zs` into `xs` and `ys` (as long), eight at a time: [`Projection`]'s
/// `camera_from_pixel` operations in the same order, so its bits. Returns how many
/// it wrote (a multiple of eight; the rest are the caller's, [`back_project`]).
///
/// # Safety
/// The processor has AVX2; `x0 + zs.len()` fits an `i32`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn back_project_avx2(
    proj: &Projection,
    (x0, y): (usize, usize),
    zs: &[f32],
    xs: &mut [f32],
    ys: &mut [f32],
) -> usize {
    use std::arch::x86_64::*;
    let n = zs.len().min(xs.len()).min(ys.len()) / 8 * 8;
    // SAFETY: AVX2 (the caller's contract); the loads read zs[i..i + 8] and the
    // stores write xs[i..i + 8], ys[i..i + 8], with i + 8 <= n.
    unsafe {
        let (cx, ifx, ify) = (
            _mm256_set1_ps(proj.cx),
            _mm256_set1_ps(proj.inv_fx),
            _mm256_set1_ps(proj.inv_fy),
        );
        let vy = _mm256_set1_ps(y as f32 - proj.cy);
        let mut col = _mm256_add_epi32(
            _mm256_set1_epi32(x0 as i32),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        );
        let mut i = 0;
        while i < n {
            let z = _mm256_loadu_ps(zs.as_ptr().add(i));
            let x = _mm256_mul_ps(
                _mm256_mul_ps(_mm256_sub_ps(_mm256_cvtepi32_ps(col), cx), z),
                ifx,
            );
            _mm256_storeu_ps(xs.as_mut_ptr().add(i), x);
            _mm256_storeu_ps(
                ys.as_mut_ptr().add(i),
                _mm256_mul_ps(_mm256_mul_ps(vy, z), ify),
            );
            col = _mm256_add_epi32(col, _mm256_set1_epi32(8));
            i += 8;
        }
    }
    n
}

/// The plain [`back_project_avx2`] from its `from`-th pixel on.
#[inline(always)]
fn back_project(
    proj: &Projection,
    (x0, y): (usize, usize),
    zs: &[f32],
    xs: &mut [f32],
    ys: &mut [f32],
    from: usize,
) {
    for (j, &z) in zs.iter().enumerate().skip(from) {
        let p = proj.camera_from_pixel((x0 + j) as f32, y as f32, z);
        xs[j] = p[0];
        ys[j] = p[1];
    }
}

/// The first index of `z` holding a positive depth and one past the last, `None`
/// where none does (NaN is not positive).
#[inline]
fn positive_span(z: &[f32]) -> Option<(usize, usize)> {
    let a = z.iter().position(|&v| v > 0.0)?;
    Some((a, z.iter().rposition(|&v| v > 0.0).map_or(a, |b| b) + 1))
}

/// [`positive_span`], eight depths at a time where the processor has AVX2.
#[inline]
pub(crate) fn positive_span_fast(z: &[f32]) -> Option<(usize, usize)> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (just checked).
        return unsafe { positive_span_avx2(z) };
    }
    positive_span(z)
}

/// [`positive_span`] eight depths at a time (one comparison and mask per eight,
/// from each end).
///
/// # Safety
/// The processor has AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn positive_span_avx2(z: &[f32]) -> Option<(usize, usize)> {
    use std::arch::x86_64::*;
    let n = z.len();
    let full = n - n % 8;
    // SAFETY: every load reads z[i..i + 8] with i + 8 <= full <= n.
    let positive = |i: usize| unsafe {
        let v = _mm256_loadu_ps(z.as_ptr().add(i));
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(v, _mm256_setzero_ps())) as u32
    };
    let mut a = None;
    let mut i = 0;
    while i < full {
        let m = positive(i);
        if m != 0 {
            a = Some(i + m.trailing_zeros() as usize);
            break;
        }
        i += 8;
    }
    let a = match a {
        Some(a) => a,
        None => full + z[full..].iter().position(|&v| v > 0.0)?,
    };
    // From the end: the tail past the last full block, then blocks down to a's.
    if let Some(b) = z[full.max(a)..].iter().rposition(|&v| v > 0.0) {
        return Some((a, full.max(a) + b + 1));
    }
    let mut i = full;
    while i > a {
        i -= 8;
        let m = positive(i);
        if m != 0 {
            return Some((a, i + 32 - m.leading_zeros() as usize));
        }
    }
    Some((a, a + 1))
}

/// `AVX2`: compiled for AVX2 (the caller checked the processor), the weights
/// gathered eight pixels at a time by [`transpose8`].
#[inline(always)]
fn build_graph_impl<const AVX2: bool>(
    config: &GraphConfig,
    fg: &Foreground,
    inv_f: f32,
    graph: &mut Graph,
) {
    let w = fg.width;
    let roi = graph.start(fg);
    if roi.is_empty() {
        return;
    }
    // Columns x0 − 1 ..= x1 of rows y0 ..= y1 are read: the preprocessing keeps the
    // region inside the image's one-pixel border; a region touching the edge (a
    // foreground made by hand) takes the plain path.
    if roi.x0 == 0 || roi.y0 == 0 || roi.x1 >= w || roi.y1 >= fg.height {
        build_graph_reference(config, fg, inv_f, graph);
        return;
    }
    let (x0, x1) = (roi.x0, roi.x1);
    let rows = &mut *graph.rows;
    let weights = &mut graph.weights;
    let mask = &mut graph.mask;
    // Row y's columns x0 − 1 + lo .. x0 − 1 + hi, at indices lo .. hi: only those
    // the row's edges and those of the row above read (the rest of the region's
    // width is never read, and keeps what earlier rows left).
    let load = |dst: &mut [Vec<f32>; 3], y: usize, (lo, hi): (usize, usize)| {
        let at = y * w + x0 - 1;
        let zs = &fg.depth_m[at + lo..at + hi];
        let [dx, dy, dz] = dst;
        // Non-foreground pixels get z = 0 (and x = y = 0).
        dz[lo..hi].copy_from_slice(zs);
        let (dx, dy) = (&mut dx[lo..hi], &mut dy[lo..hi]);
        let first = (x0 - 1 + lo, y);
        let mut from = 0;
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: compiled for AVX2 only when the caller checked the processor
            // (`build_graph_avx2`); columns are below the frame's width, an i32.
            from = unsafe { back_project_avx2(&fg.proj, first, zs, dx, dy) };
        }
        back_project(&fg.proj, first, zs, dx, dy, from);
    };
    // Row y's run from its first to its last foreground pixel, `[a, b)` in j (the
    // region's box is several times the person's area: arms out, legs apart).
    // Searched inside the row's span of depth (zero outside it), not the region's
    // whole width: the same run, without reading the gaps around it.
    let run_of = |y: usize| {
        let (sa, sb) = fg.row_span(y);
        let (a, b) = (sa.max(x0), sb.min(x1));
        if a >= b {
            return None;
        }
        let zc = &fg.depth_m[y * w + a..y * w + b];
        let shift = |r: Option<(usize, usize)>| r.map(|(p, q)| (p + a - x0, q + a - x0));
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: compiled for AVX2 only when the caller checked the processor
            // (`build_graph_avx2`).
            return shift(unsafe { positive_span_avx2(zc) });
        }
        shift(positive_span(zc))
    };
    // What a row's own edges read of it: its run and the pixel right of it.
    let own = |run: Option<(usize, usize)>| run.map_or((0, 0), |(a, b)| (a + 1, b + 2));
    // The row above the region holds no foreground: no edges upward.
    {
        let (pa, pb) = rows.prev_run;
        for u in rows.up.iter_mut() {
            u[pa..pb + 2].fill(NO_EDGE);
        }
        rows.prev_run = (0, 0);
    }
    let mut run = run_of(roi.y0);
    load(&mut rows.xyz[0], roi.y0, own(run));
    let mut fwd_edges = 0usize;
    let (mut lo, mut hi) = (f32::INFINITY.to_bits(), 0u32);
    for y in roi.y0..roi.y1 {
        // The row below: what its own edges read, and what this row's edges down
        // read (its run widened by one pixel each side).
        let below = run_of(y + 1);
        let (oa, ob) = own(below);
        let range = match run {
            Some((a, b)) if oa < ob => (a.min(oa), (b + 2).max(ob)),
            Some((a, b)) => (a, b + 2),
            None => (oa, ob),
        };
        load(&mut rows.xyz[1], y + 1, range);
        let RowScratch {
            xyz,
            fw,
            up,
            prev_run,
        } = &mut *rows;
        // Only this row's run.
        if let Some((a, b)) = run {
            let n = b - a;
            for (f, &k) in FORWARD.iter().enumerate() {
                let (ddx, ddy) = NEIGHBOURS[k];
                let r = &xyz[ddy as usize];
                let c = &xyz[0];
                let off = (1 + ddx) as usize + a;
                let out = &mut fw[f][1 + a..1 + b];
                let (ax, ay, az) = (
                    &c[0][1 + a..1 + b],
                    &c[1][1 + a..1 + b],
                    &c[2][1 + a..1 + b],
                );
                let (bx, by, bz) = (
                    &r[0][off..off + n],
                    &r[1][off..off + n],
                    &r[2][off..off + n],
                );
                // With the count and range in the same loop (positive floats
                // order as their bits; NO_EDGE is the largest).
                let (mut count, mut l, mut h) = (0u32, lo, hi);
                for j in 0..n {
                    let (zi, zj) = (az[j], bz[j]);
                    let d = [ax[j] - bx[j], ay[j] - by[j], zi - zj];
                    let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    // `&`, not `&&`: no branches, so the loop vectorises.
                    let ok = (zi > 0.0) & (zj > 0.0) & (dist < config.delta_at(zi, zj, inv_f));
                    let wt = if ok { dist } else { NO_EDGE };
                    out[j] = wt;
                    let bits = wt.to_bits();
                    count += ok as u32;
                    l = l.min(bits);
                    h = h.max(if ok { bits } else { 0 });
                }
                fwd_edges += count as usize;
                (lo, hi) = (l, h);
            }
            // The run's first pixel has no edge to the left (the entry left of
            // the run is stale: set it, so that the block gather reads no edge).
            fw[0][a] = NO_EDGE;
            let zrow = &xyz[0][2];
            let (fr, fdl, fd, fdr) = (&fw[0], &fw[1], &fw[2], &fw[3]);
            let (uul, uu, uur) = (&up[2], &up[1], &up[0]);
            let mut from = a;
            #[cfg(target_arch = "x86_64")]
            if AVX2 {
                // Eight pixels at a time, the run's off-foreground pixels too: all
                // their weights are NO_EDGE (each edge needs both ends' depths).
                let row = &mut weights[y * w + x0..y * w + x0 + b];
                while from + 8 <= b {
                    let j = from;
                    // Eight pixels off the foreground (the gap between the legs,
                    // between an arm and the body): no edges, and their weights
                    // are never read (as of any pixel off the foreground); the
                    // masks are written all the same.
                    let z8: &[f32; 8] = zrow[j + 1..j + 9].try_into().expect("8 depths");
                    if !z8.iter().fold(false, |o, &z| o | (z > 0.0)) {
                        let at = y * w + x0 + j;
                        mask[at..at + 8].fill(0);
                        from += 8;
                        continue;
                    }
                    let src = [
                        &uul[j..j + 8],
                        &uu[j + 1..j + 9],
                        &uur[j + 2..j + 10],
                        &fr[j..j + 8],
                        &fr[j + 1..j + 9],
                        &fdl[j + 1..j + 9],
                        &fd[j + 1..j + 9],
                        &fdr[j + 1..j + 9],
                    ];
                    let at = y * w + x0 + j;
                    // SAFETY: this code is compiled for AVX2 only when the caller
                    // checked the processor (`build_graph_avx2`); the slices hold
                    // 8 values each, `row[j..]` and `mask[at..]` at least 8 pixels
                    // (j + 8 <= b).
                    unsafe { transpose8(src, &mut row[j..j + 8], &mut mask[at..at + 8]) };
                    from += 8;
                }
            }
            for j in from..b {
                if !(zrow[j + 1] > 0.0) {
                    continue;
                }
                let left = fr[j];
                // Up-left is the down-right edge of the pixel above-left, etc.
                let wts = [
                    uul[j],
                    uu[j + 1],
                    uur[j + 2],
                    left,
                    fr[j + 1],
                    fdl[j + 1],
                    fd[j + 1],
                    fdr[j + 1],
                ];
                weights[y * w + x0 + j] = wts;
                mask[y * w + x0 + j] = edge_mask(&wts);
            }
        }
        // This row's downward edges become the next row's upward ones: clear the
        // old run, copy the new one.
        let (pa, pb) = *prev_run;
        for u in up.iter_mut() {
            u[pa + 1..pb + 1].fill(NO_EDGE);
        }
        let (a, b) = run.unwrap_or((0, 0));
        for (u, f) in up.iter_mut().zip(&fw[1..]) {
            u[a + 1..b + 1].copy_from_slice(&f[a + 1..b + 1]);
        }
        *prev_run = (a, b);
        rows.xyz.swap(0, 1);
        run = below;
    }
    graph.edges = 2 * fwd_edges;
    graph.weight_range = (f32::from_bits(lo), f32::from_bits(hi));
}

/// Bit `k` set where `ws[k]` is an edge (not [`NO_EDGE`]).
#[inline(always)]
pub fn edge_mask(ws: &[f32; 8]) -> u8 {
    ws.iter()
        .enumerate()
        .fold(0, |m, (k, &w)| m | (((w != NO_EDGE) as u8) << k))
}

/// [`build_graph`] written plainly, pixel by pixel and neighbour by neighbour: the
/// reference the fast one is tested against.
pub fn build_graph_reference(config: &GraphConfig, fg: &Foreground, inv_f: f32, graph: &mut Graph) {
    let w = fg.width;
    let roi = graph.start(fg);
    if roi.is_empty() {
        return;
    }
    let mut edges = 0usize;
    let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
    for y in roi.y0..roi.y1 {
        for x in roi.x0..roi.x1 {
            let i = y * w + x;
            if !fg.is_fg(i) {
                continue;
            }
            let p = fg.point_at(x, y);
            let zi = fg.depth_m[i];
            let mut ws = [NO_EDGE; 8];
            for k in 0..8 {
                let j = (i as isize + graph.offsets[k]) as usize;
                let zj = fg.depth_m[j];
                if zj > 0.0 {
                    let d = dist3(p, fg.point(j));
                    if d < config.delta_at(zi, zj, inv_f) {
                        ws[k] = d;
                        edges += 1;
                        lo = lo.min(d);
                        hi = hi.max(d);
                    }
                }
            }
            graph.weights[i] = ws;
            graph.mask[i] = edge_mask(&ws);
        }
    }
    graph.edges = edges;
    graph.weight_range = (lo, hi);
}

/// A random depth frame (raw units about 1.9 m) whose rows hold their pixels
/// only between two random columns (`rows`: one row in that many, at random,
/// none; `None`: every row whole), as a body's rows do, with one pixel in about
/// `holes` a hole; for tests of what follows each row's run.
#[cfg(test)]
pub(crate) fn shaped_depth(
    w: usize,
    h: usize,
    mut rnd: impl FnMut() -> u64,
    holes: u64,
    rows: Option<u64>,
    spread: u16,
) -> Vec<u16> {
    let mut cut = (0usize, w);
    (0..w * h)
        .map(|i| {
            let s = rnd();
            if let (Some(k), 0) = (rows, i % w) {
                let (a, b) = ((s >> 20) as usize % w, (s >> 36) as usize % (w + 1));
                cut = if s % k == 0 {
                    (0, 0)
                } else {
                    (a.min(b), a.max(b))
                };
            }
            let x = i % w;
            if s % holes == 0 || x < cut.0 || x >= cut.1 {
                0
            } else {
                1900 + (s >> 40) as u16 % spread
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;
    use crate::preprocess::{Preprocess, PreprocessConfig};
    use proptest::prelude::*;

    proptest! {
        /// The fast build equals the plain one on frames wide enough for several
        /// blocks of eight pixels a row, two frames in a row into the same graph
        /// (the second must not see the first's weights).
        #[test]
        fn fast_build_matches_the_plain_one(seed in any::<u64>(), w in 4usize..120,
                                            h in 4usize..40, holes in 1u64..8,
                                            shaped in any::<bool>()) {
            let k = Intrinsics { width: w as u32, height: h as u32, fx: 60.0, fy: 60.0,
                cx: w as f64 / 2.0, cy: h as f64 / 2.0, depth_unit_m: 0.001, fps: 30.0 };
            let cfg = PreprocessConfig { median: crate::preprocess::MedianKernel::Off, ..Default::default() };
            let pre = Preprocess::new(cfg, w, h, 0.001, k.projection(), None);
            let mut fg = Foreground::new(w, h, k.projection());
            let (mut g, mut r) = (Graph::new(w, h), Graph::new(w, h));
            let cfg = GraphConfig::default();
            let mut s = seed | 1;
            for _ in 0..2 {
                // `shaped`: each row's foreground only between two random columns
                // (or none), as a body's rows are, so that runs differ from row to
                // row and what a row reads of the next changes with them.
                let rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
                let depth = shaped_depth(w, h, rnd, holes + 1, shaped.then_some(7), 120);
                pre.run(&depth, &mut fg);
                build_graph(&cfg, &fg, 1.0 / 60.0, &mut g);
                build_graph_reference(&cfg, &fg, 1.0 / 60.0, &mut r);
                prop_assert_eq!(r.edges, g.edges);
                prop_assert_eq!(r.weight_range, g.weight_range);
                for i in 0..w * h {
                    if fg.is_fg(i) {
                        let (a, b) = (r.weights[i].map(f32::to_bits), g.weights[i].map(f32::to_bits));
                        prop_assert_eq!(a, b, "pixel {}", i);
                        // The edge masks of both agree with the weights.
                        prop_assert_eq!(r.mask(i), edge_mask(&r.weights[i]), "pixel {}", i);
                        prop_assert_eq!(g.mask(i), edge_mask(&g.weights[i]), "pixel {}", i);
                    }
                }
            }
        }

        /// The eight-at-a-time span of a row's positive depths equals the plain
        /// one: rows of every length, positives (and NaNs) anywhere or nowhere.
        #[test]
        fn positive_span_fast_matches_plain(z in proptest::collection::vec(
            prop_oneof![4 => Just(0.0f32), 1 => Just(f32::NAN), 1 => 0.1f32..5.0], 0..70)) {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (just checked).
                let fast = unsafe { positive_span_avx2(&z) };
                prop_assert_eq!(fast, positive_span(&z));
            }
            let first = z.iter().position(|&v| v > 0.0);
            let last = z.iter().rposition(|&v| v > 0.0);
            prop_assert_eq!(positive_span(&z), first.zip(last).map(|(a, b)| (a, b + 1)));
        }

        /// The eight-at-a-time back-projection is the plain one and the
        /// foreground's own points, bit for bit, on every length and offset
        /// (the tail left to the caller).
        #[test]
        fn back_projection_matches_plain(zs in proptest::collection::vec(
            prop_oneof![Just(0.0f32), 0.3f32..9.0, any::<u32>().prop_map(f32::from_bits)], 0..40),
            x0 in 0usize..600, y in 0usize..480, f in 100.0f32..1200.0,
            cx in 0.0f32..640.0, cy in 0.0f32..480.0) {
            let proj = Projection::pinhole(f, cx, cy);
            let n = zs.len();
            let (mut xs, mut ys) = (vec![f32::NAN; n], vec![f32::NAN; n]);
            let mut from = 0;
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (just checked); columns < 640.
                from = unsafe { back_project_avx2(&proj, (x0, y), &zs, &mut xs, &mut ys) };
                prop_assert_eq!(from, n / 8 * 8);
            }
            back_project(&proj, (x0, y), &zs, &mut xs, &mut ys, from);
            let mut fg = Foreground::new(x0 + n.max(1), y + 1, proj);
            fg.depth_m[y * fg.width + x0..][..n].copy_from_slice(&zs);
            for j in 0..n {
                let p = fg.point_at(x0 + j, y);
                prop_assert_eq!(xs[j].to_bits(), p[0].to_bits(), "x of {}", j);
                prop_assert_eq!(ys[j].to_bits(), p[1].to_bits(), "y of {}", j);
            }
        }

        /// The graph equals a brute-force reading of Eq. 1 over all pixel pairs.
        #[test]
        fn graph_matches_brute_force_eq1(seed in any::<u64>(), w in 4usize..24, h in 4usize..20,
                                          delta in 0.005f32..0.2, delta_px in 0.0f32..10.0) {
            let k = Intrinsics { width: w as u32, height: h as u32, fx: 30.0, fy: 30.0,
                cx: w as f64 / 2.0, cy: h as f64 / 2.0, depth_unit_m: 0.001, fps: 30.0 };
            let mut s = seed | 1;
            let depth: Vec<u16> = (0..w * h).map(|_| {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                if s % 5 == 0 { 0 } else { 1900 + (s >> 40) as u16 % 200 }
            }).collect();
            let cfg = PreprocessConfig { median: crate::preprocess::MedianKernel::Off, ..Default::default() };
            let pre = Preprocess::new(cfg, w, h, 0.001, k.projection(), None);
            let mut fg = Foreground::new(w, h, k.projection());
            pre.run(&depth, &mut fg);
            let mut g = Graph::new(w, h);
            let cfg = GraphConfig { delta_m: delta, delta_px, ..Default::default() };
            let inv_f = 1.0 / 30.0;
            build_graph(&cfg, &fg, inv_f, &mut g);
            let mut count = 0;
            for a in 0..w * h {
                for b in 0..w * h {
                    let (ax, ay, bx, by) = (a % w, a / w, b % w, b / w);
                    let cheb = ax.abs_diff(bx).max(ay.abs_diff(by));
                    let expect = if a != b && cheb <= 1 && fg.is_fg(a) && fg.is_fg(b) {
                        let d = dist3(fg.point(a), fg.point(b));
                        (d < cfg.delta_at(fg.depth_m[a], fg.depth_m[b], inv_f)).then_some(d)
                    } else { None };
                    if cheb == 1 && fg.is_fg(a) {
                        let kk = NEIGHBOURS.iter().position(|&(dx, dy)|
                            bx as isize - ax as isize == dx && by as isize - ay as isize == dy).unwrap();
                        let got = g.weights[a][kk];
                        match expect {
                            Some(d) => { prop_assert_eq!(got, d); count += 1; }
                            None => prop_assert_eq!(got, NO_EDGE),
                        }
                    } else {
                        prop_assert!(expect.is_none());
                    }
                }
            }
            prop_assert_eq!(count, g.edges);
            let mut r = Graph::new(w, h);
            build_graph_reference(&cfg, &fg, inv_f, &mut r);
            prop_assert_eq!(r.edges, g.edges);
            prop_assert_eq!(r.weight_range, g.weight_range);
            for i in 0..w * h {
                if fg.is_fg(i) {
                    prop_assert_eq!(r.weights[i], g.weights[i]);
                }
            }
        }
    }
}
