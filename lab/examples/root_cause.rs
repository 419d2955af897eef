//! Root cause, measured: how often a detection alarm names the faulted motor (encoder, dropped
//! encoder, tendon slip, saturation, noise) or the right subsystem (sweep: needle and tissue;
//! out-of-workspace target: kinematics), through the monitor's own scorer
//! (`monitor::scorer::Scorer`) at the model's deployable threshold.
//!
//! Four explanations of the same first detection alarm are compared:
//! - `window excess, group mean` (what the monitor publishes): each variable's mean excess NLL
//!   over the smoothing window, the cause the group whose variables are furthest in excess on
//!   average (`monitor::explanation::explain`);
//! - `window excess, group sum`: the same, the cause the group with the largest sum;
//! - `tick excess`: the excess terms of the alarm's tick alone, grouped by their mean;
//! - `tick NLL`: the raw NLL terms of the alarm's tick (what alarms carried before), grouped by
//!   their mean.
//!
//! `cargo run --release -p sabir-lab --example root_cause -- MODEL.dbn [RUNS_PER_KIND] [SEED]`

use models::file;
use monitor::explanation::{GroupRule, explain, explain_with};
use monitor::scorer::Scorer;
use sabir_lab::batch::simulate_all;
use sabir_lab::events::{LabeledRun, RunKind, specs};
use sabir_lab::sabir::sabir_schema;
use sabir_protocol::{AlarmKind, AlarmState, Cause};

/// The explanations compared.
const METHODS: [&str; 4] = [
    "window excess, group mean (the monitor)",
    "window excess, group sum",
    "tick excess",
    "tick NLL",
];

/// What a run's first detection said, per method.
struct Finding {
    delay_ms: f64,
    causes: [Cause; 4],
}

/// Feeds `run` through a fresh scorer; the first detection raised at or after the event's
/// cause (a raise before it is a false alarm and ends the run's count).
fn first_detection(
    model: &models::DbnModel,
    config: &sabir_config::SabirConfig,
    run: &LabeledRun,
) -> Result<Option<Finding>, String> {
    let mut scorer = Scorer::new(model.clone(), &config.monitor, config.clock.period_ns, 1)
        .map_err(|e| e.to_string())?;
    let predicted: Vec<bool> = model.cpds.iter().map(Option::is_some).collect();
    let start = run.cause.or(run.onset).unwrap_or(usize::MAX);
    let period_ms = config.clock.period_ns as f64 * 1e-6;
    for r in 0..run.trajectory.len() {
        let tick = run.first_tick + r as u64;
        let result = scorer.process(tick, run.trajectory.row(r));
        let Some(a) = result.alarms[0] else { continue };
        if a.kind != AlarmKind::Detection || a.state != AlarmState::Raised {
            continue;
        }
        if r < start {
            return Ok(None);
        }
        let tick_nll = explain(scorer.per_variable(), &predicted).cause;
        let window_sum = explain_with(scorer.window_excess(), &predicted, GroupRule::Sum).cause;
        let window = a.cause;
        // The tick's excess: its NLL terms less each CPD's normalizer and expectation, i.e.
        // what the window holds for this tick; recomputed here from the two slices.
        let lag = model.lag();
        let mut per_var = vec![0.0; model.width()];
        let mut excess = vec![0.0; model.width()];
        let tick_excess = if r >= lag {
            model.score_with_excess(
                run.trajectory.row(r - lag),
                run.trajectory.row(r),
                &mut per_var,
                &mut excess,
            );
            explain(&excess, &predicted).cause
        } else {
            Cause::Unexplained
        };
        return Ok(Some(Finding {
            delay_ms: (r - run.onset.unwrap_or(r).min(r)) as f64 * period_ms,
            causes: [window, window_sum, tick_excess, tick_nll],
        }));
    }
    Ok(None)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: root_cause MODEL.dbn [RUNS_PER_KIND] [SEED]");
    let runs: usize = args
        .next()
        .map_or(20, |s| s.parse().expect("RUNS_PER_KIND is a number"));
    let seed: u64 = args
        .next()
        .map_or(77, |s| s.parse().expect("SEED is a number"));
    let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
    let config = sabir_config::load_or_default(None)
        .expect("the default configuration")
        .config;
    let kinds = [
        RunKind::Encoder,
        RunKind::EncoderZero,
        RunKind::Slip,
        RunKind::Saturation,
        RunKind::Noise,
        RunKind::Sweep,
        RunKind::Oow,
    ];
    let plan: Vec<(RunKind, usize)> = kinds.iter().map(|&k| (k, runs)).collect();
    let specs = specs(0, &plan, seed);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let all = simulate_all(&config, &specs, threads, "root-cause runs").expect("the runs simulate");
    println!(
        "model {} ({path}), {runs} runs per kind, seed {seed}: the first detection alarm at the deployable threshold, and the cause each explanation names\n",
        model.kind.name()
    );
    println!(
        "| kind | expected | detected | median delay | {} | causes named (the monitor's) |",
        METHODS.map(|m| format!("right, {m}")).join(" | ")
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut totals = [0usize; 4];
    let mut detected_total = 0;
    for kind in kinds {
        let of_kind: Vec<&LabeledRun> = all.iter().filter(|r| r.spec.kind == kind).collect();
        let with_event: Vec<&&LabeledRun> = of_kind.iter().filter(|r| r.onset.is_some()).collect();
        let mut right = [0usize; 4];
        let mut detected = 0;
        let mut named: std::collections::BTreeMap<String, usize> = Default::default();
        let mut delays = Vec::new();
        for run in &with_event {
            let Some(f) = first_detection(&model, &config, run).expect("the model arms") else {
                continue;
            };
            detected += 1;
            delays.push(f.delay_ms);
            let want = run.expected_cause();
            for (k, &c) in f.causes.iter().enumerate() {
                right[k] += usize::from(Some(c) == want);
            }
            let label = if Some(f.causes[0]) == want {
                "right".to_owned()
            } else {
                f.causes[0].describe()
            };
            *named.entry(label).or_default() += 1;
        }
        detected_total += detected;
        for k in 0..4 {
            totals[k] += right[k];
        }
        let want = match kind {
            RunKind::Sweep => "needle and tissue",
            RunKind::Oow => "kinematics",
            _ => "the faulted motor",
        };
        let named: Vec<String> = named.iter().map(|(c, n)| format!("{c} {n}")).collect();
        delays.sort_by(f64::total_cmp);
        let median = delays
            .get(delays.len() / 2)
            .map_or("–".to_owned(), |d| format!("{d:.0} ms"));
        println!(
            "| {} | {want} | {detected}/{} | {median} | {} | {} |",
            kind.name(),
            with_event.len(),
            right.map(|r| format!("{r}/{detected}")).join(" | "),
            named.join(", ")
        );
    }
    println!(
        "\nall kinds: {} detections; right cause: {}",
        detected_total,
        (0..4)
            .map(|k| format!(
                "{} {}/{} ({:.0} %)",
                METHODS[k],
                totals[k],
                detected_total,
                100.0 * totals[k] as f64 / detected_total.max(1) as f64
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
}
