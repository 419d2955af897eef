//! Simulating many labeled runs on worker threads, with a progress line.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use sabir_config::SabirConfig;

use crate::events::{LabeledRun, RunError, RunSpec, simulate_run};

/// Simulates `specs` on `threads` threads, handing each finished run (with its index) to
/// `sink` from the worker that ran it; a progress line on standard error counts them (none
/// with an empty `label`).
pub fn simulate_runs<F>(
    config: &SabirConfig,
    specs: &[RunSpec],
    threads: usize,
    label: &str,
    sink: F,
) -> Result<(), RunError>
where
    F: Fn(usize, LabeledRun) + Sync,
{
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failure: Mutex<Option<RunError>> = Mutex::new(None);
    let progress = Progress::new(label, specs.len());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= specs.len() || failure.lock().expect("no poison").is_some() {
                        break;
                    }
                    match simulate_run(config, specs[i]) {
                        Ok(run) => sink(i, run),
                        Err(e) => {
                            failure.lock().expect("no poison").get_or_insert(e);
                            break;
                        }
                    }
                    progress.show(done.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        }
    });
    progress.finish();
    match failure.into_inner().expect("no poison") {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Simulates `specs` and returns the runs in spec order.
pub fn simulate_all(
    config: &SabirConfig,
    specs: &[RunSpec],
    threads: usize,
    label: &str,
) -> Result<Vec<LabeledRun>, RunError> {
    let slots: Vec<Mutex<Option<LabeledRun>>> = specs.iter().map(|_| Mutex::new(None)).collect();
    simulate_runs(config, specs, threads, label, |i, run| {
        *slots[i].lock().expect("no poison") = Some(run);
    })?;
    Ok(slots
        .into_iter()
        .map(|s| {
            s.into_inner()
                .expect("no poison")
                .expect("every run finished")
        })
        .collect())
}

/// A progress line on standard error: redrawn in place on a terminal, every 10 % otherwise.
pub struct Progress {
    label: String,
    total: usize,
    tty: bool,
    start: std::time::Instant,
}

impl Progress {
    /// A progress line for `total` items.
    pub fn new(label: &str, total: usize) -> Self {
        Self {
            label: label.to_owned(),
            total,
            tty: std::io::stderr().is_terminal(),
            start: std::time::Instant::now(),
        }
    }

    /// Shows that `done` items are finished (nothing for an empty label).
    pub fn show(&self, done: usize) {
        if self.label.is_empty() {
            return;
        }
        let step = (self.total / 10).max(1);
        let elapsed = self.start.elapsed().as_secs_f64();
        if self.tty {
            eprint!(
                "\r{}: {done}/{} ({elapsed:.0} s)   ",
                self.label, self.total
            );
        } else if done.is_multiple_of(step) || done == self.total {
            eprintln!("{}: {done}/{} ({elapsed:.0} s)", self.label, self.total);
        }
    }

    /// Ends the line.
    pub fn finish(&self) {
        if self.tty && self.total > 0 && !self.label.is_empty() {
            eprintln!();
        }
    }
}
