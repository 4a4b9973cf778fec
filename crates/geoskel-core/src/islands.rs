//! Islands: parts of the person the graph of Eq. 1 leaves unconnected, joined back
//! by their shortest 3D gap.
//!
//! A limb pointing at the camera is seen end-on: its sides are nearly parallel to
//! the viewing rays, neighbouring pixels there lie farther apart than δ, and the
//! graph loses every edge between the limb and the body. Forearms raised across the
//! face cut off the head, both forearms and the hands that way; a fist punched
//! toward the camera becomes a disc of its own. Dijkstra from the body centre then
//! never reaches them and they can give no landmark.
//!
//! After the first Dijkstra, every unreached part of the foreground (a connected
//! component of the graph) of a useful size is joined to the reached pixels by one
//! bridge ([`Graph::add_bridge`]): the pair of border pixels, one on the island and
//! one reached, nearest to each other in 3D, if nearer than a limit. A body is one
//! connected object, so its parts come back at the place where they are attached as
//! well as the camera shows it. Islands reached only through other islands are
//! joined in later rounds.

use crate::geodesic::GeodesicMap;
use crate::graph::{Graph, GraphConfig, NO_BRIDGE};
use crate::moments::{self, Moments};
use crate::preprocess::{Foreground, Roi};

/// Reusable buffers of [`Islands::bridge`], sized for one image.
#[derive(Debug, Clone)]
pub struct Islands {
    /// Per pixel: 0, or the round-stamped label of the island holding it.
    label: Vec<u32>,
    stamp: u32,
    stack: crate::buf::Buf<u32>,
    /// Border pixels of the island being measured.
    border: crate::buf::Buf<u32>,
    /// Reached pixels with a missing edge (the reached set's border) in the search
    /// window.
    targets: crate::buf::Buf<u32>,
    /// The targets' 3D points, in the same order (computed once per join, not by
    /// every border pixel that looks at a target).
    target_points: crate::buf::Buf<[f32; 3]>,
    /// Per image row of the search window: the first of its targets (one more at
    /// the window's end).
    row_start: Vec<u32>,
    /// The image rows that hold targets, in order.
    rows_held: crate::buf::Buf<u32>,
    /// [`ray_max`] of the targets.
    ray_max: f32,
    /// Per island border pixel: its nearest reached pixel and the squared distance.
    pairs: crate::buf::Buf<(u32, u32, f32)>,
    /// Bridges added by the last call.
    pub added: usize,
    /// The join rule of the island being joined as a limb's piece, if elongated.
    axis: Option<PieceAxis>,
    /// (1 / fx, 1 / fy) of the call.
    inv_f: (f32, f32),
    /// Each island pixel's nearest target by the plain scan of every target within
    /// reach ([`Search::nearest_scan`]) instead of the pruned search, the targets
    /// by testing every pixel of the window in one, and the scan for islands to
    /// its end; for tests.
    pub(crate) plain: bool,
}

/// An elongated island joined back to its limb: its centroid and main axis, how
/// much a target's distance from that line counts against it, and how far in front
/// of the island a target may lie (see [`GraphConfig::island_limb_axis_weight`]).
#[derive(Debug, Clone, Copy)]
struct PieceAxis {
    centre: [f32; 3],
    dir: [f32; 3],
    weight: f32,
    front_m: f32,
}

