//! iceoryx2 setup shared by every process: nodes with an explicit config, services opened with the
//! configured quality of service, and the checks that keep one publisher per role.
//!
//! Every topic has exactly one legitimate writer (the plant writes hardware, the controller
//! commands, software and plans, the monitor alarms, status and heartbeats), so every
//! publish-subscribe service allows one publisher and every event service one notifier. iceoryx2
//! refuses a second one while the first lives; a service that someone else created with room for
//! more is refused when it is opened ([`IpcError::NotSoleWriter`]); and subscribers latch the
//! publisher they first hear from ([`SoleSource`]) and refuse samples from any other.

use std::fmt::Debug;

use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

mod sole_source;

pub use sole_source::{Admission, SoleSource};

use crate::services::{ServicePrefix, Topic};
use crate::{ControlReply, ControlRequest, FaultReply, FaultRequest};

/// The iceoryx2 service variant every process uses (inter-process, single-threaded ports).
pub type IpcService = ipc::Service;
/// A node of [`IpcService`].
pub type IpcNode = Node<IpcService>;
/// A publish-subscribe service carrying `T`.
pub type PubSubService<T> = publish_subscribe::PortFactory<IpcService, T, ()>;
/// An event service (wake-ups that pair with a publish-subscribe service of the same name).
pub type EventService = event::PortFactory<IpcService>;
/// The delegator's request-response control service.
pub type ControlService =
    request_response::PortFactory<IpcService, ControlRequest, (), ControlReply, ()>;
/// The fault-injection request-response service.
pub type FaultService = request_response::PortFactory<IpcService, FaultRequest, (), FaultReply, ()>;

/// Queue sizes and port counts of every service, from the `[ipc]` section of the configuration.
/// Every process of one prefix must use the same values (iceoryx2 treats them as minimum
/// requirements when opening an existing service).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcSettings {
    /// Samples a subscriber can queue before the oldest is overwritten.
    pub subscriber_buffer: usize,
    /// Alarms kept for late subscribers on the alarm service.
    pub alarm_history: usize,
    /// Subscribers allowed per service.
    pub max_subscribers: usize,
    /// Nodes allowed per service.
    pub max_nodes: usize,
    /// Directory of iceoryx2's node and service files (`ipc.root-path`); `None` for iceoryx2's
    /// default, `/tmp/iceoryx2/`. Every process of one domain must use the same one.
    pub root_path: Option<std::path::PathBuf>,
}

impl Default for IpcSettings {
    fn default() -> Self {
        Self {
            subscriber_buffer: 64,
            alarm_history: 16,
            max_subscribers: 8,
            max_nodes: 16,
            root_path: None,
        }
    }
}

/// What went wrong setting up inter-process communication.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node `{node}`: {detail}")]
    Node {
        /// Node name.
        node: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A service could not be opened or created.
    #[error("cannot open or create service `{service}`: {detail}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A port (publisher, subscriber, notifier, listener, client, server) could not be created.
    #[error("cannot create a {port} on service `{service}`: {detail}")]
    Port {
        /// Kind of port.
        port: &'static str,
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// The service exists but was created (by another process) with room for more than the one
    /// writer every topic has: a second writer could inject samples beside the real one.
    #[error(
        "service `{service}` allows {writers} writers, not 1: another process created it; stop that process (or remove its iceoryx2 files) and start again"
    )]
    NotSoleWriter {
        /// Service name.
        service: String,
        /// Publishers (or notifiers) the existing service allows.
        writers: usize,
    },
    /// Another live process already holds the one publisher (or server) this role may have.
    #[error(
        "another live process already publishes on `{service}` (prefix `{prefix}`); refusing to start a second one"
    )]
    RoleTaken {
        /// Service name.
        service: String,
        /// The prefix both processes were configured with.
        prefix: String,
    },
}

/// Creates a node named `name` in iceoryx2's default root (`/tmp/iceoryx2/`): see
/// [`create_node_with`].
pub fn create_node(name: &str) -> Result<IpcNode, IpcError> {
    create_node_with(name, &IpcSettings::default())
}

