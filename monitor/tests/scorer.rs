//! The scorer on a one-variable AR(1) model with known noise: the latched alarms give one
//! `Raised` per event, `Updated` on their period and `Cleared` after the quiet period; invalid
//! samples and backward ticks are refused without touching the smoothing window; lost ticks are
//! counted; the daemon's own conditions (model mismatch, overload) latch the same way; a scorer
//! that could not raise an alarm is never built.

use models::calibration::Calibration;
use models::{
    Dataset, DbnModel, Group, ModelKind, Schema, SearchSettings, Trajectory, VariableSpec,
};
use monitor::scorer::{Scorer, ScorerError};
use sabir_config::MonitorConfig;
use sabir_protocol::{AlarmKind, AlarmState, Cause, MotionKind, Severity, TICK_NS};

/// A small normal generator (the monitor links no simulator, not even in tests).
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// x_{t+1} = 0.9 x_t + N(0, 0.1²).
fn model() -> DbnModel {
    let schema = Schema::new(vec![VariableSpec {
        name: "x".into(),
        group: Group::Hardware,
        unit: "1".into(),
    }]);
    let mut data = Dataset::new(schema);
    let mut rng = Normal(0x9E37_79B9_7F4A_7C15);
    for _ in 0..20 {
        let mut t = Trajectory::new(1);
        let mut x = 0.0;
        for _ in 0..2000 {
            t.push(&[x]).unwrap();
            x = 0.9 * x + 0.1 * rng.normal();
        }
        data.trajectories.push(t);
    }
    let mut m = DbnModel::train(&data, ModelKind::Hs, &SearchSettings::default()).unwrap();
    m.tick_period_ns = TICK_NS;
    m.calibration = Some(Calibration {
        threshold: 5.0,
        beta: 0.01,
        bound_holds: false,
        window: 10,
        runs: 1,
        maxima: vec![5.0],
        source: "test".into(),
        tail: None,
    });
    m
}

fn config() -> MonitorConfig {
    let mut config = sabir_config::load_or_default(None).unwrap().config.monitor;
    config.window = 10;
    config.threshold = Some(5.0);
    config.alarm_update_ticks = 100;
    config.clear_after_ticks = 50;
    config
}

fn scorer() -> Scorer {
    Scorer::new(model(), &config(), TICK_NS, 1).unwrap()
}

#[test]
fn a_scorer_that_cannot_alarm_is_never_built() {
    // Not calibrated.
    let mut uncalibrated = model();
    uncalibrated.calibration = None;
    assert_eq!(
        Scorer::new(uncalibrated, &config(), TICK_NS, 1).unwrap_err(),
        ScorerError::NotCalibrated
    );
    // A non-finite threshold, from the configuration or from the model.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut c = config();
        c.threshold = Some(bad);
        assert!(matches!(
            Scorer::new(model(), &c, TICK_NS, 1).unwrap_err(),
            ScorerError::ThresholdNotFinite(_)
        ));
        let mut m = model();
        m.calibration.as_mut().unwrap().threshold = bad;
        let mut c = config();
        c.threshold = None;
        assert!(matches!(
            Scorer::new(m, &c, TICK_NS, 1).unwrap_err(),
            ScorerError::ThresholdNotFinite(_)
        ));
    }
    // Another smoothing window than the calibration's.
    let mut c = config();
    c.window = 50;
    assert_eq!(
        Scorer::new(model(), &c, TICK_NS, 1).unwrap_err(),
        ScorerError::WindowMismatch {
            configured: 50,
            calibrated: 10
        }
    );
    // Another tick period than the training data's.
    assert_eq!(
        Scorer::new(model(), &config(), 2 * TICK_NS, 1).unwrap_err(),
        ScorerError::PeriodMismatch {
            configured_ns: 2 * TICK_NS,
            trained_ns: TICK_NS
        }
    );
}

#[test]
fn one_event_gives_one_raised_alarm_with_updates_then_a_clear() {
    let mut s = scorer();
    let mut events = Vec::new();
    let mut x = 0.0;
    for tick in 0..1000u64 {
        // Normal until tick 300, then jumps of 1.0 (10 σ) every tick until 500, then normal.
        x = if (300..500).contains(&tick) {
            if tick % 2 == 0 { 1.0 } else { -1.0 }
        } else {
            0.9 * x
        };
        let r = s.process(tick, &[x]);
        events.extend(r.alarms.iter().flatten().copied());
    }
    let detections: Vec<_> = events
        .iter()
        .filter(|e| e.kind == AlarmKind::Detection)
        .collect();
    assert_eq!(detections[0].state, AlarmState::Raised);
    assert!(
        (300..312).contains(&detections[0].tick),
        "{:?}",
        detections[0]
    );
    assert_eq!(detections[0].contributors[0].0, 0, "explained by x");
    // Updates and the clear repeat the explanation of the raise (what crossed the threshold).
    assert!(
        detections
            .iter()
            .all(|e| e.contributors == detections[0].contributors && e.cause == detections[0].cause)
    );
    assert!(
        detections
            .iter()
            .filter(|e| e.state == AlarmState::Raised)
            .count()
            == 1
    );
    let updates = detections
        .iter()
        .filter(|e| e.state == AlarmState::Updated)
        .count();
    assert!((1..=2).contains(&updates), "{updates} updates in 200 ticks");
    let cleared = detections.last().unwrap();
    assert_eq!(cleared.state, AlarmState::Cleared);
    assert!(cleared.tick >= 550 && cleared.tick < 600, "{cleared:?}");
    assert!(
        detections
            .iter()
            .all(|e| e.alarm_id == detections[0].alarm_id)
    );
}