impl Islands {
    /// Buffers for `width × height` images.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        Islands {
            label: vec![0; n],
            stamp: 0,
            stack: crate::buf::Buf::with_capacity(n),
            border: crate::buf::Buf::with_capacity(n),
            targets: crate::buf::Buf::with_capacity(n),
            target_points: crate::buf::Buf::with_capacity(n),
            pairs: crate::buf::Buf::with_capacity(n),
            row_start: vec![0; height + 1],
            rows_held: crate::buf::Buf::with_capacity(height),
            ray_max: 1.0,
            added: 0,
            axis: None,
            inv_f: (0.0, 0.0),
            plain: false,
        }
    }

    /// Joins each unreached island of at least `config.island_min_area_m2` (its
    /// surface as the camera sees it) to the pixels `map` reached, by the shortest
    /// 3D bridges of at most `config.island_max_gap_m` between their borders (see
    /// [`GraphConfig`]). Returns the number of bridges added; the caller brings the
    /// distances up to date when it is not zero
    /// ([`crate::geodesic::geodesic_update`]).
    ///
    /// `inv_f` is (1 / fx, 1 / fy). Deterministic: islands in scan order, ties to the
    /// first pair found.
    pub fn bridge(
        &mut self,
        graph: &mut Graph,
        fg: &Foreground,
        map: &GeodesicMap,
        inv_f: (f32, f32),
        config: &GraphConfig,
    ) -> usize {
        self.bridge_hinted(graph, fg, map, inv_f, config, [None; 4])
    }

    /// [`Islands::bridge`] with the limbs' last maps as hints (per pixel, non-zero
    /// where the limb was; [`crate::occlusion::SegmentMaps`]): an island at least
    /// half inside one limb's map is joined to the reached pixels inside that map
    /// and no other limb's, at its nearest gap only (one attachment, no slack line),
    /// where one lies within the gap; by the rule above otherwise. Such an island
    /// is joined from `config.island_limb_min_area_m2` up. A forearm
    /// passing in front of the other one cuts the hand behind off its own forearm;
    /// the nearest gap in 3D is then to the forearm in front, and the hand would
    /// come back as the other arm's.
    pub fn bridge_hinted(
        &mut self,
        graph: &mut Graph,
        fg: &Foreground,
        map: &GeodesicMap,
        inv_f: (f32, f32),
        config: &GraphConfig,
        hints: [Option<&[u16]>; 4],
    ) -> usize {
        let (min_area_m2, max_gap_m) = (config.island_min_area_m2, config.island_max_gap_m);
        let (slack_m, attachments) = (config.island_slack_m, config.island_attachments);
        self.added = 0;
        let roi = graph.roi;
        if roi.is_empty() || map.settled == 0 || !(max_gap_m > 0.0) {
            return 0;
        }
        let w = fg.width;
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.label.fill(0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        self.inv_f = inv_f;
        let cols = crate::pixel::Columns::new(w);
        let pixel_area = inv_f.0 * inv_f.1;
        let inv_pitch = inv_f.0.max(inv_f.1);
        // The unreached foreground pixels (every island's pixels are among them,
        // each in one island): once that many have been flooded, no island is
        // left further on and the scan stops (the plain path scans on).
        let unreached = fg.count.saturating_sub(map.settled);
        let mut found = 0usize;
        'scan: for y in roi.y0..roi.y1 {
            let row = y * w;
            let mut x = roi.x0;
            while x < roi.x1 {
                if found >= unreached && !self.plain {
                    break 'scan;
                }
                // Sixteen pixels at a time while none is unreached foreground.
                let end = (x + 16).min(roi.x1);
                let (z, d) = (
                    &fg.depth_m[row + x..row + end],
                    &map.dist[row + x..row + end],
                );
                let unreached = |o: bool, (&z, &d): (&f32, &f32)| o | ((z > 0.0) & !d.is_finite());
                let open = match (<&[f32; 16]>::try_from(z), <&[f32; 16]>::try_from(d)) {
                    // (Whole blocks of a known length: one vector loop.)
                    (Ok(z), Ok(d)) => z.iter().zip(d).fold(false, unreached),
                    _ => z.iter().zip(d).fold(false, unreached),
                };
                if !open {
                    x = end;
                    continue;
                }
                for x in x..end {
                    let s = row + x;
                    if !fg.is_fg(s) || map.dist[s].is_finite() || self.label[s] == stamp {
                        continue;
                    }
                    // One island: flood over the graph's edges.
                    self.stack.clear();
                    self.border.clear();
                    self.stack.push(s as u32);
                    self.label[s] = stamp;
                    let mut area = 0.0f32;
                    let mut zmin = f32::INFINITY;
                    let mut bbox = Roi {
                        x0: x,
                        y0: y,
                        x1: x + 1,
                        y1: y + 1,
                    };
                    let mut head = 0;
                    let mut inside = [0usize; 4];
                    let hinting = hints.iter().any(|h| h.is_some());
                    let mut moments = Moments::default();
                    while head < self.stack.len() {
                        let p = self.stack[head] as usize;
                        head += 1;
                        for (c, h) in inside.iter_mut().zip(&hints) {
                            if let Some(h) = h {
                                *c += (h[p] != 0) as usize;
                            }
                        }
                        let z = fg.depth_m[p];
                        let (px, py) = cols.xy(p);
                        if hinting {
                            let q = fg.point_at(px, py);
                            moments.add([q[0] as f64, q[1] as f64, q[2] as f64]);
                        }
                        area += z * z * pixel_area;
                        zmin = zmin.min(z);
                        bbox.x0 = bbox.x0.min(px);
                        bbox.x1 = bbox.x1.max(px + 1);
                        bbox.y0 = bbox.y0.min(py);
                        bbox.y1 = bbox.y1.max(py + 1);
                        let edges = graph.mask(p);
                        let open = edges != 0xFF;
                        // (The eight directions written out: constant bits and offsets.)
                        let (label, stack, offsets) =
                            (&mut self.label, &mut self.stack, graph.offsets);
                        crate::graph::each_direction(|k: usize| {
                            if edges & (1 << k) == 0 {
                                return;
                            }
                            let q = (p as isize + offsets[k]) as usize;
                            if label[q] != stamp {
                                label[q] = stamp;
                                stack.push(q as u32);
                            }
                        });
                        let mut b = graph.bridge_head[p];
                        while b != NO_BRIDGE {
                            let br = graph.bridges[b as usize];
                            let q = br.to as usize;
                            if self.label[q] != stamp && !map.dist[q].is_finite() {
                                self.label[q] = stamp;
                                self.stack.push(q as u32);
                            }
                            b = br.next;
                        }
                        if open {
                            self.border.push(p as u32);
                        }
                    }
                    // The limb holding most of the island, if it holds half of it (a
                    // piece of a limb known from the last frame may be smaller).
                    let pixels = self.stack.len();
                    found += pixels;
                    let hint = (0..4)
                        .filter(|&k| 2 * inside[k] >= pixels && inside[k] > 0)
                        .max_by_key(|&k| (inside[k], usize::MAX - k));
                    let least = if hint.is_some() {
                        config.island_limb_min_area_m2
                    } else {
                        min_area_m2
                    };
                    if area < least || self.border.is_empty() {
                        continue;
                    }
                    let reach = (max_gap_m / (zmin * inv_pitch).max(1e-6)).min(256.0) as usize + 1;
                    let window = bbox.expanded(reach, fg.width, fg.height).intersection(&roi);
                    let gaps = (max_gap_m, slack_m, attachments);
                    let mut joined = 0;
                    if let Some(k) = hint {
                        let weight = config.island_limb_axis_weight;
                        self.axis = (weight > 0.0).then(|| island_axis(&moments)).flatten().map(
                            |(centre, dir)| PieceAxis {
                                centre,
                                dir,
                                weight,
                                front_m: config.island_limb_front_margin_m,
                            },
                        );
                        joined = self.join(graph, fg, map, window, reach, gaps, Some((k, &hints)));
                        self.axis = None;
                    }
                    if joined == 0 {
                        joined = self.join(graph, fg, map, window, reach, gaps, None);
                    }
                    if joined == usize::MAX {
                        return self.added;
                    }
                }
                x = end;
            }
        }
        self.added
    }

    /// The targets of a join in `window`: the reached pixels with a missing edge
    /// (the reached set's border), with `only` those inside its limb's map and
    /// outside the others'; in row order, with where each row starts and the rows
    /// holding any.
    fn gather_targets(
        &mut self,
        graph: &Graph,
        fg: &Foreground,
        map: &GeodesicMap,
        window: Roi,
        only: Option<(usize, &[Option<&[u16]>; 4])>,
    ) {
        let w = fg.width;
        self.targets.clear();
        self.rows_held.clear();
        let hinted = |q: usize| {
            only.is_none_or(|(k, hs)| {
                hs.iter().enumerate().all(|(j, h)| match h {
                    Some(h) => (h[q] != 0) == (j == k),
                    None => true,
                })
            })
        };
        let target = |q: usize| graph.mask(q) != 0xFF && hinted(q);
        #[cfg(target_arch = "x86_64")]
        let lanes = std::arch::is_x86_feature_detected!("avx2");
        for y in window.y0..window.y1 {
            let start = self.targets.len();
            self.row_start[y] = start as u32;
            // The reached foreground pixels first, eight at a time (their depths
            // and distances only), then the edges of those alone.
            // (The plain path: every pixel's test in one, as the reference.)
            let (a, b) = (y * w + window.x0, y * w + window.x1);
            if self.plain {
                for q in a..b {
                    if fg.is_fg(q) && map.dist[q].is_finite() && target(q) {
                        self.targets.push(q as u32);
                    }
                }
            } else {
                // Only the row's span of depth: no foreground outside it.
                let (sa, sb) = fg.row_span(y);
                let (xa, xb) = (sa.max(window.x0), sb.min(window.x1).max(sa.max(window.x0)));
                let (a, b) = (y * w + xa, y * w + xb);
                let (z, d) = (&fg.depth_m[a..b], &map.dist[a..b]);
                // With AVX2, whole chunks' edge masks in the same test: the targets
                // are few among the reached pixels.
                let mut from = 0;
                #[cfg(target_arch = "x86_64")]
                if lanes {
                    let m8 = &graph.masks()[a..b];
                    while from + 8 <= z.len() {
                        // SAFETY: AVX2 (checked above); the three slices hold 8
                        // values from `from` on (the loop's condition, equal lengths).
                        let mut m = unsafe {
                            open_reached8(
                                z.as_ptr().add(from),
                                d.as_ptr().add(from),
                                m8.as_ptr().add(from),
                            )
                        };
                        while m != 0 {
                            let q = a + from + m.trailing_zeros() as usize;
                            m &= m - 1;
                            if hinted(q) {
                                self.targets.push(q as u32);
                            }
                        }
                        from += 8;
                    }
                }
                for (c, (z, d)) in z[from..].chunks(8).zip(d[from..].chunks(8)).enumerate() {
                    let mut m = reached_mask(z, d);
                    while m != 0 {
                        let q = a + from + 8 * c + m.trailing_zeros() as usize;
                        m &= m - 1;
                        if target(q) {
                            self.targets.push(q as u32);
                        }
                    }
                }
            }
            if self.targets.len() > start {
                self.rows_held.push(y as u32);
            }
        }
        self.row_start[window.y1] = self.targets.len() as u32;
        self.target_points.clear();
        for &y in self.rows_held.iter() {
            let y = y as usize;
            let row = &self.targets[self.row_start[y] as usize..self.row_start[y + 1] as usize];
            for &q in row {
                self.target_points.push(fg.point_at(q as usize - y * w, y));
            }
        }
        self.ray_max = ray_max(&self.target_points);
    }

    /// Bridges the current island (its border in `self.border`) to the reached
    /// border pixels in `window`. Each island border pixel is paired with its
    /// nearest reached pixel (within `max_gap_m`); nearest pairs first, a pair
    /// starts an attachment unless it lies within [`ANCHOR_APART_M`] of one (at most
    /// `max_attachments`, at most [`MAX_ANCHORS`]), and is bridged if within
    /// `slack_m` of its attachment's gap — or of the first one's once no more can be
    /// started (at most [`MAX_PER_ISLAND`] bridges). A part attached along a line
    /// (an elbow over its shoulder) comes back along it (crossed forearms at both
    /// elbows with two attachments); a part hanging in front of the body elsewhere
    /// (30 cm before the chest) is not joined there.
    /// With `only` (a limb and every limb's map), the targets are the reached pixels
    /// inside that limb's map and outside the others', and no bridge is made away
    /// from the attachments.
    /// Returns the number of bridges added, `usize::MAX` when the graph's bridges
    /// are full.
    #[allow(clippy::too_many_arguments)]
    fn join(
        &mut self,
        graph: &mut Graph,
        fg: &Foreground,
        map: &GeodesicMap,
        window: Roi,
        reach: usize,
        (max_gap_m, slack_m, max_attachments): (f32, f32, usize),
        only: Option<(usize, &[Option<&[u16]>; 4])>,
    ) -> usize {
        let max_attachments = max_attachments.clamp(1, MAX_ANCHORS);
        let axis = self.axis;
        self.gather_targets(graph, fg, map, window, only);
        if self.targets.is_empty() {
            return 0;
        }
        self.pairs.clear();
        let limit2 = max_gap_m * max_gap_m;
        let search = Search {
            fg,
            cols: crate::pixel::Columns::new(fg.width),
            targets: &self.targets,
            points: &self.target_points,
            row_start: &self.row_start,
            rows_held: &self.rows_held,
            window,
            reach,
            limit2,
            axis,
            inv_f: self.inv_f,
            ray_max: self.ray_max,
        };
        // With one attachment, no pair costlier than the nearest pair's gap plus the
        // slack is ever bridged (see below): each search after the first pair found
        // looks only below that bound from the nearest pair so far (a little above,
        // for rounding), and finds the same nearest target where it is below it.
        let capped = max_attachments == 1 && !self.plain;
        let mut cap2 = f32::INFINITY;
        for &a in &self.border {
            let best = if self.plain {
                search.nearest_scan(a as usize)
            } else {
                search.nearest(a as usize, cap2)
            };
            if let Some((b, d2)) = best {
                self.pairs.push((a, b, d2));
                if capped {
                    let cap = (d2.sqrt() + slack_m) * 1.0001 + 1e-6;
                    cap2 = cap2.min(cap * cap);
                }
            }
        }
        if self.pairs.is_empty() {
            return 0;
        }
        // Nearest first; each pair joins the attachment whose island-side point is
        // within ANCHOR_APART_M of its own (if within `slack_m` of that attachment's
        // gap), or starts another attachment.
        self.pairs
            .sort_unstable_by(|x, y| x.2.total_cmp(&y.2).then(x.0.cmp(&y.0)));
        let mut anchors: [([f32; 3], f32); MAX_ANCHORS] = [([0.0; 3], 0.0); MAX_ANCHORS];
        let mut n_anchors = 0;
        let mut n = 0;
        let apart2 = ANCHOR_APART_M * ANCHOR_APART_M;
        for &(a, b, d2) in &self.pairs {
            let d = d2.sqrt();
            let pa = fg.point(a as usize);
            let near = anchors[..n_anchors].iter().find(|(p, _)| {
                let e = [pa[0] - p[0], pa[1] - p[1], pa[2] - p[2]];
                e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < apart2
            });
            let take = match near {
                Some(&(_, g)) => d <= g + slack_m,
                None if n_anchors < max_attachments => {
                    anchors[n_anchors] = (pa, d);
                    n_anchors += 1;
                    true
                }
                // No attachment left to start: within the slack of the first.
                // (A piece of a limb joined back to it: at its cut end only.)
                None => only.is_none() && d <= anchors[0].1 + slack_m,
            };
            if take {
                // (Under a piece's axis rule the pairs are ranked by their cost;
                // the bridge weighs the 3D gap.)
                let d = if axis.is_some() {
                    let (p, q) = (fg.point(a as usize), fg.point(b as usize));
                    let e = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
                } else {
                    d
                };
                if !graph.add_bridge(a as usize, b as usize, d) {
                    return usize::MAX;
                }
                self.added += 1;
                n += 1;
                if n == MAX_PER_ISLAND {
                    break;
                }
            }
        }
        n
    }
}

