//! The lookahead predictor in the lab: its training samples from simulated runs (features at a
//! point, the tip's deviation from the plan `k` ticks later), its per-run maxima on held-out runs
//! (for the per-horizon thresholds), and its scores at the points of a test run.
//!
//! The reference `k` ticks ahead is that of the plan in force then: a run's plans are all known
//! once it is simulated, and they are the task's decomposition, which is fixed when the task is
//! accepted. Online the monitor never needs it: the score is the NLL of zero deviation under the
//! predicted deviation, computed from the present alone.

use models::DbnModel;
use models::calibration::calibrate_maxima_with_tail;
use models::lookahead::{Lookahead, LookaheadFitter};
use monitor::tip_lookahead::{self, CONTEXTS, FeatureSet, HORIZONS, MAX_FEATURES, PlanReference};

use crate::events::LabeledRun;

/// Rows between two training samples or scored points of a run (the monitor's).
pub const STRIDE: usize = monitor::tip_lookahead::POINT_STRIDE;

/// A fitter sized for SABiR's lookahead of `set`.
pub fn fitter(set: FeatureSet) -> LookaheadFitter {
    LookaheadFitter::new(
        set.count(),
        tip_lookahead::TARGETS.len(),
        HORIZONS.len(),
        CONTEXTS,
    )
}

/// Fits the lookahead of `set` from the samples in `fitter`.
pub fn fit(
    set: FeatureSet,
    fitter: &LookaheadFitter,
) -> Result<Lookahead, models::lookahead::LookaheadError> {
    fitter.fit(
        set.name(),
        set.names(),
        tip_lookahead::TARGETS
            .iter()
            .map(|s| (*s).to_owned())
            .collect(),
        &HORIZONS,
    )
}

/// The features of `run`'s row `row` under the plan in force, if one is (into `x`).
fn point(
    run: &LabeledRun,
    set: FeatureSet,
    row: usize,
    period_s: f64,
    x: &mut [f64; MAX_FEATURES],
) -> Option<()> {
    let plan = run.plan_at(row)?;
    let tick = run.first_tick + row as u64;
    tip_lookahead::features(
        set,
        run.trajectory.row(row),
        &PlanReference::new(plan, period_s),
        tick,
        x,
    );
    Some(())
}

/// Adds `run`'s samples (every [`STRIDE`] rows with a plan in force) to `fitter`.
pub fn add_samples(run: &LabeledRun, set: FeatureSet, period_s: f64, fitter: &mut LookaheadFitter) {
    let mut x = [0.0; MAX_FEATURES];
    let n = run.trajectory.len();
    for row in (0..n).step_by(STRIDE) {
        if point(run, set, row, period_s, &mut x).is_none() {
            continue;
        }
        let c = tip_lookahead::context(run.trajectory.row(row));
        for (h, &k) in HORIZONS.iter().enumerate() {
            let later = row + k as usize;
            if later >= n {
                break;
            }
            let Some(plan) = run.plan_at(later) else {
                continue;
            };
            let y = tip_lookahead::deviation(
                run.trajectory.row(later),
                &PlanReference::new(plan, period_s),
                run.first_tick + later as u64,
            );
            fitter.add(h, c, &x[..set.count()], &y);
        }
    }
}

/// The prediction scores of `run` at every [`STRIDE`]-th row with a plan in force: (row, score
/// per horizon).
pub fn scores(
    look: &Lookahead,
    set: FeatureSet,
    run: &LabeledRun,
    period_s: f64,
) -> Vec<(usize, [f64; HORIZONS.len()])> {
    let mut x = [0.0; MAX_FEATURES];
    let mut out = Vec::with_capacity(run.trajectory.len() / STRIDE + 1);
    for row in (0..run.trajectory.len()).step_by(STRIDE) {
        if point(run, set, row, period_s, &mut x).is_none() {
            continue;
        }
        let c = tip_lookahead::context(run.trajectory.row(row));
        out.push((
            row,
            std::array::from_fn(|h| look.score(h, c, &x[..set.count()])),
        ));
    }
    out
}

/// The largest score per horizon over `run` (for the thresholds).
pub fn run_maxima(
    look: &Lookahead,
    set: FeatureSet,
    run: &LabeledRun,
    period_s: f64,
) -> [f64; HORIZONS.len()] {
    let mut max = [f64::NEG_INFINITY; HORIZONS.len()];
    for (_, s) in scores(look, set, run, period_s) {
        for h in 0..HORIZONS.len() {
            max[h] = max[h].max(s[h]);
        }
    }
    max
}

/// The predicted tip position `HORIZONS[h]` ticks after `row` (the plan's reference then plus
/// the predicted deviation) and the actual one, if the run lasts that long.
pub fn predicted_and_actual(
    look: &Lookahead,
    set: FeatureSet,
    run: &LabeledRun,
    row: usize,
    h: usize,
    period_s: f64,
) -> Option<([f64; 3], [f64; 3])> {
    let mut x = [0.0; MAX_FEATURES];
    point(run, set, row, period_s, &mut x)?;
    let later = row + HORIZONS[h] as usize;
    if later >= run.trajectory.len() {
        return None;
    }
    let plan = run.plan_at(later)?;
    let tick = run.first_tick + later as u64;
    let reference = PlanReference::new(plan, period_s).position(tick);
    let mut e = [0.0; 3];
    look.predict(
        h,
        tip_lookahead::context(run.trajectory.row(row)),
        &x[..set.count()],
        &mut e,
    );
    let tip = monitor::tip_lookahead::deviation(
        run.trajectory.row(later),
        &PlanReference::new(plan, period_s),
        tick,
    );
    Some((
        std::array::from_fn(|i| reference[i] + e[i]),
        std::array::from_fn(|i| reference[i] + tip[i]),
    ))
}

/// Calibrates each horizon's prediction threshold from the held-out runs' maxima (as the
/// detection threshold, at β / 3 per horizon, so that P(a normal run raises a prediction alarm
/// at any horizon) ≤ β), and says what came of it.
pub fn calibrate(
    m: &mut DbnModel,
    maxima: &[[f64; HORIZONS.len()]],
    beta: f64,
    source: &str,
) -> String {
    let Some(look) = &mut m.lookahead else {
        return "  no lookahead predictor".into();
    };
    let mut parts = Vec::new();
    for (h, &k) in HORIZONS.iter().enumerate() {
        // β shared between the horizons: P(a normal run raises a prediction alarm at any
        // horizon) ≤ β.
        let beta = beta / HORIZONS.len() as f64;
        let cal =
            calibrate_maxima_with_tail(maxima.iter().map(|m| m[h]).collect(), 1, beta, source);
        let ok = cal.runs > 0 && cal.threshold.is_finite();
        parts.push(if ok {
            format!("k = {k}: {:.2}", cal.threshold)
        } else {
            format!("k = {k}: not calibrated")
        });
        look.calibration[h] = ok.then_some(cal);
    }
    format!(
        "  lookahead predictor ({}, {} features): prediction thresholds (nats) {}",
        look.feature_set,
        look.features.len(),
        parts.join(", ")
    )
}
