//! Geodesic distances (paper, Section 3.4, Eqs. 2–3) by Dijkstra's algorithm on a
//! radix heap.
//!
//! Keys are the bit patterns of non-negative `f32` distances: for such floats the
//! order of the bits as `u32` is the order of the values, and Dijkstra pops keys in
//! non-decreasing order, which is all a radix heap needs. The heap is indexed by node
//! (one slot per pixel, intrusive doubly linked bucket lists), so it supports
//! decrease-key, holds every node at most once and never allocates after construction.

use crate::graph::{Graph, NO_BRIDGE, NO_EDGE};

const NONE: u32 = u32::MAX;
const NOT_IN_HEAP: u8 = u8::MAX;
const BUCKETS: usize = 33;

/// An indexed radix heap over `u32` keys for nodes `0..capacity`.
#[derive(Debug, Clone)]
pub struct RadixHeap {
    key: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
    bucket: Vec<u8>,
    head: [u32; BUCKETS],
    last: u32,
    len: usize,
}

impl RadixHeap {
    /// An empty heap for nodes `0..capacity`.
    pub fn new(capacity: usize) -> Self {
        assert!(capacity < NONE as usize, "radix heap capacity");
        RadixHeap {
            key: vec![0; capacity],
            next: vec![NONE; capacity],
            prev: vec![NONE; capacity],
            bucket: vec![NOT_IN_HEAP; capacity],
            head: [NONE; BUCKETS],
            last: 0,
            len: 0,
        }
    }

    /// Number of nodes it can hold.
    pub fn capacity(&self) -> usize {
        self.key.len()
    }

    /// Number of nodes in the heap.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    #[inline]
    fn bucket_of(&self, key: u32) -> usize {
        if key == self.last {
            0
        } else {
            32 - (key ^ self.last).leading_zeros() as usize
        }
    }

    #[inline]
    fn link(&mut self, node: u32, b: usize) {
        let n = node as usize;
        let h = self.head[b];
        self.next[n] = h;
        self.prev[n] = NONE;
        if h != NONE {
            self.prev[h as usize] = node;
        }
        self.head[b] = node;
        self.bucket[n] = b as u8;
    }

    #[inline]
    fn unlink(&mut self, node: u32) {
        let n = node as usize;
        let b = self.bucket[n] as usize;
        let (p, x) = (self.prev[n], self.next[n]);
        if p != NONE {
            self.next[p as usize] = x;
        } else {
            self.head[b] = x;
        }
        if x != NONE {
            self.prev[x as usize] = p;
        }
        self.bucket[n] = NOT_IN_HEAP;
    }

    /// Inserts `node` with `key`, or lowers its key if it is already in the heap.
    /// Keys must not be below the last popped key (monotone use).
    #[inline]
    pub fn push_or_decrease(&mut self, node: u32, key: u32) {
        debug_assert!(key >= self.last, "radix heap keys must be monotone");
        let n = node as usize;
        if self.bucket[n] != NOT_IN_HEAP {
            if key >= self.key[n] {
                return;
            }
            self.unlink(node);
        } else {
            self.len += 1;
        }
        self.key[n] = key;
        let b = self.bucket_of(key);
        self.link(node, b);
    }

    /// Removes and returns a node with the smallest key.
    #[inline]
    pub fn pop(&mut self) -> Option<(u32, u32)> {
        if self.len == 0 {
            return None;
        }
        if self.head[0] == NONE {
            let mut b = 1;
            while self.head[b] == NONE {
                b += 1;
            }
            // New minimum of that bucket.
            let mut m = u32::MAX;
            let mut it = self.head[b];
            while it != NONE {
                m = m.min(self.key[it as usize]);
                it = self.next[it as usize];
            }
            self.last = m;
            // Redistribute: every node of bucket b moves to a lower bucket.
            let mut it = self.head[b];
            self.head[b] = NONE;
            while it != NONE {
                let nx = self.next[it as usize];
                let nb = self.bucket_of(self.key[it as usize]);
                self.link(it, nb);
                it = nx;
            }
        }
        let node = self.head[0];
        self.unlink(node);
        self.len -= 1;
        Some((node, self.key[node as usize]))
    }

    /// Empties the heap (cost proportional to its length) and resets the key floor.
    pub fn clear(&mut self) {
        for b in 0..BUCKETS {
            let mut it = self.head[b];
            while it != NONE {
                let nx = self.next[it as usize];
                self.bucket[it as usize] = NOT_IN_HEAP;
                it = nx;
            }
            self.head[b] = NONE;
        }
        self.len = 0;
        self.last = 0;
    }

    fn reset_floor(&mut self) {
        debug_assert!(self.len == 0);
        self.last = 0;
    }
}

/// A bucket queue (Dial's algorithm with buckets narrower than the lightest edge):
/// every node of the lowest non-empty bucket already has its final distance, since
/// improving it would take an edge lighter than the bucket is wide. So the nodes of
/// a bucket can be settled in any (here: last in, first out) order, and the queue
/// costs O(1) per push and pop. Buckets live on a ring as long as the heaviest edge
/// spans; distances equal Dijkstra's bit for bit (the same sums along the same
/// shortest paths), the settling order agrees with Dijkstra's up to one bucket.
#[derive(Debug, Clone)]
pub struct BucketQueue {
    /// Per node: its bucket list's links and its slot on the ring, side by side
    /// (a push touches all three: one cache line instead of three).
    links: Vec<Links>,
    heads: Vec<u32>,
    ring: usize,
    inv_width: f32,
    cur: usize,
    /// Ring slots one by one even where they could be found eight at a time
    /// ([`BucketQueue::slots_fit`]); for tests.
    pub(crate) narrow: bool,
}

/// A node's entry in [`BucketQueue`]: the next and previous node of its bucket and
/// the bucket's slot (`NONE` when not queued).
#[derive(Debug, Clone, Copy)]
struct Links {
    next: u32,
    prev: u32,
    slot: u32,
}

impl Links {
    const NONE: Links = Links {
        next: NONE,
        prev: NONE,
        slot: NONE,
    };
}

/// Most buckets on the ring (`heaviest edge / bucket width`); a graph needing more
/// is run on the radix heap instead.
pub const MAX_RING: usize = 4096;

impl BucketQueue {
    /// A queue for nodes `0..capacity`.
    pub fn new(capacity: usize) -> Self {
        assert!(capacity < NONE as usize, "bucket queue capacity");
        BucketQueue {
            links: vec![Links::NONE; capacity],
            heads: vec![NONE; MAX_RING],
            ring: 1,
            inv_width: 1.0,
            cur: 0,
            narrow: false,
        }
    }

    /// Sets it up, empty, for edge weights in `[lightest, heaviest]`; false when
    /// that range needs more than [`MAX_RING`] buckets (or has no positive floor).
    pub fn reset(&mut self, lightest: f32, heaviest: f32) -> bool {
        debug_assert!(self.is_empty());
        // Narrower than the lightest edge by a margin that no rounding of d / width
        // can eat.
        let width = lightest * 0.99;
        if !(width > 0.0 && width.is_finite() && heaviest.is_finite()) {
            return false;
        }
        // A power of two, so that the slot is a mask, not a division.
        let ring = ((heaviest / width).ceil() as usize + 2).next_power_of_two();
        if ring > MAX_RING {
            return false;
        }
        self.heads[..self.ring.max(ring)].fill(NONE);
        self.ring = ring;
        self.inv_width = 1.0 / width;
        self.cur = 0;
        true
    }

    /// [`BucketQueue::reset`] for a Dijkstra whose first nodes lie anywhere in
    /// `[lo, hi]` (an update's seeds), not at one source: the ring spans that
    /// range and the heaviest edge, and the scan starts at `lo`'s bucket. False
    /// when that takes more than [`MAX_RING`] buckets.
    pub fn reset_span(&mut self, lightest: f32, heaviest: f32, lo: f32, hi: f32) -> bool {
        debug_assert!(self.is_empty());
        let width = lightest * 0.99;
        if !(width > 0.0 && width.is_finite() && heaviest.is_finite()) {
            return false;
        }
        if !(lo >= 0.0 && hi >= lo && (hi + heaviest).is_finite()) {
            return false;
        }
        let inv = 1.0 / width;
        let span = (hi + heaviest) * inv - lo * inv;
        if !(span < MAX_RING as f32) {
            return false;
        }
        let first = (lo * inv) as u32 as usize;
        let last = ((hi + heaviest) * inv) as u32 as usize;
        let ring = (last - first + 3).next_power_of_two();
        if ring > MAX_RING {
            return false;
        }
        self.heads[..self.ring.max(ring)].fill(NONE);
        self.ring = ring;
        self.inv_width = inv;
        self.cur = first;
        true
    }

    #[inline]
    fn bucket(&self, d: f32) -> usize {
        // Through u32: one conversion instruction (distances over the bucket width
        // stay far below 2³²).
        ((d * self.inv_width) as u32 as usize).max(self.cur)
    }

    /// Inserts `node` at distance `d`, or moves it there if it is queued already
    /// (`d` lower than before, and not below the bucket being settled).
    #[inline(always)]
    pub fn push_or_decrease(&mut self, node: u32, d: f32) {
        assert!((node as usize) < self.links.len(), "node beyond the queue");
        // SAFETY: node is below the capacity (just asserted), and so is every node
        // queued before (each went through this check).
        unsafe { self.push_or_decrease_unchecked(node, d) }
    }

    /// [`BucketQueue::push_or_decrease`] without bounds checks.
    ///
    /// # Safety
    /// `node` must be below the queue's capacity, and every node queued too.
    #[inline(always)]
    unsafe fn push_or_decrease_unchecked(&mut self, node: u32, d: f32) {
        let s = self.bucket(d) & (self.ring - 1);
        // SAFETY: the caller's contract; s is masked into the ring.
        unsafe { self.push_to_slot_unchecked(node, s) }
    }

