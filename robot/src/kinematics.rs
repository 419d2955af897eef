//! Kinematics of the 5-DOF SABiR: two planar 5-bar linkages hold the needle, which passes through
//! a gimbal on the front stage and is fixed to the rear stage; tilting the rear stage's plane
//! (joint 5) inserts and retracts the needle.
//!
//! Frames and units: world x is the nominal insertion axis, y left/right, z up; lengths in mm,
//! angles in rad. A needle pose is `(x, y, z, yaw, pitch)`: the tip position and the axis
//! `d = (cos p cos y, cos p sin y, -sin p)`. Joints are `q = (front 1, front 2, rear 1, rear 2,
//! tilt)`. See `docs/plant.md` for the derivation.

use nalgebra::{Matrix2, Matrix3x5, Vector2, Vector3};
use sabir_config::Geometry;

/// Number of joints.
pub const JOINTS: usize = 5;

/// A joint vector.
pub type Joints = [f64; JOINTS];

/// A needle pose `(x, y, z, yaw, pitch)` in mm and rad.
pub type Pose = [f64; JOINTS];

/// One symmetric planar 5-bar linkage: motor pivots at `(-e, 0)` and `(+e, 0)`, proximal links of
/// length `l1`, distal links of length `l2` meeting at the output point (upper, elbows-out branch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FiveBar {
    /// Half the pivot distance.
    pub e: f64,
    /// Proximal link length.
    pub l1: f64,
    /// Distal link length.
    pub l2: f64,
}

/// Why a 5-bar or the whole robot cannot reach a point or pose.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// A 5-bar's distal links cannot meet (forward kinematics) or reach the point (inverse).
    #[error("the {stage} 5-bar cannot reach ({u:.3}, {v:.3}) mm")]
    OutOfReach {
        /// `front` or `rear`.
        stage: &'static str,
        /// In-plane horizontal coordinate.
        u: f64,
        /// In-plane vertical coordinate.
        v: f64,
    },
    /// The needle axis does not point forward (`d_x <= 0`).
    #[error("the needle axis must point forward (d_x = {0:.3})")]
    AxisBackward(f64),
    /// The front gimbal would not sit between the hub and the tip with the required clearance.
    #[error(
        "the front gimbal would sit {0:.3} mm from the hub, outside the needle's usable length"
    )]
    GimbalOutsideNeedle(f64),
    /// A joint angle lies outside its limits.
    #[error(
        "joint {joint} would be at {angle_deg:.3} deg, outside [{min_deg:.3}, {max_deg:.3}] deg"
    )]
    JointLimit {
        /// Joint index.
        joint: usize,
        /// The angle the pose needs.
        angle_deg: f64,
        /// Lower limit.
        min_deg: f64,
        /// Upper limit.
        max_deg: f64,
    },
    /// The pose lies outside the configured tip workspace (box and axis-angle cone).
    #[error(
        "pose ({x:.3}, {y:.3}, {z:.3}) mm, yaw {yaw_deg:.2} deg, pitch {pitch_deg:.2} deg lies outside the workspace"
    )]
    OutsideWorkspace {
        /// Tip x, mm.
        x: f64,
        /// Tip y, mm.
        y: f64,
        /// Tip z, mm.
        z: f64,
        /// Axis yaw, deg.
        yaw_deg: f64,
        /// Axis pitch, deg.
        pitch_deg: f64,
    },
    /// The configuration is too close to a 5-bar singularity.
    #[error("the {stage} 5-bar is near a singularity (condition number {condition:.1})")]
    NearSingularity {
        /// `front` or `rear`.
        stage: &'static str,
        /// Condition number of its Jacobian.
        condition: f64,
    },
}

impl FiveBar {
    fn elbows(&self, q1: f64, q2: f64) -> (Vector2<f64>, Vector2<f64>) {
        let b1 = Vector2::new(-self.e + self.l1 * q1.cos(), self.l1 * q1.sin());
        let b2 = Vector2::new(self.e + self.l1 * q2.cos(), self.l1 * q2.sin());
        (b1, b2)
    }

