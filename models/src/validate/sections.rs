//! Validation of what a model file carries beside its CPDs: the calibration, the lookahead
//! predictor, the training envelope, the per-group CUSUMs, the rate checks and the drive
//! (relation) checks. Each check returns what is wrong as text; [`super::validate`] wraps it in
//! the section's [`super::ModelInvalid`] variant.

use super::{MAX_COEFFICIENT, MAX_SIGMA};

pub(super) fn check_relation_check(
    c: &crate::relation_check::RelationCheck,
    width: usize,
) -> Result<(), String> {
    if c.window == 0 {
        return Err("a window of 0 states".into());
    }
    for r in &c.relations {
        let f = &r.fitted;
        let name = &f.relation.name;
        let indices =
            std::iter::once(f.relation.target).chain(f.relation.inputs.iter().map(|i| i.variable));
        for v in indices {
            if v as usize >= width {
                return Err(format!(
                    "relation {name}: index {v} beyond the {width} variables"
                ));
            }
        }
        if let Some(i) = f
            .relation
            .inputs
            .iter()
            .find(|i| i.lag > crate::relation_check::MAX_LAG)
        {
            return Err(format!(
                "relation {name}: input {} lags {} states, more than {}",
                i.variable,
                i.lag,
                crate::relation_check::MAX_LAG
            ));
        }
        if f.coefficients.len() != f.relation.inputs.len() + 1
            || f.coefficients.iter().any(|a| !a.is_finite())
        {
            return Err(format!(
                "relation {name}: {} coefficients for {} inputs and an intercept, or one not finite",
                f.coefficients.len(),
                f.relation.inputs.len()
            ));
        }
        if !(f.sigma.is_finite() && f.sigma > 0.0) {
            return Err(format!("relation {name}: residual deviation {}", f.sigma));
        }
        if !(r.threshold.is_finite() && r.threshold > 0.0) {
            return Err(format!("relation {name}: threshold {}", r.threshold));
        }
    }
    Ok(())
}

pub(super) fn check_rate_check(
    c: &crate::rate_check::RateCheck,
    width: usize,
) -> Result<(), String> {
    if c.window == 0 {
        return Err("a window of 0 transitions".into());
    }
    if !(c.period_s.is_finite() && c.period_s > 0.0) {
        return Err(format!("period {} s is not a positive number", c.period_s));
    }
    for p in &c.pairs {
        let name = &p.pair.name;
        for v in [p.pair.value, p.pair.rate] {
            if v as usize >= width {
                return Err(format!(
                    "pair {name}: index {v} beyond the {width} variables"
                ));
            }
        }
        if !(p.threshold.is_finite() && p.threshold > 0.0) {
            return Err(format!("pair {name}: threshold {}", p.threshold));
        }
    }
    Ok(())
}

pub(super) fn check_group_cusum(
    c: &crate::group_cusum::GroupCusum,
    width: usize,
) -> Result<(), String> {
    if !(c.allowance.is_finite() && c.allowance > 0.0) {
        return Err(format!(
            "allowance {} is not a positive number",
            c.allowance
        ));
    }
    if !(c.beta > 0.0 && c.beta < 1.0) {
        return Err(format!("beta {} is not in (0, 1)", c.beta));
    }
    for g in &c.groups {
        let name = &g.definition.name;
        if let Some(&v) = g
            .definition
            .variables
            .iter()
            .find(|&&v| v as usize >= width)
        {
            return Err(format!(
                "group {name}: index {v} beyond the {width} variables"
            ));
        }
        if !(g.mean.is_finite() && g.sd.is_finite() && g.sd >= 0.0) {
            return Err(format!("group {name}: mean {} and sd {}", g.mean, g.sd));
        }
        // +∞ is a group not monitored; anything else must be a positive number.
        if g.threshold.is_nan() || g.threshold <= 0.0 {
            return Err(format!("group {name}: threshold {}", g.threshold));
        }
    }
    Ok(())
}