#[test]
fn a_detection_is_explained_by_the_windows_mean_excess_and_names_its_cause() {
    let mut s = scorer();
    let m = model();
    let (mut xs, mut x) = (Vec::new(), 0.0);
    let mut raised = None;
    for tick in 0..400u64 {
        // Normal, then from tick 300 a drift of 5 σ per tick: the score climbs over the window.
        x = if tick >= 300 { 0.9 * x + 0.5 } else { 0.9 * x };
        xs.push(x);
        let r = s.process(tick, &[x]);
        if let Some(a) = r.alarms[0].filter(|a| a.state == AlarmState::Raised) {
            raised = Some(a);
            break;
        }
    }
    let a = raised.expect("the drift is detected");
    assert_eq!(a.contributor_count, 1);
    // The contributor's value is the mean excess of the window (10 transitions) ending at the
    // alarm's tick, recomputed here from the model itself.
    let t = a.tick as usize;
    let (mut per_var, mut excess) = ([0.0], [0.0]);
    let want: f64 = (t - 9..=t)
        .map(|k| {
            m.score_with_excess(&[xs[k - 1]], &[xs[k]], &mut per_var, &mut excess);
            excess[0]
        })
        .sum::<f64>()
        / 10.0;
    assert!(
        (a.contributors[0].1 - want).abs() < 1e-9,
        "{} vs {want}",
        a.contributors[0].1
    );
    assert!(want > 0.0);
    // Variable 0 of the SABiR state vector is motor front1's encoder.
    assert_eq!(a.cause, Cause::MotorFront1);
}

#[test]
fn a_parameter_outside_the_training_envelope_is_flagged_at_once_with_its_bound() {
    let mut m = model();
    // Treat x as a task parameter trained on [-0.5, 0.5]: allowed [-0.6, 0.6].
    m.envelope = Some(models::envelope::Envelope {
        gate: None,
        variables: vec![0],
        low: vec![-0.5],
        high: vec![0.5],
        rows: 1000,
    });
    let mut s = Scorer::new(m, &config(), TICK_NS, 1).unwrap();
    let mut events = Vec::new();
    let mut detections = Vec::new();
    for tick in 0..300u64 {
        let x = if (100..110).contains(&tick) { 2.0 } else { 0.0 };
        let r = s.process(tick, &[x]);
        events.extend(r.alarms[2]);
        detections.extend(r.alarms[0].filter(|a| a.state == AlarmState::Raised));
    }
    // The jump is a detection too; raised while the task is outside what the model was trained
    // on, it names the kinematics (where the unfamiliar targets drive the robot), not the motor
    // whose variable moved. Without the envelope, the same jump names that motor.
    assert_eq!(detections.len(), 1, "{detections:?}");
    assert_eq!(detections[0].cause, Cause::Kinematics);
    let mut plain = scorer();
    let without: Vec<Cause> = (0..300u64)
        .filter_map(|tick| {
            let x = if (100..110).contains(&tick) { 2.0 } else { 0.0 };
            plain.process(tick, &[x]).alarms[0]
                .filter(|a| a.state == AlarmState::Raised)
                .map(|a| a.cause)
        })
        .collect();
    assert_eq!(without, [Cause::MotorFront1]);
    let raised = events[0];
    assert_eq!(
        (raised.kind, raised.state, raised.tick),
        (AlarmKind::OutsideEnvelope, AlarmState::Raised, 100),
        "flagged on the first sample outside"
    );
    assert_eq!(raised.severity, Severity::Warning, "the default severity");
    assert_eq!((raised.score, raised.threshold), (2.0, 0.6));
    assert_eq!(raised.contributors[0].0, 0);
    assert_eq!(raised.cause, Cause::Plan);
    let cleared = events.last().unwrap();
    assert_eq!(cleared.state, AlarmState::Cleared);
    assert_eq!(cleared.tick, 110 + config().clear_after_ticks);
    assert_eq!(events.len(), 2, "{events:?}");
}