    /// [`BucketQueue::push_or_decrease_unchecked`] with the ring slot of its
    /// distance found already (`bucket(d) & (ring − 1)`).
    ///
    /// # Safety
    /// `node` must be below the queue's capacity, and every node queued too; `s`
    /// below the ring's length.
    #[inline(always)]
    unsafe fn push_to_slot_unchecked(&mut self, node: u32, s: usize) {
        let n = node as usize;
        // SAFETY (all accesses): n and every queued node are below the capacity
        // (the caller's contract), s is masked into the ring, and the ring fits in
        // `heads` (`reset`).
        unsafe {
            let old = self.links.get_unchecked(n).slot;
            if old == s as u32 {
                // Still in the same bucket (most decreases on a pixel grid are
                // smaller than a bucket): its place in the list does not matter.
                return;
            }
            if old != NONE {
                let Links {
                    prev: p, next: x, ..
                } = *self.links.get_unchecked(n);
                if p != NONE {
                    self.links.get_unchecked_mut(p as usize).next = x;
                } else {
                    *self.heads.get_unchecked_mut(old as usize) = x;
                }
                if x != NONE {
                    self.links.get_unchecked_mut(x as usize).prev = p;
                }
            }
            let h = *self.heads.get_unchecked(s);
            let l = self.links.get_unchecked_mut(n);
            l.next = h;
            l.prev = NONE;
            if h != NONE {
                self.links.get_unchecked_mut(h as usize).prev = node;
            }
            *self.heads.get_unchecked_mut(s) = node;
            self.links.get_unchecked_mut(n).slot = s as u32;
        }
    }

    /// Removes and returns a node of the lowest bucket.
    #[inline(always)]
    pub fn pop(&mut self) -> Option<u32> {
        self.pop_next().map(|(node, _)| node)
    }

    /// Whether no node is queued (every bucket of the ring empty).
    pub fn is_empty(&self) -> bool {
        self.heads[..self.ring].iter().all(|&h| h == NONE)
    }

    /// [`BucketQueue::pop`], with the node that the next pop returns when it is
    /// known already (the popped node's successor in its bucket, else `NONE`).
    ///
    /// The queue keeps no count: every queued node lies within a ring's length of
    /// the current bucket, so a scan that finds the whole ring empty finds the
    /// queue empty (and leaves the current bucket where it was).
    #[inline(always)]
    fn pop_next(&mut self) -> Option<(u32, u32)> {
        let mask = self.ring - 1;
        // SAFETY (all accesses): slots are masked into the ring, which fits in
        // `heads` (`reset`), and every node in a bucket is below `links.len()`
        // (each push's check or its caller's contract).
        unsafe {
            let mut s = self.cur & mask;
            if *self.heads.get_unchecked(s) == NONE {
                let start = self.cur;
                loop {
                    self.cur += 1;
                    if self.cur - start == self.ring {
                        self.cur = start;
                        return None;
                    }
                    s = self.cur & mask;
                    if *self.heads.get_unchecked(s) != NONE {
                        break;
                    }
                }
            }
            let node = *self.heads.get_unchecked(s);
            let n = node as usize;
            let x = self.links.get_unchecked(n).next;
            *self.heads.get_unchecked_mut(s) = x;
            if x != NONE {
                self.links.get_unchecked_mut(x as usize).prev = NONE;
            }
            self.links.get_unchecked_mut(n).slot = NONE;
            Some((node, x))
        }
    }

    /// The bucket successor of a queued node `h` (`NONE` for `NONE`).
    #[inline(always)]
    fn next_of(&self, h: u32) -> u32 {
        if h == NONE {
            return NONE;
        }
        // SAFETY: a queued node is below `links.len()` (see `pop_next`).
        unsafe { self.links.get_unchecked(h as usize).next }
    }
}

/// Geodesic distances from `source` as [`geodesic_grid`] computes them (the same
/// distances, bit for bit), on the bucket queue where the graph's edge weights allow
/// it (they always do for depth images: the ring spans δ over the pixel pitch), else
/// on the radix heap.
pub fn geodesic_fast(
    graph: &Graph,
    source: usize,
    queue: &mut BucketQueue,
    heap: &mut RadixHeap,
    map: &mut GeodesicMap,
) {
    let (lo, hi) = graph.weight_range;
    if graph.edges == 0 || !queue.reset(lo, hi) {
        geodesic_grid(graph, source, heap, map);
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        unsafe { dijkstra_buckets_avx2(graph, source, queue, map) };
        return;
    }
    dijkstra_grid(graph, source, queue, map);
}

/// [`dijkstra_grid`] on the bucket queue with each node's eight relaxations
/// compared at once (AVX2): the tentative distances `d(u) + w` of all eight edges
/// against the neighbours' distances in one comparison, then only the improved
/// neighbours visited, in the same order as the scalar loop (so the same queue
/// operations, the same distances, parents and settling order). One data-dependent
/// loop per node instead of eight unpredictable branches. Nodes in the image's first
/// and last rows, whose neighbours can fall outside the image, take the scalar path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dijkstra_buckets_avx2(
    graph: &Graph,
    source: usize,
    queue: &mut BucketQueue,
    map: &mut GeodesicMap,
) {
    // The eight ring slots in lanes where 32-bit buckets are exact (always, on
    // images of up to half a billion pixels), else one by one.
    // SAFETY: AVX2 (this function's feature, the caller's check).
    unsafe {
        if queue.slots_fit(graph.weight_range.1) {
            dijkstra_buckets_avx2_impl::<true>(graph, source, queue, map)
        } else {
            dijkstra_buckets_avx2_impl::<false>(graph, source, queue, map)
        }
    }
}

/// [`dijkstra_buckets_avx2`], the ring slots of the improved neighbours found in
/// lanes (`WIDE`) or one by one.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dijkstra_buckets_avx2_impl<const WIDE: bool>(
    graph: &Graph,
    source: usize,
    queue: &mut BucketQueue,
    map: &mut GeodesicMap,
) {
    let w = graph.width;
    let n = graph.width * graph.height;
    assert!(map.dist.len() >= n && map.parent.len() >= n && queue.links.len() >= n);
    dijkstra_run(graph, source, queue, map, |queue, map, u, du| {
        let ui = u as usize;
        if !(ui > w && ui + w + 1 < n) {
            relax_scalar(graph, queue, map, u, du);
            return;
        }
        // SAFETY: ui is inside the image's inner rows (checked just above), and
        // `dist` holds n values (asserted before the run).
        let (mut m, nd) = unsafe { improved8(graph, &map.dist, ui, du) };
        if m == 0 {
            return;
        }
        // SAFETY: AVX2 (this function's feature); with WIDE every distance fits.
        let slots = if WIDE {
            unsafe { queue.slots8(&nd) }
        } else {
            [0; 8]
        };
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            let v = (ui as isize + graph.offsets[k]) as usize;
            // SAFETY: v is a neighbour of ui, inside 0..n (checked above), and
            // `dist`, `parent` and the queue hold n entries (asserted); the slots
            // are masked into the ring.
            unsafe {
                *map.dist.get_unchecked_mut(v) = nd[k];
                *map.parent.get_unchecked_mut(v) = u;
                if WIDE {
                    queue.push_to_slot_unchecked(v as u32, slots[k] as usize);
                } else {
                    queue.push_or_decrease_unchecked(v as u32, nd[k]);
                }
            }
        }
    });
}

/// The eight tentative distances `du + w` of pixel `ui`'s grid edges, and the mask
/// of those below the neighbours' distances (in direction order; a missing edge's
/// infinite weight never is), in one comparison.
///
/// # Safety
/// The processor has AVX2; `ui` lies in rows 1 ..= height − 2 with a column
/// neighbour each side (`width < ui` and `ui + width + 1 < width × height`), and
/// `dist` holds `width × height` values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn improved8(graph: &Graph, dist: &[f32], ui: usize, du: f32) -> (u32, [f32; 8]) {
    use std::arch::x86_64::*;
    let w = graph.width;
    let ws = &graph.weights[ui];
    // SAFETY: every index read, ui − w − 1 ..= ui + w + 1 (the 4-wide loads read
    // one past the row above and this row, one before the row below, all within
    // that range), lies in 0..n (the caller's contract).
    unsafe {
        let nd = _mm256_add_ps(_mm256_set1_ps(du), _mm256_loadu_ps(ws.as_ptr()));
        let d = dist.as_ptr().add(ui);
        // The row above (ui − w − 1 ..), this row (ui − 1 ..) and the row below
        // (ui + w − 2 ..) as three 4-wide loads, then [a0 a1 a2 m0 | m2 b0 b1 b2]:
        // the neighbours in direction order.
        let a = _mm_loadu_ps(d.sub(w + 1));
        let m = _mm_loadu_ps(d.sub(1));
        let b = _mm_loadu_ps(d.add(w - 2));
        let lo = _mm_blend_ps::<0b1000>(a, _mm_permute_ps::<0b00_00_00_00>(m));
        let hi = _mm_blend_ps::<0b0001>(b, _mm_permute_ps::<0b10_10_10_10>(m));
        let dv = _mm256_set_m128(hi, lo);
        let mut out = [0.0f32; 8];
        _mm256_storeu_ps(out.as_mut_ptr(), nd);
        let m = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(nd, dv)) as u32;
        (m, out)
    }
}

impl BucketQueue {
    /// The ring slots of eight distances at once (AVX2): [`BucketQueue::bucket`]
    /// masked into the ring (the same product, truncation, floor at the current
    /// bucket and mask), for distances under 2³¹ bucket widths, where the 32-bit
    /// truncation is `bucket`'s (see [`BucketQueue::slots_fit`]).
    ///
    /// # Safety
    /// The processor has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn slots8(&self, d: &[f32; 8]) -> [u32; 8] {
        use std::arch::x86_64::*;
        // SAFETY: AVX2 (the caller's contract); `d` and `out` hold 8 values.
        unsafe {
            let t = _mm256_cvttps_epi32(_mm256_mul_ps(
                _mm256_loadu_ps(d.as_ptr()),
                _mm256_set1_ps(self.inv_width),
            ));
            let b = _mm256_max_epi32(t, _mm256_set1_epi32(self.cur as i32));
            let s = _mm256_and_si256(b, _mm256_set1_epi32((self.ring - 1) as i32));
            let mut out = [0u32; 8];
            _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, s);
            out
        }
    }

    /// Whether every distance a run from one source on a graph of at most this
    /// queue's capacity in nodes and edges up to `heaviest` can reach (a path
    /// over every node at most), and so every bucket, lies below 2³¹ bucket
    /// widths (after [`BucketQueue::reset`]): then [`BucketQueue::slots8`] is
    /// exact. (A 640 × 480 image on the widest ring: under 1.3 · 10⁹.)
    fn slots_fit(&self, heaviest: f32) -> bool {
        if self.narrow {
            return false;
        }
        let most = self.links.len() as f64 * heaviest as f64 * self.inv_width as f64;
        most < (1u64 << 30) as f64
    }
}