/// Creates a node named `name` with an explicit iceoryx2 configuration (so the current directory
/// cannot change the domain; the root is `settings.root_path` if set) and iceoryx2's own signal
/// handling off (the daemons handle SIGINT and SIGTERM themselves). Creating a node also removes
/// the resources of dead nodes.
pub fn create_node_with(name: &str, settings: &IpcSettings) -> Result<IpcNode, IpcError> {
    let node_name = NodeName::new(name).map_err(|e| IpcError::Node {
        node: name.to_owned(),
        detail: format!("{e:?}"),
    })?;
    let mut config = Config::default();
    if let Some(root) = &settings.root_path {
        config
            .global
            .set_root_path(&iceoryx2_root(root).map_err(|detail| IpcError::Node {
                node: name.to_owned(),
                detail,
            })?);
    }
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<IpcService>()
        .map_err(|e| IpcError::Node {
            node: name.to_owned(),
            detail: e.to_string(),
        })
}

/// `root` as iceoryx2's path type (which wants a trailing slash on a directory).
fn iceoryx2_root(root: &std::path::Path) -> Result<iceoryx2::prelude::Path, String> {
    use std::os::unix::ffi::OsStrExt;
    let mut bytes = root.as_os_str().as_bytes().to_vec();
    if !bytes.ends_with(b"/") {
        bytes.push(b'/');
    }
    iceoryx2::prelude::Path::new(&bytes)
        .map_err(|e| format!("root path `{}` is not usable: {e:?}", root.display()))
}

/// `service` if it allows exactly one writer, else [`IpcError::NotSoleWriter`].
fn sole_writer<S>(
    service: S,
    writers: usize,
    prefix: &ServicePrefix,
    topic: Topic,
) -> Result<S, IpcError> {
    if writers == 1 {
        Ok(service)
    } else {
        Err(IpcError::NotSoleWriter {
            service: prefix.name(topic),
            writers,
        })
    }
}

/// Opens (or creates) the publish-subscribe service of `topic` with the configured QoS and one
/// publisher. Overflow is safe (a slow subscriber loses its oldest samples; the publisher never
/// blocks), and the alarm service keeps `alarm_history` samples for late subscribers. An existing
/// service that allows more than one publisher is refused ([`IpcError::NotSoleWriter`]).
pub fn open_topic<T: Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    prefix: &ServicePrefix,
    topic: Topic,
    settings: &IpcSettings,
) -> Result<PubSubService<T>, IpcError> {
    let history = if topic == Topic::Alarm {
        settings.alarm_history
    } else {
        0
    };
    node.service_builder(&prefix.service_name(topic))
        .publish_subscribe::<T>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(settings.subscriber_buffer.max(history))
        .history_size(history)
        .max_publishers(1)
        .max_subscribers(settings.max_subscribers)
        .max_nodes(settings.max_nodes)
        .open_or_create()
        .map_err(service_error(prefix, topic))
        .and_then(|service| {
            let writers = service.static_config().max_publishers();
            sole_writer(service, writers, prefix, topic)
        })
}

/// The [`IpcError::Service`] of `topic`'s service under `prefix`, for an iceoryx2 error.
fn service_error<E: std::fmt::Display>(
    prefix: &ServicePrefix,
    topic: Topic,
) -> impl FnOnce(E) -> IpcError + '_ {
    move |e| IpcError::Service {
        service: prefix.name(topic),
        detail: e.to_string(),
    }
}

/// Opens (or creates) the event service paired with `topic`, used to wake a sleeping subscriber;
/// one notifier, the topic's writer (an existing service with room for more is refused).
pub fn open_event(
    node: &IpcNode,
    prefix: &ServicePrefix,
    topic: Topic,
    settings: &IpcSettings,
) -> Result<EventService, IpcError> {
    node.service_builder(&prefix.service_name(topic))
        .event()
        .max_notifiers(1)
        .max_listeners(settings.max_subscribers)
        .max_nodes(settings.max_nodes)
        .open_or_create()
        .map_err(service_error(prefix, topic))
        .and_then(|service| {
            let writers = service.static_config().max_notifiers();
            sole_writer(service, writers, prefix, topic)
        })
}