/// Bit `i` set where pixel `i` of up to eight is foreground (`z > 0`) and reached
/// (`d` finite).
#[inline(always)]
fn reached_mask(z: &[f32], d: &[f32]) -> u32 {
    let bit = |i: usize, (&z, &d): (&f32, &f32)| (((z > 0.0) & d.is_finite()) as u32) << i;
    match (<&[f32; 8]>::try_from(z), <&[f32; 8]>::try_from(d)) {
        // (Whole chunks of a known length: one vector loop.)
        (Ok(z), Ok(d)) => z
            .iter()
            .zip(d)
            .enumerate()
            .fold(0, |m, (i, p)| m | bit(i, p)),
        _ => z
            .iter()
            .zip(d)
            .enumerate()
            .fold(0, |m, (i, p)| m | bit(i, p)),
    }
}

/// Bit `i` set where pixel `i` of eight is foreground (`z > 0`), reached (`d`
/// finite) and lacks an edge (mask not `0xFF`): [`reached_mask`] and the edges'
/// test at once.
///
/// # Safety
/// The processor has AVX2; `z`, `d` and `m` point at 8 readable values each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn open_reached8(z: *const f32, d: *const f32, m: *const u8) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: AVX2 and 8 values behind each pointer (the caller's contract).
    unsafe {
        let fg = _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_loadu_ps(z), _mm256_setzero_ps());
        let abs = _mm256_and_ps(
            _mm256_loadu_ps(d),
            _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff)),
        );
        // (|d| < ∞: false for NaN too, as `is_finite`.)
        let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(abs, _mm256_set1_ps(f32::INFINITY));
        let reached = _mm256_movemask_ps(_mm256_and_ps(fg, finite)) as u32;
        let bytes = _mm_loadl_epi64(m as *const __m128i);
        let full = _mm_movemask_epi8(_mm_cmpeq_epi8(bytes, _mm_set1_epi8(-1))) as u32 & 0xFF;
        reached & !full
    }
}