#[test]
fn invalid_samples_and_backward_ticks_are_refused_and_never_enter_the_window() {
    let mut s = scorer();
    for tick in 0..100u64 {
        s.process(tick, &[0.0]);
    }
    let before = s.smoothed();
    // A NaN sample with a tick far ahead (garbage or forged): the alarm is published at the
    // newest accepted tick, never at the sample's own.
    let r = s.process(1_000_000, &[f64::NAN]);
    let raised = r.alarms.iter().flatten().next().expect("an alarm");
    assert_eq!(raised.kind, AlarmKind::InvalidSample);
    assert_eq!(raised.severity, Severity::Critical);
    assert_eq!((raised.tick, raised.onset_tick), (99, 99));
    // A valid sample whose tick jumps far ahead is refused too, and never becomes the clock.
    let r = s.process(99 + sabir_protocol::MAX_TICK_STEP + 1, &[0.0]);
    assert!(r.nll.is_none(), "a tick jump is not scored");
    let r = s.process(100, &[f64::NAN]);
    assert!(r.alarms.iter().flatten().next().is_none(), "latched");
    assert_eq!(s.smoothed(), before, "NaN never reaches the smoother");
    s.process(101, &[0.0]);
    let r = s.process(50, &[0.0]);
    assert!(r.nll.is_none(), "a tick going backwards is not scored");
    let r = s.process(105, &[0.0]);
    assert!(r.smoothed.is_finite());
    let c = s.counters();
    assert_eq!(
        c.invalid, 4,
        "the two NaN samples, the tick jump and the backward tick"
    );
    // Lost counts ticks without an accepted state: the refused tick 100 and 102..=104.
    assert_eq!(c.lost, 4);
    assert_eq!(c.seen, 100 + 2);
}

#[test]
fn daemon_conditions_latch_per_kind_with_their_severities() {
    let mut s = scorer();
    let raised = s
        .condition(AlarmKind::ModelMismatch, true, 10, 1.0, 0.0)
        .expect("raised");
    assert_eq!(
        (raised.state, raised.severity),
        (AlarmState::Raised, Severity::Critical)
    );
    assert!(
        s.condition(AlarmKind::ModelMismatch, true, 11, 2.0, 0.0)
            .is_none()
    );
    let overload = s
        .condition(AlarmKind::MonitorOverload, true, 11, 80.0, 50.0)
        .expect("its own latch");
    assert_eq!(overload.severity, Severity::Warning);
    assert_ne!(overload.alarm_id, raised.alarm_id);
    assert!(
        s.condition(AlarmKind::ModelMismatch, false, 20, 2.0, 0.0)
            .is_none()
    );
    let cleared = s
        .condition(AlarmKind::ModelMismatch, false, 70, 2.0, 0.0)
        .expect("cleared after the quiet period");
    assert_eq!(cleared.state, AlarmState::Cleared);
    assert_eq!(cleared.alarm_id, raised.alarm_id);
    assert!(
        s.condition(AlarmKind::Detection, true, 80, 0.0, 0.0)
            .is_none()
    );
    let bits = s.active_bits();
    assert_eq!(bits, 1 << AlarmKind::MonitorOverload as u32);
}

#[test]
fn the_evaluations_scorer_gives_the_plain_smoothed_nll_and_never_alarms() {
    let m = model();
    let window = config().window;
    let mut eval = Scorer::for_evaluation(m.clone(), window);
    let mut armed = scorer();
    let mut smoother = models::smoothing::Smoother::new(window);
    let mut per_var = vec![0.0; 1];
    let mut rng = Normal(7);
    let mut x = 0.0;
    let mut prev = None;
    for tick in 0..3000u64 {
        // A fault from tick 2000 on: the armed scorer alarms, the evaluation's never does.
        x = 0.9 * x + 0.1 * rng.normal() + if tick >= 2000 { 1.0 } else { 0.0 };
        let r = eval.process(tick, &[x]);
        let a = armed.process(tick, &[x]);
        assert!(r.alarms.iter().all(Option::is_none), "tick {tick}");
        assert_eq!(r.smoothed.to_bits(), a.smoothed.to_bits(), "tick {tick}");
        if let Some(p) = prev {
            let nll = m.score(&[p], &[x], &mut per_var);
            let s = smoother.push(nll);
            assert_eq!(r.nll.map(f64::to_bits), Some(nll.to_bits()), "tick {tick}");
            assert_eq!(r.smoothed.to_bits(), s.to_bits(), "tick {tick}");
            assert_eq!(eval.is_warm(), smoother.is_warm());
        }
        prev = Some(x);
    }
    assert!(
        armed.active_bits() != 0,
        "the fault is detected by the armed scorer"
    );
}

