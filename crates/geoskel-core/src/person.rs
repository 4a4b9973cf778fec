//! Choosing the person among the foreground's connected parts: other people,
//! furniture moved since the background was taken, stray pixels.

use crate::camera::Projection;
use crate::preprocess::{Foreground, Roi};

/// Most connected parts told apart per frame; smaller specks (fewer than
/// [`SPECK_PIXELS`] pixels) are not counted.
pub const MAX_PARTS: usize = 64;

/// A part of fewer pixels is a speck: kept inside the person's box, else dropped.
pub const SPECK_PIXELS: usize = 30;

const SPECK: u16 = u16::MAX;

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
#[derive(Debug, Clone)]
pub struct PersonSelect {
    label: Vec<u16>,
    stack: Vec<u32>,
    members: Vec<u32>,
    parts: [Part; MAX_PARTS],
    /// Parts found in the last frame (before selection).
    pub last_parts: usize,
    /// Foreground pixels dropped in the last frame.
    pub last_dropped: usize,
}

impl PersonSelect {
    /// Buffers for `n` pixels.
    pub fn new(n: usize) -> Self {
        PersonSelect {
            label: vec![0; n],
            stack: Vec::with_capacity(n),
            members: Vec::with_capacity(n),
            parts: [Part::default(); MAX_PARTS],
            last_parts: 0,
            last_dropped: 0,
        }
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
        for y in roi.y0..roi.y1 {
            self.label[y * w + roi.x0..y * w + roi.x1].fill(0);
        }
        let mut n_parts = 0usize;
        let mut overflow = false;
        for y in roi.y0..roi.y1 {
            for x in roi.x0..roi.x1 {
                let s = y * w + x;
                if fg.depth_m[s] <= 0.0 || self.label[s] != 0 {
                    continue;
                }
                if n_parts == MAX_PARTS {
                    overflow = true;
                    break;
                }
                n_parts += 1;
                let id = n_parts as u16;
                let mut part = Part {
                    roi: Roi {
                        x0: x,
                        y0: y,
                        x1: x + 1,
                        y1: y + 1,
                    },
                    ..Part::default()
                };
                self.label[s] = id;
                self.stack.clear();
                self.members.clear();
                self.stack.push(s as u32);
                while let Some(p) = self.stack.pop() {
                    self.members.push(p);
                    let p = p as usize;
                    let (px, py) = (p % w, p / w);
                    let z = fg.depth_m[p];
                    part.count += 1;
                    part.area += z * z * proj.inv_fx * proj.inv_fy;
                    part.sx += px as f64;
                    part.sy += py as f64;
                    part.roi.x0 = part.roi.x0.min(px);
                    part.roi.x1 = part.roi.x1.max(px + 1);
                    part.roi.y0 = part.roi.y0.min(py);
                    part.roi.y1 = part.roi.y1.max(py + 1);
                    let (xa, xb) = (px.saturating_sub(1).max(roi.x0), (px + 2).min(roi.x1));
                    let (ya, yb) = (py.saturating_sub(1).max(roi.y0), (py + 2).min(roi.y1));
                    for qy in ya..yb {
                        for qx in xa..xb {
                            let q = qy * w + qx;
                            let zq = fg.depth_m[q];
                            if zq > 0.0 && self.label[q] == 0 && (zq - z).abs() < config.join_m {
                                self.label[q] = id;
                                self.stack.push(q as u32);
                            }
                        }
                    }
                }
                if part.count < SPECK_PIXELS {
                    for &m in &self.members {
                        self.label[m as usize] = SPECK;
                    }
                    n_parts -= 1;
                    continue;
                }
                self.parts[n_parts - 1] = part;
            }
            if overflow {
                break;
            }
        }
        self.last_parts = n_parts;
        if overflow || n_parts <= 1 {
            // One part (specks around it are the sensor's: the depth edges of a
            // structured-light camera fall apart) or too many to tell apart: leave
            // the frame as it is.
            return;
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
        for y in roi.y0..roi.y1 {
            for x in roi.x0..roi.x1 {
                let i = y * w + x;
                let l = self.label[i];
                if l == 0 {
                    continue;
                }
                let keep_it = if l == SPECK {
                    x >= keep_box.x0 && x < keep_box.x1 && y >= keep_box.y0 && y < keep_box.y1
                } else {
                    kept[l as usize - 1]
                };
                if !keep_it {
                    fg.depth_m[i] = 0.0;
                    self.last_dropped += 1;
                    continue;
                }
                stats.add(x, y, fg.points[i]);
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
        let mut fg = Foreground::new(w, h);
        let put = |x: usize, y: usize, z: f32, fg: &mut Foreground| {
            let i = y * w + x;
            fg.depth_m[i] = z;
            fg.points[i] = proj.camera_from_pixel(x as f32, y as f32, z);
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
        let mut sel = PersonSelect::new(fg.width * fg.height);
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
}
