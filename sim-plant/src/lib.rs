//! The simulated SABiR small-animal biopsy robot: a plain library (no IPC) and the thin `sim-plant`
//! process around it.
//!
//! - [`kinematics`], [`drive`] and [`rng`]: the robot's description, shared with the controller
//!   (the `sabir-robot` crate, re-exported here).
//! - [`tissue`]: needle forces in two nested tissue blocks (stiffness, puncture, cutting,
//!   friction, lateral stiffness).
//! - [`faults`]: plant-side faults (encoder failure, tendon slip, torque saturation, noise burst).
//! - [`plant`]: the [`Plant`] struct that ties them together tick by tick.
//! - [`daemon`]: the process that publishes hardware samples and applies motor commands over
//!   iceoryx2 in the `realtime` or `lockstep` clock.

pub mod daemon;
pub mod faults;
pub mod plant;
pub mod tissue;

pub use sabir_robot::{drive, kinematics, rng};

pub use plant::{DriveCommand, Plant, PlantError, PlantTruthState, SensorReading};
