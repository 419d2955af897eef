//! The SABiR controller: the robot's supervisory software as plain structs, and the thin
//! `controller` process around them.
//!
//! - [`joint_loop`] and [`pole_placement`]: the 2 kHz joint position loops, designed by pole
//!   placement on the drive model at start-up.
//! - [`motion`]: the active reference motion and the 100 Hz Cartesian loop.
//! - [`task`]: operator tasks, their checks and their decomposition into basic motions.
//! - [`delegator`]: the task delegator's states, halts and operator decisions.
//! - [`raised`]: the monitor's alarms still raised, which block resuming.
//! - [`sweep`]: the sweep fault the motion layer can be given, and requests for one.
//! - [`estimation`]: force, torque and depth estimates.
//! - [`controller`]: the [`Controller`] that ticks all of them and assembles the software state.

pub mod controller;
pub mod daemon;
pub mod delegator;
pub mod estimation;
pub mod joint_loop;
pub mod motion;
pub mod pole_placement;
pub mod proxy;
pub mod raised;
pub mod sweep;
pub mod task;

pub use controller::{
    AlarmInput, Controller, ControllerError, HardwareInput, InjectedFault, Status, TickOutput,
};
pub use delegator::{AckRefusal, Decision, DelegatorState, HaltReason};
pub use sweep::{
    SweepFault, SweepOnset, SweepProfile, SweepRequest, SweepRequestError, SweepScheduled,
};
pub use task::{InsertTask, Refusal, Task};
