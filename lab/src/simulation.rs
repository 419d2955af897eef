//! Closed-loop simulation for data: plant and controller in one process, faster than real time,
//! for a batch of tasks with optional faults, returning (or streaming) per-tick hardware, software
//! and ground truth. Runs trajectories in parallel.
//!
//! Random biopsy tasks ([`random_insert_task`]) are drawn from documented distributions:
//! entry point on the gel block's front face with y and z uniform in ±5 mm (over the inner block),
//! axis yaw and pitch uniform in ±0.08 rad, depth uniform in [15, 18] mm past the surface (the
//! inner block's face is 10 mm deep and it punctures after about 3.5 mm of indentation, so the tip
//! ends 2-5 mm inside it, as the reference task asks).

use sabir_config::SabirConfig;
use sabir_protocol::{
    FaultRequest, MessageHeader, MotionKind, PayloadKind, PlannedMotion, SOFTWARE_SAMPLE_LEN,
};
use sim_plant::rng::Rng;
use sim_plant::{Plant, PlantError, PlantTruthState, SensorReading};

use controller::proxy::RobotProxy;
use controller::{
    Controller, ControllerError, DelegatorState, InsertTask, Refusal, SweepFault, Task,
};

use crate::in_process::InProcessProxy;
use crate::late_commands::LateCommands;

/// A plant fault to inject at a tick (the plant's own fault kinds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantFault {
    /// The request, as `sim-plant inject` would send it.
    pub request: FaultRequest,
}

impl PlantFault {
    /// An encoder failure (freeze) of `motor` at `onset_tick`.
    pub fn encoder(motor: u32, onset_tick: u64) -> Self {
        Self::new(
            sabir_protocol::FaultKind::EncoderFailure,
            motor,
            0,
            0.0,
            onset_tick,
            0,
        )
    }

    /// Any plant fault.
    pub fn new(
        kind: sabir_protocol::FaultKind,
        motor: u32,
        mode: u32,
        magnitude: f64,
        onset_tick: u64,
        duration_ticks: u64,
    ) -> Self {
        Self {
            request: FaultRequest {
                header: MessageHeader::new(PayloadKind::FaultRequest, 0, 0, 0),
                request_id: 0,
                onset_tick,
                duration_ticks,
                fault_kind: kind as u32,
                motor,
                mode,
                reserved: 0,
                magnitude,
            },
        }
    }
}

/// One closed-loop run to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The task.
    pub task: Task,
    /// Plant faults.
    pub plant_faults: Vec<PlantFault>,
    /// A sweep fault in the controller.
    pub sweep: Option<SweepFault>,
    /// Seed of the plant's sensor noise.
    pub seed: u64,
    /// Stop after this many ticks even if the task is not over.
    pub max_ticks: u64,
    /// Stop when this motion of the task ends (e.g. [`MotionKind::Hold`]), or at task end.
    pub stop_after: Option<MotionKind>,
    /// Ticks the controller idles at home before the task is submitted (recorded).
    pub idle_before: u64,
    /// Ticks it idles after the task ends (recorded; ignored with `stop_after`).
    pub idle_after: u64,
}

/// What one tick of a run looks like.
#[derive(Debug, Clone, Copy)]
pub struct TickRecord<'a> {
    /// The tick.
    pub tick: u64,
    /// The hardware reading the controller saw.
    pub hardware: &'a SensorReading,
    /// The controller's software state.
    pub software: &'a [f64; SOFTWARE_SAMPLE_LEN],
    /// Ground truth at the reading's tick.
    pub truth: &'a PlantTruthState,
    /// The motion the controller planned on this tick, if it started one (what the daemon
    /// publishes on the plan topic).
    pub new_plan: Option<PlannedMotion>,
    /// The tick of the command the plant applied over the step that led to this reading
    /// (`None` before the first): the tick before, unless that command was late.
    pub applied_command_tick: Option<u64>,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOutcome {
    /// Ticks simulated.
    pub ticks: u64,
    /// Whether the task (or the requested part of it) completed.
    pub completed: bool,
    /// Ground truth at the end.
    pub final_truth: PlantTruthState,
}

/// Why a run could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    /// The plant could not be built.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// The controller could not be built.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// The task was refused.
    #[error("the task was refused: {0}")]
    Refused(#[from] Refusal),
    /// A plant fault was refused.
    #[error("a plant fault was refused: {0:?}")]
    Fault(sabir_protocol::FaultStatus),
}

