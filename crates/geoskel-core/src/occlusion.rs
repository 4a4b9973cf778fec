//! Self-occlusion (Section 3.6 of the paper): body-segment maps of the limbs, carried
//! forward by optical flow while a limb's landmark is lost, and the graph edges that
//! join a lost limb to the body behind it cut along the map's boundary.
//!
//! A map holds, for each pixel of the limb, its geodesic distance beyond the limb's
//! root (the points at distance τ from the centre, where the limb's region of Eq. 4
//! begins): Eq. 5 with the geodesic ball about the landmark taken as the landmark's
//! region, which holds the whole limb from the root out. Eq. 7 would cut every edge
//! across the map's boundary, the root's too, and leave the limb an island the
//! centre cannot reach; here the edges of the map's pixels within
//! [`OcclusionConfig::root_band_m`] of the root are kept, so the limb stays joined
//! at the shoulder or hip and nowhere else.

use crate::flow::{Flow, FlowConfig};
use crate::geodesic::GeodesicMap;
use crate::graph::Graph;
use crate::moments;
use crate::preprocess::{Foreground, Roi};
use crate::tracker::Intensity;

/// Settings of the occlusion stage.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct OcclusionConfig {
    /// Carry lost limbs with optical flow and cut them free (`--no-flow` turns it
    /// off). Default true.
    pub enabled: bool,
    /// Carry lost feet too, not only lost hands. Default false: on the 32 real
    /// Kinect recordings a foot goes missing when the feet stand together (one
    /// region) or one leg stands behind the other, and its carried map, moved by
    /// the depth's flow (no intensity there), ended on the floor behind the shoe:
    /// found again that way, the feet stood 12–14 cm behind the SDK's ankles.
    /// Measured (session 22): feet 106 / 97 → 80 / 59 mm, knees 83 / 82 → 77 / 77
    /// mm, all joints 98.2 → 95.6 mm; no synthetic sequence's figures changed (their
    /// occlusions are the hands').
    pub carry_feet: bool,
    /// The optical flow.
    pub flow: FlowConfig,
    /// A lost limb's map is carried this long before it is dropped, seconds.
    /// Default 3.
    pub max_missing_s: f32,
    /// Map pixels within this geodesic distance of the limb's root keep their edges
    /// (the limb's joint with the body), metres. Default 0.1.
    pub root_band_m: f32,
    /// A found limb whose region's extent beyond τ drops below this fraction of
    /// the last frame's is taken for one joined to the body partway and handled
    /// as lost. Default 0.75.
    pub shrink_ratio: f32,
    /// Refine the flow of a lost limb by direct affine registration of its map's
    /// two halves (distal: hand and forearm; proximal) on their own pixels, started
    /// from the Horn–Schunck flow's mean over each (which stays the fallback).
    /// A dense flow's smoothness blends a thin moving forearm with the still body
    /// behind it and lags; the registration uses the limb's pixels only. Default
    /// true (measured on the synthetic hand_front sequences, Kinect-class: both
    /// hands found in 71–85% of the occluded frames with it, 0–59% without).
    pub affine_refine: bool,
    /// A limb half with more pixels than this is registered on every other one (a
    /// checkerboard, half of them); 0 = always all. Default 1200 (measured: the
    /// registration's time per flow frame, Kinect 640×480 at 2 m, where 390 of 480
    /// halves are larger, 1.25 → 0.62 ms; the synthetic self-occlusion table and the
    /// 32 real recordings (320×240) unchanged; at 1000 the real ones went 118.8 →
    /// 119.1 mm; a 204×204 camera's halves, about 230 pixels, stay below it).
    pub affine_max_pixels: usize,
    /// Extend a lost limb's carried map along its forearm (shank) axis, within this
    /// distance of the axis (about a hand's radius: the body behind a hand lies
    /// farther), toward the length the limb had when last seen whole (see
    /// [`SegmentMaps::extend`]), metres. 0 turns it off. Default 0.04 (measured on
    /// the Kinect-class hand_front sequences: 5 cm takes in the torso of the 1.95 m
    /// person).
    pub extend_radius_m: f32,
    /// Give the elbow (knee) of a limb found through this stage too, walking back
    /// from its tip through the cut graph. Default false (measured: the walk often
    /// ends off the limb and the fitted arm and torso follow it; ToF hand_front
    /// joint error 48 / 54 / 63 mm without, 62 / 89 / 96 mm with).
    pub recovered_secondary: bool,
    /// Weight of the depth in the image the flow runs on: the intensity plus this
    /// times the foreground depth in metres (background: the depth of the far
    /// limit), so that the steps in depth between a limb and the body behind it
    /// steer the flow where the intensity alone is flat. 0 = intensity only.
    /// Default 0 (measured: it makes the flow worse on the synthetic sequences,
    /// where the silhouette's steps dominate).
    pub depth_weight: f32,
    /// Longest bridge across a cut limb, joining the body it hides (see
    /// [`SegmentMaps::bridge`]), metres. 0 turns bridging off. Default 0.25.
    pub max_bridge_m: f32,
    /// Where a lost limb is not found again after the cut, report the distal end
    /// of its carried map (the mean of its foreground points within
    /// `carry_tip_band_m` of the map's largest value) as the landmark: the flow
    /// tracks the hand through frames where the graph cannot part it from the
    /// body. 0 turns it off. Default 0.02.
    pub carry_tip_band_m: f32,
    /// A label found (not lost) whose region ends inside another, lost limb's
    /// carried map, farther than `landmarks.gate_m` from where it was expected,
    /// likely took that limb's tip (a hand behind the other forearm, bridged to
    /// it, with the forearm in front: the farthest point of that arm's region): it
    /// is taken from the cut graph's labelling instead, where that one lies nearer
    /// its expected position. Default true (measured on the synthetic arms_cross
    /// at 10 fps, 1.50 / 1.75 / 1.95 m: both hands 39.4 / 57.6 / 42.9% → 39.4 /
    /// 60.6 / 54.3%, joint error of the occluded frames 84.9 / 79.7 / 86.8 → 84.0
    /// / 76.2 / 75.5 mm; the 30 fps sequences unchanged; the 32 real recordings
    /// 120.0 → 118.8 mm. Without the distance condition a hanging arm's map took
    /// labels of the other: real a11 108.4 → 115.3 mm).
    pub relabel_from_cut: bool,
}

impl Default for OcclusionConfig {
    fn default() -> Self {
        OcclusionConfig {
            enabled: true,
            carry_feet: false,
            flow: FlowConfig::default(),
            max_missing_s: 3.0,
            root_band_m: 0.1,
            shrink_ratio: 0.75,
            extend_radius_m: 0.04,
            recovered_secondary: false,
            affine_refine: true,
            affine_max_pixels: 1200,
            depth_weight: 0.0,
            max_bridge_m: 0.25,
            carry_tip_band_m: 0.02,
            relabel_from_cut: true,
        }
    }
}

/// What the optical flow was computed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlowSource {
    /// No frame yet.
    None,
    /// An 8-bit gray image.
    Gray8,
    /// A 16-bit gray image (a time-of-flight amplitude).
    Gray16,
    /// An RGB image converted to gray.
    Rgb8,
    /// The depth image itself (the recording has no intensity).
    Depth,
}

impl FlowSource {
    /// Its name in summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            FlowSource::None => "none",
            FlowSource::Gray8 => "8-bit gray",
            FlowSource::Gray16 => "16-bit gray (amplitude)",
            FlowSource::Rgb8 => "RGB converted to gray",
            FlowSource::Depth => "depth (no intensity image)",
        }
    }
}

/// Writes the gray image the flow runs on into `out` (0..1) inside `roi`, and says
/// what it came from. A 16-bit image is scaled by `scale16` (set from the first
/// frame's brightest pixel in `roi` and kept, so that brightness stays constant
/// between frames). Without intensity the foreground depth is used (metres / 4,
/// background 1).
pub fn gray_into(
    intensity: Option<Intensity<'_>>,
    fg: &Foreground,
    roi: Roi,
    scale16: &mut Option<f32>,
    depth_weight: f32,
    out: &mut [f32],
) -> FlowSource {
    let w = fg.width;
    let source = gray_only(intensity, fg, roi, scale16, out);
    if depth_weight > 0.0 && source != FlowSource::Depth {
        let far = 4.0;
        for y in roi.y0..roi.y1 {
            let r = y * w + roi.x0..y * w + roi.x1;
            for (o, &d) in out[r.clone()].iter_mut().zip(&fg.depth_m[r]) {
                *o += depth_weight * if d > 0.0 { d.min(far) } else { far };
            }
        }
    }
    source
}

/// A gray image kept from frame to frame: [`gray_into`]'s values inside each
/// frame's region, written sparsely where there is no intensity (the foreground
/// depth on a background of 1). `painted[y]` holds the columns `[a, b)` of row `y`
/// that may hold other than 1 (`(0, 0)` none); every pixel outside them is 1, so a
/// depth image needs only its rows' foreground spans written (and the last image's
/// spans set back to 1), not the region widened by the flow's margin. Inside
/// `roi` the image equals [`gray_into`]'s, bit for bit; outside it, 1 or what an
/// earlier frame left (as there).
#[derive(Debug, Clone)]
pub struct GrayImage {
    /// The image, `width × height`, 0..1.
    pub values: Vec<f32>,
    painted: Vec<(u32, u32)>,
    width: usize,
}

impl GrayImage {
    /// An image of 1 everywhere.
    pub fn new(width: usize, height: usize) -> Self {
        GrayImage {
            values: vec![1.0; width * height],
            painted: vec![(0, 0); height],
            width,
        }
    }

