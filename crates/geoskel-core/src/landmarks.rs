//! Anatomical landmarks (paper, Section 3.5): extremities as the farthest points of the
//! isolated regions beyond τ, their labels, and the secondary landmarks.

use crate::geodesic::GeodesicMap;
use crate::graph::Graph;
use crate::moments::Moments;
use crate::preprocess::{Foreground, Roi};

/// Most extremity candidates kept per frame (the largest ones win).
pub const MAX_EXTREMITIES: usize = 16;

/// The tip band is averaged within this distance of the farthest point, metres.
const TIP_RADIUS_M: f32 = 0.06;

/// Settings of landmark detection and labelling.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct LandmarkConfig {
    /// A region beyond τ counts as a limb when its surface area is at least this, m².
    /// Default 0.002 (4.5 cm × 4.5 cm).
    pub min_area_m2: f32,
    /// ... and when it reaches at least this far beyond τ, metres. Default 0.04.
    pub min_extent_m: f32,
    /// An extremity is the mean of its region's points within this geodesic distance
    /// of the farthest one, metres. Default 0.01.
    pub tip_band_m: f32,
    /// The tip is the farthest pixel with at least this many of its eight edges (a
    /// silhouette pixel has at most five), where the region has one. Default 5.
    pub tip_min_edges: usize,
    /// Largest distance from a label's predicted position still matched, metres,
    /// before speed and age are added. Default 0.15.
    pub gate_m: f32,
    /// Fastest extremity speed expected, m/s; grows the gate by `speed × dt × (1 +
    /// frames unseen)`. Default 4.
    pub gate_speed_m_per_s: f32,
    /// Cap of the gate, metres. Default 0.8.
    pub gate_max_m: f32,
    /// Cap of the head's gate (the head moves with the torso; a wide gate lets it
    /// take a hand passing the face), metres. Default 0.35.
    pub head_gate_max_m: f32,
    /// Cost added to a label whose limb attaches on the wrong side of the body or at
    /// the wrong end (arms above the centre, legs below), in units of the gate (a miss
    /// costs 1). Default 0.6.
    pub side_penalty_m: f32,
    /// How far past the body's midline an attachment may lie before the side penalty
    /// applies, metres. Default 0.04.
    pub side_margin_m: f32,
    /// The head's region joins the body within 1.5 × this of the midline, a hand's
    /// region beyond it (at a shoulder); a label attaching on the other side of
    /// that line pays the side penalty (a hand: is not matched at all), metres. 0
    /// turns the check off. Default 0.04 (measured: on the real recordings 0.07
    /// gives 152 mm joint error, 0.04 156 mm, off 162 mm; 0.07 loses the hand
    /// sweeping over the chest of the 1.50 m synthetic body, 84% vs 100%).
    pub neck_half_width_m: f32,
    /// A label's candidate must lie within its limb's reach of where the limb joined
    /// the body in the last fit, plus this for the body's motion since, metres. 0
    /// turns the check off. Default 0.15.
    pub reach_slack_m: f32,
    /// A hand candidate whose tip lies within this of the head's expected position
    /// is not matched: on real sensors at a few metres the head's cap beyond τ often
    /// comes in two pieces, and the second would otherwise be taken for a hand (a
    /// hand laid on the crown is missed instead), metres. 0 turns it off.
    pub head_exclusion_m: f32,
    /// A hand candidate closer than this to its own shoulder in the last fit is not
    /// matched: with the forearm joined to the chest (clapping, arms crossed) the
    /// shoulder's cap can end a region of its own, metres. 0 turns it off.
    pub hand_min_from_shoulder_m: f32,
    /// A hand candidate closer than `hand_min_from_shoulder_m` to the *other*
    /// shoulder in the last fit is not matched either, unless it lies at least this
    /// much nearer the camera than that shoulder's joint (a hand laid across the
    /// chest on the other shoulder stands out in front; a shoulder's cap does not),
    /// metres. Measured on the real recordings: of the hand labels within 0.2 m of
    /// the other shoulder and less than 0.1 m in front of it, 98% were more than
    /// 0.2 m from the true hand. 0 turns it off. Default 0.1.
    pub hand_front_of_other_shoulder_m: f32,
    /// A candidate both hands could take that lies within this of one hand's
    /// expected place, and at least `hand_lock_ratio` times as far from every other
    /// label's, is that hand's alone; and where it joins the body on the side the
    /// hand is expected on, it pays no side penalty (forearms crossed: a hand past
    /// the midline joins the body on that side, through the other forearm, and the
    /// penalty gave it to the other hand), metres. 0 turns it off. Default 0.15
    /// (session 19; 0 before); 0.1 in the time-of-flight settings
    /// (`TrackerConfig::for_sensor`). Measured on the synthetic occlusion sequences,
    /// both hands found in the occluded frames, ToF (10 fps) / Kinect-class (30
    /// fps): off 86.0 / 98.6%, 0.05 90.0 / 98.6%, 0.06 89.1 / 99.1%, 0.08–0.12 90.0
    /// / 99.1%; Kinect-class at 0.15 (with the pelvis depth): 99.1%, joint error
    /// 43.5 → 43.4 mm. Without the same-side condition a wrong label locked onto the
    /// other hand stayed there (ToF 1.75 m arms_cross 24% at 0.06). On the real
    /// Kinect recordings (30 fps, with the pelvis depth) 0 / 0.15 gave 111.4 /
    /// 109.2 mm (before the pelvis depth 0 / 0.06 / 0.1 / 0.15 / 0.2 / 0.25: 114.4
    /// / 114.7 / 114.3 / 112.6 / 113.3 / 114.1 mm): a hand swept across the body
    /// (a1 swipe left, a10 circles) keeps its label past the midline (a10 114.7 →
    /// 82.2 mm, a1 120.9 → 95.6), but single recordings move both ways (a6 arms
    /// crossed 132.4 → 143.1, a17 120.8 → 128.2 mm).
    pub hand_lock_m: f32,
    /// See `hand_lock_m`. Default 3 (2 and 4 measured the same at 0.08).
    pub hand_lock_ratio: f32,
    /// Half-width of the geodesic band whose points give a secondary landmark,
    /// metres. Default 0.015.
    pub section_band_m: f32,
    /// Radius around the path point within which that band is averaged (limbs),
    /// metres. Default 0.09.
    pub limb_section_radius_m: f32,
    /// The same for the chest. Default 0.15.
    pub torso_section_radius_m: f32,
    /// The chest landmark lies where the path from the head's tip to the centre
    /// first comes within the calibrated centre-to-chest distance of the centre
    /// point in a straight line, instead of at that geodesic distance from it. The
    /// path runs over the belly's and the chest's curve and around the
    /// foreground's holes, so the geodesic distance ran out below the chest: on
    /// the synthetic recordings the chest landmark lay 2–7 cm below the spine
    /// joint, on the real ones 3 cm below the SDK's. Default true.
    pub chest_straight: bool,
    /// Where fewer than five regions are found while tracking, a region may hold
    /// more than one limb (forearms crossed in front of the face make one region of
    /// both arms): every further peak of the geodesic distance inside a region that
    /// rises at least this far above the saddle joining it to a higher one counts
    /// as an extremity of its own (topological persistence), metres. 0 turns it
    /// off. Default 0 (measured on the synthetic occlusion sequences at 0.1 and
    /// 0.04: both hands found as often or less often than without, 77 vs 96% on
    /// the 1.95 m Kinect-class hand_front; hands crossed in front of the face touch
    /// at their tips, where the saddle between them is too shallow).
    pub split_prominence_m: f32,
}

impl Default for LandmarkConfig {
    fn default() -> Self {
        LandmarkConfig {
            min_area_m2: 0.002,
            min_extent_m: 0.04,
            tip_band_m: 0.01,
            tip_min_edges: 5,
            gate_m: 0.15,
            gate_speed_m_per_s: 4.0,
            gate_max_m: 0.8,
            head_gate_max_m: 0.35,
            side_penalty_m: 0.6,
            side_margin_m: 0.04,
            neck_half_width_m: 0.04,
            reach_slack_m: 0.15,
            head_exclusion_m: 0.15,
            hand_min_from_shoulder_m: 0.2,
            hand_front_of_other_shoulder_m: 0.1,
            hand_lock_m: 0.15,
            hand_lock_ratio: 3.0,
            section_band_m: 0.015,
            limb_section_radius_m: 0.09,
            torso_section_radius_m: 0.15,
            chest_straight: true,
            split_prominence_m: 0.0,
        }
    }
}

/// One isolated region beyond τ and its farthest point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Extremity {
    /// The farthest pixel.
    pub node: u32,
    /// Its geodesic distance from the centre, metres.
    pub dist: f32,
    /// The extremity point (mean of the tip band), camera frame.
    pub pos: [f32; 3],
    /// Where the region joins the body: the point at geodesic distance τ on the
    /// shortest path from the tip to the centre.
    pub attach: [f32; 3],
    /// Surface area of the region, m².
    pub area_m2: f32,
    /// The geodesic distance where the region begins: τ, or for a peak split off a
    /// region shared with another, the saddle between them, metres.
    pub base: f32,
    /// Where the region's pixels are kept (see [`ComponentScratch::region`]).
    pub region: RegionRef,
}