/// Opens (or creates) the plant's fault-injection request-response service.
pub fn open_fault_service(
    node: &IpcNode,
    prefix: &ServicePrefix,
    settings: &IpcSettings,
) -> Result<FaultService, IpcError> {
    node.service_builder(&prefix.service_name(Topic::FaultInjection))
        .request_response::<FaultRequest, FaultReply>()
        .max_servers(1)
        .max_clients(settings.max_subscribers)
        .max_nodes(settings.max_nodes)
        .open_or_create()
        .map_err(service_error(prefix, Topic::FaultInjection))
}

/// Opens (or creates) the controller's request-response control service.
pub fn open_control_service(
    node: &IpcNode,
    prefix: &ServicePrefix,
    settings: &IpcSettings,
) -> Result<ControlService, IpcError> {
    node.service_builder(&prefix.service_name(Topic::Control))
        .request_response::<ControlRequest, ControlReply>()
        .max_servers(1)
        .max_clients(settings.max_subscribers)
        .max_nodes(settings.max_nodes)
        .open_or_create()
        .map_err(service_error(prefix, Topic::Control))
}

/// Creates the publisher of a role that must have exactly one live publisher per prefix (the
/// plant's hardware stream, the controller's command stream, ...). Dead nodes are cleaned first,
/// so a crashed predecessor does not block a restart; a live one makes this fail with
/// [`IpcError::RoleTaken`].
pub fn create_sole_publisher<T: Debug + ZeroCopySend + 'static>(
    service: &PubSubService<T>,
    prefix: &ServicePrefix,
    topic: Topic,
) -> Result<iceoryx2::port::publisher::Publisher<IpcService, T, ()>, IpcError> {
    service.try_cleanup_dead_nodes();
    let publisher = service.publisher_builder().create().map_err(|e| match e {
        PublisherCreateError::ExceedsMaxSupportedPublishers => IpcError::RoleTaken {
            service: prefix.name(topic),
            prefix: prefix.as_str().to_owned(),
        },
        e => IpcError::Port {
            port: "publisher",
            service: prefix.name(topic),
            detail: e.to_string(),
        },
    })?;
    // Connect to subscribers that already exist so the first samples are not lost.
    let _ = publisher.update_connections();
    Ok(publisher)
}

/// Creates the notifier of a topic's event service for its sole writer; a live second writer
/// makes this fail with [`IpcError::RoleTaken`].
pub fn create_sole_notifier(
    service: &EventService,
    prefix: &ServicePrefix,
    topic: Topic,
) -> Result<iceoryx2::port::notifier::Notifier<IpcService>, IpcError> {
    service.try_cleanup_dead_nodes();
    service.notifier_builder().create().map_err(|e| match e {
        iceoryx2::port::notifier::NotifierCreateError::ExceedsMaxSupportedNotifiers => {
            IpcError::RoleTaken {
                service: prefix.name(topic),
                prefix: prefix.as_str().to_owned(),
            }
        }
        e => IpcError::Port {
            port: "notifier",
            service: prefix.name(topic),
            detail: e.to_string(),
        },
    })
}

/// Sleeps on `listener` until an event arrives or `timeout` passes; returns how many events
/// arrived. A signal that interrupts the wait (SIGTERM, SIGINT) counts as a wake-up with no
/// events, so the caller can check its stop flag.
pub fn wait_for_events(
    listener: &iceoryx2::port::listener::Listener<IpcService>,
    timeout: std::time::Duration,
) -> Result<u64, iceoryx2::port::listener::ListenerWaitError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(n) => Ok(n),
        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(0),
        Err(e) => Err(e),
    }
}
