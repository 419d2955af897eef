//! One motor + tendon drive as a fifth-order linear model, discretized exactly (zero-order hold).
//!
//! States `x = [i, θm, ωm, θl, ωl]`: armature current, motor angle and speed, and the load (joint)
//! angle and speed referred to the motor side (`θl = N·θjoint`). Inputs `u = [V, τ, s]`: amplifier
//! voltage, external torque on the joint (N·m, at the joint) and tendon slip (rad of motor angle,
//! an offset in the tendon spring). With `k = kt/N²`, `c = ct/N²`, `Jl = Jjoint/N²`, `bl = bjoint/N²`:
//!
//! ```text
//! L  di/dt  = V − R i − Ke ωm
//! Jm dωm/dt = Kt i − bm ωm − k (θm − θl − s) − c (ωm − ωl)
//! Jl dωl/dt = −bl ωl + k (θm − θl − s) + c (ωm − ωl) + τ / N
//! ```
//!
//! From voltage to motor angle this is `K / [s (τe s + 1)(τm s + 1)(s²/ωr² + 2ζ s/ωr + 1)]`: a free
//! integrator, the electrical pole, the mechanical pole and the lightly damped tendon resonance.

use nalgebra::{SMatrix, SVector};
use sabir_config::DriveParams;

/// Drive state `[i, θm, ωm, θl, ωl]`.
pub type DriveState = SVector<f64, 5>;
/// Continuous state matrix.
pub type StateMatrix = SMatrix<f64, 5, 5>;
/// Continuous input matrix for `[V, τ, s]`.
pub type InputMatrix = SMatrix<f64, 5, 3>;

/// Index of the armature current in [`DriveState`].
pub const CURRENT: usize = 0;
/// Index of the motor angle.
pub const MOTOR_ANGLE: usize = 1;
/// Index of the motor speed.
pub const MOTOR_SPEED: usize = 2;
/// Index of the motor-side load angle.
pub const LOAD_ANGLE: usize = 3;
/// Index of the motor-side load speed.
pub const LOAD_SPEED: usize = 4;

/// The continuous model `ẋ = A x + B u` of one drive.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveModel {
    /// State matrix.
    pub a: StateMatrix,
    /// Input matrix (columns: voltage, joint torque, tendon slip).
    pub b: InputMatrix,
    /// The parameters it was built from.
    pub params: DriveParams,
}

/// The exact discretization of a [`DriveModel`] over one step `h`:
/// `x[k+1] = Φ x[k] + Γ u[k]` with `Φ = e^{A h}`, `Γ = ∫₀ʰ e^{A s} ds B`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteDrive {
    /// Step length in seconds.
    pub h: f64,
    /// State transition.
    pub phi: StateMatrix,
    /// Input matrix.
    pub gamma: InputMatrix,
}

impl DriveModel {
    /// Builds the continuous model from validated parameters.
    pub fn new(p: &DriveParams) -> Self {
        let n = p.gear_ratio;
        let k = p.tendon_stiffness / (n * n);
        let c = p.tendon_damping / (n * n);
        let jl = p.link_inertia / (n * n);
        let bl = p.link_damping / (n * n);
        let (jm, bm, kt, l, r) = (
            p.rotor_inertia,
            p.rotor_damping,
            p.torque_constant,
            p.inductance,
            p.resistance,
        );
        #[rustfmt::skip]
        let a = StateMatrix::new(
            -r / l, 0.0,     -kt / l,       0.0,     0.0,
            0.0,    0.0,     1.0,           0.0,     0.0,
            kt / jm, -k / jm, -(bm + c) / jm, k / jm,  c / jm,
            0.0,    0.0,     0.0,           0.0,     1.0,
            0.0,    k / jl,  c / jl,        -k / jl, -(bl + c) / jl,
        );
        #[rustfmt::skip]
        let b = InputMatrix::new(
            1.0 / l, 0.0,            0.0,
            0.0,     0.0,            0.0,
            0.0,     0.0,            k / jm,
            0.0,     0.0,            0.0,
            0.0,     1.0 / (n * jl), -k / jl,
        );
        Self {
            a,
            b,
            params: p.clone(),
        }
    }

