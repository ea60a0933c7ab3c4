//! Forward kinematics of one module, Eqs. 2.3-2.9: diagonal lengths `B` -> top-plate pose.
//!
//! Each top joint `Q_j` is joined to bottom joint `P_j` by a vertical link of length `a_j`
//! and to bottom joint `P_k` by a (virtual, straight) diagonal of length `b`. So `Q_j` lies on
//! a circle about the axis `P_j P_k` (Eqs. 2.4-2.6): centre `M_j`, radius `h_j`, angle
//! `theta_j` measured from the upward direction. The three angles follow from the rigid top
//! triangle (Eq. 2.7), solved by Newton's method from a nearby branch, and the pose from the
//! three joint correspondences (Eq. 2.8).

use nalgebra::{Matrix3, Vector3};

use crate::error::{OrigamiError, Result};
use crate::geometry::ModuleGeometry;
use crate::pose::Pose;

const NEWTON_MAX_ITER: usize = 60;

/// A solved module shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModuleShape {
    /// Diagonal lengths `b_i`, m.
    pub diagonals: [f64; 3],
    /// Facet angles `theta_j` (Eq. 2.6), rad; they identify the branch.
    pub theta: [f64; 3],
    /// `T_m`: top plate's joint frame relative to the bottom plate's joint frame.
    pub pose: Pose,
    /// Top joint centres in the base frame, m.
    pub top_joints: [Vector3<f64>; 3],
}

/// A solved shape with its three circles and the sines and cosines of its facet angles.
type Solved = (ModuleShape, [Circle; 3], [(f64, f64); 3]);

/// The circle on which top joint `j` moves for a given diagonal length.
#[derive(Debug, Clone, Copy)]
struct Circle {
    centre: Vector3<f64>,
    radius: f64,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    /// Unit axis `P_j -> P_k`, its length, and the distance of the centre from `P_j` on it.
    u: Vector3<f64>,
    l: f64,
    along: f64,
}

impl Circle {
    fn angle_of(&self, point: &Vector3<f64>) -> f64 {
        let w = point - self.centre;
        w.dot(&self.e2).atan2(w.dot(&self.e1))
    }
}

impl ModuleGeometry {
    fn circle(&self, j: usize, diagonal: f64) -> Option<Circle> {
        let a = self.vertical_lengths()[j];
        let pa = self.bottom_joints()[j];
        let pk = self.bottom_joints()[self.diagonal_bottom_of_top(j)];
        let axis = pk - pa;
        let l = axis.norm();
        let u = axis / l;
        // Eq. 2.5: distance of M_j from P_j along u.
        let along = (a * a + l * l - diagonal * diagonal) / (2.0 * l);
        let h2 = a * a - along * along;
        if h2.is_nan() || h2 <= 0.0 {
            return None;
        }
        let z = Vector3::z();
        let e1 = (z - u * z.dot(&u)).try_normalize(1e-12)?;
        let e2 = u.cross(&e1);
        Some(Circle { centre: pa + u * along, radius: h2.sqrt(), e1, e2, u, l, along })
    }

    /// Smallest and largest diagonal length for which the facet of diagonal `i` closes
    /// (`|a - l| < b < a + l`), m.
    pub fn diagonal_length_range(&self, i: usize) -> (f64, f64) {
        let (pb, qt) = self.diagonal_ends(i);
        let a = self.vertical_lengths()[qt];
        let l = (self.bottom_joints()[pb] - self.bottom_joints()[qt]).norm();
        ((a - l).abs(), a + l)
    }

    /// The rest shape.
    pub fn rest_shape(&self) -> ModuleShape {
        let diagonals = *self.diagonal_rest_lengths();
        let top_joints = self.top_joints().map(|q| self.rest_pose().transform_point(&q));
        let mut theta = [0.0; 3];
        for (j, t) in theta.iter_mut().enumerate() {
            let b = diagonals[self.diagonal_of_top(j)];
            if let Some(c) = self.circle(j, b) {
                *t = c.angle_of(&top_joints[j]);
            }
        }
        ModuleShape { diagonals, theta, pose: *self.rest_pose(), top_joints }
    }

