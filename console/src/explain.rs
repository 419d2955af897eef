//! An alarm in an operator's words: its kind, what part of the robot it points at (the motor
//! whose variables carry most of the score, or the subsystem), and its top variables with units.

use sabir_protocol::schema::{Group, state_schema};
use sabir_protocol::{Alarm, AlarmKind, AlarmState, Severity};

/// The joints' names as the state vector's variables end in them.
pub const JOINTS: [&str; 5] = ["front1", "front2", "rear1", "rear2", "tilt"];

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

/// The joint a variable belongs to, if its name ends in one.
pub fn joint_of(name: &str) -> Option<usize> {
    JOINTS.iter().position(|j| name.ends_with(&format!("_{j}")))
}

/// What the alarm points at: for a detection, the motor whose variables carry more than half of
/// the top variables' score, else the subsystem of the largest one; for the other kinds, what
/// the kind is about.
pub fn subject(a: &Alarm) -> String {
    match AlarmKind::from_raw(a.kind) {
        Some(AlarmKind::Detection) => {
            let top = contributors(a);
            let total: f64 = top.iter().map(|c| c.nats.max(0.0)).sum();
            let mut per_joint = [0.0; JOINTS.len()];
            for c in &top {
                if let Some(j) = joint_of(&c.name) {
                    per_joint[j] += c.nats.max(0.0);
                }
            }
            let (j, share) =
                per_joint.iter().enumerate().fold(
                    (0, 0.0),
                    |best, (j, &s)| if s > best.1 { (j, s) } else { best },
                );
            if total > 0.0 && share > 0.5 * total {
                return format!("motor {}", JOINTS[j]);
            }
            let schema = state_schema();
            let group = (a.contributor_count > 0)
                .then(|| schema.get(a.contributor_index[0] as usize))
                .flatten()
                .map(|v| v.group);
            match group {
                Some(Group::Hardware) => "several motors".into(),
                Some(Group::Software) => "controller software".into(),
                Some(Group::Parameter) => "parameters".into(),
                None => "unexplained".into(),
            }
        }
        Some(AlarmKind::Prediction) => "needle tip path".into(),
        Some(AlarmKind::StaleInput) => "input streams".into(),
        Some(AlarmKind::InvalidSample) => "samples".into(),
        Some(AlarmKind::ModelMismatch) => "model".into(),
        Some(AlarmKind::MonitorOverload) => "monitor".into(),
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
    fn a_detection_carried_by_one_motor_names_it() {
        let mut a = fixtures::alarm(1, AlarmState::Raised, 10);
        a.contributor_index[..3].copy_from_slice(&[
            index_of("motor_position_rear2"),
            index_of("motor_speed_rear2"),
            index_of("motor_speed_front1"),
        ]);
        a.contributor_nll[..3].copy_from_slice(&[40.0, 20.0, 10.0]);
        a.contributor_count = 3;
        assert_eq!(subject(&a), "motor rear2");
        let names: Vec<String> = contributors(&a).into_iter().map(|c| c.name).collect();
        assert_eq!(names[0], "motor_position_rear2");
        // Spread over motors: no single one.
        a.contributor_nll[..3].copy_from_slice(&[30.0, 0.0, 30.0]);
        assert_eq!(subject(&a), "several motors");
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