    /// [`gray_into`] for this frame (`fg` of this image's size, `roi` inside it).
    pub fn write(
        &mut self,
        intensity: Option<Intensity<'_>>,
        fg: &Foreground,
        roi: Roi,
        scale16: &mut Option<f32>,
        depth_weight: f32,
    ) -> FlowSource {
        let w = self.width;
        assert!(
            fg.width == w && fg.height == self.painted.len(),
            "gray image size"
        );
        if intensity.is_some() {
            let source = gray_into(intensity, fg, roi, scale16, depth_weight, &mut self.values);
            for p in &mut self.painted[roi.y0..roi.y1] {
                *p = if p.0 < p.1 {
                    (p.0.min(roi.x0 as u32), p.1.max(roi.x1 as u32))
                } else {
                    (roi.x0 as u32, roi.x1 as u32)
                };
            }
            return source;
        }
        // Each row's span from its first to its last foreground pixel (all of them
        // inside the foreground's box) written as `gray_into` writes them, and
        // what the last image left outside it set back to 1.
        let f = fg.roi.intersection(&roi);
        for (y, p) in self.painted.iter_mut().enumerate() {
            // (Searched inside the row's span of depth: zero outside it.)
            let span = if (f.y0..f.y1).contains(&y) {
                let (sa, sb) = fg.row_span(y);
                let (xa, xb) = (sa.max(f.x0), sb.min(f.x1));
                if xa < xb {
                    crate::graph::positive_span_fast(&fg.depth_m[y * w + xa..y * w + xb])
                        .map(|(a, b)| (xa + a, xa + b))
                } else {
                    None
                }
            } else {
                None
            };
            let (a, b) = span.unwrap_or((0, 0));
            if a < b {
                let r = y * w + a..y * w + b;
                for (o, &d) in self.values[r.clone()].iter_mut().zip(&fg.depth_m[r]) {
                    *o = if d > 0.0 { (0.25 * d).min(1.0) } else { 1.0 };
                }
            }
            let (a0, b0) = (p.0 as usize, p.1 as usize);
            if a0 < b0 {
                let row = &mut self.values[y * w..y * w + w];
                if a < b {
                    // The old span's parts left and right of the new one.
                    row[a0..b0.min(a).max(a0)].fill(1.0);
                    row[a0.max(b).min(b0)..b0].fill(1.0);
                } else {
                    row[a0..b0].fill(1.0);
                }
            }
            *p = (a as u32, b as u32);
        }
        FlowSource::Depth
    }
}

fn gray_only(
    intensity: Option<Intensity<'_>>,
    fg: &Foreground,
    roi: Roi,
    scale16: &mut Option<f32>,
    out: &mut [f32],
) -> FlowSource {
    let w = fg.width;
    match intensity {
        Some(Intensity::Gray8(v)) => {
            for y in roi.y0..roi.y1 {
                let r = y * w + roi.x0..y * w + roi.x1;
                for (o, &g) in out[r.clone()].iter_mut().zip(&v[r]) {
                    *o = g as f32 * (1.0 / 255.0);
                }
            }
            FlowSource::Gray8
        }
        Some(Intensity::Rgb8(v)) => {
            for y in roi.y0..roi.y1 {
                let (a, b) = (y * w + roi.x0, y * w + roi.x1);
                gray_rgb_row(&v[3 * a..3 * b], &mut out[a..b]);
            }
            FlowSource::Rgb8
        }
        Some(Intensity::Gray16(v)) => {
            let s = *scale16.get_or_insert_with(|| {
                let mut m = 0u16;
                for y in roi.y0..roi.y1 {
                    for x in roi.x0..roi.x1 {
                        m = m.max(v[y * w + x]);
                    }
                }
                1.0 / (m.max(1) as f32)
            });
            for y in roi.y0..roi.y1 {
                let r = y * w + roi.x0..y * w + roi.x1;
                for (o, &g) in out[r.clone()].iter_mut().zip(&v[r]) {
                    *o = (g as f32 * s).min(1.0);
                }
            }
            FlowSource::Gray16
        }
        None => {
            for y in roi.y0..roi.y1 {
                let r = y * w + roi.x0..y * w + roi.x1;
                for (o, &d) in out[r.clone()].iter_mut().zip(&fg.depth_m[r]) {
                    *o = if d > 0.0 { (0.25 * d).min(1.0) } else { 1.0 };
                }
            }
            FlowSource::Depth
        }
    }
}

/// One row of RGB triples to gray (ITU-R 601 luma, 0..1): eight pixels at a time
/// where the processor has AVX2, the same products and sums in the same order as
/// [`gray_rgb_row_plain`], so bit for bit the same.
fn gray_rgb_row(rgb: &[u8], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { gray_rgb_row_avx2(rgb, out) };
        return;
    }
    gray_rgb_row_plain(rgb, out);
}

/// [`gray_rgb_row`] one pixel at a time: the reference.
fn gray_rgb_row_plain(rgb: &[u8], out: &mut [f32]) {
    for (o, c) in out.iter_mut().zip(rgb.chunks_exact(3)) {
        let (r, g, b) = (c[0] as f32, c[1] as f32, c[2] as f32);
        *o = (0.299 * r + 0.587 * g + 0.114 * b) * (1.0 / 255.0);
    }
}

/// [`gray_rgb_row`] on AVX2: each eight pixels' 24 bytes read as two 16-byte
/// halves (bytes 0..16 and 8..24), their channels picked out by byte shuffles.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gray_rgb_row_avx2(rgb: &[u8], out: &mut [f32]) {
    use std::arch::x86_64::*;
    let n = out.len().min(rgb.len() / 3);
    let mut i = 0;
    // SAFETY: each step reads bytes 3i..3i + 24 and writes out[i..i + 8], inside
    // both slices while i + 8 <= n.
    unsafe {
        // Channel c of pixels 0..4 from the first half (bytes 3k + c), of pixels
        // 4..8 from the second (bytes 3k + c − 8 for k = 4..8), each into the low
        // byte of a 32-bit lane (the other bytes zeroed: -1 picks nothing).
        let pick = |c: i8, from: i8| {
            // Pixel k of the four this half holds: 3·(first + k) + c − from.
            let first = from / 2;
            let b = |k: i8| 3 * (first + k) + c - from;
            _mm_setr_epi8(
                b(0),
                -1,
                -1,
                -1,
                b(1),
                -1,
                -1,
                -1,
                b(2),
                -1,
                -1,
                -1,
                b(3),
                -1,
                -1,
                -1,
            )
        };
        let (lr, lg, lb) = (pick(0, 0), pick(1, 0), pick(2, 0));
        let (hr, hg, hb) = (pick(0, 8), pick(1, 8), pick(2, 8));
        let (kr, kg, kb) = (
            _mm256_set1_ps(0.299),
            _mm256_set1_ps(0.587),
            _mm256_set1_ps(0.114),
        );
        let inv = _mm256_set1_ps(1.0 / 255.0);
        while i + 8 <= n {
            let p = rgb.as_ptr().add(3 * i);
            let lo = _mm_loadu_si128(p as *const __m128i);
            let hi = _mm_loadu_si128(p.add(8) as *const __m128i);
            let ch = |ml, mh| {
                _mm256_cvtepi32_ps(_mm256_set_m128i(
                    _mm_shuffle_epi8(hi, mh),
                    _mm_shuffle_epi8(lo, ml),
                ))
            };
            let (r, g, b) = (ch(lr, hr), ch(lg, hg), ch(lb, hb));
            let y = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(kr, r), _mm256_mul_ps(kg, g)),
                _mm256_mul_ps(kb, b),
            );
            _mm256_storeu_ps(out.as_mut_ptr().add(i), _mm256_mul_ps(y, inv));
            i += 8;
        }
    }
    gray_rgb_row_plain(&rgb[3 * i..], &mut out[i..]);
}

/// The body-segment map of one limb.
#[derive(Debug, Clone)]
pub struct SegmentMap {
    /// Per pixel: 0 outside the limb, else 1 + the geodesic distance beyond the
    /// limb's root in millimetres.
    pub values: Vec<u16>,
    /// Bounding box of the nonzero values.
    pub bbox: Roi,
    /// The map describes the limb (built from a detection, or carried since).
    pub valid: bool,
    /// Frames since the limb's landmark was last detected.
    pub missing_frames: u32,
}

impl SegmentMap {
    fn new(n: usize) -> Self {
        SegmentMap {
            values: vec![0; n],
            bbox: Roi::default(),
            valid: false,
            missing_frames: 0,
        }
    }

    /// Number of pixels in the map.
    pub fn pixels(&self, width: usize) -> usize {
        let b = self.bbox;
        let mut n = 0;
        for y in b.y0..b.y1 {
            n += self.values[y * width + b.x0..y * width + b.x1]
                .iter()
                .filter(|&&v| v != 0)
                .count();
        }
        n
    }

    /// Empties the map.
    pub fn clear(&mut self, width: usize) {
        let b = self.bbox;
        for y in b.y0..b.y1 {
            self.values[y * width + b.x0..y * width + b.x1].fill(0);
        }
        self.bbox = Roi::default();
        self.valid = false;
    }
}

/// The maps of the four limbs (left hand, right hand, left foot, right foot: the
/// primary landmarks 1..5) and their scratch.
#[derive(Debug, Clone)]
pub struct SegmentMaps {
    /// Width of the images.
    pub width: usize,
    /// Height of the images.
    pub height: usize,
    /// One per limb.
    pub maps: [SegmentMap; 4],
    tmp: Vec<u16>,
    tmp2: Vec<u16>,
    stack: crate::buf::Buf<u32>,
    /// Per row: the columns splatted to by the last propagation, from and to
    /// (`usize::MAX, 0` where none).
    spans: Vec<(usize, usize)>,
    /// Per row: the columns the propagation's closing and opening cover, from and
    /// to (exclusive).
    cols: Vec<(usize, usize)>,
}

