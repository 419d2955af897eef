//! The monitor's loop: it sleeps on the software event, joins each software sample with the
//! hardware sample of the same tick (what it takes: `intake.rs`), scores it, and publishes alarms
//! at once; heartbeats and status go out on their own periods. No sample for `stale-input-ms` of
//! the monitor's own awake time raises a stale-input alarm (`stale_watch.rs`); dead peers are
//! cleaned up then. The heartbeat says whether the monitor is armed: not while input is stale,
//! it is overloaded, or it is fed samples its model does not describe; the delegator's dead-man
//! then stops motion. After start-up the
//! loop allocates nothing and logs nothing per tick.

use std::time::Duration;

use sabir_config::SabirConfig;
use sabir_protocol::ipc;
use sabir_protocol::runtime::StopFlag;
use sabir_protocol::schema::STATE_LEN;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::*;
use tracing::{info, warn};

use super::alarm_stream::AlarmStream;
use super::heartbeat::Heartbeats;
use super::intake::Intake;
use super::loaded_model::LoadedModel;
use super::ports::MonitorPorts;
use super::predictor_worker::spawn_predictor;
use super::stale_watch::StaleWatch;
use super::status::StatusView;
pub use super::summary::RunSummary;
use super::{DaemonError, runtime};
use crate::analysis::Analysis;
use crate::histogram::Histogram;
use crate::mailbox::Mailbox;
use crate::pass_profile::PassProfile;
use crate::phase_costs::PhaseCosts;
use crate::predictor::{Prediction, Predictor};
use crate::recorder::{IncidentContext, IncidentSnapshot, spawn_writer};
use crate::sabir_schema::join;
use crate::scorer::AlarmEvent;
use crate::scorer::PredictionInput;
use crate::session_record::{SessionContext, SessionRecorder};

