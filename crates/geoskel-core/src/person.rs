//! Choosing the person among the foreground's connected parts: other people,
//! furniture moved since the background was taken, stray pixels.

use crate::camera::Projection;
use crate::preprocess::{any_bit, Foreground, Roi};

/// Most connected parts told apart per frame; smaller specks (fewer than
/// [`SPECK_PIXELS`] pixels) are not counted.
pub const MAX_PARTS: usize = 64;

/// A part of fewer pixels is a speck: kept inside the person's box, else dropped.
pub const SPECK_PIXELS: usize = 30;

/// Settings of the person selection.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct PersonConfig {
    /// Keep one person: of the foreground's 3D-connected parts large enough for
    /// one, the largest whose box holds the image centre (while tracking: where the
    /// person's centre was), else the one nearest it; the rest is dropped.
    /// Default true.
    pub enabled: bool,
    /// Neighbouring pixels belong to one part when their depths differ by less
    /// than this, metres. Default 0.3 (measured on the synthetic occlusion
    /// sequences: 0.15 parts forearms in front of the body from it).
    pub join_m: f32,
    /// A part smaller than this (surface, m²) is no person: it is kept only when
    /// it overlaps the chosen person's box (a hand parted from its arm by a depth
    /// step) and dropped otherwise. Default 0.05.
    pub min_area_m2: f32,
    /// Choose the part nearest this image position (pixels) instead of the image
    /// centre when no person has been found yet. Default none.
    pub start_at_px: Option<[f32; 2]>,
}

