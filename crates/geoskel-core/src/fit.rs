//! From landmarks to skeleton-fit targets: landmarks lie on the visible surface at the
//! extremities, joints are centres inside the body. Each target is the landmark moved
//! to where its joint should be: back along the limb from a tip, and away from the
//! camera (along the viewing ray) by the part's depth behind its visible surface.

use crate::calibration::BodyMeasures;
use crate::pose::{joint, Landmark};

/// Settings of the landmark-to-joint correction, as fractions of body height.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct FitConfig {
    /// Move surface landmarks away from the camera by the part's depth (off: targets
    /// are the landmarks themselves, for comparison). Default on.
    pub surface_correction: bool,
    /// Palm centre behind the hand tip, along the forearm (0.6 × hand = 0.065 H).
    pub hand_tip_to_palm: f32,
    /// Head centre below the visible top of the head (0.066 H).
    pub head_top_to_centre: f32,
    /// The head's centre this far behind the face (0.057 H, half the head's depth
    /// front to back): the head target's depth is the face's, seen at the target's
    /// pixel, plus this, where the face is seen there ([`surface_depth`]), instead of
    /// the top's depth plus half `head_top_to_centre`. The top of the head lies on
    /// the silhouette's edge, where a structured-light sensor reports the depth of
    /// the face in front of it (its matching window overhangs the edge): on the
    /// real recordings the top was within 2 cm of the face's depth and the fitted
    /// head 5 cm behind the face. 0 turns it off.
    pub head_depth: f32,
    /// Depth of the elbow behind the arm's visible cross-section centroid (0.016 H:
    /// two thirds of the arm's radius, the centroid of a half ring).
    pub elbow_depth: f32,
    /// The same for the knee (0.022 H).
    pub knee_depth: f32,
    /// Depth of the spine joint behind the chest landmark (0.058 H, about half the
    /// chest's depth).
    pub spine_depth: f32,
    /// Ankle above the toe tip (0.02 H) ...
    pub toe_to_ankle_up: f32,
    /// ... and behind it, away from the camera, for feet that point at it (0.11 H).
    pub toe_to_ankle_back: f32,
    /// Where the leg's cross-section this far up from the foot's tip (along the
    /// geodesic path) is known, the ankle's depth is taken from it: that section's
    /// centroid plus `knee_depth`, instead of `toe_to_ankle_back` (0.16 H; 0 =
    /// always `toe_to_ankle_back`; measured: 0.08 H loses 8 mm on the synthetic
    /// Kinect step_sideways, 0.16 H gains 1.5 mm there and 1 mm on the real
    /// recordings). Until session 19 the tip's depth was taken where it was farther
    /// (for a foot whose toes were lost); on the real recordings such a tip lies on
    /// the floor behind the shoe, and dropping that rule took the feet from 153 /
    /// 127 to 143 / 122 mm (all joints 109.6 → 108.5 mm); no synthetic sequence
    /// changed.
    pub ankle_section_up: f32,
    /// Where both the knee's section and that shin section are known and the shank
    /// between them points down (within 60° of camera +y), the ankle target lies on
    /// the shank's axis through them, extended down to the ankle's height (the
    /// tip's, less `toe_to_ankle_up`; at most 0.3 H past the shin section), at
    /// that axis's depth plus `knee_depth`, instead of below the tip. The tip is the
    /// foot's farthest point, which on real feet (toes turned out, a heel on the
    /// floor) lies up to 12 cm beside the ankle and flips between toe and heel
    /// from frame to frame. Measured (session 21) on the real recordings: feet 143
    /// / 122 → 121 / 109 mm, all joints 108.5 → 106.3 mm. Default true.
    pub ankle_on_shank: bool,
    /// Weight of the torso's facing measured on the depth image (the surface normal
    /// of the points within `facing_torso_dist` of the centre, geodesically, above
    /// and below it): the shoulders and the hips are turned into the plane it is
    /// normal to, per m² of their line's component along it (a target costs 1 per
    /// m²). 0 turns it off. Default 1.
    pub facing_weight: f32,
    /// Geodesic reach of the torso from the centre, fraction of height. Default 0.25.
    pub facing_torso_dist: f32,
    /// A limb with neither its tip nor its middle joint (elbow, knee) observed
    /// relaxes toward the rest pose (arms hanging, legs straight) at this rate, per
    /// second (the fraction of the way per frame is this over the frame rate), so
    /// that it does not drift with the body. 0 keeps the previous pose. Default 2.
    pub unobserved_relax_per_s: f32,
    /// An arm with neither its hand nor its elbow observed, and no segment map
    /// carried by the flow (not lost in front of the body a moment ago; for such an
    /// arm see `hang_silhouette_weight`), is also
    /// given weak targets hanging straight down (camera +y) from its shoulder in
    /// the last fit: the elbow one upper arm below it, the hand one arm below, at
    /// this weight (a landmark's target weighs 1). Such an arm, never parted from
    /// the body by the graph, most often hangs; the rest pose alone follows the
    /// fitted spine, whose bends the landmarks leave loose, and on the real
    /// recordings swung the idle hand by up to 30 cm. These targets count in the
    /// fit's RMS by their weight and are never rejected. 0 turns it off. Default
    /// 0.1 (measured on the real recordings: 0.03 / 0.1 / 0.3 / 1 gave 119.2 /
    /// 118.6 / 121.0 / 123.6 mm without the map condition).
    pub unobserved_hang_weight: f32,
    /// Where such an arm's elbow and hand rows show the person's silhouette
    /// ending beside the shoulder (the arm hanging against the body, one region
    /// with it), their weak targets are taken there instead ([`beside_body`]: the
    /// outermost foreground column, inward by `arm_radius`, `elbow_depth` behind the
    /// surface), at this weight. 0 keeps them straight below the shoulder. An arm
    /// whose segment map the flow carries (lost in front of the body a moment ago)
    /// is given them only where both rows show it beside the body, its axis not
    /// inward of the shoulder's column, and otherwise no hanging targets. Measured
    /// (session 22) on the real recordings: 103.2 → 98.2 mm over all joints (idle
    /// arms: a3 73 → 43 mm); the carried-map rule, with `occlusion.carry_feet`
    /// off, 95.6 → 94.7 mm; 0.05 / 0.2 / 0.3 gave 99.5 / 98.4 / 99.0 mm before
    /// that rule, and `arm_radius` 0.015 / 0.025 H 98.3 / 98.3 mm.
    pub hang_silhouette_weight: f32,
    /// The arm's radius seen from the front, fraction of height (0.02 H).
    pub arm_radius: f32,
    /// A leg with neither its foot nor its knee observed (the two feet one region,
    /// one leg behind the other) is given weak targets at its foot and knee as last
    /// fitted, at this weight: an unseen foot most likely stays planted. The prior
    /// alone holds the leg's angles, so the leg swung with every turn of the
    /// pelvis (on the real recordings a still left foot crossed to the right of the
    /// right one). These targets count in the fit's RMS by their weight and are
    /// never rejected. 0 turns it off. Default 0.3 (measured, session 21, on the
    /// real recordings with `ankle_on_shank`: 0.1 / 0.3 / 1 gave 103.3 / 103.2 /
    /// 103.5 mm against 106.3 without).
    pub unobserved_foot_weight: f32,
    /// A target left farther than this from its fitted joint is dropped and the fit
    /// run again (at most two per frame), metres. 0 keeps every target. Default 0.15.
    pub reject_residual_m: f32,
    /// The pelvis (the hip joints' midpoint) lies this far behind the visible
    /// surface at the centre point (the foreground point nearest the centroid),
    /// along its viewing ray, fraction of height (0.057 H: 100 mm for the synthetic
    /// average body).
    pub pelvis_depth: f32,
    /// Weight of that depth, per m² (a target costs 1 per m²); 0 turns it off.
    pub pelvis_depth_weight: f32,
    /// Each shoulder joint lies this far behind the visible surface at its pixel in
    /// the last fit, along its viewing ray, fraction of height (0.032 H: the
    /// deltoid's radius, 56 mm for the synthetic average body), where that surface
    /// is seen ([`surface_depth`]: an arm held in front of the shoulder, nearer than
    /// three times this, is left out).
    pub shoulder_depth: f32,
    /// Weight of that depth, per m²; 0 turns it off.
    pub shoulder_depth_weight: f32,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            surface_correction: true,
            hand_tip_to_palm: 0.065,
            head_top_to_centre: 0.066,
            head_depth: 0.057,
            elbow_depth: 0.016,
            knee_depth: 0.022,
            spine_depth: 0.058,
            toe_to_ankle_up: 0.02,
            toe_to_ankle_back: 0.11,
            ankle_section_up: 0.16,
            ankle_on_shank: true,
            facing_weight: 1.0,
            facing_torso_dist: 0.25,
            unobserved_relax_per_s: 2.0,
            unobserved_hang_weight: 0.1,
            hang_silhouette_weight: 0.1,
            arm_radius: 0.02,
            unobserved_foot_weight: 0.3,
            reject_residual_m: 0.15,
            pelvis_depth: 0.057,
            pelvis_depth_weight: 1.0,
            shoulder_depth: 0.032,
            shoulder_depth_weight: 1.0,
        }
    }
}

