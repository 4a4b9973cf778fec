//! geoskel-viewer: replays a depth recording (a recording folder or a ROS 2 MCAP
//! file), runs the tracker live on each frame or shows a recorded pose stream, and
//! draws what the tracker sees.
//!
//! The per-frame logic ([`player`]: decoding, tracking, history) is apart from the
//! images ([`render`]) and the window ([`app`]), so that it can be tested without a
//! display.

pub mod app;
pub mod player;
pub mod poses;
pub mod render;
pub mod worker;

pub use app::{Automation, ViewerApp};
pub use player::{OpenOptions, Player};
pub use poses::PoseStream;
