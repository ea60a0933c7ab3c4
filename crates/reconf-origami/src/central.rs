//! The single central tendon of chapter 2: trajectories and final shapes.
//!
//! One tendon runs from the top plate's centre through every plate's centre; pulling it by
//! `Delta` shortens the sum of the modules' centre distances (Eq. 2.9 per module). Rigid SVJs
//! keep their diagonal at `b_ini`; soft ones bend with stiffness `k_i`, and the shape
//! minimises Eq. 2.10 under the displacement equality.

use serde::Serialize;

use crate::chain::{ModuleResult, compose_chain};
use crate::error::{OrigamiError, Result, positive};
use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;
use crate::pose::Pose;
use crate::sqp::{ChainSqp, Convergence, SolverSettings, TendonModel};
use crate::three::Blocked;
use reconf_units::M_PER_MM;

/// The thesis's simulation step: 0.1 mm of tendon per step (section 2.2.2).
pub const THESIS_STEP: f64 = 0.1 * M_PER_MM;

/// Continuation step of a cold-started solve, m.
pub const COLD_START_STEP: f64 = 0.5 * M_PER_MM;

/// Default stiffness of a soft SVJ in the binary model, N·m/rad (inside the thesis's design
/// range 0.4-2.5 N·m/rad; shapes with equal stiffnesses do not depend on it).
pub const DEFAULT_SOFT_STIFFNESS: f64 = 1.0;

/// Which SVJs of one module are soft.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize)]
pub struct SvjStates(pub [bool; 3]);

impl SvjStates {
    /// State number `0..8`: bit `i` set when SVJ `i` is soft.
    pub fn from_index(index: usize) -> Self {
        SvjStates([index & 1 != 0, index & 2 != 0, index & 4 != 0])
    }
    /// Inverse of [`Self::from_index`].
    pub fn index(&self) -> usize {
        (0..3).filter(|&i| self.0[i]).map(|i| 1 << i).sum()
    }
    /// Number of soft SVJs.
    pub fn n_soft(&self) -> usize {
        self.0.iter().filter(|s| **s).count()
    }
    /// The motion this state produces (section 2.1).
    pub fn motion(&self) -> Motion {
        match self.n_soft() {
            0 => Motion::None,
            1 => Motion::Slant,
            2 => Motion::Bend,
            _ => Motion::Collapse,
        }
    }
}

/// The typical motions of section 2.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Motion {
    /// No SVJ soft: the module stays at rest (T_m4).
    None,
    /// One SVJ soft (T_m1).
    Slant,
    /// Two SVJs soft (T_m2).
    Bend,
    /// Three SVJs soft (T_m3).
    Collapse,
}

/// One solved configuration of a central-tendon chain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CentralSolution {
    /// Tendon displacement, m.
    pub displacement: f64,
    /// Per-module results, bottom to top.
    pub modules: Vec<ModuleResult>,
    /// Total energy (Eq. 2.10 summed), J.
    pub energy: f64,
    /// Tendon tension (the displacement equality's multiplier), N.
    pub tension: f64,
    /// Smallest plate clearance over the chain, m.
    pub min_clearance: f64,
    /// SQP report.
    pub convergence: Convergence,
    /// The commanded displacement, m ([`Self::displacement`] is the one reached).
    pub commanded: f64,
    /// `None`, or why the tendon stopped short of [`Self::commanded`].
    pub blocked: Option<Blocked>,
    #[serde(skip)]
    pub(crate) shapes: Vec<ModuleShape>,
}

impl CentralSolution {
    /// The module shapes (warm start for the next solve).
    pub fn shapes(&self) -> &[ModuleShape] {
        &self.shapes
    }
    /// Pose of the top surface of the top plate in the base frame.
    pub fn end_pose(&self) -> Pose {
        self.modules.last().map(|m| m.top_in_base).unwrap_or_default()
    }
}

/// Why a sweep stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SweepEnd {
    /// A plate vertex reached the other plate's joint plane (plate-plate or vertex contact);
    /// the last point is located at the contact by bisection.
    Contact,
    /// The equilibrium branch ended (a fold of the displacement along the branch, or the
    /// kinematics closed); the last point is the last converged one, located by bisection.
    BranchLost,
    /// No SVJ soft: the chain is a rigid truss and the tendon cannot move.
    Rigid,
    /// The requested maximum displacement was reached.
    MaxDisplacement,
}