    /// Forward kinematics (Eqs. 2.3-2.8): the shape with diagonal lengths `diagonals` on the
    /// branch nearest to `guess` (a previous shape; use [`Self::rest_shape`] to start).
    pub fn try_shape(&self, diagonals: &[f64; 3], guess: &ModuleShape) -> Result<ModuleShape> {
        self.solve_shape(diagonals, guess).map(|(shape, _, _)| shape)
    }

    /// [`Self::try_shape`] along the straight path from `from` (a solved shape) to
    /// `diagonals`, in as many substeps (up to 64) as the kinematics needs to stay on the
    /// branch of `from`: a cold solve from rest reaches a deeply folded shape this way, and
    /// a single Newton solve from far away cannot jump to another branch.
    pub fn track_shape(&self, diagonals: &[f64; 3], from: &ModuleShape) -> Result<ModuleShape> {
        let start = from.diagonals;
        let longest =
            (0..3).map(|i| (diagonals[i] - start[i]).abs() / self.diagonal_rest_lengths()[i]).fold(0.0, f64::max);
        // A short move (under a twentieth of a rest length) is trusted directly.
        if longest <= 0.05 {
            let direct = self.try_shape(diagonals, from);
            if direct.is_ok() {
                return direct;
            }
        }
        let mut steps = ((longest / 0.05).ceil() as usize).clamp(2, 64);
        loop {
            let mut shape = *from;
            let mut ok = true;
            for k in 1..=steps {
                let t = k as f64 / steps as f64;
                let b = [0, 1, 2].map(|i| start[i] + t * (diagonals[i] - start[i]));
                let b = if k == steps { *diagonals } else { b };
                match self.try_shape(&b, &shape) {
                    Ok(s) => shape = s,
                    Err(_) => {
                        ok = false;
                        break;
                    }
                }
            }
            if ok {
                return Ok(shape);
            }
            if steps >= 64 {
                return self.try_shape(diagonals, from);
            }
            steps *= 2;
        }
    }

