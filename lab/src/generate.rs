//! `models generate`: simulates normal and event runs in parallel and writes them as a dataset
//! directory (see [`crate::dataset_dir`]).

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use clap::Args;

use crate::dataset_dir::{self, Manifest, RunEntry};
use crate::error::CliError;
use crate::events::{self, RunKind};
use crate::sabir::sabir_schema;

/// Arguments of `models generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Configuration file (the built-in defaults if not given).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Directory to write (created; must not already hold a manifest).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Normal runs.
    #[arg(long, value_name = "N")]
    normal: usize,
    /// Event runs per kind, e.g. `encoder=2,sweep=2,oow=1,slip=1` (kinds: encoder, sweep, oow,
    /// slip, saturation, noise, encoder-zero). Default: the paper's 1.25 % of all runs, dealt to
    /// encoder, sweep and oow in turn.
    #[arg(long, value_name = "KIND=N,...")]
    faults: Option<String>,
    /// Seed of the whole set.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
}

/// Parses `encoder=2,sweep=1`.
pub fn parse_mix(text: &str) -> Result<Vec<(RunKind, usize)>, String> {
    let mut out: Vec<(RunKind, usize)> = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, count) = part
            .split_once('=')
            .ok_or_else(|| format!("`{part}`: expected KIND=COUNT"))?;
        let kind = RunKind::parse(name.trim())
            .filter(|k| *k != RunKind::Normal)
            .ok_or_else(|| {
                format!(
                    "`{name}` is not an event kind (encoder, sweep, oow, slip, saturation, noise, encoder-zero)"
                )
            })?;
        let count: usize = count
            .trim()
            .parse()
            .map_err(|_| format!("`{part}`: the count is not a whole number"))?;
        if out.iter().any(|(k, _)| *k == kind) {
            return Err(format!("`{name}` is given twice"));
        }
        out.push((kind, count));
    }
    Ok(out)
}

/// Runs `models generate`.
pub fn generate(args: GenerateArgs) -> Result<(), CliError> {
    let loaded = sabir_config::load_or_default(args.config.as_deref())?;
    let mix = match &args.faults {
        Some(text) => parse_mix(text).map_err(CliError::Usage)?,
        None => events::default_event_mix(args.normal),
    };
    if args.out.join("manifest.json").exists() {
        return Err(CliError::Usage(format!(
            "{} already holds a dataset (manifest.json); choose another directory",
            args.out.display()
        )));
    }
    std::fs::create_dir_all(&args.out).map_err(|source| dataset_dir::DatasetDirError::Io {
        path: args.out.clone(),
        source,
    })?;
    let specs = events::specs(args.normal, &mix, args.seed);
    let period_ns = loaded.config.clock.period_ns;
    let entries: Vec<Mutex<Option<RunEntry>>> = specs.iter().map(|_| Mutex::new(None)).collect();
    let write_error: Mutex<Option<dataset_dir::DatasetDirError>> = Mutex::new(None);
    let t0 = Instant::now();
    crate::batch::simulate_runs(&loaded.config, &specs, args.threads, "runs", |i, run| {
        match dataset_dir::write_run(&args.out, i, &run, period_ns) {
            Ok(e) => *entries[i].lock().expect("no poison") = Some(e),
            Err(e) => {
                write_error.lock().expect("no poison").get_or_insert(e);
            }
        }
    })?;
    if let Some(e) = write_error.into_inner().expect("no poison") {
        return Err(e.into());
    }
    let runs: Vec<RunEntry> = entries
        .into_iter()
        .map(|e| {
            e.into_inner()
                .expect("no poison")
                .expect("every run written")
        })
        .collect();
    let mut counts = std::collections::BTreeMap::new();
    for r in &runs {
        *counts.entry(r.kind.name().to_owned()).or_insert(0usize) += 1;
    }
    let missed: Vec<(String, RunKind)> = runs
        .iter()
        .filter(|r| r.kind != RunKind::Normal && r.onset_row.is_none())
        .map(|r| (r.file.clone(), r.kind))
        .collect();
    let rows: usize = runs.iter().map(|r| r.rows).sum();
    let manifest = Manifest {
        format: dataset_dir::MANIFEST_FORMAT,
        seed: args.seed,
        created_by: std::env::args().collect::<Vec<_>>().join(" "),
        schema_hash: format!("{:016x}", sabir_schema().hash()),
        period_ns,
        config: loaded.effective_toml(),
        counts: counts.clone(),
        runs,
    };
    dataset_dir::write_manifest(&args.out, &manifest)?;
    let listed: Vec<String> = counts.iter().map(|(k, n)| format!("{k} {n}")).collect();
    sabir_protocol::outln!(
        "dataset written to {}: {} runs ({}), {rows} rows, in {:.1} s",
        args.out.display(),
        manifest.runs.len(),
        listed.join(", "),
        t0.elapsed().as_secs_f64()
    );
    for (file, kind) in missed {
        sabir_protocol::outln!(
            "  note: {file} ({}) never showed its event; it is recorded with no positive rows",
            kind.name()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_mixes_parse_and_bad_ones_say_what_is_wrong() {
        assert_eq!(
            parse_mix("encoder=2, sweep=1,oow=0").unwrap(),
            vec![
                (RunKind::Encoder, 2),
                (RunKind::Sweep, 1),
                (RunKind::Oow, 0)
            ]
        );
        assert!(parse_mix("encoder").unwrap_err().contains("KIND=COUNT"));
        assert!(
            parse_mix("normal=3")
                .unwrap_err()
                .contains("not an event kind")
        );
        assert!(parse_mix("sweep=x").unwrap_err().contains("whole number"));
        assert!(parse_mix("oow=1,oow=2").unwrap_err().contains("twice"));
    }
}
