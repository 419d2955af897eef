//! Parent selection by Sparse Candidate (Friedman, Nachman & Pe'er 1999), for a first-order DBN
//! whose edges all go from slice t to slice t+lag (so the candidate graph is bipartite and
//! acyclic, and Maximize splits into one subset search per child).
//!
//! - **Restrict**: each child's candidate set is its current parents plus the variables with the
//!   largest log-likelihood gain given them (on the first round, given nothing: mutual
//!   information), up to `candidates` in all; its own previous value is always a candidate.
//! - **Maximize**: greedy forward selection inside the candidate set, adding the best gain while it
//!   beats the BIC penalty `½ ln N_eff` (with `N_eff = N / autocorrelation_ticks`, because 2 kHz
//!   samples are far from independent) and the parent limit allows.
//!
//! Gains come from the standardized covariance alone: with `c_j = Cov(y, x_j | Pa)` and
//! `d_j = Var(x_j | Pa)`, adding `j` lowers the residual variance by `c_j²/d_j`, and the gain is
//! `(N/2) ln(RSS(Pa) / RSS(Pa ∪ j))`. The rounds repeat until no parent set changes.

use nalgebra::{DMatrix, DVector};
use tracing::info;

use crate::linear::Standardized;
use crate::parallel::parallel_map;

/// Settings of the search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchSettings {
    /// Candidate-set size per child (k).
    pub candidates: usize,
    /// Parent limit per child (p ≤ k).
    pub max_parents: usize,
    /// Ticks over which samples are taken as correlated, for `N_eff`.
    pub autocorrelation_ticks: f64,
    /// Round limit.
    pub max_rounds: usize,
    /// Worker threads: children are searched in parallel within a round (the result does not
    /// depend on it).
    pub threads: usize,
    /// Ridge of the standardized regressions (see [`Standardized::ridge`]).
    pub ridge: f64,
    /// Whether software children may also condition on the later slice's hardware variables
    /// (intra-slice edges): the controller computes its software state from the reading of the
    /// same tick, which earlier-slice parents can only approximate.
    pub intra_slice: bool,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            candidates: 12,
            max_parents: 6,
            autocorrelation_ticks: 100.0,
            max_rounds: 10,
            threads: 1,
            ridge: crate::linear::DEFAULT_RIDGE,
            intra_slice: false,
        }
    }
}

/// The score of one round, for the training log.
#[derive(Debug, Clone, PartialEq)]
pub struct Round {
    /// Round number from 1.
    pub round: usize,
    /// Total log-likelihood of the children (standardized units, up to a constant).
    pub log_likelihood: f64,
    /// Children whose parent set changed.
    pub changed: usize,
}

/// Gains `(N/2) ln(v / (v − c_j²/d_j))` of adding each of `pool` to `parents` for child `y`;
/// NaN where a candidate is (near) collinear with the parents.
fn gains(s: &Standardized, y: usize, parents: &[usize], pool: &[usize]) -> Vec<f64> {
    let n = s.count as f64;
    let Some((v, _)) = s.regress(y, parents) else {
        return vec![f64::NAN; pool.len()];
    };
    let p = parents.len();
    // S = R_PP⁻¹ through its Cholesky factor.
    let chol = if p > 0 {
        let mut g = DMatrix::zeros(p, p);
        for (a, &i) in parents.iter().enumerate() {
            for (b, &j) in parents.iter().enumerate() {
                g[(a, b)] = s.r[(i, j)];
            }
            g[(a, a)] += 1e-9;
        }
        g.cholesky()
    } else {
        None
    };
    let r_py = DVector::from_iterator(p, parents.iter().map(|&i| s.r[(i, y)]));
    let u = chol.as_ref().map(|c| c.solve(&r_py));
    pool.iter()
        .map(|&j| {
            let (mut c, mut d) = (s.r[(j, y)], s.r[(j, j)]);
            if let (Some(ch), Some(u)) = (&chol, &u) {
                let r_jp = DVector::from_iterator(p, parents.iter().map(|&i| s.r[(j, i)]));
                c -= r_jp.dot(u);
                d -= r_jp.dot(&ch.solve(&r_jp));
            }
            if d < 1e-10 || v <= 0.0 {
                return f64::NAN;
            }
            let new_v = (v - c * c / d).max(v * 1e-15);
            0.5 * n * (v / new_v).ln()
        })
        .collect()
}

