//! Calibration in the T-pose: recognising it, choosing τ for this person and measuring
//! the body's proportions from which the secondary-landmark distances follow.

use crate::landmarks::{Extremities, Extremity};

/// Settings of the calibration.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "io", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "io", serde(default))]
pub struct CalibrationConfig {
    /// How long the T-pose must be held, seconds. Default 0.3.
    pub hold_s: f32,
    /// Fewest T-pose frames, whatever the frame rate. Default 3.
    pub min_frames: usize,
    /// Smallest τ tried, metres. Default 0.10.
    pub tau_min_m: f32,
    /// Largest τ tried, metres. Default 1.0.
    pub tau_max_m: f32,
    /// Step of the τ sweep, metres. Default 0.01.
    pub tau_step_m: f32,
    /// τ is placed this fraction of the way into the interval of τ over which the five
    /// extremities are separate. Default 0.5.
    pub tau_position: f32,
    /// In the T-pose each hand is at least this far from the centre sideways, metres.
    /// Default 0.4.
    pub min_hand_reach_m: f32,
    /// Hand-tip to elbow, as a fraction of the arm from the shoulder joint to the tip
    /// (anthropometry: (forearm + hand) / (upper arm + forearm + hand) = 0.254 / 0.44).
    pub forearm_fraction: f32,
    /// Shoulder joint half-width as a fraction of body height (0.105).
    pub shoulder_half_width_fraction: f32,
    /// Foot tip to knee along the surface, as a fraction of body height (0.36).
    pub shank_fraction: f32,
    /// Height of the spine joint above the soles, as a fraction of body height (0.674).
    pub spine_height_fraction: f32,
    /// The T-pose's head-top-to-toe-tips distance as a fraction of body height (0.98:
    /// the visible top of the head lies ~1% below the crown, the toe tips ~2% above the
    /// floor and 12% in front of the ankles).
    pub tpose_extent_fraction: f32,
    /// Start from any upright pose facing the camera (head up, feet down, arms
    /// anywhere) when no T-pose is seen. Default true.
    pub upright: bool,
    /// τ of a person initialised upright, as a fraction of the measured height
    /// (the T-pose calibration gives 0.36–0.41 on the synthetic bodies). Default 0.39.
    pub upright_tau_fraction: f32,
    /// Arm span as a fraction of height, where the span cannot be measured
    /// (anthropometry: 1.0–1.06). Default 1.03.
    pub span_per_height: f32,
    /// An upright start needs the pose this long (0: the first frame that shows
    /// it), seconds. Default 0.
    pub upright_hold_s: f32,
    /// After an upright start, the height keeps being measured (whenever head and
    /// feet are found with the torso upright) for this long, and the body model
    /// rescaled to the median so far, seconds. Default 1.
    pub upright_refine_s: f32,
    /// A person lost and seen upright again (the upright start's head and feet)
    /// taller than the measured height by more than this fraction was not
    /// standing when measured (an upright start while seated or crouched, then
    /// standing up: the small model cannot reach and the fit fails): measured
    /// again from this frame, as a new start, instead of resuming with the old
    /// measures. Nobody grows; a person who sits down keeps the height. 0 turns
    /// it off. Default 0.1.
    pub regrow_ratio: f32,
    /// While tracking (after the refinement), how often the person's height is
    /// probed as the upright start would measure it: head and feet by geometry,
    /// over a sweep of τ, only when the foreground's vertical extent already
    /// exceeds the measured height by `regrow_ratio`. Two probes in a row taller
    /// by that ratio and the person is measured again: a crouched or seated start
    /// that stands up without the fit failing. Seconds; 0 probes every frame.
    /// After a sweep that found the person no taller (an arm raised overhead),
    /// the next sweep waits until the extent has grown by 3 cm or 1 s has passed.
    /// Default 0.2.
    pub regrow_probe_s: f32,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            hold_s: 0.3,
            min_frames: 3,
            tau_min_m: 0.10,
            tau_max_m: 1.0,
            tau_step_m: 0.01,
            tau_position: 0.5,
            min_hand_reach_m: 0.4,
            forearm_fraction: 0.577,
            shoulder_half_width_fraction: 0.105,
            shank_fraction: 0.36,
            spine_height_fraction: 0.674,
            tpose_extent_fraction: 0.98,
            upright: true,
            upright_tau_fraction: 0.39,
            span_per_height: 1.03,
            upright_hold_s: 0.0,
            upright_refine_s: 1.0,
            regrow_ratio: 0.1,
            regrow_probe_s: 0.2,
        }
    }
}

