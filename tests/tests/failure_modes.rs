//! The failure-mode table's cells with the needle in the tissue that meet the goal, run as the
//! campaign runs them (`sabir-campaign --failure-modes --phase insert`): the controller SIGKILLed,
//! stopped for 200 ms and for 3 s, restarted 0.5 s after a kill and hung until its watchdog
//! fires; the bridge under the same faults; the plant killed, restarted and hung. By the
//! plant's ground truth the tip moves at most 0.1 mm after the motion stopped, and the task is
//! halted (or, for the bridge, which commands nothing, goes on along its plan to its end).
//!
//! The cells that do not meet the goal yet (the monitor's faults and a stopped plant: the
//! delegator's halt stops an insertion in 0.17–0.19 mm) are in docs/deployment.md with their
//! figures; this test does not claim them.
//!
//! A second-tier test (about 3 minutes of real-time rigs): `cargo test --workspace --test
//! failure_modes -- --ignored`, which `.ci/run` runs (`--workspace`, not `-p sabir-e2e`: the
//! workspace's feature set, so nothing is built again after `cargo test --workspace`).

use sabir_e2e::campaign::{Selection, failure_table};

fn insert_cells(process: &str, fault: Option<&str>) -> Selection {
    Selection {
        process: Some(process.into()),
        fault: fault.map(Into::into),
        phase: Some("insert".into()),
    }
}

#[test]
#[ignore = "second tier: real-time rigs, about 3 minutes; `-- --ignored` runs it"]
fn no_failure_of_the_controller_bridge_or_plant_moves_the_needle_in_the_tissue() {
    let model = sabir_e2e::shared_model("hs", 10, 20, 3);
    // The test model's threshold is calibrated on few held-out runs: a margin keeps a normal
    // insertion from alarming before the fault (as the other e2e rigs do).
    let threshold = sabir_e2e::calibrated_threshold(&model) + 100.0;
    let mut failed = Vec::new();
    for (seed, selection) in [
        (11, insert_cells("controller", None)),
        (12, insert_cells("bridge", None)),
        (13, insert_cells("plant", Some("kill"))),
        (14, insert_cells("plant", Some("restart"))),
        (15, insert_cells("plant", Some("hang"))),
    ] {
        if !failure_table(&selection, &model, threshold, seed) {
            failed.push(format!("{selection:?}"));
        }
    }
    assert!(
        failed.is_empty(),
        "cells failed (the tables above say which): {failed:?}"
    );
}
