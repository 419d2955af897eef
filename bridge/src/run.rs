//! `sabir-bridge run`: subscribes to the monitor's status, heartbeat and alarms, verifies what
//! is signed (with the services' key when the bridge has it), keeps the rig's view, serves it
//! as OpenMetrics text, puts it on Zenoh when configured (with the plans and a decimated state
//! stream), and tells systemd a one-line summary every few seconds.
//!
//! The loop sleeps between passes on the monitor's alarm event, at most 10 ms (iceoryx2
//! subscribers queue what arrives meanwhile): it never spins, an alarm wakes it at once, and the
//! monitor never waits on it.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use sabir_config::SabirConfig;
use sabir_daemon_kit::runtime;
use sabir_protocol::auth::StreamKey;
use sabir_protocol::ipc;
use sabir_protocol::runtime::StopFlag;
use sabir_protocol::service::ServiceNotifier;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{
    Alarm, Heartbeat, MonitorStatus, PayloadKind, PlannedMotion, SoftwareSample, Topic,
};
use tracing::{info, warn};

use crate::commands::CommandDesk;
use crate::error::BridgeError;
use crate::foxglove_live::FoxgloveLive;
use crate::http::MetricsServer;
use crate::openmetrics::{self, CONTENT_TYPE};
use crate::robot_report::RobotReport;
use crate::signed_command::SignatureCheck;
use crate::view::{Authenticity, Freshness, RigView};
use crate::wire;
use crate::zenoh_link::ZenohLink;
use controller::daemon::client::ControlClient;

/// Longest time between two passes over the subscribers (an alarm event wakes the loop
/// sooner).
const PASS: Duration = Duration::from_millis(10);
/// Time between two systemd status lines.
const STATUS_LINE_NS: u64 = 2_000_000_000;

/// What the bridge runs with besides the configuration.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Stop after this many seconds (tests, benches); run until stopped when `None`.
    pub max_seconds: Option<f64>,
}

