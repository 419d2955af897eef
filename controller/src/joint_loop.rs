//! The 2 kHz joint position loop of one motor: state feedback with integral action and a
//! Luenberger observer, both designed by pole placement on the exact discrete drive model at
//! start-up (no hand-tuned gains).
//!
//! Design model (motor-side units, relative to home): `x[k+1] = Φ x[k] + Γ V[k]`, measured output
//! `y = θm` (the encoder is on the motor shaft). Augmented with the integrator
//! `z[k+1] = z[k] + (y[k] − r[k])`, the control law is
//! `V = −K (x̂ − x_ref) − k_z z + V_ff` with `x_ref = [i_ff, r, ṙ, r, ṙ]` and the feedforward
//! voltage `V_ff` that holds the reference speed in steady state. Closed-loop poles: the dominant
//! pair, the integrator pole, the electrical pole where it is, and the tendon resonance at its
//! frequency with more damping. Observer poles: the dominant pair `observer-speedup` times
//! faster, the electrical pole, the resonance with damping at least 0.5.

use nalgebra::{Complex, DMatrix, DVector, SMatrix, SVector};
use sabir_config::PoleConfig;
use sabir_robot::drive::{DriveModel, MOTOR_ANGLE};

use crate::pole_placement::{PlacementError, discrete, pair, place, place_observer};

/// The gains of one joint loop and the model they were designed on.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLoopDesign {
    /// Discrete state matrix of the drive.
    pub phi: SMatrix<f64, 5, 5>,
    /// Discrete voltage input column.
    pub gamma: SVector<f64, 5>,
    /// State-feedback gain on the five drive states.
    pub k: SVector<f64, 5>,
    /// Integrator gain.
    pub k_z: f64,
    /// Observer gain.
    pub l: SVector<f64, 5>,
    /// Closed-loop poles asked for (discrete), controller then observer.
    pub controller_poles: Vec<Complex<f64>>,
    /// Observer poles asked for (discrete).
    pub observer_poles: Vec<Complex<f64>>,
    /// Gear ratio (motor turns per joint turn).
    pub gear_ratio: f64,
    /// Voltage limit.
    pub voltage_limit: f64,
    /// Steady-state current per unit motor speed (A per rad/s), for the feedforward.
    current_per_speed: f64,
    /// Steady-state voltage per unit motor speed (V per rad/s).
    voltage_per_speed: f64,
}

impl JointLoopDesign {
    /// Designs the loop for `model` sampled every `period_s` with poles from `poles`.
    pub fn new(
        model: &DriveModel,
        period_s: f64,
        poles: &PoleConfig,
    ) -> Result<Self, PlacementError> {
        let d = model.discretize(period_s);
        let phi = d.phi;
        let gamma: SVector<f64, 5> = d.gamma.column(0).into_owned();
        // Open-loop electrical pole (the fastest real eigenvalue) and tendon resonance.
        let eig = model.a.complex_eigenvalues();
        let electrical = eig
            .iter()
            .filter(|e| e.im.abs() < 1e-6)
            .map(|e| e.re)
            .fold(0.0f64, f64::min);
        let (wr, zr) = model.resonance();
        let ts = period_s;
        let dominant = pair(poles.dominant_rad_s, poles.dominant_damping);
        let resonance = pair(wr, poles.resonance_damping.max(zr));
        let mut controller_poles = vec![
            discrete(dominant[0], ts),
            discrete(dominant[1], ts),
            discrete(Complex::new(-poles.integral_rad_s, 0.0), ts),
            discrete(Complex::new(electrical, 0.0), ts),
        ];
        controller_poles.extend(resonance.iter().map(|s| discrete(*s, ts)));
        let fast = pair(
            poles.dominant_rad_s * poles.observer_speedup,
            poles.dominant_damping,
        );
        let observer_resonance = pair(wr, poles.resonance_damping.max(0.5));
        let mut observer_poles = vec![
            discrete(fast[0], ts),
            discrete(fast[1], ts),
            discrete(Complex::new(electrical, 0.0), ts),
        ];
        observer_poles.extend(observer_resonance.iter().map(|s| discrete(*s, ts)));

        // Augmented system for the controller.
        let mut phi_a = DMatrix::<f64>::zeros(6, 6);
        phi_a.view_mut((0, 0), (5, 5)).copy_from(&phi);
        phi_a[(5, MOTOR_ANGLE)] = 1.0;
        phi_a[(5, 5)] = 1.0;
        let mut gamma_a = DVector::<f64>::zeros(6);
        gamma_a.rows_mut(0, 5).copy_from(&gamma);
        let ka = place(&phi_a, &gamma_a, &controller_poles)?;
        let mut c = DVector::<f64>::zeros(5);
        c[MOTOR_ANGLE] = 1.0;
        let phi_d = DMatrix::from_column_slice(5, 5, phi.as_slice());
        let l = place_observer(&phi_d, &c, &observer_poles)?;

        let p = &model.params;
        let n = p.gear_ratio;
        let b_total = p.rotor_damping + p.link_damping / (n * n);
        let current_per_speed = b_total / p.torque_constant;
        Ok(Self {
            phi,
            gamma,
            k: SVector::<f64, 5>::from_iterator(ka.iter().take(5).copied()),
            k_z: ka[5],
            l: SVector::<f64, 5>::from_iterator(l.iter().copied()),
            controller_poles,
            observer_poles,
            gear_ratio: n,
            voltage_limit: p.voltage_limit,
            current_per_speed,
            voltage_per_speed: p.resistance * current_per_speed + p.torque_constant,
        })
    }

