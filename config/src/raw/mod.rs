//! Stage one: the configuration file as parsed. Every section rejects unknown keys, every key has
//! a documented default (the values in `config/sabir.toml`), and nothing here is validated yet.
//!
//! One file per large section (`plant.rs`, `controller.rs`, `monitor.rs`); `[ipc]`, `[clock]` and
//! `[security]` and `[bridge]` are small and here.

mod controller;
mod monitor;
mod plant;

pub use controller::{
    RawController, RawControllerFaults, RawEstimation, RawMotion, RawPoles, RawSafety,
};
pub use monitor::RawMonitor;
pub use plant::{RawBlock, RawDrive, RawGeometry, RawPlant, RawSensors, RawTissue};

use serde::{Deserialize, Serialize};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawConfig {
    /// `[ipc]`: service prefix and queue sizes.
    pub ipc: RawIpc,
    /// `[clock]`: how ticks advance.
    pub clock: RawClock,
    /// `[plant]`: the simulated robot.
    pub plant: RawPlant,
    /// `[controller]`: motion control and the task delegator.
    pub controller: RawController,
    /// `[monitor]`: the online monitor.
    pub monitor: RawMonitor,
    /// `[security]`: the secret that authenticates the monitor's streams.
    pub security: RawSecurity,
    /// `[bridge]`: the rig's name and where the bridge serves its metrics.
    pub bridge: RawBridge,
}

/// `[bridge]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawBridge {
    /// This rig's name in what the bridge serves ("" for the service prefix).
    pub rig: String,
    /// `host:port` of the metrics endpoint ("" for none).
    pub metrics_listen: String,
    /// `"off"`, `"peer"` or `"client"`: whether and how the bridge joins a Zenoh network.
    pub zenoh_mode: String,
    /// Zenoh endpoints to listen on (`tcp/host:port`).
    pub zenoh_listen: Vec<String>,
    /// Zenoh endpoints (routers or peers) to connect to.
    pub zenoh_connect: Vec<String>,
    /// Rate of the state stream on Zenoh, Hz.
    pub state_hz: i64,
    /// PEM file of the certificate authority a Zenoh TLS peer's certificate must be signed by
    /// ("" for none; needed by `tls/` endpoints).
    pub zenoh_tls_ca: String,
    /// PEM file of this bridge's own TLS certificate, shown to every peer it listens for or
    /// connects to.
    pub zenoh_tls_cert: String,
    /// PEM file of that certificate's private key (readable by its owner only).
    pub zenoh_tls_key: String,
    /// Certificate common names that may read the rig on Zenoh (empty: every certificate the
    /// CA signed, unless `zenoh-allow-command` names some).
    pub zenoh_allow_read: Vec<String>,
    /// Certificate common names that may also send operator commands.
    pub zenoh_allow_command: Vec<String>,
    /// Whether the bridge takes operator commands (stop, resume, retract, abort) from Zenoh.
    pub zenoh_commands: bool,
    /// Certificate common names whose signature the bridge takes on a command (empty: the
    /// `zenoh-allow-command` names). Behind a router, the people; `zenoh-allow-command` then
    /// names the router.
    pub zenoh_command_signers: Vec<String>,
    /// `host:port` of the Foxglove WebSocket server ("" for none).
    pub foxglove_listen: String,
    /// Whether the Foxglove server may listen on an address other hosts reach (it has no
    /// authentication: off by default, when only a loopback address is taken).
    pub foxglove_allow_remote: bool,
}

impl Default for RawBridge {
    fn default() -> Self {
        Self {
            rig: String::new(),
            metrics_listen: "127.0.0.1:9464".into(),
            zenoh_mode: "off".into(),
            zenoh_listen: Vec::new(),
            zenoh_connect: Vec::new(),
            state_hz: 100,
            zenoh_tls_ca: String::new(),
            zenoh_tls_cert: String::new(),
            zenoh_tls_key: String::new(),
            zenoh_allow_read: Vec::new(),
            zenoh_allow_command: Vec::new(),
            zenoh_commands: false,
            zenoh_command_signers: Vec::new(),
            foxglove_listen: String::new(),
            foxglove_allow_remote: false,
        }
    }
}

/// `[security]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawSecurity {
    /// Path of the key file ("" for none: the monitor and controller then refuse to start).
    pub key_file: String,
    /// Unix socket on which the controller takes operator requests ("" for
    /// `<temporary directory>/sabir-<prefix>.sock`).
    pub operator_socket: String,
    /// Group whose members may command the delegator ("" for none: only root and the
    /// controller's own user may).
    pub operator_group: String,
}

/// `[ipc]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawIpc {
    /// Prefix of every service name.
    pub prefix: String,
    /// Samples a subscriber queues before the oldest is overwritten.
    pub subscriber_buffer: i64,
    /// Alarms kept for late subscribers.
    pub alarm_history: i64,
    /// Subscribers per service.
    pub max_subscribers: i64,
    /// Nodes per service.
    pub max_nodes: i64,
    /// Directory of iceoryx2's node and service files ("" for iceoryx2's default).
    pub root_path: String,
}

impl Default for RawIpc {
    fn default() -> Self {
        Self {
            prefix: "sabir".into(),
            subscriber_buffer: 64,
            alarm_history: 16,
            max_subscribers: 8,
            max_nodes: 16,
            root_path: String::new(),
        }
    }
}

/// `[clock]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawClock {
    /// `"realtime"` or `"lockstep"`.
    pub mode: String,
    /// Control period in microseconds.
    pub period_us: i64,
}

impl Default for RawClock {
    fn default() -> Self {
        Self {
            mode: "realtime".into(),
            period_us: 500,
        }
    }
}