/// A priority queue of pixels by distance, as Dijkstra on the grid uses it.
trait PixelQueue {
    fn push_or_decrease(&mut self, node: u32, d: f32);
    fn pop(&mut self) -> Option<u32>;
    /// [`PixelQueue::pop`], and the nodes likely popped next (`NONE` where
    /// unknown), for prefetching.
    fn pop_upcoming(&mut self) -> Option<(u32, [u32; 2])> {
        self.pop().map(|u| (u, [NONE; 2]))
    }
}

impl PixelQueue for BucketQueue {
    #[inline(always)]
    fn push_or_decrease(&mut self, node: u32, d: f32) {
        BucketQueue::push_or_decrease(self, node, d)
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<u32> {
        BucketQueue::pop(self)
    }
    #[inline(always)]
    fn pop_upcoming(&mut self) -> Option<(u32, [u32; 2])> {
        // The popped node's successor in its bucket is popped next, then that
        // one's (this node's edges never reach into its own bucket).
        let (u, h) = self.pop_next()?;
        Some((u, [h, self.next_of(h)]))
    }
}

impl PixelQueue for RadixHeap {
    #[inline(always)]
    fn push_or_decrease(&mut self, node: u32, d: f32) {
        RadixHeap::push_or_decrease(self, node, d.to_bits())
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<u32> {
        RadixHeap::pop(self).map(|(n, _)| n)
    }
}

/// Dijkstra over the grid graph and its bridges, on either queue.
#[inline(always)]
fn dijkstra_grid<Q: PixelQueue>(
    graph: &Graph,
    source: usize,
    queue: &mut Q,
    map: &mut GeodesicMap,
) {
    dijkstra_run(graph, source, queue, map, |queue, map, u, du| {
        relax_scalar(graph, queue, map, u, du)
    });
}

/// The eight edges of the settled node `u` (at `du`) relaxed one by one.
#[inline(always)]
fn relax_scalar<Q: PixelQueue>(
    graph: &Graph,
    queue: &mut Q,
    map: &mut GeodesicMap,
    u: u32,
    du: f32,
) {
    let ui = u as usize;
    let ws = &graph.weights[ui];
    for k in 0..8 {
        let wk = ws[k];
        if wk == NO_EDGE {
            continue;
        }
        let v = (ui as isize + graph.offsets[k]) as usize;
        let nd = du + wk;
        if nd < map.dist[v] {
            map.dist[v] = nd;
            map.parent[v] = u;
            queue.push_or_decrease(v as u32, nd);
        }
    }
}

/// The nodes popped next: their edges fetched while this one is relaxed.
#[inline(always)]
fn prefetch_weights(graph: &Graph, upcoming: [u32; 2]) {
    #[cfg(target_arch = "x86_64")]
    for next in upcoming {
        // A hint, reading nothing, of any address (that of `NONE` too: the
        // pointer is only formed, by wrapping arithmetic, never read).
        let at = graph.weights.as_ptr().wrapping_add(next as usize);
        // SAFETY: a prefetch never faults and has no effect but on the cache.
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>(at as *const i8);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (graph, upcoming);
}

/// Dijkstra's loop: settles nodes in queue order, bookkeeping the settling order and
/// its per-block extremes; `relax8(queue, map, u, du)` relaxes the eight grid edges
/// of each settled node, the bridges are relaxed here.
#[inline(always)]
fn dijkstra_run<Q: PixelQueue>(
    graph: &Graph,
    source: usize,
    queue: &mut Q,
    map: &mut GeodesicMap,
    mut relax8: impl FnMut(&mut Q, &mut GeodesicMap, u32, f32),
) {
    map.reset_finite(graph, source);
    map.clear();
    map.dist[source] = 0.0;
    map.parent[source] = source as u32;
    queue.push_or_decrease(source as u32, 0.0);
    let mut far = 0.0f32;
    let mut near = f32::INFINITY;
    // Most frames have no bridges: their per-pixel heads are not even read.
    let bridged = graph.bridge_count() > 0;
    while let Some((u, upcoming)) = queue.pop_upcoming() {
        prefetch_weights(graph, upcoming);
        let ui = u as usize;
        map.order[map.settled] = u;
        map.settled += 1;
        let du = map.dist[ui];
        // `f32::max` and `min` without their NaN handling, which they need not do
        // here: the same values (a NaN `du` leaves both as they are, as there).
        far = if du > far { du } else { far };
        near = if du < near { du } else { near };
        if map.settled % BLOCK == 0 {
            map.block_max[map.settled / BLOCK - 1] = far;
            map.block_min[map.settled / BLOCK - 1] = near;
            near = f32::INFINITY;
        }
        relax8(queue, map, u, du);
        if !bridged {
            continue;
        }
        let mut b = graph.bridge_head[ui];
        while b != NO_BRIDGE {
            let br = graph.bridges[b as usize];
            let v = br.to as usize;
            let nd = du + br.weight;
            if nd < map.dist[v] {
                map.dist[v] = nd;
                map.parent[v] = u;
                queue.push_or_decrease(v as u32, nd);
            }
            b = br.next;
        }
    }
    map.far = far;
    map.blocks = map.settled / BLOCK;
}

/// Brings `map`, a finished run on `graph`, up to date after the graph changed:
/// bridges added from index `first_bridge` of its bridge list on (a pair per
/// bridge, as [`Graph::add_bridge`] stores them) and grid edges removed by
/// [`Graph::cut`] (the graph's log of them). The pixels whose shortest path ran
/// over a removed edge (the subtrees below them) lose their distances; they, the
/// parts newly joined by the bridges and the pixels a bridge brings nearer are
/// settled again by Dijkstra, started from their neighbours that kept their
/// distances. The distances are those of a run from scratch on the changed graph,
/// bit for bit (each pixel's distance is the least `d(u) + w` over its edges: the
/// same sums); the pixels settled again move to the end of the settling order,
/// which stays a topological order of the tree, and the order's block summaries
/// are recomputed. Where equal sums tie, a parent may differ from a run from
/// scratch. Returns false, leaving `map` as it was, when the graph's log of cuts
/// overflowed (a run from scratch is then needed).
#[must_use = "false means the map was not updated: run from scratch"]
pub fn geodesic_update(
    graph: &Graph,
    first_bridge: usize,
    heap: &mut RadixHeap,
    map: &mut GeodesicMap,
) -> bool {
    update_impl(graph, first_bridge, None, heap, map, true)
}

/// [`geodesic_update`] on the bucket queue where the span of the distances to
/// settle allows it (at most [`MAX_RING`] buckets from the lowest seed to the
/// highest plus the heaviest edge), else on the radix heap: the same distances bit
/// for bit (each the least sum over its neighbours, as any exact Dijkstra finds
/// it), the settling order agreeing with the heap's up to one bucket (so a parent
/// can differ where equal sums tie, as between a run from scratch and an update).
#[must_use = "false means the map was not updated: run from scratch"]
pub fn geodesic_update_fast(
    graph: &Graph,
    first_bridge: usize,
    queue: &mut BucketQueue,
    heap: &mut RadixHeap,
    map: &mut GeodesicMap,
) -> bool {
    update_impl(graph, first_bridge, Some(queue), heap, map, true)
}

/// [`geodesic_update`] (`queue` `None`) or [`geodesic_update_fast`], its settling
/// loop vectorised (`wide`, where the processor has AVX2) or the plain one (the
/// reference the property test holds it to).
fn update_impl(
    graph: &Graph,
    first_bridge: usize,
    queue: Option<&mut BucketQueue>,
    heap: &mut RadixHeap,
    map: &mut GeodesicMap,
    wide: bool,
) -> bool {
    debug_assert!(first_bridge % 2 == 0);
    let Some(cuts) = graph.cuts() else {
        return false;
    };
    heap.reset_floor();
    // The new bridges' ends may be reached now: the next run sets them back.
    if map.fin_width == graph.width {
        for br in graph.bridges.iter().skip(first_bridge) {
            map.widen_to(br.to as usize, graph.width);
        }
    }
    map.version += 1;
    map.stamp = map.stamp.wrapping_add(1);
    if map.stamp == 0 {
        map.mark.fill(0);
        map.stamp = 1;
    }
    let stamp = map.stamp;
    let old = map.settled;
    // `mark[v] == stamp`: v is settled anew (lost its distance, newly reached, or
    // brought nearer) and goes to the end of the order when popped.
    // The pixels hanging on a removed edge, then everything below them in the
    // tree (children found as the neighbours, by edge or bridge, whose parent is
    // the pixel; a child by a removed edge is one of the first).
    let mut lost = 0;
    for (i, k) in cuts {
        let j = graph.neighbour(i, k);
        for (p, c) in [(i, j), (j, i)] {
            if map.parent[c] as usize == p && map.dist[c].is_finite() && map.mark[c] != stamp {
                map.mark[c] = stamp;
                map.stack[lost] = c as u32;
                lost += 1;
            }
        }
    }
    // The vectorised steps (`fast`) do what the plain ones do, in the same order;
    // they keep the old order in place until the end, where one pass drops the
    // pixels settled anew from it (the plain steps drop the lost ones first and
    // those brought nearer after the settling), from the first that left it on.
    #[cfg(target_arch = "x86_64")]
    let fast = wide && std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let fast = false;
    #[cfg(target_arch = "x86_64")]
    if fast {
        // SAFETY: the processor has AVX2 (checked just above).
        lost = unsafe { lose_subtrees_avx2(graph, map, stamp, lost) };
    }
    if !fast {
        lost = lose_subtrees(graph, map, stamp, lost);
    }
    if lost > 0 {
        for &v in &map.stack[..lost] {
            map.dist[v as usize] = f32::INFINITY;
        }
        // Each lost pixel from its neighbours that kept their distances (queued
        // below).
        #[cfg(target_arch = "x86_64")]
        if fast {
            // SAFETY: the processor has AVX2 (checked above).
            unsafe { reseed_avx2(graph, map, stamp, lost) };
        }
        if !fast {
            for n in 0..lost {
                let v = map.stack[n] as usize;
                reseed_one(graph, map, stamp, v);
            }
            // The order without them.
            let mut kept = 0;
            for i in 0..old {
                let v = map.order[i];
                if map.mark[v as usize] != stamp {
                    map.order[kept] = v;
                    kept += 1;
                }
            }
            map.settled = kept;
        }
    }
    let kept = map.settled;
    let new = &graph.bridges[first_bridge.min(graph.bridges.len())..];
    // The new bridges' relaxations first, unqueued; then the lost pixels with a
    // distance again and the bridges' ends that got a new one are queued: on the
    // bucket queue if asked for and their span fits its ring, else the heap.
    let mut nearer = false;
    for pair in new.chunks_exact(2) {
        let (a, b) = (pair[1].to as usize, pair[0].to as usize);
        let w = pair[0].weight;
        for (u, v) in [(a, b), (b, a)] {
            let du = map.dist[u];
            if du.is_finite() {
                relax_unqueued(map, stamp, &mut nearer, u as u32, v, du + w);
            }
        }
    }
    let buckets = queue.and_then(|q| {
        let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
        let seeds = map.stack[..lost]
            .iter()
            .copied()
            .chain(new.iter().map(|b| b.to));
        for v in seeds {
            let d = map.dist[v as usize];
            if map.mark[v as usize] == stamp && d.is_finite() {
                lo = lo.min(d);
                hi = hi.max(d);
            }
        }
        let (light, heavy) = graph.weight_range;
        (graph.edges > 0 && lo.is_finite() && q.reset_span(light, heavy, lo, hi)).then_some(q)
    });
    nearer |= match buckets {
        Some(q) => settle_update(graph, q, map, stamp, lost, new, wide),
        None => settle_update(graph, heap, map, stamp, lost, new, wide),
    };
    if fast {
        if lost > 0 || nearer {
            // The lost pixels and the kept ones brought nearer leave their old
            // places (those settled again are at the end): the order before the
            // first of them and its summaries stay as they are.
            let first = map.order[..old]
                .iter()
                .position(|&v| map.mark[v as usize] == stamp)
                .unwrap_or(old);
            let mut n = first;
            for i in first..map.settled {
                let v = map.order[i];
                if i >= old || map.mark[v as usize] != stamp {
                    map.order[n] = v;
                    n += 1;
                }
            }
            map.settled = n;
            map.summarise_from(first);
        } else {
            map.summarise_from(old);
        }
        return true;
    }
    if nearer {
        // Kept pixels brought nearer are in the order twice: drop the first.
        let mut n = 0;
        for i in 0..map.settled {
            let v = map.order[i];
            if i >= kept || map.mark[v as usize] != stamp {
                map.order[n] = v;
                n += 1;
            }
        }
        map.settled = n;
    }
    // A pixel settled anew can lower the summaries of the blocks it left.
    map.summarise_from(if lost > 0 || nearer { 0 } else { old });
    true
}

/// [`geodesic_update`]'s search of the subtrees below the pixels that hung on a
/// removed edge, `map.stack[..lost]`: the neighbours, by edge or bridge, whose
/// parent is a lost pixel are lost too (marked and stacked, breadth first). Returns
/// the number of lost pixels.
fn lose_subtrees(graph: &Graph, map: &mut GeodesicMap, stamp: u32, mut lost: usize) -> usize {
    let mut head = 0;
    while head < lost {
        let u = map.stack[head] as usize;
        head += 1;
        lose_children(graph, map, stamp, &mut lost, u);
    }
    lost
}

/// The children of lost pixel `u` (edges in direction order, then bridges) stacked
/// as lost, for [`lose_subtrees`].
#[inline(always)]
fn lose_children(graph: &Graph, map: &mut GeodesicMap, stamp: u32, lost: &mut usize, u: usize) {
    for (v, _) in graph.links(u) {
        if map.parent[v] as usize == u && map.dist[v].is_finite() && map.mark[v] != stamp {
            map.mark[v] = stamp;
            map.stack[*lost] = v as u32;
            *lost += 1;
        }
    }
}

/// Lost pixel `v`'s distance from its neighbours that kept theirs: the least
/// `d(u) + w`, the first such neighbour (edges in direction order, then bridges)
/// its parent.
#[inline(always)]
fn reseed_one(graph: &Graph, map: &mut GeodesicMap, stamp: u32, v: usize) {
    for (u, w) in graph.links(v) {
        let nd = map.dist[u] + w;
        if map.mark[u] != stamp && nd < map.dist[v] {
            map.dist[v] = nd;
            map.parent[v] = u as u32;
        }
    }
}

/// [`lose_subtrees`] with each pixel's eight grid neighbours screened at once
/// (AVX2): the edges present and the parents equal to the pixel in one comparison
/// each, then only those neighbours looked at, in direction order, then the
/// bridges; the same pixels stacked in the same order. Pixels in the image's first
/// and last rows take the plain path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lose_subtrees_avx2(
    graph: &Graph,
    map: &mut GeodesicMap,
    stamp: u32,
    mut lost: usize,
) -> usize {
    use std::arch::x86_64::*;
    let w = graph.width;
    let n = graph.width * graph.height;
    assert!(map.parent.len() >= n && map.dist.len() >= n && map.mark.len() >= n);
    assert!(graph.weights.len() >= n && map.stack.len() >= n);
    let mut head = 0;
    while head < lost {
        let u = map.stack[head] as usize;
        head += 1;
        if !(u > w && u + w + 1 < n) {
            lose_children(graph, map, stamp, &mut lost, u);
            continue;
        }
        // SAFETY: u is inside the image's inner rows (checked just above), so its
        // eight neighbours u ± w ± 1 lie in 0..n, which `parent` holds (asserted).
        let m = unsafe {
            let has = _mm256_cmp_ps::<_CMP_NEQ_OQ>(
                _mm256_loadu_ps(graph.weights[u].as_ptr()),
                _mm256_set1_ps(NO_EDGE),
            );
            let p = map.parent.as_ptr().add(u);
            let pv = _mm256_setr_epi32(
                *p.sub(w + 1) as i32,
                *p.sub(w) as i32,
                *p.sub(w - 1) as i32,
                *p.sub(1) as i32,
                *p.add(1) as i32,
                *p.add(w - 1) as i32,
                *p.add(w) as i32,
                *p.add(w + 1) as i32,
            );
            let eq = _mm256_cmpeq_epi32(pv, _mm256_set1_epi32(u as i32));
            _mm256_movemask_ps(_mm256_and_ps(has, _mm256_castsi256_ps(eq))) as u32
        };
        let mut m = m;
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            let v = (u as isize + graph.offsets[k]) as usize;
            if map.dist[v].is_finite() && map.mark[v] != stamp {
                map.mark[v] = stamp;
                map.stack[lost] = v as u32;
                lost += 1;
            }
        }
        let mut b = graph.bridge_head[u];
        while b != NO_BRIDGE {
            let br = graph.bridges[b as usize];
            b = br.next;
            let v = br.to as usize;
            if map.parent[v] as usize == u && map.dist[v].is_finite() && map.mark[v] != stamp {
                map.mark[v] = stamp;
                map.stack[lost] = v as u32;
                lost += 1;
            }
        }
    }
    lost
}

/// [`reseed_one`] for each of the `lost` pixels stacked, with the eight grid
/// neighbours' sums `d(u) + w` taken at once (AVX2), those settled anew left out:
/// their least, at the first neighbour holding it, as the plain loop's strict
/// comparisons leave it; then the bridges in order. Pixels in the image's first
/// and last rows take the plain path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn reseed_avx2(graph: &Graph, map: &mut GeodesicMap, stamp: u32, lost: usize) {
    use std::arch::x86_64::*;
    let w = graph.width;
    let n = graph.width * graph.height;
    assert!(map.parent.len() >= n && map.dist.len() >= n && map.mark.len() >= n);
    assert!(graph.weights.len() >= n && lost <= map.stack.len());
    for i in 0..lost {
        let v = map.stack[i] as usize;
        if !(v > w && v + w + 1 < n) {
            reseed_one(graph, map, stamp, v);
            continue;
        }
        // SAFETY: v is inside the image's inner rows (checked just above), so its
        // eight neighbours lie in 0..n, which `dist` and `mark` hold (asserted).
        let (best, m) = unsafe {
            let d = map.dist.as_ptr().add(v);
            let dv = _mm256_setr_ps(
                *d.sub(w + 1),
                *d.sub(w),
                *d.sub(w - 1),
                *d.sub(1),
                *d.add(1),
                *d.add(w - 1),
                *d.add(w),
                *d.add(w + 1),
            );
            let k = map.mark.as_ptr().add(v);
            let kv = _mm256_setr_epi32(
                *k.sub(w + 1) as i32,
                *k.sub(w) as i32,
                *k.sub(w - 1) as i32,
                *k.sub(1) as i32,
                *k.add(1) as i32,
                *k.add(w - 1) as i32,
                *k.add(w) as i32,
                *k.add(w + 1) as i32,
            );
            let anew = _mm256_castsi256_ps(_mm256_cmpeq_epi32(kv, _mm256_set1_epi32(stamp as i32)));
            let inf = _mm256_set1_ps(f32::INFINITY);
            let nd = _mm256_add_ps(dv, _mm256_loadu_ps(graph.weights[v].as_ptr()));
            // (A missing edge's weight and an unreached neighbour's distance are
            // infinite: so is their sum.)
            let nd = _mm256_blendv_ps(nd, inf, anew);
            let lo = _mm256_min_ps(nd, _mm256_permute2f128_ps::<1>(nd, nd));
            let lo = _mm256_min_ps(lo, _mm256_shuffle_ps::<0b01_00_11_10>(lo, lo));
            let lo = _mm256_min_ps(lo, _mm256_shuffle_ps::<0b10_11_00_01>(lo, lo));
            let best = _mm256_cvtss_f32(lo);
            let m = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(nd, lo)) as u32;
            (best, m)
        };
        // (dist[v] is infinite: lost pixels start from nothing.)
        if best < map.dist[v] {
            let k = m.trailing_zeros() as usize;
            map.dist[v] = best;
            map.parent[v] = (v as isize + graph.offsets[k]) as u32;
        }
        let mut b = graph.bridge_head[v];
        while b != NO_BRIDGE {
            let br = graph.bridges[b as usize];
            b = br.next;
            let u = br.to as usize;
            let nd = map.dist[u] + br.weight;
            if map.mark[u] != stamp && nd < map.dist[v] {
                map.dist[v] = nd;
                map.parent[v] = u as u32;
            }
        }
    }
}