/// How far from the pixels a propagation splatted to its holes are looked for,
/// pixels. (Looked for in the whole box around them before: the same results on
/// the 32 real recordings from 8 on; 25 frames differ at 4, 0.3 mm worse at 2.)
const HOLE_REACH: usize = 8;

/// A bounding box being accumulated pixel by pixel.
#[derive(Clone, Copy)]
struct Bounds(usize, usize, usize, usize);

impl Bounds {
    const EMPTY: Bounds = Bounds(usize::MAX, usize::MAX, 0, 0);
    fn of(r: Roi) -> Bounds {
        Bounds(r.x0, r.y0, r.x1, r.y1)
    }
    fn add(&mut self, x: usize, y: usize) {
        self.0 = self.0.min(x);
        self.1 = self.1.min(y);
        self.2 = self.2.max(x + 1);
        self.3 = self.3.max(y + 1);
    }
    fn add_xy(&mut self, (x, y): (usize, usize)) {
        self.add(x, y);
    }
    fn is_empty(&self) -> bool {
        self.0 == usize::MAX
    }
    fn roi(&self) -> Roi {
        if self.is_empty() {
            Roi::default()
        } else {
            Roi {
                x0: self.0,
                y0: self.1,
                x1: self.2,
                y1: self.3,
            }
        }
    }
}

