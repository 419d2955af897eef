//! `[plant.geometry]`: the robot's linkages and needle, validated (millimetres and radians).

use crate::error::Problems;
use crate::raw::RawGeometry;

/// Geometry of the robot, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Half the distance between a 5-bar's motor pivots, mm.
    pub half_base: f64,
    /// Proximal link length, mm.
    pub proximal_link: f64,
    /// Distal link length, mm.
    pub distal_link: f64,
    /// x of the front plane, mm.
    pub front_plane_x: f64,
    /// z of the front motor pivots, mm.
    pub front_base_z: f64,
    /// x of the rear tilt axis, mm.
    pub rear_pivot_x: f64,
    /// z of the rear tilt axis, mm.
    pub rear_pivot_z: f64,
    /// Hub-to-tip needle length, mm.
    pub needle_length: f64,
    /// Least front-gimbal-to-tip distance, mm.
    pub front_clearance: f64,
    /// Joint angles at home, rad.
    pub home: [f64; 5],
    /// Lower joint limits, rad.
    pub joint_min: [f64; 5],
    /// Upper joint limits, rad.
    pub joint_max: [f64; 5],
    /// Largest 5-bar Jacobian condition number counted as regular.
    pub max_condition: f64,
    /// Lower corner of the tip workspace box, mm.
    pub workspace_min: [f64; 3],
    /// Upper corner of the tip workspace box, mm.
    pub workspace_max: [f64; 3],
    /// Largest |yaw| and |pitch| in the workspace, rad.
    pub workspace_max_angle: f64,
    /// End stops beyond the joint limits, rad.
    pub end_stop_margin: f64,
    /// End-stop stiffness, N·m/rad.
    pub end_stop_stiffness: f64,
    /// End-stop damping, N·m·s/rad.
    pub end_stop_damping: f64,
}

pub(super) fn validate_geometry(g: &RawGeometry, p: &mut Problems) -> Geometry {
    let k = |name: &str| format!("plant.geometry.{name}");
    let half_base = p.within(&k("half-base-mm"), g.half_base_mm, 0.1, 1000.0);
    let proximal_link = p.within(&k("proximal-link-mm"), g.proximal_link_mm, 0.1, 1000.0);
    let distal_link = p.within(&k("distal-link-mm"), g.distal_link_mm, 0.1, 1000.0);
    if distal_link <= half_base {
        p.add(
            k("distal-link-mm"),
            format!(
                "must exceed half-base-mm ({half_base}) for the 5-bar to close, got {distal_link}"
            ),
        );
    }
    let needle_length = p.within(&k("needle-length-mm"), g.needle_length_mm, 0.1, 1000.0);
    let front_clearance = p.within(&k("front-clearance-mm"), g.front_clearance_mm, 0.1, 1000.0);
    if front_clearance >= needle_length {
        p.add(
            k("front-clearance-mm"),
            format!("must be less than needle-length-mm ({needle_length}), got {front_clearance}"),
        );
    }
    let front_plane_x = p.within(&k("front-plane-x-mm"), g.front_plane_x_mm, -1000.0, 1000.0);
    let rear_pivot_x = p.within(&k("rear-pivot-x-mm"), g.rear_pivot_x_mm, -1000.0, 1000.0);
    if rear_pivot_x >= front_plane_x {
        p.add(
            k("rear-pivot-x-mm"),
            format!("the rear stage must sit behind the front plane (x < {front_plane_x}), got {rear_pivot_x}"),
        );
    }
    let mut home = [0.0; 5];
    let mut joint_min = [0.0; 5];
    let mut joint_max = [0.0; 5];
    for j in 0..5 {
        let (lo, hi, h) = (g.joint_min_deg[j], g.joint_max_deg[j], g.home_deg[j]);
        if !(lo.is_finite() && hi.is_finite() && lo < hi && lo >= -360.0 && hi <= 360.0) {
            p.add(
                k("joint-min-deg"),
                format!(
                    "joint {j}: the lower limit {lo} must be below the upper limit {hi}, both in [-360, 360]"
                ),
            );
        } else if !(h >= lo && h <= hi) {
            p.add(
                k("home-deg"),
                format!("joint {j}: home {h} deg lies outside its limits [{lo}, {hi}]"),
            );
        }
        home[j] = h.to_radians();
        joint_min[j] = lo.to_radians();
        joint_max[j] = hi.to_radians();
    }
    let max_condition = p.within(&k("max-condition"), g.max_condition, 1.0, 1e4);
    if max_condition < 1.0 {
        p.add(
            k("max-condition"),
            format!("must be >= 1, got {max_condition}"),
        );
    }
    for axis in 0..3 {
        let (lo, hi) = (g.workspace_min_mm[axis], g.workspace_max_mm[axis]);
        if !(lo.is_finite() && hi.is_finite() && lo < hi && lo >= -1000.0 && hi <= 1000.0) {
            p.add(
                k("workspace-min-mm"),
                format!("axis {axis}: min {lo} must be below max {hi}, both in [-1000, 1000] mm"),
            );
        }
    }
    let workspace_max_angle = p.within(
        &k("workspace-max-angle-deg"),
        g.workspace_max_angle_deg,
        0.01,
        90.0,
    );
    if workspace_max_angle >= 80.0 {
        p.add(
            k("workspace-max-angle-deg"),
            format!("must be below 80 deg, got {workspace_max_angle}"),
        );
    }
    Geometry {
        end_stop_margin: p
            .within(&k("end-stop-margin-deg"), g.end_stop_margin_deg, 0.0, 30.0)
            .to_radians(),
        end_stop_stiffness: p.within(
            &k("end-stop-stiffness-nm-per-rad"),
            g.end_stop_stiffness_nm_per_rad,
            1e-3,
            1e5,
        ),
        end_stop_damping: p.within(
            &k("end-stop-damping-nm-s"),
            g.end_stop_damping_nm_s,
            0.0,
            10.0,
        ),
        workspace_min: g.workspace_min_mm,
        workspace_max: g.workspace_max_mm,
        workspace_max_angle: workspace_max_angle.to_radians(),
        half_base,
        proximal_link,
        distal_link,
        front_plane_x,
        front_base_z: p.within(&k("front-base-z-mm"), g.front_base_z_mm, -1000.0, 1000.0),
        rear_pivot_x,
        rear_pivot_z: p.within(&k("rear-pivot-z-mm"), g.rear_pivot_z_mm, -1000.0, 1000.0),
        needle_length,
        front_clearance,
        home,
        joint_min,
        joint_max,
        max_condition,
    }
}