    /// Output point of the linkage for motor angles `(q1, q2)`, `None` if the distal links cannot
    /// meet.
    pub fn forward(&self, q1: f64, q2: f64) -> Option<Vector2<f64>> {
        let (b1, b2) = self.elbows(q1, q2);
        let chord = b2 - b1;
        let h = chord.norm();
        if h <= 0.0 || h >= 2.0 * self.l2 {
            return None;
        }
        let a = (self.l2 * self.l2 - h * h / 4.0).sqrt();
        let n = Vector2::new(-chord.y, chord.x) / h;
        Some((b1 + b2) / 2.0 + n * a)
    }

    /// Motor angles that put the output point at `p`, `None` if out of reach.
    pub fn inverse(&self, p: Vector2<f64>) -> Option<(f64, f64)> {
        let mut q = [0.0; 2];
        for (i, (ax, sign)) in [(-self.e, 1.0), (self.e, -1.0)].into_iter().enumerate() {
            let r = Vector2::new(p.x - ax, p.y);
            let rn = r.norm();
            let c = (self.l1 * self.l1 + rn * rn - self.l2 * self.l2) / (2.0 * self.l1 * rn);
            if !(-1.0..=1.0).contains(&c) || rn == 0.0 {
                return None;
            }
            q[i] = r.y.atan2(r.x) + sign * c.acos();
        }
        Some((q[0], q[1]))
    }

    /// Jacobian `dP/d(q1, q2)` at motor angles `(q1, q2)` with output point `p`: from the closure
    /// constraints `|P - B_i|² = l2²`, `A dP = D dq` with `A` the rows `(P - B_i)ᵀ`, so
    /// `J = A⁻¹ D`. `None` at a parallel singularity (`det A = 0`).
    pub fn jacobian(&self, q1: f64, q2: f64, p: Vector2<f64>) -> Option<Matrix2<f64>> {
        let (b1, b2) = self.elbows(q1, q2);
        let (r1, r2) = (p - b1, p - b2);
        let a = Matrix2::new(r1.x, r1.y, r2.x, r2.y);
        let t1 = Vector2::new(-q1.sin(), q1.cos()) * self.l1;
        let t2 = Vector2::new(-q2.sin(), q2.cos()) * self.l1;
        let d = Matrix2::new(r1.dot(&t1), 0.0, 0.0, r2.dot(&t2));
        a.try_inverse().map(|ai| ai * d)
    }
}

/// Condition number of a 2×2 matrix (ratio of its singular values); infinite when singular.
pub fn condition_2x2(m: &Matrix2<f64>) -> f64 {
    let sv = m.singular_values();
    let (hi, lo) = (sv.max(), sv.min());
    if lo <= 0.0 { f64::INFINITY } else { hi / lo }
}

/// The needle as placed by a joint vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeedleState {
    /// Front-stage gimbal point.
    pub front: Vector3<f64>,
    /// Rear-stage hub point (where the needle is fixed).
    pub hub: Vector3<f64>,
    /// Unit axis from hub to tip.
    pub axis: Vector3<f64>,
    /// Needle tip.
    pub tip: Vector3<f64>,
}

impl NeedleState {
    /// The pose `(x, y, z, yaw, pitch)` of this needle.
    pub fn pose(&self) -> Pose {
        [
            self.tip.x,
            self.tip.y,
            self.tip.z,
            self.axis.y.atan2(self.axis.x),
            -self.axis.z.clamp(-1.0, 1.0).asin(),
        ]
    }
}

/// Derivatives of the tip and axis with respect to the joints: what maps a tip wrench to joint
/// torques and joint speeds to a tip velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeedleJacobian {
    /// `dT/dq`, mm/rad.
    pub tip: Matrix3x5<f64>,
    /// `dd/dq`, 1/rad.
    pub axis: Matrix3x5<f64>,
}

