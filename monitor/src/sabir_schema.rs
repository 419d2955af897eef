//! The SABiR state schema as the models library sees it, and the state vector of one tick
//! (hardware sample values, then the software sample).

use models::{Group, Schema, VariableSpec};
use sabir_protocol::schema::{self, STATE_LEN};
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
