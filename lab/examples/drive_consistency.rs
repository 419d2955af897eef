//! Measurement: how soon a motor's electrical relation sees an amplifier saturation or a
//! degraded drive, at a threshold no normal run reaches. Per motor, the torque reading (the
//! armature current times the torque constant) is fitted by least squares on normal runs (the
//! monitor's `drive_relations`, fitted by `models::relation_check` as `models train` does) to
//! the commanded voltage and the tachometer (this tick's and the last: the amplifier applies a
//! command for one tick, the inductance lags it): `τ(t) ≈ a·[V(t), V(t−1), ω(t), ω(t−1), 1]`.
//! A cut command, a higher resistance or a weaker motor breaks the relation; the statistic is
//! the residual's mean over the last `W` ticks, in units of the residual's normal deviation.
//! Thresholds: the largest |mean| per motor over the calibration runs, times a margin.
//!
//! `cargo run --release -p sabir-lab --example drive_consistency -- [FIT] [CALIBRATE] [PER_CASE]`

use std::sync::Mutex;

use models::relation_check::{FittedRelation, RelationMoments};
use sabir_config::{DriveParams, SabirConfig};
use sabir_lab::batch::{simulate_all, simulate_runs};
use sabir_lab::events::{LabeledRun, RunKind, specs};

const WINDOWS: [usize; 4] = [10, 20, 50, 100];
/// Two-sided CUSUM allowances (in residual deviations) measured beside the windowed means.
const ALLOWANCES: [f64; 3] = [0.5, 1.0, 2.0];
const MARGINS: [f64; 3] = [1.25, 1.5, 2.0];
/// The monitor's drive relations fitted by the models library (what `models train` does).
fn fit(runs: &[LabeledRun]) -> Vec<FittedRelation> {
    let relations = monitor::sabir_schema::drive_relations();
    let mut moments = RelationMoments::empty(&relations);
    for run in runs {
        moments.merge(&RelationMoments::of_trajectory(&relations, &run.trajectory));
    }
    moments.fit(&relations).expect("the drive relations fit")
}

/// Per window, per row, per motor: the standardized residual's mean over the window.
fn statistics(fit: &[FittedRelation], run: &LabeledRun) -> Vec<Vec<[f64; 5]>> {
    let n = run.trajectory.len();
    let mut z = vec![[0.0; 5]; n];
    for (r, zr) in z.iter_mut().enumerate().skip(1) {
        for (m, f) in fit.iter().enumerate() {
            let inputs = &f.relation.inputs;
            let predicted = f.coefficients[inputs.len()]
                + inputs
                    .iter()
                    .zip(&f.coefficients)
                    .map(|(i, a)| {
                        a * run.trajectory.row(r - usize::from(i.lag))[i.variable as usize]
                    })
                    .sum::<f64>();
            zr[m] = (run.trajectory.row(r)[f.relation.target as usize] - predicted) / f.sigma;
        }
    }
    WINDOWS
        .iter()
        .map(|&w| {
            let mut out = vec![[0.0; 5]; n];
            let mut sum = [0.0; 5];
            for r in 1..n {
                for m in 0..5 {
                    sum[m] += z[r][m];
                    if r > w {
                        sum[m] -= z[r - w][m];
                    }
                    out[r][m] = if r >= w { sum[m] / w as f64 } else { 0.0 };
                }
            }
            out
        })
        .chain(ALLOWANCES.iter().map(|&k| {
            let mut out = vec![[0.0; 5]; n];
            let (mut hi, mut lo) = ([0.0f64; 5], [0.0f64; 5]);
            for r in 1..n {
                for m in 0..5 {
                    hi[m] = (hi[m] + z[r][m] - k).max(0.0);
                    lo[m] = (lo[m] - z[r][m] - k).max(0.0);
                    out[r][m] = hi[m].max(lo[m]);
                }
            }
            out
        }))
        .collect()
}

/// A case's runs: (label, motor the fault acts on, first row it acts, statistics).
type Cases = Vec<(String, usize, usize, Vec<Vec<[f64; 5]>>)>;

