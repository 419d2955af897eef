//! Detection at the deployable thresholds, through the monitor's own scorer
//! (`monitor::scorer::Scorer`, what `monitor run` and `monitor replay` use), for one or more
//! model files side by side: false alarms on fresh normal runs, and per event kind the runs
//! detected (95 % Wilson interval), the delay from the onset (median, p90), how many the
//! per-group CUSUMs raised (the smoothed NLL still below its threshold), and how often the
//! alarm names the faulted motor or the right subsystem.
//!
//! A raise before the event's cause is a false alarm of that run (counted, the run is not
//! detected); the first raise at or after the onset is the detection. Each false alarm is listed
//! with the motion it fell in and what the window held; and the normal runs that raised nothing
//! are ranked by the largest margin they reached (`Scorer::detection_margin`, 1 at the
//! thresholds): the room the thresholds leave.
//!
//! A frozen encoder on a joint that stands still, or creeps less than one count, reads what a
//! working one would: nothing can see it yet. For encoder faults the delay is also given from
//! the first row the reading is off the true angle by more than one encoder count (the first
//! row any detector could tell), beside the delay from the fault's start. A sweep's onset is
//! the graze itself (`sabir_lab::events`), its stray's start the cause.
//!
//! `cargo run --release -p sabir-lab --example detection_speed -- [--normal N] [--per-kind K] [--seed S] MODEL.dbn...`

use std::sync::Mutex;

use models::file;
use monitor::scorer::Scorer;
use sabir_lab::batch::simulate_runs;
use sabir_lab::events::{LabeledRun, RunKind, specs};
use sabir_lab::sabir::sabir_schema;
use sabir_protocol::{AlarmKind, AlarmState, Cause, MotionKind};

/// A planned motion (its kind, `None` for an unknown code) and the row it began on.
type MotionAt = Option<(Option<MotionKind>, usize)>;

/// What one model's first detection of one run was.
#[derive(Debug, Clone, Copy)]
struct First {
    row: usize,
    cause: Cause,
    /// What the window's excess alone names (`monitor::explanation::explain`), whatever raised
    /// the alarm.
    window_cause: Cause,
    by_cusum: bool,
    /// A rate check (encoder against tachometer) was beyond its threshold at the raise.
    by_rate: bool,
    /// The contact check (the needle in the tissue before insertion or off its line) held at the
    /// raise.
    by_contact: bool,
    /// A drive check (a motor's current against its voltage and speed) was beyond its threshold
    /// at the raise.
    by_drive: bool,
    /// The alarm's top contributors (state-vector index, mean excess NLL over the window).
    contributors: [(u16, f64); 3],
    /// The top contributor's smallest and largest value over the 100 rows up to the raise.
    top_range: (f64, f64),
    /// The planned motion the raise fell in, and the row it began on.
    motion: MotionAt,
}

/// One run's outcome under each model.
struct Outcome {
    kind: RunKind,
    /// The run's seed (with its kind, what reproduces it).
    seed: u64,
    onset: Option<usize>,
    /// First row the faulted joint's reading is off its true angle by more than one count.
    visible: Option<usize>,
    start: usize,
    expected: Option<Cause>,
    first: Vec<Option<First>>,
    /// Per model, the largest margin before the first raise.
    peak: Vec<Peak>,
}

/// The planned motion row `r` of `run` falls in, and the row it began on.
fn motion_at(run: &LabeledRun, r: usize) -> MotionAt {
    run.plans
        .iter()
        .rev()
        .find(|(start, _)| *start <= r)
        .map(|(start, plan)| (MotionKind::from_raw(plan.motion_kind), *start))
}

/// The largest whole-detector margin ([`Scorer::detection_margin`]: 1 at the thresholds) a run
/// reached before its first raise, where, and in which motion.
#[derive(Debug, Clone, Copy)]
struct Peak {
    margin: f64,
    row: usize,
    motion: MotionAt,
}

