//! What the SABiR robot is, as both its controller and its simulation need it: no IPC, no
//! simulation state, nothing that runs.
//!
//! - [`kinematics`]: forward and inverse kinematics of the two 5-bar stages and the needle, the
//!   Jacobians, limits and singularity checks.
//! - [`drive`]: the fifth-order motor + tendon model of each joint, discretized exactly (the
//!   plant integrates it; the controller designs its joint loops on it).
//! - [`rng`]: a small deterministic random-number generator, so one seed gives bit-identical
//!   runs on every platform (the plant's noise, the lab's random tasks).

pub mod drive;
pub mod kinematics;
pub mod rng;