/// Runs the monitor with `model` until `stop` is set.
pub fn run(
    config: &SabirConfig,
    config_text: &str,
    loaded: LoadedModel,
    stop: &StopFlag,
) -> Result<RunSummary, DaemonError> {
    let LoadedModel {
        model,
        path: model_path,
        identity: model_identity,
        hash: model_hash,
    } = loaded;
    let model_identity = model_identity.as_str();
    let m = &config.monitor;
    let period_ns = config.clock.period_ns;
    let started_ns = monotonic_ns();
    // Armed or refused first: a monitor that cannot raise an alarm starts no thread and
    // creates no file or directory.
    let schema = model.schema.clone();
    let rollout_model = m.prediction_horizon_ticks.map(|k| (model.clone(), k));
    let mut analysis = Analysis::new(model, m, period_ns, started_ns, m.incident_dir.is_some())?;
    if analysis.scorer().model().envelope.is_none() {
        warn!(
            "task parameters unchecked: the model has no training envelope (a format-4 file); retrain with `models train` to check them"
        );
    }
    if m.lookahead_prediction && !analysis.predicts() {
        warn!(
            "prediction off: the model has no lookahead predictor (trained from recordings, which hold no plans)"
        );
    }
    // Then the key: without it nothing the monitor says would be believed.
    let key = auth::StreamKey::from_config(config.security.key_file.as_deref())?;
    let boot_nonce = auth::boot_nonce()?;
    let mut session = match &m.record_dir {
        Some(dir) => Some(SessionRecorder::start(
            dir,
            SessionContext {
                schema: schema.clone(),
                period_ns,
                model: model_identity.to_owned(),
                model_path,
                config: config_text.to_owned(),
            },
        )?),
        None => None,
    };
    if let Some(s) = &session {
        info!(path = %s.path().display(), "recording the session");
    }
    let incidents = m.incident_dir.as_ref().map(|dir| {
        spawn_writer(IncidentContext {
            dir: dir.clone(),
            schema,
            period_ns,
            model: model_identity.to_owned(),
            config: config_text.to_owned(),
        })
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
        threshold = analysis.scorer().threshold(),
        model = analysis.scorer().model().kind.name(),
        detection = analysis.scorer().detectors().join(", "),
        "monitor ready: watching {} and {}",
        prefix.name(Topic::Hardware),
        prefix.name(Topic::Software)
    );

    sabir_protocol::service::apply_realtime_settings();
    let mut service = sabir_protocol::service::ServiceNotifier::from_env();
    service.ready("monitor: scoring");
    let mut state = [0.0; STATE_LEN];
    let mut hist = Histogram::default();
    let mut phases = PhaseCosts::default();
    let mut summary = RunSummary::default();
    let mut stale = StaleWatch::new(m.stale_input_ns, monotonic_ns());
    let mut next_status = 0u64;
    let mut next_service_line = 0u64;
    let mut service_line = String::with_capacity(256);
    let mut newest_tick = 0u64;
    // A plan taken but not yet recorded: it is recorded at the first sample it applies to.
    let mut plan_to_record: Option<PlannedMotion> = None;
    let mut last_prediction: Option<(u64, Prediction)> = None;
    // The threshold of the horizon the lookahead last reported.
    let mut foresight_threshold: Option<f64> = None;
    let mut last_result_ns = 0u64;
    let mut refresh_s = f64::NAN;
    let mut latency_ns = 0u64;
    let mut foreign_total = 0u64;
    let mut foreign_seen_ns = 0u64;
    let mut intake = Intake::new(m.stale_input_ns);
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
        intake.begin_pass();
        intake.drain_hardware(&ports)?;
        if let Some(p) = intake.take_plans(&ports)? {
            analysis.set_plan(p);
            plan_to_record = Some(p);
        }
        while let Some(s) = ports
            .software
            .receive()
            .map_err(runtime("receiving software samples"))?
        {
            if !intake.admit_software(s.origin(), &s.header) {
                continue;
            }
            let tick = s.header.tick;
            let Some(hw) = intake.hardware_of(&ports, tick)? else {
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
            if let (Some(rec), Some(p)) = (session.as_mut(), plan_to_record.take()) {
                rec.plan(tick, &p);
            }
            // A late command: the plant held an earlier one, which the state does not hold.
            let held = hw.applied_command_tick != NO_COMMAND
                && hw.applied_command_tick.wrapping_add(1) != tick;
            if held {
                summary.held_commands += 1;
                analysis.note_held_command();
                if let Some(rec) = session.as_mut() {
                    rec.held_command(tick);
                }
            }
            let step = analysis.step(tick, &state);
            let t_scored = monotonic_ns();
            // An invalid sample (garbage values, a tick that goes back or jumps) is recorded and
            // alarmed, but it is not input: it neither advances the clock nor counts as fresh.
            if step.accepted {
                newest_tick = tick;
            }
            for e in step.alarms.iter().flatten() {
                publish(e, &mut summary)?;
            }
            let t_published = monotonic_ns();
            if let Some(rec) = session.as_mut() {
                rec.record(
                    tick,
                    &state,
                    step.nll.unwrap_or(f64::NAN),
                    step.smoothed,
                    analysis.scorer().per_variable(),
                );
                for e in step.alarms.iter().flatten() {
                    rec.alarm(e);
                }
            }
            if let (Some(snap), Some((tx, _))) = (step.incident, incidents.as_ref()) {
                hand_off(snap, tx);
            }
            if !step.accepted {
                continue;
            }
            if let Some((p, threshold)) = step.prediction {
                last_prediction = Some((tick, p));
                foresight_threshold = Some(threshold);
                refresh_s = crate::tip_lookahead::POINT_STRIDE as f64 * period_ns as f64 * 1e-9;
            }
            if let (Some((tx, _, _)), Some(pl)) = (&predictor, analysis.plan())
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
            stale.fresh();
        }
        pass.inputs_done();
        let (refused, foreign) = (intake.refused, intake.foreign);
        if refused > 0 {
            if refused_total == 0 {
                warn!(
                    "input refused: a sample from a publisher that is not the topic's writer, hardware values that are not finite, or a hardware tick that goes back or jumps"
                );
            }
            refused_total += refused;
            if let Some(e) = analysis.scorer_mut().invalid_input(refused) {
                record_alarm(&mut session, &e);
                publish(&e, &mut summary)?;
            }
        }
        // Samples of another protocol version or kind: a peer this model does not describe.
        if foreign > 0 {
            foreign_total += foreign;
            foreign_seen_ns = monotonic_ns();
        }
        let mismatched = foreign_seen_ns > 0 && monotonic_ns() - foreign_seen_ns < m.stale_input_ns;
        if let Some(e) = analysis.scorer_mut().condition(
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
            record_alarm(&mut session, &e);
            publish(&e, &mut summary)?;
        }
        // Overload: samples scored long after they were published.
        if let Some(e) = analysis.scorer_mut().condition(
            AlarmKind::MonitorOverload,
            latency_ns > m.overload_ns,
            newest_tick,
            latency_ns as f64 * 1e-6,
            m.overload_ns as f64 * 1e-6,
        ) {
            record_alarm(&mut session, &e);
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
                if analysis.predicts() {
                    continue;
                }
                last_prediction = Some((tick, p));
                if m.prediction_threshold.is_some()
                    && let Some(e) = analysis.scorer_mut().prediction(&PredictionInput {
                        tick,
                        score: p.score,
                        threshold: prediction_threshold,
                        horizon_ticks,
                        lead_ticks: p.first_exceeding_step,
                        severity: m.prediction_severity,
                        contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
                        contributor_count: 0,
                        predicted_deviation_mm: f64::NAN,
                    })
                {
                    record_alarm(&mut session, &e);
                    publish(&e, &mut summary)?;
                }
            }
        }
        let now = monotonic_ns();
        if let Some(event) = stale.end_pass(now, newest_tick) {
            record_alarm(&mut session, &event);
            publish(&event, &mut summary)?;
            if event.state == AlarmState::Raised {
                ports.node.try_cleanup_dead_nodes();
                // No more ticks will close the incident: write what the recorder holds now.
                if let (Some(snap), Some((tx, _))) =
                    (analysis.incident_now(&event), incidents.as_ref())
                {
                    hand_off(snap, tx);
                }
            }
        }
        if heartbeats.due(now) {
            // Armed: able to raise every alarm. Not before it has scored a joined sample (a
            // monitor that never sees input cannot vouch for anything), not while input is
            // stale, while overloaded or while fed samples the model does not describe (the
            // scorer's latches say so).
            let unarmed_bits =
                (1 << AlarmKind::MonitorOverload as u32) | (1 << AlarmKind::ModelMismatch as u32);
            let armed = stale.seen_input()
                && !stale.is_stale()
                && analysis.scorer().active_bits() & unarmed_bits == 0;
            heartbeats.send(now, newest_tick, armed)?;
        }
        if now >= next_status {
            next_status = now + m.status_period_ns;
            let sample = StatusView {
                now,
                started_ns,
                newest_tick,
                period_ns,
                scorer: analysis.scorer(),
                stale: stale.is_stale(),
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
            // The same in one line for `systemctl status`, every two seconds (one datagram,
            // like the watchdog's).
            if service.under_systemd() && now >= next_service_line {
                next_service_line = now + super::status::SERVICE_LINE_PERIOD_NS;
                super::status::service_line(&sample, &mut service_line);
                service.status(&service_line);
            }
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
    if let Some((tx, handle)) = incidents {
        if let Some(snap) = analysis.finish() {
            hand_off(snap, &tx);
        }
        tx.close();
        let _ = handle.join();
    }
    if let Some(rec) = session
        && let Err(e) = rec.finish()
    {
        warn!("the session recording is incomplete: {e}");
    }
    let c = analysis.scorer().counters();
    info!(
        scored = summary.scored,
        alarms = summary.alarms,
        held_commands = summary.held_commands,
        lost = c.lost,
        invalid = c.invalid,
        p50_us = hist.quantile_ns(0.5) / 1000,
        p99_us = hist.quantile_ns(0.99) / 1000,
        "monitor stopped"
    );
    phases.log();
    Ok(summary)
}

/// Adds an alarm the daemon decided outside the scoring path to the session recording.
fn record_alarm(session: &mut Option<SessionRecorder>, alarm: &AlarmEvent) {
    if let Some(rec) = session.as_mut() {
        rec.alarm(alarm);
    }
}