/// Where a region found by [`find_extremities`] keeps its pixels in the
/// [`ComponentScratch`]: valid while that call is its last and the graph and the
/// distances it ran on are unchanged.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RegionRef {
    /// The call (0: none kept).
    call: u32,
    graph: u64,
    map: u64,
    start: u32,
    len: u32,
}

/// The extremity candidates of one frame (fixed capacity).
#[derive(Debug, Clone, Copy, Default)]
pub struct Extremities {
    /// Candidates, `items[..len]`.
    pub items: [Extremity; MAX_EXTREMITIES],
    /// Number of candidates.
    pub len: usize,
    /// The τ they were found at, metres.
    pub tau: f32,
}

impl Extremities {
    /// The candidates.
    pub fn as_slice(&self) -> &[Extremity] {
        &self.items[..self.len]
    }
}

/// Scratch buffers of the region labelling.
#[derive(Debug, Clone)]
pub struct ComponentScratch {
    stamp: Vec<u32>,
    pass: u32,
    /// The flood's stack (each pixel pushed at most once a pass: `n` entries).
    stack: Vec<u32>,
    members: crate::buf::Buf<u32>,
    /// The pixels of the last call's regions, one after the other, and that call's
    /// number (never 0).
    regions: crate::buf::Buf<u32>,
    call: u32,
    /// Peak splitting: union-find parents, per-root peak and area, and a stamp of
    /// the pixels swept so far.
    uf: Vec<u32>,
    peak: Vec<u32>,
    carea: Vec<f32>,
    swept: Vec<u32>,
    sweep: u32,
    /// The floods one direction at a time (the reference), not eight at once.
    plain: bool,
}

impl ComponentScratch {
    /// Buffers for `n` pixels.
    pub fn new(n: usize) -> Self {
        ComponentScratch {
            stamp: vec![0; n],
            pass: 0,
            stack: vec![0; n],
            members: crate::buf::Buf::with_capacity(n),
            regions: crate::buf::Buf::with_capacity(n),
            call: 0,
            uf: vec![0; n],
            peak: vec![0; n],
            carea: vec![0.0; n],
            swept: vec![0; n],
            sweep: 0,
            plain: false,
        }
    }
    fn next_sweep(&mut self) -> u32 {
        next_stamp(&mut self.sweep, &mut self.swept)
    }
    fn next_pass(&mut self) -> u32 {
        next_stamp(&mut self.pass, &mut self.stamp)
    }

    /// The pixels of extremity `e`'s region (those joined to its tip in `graph`
    /// beyond the τ of the [`find_extremities`] call that found it), when that call
    /// was the last and `graph` and `map` are the ones it ran on, unchanged; `None`
    /// otherwise, and for peaks split off a shared region.
    pub fn region(&self, e: &Extremity, graph: &Graph, map: &GeodesicMap) -> Option<&[u32]> {
        let r = e.region;
        (r.call != 0 && r.call == self.call && r.graph == graph.version() && r.map == map.version())
            .then(|| &self.regions[r.start as usize..(r.start + r.len) as usize])
    }
}

/// The next value of a stamp counter whose `marks` say "seen in this pass"; on
/// wrap-around the marks are cleared so that no stale one matches.
fn next_stamp(counter: &mut u32, marks: &mut [u32]) -> u32 {
    *counter = counter.wrapping_add(1);
    if *counter == 0 {
        marks.fill(0);
        *counter = 1;
    }
    *counter
}

/// Pixel area in m² of a pixel at depth z: (z / fx)(z / fy).
#[inline]
pub fn pixel_area(z: f32, inv_fx: f32, inv_fy: f32) -> f32 {
    z * z * inv_fx * inv_fy
}

/// The point on the shortest path from `node` toward the source where the geodesic
/// distance first drops to `target` or below.
pub fn walk_to(map: &GeodesicMap, mut node: u32, target: f32) -> u32 {
    // Parent pointers strictly decrease the distance, so this ends at the source.
    while map.dist[node as usize] > target {
        let p = map.parent[node as usize];
        if p == node {
            break;
        }
        node = p;
    }
    node
}

/// Follows the shortest path from `node` back toward its source until the first
/// node within `radius` (straight-line, metres) of `centre`, the nodes' points
/// those of `fg`. Ends at the source if none is nearer.
pub fn walk_within(
    map: &GeodesicMap,
    fg: &Foreground,
    mut node: u32,
    centre: [f32; 3],
    radius: f32,
) -> u32 {
    let r2 = radius * radius;
    loop {
        let p = fg.point(node as usize);
        let d2 =
            (p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) + (p[2] - centre[2]).powi(2);
        let up = map.parent[node as usize];
        if d2 <= r2 || up == node {
            return node;
        }
        node = up;
    }
}

/// Finds the isolated regions of `{x : d(x) > τ}` and their farthest points.
pub fn find_extremities(
    config: &LandmarkConfig,
    fg: &Foreground,
    graph: &Graph,
    map: &GeodesicMap,
    tau: f32,
    inv_f: (f32, f32),
    split: bool,
    scratch: &mut ComponentScratch,
    out: &mut Extremities,
) {
    out.len = 0;
    out.tau = tau;
    let pass = scratch.next_pass();
    scratch.call = scratch.call.wrapping_add(1).max(1);
    scratch.regions.clear();
    for &seed in map.reached_beyond(tau) {
        let s = seed as usize;
        if map.dist[s] <= tau || scratch.stamp[s] == pass {
            continue;
        }
        scratch.members.clear();
        let f = flood_region(
            graph,
            &fg.depth_m,
            &map.dist,
            seed,
            pass,
            tau,
            inv_f,
            config.tip_min_edges,
            scratch,
        );
        let (area, mut far, mut far_d) = (f.area, f.far, f.far_d);
        let (ifar, ifar_d) = (f.ifar, f.ifar_d);
        if area < config.min_area_m2 || far_d - tau < config.min_extent_m {
            continue;
        }
        if ifar_d.is_finite() {
            far = ifar;
            far_d = ifar_d;
        }
        // Tip: mean of the points within the tip band of the farthest.
        // (Near the farthest point only: two limbs of one region can end equally far.)
        let pf = fg.point(far as usize);
        let mut sum = [0.0f64; 3];
        let mut n = 0usize;
        for &m in &scratch.members {
            let mi = m as usize;
            // The band first: most of the region lies below it, and its points
            // need not be read.
            let d = map.dist[mi];
            if !(d >= far_d - config.tip_band_m && d <= far_d) {
                continue;
            }
            let p = fg.point(mi);
            let near = (p[0] - pf[0]).powi(2) + (p[1] - pf[1]).powi(2) + (p[2] - pf[2]).powi(2)
                <= TIP_RADIUS_M * TIP_RADIUS_M;
            if near {
                sum[0] += p[0] as f64;
                sum[1] += p[1] as f64;
                sum[2] += p[2] as f64;
                n += 1;
            }
        }
        let pos = [
            (sum[0] / n as f64) as f32,
            (sum[1] / n as f64) as f32,
            (sum[2] / n as f64) as f32,
        ];
        let a = walk_to(map, far, tau);
        let start = scratch.regions.len();
        scratch.regions.extend_from_slice(&scratch.members);
        let region = RegionRef {
            call: scratch.call,
            graph: graph.version(),
            map: map.version(),
            start: start as u32,
            len: scratch.members.len() as u32,
        };
        push(
            out,
            Extremity {
                node: far,
                dist: far_d,
                pos,
                attach: fg.point(a as usize),
                area_m2: area,
                base: tau,
                region,
            },
        );
        if split && config.split_prominence_m > 0.0 {
            split_peaks(config, fg, graph, map, tau, inv_f, scratch, out);
        }
    }
}

/// What one region's flood found: its area, its farthest pixel and its farthest
/// interior pixel (at least `tip_min_edges` edges), each with its distance (−∞
/// where there is none), ties to the lower index.
struct Flood {
    area: f32,
    far: u32,
    far_d: f32,
    ifar: u32,
    ifar_d: f32,
}

/// The region beyond `tau` holding `seed`: the pixels joined to it by edges whose
/// distance is finite and beyond `tau`, flooded depth first (each pixel's
/// neighbours pushed in direction order) into `scratch.members`, stamped `pass`.
/// With AVX2 a pixel's eight neighbours are tested at once ([`open_beyond8`]) and
/// the flood reads its arrays unchecked; the plain loop (`scratch.plain`, without
/// AVX2, or on images under 3 pixels wide) is the reference.
#[allow(clippy::too_many_arguments)]
fn flood_region(
    graph: &Graph,
    depth: &[f32],
    dist: &[f32],
    seed: u32,
    pass: u32,
    tau: f32,
    inv_f: (f32, f32),
    tip_min_edges: usize,
    scratch: &mut ComponentScratch,
) -> Flood {
    #[cfg(target_arch = "x86_64")]
    if !scratch.plain && graph.width >= 3 && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected; the width is at least 3.
        return unsafe {
            flood_region_avx2(
                graph,
                depth,
                dist,
                seed,
                pass,
                tau,
                inv_f,
                tip_min_edges,
                scratch,
            )
        };
    }
    // SAFETY: CHECKED: every access is checked.
    unsafe {
        flood_with::<true>(
            graph,
            depth,
            dist,
            seed,
            pass,
            inv_f,
            tip_min_edges,
            scratch,
            |s, u, e| open_beyond_plain(graph, dist, s, u, e, pass, tau),
        )
    }
}

