//! Helpers shared by the plant's integration tests and benchmark: a plain joint servo that moves
//! the plant along straight lines (a stand-in for the real controller, which lives in its own
//! crate), and the default configuration.

#![allow(dead_code)]

use sabir_config::PlantConfig;
use sim_plant::kinematics::{JOINTS, Joints, Pose};
use sim_plant::{DriveCommand, Plant};

/// The default plant configuration.
pub fn plant_config() -> PlantConfig {
    sabir_config::load_or_default(None).unwrap().config.plant
}

/// A default plant at 2 kHz.
pub fn plant() -> Plant {
    Plant::new(&plant_config(), 500_000).unwrap()
}

/// Joint PD on the encoder readings with speed feedback: `V = kp (q_ref − q) − kd q̇`.
pub fn servo(plant: &Plant, q_ref: &Joints) -> DriveCommand {
    let r = plant.reading();
    DriveCommand {
        voltage: std::array::from_fn(|j| {
            400.0 * (q_ref[j] - r.joint_position[j]) - 6.0 * r.joint_speed[j]
        }),
        enable: true,
    }
}

/// Moves the tip in a straight line from the current pose to `target` at `speed` mm/s (poses
/// interpolated linearly, joint references from inverse kinematics), then settles for
/// `settle_ticks`. Calls `each_tick` after every step.
pub fn move_to(
    plant: &mut Plant,
    target: &Pose,
    speed: f64,
    settle_ticks: usize,
    mut each_tick: impl FnMut(&Plant),
) {
    let start = plant
        .kinematics()
        .forward(&plant.joint_angles())
        .unwrap()
        .pose();
    let dist = ((0..3).map(|i| (target[i] - start[i]).powi(2)).sum::<f64>()).sqrt();
    let ticks = ((dist / speed) / plant.period_s()).ceil().max(1.0) as usize;
    for k in 1..=ticks + settle_ticks {
        let s = (k as f64 / ticks as f64).min(1.0);
        let pose: Pose = std::array::from_fn(|i| start[i] + s * (target[i] - start[i]));
        let q = plant.kinematics().inverse(&pose).unwrap();
        let cmd = servo(plant, &q);
        plant.step(&cmd);
        each_tick(plant);
    }
}

/// The home pose with the tip moved to `x`.
pub fn straight_at(plant: &Plant, x: f64) -> Pose {
    let mut p = plant.kinematics().home_pose().unwrap();
    p[0] = x;
    p
}

/// Number of joints, re-exported for tests.
pub const N: usize = JOINTS;