/// A sweep of the tendon displacement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// Solved points, from the rest shape on.
    pub points: Vec<CentralSolution>,
    /// Why it stopped.
    pub end: SweepEnd,
}

impl Trajectory {
    /// The final shape (last point).
    pub fn last(&self) -> Option<&CentralSolution> {
        self.points.last()
    }
}

/// Energy-minimising solver for a chain pulled by the central tendon.
#[derive(Debug)]
pub struct CentralTendonSolver {
    modules: Vec<ModuleGeometry>,
    soft: Vec<SvjStates>,
    stiffness: Vec<[f64; 3]>,
    sqp: ChainSqp,
    settings: SolverSettings,
}

impl CentralTendonSolver {
    /// A chain with binary SVJs; soft ones have stiffness `soft_stiffness` (N·m/rad).
    pub fn try_new(modules: Vec<ModuleGeometry>, soft: Vec<SvjStates>, soft_stiffness: f64) -> Result<Self> {
        crate::error::stiffness("soft_stiffness", soft_stiffness)?;
        let stiffness = vec![[soft_stiffness; 3]; modules.len()];
        Self::try_with_stiffness(modules, soft, stiffness)
    }

    /// A chain with per-SVJ stiffness (N·m/rad) for the soft ones.
    pub fn try_with_stiffness(
        modules: Vec<ModuleGeometry>,
        soft: Vec<SvjStates>,
        stiffness: Vec<[f64; 3]>,
    ) -> Result<Self> {
        if modules.is_empty() {
            return Err(OrigamiError::WrongLength { name: "modules", got: 0, expected: 1 });
        }
        if soft.len() != modules.len() {
            return Err(OrigamiError::WrongLength { name: "soft", got: soft.len(), expected: modules.len() });
        }
        if stiffness.len() != modules.len() {
            return Err(OrigamiError::WrongLength { name: "stiffness", got: stiffness.len(), expected: modules.len() });
        }
        for (s, k) in soft.iter().zip(&stiffness) {
            for i in 0..3 {
                if s.0[i] {
                    crate::error::stiffness("stiffness", k[i])?;
                }
            }
        }
        let free: Vec<[bool; 3]> = soft.iter().map(|s| s.0).collect();
        let sqp = ChainSqp::new(&modules, &free, true, false);
        // The sweep locates the end of a branch by where the SQP stops converging: no relaxed
        // acceptance here, so that the end is found where the minimum is lost.
        let defaults = SolverSettings::default();
        let settings = SolverSettings { acceptable_kkt_tolerance: defaults.kkt_tolerance, ..defaults };
        Ok(Self { modules, soft, stiffness, sqp, settings })
    }

    /// Replaces the SQP settings.
    pub fn with_settings(mut self, settings: SolverSettings) -> Self {
        self.settings = settings;
        self
    }

    /// The modules.
    pub fn modules(&self) -> &[ModuleGeometry] {
        &self.modules
    }

    /// The rest configuration.
    pub fn rest(&self) -> CentralSolution {
        let shapes: Vec<ModuleShape> = self.modules.iter().map(|g| g.rest_shape()).collect();
        self.package(0.0, shapes, 0.0, 0.0, Convergence::default())
    }

    fn package(
        &self,
        displacement: f64,
        shapes: Vec<ModuleShape>,
        energy: f64,
        tension: f64,
        convergence: Convergence,
    ) -> CentralSolution {
        let min_clearance =
            self.modules.iter().zip(&shapes).flat_map(|(g, s)| g.plate_clearances(s)).fold(f64::INFINITY, f64::min);
        CentralSolution {
            displacement,
            modules: compose_chain(&self.modules, &shapes),
            energy,
            tension,
            min_clearance,
            convergence,
            commanded: displacement,
            blocked: None,
            shapes,
        }
    }

    /// Largest displacement the chain could reach at all (every centre distance zero), m.
    pub fn reach(&self) -> f64 {
        self.modules.iter().map(|g| g.rest_pose().translation.norm()).sum()
    }

