//! A synthetic renderer of people, for tests, benchmarks and fixtures (feature `synth`).
//!
//! A person of capsules and ellipsoids on the 16-joint skeleton, in several body sizes,
//! performs scripted motions that start with about one second of T-pose, in front of a
//! static scene (back wall, floor, a cabinet). Each frame is ray cast into a depth image
//! and an aligned intensity image (textured clothing and skin that move with the body),
//! through one of two camera models with their typical noise:
//! [`CameraProfile::Kinect`] (640×480, f ≈ 575 px, 30 fps, disparity quantisation that
//! grows with z², dropouts along depth edges, RGB) and [`CameraProfile::TimeOfFlight`]
//! (204×204, 40° field of view, 10 fps, Gaussian noise growing with z², flying pixels,
//! a 16-bit amplitude image). Ground truth: the joints of FORMATS.md and the true
//! extremity points: the tips of hands and feet, and the top of the head as the camera
//! can see it (the highest point of the head's occluding contour; from a camera below
//! the head the crown itself is hidden).

mod body;
mod motion;
mod render;
mod write;

pub use body::{BodyShape, Skeleton};
pub use motion::{BodyPose, Limb, Motion};
pub use render::{CameraProfile, IntensityImage, RenderedFrame, Scene};
pub use write::{
    write_mcap, write_recording, write_recording_with, IntensityFormat, SynthRecording,
};