/// What one T-pose frame shows.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TPoseObservation {
    /// Smallest τ at which the five extremities are separate.
    pub tau_low: f32,
    /// Largest such τ.
    pub tau_high: f32,
    /// Head top to soles, metres (vertical extent).
    pub height_m: f32,
    /// Hand tip to hand tip, metres.
    pub span_m: f32,
    /// Height of the centre point above the soles, metres.
    pub center_height_m: f32,
    /// The five extremities in label order (head, left hand, right hand, left foot,
    /// right foot), positions.
    pub pos: [[f32; 3]; 5],
}

/// The person's measurements, fixed after calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyMeasures {
    /// τ, metres.
    pub tau_m: f32,
    /// Body height, metres.
    pub height_m: f32,
    /// Arm span, metres.
    pub span_m: f32,
    /// Geodesic distance from a hand tip to its elbow, metres.
    pub hand_to_elbow_m: f32,
    /// Geodesic distance from a foot tip to its knee, metres.
    pub foot_to_knee_m: f32,
    /// Geodesic distance from the centre toward the head to the chest, metres.
    pub center_to_chest_m: f32,
}

/// Labels five extremities in T-pose geometry, if they form one: the head above the
/// centre, the hands far out to the sides and above the centre, the feet below; left
/// on the person's left (+x). Returns indices in label order.
pub fn tpose_labels(
    config: &CalibrationConfig,
    ext: &Extremities,
    center: [f32; 3],
) -> Option<[usize; 5]> {
    if ext.len != 5 {
        return None;
    }
    let e: &[Extremity] = ext.as_slice();
    let mut idx = [0usize, 1, 2, 3, 4];
    // Sort by height (y grows downwards): head first, feet last.
    idx.sort_by(|&a, &b| e[a].pos[1].total_cmp(&e[b].pos[1]).then(a.cmp(&b)));
    // The two hands are the two most lateral of the first four by height.
    let mut upper = [idx[0], idx[1], idx[2]];
    upper.sort_by(|&a, &b| {
        (e[a].pos[0] - center[0])
            .abs()
            .total_cmp(&(e[b].pos[0] - center[0]).abs())
            .then(a.cmp(&b))
    });
    let head = upper[0];
    let (h1, h2) = (upper[1], upper[2]);
    let (lh, rh) = if e[h1].pos[0] > e[h2].pos[0] {
        (h1, h2)
    } else {
        (h2, h1)
    };
    let (f1, f2) = (idx[3], idx[4]);
    let (lf, rf) = if e[f1].pos[0] > e[f2].pos[0] {
        (f1, f2)
    } else {
        (f2, f1)
    };
    let c = center;
    let hp = e[head].pos;
    let ok_head = hp[1] < c[1] - 0.2 && (hp[0] - c[0]).abs() < 0.2;
    let reach = config.min_hand_reach_m;
    let ok_hands = e[lh].pos[0] - c[0] > reach
        && c[0] - e[rh].pos[0] > reach
        && e[lh].pos[1] < c[1]
        && e[rh].pos[1] < c[1]
        && e[lh].pos[1] > hp[1]
        && e[rh].pos[1] > hp[1];
    let ok_feet =
        e[lf].pos[1] > c[1] + 0.4 && e[rf].pos[1] > c[1] + 0.4 && e[lf].pos[0] > e[rf].pos[0];
    (ok_head && ok_hands && ok_feet).then_some([head, lh, rh, lf, rf])
}

