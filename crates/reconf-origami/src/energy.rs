//! Potential energy of a module, Eq. 2.10.
//!
//! SVJ term: `E_i = k_i gamma_i^2 / 2` with `b_i = b_ini cos(gamma_i / 2)` (Eq. 2.3), so
//! `E_i = 2 k_i acos(x_i)^2` with `x_i = b_i / b_ini`. That function is smooth and convex on
//! `(-1, 1]` and has the finite slope `-4 k_i` at rest (`x = 1`).
//! Tube term: `k_t sigma_j^2 / 2` summed over the 12 joint tubes.

use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;

/// `(acos(x)^2, d/dx, d^2/dx^2)`, with a series near `x = 1` where the closed forms cancel.
/// Lengths above the rest length (`x > 1`) count as `x = 1`: a diagonal cannot be stretched.
pub fn acos_squared(x: f64) -> (f64, f64, f64) {
    let t = (1.0 - x).max(0.0);
    if t < 1e-4 {
        // acos(1 - t)^2 = 2t + t^2/3 + 4t^3/45 + t^4/35 + ...
        let value = 2.0 * t + t * t / 3.0 + 4.0 * t * t * t / 45.0 + t.powi(4) / 35.0;
        let d1 = -(2.0 + 2.0 * t / 3.0 + 12.0 * t * t / 45.0 + 4.0 * t.powi(3) / 35.0);
        let d2 = 2.0 / 3.0 + 24.0 * t / 45.0 + 12.0 * t * t / 35.0;
        return (value, d1, d2);
    }
    let xc = x.clamp(-1.0, 1.0);
    let a = xc.acos();
    let s = (1.0 - xc * xc).max(1e-300).sqrt();
    let d1 = -2.0 * a / s;
    let d2 = (2.0 + xc * d1) / (1.0 - xc * xc).max(1e-300);
    (a * a, d1, d2)
}

/// SVJ energy `2 k acos(b / b_ini)^2` (J) of diagonal lengths `b`, stiffness `k` in N·m/rad.
pub fn svj_energy(geometry: &ModuleGeometry, stiffness: &[f64; 3], diagonals: &[f64; 3]) -> f64 {
    (0..3).map(|i| 2.0 * stiffness[i] * acos_squared(diagonals[i] / geometry.diagonal_rest_lengths()[i]).0).sum()
}

/// Tube energy `k_t / 2 * sum sigma_j^2` (J).
pub fn tube_energy(geometry: &ModuleGeometry, shape: &ModuleShape) -> f64 {
    if geometry.tube_stiffness() == 0.0 {
        return 0.0;
    }
    0.5 * geometry.tube_stiffness() * geometry.tube_rotations(shape).iter().map(|r| r.norm_squared()).sum::<f64>()
}

/// Total module energy, Eq. 2.10 (J).
pub fn module_energy(geometry: &ModuleGeometry, stiffness: &[f64; 3], shape: &ModuleShape) -> f64 {
    svj_energy(geometry, stiffness, &shape.diagonals) + tube_energy(geometry, shape)
}

#[cfg(test)]
mod tests {
    use super::acos_squared;

    #[test]
    fn series_and_closed_form_agree() {
        for x in [0.99989_f64, 0.9999, 0.99991] {
            let a = x.acos();
            let (v, d1, _) = acos_squared(x);
            assert!((v - a * a).abs() < 1e-12, "{x}");
            assert!((d1 + 2.0 * a / (1.0 - x * x).sqrt()).abs() < 1e-8);
        }
        let h = 1e-5;
        for x in [0.2_f64, 0.7, 0.95, 0.99995] {
            let (_, d1, d2) = acos_squared(x);
            let fd1 = (acos_squared(x + h).0 - acos_squared(x - h).0) / (2.0 * h);
            let fd2 = (acos_squared(x + h).1 - acos_squared(x - h).1) / (2.0 * h);
            assert!((d1 - fd1).abs() < 1e-6 && (d2 - fd2).abs() < 1e-4, "{x}: {d1} {fd1} {d2} {fd2}");
        }
    }
}
