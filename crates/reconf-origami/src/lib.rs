//! Origami modules with variable-stiffness joints (chapters 2 and 4 of the dissertation):
//! forward kinematics (Eqs. 2.3-2.9), the X-Y-Z Euler convention of section 2.3, the
//! minimum-energy shapes of Eq. 2.10 under a central tendon (chapter 2) or three
//! tension-only tendons (Eq. 4.11, section 4.2.1), solved by SQP with `clarabel` (with a
//! certified Newton fast path for the three-tendon case), and the
//! chain's collision with planar and box obstacles (`parry3d`).
//!
//! No I/O: callers (the CLI, the Python bridge) read files and print.
//!
//! # Units
//!
//! | quantity | unit inside | at the edges (CLI, files) |
//! | --- | --- | --- |
//! | lengths, positions, diagonals `B`, displacements `D` | m | mm (`*_mm`) |
//! | angles (Euler, `gamma`, `theta`, `sigma`) | rad | rad (`*_rad`) as in Table 2.1 |
//! | SVJ and tube stiffness | N·m/rad | N·m/rad everywhere (`--stiffness`, `k_tube_nm_per_rad`, Python) |
//! | energy | J | J (`energy_j`) |
//! | tendon tension | N | N |
//!
//! Lengths convert through `reconf_units` (`M_PER_MM`, `mm_to_m`).
//!
//! # Frames and conventions
//!
//! * Base frame of a module: origin at the centre of the bottom plate's top surface (its
//!   joint plane), z up, x towards bottom joint 3 (index 2). `T_m` ([`ModuleShape::pose`])
//!   maps the top plate's joint frame into it; `T = T_b T_m T_t` ([`ModuleGeometry::outer_pose`])
//!   adds the 6 mm plate offsets of Eq. 2.12; a chain composes the `T` of its modules, so the
//!   chain's base is the bottom surface of module 1's bottom plate and the end effector is
//!   the centre of the top surface of the top plate.
//! * Euler angles: the matrix printed in section 2.3 is `Rx(alpha) Ry(beta) Rz(phi)` (checked
//!   entry by entry in `pose`'s tests); [`pose::euler_xyz`] returns `beta` in `[-pi/2, pi/2]`.
//! * Joints: vertical `i` joins bottom joint `i` and top joint `i`; the CCW diagonal `i` joins
//!   bottom joint `i+1` and top joint `i`, the CW diagonal `i` joins bottom joint `i` and top
//!   joint `i+1`; SVJ `i` sits on diagonal `i`. Indices 0, 1, 2 are the thesis's 1, 2, 3.
//!
//! # Geometry presets
//!
//! The printed dimensions (plate edge 45 mm, links 38.5 / 48.5 mm, 3.8 mm attachment offset)
//! are not consistent as a literal truss. The default preset ([`ModuleGeometry::table21`]) is
//! the rigid-link, point-joint model that reproduces Table 2.1: joint centres on a 22 mm
//! circle at both plates, joint planes 38.5 mm apart at rest, each top joint turned by a
//! 3.8 mm chord (9.91 deg) toward the lower end of its diagonal. That gives verticals of
//! 38.687 mm and diagonals of 52.752 mm (48.5 mm is read as the bare link without its tube
//! joints). [`ModuleGeometry::literal`] keeps the printed numbers: joints at the 45 mm
//! plates' vertices, verticals 38.5 mm and diagonals 48.5 mm, which forces a twist of
//! 38.1 deg and a joint-plane spacing of 34.6 mm.
//!
//! # Table 2.1 against the default preset (CCW module, `TopFrame::AttachedToJoints`)
//!
//! | row | thesis (alpha, beta, phi; d mm) | this crate | tolerance tested |
//! | --- | --- | --- | --- |
//! | T_m1, SVJ 3 soft | -1.01, 0.12, 0.83; -26.26, 12.16, 15.01 | -1.011, 0.121, 0.830; -26.28, 12.17, 14.97 | 0.01 rad, 0.1 mm |
//! | T_m2, SVJs 1, 3 soft | -3.05, -1.37, -0.98; -14.34, -0.82, 11.97 | -2.988, -1.377, -0.921; -14.50, -0.81, 11.94 | 0.07 rad, 0.2 mm |
//! | T_m3, all soft | 0, 0, 2.06; 0, 0, 0 | 0, 0, 2.125; 0, 0, 4.4 (stability lost) | 0.07 rad on phi; d_z not matched |
//! | T_m4, none soft | 0, 0, 0; 0, 0, 38.5 | 0, 0, 0.173; 0, 0, 38.5 | exact d; phi = twist |
//!
//! # Readings of the thesis (where it is ambiguous)
//!
//! 1. **Top frame.** With the top frame attached to the top joints (x towards the top joint
//!    of vertical 3) T_m1 and T_m2 match; then T_m4's phi is the 0.173 rad twist, not 0.
//!    [`TopFrame::AlignedAtRest`] gives phi = 0 at rest but shifts every phi by -0.173. No
//!    single frame gives both T_m3's 2.06 and T_m4's 0. Default: attached.
//! 2. **End of a pull.** The table's final shapes are where the equilibrium branch ends, not
//!    where the 45 mm plates would touch: slant ends when the soft diagonal's ends meet
//!    (vertex contact, the facet closes), bend where the symmetric branch stops being a
//!    minimum (about 19.7 mm of pull). Contact in the sweep is plate-plate contact of the
//!    point-joint model (a joint reaching the other plate's joint plane,
//!    [`ModuleGeometry::plate_clearances`]); the stricter full-plate test
//!    ([`ModuleGeometry::plate_vertex_clearances`]) would stop slant at d_z = 16.6 mm and bend
//!    at 18.5 mm, away from the table.
//! 3. **Collapse.** The C3-symmetric collapse is a minimum of Eq. 2.10 only down to
//!    d_z of about 4.5 mm (b of about 4.6 mm): below, tilting lowers the energy, so the
//!    minimum-energy sweep reports `SweepEnd::BranchLost` there (phi = 2.125). The kinematic
//!    symmetric branch continued to plate contact gives phi = 2.149; the thesis prints 2.06.
//! 4. **SVJ energy.** `b = b_ini cos(gamma/2)` (Eq. 2.3 inverted), so `E = 2k acos(b/b_ini)^2`
//!    with a finite slope at rest: a diagonal stays straight until its tendon's tension
//!    exceeds `4k / b_ini`.
//! 5. **Tube angles** (Eq. 2.10, second sum) are the rotations of each link's chord relative
//!    to each plate, 12 per module, all with one stiffness; the thesis gives no value, the
//!    presets use [`geometry::DEFAULT_TUBE_STIFFNESS`].
//! 6. **Binary SVJs.** A rigid SVJ keeps its diagonal at `b_ini` (an equality); a soft one
//!    has stiffness `k` ([`central::DEFAULT_SOFT_STIFFNESS`]). Final shapes with equal soft
//!    stiffnesses do not depend on its value.
//! 7. **Central tendon.** Eq. 2.9 per module; a chain's displacement is the sum over its
//!    modules. A tendon only pulls: a non-positive displacement leaves the rest shape.
//! 8. **Three tendons.** Eq. 4.11 as printed: tendon `i` bounds the sum of diagonal `i` over
//!    the modules (one `b_ini` per diagonal when the modules differ). A tendon is slack when
//!    its row is inactive or every diagonal on its side is straight.
//! 9. **Plates not passing through each other** are the six clearances of
//!    [`ModuleGeometry::plate_clearances`] as SQP inequality constraints (three tendons).
//! 10. **Fold limit (three tendons).** The thesis bounds each diagonal only by its rest
//!     length. Below that a diagonal can fold until its facet triangle degenerates
//!     (`|a - l|`, 0.58 mm for `table21`), but the top triangle cannot follow every
//!     combination that far: a single diagonal loses its pose at 0.61 mm, all three together
//!     at 1.19 mm. The three-tendon model therefore folds a diagonal no further than its
//!     module's [`ModuleGeometry::fold_limit`] (1.216 mm for `table21`, 2.3 % of the rest
//!     length), the smallest length at which every combination of the three diagonals has a
//!     pose. Then every point of the box of diagonal lengths is a shape, [`ThreeTendonSolver::reach`]
//!     (all diagonals of a side at that limit) is reachable, and a diagonal at the limit is a
//!     closed facet. This is 0.6 mm (1.2 %) less of reach per module than the facet's own limit.
//! 11. **A tendon that cannot pull further** stops where the structure stops it, as the real
//!     motor stalls: the result is the equilibrium at the displacement reached
//!     ([`ThreeTendonSolution::achieved`], [`CentralSolution::displacement`]) with the reason
//!     ([`Blocked`]): every facet on its side closed, plates in contact that the pull would
//!     push through, or the end of the kinematic or equilibrium branch. Its tension is the one
//!     at that point (the multiplier of the last equilibrium before the barrier). Only
//!     displacements beyond the static reach are errors.
//! 12. **Central-tendon tension** is `dE/dDelta` (positive for a pull), the multiplier of the
//!     displacement equality.
//!
//! # Solvers
//!
//! [`CentralTendonSolver`] and [`ThreeTendonSolver`] run an SQP over the diagonal lengths
//! with `clarabel` solving each quadratic subproblem (see the private `sqp` module's docs);
//! every solution carries a [`Convergence`] report (iterations, KKT residual, violation),
//! and a solve that does not converge returns [`OrigamiError::NotConverged`] with both. With
//! zero tube stiffness the three-tendon problem separates into one convex one-dimensional
//! problem per tendon; [`Method::Separable`] solves that exactly (allocation-free) and is the
//! test oracle for the SQP.
//!
//! With tube stiffness the three-tendon solve first takes a fast path ([`Method::Newton`], the
//! default through [`Method::Auto`]): an active-set Newton method on the KKT system (exact
//! analytic gradients of Eq. 2.10 through the kinematics, block-diagonal Hessian, the tendon
//! rows eliminated by a 3x3 Schur complement), allocation-free. Its working set holds the
//! diagonals at their bounds and, per module, the plate contacts (the six vertex-to-plate
//! clearances with analytic gradients; their curvature enters the Lagrangian's Hessian);
//! constraints enter by a ratio test and leave only at a converged point of the working
//! set, and the reduced Hessian's inertia is checked (Haynsworth) and corrected, so that
//! Newton's method heads for a minimum, not a saddle. A warm solve starts at the warm start
//! itself (its contacts active), which keeps it on the warm start's branch. Its result is
//! returned only when it passes the same KKT test as the SQP (stationarity, bound and
//! contact multipliers' signs below [`SolverSettings::kkt_tolerance`], taut tendons met
//! with equality and non-negative tensions, slack ones as inequalities (a pulled tendon that
//! would push is let go of), plates clear, the reduced Hessian positive definite) and the
//! continuity test against the warm start; otherwise clarabel's SQP
//! solves the problem. [`Convergence::path`] says which path produced a solution.
//!
//! Every displacement within reach gets an answer. A three-tendon solve whose direct path
//! fails (or whose shape jumps by more than the command's change explains) is continued from
//! the warm start (or rest) towards the command in adaptive steps, each warm-started from the
//! last; a tendon that cannot move further stops ([`ThreeTendonSolution::blocked`]) while the
//! others go on; a jump that persists at the smallest step is reported as a snap
//! ([`ThreeTendonSolution::snap`]). The SQP uses the tubes' exact gradient and a Hessian from
//! its central differences (a Gauss-Newton model converged only linearly with stiff tubes),
//! adds the contacts' curvature to the Lagrangian's Hessian, and accepts a residual that
//! stalls below [`SolverSettings::acceptable_kkt_tolerance`]. [`ThreeTendonSolver::verify`]
//! ([`verify`] module) checks any solution independently by finite differences: first
//! order (stationarity, multiplier signs, contact forces as a non-negative combination of
//! the contact normals) and second order (the Lagrangian's curvature over the directions
//! the active constraints leave free); the property tests run it on every result.
//!
//! [`ThreeTendonSolver::sensitivity`] differentiates an equilibrium with respect to the
//! stiffnesses and the tendon displacements through its active set (implicit function
//! theorem on the KKT system; [`sensitivity`] module), for gradient-based design;
//! [`ThreeTendonSolver::closest_reach`] ([`design`] module) uses it to find the stiffnesses
//! and displacements whose equilibrium reaches a goal point (or comes closest).
//!
//! Warm starts: every solver takes the previous solution's [`ModuleShape`]s, which fix both
//! the SQP's start and the kinematic branch (the facet angles `theta`). A cold central-tendon
//! solve follows the branch from rest in 0.5 mm steps; a cold three-tendon SQP starts at the
//! tube-free solution. [`ThreeTendonSolver::solve_into`] reuses its output's buffers: on the
//! separable path it allocates nothing (checked with a counting allocator), which is the step
//! of the kinematic RL environment.
//!
//! # Collision
//!
//! [`collision`] builds the chain from `parry3d` shapes (plates as triangular prisms, links as
//! capsules along their chords) and measures the distance of every part to planar
//! (half-space) or box obstacles; a finite planar obstacle of section 4.2.2 is a thin box.

