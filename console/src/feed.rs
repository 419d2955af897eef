//! Where the console's state comes from: this host's rig ([`LiveFeed`]: iceoryx2 and the
//! operator socket) or a rig on another host through its bridge ([`RemoteFeed`]: Zenoh).
//! The loop, the keys and the view are the same for both.

use sabir_config::SabirConfig;
use sabir_config::TlsFiles;

use crate::action::Action;
use crate::error::ConsoleError;
use crate::live::LiveFeed;
use crate::remote::RemoteFeed;
use crate::state::ConsoleState;

/// Which rig the console watches.
#[derive(Debug, Clone)]
pub enum Target {
    /// This host's rig, as the configuration names it.
    Local(Box<SabirConfig>),
    /// A rig on Zenoh.
    Remote {
        /// A bridge in peer mode or a router (`tls/host:port`).
        endpoint: String,
        /// The rig's name (its `bridge.rig`).
        rig: String,
        /// This end's certificate, key and the CA for a `tls/` endpoint.
        tls: Option<TlsFiles>,
    },
}

/// The open link to the rig.
pub enum Feed {
    /// This host's rig.
    Local(Box<LiveFeed>),
    /// A rig through its bridge.
    Remote(Box<RemoteFeed>),
}

impl Feed {
    /// Opens the link to `target`, and the state the console starts from.
    pub fn open(target: &Target) -> Result<(Self, ConsoleState), ConsoleError> {
        Ok(match target {
            Target::Local(config) => (
                Feed::Local(Box::new(LiveFeed::open(config)?)),
                ConsoleState::new(config.prefix.as_str()),
            ),
            Target::Remote { endpoint, rig, tls } => {
                let feed = RemoteFeed::open(endpoint, tls.as_ref(), rig)?;
                let state = feed.new_state();
                (Feed::Remote(Box::new(feed)), state)
            }
        })
    }

    /// Takes everything that arrived into `state`.
    pub fn poll(&mut self, state: &mut ConsoleState) -> Result<(), ConsoleError> {
        match self {
            Feed::Local(f) => f.poll(state),
            Feed::Remote(f) => {
                f.poll(state);
                Ok(())
            }
        }
    }

    /// Sends the operator's `action` and records the answer.
    pub fn send(&mut self, action: Action, state: &mut ConsoleState) {
        match self {
            Feed::Local(f) => f.send(action, state),
            Feed::Remote(f) => f.send(action, state),
        }
    }
}