impl SegmentMaps {
    /// Empty maps for `width × height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        SegmentMaps {
            width,
            height,
            maps: std::array::from_fn(|_| SegmentMap::new(n)),
            tmp: vec![0; n],
            tmp2: vec![0; n],
            stack: crate::buf::Buf::with_capacity(n),
            spans: vec![(usize::MAX, 0); height],
            cols: vec![(0, 0); height],
        }
    }

    /// Drops every map.
    pub fn clear_all(&mut self) {
        for m in &mut self.maps {
            m.clear(self.width);
            m.missing_frames = 0;
        }
    }

    /// Eq. 5: rebuilds limb `limb`'s map from its detected landmark at pixel `tip`:
    /// the pixels joined to it in `graph` whose geodesic distance from the centre
    /// exceeds `tau` (the landmark's region of Eq. 4), each with its distance beyond τ.
    pub fn build(&mut self, limb: usize, graph: &Graph, geo: &GeodesicMap, tip: u32, tau: f32) {
        self.build_impl(limb, graph, geo, tip, tau, None);
    }

    /// [`SegmentMaps::build`] from the region's pixels as the landmark detection
    /// found them (`region`: the pixels joined to `tip` in `graph` beyond `tau`,
    /// [`crate::landmarks::ComponentScratch::region`]), without searching the graph
    /// again: the same map.
    pub fn build_from(
        &mut self,
        limb: usize,
        graph: &Graph,
        geo: &GeodesicMap,
        tip: u32,
        tau: f32,
        region: &[u32],
    ) {
        self.build_impl(limb, graph, geo, tip, tau, Some(region));
    }

    fn build_impl(
        &mut self,
        limb: usize,
        graph: &Graph,
        geo: &GeodesicMap,
        tip: u32,
        tau: f32,
        region: Option<&[u32]>,
    ) {
        let w = self.width;
        let cols = crate::pixel::Columns::new(w);
        let m = &mut self.maps[limb];
        m.clear(w);
        m.missing_frames = 0;
        if !(geo.dist[tip as usize] > tau) {
            return;
        }
        let value = |d: f32| 1 + ((d - tau) * 1000.0).clamp(0.0, 65534.0) as u16;
        let mut bounds = Bounds::EMPTY;
        if let Some(region) = region {
            for &p in region {
                let p = p as usize;
                bounds.add_xy(cols.xy(p));
                m.values[p] = value(geo.dist[p]);
            }
        } else {
            self.stack.clear();
            self.stack.push(tip);
            m.values[tip as usize] = value(geo.dist[tip as usize]);
            let (values, stack) = (&mut m.values[..], &mut self.stack);
            let (dist, masks, offsets) = (&geo.dist[..], graph.masks(), graph.offsets);
            while let Some(p) = stack.pop() {
                let p = p as usize;
                bounds.add_xy(cols.xy(p));
                let bits = masks[p];
                // (The eight directions written out: constant bits and offsets.)
                crate::graph::each_direction(|k: usize| {
                    if bits & (1 << k) == 0 {
                        return;
                    }
                    let q = (p as isize + offsets[k]) as usize;
                    let d = dist[q];
                    if values[q] == 0 && d > tau && d.is_finite() {
                        values[q] = value(d);
                        stack.push(q as u32);
                    }
                });
            }
        }
        // The tip's shortest path down to τ belongs to the limb as well, also where
        // it crosses a bridge (a hand cut off its forearm by the other one, joined
        // back to its own): so the next frame joins that piece back to it again.
        let mut p = tip as usize;
        loop {
            let q = geo.parent[p] as usize;
            if q == p || !(geo.dist[q] > tau) {
                break;
            }
            if m.values[q] == 0 {
                m.values[q] = value(geo.dist[q]);
                bounds.add_xy(cols.xy(q));
            }
            p = q;
        }
        m.bbox = bounds.roi();
        m.valid = true;
    }

    /// The region a flow must cover to carry the maps `limbs` (those set): their
    /// boxes grown by `margin` pixels.
    pub fn flow_region(&self, limbs: [bool; 4], margin: usize) -> Roi {
        let mut r = Roi::default();
        for (m, _) in self.maps.iter().zip(limbs).filter(|(_, on)| *on) {
            r = r.union(&m.bbox);
        }
        r.expanded(margin, self.width, self.height)
    }

    /// Eq. 6 and the clean-up: moves limb `limb`'s map by `flow` (each pixel to its
    /// rounded destination; where several land, the one nearest the root wins;
    /// where a stretching flow leaves a hole, the pixel looks back along the flow
    /// for its source), closes and opens it with 3×3 squares to fill what holes
    /// remain and drop specks, and keeps only foreground pixels. A zero flow leaves
    /// a clean map where it is.
    pub fn propagate(&mut self, limb: usize, flow: &Flow, fg: &Foreground) {
        self.propagate_with(limb, fg, |_, _, i, _| (flow.u[i], flow.v[i]));
    }

    /// [`SegmentMaps::propagate`] with the displacement of each map pixel
    /// `(x, y, index, value)` given by `disp`.
    pub fn propagate_with(
        &mut self,
        limb: usize,
        fg: &Foreground,
        disp: impl Fn(usize, usize, usize, u16) -> (f32, f32),
    ) {
        let (w, h) = (self.width, self.height);
        let m = &mut self.maps[limb];
        let src = m.bbox;
        if src.is_empty() {
            m.valid = false;
            return;
        }
        // Splat into tmp (all zero outside what this function touches), noting
        // each row's columns.
        let mut bounds = Bounds::EMPTY;
        for y in src.y0..src.y1 {
            for x in src.x0..src.x1 {
                let i = y * w + x;
                let v = m.values[i];
                if v == 0 {
                    continue;
                }
                let (dx, dy) = disp(x, y, i, v);
                let (Some(tx), Some(ty)) = (pixel_of(x as f32 + dx, w), pixel_of(y as f32 + dy, h))
                else {
                    continue;
                };
                let j = ty * w + tx;
                let t = self.tmp[j];
                self.tmp[j] = if t == 0 { v } else { t.min(v) };
                bounds.add(tx, ty);
                let s = &mut self.spans[ty];
                *s = (s.0.min(tx), s.1.max(tx));
            }
        }
        if bounds.is_empty() {
            m.clear(w);
            return;
        }
        let dst = bounds.roi().expanded(2, w, h);
        // Where a stretching flow left holes, look back: the source of pixel q is
        // the fixed point of p = q − disp(p) (three steps from p = q). Holes lie
        // between splatted pixels: only pixels within HOLE_REACH of a row's
        // splatted columns, in it or the rows HOLE_REACH above and below, are
        // looked at.
        for y in dst.y0..dst.y1 {
            let (mut lo, mut hi) = (usize::MAX, 0);
            for r in y.saturating_sub(HOLE_REACH)..(y + HOLE_REACH + 1).min(h) {
                let s = self.spans[r];
                lo = lo.min(s.0);
                hi = hi.max(s.1);
            }
            if lo > hi {
                continue;
            }
            let x0 = lo.saturating_sub(HOLE_REACH).max(dst.x0);
            let x1 = (hi + HOLE_REACH + 1).min(dst.x1);
            for x in x0..x1 {
                let j = y * w + x;
                if self.tmp[j] != 0 {
                    continue;
                }
                let (mut px, mut py) = (x as f32, y as f32);
                let mut src_v = 0;
                for _ in 0..3 {
                    let (Some(sx), Some(sy)) = (pixel_of(px, w), pixel_of(py, h)) else {
                        src_v = 0;
                        break;
                    };
                    let i = sy * w + sx;
                    src_v = m.values[i];
                    let (dx, dy) = disp(sx, sy, i, src_v);
                    px = x as f32 - dx;
                    py = y as f32 - dy;
                }
                if src_v != 0 {
                    if let (Some(sx), Some(sy)) = (pixel_of(px, w), pixel_of(py, h)) {
                        let v = m.values[sy * w + sx];
                        if v != 0 {
                            self.tmp[j] = v;
                        }
                    }
                }
            }
        }
        // What the closing and opening below can make non-zero: the pixels within
        // one of what the look-back reached (all else stays zero), with a margin.
        let reach = HOLE_REACH + 2;
        for y in dst.y0..dst.y1 {
            let (mut lo, mut hi) = (usize::MAX, 0);
            for r in y.saturating_sub(reach)..(y + reach + 1).min(h) {
                let s = self.spans[r];
                lo = lo.min(s.0);
                hi = hi.max(s.1);
            }
            self.cols[y] = if lo > hi {
                (dst.x0, dst.x0)
            } else {
                (
                    lo.saturating_sub(reach).max(dst.x0),
                    (hi + reach + 1).min(dst.x1),
                )
            };
        }
        for s in &mut self.spans[dst.y0..dst.y1] {
            *s = (usize::MAX, 0);
        }
        m.clear(w);
        // Closing (dilate tmp → values, erode values → tmp), then opening (erode
        // tmp → tmp2; the closed map's pixels next to what survived, tmp2 ⊕ tmp →
        // values). Values are the pixels' own; filled holes take their smallest
        // neighbour's.
        let cols = &self.cols;
        let over = Spans {
            rows: (dst.y0, dst.y1),
            cols,
        };
        dilate(&self.tmp, &mut m.values, w, h, over);
        erode(&m.values, &mut self.tmp, w, h, over);
        erode(&self.tmp, &mut self.tmp2, w, h, over);
        reconstruct(&self.tmp2, &self.tmp, &mut m.values, w, h, over);
        // Keep foreground pixels; scratch back to zero.
        let mut bounds = Bounds::EMPTY;
        for y in dst.y0..dst.y1 {
            for x in cols[y].0..cols[y].1 {
                let i = y * w + x;
                let v = if fg.is_fg(i) { m.values[i] } else { 0 };
                m.values[i] = v;
                self.tmp[i] = 0;
                self.tmp2[i] = 0;
                if v != 0 {
                    bounds.add(x, y);
                }
            }
        }
        if !bounds.is_empty() {
            m.bbox = bounds.roi();
            m.valid = true;
        }
    }

    /// Eq. 7: removes the edges of `graph` between limb `limb`'s map and the pixels
    /// outside it, except at the root (map pixels within `root_band_m` of it).
    /// Returns the number of edges cut.
    pub fn cut(&self, limb: usize, graph: &mut Graph, root_band_m: f32) -> usize {
        let w = self.width;
        let m = &self.maps[limb];
        let keep = 1 + (root_band_m * 1000.0).clamp(0.0, 65534.0) as u16;
        let mut cut = 0;
        let b = m.bbox;
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let i = y * w + x;
                let v = m.values[i];
                if v == 0 || v <= keep {
                    continue;
                }
                // (The mask as it was: a cut clears only this edge's bit of i.)
                let bits = graph.mask(i);
                // (The eight directions written out: constant bits and offsets.)
                let offsets = graph.offsets;
                crate::graph::each_direction(|k: usize| {
                    if bits & (1 << k) != 0 && m.values[(i as isize + offsets[k]) as usize] == 0 {
                        graph.cut(i, k);
                        cut += 1;
                    }
                });
            }
        }
        cut
    }

    /// Bridges the body behind the `limbs`' maps: for each pixel outside them next to
    /// one, a straight walk (right, down and the two downward diagonals) across the
    /// maps to the first pixel beyond; where that pixel is foreground, lies behind
    /// the map pixels crossed (as the body a limb hides does) and within
    /// `max_len_m` in 3D, the two are joined by an edge of their 3D distance. Once a
    /// limb is cut free, the torso it covered would otherwise fall apart along it
    /// (a forearm across the chest parts the neck and head from the belly).
    /// Returns the number of bridges added.
    /// `inv_f` is metres per pixel at 1 m depth.
    pub fn bridge(
        &self,
        limbs: [bool; 4],
        graph: &mut Graph,
        fg: &Foreground,
        inv_f: f32,
        max_len_m: f32,
    ) -> usize {
        let (w, h) = (self.width as isize, self.height as isize);
        let region = self.flow_region(limbs, 1);
        let mut added = 0;
        // The maps of `limbs` alone ([`SegmentMaps::covers`] without the others'
        // flags and values on every call; mostly one).
        let mut on: [&[u16]; 4] = [&[]; 4];
        let mut k = 0;
        for (m, _) in self.maps.iter().zip(limbs).filter(|(_, l)| *l) {
            on[k] = &m.values;
            k += 1;
        }
        let covers = |i: usize| match k {
            0 => false,
            1 => on[0][i] != 0,
            _ => on[..k].iter().any(|v| v[i] != 0),
        };
        const DIRS: [(isize, isize); 4] = [(1, 0), (0, 1), (1, 1), (-1, 1)];
        for y in region.y0..region.y1 {
            for x in region.x0..region.x1 {
                let p = y * self.width + x;
                if !fg.is_fg(p) || covers(p) {
                    continue;
                }
                let zp = fg.depth_m[p];
                // Longest walk: the bridge's length in pixels at this depth.
                let steps = (max_len_m / (zp * inv_f).max(1e-4)).min(200.0) as isize;
                for (dx, dy) in DIRS {
                    let (mut cx, mut cy) = (x as isize + dx, y as isize + dy);
                    // (Most pixels have no carried map next to them: no walk.)
                    let inside = cx >= 0 && cy >= 0 && cx < w && cy < h;
                    if !(inside && covers((cy * w + cx) as usize)) {
                        continue;
                    }
                    let mut zmin = f32::INFINITY;
                    let mut crossed = 0;
                    while crossed <= steps && cx >= 0 && cy >= 0 && cx < w && cy < h {
                        let q = (cy * w + cx) as usize;
                        if !covers(q) {
                            break;
                        }
                        let zq = fg.depth_m[q];
                        if zq > 0.0 {
                            zmin = zmin.min(zq);
                        }
                        crossed += 1;
                        cx += dx;
                        cy += dy;
                    }
                    if crossed == 0 || crossed > steps || cx < 0 || cy < 0 || cx >= w || cy >= h {
                        continue;
                    }
                    let r = (cy * w + cx) as usize;
                    if !fg.is_fg(r) {
                        continue;
                    }
                    let zr = fg.depth_m[r];
                    if !(zp > zmin && zr > zmin) {
                        continue;
                    }
                    let (a, b) = (fg.point(p), fg.point(r));
                    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                        .sqrt();
                    if d <= max_len_m {
                        if !graph.add_bridge(p, r, d) {
                            return added;
                        }
                        added += 1;
                    }
                }
            }
        }
        added
    }

    /// How far beyond `tau` the region of Eq. 4 holding pixel `tip` begins: the
    /// smallest `d − τ` over the pixels joined to it with `d > τ`, metres. A limb
    /// found after a cut whose region does not start near τ hangs on the body by
    /// a bridge or a stray edge, not at its root.
    pub fn root_gap(&mut self, graph: &Graph, geo: &GeodesicMap, tip: u32, tau: f32) -> f32 {
        if !(geo.dist[tip as usize] > tau) {
            return f32::INFINITY;
        }
        self.stack.clear();
        self.stack.push(tip);
        self.tmp2[tip as usize] = 1;
        let mut best = geo.dist[tip as usize];
        let mut s = 0;
        let (seen, stack) = (&mut self.tmp2[..], &mut self.stack);
        let (dist, masks, offsets) = (&geo.dist[..], graph.masks(), graph.offsets);
        while s < stack.len() {
            let p = stack[s] as usize;
            s += 1;
            best = best.min(dist[p]);
            let bits = masks[p];
            // (The eight directions written out: constant bits and offsets.)
            crate::graph::each_direction(|k: usize| {
                if bits & (1 << k) == 0 {
                    return;
                }
                let q = (p as isize + offsets[k]) as usize;
                let d = dist[q];
                if seen[q] == 0 && d > tau && d.is_finite() {
                    seen[q] = 1;
                    stack.push(q as u32);
                }
            });
        }
        for &p in &self.stack {
            self.tmp2[p as usize] = 0;
        }
        best - tau
    }

    /// Extends limb `limb`'s carried map along its distal half's axis toward the
    /// length the limb is known to have: a map the flow carried too short (the
    /// flow lags a moving hand) ends before the hand, which then stays joined to the
    /// body it covers. From the distal end, pixels joined in `graph`, lying beyond
    /// it along the axis (the principal direction of the distal half's 3D points,
    /// pointing to its far end) and within `radius_m` of the axis, are added while
    /// their value stays below `full_value` (1 + the limb's full extent beyond τ,
    /// mm). Returns the number of pixels added.
    pub fn extend(
        &mut self,
        limb: usize,
        graph: &Graph,
        fg: &Foreground,
        full_value: u16,
        radius_m: f32,
    ) -> usize {
        let w = self.width;
        let cols = crate::pixel::Columns::new(w);
        let vmax = self.max_value(limb);
        if vmax == 0 || vmax >= full_value {
            return 0;
        }
        let split = 1 + (vmax - 1) / 2;
        let m = &mut self.maps[limb];
        let b = m.bbox;
        // Centroid, covariance and value correlation of the distal half.
        let (mut n, mut c, mut vbar) = (0.0f64, [0.0f64; 3], 0.0f64);
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let i = y * w + x;
                if m.values[i] >= split {
                    let p = fg.point_at(x, y);
                    for d in 0..3 {
                        c[d] += p[d] as f64;
                    }
                    vbar += m.values[i] as f64;
                    n += 1.0;
                }
            }
        }
        if n < 10.0 {
            return 0;
        }
        for v in c.iter_mut() {
            *v /= n;
        }
        vbar /= n;
        let mut cov = [[0.0f64; 3]; 3];
        let mut corr = [0.0f64; 3];
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let i = y * w + x;
                if m.values[i] >= split {
                    let p = fg.point_at(x, y);
                    let d = [p[0] as f64 - c[0], p[1] as f64 - c[1], p[2] as f64 - c[2]];
                    for r in 0..3 {
                        corr[r] += d[r] * (m.values[i] as f64 - vbar);
                        for q in 0..3 {
                            cov[r][q] += d[r] * d[q];
                        }
                    }
                }
            }
        }
        // Principal axis by power iteration, oriented toward growing values.
        let Some(mut a) = moments::principal_axis(&cov, [1.0, 1.0, 1.0]) else {
            return 0;
        };
        if a[0] * corr[0] + a[1] * corr[1] + a[2] * corr[2] < 0.0 {
            a = [-a[0], -a[1], -a[2]];
        }
        let coord = |p: [f32; 3]| {
            let d = [p[0] as f64 - c[0], p[1] as f64 - c[1], p[2] as f64 - c[2]];
            let t = d[0] * a[0] + d[1] * a[1] + d[2] * a[2];
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - t * t;
            (t as f32, r2.max(0.0).sqrt() as f32)
        };
        let mut tmax = f32::NEG_INFINITY;
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let i = y * w + x;
                if m.values[i] >= split {
                    tmax = tmax.max(coord(fg.point_at(x, y)).0);
                }
            }
        }
        let room_m = (full_value - vmax) as f32 * 0.001;
        // Seeds: the distal end (within 3 cm of it along the axis).
        self.stack.clear();
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let i = y * w + x;
                if m.values[i] >= split && coord(fg.point_at(x, y)).0 >= tmax - 0.03 {
                    self.stack.push(i as u32);
                }
            }
        }
        let mut bounds = Bounds::of(b);
        let mut added = 0;
        let mut s = 0;
        while s < self.stack.len() {
            let p = self.stack[s] as usize;
            s += 1;
            let bits = graph.mask(p);
            for k in 0..8 {
                if bits & (1 << k) == 0 {
                    continue;
                }
                let q = graph.neighbour(p, k);
                if m.values[q] != 0 || !fg.is_fg(q) {
                    continue;
                }
                let (t, r) = coord(fg.point(q));
                let beyond = t - tmax;
                if !(beyond > -0.03 && beyond <= room_m && r <= radius_m) {
                    continue;
                }
                let v = (vmax as f32 + beyond.max(0.0) * 1000.0).min(full_value as f32) as u16;
                m.values[q] = v.max(1);
                self.stack.push(q as u32);
                added += 1;
                bounds.add_xy(cols.xy(q));
            }
        }
        m.bbox = bounds.roi();
        added
    }

    /// Largest value in limb `limb`'s map.
    pub fn max_value(&self, limb: usize) -> u16 {
        let m = &self.maps[limb];
        let b = m.bbox;
        let mut v = 0;
        for y in b.y0..b.y1 {
            for &x in &m.values[y * self.width + b.x0..y * self.width + b.x1] {
                v = v.max(x);
            }
        }
        v
    }

    /// The distal end of limb `limb`'s map: the mean of its foreground points whose
    /// value lies within `band_mm` of the map's largest, with the pixel nearest that
    /// mean, or `None` for an empty map.
    pub fn tip(&self, limb: usize, fg: &Foreground, band_mm: u16) -> Option<(u32, [f32; 3])> {
        let m = &self.maps[limb];
        let top = self.max_value(limb);
        if top == 0 {
            return None;
        }
        let lo = top.saturating_sub(band_mm).max(1);
        let b = m.bbox;
        let w = self.width;
        let mut s = [0.0f64; 3];
        let mut n = 0usize;
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let i = y * w + x;
                if m.values[i] >= lo && fg.is_fg(i) {
                    let p = fg.point_at(x, y);
                    s[0] += p[0] as f64;
                    s[1] += p[1] as f64;
                    s[2] += p[2] as f64;
                    n += 1;
                }
            }
        }
        if n == 0 {
            return None;
        }
        let mean = [
            (s[0] / n as f64) as f32,
            (s[1] / n as f64) as f32,
            (s[2] / n as f64) as f32,
        ];
        let mut best = (f32::INFINITY, 0u32);
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let i = y * w + x;
                if m.values[i] >= lo && fg.is_fg(i) {
                    let p = fg.point_at(x, y);
                    let d = (p[0] - mean[0]).powi(2)
                        + (p[1] - mean[1]).powi(2)
                        + (p[2] - mean[2]).powi(2);
                    if d < best.0 {
                        best = (d, i as u32);
                    }
                }
            }
        }
        Some((best.1, mean))
    }

    /// True when pixel `i` lies in the map of one of `limbs`.
    pub fn covers(&self, limbs: [bool; 4], i: usize) -> bool {
        self.maps
            .iter()
            .zip(limbs)
            .any(|(m, on)| on && m.values[i] != 0)
    }
}

