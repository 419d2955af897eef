//! Forward and inverse kinematics over the workspace.

mod common;

use sim_plant::kinematics::{KinematicsError, Pose};

#[test]
fn forward_of_inverse_is_the_identity_over_a_workspace_grid() {
    let plant = common::plant();
    let k = plant.kinematics();
    let g = k.geometry().clone();
    let a = g.workspace_max_angle;
    let mut checked = 0;
    let steps = 6;
    let at = |axis: usize, i: usize| {
        g.workspace_min[axis]
            + (g.workspace_max[axis] - g.workspace_min[axis]) * i as f64 / steps as f64
    };
    for ix in 0..=steps {
        for iy in 0..=steps {
            for iz in 0..=steps {
                for (yaw, pitch) in [
                    (0.0, 0.0),
                    (a, a),
                    (-a, a),
                    (a, -a),
                    (-a, -a),
                    (0.5 * a, 0.0),
                ] {
                    let pose: Pose = [at(0, ix), at(1, iy), at(2, iz), yaw, pitch];
                    let q = k
                        .workspace_inverse(&pose)
                        .unwrap_or_else(|e| panic!("{pose:?}: {e}"));
                    let back = k.forward(&q).unwrap().pose();
                    for i in 0..5 {
                        assert!(
                            (back[i] - pose[i]).abs() < 1e-9,
                            "pose {pose:?} came back as {back:?}"
                        );
                    }
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 7 * 7 * 7 * 6);
}

#[test]
fn inverse_refuses_poses_outside_the_workspace_with_the_reason() {
    let plant = common::plant();
    let k = plant.kinematics();
    // Outside the workspace box, though reachable.
    assert!(matches!(
        k.workspace_inverse(&[120.0, 0.0, 0.0, 0.0, 0.0]),
        Err(KinematicsError::OutsideWorkspace { .. })
    ));
    assert!(matches!(
        k.workspace_inverse(&[90.0, 0.0, 0.0, 0.2, 0.0]),
        Err(KinematicsError::OutsideWorkspace { .. })
    ));
    // Beyond reach along the insertion axis: the hub would reach the front plane.
    assert!(matches!(
        k.inverse(&[200.0, 0.0, 0.0, 0.0, 0.0]),
        Err(KinematicsError::GimbalOutsideNeedle(_))
    ));
    // Past the tilt joint's limit.
    assert!(matches!(
        k.inverse(&[160.0, 0.0, 0.0, 0.0, 0.0]),
        Err(KinematicsError::JointLimit { joint: 4, .. } | KinematicsError::OutOfReach { .. })
    ));
    // Far sideways: the 5-bars cannot reach.
    assert!(matches!(
        k.inverse(&[90.0, 120.0, 0.0, 0.0, 0.0]),
        Err(KinematicsError::OutOfReach { .. } | KinematicsError::JointLimit { .. })
    ));
    // Axis pointing backwards.
    assert!(matches!(
        k.inverse(&[90.0, 0.0, 0.0, 3.0, 0.0]),
        Err(KinematicsError::AxisBackward(_))
    ));
    let msg = k
        .inverse(&[90.0, 120.0, 0.0, 0.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("5-bar") || msg.contains("joint"), "{msg}");
}

#[test]
fn the_workspace_keeps_away_from_singularities() {
    let plant = common::plant();
    let k = plant.kinematics();
    for x in [75.0, 95.0, 115.0] {
        for y in [-10.0, 0.0, 10.0] {
            for z in [-10.0, 0.0, 10.0] {
                let q = k.inverse(&[x, y, z, 0.0, 0.0]).unwrap();
                let [cf, cr] = k.conditions(&q);
                assert!(cf < 20.0 && cr < 20.0, "({x}, {y}, {z}): {cf} {cr}");
            }
        }
    }
}
