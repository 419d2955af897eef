//! The evaluation's raw scores as CSV: every scored point (`scores.csv`) and every prediction
//! (`predictions.csv`), so the ROC curves can be recomputed elsewhere.

use std::io::Write as _;

use crate::eval::inputs::Inputs;
use crate::eval::scoring::HORIZONS;
use crate::events::RunKind;

/// Every how many points of a normal run `scores.csv` keeps (all of them in small evaluations).
pub fn normal_decimation(i: &Inputs<'_>) -> usize {
    if i.normal > 50 { 10 } else { 1 }
}

/// Writes `scores.csv` (a detector per name: the models', then the baselines') and
/// `predictions.csv` (the models') into `i.out`.
pub fn write_csv(i: &Inputs<'_>, names: &[&str]) -> std::io::Result<()> {
    let decimate = normal_decimation(i);
    let mut f = std::io::BufWriter::new(std::fs::File::create(i.out.join("scores.csv"))?);
    writeln!(f, "model,run,kind,row,score,label,weight")?;
    for (m, name) in names.iter().enumerate() {
        for (k, r) in i.runs.iter().enumerate() {
            let (on, end) = (r.onset.unwrap_or(usize::MAX), r.end.unwrap_or(usize::MAX));
            let step = if r.kind == RunKind::Normal {
                decimate
            } else {
                1
            };
            for (row, s) in r.scores[m].smoothed.iter().enumerate().step_by(step) {
                if s.is_nan() {
                    continue;
                }
                let label = u8::from(row >= on && row < end);
                writeln!(f, "{name},{k},{},{row},{s},{label},{step}", r.kind.name())?;
            }
        }
    }
    f.flush()?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(i.out.join("predictions.csv"))?);
    writeln!(f, "model,k,run,kind,row,score,label")?;
    for (m, (name, (_, model))) in names.iter().zip(i.models).enumerate() {
        for (h, &k) in HORIZONS.iter().enumerate() {
            let window = k * model.lag();
            for (n, r) in i.runs.iter().enumerate() {
                for (row, s) in &r.scores[m].predictions {
                    let label = match r.onset {
                        Some(on) if *row >= on => continue,
                        Some(on) => u8::from(*row + window >= on),
                        None => 0,
                    };
                    writeln!(f, "{name},{k},{n},{},{row},{},{label}", r.kind.name(), s[h])?;
                }
            }
        }
    }
    f.flush()
}
