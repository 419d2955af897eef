//! What the controller holds when it cannot trust what it was doing: the robot as measured at
//! start and after a stall past the drives' watchdog, and the halts for failures of its own
//! side (a foreign or restarted plant, tripped drives, a stall).

use sabir_robot::kinematics::{JOINTS, Joints, Pose};

use super::{Controller, HardwareInput};
use crate::delegator::{DelegatorState, HaltReason};

impl Controller {
    /// Takes the robot as measured for what this controller holds: the joint loops at rest at
    /// the encoder angles, the outer loop's references there, and (once forward kinematics
    /// gives one) the held pose. At start, and after a stall past the drives' watchdog.
    pub(super) fn anchor(&mut self, hw: &HardwareInput) {
        if !self.joints_anchored {
            let n = self.gear_ratio;
            for j in 0..JOINTS {
                self.loops[j].hold_at(n * (hw.position[j] - self.home[j]));
            }
            self.outer.hold_at(hw.position, hw.tick);
            self.joints_anchored = true;
            if let DelegatorState::Halted {
                reason: HaltReason::Restarted,
                ..
            } = self.state
            {
                self.state = DelegatorState::Halted {
                    reason: HaltReason::Restarted,
                    tick: hw.tick,
                };
            }
        }
        if let Ok(needle) = self.kinematics.forward(&hw.position) {
            self.hold_pose = needle.pose();
            self.start_pose.get_or_insert(self.hold_pose);
        }
    }

    /// The pose held since start, once measured (`None` before the first hardware sample with
    /// a valid pose).
    pub fn start_pose(&self) -> Option<Pose> {
        self.start_pose
    }

    /// Where the current task ends, if one is planned.
    pub fn plan_end(&self) -> Option<Pose> {
        self.plan.as_ref().map(|p| p.end)
    }

    /// The inserted length the encoders show now, mm (0 with the needle out of the tissue).
    pub fn measured_depth(&self) -> f64 {
        self.measured_depth
    }

    /// Halts motion because hardware samples came from a publisher that is not the robot's.
    pub fn halt_for_foreign_hardware(&mut self) {
        self.halt(HaltReason::ForeignHardware, self.tick);
    }

    /// Halts motion because the robot's drives say they switched themselves off (their own
    /// standstill check tripped): what it commands no longer reaches the motors.
    pub fn halt_for_tripped_drives(&mut self) {
        self.halt(HaltReason::DrivesTripped, self.tick);
    }

    /// This controller did not run for longer than the drives' command watchdog (`ms`): the
    /// amplifiers went off and the brakes on, and its observers, which assumed its voltages
    /// applied, no longer know the robot. A motion under way halts (its references ran on);
    /// whatever the state, the next hardware sample stepped sets the joint loops at rest at its
    /// encoder angles again and the held pose there, as at start.
    pub fn halt_for_stall(&mut self, ms: u64) {
        if self.state == DelegatorState::Running {
            self.halt(HaltReason::Stalled { ms }, self.tick);
        }
        self.joints_anchored = false;
    }

    /// Where the joints are now as the joint loops' observers estimate them from the encoders
    /// (between counts, filtered), once a hardware sample has been read: what a halt holds.
    pub fn estimated_joints(&self) -> Option<Joints> {
        self.last_position?;
        let n = self.gear_ratio;
        Some(std::array::from_fn(|j| {
            self.home[j] + self.loops[j].motor_angle() / n
        }))
    }
}
