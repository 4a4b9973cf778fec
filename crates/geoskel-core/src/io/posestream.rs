//! The JSON Lines pose stream of FORMATS.md, written by hand so that the output is the
//! same byte for byte on every run and platform.

use crate::pose::{Pose, JOINT_NAMES, LANDMARK_NAMES};
use std::fmt::Write;

/// What to put in each line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoseStreamOptions {
    /// Write `timings_us` (wall times differ between runs; leave them out for
    /// byte-identical output).
    pub timings: bool,
}

impl Default for PoseStreamOptions {
    fn default() -> Self {
        PoseStreamOptions { timings: true }
    }
}

fn num(out: &mut String, v: f32) {
    if v.is_finite() {
        // Shortest representation that reads back as the same f32.
        let _ = write!(out, "{v}");
    } else {
        out.push_str("null");
    }
}

fn point(out: &mut String, p: [f32; 3]) {
    out.push('[');
    num(out, p[0]);
    out.push_str(", ");
    num(out, p[1]);
    out.push_str(", ");
    num(out, p[2]);
    out.push(']');
}

/// Appends one pose as a JSON line (with the trailing newline) to `out`.
pub fn write_pose_line(out: &mut String, pose: &Pose, opts: PoseStreamOptions) {
    let _ = write!(
        out,
        "{{\"frame\": {}, \"stamp_ns\": {}, \"state\": \"{}\", ",
        pose.frame,
        pose.stamp_ns,
        pose.state.as_str()
    );
    out.push_str("\"joints\": ");
    match &pose.joints {
        None => out.push_str("null"),
        Some(j) => {
            out.push('{');
            for (i, name) in JOINT_NAMES.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                let _ = write!(out, "\"{name}\": ");
                point(out, j[i]);
            }
            out.push('}');
        }
    }
    out.push_str(", \"landmarks\": {");
    for (i, name) in LANDMARK_NAMES.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let _ = write!(out, "\"{name}\": ");
        match pose.landmarks[i] {
            Some(p) => point(out, p),
            None => out.push_str("null"),
        }
    }
    out.push_str("}, \"joint_angles\": ");
    if pose.dofs == 0 {
        out.push_str("null");
    } else {
        out.push('[');
        for (i, &a) in pose.angles().iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            num(out, a);
        }
        out.push(']');
    }
    if opts.timings {
        let t = &pose.timings;
        let _ = write!(
            out,
            ", \"timings_us\": {{\"preprocess\": {}, \"graph\": {}, \"geodesic\": {}, \"landmarks\": {}, \"flow\": {}, \"ik\": {}, \"total\": {}}}",
            t.preprocess_us, t.graph_us, t.geodesic_us, t.landmarks_us, t.flow_us, t.ik_us, t.total_us
        );
    }
    out.push_str("}\n");
}
