//! The services and ports of the plant process, opened once at start-up.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use sabir_config::SabirConfig;
use sabir_protocol::ipc::{self, IpcNode, IpcService};
use sabir_protocol::{FaultReply, FaultRequest, HardwareSample, MotorCommand, PlantTruth, Topic};

use super::DaemonError;

/// Everything the plant process talks through.
pub struct PlantPorts {
    /// Keeps the node (and so every port) alive.
    pub node: IpcNode,
    /// Hardware samples out (this process is their only publisher).
    pub hardware: Publisher<IpcService, HardwareSample, ()>,
    /// Wakes hardware subscribers.
    pub hardware_ready: Notifier<IpcService>,
    /// Ground truth out, for tests and evaluation tools.
    pub truth: Publisher<IpcService, PlantTruth, ()>,
    /// Motor commands in.
    pub commands: Subscriber<IpcService, MotorCommand, ()>,
    /// Woken when a command was sent.
    pub command_ready: Listener<IpcService>,
    /// Fault requests in, replies out.
    pub faults: Server<IpcService, FaultRequest, (), FaultReply, ()>,
}

impl PlantPorts {
    /// Opens every service of the plant; refuses to start if another live plant publishes
    /// hardware samples on the same prefix.
    pub fn open(config: &SabirConfig) -> Result<Self, DaemonError> {
        let (prefix, settings) = (&config.prefix, &config.ipc);
        let node = ipc::create_node_with("sim-plant", settings)?;
        let hardware_service =
            ipc::open_topic::<HardwareSample>(&node, prefix, Topic::Hardware, settings)?;
        let hardware = ipc::create_sole_publisher(&hardware_service, prefix, Topic::Hardware)?;
        let truth_service = ipc::open_topic::<PlantTruth>(&node, prefix, Topic::Truth, settings)?;
        let truth = ipc::create_sole_publisher(&truth_service, prefix, Topic::Truth)?;
        let port_error = |port: &'static str, topic: Topic| {
            let service = prefix.name(topic);
            move |e: &dyn std::fmt::Display| ipc::IpcError::Port {
                port,
                service: service.clone(),
                detail: e.to_string(),
            }
        };
        let hardware_ready = ipc::create_sole_notifier(
            &ipc::open_event(&node, prefix, Topic::Hardware, settings)?,
            prefix,
            Topic::Hardware,
        )?;
        let commands = ipc::open_topic::<MotorCommand>(&node, prefix, Topic::Command, settings)?
            .subscriber_builder()
            .create()
            .map_err(|e| port_error("subscriber", Topic::Command)(&e))?;
        let command_ready = ipc::open_event(&node, prefix, Topic::Command, settings)?
            .listener_builder()
            .create()
            .map_err(|e| port_error("listener", Topic::Command)(&e))?;
        let faults = ipc::open_fault_service(&node, prefix, settings)?
            .server_builder()
            .create()
            .map_err(|e| port_error("server", Topic::FaultInjection)(&e))?;
        Ok(Self {
            node,
            hardware,
            hardware_ready,
            truth,
            commands,
            command_ready,
            faults,
        })
    }
}
