//! # geoskel-core
//!
//! Full-body skeleton tracking of one person from depth images, after Schwarz,
//! Mkhitaryan, Mateus and Navab, "Human skeleton tracking from depth data using
//! geodesic distances and optical flow" (Image and Vision Computing, 2012).
//!
//! Per frame ([`Tracker::track`]): median filter, background subtraction and 3D points
//! ([`preprocess`]); the surface graph of Eq. 1 ([`graph`]); geodesic distances from the
//! body centre by Dijkstra on a radix heap ([`geodesic`]); the extremities beyond τ,
//! labelled by matching to the previous frame from a T-pose start, and the secondary
//! landmarks ([`landmarks`], [`calibration`]).
//!
//! ```
//! use geoskel_core::{Intrinsics, Pose, Tracker, TrackerConfig, LANDMARK_NAMES};
//! let camera = Intrinsics { width: 64, height: 48, fx: 57.5, fy: 57.5, cx: 31.5, cy: 23.5,
//!                           depth_unit_m: 0.001, fps: 30.0 };
//! let mut tracker = Tracker::new(TrackerConfig::default(), camera, None)?;
//! let mut pose = Pose::default();
//! let frames: Vec<Vec<u16>> = vec![vec![0; 64 * 48]; 2];
//! for (i, depth) in frames.iter().enumerate() {
//!     tracker.track(depth, None, i as i64 * 33_333_333, &mut pose)?;
//!     for (name, p) in LANDMARK_NAMES.iter().zip(pose.landmarks) {
//!         if let Some(p) = p { println!("{name}: {p:?}"); }
//!     }
//! }
//! # Ok::<(), geoskel_core::Error>(())
//! ```

// NaN-aware comparisons (`!(x <= limit)` is true for NaN) are intended throughout.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod buf;
pub mod calibration;
pub mod camera;
pub mod decimate;
pub mod error;
pub mod eval;
pub mod fit;
pub mod flow;
pub mod geodesic;
pub mod graph;
pub mod ik;
pub mod islands;
pub mod landmarks;
pub mod moments;
pub mod occlusion;
pub mod person;
pub mod pixel;
pub mod pose;
pub mod preprocess;
pub mod skeleton;
pub mod tracker;

#[cfg(feature = "io")]
pub mod io;
#[cfg(feature = "synth")]
pub mod synth;

pub use camera::{Intrinsics, Projection};
pub use error::{Error, Result};
pub use pose::{Landmark, Pose, Timings, TrackState, JOINT_NAMES, LANDMARK_NAMES};
pub use tracker::{Implausible, Intensity, Sensor, StateConfig, Tracker, TrackerConfig};
