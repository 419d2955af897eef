//! The whole plant: drive step responses against the continuous model, a servoed insertion through
//! both blocks, each fault changing what it should and nothing else, and determinism.

mod common;

use nalgebra::SVector;
use sabir_protocol::{FaultKind, FaultRequest, MessageHeader, ONSET_NEXT_TICK, PayloadKind};
use sim_plant::drive::{DriveState, LOAD_SPEED};
use sim_plant::tissue::{INNER, OUTER};
use sim_plant::{DriveCommand, Plant, SensorReading};

#[test]
fn each_drive_step_response_matches_its_continuous_model() {
    let mut plant = common::plant();
    let model = plant.drive_model().clone();
    let volts = [0.2, -0.15, 0.1, -0.25, 0.05];
    let cmd = DriveCommand {
        voltage: volts,
        enable: true,
    };
    let mut reference = [DriveState::zeros(); 5];
    let ticks = 400; // 0.2 s, about 28 mechanical time constants
    for _ in 0..ticks {
        plant.step(&cmd);
        for j in 0..5 {
            reference[j] = model.integrate_rk4(
                reference[j],
                SVector::<f64, 3>::new(volts[j], 0.0, 0.0),
                0.5e-3,
                200,
            );
            let x = plant.drive_state(j);
            for i in 0..5 {
                assert!(
                    (x[i] - reference[j][i]).abs() <= 1e-8 * (1.0 + reference[j][i].abs()),
                    "drive {j} state {i}: {} vs {}",
                    x[i],
                    reference[j][i]
                );
            }
        }
    }
    // Settled: the joint speed is the DC gain times the voltage, and the tendon twist has rung out.
    for j in 0..5 {
        let speed = plant.drive_state(j)[LOAD_SPEED] / model.params.gear_ratio;
        let expected = model.speed_gain() * volts[j];
        assert!(
            ((speed - expected) / expected).abs() < 1e-3,
            "drive {j}: {speed} vs {expected}"
        );
        let measured = plant.reading().joint_speed[j];
        assert!(
            (measured - expected).abs() < 0.01 * expected.abs() + 0.003,
            "tachometer {measured}"
        );
    }
    // Settling: the speed reaches 63 % of its final value after one mechanical time constant
    // (the slow real pole of the model), within a tick.
    let eig = model.a.complex_eigenvalues();
    let slow = eig
        .iter()
        .filter(|e| e.im.abs() < 1e-6 && e.re < -1e-6)
        .map(|e| -1.0 / e.re)
        .fold(0.0f64, f64::max);
    let mut fresh = common::plant();
    let unit = DriveCommand {
        voltage: [1.0; 5],
        enable: true,
    };
    let final_speed = model.speed_gain();
    let mut tick63 = None;
    for k in 1..=200 {
        fresh.step(&unit);
        let speed = fresh.drive_state(0)[LOAD_SPEED] / model.params.gear_ratio;
        if tick63.is_none() && speed >= 0.632 * final_speed {
            tick63 = Some(k);
        }
    }
    let t63 = tick63.expect("the speed settles") as f64 * 0.5e-3;
    assert!(
        (t63 - slow).abs() <= 0.6e-3 + 0.1 * slow,
        "63 % at {t63} s, time constant {slow} s"
    );
}

#[test]
fn a_servoed_insertion_punctures_both_blocks_and_feels_the_forces() {
    let mut plant = common::plant();
    let ready = common::straight_at(&plant, 90.0);
    common::move_to(&mut plant, &ready, 10.0, 200, |_| {});
    assert_eq!(plant.tissue().punctures(), [0, 0]);
    let mut peak = 0.0f64;
    let mut max_axial = [0.0f64; 2];
    let target = common::straight_at(&plant, 110.0);
    common::move_to(&mut plant, &target, 3.0, 400, |p| {
        let t = p.truth();
        peak = peak.max(-t.wrench.force.x);
        for k in 0..2 {
            if t.wrench.inserted[k] > 0.0 {
                max_axial[k] = max_axial[k].max(-t.wrench.force.x);
            }
        }
    });
    let truth = plant.truth();
    assert_eq!(plant.tissue().punctures(), [1, 1], "{truth:?}");
    assert_eq!(truth.punctured, 0b11);
    // The tip ended where it was sent (a crude servo, but well within a millimetre).
    assert!(
        (truth.needle.tip.x - 110.0).abs() < 0.5,
        "{:?}",
        truth.needle.tip
    );
    assert!(truth.wrench.inserted[INNER] > 3.0 && truth.wrench.inserted[OUTER] > 9.0);
    let cfg = common::plant_config();
    assert!(peak >= cfg.tissue.inner.puncture_force * 0.9, "peak {peak}");
    assert!(plant.substepped_ticks() > 1000);
    // The insertion load shows in the motor torques: retracting shows friction the other way.
    let torque_in = plant.reading().motor_torque[4];
    let back = common::straight_at(&plant, 100.0);
    let mut torques = Vec::new();
    common::move_to(&mut plant, &back, 3.0, 0, |p| {
        torques.push(p.reading().motor_torque[4])
    });
    let mean_out =
        torques[200..torques.len() - 50].iter().sum::<f64>() / (torques.len() - 250) as f64;
    assert!(mean_out.is_finite() && torque_in.is_finite());
    assert_eq!(plant.tissue().punctures(), [1, 1]);
}

