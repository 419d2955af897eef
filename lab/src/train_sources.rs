//! Where `models train` takes its runs from, in their roles (training, tree pruning, held-out):
//! simulated on the fly (`--simulate N`) or read from a dataset directory (`--data DIR`).

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use models::ModelKind;
use models::lookahead::LookaheadFitter;
use models::parallel::parallel_map;
use models::stream::{TrainingInput, TrainingInputBuilder, TransitionSample};
use monitor::tip_lookahead::FeatureSet;
use sabir_config::LoadedConfig;
use std::sync::Mutex;
use tracing::info;

use crate::batch::{Progress, simulate_runs};
use crate::dataset_dir::{self, Split};
use crate::error::CliError;
use crate::events::{RunKind, specs};
use crate::held_out::HeldOut;
use crate::held_out::ROWS_PER_RUN;
use crate::lookahead;
use crate::sabir::sabir_schema;

use crate::train_args::TrainArgs;

/// The state variable that says a task runs (its action code, 0 when idle): the training
/// envelope takes the task parameters' ranges from those rows only.
const ACTION: usize = sabir_protocol::schema::HARDWARE_LEN + sabir_protocol::schema::SW_ACTION;

/// The task parameters the training envelope checks: every parameter but the needle axes'
/// x-components. For a needle pointing into the tissue that component is √(1 − dy² − dz²),
/// fixed by the two others, and largest (1) for a needle straight along x, the centre of the
/// training tasks' angles, which a range around the drawn values would leave outside.
pub fn envelope_variables() -> Vec<usize> {
    sabir_protocol::schema::state_schema()
        .iter()
        .enumerate()
        .filter(|(_, v)| {
            v.group == sabir_protocol::schema::Group::Parameter && !v.name.ends_with("_dx")
        })
        .map(|(i, _)| i)
        .collect()
}

/// Training, pruning and held-out data, and where they came from. Training and pruning data are
/// streamed into moments and samples; held-out runs are produced after training.
pub(crate) struct Sources {
    pub(crate) train: TrainingInput,
    pub(crate) validation: TransitionSample,
    pub(crate) held_out: HeldOut,
    pub(crate) source: String,
    pub(crate) note: String,
    pub(crate) held_out_note: String,
    pub(crate) events_in_training: usize,
    /// The tick period of the data, ns.
    pub(crate) period_ns: u64,
    /// The lookahead's training samples (simulated runs only: recordings hold no plans).
    pub(crate) lookahead: Option<LookaheadFitter>,
}

/// The drive checks' relations, unless `--no-drive-check` or the model is HWOnly (the commanded
/// voltage is the software state's, which HWOnly does not read): fitted on the training runs.
fn drive_relations(args: &TrainArgs) -> Vec<models::relation_check::Relation> {
    if args.no_drive_check || ModelKind::from(args.model) == ModelKind::HwOnly {
        Vec::new()
    } else {
        monitor::sabir_schema::drive_relations()
    }
}

