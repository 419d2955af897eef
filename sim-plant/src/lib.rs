//! The simulated SABiR small-animal biopsy robot: a plain library (no IPC) and the thin `sim-plant`
//! process around it.
//!
//! - [`kinematics`]: forward and inverse kinematics of the two 5-bar stages and the needle, the
//!   Jacobians, limits and singularity checks.
//! - [`drive`]: the fifth-order motor + tendon model of each joint, discretized exactly.
//! - [`tissue`]: needle forces in two nested tissue blocks (stiffness, puncture, cutting,
//!   friction, lateral stiffness).
//! - [`faults`]: plant-side faults (encoder failure, tendon slip, torque saturation, noise burst).
//! - [`plant`]: the [`Plant`] struct that ties them together tick by tick.
//! - [`daemon`]: the process that publishes hardware samples and applies motor commands over
//!   iceoryx2 in the `realtime` or `lockstep` clock.

pub mod daemon;
pub mod drive;
pub mod faults;
pub mod kinematics;
pub mod plant;
pub mod rng;
pub mod tissue;

pub use plant::{DriveCommand, Plant, PlantError, PlantTruthState, SensorReading};
