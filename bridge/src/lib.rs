//! The rig's bridge: a subscriber like any other on the monitor's topics (status, heartbeat,
//! alarms), never on the 2 kHz path, that carries what it reads off the host's shared memory.
//!
//! - [`view`]: what the bridge knows of the rig, updated from each sample it receives.
//! - [`openmetrics`]: that view as OpenMetrics text, for Prometheus or any scraper.
//! - [`http`]: the endpoint that serves it (`GET /metrics` on `bridge.metrics-listen`).
//! - [`run`]: the loop that reads the topics, verifies what is signed, and keeps systemd's
//!   status line current.
//!
//! Nothing the bridge does can hold the monitor up: iceoryx2 subscribers never block their
//! publisher, and a slow or stuck scraper holds only the endpoint's own thread.

pub mod cli;
pub mod error;
pub mod http;
pub mod openmetrics;
pub mod run;
pub mod view;