/// The run's first detection, and its largest margin up to it.
fn first_detection(
    model: &models::DbnModel,
    config: &sabir_config::SabirConfig,
    run: &LabeledRun,
) -> (Option<First>, Peak) {
    let mut scorer = Scorer::new(model.clone(), &config.monitor, config.clock.period_ns, 1)
        .expect("the model arms");
    let mut peak = Peak {
        margin: 0.0,
        row: 0,
        motion: None,
    };
    for r in 0..run.trajectory.len() {
        let result = scorer.process(run.first_tick + r as u64, run.trajectory.row(r));
        let margin = scorer.detection_margin();
        if margin > peak.margin {
            peak = Peak {
                margin,
                row: r,
                motion: motion_at(run, r),
            };
        }
        if let Some(a) = result.alarms[0]
            && a.kind == AlarmKind::Detection
            && a.state == AlarmState::Raised
        {
            let predicted: Vec<bool> = model.cpds.iter().map(Option::is_some).collect();
            let first = First {
                row: r,
                cause: a.cause,
                window_cause: monitor::explanation::explain(scorer.window_excess(), &predicted)
                    .cause,
                by_cusum: a.score < a.threshold && scorer.cusum_crossing().is_some(),
                by_rate: scorer.rate_crossing().is_some(),
                by_contact: scorer.contact_breach().is_some(),
                by_drive: scorer.relation_crossing().is_some(),
                contributors: [a.contributors[0], a.contributors[1], a.contributors[2]],
                top_range: (r.saturating_sub(100)..=r)
                    .map(|row| run.trajectory.row(row)[usize::from(a.contributors[0].0)])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    }),
                motion: motion_at(run, r),
            };
            return (Some(first), peak);
        }
    }
    (None, peak)
}

/// "during Home, 92 ms after it began".
fn describe_motion(motion: MotionAt, row: usize, period_ms: f64) -> String {
    match motion {
        Some((kind, start)) => format!(
            "during {}, {:.0} ms after it began",
            kind.map_or("an unknown motion".to_owned(), |k| format!("{k:?}")),
            (row - start) as f64 * period_ms
        ),
        None => "before the first motion".to_owned(),
    }
}

/// The 95 % Wilson score interval of `k` successes in `n`, in %.
fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let (k, n, z) = (k as f64, n as f64, 1.96);
    let p = k / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    (
        100.0 * (centre - half).max(0.0),
        100.0 * (centre + half).min(1.0),
    )
}

/// The first row from the onset at which the faulted motor's encoder reading (state column
/// `motor`) is off the true joint angle by more than `count` radians.
fn first_wrong_reading(run: &LabeledRun, count: f64) -> Option<usize> {
    let (onset, motor) = (run.onset?, run.motor?);
    (onset..run.trajectory.len()).find(|&r| {
        // The truth row: tip (3), then the joint angles.
        (run.trajectory.row(r)[motor] - run.truth[r][3 + motor]).abs() > count
    })
}

