//! Log messages in Foxglove's well-known `foxglove.Log` shape, JSON-encoded with its JSON
//! schema: what a viewer's Log panel lists, the same in a recording (the `/log` channel of
//! every file) and on a live Foxglove connection (the bridge's server), so one layout opens
//! both.

use serde_json::json;

/// The schema name viewers recognise.
pub const LOG_SCHEMA_NAME: &str = "foxglove.Log";

/// The schema's encoding.
pub const LOG_SCHEMA_ENCODING: &str = "jsonschema";

/// The messages' encoding.
pub const LOG_MESSAGE_ENCODING: &str = "json";

/// The JSON schema of `foxglove.Log`: timestamp, level, message, name, file, line.
pub const LOG_JSON_SCHEMA: &str = r#"{"title":"foxglove.Log","description":"A log message","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"description":"Timestamp of log message"},"level":{"title":"foxglove.LogLevel","description":"Log level","oneOf":[{"title":"UNKNOWN","const":0},{"title":"DEBUG","const":1},{"title":"INFO","const":2},{"title":"WARNING","const":3},{"title":"ERROR","const":4},{"title":"FATAL","const":5}]},"message":{"type":"string","description":"Log message"},"name":{"type":"string","description":"Process or node name"},"file":{"type":"string","description":"Filename"},"line":{"type":"integer","minimum":0,"description":"Line number in the file"}}}"#;

/// `foxglove.LogLevel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    /// Routine (an alarm cleared).
    Info = 2,
    /// A warning alarm.
    Warning = 3,
    /// A critical alarm: motion halts on it.
    Error = 4,
}

impl LogLevel {
    /// The level of an alarm's line: a cleared alarm is news, not trouble; a critical one
    /// (motion halts on it) is an error; any other a warning.
    pub fn for_alarm(critical: bool, cleared: bool) -> Self {
        match (cleared, critical) {
            (true, _) => Self::Info,
            (false, true) => Self::Error,
            (false, false) => Self::Warning,
        }
    }
}

/// A Foxglove `time` (`{"sec", "nsec"}`) of `unix_ns`, ns since the Unix epoch.
pub fn foxglove_time(unix_ns: u64) -> serde_json::Value {
    json!({ "sec": unix_ns / 1_000_000_000, "nsec": unix_ns % 1_000_000_000 })
}

/// One `foxglove.Log` message at `unix_ns` (ns since the Unix epoch) from `name`, as JSON bytes.
pub fn log_message(unix_ns: u64, level: LogLevel, name: &str, message: &str) -> Vec<u8> {
    let v = json!({
        "timestamp": foxglove_time(unix_ns),
        "level": level as u8,
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
    });
    serde_json::to_vec(&v).expect("JSON encodes")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_message_has_every_field_of_its_schema() {
        let schema: serde_json::Value = serde_json::from_str(LOG_JSON_SCHEMA).unwrap();
        let m: serde_json::Value = serde_json::from_slice(&log_message(
            1_700_000_000_250_000_000,
            LogLevel::Error,
            "monitor",
            "x",
        ))
        .unwrap();
        for field in schema["properties"].as_object().unwrap().keys() {
            assert!(m.get(field).is_some(), "{field} missing from {m}");
        }
        assert_eq!(m["timestamp"]["sec"], 1_700_000_000u64);
        assert_eq!(m["timestamp"]["nsec"], 250_000_000u64);
        assert_eq!(m["level"], 4);
    }
}