/// Rows `rows.0..rows.1`, each over its own columns `cols[y].0..cols[y].1`: where
/// the morphology of [`SegmentMaps::propagate_with`] runs.
#[derive(Clone, Copy)]
struct Spans<'a> {
    rows: (usize, usize),
    cols: &'a [(usize, usize)],
}

/// 3×3 dilation over `over`: nonzero pixels keep their value, zero ones take their
/// smallest nonzero neighbour's. Pixels off the image's border read their nine
/// values directly ([`dilate_at`] elsewhere: the same value).
fn dilate(src: &[u16], dst: &mut [u16], w: usize, h: usize, over: Spans<'_>) {
    for y in over.rows.0..over.rows.1 {
        let (c0, c1) = over.cols[y];
        let (a, b) = lanes_3x3(Morph::Dilate, src, src, dst, (w, h), y, (c0, c1));
        for x in (c0..a).chain(b..c1) {
            let i = y * w + x;
            let own = src[i];
            dst[i] = if own != 0 {
                own
            } else if x >= 1 && y >= 1 && x + 1 < w && y + 1 < h {
                // The smallest nonzero value as the smallest of v − 1 (0 wraps to
                // the largest), plus one back (nothing nonzero: 0).
                let m = nine(src, i, w)
                    .iter()
                    .fold(u32::MAX, |m, &v| m.min((v as u32).wrapping_sub(1)));
                m.wrapping_add(1) as u16
            } else {
                dilate_at(src, w, h, x, y)
            };
        }
    }
}

/// The 3×3 neighbourhood of pixel `i` (off the image's border), row by row.
#[inline(always)]
fn nine(src: &[u16], i: usize, w: usize) -> [u16; 9] {
    let r = |j: usize| -> [u16; 3] { src[j - 1..j + 2].try_into().expect("three pixels") };
    let (a, b, c) = (r(i - w), r(i), r(i + w));
    [a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]]
}

/// [`dilate`]'s value at `(x, y)`, the neighbourhood clipped to the image.
fn dilate_at(src: &[u16], w: usize, h: usize, x: usize, y: usize) -> u16 {
    let own = src[y * w + x];
    if own != 0 {
        return own;
    }
    let mut best = 0u16;
    for yy in y.saturating_sub(1)..(y + 2).min(h) {
        for xx in x.saturating_sub(1)..(x + 2).min(w) {
            let v = src[yy * w + xx];
            if v != 0 && (best == 0 || v < best) {
                best = v;
            }
        }
    }
    best
}

/// The pixel index (of `n`) that `x` rounds to (half away from zero, as
/// [`f32::round`]), if inside `0..n` (`None` for NaN): the same as rounding and then
/// testing the range, without the call to `roundf` that `f32::round` is on a CPU
/// without SSE4.1. Adding the largest float below ½ (with `x`'s sign) and
/// truncating is LLVM's own lowering of `round` with SSE4.1 (checked against
/// `f32::round` over every 32-bit pattern for several `n`, and in a property test).
/// `n` at most 2²³.
#[inline(always)]
pub(crate) fn pixel_of(x: f32, n: usize) -> Option<usize> {
    // round(x) ≥ 0 ⇔ x > −½; round(x) < n ⇔ x < n − ½ (both false for NaN).
    if x > -0.5 && x < n as f32 - 0.5 {
        // (Below 0 the sum is in (−1, −½) and saturates to 0, as −0.0 would.)
        Some((x + f32::from_bits(0x3EFF_FFFF).copysign(x)) as usize)
    } else {
        None
    }
}

/// 3×3 erosion over `over`: a pixel stays (with its own value) when its whole 3×3
/// neighbourhood inside the image is nonzero. Pixels off the image's border read
/// their nine values directly ([`erode_at`] elsewhere: the same value).
fn erode(src: &[u16], dst: &mut [u16], w: usize, h: usize, over: Spans<'_>) {
    for y in over.rows.0..over.rows.1 {
        let (c0, c1) = over.cols[y];
        let (a, b) = lanes_3x3(Morph::Erode, src, src, dst, (w, h), y, (c0, c1));
        for x in (c0..a).chain(b..c1) {
            let i = y * w + x;
            let v = src[i];
            dst[i] = if v == 0 {
                0
            } else if x >= 1 && y >= 1 && x + 1 < w && y + 1 < h {
                let all = nine(src, i, w).iter().fold(true, |a, &u| a & (u != 0));
                if all {
                    v
                } else {
                    0
                }
            } else {
                erode_at(src, w, h, x, y)
            };
        }
    }
}