/// The unit needle axis of a pose's yaw and pitch.
pub fn axis_of(yaw: f64, pitch: f64) -> Vector3<f64> {
    Vector3::new(
        pitch.cos() * yaw.cos(),
        pitch.cos() * yaw.sin(),
        -pitch.sin(),
    )
}

/// Forward and inverse kinematics of the whole robot for one geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    linkage: FiveBar,
    geometry: Geometry,
}

impl Kinematics {
    /// Kinematics of a validated geometry.
    pub fn new(geometry: &Geometry) -> Self {
        Self {
            linkage: FiveBar {
                e: geometry.half_base,
                l1: geometry.proximal_link,
                l2: geometry.distal_link,
            },
            geometry: geometry.clone(),
        }
    }

    /// The geometry these kinematics were built from.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The 5-bar both stages use.
    pub fn linkage(&self) -> &FiveBar {
        &self.linkage
    }

    /// Where the needle is for joint angles `q`.
    pub fn forward(&self, q: &Joints) -> Result<NeedleState, KinematicsError> {
        let g = &self.geometry;
        let f = self
            .linkage
            .forward(q[0], q[1])
            .ok_or(KinematicsError::OutOfReach {
                stage: "front",
                u: f64::NAN,
                v: f64::NAN,
            })?;
        let r = self
            .linkage
            .forward(q[2], q[3])
            .ok_or(KinematicsError::OutOfReach {
                stage: "rear",
                u: f64::NAN,
                v: f64::NAN,
            })?;
        let front = Vector3::new(g.front_plane_x, f.x, g.front_base_z + f.y);
        let (s5, c5) = q[4].sin_cos();
        let hub = Vector3::new(g.rear_pivot_x + r.y * s5, r.x, g.rear_pivot_z + r.y * c5);
        let span = front - hub;
        let axis = span / span.norm();
        Ok(NeedleState {
            front,
            hub,
            axis,
            tip: hub + axis * g.needle_length,
        })
    }

    /// Joint angles for a needle pose, checked against the joint limits, the needle's usable
    /// length and the singularity margin.
    pub fn inverse(&self, pose: &Pose) -> Result<Joints, KinematicsError> {
        let g = &self.geometry;
        let d = axis_of(pose[3], pose[4]);
        if d.x <= 1e-6 {
            return Err(KinematicsError::AxisBackward(d.x));
        }
        let tip = Vector3::new(pose[0], pose[1], pose[2]);
        let hub = tip - d * g.needle_length;
        let lambda = (g.front_plane_x - hub.x) / d.x;
        if !(lambda > 0.0 && lambda < g.needle_length - g.front_clearance) {
            return Err(KinematicsError::GimbalOutsideNeedle(lambda));
        }
        let front = hub + d * lambda;
        let tilt = (hub.x - g.rear_pivot_x).atan2(hub.z - g.rear_pivot_z);
        let v = (hub.x - g.rear_pivot_x).hypot(hub.z - g.rear_pivot_z);
        let (qr1, qr2) =
            self.linkage
                .inverse(Vector2::new(hub.y, v))
                .ok_or(KinematicsError::OutOfReach {
                    stage: "rear",
                    u: hub.y,
                    v,
                })?;
        let (fu, fv) = (front.y, front.z - g.front_base_z);
        let (qf1, qf2) =
            self.linkage
                .inverse(Vector2::new(fu, fv))
                .ok_or(KinematicsError::OutOfReach {
                    stage: "front",
                    u: fu,
                    v: fv,
                })?;
        let q = [qf1, qf2, qr1, qr2, tilt];
        self.check_limits(&q)?;
        self.check_singularity(&q)?;
        Ok(q)
    }

