//! Pole placement for single-input discrete systems (Ackermann's formula), in balanced
//! coordinates so the badly scaled drive states (amperes next to radians) stay well conditioned.

use nalgebra::{Complex, DMatrix, DVector};

/// Why poles could not be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    /// The number of poles differs from the system order.
    #[error("{poles} poles given for a system of order {order}")]
    WrongCount {
        /// Poles given.
        poles: usize,
        /// System order.
        order: usize,
    },
    /// The controllability (or observability) matrix is singular.
    #[error("the system is not controllable from this input (or not observable from this output)")]
    Uncontrollable,
    /// Complex poles do not come in conjugate pairs.
    #[error("complex poles must come in conjugate pairs")]
    NotConjugate,
}

/// A continuous-time pole `s` mapped to discrete time: `z = e^{s·Ts}`.
pub fn discrete(s: Complex<f64>, ts: f64) -> Complex<f64> {
    (s * ts).exp()
}

/// The pair `s = −ζω ± jω√(1−ζ²)` (or two real poles for ζ ≥ 1).
pub fn pair(omega: f64, zeta: f64) -> [Complex<f64>; 2] {
    if zeta >= 1.0 {
        let r = (zeta * zeta - 1.0).sqrt();
        [
            Complex::new(-omega * (zeta - r), 0.0),
            Complex::new(-omega * (zeta + r), 0.0),
        ]
    } else {
        let im = omega * (1.0 - zeta * zeta).sqrt();
        [
            Complex::new(-zeta * omega, im),
            Complex::new(-zeta * omega, -im),
        ]
    }
}

/// Coefficients `[1, c1, …, cn]` of the monic polynomial with these roots.
pub fn polynomial(roots: &[Complex<f64>]) -> Result<Vec<f64>, PlacementError> {
    let mut c = vec![Complex::new(1.0, 0.0)];
    for r in roots {
        let mut next = vec![Complex::new(0.0, 0.0); c.len() + 1];
        for (i, ci) in c.iter().enumerate() {
            next[i] += ci;
            next[i + 1] -= ci * r;
        }
        c = next;
    }
    let scale = c.iter().map(|z| z.norm()).fold(1.0, f64::max);
    if c.iter().any(|z| z.im.abs() > 1e-9 * scale) {
        return Err(PlacementError::NotConjugate);
    }
    Ok(c.into_iter().map(|z| z.re).collect())
}

/// State-feedback gain `K` (for `u = −K x`) that puts the eigenvalues of `Φ − Γ K` at `poles`
/// (discrete time). The system is balanced with a diagonal similarity before Ackermann's formula,
/// and the gain is mapped back.
pub fn place(
    phi: &DMatrix<f64>,
    gamma: &DVector<f64>,
    poles: &[Complex<f64>],
) -> Result<DVector<f64>, PlacementError> {
    let n = phi.nrows();
    if poles.len() != n {
        return Err(PlacementError::WrongCount {
            poles: poles.len(),
            order: n,
        });
    }
    let coeffs = polynomial(poles)?;
    // Balance: x = D x̃ with D chosen so the controllability columns have comparable rows.
    let mut w = DMatrix::<f64>::zeros(n, n);
    let mut col = gamma.clone();
    for k in 0..n {
        w.set_column(k, &col);
        col = phi * col;
    }
    let d: Vec<f64> = (0..n)
        .map(|i| {
            let m = w.row(i).amax();
            if m > 0.0 { m } else { 1.0 }
        })
        .collect();
    let dm = DMatrix::from_diagonal(&DVector::from_vec(d.clone()));
    let dinv = DMatrix::from_diagonal(&DVector::from_vec(d.iter().map(|x| 1.0 / x).collect()));
    let phi_b = &dinv * phi * &dm;
    let gamma_b = &dinv * gamma;
    let mut wb = DMatrix::<f64>::zeros(n, n);
    let mut col = gamma_b.clone();
    for k in 0..n {
        wb.set_column(k, &col);
        col = &phi_b * col;
    }
    let wb_inv = wb.try_inverse().ok_or(PlacementError::Uncontrollable)?;
    // φ(Φ) by Horner's rule.
    let mut poly = DMatrix::<f64>::identity(n, n) * coeffs[0];
    for c in &coeffs[1..] {
        poly = &poly * &phi_b + DMatrix::<f64>::identity(n, n) * *c;
    }
    let last = wb_inv.row(n - 1).into_owned();
    let k_b = last * poly;
    // u = −K̃ x̃ = −K̃ D⁻¹ x.
    let k = k_b * dinv;
    Ok(k.transpose())
}

/// Observer gain `L` that puts the eigenvalues of `Φ − L C` at `poles`, by duality.
pub fn place_observer(
    phi: &DMatrix<f64>,
    c: &DVector<f64>,
    poles: &[Complex<f64>],
) -> Result<DVector<f64>, PlacementError> {
    place(&phi.transpose(), c, poles)
}

/// Eigenvalues of a square matrix, sorted by argument then modulus (for comparisons in tests).
pub fn eigenvalues(m: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let mut e: Vec<Complex<f64>> = m.complex_eigenvalues().iter().copied().collect();
    e.sort_by(|a, b| {
        a.arg()
            .total_cmp(&b.arg())
            .then(a.norm().total_cmp(&b.norm()))
    });
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn places_the_poles_of_a_double_integrator() {
        let ts = 0.01;
        let phi = DMatrix::from_row_slice(2, 2, &[1.0, ts, 0.0, 1.0]);
        let gamma = DVector::from_vec(vec![0.5 * ts * ts, ts]);
        let poles = [Complex::new(0.9, 0.1), Complex::new(0.9, -0.1)];
        let k = place(&phi, &gamma, &poles).unwrap();
        let closed = &phi - &gamma * k.transpose();
        let mut got = eigenvalues(&closed);
        let mut want = poles.to_vec();
        got.sort_by(|a, b| a.im.total_cmp(&b.im));
        want.sort_by(|a, b| a.im.total_cmp(&b.im));
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).norm() < 1e-9, "{g} vs {w}");
        }
    }

    #[test]
    fn refuses_wrong_counts_and_unpaired_complex_poles() {
        let phi = DMatrix::identity(2, 2);
        let gamma = DVector::from_vec(vec![1.0, 0.0]);
        assert!(matches!(
            place(&phi, &gamma, &[Complex::new(0.5, 0.0)]),
            Err(PlacementError::WrongCount { .. })
        ));
        assert_eq!(
            place(
                &phi,
                &gamma,
                &[Complex::new(0.5, 0.1), Complex::new(0.5, 0.2)]
            ),
            Err(PlacementError::NotConjugate)
        );
        assert_eq!(
            place(
                &phi,
                &gamma,
                &[Complex::new(0.5, 0.0), Complex::new(0.4, 0.0)]
            ),
            Err(PlacementError::Uncontrollable)
        );
    }
}