/// The nearest reached target of one island border pixel, for [`Islands::join`].
struct Search<'a> {
    fg: &'a Foreground,
    /// Columns and rows of the image's pixels.
    cols: crate::pixel::Columns,
    /// Targets in row order; `row_start[y]..row_start[y + 1]` those of image row y.
    targets: &'a [u32],
    /// The targets' points, in the same order.
    points: &'a [[f32; 3]],
    row_start: &'a [u32],
    /// The image rows holding targets, in order.
    rows_held: &'a [u32],
    window: Roi,
    /// Targets farther than this many pixels in x or y are not looked at.
    reach: usize,
    limit2: f32,
    axis: Option<PieceAxis>,
    inv_f: (f32, f32),
    /// The largest |ray| = |p| / z over the targets (see [`ray_max`]).
    ray_max: f32,
}

/// The largest `|p| / p.z` over the targets' points: with it, a point `a` lies at
/// least `a.z · |Δ| / ray_max` from any target, `Δ` the two pixels' offset in
/// normalised image coordinates (`(Δx / fx, Δy / fy)`). The distance from `a` to
/// the ray through target `b` is `|a| sin θ`, and `sin θ = |r_a × r_b| / (|r_a|
/// |r_b|)` with `r = (u, v, 1)`, whose cross product has `(Δv, −Δu)` among its
/// components; `|a| = a.z |r_a|`.
fn ray_max(points: &[[f32; 3]]) -> f32 {
    let mut m = 1.0f32;
    for p in points {
        let (u, v) = (p[0] / p[2], p[1] / p[2]);
        m = m.max(1.0 + u * u + v * v);
    }
    m.sqrt()
}

