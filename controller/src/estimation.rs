//! What the controller estimates but cannot measure: the force and torque of the tissue on the
//! needle (from motor torques and motion, not from the simulator), and the needle's depth in
//! tissue (from those forces, and from the fixed tissue geometry).

use nalgebra::{Matrix5, SVector, Vector3};
use sabir_config::{DriveParams, EstimationConfig, TissueBlock};
use sabir_robot::kinematics::{JOINTS, Joints, NeedleState};

/// The estimated wrench of the tissue on the needle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WrenchEstimate {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Torque, N·mm.
    pub torque: Vector3<f64>,
}

/// Estimates the external joint torques `τ = J q̈ + b q̇ − N·τm` (the torque the environment
/// applies to each joint) and maps them to a needle wrench through the task Jacobian
/// (`f = J⁻ᵀ τ`), low-pass filtered.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceEstimator {
    inertia: f64,
    damping: f64,
    gear_ratio: f64,
    alpha: f64,
    period_s: f64,
    last_speed: Option<Joints>,
    accel: Joints,
    filtered: SVector<f64, JOINTS>,
}

impl ForceEstimator {
    /// An estimator for identical drives `drive`, sampled every `period_s`.
    pub fn new(drive: &DriveParams, config: &EstimationConfig, period_s: f64) -> Self {
        let n = drive.gear_ratio;
        Self {
            inertia: drive.link_inertia + n * n * drive.rotor_inertia,
            damping: drive.link_damping + n * n * drive.rotor_damping,
            gear_ratio: n,
            alpha: 1.0 - (-std::f64::consts::TAU * config.force_filter_hz * period_s).exp(),
            period_s,
            last_speed: None,
            accel: [0.0; JOINTS],
            filtered: SVector::zeros(),
        }
    }

    /// One tick: measured joint speeds and motor torques, the task Jacobian and the needle; the
    /// filtered wrench. A singular Jacobian leaves the previous estimate.
    pub fn update(
        &mut self,
        speed: &Joints,
        motor_torque: &Joints,
        jacobian: &Matrix5<f64>,
        needle: &NeedleState,
    ) -> WrenchEstimate {
        if let Some(last) = self.last_speed {
            for j in 0..JOINTS {
                let a = (speed[j] - last[j]) / self.period_s;
                self.accel[j] += self.alpha * (a - self.accel[j]);
            }
        }
        self.last_speed = Some(*speed);
        let tau = SVector::<f64, JOINTS>::from_fn(|j, _| {
            self.inertia * self.accel[j] + self.damping * speed[j]
                - self.gear_ratio * motor_torque[j]
        });
        self.filtered += (tau - self.filtered) * self.alpha;
        let Some(jt_inv) = jacobian.transpose().try_inverse() else {
            return WrenchEstimate::default();
        };
        // τ [N·m] = Jᵀ f with J in mm/rad: f = 1000 J⁻ᵀ τ (N for the force rows, N·mm for the
        // angle rows).
        let f = jt_inv * self.filtered * 1000.0;
        let d = needle.axis;
        let yaw = d.y.atan2(d.x);
        let pitch_axis = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
        WrenchEstimate {
            force: Vector3::new(f[0], f[1], f[2]),
            torque: Vector3::z() * f[3] + pitch_axis * f[4],
        }
    }
}

/// Depth of the needle in tissue from the estimated forces: contact starts when the axial
/// resistance exceeds a threshold, and the depth is how far the tip has advanced along the axis
/// since; it ends when the tip is back behind the contact point.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceDepth {
    contact_force: f64,
    contact_point: Option<Vector3<f64>>,
}

impl ForceDepth {
    /// With the contact threshold from `config`.
    pub fn new(config: &EstimationConfig) -> Self {
        Self {
            contact_force: config.contact_force,
            contact_point: None,
        }
    }

    /// One tick: the estimated wrench and the needle from the encoders; the depth in mm.
    pub fn update(&mut self, wrench: &WrenchEstimate, needle: &NeedleState) -> f64 {
        let resistance = -wrench.force.dot(&needle.axis);
        if self.contact_point.is_none() && resistance > self.contact_force {
            self.contact_point = Some(needle.tip);
        }
        let Some(p) = self.contact_point else {
            return 0.0;
        };
        let depth = (needle.tip - p).dot(&needle.axis);
        if depth <= 0.0 && resistance < self.contact_force {
            self.contact_point = None;
            return 0.0;
        }
        depth.max(0.0)
    }
}

/// Depth from the fixed tissue geometry: the length of the needle inside the (outer) block, from
/// forward kinematics of the encoders. The controller knows the block from registration.
pub fn geometric_depth(block: &TissueBlock, needle: &NeedleState, length: f64) -> f64 {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let span = needle.tip - needle.hub;
    for a in 0..3 {
        if span[a].abs() < 1e-12 {
            if needle.hub[a] < block.min[a] || needle.hub[a] > block.max[a] {
                return 0.0;
            }
        } else {
            let ta = (block.min[a] - needle.hub[a]) / span[a];
            let tb = (block.max[a] - needle.hub[a]) / span[a];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    if t1 > t0 { (t1 - t0) * length } else { 0.0 }
}