/// The unit viewing ray through `p`.
pub(crate) fn ray(p: [f32; 3]) -> [f64; 3] {
    let n = ((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) as f64)
        .sqrt()
        .max(1e-9);
    [p[0] as f64 / n, p[1] as f64 / n, p[2] as f64 / n]
}

fn along(p: [f32; 3], d: [f64; 3], s: f64) -> [f64; 3] {
    [
        p[0] as f64 + d[0] * s,
        p[1] as f64 + d[1] * s,
        p[2] as f64 + d[2] * s,
    ]
}

/// The joint targets of one frame's landmarks; `shins`: per foot (left, right) the
/// leg's cross-section `ankle_section_up` above its tip, where known.
pub fn targets(
    config: &FitConfig,
    m: &BodyMeasures,
    lm: &[Option<[f32; 3]>; 11],
    shins: &[Option<[f32; 3]>; 2],
) -> [Option<[f64; 3]>; 16] {
    let h = m.height_m as f64;
    let mut t = [None; 16];
    let on = config.surface_correction;
    let k = |v: f32| if on { v as f64 * h } else { 0.0 };
    let g = |l: Landmark| lm[l as usize];
    if let Some(p) = g(Landmark::Head) {
        // Down (camera y) to the head's centre, and a little into it.
        let r = ray(p);
        let q = along(p, r, k(config.head_top_to_centre) * 0.5);
        t[joint::HEAD] = Some([q[0], q[1] + k(config.head_top_to_centre), q[2]]);
    }
    for (hand, elbow, jh, je) in [
        (
            Landmark::LeftHand,
            Landmark::LeftElbow,
            joint::LEFT_HAND,
            joint::LEFT_ELBOW,
        ),
        (
            Landmark::RightHand,
            Landmark::RightElbow,
            joint::RIGHT_HAND,
            joint::RIGHT_ELBOW,
        ),
    ] {
        if let Some(e) = g(elbow) {
            t[je] = Some(along(e, ray(e), k(config.elbow_depth)));
        }
        if let Some(p) = g(hand) {
            let mut q = [p[0] as f64, p[1] as f64, p[2] as f64];
            if let (Some(e), true) = (t[je], on) {
                let d = [e[0] - q[0], e[1] - q[1], e[2] - q[2]];
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if n > 1e-6 {
                    let s = (config.hand_tip_to_palm as f64 * h).min(0.5 * n);
                    q = [
                        q[0] + d[0] / n * s,
                        q[1] + d[1] / n * s,
                        q[2] + d[2] / n * s,
                    ];
                }
            }
            t[jh] = Some(q);
        }
    }
    for (side, (foot, knee, jf, jk)) in [
        (
            Landmark::LeftFoot,
            Landmark::LeftKnee,
            joint::LEFT_FOOT,
            joint::LEFT_KNEE,
        ),
        (
            Landmark::RightFoot,
            Landmark::RightKnee,
            joint::RIGHT_FOOT,
            joint::RIGHT_KNEE,
        ),
    ]
    .into_iter()
    .enumerate()
    {
        if let Some(p) = g(knee) {
            t[jk] = Some(along(p, ray(p), k(config.knee_depth)));
        }
        if let Some(p) = g(foot) {
            let shin = shins[side].filter(|_| on && config.ankle_section_up > 0.0);
            let z = match shin {
                Some(s) => s[2] as f64 + k(config.knee_depth),
                None => p[2] as f64 + k(config.toe_to_ankle_back),
            };
            let y = p[1] as f64 - k(config.toe_to_ankle_up);
            let mut a = [p[0] as f64, y, z];
            if let (Some(s), Some(kn), true) = (shin, g(knee), config.ankle_on_shank) {
                let s = s.map(f64::from);
                let d = [
                    s[0] - kn[0] as f64,
                    s[1] - kn[1] as f64,
                    s[2] - kn[2] as f64,
                ];
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if n > 1e-3 && d[1] > 0.5 * n {
                    // Down the axis from the shin section to the ankle's height.
                    let along = ((y - s[1]) * n / d[1]).clamp(0.0, 0.3 * h);
                    a[0] = s[0] + d[0] / n * along;
                    a[2] = s[2] + d[2] / n * along + k(config.knee_depth);
                }
            }
            t[jf] = Some(a);
        }
    }
    if let Some(p) = g(Landmark::Chest) {
        t[joint::SPINE] = Some(along(p, ray(p), k(config.spine_depth)));
    }
    t
}