pub(super) fn check_envelope(e: &crate::envelope::Envelope, width: usize) -> Result<(), String> {
    let n = e.variables.len();
    if e.low.len() != n || e.high.len() != n {
        return Err(format!(
            "{n} parameters but {} lows and {} highs",
            e.low.len(),
            e.high.len()
        ));
    }
    if let Some(&v) = e.variables.iter().find(|&&v| v as usize >= width) {
        return Err(format!("parameter index {v} beyond the {width} variables"));
    }
    if let Some(g) = e.gate.filter(|&g| g as usize >= width) {
        return Err(format!("gate index {g} beyond the {width} variables"));
    }
    if let Some(k) =
        (0..n).find(|&k| !(e.low[k].is_finite() && e.high[k].is_finite() && e.low[k] <= e.high[k]))
    {
        return Err(format!(
            "the range of variable {} is [{}, {}]",
            e.variables[k], e.low[k], e.high[k]
        ));
    }
    Ok(())
}

pub(super) fn check_calibration(c: &crate::calibrated::Calibration) -> Result<(), String> {
    if !c.threshold.is_finite() {
        return Err(format!("threshold {} is not a finite number", c.threshold));
    }
    if c.window == 0 {
        return Err("window 0".into());
    }
    if !(c.beta > 0.0 && c.beta < 1.0) {
        return Err(format!("β {} is not in (0, 1)", c.beta));
    }
    if c.maxima.iter().any(|m| !m.is_finite()) {
        return Err("a held-out run maximum is not finite".into());
    }
    if let Some(t) = &c.tail {
        if !(t.u.is_finite()
            && t.scale.is_finite()
            && t.scale > 0.0
            && t.shape_estimate.is_finite())
        {
            return Err(format!(
                "tail fit u {} scale {} shape {} is not finite and positive",
                t.u, t.scale, t.shape_estimate
            ));
        }
        if t.excesses == 0 || t.excesses >= c.runs.max(1) {
            return Err(format!(
                "tail fit on {} excesses of {} runs",
                t.excesses, c.runs
            ));
        }
    }
    Ok(())
}

/// Most horizons, features, targets and contexts a lookahead may have (bounds its cost).
const MAX_LOOKAHEAD_DIMENSION: usize = 256;

pub(super) fn check_lookahead(l: &crate::lookahead::Lookahead) -> Result<(), String> {
    let (h, f, t, c) = (
        l.horizons.len(),
        l.features.len(),
        l.targets.len(),
        l.contexts as usize,
    );
    if [h, f, t, c + 1]
        .iter()
        .any(|&n| n == 0 || n > MAX_LOOKAHEAD_DIMENSION)
    {
        return Err(format!(
            "{h} horizons, {f} features, {t} targets, {c} contexts: each must be 1..={MAX_LOOKAHEAD_DIMENSION} (contexts 0..)"
        ));
    }
    if let Some(k) = l.horizons.iter().find(|&&k| k == 0) {
        return Err(format!("horizon {k} ticks"));
    }
    if l.fits.len() != h * (c + 1) * t {
        return Err(format!(
            "{} fits where {h} horizons × {} contexts × {t} targets need {}",
            l.fits.len(),
            c + 1,
            h * (c + 1) * t
        ));
    }
    for (i, fit) in l.fits.iter().enumerate() {
        if fit.weights.len() != f {
            return Err(format!(
                "fit {i}: {} weights for {f} features",
                fit.weights.len()
            ));
        }
        if !(fit.intercept.abs() <= MAX_COEFFICIENT
            && fit.weights.iter().all(|w| w.abs() <= MAX_COEFFICIENT))
        {
            return Err(format!(
                "fit {i}: a weight or the intercept is not a bounded number"
            ));
        }
        if !(fit.sigma.is_finite() && fit.sigma > 0.0 && fit.sigma <= MAX_SIGMA) {
            return Err(format!(
                "fit {i}: σ {} is not a positive bounded number",
                fit.sigma
            ));
        }
    }
    for j in 0..t {
        for hh in 0..h {
            if l.fits[l.fit_index(hh, c, j)].samples == 0 {
                return Err(format!(
                    "horizon {}: the pooled fit is missing",
                    l.horizons[hh]
                ));
            }
        }
    }
    if l.calibration.len() != h {
        return Err(format!(
            "{} calibrations for {h} horizons",
            l.calibration.len()
        ));
    }
    for (k, cal) in l.horizons.iter().zip(&l.calibration) {
        if let Some(cal) = cal {
            check_calibration(cal).map_err(|e| format!("horizon {k} ticks: {e}"))?;
        }
    }
    Ok(())
}