type Change = (&'static str, fn(&mut DriveParams));
const CHANGES: [Change; 3] = [
    ("torque constant -30 %", |d| d.torque_constant *= 0.7),
    ("resistance +30 %", |d| d.resistance *= 1.3),
    ("link damping +30 %", |d| d.link_damping *= 1.3),
];

fn main() {
    let mut args = std::env::args().skip(1);
    let fit_runs: usize = args.next().map_or(50, |v| v.parse().unwrap());
    let calibrate: usize = args.next().map_or(100, |v| v.parse().unwrap());
    let per_case: usize = args.next().map_or(20, |v| v.parse().unwrap());
    let base: SabirConfig = sabir_config::load_or_default(None).unwrap().config;
    let ms = base.clock.period_ns as f64 * 1e-6;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let training = simulate_all(&base, &specs(fit_runs, &[], 2031), threads, "fit").unwrap();
    let fit = fit(&training);
    drop(training);
    for f in &fit {
        println!(
            "{}: coefficients {:?}, sigma {:.3e} N·m",
            f.relation.name, f.coefficients, f.sigma
        );
    }
    let labels: Vec<String> = WINDOWS
        .iter()
        .map(|w| format!("mean over W = {w}"))
        .chain(ALLOWANCES.iter().map(|k| format!("CUSUM, allowance {k}")))
        .collect();
    let peaks = Mutex::new(vec![[0.0f64; 5]; labels.len()]);
    let cases: Mutex<Cases> = Mutex::new(Vec::new());
    let all = specs(calibrate, &[(RunKind::Saturation, per_case)], 2032);
    simulate_runs(
        &base,
        &all,
        threads,
        "calibration and saturation",
        |_, run| {
            let s = statistics(&fit, &run);
            if run.spec.kind == RunKind::Normal {
                let mut p = peaks.lock().unwrap();
                for (w, rows) in s.iter().enumerate() {
                    for row in rows {
                        for m in 0..5 {
                            p[w][m] = p[w][m].max(row[m].abs());
                        }
                    }
                }
            } else if let (Some(on), Some(motor)) = (run.onset, run.motor) {
                cases
                    .lock()
                    .unwrap()
                    .push(("saturation".into(), motor, on, s));
            }
        },
    )
    .unwrap();
    for (name, change) in CHANGES {
        for j in 0..5 {
            let mut config = base.clone();
            change(&mut config.plant.joints[j].drive);
            simulate_runs(
                &config,
                &specs(per_case / 5, &[], 2033 + j as u64),
                threads,
                "",
                |_, run| {
                    cases
                        .lock()
                        .unwrap()
                        .push((name.into(), j, 0, statistics(&fit, &run)));
                },
            )
            .unwrap();
        }
    }
    let peaks = peaks.into_inner().unwrap();
    let cases = cases.into_inner().unwrap();
    for (w, label) in labels.iter().enumerate() {
        let p: Vec<String> = peaks[w].iter().map(|v| format!("{v:.2}")).collect();
        println!("{label}: normal max per motor: {}", p.join(" "));
        for margin in MARGINS {
            let mut names: Vec<&str> = cases.iter().map(|c| c.0.as_str()).collect();
            names.dedup();
            for name in names {
                let (mut delays, mut right, mut early, mut of) = (Vec::new(), 0, 0, 0);
                for (_, motor, on, s) in cases.iter().filter(|c| c.0 == name) {
                    of += 1;
                    let first = s[w].iter().enumerate().find_map(|(r, row)| {
                        (0..5)
                            .filter(|&m| row[m].abs() > peaks[w][m] * margin)
                            .max_by(|&a, &b| {
                                (row[a].abs() / peaks[w][a])
                                    .total_cmp(&(row[b].abs() / peaks[w][b]))
                            })
                            .map(|m| (r, m))
                    });
                    match first {
                        Some((r, _)) if r < *on => early += 1,
                        Some((r, m)) => {
                            delays.push((r - on) as f64 * ms);
                            right += usize::from(m == *motor);
                        }
                        None => {}
                    }
                }
                delays.sort_by(f64::total_cmp);
                let q = |p: f64| {
                    delays
                        .get(((delays.len().max(1) - 1) as f64 * p).round() as usize)
                        .copied()
                        .unwrap_or(f64::NAN)
                };
                if name == "saturation" {
                    println!("    delays {delays:?}");
                }
                println!(
                    "  margin {margin}: {name}: detected {}/{of} (motor right {right}), median {:.1} ms, p90 {:.1} ms, before onset {early}",
                    delays.len(),
                    q(0.5),
                    q(0.9)
                );
            }
        }
    }
}