    /// Solves for displacement `displacement` (m), starting from `warm` (a nearby solution's
    /// shapes) or the rest shape. The branch followed is the one nearest to the start.
    ///
    /// Every displacement below [`Self::reach`] gets an answer: where the pull would bring
    /// the plates into contact, close a facet or end the equilibrium branch before the
    /// command, the tendon stops there (as the motor stalls), located by bisection, with
    /// [`CentralSolution::blocked`] saying why and [`CentralSolution::displacement`] how far it
    /// got.
    pub fn solve(&mut self, displacement: f64, warm: Option<&[ModuleShape]>) -> Result<CentralSolution> {
        match self.solve_exact(displacement, warm) {
            Ok(sol) if sol.min_clearance >= 0.0 => Ok(sol),
            Ok(_) | Err(OrigamiError::NotConverged { .. }) | Err(OrigamiError::NoPose { .. }) => {
                self.solve_blocked(displacement, warm)
            }
            Err(e) => Err(e),
        }
    }

    /// The start of a solve as a solution: the warm shapes (re-solved at their own
    /// displacement) or rest.
    fn start_point(&mut self, warm: Option<&[ModuleShape]>) -> CentralSolution {
        let Some(w) = warm.filter(|w| w.len() == self.modules.len()) else {
            return self.rest();
        };
        let d: f64 = self.modules.iter().zip(w).map(|(g, s)| g.central_tendon_displacement(s)).sum();
        if d <= 1e-12 {
            return self.rest();
        }
        match self.solve_exact(d, Some(w)) {
            Ok(sol) if sol.min_clearance >= -1e-10 => sol,
            _ => {
                let energy = self
                    .modules
                    .iter()
                    .zip(w)
                    .zip(&self.stiffness)
                    .map(|((g, s), k)| crate::energy::module_energy(g, k, s))
                    .sum();
                self.package(d, w.to_vec(), energy, 0.0, Convergence::default())
            }
        }
    }

    /// Pulls from the start towards `displacement` in [`COLD_START_STEP`] steps and stops at
    /// the first contact or end of the branch (bisected), as [`Self::sweep`] does.
    fn solve_blocked(&mut self, displacement: f64, warm: Option<&[ModuleShape]>) -> Result<CentralSolution> {
        let mut prev = self.start_point(warm);
        let from = prev.displacement;
        let n_steps = (((displacement - from).abs() / COLD_START_STEP).ceil() as usize).max(1);
        for k in 1..=n_steps {
            let target = from + (displacement - from) * k as f64 / n_steps as f64;
            match self.solve_exact(target, Some(&prev.shapes)) {
                Ok(sol) if sol.min_clearance >= 0.0 => prev = sol,
                Ok(_) => {
                    let mut last = self.bisect(prev, target, true)?;
                    last.commanded = displacement;
                    last.blocked = Some(Blocked::PlateContact);
                    return Ok(last);
                }
                Err(OrigamiError::NotConverged { .. }) | Err(OrigamiError::NoPose { .. }) => {
                    let mut last = self.bisect(prev, target, false)?;
                    last.commanded = displacement;
                    last.blocked = Some(if last.min_clearance.abs() < 1e-9 {
                        Blocked::PlateContact
                    } else if self.facet_closed(&last) {
                        Blocked::FacetClosed
                    } else {
                        Blocked::BranchEnd
                    });
                    return Ok(last);
                }
                Err(e) => return Err(e),
            }
        }
        prev.commanded = displacement;
        Ok(prev)
    }

    /// Whether a soft diagonal of `sol` is folded to its facet's limit.
    fn facet_closed(&self, sol: &CentralSolution) -> bool {
        self.modules.iter().enumerate().any(|(m, g)| {
            (0..3).any(|i| {
                self.soft[m].0[i]
                    && self
                        .sqp
                        .lower_bound(m, i)
                        .is_some_and(|x| sol.shapes[m].diagonals[i] <= x * g.diagonal_rest_lengths()[i] * (1.0 + 1e-4))
            })
        })
    }

