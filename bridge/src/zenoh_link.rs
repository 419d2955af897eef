//! The bridge's Zenoh session: it publishes what the bridge reads ([`crate::wire`] says what
//! and where), holds a liveliness token `sabir/<rig>/bridge` while it runs (a fleet listing
//! sees a bridge that dies), and answers two queries: the rig's summary and its incident files.
//!
//! Read-only by construction: the session declares publishers, a token and queryables, and no
//! subscriber, so nothing from the network reaches the stack; the one way in is the command
//! queryable of [`crate::commands`], declared only with `bridge.zenoh-commands`. Publishing never waits on the
//! network for the high-rate streams (status, heartbeat, state: dropped under congestion); an
//! alarm is sent reliably and may make the bridge's loop wait, never the monitor.

use std::path::{Path, PathBuf};

use sabir_config::ZenohConfig;
use sabir_protocol::{Alarm, Heartbeat, MonitorStatus, PlannedMotion, SoftwareSample};
use serde_json::Value;
use tracing::{debug, warn};
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;

use crate::acl::AccessRules;
use crate::error::BridgeError;
use crate::session::session_config;
use crate::view::Authenticity;
use crate::wire::{self, Decimator, StateFields};

/// Heartbeats on Zenoh: one in this many of the monitor's.
const HEARTBEAT_EVERY: u64 = 10;

/// The bridge's Zenoh side.
pub struct ZenohLink {
    rig: String,
    session: zenoh::Session,
    alarm: Publisher<'static>,
    status: Publisher<'static>,
    heartbeat: Publisher<'static>,
    plan: Publisher<'static>,
    state: Publisher<'static>,
    _token: LivelinessToken,
    summary: Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    incidents: Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    incident_dir: Option<PathBuf>,
    fields: StateFields,
    decimator: Decimator,
    heartbeats_seen: u64,
}

fn zenoh_error(what: &str) -> impl FnOnce(zenoh::Error) -> BridgeError + '_ {
    move |e| BridgeError::Zenoh(format!("{what}: {e}"))
}

impl ZenohLink {
    /// Opens the session of `config` for rig `rig`, its state stream at `state_hz` (ticks of
    /// `period_ns`), serving the incident files of `incident_dir`.
    pub fn open(
        config: &ZenohConfig,
        rig: &str,
        state_hz: u32,
        period_ns: u64,
        incident_dir: Option<&Path>,
    ) -> Result<Self, BridgeError> {
        let mut c = session_config(
            config.mode.into(),
            &config.listen,
            &config.connect,
            config.tls.as_ref(),
        )?;
        if let Some(access) = &config.access {
            AccessRules::for_bridge(access).apply(&mut c, config.tls.is_some())?;
        }
        let session = zenoh::open(c)
            .wait()
            .map_err(zenoh_error("opening the session"))?;
        let publisher = |topic: &str, congestion: CongestionControl| {
            session
                .declare_publisher(wire::key(rig, topic))
                .encoding(Encoding::APPLICATION_JSON)
                .congestion_control(congestion)
                .express(true)
                .wait()
                .map_err(|e| BridgeError::Zenoh(format!("publishing {topic}: {e}")))
        };
        let alarm = publisher("alarm", CongestionControl::Block)?;
        let status = publisher("status", CongestionControl::Drop)?;
        let heartbeat = publisher("heartbeat", CongestionControl::Drop)?;
        let plan = publisher("plan", CongestionControl::Block)?;
        let state = publisher("state", CongestionControl::Drop)?;
        let token = session
            .liveliness()
            .declare_token(wire::key(rig, "bridge"))
            .wait()
            .map_err(zenoh_error("declaring the liveliness token"))?;
        let summary = session
            .declare_queryable(wire::key(rig, "summary"))
            .wait()
            .map_err(zenoh_error("declaring the summary queryable"))?;
        let incidents = session
            .declare_queryable(format!("{}/**", wire::key(rig, "incidents")))
            .complete(false)
            .wait()
            .map_err(zenoh_error("declaring the incidents queryable"))?;
        // The incidents' list itself (`.../incidents` with no file) matches too.
        Ok(Self {
            rig: rig.to_owned(),
            session,
            alarm,
            status,
            heartbeat,
            plan,
            state,
            _token: token,
            summary,
            incidents,
            incident_dir: incident_dir.map(Path::to_path_buf),
            fields: StateFields::new(),
            decimator: Decimator::new(state_hz, period_ns),
            heartbeats_seen: 0,
        })
    }

    /// The session, for what serves beside the link (network commands).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// This session's Zenoh id (for logs).
    pub fn id(&self) -> String {
        self.session.info().zid().wait().to_string()
    }

