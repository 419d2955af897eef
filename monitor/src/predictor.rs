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
    model: DbnModel,
    /// The model packed: what the rollouts run on.
    packed: CompiledModel,
    horizon: usize,
    scratch: Vec<f64>,
    rollout: Vec<f64>,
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
        Self {
            scratch: vec![0.0; w],
            rollout: vec![0.0; w * steps],
            horizon,
            tip,
            period_s: model.tick_period_ns as f64 * 1e-9,
            packed: CompiledModel::new(&model),
            model,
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
        let lag = self.model.lag();
        let steps = self.steps();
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
        debug_assert!(prefixes.last().is_none_or(|&k| k <= self.steps()));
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

    /// Steps of one rollout.
    fn steps(&self) -> usize {
        self.rollout.len() / self.model.width()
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
        let w = self.model.width();
        let lag = self.model.lag();
        let steps = self.steps();
        self.packed
            .rollout(state, steps, &mut self.scratch, &mut self.rollout);
        let line = LineMotion::from_plan(plan);
        for j in 0..steps {
            let prev: &[f64] = if j == 0 {
                state
            } else {
                &self.rollout[(j - 1) * w..j * w]
            };
            let at_tick = tick + ((j + 1) * lag) as u64;
            let t = at_tick.saturating_sub(plan.start_tick) as f64 * self.period_s;
            let reference = line.pose_at(t);
            let mut term = 0.0;
            let spread = ((j + 1) as f64).sqrt();
            for (axis, &var) in self.tip.iter().enumerate() {
                if let Some((_, sigma)) =
                    self.packed
                        .mean_sigma(var, prev, &self.rollout[j * w..(j + 1) * w])
                {
                    let predicted = self.rollout[j * w + var];
                    let s = sigma * spread;
                    let r = (reference[axis] - predicted) / s;
                    term += (0.5 * r * r).min(models::linear::NLL_CAP)
                        + s.ln()
                        + 0.918_938_533_204_672_8;
                }
            }
            each(j, term);
        }
    }
}