    /// [`Self::solve`] without stopping at a barrier: an error where the pull cannot be met
    /// on this branch, a result with negative clearance where the plates pass each other.
    pub fn solve_exact(&mut self, displacement: f64, warm: Option<&[ModuleShape]>) -> Result<CentralSolution> {
        crate::error::finite("displacement", displacement)?;
        if displacement >= self.reach() {
            return Err(OrigamiError::BeyondReach {
                tendon: 0,
                requested_mm: displacement / M_PER_MM,
                max_mm: self.reach() / M_PER_MM,
            });
        }
        if self.soft.iter().all(|s| s.n_soft() == 0) {
            if displacement.abs() <= 1e-12 {
                return Ok(self.rest());
            }
            return Err(OrigamiError::BeyondReach { tendon: 0, requested_mm: displacement / M_PER_MM, max_mm: 0.0 });
        }
        let cold = !matches!(warm, Some(w) if w.len() == self.modules.len());
        let rest: Vec<ModuleShape>;
        let start = match warm {
            Some(w) if w.len() == self.modules.len() => w,
            _ => {
                rest = self.modules.iter().map(|g| g.rest_shape()).collect();
                &rest
            }
        };
        // A tendon only pulls: no displacement (or a negative one, a slack tendon) leaves the
        // rest shape.
        if displacement <= 0.0 {
            return Ok(self.rest());
        }
        // A cold start follows the branch from rest in steps of `COLD_START_STEP`.
        let mut current: Vec<ModuleShape> = start.to_vec();
        if cold {
            let n_steps = (displacement / COLD_START_STEP).ceil() as usize;
            for k in 1..n_steps {
                let target = displacement * k as f64 / n_steps as f64;
                let sol = self.sqp.solve(
                    &self.modules,
                    &self.stiffness,
                    TendonModel::Central { displacement: target },
                    &current,
                    &self.settings,
                )?;
                current = sol.shapes;
            }
        }
        let sol = self.sqp.solve(
            &self.modules,
            &self.stiffness,
            TendonModel::Central { displacement },
            &current,
            &self.settings,
        )?;
        let tension = sol.tensions.first().copied().unwrap_or(0.0);
        Ok(self.package(displacement, sol.shapes, sol.energy, tension, sol.convergence))
    }

    /// Pulls the tendon in steps of `step` (m) from rest until contact, the end of the
    /// equilibrium branch, or `max_displacement`, warm-starting each step from the last.
    pub fn sweep(&mut self, step: f64, max_displacement: Option<f64>) -> Result<Trajectory> {
        positive("step", step)?;
        let mut points = vec![self.rest()];
        if self.soft.iter().all(|s| s.n_soft() == 0) {
            return Ok(Trajectory { points, end: SweepEnd::Rigid });
        }
        let limit = max_displacement.unwrap_or(f64::INFINITY).min(self.reach() * 0.999_999);
        let mut k = 1usize;
        loop {
            let target = (k as f64 * step).min(limit);
            let Some(prev) = points.last().cloned() else { break };
            if prev.displacement >= limit {
                return Ok(Trajectory { points, end: SweepEnd::MaxDisplacement });
            }
            match self.solve_exact(target, Some(&prev.shapes)) {
                Ok(sol) if sol.min_clearance >= 0.0 => {
                    points.push(sol);
                }
                Ok(_) => {
                    // Contact between prev and target: bisect on the clearance.
                    let last = self.bisect(prev, target, true)?;
                    points.push(last);
                    return Ok(Trajectory { points, end: SweepEnd::Contact });
                }
                Err(OrigamiError::NotConverged { .. }) | Err(OrigamiError::NoPose { .. }) => {
                    let last = self.bisect(prev, target, false)?;
                    let contact = last.min_clearance.abs() < 1e-9;
                    points.push(last);
                    let end = if contact { SweepEnd::Contact } else { SweepEnd::BranchLost };
                    return Ok(Trajectory { points, end });
                }
                Err(e) => return Err(e),
            }
            k += 1;
        }
        Ok(Trajectory { points, end: SweepEnd::MaxDisplacement })
    }

