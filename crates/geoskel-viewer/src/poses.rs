//! A recorded pose stream (FORMATS.md, "Pose stream: JSON Lines"), read whole for
//! random access by frame.

use geoskel_core::pose::{TrackState, JOINT_NAMES, LANDMARK_NAMES};
use geoskel_core::Timings;
use serde_json::Value;
use std::path::Path;

/// One line of a pose stream.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedPose {
    /// The input frame it belongs to.
    pub frame: u64,
    /// The state the tracker reported.
    pub state: TrackState,
    /// The sixteen joints, metres, camera frame (absent while not tracking).
    pub joints: Option<[[f32; 3]; 16]>,
    /// The eleven landmarks.
    pub landmarks: [Option<[f32; 3]>; 11],
    /// Per-stage wall times, when the stream has them.
    pub timings: Option<Timings>,
}

/// A pose stream indexed by frame.
#[derive(Debug, Clone, Default)]
pub struct PoseStream {
    by_frame: Vec<Option<RecordedPose>>,
    lines: usize,
}

impl PoseStream {
    /// Reads a `.jsonl` pose stream. Fails with a message naming the file and line
    /// for a line that is not a pose (what was expected and what came).
    pub fn read(path: &Path) -> Result<PoseStream, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses the text of a pose stream.
    pub fn parse(text: &str) -> Result<PoseStream, String> {
        let mut out = PoseStream::default();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let p = parse_line(line).map_err(|e| format!("line {}: {e}", i + 1))?;
            let f = p.frame as usize;
            if f > 10_000_000 {
                return Err(format!(
                    "line {}: expected a frame index below 10,000,000, got {f}",
                    i + 1
                ));
            }
            if out.by_frame.len() <= f {
                out.by_frame.resize(f + 1, None);
            }
            out.by_frame[f] = Some(p);
            out.lines += 1;
        }
        if out.lines == 0 {
            return Err("expected at least one pose line, got none".into());
        }
        Ok(out)
    }

    /// The pose of frame `i`, if the stream has one.
    pub fn get(&self, i: usize) -> Option<&RecordedPose> {
        self.by_frame.get(i).and_then(Option::as_ref)
    }

    /// Number of poses read.
    pub fn len(&self) -> usize {
        self.lines
    }

    /// True when no pose was read (never, for a stream that parsed).
    pub fn is_empty(&self) -> bool {
        self.lines == 0
    }
}

fn point(v: &Value, what: &str) -> Result<Option<[f32; 3]>, String> {
    match v {
        Value::Null => Ok(None),
        Value::Array(a) if a.len() == 3 => {
            let mut p = [0f32; 3];
            for (k, x) in a.iter().enumerate() {
                let x = x
                    .as_f64()
                    .ok_or_else(|| format!("{what}: expected a number, got {x}"))?;
                if !x.is_finite() {
                    return Err(format!("{what}: expected a finite number, got {x}"));
                }
                p[k] = x as f32;
            }
            Ok(Some(p))
        }
        other => Err(format!("{what}: expected [x, y, z] or null, got {other}")),
    }
}

fn parse_line(line: &str) -> Result<RecordedPose, String> {
    let v: Value = serde_json::from_str(line).map_err(|e| format!("not JSON: {e}"))?;
    let frame = v
        .get("frame")
        .and_then(Value::as_u64)
        .ok_or("expected an integer \"frame\"")?;
    let state = match v.get("state").and_then(Value::as_str) {
        Some("tracking") => TrackState::Tracking,
        Some("lost") => TrackState::Lost,
        Some("calibrating") => TrackState::Calibrating,
        // Ground-truth files have joints only.
        None => TrackState::Tracking,
        Some(s) => {
            return Err(format!(
                "\"state\": expected calibrating, tracking or lost, got {s:?}"
            ))
        }
    };
    let joints = match v.get("joints") {
        None | Some(Value::Null) => None,
        Some(Value::Object(m)) => {
            let mut j = [[0f32; 3]; 16];
            for (k, name) in JOINT_NAMES.iter().enumerate() {
                let p = m
                    .get(*name)
                    .ok_or_else(|| format!("\"joints\": expected {name:?}, missing"))?;
                j[k] = point(p, name)?.ok_or_else(|| format!("\"joints\": {name:?} is null"))?;
            }
            Some(j)
        }
        Some(other) => return Err(format!("\"joints\": expected an object, got {other}")),
    };
    let mut landmarks = [None; 11];
    if let Some(Value::Object(m)) = v.get("landmarks") {
        for (k, name) in LANDMARK_NAMES.iter().enumerate() {
            if let Some(p) = m.get(*name) {
                landmarks[k] = point(p, name)?;
            }
        }
    }
    let timings = v.get("timings_us").and_then(Value::as_object).map(|t| {
        let g = |k: &str| {
            t.get(k)
                .and_then(Value::as_u64)
                .unwrap_or(0)
                .min(u32::MAX as u64) as u32
        };
        Timings {
            preprocess_us: g("preprocess"),
            graph_us: g("graph"),
            geodesic_us: g("geodesic"),
            landmarks_us: g("landmarks"),
            flow_us: g("flow"),
            ik_us: g("ik"),
            total_us: g("total"),
        }
    });
    Ok(RecordedPose {
        frame,
        state,
        joints,
        landmarks,
        timings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_line_and_refuses_bad_ones() {
        let mut joints = serde_json::Map::new();
        for n in JOINT_NAMES {
            joints.insert(n.into(), serde_json::json!([0.1, 0.2, 2.0]));
        }
        let line = serde_json::json!({"frame": 3, "state": "tracking", "joints": joints,
            "landmarks": {"head": [0.0, -0.8, 2.1], "left_elbow": null},
            "timings_us": {"total": 900, "ik": 35}});
        let s = PoseStream::parse(&format!("{line}\n")).unwrap();
        assert_eq!(s.len(), 1);
        assert!(s.get(0).is_none());
        let p = s.get(3).unwrap();
        assert_eq!(p.joints.unwrap()[5], [0.1, 0.2, 2.0]);
        assert_eq!(p.timings.unwrap().total_us, 900);
        assert_eq!(p.landmarks[1], Some([0.0, -0.8, 2.1]));
        for (bad, says) in [
            ("{\"frame\": 1, \"state\": \"flying\"}", "state"),
            ("{\"state\": \"lost\"}", "frame"),
            ("not json", "not JSON"),
            ("{\"frame\": 1, \"joints\": {\"pelvis\": [1, 2]}}", "pelvis"),
            ("", "none"),
        ] {
            let e = PoseStream::parse(bad).unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