#[test]
fn a_groups_cusum_raises_the_detection_before_the_smoothed_nll() {
    use models::calibration::group_excess_series;
    use models::group_cusum::{GroupCusum, GroupDefinition};
    let mut m = model();
    let groups = vec![GroupDefinition {
        name: "motor tilt".into(),
        tag: Cause::MotorTilt as u32,
        variables: vec![0],
    }];
    // Calibrated on normal runs of the model's own process.
    let mut rng = Normal(99);
    let series: Vec<Vec<f32>> = (0..140)
        .map(|_| {
            let mut t = Trajectory::new(1);
            let mut x = 0.0;
            for _ in 0..2000 {
                t.push(&[x]).unwrap();
                x = 0.9 * x + 0.1 * rng.normal();
            }
            group_excess_series(&m, &groups, &t, config().window)
        })
        .collect();
    m.group_cusum = GroupCusum::calibrate(&groups, 2.0, 0.01, &series);
    let h = m.group_cusum.as_ref().unwrap().groups[0].threshold;
    assert!(h.is_finite() && h > 0.0);
    let mut with = Scorer::new(m.clone(), &config(), TICK_NS, 1).unwrap();
    let mut off = config();
    off.group_cusum = false;
    let mut without = Scorer::new(m, &off, TICK_NS, 1).unwrap();
    // Normal noise, then noise three times as large: each transition a little unlikely, the
    // smoothed NLL (threshold 5 nats) slow to show it, the CUSUM accumulating it.
    let mut x = 0.0;
    let (mut first_with, mut first_without) = (None, None);
    for tick in 0..6000u64 {
        let sd = if tick >= 3000 { 0.3 } else { 0.1 };
        x = 0.9 * x + sd * rng.normal();
        let a = with.process(tick, &[x]);
        let b = without.process(tick, &[x]);
        if let Some(e) = a.alarms[0].filter(|e| e.state == AlarmState::Raised) {
            first_with.get_or_insert(e);
        }
        if let Some(e) = b.alarms[0].filter(|e| e.state == AlarmState::Raised) {
            first_without.get_or_insert(e);
        }
    }
    let a = first_with.expect("the wider noise is detected");
    assert!(
        a.tick >= 3000,
        "no alarm on the normal part (tick {})",
        a.tick
    );
    // Explained by the window's excess like any detection: variable 0 of the SABiR state
    // vector is motor front1's encoder (the group's tag is not what names the cause).
    assert_eq!(a.cause, Cause::MotorFront1);
    assert!(
        first_without.is_none_or(|b| b.tick > a.tick),
        "the CUSUM is first: {:?} vs {:?}",
        a.tick,
        first_without.map(|b| b.tick)
    );
    assert!(
        a.score < a.threshold,
        "raised while the smoothed NLL was below its threshold"
    );
}

/// A task parameter `p` (constant over a run) and `x_{t+1} = 0.9 x_t + 0.5 p + N(0, 0.1²)`
/// from `x = 0` at each run's start; per-group CUSUMs on `x` calibrated on such runs.
fn parameter_model_with_cusum() -> (DbnModel, Normal) {
    use models::calibration::group_excess_series;
    use models::group_cusum::{GroupCusum, GroupDefinition};
    let schema = Schema::new(vec![
        VariableSpec {
            name: "p".into(),
            group: Group::Parameter,
            unit: "1".into(),
        },
        VariableSpec {
            name: "x".into(),
            group: Group::Hardware,
            unit: "1".into(),
        },
    ]);
    let mut rng = Normal(0x51_7CC1_B727_220A);
    let run = |rng: &mut Normal, p: f64| {
        let mut t = Trajectory::new(2);
        let mut x = 0.0;
        for _ in 0..2000 {
            t.push(&[p, x]).unwrap();
            x = 0.9 * x + 0.5 * p + 0.1 * rng.normal();
        }
        t
    };
    let mut data = Dataset::new(schema);
    for k in 0..20 {
        data.trajectories
            .push(run(&mut rng, (k % 5) as f64 * 0.5 - 1.0));
    }
    let mut m = DbnModel::train(&data, ModelKind::Hs, &SearchSettings::default()).unwrap();
    m.tick_period_ns = TICK_NS;
    m.calibration = model().calibration;
    let groups = vec![GroupDefinition {
        name: "x".into(),
        tag: Cause::MotorTilt as u32,
        variables: vec![1],
    }];
    let series: Vec<Vec<f32>> = (0..140)
        .map(|k| {
            let t = run(&mut rng, (k % 5) as f64 * 0.5 - 1.0);
            group_excess_series(&m, &groups, &t, config().window)
        })
        .collect();
    // A tight bound: the test asserts no false alarm over 22 normal tasks.
    m.group_cusum = GroupCusum::calibrate(&groups, 2.0, 0.001, &series);
    assert!(m.group_cusum.is_some());
    (m, rng)
}