/// The edges of `edges` (pixel `ui`'s) to pixels not stamped `pass` whose
/// distance is finite and beyond `tau`, one direction at a time.
#[inline(always)]
fn open_beyond_plain(
    graph: &Graph,
    dist: &[f32],
    stamp: &[u32],
    ui: usize,
    edges: u8,
    pass: u32,
    tau: f32,
) -> u8 {
    let mut open = 0u8;
    // (The eight directions written out: constant bits and offsets.)
    crate::graph::each_direction(|k: usize| {
        if edges & (1 << k) == 0 {
            return;
        }
        let v = (ui as isize + graph.offsets[k]) as usize;
        if stamp[v] != pass && dist[v] > tau && dist[v].is_finite() {
            open |= 1 << k;
        }
    });
    open
}

/// [`flood_with`] unchecked, testing the neighbours eight at a time where all
/// nine pixels' rows lie inside the arrays (one direction at a time elsewhere).
///
/// # Safety
/// AVX2; `graph.width >= 3` (the eight neighbours are distinct pixels).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn flood_region_avx2(
    graph: &Graph,
    depth: &[f32],
    dist: &[f32],
    seed: u32,
    pass: u32,
    tau: f32,
    inv_f: (f32, f32),
    tip_min_edges: usize,
    scratch: &mut ComponentScratch,
) -> Flood {
    let w = graph.width;
    let n = dist.len().min(scratch.stamp.len());
    // u − w − 1 ≥ 0 and u + w + 2 < n: u − (w + 1) < n − 2w − 3.
    let span = n.saturating_sub(2 * w + 3);
    let open = |s: &[u32], u: usize, e: u8| {
        if e == 0 {
            0
        } else if u.wrapping_sub(w + 1) < span {
            // SAFETY: AVX2 (this function's); the rows u − w − 1 ..= u + w + 2 lie
            // inside both arrays, checked just above.
            unsafe { open_beyond8(s.as_ptr(), dist.as_ptr(), u - w - 1, w, pass, tau) & e }
        } else {
            open_beyond_plain(graph, dist, s, u, e, pass, tau)
        }
    };
    // SAFETY: `open` names only neighbours inside `stamp`, not stamped `pass`
    // (both tests read them there); the width (≥ 3) makes the eight distinct.
    unsafe {
        flood_with::<false>(
            graph,
            depth,
            dist,
            seed,
            pass,
            inv_f,
            tip_min_edges,
            scratch,
            open,
        )
    }
}

/// Where directions 0–2 and 5–7 are among the bits of `_mm256_movemask_ps` over
/// the rows above (bits 0–2) and below (bits 4–6): a byte of those directions.
const ROWS_02: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = ((i & 7) | ((i & 0x70) << 1)) as u8;
        i += 1;
    }
    t
};

/// Directions 3 and 4 from bits 0 and 2 of `_mm_movemask_ps` over the pixel's
/// row from the column left of it.
const ROW_1: [u8; 16] = {
    let mut t = [0u8; 16];
    let mut i = 0;
    while i < 16 {
        t[i] = (((i & 1) << 3) | ((i & 4) << 2)) as u8;
        i += 1;
    }
    t
};

/// [`open_beyond_plain`] for all eight neighbours at once (before the edges' mask):
/// the stamps and distances of the rows above and below in one register, the
/// pixel's row in another, four lanes each from the column left of it.
///
/// # Safety
/// AVX2; `stamp` and `dist` readable at `base ..= base + 2 w + 3`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn open_beyond8(
    stamp: *const u32,
    dist: *const f32,
    base: usize,
    w: usize,
    pass: u32,
    tau: f32,
) -> u8 {
    use std::arch::x86_64::*;
    // SAFETY: AVX2 and the four values at base, base + w and base + 2w readable
    // (the caller's contract); unaligned loads.
    unsafe {
        let p = _mm256_set1_epi32(pass as i32);
        let (t, inf) = (_mm256_set1_ps(tau), _mm256_set1_ps(f32::INFINITY));
        // tau < d < ∞ (ordered: false for NaN), as `d > tau && d.is_finite()`.
        let s02 = _mm256_loadu2_m128i(
            stamp.add(base + 2 * w) as *const __m128i,
            stamp.add(base) as *const __m128i,
        );
        let d02 = _mm256_loadu2_m128(dist.add(base + 2 * w), dist.add(base));
        let ok02 = _mm256_andnot_ps(
            _mm256_castsi256_ps(_mm256_cmpeq_epi32(s02, p)),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(d02, t),
                _mm256_cmp_ps::<_CMP_LT_OQ>(d02, inf),
            ),
        );
        let s1 = _mm_loadu_si128(stamp.add(base + w) as *const __m128i);
        let d1 = _mm_loadu_ps(dist.add(base + w));
        let ok1 = _mm_andnot_ps(
            _mm_castsi128_ps(_mm_cmpeq_epi32(s1, _mm256_castsi256_si128(p))),
            _mm_and_ps(
                _mm_cmp_ps::<_CMP_GT_OQ>(d1, _mm256_castps256_ps128(t)),
                _mm_cmp_ps::<_CMP_LT_OQ>(d1, _mm256_castps256_ps128(inf)),
            ),
        );
        let a = _mm256_movemask_ps(ok02) as usize;
        let b = _mm_movemask_ps(ok1) as usize;
        // (Both within the tables: 8 and 4 bits.)
        *ROWS_02.get_unchecked(a) | *ROW_1.get_unchecked(b)
    }
}

/// The flood of [`flood_region`], with `open(stamp, u, edges)` giving the edges
/// of pixel `u` to push. `CHECKED` false reads and writes the arrays unchecked.
///
/// # Safety
/// With `CHECKED` false: every direction `open` returns names a pixel inside
/// `stamp` not stamped `pass`, and the eight neighbours of a pixel are distinct.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn flood_with<const CHECKED: bool>(
    graph: &Graph,
    depth: &[f32],
    dist: &[f32],
    seed: u32,
    pass: u32,
    inv_f: (f32, f32),
    tip_min_edges: usize,
    scratch: &mut ComponentScratch,
    mut open: impl FnMut(&[u32], usize, u8) -> u8,
) -> Flood {
    // The flood over locals (the slices, the stack's top, the members' count):
    // nothing it stores can be taken for the lengths it reads.
    let (stamp, stack) = (&mut scratch.stamp[..], &mut scratch.stack[..]);
    let members = scratch.members.spare_capacity_mut();
    let (masks, offsets) = (graph.masks(), graph.offsets);
    let n = stamp.len();
    // Every array holds the `n` pixels (checked once: the accesses below are not,
    // without CHECKED).
    assert!(
        stack.len() >= n
            && members.len() >= n
            && depth.len() >= n
            && dist.len() >= n
            && masks.len() >= n
    );
    let s = seed as usize;
    stamp[s] = pass;
    stack[0] = seed;
    let (mut top, mut count) = (1usize, 0usize);
    let mut area = 0.0f32;
    // The farthest point overall, and the farthest interior one (all eight edges
    // present): silhouette pixels carry the most noise, so the tip is taken among
    // interior pixels where the region has any.
    let (mut far, mut far_d) = (seed, f32::NEG_INFINITY);
    let (mut ifar, mut ifar_d) = (seed, f32::NEG_INFINITY);
    // SAFETY (unchecked, without CHECKED): every pixel on the stack is the seed
    // (checked just above) or a neighbour `open` returned, inside `stamp` (n
    // pixels, as every array here); each is pushed once, stamped as it is (the
    // neighbours distinct and unstamped when returned), so `top` and `count`
    // stay within n.
    macro_rules! at {
        ($a:expr, $i:expr) => {
            if CHECKED {
                $a[$i]
            } else {
                *unsafe { $a.get_unchecked($i) }
            }
        };
    }
    while top > 0 {
        top -= 1;
        let u = at!(stack, top);
        let ui = u as usize;
        if CHECKED {
            members[count].write(u);
        } else {
            unsafe { members.get_unchecked_mut(count) }.write(u);
        }
        count += 1;
        area += pixel_area(at!(depth, ui), inv_f.0, inv_f.1);
        let du = at!(dist, ui);
        // (The edges' mask, not their weights: a byte a pixel.)
        let edges = at!(masks, ui);
        // (`>=` first: most pixels are not the farthest so far.)
        if du >= far_d && (du > far_d || u < far) {
            far_d = du;
            far = u;
        }
        if du >= ifar_d && (du > ifar_d || u < ifar) && edges.count_ones() as usize >= tip_min_edges
        {
            ifar_d = du;
            ifar = u;
        }
        // Pushed in direction order. (Each pixel is stamped once a pass: the stack
        // holds them all.)
        let mut m = open(stamp, ui, edges);
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            let v = (ui as isize + offsets[k]) as usize;
            if CHECKED {
                stamp[v] = pass;
                stack[top] = v as u32;
            } else {
                unsafe {
                    *stamp.get_unchecked_mut(v) = pass;
                    *stack.get_unchecked_mut(top) = v as u32;
                }
            }
            top += 1;
        }
    }
    // SAFETY: the flood wrote the first `count` members (every pixel popped),
    // within the capacity (each pixel at most once, `n` of them).
    unsafe { scratch.members.set_len(count) };
    Flood {
        area,
        far,
        far_d,
        ifar,
        ifar_d,
    }
}

