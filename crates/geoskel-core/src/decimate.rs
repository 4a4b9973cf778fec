//! Tracking a wide frame on blocks of pixels: a 640×480 camera's frame as 320×240 blocks
//! of 2×2 pixels (the resolution the Kinect SDK tracks at, and that of the real
//! recordings), so that the graph, Dijkstra and every later stage work on a quarter of
//! the nodes.
//!
//! A block's depth is the second nearest of its valid values (0 and `u16::MAX` are
//! invalid): the lower middle of four, the middle of three, the farther of two. A
//! block with fewer than two valid values is invalid, so that a lone speckle does not
//! become a block of its own. At a silhouette (two values on the person, two behind)
//! the block goes with the nearer surface only when it holds at least two of its
//! values. An intensity block is the mean of its values, rounded down.
//!
//! A block of `s × s` pixels with its first pixel at `(s u, s v)` is centred at
//! `(s u + (s − 1) / 2, s v + (s − 1) / 2)`: the block image's principal point is
//! `(c − (s − 1) / 2) / s` and its focal lengths `f / s`, so that a block's 3D point
//! is the one its centre's ray meets.

use crate::camera::Intrinsics;
use crate::tracker::Intensity;

/// Largest number of halvings (blocks of up to 16 × 16 pixels).
pub const MAX_HALVINGS: u32 = 4;

/// The block side (1, 2, 4, …) that brings `width` to at most `max_width`
/// (`max_width` = 0: always 1), and never the image below 3 pixels a side.
pub fn block_side(width: u32, height: u32, max_width: u32) -> usize {
    if max_width == 0 {
        return 1;
    }
    let mut s = 1u32;
    let mut k = 0;
    while width / s > max_width && k < MAX_HALVINGS && width / (2 * s) >= 3 && height / (2 * s) >= 3
    {
        s *= 2;
        k += 1;
    }
    s as usize
}

/// The intrinsics of the image of `s × s` blocks of `camera`'s image (the last
/// incomplete row or column of blocks dropped).
pub fn block_intrinsics(camera: &Intrinsics, s: usize) -> Intrinsics {
    if s <= 1 {
        return *camera;
    }
    let sf = s as f64;
    let half = (sf - 1.0) * 0.5;
    Intrinsics {
        width: camera.width / s as u32,
        height: camera.height / s as u32,
        fx: camera.fx / sf,
        fy: camera.fy / sf,
        cx: (camera.cx - half) / sf,
        cy: (camera.cy - half) / sf,
        depth_unit_m: camera.depth_unit_m,
        fps: camera.fps,
    }
}

/// Depth with the invalid values (0, `u16::MAX`) as `u16::MAX`, so that they sort last.
#[inline(always)]
fn key(d: u16) -> u16 {
    d | ((d == 0) as u16).wrapping_neg()
}

/// The second smallest of four keys.
#[inline(always)]
fn second(a: u16, b: u16, c: u16, d: u16) -> u16 {
    let (l1, h1) = (a.min(b), a.max(b));
    let (l2, h2) = (c.min(d), c.max(d));
    l1.max(l2).min(h1.min(h2))
}

/// Halves a depth image (`w × h`, raw units) into `out` (`w / 2 × h / 2`): each 2 × 2
/// block's second nearest valid value, 0 where it has fewer than two.
pub fn halve_depth(src: &[u16], w: usize, h: usize, out: &mut [u16]) {
    let (ow, oh) = (w / 2, h / 2);
    assert!(
        src.len() >= w * h && out.len() >= ow * oh,
        "halve_depth sizes"
    );
    for y in 0..oh {
        let r0 = &src[2 * y * w..2 * y * w + 2 * ow];
        let r1 = &src[(2 * y + 1) * w..(2 * y + 1) * w + 2 * ow];
        let o = &mut out[y * ow..(y + 1) * ow];
        for ((o, a), b) in o.iter_mut().zip(r0.chunks_exact(2)).zip(r1.chunks_exact(2)) {
            let v = second(key(a[0]), key(a[1]), key(b[0]), key(b[1]));
            // u16::MAX (fewer than two valid values) becomes 0.
            *o = v & ((v != u16::MAX) as u16).wrapping_neg();
        }
    }
}