    /// The closed-loop matrix of the augmented system, `Φa − Γa Ka` (for checks).
    pub fn closed_loop(&self) -> DMatrix<f64> {
        let mut m = DMatrix::<f64>::zeros(6, 6);
        for r in 0..5 {
            for c in 0..5 {
                m[(r, c)] = self.phi[(r, c)] - self.gamma[r] * self.k[c];
            }
            m[(r, 5)] = -self.gamma[r] * self.k_z;
        }
        m[(5, MOTOR_ANGLE)] = 1.0;
        m[(5, 5)] = 1.0;
        m
    }

    /// The observer error matrix `Φ − L C` (for checks).
    pub fn observer_error(&self) -> DMatrix<f64> {
        let mut m = DMatrix::from_column_slice(5, 5, self.phi.as_slice());
        for r in 0..5 {
            m[(r, MOTOR_ANGLE)] -= self.l[r];
        }
        m
    }
}

/// What one joint loop computed at a tick (the controller publishes these as software state).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointLoopOutput {
    /// Voltage to apply (after the limit).
    pub voltage: f64,
    /// Whether the limit clipped it.
    pub saturated: bool,
    /// Integrator state.
    pub integrator: f64,
    /// Observer estimate `[i, θm, ωm, θl, ωl]` (motor side).
    pub estimate: [f64; 5],
    /// Encoder minus predicted motor angle, motor side.
    pub innovation: f64,
}

/// The running state of one joint loop.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLoop {
    design: JointLoopDesign,
    x_hat: SVector<f64, 5>,
    z: f64,
}

impl JointLoop {
    /// A loop at rest at home.
    pub fn new(design: JointLoopDesign) -> Self {
        Self {
            design,
            x_hat: SVector::zeros(),
            z: 0.0,
        }
    }

    /// Restarts the loop at rest at `y` (motor-side angle relative to home, as measured): the
    /// observer at that angle with no current or speed, the integrator empty. What a controller
    /// that starts on a robot already away from home does, so that its first voltage is the one
    /// that holds the measured angle and not a step towards home.
    pub fn hold_at(&mut self, y: f64) {
        self.x_hat = SVector::from([0.0, y, 0.0, y, 0.0]);
        self.z = 0.0;
    }

    /// The observer's estimate of the motor angle (motor side, relative to home): a filtered
    /// reading, between the encoder's counts, that a halt holds.
    pub fn motor_angle(&self) -> f64 {
        self.x_hat[MOTOR_ANGLE]
    }

    /// Its design.
    pub fn design(&self) -> &JointLoopDesign {
        &self.design
    }

