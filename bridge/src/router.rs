//! `sabir-bridge router`: a Zenoh router for a lab without one. The rigs' bridges connect to it
//! in `client` mode, the operators' `watch` and `fleet` too, and everything one publishes
//! reaches the others through it; with `tls/` endpoints it admits only peers whose certificate
//! its CA signed. It routes and stores nothing of its own: a plain router, so `zenohd` (the
//! Zenoh project's) can stand in for it with the same endpoints and certificates.

use std::time::{Duration, Instant};

use sabir_config::TlsFiles;
use sabir_protocol::runtime::StopFlag;
use zenoh::Wait;

use crate::acl::AccessRules;
use crate::error::BridgeError;
use crate::session::{Role, session_config};

/// Routes on `listen` until `stop` or `max_seconds`, printing one line when it is up (its
/// Zenoh id and endpoints) so that a supervisor or a test knows when to connect. With
/// `access`, only the certificates it names get through, each with its kind's rights.
pub fn route(
    listen: &[String],
    tls: Option<&TlsFiles>,
    access: Option<&AccessRules>,
    stop: &StopFlag,
    max_seconds: Option<f64>,
) -> Result<(), BridgeError> {
    if listen.is_empty() {
        return Err(BridgeError::Zenoh(
            "a router needs an endpoint to listen on (--listen tls/0.0.0.0:7447)".into(),
        ));
    }
    let mut c = session_config(Role::Router, listen, &[], tls)?;
    if let Some(rules) = access {
        rules.apply(&mut c, tls.is_some())?;
    }
    let session = zenoh::open(c)
        .wait()
        .map_err(|e| BridgeError::Zenoh(format!("starting the router on {listen:?}: {e}")))?;
    sabir_protocol::outln!(
        "routing as {} on {}{}",
        session.info().zid().wait(),
        listen.join(", "),
        match access {
            Some(a) => format!(
                " for {} rig(s), {} reader(s), {} commander(s) by certificate",
                a.rigs.len(),
                a.readers.len(),
                a.commanders.len()
            ),
            None => String::new(),
        }
    );
    let started = Instant::now();
    while !stop.is_set() && max_seconds.is_none_or(|s| started.elapsed().as_secs_f64() < s) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = session.close().wait();
    Ok(())
}