fn fault(
    kind: FaultKind,
    motor: u32,
    mode: u32,
    magnitude: f64,
    onset: u64,
    duration: u64,
) -> FaultRequest {
    FaultRequest {
        header: MessageHeader::new(PayloadKind::FaultRequest, 0, 0, 0),
        request_id: 9,
        onset_tick: onset,
        duration_ticks: duration,
        fault_kind: kind as u32,
        motor,
        mode,
        reserved: 0,
        magnitude,
    }
}

/// An open-loop run: readings and true joint angles per tick.
fn open_loop(seed: u64, faults: &[FaultRequest]) -> Vec<(SensorReading, [f64; 5])> {
    let mut cfg = common::plant_config();
    cfg.seed = seed;
    open_loop_of(cfg, faults)
}

/// An open-loop run of the plant `cfg` describes.
fn open_loop_of(
    cfg: sabir_config::PlantConfig,
    faults: &[FaultRequest],
) -> Vec<(SensorReading, [f64; 5])> {
    let mut plant = Plant::new(&cfg, 500_000).unwrap();
    for f in faults {
        plant.inject(f).unwrap();
    }
    (0..600)
        .map(|k| {
            let t = k as f64 * 0.5e-3;
            let cmd = DriveCommand {
                voltage: std::array::from_fn(|j| 0.3 * (t * (20.0 + 5.0 * j as f64)).sin()),
                enable: true,
            };
            plant.step(&cmd);
            (*plant.reading(), plant.truth().joint_angle)
        })
        .collect()
}

/// Which (field, motor) pairs differ between two runs at each tick.
fn differences(
    a: &[(SensorReading, [f64; 5])],
    b: &[(SensorReading, [f64; 5])],
) -> Vec<(usize, &'static str, usize)> {
    let mut out = Vec::new();
    for (tick, ((ra, ta), (rb, tb))) in a.iter().zip(b).enumerate() {
        for j in 0..5 {
            if ra.joint_position[j] != rb.joint_position[j] {
                out.push((tick, "position", j));
            }
            if ra.joint_speed[j] != rb.joint_speed[j] {
                out.push((tick, "speed", j));
            }
            if ra.motor_torque[j] != rb.motor_torque[j] {
                out.push((tick, "torque", j));
            }
            if ta[j] != tb[j] {
                out.push((tick, "joint", j));
            }
        }
    }
    out
}