/// The settling of [`geodesic_update`] on `queue`: the lost pixels with a
/// distance again and the new bridges' ends that got one (relaxed before) queued,
/// then Dijkstra's loop until the queue is empty (vectorised where `wide` and the
/// processor has AVX2). Returns whether a kept pixel was brought nearer.
#[inline(always)]
fn settle_update<Q: PixelQueue>(
    graph: &Graph,
    queue: &mut Q,
    map: &mut GeodesicMap,
    stamp: u32,
    lost: usize,
    new: &[crate::graph::Bridge],
    wide: bool,
) -> bool {
    for n in 0..lost {
        let v = map.stack[n];
        let d = map.dist[v as usize];
        if d.is_finite() {
            queue.push_or_decrease(v, d);
        }
    }
    let mut nearer = false;
    for b in new {
        let (v, d) = (b.to, map.dist[b.to as usize]);
        if map.mark[v as usize] == stamp && d.is_finite() {
            queue.push_or_decrease(v, d);
        }
    }
    #[cfg(target_arch = "x86_64")]
    if wide && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        nearer |= unsafe { settle_update_avx2(graph, queue, map, stamp) };
    }
    // (Without AVX2, or as the reference: all of it here; after the vectorised
    // loop the queue is empty.)
    while let Some(u) = queue.pop() {
        let ui = u as usize;
        map.order[map.settled] = u;
        map.settled += 1;
        let du = map.dist[ui];
        for (v, w) in graph.links(ui) {
            relax_update(map, queue, stamp, &mut nearer, u, v, du + w);
        }
    }
    nearer
}