    /// Whether a pose lies in the configured workspace (box and axis-angle cone); if it does, its
    /// joint angles. Poses in the workspace are reachable by construction of the defaults (a test
    /// checks a grid), but the inverse kinematics is checked too.
    pub fn workspace_inverse(&self, pose: &Pose) -> Result<Joints, KinematicsError> {
        let g = &self.geometry;
        let inside = (0..3).all(|a| pose[a] >= g.workspace_min[a] && pose[a] <= g.workspace_max[a])
            && pose[3].abs() <= g.workspace_max_angle
            && pose[4].abs() <= g.workspace_max_angle;
        if !inside {
            return Err(KinematicsError::OutsideWorkspace {
                x: pose[0],
                y: pose[1],
                z: pose[2],
                yaw_deg: pose[3].to_degrees(),
                pitch_deg: pose[4].to_degrees(),
            });
        }
        self.inverse(pose)
    }

    /// Refuses joint angles outside the configured limits.
    pub fn check_limits(&self, q: &Joints) -> Result<(), KinematicsError> {
        let g = &self.geometry;
        for j in 0..JOINTS {
            if !(q[j] >= g.joint_min[j] && q[j] <= g.joint_max[j]) {
                return Err(KinematicsError::JointLimit {
                    joint: j,
                    angle_deg: q[j].to_degrees(),
                    min_deg: g.joint_min[j].to_degrees(),
                    max_deg: g.joint_max[j].to_degrees(),
                });
            }
        }
        Ok(())
    }

    /// Condition numbers of the front and rear 5-bar Jacobians at `q` (infinite at a singularity).
    pub fn conditions(&self, q: &Joints) -> [f64; 2] {
        let mut out = [f64::INFINITY; 2];
        for (k, (a, b)) in [(q[0], q[1]), (q[2], q[3])].into_iter().enumerate() {
            if let Some(p) = self.linkage.forward(a, b)
                && let Some(j) = self.linkage.jacobian(a, b, p)
            {
                out[k] = condition_2x2(&j);
            }
        }
        out
    }

    /// Refuses configurations whose 5-bar Jacobians are worse conditioned than the limit.
    pub fn check_singularity(&self, q: &Joints) -> Result<(), KinematicsError> {
        for (stage, condition) in ["front", "rear"].into_iter().zip(self.conditions(q)) {
            if condition.is_nan() || condition > self.geometry.max_condition {
                return Err(KinematicsError::NearSingularity { stage, condition });
            }
        }
        Ok(())
    }

    /// Analytic derivatives of tip and axis with respect to the joints, at `q` whose forward
    /// kinematics is `needle`.
    pub fn needle_jacobian(
        &self,
        q: &Joints,
        needle: &NeedleState,
    ) -> Result<NeedleJacobian, KinematicsError> {
        let g = &self.geometry;
        let front_p = Vector2::new(needle.front.y, needle.front.z - g.front_base_z);
        let (s5, c5) = q[4].sin_cos();
        let rear_v = (needle.hub.x - g.rear_pivot_x) * s5 + (needle.hub.z - g.rear_pivot_z) * c5;
        let rear_p = Vector2::new(needle.hub.y, rear_v);
        let singular = |stage| KinematicsError::NearSingularity {
            stage,
            condition: f64::INFINITY,
        };
        let jf = self
            .linkage
            .jacobian(q[0], q[1], front_p)
            .ok_or(singular("front"))?;
        let jr = self
            .linkage
            .jacobian(q[2], q[3], rear_p)
            .ok_or(singular("rear"))?;
        // d(front)/dq and d(hub)/dq, columns per joint.
        let mut dfront = Matrix3x5::zeros();
        let mut dhub = Matrix3x5::zeros();
        for k in 0..2 {
            dfront.set_column(k, &Vector3::new(0.0, jf[(0, k)], jf[(1, k)]));
            dhub.set_column(
                2 + k,
                &Vector3::new(jr[(1, k)] * s5, jr[(0, k)], jr[(1, k)] * c5),
            );
        }
        dhub.set_column(4, &Vector3::new(rear_v * c5, 0.0, -rear_v * s5));
        let span = (needle.front - needle.hub).norm();
        let project = nalgebra::Matrix3::identity() - needle.axis * needle.axis.transpose();
        let daxis = project * (dfront - dhub) / span;
        let dtip = dhub + daxis * g.needle_length;
        Ok(NeedleJacobian {
            tip: dtip,
            axis: daxis,
        })
    }