/// Labels the extremities of an upright person facing the camera, if they show one:
/// a head above the centre and near its vertical, and a foot well below it (two
/// where the legs are apart, left and right); hands, where regions of their own, at the sides below the head
/// (the most lateral on each side). Returns indices in label order (head, left hand,
/// right hand, left foot, right foot); hands and one foot may be missing.
pub fn upright_labels(ext: &Extremities, center: [f32; 3]) -> Option<[Option<usize>; 5]> {
    let e: &[Extremity] = ext.as_slice();
    let c = center;
    let mut head: Option<usize> = None;
    for (i, x) in e.iter().enumerate() {
        let p = x.pos;
        if p[1] < c[1] - 0.2
            && (p[0] - c[0]).abs() < 0.2
            && head.map(|h| p[1] < e[h].pos[1]).unwrap_or(true)
        {
            head = Some(i);
        }
    }
    let head = head?;
    // The two lowest well below the centre.
    let (mut f1, mut f2): (Option<usize>, Option<usize>) = (None, None);
    for (i, x) in e.iter().enumerate() {
        if x.pos[1] <= c[1] + 0.4 {
            continue;
        }
        match (f1, f2) {
            (None, _) => f1 = Some(i),
            (Some(a), _) if x.pos[1] > e[a].pos[1] => {
                f2 = f1;
                f1 = Some(i);
            }
            (Some(_), None) => f2 = Some(i),
            (Some(_), Some(b)) if x.pos[1] > e[b].pos[1] => f2 = Some(i),
            _ => {}
        }
    }
    let f1 = f1?;
    // Legs together (one region down to the feet) leave one foot, by its side.
    let (lf, rf) = match f2 {
        Some(f2) if (e[f1].pos[0] - e[f2].pos[0]).abs() >= 0.05 => {
            if e[f1].pos[0] > e[f2].pos[0] {
                (Some(f1), Some(f2))
            } else {
                (Some(f2), Some(f1))
            }
        }
        _ if e[f1].pos[0] > c[0] => (Some(f1), None),
        _ => (None, Some(f1)),
    };
    let (mut lh, mut rh): (Option<usize>, Option<usize>) = (None, None);
    for (i, x) in e.iter().enumerate() {
        if i == head || Some(i) == lf || Some(i) == rf {
            continue;
        }
        let p = x.pos;
        let dx = p[0] - c[0];
        if dx > 0.1 && lh.map(|h| dx > e[h].pos[0] - c[0]).unwrap_or(true) {
            lh = Some(i);
        } else if dx < -0.1 && rh.map(|h| dx < e[h].pos[0] - c[0]).unwrap_or(true) {
            rh = Some(i);
        }
    }
    Some([Some(head), lh, rh, lf, rf])
}

/// The person's measures from upright observations (no T-pose): height as in the
/// T-pose, the arm span from the height, τ a fixed fraction of the height.
pub fn measure_upright(config: &CalibrationConfig, obs: &[TPoseObservation]) -> BodyMeasures {
    let mut m = measure(config, obs);
    let height = m.height_m;
    let span = config.span_per_height * height;
    let arm = (0.5 * span - config.shoulder_half_width_fraction * height).max(0.1);
    m.span_m = span;
    m.hand_to_elbow_m = config.forearm_fraction * arm;
    m.tau_m = config.upright_tau_fraction * height;
    m
}

/// Median of a small slice (sorted in place).
pub fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Most calibration frames remembered.
pub const MAX_CALIBRATION_FRAMES: usize = 64;

/// Turns the T-pose observations of the hold period into the person's measures.
pub fn measure(config: &CalibrationConfig, obs: &[TPoseObservation]) -> BodyMeasures {
    let mut buf = [0.0f32; MAX_CALIBRATION_FRAMES];
    let n = obs.len().min(MAX_CALIBRATION_FRAMES);
    let mut med = |f: &dyn Fn(&TPoseObservation) -> f32| {
        for i in 0..n {
            buf[i] = f(&obs[i]);
        }
        median(&mut buf[..n])
    };
    let lo = med(&|o| o.tau_low);
    let hi = med(&|o| o.tau_high);
    let height = med(&|o| o.height_m) / config.tpose_extent_fraction;
    let span = med(&|o| o.span_m);
    let ch = med(&|o| o.center_height_m);
    let arm = (0.5 * span - config.shoulder_half_width_fraction * height).max(0.1);
    BodyMeasures {
        tau_m: lo + config.tau_position * (hi - lo).max(0.0),
        height_m: height,
        span_m: span,
        hand_to_elbow_m: config.forearm_fraction * arm,
        foot_to_knee_m: config.shank_fraction * height,
        center_to_chest_m: (config.spine_height_fraction * height - ch).max(0.03),
    }
}
