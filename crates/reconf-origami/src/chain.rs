//! Stacks of modules: composition of poses (section 2.3) and per-module results.

use nalgebra::Vector3;
use serde::Serialize;

use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;
use crate::pose::Pose;

/// One module's part of a chain result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModuleResult {
    /// `T_m` (joint plane to joint plane).
    pub tm: Pose,
    /// X-Y-Z Euler angles of `T_m`, rad.
    pub euler_xyz: [f64; 3],
    /// Translation of `T_m`, m.
    pub d: [f64; 3],
    /// Diagonal lengths, m.
    pub diagonals: [f64; 3],
    /// Pose of this module's top surface in the chain's base frame (bottom surface of module
    /// 1's bottom plate).
    pub top_in_base: Pose,
}

/// [`compose_chain`] into an existing vector (no allocation once it has the capacity).
pub fn compose_chain_into(modules: &[ModuleGeometry], shapes: &[ModuleShape], out: &mut Vec<ModuleResult>) {
    out.clear();
    let mut acc = Pose::IDENTITY;
    for (g, s) in modules.iter().zip(shapes) {
        acc = acc.compose(&g.outer_pose(s));
        let t = s.pose.translation;
        out.push(ModuleResult {
            tm: s.pose,
            euler_xyz: s.pose.euler_xyz(),
            d: [t.x, t.y, t.z],
            diagonals: s.diagonals,
            top_in_base: acc,
        });
    }
}

/// Chains module shapes: `T = prod_j T_b T_m^j T_t`.
pub fn compose_chain(modules: &[ModuleGeometry], shapes: &[ModuleShape]) -> Vec<ModuleResult> {
    let mut acc = Pose::IDENTITY;
    modules
        .iter()
        .zip(shapes)
        .map(|(g, s)| {
            acc = acc.compose(&g.outer_pose(s));
            let t = s.pose.translation;
            ModuleResult {
                tm: s.pose,
                euler_xyz: s.pose.euler_xyz(),
                d: [t.x, t.y, t.z],
                diagonals: s.diagonals,
                top_in_base: acc,
            }
        })
        .collect()
}

/// Centre of the top surface of the top plate, in the base frame (m).
pub fn end_effector(results: &[ModuleResult]) -> Vector3<f64> {
    results.last().map(|r| r.top_in_base.translation).unwrap_or_else(Vector3::zeros)
}