/// Runs the bridge until `stop` is set (or `options.max_seconds` pass).
pub fn run(config: &SabirConfig, stop: &StopFlag, options: &RunOptions) -> Result<(), BridgeError> {
    let key = match &config.security.key_file {
        Some(path) => Some(StreamKey::load(path)?),
        None => {
            warn!(
                "no security.key-file: the monitor's heartbeat and alarms are passed on unverified (metrics say so)"
            );
            None
        }
    };
    let node = ipc::create_node_with("sabir-bridge", &config.ipc)?;
    let alarms = ipc::open_topic::<Alarm>(&node, &config.prefix, Topic::Alarm, &config.ipc)?
        .subscriber_builder()
        .create()
        .map_err(runtime("subscribing to alarms"))?;
    // Woken by the monitor's alarm event: an alarm goes on at once, not at the next pass.
    let alarm_ready = ipc::open_event(&node, &config.prefix, Topic::Alarm, &config.ipc)?
        .listener_builder()
        .create()
        .map_err(runtime("listening for alarms"))?;
    let status =
        ipc::open_topic::<MonitorStatus>(&node, &config.prefix, Topic::Status, &config.ipc)?
            .subscriber_builder()
            .create()
            .map_err(runtime("subscribing to the monitor's status"))?;
    let heartbeats =
        ipc::open_topic::<Heartbeat>(&node, &config.prefix, Topic::MonitorHeartbeat, &config.ipc)?
            .subscriber_builder()
            .create()
            .map_err(runtime("subscribing to the monitor's heartbeat"))?;
    // One monitor's heartbeats, counting up; a new monitor after the dead-man's silence.
    let mut latch =
        crate::heartbeat_latch::HeartbeatLatch::new(config.controller.safety.heartbeat_timeout_ns);
    // The plans and the controller's state are only for Zenoh and Foxglove.
    let wants_state = config.bridge.zenoh.is_some() || config.bridge.foxglove_listen.is_some();
    let state_topics = match wants_state {
        true => Some((
            ipc::open_topic::<PlannedMotion>(&node, &config.prefix, Topic::Plan, &config.ipc)?
                .subscriber_builder()
                .create()
                .map_err(runtime("subscribing to plans"))?,
            ipc::open_topic::<SoftwareSample>(&node, &config.prefix, Topic::Software, &config.ipc)?
                .subscriber_builder()
                .create()
                .map_err(runtime("subscribing to the controller's state"))?,
        )),
        false => None,
    };
    let rig = config.bridge.rig.clone();
    let mut link = match &config.bridge.zenoh {
        Some(z) => {
            let link = ZenohLink::open(
                z,
                &rig,
                config.bridge.state_hz,
                config.clock.period_ns,
                config.monitor.incident_dir.as_deref(),
            )?;
            info!(
                zid = link.id(),
                listen = ?z.listen,
                connect = ?z.connect,
                "on zenoh as sabir/{rig}/..."
            );
            Some(link)
        }
        None => None,
    };
    // Operator commands from the network: only when configured (which needs TLS and names
    // that may send them), and through the controller's operator socket.
    let desk = match (&link, &config.bridge.zenoh) {
        (Some(link), Some(z)) if z.commands => {
            let controller = ControlClient::connect(config).map_err(|e| {
                BridgeError::Zenoh(format!("the controller's operator socket: {e}"))
            })?;
            // The configuration takes commands only with TLS, so the CA is there.
            let ca =
                z.tls.as_ref().map(|t| t.ca.as_path()).ok_or_else(|| {
                    BridgeError::Zenoh("network commands need the TLS CA".to_owned())
                })?;
            let signatures = SignatureCheck::from_ca_file(ca, z.command_signers.clone())?;
            Some(CommandDesk::start(
                link.session(),
                &rig,
                controller,
                signatures,
            )?)
        }
        _ => None,
    };
    // The delegator's state for remote consoles: read-only, whenever the rig is on Zenoh.
    let report = match &link {
        Some(link) => {
            let controller = ControlClient::connect(config).map_err(|e| {
                BridgeError::Zenoh(format!("the controller's operator socket: {e}"))
            })?;
            Some(RobotReport::start(link.session(), &rig, controller)?)
        }
        None => None,
    };
    let view = Arc::new(Mutex::new(RigView::new(
        monotonic_ns(),
        Freshness::from_config(config),
    )));
    let _server = match config.bridge.metrics_listen {
        Some(addr) => Some(serve(addr, Arc::clone(&view), rig.clone())?),
        None => None,
    };
    let mut live = match config.bridge.foxglove_listen {
        Some(addr) => {
            let live =
                FoxgloveLive::start(addr, &rig, config.bridge.state_hz, config.clock.period_ns)?;
            // With port 0 this is how a caller learns the port.
            sabir_protocol::outln!("serving foxglove at ws://{}:{}", addr.ip(), live.port());
            info!(
                port = live.port(),
                "serving the foxglove websocket protocol"
            );
            if !addr.ip().is_loopback() {
                warn!(
                    %addr,
                    "the foxglove server has no authentication: every host that reaches this address reads the rig (bridge.foxglove-allow-remote)"
                );
            }
            Some(live)
        }
        None => None,
    };
    let judge = |ok: bool| match (&key, ok) {
        (None, _) => Authenticity::Unchecked,
        (Some(_), true) => Authenticity::Verified,
        (Some(_), false) => Authenticity::Forged,
    };
    let mut service = ServiceNotifier::from_env();
    service.ready(&format!("rig {rig}: bridge started"));
    info!(rig, prefix = config.prefix.as_str(), "bridge running");
    let started = monotonic_ns();
    let mut next_line = started;
    while !stop.is_set() {
        let now = monotonic_ns();
        if options
            .max_seconds
            .is_some_and(|s| (now - started) as f64 * 1e-9 > s)
        {
            break;
        }
        // The view is locked per update only: the metrics endpoint renders from it, and a
        // Zenoh send (an alarm's may wait on the network) never holds a scrape up.
        let lock = || view.lock().unwrap_or_else(PoisonError::into_inner);
        while let Some(s) = status.receive().map_err(runtime("receiving status"))? {
            if s.header.check(PayloadKind::Status).is_err() {
                lock().note_bad_header();
                continue;
            }
            lock().note_status(*s, now);
            if let Some(l) = &link {
                l.status(&s);
            }
            if let Some(f) = &live {
                f.status(&s);
            }
        }
        while let Some(h) = heartbeats
            .receive()
            .map_err(runtime("receiving heartbeats"))?
        {
            if h.header.check(PayloadKind::Heartbeat).is_err() {
                lock().note_bad_header();
                continue;
            }
            let authenticity = judge(key.as_ref().is_some_and(|k| k.verify(&*h)));
            if authenticity != Authenticity::Forged
                && latch
                    .admit(h.origin().value(), h.boot_nonce, h.sequence, now)
                    .is_err()
            {
                lock().note_replayed_heartbeat();
                continue;
            }
            lock().note_heartbeat(*h, authenticity, now);
            if let Some(l) = &mut link
                && authenticity != Authenticity::Forged
            {
                l.heartbeat(&h, authenticity);
            }
        }
        while let Some(a) = alarms.receive().map_err(runtime("receiving alarms"))? {
            if a.header.check(PayloadKind::Alarm).is_err() {
                lock().note_bad_header();
                continue;
            }
            let authenticity = judge(key.as_ref().is_some_and(|k| k.verify(&*a)));
            lock().note_alarm(*a, authenticity, now);
            if authenticity == Authenticity::Forged {
                continue;
            }
            if let Some(l) = &link {
                l.alarm(&a, authenticity);
            }
            if let Some(f) = &live {
                f.alarm(&a, authenticity);
            }
        }
        if let Some((plans, software)) = &state_topics {
            while let Some(p) = plans.receive().map_err(runtime("receiving plans"))? {
                if let Some(l) = &link
                    && p.header.check(PayloadKind::Plan).is_ok()
                {
                    l.plan(&p);
                }
            }
            while let Some(s) = software
                .receive()
                .map_err(runtime("receiving the controller's state"))?
            {
                if s.header.check(PayloadKind::Software).is_err() {
                    continue;
                }
                if let Some(l) = &mut link {
                    l.state(&s);
                }
                if let Some(f) = &mut live {
                    f.state(&s);
                }
            }
        }
        if let Some(l) = &link {
            l.answer_queries(|| wire::summary(&rig, &lock(), now));
        }
        if now >= next_line {
            next_line = now + STATUS_LINE_NS;
            let line = lock().summary(&rig, now);
            service.status(&line);
        }
        service.feed();
        ipc::wait_for_events(&alarm_ready, PASS).map_err(runtime("waiting for alarms"))?;
    }
    service.stopping();
    // The command and report threads first: they hold a queryable and a publisher of the
    // session about to close.
    drop(desk);
    drop(report);
    if let Some(l) = link {
        l.close();
    }
    if let Some(f) = live {
        f.stop();
    }
    Ok(())
}

/// Starts the metrics endpoint on `addr`, rendering `view` at each request.
fn serve(
    addr: SocketAddr,
    view: Arc<Mutex<RigView>>,
    rig: String,
) -> Result<MetricsServer, BridgeError> {
    let server = MetricsServer::start(addr, move || {
        let v = view.lock().unwrap_or_else(PoisonError::into_inner);
        (openmetrics::render(&v, &rig, monotonic_ns()), CONTENT_TYPE)
    })
    .map_err(|source| BridgeError::Listen { addr, source })?;
    // Said on standard output too: with port 0 this is how a caller learns the port.
    sabir_protocol::outln!("serving metrics at http://{}/metrics", server.local_addr());
    info!(at = %server.local_addr(), "serving metrics");
    Ok(server)
}