#[test]
fn a_new_task_restarts_the_cusums_as_each_calibration_run_started() {
    let (m, mut rng) = parameter_model_with_cusum();
    // Task after task, each from x = 0 like a calibration run: the first transition of each
    // task is one no calibration run holds (x jumps back). With the parameter changing at each
    // task, the CUSUMs restart there; with the same parameter throughout, nothing marks the
    // boundary and the jump accumulates into an alarm.
    let stream = |rng: &mut Normal, changing: bool, fault_in_last: bool| {
        let mut s = Scorer::new(m.clone(), &config(), TICK_NS, 1).unwrap();
        let mut raised = Vec::new();
        let mut tick = 0u64;
        for task in 0..11 {
            let p = if changing {
                (task % 5) as f64 * 0.5 - 1.0
            } else {
                0.5
            };
            let mut x = 0.0;
            for k in 0..2000 {
                if let Some(e) = s.process(tick, &[p, x]).alarms[0]
                    && e.state == AlarmState::Raised
                {
                    raised.push((task, k, e));
                }
                let sd = if fault_in_last && task == 10 && k >= 500 {
                    0.3
                } else {
                    0.1
                };
                x = 0.9 * x + 0.5 * p + sd * rng.normal();
                tick += 1;
            }
        }
        raised
    };
    let normal = stream(&mut rng, true, false);
    assert!(normal.is_empty(), "false alarms: {normal:?}");
    let unmarked = stream(&mut rng, false, false);
    let (task, k, _) = unmarked.first().expect("an unmarked boundary accumulates");
    assert!(*task > 0 && *k < 20, "at a task's start: {task}, {k}");
    // A fault after a boundary is still the CUSUM's to catch.
    let faulted = stream(&mut rng, true, true);
    let (task, k, e) = faulted.first().expect("the fault is detected");
    assert_eq!(*task, 10);
    assert!(*k >= 500, "not before the fault: {k}");
    assert!(
        e.score < e.threshold,
        "by the CUSUM, below the smoothed NLL's threshold"
    );
}

/// The AR(1) model with a rate check on `x` against itself over one transition at a negligible
/// step (so `g = x(t) − x(t−1)`), threshold 0.6 (about 5 σ of a normal step).
fn model_with_rate_check() -> DbnModel {
    use models::rate_check::{CalibratedPair, RateCheck, RatePair};
    let mut m = model();
    m.rate_check = Some(RateCheck {
        pairs: vec![CalibratedPair {
            pair: RatePair {
                name: "x against itself".into(),
                tag: Cause::MotorTilt as u32,
                value: 0,
                rate: 0,
            },
            largest_normal: 0.4,
            threshold: 0.6,
        }],
        window: 1,
        period_s: 1e-12,
        guard: 1.5,
        calibration_runs: 20,
    });
    m
}

#[test]
fn a_rate_check_raises_a_detection_the_smoothed_nll_misses_and_names_its_motor() {
    let states = |jump_at: u64| {
        let mut rng = Normal(0xDEAD_BEEF);
        let mut x = 0.0;
        (1..=400u64)
            .map(move |t| {
                if t == jump_at {
                    x += 0.8;
                }
                let s = (t, x);
                x = 0.9 * x + 0.1 * rng.normal();
                s
            })
            .collect::<Vec<_>>()
    };
    let run = |mut s: Scorer, skip: Option<u64>| {
        let mut raised = None;
        let mut peak: f64 = f64::NEG_INFINITY;
        for (t, x) in states(300) {
            if Some(t) == skip {
                continue;
            }
            let r = s.process(t, &[x]);
            if s.is_warm() {
                peak = peak.max(r.smoothed);
            }
            if let Some(a) = r.alarms[0]
                && a.state == AlarmState::Raised
                && raised.is_none()
            {
                raised = Some(a);
            }
        }
        (raised, peak)
    };
    let (raised, peak) = run(
        Scorer::new(model_with_rate_check(), &config(), TICK_NS, 1).unwrap(),
        None,
    );
    assert!(
        peak < 5.0,
        "the smoothed NLL stays below its threshold: {peak}"
    );
    let a = raised.expect("the rate check raises a detection");
    assert_eq!((a.kind, a.tick), (AlarmKind::Detection, 300));
    assert_eq!(a.cause, Cause::MotorTilt, "it names the pair's motor");
    // Off in the configuration: nothing.
    let mut off = config();
    off.rate_check = false;
    let (raised, _) = run(
        Scorer::new(model_with_rate_check(), &off, TICK_NS, 1).unwrap(),
        None,
    );
    assert!(raised.is_none(), "rate checks off");
    // A lost tick just before the jump starts a new window: no step spans the gap.
    let (raised, _) = run(
        Scorer::new(model_with_rate_check(), &config(), TICK_NS, 1).unwrap(),
        Some(299),
    );
    assert!(raised.is_none(), "no residual across a gap: {raised:?}");
}

/// The AR(1) model with a relation check of `x` against its last value (fitted on the model's
/// own kind of data: `x(t) ≈ 0.9 x(t−1)`, residual deviation 0.1), its mean over 20 states
/// against a threshold of 1.0 (about 4.5 deviations of a normal window's mean).
fn model_with_relation_check() -> DbnModel {
    use models::relation_check::{
        CalibratedRelation, FittedRelation, Relation, RelationCheck, RelationInput,
    };
    let mut m = model();
    m.relation_check = Some(RelationCheck {
        relations: vec![CalibratedRelation {
            fitted: FittedRelation {
                relation: Relation {
                    name: "x against its last value".into(),
                    tag: Cause::MotorRear1 as u32,
                    target: 0,
                    inputs: vec![RelationInput {
                        variable: 0,
                        lag: 1,
                    }],
                },
                coefficients: vec![0.9, 0.0],
                sigma: 0.1,
                rows: 40_000,
            },
            largest_normal: 0.7,
            threshold: 1.0,
        }],
        window: 20,
        guard: 1.5,
        calibration_runs: 20,
    });
    m
}