impl Default for PersonConfig {
    fn default() -> Self {
        PersonConfig {
            enabled: true,
            join_m: 0.3,
            min_area_m2: 0.05,
            start_at_px: None,
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Part {
    count: usize,
    area: f32,
    sx: f64,
    sy: f64,
    roi: Roi,
}

/// Buffers of the selection, sized at construction.
///
/// The parts are found by two-pass connected-component labelling: a raster scan
/// gives each foreground pixel a provisional label joined (union–find, the smaller
/// label the root) with those of its already scanned neighbours (left, and the three
/// above) where the depths allow; roots in label order are the parts in the raster
/// order of their first pixels.
#[derive(Debug, Clone)]
pub struct PersonSelect {
    /// Provisional label of each pixel of the region (0: not foreground).
    label: Vec<u32>,
    /// Union–find parent of each provisional label (index 0 unused).
    parent: Vec<u32>,
    /// Pixels of each provisional label, then of each root.
    size: Vec<u32>,
    /// Part index of each root (`NO_PART` for specks).
    slot: Vec<u8>,
    /// Each provisional label's run: its first pixel and its length (a label is
    /// given to one run of pixels, in raster order), so that the passes after the
    /// labelling visit the foreground run by run instead of the whole region.
    runs: Vec<(u32, u32)>,
    /// Passes 2 and 3 over every pixel of the region instead of run by run; for
    /// tests (the reference the runs are held to).
    pub(crate) plain: bool,
    /// Per row of the region, for the labelling run by run (AVX2): bit masks over
    /// the row's columns (foreground; joined to the left, to the upper left, above,
    /// to the upper right), `words` 64-bit words each.
    masks: Vec<u64>,
    /// Each row's runs as (first column, end column, label) relative to the
    /// region, this row's and the row above's.
    row_runs: [Vec<(u32, u32, u32)>; 2],
    parts: [Part; MAX_PARTS],
    /// Parts found in the last frame (before selection).
    pub last_parts: usize,
    /// Foreground pixels dropped in the last frame.
    pub last_dropped: usize,
}

const NO_PART: u8 = u8::MAX;

#[inline]
fn find(parent: &mut [u32], mut l: u32) -> u32 {
    while parent[l as usize] != l {
        let p = parent[l as usize];
        parent[l as usize] = parent[p as usize];
        l = p;
    }
    l
}

/// Joins the sets of labels `a` and `b`: the larger root under the smaller, so
/// that every set's root stays its smallest label.
#[inline(always)]
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

/// The first set bit at or after `from` (`None` when there is none).
#[inline]
fn next_one(m: &[u64], from: usize) -> Option<usize> {
    let mut k = from / 64;
    let mut v = *m.get(k)? & (u64::MAX << (from % 64));
    loop {
        if v != 0 {
            return Some(k * 64 + v.trailing_zeros() as usize);
        }
        k += 1;
        v = *m.get(k)?;
    }
}

/// The first clear bit at or after `from` (`64 × m.len()` when there is none).
#[inline]
fn next_zero(m: &[u64], from: usize) -> usize {
    let mut k = from / 64;
    let Some(&first) = m.get(k) else {
        return 64 * m.len();
    };
    let mut v = !first & (u64::MAX << (from % 64));
    loop {
        if v != 0 {
            return k * 64 + v.trailing_zeros() as usize;
        }
        k += 1;
        match m.get(k) {
            Some(&x) => v = !x,
            None => return 64 * m.len(),
        }
    }
}

impl PersonSelect {
    /// For pixel `i` after labelling: `None` when it is not foreground, else its
    /// part's index (`None` inside for a speck).
    #[inline]
    fn part_of(&self, fg: &Foreground, i: usize) -> Option<Option<u8>> {
        if !(fg.depth_m[i] > 0.0) {
            return None;
        }
        let s = self.slot[self.parent[self.label[i] as usize] as usize];
        Some((s != NO_PART).then_some(s))
    }

    /// Buffers for frames of `width` × `height` pixels.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        PersonSelect {
            label: vec![0; n],
            parent: vec![0; n + 1],
            size: vec![0; n + 1],
            slot: vec![NO_PART; n + 1],
            runs: vec![(0, 0); n + 1],
            plain: false,
            masks: vec![0; 5 * (width.div_ceil(64) + 1)],
            row_runs: [vec![(0, 0, 0); width + 1], vec![(0, 0, 0); width + 1]],
            parts: [Part::default(); MAX_PARTS],
            last_parts: 0,
            last_dropped: 0,
        }
    }

    /// Pass 1 pixel by pixel: provisional labels (one per run of pixels joined to
    /// their left neighbours, in raster order) in `label`, `parent` (joined where
    /// 8-neighbours are near in depth), each label's first pixel in `runs` and its
    /// run's length in `size`. Returns the number of labels.
    fn label_pixels(&mut self, fg: &Foreground, join: f32) -> u32 {
        let w = fg.width;
        let roi = fg.roi;
        let mut labels = 0u32;
        {
            let (label, parent, size) = (&mut self.label, &mut self.parent, &mut self.size);
            let runs = &mut self.runs;
            let depth = &fg.depth_m[..];
            // Every index below is inside these (the region lies in the image; a
            // pixel's neighbours above are read only below the region's first row,
            // the left and right ones only inside its columns; at most one label
            // per pixel).
            let n = fg.width * fg.height;
            assert!(roi.x1 <= w && roi.y1 * w <= n && depth.len() >= n && label.len() >= n);
            assert!(parent.len() > n && size.len() > n && runs.len() > n);
            for y in roi.y0..roi.y1 {
                let row = y * w;
                let up = y > roi.y0;
                let span = &depth[row + roi.x0..row + roi.x1];
                // The current run's label (0: the last pixel was no foreground) and
                // the last label above joined to it.
                let mut run = 0u32;
                let mut last = 0u32;
                // The current run's pixels so far (added to its size when it ends)
                // and the last pixel's depth.
                let mut run_len = 0u32;
                let mut left = 0.0f32;
                let mut x = roi.x0;
                while x < roi.x1 {
                    // Eight pixels off the foreground at a time are passed over with
                    // one test (most of the box around a person is not the person).
                    if run == 0 {
                        if let Some(block) = span.get(x - roi.x0..x - roi.x0 + 8) {
                            if !block.iter().fold(false, |a, &z| a | (z > 0.0)) {
                                x += 8;
                                continue;
                            }
                        }
                    }
                    let i = row + x;
                    // SAFETY: i < n (asserted above: x < roi.x1 <= w, y < roi.y1).
                    let z = unsafe { *depth.get_unchecked(i) };
                    if !(z > 0.0) {
                        size[run as usize] += run_len;
                        run = 0;
                        run_len = 0;
                        x += 1;
                        continue;
                    }
                    // (A run's last pixel is foreground.)
                    if run == 0 || !((left - z).abs() < join) {
                        size[run as usize] += run_len;
                        labels += 1;
                        run = labels;
                        // SAFETY: labels <= pixels so far < n < parent.len() etc.
                        unsafe {
                            *parent.get_unchecked_mut(run as usize) = run;
                            runs.get_unchecked_mut(run as usize).0 = i as u32;
                        }
                        size[run as usize] = 0;
                        run_len = 0;
                        last = 0;
                    }
                    left = z;
                    run_len += 1;
                    // SAFETY: i < n.
                    unsafe { *label.get_unchecked_mut(i) = run };
                    if up {
                        let a = if x > roi.x0 { i - w - 1 } else { i - w };
                        let b = if x + 1 < roi.x1 { i - w + 1 } else { i - w };
                        for q in [a, i - w, b] {
                            // SAFETY: q is in the row above i's, inside the region's
                            // columns (y > roi.y0 >= 0), so q < i < n.
                            let zq = unsafe { *depth.get_unchecked(q) };
                            if zq > 0.0 && (zq - z).abs() < join {
                                // SAFETY: as above.
                                let lq = unsafe { *label.get_unchecked(q) };
                                if lq != last {
                                    last = lq;
                                    union(parent, run, lq);
                                }
                            }
                        }
                    }
                    x += 1;
                }
                size[run as usize] += run_len;
            }
        }
        labels
    }

    /// [`PersonSelect::label_pixels`] run by run: per row, the masks of pixels
    /// joined to their neighbours (eight at a time), then each run of the row
    /// joined to the runs above that touch it where any of its pixels is joined to
    /// one of theirs. The same labels, runs, sizes and sets (each set's root its
    /// smallest label, whatever order the joins come in); `label` is not written.
    ///
    /// # Safety
    /// The processor has AVX2, and the region lies inside the image's one-pixel
    /// border (`1 <= x0`, `1 <= y0`, `x1 < width`, `y1 < height`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn label_runs_avx2(&mut self, fg: &Foreground, join: f32) -> u32 {
        use std::arch::x86_64::*;
        let w = fg.width;
        let roi = fg.roi;
        let depth = &fg.depth_m[..];
        let span = roi.x1 - roi.x0;
        let words = span.div_ceil(64);
        // Eight columns at a time from x0: columns x0 − 1 ..= x0 + 8·⌈span/8⌉ of
        // the row and the row above are read, inside the image (the region lies
        // inside its border, and the last block ends at most 7 columns past x1,
        // before the next row's end).
        assert!(roi.x0 >= 1 && roi.y0 >= 1 && roi.x1 < w && roi.y1 < fg.height);
        assert!(depth.len() >= w * fg.height && self.masks.len() >= 5 * (words + 1));
        // (A row holds at most one run per column: depth steps part neighbours.)
        assert!(self.row_runs.iter().all(|r| r.len() >= span));
        assert!(self.parent.len() > w * fg.height && self.runs.len() > w * fg.height);
        let (fm, rest) = self.masks.split_at_mut(words + 1);
        let (lm, rest) = rest.split_at_mut(words + 1);
        let (m0, rest) = rest.split_at_mut(words + 1);
        let (m1, m2) = rest.split_at_mut(words + 1);
        let [prev, cur] = &mut self.row_runs;
        let (parent, size, runs) = (&mut self.parent, &mut self.size, &mut self.runs);
        let mut prev_len = 0usize;
        let mut labels = 0u32;
        let zero = _mm256_setzero_ps();
        let vjoin = _mm256_set1_ps(join);
        let abs = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
        // The bits of columns ≥ span cleared.
        let tail = if span % 64 == 0 {
            u64::MAX
        } else {
            (1u64 << (span % 64)) - 1
        };
        for y in roi.y0..roi.y1 {
            let row = y * w + roi.x0;
            let up = y > roi.y0;
            // Only the blocks over the row's span of depth (`ja .. jb` in region
            // columns, `ja` down to a block's start): off it no pixel is
            // foreground, so no mask bit is set there (and its depths, most of
            // the box, are not read).
            let (sa, sb) = fg.row_span(y);
            let ja = sa.max(roi.x0).min(roi.x1) - roi.x0;
            let jb = (sb.min(roi.x1).max(roi.x0) - roi.x0).max(ja);
            let ja = ja - ja % 8;
            for k in 0..words {
                let (mut f, mut l, mut a0, mut a1, mut a2) = (0u64, 0u64, 0u64, 0u64, 0u64);
                let (lo, hi) = (ja.max(k * 64), jb.min(k * 64 + 64));
                for j in (lo..hi).step_by(8) {
                    let b = (j - k * 64) / 8;
                    // SAFETY: row + j − w − 1 ..= row + j + 8 lie in the image
                    // (asserted above).
                    unsafe {
                        let p = depth.as_ptr().add(row + j);
                        let z = _mm256_loadu_ps(p);
                        let fz = _mm256_cmp_ps::<_CMP_GT_OQ>(z, zero);
                        // Foreground and near in depth to `q` (itself foreground).
                        let joined = |q: __m256| {
                            let d = _mm256_and_ps(_mm256_sub_ps(q, z), abs);
                            _mm256_and_ps(
                                _mm256_and_ps(fz, _mm256_cmp_ps::<_CMP_GT_OQ>(q, zero)),
                                _mm256_cmp_ps::<_CMP_LT_OQ>(d, vjoin),
                            )
                        };
                        let bits = |m: __m256| (_mm256_movemask_ps(m) as u32 as u64) << (b * 8);
                        let fb = bits(fz);
                        if fb == 0 {
                            // No foreground here (most of the box): nothing joins.
                            continue;
                        }
                        f |= fb;
                        l |= bits(joined(_mm256_loadu_ps(p.sub(1))));
                        if up {
                            let pa = p.sub(w);
                            a0 |= bits(joined(_mm256_loadu_ps(pa.sub(1))));
                            a1 |= bits(joined(_mm256_loadu_ps(pa)));
                            a2 |= bits(joined(_mm256_loadu_ps(pa.add(1))));
                        }
                    }
                }
                let t = if k + 1 == words { tail } else { u64::MAX };
                fm[k] = f & t;
                lm[k] = l & t;
                m0[k] = a0 & t;
                m1[k] = a1 & t;
                m2[k] = a2 & t;
            }
            // The region's first column joins nothing to its left; its last
            // nothing to its upper right (pixel by pixel, the upper neighbours
            // outside the region's columns are those above instead).
            lm[0] &= !1;
            m0[0] &= !1;
            m2[(span - 1) / 64] &= !(1u64 << ((span - 1) % 64));
            let mut cur_len = 0usize;
            let mut p = 0usize;
            let mut x = 0usize;
            while let Some(a) = next_one(&fm[..words], x) {
                // The run: from a while pixels join their left neighbours.
                let b = next_zero(&lm[..words], a + 1).min(span);
                labels += 1;
                let lab = labels;
                parent[lab as usize] = lab;
                runs[lab as usize].0 = (row + a) as u32;
                size[lab as usize] = (b - a) as u32;
                if up {
                    // Runs above ending left of a − 1 touch neither this run nor
                    // the ones after it.
                    while p < prev_len && (prev[p].1 as usize) < a {
                        p += 1;
                    }
                    let mut q = p;
                    while q < prev_len && prev[q].0 as usize <= b {
                        let (c, d, lq) = prev[q];
                        let (c, d) = (c as usize, d as usize);
                        if any_bit(m1, a.max(c), b.min(d))
                            || any_bit(m0, a.max(c + 1), b.min(d + 1))
                            || any_bit(m2, a.max(c.saturating_sub(1)), b.min(d.saturating_sub(1)))
                        {
                            union(parent, lab, lq);
                        }
                        q += 1;
                    }
                }
                cur[cur_len] = (a as u32, b as u32, lab);
                cur_len += 1;
                x = b;
            }
            std::mem::swap(prev, cur);
            prev_len = cur_len;
        }
        labels
    }