/// [`halve_depth`] written plainly: the valid values of each block sorted.
pub fn halve_depth_reference(src: &[u16], w: usize, h: usize, out: &mut [u16]) {
    let (ow, oh) = (w / 2, h / 2);
    for y in 0..oh {
        for x in 0..ow {
            let mut v: Vec<u16> = [
                src[2 * y * w + 2 * x],
                src[2 * y * w + 2 * x + 1],
                src[(2 * y + 1) * w + 2 * x],
                src[(2 * y + 1) * w + 2 * x + 1],
            ]
            .into_iter()
            .filter(|&d| d != 0 && d != u16::MAX)
            .collect();
            v.sort_unstable();
            out[y * ow + x] = if v.len() >= 2 { v[1] } else { 0 };
        }
    }
}

/// Halves an image of `ch` interleaved 8- or 16-bit channels: each 2 × 2 block's mean
/// per channel, rounded down.
pub fn halve_mean<T>(src: &[T], w: usize, h: usize, ch: usize, out: &mut [T])
where
    T: Copy + Into<u32> + TryFrom<u32>,
{
    let (ow, oh) = (w / 2, h / 2);
    assert!(
        src.len() >= w * h * ch && out.len() >= ow * oh * ch,
        "halve_mean sizes"
    );
    for y in 0..oh {
        let r0 = &src[2 * y * w * ch..(2 * y * w + 2 * ow) * ch];
        let r1 = &src[(2 * y + 1) * w * ch..((2 * y + 1) * w + 2 * ow) * ch];
        for x in 0..ow {
            for c in 0..ch {
                let (i, j) = (2 * x * ch + c, (2 * x + 1) * ch + c);
                let s = r0[i].into() + r0[j].into() + r1[i].into() + r1[j].into();
                // The mean of four values of T fits in T.
                if let Ok(v) = T::try_from(s / 4) {
                    out[(y * ow + x) * ch + c] = v;
                }
            }
        }
    }
}

/// The buffers of repeated halving, sized at construction.
#[derive(Debug, Clone)]
pub struct Halver {
    side: usize,
    /// Image sizes at each level, the full one first.
    sizes: Vec<(usize, usize)>,
    /// Depth per level after the first (the last is the block image).
    depth: Vec<Vec<u16>>,
    /// Intensity per level after the first, 8-bit (gray or RGB) and 16-bit.
    gray8: Vec<Vec<u8>>,
    gray16: Vec<Vec<u16>>,
}

impl Halver {
    /// Buffers for `width × height` frames tracked on blocks of side `side` (a power
    /// of two, 1 for none).
    pub fn new(width: usize, height: usize, side: usize) -> Halver {
        let mut sizes = vec![(width, height)];
        let mut s = 1;
        while s < side {
            let (w, h) = *sizes.last().unwrap_or(&(width, height));
            sizes.push((w / 2, h / 2));
            s *= 2;
        }
        let levels = sizes.len() - 1;
        Halver {
            side,
            depth: (1..=levels)
                .map(|k| vec![0; sizes[k].0 * sizes[k].1])
                .collect(),
            gray8: (1..=levels)
                .map(|k| vec![0; 3 * sizes[k].0 * sizes[k].1])
                .collect(),
            gray16: (1..=levels)
                .map(|k| vec![0; sizes[k].0 * sizes[k].1])
                .collect(),
            sizes,
        }
    }

    /// No buffers (a placeholder while the buffers are lent out; allocates nothing).
    pub fn empty() -> Halver {
        Halver {
            side: 1,
            sizes: Vec::new(),
            depth: Vec::new(),
            gray8: Vec::new(),
            gray16: Vec::new(),
        }
    }

    /// A frame's depth and intensity as blocks (sizes as given at construction).
    pub fn halve<'a>(
        &'a mut self,
        depth: &'a [u16],
        intensity: Option<Intensity<'a>>,
    ) -> (&'a [u16], Option<Intensity<'a>>) {
        let Halver {
            sizes,
            depth: dbuf,
            gray8,
            gray16,
            ..
        } = self;
        let d = halve_levels(sizes, dbuf, depth, halve_depth);
        let i = match intensity {
            None => None,
            Some(Intensity::Gray8(v)) => Some(Intensity::Gray8(halve_levels(
                sizes,
                gray8,
                v,
                |a, w, h, o| halve_mean(a, w, h, 1, o),
            ))),
            Some(Intensity::Rgb8(v)) => Some(Intensity::Rgb8(halve_levels(
                sizes,
                gray8,
                v,
                |a, w, h, o| halve_mean(a, w, h, 3, o),
            ))),
            Some(Intensity::Gray16(v)) => Some(Intensity::Gray16(halve_levels(
                sizes,
                gray16,
                v,
                |a, w, h, o| halve_mean(a, w, h, 1, o),
            ))),
        };
        (d, i)
    }

    /// The block side.
    pub fn side(&self) -> usize {
        self.side
    }
}