#[test]
fn a_relation_check_raises_a_detection_on_a_small_persistent_shift_and_names_its_motor() {
    // From tick 250 every innovation is 1.5 deviations high: each transition alone is
    // ordinary (the smoothed NLL's mean rises by about 1.1 nats, far below its threshold),
    // the relation's window mean moves by 1.5.
    let states = {
        let mut rng = Normal(0x0BAD_5EED);
        let mut x = 0.0;
        (1..=600u64)
            .map(|t| {
                let shift = if t >= 250 { 1.5 } else { 0.0 };
                x = 0.9 * x + 0.1 * (rng.normal() + shift);
                (t, x)
            })
            .collect::<Vec<_>>()
    };
    let run = |config: &MonitorConfig| {
        let mut s = Scorer::new(model_with_relation_check(), config, TICK_NS, 1).unwrap();
        let mut raised = None;
        let mut peak: f64 = f64::NEG_INFINITY;
        for &(t, x) in &states {
            let r = s.process(t, &[x]);
            if s.is_warm() {
                peak = peak.max(r.smoothed);
            }
            if let Some(a) = r.alarms[0]
                && a.state == AlarmState::Raised
                && raised.is_none()
            {
                assert!(s.relation_crossing().is_some(), "raised by the relation");
                raised = Some(a);
            }
        }
        (raised, peak)
    };
    let (raised, peak) = run(&config());
    assert!(
        peak < 5.0,
        "the smoothed NLL stays below its threshold: {peak}"
    );
    let a = raised.expect("the relation check raises a detection");
    assert_eq!(a.kind, AlarmKind::Detection);
    assert!(
        (250..290).contains(&a.tick),
        "within two windows of the shift: {}",
        a.tick
    );
    assert_eq!(a.cause, Cause::MotorRear1, "it names the relation's motor");
    let mut off = config();
    off.drive_check = false;
    assert!(run(&off).0.is_none(), "drive checks off: nothing");
    // The start-up log says which checks are armed.
    let armed = |c: &MonitorConfig| {
        Scorer::new(model_with_relation_check(), c, TICK_NS, 1)
            .unwrap()
            .detectors()
    };
    assert_eq!(armed(&config()), ["smoothed NLL", "drive checks"]);
    assert_eq!(armed(&off), ["smoothed NLL"]);
}

#[test]
fn states_after_a_held_command_are_left_out_of_the_drive_checks() {
    // Ten states from tick 200 break the relation by 10 deviations each (what a held command
    // does to a motor's current): a window mean of 2 over 50, past the threshold of 1.0.
    let states: Vec<(u64, f64, bool)> = {
        let mut rng = Normal(0x005E_ED0F_1A7E);
        let mut x = 0.0;
        (1..=500u64)
            .map(|t| {
                let held = (200..210).contains(&t);
                x = 0.9 * x + 0.1 * rng.normal() + if held { 1.0 } else { 0.0 };
                (t, x, held)
            })
            .collect()
    };
    let mut config = config();
    // The smoothed NLL would see ten 10σ steps: out of the way, so the drive check decides.
    config.threshold = Some(1e9);
    let run = |tell: bool| {
        let mut m = model_with_relation_check();
        m.relation_check.as_mut().unwrap().window = 50;
        let mut s = Scorer::new(m, &config, TICK_NS, 1).unwrap();
        let mut raised = false;
        for &(t, x, held) in &states {
            if tell && held {
                s.note_held_command();
            }
            raised |= s.process(t, &[x]).alarms[0].is_some_and(|a| a.state == AlarmState::Raised);
        }
        raised
    };
    assert!(run(false), "untold, the broken relation raises");
    assert!(
        !run(true),
        "told the commands were held, the drive check leaves them out"
    );
}

/// The width of [`model_of_the_software_state`]'s state.
const WIDTH: usize = 13;

/// A state of that model: `phase`, the depth from geometry `depth`, the tip `off` mm sideways
/// (along y) from an insertion line through (95, 0, 0) along x, 5 mm along it.
fn on_line(phase: f64, depth: f64, off: f64) -> [f64; WIDTH] {
    [
        phase, 0.0, depth, 0.0, 95.0, 0.0, 0.0, 1.0, 0.0, 0.0, 100.0, off, 0.0,
    ]
}

