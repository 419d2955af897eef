//! The robot proxy: the only part of the controller that talks to the robot. The `controller`
//! process uses one over iceoryx2 (to `sim-plant`, or a real robot's driver behind the same
//! topics); the lab's closed-loop simulation links the simulated plant in-process
//! (`sabir_lab::simulation::InProcessProxy`). The controller is the same either way.

use crate::controller::{HardwareInput, TickOutput};

/// Where hardware readings come from and motor commands go.
pub trait RobotProxy {
    /// Why reading or commanding failed.
    type Error: std::fmt::Debug;

    /// The next hardware reading in tick order, if a new one is available. After a stall
    /// several may be waiting: each is returned once, oldest first.
    fn read(&mut self) -> Result<Option<HardwareInput>, Self::Error>;

    /// Whether a reading newer than the last one returned is already waiting (the last one is
    /// then superseded: commanding it would be too late).
    fn newer_available(&mut self) -> Result<bool, Self::Error>;

    /// Sends the command answering the reading of `tick`.
    fn command(&mut self, tick: u64, output: &TickOutput) -> Result<(), Self::Error>;
}