#![warn(missing_docs)]
// Index loops over the three joints/diagonals mirror the thesis's subscripts.
#![allow(clippy::needless_range_loop)]

pub mod central;
pub mod chain;
pub mod collision;
pub mod design;
pub mod elastic;
pub mod energy;
pub mod error;
pub mod geometry;
pub mod kinematics;
mod newton;
pub mod pose;
pub mod reach_design;
pub mod sensitivity;
mod sqp;
pub mod stack;
pub mod three;
pub mod verify;

pub use central::{CentralSolution, CentralTendonSolver, FinalShapeTable, Motion, SvjStates, SweepEnd, Trajectory};
pub use chain::ModuleResult;
pub use design::{ReachDesign, ReachOptions};
pub use elastic::{ElasticLoad, ElasticModel};
pub use error::{OrigamiError, Result};
pub use geometry::{Chirality, ModuleGeometry, ModuleGeometrySpec, TopFrame};
pub use kinematics::ModuleShape;
pub use pose::Pose;
pub use reach_design::{DesignOptions, Objective, ReachDesignResult};
pub use sensitivity::Sensitivity;
pub use sqp::{Convergence, SolvePath, SolverSettings};
pub use stack::{ModuleEntry, ObstacleEntry, Preset, StackDefaults, StackFile};
pub use three::{Blocked, FastPathMiss, Method, ThreeTendonSolution, ThreeTendonSolver};
pub use verify::KktCheck;