/// Runs one scenario, calling `on_tick` with every tick's data (before the tick's command is
/// applied, so hardware and software belong to the same tick).
pub fn run_scenario(
    config: &SabirConfig,
    scenario: &Scenario,
    on_tick: impl FnMut(&TickRecord<'_>),
) -> Result<RunOutcome, SimulationError> {
    run_scenario_with_late_commands(config, scenario, None, on_tick)
}

/// [`run_scenario`] with the controller's commands late on the ticks `late` says (the plant
/// holds the previous command, as the plant daemon does with a command that misses its tick).
pub fn run_scenario_with_late_commands(
    config: &SabirConfig,
    scenario: &Scenario,
    late: Option<&LateCommands>,
    mut on_tick: impl FnMut(&TickRecord<'_>),
) -> Result<RunOutcome, SimulationError> {
    let mut late = late.map(|l| l.clock(config.clock.period_ns));
    let mut plant_cfg = config.plant.clone();
    plant_cfg.seed = scenario.seed;
    let mut plant = Plant::new(&plant_cfg, config.clock.period_ns)?;
    for f in &scenario.plant_faults {
        plant.inject(&f.request).map_err(SimulationError::Fault)?;
    }
    let mut controller = Controller::at_home(config)?;
    controller.set_monitor_alive(true);
    if let Some(s) = scenario.sweep {
        controller.inject_sweep(s);
    }
    let mut proxy = InProcessProxy::new(plant);
    let mut completed = false;
    let mut ticks = 0;
    let mut seen_stop_phase = false;
    let mut submitted = false;
    let mut idle_left: Option<u64> = None;
    while ticks < scenario.max_ticks {
        if !submitted && ticks >= scenario.idle_before {
            controller.submit(&scenario.task)?;
            submitted = true;
        }
        let Ok(Some(hw)) = proxy.read() else {
            unreachable!("the in-process plant has a fresh reading after every command")
        };
        let out = controller.step(&hw, None);
        let phase = controller.status().phase;
        if let Some(stop) = scenario.stop_after {
            if phase == Some(stop) {
                seen_stop_phase = true;
            } else if seen_stop_phase {
                completed = true;
                break;
            }
        }
        if submitted && idle_left.is_none() && controller.status().state == DelegatorState::Idle {
            completed = true;
            idle_left = Some(scenario.idle_after);
        }
        if idle_left == Some(0) {
            break;
        }
        if let Some(n) = idle_left.as_mut() {
            *n -= 1;
        }
        let truth = proxy.truth();
        let new_plan = controller.take_plan();
        let applied_command_tick = proxy.applied_command_tick();
        on_tick(&TickRecord {
            tick: hw.tick,
            hardware: proxy.plant().reading(),
            software: controller.software(),
            truth: &truth,
            new_plan,
            applied_command_tick,
        });
        if late.as_mut().is_some_and(|l| l.next_is_late()) {
            proxy.make_next_late();
        }
        let Ok(()) = proxy.command(hw.tick, &out);
        ticks += 1;
    }
    Ok(RunOutcome {
        ticks,
        completed,
        final_truth: proxy.truth(),
    })
}

/// A random insert task (distributions in the module documentation).
pub fn random_insert_task(config: &SabirConfig, rng: &mut Rng) -> InsertTask {
    let face = config.plant.tissue.outer.min[0];
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    InsertTask {
        entry: [face, u(-5.0, 5.0), u(-5.0, 5.0)],
        yaw: u(-0.08, 0.08),
        pitch: u(-0.08, 0.08),
        depth: u(15.0, 18.0),
    }
}

/// Runs `scenarios` on `threads` worker threads; results in scenario order. `on_tick` is called
/// per scenario index (from worker threads).
pub fn run_batch<F>(
    config: &SabirConfig,
    scenarios: &[Scenario],
    threads: usize,
    on_tick: F,
) -> Vec<Result<RunOutcome, SimulationError>>
where
    F: Fn(usize, &TickRecord<'_>) + Sync,
{
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<std::sync::Mutex<Option<Result<RunOutcome, SimulationError>>>> = scenarios
        .iter()
        .map(|_| std::sync::Mutex::new(None))
        .collect();
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= scenarios.len() {
                        break;
                    }
                    let r = run_scenario(config, &scenarios[i], |rec| on_tick(i, rec));
                    *results[i].lock().expect("no panics while holding") = Some(r);
                }
            });
        }
    });
    results
        .into_iter()
        .map(|m| {
            m.into_inner()
                .expect("no poison")
                .expect("every scenario ran")
        })
        .collect()
}
