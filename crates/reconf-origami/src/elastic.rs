//! The module's elastic energy (Eq. 2.10) as generalised forces along its three diagonals,
//! for a dynamics engine: with the verticals rigid, a module's shape has exactly three
//! degrees of freedom, its diagonal lengths `B`, so `-dE/db_i` applied as equal and opposite
//! forces along diagonal `i` is the exact (virtual-work) elastic load, tube terms included.

use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;
use crate::newton::{TubeRest, evaluate};

/// Elastic state of one module at given diagonal lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticLoad {
    /// The kinematic shape at these diagonals (on the branch of the guess).
    pub shape: ModuleShape,
    /// Stored energy, Eq. 2.10, J.
    pub energy_j: f64,
    /// `dE/db_i`, N (negative: the joints push a shortened diagonal back out).
    pub gradient_n: [f64; 3],
    /// An upper estimate of `d^2E/db_i^2`, N/m (exact SVJ curvature plus the tube
    /// curvature at rest): the stiffness an implicit integrator needs.
    pub curvature_n_per_m: [f64; 3],
}

/// Per-module constant data of the energy gradient (built once per geometry).
#[derive(Debug, Clone, Copy)]
pub struct ElasticModel {
    tubes: TubeRest,
}

impl ElasticModel {
    /// Precomputes the tube rest directions of `geometry`.
    pub fn new(geometry: &ModuleGeometry) -> Self {
        ElasticModel { tubes: TubeRest::new(geometry) }
    }

    /// Energy, exact gradient and curvature estimate at `diagonals` (m) with SVJ stiffness
    /// `stiffness` (N·m/rad), on the branch of `guess`. `None` where no shape has these
    /// diagonals (or the kinematics is singular). Allocation-free.
    pub fn load(
        &self,
        geometry: &ModuleGeometry,
        stiffness: &[f64; 3],
        diagonals: &[f64; 3],
        guess: &ModuleShape,
    ) -> Option<ElasticLoad> {
        let b_ini = geometry.diagonal_rest_lengths();
        let x = [diagonals[0] / b_ini[0], diagonals[1] / b_ini[1], diagonals[2] / b_ini[2]];
        let e = evaluate(geometry, &self.tubes, stiffness, &x, guess)?;
        let tube = self.tubes.rest_hessian_diagonal();
        let mut gradient_n = [0.0; 3];
        let mut curvature_n_per_m = [0.0; 3];
        for i in 0..3 {
            gradient_n[i] = e.grad[i] / b_ini[i];
            curvature_n_per_m[i] = (2.0 * stiffness[i] * e.svj_d2[i] + tube[i].abs()) / (b_ini[i] * b_ini[i]);
        }
        Some(ElasticLoad { shape: e.shape, energy_j: e.energy, gradient_n, curvature_n_per_m })
    }
}

#[cfg(test)]
mod tests {
    use super::ElasticModel;
    use crate::geometry::{Chirality, ModuleGeometry};

    #[test]
    fn gradient_matches_finite_differences_of_the_energy() {
        let g = ModuleGeometry::table21(Chirality::Ccw).try_with_tube_stiffness(0.05).expect("geometry");
        let model = ElasticModel::new(&g);
        let k = [0.7, 1.3, 2.1];
        let b0 = g.diagonal_rest_lengths().map(|b| 0.8 * b);
        let rest = g.rest_shape();
        let guess = g.track_shape(&b0, &rest).expect("shape");
        let at = model.load(&g, &k, &b0, &guess).expect("load");
        let h = 1e-7;
        for i in 0..3 {
            let (mut bp, mut bm) = (b0, b0);
            bp[i] += h;
            bm[i] -= h;
            let ep = model.load(&g, &k, &bp, &guess).expect("load").energy_j;
            let em = model.load(&g, &k, &bm, &guess).expect("load").energy_j;
            let fd = (ep - em) / (2.0 * h);
            assert!((fd - at.gradient_n[i]).abs() < 1e-5 * fd.abs().max(1.0), "{i}: {fd} vs {}", at.gradient_n[i]);
            assert!(at.curvature_n_per_m[i] > 0.0);
        }
    }
}