/// [`find_extremities`] with `split` set, from the regions of the call that just
/// found `plain` (the same τ, without `split`) instead of flooding them again: the
/// same candidates in the same order, each region's further peaks split off its
/// pixels as kept by that call. Returns false, leaving `out` empty, where those
/// regions are not at hand (`plain` not from the last call on this graph and map,
/// or it overflowed [`MAX_EXTREMITIES`] and dropped a region): run the full pass.
#[allow(clippy::too_many_arguments)]
pub fn split_found(
    config: &LandmarkConfig,
    fg: &Foreground,
    graph: &Graph,
    map: &GeodesicMap,
    inv_f: (f32, f32),
    plain: &Extremities,
    scratch: &mut ComponentScratch,
    out: &mut Extremities,
) -> bool {
    out.len = 0;
    out.tau = plain.tau;
    if plain.len >= MAX_EXTREMITIES
        || plain.items[..plain.len]
            .iter()
            .any(|e| scratch.region(e, graph, map).is_none())
    {
        return false;
    }
    for e in &plain.items[..plain.len] {
        push(out, *e);
        if config.split_prominence_m > 0.0 {
            let r = e.region;
            let ComponentScratch {
                regions, members, ..
            } = &mut *scratch;
            members.clear();
            members.extend_from_slice(&regions[r.start as usize..(r.start + r.len) as usize]);
            split_peaks(config, fg, graph, map, plain.tau, inv_f, scratch, out);
        }
    }
    true
}

/// Adds `e`, or replaces the smallest candidate with it when full and `e` is larger.
fn push(out: &mut Extremities, e: Extremity) {
    if out.len < MAX_EXTREMITIES {
        out.items[out.len] = e;
        out.len += 1;
    } else {
        let (mi, m) = out
            .items
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.area_m2.total_cmp(&b.1.area_m2))
            .map(|(i, e)| (i, e.area_m2))
            .unwrap_or((0, 0.0));
        if e.area_m2 > m {
            out.items[mi] = e;
        }
    }
}

fn find_root(uf: &mut [u32], mut x: u32) -> u32 {
    while uf[x as usize] != x {
        let p = uf[x as usize];
        uf[x as usize] = uf[p as usize];
        x = p;
    }
    x
}

/// The further peaks of the region in `scratch.members` (its farthest point is
/// already an extremity): the pixels are swept from the farthest down, joined into
/// components as they meet (union-find); when two components meet, the one with
/// the lower peak ends there, and becomes an extremity of its own when its peak
/// rises at least `split_prominence_m` above the meeting level (the saddle) and its
/// area reaches `min_area_m2`.
#[allow(clippy::too_many_arguments)]
fn split_peaks(
    config: &LandmarkConfig,
    fg: &Foreground,
    graph: &Graph,
    map: &GeodesicMap,
    tau: f32,
    inv_f: (f32, f32),
    scratch: &mut ComponentScratch,
    out: &mut Extremities,
) {
    let prominence = config.split_prominence_m;
    // The region must reach far enough beyond τ to hold two limbs.
    scratch.members.sort_unstable_by(|&a, &b| {
        map.dist[b as usize]
            .total_cmp(&map.dist[a as usize])
            .then(a.cmp(&b))
    });
    let sweep = scratch.next_sweep();
    let n = scratch.members.len();
    for idx in 0..n {
        let u = scratch.members[idx];
        let ui = u as usize;
        let du = map.dist[ui];
        scratch.swept[ui] = sweep;
        scratch.uf[ui] = u;
        scratch.peak[ui] = u;
        scratch.carea[ui] = pixel_area(fg.depth_m[ui], inv_f.0, inv_f.1);
        let bits = graph.mask(ui);
        for k in 0..8 {
            if bits & (1 << k) == 0 {
                continue;
            }
            let v = graph.neighbour(ui, k) as u32;
            if scratch.swept[v as usize] != sweep {
                continue;
            }
            let ru = find_root(&mut scratch.uf, u);
            let rv = find_root(&mut scratch.uf, v);
            if ru == rv {
                continue;
            }
            let (pu, pv) = (scratch.peak[ru as usize], scratch.peak[rv as usize]);
            let (du_p, dv_p) = (map.dist[pu as usize], map.dist[pv as usize]);
            // The older component (higher peak; ties: lower index) survives.
            let u_older = du_p > dv_p || (du_p == dv_p && pu < pv);
            let (old, young) = if u_older { (ru, rv) } else { (rv, ru) };
            let yp = scratch.peak[young as usize];
            let yd = map.dist[yp as usize];
            if yd - du >= prominence && scratch.carea[young as usize] >= config.min_area_m2 {
                // Tip: mean of the young component's points in the tip band.
                let mut sum = [0.0f64; 3];
                let mut cnt = 0usize;
                for j in 0..idx {
                    let m = scratch.members[j];
                    if map.dist[m as usize] < yd - config.tip_band_m {
                        break;
                    }
                    if find_root(&mut scratch.uf, m) == young {
                        let p = fg.point(m as usize);
                        sum[0] += p[0] as f64;
                        sum[1] += p[1] as f64;
                        sum[2] += p[2] as f64;
                        cnt += 1;
                    }
                }
                let c = cnt.max(1) as f64;
                let a = walk_to(map, yp, tau);
                push(
                    out,
                    Extremity {
                        node: yp,
                        dist: yd,
                        pos: [
                            (sum[0] / c) as f32,
                            (sum[1] / c) as f32,
                            (sum[2] / c) as f32,
                        ],
                        attach: fg.point(a as usize),
                        area_m2: scratch.carea[young as usize],
                        base: du,
                        region: RegionRef::default(),
                    },
                );
            }
            scratch.uf[young as usize] = old;
            scratch.carea[old as usize] += scratch.carea[young as usize];
        }
    }
}

/// The torso's surface normals (towards the camera), above and below the centre's
/// height: the direction of least spread of the foreground points whose geodesic
/// distance from the centre is under `max_dist_m` (the torso; limbs in front of it are
/// geodesically far). `None` for a half with fewer than `min_points`.
pub fn torso_normals(
    fg: &Foreground,
    map: &GeodesicMap,
    center: [f32; 3],
    max_dist_m: f32,
    min_points: usize,
) -> [Option<[f32; 3]>; 2] {
    let w = fg.width;
    // Only the rows holding pixels within the distance: those of the settling
    // order's head that holds them all (two divisions, not one per pixel).
    let head = map.reached_within(max_dist_m);
    let (lo, hi) = head
        .iter()
        .fold((u32::MAX, 0u32), |(a, b), &u| (a.min(u), b.max(u)));
    let roi = if head.is_empty() {
        Roi::default()
    } else {
        Roi {
            y0: fg.roi.y0.max(lo as usize / w),
            y1: fg.roi.y1.min(hi as usize / w + 1),
            ..fg.roi
        }
    };
    // Per half: count, sums and sums of products, relative to the centre.
    #[cfg(target_arch = "x86_64")]
    let acc = if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { torso_sums_avx2(fg, map, center, max_dist_m, roi) }
    } else {
        torso_sums(fg, map, center, max_dist_m, roi)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let acc = torso_sums(fg, map, center, max_dist_m, roi);
    acc.map(|a| {
        if a.n < min_points.max(3) as f64 {
            return None;
        }
        let c = a.covariance();
        let cov = nalgebra::Matrix3::from_fn(|r, k| c[r][k]);
        let e = nalgebra::SymmetricEigen::new(cov);
        let (mut k, mut best) = (0, f64::INFINITY);
        for i in 0..3 {
            if e.eigenvalues[i] < best {
                best = e.eigenvalues[i];
                k = i;
            }
        }
        let v = e.eigenvectors.column(k);
        // Towards the camera (the centre's viewing ray reversed).
        let s = if v[0] * center[0] as f64 + v[1] * center[1] as f64 + v[2] * center[2] as f64 > 0.0
        {
            -1.0
        } else {
            1.0
        };
        let out = [(s * v[0]) as f32, (s * v[1]) as f32, (s * v[2]) as f32];
        out.iter().all(|x| x.is_finite()).then_some(out)
    })
}

/// [`torso_normals`]' moments: of the foreground points of `roi` within
/// `max_dist_m` of the centre (geodesically), relative to `center`, per half (below
/// and above it), in raster order. The reference for [`torso_sums_avx2`].
fn torso_sums(
    fg: &Foreground,
    map: &GeodesicMap,
    center: [f32; 3],
    max_dist_m: f32,
    roi: Roi,
) -> [Moments; 2] {
    let w = fg.width;
    let mut acc = [Moments::default(); 2];
    for y in roi.y0..roi.y1 {
        let row = y * w;
        for x in roi.x0..roi.x1 {
            let j = row + x;
            let d = map.dist[j];
            if !(d < max_dist_m) || !fg.is_fg(j) {
                continue;
            }
            let p = fg.point_at(x, y);
            let v = [
                (p[0] - center[0]) as f64,
                (p[1] - center[1]) as f64,
                (p[2] - center[2]) as f64,
            ];
            acc[usize::from(v[1] > 0.0)].add(v);
        }
    }
    acc
}