    /// One tick: from the encoder reading `y` (motor-side angle relative to home) and the
    /// reference `r` and its rate `r_dot` (motor side), the voltage for the next period. Updates
    /// the observer with the voltage actually applied. No allocation.
    pub fn update(&mut self, y: f64, r: f64, r_dot: f64) -> JointLoopOutput {
        let d = &self.design;
        let innovation = y - self.x_hat[MOTOR_ANGLE];
        let i_ff = d.current_per_speed * r_dot;
        let x_ref = SVector::<f64, 5>::new(i_ff, r, r_dot, r, r_dot);
        let v_ff = d.voltage_per_speed * r_dot;
        let error = self.x_hat - x_ref;
        let z_next = self.z + (y - r);
        let raw = -d.k.dot(&error) - d.k_z * z_next + v_ff;
        let limit = d.voltage_limit;
        let voltage = raw.clamp(-limit, limit);
        let saturated = voltage != raw;
        // Anti-windup by conditional integration: the integrator holds while the voltage saturates.
        if !saturated {
            self.z = z_next;
        }
        self.x_hat = d.phi * self.x_hat + d.gamma * voltage + d.l * innovation;
        JointLoopOutput {
            voltage,
            saturated,
            integrator: self.z,
            estimate: self.x_hat.into(),
            innovation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pole_placement::eigenvalues;

    fn design() -> JointLoopDesign {
        let cfg = sabir_config::load_or_default(None).unwrap().config;
        JointLoopDesign::new(
            &DriveModel::new(&cfg.plant.drive),
            cfg.clock.period_ns as f64 * 1e-9,
            &cfg.controller.poles,
        )
        .unwrap()
    }

    fn matches(got: &[Complex<f64>], want: &[Complex<f64>]) {
        let mut unused: Vec<Complex<f64>> = got.to_vec();
        for w in want {
            let (i, d) = unused
                .iter()
                .enumerate()
                .map(|(i, g)| (i, (g - w).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(
                d < 1e-6,
                "pole {w} not placed: closest {} (all {got:?})",
                unused[i]
            );
            unused.remove(i);
        }
    }

    #[test]
    fn the_closed_loop_poles_are_where_configured() {
        let d = design();
        matches(&eigenvalues(&d.closed_loop()), &d.controller_poles);
        matches(&eigenvalues(&d.observer_error()), &d.observer_poles);
        // All inside the unit circle.
        assert!(
            d.controller_poles
                .iter()
                .chain(&d.observer_poles)
                .all(|p| p.norm() < 1.0)
        );
    }
}

#[cfg(test)]
mod plant_tests {
    use super::*;
    use sim_plant::{DriveCommand, Plant};

    #[test]
    fn the_loops_track_a_joint_step_on_the_simulated_plant() {
        let cfg = sabir_config::load_or_default(None).unwrap().config;
        let model = DriveModel::new(&cfg.plant.drive);
        let design = JointLoopDesign::new(&model, 0.5e-3, &cfg.controller.poles).unwrap();
        let mut loops: Vec<JointLoop> = (0..5).map(|_| JointLoop::new(design.clone())).collect();
        let mut plant = Plant::new(&cfg.plant, 500_000).unwrap();
        let home = cfg.plant.geometry.home;
        let n = cfg.plant.drive.gear_ratio;
        let step = 0.01; // rad at the joint
        let mut peak = 0.0f64;
        for k in 0..2000 {
            let r = plant.reading();
            let mut cmd = DriveCommand {
                voltage: [0.0; 5],
                enable: true,
            };
            for j in 0..5 {
                let y = n * (r.joint_position[j] - home[j]);
                cmd.voltage[j] = loops[j].update(y, n * step, 0.0).voltage;
            }
            plant.step(&cmd);
            if k > 100 {
                peak = peak.max((plant.joint_angles()[0] - home[0]) / step);
            }
        }
        let q = plant.joint_angles();
        for j in 0..5 {
            let err = q[j] - home[j] - step;
            // Within two encoder counts after 1 s.
            assert!(
                err.abs() < 2.0 * std::f64::consts::TAU / 20000.0,
                "joint {j} error {err}"
            );
        }
        assert!(peak < 1.2, "overshoot {peak}");
    }
}