impl Search<'_> {
    /// The pair's cost (squared) from border pixel `pa` to target `b`: the squared
    /// 3D distance, or under a piece's axis rule the squared distance plus the
    /// target's offset from the axis; `None` when `b` may not be joined. `pb`:
    /// `b`'s point.
    #[inline(always)]
    fn cost2(&self, pa: [f32; 3], pb: [f32; 3]) -> Option<f32> {
        let d = [pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]];
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let Some(ax) = self.axis else {
            return (d2 < self.limit2).then_some(d2);
        };
        // A limb's piece: not to what lies in front of it (the forearm that cut it
        // off), and the farther from its own axis, the less (its forearm goes on
        // along it).
        if d2 > self.limit2 || pb[2] < pa[2] - ax.front_m {
            return None;
        }
        let e = [
            pb[0] - ax.centre[0],
            pb[1] - ax.centre[1],
            pb[2] - ax.centre[2],
        ];
        let u = ax.dir;
        let t = e[0] * u[0] + e[1] * u[1] + e[2] * u[2];
        let off = [e[0] - t * u[0], e[1] - t * u[1], e[2] - t * u[2]];
        let perp = (off[0] * off[0] + off[1] * off[1] + off[2] * off[2]).sqrt();
        let cost = d2.sqrt() + ax.weight * perp;
        Some(cost * cost)
    }

    /// The target of least cost from border pixel `a` (ties to the lowest index)
    /// among those within `reach` pixels, and its cost: every one of them looked at.
    fn nearest_scan(&self, a: usize) -> Option<(u32, f32)> {
        let (w, window, reach) = (self.fg.width, self.window, self.reach);
        let (ax, ay) = (a % w, a / w);
        let pa = self.fg.point_at(ax, ay);
        let r0 = ay.saturating_sub(reach).max(window.y0);
        let r1 = (ay + reach + 1).min(window.y1);
        let (xlo, xhi) = (
            ax.saturating_sub(reach).max(window.x0),
            (ax + reach).min(window.x1 - 1),
        );
        let mut best: Option<(u32, f32)> = None;
        for r in r0..r1 {
            let span = self.row_start[r] as usize..self.row_start[r + 1] as usize;
            for (&b, &pb) in self.targets[span.clone()].iter().zip(&self.points[span]) {
                let bx = b as usize % w;
                if bx < xlo {
                    continue;
                }
                if bx > xhi {
                    break;
                }
                if let Some(c) = self.cost2(pa, pb) {
                    if best.is_none_or(|(_, bc)| c < bc) {
                        best = Some((b, c));
                    }
                }
            }
        }
        best
    }

    /// [`Search::nearest_scan`]'s answer, looking only where it can be: rows
    /// outward from the pixel's own and, in each, the columns whose targets may
    /// still beat the best so far by the lower bound of [`ray_max`] (a cost is
    /// never below the 3D distance).
    ///
    /// Targets of cost `cap2` or more need not be found: the answer is the same
    /// where the nearest costs less, else `None` or some target within the limit.
    fn nearest(&self, a: usize, cap2: f32) -> Option<(u32, f32)> {
        let (w, window, reach) = (self.fg.width, self.window, self.reach);
        let (ax, ay) = self.cols.xy(a);
        let pa = self.fg.point_at(ax, ay);
        let (xlo, xhi) = (
            ax.saturating_sub(reach).max(window.x0),
            (ax + reach).min(window.x1 - 1),
        );
        // The bound's scale, a little low for rounding: distance ≥ k · |Δ pixels|
        // along x (y) with k = z / (f ray_max).
        let k = 0.999 * pa[2] / self.ray_max;
        let (kx, ky) = (k * self.inv_f.0, k * self.inv_f.1);
        if !(kx > 0.0 && ky > 0.0) {
            return self.nearest_scan(a);
        }
        // Window rows within reach: those held from `lo`, the pixel's own from
        // `mid`, to `hi`.
        let r_own = ay;
        let r0 = ay.saturating_sub(reach).max(window.y0) as u32;
        let r1 = (ay + reach + 1).min(window.y1) as u32;
        let held = self.rows_held;
        let lo = held.partition_point(|&r| r < r0);
        let mid = held.partition_point(|&r| r < r_own as u32);
        let hi = held.partition_point(|&r| r < r1);
        let mut best: Option<(u32, f32)> = None;
        // Rows below, then above, each outward until no target there can be
        // within the best cost so far.
        let visit = |r: u32, best: &mut Option<(u32, f32)>| -> bool {
            let bound = best
                .map_or(self.limit2, |(_, c)| c.min(self.limit2))
                .min(cap2);
            let ry = ky * (r as f32 - r_own as f32).abs();
            let room = bound - ry * ry;
            if room < 0.0 {
                return false;
            }
            // Columns within room: |Δx| ≤ sqrt(room) / kx.
            let dx = ((room.sqrt() / kx) as usize).saturating_add(1);
            let (x0, x1) = (
                xlo.max(ax.saturating_sub(dx)),
                xhi.min(ax.saturating_add(dx)),
            );
            let (s0, s1) = (
                self.row_start[r as usize] as usize,
                self.row_start[r as usize + 1] as usize,
            );
            let row = &self.targets[s0..s1];
            // (Row r's targets are the pixels r·w + x: columns compared as
            // indices, without a division.)
            let base = r as usize * w;
            let from = row.partition_point(|&b| (b as usize) < base + x0);
            for (&b, &pb) in row[from..].iter().zip(&self.points[s0 + from..s1]) {
                if b as usize > base + x1 {
                    break;
                }
                if let Some(c) = self.cost2(pa, pb) {
                    let better = match *best {
                        None => true,
                        Some((bb, bc)) => c < bc || (c == bc && b < bb),
                    };
                    if better {
                        *best = Some((b, c));
                    }
                }
            }
            true
        };
        for &r in &held[mid..hi] {
            if !visit(r, &mut best) {
                break;
            }
        }
        for &r in held[lo..mid].iter().rev() {
            if !visit(r, &mut best) {
                break;
            }
        }
        best
    }
}

/// The centroid and main axis of an island's points from their moments, when the
/// axis holds most of the spread (an elongated piece).
fn island_axis(m: &Moments) -> Option<([f32; 3], [f32; 3])> {
    let cov = m.covariance();
    let u = moments::principal_axis(&cov, [1.0, 0.7, 0.3])?;
    let c = m.mean();
    (moments::variance_along(&cov, u) > 0.7 * moments::total_variance(&cov)).then(|| {
        (
            [c[0] as f32, c[1] as f32, c[2] as f32],
            [u[0] as f32, u[1] as f32, u[2] as f32],
        )
    })
}