/// [`relax_update`] without queueing `v`; true when `v` got nearer.
#[inline(always)]
fn relax_unqueued(
    map: &mut GeodesicMap,
    stamp: u32,
    nearer: &mut bool,
    u: u32,
    v: usize,
    nd: f32,
) -> bool {
    if nd < map.dist[v] {
        if map.mark[v] != stamp {
            *nearer |= map.dist[v].is_finite();
            map.mark[v] = stamp;
        }
        map.dist[v] = nd;
        map.parent[v] = u;
        return true;
    }
    false
}

/// One relaxation of [`geodesic_update`]: `v` at `nd` through `u` if nearer,
/// marked as settled anew (`nearer` set when it had a distance: a kept pixel
/// brought nearer, still in the order, moved to its end afterwards).
#[inline(always)]
fn relax_update<Q: PixelQueue>(
    map: &mut GeodesicMap,
    queue: &mut Q,
    stamp: u32,
    nearer: &mut bool,
    u: u32,
    v: usize,
    nd: f32,
) {
    if relax_unqueued(map, stamp, nearer, u, v, nd) {
        queue.push_or_decrease(v as u32, nd);
    }
}

/// [`geodesic_update`]'s settling loop with each node's eight grid relaxations
/// screened at once (AVX2), as [`dijkstra_buckets_avx2`] does: `d(u) + w` against
/// the neighbours' distances in one comparison, then only the improved neighbours
/// relaxed, in the plain loop's order (grid edges by direction, then bridges), so
/// the same heap operations, distances, parents, marks and order. Nodes in the
/// image's first and last rows take the plain path. Returns whether a kept pixel
/// was brought nearer.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn settle_update_avx2<Q: PixelQueue>(
    graph: &Graph,
    heap: &mut Q,
    map: &mut GeodesicMap,
    stamp: u32,
) -> bool {
    let w = graph.width;
    let n = graph.width * graph.height;
    assert!(map.dist.len() >= n && graph.weights.len() >= n);
    let mut nearer = false;
    while let Some((u, upcoming)) = heap.pop_upcoming() {
        prefetch_weights(graph, upcoming);
        let ui = u as usize;
        map.order[map.settled] = u;
        map.settled += 1;
        let du = map.dist[ui];
        if !(ui > w && ui + w + 1 < n) {
            for (v, wt) in graph.links(ui) {
                relax_update(map, heap, stamp, &mut nearer, u, v, du + wt);
            }
            continue;
        }
        // SAFETY: ui is inside the image's inner rows (checked just above), and
        // `dist` holds n values (asserted before the loop).
        let (mut m, nd) = unsafe { improved8(graph, &map.dist, ui, du) };
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            let v = (ui as isize + graph.offsets[k]) as usize;
            relax_update(map, heap, stamp, &mut nearer, u, v, nd[k]);
        }
        let mut b = graph.bridge_head[ui];
        while b != NO_BRIDGE {
            let br = graph.bridges[b as usize];
            b = br.next;
            relax_update(
                map,
                heap,
                stamp,
                &mut nearer,
                u,
                br.to as usize,
                du + br.weight,
            );
        }
    }
    nearer
}

/// Distances and the shortest-path tree of one Dijkstra run on the pixel grid.
#[derive(Debug, Clone)]
pub struct GeodesicMap {
    /// Geodesic distance of every pixel from the sources, metres; `f32::INFINITY`
    /// where unreached, over the whole image, for graphs whose grid edges lie
    /// inside their [`Graph::row_span`]s, as [`crate::graph::build_graph`]'s do
    /// (each run sets back to infinity only the spans where the last run and its
    /// updates could reach: those, the source and the bridges' ends; distances
    /// written here by hand must stay inside them).
    pub dist: Vec<f32>,
    /// Predecessor on a shortest path (the source points to itself).
    pub parent: Vec<u32>,
    /// Reached pixels in the order Dijkstra settled them (`order[..settled]`).
    pub order: Vec<u32>,
    /// Number of reached pixels.
    pub settled: usize,
    /// The farthest reached distance.
    pub far: f32,
    /// `block_max[b]`: the largest distance among `order[..(b + 1) × BLOCK]` (the
    /// settling order is sorted only up to a bucket), for the first `blocks` blocks.
    block_max: Vec<f32>,
    /// `block_min[b]`: the smallest distance among `order[b × BLOCK..(b + 1) × BLOCK]`.
    block_min: Vec<f32>,
    blocks: usize,
    /// Per pixel, the stamp of the last [`geodesic_update`] that settled it anew.
    mark: Vec<u32>,
    stamp: u32,
    /// Scratch of [`geodesic_update`]: the pixels that lost their distances.
    stack: Vec<u32>,
    /// Runs and updates so far (see [`GeodesicMap::version`]).
    version: u64,
    /// Per image row (of `fin_width` pixels), the columns `[a, b)` packed as
    /// `a | b << 32` that hold every finite distance of the row (rows
    /// `fin_rows`, the others none): set by each run from the graph's spans, the
    /// source and the bridges' ends, widened by updates' new bridges.
    fin: Vec<u64>,
    fin_rows: (usize, usize),
    /// Row length `fin` is laid out for (0: unknown, every pixel may be finite).
    fin_width: usize,
}

/// Settled pixels per entry of [`GeodesicMap`]'s running maxima.
const BLOCK: usize = 256;

impl GeodesicMap {
    /// Buffers for `n` pixels.
    pub fn new(n: usize) -> Self {
        GeodesicMap {
            dist: vec![f32::INFINITY; n],
            parent: vec![0; n],
            // Twice: an update appends pixels brought nearer before it drops
            // their old places.
            order: vec![0; 2 * n],
            settled: 0,
            far: 0.0,
            block_max: vec![0.0; n / BLOCK + 1],
            block_min: vec![0.0; n / BLOCK + 1],
            blocks: 0,
            mark: vec![0; n],
            stamp: 0,
            stack: vec![0; n],
            version: 0,
            // (At most n rows; zeros, so pages never touched are never mapped.)
            fin: vec![0; n],
            fin_rows: (0, 0),
            fin_width: 0,
        }
    }

    /// Sets back to infinity every finite distance (those inside the spans the
    /// last run and its updates noted), then notes the spans a run on `graph`
    /// from `source` can reach: each row's span of the graph's region, widened
    /// to the source and to every bridge's ends.
    fn reset_finite(&mut self, graph: &Graph, source: usize) {
        let w = graph.width;
        if self.fin_width == w {
            for y in self.fin_rows.0..self.fin_rows.1 {
                let s = std::mem::replace(&mut self.fin[y], 0);
                let (a, b) = ((s as u32) as usize, (s >> 32) as usize);
                if a < b {
                    self.dist[y * w + a..y * w + b].fill(f32::INFINITY);
                }
            }
        } else {
            self.dist.fill(f32::INFINITY);
            self.fin.fill(0);
            self.fin_width = w;
        }
        let roi = graph.roi;
        self.fin_rows = (roi.y0, roi.y1);
        for y in roi.y0..roi.y1 {
            let (a, b) = graph.row_span(y);
            self.fin[y] = a as u64 | (b as u64) << 32;
        }
        self.widen_to(source, w);
        for br in graph.bridges.iter() {
            self.widen_to(br.to as usize, w);
        }
    }