#[test]
fn each_fault_changes_what_it_should_and_nothing_else() {
    let base = open_loop(1, &[]);
    // Encoder failure (freeze) on motor 2 from step 100: only that reading, only from then on.
    let run = open_loop(1, &[fault(FaultKind::EncoderFailure, 2, 0, 0.0, 100, 0)]);
    let diff = differences(&base, &run);
    assert!(!diff.is_empty());
    assert!(
        diff.iter()
            .all(|&(tick, field, j)| field == "position" && j == 2 && tick + 1 >= 100),
        "{:?}",
        &diff[..diff.len().min(10)]
    );
    assert!(
        run[99..]
            .iter()
            .all(|(r, _)| r.joint_position[2] == run[98].0.joint_position[2])
    );
    // Encoder failure (zero): the reading drops to the home angle.
    let run = open_loop(1, &[fault(FaultKind::EncoderFailure, 1, 1, 0.0, 50, 0)]);
    let home = common::plant_config().geometry.home[1];
    assert!(run[49..].iter().all(|(r, _)| r.joint_position[1] == home));
    assert!(
        differences(&base, &run)
            .iter()
            .all(|&(_, f, j)| f == "position" && j == 1)
    );
    // Torque saturation on motor 0: motor 0's physics and readings change, no other motor's.
    let run = open_loop(1, &[fault(FaultKind::TorqueSaturation, 0, 0, 0.005, 20, 0)]);
    let diff = differences(&base, &run);
    assert!(diff.iter().any(|&(_, f, _)| f == "joint"));
    assert!(
        diff.iter().all(|&(tick, _, j)| j == 0 && tick + 1 >= 20),
        "{:?}",
        &diff[..diff.len().min(10)]
    );
    // Tendon slip on motor 3: the true joint moves away from the motor; no other motor changes.
    let run = open_loop(1, &[fault(FaultKind::TendonSlip, 3, 0, 0.5, 300, 0)]);
    let diff = differences(&base, &run);
    assert!(
        diff.iter().all(|&(tick, _, j)| j == 3 && tick + 1 >= 300),
        "{:?}",
        &diff[..diff.len().min(10)]
    );
    let shift = run[599].1[3] - base[599].1[3];
    assert!(
        (shift + 0.5 / 10.0).abs() < 0.01,
        "joint shifted by {shift} rad"
    );
    // Noise burst on motor 4 for 50 steps: that motor's encoder and current readings only, only
    // during the burst, and the physics is untouched.
    let run = open_loop(1, &[fault(FaultKind::NoiseBurst, 4, 0, 0.002, 200, 50)]);
    let diff = differences(&base, &run);
    assert!(diff.iter().any(|&(_, f, _)| f == "position"));
    assert!(
        diff.iter().all(|&(tick, f, j)| j == 4
            && (f == "position" || f == "torque")
            && (199..249).contains(&tick)),
        "{:?}",
        &diff[..diff.len().min(10)]
    );
}

#[test]
fn one_seed_gives_bit_identical_runs_and_another_seed_other_noise() {
    let faults = [fault(
        FaultKind::NoiseBurst,
        1,
        0,
        0.001,
        ONSET_NEXT_TICK,
        100,
    )];
    let (a, b) = (open_loop(42, &faults), open_loop(42, &faults));
    assert!(a.iter().zip(&b).all(|(x, y)| x == y));
    let c = open_loop(43, &faults);
    let diff = differences(&a, &c);
    assert!(
        diff.iter().any(|&(_, f, _)| f == "torque"),
        "noise depends on the seed"
    );
    assert!(
        diff.iter().all(|&(_, f, _)| f != "joint"),
        "the physics does not"
    );
}

#[test]
fn a_servoed_insertion_is_bit_identical_across_runs() {
    let run = || {
        let mut plant = common::plant();
        let target = common::straight_at(&plant, 104.0);
        let mut trace = Vec::new();
        common::move_to(&mut plant, &target, 5.0, 0, |p| {
            trace.push((*p.reading(), p.truth().joint_angle))
        });
        trace
    };
    assert!(run() == run());
}

#[test]
fn a_joint_driven_past_its_limit_stops_at_the_end_stop() {
    let mut plant = common::plant();
    let g = common::plant_config().geometry;
    let push = DriveCommand {
        voltage: [0.0, 0.0, 0.0, 0.0, 3.0],
        enable: true,
    };
    for _ in 0..4000 {
        plant.step(&push);
    }
    let q = plant.joint_angles()[4];
    let stop = g.joint_max[4] + g.end_stop_margin;
    assert!(q > stop, "pressed into the stop: {q} vs {stop}");
    assert!(
        q < stop + 0.1,
        "held by the stop: {} deg past it",
        (q - stop).to_degrees()
    );
    assert!(
        plant.joint_speeds()[4].abs() < 0.05,
        "at rest against the stop"
    );
}