/// Where an arm that hangs beside the body, merged with it in the graph, lies at
/// the image row of `guess` (the point straight below its shoulder, a joint
/// centre): the person's outermost foreground column on that side near that row
/// (the median of the five rows around it, each the outermost pixel with a
/// foreground neighbour inward, within `reach_m` outward and `inward_m` inward
/// of the shoulder's column), moved inward by the arm's radius and along the
/// viewing ray by `behind_m` behind the surface seen there. `outward` is +1 for
/// the arm on the camera's +x side (the person's left), −1 for the other.
/// `None` where the rows are not known: off the image, fewer than three rows
/// with an edge in the window (the arm raised, or the foreground reaching past
/// the window: arm held out), or no foreground at the arm's axis.
#[allow(clippy::too_many_arguments)]
pub fn beside_body(
    depth_m: &[f32],
    width: usize,
    height: usize,
    proj: &crate::camera::Projection,
    guess: [f64; 3],
    outward: f32,
    radius_m: f32,
    behind_m: f32,
    reach_m: f32,
    inward_m: f32,
) -> Option<[f64; 3]> {
    let g = [guess[0] as f32, guess[1] as f32, guess[2] as f32];
    let [u, v] = proj.pixel_from_camera(g)?;
    if !(u.is_finite() && v.is_finite()) {
        return None;
    }
    let px = |m: f32| m * proj.fx / g[2];
    let (w, h) = (width as f32, height as f32);
    // The window's inner and outer columns, the outer one inside the image.
    let inner = u - outward * px(inward_m);
    let outer = u + outward * px(reach_m);
    let vr = v.round();
    if !(vr >= 0.0 && vr < h && inner >= 0.0 && inner < w) {
        return None;
    }
    let (inner, outer) = (inner as isize, outer.clamp(0.0, w - 1.0) as isize);
    let step: isize = if outward > 0.0 { -1 } else { 1 };
    let mut edges = [0isize; 5];
    let mut n = 0;
    for dv in -2isize..=2 {
        let row = vr as isize + dv;
        if row < 0 || row >= height as isize {
            continue;
        }
        let at = |c: isize| depth_m[row as usize * width + c as usize] > 0.0;
        if at(outer) {
            // The foreground goes on past the window: not an arm hanging here.
            continue;
        }
        let mut c = outer;
        while c != inner {
            if at(c) && at(c + step) {
                edges[n] = c;
                n += 1;
                break;
            }
            c += step;
        }
    }
    if n < 3 {
        return None;
    }
    let e = &mut edges[..n];
    e.sort_unstable();
    let edge = e[n / 2] as f32;
    let axis = edge + step as f32 * px(radius_m);
    if (axis - inner as f32) * outward < 0.0 {
        return None;
    }
    let c = axis.round() as usize;
    let z = depth_m[vr as usize * width + c];
    if !(z > 0.0) {
        return None;
    }
    let p = proj.camera_from_pixel(axis, vr, z);
    Some(along(p, ray(p), behind_m as f64))
}

