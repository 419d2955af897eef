//! An alarm in an operator's words: its kind, what part of the robot it points at (the motor or
//! subsystem the monitor named), and its top variables with units.

use sabir_protocol::schema::state_schema;
use sabir_protocol::{Alarm, AlarmKind, AlarmState, Cause, Severity};

/// One top variable of an alarm.
#[derive(Debug, Clone, PartialEq)]
pub struct Contributor {
    /// The variable's name (`?` if the index is outside the schema).
    pub name: String,
    /// Its unit.
    pub unit: String,
    /// Its share of the score, nats.
    pub nats: f64,
}

/// The alarm's valid contributors, largest first, named from the state schema.
pub fn contributors(a: &Alarm) -> Vec<Contributor> {
    let schema = state_schema();
    let n = (a.contributor_count as usize).min(a.contributor_index.len());
    (0..n)
        .map(|k| {
            let v = schema.get(a.contributor_index[k] as usize);
            Contributor {
                name: v.map_or("?".to_owned(), |v| v.name.clone()),
                unit: v.map_or(String::new(), |v| v.unit.to_owned()),
                nats: a.contributor_nll[k],
            }
        })
        .collect()
}

/// What the alarm points at: for a detection, the motor or subsystem the monitor named (the one
/// whose variables carry the most excess NLL over the smoothing window); for the other kinds,
/// what the kind is about.
pub fn subject(a: &Alarm) -> String {
    match AlarmKind::from_raw(a.kind) {
        Some(AlarmKind::Detection) => {
            Cause::from_raw(a.cause).map_or("unknown cause".into(), Cause::describe)
        }
        Some(AlarmKind::Prediction) => "needle tip path".into(),
        Some(AlarmKind::StaleInput) => "input streams".into(),
        Some(AlarmKind::InvalidSample) => "samples".into(),
        Some(AlarmKind::ModelMismatch) => "model".into(),
        Some(AlarmKind::MonitorOverload) => "monitor".into(),
        Some(AlarmKind::OutsideEnvelope) => "task parameters".into(),
        None => "unknown kind".into(),
    }
}

/// The kind, severity and state in words.
pub fn headline(a: &Alarm) -> (String, String, String) {
    let kind = AlarmKind::from_raw(a.kind).map_or("unknown".into(), |k| format!("{k:?}"));
    let severity = Severity::from_raw(a.severity).map_or("?".into(), |s| format!("{s:?}"));
    let state = AlarmState::from_raw(a.state).map_or("?".into(), |s| format!("{s:?}"));
    (kind, severity, state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures;
    use sabir_protocol::schema::state_schema;

    fn index_of(name: &str) -> u16 {
        state_schema().iter().position(|v| v.name == name).unwrap() as u16
    }

    #[test]
    fn a_detection_names_the_cause_the_monitor_gave_and_its_variables() {
        let mut a = fixtures::alarm(1, AlarmState::Raised, 10);
        a.contributor_index[..2].copy_from_slice(&[
            index_of("motor_position_rear2"),
            index_of("motor_speed_rear2"),
        ]);
        a.contributor_nll[..2].copy_from_slice(&[40.0, 20.0]);
        a.contributor_count = 2;
        a.cause = Cause::MotorRear2 as u32;
        assert_eq!(subject(&a), "motor rear2");
        let names: Vec<String> = contributors(&a).into_iter().map(|c| c.name).collect();
        assert_eq!(names, ["motor_position_rear2", "motor_speed_rear2"]);
        a.cause = Cause::NeedleTissue as u32;
        assert_eq!(subject(&a), "needle and tissue");
        a.cause = 77;
        assert_eq!(subject(&a), "unknown cause");
    }

    #[test]
    fn other_kinds_name_their_subject() {
        let mut a = fixtures::alarm(1, AlarmState::Raised, 10);
        a.kind = AlarmKind::StaleInput as u32;
        assert_eq!(subject(&a), "input streams");
        a.kind = AlarmKind::Prediction as u32;
        assert_eq!(subject(&a), "needle tip path");
    }
}