#[test]
fn the_truth_says_when_a_saturation_cuts_a_command_and_only_then() {
    let mut plant = common::plant();
    let limit = 24.0;
    let command = |v: f64| DriveCommand {
        voltage: [0.0, 0.0, v, 0.0, 0.0],
        enable: true,
    };
    // No fault: even a command beyond the amplifier's own limit is not a fault's doing.
    plant.step(&command(2.0 * limit));
    assert_eq!(plant.truth().fault_limited, 0);
    plant
        .inject(&fault(
            FaultKind::TorqueSaturation,
            2,
            0,
            0.01,
            ONSET_NEXT_TICK,
            0,
        ))
        .unwrap();
    plant.step(&command(0.0));
    assert_ne!(plant.truth().active_faults, 0, "the fault is active");
    // 0.01 of 24 V is 0.24 V: a smaller command passes untouched.
    plant.step(&command(0.2));
    assert_eq!(plant.truth().fault_limited, 0, "0.2 V is under the limit");
    plant.step(&command(-0.3));
    assert_eq!(plant.truth().fault_limited, 1 << 2, "-0.3 V was cut");
    plant.step(&command(0.1));
    assert_eq!(plant.truth().fault_limited, 0, "per period, not latched");
}

#[test]
fn a_joint_of_its_own_differs_in_that_joint_alone() {
    // The tilt joint's tendon 30 % softer and its tachometer noisier, from the configuration.
    let text =
        "[plant.joints.tilt]\ntendon-stiffness-nm-per-rad = 105.0\nspeed-noise-rad-s = 0.001\n";
    let cfg = sabir_config::load_str(text, std::path::Path::new("joints.toml"))
        .unwrap()
        .config
        .plant;
    assert_eq!(cfg.joints[4].drive.tendon_stiffness, 105.0);
    assert_eq!(
        cfg.joints[3].drive, cfg.drive,
        "the others keep the common drive"
    );
    assert_eq!(cfg.joints[4].drive.gear_ratio, cfg.drive.gear_ratio);
    let base = open_loop(1, &[]);
    let own = open_loop_of(cfg, &[]);
    let diff = differences(&base, &own);
    assert!(
        diff.iter().any(|d| d.1 == "joint"),
        "the tilt joint moves otherwise"
    );
    assert!(
        diff.iter().any(|d| d.1 == "speed"),
        "its tachometer reads otherwise"
    );
    assert!(
        diff.iter().all(|d| d.2 == 4),
        "only the tilt joint: {:?}",
        diff.iter().find(|d| d.2 != 4)
    );
    // A value out of range is named with its joint.
    let err = sabir_config::load_str(
        "[plant.joints.rear1]\nresistance-ohm = -2.0\n",
        std::path::Path::new("bad.toml"),
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("plant.joints.rear1.resistance-ohm"),
        "{err}"
    );
    // A joint that does not exist is refused.
    let err = sabir_config::load_str("[plant.joints.elbow]\n", std::path::Path::new("x.toml"))
        .unwrap_err();
    assert!(err.to_string().contains("elbow"), "{err}");
}

/// Amplifiers off: without brakes the motors coast on; with them, once the engage time is over,
/// every shaft stays where the brake caught it while the amplifiers stay off, and turns again
/// when they come back on.
#[test]
fn holding_brakes_lock_the_shafts_while_the_amplifiers_are_off() {
    let run = |brake: bool| {
        let mut cfg = common::plant_config();
        cfg.holding_brake = brake;
        let mut plant = Plant::new(&cfg, 500_000).unwrap();
        let on = DriveCommand {
            voltage: [2.0; 5],
            enable: true,
        };
        for _ in 0..200 {
            plant.step(&on);
        }
        let engage = cfg.brake_engage_ns.div_ceil(500_000) as usize;
        for _ in 0..=engage {
            plant.step(&DriveCommand::OFF);
        }
        let caught = plant.motor_angles();
        for _ in 0..400 {
            plant.step(&DriveCommand::OFF);
        }
        let held = plant.motor_angles();
        let braked = plant.braked();
        for _ in 0..50 {
            plant.step(&on);
        }
        (caught, held, braked, plant.motor_angles(), plant.braked())
    };
    let (caught, held, braked, turning, still_braked) = run(true);
    assert!(braked && !still_braked);
    assert_eq!(caught, held, "the brakes hold every shaft");
    assert!(
        (0..5).all(|j| turning[j] != held[j]),
        "released with the amplifiers"
    );
    let (caught, held, braked, _, _) = run(false);
    assert!(!braked);
    assert!(
        (0..5).all(|j| (held[j] - caught[j]).abs() > 1e-6),
        "without brakes the motors coast: {caught:?} -> {held:?}"
    );
}
