//! The SABiR state schema as the models library sees it, the state vector of one tick
//! (hardware sample values, then the software sample), the groups of variables the
//! per-group CUSUMs watch, the sensor pairs the rate checks compare and the relations the drive
//! checks fit.

use models::group_cusum::GroupDefinition;
use models::rate_check::RatePair;
use models::relation_check::{Relation, RelationInput};
use models::{DbnModel, Group, Schema, VariableSpec};
use sabir_protocol::schema::{self, HARDWARE_LEN, STATE_LEN, SW_INTERMEDIATE, intermediate};
use sabir_protocol::{Cause, cause_of};
use sabir_protocol::{HardwareSample, SoftwareSample};

/// The workspace's state schema (`protocol/src/schema.rs`) as a models schema.
pub fn sabir_schema() -> Schema {
    Schema::new(
        schema::state_schema()
            .iter()
            .map(|v| VariableSpec {
                name: v.name.clone(),
                group: match v.group {
                    schema::Group::Parameter => Group::Parameter,
                    schema::Group::Software => Group::Software,
                    schema::Group::Hardware => Group::Hardware,
                },
                unit: v.unit.to_owned(),
            })
            .collect(),
    )
}

/// Joins the two samples of one tick into the state vector.
pub fn join(hw: &HardwareSample, sw: &SoftwareSample, out: &mut [f64; STATE_LEN]) {
    schema::state_vector(hw.into(), &sw.values, out);
}

/// The groups of a model's predicted variables its per-group CUSUMs watch: one per motor and
/// subsystem ([`Cause`]), tagged with the cause's raw value (what a detection they raise names).
/// Causes with no predicted variable are left out.
pub fn cusum_groups(model: &DbnModel) -> Vec<GroupDefinition> {
    Cause::ALL[1..]
        .iter()
        .filter_map(|&cause| {
            let variables: Vec<u16> = (0..model.width())
                .filter(|&i| model.cpds[i].is_some() && cause_of(i) == cause)
                .map(|i| i as u16)
                .collect();
            (!variables.is_empty()).then(|| GroupDefinition {
                name: cause.describe(),
                tag: cause as u32,
                variables,
            })
        })
        .collect()
}

/// The pairs the rate checks compare: each joint's encoder reading (hardware values 0..5, rad)
/// against its tachometer (5..10, rad/s), tagged with the motor's cause (what a crossing names).
pub fn rate_pairs() -> Vec<RatePair> {
    (0..5)
        .map(|m| {
            let cause = cause_of(m);
            RatePair {
                name: format!("{} encoder against tachometer", cause.describe()),
                tag: cause as u32,
                value: m as u16,
                rate: (5 + m) as u16,
            }
        })
        .collect()
}

/// The relations the drive checks fit: each motor's torque reading (hardware values 10..15, the
/// armature current times the torque constant) against its commanded voltage (this tick's and
/// the last: the amplifier holds a command for a tick and the inductance lags it) and its
/// tachometer (the back-EMF, this tick and the last), tagged with the motor's cause. An
/// amplifier that cuts its commands, a changed winding resistance or torque constant break it.
pub fn drive_relations() -> Vec<Relation> {
    let voltage = |m: usize| (HARDWARE_LEN + SW_INTERMEDIATE + intermediate::VOLTAGE + m) as u16;
    (0..5)
        .map(|m| {
            let cause = cause_of(m);
            let input = |variable: u16, lag: u8| RelationInput { variable, lag };
            Relation {
                name: format!(
                    "{} drive: current against voltage and speed",
                    cause.describe()
                ),
                tag: cause as u32,
                target: (10 + m) as u16,
                inputs: vec![
                    input(voltage(m), 0),
                    input(voltage(m), 1),
                    input((5 + m) as u16, 0),
                    input((5 + m) as u16, 1),
                ],
            }
        })
        .collect()
}