pub(crate) fn simulated(
    args: &TrainArgs,
    n: usize,
    loaded: &LoadedConfig,
    kind: ModelKind,
) -> Result<Sources, CliError> {
    let lag = kind.lag();
    let c = &loaded.config;
    let t = args.threads;
    let schema = sabir_schema();
    info!(
        trajectories = n,
        seed = args.seed,
        "simulating normal training trajectories"
    );
    let period_s = c.clock.period_ns as f64 * 1e-9;
    let set = FeatureSet::for_kind(kind);
    // Each run's lookahead samples by its index, merged in run order like the builder's
    // moments: the fit is the same whichever thread finished first.
    let stream = |count: usize,
                  seed: u64,
                  label: &str,
                  samples: Option<&[Mutex<Option<LookaheadFitter>>]>|
     -> Result<TrainingInput, CliError> {
        let stride = TrainingInputBuilder::stride_for(count, ROWS_PER_RUN, args.tree_rows);
        let builder = TrainingInputBuilder::new(schema.clone(), lag, count, stride)
            .with_envelope(envelope_variables(), ACTION)
            .with_relations(drive_relations(args));
        simulate_runs(c, &specs(count, &[], seed), t, label, |i, run| {
            builder.add(i, &run.trajectory);
            if let Some(slots) = samples {
                let mut own = lookahead::fitter(set);
                lookahead::add_samples(&run, set, period_s, &mut own);
                *slots[i].lock().expect("no poison") = Some(own);
            }
        })?;
        Ok(builder.finish())
    };
    let samples: Vec<Mutex<Option<LookaheadFitter>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let train = stream(n, args.seed, "training runs", Some(&samples))?;
    let mut fitter = lookahead::fitter(set);
    for slot in samples {
        if let Some(part) = slot.into_inner().expect("no poison") {
            fitter.merge(&part);
        }
    }
    let validation = stream(
        (n / 4).max(2),
        args.seed ^ 0x00BA_D5EE_D000,
        "pruning runs",
        None,
    )?;
    let held_seed = args.seed ^ 0x005E_ED0F_7E57;
    Ok(Sources {
        train,
        validation: validation.sample,
        held_out: HeldOut::Simulated {
            count: args.held_out,
            seed: held_seed,
        },
        source: "simulation".into(),
        note: format!("config {}; normal insert tasks", loaded.origin.display()),
        held_out_note: format!("{} simulated normal runs, seed {held_seed}", args.held_out),
        events_in_training: 0,
        period_ns: loaded.config.clock.period_ns,
        lookahead: Some(fitter),
    })
}

pub(crate) fn from_directory(
    args: &TrainArgs,
    dir: &Path,
    lag: usize,
) -> Result<Sources, CliError> {
    let manifest = dataset_dir::read_manifest(dir)?;
    let schema = sabir_schema();
    let stream = |which: Split| -> Result<TrainingInput, CliError> {
        let runs = dataset_dir::runs_in(&manifest, which);
        let rows: usize = runs.iter().map(|(_, e)| e.rows).sum();
        let stride = rows.div_ceil(args.tree_rows.max(1)).max(1);
        let builder = TrainingInputBuilder::new(schema.clone(), lag, runs.len(), stride)
            .with_envelope(envelope_variables(), ACTION)
            .with_relations(drive_relations(args));
        let progress = Progress::new(&format!("reading {which:?} runs"), runs.len());
        let done = AtomicUsize::new(0);
        let results = parallel_map(runs.len(), args.threads, &|k| {
            let r = dataset_dir::read_run(dir, runs[k].1).map(|t| builder.add(k, &t));
            progress.show(done.fetch_add(1, Ordering::Relaxed) + 1);
            r
        });
        progress.finish();
        results.into_iter().collect::<Result<Vec<()>, _>>()?;
        Ok(builder.finish())
    };
    let train = stream(Split::Train)?;
    let validation = stream(Split::Validation)?;
    let held: Vec<dataset_dir::RunEntry> = dataset_dir::runs_in(&manifest, Split::HeldOut)
        .into_iter()
        .map(|(_, e)| e.clone())
        .collect();
    let events_in_training = dataset_dir::runs_in(&manifest, Split::Train)
        .iter()
        .filter(|(_, e)| e.kind != RunKind::Normal)
        .count();
    Ok(Sources {
        train,
        validation: validation.sample,
        held_out_note: format!(
            "{} normal runs of {} (every 10th)",
            held.len(),
            dir.display()
        ),
        held_out: HeldOut::Recorded {
            dir: dir.to_owned(),
            entries: held,
        },
        source: format!("recordings in {}", dir.display()),
        note: format!(
            "dataset seed {}, made by `{}`; {} runs",
            manifest.seed,
            manifest.created_by,
            manifest.runs.len()
        ),
        events_in_training,
        period_ns: manifest.period_ns,
        lookahead: None,
    })
}
