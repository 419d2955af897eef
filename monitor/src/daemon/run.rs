//! The monitor's loop: it sleeps on the software event, joins each software sample with the
//! hardware sample of the same tick, scores it, and publishes alarms at once; heartbeats and
//! status go out on their own periods. No sample for `stale-input-ms` of the monitor's own awake
//! time raises a stale-input alarm (a monitor that was itself descheduled finds its samples
//! queued when it wakes: that is not stale input); dead peers are cleaned up. The heartbeat says
//! whether the monitor is armed: not while input is stale, it is overloaded, or it is fed samples
//! its model does not describe; the delegator's dead-man then stops motion. After start-up the
//! loop allocates nothing and logs nothing per tick.

use std::time::Duration;

use models::DbnModel;
use sabir_config::SabirConfig;
use sabir_protocol::ipc;
use sabir_protocol::runtime::StopFlag;
use sabir_protocol::schema::STATE_LEN;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::*;
use tracing::{info, warn};

use super::alarm_stream::AlarmStream;
use super::heartbeat::Heartbeats;
use super::ports::MonitorPorts;
use super::predictor_worker::spawn_predictor;
use super::status::StatusView;
pub use super::summary::RunSummary;
use super::{DaemonError, runtime};
use crate::foresight::Foresight;
use crate::histogram::Histogram;
use crate::mailbox::Mailbox;
use crate::pass_profile::PassProfile;
use crate::phase_costs::PhaseCosts;
use crate::predictor::{Prediction, Predictor};
use crate::recorder::{FlightRecorder, IncidentContext, IncidentSnapshot, spawn_writer};
use crate::sabir_schema::join;
use crate::scorer::PredictionInput;
use crate::scorer::{AlarmEvent, Scorer};
use crate::tip_lookahead::POINT_STRIDE;

/// Hardware samples kept while waiting for their software sample. As deep as the subscriber
/// buffer: the loop drains every queued hardware sample before the software ones, so after a
/// stall of N ticks the ring must still hold the first of them (with 64 slots a 10-minute soak
/// under load lost 18 samples this way).
const HW_RING: usize = MAX_TICK_STEP as usize;

/// The most one pass of the loop adds to the time without input. A pass waits at most 1 ms for
/// samples; a longer pass means the monitor itself was not running, and what it did not watch
/// it cannot call stale (its samples are queued and scored when it wakes).
const AWAKE_STEP_CAP_NS: u64 = 2_000_000;