    fn put(&self, publisher: &Publisher<'static>, value: &Value, what: &str) {
        if let Err(e) = publisher.put(value.to_string()).wait() {
            debug!("zenoh {what}: {e}");
        }
    }

    /// Publishes an alarm publication the bridge believes.
    pub fn alarm(&self, a: &Alarm, authenticity: Authenticity) {
        self.put(
            &self.alarm,
            &wire::alarm(&self.rig, a, authenticity),
            "alarm",
        );
    }

    /// Publishes a status sample.
    pub fn status(&self, s: &MonitorStatus) {
        self.put(&self.status, &wire::status(&self.rig, s), "status");
    }

    /// Publishes every tenth heartbeat the bridge believes.
    pub fn heartbeat(&mut self, h: &Heartbeat, authenticity: Authenticity) {
        self.heartbeats_seen += 1;
        if self.heartbeats_seen % HEARTBEAT_EVERY == 1 {
            let v = wire::heartbeat(&self.rig, h, authenticity);
            self.put(&self.heartbeat, &v, "heartbeat");
        }
    }

    /// Publishes a planned motion.
    pub fn plan(&self, p: &PlannedMotion) {
        self.put(&self.plan, &wire::plan(&self.rig, p), "plan");
    }

    /// Publishes the controller's state when its tick is due at the state stream's rate.
    pub fn state(&mut self, s: &SoftwareSample) {
        if !self.decimator.due(s.header.tick) {
            return;
        }
        let v = self.fields.state(&self.rig, s);
        self.put(&self.state, &v, "state");
    }

    /// Answers the queries that arrived: the rig's summary (made by `summary` when one is
    /// asked for), the incident files. Never waits for one.
    pub fn answer_queries(&self, summary: impl Fn() -> Value) {
        while let Ok(Some(q)) = self.summary.try_recv() {
            let v = summary();
            // Under this rig's own key: a query may name many rigs (`sabir/*/summary`).
            if let Err(e) = q
                .reply(wire::key(&self.rig, "summary"), v.to_string())
                .encoding(Encoding::APPLICATION_JSON)
                .wait()
            {
                debug!("zenoh summary reply: {e}");
            }
        }
        while let Ok(Some(q)) = self.incidents.try_recv() {
            self.answer_incident(&q);
        }
    }

    /// `.../incidents` (or `.../incidents/**`): the names, newest last; `.../incidents/<name>`:
    /// that file's bytes. Anything else, or a name that is not a plain file name of the
    /// directory, gets an error reply naming why.
    fn answer_incident(&self, q: &zenoh::query::Query) {
        let list_key = wire::key(&self.rig, "incidents");
        let asked = q.key_expr().as_str();
        let reply_err = |why: String| {
            if let Err(e) = q.reply_err(why).wait() {
                debug!("zenoh incidents reply: {e}");
            }
        };
        let Some(dir) = &self.incident_dir else {
            reply_err("this rig's monitor writes no incident files".into());
            return;
        };
        // `sabir/<rig or a wildcard>/incidents[/<rest>]`: what follows the topic.
        let mut parts = asked.splitn(4, '/');
        let name = match (parts.next(), parts.next(), parts.next()) {
            (Some(_), Some(_), Some("incidents")) => Some(parts.next().unwrap_or("")),
            _ => None,
        };
        match name {
            Some("") | Some("**") => {
                let mut names: Vec<String> = std::fs::read_dir(dir)
                    .map(|d| {
                        d.flatten()
                            .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
                            .map(|e| e.file_name().to_string_lossy().into_owned())
                            .collect()
                    })
                    .unwrap_or_default();
                names.sort();
                let v = serde_json::json!({ "rig": self.rig, "incidents": names });
                if let Err(e) = q
                    .reply(list_key.as_str(), v.to_string())
                    .encoding(Encoding::APPLICATION_JSON)
                    .wait()
                {
                    debug!("zenoh incidents reply: {e}");
                }
            }
            Some(file)
                if !file.contains('/')
                    && !file.contains('*')
                    && !file.starts_with('.')
                    && file.ends_with(".mcap") =>
            {
                match std::fs::read(dir.join(file)) {
                    Ok(bytes) => {
                        if let Err(e) = q
                            .reply(format!("{list_key}/{file}"), bytes)
                            .encoding(Encoding::APPLICATION_OCTET_STREAM)
                            .wait()
                        {
                            warn!("zenoh incident {file}: {e}");
                        }
                    }
                    Err(e) => reply_err(format!("incident {file}: {e}")),
                }
            }
            _ => reply_err(format!(
                "ask {list_key} for the names or {list_key}/<name>.mcap for a file"
            )),
        }
    }

    /// Closes the session (the liveliness token goes with it).
    pub fn close(self) {
        let _ = self.session.close().wait();
    }
}