/// "median / p90" of `sorted`, "-" when it is empty.
fn median_and_p90(sorted: &[f64]) -> String {
    if sorted.is_empty() {
        return "-".to_owned();
    }
    format!(
        "{:.1} / {:.1}",
        quantile(sorted, 0.5),
        quantile(sorted, 0.9)
    )
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let mut normal = 400;
    let mut per_kind = 20;
    let mut seed = 2027;
    let mut paths = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| -> usize {
            args.next()
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| panic!("{name} needs a number"))
        };
        match a.as_str() {
            "--normal" => normal = value("--normal"),
            "--per-kind" => per_kind = value("--per-kind"),
            "--seed" => seed = value("--seed") as u64,
            _ => paths.push(a),
        }
    }
    assert!(
        !paths.is_empty(),
        "usage: detection_speed [--normal N] [--per-kind K] [--seed S] MODEL.dbn..."
    );
    let models: Vec<models::DbnModel> = paths
        .iter()
        .map(|p| file::load(p.as_ref(), Some(&sabir_schema())).expect("a model file"))
        .collect();
    let config = sabir_config::load_or_default(None)
        .expect("defaults")
        .config;
    let period_ms = config.clock.period_ns as f64 * 1e-6;
    // One encoder count at the joint (counts per motor turn × gear ratio per joint turn).
    let counts_per_joint_rev =
        config.plant.sensors.encoder_counts_per_rev as f64 * config.plant.drive.gear_ratio;
    let count_rad = std::f64::consts::TAU / counts_per_joint_rev;
    let kinds = [
        RunKind::Encoder,
        RunKind::EncoderZero,
        RunKind::Sweep,
        RunKind::Oow,
        RunKind::Slip,
        RunKind::Saturation,
        RunKind::Noise,
    ];
    let plan: Vec<(RunKind, usize)> = kinds.iter().map(|&k| (k, per_kind)).collect();
    let all = specs(normal, &plan, seed);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let outcomes: Mutex<Vec<Outcome>> = Mutex::new(Vec::new());
    simulate_runs(&config, &all, threads, "runs", |_, run| {
        let (first, peak) = models
            .iter()
            .map(|m| first_detection(m, &config, &run))
            .unzip();
        let visible = match run.spec.kind {
            RunKind::Encoder => first_wrong_reading(&run, count_rad),
            _ => None,
        };
        let o = Outcome {
            kind: run.spec.kind,
            seed: run.spec.seed,
            onset: run.onset,
            visible,
            start: run.cause.or(run.onset).unwrap_or(usize::MAX),
            expected: run.expected_cause(),
            first,
            peak,
        };
        outcomes.lock().expect("no poison").push(o);
    })
    .expect("the runs simulate");
    let outcomes = outcomes.into_inner().expect("no poison");
    println!(
        "{normal} fresh normal runs and {per_kind} per event kind (seed {seed}), at each model's deployable thresholds\n"
    );
    for (m, path) in paths.iter().enumerate() {
        let model = &models[m];
        let threshold = model.calibration.as_ref().map_or(f64::NAN, |c| c.threshold);
        let cusum = model
            .group_cusum
            .as_ref()
            .map_or("no per-group CUSUMs".to_owned(), |c| {
                format!(
                    "per-group CUSUMs (allowance {} σ, β {})",
                    c.allowance, c.beta
                )
            });
        let cusum = match &model.rate_check {
            Some(r) => format!(
                "{cusum}, rate checks (window {} ticks, {} × the largest of {} runs)",
                r.window, r.guard, r.calibration_runs
            ),
            None => format!("{cusum}, no rate checks"),
        };
        let cusum = match &model.relation_check {
            Some(r) => format!(
                "{cusum}, drive checks (mean residual over {} ticks, {} × the largest of {} runs)",
                r.window, r.guard, r.calibration_runs
            ),
            None => format!("{cusum}, no drive checks"),
        };
        println!(
            "### {} ({path}): smoothed NLL threshold {threshold:.1} (β {}), {cusum}\n",
            model.kind.name(),
            model.calibration.as_ref().map_or(f64::NAN, |c| c.beta)
        );
        let normals: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| o.kind == RunKind::Normal)
            .collect();
        let false_alarms = normals.iter().filter(|o| o.first[m].is_some()).count();
        let by_rate = normals
            .iter()
            .filter(|o| o.first[m].is_some_and(|f| f.by_rate))
            .count();
        let by_contact = normals
            .iter()
            .filter(|o| o.first[m].is_some_and(|f| f.by_contact))
            .count();
        let by_drive = normals
            .iter()
            .filter(|o| o.first[m].is_some_and(|f| f.by_drive))
            .count();
        let (lo, hi) = wilson(false_alarms, normals.len());
        println!(
            "fresh normal runs with a false alarm: {false_alarms} / {} (95 % interval {lo:.2}-{hi:.2} %), {by_rate} of them raised by a rate check, {by_contact} by the contact check, {by_drive} by a drive check\n",
            normals.len()
        );
        // Each false alarm: when, which statistic, and what it named (a heavy-tailed group
        // whose extrapolated threshold is too low shows here as the one that keeps raising).
        for f in normals.iter().filter_map(|o| o.first[m]) {
            println!("- false alarm {}", describe_raise(&f, model, period_ms));
        }
        // How close the quiet normal runs came: a threshold with little room is a false alarm
        // waiting for the next few hundred runs.
        let mut quiet: Vec<Peak> = normals
            .iter()
            .filter(|o| o.first[m].is_none())
            .map(|o| o.peak[m])
            .collect();
        quiet.sort_by(|a, b| b.margin.total_cmp(&a.margin));
        let top: Vec<String> = quiet
            .iter()
            .take(3)
            .map(|p| {
                format!(
                    "{:.3} ({})",
                    p.margin,
                    describe_motion(p.motion, p.row, period_ms)
                )
            })
            .collect();
        println!(
            "\nthe largest margins of the normal runs without a false alarm (1 is the thresholds): {}",
            top.join(", ")
        );
        println!();
        println!(
            "| kind | runs with an event | detected (95 % interval) | delay median / p90, ms | from the first wrong reading, ms | raised by a CUSUM / a rate check / the contact check / a drive check | cause named right (the alarm's) | by the window's excess | false alarm before the event |"
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        for kind in kinds {
            let of: Vec<&Outcome> = outcomes
                .iter()
                .filter(|o| o.kind == kind && o.onset.is_some())
                .collect();
            if of.is_empty() {
                println!("| {kind:?} | 0 | - | - | - | - | - | - | - |");
                continue;
            }
            let mut delays = Vec::new();
            let mut visible_delays = Vec::new();
            let (mut cusum_raised, mut rate_raised, mut contact_raised, mut drive_raised) =
                (0, 0, 0, 0);
            let (mut right, mut window_right, mut early) = (0, 0, 0);
            for o in &of {
                let Some(f) = o.first[m] else { continue };
                if f.row < o.start {
                    early += 1;
                    continue;
                }
                let onset = o.onset.expect("an event");
                delays.push(f.row.saturating_sub(onset) as f64 * period_ms);
                if let Some(v) = o.visible {
                    visible_delays.push(f.row.saturating_sub(v) as f64 * period_ms);
                }
                cusum_raised += usize::from(f.by_cusum);
                rate_raised += usize::from(f.by_rate);
                contact_raised += usize::from(f.by_contact);
                drive_raised += usize::from(f.by_drive);
                right += usize::from(Some(f.cause) == o.expected);
                window_right += usize::from(Some(f.window_cause) == o.expected);
            }
            delays.sort_by(f64::total_cmp);
            visible_delays.sort_by(f64::total_cmp);
            let from_visible = median_and_p90(&visible_delays);
            let delay = median_and_p90(&delays);
            let (lo, hi) = wilson(delays.len(), of.len());
            println!(
                "| {kind:?} | {} | {} ({lo:.0}-{hi:.0} %) | {delay} | {from_visible} | {cusum_raised} / {rate_raised} / {contact_raised} / {drive_raised} | {right} / {} | {window_right} | {early} |",
                of.len(),
                delays.len(),
                delays.len(),
            );
        }
        // An event run is a normal run up to its cause: a raise before it is as false as one
        // in a normal run, and is listed the same way.
        let early: Vec<(&Outcome, First)> = outcomes
            .iter()
            .filter(|o| o.kind != RunKind::Normal && o.onset.is_some())
            .filter_map(|o| o.first[m].filter(|f| f.row < o.start).map(|f| (o, f)))
            .collect();
        if !early.is_empty() {
            println!();
        }
        for (o, f) in early {
            println!(
                "- {:?} run (seed {}), false alarm {} ms before its cause: {}",
                o.kind,
                o.seed,
                (o.start - f.row) as f64 * period_ms,
                describe_raise(&f, model, period_ms)
            );
        }
        println!();
    }
}

/// A raise in a line: when, in which motion, which statistic, what it named and what the
/// window held (a heavy-tailed group whose threshold is too low shows as the one that keeps
/// raising).
fn describe_raise(f: &First, model: &models::DbnModel, period_ms: f64) -> String {
    let by = if f.by_cusum {
        "a CUSUM"
    } else if f.by_rate {
        "a rate check"
    } else if f.by_contact {
        "the contact check"
    } else if f.by_drive {
        "a drive check"
    } else {
        "the smoothed NLL"
    };
    let top: Vec<String> = f
        .contributors
        .iter()
        .filter_map(|&(v, nats)| {
            let name = &model.schema.variables.get(usize::from(v))?.name;
            Some(format!("{name} {nats:.1}"))
        })
        .collect();
    format!(
        "at row {} ({:.2} s, {}), raised by {by}, naming {:?}; the window's top excess (nats): {}; the first of them over the last 100 rows: {:.4} to {:.4}",
        f.row,
        f.row as f64 * period_ms * 1e-3,
        describe_motion(f.motion, f.row, period_ms),
        f.cause,
        top.join(", "),
        f.top_range.0,
        f.top_range.1
    )
}