/// Runs the monitor with `model` until `stop` is set.
pub fn run(
    config: &SabirConfig,
    config_text: &str,
    model: DbnModel,
    model_identity: &str,
    model_hash: u64,
    stop: &StopFlag,
) -> Result<RunSummary, DaemonError> {
    let m = &config.monitor;
    let period_ns = config.clock.period_ns;
    let started_ns = monotonic_ns();
    // Armed or refused first: a monitor that cannot raise an alarm starts no thread and
    // creates no file or directory.
    let schema = model.schema.clone();
    let rollout_model = m.prediction_horizon_ticks.map(|k| (model.clone(), k));
    let foresight = if m.lookahead_prediction {
        Foresight::of_model(&model)
    } else {
        Ok(None)
    };
    // Detection's refusals first (an uncalibrated model says so), then prediction's.
    let mut scorer = Scorer::new(model, m, period_ns, started_ns)?;
    let mut foresight = foresight?;
    if m.lookahead_prediction && foresight.is_none() {
        warn!(
            "prediction off: the model has no lookahead predictor (trained from recordings, which hold no plans)"
        );
    }
    // Then the key: without it nothing the monitor says would be believed.
    let key = auth::StreamKey::from_config(config.security.key_file.as_deref())?;
    let boot_nonce = auth::boot_nonce()?;
    let mut incidents = m.incident_dir.as_ref().map(|dir| {
        (
            FlightRecorder::new(STATE_LEN, m.recorder_ticks, m.incident_post_ticks),
            spawn_writer(IncidentContext {
                dir: dir.clone(),
                schema,
                period_ns,
                model: model_identity.to_owned(),
                config: config_text.to_owned(),
            }),
        )
    });
    let hand_off = |snap: IncidentSnapshot, tx: &Mailbox<IncidentSnapshot>| {
        if tx.try_put(snap).is_err() {
            warn!("incident writer busy: an incident file was dropped");
        }
    };
    let prediction_threshold = m.prediction_threshold.unwrap_or(f64::INFINITY);
    let horizon_ticks = m.prediction_horizon_ticks.unwrap_or(0);
    let predictor = rollout_model
        .map(|(model, k)| spawn_predictor(Predictor::new(model, k), prediction_threshold));
    let prefix = &config.prefix;
    let ports = MonitorPorts::open(config)?;
    info!(
        prefix = %prefix,
        threshold = scorer.threshold(),
        model = scorer.model().kind.name(),
        "monitor ready: watching {} and {}",
        prefix.name(Topic::Hardware),
        prefix.name(Topic::Software)
    );

    sabir_protocol::service::apply_realtime_settings();
    let mut service = sabir_protocol::service::ServiceNotifier::from_env();
    service.ready("monitor: scoring");
    let mut hw_ring: Vec<Option<HardwareSample>> = vec![None; HW_RING];
    let mut state = [0.0; STATE_LEN];
    let mut hist = Histogram::default();
    let mut phases = PhaseCosts::default();
    let mut summary = RunSummary::default();
    // Time the monitor was awake and found no new sample (see AWAKE_STEP_CAP_NS).
    let mut quiet_ns = 0u64;
    let mut last_pass_ns = monotonic_ns();
    let mut seen_input = false;
    // The latched stale-input alarm: its id and onset tick.
    let mut stale: Option<(u64, u64)> = None;
    let mut next_status = 0u64;
    let mut newest_tick = 0u64;
    let mut plan: Option<PlannedMotion> = None;
    let mut last_prediction: Option<(u64, Prediction)> = None;
    // The threshold of the horizon the lookahead last reported.
    let mut foresight_threshold: Option<f64> = None;
    let mut last_result_ns = 0u64;
    let mut refresh_s = f64::NAN;
    let mut latency_ns = 0u64;
    let mut foreign_total = 0u64;
    let mut foreign_seen_ns = 0u64;
    // The writers of the three input topics. The plant is never handed over (a restarted plant
    // starts its clock again: restart the monitor with it); a restarted controller continues
    // the plant's ticks and is accepted once the old one has been silent for the stale-input
    // time, by when stale input has been alarmed and motion halted.
    let mut hardware_source = ipc::SoleSource::strict();
    let mut software_source = ipc::SoleSource::with_handover(m.stale_input_ns);
    let mut plan_source = ipc::SoleSource::with_handover(m.stale_input_ns);
    let mut newest_hardware_tick: Option<u64> = None;
    let mut refused_total = 0u64;
    let mut alarm_stream = AlarmStream::new(&ports, &key, boot_nonce, period_ns);
    let mut heartbeats =
        Heartbeats::new(&ports, &key, boot_nonce, period_ns, m.heartbeat_period_ns);
    let mut publish = |e: &AlarmEvent, summary: &mut RunSummary| alarm_stream.publish(e, summary);
    while !stop.is_set() {
        let mut pass = PassProfile::begin();
        // The loop runs: tell the watchdog (a hung loop stops feeding it).
        service.feed();
        ipc::wait_for_events(&ports.software_ready, Duration::from_millis(1))
            .map_err(runtime("waiting for samples"))?;
        pass.waited();
        let mut first_of_pass = true;
        let mut foreign = 0u64;
        // Inputs refused before they could be joined: from a publisher that is not the topic's
        // writer, or hardware ticks that go back or jump (never adopted as the clock).
        let mut refused = 0u64;
        // Every queued hardware sample into the ring (also called again below: a software sample
        // can arrive while this loop runs, after its hardware sample was queued but not taken).
        let mut drain_hardware = |ring: &mut Vec<Option<HardwareSample>>,
                                  foreign: &mut u64,
                                  refused: &mut u64|
         -> Result<(), DaemonError> {
            while let Some(h) = ports
                .hardware
                .receive()
                .map_err(runtime("receiving hardware samples"))?
            {
                if hardware_source.admit(h.origin(), monotonic_ns()) != ipc::Admission::Writer {
                    *refused += 1;
                    continue;
                }
                if h.header.check(PayloadKind::Hardware).is_err() {
                    *foreign += 1;
                    continue;
                }
                // Garbage values are refused here, not at the join: the controller does not
                // answer such a sample, so no software sample of its tick ever comes to join.
                let garbage = h
                    .joint_position
                    .iter()
                    .chain(&h.joint_speed)
                    .chain(&h.motor_torque)
                    .any(|v| !v.is_finite() || v.abs() > crate::scorer::ABSURD);
                if garbage {
                    *refused += 1;
                    continue;
                }
                let tick = h.header.tick;
                match newest_hardware_tick {
                    // A lockstep plant repeats an unanswered sample.
                    Some(t) if tick == t => continue,
                    Some(t) if tick < t || tick - t > MAX_TICK_STEP => {
                        *refused += 1;
                        continue;
                    }
                    _ => newest_hardware_tick = Some(tick),
                }
                ring[(tick % HW_RING as u64) as usize] = Some(*h);
            }
            Ok(())
        };
        drain_hardware(&mut hw_ring, &mut foreign, &mut refused)?;
        while let Some(p) = ports.plans.receive().map_err(runtime("receiving plans"))? {
            if plan_source.admit(p.origin(), monotonic_ns()) == ipc::Admission::Foreign {
                refused += 1;
                continue;
            }
            if p.header.check(PayloadKind::Plan).is_ok() {
                plan = Some(*p);
            }
        }
        while let Some(s) = ports
            .software
            .receive()
            .map_err(runtime("receiving software samples"))?
        {
            match software_source.admit(s.origin(), monotonic_ns()) {
                ipc::Admission::Writer => {}
                ipc::Admission::Handover => {
                    info!("a new controller publishes the software samples (after stale input)")
                }
                ipc::Admission::Foreign => {
                    refused += 1;
                    continue;
                }
            }
            if s.header.check(PayloadKind::Software).is_err() {
                foreign += 1;
                continue;
            }
            let tick = s.header.tick;
            let slot = (tick % HW_RING as u64) as usize;
            if hw_ring[slot].is_none_or(|h| h.header.tick != tick) {
                drain_hardware(&mut hw_ring, &mut foreign, &mut refused)?;
            }
            let Some(hw) = hw_ring[slot].filter(|h| h.header.tick == tick) else {
                continue;
            };
            let t0 = monotonic_ns();
            if first_of_pass {
                first_of_pass = false;
                phases
                    .wake
                    .record(pass.woke_ns().saturating_sub(s.header.mono_ns));
            }
            join(&hw, &s, &mut state);
            let t_joined = monotonic_ns();
            let r = scorer.process(tick, &state);
            let t_scored = monotonic_ns();
            // An invalid sample (garbage values, a tick that goes back or jumps) is recorded and
            // alarmed, but it is not input: it neither advances the clock nor counts as fresh.
            let accepted = scorer.last_tick() == Some(tick);
            if accepted {
                newest_tick = tick;
            }
            for e in r.alarms.iter().flatten() {
                publish(e, &mut summary)?;
            }
            let t_published = monotonic_ns();
            if let Some((rec, (tx, _))) = incidents.as_mut() {
                rec.record(
                    tick,
                    &state,
                    r.nll.unwrap_or(f64::NAN),
                    r.smoothed,
                    scorer.per_variable(),
                );
                for e in r.alarms.iter().flatten() {
                    if e.state == AlarmState::Raised {
                        rec.alarm(e);
                    }
                }
                if let Some(snap) = rec.due(newest_tick) {
                    hand_off(snap, tx);
                }
            }
            if !accepted {
                continue;
            }
            if let (Some(f), Some(pl)) = (&mut foresight, &plan)
                && tick.is_multiple_of(POINT_STRIDE as u64)
            {
                let point = f.point(tick, &state, pl, m.prediction_severity);
                last_prediction = point.prediction.map(|p| (tick, p));
                if point.prediction.is_some() {
                    foresight_threshold = Some(point.input.threshold);
                    refresh_s = POINT_STRIDE as f64 * period_ns as f64 * 1e-9;
                }
                if let Some(e) = scorer.prediction(&point.input) {
                    if e.state == AlarmState::Raised {
                        warn!(
                            tick,
                            horizon_ticks = point.input.horizon_ticks,
                            predicted_deviation_mm = point.predicted_deviation_mm,
                            "prediction: the tip is predicted to leave its planned path"
                        );
                        // An incident file, as for every raised alarm.
                        if let Some((rec, _)) = incidents.as_mut() {
                            rec.alarm(&e);
                        }
                    }
                    publish(&e, &mut summary)?;
                }
            }
            if let (Some((tx, _, _)), Some(pl)) = (&predictor, &plan)
                && tick.is_multiple_of(m.prediction_every_ticks)
            {
                // Never wait: a busy worker just skips this rollout.
                let _ = tx.try_put((tick, state, *pl));
            }
            let done = monotonic_ns();
            phases.join.record(t_joined - t0);
            phases.score.record(t_scored - t_joined);
            phases.alarms.record(t_published - t_scored);
            phases.hand_offs.record(done - t_published);
            hist.record(done - t0);
            pass.scored(done - t0);
            latency_ns = done.saturating_sub(s.header.mono_ns);
            summary.scored += 1;
            quiet_ns = 0;
            seen_input = true;
        }
        pass.inputs_done();
        if refused > 0 {
            if refused_total == 0 {
                warn!(
                    "input refused: a sample from a publisher that is not the topic's writer, hardware values that are not finite, or a hardware tick that goes back or jumps"
                );
            }
            refused_total += refused;
            if let Some(e) = scorer.invalid_input(refused) {
                publish(&e, &mut summary)?;
            }
        }
        // Samples of another protocol version or kind: a peer this model does not describe.
        if foreign > 0 {
            foreign_total += foreign;
            foreign_seen_ns = monotonic_ns();
        }
        let mismatched = foreign_seen_ns > 0 && monotonic_ns() - foreign_seen_ns < m.stale_input_ns;
        if let Some(e) = scorer.condition(
            AlarmKind::ModelMismatch,
            mismatched,
            newest_tick,
            foreign_total as f64,
            0.0,
        ) {
            if e.state == AlarmState::Raised {
                warn!(
                    samples = foreign_total,
                    "samples of another protocol version or kind: the model does not describe them"
                );
            }
            publish(&e, &mut summary)?;
        }
        // Overload: samples scored long after they were published.
        if let Some(e) = scorer.condition(
            AlarmKind::MonitorOverload,
            latency_ns > m.overload_ns,
            newest_tick,
            latency_ns as f64 * 1e-6,
            m.overload_ns as f64 * 1e-6,
        ) {
            publish(&e, &mut summary)?;
        }
        if let Some((_, rx, _)) = &predictor {
            while let Some((tick, p, _took)) = rx.try_take() {
                let now = monotonic_ns();
                if last_result_ns > 0 {
                    refresh_s = (now - last_result_ns) as f64 * 1e-9;
                }
                last_result_ns = now;
                // With the lookahead on, rollouts are reported in the log only: one predictor
                // owns the prediction alarm.
                if foresight.is_some() {
                    continue;
                }
                last_prediction = Some((tick, p));
                if m.prediction_threshold.is_some()
                    && let Some(e) = scorer.prediction(&PredictionInput {
                        tick,
                        score: p.score,
                        threshold: prediction_threshold,
                        horizon_ticks,
                        lead_ticks: p.first_exceeding_step,
                        severity: m.prediction_severity,
                        contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
                        contributor_count: 0,
                    })
                {
                    publish(&e, &mut summary)?;
                }
            }
        }
        let now = monotonic_ns();
        // Stale input: a dead or stalled plant or controller, judged over the time this loop was
        // awake to see samples (a pass that scored one reset `quiet_ns` above).
        quiet_ns += (now - last_pass_ns).min(AWAKE_STEP_CAP_NS);
        last_pass_ns = now;
        let is_stale = seen_input && quiet_ns > m.stale_input_ns;
        match (is_stale, stale) {
            (true, None) => {
                let id = now;
                stale = Some((id, newest_tick));
                warn!(
                    awake_ms = quiet_ns / 1_000_000,
                    "input stale: no joined sample"
                );
                ports.node.try_cleanup_dead_nodes();
                let event = AlarmEvent {
                    alarm_id: id,
                    kind: AlarmKind::StaleInput,
                    severity: Severity::Critical,
                    state: AlarmState::Raised,
                    tick: newest_tick,
                    onset_tick: newest_tick,
                    score: (quiet_ns / 1_000_000) as f64,
                    threshold: (m.stale_input_ns / 1_000_000) as f64,
                    contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
                    contributor_count: 0,
                    horizon_ticks: 0,
                    lead_time_s: f64::NAN,
                };
                publish(&event, &mut summary)?;
                // No more ticks will close the incident: write what the recorder holds now.
                if let Some((rec, (tx, _))) = incidents.as_mut() {
                    rec.alarm(&event);
                    if let Some(snap) = rec.due(u64::MAX) {
                        hand_off(snap, tx);
                    }
                }
            }
            (false, Some((id, onset_tick))) => {
                stale = None;
                info!("input fresh again");
                publish(
                    &AlarmEvent {
                        alarm_id: id,
                        kind: AlarmKind::StaleInput,
                        severity: Severity::Critical,
                        state: AlarmState::Cleared,
                        tick: newest_tick,
                        onset_tick,
                        score: 0.0,
                        threshold: (m.stale_input_ns / 1_000_000) as f64,
                        contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
                        contributor_count: 0,
                        horizon_ticks: 0,
                        lead_time_s: f64::NAN,
                    },
                    &mut summary,
                )?;
            }
            _ => {}
        }
        if heartbeats.due(now) {
            // Armed: able to raise every alarm. Not before it has scored a joined sample (a
            // monitor that never sees input cannot vouch for anything), not while input is
            // stale, while overloaded or while fed samples the model does not describe (the
            // scorer's latches say so).
            let unarmed_bits =
                (1 << AlarmKind::MonitorOverload as u32) | (1 << AlarmKind::ModelMismatch as u32);
            let armed = seen_input && stale.is_none() && scorer.active_bits() & unarmed_bits == 0;
            heartbeats.send(now, newest_tick, armed)?;
        }
        if now >= next_status {
            next_status = now + m.status_period_ns;
            let sample = StatusView {
                now,
                started_ns,
                newest_tick,
                period_ns,
                scorer: &scorer,
                stale: stale.is_some(),
                model_hash,
                prediction: last_prediction.as_ref().map(|(_, p)| p),
                prediction_threshold: foresight_threshold.or(m.prediction_threshold),
                refresh_s,
                processing: &hist,
                latency_ns,
            }
            .sample();
            ports
                .status
                .send_copy(sample)
                .map_err(runtime("publishing status"))?;
        }
        if !first_of_pass {
            phases.rest.record(monotonic_ns() - pass.inputs_done_ns());
        }
        // Rare (a pass over five heartbeat periods): which part of the pass held it.
        if let Some(slow) = pass.finish(5 * m.heartbeat_period_ns) {
            warn!(
                total_ms = slow.total_ns / 1_000_000,
                cpu_ms = slow.cpu_ns / 1_000_000,
                waited_ms = slow.waited_ns / 1_000_000,
                inputs_ms = slow.inputs_ns / 1_000_000,
                scoring_ms = slow.scoring_ns / 1_000_000,
                scored = slow.scored,
                rest_ms = slow.rest_ns / 1_000_000,
                "slow pass of the monitor's loop"
            );
        }
    }
    service.stopping();
    if let Some((tx, _, handle)) = predictor {
        tx.close();
        let _ = handle.join();
    }
    if let Some((mut rec, (tx, handle))) = incidents {
        if let Some(snap) = rec.due(u64::MAX) {
            hand_off(snap, &tx);
        }
        tx.close();
        let _ = handle.join();
    }
    let c = scorer.counters();
    info!(
        scored = summary.scored,
        alarms = summary.alarms,
        lost = c.lost,
        invalid = c.invalid,
        p50_us = hist.quantile_ns(0.5) / 1000,
        p99_us = hist.quantile_ns(0.99) / 1000,
        "monitor stopped"
    );
    phases.log();
    Ok(summary)
}