/// A model of a phase code, the two depth estimates, the insertion pose, the tip (software and
/// parameter variables) and a hardware variable: the phase steps through the task's motions,
/// the depths stay near zero, the tip on the line.
fn model_of_the_software_state(kind: ModelKind) -> DbnModel {
    let variable = |name: &str, group| VariableSpec {
        name: name.into(),
        group,
        unit: "1".into(),
    };
    let mut variables = vec![
        variable("phase", Group::Software),
        variable("depth_from_force", Group::Software),
        variable("depth_from_geometry", Group::Software),
        variable("x", Group::Hardware),
    ];
    for c in ["x", "y", "z", "dx", "dy", "dz"] {
        variables.push(variable(&format!("insertion_{c}"), Group::Parameter));
    }
    for c in ["x", "y", "z"] {
        variables.push(variable(&format!("tip_{c}"), Group::Software));
    }
    let schema = Schema::new(variables);
    let mut data = Dataset::new(schema);
    let mut rng = Normal(0x0DDB_A11C_0FFE_E123);
    for _ in 0..20 {
        let mut t = Trajectory::new(WIDTH);
        let mut x = 0.0;
        for k in 0..2000 {
            let phase = (1 + k / 400) as f64;
            let mut row = on_line(phase, 0.0, 0.0);
            row[1] = 0.01 * rng.normal();
            row[2] = 0.01 * rng.normal();
            row[3] = x;
            row[10] += 0.01 * rng.normal();
            t.push(&row).unwrap();
            x = 0.9 * x + 0.1 * rng.normal();
        }
        data.trajectories.push(t);
    }
    let mut m = DbnModel::train(&data, kind, &SearchSettings::default()).unwrap();
    m.tick_period_ns = TICK_NS;
    m.calibration = model().calibration;
    m
}

#[test]
fn the_needle_in_the_tissue_before_insertion_or_off_its_line_raises_a_detection_naming_needle_and_tissue()
 {
    // The smoothed NLL cannot raise here: only the contact check can.
    let mut quiet = config();
    quiet.threshold = Some(1e9);
    quiet.group_cusum = false;
    let model = model_of_the_software_state(ModelKind::Hs);
    let first_raised = |config: &MonitorConfig, phase: MotionKind, off: f64, force: bool| {
        let mut s = Scorer::new(model.clone(), config, TICK_NS, 1).unwrap();
        (1..=400u64).find_map(|t| {
            let mut state = on_line(f64::from(phase as u32), 0.0, off);
            if t >= 300 {
                state[if force { 1 } else { 2 }] = 0.5;
            }
            s.process(t, &state).alarms[0].filter(|a| a.state == AlarmState::Raised)
        })
    };
    for (phase, off, force) in [
        (MotionKind::Approach, 0.0, true),
        (MotionKind::Ready, 0.0, false),
        (MotionKind::Insert, 2.0, false),
    ] {
        let a = first_raised(&quiet, phase, off, force)
            .unwrap_or_else(|| panic!("the contact check raises: {phase:?}, {off} mm off"));
        assert_eq!((a.kind, a.tick), (AlarmKind::Detection, 300), "{phase:?}");
        assert_eq!(a.cause, Cause::NeedleTissue);
    }
    // Inserting on its line, the needle belongs in the tissue.
    assert_eq!(first_raised(&quiet, MotionKind::Insert, 0.5, false), None);
    // Off in the configuration.
    let mut off = quiet.clone();
    off.contact_check_mm = 0.0;
    assert_eq!(first_raised(&off, MotionKind::Approach, 0.0, true), None);
    // Within the tolerances.
    let mut loose = quiet.clone();
    loose.contact_check_mm = 0.6;
    assert_eq!(first_raised(&loose, MotionKind::Approach, 0.0, true), None);
    loose.contact_check_mm = 0.05;
    loose.contact_off_line_mm = 3.0;
    assert_eq!(first_raised(&loose, MotionKind::Insert, 2.0, false), None);
}

#[test]
fn the_contact_check_runs_only_with_a_model_of_the_software_state() {
    use monitor::contact_check::ContactCheck;
    let hs = model_of_the_software_state(ModelKind::Hs);
    let check = ContactCheck::for_model(&hs, 0.2, 1.0).expect("HS predicts the depths");
    let approach = f64::from(MotionKind::Approach as u32);
    assert!(check.check(&on_line(approach, 0.2, 0.0)).is_none());
    let breach = check.check(&on_line(approach, 0.3, 0.25)).unwrap();
    assert!(breach.before_insertion && breach.depth_mm == 0.3);
    assert!((breach.off_line_mm - 0.25).abs() < 1e-12, "{breach:?}");
    // No insert task (no unit axis): no line to be off, only the phase rule.
    let mut no_line = on_line(f64::from(MotionKind::Move as u32), 3.0, 5.0);
    no_line[7] = 0.0;
    assert!(check.off_line(&no_line).is_nan());
    assert!(check.check(&no_line).is_none());
    let hw_only = model_of_the_software_state(ModelKind::HwOnly);
    assert!(ContactCheck::for_model(&hw_only, 0.2, 1.0).is_none());
    assert!(ContactCheck::for_model(&hs, 0.0, 1.0).is_none());
    assert!(ContactCheck::for_model(&hs, f64::NAN, 1.0).is_none());
}