/// [`erode`]'s value at `(x, y)`, the neighbourhood clipped to the image.
fn erode_at(src: &[u16], w: usize, h: usize, x: usize, y: usize) -> u16 {
    let v = src[y * w + x];
    let mut keep = v != 0;
    if keep {
        'n: for yy in y.saturating_sub(1)..(y + 2).min(h) {
            for xx in x.saturating_sub(1)..(x + 2).min(w) {
                if src[yy * w + xx] == 0 {
                    keep = false;
                    break 'n;
                }
            }
        }
    }
    if keep {
        v
    } else {
        0
    }
}

/// Over `over`: the pixels of `orig` with a nonzero pixel of `eroded` in their 3×3
/// neighbourhood, with `orig`'s values (the dilation of an erosion, kept inside the
/// original).
fn reconstruct(eroded: &[u16], orig: &[u16], dst: &mut [u16], w: usize, h: usize, over: Spans<'_>) {
    for y in over.rows.0..over.rows.1 {
        let (c0, c1) = over.cols[y];
        let (a, b) = lanes_3x3(Morph::Reconstruct, eroded, orig, dst, (w, h), y, (c0, c1));
        for x in (c0..a).chain(b..c1) {
            dst[y * w + x] = reconstruct_at(eroded, orig, w, h, x, y);
        }
    }
}

/// [`reconstruct`]'s value at `(x, y)`, the neighbourhood clipped to the image.
fn reconstruct_at(eroded: &[u16], orig: &[u16], w: usize, h: usize, x: usize, y: usize) -> u16 {
    let v = orig[y * w + x];
    let mut near = false;
    if v != 0 {
        'n: for yy in y.saturating_sub(1)..(y + 2).min(h) {
            for xx in x.saturating_sub(1)..(x + 2).min(w) {
                if eroded[yy * w + xx] != 0 {
                    near = true;
                    break 'n;
                }
            }
        }
    }
    if near {
        v
    } else {
        0
    }
}

/// The 3×3 operations of [`SegmentMaps::propagate_with`].
#[derive(Clone, Copy, PartialEq, Eq)]
enum Morph {
    /// [`dilate`] of `src` (`own` the same map).
    Dilate,
    /// [`erode`] of `src` (`own` the same map).
    Erode,
    /// [`reconstruct`]: `own` where `src` (the eroded map) has a nonzero pixel in
    /// the 3×3 neighbourhood.
    Reconstruct,
}

/// Row `y`'s pixels from column `c0` up to `c1` that `op` computes sixteen at a
/// time (AVX2, where the processor has it): the blocks whose 3×3 neighbourhoods lie
/// inside the image, written into `dst`; returns their columns `a..b` (empty when
/// none), the same values as the scalar loops' (the minimum of the nine `v − 1`,
/// wrapping, is the smallest nonzero value for the dilation; a zero minimum, any
/// zero, for the erosion; a zero OR, none nonzero, for the reconstruction).
#[inline]
fn lanes_3x3(
    op: Morph,
    src: &[u16],
    own: &[u16],
    dst: &mut [u16],
    (w, h): (usize, usize),
    y: usize,
    (c0, c1): (usize, usize),
) -> (usize, usize) {
    let a = c0.max(1);
    // Blocks [x, x + 16) with x ≥ 1 and x + 17 ≤ w, in rows 1 ..= h − 2.
    let end = c1.min(w.saturating_sub(1));
    if !(y >= 1 && y + 1 < h && a + 16 <= end) {
        return (c0, c0);
    }
    let blocks = (end - a) / 16;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        let n = w * h;
        assert!(src.len() >= n && own.len() >= n && dst.len() >= n);
        // SAFETY: AVX2 (checked); every block's reads lie in rows y − 1 ..= y + 1,
        // columns x − 1 ..= x + 16 < w, all inside the n pixels the slices hold
        // (asserted), and its writes in row y's columns x .. x + 16.
        unsafe { lanes_3x3_avx2(op, src, own, dst, w, y, a, blocks) };
        return (a, a + 16 * blocks);
    }
    (c0, c0)
}