    /// The fold limit of the three-tendon model, as a fraction of the rest lengths: the
    /// smallest `x` such that every shape with all three diagonals in `[x b_ini, b_ini]` has a
    /// pose on the rest branch (checked on a grid of the box's faces, reached from rest).
    /// Below it a facet counts as closed. Slightly above the facet's own limit
    /// `|a - l| / b_ini` (the triangle degenerates there), because the top triangle cannot
    /// follow every diagonal that far at once: for `table21` the collapse with all three
    /// diagonals equal loses its pose at 1.19 mm of 52.75, a single diagonal at 0.61 mm.
    /// At most 0.5: a module that cannot fold every diagonal to half its length is not
    /// searched further (the solvers still answer there, by continuation).
    pub fn fold_limit(&self) -> f64 {
        let b_ini = *self.diagonal_rest_lengths();
        let facet = (0..3).map(|i| self.diagonal_length_range(i).0 / b_ini[i]).fold(1e-3, f64::max) * 1.0001;
        let rest = self.rest_shape();
        let at = |x: [f64; 3], from: &ModuleShape| -> Option<ModuleShape> {
            let b = [0, 1, 2].map(|i| x[i] * b_ini[i]);
            self.track_shape(&b, from).ok()
        };
        // The symmetric collapse first (the hardest direction in the presets).
        let (mut lo, mut hi) = (facet, 1.0);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if at([mid; 3], &rest).is_some() { hi = mid } else { lo = mid }
        }
        let mut x = (hi * 1.02).max(facet);
        'candidate: for _ in 0..30 {
            if x >= 0.5 {
                return 0.5;
            }
            // Faces x_i = x, other two on a grid crowded towards the fold, each row reached
            // from the previous point (continuation along the grid lines).
            let grid = |k: usize| x + (1.0 - x) * (k as f64 / 12.0).powi(2);
            for face in 0..3 {
                let (u, v) = ((face + 1) % 3, (face + 2) % 3);
                let mut row_start = rest;
                for a in 0..=12 {
                    let mut p = [1.0; 3];
                    p[face] = x;
                    p[u] = grid(12 - a);
                    p[v] = 1.0;
                    let Some(s) = at(p, &row_start) else {
                        x *= 1.05;
                        continue 'candidate;
                    };
                    row_start = s;
                    let mut prev = s;
                    for c in 1..=12 {
                        p[v] = grid(12 - c);
                        let Some(s) = at(p, &prev) else {
                            x *= 1.05;
                            continue 'candidate;
                        };
                        prev = s;
                    }
                }
            }
            return x;
        }
        x
    }

    /// [`Self::try_shape`] and the joints' derivatives with respect to the diagonals in one
    /// pass (the circles and the final sines and cosines are shared; see `jacobians_on`):
    /// `None` where either fails.
    pub(crate) fn try_shape_jacobians(
        &self,
        diagonals: &[f64; 3],
        guess: &ModuleShape,
    ) -> Option<(ModuleShape, [Matrix3<f64>; 3], Matrix3<f64>)> {
        let (shape, circles, sc) = self.solve_shape(diagonals, guess).ok()?;
        let (dq, dtheta) = self.jacobians_on(&shape, &circles, &sc)?;
        Some((shape, dq, dtheta))
    }

    /// The shape, its three circles and the sines and cosines of its facet angles.
    fn solve_shape(&self, diagonals: &[f64; 3], guess: &ModuleShape) -> Result<Solved> {
        let fail = |residual: f64, iterations: usize| OrigamiError::NoPose {
            diagonals_mm: diagonals.map(|b| b * 1e3),
            residual,
            iterations,
        };
        if diagonals.iter().any(|b| !b.is_finite() || *b <= 0.0) {
            return Err(fail(f64::NAN, 0));
        }
        let mut circles = [None; 3];
        for (j, c) in circles.iter_mut().enumerate() {
            *c = self.circle(j, diagonals[self.diagonal_of_top(j)]);
        }
        let [Some(c0), Some(c1), Some(c2)] = circles else {
            return Err(fail(f64::INFINITY, 0));
        };
        let circles = [c0, c1, c2];
        let sides = self.top_sides();
        let scale = sides[0] * sides[0];
        let mut theta = guess.theta;
        // Points (and the sines and cosines behind them) at a set of angles, and the
        // closure residuals of Eq. 2.7; each angle's sine and cosine is computed once.
        let at = |theta: &[f64; 3]| {
            let sc = theta.map(f64::sin_cos);
            let q = [0, 1, 2]
                .map(|j| circles[j].centre + (circles[j].e1 * sc[j].1 + circles[j].e2 * sc[j].0) * circles[j].radius);
            let f = [0, 1, 2].map(|m| {
                let n = (m + 1) % 3;
                ((q[m] - q[n]).norm_squared() - sides[m] * sides[m]) / scale
            });
            (sc, q, f)
        };
        let norm = |f: &[f64; 3]| f.iter().fold(0.0_f64, |acc, x| acc.max(x.abs()));
        let (mut sc, mut q, mut f) = at(&theta);
        let mut iterations = 0;
        while norm(&f) > 1e-15 {
            if iterations >= NEWTON_MAX_ITER {
                return Err(fail(norm(&f) * sides[0], iterations));
            }
            iterations += 1;
            let t = [0, 1, 2].map(|j| (circles[j].e2 * sc[j].1 - circles[j].e1 * sc[j].0) * circles[j].radius);
            let mut jac = Matrix3::zeros();
            for m in 0..3 {
                let n = (m + 1) % 3;
                let diff = (q[m] - q[n]) * (2.0 / scale);
                jac[(m, m)] += diff.dot(&t[m]);
                jac[(m, n)] -= diff.dot(&t[n]);
            }
            let Some(step) = jac.lu().solve(&Vector3::new(f[0], f[1], f[2])) else {
                return Err(fail(norm(&f) * sides[0], iterations));
            };
            // Damped step: at most 0.5 rad per iteration, backtrack on the residual.
            let longest = step.amax();
            let mut alpha = if longest > 0.5 { 0.5 / longest } else { 1.0 };
            let f_norm = norm(&f);
            loop {
                let trial = [theta[0] - alpha * step[0], theta[1] - alpha * step[1], theta[2] - alpha * step[2]];
                let (sc_trial, q_trial, f_trial) = at(&trial);
                if norm(&f_trial) < f_norm || alpha < 1e-6 {
                    theta = trial;
                    (sc, q, f) = (sc_trial, q_trial, f_trial);
                    break;
                }
                alpha *= 0.5;
            }
        }
        let top_joints = q;
        let pose = fit_pose(self.top_joints(), &top_joints);
        Ok((ModuleShape { diagonals: *diagonals, theta, pose, top_joints }, circles, sc))
    }

    /// Derivatives of the top joints of `shape` with respect to the diagonal lengths, from the
    /// shape's circles and the sines and cosines of its facet angles: `out[j]` has the columns
    /// `d Q_j / d b_i`, by the implicit function theorem on the closure equations of Eq. 2.7
    /// (exact at a converged shape), and `d theta_j / d b_i`. `None` where the facet angles
    /// are singular (the Jacobian of Eq. 2.7 cannot be inverted).
    fn jacobians_on(
        &self,
        shape: &ModuleShape,
        circles: &[Circle; 3],
        sc: &[(f64, f64); 3],
    ) -> Option<([Matrix3<f64>; 3], Matrix3<f64>)> {
        let mut q = [Vector3::zeros(); 3];
        let mut t = [Vector3::zeros(); 3];
        // Partial derivative of Q_j with respect to its own diagonal at fixed theta.
        let mut qb = [Vector3::zeros(); 3];
        for j in 0..3 {
            let b = shape.diagonals[self.diagonal_of_top(j)];
            let c = circles[j];
            let (u, l, along) = (c.u, c.l, c.along);
            let (s, co) = sc[j];
            let radial = c.e1 * co + c.e2 * s;
            q[j] = c.centre + radial * c.radius;
            t[j] = (c.e2 * co - c.e1 * s) * c.radius;
            qb[j] = u * (-b / l) + radial * (along * b / (l * c.radius));
        }
        let mut jac = Matrix3::zeros();
        let mut fb = Matrix3::zeros();
        for m in 0..3 {
            let n = (m + 1) % 3;
            let diff = q[m] - q[n];
            jac[(m, m)] += diff.dot(&t[m]);
            jac[(m, n)] -= diff.dot(&t[n]);
            fb[(m, self.diagonal_of_top(m))] += diff.dot(&qb[m]);
            fb[(m, self.diagonal_of_top(n))] -= diff.dot(&qb[n]);
        }
        let inv: Matrix3<f64> = jac.try_inverse()?;
        let dtheta = -(inv * fb);
        let mut out = [Matrix3::zeros(); 3];
        for j in 0..3 {
            for i in 0..3 {
                let mut col = t[j] * dtheta[(j, i)];
                if i == self.diagonal_of_top(j) {
                    col += qb[j];
                }
                out[j].set_column(i, &col);
            }
        }
        Some((out, dtheta))
    }

    /// Tendon displacement of the central tendon, Eq. 2.9: `|d_ini| - |d|`, m.
    pub fn central_tendon_displacement(&self, shape: &ModuleShape) -> f64 {
        self.rest_pose().translation.norm() - shape.pose.translation.norm()
    }

    /// SVJ bending angle from the virtual diagonal length, Eq. 2.3 inverted:
    /// `b = b_ini cos(gamma / 2)`.
    pub fn svj_bend_angle(&self, i: usize, diagonal: f64) -> f64 {
        2.0 * (diagonal / self.diagonal_rest_lengths()[i]).clamp(-1.0, 1.0).acos()
    }

    /// The 12 joint-tube bending rotations (Eq. 2.10's `sigma_j` as rotation vectors whose
    /// norms are the angles): for each of the 6 links, the rotation that takes its rest
    /// direction to its present one, seen from the bottom plate and from the top plate.
    /// Order: verticals 0..3 bottom, verticals top, diagonals bottom, diagonals top.
    pub fn tube_rotations(&self, shape: &ModuleShape) -> [Vector3<f64>; 12] {
        let rest = self.rest_pose();
        let rest_top = self.top_joints().map(|q| rest.transform_point(&q));
        let rt_now = shape.pose.rotation.transpose();
        let rt_rest = rest.rotation.transpose();
        let mut out = [Vector3::zeros(); 12];
        for link in 0..6 {
            let (pb, qt) = if link < 3 { (link, link) } else { self.diagonal_ends(link - 3) };
            let p = self.bottom_joints()[pb];
            let now = shape.top_joints[qt] - p;
            let was = rest_top[qt] - p;
            let slot = if link < 3 { link } else { link + 3 };
            out[slot] = rotation_vector(&was, &now);
            out[slot + 3] = rotation_vector(&(rt_rest * was), &(rt_now * now));
        }
        out
    }

    /// Signed clearances between the plates in the point-joint model (>= 0 while neither
    /// plate passes the other): the three top joints' heights above the bottom joint plane,
    /// then the three bottom joints' depths below the top joint plane, m. The joint planes are
    /// the plates' inner surfaces (`T_m` joins them), so zero is plate-plate contact.
    pub fn plate_clearances(&self, shape: &ModuleShape) -> [f64; 6] {
        let inv = shape.pose.inverse();
        let mut out = [0.0; 6];
        for k in 0..3 {
            out[k] = shape.top_joints[k].z;
            out[k + 3] = -inv.transform_point(&self.bottom_joints()[k]).z;
        }
        out
    }

    /// Like [`Self::plate_clearances`] but for the full triangular plates (vertices at the
    /// plate circumradius): a stricter test that the thesis's final shapes do not satisfy
    /// (see the crate docs).
    pub fn plate_vertex_clearances(&self, shape: &ModuleShape) -> [f64; 6] {
        let inv = shape.pose.inverse();
        let mut out = [0.0; 6];
        for k in 0..3 {
            out[k] = shape.pose.transform_point(&self.top_plate_vertices()[k]).z;
            out[k + 3] = -inv.transform_point(&self.bottom_plate_vertices()[k]).z;
        }
        out
    }

    /// `T = T_b T_m T_t` (Eq. 2.11): top plate's top surface relative to the bottom plate's
    /// bottom surface.
    pub fn outer_pose(&self, shape: &ModuleShape) -> Pose {
        let offset = Pose::translation_z(self.plate_offset());
        offset.compose(&shape.pose).compose(&offset)
    }
}

/// The rotation vector (axis times angle) that takes the direction of `from` to that of `to`.
pub fn rotation_vector(from: &Vector3<f64>, to: &Vector3<f64>) -> Vector3<f64> {
    let (a, b) = (from.normalize(), to.normalize());
    let cross = a.cross(&b);
    let s = cross.norm();
    let c = a.dot(&b);
    if s < 1e-300 {
        return Vector3::zeros();
    }
    cross * (s.atan2(c) / s)
}

/// The proper rigid motion taking the three `local` points to `world` (exact when the
/// triangles are congruent): frames built on both triangles.
pub fn fit_pose(local: &[Vector3<f64>; 3], world: &[Vector3<f64>; 3]) -> Pose {
    let frame = |p: &[Vector3<f64>; 3]| {
        let x = (p[1] - p[0]).normalize();
        let z = x.cross(&(p[2] - p[0])).normalize();
        let y = z.cross(&x);
        (Matrix3::from_columns(&[x, y, z]), (p[0] + p[1] + p[2]) / 3.0)
    };
    let (fl, cl) = frame(local);
    let (fw, cw) = frame(world);
    let rotation = fw * fl.transpose();
    Pose { rotation, translation: cw - rotation * cl }
}