    /// Bisection between a good point and a bad target: either the contact (clearance = 0)
    /// or the last displacement with a converged solution.
    fn bisect(&mut self, good: CentralSolution, bad: f64, contact: bool) -> Result<CentralSolution> {
        let mut good = good;
        let mut bad = bad;
        for _ in 0..60 {
            if (bad - good.displacement).abs() < 1e-8 {
                break;
            }
            let mid = 0.5 * (good.displacement + bad);
            match self.solve_exact(mid, Some(&good.shapes)) {
                Ok(sol) if sol.min_clearance >= 0.0 => good = sol,
                Ok(sol) => {
                    if contact && sol.min_clearance > -1e-10 {
                        return Ok(sol);
                    }
                    bad = mid;
                }
                Err(OrigamiError::NotConverged { .. }) | Err(OrigamiError::NoPose { .. }) => bad = mid,
                Err(e) => return Err(e),
            }
            if contact && good.min_clearance.abs() < 1e-10 {
                break;
            }
        }
        Ok(good)
    }
}

/// The final shape of one module for each of the 8 SVJ states (index as
/// [`SvjStates::from_index`]), pulled in [`THESIS_STEP`] steps until the sweep ends.
pub fn final_shapes(
    geometry: &ModuleGeometry,
    soft_stiffness: f64,
) -> Result<Vec<(SvjStates, CentralSolution, SweepEnd)>> {
    (0..8)
        .map(|index| {
            let soft = SvjStates::from_index(index);
            let mut solver = CentralTendonSolver::try_new(vec![geometry.clone()], vec![soft], soft_stiffness)?;
            let traj = solver.sweep(THESIS_STEP, None)?;
            let end = traj.end;
            let last = traj.points.into_iter().last().ok_or_else(|| OrigamiError::NotConverged {
                iterations: 0,
                kkt_residual: f64::NAN,
                violation: f64::NAN,
                reason: "empty sweep".into(),
            })?;
            Ok((soft, last, end))
        })
        .collect()
}

/// All `8^N` final shapes of a stack (Fig. 2.6): each module's final `T_m` composed.
#[derive(Debug, Clone)]
pub struct FinalShapeTable {
    modules: Vec<ModuleGeometry>,
    /// Per module, the 8 final `T` (outer poses) by state index.
    outer: Vec<[Pose; 8]>,
}

/// One entry of [`FinalShapeTable::iter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainFinalShape {
    /// SVJ state index (0..8) of each module, bottom to top (at most 8 modules).
    pub states: [u8; 8],
    /// Pose of the top surface of the top plate in the base frame.
    pub pose: Pose,
}

impl FinalShapeTable {
    /// Computes each distinct module's 8 final shapes (modules equal to an earlier one are
    /// reused).
    pub fn try_new(modules: &[ModuleGeometry], soft_stiffness: f64) -> Result<Self> {
        if modules.is_empty() || modules.len() > 8 {
            return Err(OrigamiError::WrongLength { name: "modules", got: modules.len(), expected: 8 });
        }
        let mut outer: Vec<[Pose; 8]> = Vec::new();
        for (m, g) in modules.iter().enumerate() {
            if let Some(prev) = modules[..m].iter().position(|h| h == g) {
                let copy = outer[prev];
                outer.push(copy);
                continue;
            }
            let finals = final_shapes(g, soft_stiffness)?;
            let mut poses = [Pose::IDENTITY; 8];
            for (soft, sol, _) in finals {
                poses[soft.index()] = sol.end_pose();
            }
            outer.push(poses);
        }
        Ok(Self { modules: modules.to_vec(), outer })
    }

    /// Number of shapes, `8^N`.
    pub fn len(&self) -> usize {
        8usize.pow(self.modules.len() as u32)
    }

    /// Never empty.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Iterates over all combinations; module 1 (bottom) varies slowest.
    pub fn iter(&self) -> impl Iterator<Item = ChainFinalShape> + '_ {
        let n = self.modules.len();
        (0..self.len()).map(move |code| {
            let mut states = [0u8; 8];
            let mut pose = Pose::IDENTITY;
            for m in 0..n {
                let s = (code / 8usize.pow((n - 1 - m) as u32)) % 8;
                states[m] = s as u8;
                pose = pose.compose(&self.outer[m][s]);
            }
            ChainFinalShape { states, pose }
        })
    }
}
