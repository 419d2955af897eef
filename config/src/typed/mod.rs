//! Stage two: the validated, typed configuration the programs use. Angles are in radians and
//! lengths in millimetres here, whatever the file's units.
//!
//! One file per section, each with its validator: `clock.rs`, `plant.rs` (with `geometry.rs`),
//! `controller.rs`, `monitor.rs`, `security.rs`, `bridge.rs`.

mod bridge;
mod clock;
mod controller;
mod geometry;
mod monitor;
mod plant;
mod security;

pub use bridge::{BridgeConfig, TlsFiles, ZenohAccess, ZenohConfig, ZenohMode, check_endpoint};
pub use clock::{ClockConfig, ClockMode};
pub use controller::{
    ControllerConfig, EstimationConfig, MotionConfig, PoleConfig, SafeAction, SafetyConfig,
};
pub use geometry::Geometry;
pub use monitor::MonitorConfig;
pub use plant::{
    DriveParams, JOINT_KEYS, JointParams, PlantConfig, SensorParams, TissueBlock, TissueParams,
};
pub use security::SecurityConfig;

use bridge::validate_bridge;
use clock::validate_clock;
use controller::validate_controller;
use monitor::validate_monitor;
use plant::validate_plant;
use security::validate_security;

use sabir_protocol::ServicePrefix;
use sabir_protocol::ipc::IpcSettings;

use crate::error::Problems;
use crate::raw::RawConfig;

/// The whole configuration, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SabirConfig {
    /// Service prefix.
    pub prefix: ServicePrefix,
    /// Queue sizes and port counts.
    pub ipc: IpcSettings,
    /// Clock.
    pub clock: ClockConfig,
    /// The simulated plant.
    pub plant: PlantConfig,
    /// The controller.
    pub controller: ControllerConfig,
    /// The monitor.
    pub monitor: MonitorConfig,
    /// Who may vouch and who may command.
    pub security: SecurityConfig,
    /// The bridge: the rig's name and its metrics endpoint.
    pub bridge: BridgeConfig,
}

pub(crate) fn validate(raw: &RawConfig, p: &mut Problems) -> Option<SabirConfig> {
    let prefix = match ServicePrefix::new(&raw.ipc.prefix) {
        Ok(prefix) => Some(prefix),
        Err(e) => {
            p.add("ipc.prefix", e.to_string());
            None
        }
    };
    let ipc = IpcSettings {
        subscriber_buffer: p.int_in("ipc.subscriber-buffer", raw.ipc.subscriber_buffer, 1, 4096),
        alarm_history: p.int_in("ipc.alarm-history", raw.ipc.alarm_history, 0, 1024),
        max_subscribers: p.int_in("ipc.max-subscribers", raw.ipc.max_subscribers, 1, 256),
        max_nodes: p.int_in("ipc.max-nodes", raw.ipc.max_nodes, 2, 1024),
        root_path: absolute_path_or_none(p, "ipc.root-path", &raw.ipc.root_path),
    };
    // Saturating: the raw values are whatever the file says (found by the property tests).
    // One publisher per service (every topic has one writer) plus its subscribers.
    let ports = raw.ipc.max_subscribers.saturating_add(1);
    if raw.ipc.max_nodes < ports {
        p.add(
            "ipc.max-nodes",
            format!(
                "must be at least 1 publisher + max-subscribers = {}, got {}",
                ports, raw.ipc.max_nodes
            ),
        );
    }
    let clock = validate_clock(&raw.clock, p);
    let plant = validate_plant(&raw.plant, p);
    let controller = validate_controller(&raw.controller, p);
    let monitor = validate_monitor(&raw.monitor, clock.period_ns, p);
    Some(SabirConfig {
        prefix: prefix?,
        ipc,
        clock,
        plant,
        controller,
        monitor,
        security: validate_security(&raw.security, &raw.ipc.prefix, p),
        bridge: validate_bridge(&raw.bridge, &raw.ipc.prefix, p),
    })
}

/// `raw` as an absolute path, `None` if empty; a relative path is a problem (the daemons'
/// working directories differ, so it would name different places).
pub(super) fn absolute_path_or_none(
    p: &mut Problems,
    key: &str,
    raw: &str,
) -> Option<std::path::PathBuf> {
    if raw.is_empty() {
        return None;
    }
    let path = std::path::PathBuf::from(raw);
    if !path.is_absolute() {
        p.add(key, format!("must be an absolute path, got \"{raw}\""));
        return None;
    }
    Some(path)
}
