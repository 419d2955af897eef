//! k-step prediction: roll the model's means forward k steps from the newest state and measure
//! how unlikely the planned reference is along the way. At step j the score term is the NLL of
//! the reference tip position under a Gaussian centred on the rolled-out tip with variance
//! `j·σ²`, σ being the tip CPD's one-step standard deviation at that state: the uncertainty of j
//! independent steps, a stated approximation to the propagated covariance (which would also carry
//! the dynamics' gain). Each axis's squared-residual part is capped like the per-tick NLL. The
//! score is the average over the k steps; the lead is the first step whose term exceeds the
//! threshold. Pure, no IPC; no allocation after construction. The rollout runs on the model
//! packed (`models::compiled`), bit-identical to the model's own and a fraction of its cost.

use models::DbnModel;
use models::compiled::CompiledModel;
use sabir_protocol::PlannedMotion;
use sabir_protocol::schema::{HARDWARE_LEN, SW_TIP_POSE};
use sabir_protocol::trajectory::LineMotion;

/// The outcome of one rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Average tip NLL of the reference over the horizon (nats per step).
    pub score: f64,
    /// Steps until the first step over the threshold, if any.
    pub first_exceeding_step: Option<usize>,
}

/// Rolls a model forward and scores the planned reference.
#[derive(Debug, Clone)]
pub struct Predictor {
    /// Ticks per model step.
    lag: usize,
    /// The model packed: what the rollouts run on.
    packed: CompiledModel,
    /// The variables a rollout computes: the tip's and what it depends on, in prediction
    /// order (`CompiledModel::order_for`); the others (the Jacobian, the joint targets, ...:
    /// about half of HS's) cannot change the tip, and are not rolled.
    order: Vec<u32>,
    horizon: usize,
    /// Model steps of one rollout.
    steps: usize,
    /// Two states, the step's earlier and later one, swapped after each step: a rollout
    /// keeps no more (its score terms are taken as it goes), so it stays in the L1 cache
    /// however long the horizon.
    states: Vec<f64>,
    tip: [usize; 3],
    /// Seconds per tick: the model's own period (the monitor refuses a model of another one).
    period_s: f64,
}

impl Predictor {
    /// A predictor for `horizon` ticks (a multiple of the model's lag is used: `horizon / lag`
    /// steps).
    pub fn new(model: DbnModel, horizon: usize) -> Self {
        let w = model.width();
        let steps = (horizon / model.lag()).max(1);
        let tip = [0, 1, 2].map(|i| HARDWARE_LEN + SW_TIP_POSE + i);
        let packed = CompiledModel::new(&model);
        Self {
            states: vec![0.0; 2 * w],
            steps,
            horizon,
            tip,
            period_s: model.tick_period_ns as f64 * 1e-9,
            order: packed.order_for(&tip),
            packed,
            lag: model.lag(),
        }
    }

    /// The horizon in ticks.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Rolls out from `state` (of tick `tick`) and scores the reference of `plan` (holding its
    /// end pose after it ends). `threshold` sets the lead. No allocation.
    pub fn predict(
        &mut self,
        state: &[f64],
        tick: u64,
        plan: &PlannedMotion,
        threshold: f64,
    ) -> Prediction {
        let lag = self.lag;
        let steps = self.steps;
        let mut total = 0.0;
        let mut first = None;
        self.roll(state, tick, plan, |j, term| {
            if first.is_none() && term >= threshold {
                first = Some(j + 1);
            }
            total += term;
        });
        Prediction {
            score: total / steps as f64,
            first_exceeding_step: first.map(|s| s * lag),
        }
    }

    /// The scores of shorter horizons from the same rollout: `out[i]` is what a predictor of
    /// `prefixes[i]` steps (ascending, at most this one's) would score from `state`, bit for
    /// bit (the rollout's first steps do not depend on how many follow), for the cost of one
    /// rollout. No allocation.
    pub fn prefix_scores(
        &mut self,
        state: &[f64],
        tick: u64,
        plan: &PlannedMotion,
        prefixes: &[usize],
        out: &mut [f64],
    ) {
        debug_assert!(prefixes.windows(2).all(|w| w[0] <= w[1]));
        debug_assert!(prefixes.last().is_none_or(|&k| k <= self.steps));
        out.fill(f64::NAN);
        let mut total = 0.0;
        let mut next = 0;
        self.roll(state, tick, plan, |j, term| {
            total += term;
            while next < prefixes.len() && prefixes[next] == j + 1 {
                out[next] = total / (j + 1) as f64;
                next += 1;
            }
        });
    }

    /// Rolls the model's means forward from `state` and hands each step's score term (the
    /// reference tip's NLL about the rolled-out tip, variance growing with the step) to `each`.
    fn roll(
        &mut self,
        state: &[f64],
        tick: u64,
        plan: &PlannedMotion,
        mut each: impl FnMut(usize, f64),
    ) {
        let w = self.packed.width();
        let lag = self.lag;
        let Self {
            packed,
            order,
            steps,
            states,
            tip,
            period_s,
            ..
        } = self;
        let (front, back) = states.split_at_mut(w);
        front.copy_from_slice(state);
        let (mut prev, mut next) = (front, back);
        let line = LineMotion::from_plan(plan);
        for j in 0..*steps {
            // `models::compiled::CompiledModel::rollout`'s step j, from the state before it,
            // for the variables the tip depends on.
            packed.predict_in(order, prev, next);
            let at_tick = tick + ((j + 1) * lag) as u64;
            let t = at_tick.saturating_sub(plan.start_tick) as f64 * *period_s;
            let reference = line.pose_at(t);
            let mut term = 0.0;
            let spread = ((j + 1) as f64).sqrt();
            for (axis, &var) in tip.iter().enumerate() {
                if let Some((_, sigma)) = packed.mean_sigma(var, prev, next) {
                    let predicted = next[var];
                    let s = sigma * spread;
                    let r = (reference[axis] - predicted) / s;
                    term += (0.5 * r * r).min(models::linear::NLL_CAP)
                        + s.ln()
                        + 0.918_938_533_204_672_8;
                }
            }
            each(j, term);
            std::mem::swap(&mut prev, &mut next);
        }
    }
}