/// The depth of the visible surface around `p`'s pixel: the median of the
/// foreground depths within `radius_m` of it (a square window), over those no more
/// than `front_m` in front of `p` nor `back_m` behind it. `None` off the image or
/// where fewer than half the window's pixels qualify. At most 11 × 11 pixels are
/// read (the window's radius is capped at 5 pixels).
pub fn surface_depth(
    depth_m: &[f32],
    width: usize,
    height: usize,
    proj: &crate::camera::Projection,
    p: [f64; 3],
    radius_m: f32,
    front_m: f32,
    back_m: f32,
) -> Option<f32> {
    let g = [p[0] as f32, p[1] as f32, p[2] as f32];
    let [u, v] = proj.pixel_from_camera(g)?;
    if !(u.is_finite() && v.is_finite() && g[2] > 0.0) {
        return None;
    }
    let r = (radius_m * proj.fx / g[2]).round().clamp(1.0, 5.0) as isize;
    let (u, v) = (u.round() as isize, v.round() as isize);
    if u - r < 0 || v - r < 0 || u + r >= width as isize || v + r >= height as isize {
        return None;
    }
    let mut vals = [0f32; 121];
    let mut n = 0;
    for y in v - r..=v + r {
        let row = &depth_m[y as usize * width..][..width];
        for &z in &row[(u - r) as usize..=(u + r) as usize] {
            if z > 0.0 && z >= g[2] - front_m && z <= g[2] + back_m {
                vals[n] = z;
                n += 1;
            }
        }
    }
    let side = (2 * r + 1) as usize;
    if 2 * n < side * side {
        return None;
    }
    let vals = &mut vals[..n];
    vals.sort_unstable_by(f32::total_cmp);
    Some(vals[n / 2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Projection;

    fn proj() -> Projection {
        Projection {
            inv_fx: 1.0 / 285.0,
            inv_fy: 1.0 / 285.0,
            fx: 285.0,
            fy: 285.0,
            cx: 160.0,
            cy: 120.0,
        }
    }

    #[test]
    fn surface_depth_is_the_median_of_the_window_within_the_band() {
        let (w, h) = (320usize, 240usize);
        let p = proj();
        // A wall at 3 m; a hand at 2.7 m over the window's left third.
        let mut d = vec![3.0f32; w * h];
        for v in 110..=130 {
            for u in 150..157 {
                d[v * w + u] = 2.7;
            }
        }
        // A joint 0.1 m behind the wall at the principal point; window radius
        // 0.0525 m = 5 px at 3.1 m.
        let at = [0.0, 0.0, 3.1];
        let z = surface_depth(&d, w, h, &p, at, 0.0525, 0.3, 0.1).unwrap();
        assert_eq!(z, 3.0);
        // The band keeps the hand out even where it covers most of the window.
        for v in 110..=130 {
            for u in 150..=162 {
                d[v * w + u] = 2.7;
            }
        }
        assert_eq!(surface_depth(&d, w, h, &p, at, 0.0525, 0.5, 0.1), Some(2.7));
        assert_eq!(surface_depth(&d, w, h, &p, at, 0.0525, 0.3, 0.1), None);
        // No foreground, or the window off the image: none.
        let empty = vec![0.0f32; w * h];
        assert_eq!(surface_depth(&empty, w, h, &p, at, 0.0525, 0.3, 0.1), None);
        assert_eq!(
            surface_depth(&d, w, h, &p, [1.8, 0.0, 3.1], 0.0525, 0.3, 0.1),
            None
        );
        assert_eq!(
            surface_depth(&d, w, h, &p, [0.0, 0.0, -1.0], 0.0525, 0.3, 0.1),
            None
        );
    }

    /// A torso 0.3 m wide at 3 m with an arm column 0.07 m wide beside it (a gap
    /// of two pixels at `gap`), both sides.
    fn scene(gap: bool) -> Vec<f32> {
        let (w, h) = (320, 240);
        let mut d = vec![0.0f32; w * h];
        let p = proj();
        let col = |x: f32| (p.fx * x / 3.0 + p.cx).round() as usize;
        for v in 60..200 {
            for u in col(-0.15)..=col(0.15) {
                d[v * w + u] = 3.0;
            }
            for s in [-1.0f32, 1.0] {
                let (a, b) = (col(s * 0.16), col(s * 0.23));
                let (a, b) = (a.min(b), a.max(b));
                for u in a..=b {
                    d[v * w + u] = 2.98;
                }
                if gap {
                    let g = col(s * 0.155);
                    d[v * w + g] = 0.0;
                }
            }
        }
        d
    }

    /// [`beside_body`] on a 320×240 image with the test's arm: radius 0.035 m,
    /// 0.03 m behind the surface, a window from 0.04 m inward to 0.35 m outward.
    fn find(depth: &[f32], guess: [f64; 3], outward: f32) -> Option<[f64; 3]> {
        beside_body(
            depth,
            320,
            240,
            &proj(),
            guess,
            outward,
            0.035,
            0.03,
            0.35,
            0.04,
        )
    }

    #[test]
    fn a_hanging_arm_is_found_at_the_silhouettes_side() {
        for gap in [false, true] {
            let d = scene(gap);
            for s in [-1.0f32, 1.0] {
                // Shoulder joint at ±0.17 m: the guess straight below it.
                let p = find(&d, [s as f64 * 0.17, 0.1, 3.0], s).expect("arm found");
                // The arm's outer edge at ±0.23 m, its axis 0.035 m inward of it.
                assert!((p[0] - s as f64 * 0.195).abs() < 0.015, "{p:?}");
                assert!((p[2] - 3.01).abs() < 0.01, "{p:?}");
                assert!((p[1] - 0.1).abs() < 0.02, "{p:?}");
            }
        }
    }

    #[test]
    fn no_arm_where_the_foreground_runs_past_the_window_or_there_is_none() {
        let (w, h) = (320usize, 240usize);
        // Everything foreground: the edge is past the window.
        assert!(find(&vec![3.0f32; w * h], [0.17, 0.1, 3.0], 1.0).is_none());
        // Nothing at all.
        assert!(find(&vec![0.0f32; w * h], [0.17, 0.1, 3.0], 1.0).is_none());
        // Off the image, or behind the camera.
        let d = scene(false);
        assert!(find(&d, [5.0, 0.1, 3.0], 1.0).is_none());
        assert!(find(&d, [0.17, 0.1, -1.0], 1.0).is_none());
        // The torso only (arms raised), 0.147 m to each side: its edge lies
        // inward of the window's inner column, 0.04 m in from the shoulder's 0.2 m.
        let mut torso = vec![0.0f32; w * h];
        for v in 60..200 {
            for u in 146..=174 {
                torso[v * w + u] = 3.0;
            }
        }
        assert!(find(&torso, [0.2, 0.1, 3.0], 1.0).is_none());
    }
}
