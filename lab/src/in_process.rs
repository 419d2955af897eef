//! The robot proxy that links the simulated plant into the same process as the controller: the
//! lockstep clock without IPC, for the closed-loop simulation that makes the lab's data and for
//! the controller's closed-loop tests.

use controller::proxy::RobotProxy;
use controller::{HardwareInput, TickOutput};
use sim_plant::{DriveCommand, Plant, PlantTruthState};

/// The plant linked into the same process: a command is applied at once and the next reading is
/// ready immediately (the lockstep clock without IPC).
#[derive(Debug, Clone)]
pub struct InProcessProxy {
    plant: Plant,
    fresh: bool,
    /// The command the plant applies when the next one is late, and the tick it was for.
    held: (DriveCommand, Option<u64>),
    /// Whether the next command is to arrive late (see [`InProcessProxy::make_next_late`]).
    next_late: bool,
}

impl InProcessProxy {
    /// A proxy around `plant`.
    pub fn new(plant: Plant) -> Self {
        Self {
            plant,
            fresh: true,
            held: (DriveCommand::OFF, None),
            next_late: false,
        }
    }

    /// Makes the next command miss its tick, as a controller the host descheduled does: the
    /// plant steps holding the previous command (what the plant daemon does with a late one),
    /// and the late command is dropped.
    pub fn make_next_late(&mut self) {
        self.next_late = true;
    }

    /// The tick of the command the plant applied over its last step (`None` before the first
    /// command): the hardware sample's `applied_command_tick`.
    pub fn applied_command_tick(&self) -> Option<u64> {
        self.held.1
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

    fn command(&mut self, tick: u64, output: &TickOutput) -> Result<(), Self::Error> {
        if std::mem::take(&mut self.next_late) && self.held.1.is_some() {
            self.plant.step(&self.held.0);
        } else {
            let command = DriveCommand {
                voltage: output.voltage,
                enable: output.enable,
            };
            self.plant.step(&command);
            self.held = (command, Some(tick));
        }
        self.fresh = true;
        Ok(())
    }
}