/// Runs `states` through `scorer` and checks, at every state once the window is full, that the
/// detection margin is at least 1 exactly when the detection condition holds; returns how
/// many states it held at (so a caller can ask that both sides were seen).
fn margin_agrees_with_the_condition(
    mut scorer: Scorer,
    states: impl IntoIterator<Item = (u64, Vec<f64>)>,
) -> (usize, usize) {
    let (mut held, mut warm) = (0, 0);
    for (tick, state) in states {
        scorer.process(tick, &state);
        let margin = scorer.detection_margin();
        if !scorer.is_warm() {
            assert!(margin.is_nan(), "no margin before the window is full");
            continue;
        }
        warm += 1;
        assert!(!margin.is_nan(), "a margin at tick {tick}");
        let condition = scorer.detection_condition();
        held += usize::from(condition);
        assert_eq!(
            margin >= 1.0,
            condition,
            "tick {tick}: margin {margin}, condition {condition}"
        );
    }
    (held, warm)
}

#[test]
fn the_detection_margin_reaches_one_exactly_when_some_statistic_crosses_its_threshold() {
    // The smoothed NLL alone: noise five times as large from tick 1500.
    let mut rng = Normal(0x5EED_0001);
    let mut x = 0.0;
    let burst: Vec<(u64, Vec<f64>)> = (0..3000u64)
        .map(|t| {
            let sd = if t >= 1500 { 0.5 } else { 0.1 };
            x = 0.9 * x + sd * rng.normal();
            (t, vec![x])
        })
        .collect();
    let mut nll_only = config();
    nll_only.group_cusum = false;
    let (held, warm) = margin_agrees_with_the_condition(
        Scorer::new(model(), &nll_only, TICK_NS, 1).unwrap(),
        burst.clone(),
    );
    assert!(held > 0 && held < warm, "both sides seen: {held} of {warm}");
    // Normal noise scores near the model's expectation: a margin near 0, far from 1.
    let mut s = Scorer::new(model(), &nll_only, TICK_NS, 1).unwrap();
    let mut quiet = Vec::new();
    for (t, state) in &burst[..1500] {
        s.process(*t, state);
        if s.is_warm() {
            quiet.push(s.detection_margin());
        }
    }
    let mean = quiet.iter().sum::<f64>() / quiet.len() as f64;
    assert!(mean.abs() < 0.2, "normal windows' mean margin {mean}");

    // The rate check: a jump the smoothed NLL misses.
    let mut rng = Normal(0xDEAD_BEEF);
    let mut x = 0.0;
    let jump: Vec<(u64, Vec<f64>)> = (1..=400u64)
        .map(|t| {
            if t == 300 {
                x += 0.8;
            }
            let s = (t, vec![x]);
            x = 0.9 * x + 0.1 * rng.normal();
            s
        })
        .collect();
    let (held, warm) = margin_agrees_with_the_condition(
        Scorer::new(model_with_rate_check(), &config(), TICK_NS, 1).unwrap(),
        jump,
    );
    assert!(held > 0 && held < warm, "rate check: {held} of {warm}");

    // The drive (relation) check: a small persistent shift.
    let mut rng = Normal(0x0BAD_5EED);
    let mut x = 0.0;
    let shift: Vec<(u64, Vec<f64>)> = (1..=600u64)
        .map(|t| {
            let shift = if t >= 250 { 1.5 } else { 0.0 };
            x = 0.9 * x + 0.1 * (rng.normal() + shift);
            (t, vec![x])
        })
        .collect();
    let (held, warm) = margin_agrees_with_the_condition(
        Scorer::new(model_with_relation_check(), &config(), TICK_NS, 1).unwrap(),
        shift,
    );
    assert!(held > 0 && held < warm, "drive check: {held} of {warm}");

    // The per-group CUSUMs: task after task, the last one's noise three times as large.
    let (m, mut rng) = parameter_model_with_cusum();
    let mut states = Vec::new();
    let mut tick = 0u64;
    for task in 0..6 {
        let p = (task % 5) as f64 * 0.5 - 1.0;
        let mut x = 0.0;
        for k in 0..2000 {
            states.push((tick, vec![p, x]));
            let sd = if task == 5 && k >= 500 { 0.3 } else { 0.1 };
            x = 0.9 * x + 0.5 * p + sd * rng.normal();
            tick += 1;
        }
    }
    let (held, warm) =
        margin_agrees_with_the_condition(Scorer::new(m, &config(), TICK_NS, 1).unwrap(), states);
    assert!(held > 0 && held < warm, "CUSUMs: {held} of {warm}");

    // The contact check: the needle in the tissue during the approach.
    let mut quiet_nll = config();
    quiet_nll.threshold = Some(1e9);
    quiet_nll.group_cusum = false;
    let contact: Vec<(u64, Vec<f64>)> = (1..=400u64)
        .map(|t| {
            let mut state = on_line(f64::from(MotionKind::Approach as u32), 0.0, 0.0);
            if t >= 300 {
                state[1] = 0.5;
            }
            (t, state.to_vec())
        })
        .collect();
    let (held, warm) = margin_agrees_with_the_condition(
        Scorer::new(
            model_of_the_software_state(ModelKind::Hs),
            &quiet_nll,
            TICK_NS,
            1,
        )
        .unwrap(),
        contact,
    );
    assert!(held > 0 && held < warm, "contact check: {held} of {warm}");
}
