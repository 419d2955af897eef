//! The state vector of a simulated tick, in the one ordering of `sabir_protocol::schema`.

use crate::simulation::TickRecord;
use sabir_protocol::schema::STATE_LEN;

/// The state vector of one simulated tick: hardware sample values, then the software sample.
pub fn state_row(rec: &TickRecord<'_>, out: &mut [f64; STATE_LEN]) {
    let h = rec.hardware;
    let hardware = sabir_protocol::schema::HardwareValues {
        joint_position: &h.joint_position,
        joint_speed: &h.joint_speed,
        motor_torque: &h.motor_torque,
    };
    sabir_protocol::schema::state_vector(hardware, rec.software, out);
}