/// `src` (of size `sizes[0]`) halved level by level into `bufs` with `halve`; the
/// last level, cut to its size (channels included), or `src` with no levels.
fn halve_levels<'a, T: Copy>(
    sizes: &[(usize, usize)],
    bufs: &'a mut [Vec<T>],
    src: &'a [T],
    halve: impl Fn(&[T], usize, usize, &mut [T]),
) -> &'a [T] {
    let levels = sizes.len().saturating_sub(1);
    if levels == 0 {
        return src;
    }
    // Channels per pixel, from the source's length.
    let ch = src.len() / (sizes[0].0 * sizes[0].1).max(1);
    for k in 0..levels {
        let (w, h) = sizes[k];
        let (done, rest) = bufs.split_at_mut(k);
        let from: &[T] = if k == 0 { src } else { &done[k - 1] };
        halve(from, w, h, &mut rest[0]);
    }
    let (w, h) = sizes[levels];
    &bufs[levels - 1][..w * h * ch]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn halving_matches_sorting_each_block(seed in any::<u64>(), w in 2usize..40, h in 2usize..30) {
            let mut s = seed | 1;
            let src: Vec<u16> = (0..w * h)
                .map(|_| {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    // Invalid values often, and ties.
                    match s % 7 {
                        0 => 0,
                        1 => u16::MAX,
                        2 => 2000,
                        _ => 1000 + (s >> 20) as u16 % 3000,
                    }
                })
                .collect();
            let n = (w / 2) * (h / 2);
            let (mut a, mut b) = (vec![7u16; n], vec![9u16; n]);
            halve_depth(&src, w, h, &mut a);
            halve_depth_reference(&src, w, h, &mut b);
            prop_assert_eq!(a, b);
        }
    }

    #[test]
    fn a_block_needs_two_valid_values() {
        let src = [0u16, 1500, 0, 0, /* row 2 */ 0, 0, u16::MAX, 1200];
        let mut out = [5u16; 2];
        halve_depth(&src, 4, 2, &mut out);
        assert_eq!(out, [0, 0]);
        let src = [900u16, 1500, 0, 1300, /* row 2 */ 0, 0, 1250, 1200];
        halve_depth(&src, 4, 2, &mut out);
        assert_eq!(out, [1500, 1250]);
    }

    #[test]
    fn block_intrinsics_keep_the_rays() {
        let cam = Intrinsics {
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 520.0,
            cx: 319.5,
            cy: 239.5,
            depth_unit_m: 0.001,
            fps: 30.0,
        };
        assert_eq!(block_side(640, 480, 400), 2);
        assert_eq!(block_side(640, 480, 0), 1);
        assert_eq!(block_side(320, 240, 400), 1);
        assert_eq!(block_side(1280, 960, 400), 4);
        let b = block_intrinsics(&cam, 2);
        assert_eq!((b.width, b.height), (320, 240));
        // The centre of block (u, v) is pixel (2u + 0.5, 2v + 0.5): the same ray.
        let (u, v) = (100.0, 50.0);
        let (xf, yf) = (2.0 * u + 0.5, 2.0 * v + 0.5);
        assert!(((u - b.cx) / b.fx - (xf - cam.cx) / cam.fx).abs() < 1e-12);
        assert!(((v - b.cy) / b.fy - (yf - cam.cy) / cam.fy).abs() < 1e-12);
    }

    #[test]
    fn mean_of_blocks() {
        let src: [u8; 8] = [10, 20, 30, 41, 12, 22, 32, 42];
        let mut out = [0u8; 2];
        halve_mean(&src, 4, 2, 1, &mut out);
        assert_eq!(out, [16, 36]);
        let mut h = Halver::new(8, 4, 4);
        let d: Vec<u16> = (0..32).map(|i| 1000 + i as u16).collect();
        let g: Vec<u8> = (0..96).map(|i| i as u8).collect();
        let (out, i) = h.halve(&d, Some(Intensity::Rgb8(&g)));
        assert_eq!(out.len(), 2);
        // Level 1: 4 × 2 blocks of the 8 × 4 image; level 2: 2 × 1.
        assert_eq!(out[0], 1003);
        match i {
            Some(Intensity::Rgb8(v)) => assert_eq!(v.len(), 6),
            _ => panic!("an RGB image stays RGB"),
        }
    }
}