/// [`torso_sums`] with the pixels tested eight at a time and each half's ten
/// moments in the lanes of three registers: every lane adds the same products in
/// the same order as the scalar sums, so the bits are the same.
///
/// # Safety
/// AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn torso_sums_avx2(
    fg: &Foreground,
    map: &GeodesicMap,
    center: [f32; 3],
    max_dist_m: f32,
    roi: Roi,
) -> [Moments; 2] {
    use std::arch::x86_64::*;
    let w = fg.width;
    // Lanes: a = [n, Σx, Σy, Σz], b = [Σxx, Σxy, Σxz, Σyy], c = [Σyz, Σzz].
    let mut a = [_mm256_setzero_pd(); 2];
    let mut b = [_mm256_setzero_pd(); 2];
    let mut c = [_mm_setzero_pd(); 2];
    // The point's offset from the centre (f32, as the scalar sums have it).
    let mut add = |e: [f32; 3]| {
        let v = [e[0] as f64, e[1] as f64, e[2] as f64];
        let h = usize::from(v[1] > 0.0);
        a[h] = _mm256_add_pd(a[h], _mm256_setr_pd(1.0, v[0], v[1], v[2]));
        b[h] = _mm256_add_pd(
            b[h],
            _mm256_mul_pd(
                _mm256_setr_pd(v[0], v[0], v[0], v[1]),
                _mm256_setr_pd(v[0], v[1], v[2], v[1]),
            ),
        );
        c[h] = _mm_add_pd(
            c[h],
            _mm_mul_pd(_mm_setr_pd(v[1], v[2]), _mm_setr_pd(v[2], v[2])),
        );
    };
    let offset = |x: usize, y: usize| {
        let p = fg.point_at(x, y);
        [p[0] - center[0], p[1] - center[1], p[2] - center[2]]
    };
    let (lim, zero) = (_mm256_set1_ps(max_dist_m), _mm256_setzero_ps());
    let pr = &fg.proj;
    let (cx, ifx, ify) = (
        _mm256_set1_ps(pr.cx),
        _mm256_set1_ps(pr.inv_fx),
        _mm256_set1_ps(pr.inv_fy),
    );
    let (c0, c1, c2) = (
        _mm256_set1_ps(center[0]),
        _mm256_set1_ps(center[1]),
        _mm256_set1_ps(center[2]),
    );
    let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    for y in roi.y0..roi.y1 {
        let row = y * w;
        let vy = _mm256_set1_ps(y as f32 - pr.cy);
        // The row's span of depth only: no foreground outside it (the same
        // pixels, in the same order).
        let (sa, sb) = fg.row_span(y);
        let (xa, xb) = (roi.x0.max(sa), roi.x1.min(sb));
        let mut x = xa;
        while x + 8 <= xb {
            let j = row + x;
            let (d, z) = (&map.dist[j..j + 8], &fg.depth_m[j..j + 8]);
            // SAFETY: eight values each (the slices just taken), unaligned loads.
            let (d, z) = unsafe { (_mm256_loadu_ps(d.as_ptr()), _mm256_loadu_ps(z.as_ptr())) };
            // d < max (false for NaN) and z > 0, as the scalar test has them.
            let ok = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LT_OQ>(d, lim),
                _mm256_cmp_ps::<_CMP_GT_OQ>(z, zero),
            );
            let mut m = _mm256_movemask_ps(ok) as u32;
            if m != 0 {
                // The points' offsets, eight at a time: `point_at`'s operations
                // and then the centre's subtraction, lane by lane.
                let col = _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(x as i32), lanes));
                let px = _mm256_mul_ps(_mm256_mul_ps(_mm256_sub_ps(col, cx), z), ifx);
                let py = _mm256_mul_ps(_mm256_mul_ps(vy, z), ify);
                let mut e = [[0.0f32; 8]; 3];
                // SAFETY: eight f32 each, unaligned stores.
                unsafe {
                    _mm256_storeu_ps(e[0].as_mut_ptr(), _mm256_sub_ps(px, c0));
                    _mm256_storeu_ps(e[1].as_mut_ptr(), _mm256_sub_ps(py, c1));
                    _mm256_storeu_ps(e[2].as_mut_ptr(), _mm256_sub_ps(z, c2));
                }
                while m != 0 {
                    let l = m.trailing_zeros() as usize;
                    m &= m - 1;
                    add([e[0][l], e[1][l], e[2][l]]);
                }
            }
            x += 8;
        }
        for x in x..xb {
            let j = row + x;
            if map.dist[j] < max_dist_m && fg.is_fg(j) {
                add(offset(x, y));
            }
        }
    }
    std::array::from_fn(|h| {
        let (mut av, mut bv, mut cv) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 2]);
        // SAFETY: four, four and two f64, unaligned stores.
        unsafe {
            _mm256_storeu_pd(av.as_mut_ptr(), a[h]);
            _mm256_storeu_pd(bv.as_mut_ptr(), b[h]);
            _mm_storeu_pd(cv.as_mut_ptr(), c[h]);
        }
        Moments {
            n: av[0],
            sum: [av[1], av[2], av[3]],
            prod: [bv[0], bv[1], bv[2], bv[3], cv[0], cv[1]],
        }
    })
}

/// Mean of the foreground points near pixel `node` (within `radius_m` in 3D) whose
/// geodesic distance lies within `band_m` of the node's: a cross-section of the limb.
pub fn section_centroid(
    fg: &Foreground,
    map: &GeodesicMap,
    node: u32,
    band_m: f32,
    radius_m: f32,
    f: (f32, f32),
) -> [f32; 3] {
    let w = fg.width;
    let i = node as usize;
    let p0 = fg.point(i);
    let d0 = map.dist[i];
    let (x0, y0) = (i % w, i / w);
    let z = fg.depth_m[i].max(0.1);
    let rx = ((radius_m * f.0 / z).ceil() as usize).max(1);
    let ry = ((radius_m * f.1 / z).ceil() as usize).max(1);
    let roi = fg.roi;
    let (xa, xb) = (x0.saturating_sub(rx).max(roi.x0), (x0 + rx + 1).min(roi.x1));
    let (ya, yb) = (y0.saturating_sub(ry).max(roi.y0), (y0 + ry + 1).min(roi.y1));
    let r2 = radius_m * radius_m;
    let mut sum = [0.0f64; 3];
    let mut n = 0usize;
    for y in ya..yb {
        for x in xa..xb {
            let j = y * w + x;
            if !fg.is_fg(j) {
                continue;
            }
            let dj = map.dist[j];
            if !(dj >= d0 - band_m && dj <= d0 + band_m) {
                continue;
            }
            let p = fg.point_at(x, y);
            let d = [p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]];
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= r2 {
                sum[0] += p[0] as f64;
                sum[1] += p[1] as f64;
                sum[2] += p[2] as f64;
                n += 1;
            }
        }
    }
    if n == 0 {
        return p0;
    }
    let n = n as f64;
    [
        (sum[0] / n) as f32,
        (sum[1] / n) as f32,
        (sum[2] / n) as f32,
    ]
}

/// What the labeller remembers of each primary landmark (head, left hand, right hand,
/// left foot, right foot).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LabelTracks {
    /// Last position relative to the body centre.
    pub offset: [[f32; 3]; 5],
    /// Frames since last seen (0 = seen in the last frame).
    pub age: [u32; 5],
    /// Motion of the offset per frame, smoothed over the frames it was seen in a
    /// row (zero after a gap).
    pub vel: [[f32; 3]; 5],
    /// The head's tip must lie at least this far above the centre (camera −y),
    /// metres; 0 = no check. The tracker sets it from the person's height.
    pub head_min_rise_m: f32,
    /// Per label, where its limb joins the body in the last fit (neck, shoulders,
    /// hips) and how far its tip can reach from there, metres: a candidate beyond
    /// is not that label's. `None` = no check.
    pub reach: [Option<([f32; 3], f32)>; 5],
}

impl LabelTracks {
    /// Label `l` seen at `offset` from the centre (`fresh`: by detection, else
    /// carried by the flow).
    pub fn update(&mut self, l: usize, offset: [f32; 3], fresh: bool) {
        let consecutive = self.age[l] == 0 || !fresh;
        let d = sub(offset, self.offset[l]);
        self.vel[l] = if consecutive {
            std::array::from_fn(|i| 0.5 * self.vel[l][i] + 0.5 * d[i])
        } else {
            [0.0; 3]
        };
        self.offset[l] = offset;
        self.age[l] = if fresh {
            0
        } else {
            self.age[l].saturating_add(1)
        };
    }

    /// Label `l` not seen this frame.
    pub fn miss(&mut self, l: usize) {
        self.age[l] = self.age[l].saturating_add(1);
        self.vel[l] = [0.0; 3];
    }

    /// Where label `l` is expected, relative to the centre: its last offset moved
    /// on by its motion.
    pub fn predicted(&self, l: usize) -> [f32; 3] {
        let v = self.vel[l];
        std::array::from_fn(|i| self.offset[l][i] + v[i])
    }
}

