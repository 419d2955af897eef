//! Service names: every topic's name is one function of a configurable prefix, so several rigs and
//! parallel tests share a host without crosstalk.

use iceoryx2::prelude::ServiceName;

/// The prefix used when none is configured.
pub const DEFAULT_PREFIX: &str = "sabir";

/// Every service the processes talk over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// [`crate::HardwareSample`], plant → controller, monitor (+ event of the same name).
    Hardware,
    /// [`crate::MotorCommand`], controller → plant (+ event of the same name).
    Command,
    /// [`crate::SoftwareSample`], controller → monitor (+ event of the same name).
    Software,
    /// [`crate::PlannedMotion`], controller → monitor.
    Plan,
    /// [`crate::Alarm`], monitor → controller, operators (+ event of the same name).
    Alarm,
    /// [`crate::MonitorStatus`], monitor → operators.
    Status,
    /// [`crate::Heartbeat`] of the monitor, watched by the delegator's dead-man.
    MonitorHeartbeat,
    /// [`crate::FaultRequest`] → [`crate::FaultReply`], request-response into the plant.
    FaultInjection,
    /// [`crate::PlantTruth`], plant → tests and evaluation tools (never the monitor).
    Truth,
    /// [`crate::ControlRequest`] → [`crate::ControlReply`]: status of the task delegator for the
    /// services' user (commands go to the controller's operator socket, which knows its sender).
    Control,
}

impl Topic {
    /// Every topic, for listings and cleanup.
    pub const ALL: [Topic; 10] = [
        Topic::Hardware,
        Topic::Command,
        Topic::Software,
        Topic::Plan,
        Topic::Alarm,
        Topic::Status,
        Topic::MonitorHeartbeat,
        Topic::FaultInjection,
        Topic::Truth,
        Topic::Control,
    ];

    /// The name below the prefix.
    pub fn suffix(self) -> &'static str {
        match self {
            Topic::Hardware => "plant/hardware",
            Topic::Command => "controller/command",
            Topic::Software => "controller/software",
            Topic::Plan => "controller/plan",
            Topic::Alarm => "monitor/alarm",
            Topic::Status => "monitor/status",
            Topic::MonitorHeartbeat => "monitor/heartbeat",
            Topic::FaultInjection => "plant/fault",
            Topic::Truth => "plant/truth",
            Topic::Control => "controller/control",
        }
    }
}

/// A validated service-name prefix.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ServicePrefix(String);

/// Why a prefix was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PrefixError {
    /// The prefix is empty.
    #[error("the service prefix is empty")]
    Empty,
    /// The prefix is longer than 64 bytes.
    #[error("the service prefix `{0}` is longer than 64 bytes")]
    TooLong(String),
    /// The prefix has a character other than ASCII letters, digits, `_` and `-`.
    #[error("the service prefix `{0}` may hold only ASCII letters, digits, `_` and `-`")]
    BadCharacter(String),
}

impl ServicePrefix {
    /// Checks a prefix: 1 to 64 bytes of ASCII letters, digits, `_` and `-`.
    pub fn new(prefix: &str) -> Result<Self, PrefixError> {
        if prefix.is_empty() {
            return Err(PrefixError::Empty);
        }
        if prefix.len() > 64 {
            return Err(PrefixError::TooLong(prefix.to_owned()));
        }
        if !prefix
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return Err(PrefixError::BadCharacter(prefix.to_owned()));
        }
        Ok(Self(prefix.to_owned()))
    }

    /// The prefix as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The full name of a topic, e.g. `sabir/plant/hardware`.
    pub fn name(&self, topic: Topic) -> String {
        format!("{}/{}", self.0, topic.suffix())
    }

    /// The iceoryx2 service name of a topic.
    pub fn service_name(&self, topic: Topic) -> ServiceName {
        // A validated prefix plus a fixed suffix is always a valid service name.
        ServiceName::new(&self.name(topic)).expect("validated prefix gives a valid service name")
    }
}

impl Default for ServicePrefix {
    fn default() -> Self {
        Self(DEFAULT_PREFIX.to_owned())
    }
}

impl std::fmt::Display for ServicePrefix {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_prefix_slash_suffix_and_distinct() {
        let p = ServicePrefix::new("rig_2").unwrap();
        assert_eq!(p.name(Topic::Hardware), "rig_2/plant/hardware");
        let mut names: Vec<String> = Topic::ALL.iter().map(|t| p.name(*t)).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), Topic::ALL.len());
    }

    #[test]
    fn bad_prefixes_are_refused_with_their_reason() {
        assert_eq!(ServicePrefix::new(""), Err(PrefixError::Empty));
        assert!(matches!(
            ServicePrefix::new("a/b"),
            Err(PrefixError::BadCharacter(_))
        ));
        assert!(matches!(
            ServicePrefix::new(&"x".repeat(65)),
            Err(PrefixError::TooLong(_))
        ));
    }
}