/// Selects parents for each child.
///
/// `children` are coordinates of the later slice (`n + i`); `allowed_parents[k]` are the
/// coordinates child k may condition on: earlier-slice state-vector indices (`j < n`) and, for a
/// model with intra-slice edges, later-slice ones (`n + j`, variables computed before the child);
/// `self_parent[k]` is child k's own earlier value. Returns each child's parents, its final
/// candidate set, and the rounds.
pub fn sparse_candidate(
    s: &Standardized,
    children: &[usize],
    self_parent: &[usize],
    allowed_parents: &[&[usize]],
    settings: &SearchSettings,
) -> (Vec<Vec<usize>>, Vec<Vec<usize>>, Vec<Round>) {
    let pools: Vec<Vec<usize>> = allowed_parents
        .iter()
        .map(|pool| pool.iter().copied().filter(|&j| s.varies[j]).collect())
        .collect();
    let n_eff = (s.count as f64 / settings.autocorrelation_ticks.max(1.0)).max(2.0);
    let penalty = 0.5 * n_eff.ln() * settings.autocorrelation_ticks.max(1.0);
    let mut parents: Vec<Vec<usize>> = vec![Vec::new(); children.len()];
    let mut candidate_sets: Vec<Vec<usize>> = vec![Vec::new(); children.len()];
    let mut rounds = Vec::new();
    for round in 1..=settings.max_rounds {
        let search = |k: usize| -> Option<(Vec<usize>, Vec<usize>, f64)> {
            let y = children[k];
            if !s.varies[y] {
                return None;
            }
            // Restrict.
            let current = &parents[k];
            let mut candidates: Vec<usize> = current.clone();
            let own = self_parent[k];
            if s.varies[own] && !candidates.contains(&own) {
                candidates.push(own);
            }
            let rest: Vec<usize> = pools[k]
                .iter()
                .copied()
                .filter(|j| !candidates.contains(j))
                .collect();
            let g = gains(s, y, current, &rest);
            let mut order: Vec<usize> = (0..rest.len()).filter(|&i| g[i].is_finite()).collect();
            order.sort_by(|&a, &b| g[b].total_cmp(&g[a]));
            for i in order {
                if candidates.len() >= settings.candidates {
                    break;
                }
                candidates.push(rest[i]);
            }
            // Maximize: greedy forward selection within the candidates.
            let mut chosen: Vec<usize> = Vec::new();
            while chosen.len() < settings.max_parents {
                let left: Vec<usize> = candidates
                    .iter()
                    .copied()
                    .filter(|j| !chosen.contains(j))
                    .collect();
                if left.is_empty() {
                    break;
                }
                let g = gains(s, y, &chosen, &left);
                let best = (0..left.len())
                    .filter(|&i| g[i].is_finite())
                    .max_by(|&a, &b| g[a].total_cmp(&g[b]));
                match best {
                    Some(i) if g[i] > penalty => chosen.push(left[i]),
                    _ => break,
                }
            }
            chosen.sort_unstable();
            let resid = |set: &[usize]| s.regress(y, set).map_or(f64::INFINITY, |(v, _)| v);
            // Keep the current set when the greedy search found nothing better, so the total
            // score never goes down from one round to the next.
            if !current.is_empty() && resid(current) <= resid(&chosen) {
                chosen = current.clone();
            }
            let v = resid(&chosen).min(1.0);
            let ll = -0.5 * s.count as f64 * v.max(1e-300).ln();
            Some((candidates, chosen, ll))
        };
        let results = parallel_map(children.len(), settings.threads, &search);
        let mut changed = 0;
        let mut total_ll = 0.0;
        for (k, r) in results.into_iter().enumerate() {
            let Some((candidates, chosen, ll)) = r else {
                continue;
            };
            candidate_sets[k] = candidates;
            total_ll += ll;
            if chosen != parents[k] {
                changed += 1;
                parents[k] = chosen;
            }
        }
        info!(
            round,
            log_likelihood = total_ll,
            changed,
            "sparse candidate round"
        );
        rounds.push(Round {
            round,
            log_likelihood: total_ll,
            changed,
        });
        if changed == 0 {
            break;
        }
    }
    (parents, candidate_sets, rounds)
}
