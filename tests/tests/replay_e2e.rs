//! One scoring path online and offline: the live monitor (the three binaries over iceoryx2, plant
//! in lockstep) records its session while an encoder fails mid-insertion; `monitor replay` of
//! that session file with the same model and configuration gives a bit-identical NLL series
//! (every transition's total, smoothed and per-variable terms) and the same alarm decisions at
//! the same ticks, and writes the incident file the daemon wrote.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;
use sabir_e2e::{ControlProbe, binary};
use sabir_protocol::*;

/// The `.mcap` files directly in `dir`.
fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect()
}

/// (tick, kind, state) of every alarm event of a recording whose kind the replay can decide
/// (what only a live daemon sees, stale input, overload, foreign samples, is left out).
fn replayable_alarms(rec: &models::recording::Recording) -> Vec<(u64, String, String)> {
    rec.events
        .iter()
        .filter(|e| e["type"] == "alarm")
        .filter(|e| {
            matches!(
                e["kind"].as_str(),
                Some("Detection" | "InvalidSample" | "OutsideEnvelope" | "Prediction")
            )
        })
        .map(|e| {
            (
                e["tick"].as_u64().unwrap(),
                e["kind"].as_str().unwrap().to_owned(),
                e["state"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

#[test]
fn a_replayed_session_gives_the_live_monitors_scores_and_alarms_bit_for_bit() {
    let sessions = incident_dir(&sabir_e2e::unique_prefix("replay")).join("sessions");
    let mut rig = start_configured(
        "replay",
        600,
        &[],
        &format!(
            "lookahead-prediction = true\ngroup-cusum = true\nrecord-dir = \"{}\"",
            sessions.display()
        ),
    );
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    inject(&rig, &["--kind", "encoder", "--motor", "4"]);
    wait_status(&rig, "HALTED", Duration::from_secs(30)).expect("the delegator halted");
    // Let the incident file close (0.5 s of ticks after the alarm), then stop the monitor: it
    // finishes the session file on the way out.
    std::thread::sleep(Duration::from_millis(500));
    let mut monitor = rig.monitor.take().unwrap();
    assert_eq!(monitor.terminate(Duration::from_secs(20)), Some(0));
    let files = mcap_files(&sessions);
    assert_eq!(files.len(), 1, "one session file: {files:?}");
    let live = models::recording::read(&files[0]).expect("the session file reads");
    let bytes = std::fs::metadata(&files[0]).unwrap().len();
    println!(
        "session file of {} ticks: {bytes} bytes ({:.0} MB per minute at 2 kHz)",
        live.ticks.len(),
        bytes as f64 / live.ticks.len() as f64 * 120_000.0 / 1e6
    );
    let md = &live.metadata["session"];
    assert_eq!(md["dropped_ticks"], "0", "the writer kept up");
    assert_eq!(md["dropped_events"], "0");
    assert!(md["model"].contains(".dbn") && md["config"].contains("[monitor]"));
    let live_alarms = replayable_alarms(&live);
    assert!(
        live_alarms
            .iter()
            .any(|(_, k, s)| k == "Detection" && s == "Raised"),
        "the live monitor raised a detection: {live_alarms:?}"
    );
    let live_plans = live.events.iter().filter(|e| e["type"] == "plan").count();
    assert!(live_plans >= 2, "the task's motions were recorded as plans");

    // The replay: the model the session names, the rig's configuration.
    let out = rig.config.with_extension("replay.mcap");
    let replay_incidents = sessions.join("replayed-incidents");
    let started = Instant::now();
    let result = Command::new(binary("monitor"))
        .arg("replay")
        .arg(&files[0])
        .arg("--config")
        .arg(&rig.config)
        .arg("--incident-dir")
        .arg(&replay_incidents)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout).to_string();
    assert!(
        result.status.success(),
        "monitor replay: {}{stdout}",
        String::from_utf8_lossy(&result.stderr)
    );
    println!(
        "replay of {} states in {:.2} s:\n{stdout}",
        live.ticks.len(),
        started.elapsed().as_secs_f64()
    );
    assert!(stdout.contains("Detection"), "{stdout}");
    let replayed = models::recording::read(&out).expect("the replay's recording reads");
    let _ = std::fs::remove_file(&out);

    // Bit for bit: the same ticks, the same scores.
    assert_eq!(replayed.ticks, live.ticks);
    assert_eq!(replayed.nll.len(), live.nll.len());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut scored = 0;
    for (l, r) in live.nll.iter().zip(&replayed.nll) {
        assert_eq!(l.0, r.0, "ticks");
        assert_eq!(l.1.to_bits(), r.1.to_bits(), "total NLL at tick {}", l.0);
        assert_eq!(l.2.to_bits(), r.2.to_bits(), "smoothed NLL at tick {}", l.0);
        assert_eq!(bits(&l.3), bits(&r.3), "per-variable NLL at tick {}", l.0);
        scored += usize::from(l.1.is_finite());
    }
    assert!(scored > 1000, "{scored} transitions scored");
    assert_eq!(replayable_alarms(&replayed), live_alarms);
    assert_eq!(
        replayed
            .events
            .iter()
            .filter(|e| e["type"] == "plan")
            .count(),
        live_plans
    );
    // Every incident file the daemon wrote has its replayed twin, tick for tick (named by the
    // burst's first alarm and tick; the alarm ids differ).
    let incidents = |dir: &Path| {
        let mut found: Vec<(String, models::recording::Recording)> = mcap_files(dir)
            .iter()
            .map(|p| {
                let name = p.file_stem().unwrap().to_string_lossy().to_string();
                let without_id = name.rsplit_once('-').unwrap().0.to_owned();
                (without_id, models::recording::read(p).unwrap())
            })
            .collect();
        found.sort_by(|a, b| a.0.cmp(&b.0));
        found
    };
    let live_incidents = incidents(&incident_dir(&rig.prefix));
    let replayed_incidents = incidents(&replay_incidents);
    assert!(
        !live_incidents.is_empty(),
        "the daemon wrote an incident file"
    );
    assert_eq!(
        live_incidents.iter().map(|i| &i.0).collect::<Vec<_>>(),
        replayed_incidents.iter().map(|i| &i.0).collect::<Vec<_>>()
    );
    for ((name, l), (_, r)) in live_incidents.iter().zip(&replayed_incidents) {
        assert_eq!(l.ticks, r.ticks, "{name}");
        let scores = |rec: &models::recording::Recording| {
            rec.nll
                .iter()
                .map(|(t, total, smoothed, per)| {
                    (*t, total.to_bits(), smoothed.to_bits(), bits(per))
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(scores(l), scores(r), "{name}");
    }
    let live_incident = &live_incidents[0].1;
    println!(
        "{scored} transitions and {} alarm decisions identical; incident files of {} ticks",
        live_alarms.len(),
        live_incident.ticks.len()
    );
}