    /// Widens the noted spans to pixel `p` (rows of `w` pixels).
    fn widen_to(&mut self, p: usize, w: usize) {
        let (x, y) = (p % w, p / w);
        let (y0, y1) = self.fin_rows;
        if y0 >= y1 {
            self.fin_rows = (y, y + 1);
        } else if y < y0 {
            self.fin[y..y0].fill(0);
            self.fin_rows.0 = y;
        } else if y >= y1 {
            self.fin[y1..=y].fill(0);
            self.fin_rows.1 = y + 1;
        }
        let s = self.fin[y];
        let (a, b) = ((s as u32) as usize, (s >> 32) as usize);
        let (a, b) = if a < b {
            (a.min(x), b.max(x + 1))
        } else {
            (x, x + 1)
        };
        self.fin[y] = a as u64 | (b as u64) << 32;
    }

    /// Empties it (no pixel reached).
    pub fn clear(&mut self) {
        self.version += 1;
        self.settled = 0;
        self.blocks = 0;
    }

    /// The number of runs and updates made so far: what was computed from the
    /// distances is known to still hold while this stays the same (changes made
    /// through the public fields directly are not counted).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Recomputes `far` and the block summaries of the settling order from
    /// position `start` on (the ones before are kept).
    fn summarise_from(&mut self, start: usize) {
        let first = (start / BLOCK).min(self.blocks);
        let mut far = if first == 0 {
            0.0f32
        } else {
            self.block_max[first - 1]
        };
        let mut near = f32::INFINITY;
        for i in first * BLOCK..self.settled {
            let d = self.dist[self.order[i] as usize];
            far = far.max(d);
            near = near.min(d);
            if (i + 1) % BLOCK == 0 {
                self.block_max[i / BLOCK] = far;
                self.block_min[i / BLOCK] = near;
                near = f32::INFINITY;
            }
        }
        self.far = far;
        self.blocks = self.settled / BLOCK;
    }

    /// A head of [`Self::reached`] that holds every reached pixel nearer than
    /// `tau` (and some farther ones).
    pub fn reached_within(&self, tau: f32) -> &[u32] {
        let blocks = self.blocks.min(self.settled / BLOCK);
        if blocks == 0 {
            return self.reached();
        }
        // Past the last block holding a distance below τ, only the unfinished
        // block at the end (not summarised) can hold one.
        let tail = &self.order[blocks * BLOCK..self.settled];
        if tail.iter().any(|&u| self.dist[u as usize] < tau) {
            return self.reached();
        }
        let end = self.block_min[..blocks]
            .iter()
            .rposition(|&m| m < tau)
            .map_or(0, |b| (b + 1) * BLOCK);
        &self.order[..end]
    }

    /// A tail of [`Self::reached`], in the same order, that holds every reached
    /// pixel farther than `tau` (and some nearer ones): the part worth scanning for
    /// them.
    pub fn reached_beyond(&self, tau: f32) -> &[u32] {
        let blocks = self.blocks.min(self.settled / BLOCK);
        // The maxima grow block by block: the first block that exceeds τ.
        let b = self.block_max[..blocks].partition_point(|&m| !(m > tau));
        &self.order[(b * BLOCK).min(self.settled)..self.settled]
    }

    /// The reached pixels, nearest first.
    pub fn reached(&self) -> &[u32] {
        &self.order[..self.settled]
    }

    /// The farthest reached distance.
    pub fn max_dist(&self) -> f32 {
        if self.settled == 0 {
            0.0
        } else {
            self.far
        }
    }
}

/// Dijkstra from `source` over the grid graph, writing `map`; every unreached pixel
/// holds `INFINITY`. `heap` must hold every pixel.
pub fn geodesic_grid(graph: &Graph, source: usize, heap: &mut RadixHeap, map: &mut GeodesicMap) {
    heap.reset_floor();
    dijkstra_grid(graph, source, heap, map);
}

/// A graph in compressed sparse row form: the edges of node `u` are
/// `targets[offsets[u]..offsets[u + 1]]` with `weights` alike.
#[derive(Debug, Clone, Default)]
pub struct Csr {
    /// Row starts, `nodes + 1` entries.
    pub offsets: Vec<usize>,
    /// Edge targets.
    pub targets: Vec<u32>,
    /// Non-negative edge weights.
    pub weights: Vec<f32>,
}

impl Csr {
    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// The grid graph's edges in CSR form (for tests and benchmarks; allocates).
    /// Pixels off the foreground keep whatever edges their weights hold (see
    /// [`Graph::weights`]): no edge from the foreground leads to them.
    pub fn from_grid(graph: &Graph) -> Csr {
        let n = graph.width * graph.height;
        let mut csr = Csr {
            offsets: Vec::with_capacity(n + 1),
            ..Default::default()
        };
        csr.offsets.push(0);
        for i in 0..n {
            let (x, y) = (i % graph.width, i / graph.width);
            let inside =
                x >= graph.roi.x0 && x < graph.roi.x1 && y >= graph.roi.y0 && y < graph.roi.y1;
            if inside {
                for k in 0..8 {
                    let wk = graph.weights[i][k];
                    if wk != NO_EDGE {
                        csr.targets.push(graph.neighbour(i, k) as u32);
                        csr.weights.push(wk);
                    }
                }
                let mut b = graph.bridge_head[i];
                while b != crate::graph::NO_BRIDGE {
                    let br = graph.bridges[b as usize];
                    csr.targets.push(br.to);
                    csr.weights.push(br.weight);
                    b = br.next;
                }
            }
            csr.offsets.push(csr.targets.len());
        }
        csr
    }
}

/// Dijkstra on a CSR graph with the radix heap; `dist` gets `INFINITY` where unreached.
pub fn geodesic_csr(csr: &Csr, source: usize, heap: &mut RadixHeap, dist: &mut [f32]) {
    dist.fill(f32::INFINITY);
    heap.reset_floor();
    dist[source] = 0.0;
    heap.push_or_decrease(source as u32, 0);
    while let Some((u, _)) = heap.pop() {
        let u = u as usize;
        let du = dist[u];
        for e in csr.offsets[u]..csr.offsets[u + 1] {
            let v = csr.targets[e] as usize;
            let nd = du + csr.weights[e];
            if nd < dist[v] {
                dist[v] = nd;
                heap.push_or_decrease(v as u32, nd.to_bits());
            }
        }
    }
}

/// Plain reference implementations, for tests and benchmarks.
pub mod reference {
    use super::Csr;
    use std::cmp::Ordering;
    use std::collections::BinaryHeap;