impl LabelTracks {
    /// Starts from labelled positions.
    pub fn start(center: [f32; 3], pos: [[f32; 3]; 5]) -> Self {
        let mut t = LabelTracks::default();
        for l in 0..5 {
            t.offset[l] = sub(pos[l], center);
        }
        t
    }
}

#[inline]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn norm(a: [f32; 3]) -> f32 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Whether the limb of label `l` attaches where that limb should: the head and arms
/// above the centre, the legs below; left limbs on the person's left (+x for a person
/// facing the camera). Returns a penalty, 0 when plausible.
fn side_penalty(config: &LandmarkConfig, l: usize, e: &Extremity, center: [f32; 3]) -> f32 {
    let a = sub(e.attach, center);
    let m = config.side_margin_m;
    let mut pen = 0.0;
    let upper = l <= 2;
    // y grows downwards.
    if upper && a[1] > m || !upper && a[1] < -m {
        pen += config.side_penalty_m;
    }
    match l {
        1 | 3 if a[0] < -m => pen += config.side_penalty_m,
        2 | 4 if a[0] > m => pen += config.side_penalty_m,
        _ => {}
    }
    // The head joins the body at the neck, on the midline; an arm at a shoulder,
    // off it (a hand over the face or the crown is no head, the head no hand).
    let w = config.neck_half_width_m;
    if w > 0.0 {
        match l {
            0 if a[0].abs() > 1.5 * w => pen += config.side_penalty_m,
            // A hand's region never joins the body at the neck.
            1 | 2 if a[0].abs() < w => pen = f32::INFINITY,
            _ => {}
        }
    }
    pen
}

/// Whether `pos` can be label `l`'s tip: within its limb's reach of where the limb
/// joined the body in the last fit; for a hand, not at its own shoulder, not at the
/// other shoulder unless well in front of it, and, given the head's expected
/// position `head`, not at the head (the checks of `reach_slack_m`,
/// `hand_min_from_shoulder_m`, `hand_front_of_other_shoulder_m` and
/// `head_exclusion_m`).
pub fn within_reach(
    config: &LandmarkConfig,
    tracks: &LabelTracks,
    l: usize,
    pos: [f32; 3],
    head: Option<[f32; 3]>,
) -> bool {
    let hand = l == 1 || l == 2;
    if let Some((a, r)) = tracks.reach[l] {
        let d = norm(sub(pos, a));
        if d > r || hand && d < config.hand_min_from_shoulder_m {
            return false;
        }
    }
    if !hand {
        return true;
    }
    if let Some((a, _)) = tracks.reach[3 - l] {
        if config.hand_front_of_other_shoulder_m > 0.0
            && norm(sub(pos, a)) < config.hand_min_from_shoulder_m
            && a[2] - pos[2] < config.hand_front_of_other_shoulder_m
        {
            return false;
        }
    }
    head.is_none_or(|h| norm(sub(pos, h)) >= config.head_exclusion_m)
}

