//! # backstroke-core
//!
//! The pure-Rust core of `backstroke`, a planner for robot strokes that follow the shape of a
//! person's back. No Python here: the PyO3 bindings live in the `backstroke-python` crate.
//!
//! The pipeline, one module per stage:
//! [`camera`] (intrinsics, back-projection) → [`profile`] (pixels under the stroke) →
//! [`fit`] (robust cubic) → [`stroke`] (waypoints, tilt, normals, tool poses) →
//! or, the default, [`surface`] (the back around the path as one smooth surface) →
//! [`surface_stroke`] (waypoints along the path on it, pad normals, tool poses) →
//! [`frames`] (`T_robot_camera`) → [`kinematics`] (UR analytic IK, joint paths on one branch).
//!
//! Units are SI throughout (metres, radians); frames follow RealSense/OpenCV for the camera
//! (x right, y down, z forward) and Universal Robots' controller for the robot base.

pub mod camera;
pub mod checks;
pub mod error;
pub mod fit;
pub mod frames;
pub mod kinematics;
pub mod link_chain;
pub mod profile;
pub mod replan_path;
pub mod resample;
pub mod robust_line;
pub mod scene;
pub mod splice;
pub mod stroke;
pub mod surface;
pub mod surface_stroke;

pub use error::{Error, ErrorKind, Result};