    /// Exact zero-order-hold discretization over `h` seconds, from the exponential of the
    /// augmented matrix `[[A, B], [0, 0]] h`.
    pub fn discretize(&self, h: f64) -> DiscreteDrive {
        let mut m = SMatrix::<f64, 8, 8>::zeros();
        m.fixed_view_mut::<5, 5>(0, 0).copy_from(&(self.a * h));
        m.fixed_view_mut::<5, 3>(0, 5).copy_from(&(self.b * h));
        let e = m.exp();
        DiscreteDrive {
            h,
            phi: e.fixed_view::<5, 5>(0, 0).into_owned(),
            gamma: e.fixed_view::<5, 3>(0, 5).into_owned(),
        }
    }

    /// Frequency (rad/s) and damping ratio of the tendon resonance: the complex pair of `A`'s
    /// eigenvalues with the largest imaginary part.
    pub fn resonance(&self) -> (f64, f64) {
        let eig = self.a.complex_eigenvalues();
        let pole = eig
            .iter()
            .copied()
            .max_by(|x, y| x.im.total_cmp(&y.im))
            .expect("five eigenvalues");
        let wn = pole.norm();
        (wn, -pole.re / wn)
    }

    /// Joint angle per volt at steady speed: the DC speed gain `Kt / (Kt·Ke + R·b)` of the motor,
    /// converted to the joint (rad/s per V).
    pub fn speed_gain(&self) -> f64 {
        let p = &self.params;
        let n = p.gear_ratio;
        let b_total = p.rotor_damping + p.link_damping / (n * n);
        p.torque_constant / (p.torque_constant * p.torque_constant + p.resistance * b_total) / n
    }
}

impl DriveModel {
    /// Integrates the continuous model from `x0` over `t` seconds with `steps` classical RK4
    /// steps, inputs held: the independent reference the exact discretization is checked against.
    pub fn integrate_rk4(
        &self,
        x0: DriveState,
        u: SVector<f64, 3>,
        t: f64,
        steps: usize,
    ) -> DriveState {
        let h = t / steps as f64;
        let f = |x: &DriveState| self.a * x + self.b * u;
        let mut x = x0;
        for _ in 0..steps {
            let k1 = f(&x);
            let k2 = f(&(x + k1 * (h / 2.0)));
            let k3 = f(&(x + k2 * (h / 2.0)));
            let k4 = f(&(x + k3 * h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        x
    }
}

impl DiscreteDrive {
    /// Advances a state by one step with inputs held over it.
    #[inline]
    pub fn step(&self, x: &DriveState, voltage: f64, joint_torque: f64, slip: f64) -> DriveState {
        self.phi * x + self.gamma * SVector::<f64, 3>::new(voltage, joint_torque, slip)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> DriveModel {
        DriveModel::new(
            &sabir_config::load_or_default(None)
                .unwrap()
                .config
                .plant
                .drive,
        )
    }

    #[test]
    fn exact_discretization_matches_the_continuous_model() {
        let m = model();
        let d = m.discretize(0.5e-3);
        let u = SVector::<f64, 3>::new(3.0, 0.01, 0.0);
        let mut x = DriveState::zeros();
        let mut xc = DriveState::zeros();
        for _ in 0..200 {
            x = d.step(&x, u[0], u[1], u[2]);
            xc = m.integrate_rk4(xc, u, 0.5e-3, 400);
        }
        for i in 0..5 {
            assert!(
                (x[i] - xc[i]).abs() <= 1e-7 * (1.0 + xc[i].abs()),
                "state {i}: exact {} rk4 {}",
                x[i],
                xc[i]
            );
        }
    }

    #[test]
    fn the_model_has_an_integrator_two_real_poles_and_a_tendon_resonance() {
        let m = model();
        let eig = m.a.complex_eigenvalues();
        let mut n_zero = 0;
        let mut n_real = 0;
        let mut n_complex = 0;
        for e in eig.iter() {
            if e.norm() < 1e-6 {
                n_zero += 1;
            } else if e.im.abs() < 1e-6 {
                assert!(e.re < 0.0);
                n_real += 1;
            } else {
                assert!(e.re < 0.0);
                n_complex += 1;
            }
        }
        assert_eq!((n_zero, n_real, n_complex), (1, 2, 2), "{eig}");
        let (wn, zeta) = m.resonance();
        let hz = wn / (2.0 * std::f64::consts::PI);
        // The reference's 150-300 Hz band, lightly damped.
        assert!((150.0..400.0).contains(&hz), "resonance {hz} Hz");
        assert!((0.02..0.3).contains(&zeta), "damping {zeta}");
    }
}