/// Labels the candidates by matching them to the previous positions (Eq. 4), as a
/// minimum-cost assignment with gates and anatomical side checks, so that a label
/// that vanished for a while is picked up again by the region that appears near it.
/// Returns, per label, the index of its candidate.
pub fn assign_labels(
    config: &LandmarkConfig,
    ext: &Extremities,
    center: [f32; 3],
    tracks: &LabelTracks,
    dt_s: f32,
) -> [Option<usize>; 5] {
    let n = ext.len.min(10);
    let mut cost = [[f32::INFINITY; 10]; 5];
    // Distance of each candidate from each label's expected place.
    let mut dist = [[0.0f32; 10]; 5];
    let preds: [[f32; 3]; 5] = std::array::from_fn(|l| {
        let o = tracks.predicted(l);
        [center[0] + o[0], center[1] + o[1], center[2] + o[2]]
    });
    let head = preds[0];
    let mut gates = [0.0f32; 5];
    for l in 0..5 {
        let pred = preds[l];
        // The head moves with the torso: its gate stays narrower.
        let cap = if l == 0 {
            config.head_gate_max_m.min(config.gate_max_m)
        } else {
            config.gate_max_m
        };
        let g = (config.gate_m + config.gate_speed_m_per_s * dt_s * (1.0 + tracks.age[l] as f32))
            .min(cap);
        gates[l] = g;
        for d in 0..n {
            let e = &ext.items[d];
            let c = norm(sub(e.pos, pred));
            dist[l][d] = c;
            if l == 0 && center[1] - e.pos[1] < tracks.head_min_rise_m {
                continue;
            }
            if !within_reach(config, tracks, l, e.pos, Some(head)) {
                continue;
            }
            if c <= g {
                // Normalised by the gate, so that a label long unseen (wide gate) does
                // not take a region another label holds close by.
                let pen = side_penalty(config, l, e, center);
                if pen.is_finite() {
                    cost[l][d] = c / g + pen;
                }
            }
        }
    }
    // A candidate both hands could take, close to one hand's expected place and
    // far from every other label's, is that hand's.
    if config.hand_lock_m > 0.0 {
        for d in 0..n {
            let e = &ext.items[d];
            let dist: [f32; 5] = std::array::from_fn(|l| dist[l][d]);
            let mut near = None;
            for l in 0..5 {
                if cost[l][d].is_finite() && near.is_none_or(|k: usize| dist[l] < dist[k]) {
                    near = Some(l);
                }
            }
            let Some(l) = near else { continue };
            if !(l == 1 || l == 2) || !cost[3 - l][d].is_finite() || dist[l] > config.hand_lock_m {
                continue;
            }
            if (0..5).all(|k| {
                k == l || !cost[k][d].is_finite() || dist[k] >= config.hand_lock_ratio * dist[l]
            }) {
                for k in 0..5 {
                    if k != l {
                        cost[k][d] = f32::INFINITY;
                    }
                }
                if (e.attach[0] - center[0]) * (preds[l][0] - center[0]) > 0.0 {
                    cost[l][d] = dist[l] / gates[l];
                }
            }
        }
    }
    // Depth-first search over assignments; leaving a label unassigned costs 1 (a
    // match at the edge of its gate).
    let mut best = [None; 5];
    let mut best_cost = f32::INFINITY;
    let mut cur = [None; 5];
    fn dfs(
        l: usize,
        used: u16,
        acc: f32,
        n: usize,
        cost: &[[f32; 10]; 5],
        cur: &mut [Option<usize>; 5],
        best: &mut [Option<usize>; 5],
        best_cost: &mut f32,
    ) {
        if acc >= *best_cost {
            return;
        }
        if l == 5 {
            *best_cost = acc;
            *best = *cur;
            return;
        }
        for d in 0..n {
            if used & (1 << d) == 0 && cost[l][d].is_finite() {
                cur[l] = Some(d);
                dfs(
                    l + 1,
                    used | (1 << d),
                    acc + cost[l][d],
                    n,
                    cost,
                    cur,
                    best,
                    best_cost,
                );
            }
        }
        cur[l] = None;
        dfs(l + 1, used, acc + 1.0, n, cost, cur, best, best_cost);
    }
    dfs(0, 0, 0.0, n, &cost, &mut cur, &mut best, &mut best_cost);
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Projection;
    use crate::geodesic::{geodesic_grid, RadixHeap};
    use crate::graph::{build_graph, GraphConfig};
    use crate::preprocess::Roi;

    /// A flat "Y" at 2 m: a stem (columns 18..24, rows 20..40) under a bar (rows
    /// 16..20, columns 4..38) with a prong up from each end (columns 4..10 and
    /// 32..38, rows 2..16); geodesic distances from the stem's foot.
    fn fork() -> (Foreground, Graph, GeodesicMap) {
        let (w, h) = (42usize, 42usize);
        let f = 300.0f32;
        let mut fg = Foreground::new(w, h, Projection::pinhole(f, 20.5, 20.5));
        for y in 0..h {
            for x in 0..w {
                let stem = (18..24).contains(&x) && (20..40).contains(&y);
                let bar = (4..38).contains(&x) && (16..20).contains(&y);
                let prong = ((4..10).contains(&x) || (32..38).contains(&x)) && (2..16).contains(&y);
                if stem || bar || prong {
                    let i = y * w + x;
                    let z = 2.0;
                    fg.depth_m[i] = z;
                    fg.count += 1;
                }
            }
        }
        fg.roi = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let mut g = Graph::new(w, h);
        build_graph(&GraphConfig::default(), &fg, 1.0 / f, &mut g);
        let mut heap = RadixHeap::new(w * h);
        let mut map = GeodesicMap::new(w * h);
        geodesic_grid(&g, 38 * w + 20, &mut heap, &mut map);
        (fg, g, map)
    }

    fn extremities(split: bool, prominence: f32) -> (Extremities, f32, f32) {
        let (fg, g, map) = fork();
        let w = fg.width;
        let tau = map.dist[24 * w + 20];
        let saddle = map.dist[17 * w + 20];
        let config = LandmarkConfig {
            split_prominence_m: prominence,
            min_area_m2: 0.0005,
            ..LandmarkConfig::default()
        };
        let mut scratch = ComponentScratch::new(w * fg.height);
        let mut out = Extremities::default();
        let inv = 1.0 / 300.0;
        find_extremities(
            &config,
            &fg,
            &g,
            &map,
            tau,
            (inv, inv),
            split,
            &mut scratch,
            &mut out,
        );
        (out, tau, saddle)
    }

    proptest::proptest! {
        /// The regions beyond τ flooded eight neighbours at a time, unchecked, are
        /// the plain flood's bit for bit: the same candidates (tips, areas, bases,
        /// split peaks) and the same pixels in the same order, on blobs up to the
        /// image's border (its outer ring is never foreground), with distances
        /// unreached, NaN or exactly τ.
        #[test]
        fn fast_flood_matches_the_plain_one(w in 3usize..60, h in 3usize..40,
                                            seed in proptest::prelude::any::<u64>(),
                                            frac in 0.0f32..1.0,
                                            split in proptest::prelude::any::<bool>()) {
            let mut s = seed | 1;
            let mut rnd = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let f = 300.0f32;
            let mut fg = Foreground::new(w, h, Projection::pinhole(f, 20.5, 20.5));
            let dense = 2 + rnd() % 8;
            for i in 0..w * h {
                let (x, y) = (i % w, i / w);
                if x > 0 && y > 0 && x + 1 < w && y + 1 < h && rnd() % 10 < dense {
                    let z = 2.0 + (rnd() % 64) as f32 * 0.002;
                    fg.depth_m[i] = z;
                    fg.count += 1;
                }
            }
            fg.roi = Roi { x0: 0, y0: 0, x1: w, y1: h };
            let mut g = Graph::new(w, h);
            build_graph(&GraphConfig::default(), &fg, 1.0 / f, &mut g);
            let src = (0..w * h).find(|&i| fg.depth_m[i] > 0.0).unwrap_or(0);
            let mut heap = RadixHeap::new(w * h);
            let mut map = GeodesicMap::new(w * h);
            geodesic_grid(&g, src, &mut heap, &mut map);
            let top = map.reached().iter().map(|&i| map.dist[i as usize])
                .fold(0.0f32, f32::max);
            let tau = frac * top;
            for i in 0..w * h {
                match rnd() % 17 {
                    0 => map.dist[i] = f32::NAN,
                    1 => map.dist[i] = f32::INFINITY,
                    2 => map.dist[i] = tau,
                    _ => {}
                }
            }
            let config = LandmarkConfig {
                min_area_m2: 1e-6,
                min_extent_m: 0.0,
                split_prominence_m: 0.01,
                ..LandmarkConfig::default()
            };
            let run = |plain: bool| {
                let mut scratch = ComponentScratch::new(w * h);
                scratch.plain = plain;
                let mut out = Extremities::default();
                // Twice: the second call's passes start from the first's stamps.
                for _ in 0..2 {
                    find_extremities(&config, &fg, &g, &map, tau, (1.0 / f, 1.0 / f), split,
                                     &mut scratch, &mut out);
                }
                let regions: Vec<Vec<u32>> = out.as_slice().iter()
                    .map(|e| scratch.region(e, &g, &map).map(<[u32]>::to_vec).unwrap_or_default())
                    .collect();
                (format!("{:?}", out.as_slice()), regions, scratch.members.to_vec())
            };
            let fast = run(false);
            let plain = run(true);
            proptest::prop_assert_eq!(fast, plain);
        }

        /// The torso's moments summed with eight-pixel tests and lane-wise sums
        /// equal the scalar sums bit for bit (regions of any width, distances
        /// beyond the limit, unreached or NaN, pixels off the foreground).
        #[test]
        fn fast_torso_sums_match_the_plain_ones(w in 3usize..70, h in 2usize..30,
                                                seed in proptest::prelude::any::<u64>(),
                                                lim in 0.0f32..1.2) {
            if !std::arch::is_x86_feature_detected!("avx2") {
                return Ok(());
            }
            let mut s = seed | 1;
            let mut rnd = move || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let mut fg = Foreground::new(w, h, Projection::pinhole(300.0, 20.0, 9.0));
            let mut map = GeodesicMap::new(w * h);
            // Rows with foreground only between two random columns (or none), as
            // a body's rows are; their spans made tight (the fast sums read only
            // those) or left whole.
            let mut cut = (0usize, w);
            for i in 0..w * h {
                if i % w == 0 && seed % 2 == 0 {
                    let (a, b) = ((rnd() % w as u64) as usize, (rnd() % (w as u64 + 1)) as usize);
                    cut = if rnd() % 7 == 0 { (0, 0) } else { (a.min(b), a.max(b)) };
                }
                let r = rnd();
                if r % 5 != 0 && (cut.0..cut.1).contains(&(i % w)) {
                    let z = 1.5 + (r >> 40) as f32 / (1u64 << 24) as f32;
                    fg.depth_m[i] = z;
                }
                map.dist[i] = match rnd() % 11 {
                    0 => f32::INFINITY,
                    1 => f32::NAN,
                    2 => lim,
                    _ => (rnd() >> 40) as f32 / (1u64 << 24) as f32,
                };
            }
            if seed % 3 != 0 {
                fg.refresh_spans();
            }
            let x0 = (rnd() % w as u64) as usize;
            let x1 = x0 + 1 + (rnd() % (w - x0) as u64) as usize;
            let roi = Roi { x0, y0: 0, x1, y1: h };
            let center = [0.01, -0.02, 1.9];
            let plain = torso_sums(&fg, &map, center, lim, roi);
            // SAFETY: AVX2 checked above.
            let fast = unsafe { torso_sums_avx2(&fg, &map, center, lim, roi) };
            let bits = |m: &[Moments; 2]| m.iter().flat_map(|m| {
                std::iter::once(m.n).chain(m.sum).chain(m.prod).map(f64::to_bits)
            }).collect::<Vec<_>>();
            proptest::prop_assert_eq!(bits(&fast), bits(&plain));
        }
    }

    #[test]
    fn walk_within_stops_at_the_first_node_near_enough_in_a_straight_line() {
        let (fg, _, map) = fork();
        let w = fg.width;
        // From the left prong's tip (row 2) back toward the stem's foot.
        let tip = (2 * w + 6) as u32;
        let source = fg.point(38 * w + 20);
        let d = |n: u32| {
            let p = fg.point(n as usize);
            ((p[0] - source[0]).powi(2) + (p[1] - source[1]).powi(2) + (p[2] - source[2]).powi(2))
                .sqrt()
        };
        for r in [0.05f32, 0.1, 0.15] {
            let n = walk_within(&map, &fg, tip, source, r);
            assert!(d(n) <= r, "radius {r}: node {n} at {}", d(n));
            // Every node before it on the path was farther.
            let mut k = tip;
            while k != n {
                assert!(d(k) > r);
                k = map.parent[k as usize];
            }
            // The straight line is shorter than the path: it stops no nearer the
            // source along the path than the geodesic walk would.
            assert!(map.dist[n as usize] >= map.dist[walk_to(&map, tip, r) as usize]);
        }
        // Nearer than any node: it ends at the source.
        let n = walk_within(&map, &fg, tip, [5.0, 5.0, 5.0], 0.01);
        assert_eq!(n as usize, 38 * w + 20);
    }

    #[test]
    fn one_region_holding_two_limbs_splits_at_its_saddle() {
        // Without splitting, the fork beyond τ is one region: one extremity.
        let (one, tau, saddle) = extremities(false, 0.1);
        assert_eq!(one.len, 1);
        assert_eq!(one.items[0].base, tau);
        // Split: both prong tips, the second based at the saddle between them.
        let (two, _, _) = extremities(true, 0.1);
        assert_eq!(two.len, 2, "{:?}", two.as_slice());
        let w = 42;
        let mut cols: Vec<usize> = two.as_slice().iter().map(|e| e.node as usize % w).collect();
        cols.sort();
        assert!(
            (4..10).contains(&cols[0]) && (32..38).contains(&cols[1]),
            "{cols:?}"
        );
        for e in two.as_slice() {
            assert!(e.node as usize / w <= 3, "tip row {}", e.node as usize / w);
            // The tip point is its own prong's, not the mean of both.
            assert!(e.pos[0].abs() > 0.08, "{:?}", e.pos);
        }
        let young = two.items[1];
        assert!(
            (young.base - saddle).abs() < 0.02,
            "base {} saddle {saddle}",
            young.base
        );
        assert!(young.area_m2 > 0.0 && young.area_m2 < two.items[0].area_m2 + 1.0);
        // A prominence above the prongs' keeps the region whole.
        let (high, _, _) = extremities(true, 0.5);
        assert_eq!(high.len, 1);
    }

    /// The split from the regions just found is the full split pass, candidate for
    /// candidate (their region references aside), over every τ and prominence
    /// tried; and it declines once those regions are gone.
    #[test]
    fn split_from_the_found_regions_is_the_full_split_pass() {
        let (fg, g, map) = fork();
        let n = fg.width * fg.height;
        let inv = (1.0 / 300.0, 1.0 / 300.0);
        let mut scratch = ComponentScratch::new(n);
        let (mut plain, mut full, mut reused) = (
            Extremities::default(),
            Extremities::default(),
            Extremities::default(),
        );
        let strip = |e: &Extremities| {
            e.as_slice()
                .iter()
                .map(|x| Extremity {
                    region: RegionRef::default(),
                    ..*x
                })
                .collect::<Vec<_>>()
        };
        let mut split_seen = 0;
        for prominence in [0.0f32, 0.02, 0.1, 0.3] {
            for step in 0..40 {
                let tau = map.max_dist() * step as f32 / 40.0;
                let config = LandmarkConfig {
                    split_prominence_m: prominence,
                    min_area_m2: 0.0005,
                    ..LandmarkConfig::default()
                };
                // The plain pass last: split_found reuses the regions it keeps.
                for (split, out) in [(true, &mut full), (false, &mut plain)] {
                    find_extremities(&config, &fg, &g, &map, tau, inv, split, &mut scratch, out);
                }
                assert!(split_found(
                    &config,
                    &fg,
                    &g,
                    &map,
                    inv,
                    &plain,
                    &mut scratch,
                    &mut reused
                ));
                assert_eq!(reused.tau, full.tau);
                assert_eq!(
                    strip(&reused),
                    strip(&full),
                    "τ {tau}, prominence {prominence}"
                );
                split_seen += usize::from(full.len > plain.len);
                // Another call's regions replace these: the split declines.
                let before = plain;
                find_extremities(
                    &config,
                    &fg,
                    &g,
                    &map,
                    tau * 1.1,
                    inv,
                    false,
                    &mut scratch,
                    &mut plain,
                );
                if before.len > 0 {
                    assert!(!split_found(
                        &config,
                        &fg,
                        &g,
                        &map,
                        inv,
                        &before,
                        &mut scratch,
                        &mut reused
                    ));
                    assert_eq!(reused.len, 0);
                }
            }
        }
        // (Splitting happened: the comparison covered split regions.)
        assert!(split_seen >= 10, "{split_seen}");
    }

    #[test]
    fn label_tracks_predict_from_their_motion_and_forget_it_after_a_gap() {
        let mut t = LabelTracks::start([0.0; 3], [[0.0, -0.8, 0.0]; 5]);
        t.update(1, [0.30, 0.0, 0.0], true);
        t.update(1, [0.26, 0.0, 0.0], true);
        // Smoothed motion: 0.5 × (0.5 × 0.3 + 0.5 × −0.04) ... a step toward −x.
        let v = t.vel[1][0];
        assert!((v - (0.5 * (0.5 * 0.30) + 0.5 * -0.04)).abs() < 1e-6, "{v}");
        assert!((t.predicted(1)[0] - (0.26 + v)).abs() < 1e-6);
        t.miss(1);
        assert_eq!(t.vel[1], [0.0; 3]);
        assert_eq!(t.predicted(1), [0.26, 0.0, 0.0]);
        // Seen again after the gap: no motion from across the gap.
        t.update(1, [0.10, 0.0, 0.0], true);
        assert_eq!(t.vel[1], [0.0; 3]);
        assert_eq!(t.age[1], 0);
    }

    /// A left hand's candidate at the right shoulder's cap is not taken for the left
    /// hand; one well in front of that shoulder (a hand laid across the chest) is.
    #[test]
    fn a_hand_is_not_taken_from_the_other_shoulders_cap() {
        let center = [0.0, 0.0, 2.8];
        let cap = [-0.17, -0.5, 2.85];
        let mut tracks = LabelTracks::start(
            center,
            [
                [0.0, -0.7, 2.8],
                cap,
                [-0.3, 0.1, 2.8],
                [0.1, 0.8, 2.8],
                [-0.1, 0.8, 2.8],
            ],
        );
        tracks.reach[1] = Some(([0.18, -0.45, 2.9], 0.8));
        tracks.reach[2] = Some(([-0.18, -0.45, 2.9], 0.8));
        let labels_of = |pos: [f32; 3], config: &LandmarkConfig, tracks: &LabelTracks| {
            let mut ext = Extremities::default();
            ext.items[0] = Extremity {
                pos,
                attach: [-0.12, -0.45, 2.85],
                area_m2: 0.01,
                ..Extremity::default()
            };
            ext.len = 1;
            assign_labels(config, &ext, center, tracks, 1.0 / 30.0)
        };
        let config = LandmarkConfig::default();
        assert_eq!(labels_of(cap, &config, &tracks)[1], None);
        let off = LandmarkConfig {
            hand_front_of_other_shoulder_m: 0.0,
            ..config.clone()
        };
        assert_eq!(labels_of(cap, &off, &tracks)[1], Some(0));
        // In front of the shoulder's joint by 0.15 m, and last seen there.
        let front = [-0.17, -0.5, 2.75];
        tracks.offset[1] = sub(front, center);
        assert_eq!(labels_of(front, &config, &tracks)[1], Some(0));
    }

    #[test]
    fn a_crossed_hand_keeps_the_candidate_at_its_expected_place() {
        // ToF arms_cross, 1.50 m body, frame 49 at 10 fps: the left hand has crossed
        // to the right of the midline and its region joins the body on that side
        // (through the right forearm); a piece of the left forearm 15 cm from the
        // left hand's expected place joins it on the left.
        let center = [0.0, -0.2, 2.1];
        let pos =
            |l: [f32; 3], r: [f32; 3]| [[0.0, -0.95, 2.1], l, r, [0.1, 0.7, 2.1], [-0.1, 0.7, 2.1]];
        let labels_of = |tracks: &LabelTracks, items: [([f32; 3], f32); 2], lock: f32| {
            let mut ext = Extremities::default();
            for (k, (p, ax)) in items.into_iter().enumerate() {
                ext.items[k] = Extremity {
                    pos: p,
                    attach: [ax, -0.45, 2.05],
                    area_m2: 0.01,
                    ..Extremity::default()
                };
            }
            ext.len = 2;
            let config = LandmarkConfig {
                hand_lock_m: lock,
                ..LandmarkConfig::default()
            };
            assign_labels(&config, &ext, center, tracks, 0.1)
        };
        let crossed =
            LabelTracks::start(center, pos([-0.095, -0.57, 2.046], [0.017, -0.477, 1.923]));
        let items = [
            ([-0.075, -0.569, 2.067], -0.151),
            ([0.026, -0.509, 2.113], 0.122),
        ];
        // Without the lock the side penalty hands each candidate to the wrong hand.
        assert_eq!(labels_of(&crossed, items, 0.0)[1..3], [Some(1), Some(0)]);
        let lab = labels_of(&crossed, items, 0.1);
        assert_eq!(lab[1], Some(0));
        assert_ne!(lab[2], Some(0));
        // A hand expected on its own side keeps the penalty for a candidate that
        // joins the body on the other: the lock alone does not make it its own.
        let own = LabelTracks::start(center, pos([0.1, -0.57, 2.05], [-0.2, -0.48, 1.92]));
        let items = [([0.12, -0.57, 2.06], -0.151), ([0.25, -0.5, 2.1], 0.12)];
        assert_eq!(labels_of(&own, items, 0.1)[1], Some(1));
    }

    #[test]
    fn bad_label_and_hang_settings_are_refused_by_name() {
        let k = crate::Intrinsics::tiny_for_tests();
        type Set = fn(&mut crate::TrackerConfig, f32);
        let fields: [(&str, Set); 10] = [
            ("calibration.regrow_probe_s", |c, v| {
                c.calibration.regrow_probe_s = v
            }),
            ("landmarks.hand_front_of_other_shoulder_m", |c, v| {
                c.landmarks.hand_front_of_other_shoulder_m = v
            }),
            ("calibration.regrow_ratio", |c, v| {
                c.calibration.regrow_ratio = v
            }),
            ("landmarks.hand_lock_m", |c, v| c.landmarks.hand_lock_m = v),
            ("fit.unobserved_hang_weight", |c, v| {
                c.fit.unobserved_hang_weight = v
            }),
            ("fit.unobserved_foot_weight", |c, v| {
                c.fit.unobserved_foot_weight = v
            }),
            ("fit.hang_silhouette_weight", |c, v| {
                c.fit.hang_silhouette_weight = v
            }),
            ("fit.arm_radius", |c, v| c.fit.arm_radius = v),
            ("fit.pelvis_depth", |c, v| c.fit.pelvis_depth = v),
            ("fit.pelvis_depth_weight", |c, v| {
                c.fit.pelvis_depth_weight = v
            }),
        ];
        for (name, set) in fields {
            for v in [f32::NAN, -0.1, f32::INFINITY] {
                let mut c = crate::TrackerConfig::default();
                set(&mut c, v);
                match crate::Tracker::new(c, k, None) {
                    Err(crate::Error::Config { field, .. }) => assert_eq!(field, name),
                    other => panic!("{name} = {v}: {:?}", other.err()),
                }
            }
            let mut c = crate::TrackerConfig::default();
            set(&mut c, 0.0);
            assert!(
                crate::Tracker::new(c, k, None).is_ok(),
                "{name}: 0 turns it off"
            );
        }
        for v in [f32::NAN, 0.5, f32::INFINITY] {
            let mut c = crate::TrackerConfig::default();
            c.landmarks.hand_lock_ratio = v;
            match crate::Tracker::new(c, k, None) {
                Err(crate::Error::Config { field, .. }) => {
                    assert_eq!(field, "landmarks.hand_lock_ratio")
                }
                other => panic!("hand_lock_ratio = {v}: {:?}", other.err()),
            }
        }
    }
}