/// [`lanes_3x3`]'s blocks.
///
/// # Safety
/// The processor has AVX2; row `y` has a row above and below, `x0 ≥ 1`, `x0 + 16 ×
/// blocks + 1 ≤ w`, and the slices hold the image.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn lanes_3x3_avx2(
    op: Morph,
    src: &[u16],
    own: &[u16],
    dst: &mut [u16],
    w: usize,
    y: usize,
    x0: usize,
    blocks: usize,
) {
    use std::arch::x86_64::*;
    // SAFETY: the caller's contract (every index read or written lies inside).
    unsafe {
        let zero = _mm256_setzero_si256();
        let one = _mm256_set1_epi16(1);
        let at = |j: usize| _mm256_loadu_si256(src.as_ptr().add(j) as *const __m256i);
        for b in 0..blocks {
            let i = y * w + x0 + 16 * b;
            let nine = [
                at(i - w - 1),
                at(i - w),
                at(i - w + 1),
                at(i - 1),
                at(i),
                at(i + 1),
                at(i + w - 1),
                at(i + w),
                at(i + w + 1),
            ];
            let v = _mm256_loadu_si256(own.as_ptr().add(i) as *const __m256i);
            let out = match op {
                Morph::Dilate => {
                    let m = nine.iter().fold(_mm256_set1_epi16(-1), |m, &u| {
                        _mm256_min_epu16(m, _mm256_sub_epi16(u, one))
                    });
                    let smallest = _mm256_add_epi16(m, one);
                    // Own nonzero: own; else the smallest nonzero neighbour (or 0).
                    let empty = _mm256_cmpeq_epi16(v, zero);
                    _mm256_or_si256(v, _mm256_and_si256(empty, smallest))
                }
                Morph::Erode => {
                    let m = nine
                        .iter()
                        .fold(_mm256_set1_epi16(-1), |m, &u| _mm256_min_epu16(m, u));
                    _mm256_andnot_si256(_mm256_cmpeq_epi16(m, zero), v)
                }
                Morph::Reconstruct => {
                    let any = nine.iter().fold(zero, |m, &u| _mm256_or_si256(m, u));
                    _mm256_andnot_si256(_mm256_cmpeq_epi16(any, zero), v)
                }
            };
            _mm256_storeu_si256(dst.as_mut_ptr().add(i) as *mut __m256i, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// [`pixel_of`] as first written: round, then test the range.
    fn pixel_of_reference(x: f32, n: usize) -> Option<usize> {
        let s = x.round();
        (s >= 0.0 && s < n as f32).then_some(s as usize)
    }

    proptest! {
        /// The kept gray image holds [`gray_into`]'s values, bit for bit, inside
        /// each frame's region, over sequences of frames whose foreground moves,
        /// grows and shrinks (rows without any, holes inside a row's span), with
        /// and without an intensity image between them.
        #[test]
        fn kept_gray_image_matches_gray_into(seed in any::<u64>(), w in 3usize..40,
                                             h in 3usize..30, frames in 1usize..8) {
            let mut rnd = {
                let mut s = seed | 1;
                move || {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    s
                }
            };
            let mut kept = GrayImage::new(w, h);
            let mut plain = vec![0.5f32; w * h];
            let (mut s16a, mut s16b) = (None, None);
            for _ in 0..frames {
                let mut fg = Foreground::new(w, h, crate::camera::Projection::pinhole(300.0, w as f32 / 2.0, h as f32 / 2.0));
                let (x0, y0) = ((rnd() % w as u64) as usize, (rnd() % h as u64) as usize);
                let x1 = x0 + 1 + (rnd() % (w - x0) as u64) as usize;
                let y1 = y0 + 1 + (rnd() % (h - y0) as u64) as usize;
                let (mut bx, mut by) = ((usize::MAX, usize::MAX), (0, 0));
                for y in y0..y1 {
                    for x in x0..x1 {
                        if rnd() % 3 != 0 {
                            fg.depth_m[y * w + x] = 0.5 + (rnd() % 5000) as f32 * 1e-3;
                            bx = (bx.0.min(x), bx.1.min(y));
                            by = (by.0.max(x + 1), by.1.max(y + 1));
                        }
                    }
                }
                if by.0 == 0 {
                    continue;
                }
                fg.roi = Roi { x0: bx.0, y0: bx.1, x1: by.0, y1: by.1 };
                // The rows' spans as tight as the preprocessing leaves them, or
                // whole rows.
                if rnd() % 3 != 0 {
                    fg.refresh_spans();
                }
                let roi = fg.roi.expanded((rnd() % 4) as usize, w, h);
                let g8: Vec<u8> = (0..w * h).map(|_| rnd() as u8).collect();
                let intensity = (rnd() % 4 == 0).then_some(Intensity::Gray8(&g8));
                let a = kept.write(intensity, &fg, roi, &mut s16a, 0.0);
                let b = gray_into(intensity, &fg, roi, &mut s16b, 0.0, &mut plain);
                prop_assert_eq!(a, b);
                for y in roi.y0..roi.y1 {
                    for x in roi.x0..roi.x1 {
                        let i = y * w + x;
                        prop_assert_eq!(kept.values[i].to_bits(), plain[i].to_bits(),
                                        "pixel ({}, {})", x, y);
                    }
                }
            }
        }
    }

    proptest! {
        /// The 3×3 dilation, erosion and reconstruction (sixteen pixels at a time
        /// inside, nine values read directly off the border, clipped at it) give the
        /// clipped neighbourhood's values at every pixel of random maps (sparse to
        /// dense, values up to 65535, random spans touching the image's edges, rows
        /// wide enough for several blocks).
        #[test]
        fn morphology_matches_the_clipped_neighbourhoods(
            w in 1usize..70, h in 1usize..20, seed in any::<u64>(), fill in 0u64..10,
        ) {
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let n = w * h;
            let map = |rnd: &mut dyn FnMut() -> u64| -> Vec<u16> {
                (0..n).map(|_| if rnd() % 10 < fill {
                    match rnd() % 4 { 0 => u16::MAX, 1 => 1, _ => (rnd() % 65535) as u16 + 1 }
                } else { 0 }).collect()
            };
            let a = map(&mut rnd);
            let (r0, r1) = ((rnd() % h as u64) as usize, h - (rnd() % h as u64) as usize);
            let cols: Vec<(usize, usize)> = (0..h).map(|_| {
                let x0 = (rnd() % w as u64) as usize;
                (x0, x0 + (rnd() % (w - x0) as u64 + 1) as usize)
            }).collect();
            let over = Spans { rows: (r0.min(r1), r1.max(r0)), cols: &cols };
            let mut out = vec![7u16; n];
            dilate(&a, &mut out, w, h, over);
            for y in over.rows.0..over.rows.1 {
                for x in cols[y].0..cols[y].1 {
                    prop_assert_eq!(out[y * w + x], dilate_at(&a, w, h, x, y));
                }
            }
            erode(&a, &mut out, w, h, over);
            for y in over.rows.0..over.rows.1 {
                for x in cols[y].0..cols[y].1 {
                    prop_assert_eq!(out[y * w + x], erode_at(&a, w, h, x, y));
                }
            }
            let e = map(&mut rnd);
            reconstruct(&e, &a, &mut out, w, h, over);
            for y in over.rows.0..over.rows.1 {
                for x in cols[y].0..cols[y].1 {
                    prop_assert_eq!(out[y * w + x], reconstruct_at(&e, &a, w, h, x, y));
                }
            }
        }
    }

    proptest! {
        /// The eight-pixel RGB-to-gray row gives the plain loop's values bit for
        /// bit, at every length (the tail taken one pixel at a time).
        #[test]
        fn gray_rows_match_the_plain_loop(rgb in proptest::collection::vec(any::<u8>(), 0..300)) {
            let n = rgb.len() / 3;
            let (mut a, mut b) = (vec![0.0f32; n], vec![0.0f32; n]);
            gray_rgb_row(&rgb, &mut a);
            gray_rgb_row_plain(&rgb, &mut b);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&a), bits(&b));
        }
    }

    proptest! {
        #[test]
        fn pixel_rounding_matches_round_then_range(bits in any::<u32>(), near in -3.0f32..3.0, k in 0usize..700, n in 1usize..5000) {
            // Any bit pattern (NaN, infinities, huge, tiny), and values about every
            // half-integer up to n (the ties and the floats next to them).
            let x = f32::from_bits(bits);
            prop_assert_eq!(pixel_of(x, n), pixel_of_reference(x, n));
            let t = k as f32 + 0.5 + near;
            for y in [t, -t, f32::from_bits(t.to_bits() + 1), f32::from_bits(t.to_bits() - 1)] {
                prop_assert_eq!(pixel_of(y, n), pixel_of_reference(y, n), "{} of {}", y, n);
            }
        }
    }

    #[test]
    fn pixel_rounding_at_the_ties() {
        for n in [1usize, 2, 204, 640] {
            for k in -2i32..=(n as i32 + 2) {
                let tie = k as f32 - 0.5;
                for x in [
                    tie,
                    f32::from_bits(tie.to_bits().wrapping_sub(1)),
                    f32::from_bits(tie.to_bits() + 1),
                    k as f32,
                    -0.0,
                    0.0,
                ] {
                    assert_eq!(pixel_of(x, n), pixel_of_reference(x, n), "{x} of {n}");
                }
            }
        }
        for x in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            f32::MIN,
        ] {
            assert_eq!(pixel_of(x, 640), None);
        }
    }

    #[test]
    fn gray_images_from_every_kind_of_intensity() {
        let (w, h) = (4usize, 3usize);
        let mut fg = Foreground::new(
            w,
            h,
            crate::camera::Projection::pinhole(300.0, w as f32 / 2.0, h as f32 / 2.0),
        );
        fg.depth_m[5] = 2.0;
        let roi = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        let mut out = vec![0.0f32; w * h];
        let mut s16 = None;
        let g8: Vec<u8> = (0..12).map(|i| (i * 20) as u8).collect();
        assert_eq!(
            gray_into(
                Some(Intensity::Gray8(&g8)),
                &fg,
                roi,
                &mut s16,
                0.0,
                &mut out
            ),
            FlowSource::Gray8
        );
        assert!((out[3] - 60.0 / 255.0).abs() < 1e-6);
        let rgb: Vec<u8> = (0..36).map(|i| if i % 3 == 0 { 255 } else { 0 }).collect();
        assert_eq!(
            gray_into(
                Some(Intensity::Rgb8(&rgb)),
                &fg,
                roi,
                &mut s16,
                0.0,
                &mut out
            ),
            FlowSource::Rgb8
        );
        assert!((out[7] - 0.299).abs() < 1e-6);
        // 16-bit: scaled by the first frame's brightest pixel, then kept.
        let a: Vec<u16> = (0..12).map(|i| 1000 * i as u16).collect();
        assert_eq!(
            gray_into(
                Some(Intensity::Gray16(&a)),
                &fg,
                roi,
                &mut s16,
                0.0,
                &mut out
            ),
            FlowSource::Gray16
        );
        assert!((out[11] - 1.0).abs() < 1e-6 && (out[5] - 5.0 / 11.0).abs() < 1e-6);
        let b: Vec<u16> = a.iter().map(|v| v / 2).collect();
        gray_into(
            Some(Intensity::Gray16(&b)),
            &fg,
            roi,
            &mut s16,
            0.0,
            &mut out,
        );
        assert!(
            (out[11] - 0.5).abs() < 1e-3,
            "the scale must stay that of the first frame"
        );
        // No intensity: the depth.
        assert_eq!(
            gray_into(None, &fg, roi, &mut s16, 0.0, &mut out),
            FlowSource::Depth
        );
        assert_eq!(out[5], 0.5);
        assert_eq!(out[0], 1.0);
    }

    #[test]
    fn a_map_stays_put_without_motion_and_follows_a_translation() {
        let (w, h) = (40, 30);
        let mut maps = SegmentMaps::new(w, h);
        let mut fg = Foreground::new(
            w,
            h,
            crate::camera::Projection::pinhole(300.0, w as f32 / 2.0, h as f32 / 2.0),
        );
        for d in fg.depth_m.iter_mut() {
            *d = 2.0;
        }
        // A 10×6 block of map values.
        {
            let m = &mut maps.maps[1];
            for y in 10..16 {
                for x in 10..20 {
                    m.values[y * w + x] = 1 + (x as u16) * 10;
                }
            }
            m.bbox = Roi {
                x0: 10,
                y0: 10,
                x1: 20,
                y1: 16,
            };
            m.valid = true;
        }
        let before = maps.maps[1].values.clone();
        let mut flow = Flow::new(w, h);
        maps.propagate(1, &flow, &fg);
        assert_eq!(maps.maps[1].values, before, "zero flow must leave the map");
        assert_eq!(
            maps.maps[1].bbox,
            Roi {
                x0: 10,
                y0: 10,
                x1: 20,
                y1: 16
            }
        );
        // Three pixels right, one down.
        flow.u.fill(3.2);
        flow.v.fill(0.9);
        maps.propagate(1, &flow, &fg);
        assert_eq!(
            maps.maps[1].bbox,
            Roi {
                x0: 13,
                y0: 11,
                x1: 23,
                y1: 17
            }
        );
        assert_eq!(maps.maps[1].values[11 * w + 13], before[10 * w + 10]);
        assert_eq!(maps.maps[1].pixels(w), 60);
        // Only foreground survives.
        for x in 0..w {
            fg.depth_m[12 * w + x] = 0.0;
        }
        flow.u.fill(0.0);
        flow.v.fill(0.0);
        maps.propagate(1, &flow, &fg);
        assert!((0..w).all(|x| maps.maps[1].values[12 * w + x] == 0));
        assert!(maps.tmp.iter().all(|&v| v == 0));
        assert!(maps.tmp2.iter().all(|&v| v == 0));
    }

    /// A 30×20 flat body at 2 m, a 3 cm-nearer vertical "forearm" strip over
    /// columns 12..16 from row 2 to row 17, joined at its top (rows 0..2, the
    /// root) and touching the body along its sides; the graph of Eq. 1 over it.
    fn scene() -> (Foreground, Graph, SegmentMaps, crate::camera::Projection) {
        use crate::graph::{build_graph, GraphConfig};
        let (w, h) = (30usize, 20usize);
        let k = crate::camera::Intrinsics {
            width: w as u32,
            height: h as u32,
            fx: 300.0,
            fy: 300.0,
            cx: 14.5,
            cy: 9.5,
            depth_unit_m: 0.001,
            fps: 30.0,
        };
        let proj = k.projection();
        let mut fg = Foreground::new(w, h, proj);
        for y in 0..h {
            for x in 0..w {
                let arm = (12..16).contains(&x) && y >= 2 && y < 18;
                let z = if arm { 1.97 } else { 2.0 };
                let i = y * w + x;
                if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
                    continue; // the image border is never foreground
                }
                fg.depth_m[i] = z;
            }
        }
        fg.roi = Roi {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        };
        fg.count = w * h;
        let mut g = Graph::new(w, h);
        build_graph(&GraphConfig::default(), &fg, 1.0 / 300.0, &mut g);
        let mut maps = SegmentMaps::new(w, h);
        {
            let m = &mut maps.maps[0];
            for y in 1..18 {
                for x in 12..16 {
                    // 1 + 20 mm per row beyond the root.
                    m.values[y * w + x] = 1 + 10 * y as u16 * 2;
                }
            }
            m.bbox = Roi {
                x0: 12,
                y0: 1,
                x1: 16,
                y1: 18,
            };
            m.valid = true;
        }
        (fg, g, maps, proj)
    }

    /// A row of pixels at 2 m broken by a 3-pixel hole that a bridge spans, and a
    /// pixel hanging below the left part: the map built from the right end holds
    /// its own part and the tip's path beyond τ across the bridge, not the pixel
    /// off the path nor anything within τ.
    #[test]
    fn a_map_holds_its_tips_path_across_a_bridge() {
        use crate::geodesic::{geodesic_grid, RadixHeap};
        use crate::graph::{build_graph, GraphConfig};
        let (w, h) = (24usize, 4usize);
        let k = crate::camera::Intrinsics {
            width: w as u32,
            height: h as u32,
            fx: 300.0,
            fy: 300.0,
            cx: 11.5,
            cy: 1.5,
            depth_unit_m: 0.001,
            fps: 30.0,
        };
        let proj = k.projection();
        let mut fg = Foreground::new(w, h, proj);
        let on = |x: usize, y: usize| {
            y == 1 && (1..11).contains(&x) || y == 1 && (14..21).contains(&x) || (x, y) == (6, 2)
        };
        for y in 0..h {
            for x in 0..w {
                if on(x, y) {
                    let i = y * w + x;
                    fg.depth_m[i] = 2.0;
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
        build_graph(&GraphConfig::default(), &fg, 1.0 / 300.0, &mut g);
        assert!(g.add_bridge(w + 10, w + 14, 0.03));
        let mut heap = RadixHeap::new(w * h);
        let mut geo = GeodesicMap::new(w * h);
        geodesic_grid(&g, w + 1, &mut heap, &mut geo);
        let tau = geo.dist[w + 4];
        let mut maps = SegmentMaps::new(w, h);
        maps.build(0, &g, &geo, (w + 20) as u32, tau);
        let m = &maps.maps[0];
        for x in 0..w {
            let inside = m.values[w + x] != 0;
            let want = on(x, 1) && geo.dist[w + x] > tau;
            assert_eq!(inside, want, "column {x}");
        }
        assert!(geo.dist[2 * w + 6] > tau && m.values[2 * w + 6] == 0);
        assert_eq!((m.bbox.x0, m.bbox.x1), (5, 21));
    }

    #[test]
    fn tip_is_the_distal_band_of_the_map() {
        let (fg, _, maps, _) = scene();
        let w = fg.width;
        // Values 1 + 20 mm per row: a 20 mm band holds rows 16 and 17.
        let (node, p) = maps.tip(0, &fg, 20).expect("a map");
        let (x, y) = (node as usize % w, node as usize / w);
        assert!((12..16).contains(&x) && (16..18).contains(&y), "({x}, {y})");
        let mut mean = [0.0f32; 3];
        for y in 16..18 {
            for x in 12..16 {
                let q = fg.point(y * w + x);
                for c in 0..3 {
                    mean[c] += q[c] / 8.0;
                }
            }
        }
        for c in 0..3 {
            assert!((p[c] - mean[c]).abs() < 1e-5, "{p:?} vs {mean:?}");
        }
        // Map pixels off the foreground do not count; an empty map has no tip.
        let mut fg2 = fg.clone();
        for x in 12..16 {
            fg2.depth_m[17 * w + x] = 0.0;
        }
        let (_, p2) = maps.tip(0, &fg2, 20).unwrap();
        assert!((p2[1] - fg.point(16 * w + 13)[1]).abs() < 1e-5);
        assert!(maps.tip(1, &fg, 20).is_none());
    }

    #[test]
    fn cut_frees_the_limb_but_keeps_its_root() {
        let (fg, mut g, maps, _) = scene();
        let w = fg.width;
        let n = w * fg.height;
        let mut heap = crate::geodesic::RadixHeap::new(n);
        let mut geo = GeodesicMap::new(n);
        let centre = 18 * w + 2; // lower left of the body
        let tip = 17 * w + 13;
        crate::geodesic::geodesic_grid(&g, centre, &mut heap, &mut geo);
        let before = geo.dist[tip];
        let cut = maps.cut(0, &mut g, 0.1);
        assert!(cut > 0);
        // Beside the strip's lower part every edge to the body is gone...
        for y in 8..18 {
            assert_eq!(g.weights[y * w + 12][3], crate::graph::NO_EDGE, "row {y}");
            assert_eq!(g.weights[y * w + 11][4], crate::graph::NO_EDGE, "row {y}");
        }
        // ... near the root (values within 10 cm) they stay.
        assert_ne!(g.weights[2 * w + 12][3], crate::graph::NO_EDGE);
        // The floods' edge masks lose the cut edges too.
        for i in 0..n {
            if fg.is_fg(i) {
                assert_eq!(
                    g.mask(i),
                    crate::graph::edge_mask(&g.weights[i]),
                    "pixel {i}"
                );
            }
        }
        crate::geodesic::geodesic_grid(&g, centre, &mut heap, &mut geo);
        let after = geo.dist[tip];
        assert!(after.is_finite(), "the limb must stay joined at its root");
        // Now the tip is reached over the root: up the body, down the strip.
        assert!(after > before + 0.05, "before {before}, after {after}");
    }

    #[test]
    fn bridges_join_the_body_a_cut_limb_divides() {
        let (fg, mut g, mut maps, proj) = scene();
        let w = fg.width;
        let n = w * fg.height;
        // A strip over the whole height, with no root: cutting it parts the body.
        {
            let m = &mut maps.maps[0];
            for y in 1..fg.height - 1 {
                for x in 12..16 {
                    m.values[y * w + x] = 500;
                }
            }
            m.bbox = Roi {
                x0: 12,
                y0: 1,
                x1: 16,
                y1: fg.height - 1,
            };
        }
        maps.cut(0, &mut g, 0.1);
        let mut heap = crate::geodesic::RadixHeap::new(n);
        let mut geo = GeodesicMap::new(n);
        let (left, right) = (10 * w + 5, 10 * w + 25);
        crate::geodesic::geodesic_grid(&g, left, &mut heap, &mut geo);
        assert!(!geo.dist[right].is_finite());
        let added = maps.bridge([true, false, false, false], &mut g, &fg, proj.inv_fx, 0.25);
        assert!(added >= fg.height - 2, "{added} bridges");
        crate::geodesic::geodesic_grid(&g, left, &mut heap, &mut geo);
        let straight = {
            let (a, b) = (fg.point(left), fg.point(right));
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        assert!(geo.dist[right].is_finite());
        assert!(
            geo.dist[right] < 1.05 * straight,
            "{} vs {straight}",
            geo.dist[right]
        );
        // The strip itself stays cut off; bridges only join what lies behind it.
        assert!(!geo.dist[10 * w + 13].is_finite());
        g.clear_bridges();
        crate::geodesic::geodesic_grid(&g, left, &mut heap, &mut geo);
        assert!(!geo.dist[right].is_finite());
    }

    #[test]
    fn root_gap_tells_a_limb_on_its_root_from_one_hanging_elsewhere() {
        let (fg, g, mut maps, _) = scene();
        let w = fg.width;
        let n = w * fg.height;
        let mut heap = crate::geodesic::RadixHeap::new(n);
        let mut geo = GeodesicMap::new(n);
        crate::geodesic::geodesic_grid(&g, 18 * w + 2, &mut heap, &mut geo);
        let tip = 17 * w + 13;
        let tau = 0.5 * geo.dist[tip];
        let gap = maps.root_gap(&g, &geo, tip as u32, tau);
        assert!(gap >= 0.0 && gap < 0.02, "gap {gap}");
        assert!(maps.tmp2.iter().all(|&v| v == 0));
        assert_eq!(
            maps.root_gap(&g, &geo, tip as u32, geo.dist[tip] + 1.0),
            f32::INFINITY
        );
    }

    #[test]
    fn extend_adds_the_rest_of_the_limb_but_not_the_body_behind() {
        let (fg, g, mut maps, _) = scene();
        let w = fg.width;
        // Carried too short: only rows 1..10 of the strip (rows 2..18 are nearer).
        let full = maps.maps[0].values[17 * w + 13];
        for y in 10..18 {
            for x in 12..16 {
                maps.maps[0].values[y * w + x] = 0;
            }
        }
        maps.maps[0].bbox = Roi {
            x0: 12,
            y0: 1,
            x1: 16,
            y1: 10,
        };
        let added = maps.extend(0, &g, &fg, full, 0.025);
        let m = &maps.maps[0];
        for y in 10..18 {
            for x in 12..16 {
                assert_ne!(m.values[y * w + x], 0, "strip pixel ({x}, {y}) not added");
                assert!(m.values[y * w + x] <= full);
            }
        }
        for y in 0..fg.height {
            for x in (0..12).chain(16..w) {
                assert_eq!(m.values[y * w + x], 0, "body pixel ({x}, {y}) taken");
            }
        }
        assert_eq!(added, 8 * 4);
        assert_eq!(
            m.bbox,
            Roi {
                x0: 12,
                y0: 1,
                x1: 16,
                y1: 18
            }
        );
        // A full-length map is left alone.
        assert_eq!(maps.extend(0, &g, &fg, full, 0.025), 0);
    }
}