    /// The 5×5 task Jacobian `d(x, y, z, yaw, pitch)/dq`.
    pub fn pose_jacobian(
        &self,
        q: &Joints,
        needle: &NeedleState,
    ) -> Result<nalgebra::Matrix5<f64>, KinematicsError> {
        let nj = self.needle_jacobian(q, needle)?;
        let d = needle.axis;
        let mut j = nalgebra::Matrix5::zeros();
        let horiz = d.x * d.x + d.y * d.y;
        let cos_pitch = (1.0 - d.z * d.z).max(1e-300).sqrt();
        for c in 0..JOINTS {
            let dd = nj.axis.column(c);
            j[(0, c)] = nj.tip[(0, c)];
            j[(1, c)] = nj.tip[(1, c)];
            j[(2, c)] = nj.tip[(2, c)];
            j[(3, c)] = (d.x * dd[1] - d.y * dd[0]) / horiz;
            j[(4, c)] = -dd[2] / cos_pitch;
        }
        Ok(j)
    }

    /// The needle pose at the configured home joint angles.
    pub fn home_pose(&self) -> Result<Pose, KinematicsError> {
        Ok(self.forward(&self.geometry.home)?.pose())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kin() -> Kinematics {
        Kinematics::new(
            &sabir_config::load_or_default(None)
                .unwrap()
                .config
                .plant
                .geometry,
        )
    }

    #[test]
    fn five_bar_inverse_undoes_forward() {
        let fb = FiveBar {
            e: 20.0,
            l1: 50.0,
            l2: 70.0,
        };
        let p = fb.forward(120f64.to_radians(), 60f64.to_radians()).unwrap();
        assert!((p.x).abs() < 1e-12 && (p.y - 96.9203).abs() < 1e-3, "{p}");
        let (a, b) = fb.inverse(p).unwrap();
        assert!((a - 120f64.to_radians()).abs() < 1e-12);
        assert!((b - 60f64.to_radians()).abs() < 1e-12);
        assert!(fb.inverse(Vector2::new(0.0, 200.0)).is_none());
    }

    #[test]
    fn home_puts_the_needle_level_and_straight() {
        let k = kin();
        let home = k.forward(&k.geometry().home).unwrap();
        assert!((home.front.z - home.hub.z).abs() < 0.01, "{home:?}");
        let pose = home.pose();
        assert!(pose[3].abs() < 1e-9 && pose[4].abs() < 1e-3, "{pose:?}");
        assert!((pose[0] - 80.0).abs() < 1e-6, "{pose:?}");
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let k = kin();
        let mut q = k.geometry().home;
        q[0] += 0.1;
        q[3] -= 0.05;
        q[4] = 0.12;
        let n = k.forward(&q).unwrap();
        let j = k.pose_jacobian(&q, &n).unwrap();
        let h = 1e-6;
        for c in 0..JOINTS {
            let (mut qp, mut qm) = (q, q);
            qp[c] += h;
            qm[c] -= h;
            let (pp, pm) = (
                k.forward(&qp).unwrap().pose(),
                k.forward(&qm).unwrap().pose(),
            );
            for r in 0..JOINTS {
                let fd = (pp[r] - pm[r]) / (2.0 * h);
                assert!(
                    (fd - j[(r, c)]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "J[{r},{c}] analytic {} fd {fd}",
                    j[(r, c)]
                );
            }
        }
    }
}
