//! Images for display, written into buffers the viewer owns: depth through a colour
//! map, intensity as gray, and the tracker's buffers (geodesic distances, body-segment
//! maps, optical flow) laid over them. Pure functions of their inputs; no drawing.

use eframe::egui::Color32;
use geoskel_core::io::IntensityBuf;
use geoskel_core::Tracker;

/// What the image view shows under the overlays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Base {
    /// Depth, colour-mapped between the near and far limits.
    Depth,
    /// The intensity image (depth when the recording has none).
    Intensity,
}

/// Which of the tracker's buffers are laid over the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Overlays {
    /// Geodesic distance from the body centre, as bands of colour.
    pub geodesic: bool,
    /// The four limbs' body-segment maps.
    pub segments: bool,
    /// The optical flow, hue = direction, saturation = speed.
    pub flow: bool,
    /// Dim what is not foreground.
    pub dim_background: bool,
}

/// A perceptual colour map (Google's Turbo, polynomial fit), `t` in 0..1.
pub fn turbo(t: f32) -> Color32 {
    let t = t.clamp(0.0, 1.0);
    let r = 0.135_721_7
        + t * (4.615_392_6
            + t * (-42.660_32 + t * (132.131_08 + t * (-152.942_4 + t * 59.286_38))));
    let g = 0.091_402_6
        + t * (2.194_188_3
            + t * (4.842_966_6 + t * (-14.185_033 + t * (4.277_298_6 + t * 2.829_566))));
    let b = 0.106_673_3
        + t * (12.641_946 + t * (-60.582_05 + t * (110.362_77 + t * (-89.903_11 + t * 27.348_25))));
    let c = |x: f32| (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    Color32::from_rgb(c(r), c(g), c(b))
}

/// Entries of the colour map's table.
const LUT: usize = 1024;

/// Depth in raw units to colours: `near_m` blue to `far_m` red; no measurement black.
pub fn depth_to_rgba(depth: &[u16], unit_m: f32, near_m: f32, far_m: f32, out: &mut [Color32]) {
    let span = (far_m - near_m).max(1e-3);
    let lut: [Color32; LUT] = std::array::from_fn(|i| turbo(i as f32 / (LUT - 1) as f32));
    let (a, b) = (
        unit_m / span * (LUT - 1) as f32,
        -near_m / span * (LUT - 1) as f32,
    );
    for (o, &d) in out.iter_mut().zip(depth) {
        *o = if d == 0 {
            Color32::BLACK
        } else {
            let t = (d as f32 * a + b).clamp(0.0, (LUT - 1) as f32);
            lut[t as usize]
        };
    }
}

/// Intensity to gray; 16-bit images scaled by their largest value.
pub fn intensity_to_rgba(img: &IntensityBuf, out: &mut [Color32]) {
    match img {
        IntensityBuf::Gray8(v) => {
            for (o, &g) in out.iter_mut().zip(v) {
                *o = Color32::from_gray(g);
            }
        }
        IntensityBuf::Gray16(v) => {
            let max = v.iter().copied().max().unwrap_or(1).max(1) as f32;
            for (o, &g) in out.iter_mut().zip(v) {
                *o = Color32::from_gray((g as f32 / max * 255.0) as u8);
            }
        }
        IntensityBuf::Rgb8(v) => {
            for (o, c) in out.iter_mut().zip(v.chunks_exact(3)) {
                *o = Color32::from_rgb(c[0], c[1], c[2]);
            }
        }
    }
}

/// The colour of each limb's segment map: left arm, right arm, left leg, right leg.
pub const LIMB_COLORS: [Color32; 4] = [
    Color32::from_rgb(255, 80, 200),
    Color32::from_rgb(80, 255, 120),
    Color32::from_rgb(255, 160, 40),
    Color32::from_rgb(60, 200, 255),
];

fn blend(a: Color32, b: Color32, t: f32) -> Color32 {
    let w = (t.clamp(0.0, 1.0) * 256.0) as u32;
    let m = |x: u8, y: u8| ((x as u32 * (256 - w) + y as u32 * w + 128) >> 8) as u8;
    Color32::from_rgb(m(a.r(), b.r()), m(a.g(), b.g()), m(a.b(), b.b()))
}

/// `c` darkened to `k / 256` of itself.
fn darken(c: Color32, k: u32) -> Color32 {
    let m = |x: u8| ((x as u32 * k) >> 8) as u8;
    Color32::from_rgb(m(c.r()), m(c.g()), m(c.b()))
}

fn hsv(h: f32, s: f32, v: f32) -> Color32 {
    let h = (h.rem_euclid(1.0)) * 6.0;
    let i = h.floor();
    let f = h - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match i as i32 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    Color32::from_rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// Lays the tracker's buffers over `out` (an image of the camera's size), reading
/// them in place: nothing of the tracker is copied or changed. A tracker that tracks
/// on blocks of pixels ([`Tracker::block_side`]) colours each block's pixels alike.
pub fn overlay(tracker: &Tracker, ov: Overlays, out: &mut [Color32]) {
    let fg = tracker.foreground();
    let cam = tracker.camera();
    let (w, h) = (cam.width as usize, cam.height as usize);
    let s = tracker.block_side().max(1);
    let (bw, bh) = (fg.width, fg.height);
    let g = tracker.geodesic();
    let far = if g.far.is_finite() && g.far > 0.0 {
        g.far
    } else {
        1.0
    };
    let maps = tracker.segment_maps();
    let f = tracker.flow();
    for y in 0..h.min(bh * s) {
        for x in 0..w.min(bw * s) {
            let o = y * w + x;
            let (bx, by) = (x / s, y / s);
            let i = by * bw + bx;
            if o >= out.len() || i >= fg.depth_m.len() {
                continue;
            }
            let z = fg.depth_m[i];
            if ov.dim_background && z <= 0.0 {
                out[o] = darken(out[o], 90);
            }
            if z <= 0.0 {
                continue;
            }
            if ov.geodesic {
                if let Some(&d) = g.dist.get(i).filter(|d| d.is_finite()) {
                    // Bands every 10 cm over a smooth hue, so that levels can be read.
                    let band = if (d * 10.0).fract() < 0.12 { 0.55 } else { 1.0 };
                    let c = turbo(d / far);
                    let c = Color32::from_rgb(
                        (c.r() as f32 * band) as u8,
                        (c.g() as f32 * band) as u8,
                        (c.b() as f32 * band) as u8,
                    );
                    out[o] = blend(out[o], c, 0.8);
                }
            }
            if ov.segments && maps.width == bw {
                for (m, &col) in maps.maps.iter().zip(&LIMB_COLORS) {
                    let b = m.bbox;
                    if m.valid
                        && (b.x0..b.x1).contains(&bx)
                        && (b.y0..b.y1).contains(&by)
                        && m.values.get(i).is_some_and(|&v| v > 0)
                    {
                        out[o] = blend(out[o], col, 0.6);
                    }
                }
            }
            if ov.flow {
                if let (Some(&u), Some(&v)) = (f.u.get(i), f.v.get(i)) {
                    let mag = (u * u + v * v).sqrt();
                    if mag.is_finite() && mag >= 0.05 {
                        let c = hsv(
                            v.atan2(u) / std::f32::consts::TAU,
                            (mag / 4.0).min(1.0),
                            1.0,
                        );
                        out[o] = blend(out[o], c, 0.75);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_colours_run_from_blue_to_red_and_holes_are_black() {
        let mut out = [Color32::WHITE; 3];
        depth_to_rgba(&[0, 1600, 3900], 0.001, 1.0, 4.0, &mut out);
        assert_eq!(out[0], Color32::BLACK);
        assert!(out[1].b() > out[1].r(), "{:?}", out[1]);
        assert!(out[2].r() > out[2].b(), "{:?}", out[2]);
    }

    #[test]
    fn a_tracker_on_blocks_colours_each_blocks_pixels_alike() {
        use geoskel_core::{Intrinsics, Pose, TrackerConfig};
        let k = Intrinsics {
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
            depth_unit_m: 0.001,
            fps: 30.0,
        };
        let mut config = TrackerConfig::default();
        config.preprocess.max_width = 400;
        let mut t = Tracker::new(config, k, None).unwrap();
        assert_eq!(t.block_side(), 2);
        // A box at 2 m in the middle of an empty view.
        let mut depth = vec![0u16; 640 * 480];
        for y in 101..381 {
            for x in 201..441 {
                depth[y * 640 + x] = 2000;
            }
        }
        let mut pose = Pose::default();
        t.track(&depth, None, 0, &mut pose).unwrap();
        let ov = Overlays {
            geodesic: false,
            segments: false,
            flow: false,
            dim_background: true,
        };
        let mut out = vec![Color32::WHITE; 640 * 480];
        overlay(&t, ov, &mut out);
        // Every 2×2 block alike; the box's inside kept, the view around it dimmed.
        for y in (0..480).step_by(2) {
            for x in (0..640).step_by(2) {
                let c = out[y * 640 + x];
                for (dx, dy) in [(1, 0), (0, 1), (1, 1)] {
                    assert_eq!(out[(y + dy) * 640 + x + dx], c, "block at ({x}, {y})");
                }
            }
        }
        assert_eq!(out[240 * 640 + 320], Color32::WHITE);
        assert_ne!(out[20 * 640 + 20], Color32::WHITE);
    }

    #[test]
    fn flow_hue_follows_direction() {
        let right = hsv(0.0, 1.0, 1.0);
        let down = hsv(0.25, 1.0, 1.0);
        assert_ne!(right, down);
        assert_eq!(hsv(1.0, 0.0, 1.0), Color32::WHITE);
    }
}
