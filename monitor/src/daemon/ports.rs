//! The services and ports the monitor opens: it publishes alarms (with their event), status and
//! the heartbeat as their sole writer, and subscribes to hardware, software and plans.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use sabir_config::SabirConfig;
use sabir_protocol::ipc::{self, IpcNode, IpcService};
use sabir_protocol::{
    Alarm, HardwareSample, Heartbeat, MonitorStatus, PlannedMotion, SoftwareSample, Topic,
};

use super::DaemonError;

/// Every port of the monitor process.
pub struct MonitorPorts {
    /// The node (also cleans up the resources of dead peers).
    pub node: IpcNode,
    /// Alarms, this process their only publisher.
    pub alarms: Publisher<IpcService, Alarm, ()>,
    /// Wakes alarm subscribers (the delegator).
    pub alarm_ready: Notifier<IpcService>,
    /// Status, this process its only publisher.
    pub status: Publisher<IpcService, MonitorStatus, ()>,
    /// The heartbeat, this process its only publisher.
    pub heartbeat: Publisher<IpcService, Heartbeat, ()>,
    /// The plant's hardware samples.
    pub hardware: Subscriber<IpcService, HardwareSample, ()>,
    /// The controller's software samples.
    pub software: Subscriber<IpcService, SoftwareSample, ()>,
    /// The controller's planned motions.
    pub plans: Subscriber<IpcService, PlannedMotion, ()>,
    /// Wakes the loop when a software sample is published.
    pub software_ready: Listener<IpcService>,
}

impl MonitorPorts {
    /// Opens every service of `config.prefix`; refuses to start if another live monitor
    /// publishes alarms, status or heartbeats there.
    pub fn open(config: &SabirConfig) -> Result<Self, DaemonError> {
        let (prefix, settings) = (&config.prefix, &config.ipc);
        let node = ipc::create_node_with("monitor", settings)?;
        let port = |what: &'static str, topic: Topic| {
            let service = prefix.name(topic);
            move |e: &dyn std::fmt::Display| ipc::IpcError::Port {
                port: what,
                service: service.clone(),
                detail: e.to_string(),
            }
        };
        let alarm_service = ipc::open_topic::<Alarm>(&node, prefix, Topic::Alarm, settings)?;
        let alarms = ipc::create_sole_publisher(&alarm_service, prefix, Topic::Alarm)?;
        let status_service =
            ipc::open_topic::<MonitorStatus>(&node, prefix, Topic::Status, settings)?;
        let status = ipc::create_sole_publisher(&status_service, prefix, Topic::Status)?;
        let hb_service =
            ipc::open_topic::<Heartbeat>(&node, prefix, Topic::MonitorHeartbeat, settings)?;
        let heartbeat = ipc::create_sole_publisher(&hb_service, prefix, Topic::MonitorHeartbeat)?;
        let alarm_ready = ipc::create_sole_notifier(
            &ipc::open_event(&node, prefix, Topic::Alarm, settings)?,
            prefix,
            Topic::Alarm,
        )?;
        let hardware = ipc::open_topic::<HardwareSample>(&node, prefix, Topic::Hardware, settings)?;
        let hardware_sub = hardware
            .subscriber_builder()
            .create()
            .map_err(|e| port("subscriber", Topic::Hardware)(&e))?;
        let software = ipc::open_topic::<SoftwareSample>(&node, prefix, Topic::Software, settings)?;
        let software_sub = software
            .subscriber_builder()
            .create()
            .map_err(|e| port("subscriber", Topic::Software)(&e))?;
        let plans = ipc::open_topic::<PlannedMotion>(&node, prefix, Topic::Plan, settings)?
            .subscriber_builder()
            .create()
            .map_err(|e| port("subscriber", Topic::Plan)(&e))?;
        let software_ready = ipc::open_event(&node, prefix, Topic::Software, settings)?
            .listener_builder()
            .create()
            .map_err(|e| port("listener", Topic::Software)(&e))?;
        Ok(Self {
            node,
            alarms,
            alarm_ready,
            status,
            heartbeat,
            hardware: hardware_sub,
            software: software_sub,
            plans,
            software_ready,
        })
    }
}
