//! The services and ports of the controller process, opened once at start-up.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use sabir_config::SabirConfig;
use sabir_protocol::ipc::{self, IpcError, IpcNode, IpcService};
use sabir_protocol::{
    Alarm, ControlReply, ControlRequest, HardwareSample, Heartbeat, MotorCommand, PlannedMotion,
    SoftwareSample, Topic,
};

use super::DaemonError;

/// Everything the controller process talks through.
pub struct ControllerPorts {
    /// Keeps the node (and so every port) alive.
    pub node: IpcNode,
    /// Hardware samples in (the robot proxy's input).
    pub hardware: Subscriber<IpcService, HardwareSample, ()>,
    /// Woken when a hardware sample was sent.
    pub hardware_ready: Listener<IpcService>,
    /// Motor commands out (the robot proxy's output; this process is their only publisher).
    pub commands: Publisher<IpcService, MotorCommand, ()>,
    /// Wakes the plant.
    pub command_ready: Notifier<IpcService>,
    /// Software samples out.
    pub software: Publisher<IpcService, SoftwareSample, ()>,
    /// Wakes software subscribers.
    pub software_ready: Notifier<IpcService>,
    /// Planned motions out.
    pub plans: Publisher<IpcService, PlannedMotion, ()>,
    /// The monitor's alarms in.
    pub alarms: Subscriber<IpcService, Alarm, ()>,
    /// The monitor's heartbeat in.
    pub heartbeats: Subscriber<IpcService, Heartbeat, ()>,
    /// Operator commands in, replies out.
    pub control: Server<IpcService, ControlRequest, (), ControlReply, ()>,
}

impl ControllerPorts {
    /// Opens every service; refuses to start if another live controller publishes commands on
    /// the same prefix.
    pub fn open(config: &SabirConfig) -> Result<Self, DaemonError> {
        let (prefix, settings) = (&config.prefix, &config.ipc);
        let node = ipc::create_node_with("controller", settings)?;
        let port = |port: &'static str, topic: Topic| {
            let service = prefix.name(topic);
            move |e: &dyn std::fmt::Display| IpcError::Port {
                port,
                service: service.clone(),
                detail: e.to_string(),
            }
        };
        let command_service =
            ipc::open_topic::<MotorCommand>(&node, prefix, Topic::Command, settings)?;
        let commands = ipc::create_sole_publisher(&command_service, prefix, Topic::Command)?;
        let software_service =
            ipc::open_topic::<SoftwareSample>(&node, prefix, Topic::Software, settings)?;
        let software = ipc::create_sole_publisher(&software_service, prefix, Topic::Software)?;
        let plan_service = ipc::open_topic::<PlannedMotion>(&node, prefix, Topic::Plan, settings)?;
        let plans = ipc::create_sole_publisher(&plan_service, prefix, Topic::Plan)?;
        let hardware = ipc::open_topic::<HardwareSample>(&node, prefix, Topic::Hardware, settings)?
            .subscriber_builder()
            .create()
            .map_err(|e| port("subscriber", Topic::Hardware)(&e))?;
        let hardware_ready = ipc::open_event(&node, prefix, Topic::Hardware, settings)?
            .listener_builder()
            .create()
            .map_err(|e| port("listener", Topic::Hardware)(&e))?;
        let command_ready = ipc::create_sole_notifier(
            &ipc::open_event(&node, prefix, Topic::Command, settings)?,
            prefix,
            Topic::Command,
        )?;
        let software_ready = ipc::create_sole_notifier(
            &ipc::open_event(&node, prefix, Topic::Software, settings)?,
            prefix,
            Topic::Software,
        )?;
        let alarms = ipc::open_topic::<Alarm>(&node, prefix, Topic::Alarm, settings)?
            .subscriber_builder()
            .create()
            .map_err(|e| port("subscriber", Topic::Alarm)(&e))?;
        let heartbeats =
            ipc::open_topic::<Heartbeat>(&node, prefix, Topic::MonitorHeartbeat, settings)?
                .subscriber_builder()
                .create()
                .map_err(|e| port("subscriber", Topic::MonitorHeartbeat)(&e))?;
        let control = ipc::open_control_service(&node, prefix, settings)?
            .server_builder()
            .create()
            .map_err(|e| port("server", Topic::Control)(&e))?;
        Ok(Self {
            node,
            hardware,
            hardware_ready,
            commands,
            command_ready,
            software,
            software_ready,
            plans,
            alarms,
            heartbeats,
            control,
        })
    }
}
