//! groundtruth.jsonl: ground-truth joints (and, for synthetic recordings, the true
//! extremity points), read line by line.

use crate::error::{Error, Result};
use crate::pose::JOINT_NAMES;
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// Names of the extremity points in the optional `extremities` object: the true
/// points the primary landmarks aim at (top of the head, tips of hands and feet).
pub const EXTREMITY_NAMES: [&str; 5] =
    ["head", "left_hand", "right_hand", "left_foot", "right_foot"];

/// Ground truth of one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GroundTruth {
    /// Frame index.
    pub frame: u64,
    /// The sixteen joints, or `None` where the line has `"joints": null`.
    pub joints: Option<[[f32; 3]; 16]>,
    /// The true extremity points (synthetic recordings), in [`EXTREMITY_NAMES`] order;
    /// `None` for one out of the camera's view.
    pub extremities: Option<[Option<[f32; 3]>; 5]>,
}

/// A streaming reader of groundtruth.jsonl.
pub struct GroundTruthReader {
    path: PathBuf,
    lines: std::io::Lines<std::io::BufReader<std::fs::File>>,
    line: usize,
    pending: Option<GroundTruth>,
}

impl GroundTruthReader {
    /// Opens the file.
    pub fn open(path: &Path) -> Result<Self> {
        let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        Ok(GroundTruthReader {
            path: path.to_path_buf(),
            lines: std::io::BufReader::new(f).lines(),
            line: 0,
            pending: None,
        })
    }

    /// The next entry of the file, or `None` at its end.
    ///
    /// Fails with [`Error::Json`] naming the line for malformed JSON, a missing joint
    /// or a non-numeric coordinate.
    pub fn next_entry(&mut self) -> Result<Option<GroundTruth>> {
        if let Some(p) = self.pending.take() {
            return Ok(Some(p));
        }
        loop {
            let Some(line) = self.lines.next() else {
                return Ok(None);
            };
            self.line += 1;
            let line = line.map_err(|e| Error::io(&self.path, e))?;
            if line.trim().is_empty() {
                continue;
            }
            return parse_line(&line).map(Some).map_err(|message| Error::Json {
                path: self.path.clone(),
                line: self.line,
                message,
            });
        }
    }

    /// The entry for `frame`, reading forward (frames must be asked in increasing
    /// order); `None` if the file has no entry for it.
    pub fn for_frame(&mut self, frame: u64) -> Result<Option<GroundTruth>> {
        while let Some(e) = self.next_entry()? {
            if e.frame == frame {
                return Ok(Some(e));
            }
            if e.frame > frame {
                self.pending = Some(e);
                return Ok(None);
            }
        }
        Ok(None)
    }
}

fn point(v: &serde_json::Value, name: &str) -> std::result::Result<[f32; 3], String> {
    let a = v
        .as_array()
        .filter(|a| a.len() == 3)
        .ok_or_else(|| format!("`{name}`: expected [x, y, z]"))?;
    let mut p = [0.0f32; 3];
    for (i, x) in a.iter().enumerate() {
        let f = x
            .as_f64()
            .ok_or_else(|| format!("`{name}`: expected numbers, got {x}"))?;
        if !f.is_finite() {
            return Err(format!("`{name}`: non-finite coordinate"));
        }
        p[i] = f as f32;
    }
    Ok(p)
}

fn parse_line(line: &str) -> std::result::Result<GroundTruth, String> {
    let v: serde_json::Value = serde_json::from_str(line).map_err(|e| e.to_string())?;
    let frame = v
        .get("frame")
        .and_then(|f| f.as_u64())
        .ok_or("expected an integer `frame`")?;
    let joints = match v.get("joints") {
        None | Some(serde_json::Value::Null) => None,
        Some(j) => {
            let mut out = [[0.0f32; 3]; 16];
            for (i, name) in JOINT_NAMES.iter().enumerate() {
                let p = j
                    .get(name)
                    .ok_or_else(|| format!("joint `{name}` missing"))?;
                out[i] = point(p, name)?;
            }
            Some(out)
        }
    };
    let extremities = match v.get("extremities") {
        None | Some(serde_json::Value::Null) => None,
        Some(e) => {
            let mut out = [None; 5];
            for (i, name) in EXTREMITY_NAMES.iter().enumerate() {
                let p = e
                    .get(name)
                    .ok_or_else(|| format!("extremity `{name}` missing"))?;
                if !p.is_null() {
                    out[i] = Some(point(p, name)?);
                }
            }
            Some(out)
        }
    };
    Ok(GroundTruth {
        frame,
        joints,
        extremities,
    })
}
