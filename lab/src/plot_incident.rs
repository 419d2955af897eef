//! `models plot-incident`: the smoothed NLL of a monitor incident file over time, with the
//! alarm's threshold, the alarm and (if given) the fault onset marked, and the per-variable
//! NLL of the variables the alarm named; SVG and PNG.

use std::path::{Path, PathBuf};

use clap::Args;
use models::recording;

use crate::error::CliError;
use crate::eval::plot::{Figure, Marker, PALETTE, Panel, Series};

/// Arguments of `models plot-incident`.
#[derive(Debug, Args)]
pub struct PlotIncidentArgs {
    /// The incident file (MCAP) the monitor wrote.
    file: PathBuf,
    /// Output path without extension: STEM.svg and STEM.png are written.
    #[arg(long, value_name = "STEM")]
    out: PathBuf,
    /// Tick of the fault onset, if known (marked on the plot).
    #[arg(long, value_name = "TICK")]
    onset_tick: Option<u64>,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
            (a.0.min(v), a.1.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = (hi - lo).max(1.0) * 0.08;
    (lo - pad, hi + pad)
}

/// Runs `models plot-incident`; returns the PNG path.
pub fn plot_incident(args: PlotIncidentArgs) -> Result<PathBuf, CliError> {
    let rec = recording::read(&args.file).map_err(crate::dataset_dir::DatasetDirError::from)?;
    let alarm = rec
        .events
        .iter()
        .find(|e| e["type"] == "alarm")
        .ok_or_else(|| CliError::Usage(format!("{}: no alarm event", args.file.display())))?;
    // Recordings made before the period was stored were all at the default 2 kHz.
    let period_s = rec.period_ns.unwrap_or(sabir_protocol::TICK_NS) as f64 * 1e-9;
    let tick_s = |t: u64| t as f64 * period_s;
    let threshold = alarm["threshold"].as_f64().unwrap_or(f64::NAN);
    let alarm_tick = alarm["tick"].as_u64().unwrap_or(0);
    let smoothed: Vec<(f64, f64)> = rec
        .nll
        .iter()
        .map(|(t, _, s, _)| (tick_s(*t), *s))
        .collect();
    let x = range(smoothed.iter().map(|p| p.0));
    let x = (x.0.max(smoothed.first().map_or(0.0, |p| p.0)), x.1);
    let mut vlines = vec![Marker {
        at: tick_s(alarm_tick),
        label: format!("{} alarm", alarm["kind"].as_str().unwrap_or("")),
        color: PALETTE[1],
    }];
    if let Some(o) = args.onset_tick {
        vlines.push(Marker {
            at: tick_s(o),
            label: "fault onset".into(),
            color: [0, 0, 0],
        });
    }
    let score_panel = Panel {
        title: "smoothed NLL".into(),
        x_label: "time (s)".into(),
        y_label: "NLL (nats, 50-step mean)".into(),
        x,
        y: range(smoothed.iter().map(|p| p.1).chain([threshold])),
        series: vec![Series {
            name: "smoothed NLL".into(),
            color: PALETTE[0],
            points: smoothed,
            dashed: false,
        }],
        vlines: vlines.clone(),
        hlines: vec![Marker {
            at: threshold,
            label: "threshold".into(),
            color: PALETTE[1],
        }],
    };
    let named: Vec<(usize, String)> = alarm["contributors"]
        .as_array()
        .map(|c| {
            c.iter()
                .take(4)
                .filter_map(|v| {
                    Some((
                        v["index"].as_u64()? as usize,
                        v["name"].as_str()?.to_owned(),
                    ))
                })
                .collect()
        })
        .unwrap_or_default();
    let series: Vec<Series> = named
        .iter()
        .enumerate()
        .map(|(k, (idx, name))| Series {
            name: name.clone(),
            color: PALETTE[(k + 2) % PALETTE.len()],
            points: rec
                .nll
                .iter()
                .map(|(t, _, _, per)| (tick_s(*t), per.get(*idx).copied().unwrap_or(f64::NAN)))
                .collect(),
            dashed: false,
        })
        .collect();
    let var_panel = Panel {
        title: "the variables the alarm named".into(),
        x_label: "time (s)".into(),
        y_label: "per-variable NLL (nats)".into(),
        x,
        y: range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1))),
        series,
        vlines,
        hlines: vec![],
    };
    let figure = Figure {
        title: format!("Incident {}", file_name(&args.file)),
        cols: 2,
        panels: vec![score_panel, var_panel],
        width: 1400,
        height: 520,
    };
    let dir = args.out.parent().unwrap_or(Path::new("."));
    let stem = args
        .out
        .file_name()
        .map_or("incident".into(), |s| s.to_string_lossy().into_owned());
    figure
        .save(
            if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            },
            &stem,
        )
        .map_err(|source| crate::dataset_dir::DatasetDirError::Io {
            path: args.out.clone(),
            source,
        })?;
    let png = args.out.with_extension("png");
    sabir_protocol::outln!(
        "{} and {}",
        args.out.with_extension("svg").display(),
        png.display()
    );
    Ok(png)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned())
}