    #[derive(PartialEq)]
    struct Item(f32, u32);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> Ordering {
            o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
        }
    }

    /// Textbook Dijkstra with std's binary heap and lazy deletion.
    pub fn dijkstra(csr: &Csr, source: usize) -> Vec<f32> {
        let mut dist = vec![f32::INFINITY; csr.nodes()];
        let mut heap = BinaryHeap::new();
        dist[source] = 0.0;
        heap.push(Item(0.0, source as u32));
        while let Some(Item(d, u)) = heap.pop() {
            let u = u as usize;
            if d > dist[u] {
                continue;
            }
            for e in csr.offsets[u]..csr.offsets[u + 1] {
                let v = csr.targets[e] as usize;
                let nd = d + csr.weights[e];
                if nd < dist[v] {
                    dist[v] = nd;
                    heap.push(Item(nd, v as u32));
                }
            }
        }
        dist
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn random_csr(n: usize, m: usize, seed: u64, int_weights: bool) -> Csr {
        let mut s = seed | 1;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut edges: Vec<(usize, usize, f32)> = (0..m)
            .map(|_| {
                let a = rnd() as usize % n;
                let b = rnd() as usize % n;
                let w = if int_weights {
                    (rnd() % 4) as f32
                } else {
                    (rnd() % 100_000) as f32 * 1e-5
                };
                (a, b, w)
            })
            .collect();
        let rev: Vec<_> = edges.iter().map(|&(a, b, w)| (b, a, w)).collect();
        edges.extend(rev);
        edges.sort_by_key(|e| e.0);
        let mut csr = Csr::default();
        csr.offsets.push(0);
        let mut e = 0;
        for u in 0..n {
            while e < edges.len() && edges[e].0 == u {
                csr.targets.push(edges[e].1 as u32);
                csr.weights.push(edges[e].2);
                e += 1;
            }
            csr.offsets.push(e);
        }
        csr
    }

    /// A `w × h` grid graph with random weights over a 1:40 range, a share of its
    /// edges (growing with `holes`, 0..4) missing; with `border`, reaching the
    /// image's edges (the vectorised relaxation's scalar fallback for the first and
    /// last rows).
    fn random_grid(
        w: usize,
        h: usize,
        holes: u64,
        border: bool,
        coarse: bool,
        rnd: &mut impl FnMut() -> u64,
    ) -> Graph {
        let mut g = Graph::new(w, h);
        let b = usize::from(!border);
        g.roi = crate::preprocess::Roi {
            x0: b,
            y0: b,
            x1: w - b,
            y1: h - b,
        };
        let (mut lo, mut hi, mut edges) = (f32::INFINITY, 0.0f32, 0);
        for y in b..h - b {
            for x in b..w - b {
                let i = y * w + x;
                for k in 0..4 {
                    // Each undirected edge once, from its lower-index end.
                    let k = [4usize, 5, 6, 7][k];
                    let (dx, dy) = crate::graph::NEIGHBOURS[k];
                    let (jx, jy) = (x as isize + dx, y as isize + dy);
                    if jx < b as isize
                        || jy < b as isize
                        || jx >= (w - b) as isize
                        || jy >= (h - b) as isize
                    {
                        continue;
                    }
                    let j = g.neighbour(i, k);
                    if holes > 0 && rnd() % (8 - holes) == 0 {
                        continue;
                    }
                    // (Coarse weights: exact sums that tie often.)
                    let wt = if coarse {
                        0.25 * (1 + rnd() % 3) as f32
                    } else {
                        0.001 + (rnd() % 40_000) as f32 * 1e-6
                    };
                    g.weights[i][k] = wt;
                    g.weights[j][7 - k] = wt;
                    lo = lo.min(wt);
                    hi = hi.max(wt);
                    edges += 2;
                }
            }
        }
        g.edges = edges;
        g.weight_range = (lo, hi);
        g
    }

    /// A xorshift generator (deterministic per seed).
    fn xorshift(seed: u64) -> impl FnMut() -> u64 {
        let mut s = seed | 1;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        }
    }

    /// A random pixel of a `w × h` grid off its one-pixel border.
    fn random_interior(w: usize, h: usize, rnd: &mut impl FnMut() -> u64) -> usize {
        (1 + rnd() as usize % (h - 2)) * w + 1 + rnd() as usize % (w - 2)
    }

    /// The head worth scanning for the pixels within τ holds all of them, and the
    /// tail worth scanning for those beyond τ all of those, for τ across the range.
    fn check_heads_and_tails(map: &GeodesicMap) -> Result<(), TestCaseError> {
        let r = map.reached();
        for q in [0.0, 0.1, 0.25, 0.3, 0.5, 0.9, 1.0, 1.5] {
            let tau = map.max_dist() * q;
            let head = map.reached_within(tau);
            prop_assert!(r.starts_with(head));
            prop_assert!(r[head.len()..]
                .iter()
                .all(|&u| !(map.dist[u as usize] < tau)));
            let tail = map.reached_beyond(tau);
            prop_assert!(r.ends_with(tail));
            let skipped = &r[..r.len() - tail.len()];
            prop_assert!(skipped.iter().all(|&u| map.dist[u as usize] <= tau));
        }
        Ok(())
    }

    /// A random bridge between two interior pixels of a `w × h` grid.
    fn random_bridge(g: &mut Graph, w: usize, h: usize, rnd: &mut impl FnMut() -> u64) {
        let a = random_interior(w, h, rnd);
        let b = random_interior(w, h, rnd);
        if a != b {
            g.add_bridge(a, b, 0.002 + (rnd() % 1000) as f32 * 1e-4);
        }
    }

    /// A random case: the grid (`random_grid`) with `bridges` random bridges, a
    /// source off the border, the generator to go on with, and a radix heap and a
    /// map holding a run from scratch from the source.
    fn random_case(
        w: usize,
        h: usize,
        seed: u64,
        holes: u64,
        border: bool,
        coarse: bool,
        bridges: usize,
    ) -> (Graph, usize, impl FnMut() -> u64, RadixHeap, GeodesicMap) {
        let mut rnd = xorshift(seed);
        let mut g = random_grid(w, h, holes, border, coarse, &mut rnd);
        for _ in 0..bridges {
            random_bridge(&mut g, w, h, &mut rnd);
        }
        let src = random_interior(w, h, &mut rnd);
        let mut heap = RadixHeap::new(w * h);
        let mut map = GeodesicMap::new(w * h);
        geodesic_grid(&g, src, &mut heap, &mut map);
        (g, src, rnd, heap, map)
    }

    proptest! {
        #[test]
        fn radix_matches_binary_heap_on_random_graphs(n in 1usize..300, density in 0usize..6,
                                                      seed in any::<u64>(), ints in any::<bool>()) {
            let csr = random_csr(n, n * density, seed, ints);
            let mut heap = RadixHeap::new(n);
            let mut dist = vec![0.0; n];
            let src = (seed as usize) % n;
            geodesic_csr(&csr, src, &mut heap, &mut dist);
            let want = reference::dijkstra(&csr, src);
            prop_assert_eq!(dist, want);
            prop_assert!(heap.is_empty());
            // Reuse of the same heap gives the same answer again.
            let mut again = vec![0.0; n];
            geodesic_csr(&csr, src, &mut heap, &mut again);
            prop_assert_eq!(again, reference::dijkstra(&csr, src));
        }

        /// The bucket queue gives the radix heap's distances bit for bit on random
        /// grid graphs (random weights over a 1:40 range, holes, bridges).
        #[test]
        fn buckets_match_radix_heap_on_grids(w in 3usize..40, h in 3usize..30, seed in any::<u64>(),
                                              holes in 0u64..4, bridges in 0usize..6,
                                              border in any::<bool>()) {
            let (g, src, _, mut heap, want) = random_case(w, h, seed, holes, border, false, bridges);
            let mut q = BucketQueue::new(w * h);
            let mut got = GeodesicMap::new(w * h);
            // The bucket queue's plain loop: the vectorised one matches it in
            // everything (distances, parents, settling order).
            let mut plain = GeodesicMap::new(w * h);
            if g.edges > 0 && q.reset(g.weight_range.0, g.weight_range.1) {
                dijkstra_grid(&g, src, &mut q, &mut plain);
            } else {
                geodesic_grid(&g, src, &mut heap, &mut plain);
            }
            // Twice (warm buffers), the ring slots in lanes and one by one.
            for narrow in [false, false, true] {
                q.narrow = narrow;
                geodesic_fast(&g, src, &mut q, &mut heap, &mut got);
                prop_assert_eq!(&got.parent[..], &plain.parent[..]);
                prop_assert_eq!(got.reached(), plain.reached());
                prop_assert_eq!(&got.block_max[..got.blocks], &plain.block_max[..plain.blocks]);
                let a: Vec<u32> = got.dist.iter().map(|d| d.to_bits()).collect();
                let b: Vec<u32> = want.dist.iter().map(|d| d.to_bits()).collect();
                prop_assert_eq!(a, b);
                prop_assert_eq!(got.settled, want.settled);
                prop_assert_eq!(got.max_dist().to_bits(), want.max_dist().to_bits());
                // A shortest-path tree: every reached pixel's parent is one edge
                // (or bridge) back along its distance.
                for &u in got.reached() {
                    let p = got.parent[u as usize] as usize;
                    if p != u as usize {
                        prop_assert!(got.dist[p] < got.dist[u as usize]);
                    }
                }
                check_heads_and_tails(&got)?;
                for (map, name) in [(&got, "bucket"), (&want, "radix")] {
                    let tail = map.reached_beyond(0.5 * map.max_dist());
                    let beyond = map.reached().iter().filter(|&&u| map.dist[u as usize] > 0.5 * map.max_dist()).count();
                    prop_assert!(tail.len() >= beyond, "{}", name);
                    if map.reached().len() > 4 * BLOCK {
                        prop_assert!(tail.len() < map.reached().len(), "{} skips nothing", name);
                    }
                }
            }
        }


        /// Bridges added and grid edges removed after a run, and the run brought
        /// up to date (`geodesic_update`, three times in a row, as the islands'
        /// rounds and then the occlusion stage's cuts do) give the distances of a
        /// run from scratch bit for bit, the same reached pixels, a shortest-path
        /// tree whose settling order stays topological, and block summaries that
        /// still bound that order (on grids with holes, so that bridges join
        /// unreached parts and open shortcuts between reached ones, and cuts part
        /// subtrees or leave pixels unreachable; with weights that tie often, too).
        #[test]
        fn updating_after_bridges_and_cuts_matches_a_fresh_run(w in 3usize..40, h in 3usize..30,
                                                               seed in any::<u64>(), holes in 0u64..4,
                                                               first in 0usize..3, more in 0usize..6,
                                                               cuts in 0usize..20,
                                                               border in any::<bool>(),
                                                               buckets in any::<bool>(),
                                                               coarse in any::<bool>()) {
            let (mut g, src, mut rnd, mut heap, mut got) =
                random_case(w, h, seed, holes, border, coarse, first);
            // On the radix heap (`geodesic_update`) or the bucket queue where it
            // can (`geodesic_update_fast`).
            let (mut q, mut q2) = (BucketQueue::new(w * h), BucketQueue::new(w * h));
            for round in 0..3 {
                let from = g.bridges.len();
                for _ in 0..more {
                    random_bridge(&mut g, w, h, &mut rnd);
                }
                // The last round also cuts edges: random ones, and every edge
                // leaving a random box (as around a limb's map).
                if round == 2 && cuts > 0 {
                    for _ in 0..cuts {
                        let i = random_interior(w, h, &mut rnd);
                        g.cut(i, rnd() as usize % 8);
                    }
                    let (bx, by) = (rnd() as usize % w, rnd() as usize % h);
                    let (bw, bh) = (1 + rnd() as usize % 4, 1 + rnd() as usize % 4);
                    let inside = |x: isize, y: isize| {
                        (bx as isize..(bx + bw) as isize).contains(&x)
                            && (by as isize..(by + bh) as isize).contains(&y)
                    };
                    for y in 0..h {
                        for x in 0..w {
                            if !inside(x as isize, y as isize) {
                                continue;
                            }
                            for k in 0..8 {
                                let (dx, dy) = crate::graph::NEIGHBOURS[k];
                                let (jx, jy) = (x as isize + dx, y as isize + dy);
                                let img = jx >= 0 && jy >= 0 && jx < w as isize && jy < h as isize;
                                if img && !inside(jx, jy) && g.weights[y * w + x][k] != NO_EDGE {
                                    g.cut(y * w + x, k);
                                }
                            }
                        }
                    }
                }
                // The plain settling loop on a copy: the vectorised one matches it
                // in everything (distances, parents, marks, order, summaries).
                let mut plain = got.clone();
                let plain_ok =
                    update_impl(&g, from, buckets.then_some(&mut q2), &mut heap, &mut plain, false);
                let ok = if buckets {
                    geodesic_update_fast(&g, from, &mut q, &mut heap, &mut got)
                } else {
                    geodesic_update(&g, from, &mut heap, &mut got)
                };
                if !ok {
                    // More cuts than the graph's log holds: the caller's fallback.
                    prop_assert!(g.cuts().is_none());
                    prop_assert!(!plain_ok);
                    geodesic_grid(&g, src, &mut heap, &mut got);
                } else {
                    prop_assert!(plain_ok);
                    let a: Vec<u32> = got.dist.iter().map(|d| d.to_bits()).collect();
                    let b: Vec<u32> = plain.dist.iter().map(|d| d.to_bits()).collect();
                    prop_assert_eq!(a, b);
                    prop_assert_eq!(&got.parent[..], &plain.parent[..]);
                    prop_assert_eq!(&got.mark[..], &plain.mark[..]);
                    prop_assert_eq!(got.reached(), plain.reached());
                    prop_assert_eq!(&got.block_max[..got.blocks], &plain.block_max[..plain.blocks]);
                    prop_assert_eq!(&got.block_min[..got.blocks], &plain.block_min[..plain.blocks]);
                }
                // Parents before children in the order.
                let mut pos = vec![usize::MAX; w * h];
                for (i, &u) in got.reached().iter().enumerate() {
                    pos[u as usize] = i;
                }
                for (i, &u) in got.reached().iter().enumerate() {
                    let p = got.parent[u as usize] as usize;
                    if u as usize != src {
                        prop_assert!(pos[p] < i, "parent {} of {} settled after it", p, u);
                    }
                }
                prop_assert!(heap.is_empty());
                let mut want = GeodesicMap::new(w * h);
                geodesic_grid(&g, src, &mut heap, &mut want);
                let a: Vec<u32> = got.dist.iter().map(|d| d.to_bits()).collect();
                let b: Vec<u32> = want.dist.iter().map(|d| d.to_bits()).collect();
                prop_assert_eq!(a, b);
                prop_assert_eq!(got.settled, want.settled);
                prop_assert_eq!(got.max_dist().to_bits(), want.max_dist().to_bits());
                let mut x = got.reached().to_vec();
                let mut y = want.reached().to_vec();
                x.sort_unstable();
                y.sort_unstable();
                prop_assert_eq!(x, y);
                // Every reached pixel's distance is its parent's plus one edge or
                // bridge between them, to the bit.
                for &u in got.reached() {
                    let u = u as usize;
                    let p = got.parent[u] as usize;
                    if u == src {
                        continue;
                    }
                    let ok = g.links(p).any(|(v, w)| v == u && got.dist[p] + w == got.dist[u]);
                    prop_assert!(ok, "pixel {} hangs on {} by no edge of its distance", u, p);
                }
                check_heads_and_tails(&got)?;
            }
        }

        /// One map reused over runs on different graphs (random grids, and
        /// graphs built from foregrounds whose rows' spans are narrower than
        /// their region: legs apart, arms out), with bridges, cuts and updates in
        /// between, holds after each run and update what a new map holds, over
        /// the whole image: infinity at every pixel not reached (a run sets back
        /// only the spans the last run and its updates could reach).
        #[test]
        fn a_reused_map_matches_a_new_one(w in 4usize..40, h in 4usize..24, seed in any::<u64>(),
                                          rounds in proptest::collection::vec(
                                              (any::<bool>(), 0u64..4, 0usize..4, 0usize..8,
                                               any::<bool>()), 1..6)) {
            let mut map = GeodesicMap::new(w * h);
            let (mut q, mut heap) = (BucketQueue::new(w * h), RadixHeap::new(w * h));
            let k = crate::camera::Intrinsics { width: w as u32, height: h as u32, fx: 60.0,
                fy: 60.0, cx: w as f64 / 2.0, cy: h as f64 / 2.0, depth_unit_m: 0.001, fps: 30.0 };
            let pre = crate::preprocess::Preprocess::new(
                crate::preprocess::PreprocessConfig {
                    median: crate::preprocess::MedianKernel::Off,
                    ..Default::default()
                },
                w, h, 0.001, k.projection(), None);
            let mut fg = crate::preprocess::Foreground::new(w, h, k.projection());
            let same = |a: &GeodesicMap, b: &GeodesicMap| {
                a.dist.iter().map(|d| d.to_bits()).eq(b.dist.iter().map(|d| d.to_bits()))
            };
            for (r, &(built, holes, bridges, cuts, buckets)) in rounds.iter().enumerate() {
                let mut rnd = xorshift(seed ^ (r as u64).wrapping_mul(0x9e37_79b9));
                let (mut g, src) = if built {
                    // Each row's foreground between two random columns (or none).
                    let depth = crate::graph::shaped_depth(w, h, &mut rnd, holes + 3, Some(5), 60);
                    pre.run(&depth, &mut fg);
                    let mut g = Graph::new(w, h);
                    crate::graph::build_graph(&crate::graph::GraphConfig::default(), &fg,
                                              1.0 / 60.0, &mut g);
                    let fgs: Vec<usize> = (0..w * h).filter(|&i| fg.is_fg(i)).collect();
                    if fgs.is_empty() {
                        continue;
                    }
                    // (Now and then a source or a bridge's end off the foreground,
                    // outside its rows' spans.)
                    let pick = |mut rnd: &mut dyn FnMut() -> u64| if rnd() % 4 == 0 {
                        random_interior(w, h, &mut rnd)
                    } else {
                        fgs[rnd() as usize % fgs.len()]
                    };
                    let src = pick(&mut rnd);
                    for _ in 0..bridges {
                        let a = pick(&mut rnd);
                        let b = pick(&mut rnd);
                        if a != b {
                            g.add_bridge(a, b, 0.002 + (rnd() % 1000) as f32 * 1e-4);
                        }
                    }
                    (g, src)
                } else {
                    let mut g = random_grid(w, h, holes, rnd() % 2 == 0, false, &mut rnd);
                    for _ in 0..bridges {
                        random_bridge(&mut g, w, h, &mut rnd);
                    }
                    let src = random_interior(w, h, &mut rnd);
                    (g, src)
                };
                if buckets {
                    geodesic_fast(&g, src, &mut q, &mut heap, &mut map);
                } else {
                    geodesic_grid(&g, src, &mut heap, &mut map);
                }
                let mut fresh = GeodesicMap::new(w * h);
                geodesic_grid(&g, src, &mut heap, &mut fresh);
                prop_assert!(same(&map, &fresh), "round {}", r);
                // Then bridged (anywhere: off the foreground too) and cut, and
                // brought up to date, as the islands and the occlusion stage do.
                let from = g.bridges.len();
                random_bridge(&mut g, w, h, &mut rnd);
                for _ in 0..cuts {
                    let i = random_interior(w, h, &mut rnd);
                    g.cut(i, rnd() as usize % 8);
                }
                if geodesic_update(&g, from, &mut heap, &mut map) {
                    let mut fresh = GeodesicMap::new(w * h);
                    geodesic_grid(&g, src, &mut heap, &mut fresh);
                    prop_assert!(same(&map, &fresh), "round {} updated", r);
                } else {
                    geodesic_grid(&g, src, &mut heap, &mut map);
                }
            }
        }

        #[test]
        fn heap_pops_in_order(keys in proptest::collection::vec(0u32..1_000_000, 1..200)) {
            let mut h = RadixHeap::new(keys.len());
            for (i, &k) in keys.iter().enumerate() { h.push_or_decrease(i as u32, k); }
            let mut sorted = keys.clone();
            sorted.sort_unstable();
            let mut got = Vec::new();
            while let Some((_, k)) = h.pop() { got.push(k); }
            prop_assert_eq!(got, sorted);
        }

        /// The bucket queue against a plain model (a list of the queued nodes and
        /// their distances) over Dijkstra-like pushes (each at most the heaviest
        /// edge beyond the last node popped), decreases and pops, with the queue
        /// drained now and then (then popped once more while empty) and pushed
        /// again: every pop returns a queued node of the lowest bucket (buckets
        /// floored at the current one, as the queue keeps them), `None` exactly
        /// when the model is empty, and an empty pop changes nothing.
        #[test]
        fn bucket_queue_pops_the_lowest_bucket(seed in any::<u64>(), n in 1usize..60,
                                               lightest in 0.001f32..0.01, span in 1.0f32..40.0,
                                               steps in 1usize..400) {
            let heaviest = lightest * span;
            let mut q = BucketQueue::new(n);
            prop_assert!(q.reset(lightest, heaviest));
            let inv = 1.0 / (lightest * 0.99);
            let bucket = |d: f32| (d * inv) as u32 as usize;
            let mut rnd = xorshift(seed);
            let mut queued: Vec<(u32, f32)> = Vec::new();
            let (mut last, mut floor) = (0.0f32, 0usize);
            for _ in 0..steps {
                match rnd() % 8 {
                    0..=3 => {
                        let node = (rnd() % n as u64) as u32;
                        let d = last + heaviest * (rnd() % 1000) as f32 / 1000.0;
                        match queued.iter_mut().find(|e| e.0 == node) {
                            Some(e) if d < e.1 => e.1 = d,
                            Some(_) => continue,
                            None => queued.push((node, d)),
                        }
                        q.push_or_decrease(node, d);
                    }
                    7 => {
                        // Drain, then pop the empty queue once more.
                        while let Some(u) = q.pop() {
                            let at = queued.iter().position(|e| e.0 == u);
                            prop_assert!(at.is_some(), "popped {} not queued", u);
                            let (_, d) = queued.swap_remove(at.unwrap());
                            floor = bucket(d).max(floor);
                            last = last.max(d);
                        }
                        prop_assert!(queued.is_empty(), "{} nodes left", queued.len());
                        prop_assert!(q.is_empty());
                        prop_assert_eq!(q.pop(), None);
                    }
                    _ => {
                        let got = q.pop();
                        if queued.is_empty() {
                            prop_assert_eq!(got, None);
                            continue;
                        }
                        let Some(u) = got else {
                            return Err(TestCaseError::fail("None with nodes queued"));
                        };
                        let at = queued.iter().position(|e| e.0 == u);
                        prop_assert!(at.is_some(), "popped {} not queued", u);
                        let lowest = queued.iter().map(|e| bucket(e.1).max(floor)).min().unwrap();
                        let (_, d) = queued.swap_remove(at.unwrap());
                        prop_assert_eq!(bucket(d).max(floor), lowest, "node {} at {}", u, d);
                        floor = lowest;
                        last = last.max(d);
                    }
                }
            }
        }
    }
}
