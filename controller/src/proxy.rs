//! The robot proxy: the only part of the controller that talks to the robot. One implementation
//! links the simulated plant in-process (fast offline simulation); the `controller` process uses
//! one over iceoryx2 (to `sim-plant`, or a real robot's driver behind the same topics). The
//! controller is the same either way.

use sim_plant::{DriveCommand, Plant, PlantTruthState};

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

/// The plant linked into the same process: a command is applied at once and the next reading is
/// ready immediately (the lockstep clock without IPC).
#[derive(Debug, Clone)]
pub struct InProcessProxy {
    plant: Plant,
    fresh: bool,
}

impl InProcessProxy {
    /// A proxy around `plant`.
    pub fn new(plant: Plant) -> Self {
        Self { plant, fresh: true }
    }

    /// The plant (for ground truth and fault injection in simulations).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant, mutably.
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// Ground truth at the current tick.
    pub fn truth(&self) -> PlantTruthState {
        self.plant.truth()
    }
}

impl RobotProxy for InProcessProxy {
    type Error = std::convert::Infallible;

    fn read(&mut self) -> Result<Option<HardwareInput>, Self::Error> {
        if !self.fresh {
            return Ok(None);
        }
        self.fresh = false;
        let r = self.plant.reading();
        Ok(Some(HardwareInput {
            tick: self.plant.tick(),
            position: r.joint_position,
            speed: r.joint_speed,
            torque: r.motor_torque,
        }))
    }

    fn newer_available(&mut self) -> Result<bool, Self::Error> {
        Ok(false)
    }

    fn command(&mut self, _tick: u64, output: &TickOutput) -> Result<(), Self::Error> {
        self.plant.step(&DriveCommand {
            voltage: output.voltage,
            enable: output.enable,
        });
        self.fresh = true;
        Ok(())
    }
}