    /// Keeps the person in `fg` (see [`PersonConfig`]), near `target` (pixels)
    /// where given, and recomputes its box, count and centroid.
    pub fn run(
        &mut self,
        config: &PersonConfig,
        proj: &Projection,
        target: Option<[f32; 2]>,
        fg: &mut Foreground,
    ) {
        self.last_parts = 0;
        self.last_dropped = 0;
        if !config.enabled || fg.count == 0 {
            return;
        }
        let w = fg.width;
        let roi = fg.roi;
        let join = config.join_m;
        // Pass 1: provisional labels, joined where 8-neighbours are near in depth.
        // A label per run of pixels joined to their left neighbours (no union-find
        // for those); each pixel's three neighbours above are joined to the run,
        // the run's last joined label above skipped without a search (a run above
        // holds one label). A set's root is its smallest label, that of its first
        // run in raster order (the order of the parts below).
        // (Labels are read only where the depth says foreground: the rest of the
        // region is never written.)
        // The region inside the image's one-pixel border (as the preprocessing
        // leaves it) is labelled run by run on AVX2; else pixel by pixel.
        #[cfg(target_arch = "x86_64")]
        let fast = !self.plain
            && roi.x0 >= 1
            && roi.y0 >= 1
            && roi.x1 < w
            && roi.y1 < fg.height
            && std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let fast = false;
        let labels = if fast {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the processor has AVX2 and the region lies inside the
            // image's border (checked just above).
            unsafe {
                self.label_runs_avx2(fg, join)
            }
            #[cfg(not(target_arch = "x86_64"))]
            unreachable!()
        } else {
            self.label_pixels(fg, join)
        };
        // Flatten (a root is the smallest label of its set, so in label order every
        // parent is final before its children) and gather sizes at the roots.
        let mut n_parts = 0usize;
        let mut overflow = false;
        for l in 1..=labels as usize {
            // (A label's own size is still its run's length here: a root's grows
            // only by labels after it.)
            self.runs[l].1 = self.size[l];
            let p = self.parent[l] as usize;
            if p != l {
                let r = self.parent[p];
                self.parent[l] = r;
                self.size[r as usize] += self.size[l];
            }
        }
        for l in 1..=labels as usize {
            self.slot[l] = NO_PART;
            if self.parent[l] as usize == l && self.size[l] as usize >= SPECK_PIXELS {
                if n_parts == MAX_PARTS {
                    overflow = true;
                    break;
                }
                self.slot[l] = n_parts as u8;
                self.parts[n_parts] = Part {
                    count: self.size[l] as usize,
                    roi: Roi {
                        x0: usize::MAX,
                        y0: usize::MAX,
                        x1: 0,
                        y1: 0,
                    },
                    ..Part::default()
                };
                n_parts += 1;
            }
        }
        self.last_parts = n_parts;
        if overflow || n_parts <= 1 {
            // One part (specks around it are the sensor's: the depth edges of a
            // structured-light camera fall apart) or too many to tell apart: leave
            // the frame as it is.
            return;
        }
        // Pass 2: each part's surface, centroid and box.
        let mut area = [0.0f64; MAX_PARTS];
        if self.plain {
            for y in roi.y0..roi.y1 {
                for x in roi.x0..roi.x1 {
                    let i = y * w + x;
                    let Some(Some(s)) = self.part_of(fg, i) else {
                        continue;
                    };
                    let part = &mut self.parts[s as usize];
                    let z = fg.depth_m[i] as f64;
                    area[s as usize] += z * z;
                    part.sx += x as f64;
                    part.sy += y as f64;
                    part.roi.x0 = part.roi.x0.min(x);
                    part.roi.x1 = part.roi.x1.max(x + 1);
                    part.roi.y0 = part.roi.y0.min(y);
                    part.roi.y1 = part.roi.y1.max(y + 1);
                }
            }
        } else {
            // Run by run in label order, which is raster order: each part's sums
            // take its pixels in the same order as the scan above (the
            // coordinates' sums are of integers, exact in any order).
            for l in 1..=labels as usize {
                let s = self.slot[self.parent[l] as usize];
                if s == NO_PART {
                    continue;
                }
                let (start, len) = (self.runs[l].0 as usize, self.runs[l].1 as usize);
                let (x0, y) = (start % w, start / w);
                let part = &mut self.parts[s as usize];
                let a = &mut area[s as usize];
                for &z in &fg.depth_m[start..start + len] {
                    let z = z as f64;
                    *a += z * z;
                }
                let (n, x0f) = (len as f64, x0 as f64);
                part.sx += n * x0f + (n * (n - 1.0)) * 0.5;
                part.sy += n * y as f64;
                part.roi.x0 = part.roi.x0.min(x0);
                part.roi.x1 = part.roi.x1.max(x0 + len);
                part.roi.y0 = part.roi.y0.min(y);
                part.roi.y1 = part.roi.y1.max(y + 1);
            }
        }
        let px_area = proj.inv_fx as f64 * proj.inv_fy as f64;
        for (p, a) in self.parts[..n_parts].iter_mut().zip(area) {
            p.area = (a * px_area) as f32;
        }
        // The chosen part: among those large enough for a person, the one nearest
        // the target (else the image centre); if none is, the largest.
        let goal = target
            .or(config.start_at_px)
            .unwrap_or([0.5 * w as f32, 0.5 * fg.height as f32]);
        // Parts whose box holds the goal come first, the largest of them (an arm
        // in front of the belly also holds it); else the nearest centroid.
        let mut best: Option<(usize, bool, f64)> = None;
        for (i, p) in self.parts[..n_parts].iter().enumerate() {
            if p.area < config.min_area_m2 {
                continue;
            }
            let r = p.roi;
            let holds = goal[0] >= r.x0 as f32
                && goal[0] < r.x1 as f32
                && goal[1] >= r.y0 as f32
                && goal[1] < r.y1 as f32;
            let (cx, cy) = (p.sx / p.count as f64, p.sy / p.count as f64);
            let d = (cx - goal[0] as f64).powi(2) + (cy - goal[1] as f64).powi(2);
            let better = match best {
                None => true,
                Some((bi, bh, bd)) => match (holds, bh) {
                    (true, false) => true,
                    (false, true) => false,
                    (true, true) => p.area > self.parts[bi].area,
                    (false, false) => d < bd,
                },
            };
            if better {
                best = Some((i, holds, d));
            }
        }
        let chosen = match best {
            Some((i, _, _)) => i,
            None => (0..n_parts)
                .max_by(|&a, &b| {
                    self.parts[a]
                        .area
                        .total_cmp(&self.parts[b].area)
                        .then(b.cmp(&a))
                })
                .unwrap_or(0),
        };
        // (Specks within a tenth of the box's size of it stay too.)
        let b = self.parts[chosen].roi;
        let (mx, my) = ((b.x1 - b.x0) / 10 + 1, (b.y1 - b.y0) / 10 + 1);
        let keep_box = b.expanded(mx.max(my), w, fg.height);
        // Small parts touching the person's box stay (a hand parted from its arm
        // by a depth step).
        let keep = |i: usize, p: &Part| {
            i == chosen
                || (p.area < config.min_area_m2
                    && p.roi.x0 < keep_box.x1
                    && p.roi.x1 > keep_box.x0
                    && p.roi.y0 < keep_box.y1
                    && p.roi.y1 > keep_box.y0)
        };
        let mut kept = [false; MAX_PARTS];
        for (i, p) in self.parts[..n_parts].iter().enumerate() {
            kept[i] = keep(i, p);
        }
        // Drop the rest; box, count and centroid of what stays.
        let mut stats = crate::preprocess::Stats::new();
        if self.plain {
            for y in roi.y0..roi.y1 {
                for x in roi.x0..roi.x1 {
                    let i = y * w + x;
                    let Some(part) = self.part_of(fg, i) else {
                        continue;
                    };
                    let keep_it = match part {
                        None => {
                            x >= keep_box.x0
                                && x < keep_box.x1
                                && y >= keep_box.y0
                                && y < keep_box.y1
                        }
                        Some(s) => kept[s as usize],
                    };
                    if !keep_it {
                        fg.depth_m[i] = 0.0;
                        self.last_dropped += 1;
                        continue;
                    }
                    stats.add(x, y, fg.point_at(x, y));
                }
            }
        } else {
            // Run by run, in raster order as above (one sum over all that stays).
            for l in 1..=labels as usize {
                let s = self.slot[self.parent[l] as usize];
                let (start, len) = (self.runs[l].0 as usize, self.runs[l].1 as usize);
                let (x0, y) = (start % w, start / w);
                let (lo, hi) = if s != NO_PART {
                    if kept[s as usize] {
                        (x0, x0 + len)
                    } else {
                        (x0, x0)
                    }
                } else if y >= keep_box.y0 && y < keep_box.y1 {
                    // A speck's pixels inside the kept box stay.
                    let lo = keep_box.x0.clamp(x0, x0 + len);
                    (lo, keep_box.x1.clamp(lo, x0 + len))
                } else {
                    (x0, x0)
                };
                let row = y * w;
                for x in x0..x0 + len {
                    if x >= lo && x < hi {
                        stats.add(x, y, fg.point_at(x, y));
                    } else {
                        fg.depth_m[row + x] = 0.0;
                        self.last_dropped += 1;
                    }
                }
            }
        }
        stats.store(fg);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 60×40 frame at f = 50 px: a big block at the centre (2 m), a big block at
    /// the left edge (3 m), a speck inside the centre block's box at 1.5 m (a hand
    /// parted by a depth step) and a speck far away.
    fn frame() -> (Foreground, Projection) {
        let (w, h) = (60usize, 40usize);
        let k = crate::camera::Intrinsics {
            width: w as u32,
            height: h as u32,
            fx: 50.0,
            fy: 50.0,
            cx: 29.5,
            cy: 19.5,
            depth_unit_m: 0.001,
            fps: 30.0,
        };
        let proj = k.projection();
        let mut fg = Foreground::new(w, h, proj);
        let put = |x: usize, y: usize, z: f32, fg: &mut Foreground| {
            let i = y * w + x;
            fg.depth_m[i] = z;
            fg.count += 1;
        };
        for y in 5..35 {
            for x in 22..38 {
                // The speck's 6×6 pixels sit inside this block, nearer.
                let z = if (25..31).contains(&x) && (10..16).contains(&y) {
                    1.5
                } else {
                    2.0
                };
                put(x, y, z, &mut fg);
            }
            for x in 1..12 {
                put(x, y, 3.0, &mut fg);
            }
        }
        for y in 2..8 {
            for x in 50..56 {
                put(x, y, 2.5, &mut fg);
            }
        }
        fg.roi = Roi {
            x0: 1,
            y0: 2,
            x1: 56,
            y1: 35,
        };
        (fg, proj)
    }

    #[test]
    fn keeps_the_central_person_and_what_lies_on_it() {
        let (mut fg, proj) = frame();
        let before = fg.count;
        let mut sel = PersonSelect::new(fg.width, fg.height);
        let config = PersonConfig {
            min_area_m2: 0.1,
            ..PersonConfig::default()
        };
        sel.run(&config, &proj, None, &mut fg);
        let w = fg.width;
        // The centre block and the speck on it stay; the left block and the far
        // speck go.
        assert!(fg.depth_m[20 * w + 30] > 0.0);
        assert!(fg.depth_m[12 * w + 27] > 0.0, "the speck on the person");
        assert_eq!(fg.depth_m[20 * w + 5], 0.0);
        assert_eq!(fg.depth_m[4 * w + 52], 0.0);
        assert_eq!(fg.count, 30 * 16);
        assert_eq!(sel.last_dropped, before - 30 * 16);
        assert_eq!(
            fg.roi,
            Roi {
                x0: 22,
                y0: 5,
                x1: 38,
                y1: 35
            }
        );
        assert!((fg.centroid[2] - (2.0 * 444.0 + 1.5 * 36.0) / 480.0).abs() < 1e-4);
        // The vertical range of the points kept.
        let ys = (0..w * fg.height)
            .filter(|&i| fg.is_fg(i))
            .map(|i| fg.point(i)[1]);
        let lo = ys.clone().fold(f32::INFINITY, f32::min);
        let hi = ys.fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(fg.y_range_m, [lo, hi]);
        // Aimed at the left block (where a tracked person was), it is chosen.
        let (mut fg2, _) = frame();
        sel.run(&config, &proj, Some([6.0, 20.0]), &mut fg2);
        assert!(fg2.depth_m[20 * w + 5] > 0.0);
        assert_eq!(fg2.depth_m[20 * w + 30], 0.0);
        // Off: nothing changes.
        let (mut fg3, _) = frame();
        let off = PersonConfig {
            enabled: false,
            ..config
        };
        sel.run(&off, &proj, None, &mut fg3);
        assert_eq!(fg3.count, before);
    }

    /// Connected parts by a plain flood fill from each unlabelled pixel in raster
    /// order (8-neighbours within the region, depths nearer than `join`).
    fn reference_parts(fg: &Foreground, join: f32) -> Vec<u32> {
        let (w, roi) = (fg.width, fg.roi);
        let mut lab = vec![0u32; fg.width * fg.height];
        let mut next = 0;
        for y in roi.y0..roi.y1 {
            for x in roi.x0..roi.x1 {
                let s = y * w + x;
                if !(fg.depth_m[s] > 0.0) || lab[s] != 0 {
                    continue;
                }
                next += 1;
                lab[s] = next;
                let mut stack = vec![(x, y)];
                while let Some((px, py)) = stack.pop() {
                    let z = fg.depth_m[py * w + px];
                    for qy in py.saturating_sub(1).max(roi.y0)..(py + 2).min(roi.y1) {
                        for qx in px.saturating_sub(1).max(roi.x0)..(px + 2).min(roi.x1) {
                            let q = qy * w + qx;
                            let zq = fg.depth_m[q];
                            if zq > 0.0 && lab[q] == 0 && (zq - z).abs() < join {
                                lab[q] = next;
                                stack.push((qx, qy));
                            }
                        }
                    }
                }
            }
        }
        lab
    }

    proptest::proptest! {
        #[test]
        fn labelling_matches_a_flood_fill(
            w in 3usize..40, h in 3usize..30, seed in proptest::prelude::any::<u64>(),
            fill in 0.2f64..0.9,
        ) {
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let mut fg = Foreground::new(w, h, crate::camera::Projection::pinhole(300.0, w as f32 / 2.0, h as f32 / 2.0));
            let mut roi = Roi { x0: usize::MAX, y0: usize::MAX, x1: 0, y1: 0 };
            for y in 0..h {
                for x in 0..w {
                    if (rnd() % 1000) as f64 / 1000.0 < fill {
                        // Depths in three layers 0.2 m apart, so both joins and cuts.
                        let z = 1.0 + 0.2 * (rnd() % 3) as f32 + 0.01 * (rnd() % 5) as f32;
                        fg.depth_m[y * w + x] = z;
                        fg.count += 1;
                        roi = roi.union(&Roi { x0: x, y0: y, x1: x + 1, y1: y + 1 });
                    }
                }
            }
            if fg.count == 0 {
                return Ok(());
            }
            fg.roi = roi;
            let k = crate::camera::Intrinsics {
                width: w as u32, height: h as u32, fx: 50.0, fy: 50.0,
                cx: w as f64 / 2.0, cy: h as f64 / 2.0, depth_unit_m: 0.001, fps: 30.0,
            };
            let join = 0.15;
            let reference = reference_parts(&fg, join);
            let mut sel = PersonSelect::new(w, h);
            // (Pixel by pixel: the labelling run by run writes no labels; it is
            // held to this one below.)
            sel.plain = true;
            let config = PersonConfig { join_m: join, ..PersonConfig::default() };
            sel.run(&config, &k.projection(), None, &mut fg.clone());
            // Same partition: labels map one to one, and in the same order of
            // first pixels.
            let mut map = std::collections::HashMap::new();
            for y in roi.y0..roi.y1 {
                for x in roi.x0..roi.x1 {
                    let i = y * w + x;
                    if reference[i] == 0 {
                        continue;
                    }
                    let l = sel.label[i];
                    let r = sel.parent[l as usize];
                    let e = *map.entry(reference[i]).or_insert(r);
                    proptest::prop_assert_eq!(e, r);
                }
            }
            // Each root holds its set's size.
            let mut count = std::collections::HashMap::new();
            for &r in reference.iter().filter(|&&r| r != 0) {
                *count.entry(r).or_insert(0u32) += 1;
            }
            for (r, l) in &map {
                proptest::prop_assert_eq!(sel.size[*l as usize], count[r]);
            }
            let mut pairs: Vec<(u32, u32)> = map.into_iter().collect();
            pairs.sort_unstable();
            proptest::prop_assert!(pairs.windows(2).all(|p| p[0].1 < p[1].1));
        }

        /// The labelling run by run (AVX2) gives the labels pixel by pixel give:
        /// as many, the same runs and sizes, the same sets with the same roots, on
        /// regions inside the image's border (rows of one to several mask words,
        /// depth layers that join and part, the odd NaN).
        #[test]
        fn run_labels_match_the_pixel_labels(
            w in 3usize..200, h in 3usize..30, seed in proptest::prelude::any::<u64>(),
            fill in 0.1f64..0.98, join in 0.05f32..0.5,
        ) {
            if !std::arch::is_x86_feature_detected!("avx2") {
                return Ok(());
            }
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let mut fg = Foreground::new(w, h, crate::camera::Projection::pinhole(300.0, w as f32 / 2.0, h as f32 / 2.0));
            let mut roi = Roi { x0: usize::MAX, y0: usize::MAX, x1: 0, y1: 0 };
            // Layers in patches, or (`fill` over 0.9) from pixel to pixel: a run
            // per pixel.
            let fine = fill > 0.9;
            let layer = |x: usize, y: usize| {
                if fine { (x + y) % 2 } else { ((x / 5) * 3 + (y / 4) * 5) % 3 }
            };
            for y in 1..h - 1 {
                for x in 1..w - 1 {
                    if (rnd() % 1000) as f64 / 1000.0 < fill {
                        let z = if rnd() % 500 == 0 {
                            f32::NAN
                        } else {
                            1.0 + 0.2 * layer(x, y) as f32 + 0.01 * (rnd() % 8) as f32
                        };
                        fg.depth_m[y * w + x] = z;
                        fg.count += 1;
                        roi = roi.union(&Roi { x0: x, y0: y, x1: x + 1, y1: y + 1 });
                    }
                }
            }
            if roi.x0 == usize::MAX {
                return Ok(());
            }
            // Some regions narrower than the foreground's box is: both ends' masks.
            fg.roi = roi;
            // Rows' spans as tight as the preprocessing's (the run-by-run
            // labelling reads only those), or whole rows.
            if seed % 3 != 0 {
                fg.refresh_spans();
            }
            let (mut a, mut b) = (PersonSelect::new(w, h), PersonSelect::new(w, h));
            let na = a.label_pixels(&fg, join);
            // SAFETY: AVX2 (checked above); the region lies inside the border.
            let nb = unsafe { b.label_runs_avx2(&fg, join) };
            proptest::prop_assert_eq!(na, nb);
            for l in 1..=na {
                let l = l as usize;
                proptest::prop_assert_eq!(a.runs[l].0, b.runs[l].0);
                proptest::prop_assert_eq!(a.size[l], b.size[l]);
                let (ra, rb) = (find(&mut a.parent, l as u32), find(&mut b.parent, l as u32));
                proptest::prop_assert_eq!(ra, rb, "label {}", l);
            }
        }

        /// Passes 2 and 3 run by run give what the scans of every pixel give: the
        /// same depths kept and dropped, box, count, centroid, depth and height
        /// ranges, bit for bit (with the labelling run by run where the
        /// foreground leaves the image's border free).
        #[test]
        fn runs_match_the_pixel_scans(
            w in 8usize..60, h in 8usize..40, seed in proptest::prelude::any::<u64>(),
            fill in 0.3f64..0.95, min_area in 0.0005f32..0.05,
            tx in 0.0f32..60.0, ty in 0.0f32..40.0, targeted in proptest::prelude::any::<bool>(),
            border in proptest::prelude::any::<bool>(),
        ) {
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; s };
            let k = crate::camera::Intrinsics {
                width: w as u32, height: h as u32, fx: 50.0, fy: 50.0,
                cx: w as f64 / 2.0, cy: h as f64 / 2.0, depth_unit_m: 0.001, fps: 30.0,
            };
            let proj = k.projection();
            let mut fg = Foreground::new(w, h, proj);
            let mut roi = Roi { x0: usize::MAX, y0: usize::MAX, x1: 0, y1: 0 };
            // Blobs of a few layers in depth: parts, specks and depth steps.
            let layer = |x: usize, y: usize| ((x / 7) * 3 + (y / 5) * 5) % 4;
            let m = usize::from(border);
            for y in m..h - m {
                for x in m..w - m {
                    if (rnd() % 1000) as f64 / 1000.0 < fill {
                        let z = 1.0 + 0.5 * layer(x, y) as f32 + 0.001 * (rnd() % 50) as f32;
                        fg.depth_m[y * w + x] = z;
                        fg.count += 1;
                        roi = roi.union(&Roi { x0: x, y0: y, x1: x + 1, y1: y + 1 });
                    }
                }
            }
            if fg.count == 0 {
                return Ok(());
            }
            fg.roi = roi;
            if seed % 3 != 0 {
                fg.refresh_spans();
            }
            let config = PersonConfig { min_area_m2: min_area, ..PersonConfig::default() };
            let target = targeted.then_some([tx, ty]);
            let (mut a, mut b) = (fg.clone(), fg);
            let mut fast = PersonSelect::new(w, h);
            let mut plain = PersonSelect::new(w, h);
            plain.plain = true;
            fast.run(&config, &proj, target, &mut a);
            plain.run(&config, &proj, target, &mut b);
            proptest::prop_assert_eq!(fast.last_parts, plain.last_parts);
            proptest::prop_assert_eq!(fast.last_dropped, plain.last_dropped);
            let bits = |v: &[f32]| v.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
            proptest::prop_assert_eq!(bits(&a.depth_m), bits(&b.depth_m));
            proptest::prop_assert_eq!(a.roi, b.roi);
            proptest::prop_assert_eq!(a.count, b.count);
            proptest::prop_assert_eq!(bits(&a.centroid), bits(&b.centroid));
            proptest::prop_assert_eq!(a.max_depth_m.to_bits(), b.max_depth_m.to_bits());
            proptest::prop_assert_eq!(bits(&a.y_range_m), bits(&b.y_range_m));
        }
    }
}