/// Most bridges one island gets.
pub const MAX_PER_ISLAND: usize = 256;

/// Most places an island may be attached at (two elbows of crossed forearms, say).
pub const MAX_ANCHORS: usize = 3;

/// Attachments of one island are at least this far apart on it, metres.
pub const ANCHOR_APART_M: f32 = 0.15;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;
    use crate::geodesic::{geodesic_grid, RadixHeap};
    use crate::graph::build_graph;
    use crate::preprocess::{MedianKernel, Preprocess, PreprocessConfig};

    fn cfg(min_area: f32) -> GraphConfig {
        GraphConfig {
            island_min_area_m2: min_area,
            island_max_gap_m: 0.3,
            island_slack_m: 0.0,
            ..Default::default()
        }
    }

    fn scene(depth: &[u16], w: usize, h: usize) -> (Foreground, Graph, (f32, f32)) {
        let k = Intrinsics {
            width: w as u32,
            height: h as u32,
            fx: 100.0,
            fy: 100.0,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
            depth_unit_m: 0.001,
            fps: 30.0,
        };
        let cfg = PreprocessConfig {
            median: MedianKernel::Off,
            ..Default::default()
        };
        let pre = Preprocess::new(cfg, w, h, 0.001, k.projection(), None);
        let mut fg = Foreground::new(w, h, k.projection());
        pre.run(depth, &mut fg);
        let mut g = Graph::new(w, h);
        build_graph(&GraphConfig::default(), &fg, 0.01, &mut g);
        (fg, g, (0.01, 0.01))
    }

    /// A slab at 2 m with a patch 20 cm in front of it (a fist toward the camera)
    /// and a patch 1.5 m in front (something else): the first is joined by one
    /// bridge at its nearest border pair and then reached; the second is too far.
    #[test]
    fn joins_an_island_by_its_shortest_gap_and_not_a_far_one() {
        let (w, h) = (60, 40);
        let mut depth = vec![2000u16; w * h];
        for y in 10..20 {
            for x in 10..20 {
                depth[y * w + x] = 1800;
            }
            for x in 40..50 {
                depth[y * w + x] = 500;
            }
        }
        let (fg, mut g, inv) = scene(&depth, w, h);
        let mut heap = RadixHeap::new(w * h);
        let mut map = GeodesicMap::new(w * h);
        let src = 30 * w + 5;
        geodesic_grid(&g, src, &mut heap, &mut map);
        assert_eq!(fg.count - map.settled, 200, "both patches are islands");
        let mut isl = Islands::new(w, h);
        let n = isl.bridge(&mut g, &fg, &map, inv, &cfg(0.001));
        assert!((1..=MAX_PER_ISLAND).contains(&n));
        assert_eq!(g.bridge_count(), n);
        // The bridges span the 20 cm gap at the patch's border (slab pixels right
        // beside it, seen almost straight behind).
        for br in &g.bridges {
            assert!(br.weight >= 0.2 && br.weight < 0.21, "{}", br.weight);
        }
        geodesic_grid(&g, src, &mut heap, &mut map);
        assert_eq!(fg.count - map.settled, 100);
        // Same input, same bridge.
        let (fg2, mut g2, _) = scene(&depth, w, h);
        geodesic_grid(&g2, src, &mut heap, &mut map);
        isl.bridge(&mut g2, &fg2, &map, inv, &cfg(0.001));
        assert_eq!(g2.bridges, g.bridges);
    }

    /// The patch of the first test, 20 cm before the slab, with a hole in the slab
    /// to its right (columns 21–25) and a limb's map over the patch and the slab
    /// beyond the hole: joined across the hole (not straight behind, nearer), at
    /// one place; with that stretch in another limb's map too, or the patch alone
    /// in the map, as without the hint.
    #[test]
    fn a_piece_of_a_limb_is_joined_to_that_limb() {
        let (w, h) = (60, 40);
        let mut depth = vec![2000u16; w * h];
        for y in 10..20 {
            for x in 10..20 {
                depth[y * w + x] = 1800;
            }
            for x in 21..26 {
                depth[y * w + x] = 0;
            }
        }
        let mut limb = vec![0u16; w * h];
        for y in 10..20 {
            for x in (10..20).chain(26..32) {
                limb[y * w + x] = 1;
            }
        }
        let mut heap = RadixHeap::new(w * h);
        let mut map = GeodesicMap::new(w * h);
        let mut isl = Islands::new(w, h);
        let src = 30 * w + 5;
        let run = |isl: &mut Islands, map: &mut GeodesicMap, heap: &mut RadixHeap, hints| {
            let (fg, mut g, inv) = scene(&depth, w, h);
            geodesic_grid(&g, src, heap, map);
            assert_eq!(fg.count - map.settled, 100);
            let n = isl.bridge_hinted(&mut g, &fg, map, inv, &cfg(0.001), hints);
            assert!(n > 0);
            g.bridges
        };
        let plain = run(&mut isl, &mut map, &mut heap, [None; 4]);
        assert!(plain.iter().all(|b| b.weight < 0.21));
        let hinted = run(
            &mut isl,
            &mut map,
            &mut heap,
            [None, Some(&limb[..]), None, None],
        );
        assert_ne!(hinted, plain);
        let on_patch = |i: u32| {
            let (x, y) = (i as usize % w, i as usize / w);
            (10..20).contains(&x) && (10..20).contains(&y)
        };
        for b in &hinted {
            let t = if on_patch(b.to) {
                None
            } else {
                Some(b.to as usize)
            };
            if let Some(t) = t {
                assert!(limb[t] != 0 && t % w >= 26, "target ({}, {})", t % w, t / w);
            }
            assert!(b.weight > 0.2, "{}", b.weight);
        }
        // One attachment: every island-side pixel within 15 cm of the nearest.
        let ends: Vec<[f32; 3]> = {
            let (fg, _, _) = scene(&depth, w, h);
            hinted
                .iter()
                .filter(|b| on_patch(b.to))
                .map(|b| fg.point(b.to as usize))
                .collect()
        };
        for p in &ends {
            let d = ((p[0] - ends[0][0]).powi(2) + (p[1] - ends[0][1]).powi(2)).sqrt();
            assert!(d < ANCHOR_APART_M * 2.0, "{d}");
        }
        // The stretch claimed by another limb too: no target, the plain rule.
        let shared = run(
            &mut isl,
            &mut map,
            &mut heap,
            [Some(&limb[..]), Some(&limb[..]), None, None],
        );
        assert_eq!(shared, plain);
        // Only the island in the map: the plain rule.
        let mut own = vec![0u16; w * h];
        for y in 10..20 {
            for x in 10..20 {
                own[y * w + x] = 1;
            }
        }
        let alone = run(
            &mut isl,
            &mut map,
            &mut heap,
            [None, None, Some(&own[..]), None],
        );
        assert_eq!(alone, plain);
    }

    /// A forearm's piece cut off by a gap of 5 pixels (9 cm) from the rest of its
    /// bar, with a block of the body 4 pixels (7 cm) beside it, all at 1.8 m and all
    /// in the limb's map: the axis rule joins the piece across the gap, along its
    /// axis; without it the piece goes to the nearer block.
    #[test]
    fn a_limbs_piece_goes_on_along_its_axis() {
        let (w, h) = (60, 40);
        let mut depth = vec![0u16; w * h];
        let set = |x0: usize, x1: usize, y0: usize, y1: usize, z: u16, d: &mut Vec<u16>| {
            for y in y0..y1 {
                for x in x0..x1 {
                    d[y * w + x] = z;
                }
            }
        };
        set(40, 58, 1, 39, 1800, &mut depth); // the body
        set(30, 40, 18, 22, 1800, &mut depth); // the forearm on it
        set(5, 25, 18, 22, 1800, &mut depth); // the piece cut off
        set(10, 20, 8, 14, 1800, &mut depth); // a block of the body beside it ...
        set(20, 40, 8, 10, 1800, &mut depth); // ... joined to the body
        let limb = vec![1u16; w * h];
        let mut heap = RadixHeap::new(w * h);
        let mut map = GeodesicMap::new(w * h);
        let mut isl = Islands::new(w, h);
        let src = 20 * w + 50;
        let run = |depth: &[u16],
                   c: &GraphConfig,
                   isl: &mut Islands,
                   map: &mut GeodesicMap,
                   heap: &mut RadixHeap| {
            let (fg, mut g, inv) = scene(depth, w, h);
            geodesic_grid(&g, src, heap, map);
            assert_eq!(fg.count - map.settled, 80, "the piece is an island");
            let hints = [Some(&limb[..]), None, None, None];
            assert!(isl.bridge_hinted(&mut g, &fg, map, inv, c, hints) > 0);
            // Where the bridges land, off the piece.
            let mut to: Vec<(usize, usize)> = g
                .bridges
                .iter()
                .map(|b| (b.to as usize % w, b.to as usize / w))
                .filter(|&(x, y)| !((5..25).contains(&x) && (18..22).contains(&y)))
                .collect();
            to.sort_unstable();
            to
        };
        let c = GraphConfig {
            island_slack_m: 0.005,
            ..cfg(0.001)
        };
        let along = run(&depth, &c, &mut isl, &mut map, &mut heap);
        assert!(!along.is_empty());
        assert!(
            along.iter().all(|&(x, y)| x == 30 && (18..22).contains(&y)),
            "{along:?}"
        );
        let off = GraphConfig {
            island_limb_axis_weight: 0.0,
            ..c.clone()
        };
        let beside = run(&depth, &off, &mut isl, &mut map, &mut heap);
        assert!(beside.iter().all(|&(_, y)| y == 13), "{beside:?}");
    }

    /// A bar 15–17 cm in front of a surface that comes nearest it at both ends
    /// (crossed forearms before the shoulders): one attachment joins it at its
    /// nearer end only, two at both.
    #[test]
    fn two_attachments_join_both_ends() {
        let (w, h) = (60, 40);
        let mut depth = vec![0u16; w * h];
        for y in 0..h {
            for x in 0..w {
                let dx = x as f32 - 30.0;
                let slope = if dx < 0.0 { 0.010 } else { 0.0085 };
                depth[y * w + x] = ((1.95 - slope * dx.abs()) * 1000.0) as u16;
            }
        }
        for y in 18..23 {
            for x in 10..51 {
                depth[y * w + x] = 1600;
            }
        }
        let mut heap = RadixHeap::new(w * h);
        let mut map = GeodesicMap::new(w * h);
        let mut isl = Islands::new(w, h);
        let mut sides = Vec::new();
        for att in [1, 2] {
            let (fg, mut g, inv) = scene(&depth, w, h);
            let src = 5 * w + 30;
            geodesic_grid(&g, src, &mut heap, &mut map);
            assert_eq!(fg.count - map.settled, 41 * 5, "the bar is an island");
            let c = GraphConfig {
                island_slack_m: 0.005,
                island_attachments: att,
                ..cfg(0.001)
            };
            assert!(isl.bridge(&mut g, &fg, &map, inv, &c) > 0);
            // Island-side pixels of the bridges, left or right of the middle.
            let on_bar = |i: u32| (18..23).contains(&(i as usize / w));
            let xs: Vec<usize> = g
                .bridges
                .iter()
                .map(|b| b.to)
                .filter(|&t| on_bar(t))
                .map(|t| t as usize % w)
                .collect();
            sides.push((xs.iter().any(|&x| x < 30), xs.iter().any(|&x| x > 30)));
            geodesic_grid(&g, src, &mut heap, &mut map);
            assert_eq!(map.settled, fg.count);
        }
        assert_eq!(sides, vec![(true, false), (true, true)]);
    }

    /// Settings out of range are refused by name when the tracker is made.
    #[test]
    fn bad_island_settings_are_refused() {
        let k = Intrinsics::tiny_for_tests();
        type Set = fn(&mut GraphConfig);
        let cases: [(&str, Set); 8] = [
            ("graph.island_max_gap_m", |g| g.island_max_gap_m = f32::NAN),
            ("graph.island_max_gap_m", |g| g.island_max_gap_m = -0.1),
            ("graph.island_min_area_m2", |g| {
                g.island_min_area_m2 = f32::INFINITY
            }),
            ("graph.island_limb_min_area_m2", |g| {
                g.island_limb_min_area_m2 = f32::NAN
            }),
            ("graph.island_limb_axis_weight", |g| {
                g.island_limb_axis_weight = -1.0
            }),
            ("graph.island_limb_front_margin_m", |g| {
                g.island_limb_front_margin_m = f32::NAN
            }),
            ("graph.island_slack_m", |g| g.island_slack_m = -1.0),
            ("graph.island_attachments", |g| g.island_attachments = 0),
        ];
        for (name, set) in cases {
            let mut c = crate::TrackerConfig::default();
            set(&mut c.graph);
            match crate::Tracker::new(c, k, None) {
                Err(crate::Error::Config { field, .. }) => assert_eq!(field, name),
                other => panic!("{name}: {:?}", other.err()),
            }
        }
        let mut c = crate::TrackerConfig::default();
        c.graph.island_max_gap_m = 0.0;
        assert!(crate::Tracker::new(c, k, None).is_ok(), "0 turns it off");
    }

    /// Islands smaller than the area limit are left alone, and nothing is added when
    /// everything is reached.
    #[test]
    fn small_islands_and_connected_graphs_get_no_bridge() {
        let (w, h) = (30, 30);
        let mut depth = vec![2000u16; w * h];
        depth[15 * w + 15] = 1800;
        let (fg, mut g, inv) = scene(&depth, w, h);
        let mut heap = RadixHeap::new(w * h);
        let mut map = GeodesicMap::new(w * h);
        let src = 5 * w + 5;
        geodesic_grid(&g, src, &mut heap, &mut map);
        let mut isl = Islands::new(w, h);
        assert_eq!(fg.count - map.settled, 1);
        assert_eq!(isl.bridge(&mut g, &fg, &map, inv, &cfg(0.001)), 0);
        let depth = vec![2000u16; w * h];
        let (fg, mut g, inv) = scene(&depth, w, h);
        geodesic_grid(&g, src, &mut heap, &mut map);
        assert_eq!(isl.bridge(&mut g, &fg, &map, inv, &cfg(0.0)), 0);
    }

    proptest::proptest! {
        /// The pruned search for each island pixel's nearest target makes the same
        /// bridges as the scan of every target within reach, bit for bit: random
        /// boxes at random depths over a slab (a wide field of view, 100 px focal
        /// length over 120 px, for the bound's ray factor), with and without a
        /// limb's hint, under the plain and the axis rule, with one attachment (the
        /// searches capped by the nearest pair so far) or more.
        #[test]
        fn pruned_search_matches_the_full_scan(seed in proptest::prelude::any::<u64>(),
                                               boxes in 1usize..12, hinted in proptest::prelude::any::<bool>(),
                                               axis in proptest::prelude::any::<bool>()) {
            let (w, h) = (120, 90);
            let mut st = seed | 1;
            let mut rnd = move |n: usize| {
                st ^= st << 13;
                st ^= st >> 7;
                st ^= st << 17;
                (st >> 33) as usize % n.max(1)
            };
            let mut depth = vec![0u16; w * h];
            let slab = 1500 + rnd(1500) as u16;
            for y in 20..90 {
                for x in 30 + rnd(10)..90 + rnd(20) {
                    depth[y * w + x] = slab + (rnd(3) as u16) * 7;
                }
            }
            for _ in 0..boxes {
                let (x0, y0) = (rnd(110), rnd(80));
                let (x1, y1) = ((x0 + 2 + rnd(30)).min(w), (y0 + 2 + rnd(25)).min(h));
                let z = 600 + rnd(3000) as u16;
                for y in y0..y1 {
                    for x in x0..x1 {
                        depth[y * w + x] = z;
                    }
                }
            }
            let mut limb = vec![0u16; w * h];
            let (lx, ly) = (rnd(100), rnd(70));
            for y in ly..(ly + 30).min(h) {
                for x in lx..(lx + 40).min(w) {
                    limb[y * w + x] = 1;
                }
            }
            let c = GraphConfig {
                island_min_area_m2: 0.0005,
                island_limb_min_area_m2: 0.0002,
                island_max_gap_m: 0.2 + rnd(40) as f32 * 0.01,
                island_slack_m: rnd(3) as f32 * 0.01,
                island_attachments: 1 + rnd(2) * rnd(3),
                island_limb_axis_weight: if axis { 0.5 } else { 0.0 },
                ..Default::default()
            };
            let hints = if hinted { [None, Some(&limb[..]), None, None] } else { [None; 4] };
            let mut heap = RadixHeap::new(w * h);
            let mut out = Vec::new();
            for plain in [true, false] {
                let (fg, mut g, inv) = scene(&depth, w, h);
                let Some(src) = (0..w * h).find(|&i| fg.is_fg(i) && !g.weights[i].contains(&crate::graph::NO_EDGE)) else {
                    return Ok(());
                };
                let mut map = GeodesicMap::new(w * h);
                geodesic_grid(&g, src, &mut heap, &mut map);
                let mut isl = Islands::new(w, h);
                isl.plain = plain;
                let n = isl.bridge_hinted(&mut g, &fg, &map, inv, &c, hints);
                let bits: Vec<(u32, u32)> = g.bridges.iter().map(|b| (b.to, b.weight.to_bits())).collect();
                out.push((n, bits));
            }
            proptest::prop_assert_eq!(&out[0], &out[1]);
        }
    }
}
