//! The rig's bridge: a subscriber like any other on the monitor's topics (status, heartbeat,
//! alarms), never on the 2 kHz path, that carries what it reads off the host's shared memory.
//!
//! - [`view`]: what the bridge knows of the rig, updated from each sample it receives.
//! - [`openmetrics`]: that view as OpenMetrics text, for Prometheus or any scraper.
//! - [`http`]: the endpoint that serves it (`GET /metrics` on `bridge.metrics-listen`).
//! - [`wire`], [`zenoh_link`]: the rig on Zenoh (`sabir/<rig>/...`, JSON), a liveliness token,
//!   the summary and incident files as queryables.
//! - [`foxglove_live`]: the rig live in a Foxglove app (the Foxglove WebSocket protocol): alarms
//!   as log lines, the NLL and its threshold, tip and reference.
//! - [`robot_report`]: the delegator's state on Zenoh, asked for at 10 Hz.
//! - [`decode`], [`remote_rig`]: the way back, for a remote view: one rig's topics read into
//!   the payloads the rig's processes exchange, and its commands sent (the console's
//!   `--zenoh`).
//! - [`session`]: how each Zenoh session is set up (mode, named endpoints, TLS both ways).
//! - [`remote`]: the other end: `sabir-bridge watch --zenoh` and `sabir-bridge fleet --zenoh`.
//! - [`router`]: `sabir-bridge router`, a Zenoh router the hosts of a lab meet at.
//! - [`acl`]: who may read, publish and command on a session, by certificate name (Zenoh's
//!   access control).
//! - [`network_command`]: the four commands the network may send, as each end names them.
//! - [`commands`]: operator commands from the network, passed to the controller's operator
//!   socket (off unless `bridge.zenoh-commands`).
//! - [`signed_command`]: each such command signed by its commander, end to end, and checked
//!   at the bridge (who signed it, for this rig, now, once).
//! - [`worker`]: the threads beside the loop (commands, robot report, metrics endpoint).
//! - [`run`]: the loop that reads the topics, verifies what is signed, and keeps systemd's
//!   status line current.
//!
//! Nothing the bridge does can hold the monitor up: iceoryx2 subscribers never block their
//! publisher, and a slow or stuck scraper holds only the endpoint's own thread.

pub mod acl;
pub mod cli;
pub mod commands;
pub mod decode;
pub mod error;
pub mod foxglove_live;
pub mod heartbeat_latch;
pub mod http;
pub mod network_command;
pub mod openmetrics;
pub mod remote;
pub mod remote_rig;
pub mod robot_report;
pub mod router;
pub mod run;
pub mod session;
pub mod signed_command;
pub mod view;
pub mod wire;
pub mod worker;
pub mod zenoh_link;
