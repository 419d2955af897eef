//! On normal biopsy tasks the needle tip ends within 250 µm of its target (the robot's stated
//! accuracy), with no joint-limit violation, over 200 random insert tasks.

use controller::Task;
use sabir_lab::simulation::{Scenario, random_insert_task, run_batch};
use sabir_protocol::MotionKind;
use sim_plant::rng::Rng;

#[test]
fn two_hundred_random_insert_tasks_end_within_250_um_of_target() {
    let config = sabir_config::load_or_default(None).unwrap().config;
    let mut rng = Rng::new(2024, 7);
    let tasks: Vec<_> = (0..200)
        .map(|_| random_insert_task(&config, &mut rng))
        .collect();
    let scenarios: Vec<Scenario> = tasks
        .iter()
        .enumerate()
        .map(|(i, t)| Scenario {
            task: Task::Insert(*t),
            plant_faults: vec![],
            sweep: None,
            seed: i as u64,
            max_ticks: 40_000,
            stop_after: Some(MotionKind::Hold),
            idle_before: 0,
            idle_after: 0,
        })
        .collect();
    let geometry = config.plant.geometry.clone();
    let limit_violations = std::sync::atomic::AtomicUsize::new(0);
    let results = run_batch(&config, &scenarios, 2, |_, rec| {
        let q = rec.truth.joint_angle;
        if (0..5).any(|j| q[j] < geometry.joint_min[j] || q[j] > geometry.joint_max[j]) {
            limit_violations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    });
    let mut worst = 0.0f64;
    let mut errors = Vec::new();
    for (t, r) in tasks.iter().zip(&results) {
        let r = r.as_ref().unwrap();
        assert!(
            r.completed,
            "task {t:?} did not complete in {} ticks",
            r.ticks
        );
        let d = sim_plant::kinematics::axis_of(t.yaw, t.pitch);
        let target = [
            t.entry[0] + t.depth * d.x,
            t.entry[1] + t.depth * d.y,
            t.entry[2] + t.depth * d.z,
        ];
        let tip = r.final_truth.needle.tip;
        let err = ((tip.x - target[0]).powi(2)
            + (tip.y - target[1]).powi(2)
            + (tip.z - target[2]).powi(2))
        .sqrt();
        worst = worst.max(err);
        errors.push(err);
        assert_eq!(
            r.final_truth.punctured & 1,
            1,
            "the needle is in the gel at the end of the hold"
        );
    }
    errors.sort_by(f64::total_cmp);
    println!(
        "tip error at the end of the hold over {} tasks: median {:.1} um, worst {:.1} um",
        errors.len(),
        errors[errors.len() / 2] * 1000.0,
        worst * 1000.0
    );
    assert!(worst < 0.25, "worst tip error {worst} mm");
    assert_eq!(limit_violations.into_inner(), 0, "joint limits violated");
}
