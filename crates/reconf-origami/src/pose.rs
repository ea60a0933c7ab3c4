//! Rigid poses and the thesis's X-Y-Z Euler angles (section 2.3).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transformation `x -> rotation * x + translation` (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Proper rotation matrix.
    pub rotation: Matrix3<f64>,
    /// Translation in metres.
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity.
    pub const IDENTITY: Pose = Pose {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// A pure translation along z (the plate offsets `T_b`, `T_t` of Eq. 2.12).
    pub fn translation_z(z: f64) -> Self {
        Pose { rotation: Matrix3::identity(), translation: Vector3::new(0.0, 0.0, z) }
    }

    /// Builds `T_m(alpha, beta, phi, d)` of section 2.3.
    pub fn from_euler_xyz(euler_xyz: [f64; 3], translation: Vector3<f64>) -> Self {
        Pose { rotation: rotation_from_euler_xyz(euler_xyz), translation }
    }

    /// `self * other` (apply `other` first).
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse transformation.
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose { rotation: rt, translation: -(rt * self.translation) }
    }

    /// Maps a point.
    pub fn transform_point(&self, point: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * point + self.translation
    }

    /// The X-Y-Z Euler angles `[alpha, beta, phi]` of the rotation (see [`euler_xyz`]).
    pub fn euler_xyz(&self) -> [f64; 3] {
        euler_xyz(&self.rotation)
    }

    /// The unit normal of the moving plate (its local z axis) in the parent frame.
    pub fn normal(&self) -> Vector3<f64> {
        self.rotation.column(2).into_owned()
    }
}

/// Rotation about x by `angle`.
pub fn rot_x(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y by `angle`.
pub fn rot_y(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z by `angle`.
pub fn rot_z(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `Rx(alpha) * Ry(beta) * Rz(phi)`: the matrix printed in section 2.3 (checked entry by
/// entry in the tests).
pub fn rotation_from_euler_xyz([alpha, beta, phi]: [f64; 3]) -> Matrix3<f64> {
    rot_x(alpha) * rot_y(beta) * rot_z(phi)
}

/// Inverse of [`rotation_from_euler_xyz`]: `beta = asin(R13)` in `[-pi/2, pi/2]`,
/// `alpha = atan2(-R23, R33)` and `phi = atan2(-R12, R11)` in `(-pi, pi]`. At the gimbal
/// lock (`|beta| = pi/2`) `phi` is set to 0 and the whole turn goes to `alpha`.
pub fn euler_xyz(rotation: &Matrix3<f64>) -> [f64; 3] {
    let r13 = rotation[(0, 2)].clamp(-1.0, 1.0);
    let beta = r13.asin();
    if (1.0 - r13.abs()) < 1e-12 {
        // Gimbal lock: only alpha +/- phi is defined.
        let alpha = rotation[(2, 1)].atan2(rotation[(1, 1)]);
        return [alpha, beta, 0.0];
    }
    let alpha = (-rotation[(1, 2)]).atan2(rotation[(2, 2)]);
    let phi = (-rotation[(0, 1)]).atan2(rotation[(0, 0)]);
    [alpha, beta, phi]
}

/// Rotation matrix about the unit axis `axis` by `angle` (Rodrigues' formula, Eq. 2.6).
pub fn rodrigues(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let s = axis.cross_matrix();
    Matrix3::identity() + s * angle.sin() + s * s * (1.0 - angle.cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_matches_section_2_3_entry_by_entry() {
        let (a, b, p) = (0.3_f64, -0.7_f64, 1.9_f64);
        let (sa, ca, sb, cb, sp, cp) = (a.sin(), a.cos(), b.sin(), b.cos(), p.sin(), p.cos());
        let printed = Matrix3::new(
            cb * cp,
            -cb * sp,
            sb,
            sa * sb * cp + ca * sp,
            -sa * sb * sp + ca * cp,
            -sa * cb,
            -ca * sb * cp + sa * sp,
            ca * sb * sp + sa * cp,
            ca * cb,
        );
        let ours = rotation_from_euler_xyz([a, b, p]);
        assert!((printed - ours).abs().max() < 1e-15);
        let back = euler_xyz(&ours);
        assert!((back[0] - a).abs() < 1e-12 && (back[1] - b).abs() < 1e-12 && (back[2] - p).abs() < 1e-12);
    }

    #[test]
    fn rodrigues_is_a_rotation_about_its_axis() {
        let axis = Vector3::new(1.0, 2.0, -0.5).normalize();
        let r = rodrigues(&axis, 0.8);
        assert!((r * axis - axis).norm() < 1e-14);
        assert!((r.determinant() - 1.0).abs() < 1e-14);
        assert!((rodrigues(&Vector3::z(), 0.4) - rot_z(0.4)).abs().max() < 1e-15);
    }

    #[test]
    fn compose_and_inverse_round_trip() {
        let a = Pose::from_euler_xyz([0.1, 0.2, 0.3], Vector3::new(0.01, -0.02, 0.03));
        let b = Pose::from_euler_xyz([-0.4, 0.5, -0.6], Vector3::new(0.0, 0.01, 0.04));
        let ab = a.compose(&b);
        let back = ab.compose(&b.inverse());
        assert!((back.rotation - a.rotation).abs().max() < 1e-14);
        assert!((back.translation - a.translation).norm() < 1e-15);
    }
}
