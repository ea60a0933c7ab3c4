//! Three tension-only tendons along the diagonals (section 4.2.1).
//!
//! Shape `B` (Eq. 4.8): the 3N diagonal lengths, module by module. Stiffness `S` (Eq. 4.9):
//! one continuous SVJ stiffness per diagonal. Tendon `i` runs in a zigzag along diagonal `i`
//! of every module, so pulling it by `Delta_i` bounds the sum of those diagonals (Eq. 4.11):
//! `sum_j b_i^j <= N b_ini - Delta_i`. The shape minimises the total energy (Eq. 4.12).

use serde::Serialize;

use crate::chain::{ModuleResult, compose_chain, compose_chain_into, end_effector};
use crate::energy::acos_squared;
use crate::error::{OrigamiError, Result, finite};
use crate::geometry::ModuleGeometry;
use crate::kinematics::ModuleShape;
use crate::newton::{NewtonWork, Problem, Reject, TubeRest};
use crate::sqp::{ChainSqp, Convergence, SolvePath, SolverSettings, TendonModel};
use reconf_units::M_PER_MM;

/// A solved three-tendon configuration.
#[derive(Debug, PartialEq, Serialize)]
pub struct ThreeTendonSolution {
    /// `B`: 3N diagonal lengths, module by module, m.
    pub diagonals: Vec<f64>,
    /// Per-module results, bottom to top.
    pub modules: Vec<ModuleResult>,
    /// Centre of the top surface of the top plate in the base frame, m.
    pub end_effector: [f64; 3],
    /// Total energy, J.
    pub energy: f64,
    /// Tendon tensions (multipliers of Eq. 4.11), N.
    pub tensions: [f64; 3],
    /// Which tendons carry no tension.
    pub slack: [bool; 3],
    /// The displacement each tendon reached, m: the commanded one unless the tendon is
    /// [`Self::blocked`], then less.
    pub achieved: [f64; 3],
    /// Per tendon: `None`, or why it stopped short of its command (the structure stalls the
    /// motor there; [`Self::tensions`] are the tensions at that point).
    pub blocked: [Option<Blocked>; 3],
    /// The shape jumped from the warm start by more than the command's change explains: a
    /// change of the active set that is not continuous (reported on warm solves with the
    /// previous solve's stiffness; a new design may move the shape as far as it likes).
    pub snap: bool,
    /// Solver report.
    pub convergence: Convergence,
    /// Which method produced it.
    pub method: Method,
    #[serde(skip)]
    pub(crate) shapes: Vec<ModuleShape>,
}

/// Why a tendon stopped short of its commanded displacement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Blocked {
    /// Every diagonal on the tendon's side is folded to its fold limit.
    FacetClosed,
    /// A plate touches the other plate of its module, and pulling further would push it
    /// through.
    PlateContact,
    /// The kinematic branch ends (no pose for a further pull) or the equilibrium is lost.
    BranchEnd,
}

impl Blocked {
    /// The interface name (`"facet_closed"`, `"plate_contact"`, `"branch_end"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Blocked::FacetClosed => "facet_closed",
            Blocked::PlateContact => "plate_contact",
            Blocked::BranchEnd => "branch_end",
        }
    }
}

/// By hand so that `clone_from` reuses the vectors: an environment that keeps the previous
/// state to undo a step copies it on every step.
impl Clone for ThreeTendonSolution {
    fn clone(&self) -> Self {
        let mut out = Self::empty();
        out.clone_from(self);
        out
    }

    fn clone_from(&mut self, o: &Self) {
        self.diagonals.clone_from(&o.diagonals);
        self.modules.clone_from(&o.modules);
        self.end_effector = o.end_effector;
        self.energy = o.energy;
        self.tensions = o.tensions;
        self.slack = o.slack;
        self.achieved = o.achieved;
        self.blocked = o.blocked;
        self.snap = o.snap;
        self.convergence = o.convergence;
        self.method = o.method;
        self.shapes.clone_from(&o.shapes);
    }
}

impl ThreeTendonSolution {
    /// An empty solution to pass to [`ThreeTendonSolver::solve_into`].
    pub fn empty() -> Self {
        ThreeTendonSolution {
            diagonals: Vec::new(),
            modules: Vec::new(),
            end_effector: [0.0; 3],
            energy: 0.0,
            tensions: [0.0; 3],
            slack: [true; 3],
            achieved: [0.0; 3],
            blocked: [None; 3],
            snap: false,
            convergence: Convergence::default(),
            method: Method::Auto,
            shapes: Vec::new(),
        }
    }

    /// The module shapes (warm start for the next solve).
    pub fn shapes(&self) -> &[ModuleShape] {
        &self.shapes
    }
}

/// Solution method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum Method {
    /// Pick [`Method::Separable`] when every tube stiffness is zero and the plates stay
    /// clear, else [`Method::Newton`] (which falls back to the SQP).
    #[default]
    Auto,
    /// Clarabel-based SQP (any tube stiffness, plate clearances as constraints).
    Sqp,
    /// The exact separable solution for zero tube stiffness: one convex one-dimensional
    /// problem per tendon, equal marginal energy along each tendon.
    Separable,
    /// Fast path for any tube stiffness: an active-set Newton method on the reduced KKT
    /// system (analytic gradients, block-diagonal Hessian, Schur complement on the tendon
    /// rows) started at the separable solution. A solution is returned only when it passes
    /// the SQP's KKT test; otherwise the clarabel SQP solves the problem
    /// ([`SolvePath::SqpAfterNewton`], and the solution's method is [`Method::Sqp`]).
    Newton,
}

/// Why the fast path ([`Method::Newton`]) handed a solve over to the SQP: see
/// [`ThreeTendonSolver::fast_path_miss`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FastPathMiss {
    /// The separable start could not be tracked from the warm (or rest) shape.
    Start,
    /// A kinematic solve failed inside the Newton iterations.
    Kinematics,
    /// A Hessian block or the tendon Schur complement was not positive definite.
    Indefinite,
    /// A taut tendon came out with a negative tension (no longer reported: the fast path
    /// lets such a tendon go slack and checks its row as an inequality; kept for the
    /// interface's names).
    NegativeTension,
    /// No certified point within the iteration and active-set limits.
    NotConverged,
    /// The answer put a plate through the other plate of its module.
    PlateClearance,
    /// The answer missed a tendon row.
    TendonRow,
}

impl FastPathMiss {
    /// The interface name (`"not_converged"`, `"plate_clearance"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            FastPathMiss::Start => "start",
            FastPathMiss::Kinematics => "kinematics",
            FastPathMiss::Indefinite => "indefinite",
            FastPathMiss::NegativeTension => "negative_tension",
            FastPathMiss::NotConverged => "not_converged",
            FastPathMiss::PlateClearance => "plate_clearance",
            FastPathMiss::TendonRow => "tendon_row",
        }
    }
}

/// Reusable solver for one chain (allocation-free per solve in the separable path).
#[derive(Debug)]
pub struct ThreeTendonSolver {
    modules: Vec<ModuleGeometry>,
    /// SQP without the plate rows (used first: the plates are rarely near contact).
    sqp_free: ChainSqp,
    /// SQP with the plate-clearance rows.
    sqp: ChainSqp,
    settings: SolverSettings,
    lower: Vec<[f64; 3]>,
    /// `-g'(x)` at each lower bound (with `g = acos^2`): the tension scale at which a
    /// diagonal folds shut in the separable problem.
    lower_slope: Vec<[f64; 3]>,
    scratch: Vec<f64>,
    stiff: Vec<[f64; 3]>,
    diag: Vec<[f64; 3]>,
    tubes: Vec<TubeRest>,
    rest_shapes: Vec<ModuleShape>,
    guesses: Vec<ModuleShape>,
    newton: NewtonWork,
    /// The stiffness of the previous solve.
    prev_stiff: Vec<[f64; 3]>,
    /// The start of the current solve (warm shapes or rest) and its displacements.
    from_shapes: Vec<ModuleShape>,
    from_d: [f64; 3],
    /// Which tendons the warm start held taut.
    from_taut: [bool; 3],
    /// The first fast-path miss of the current solve.
    miss: Option<FastPathMiss>,
    /// The last certified answer came from the separable start in at most one Newton
    /// iteration: try that start first.
    separable_near: bool,
    /// A continuation step is being solved (see [`Self::solve_step`]).
    stepping: bool,
    /// The last answer the continuation ended with a tendon blocked (see
    /// [`Self::still_blocked`]): its design, shapes and displacements.
    stall: Stall,
}

/// A blocked answer kept so that a command that only pulls its blocked tendons further,
/// from that same state, gets the same answer without searching again.
#[derive(Debug, Clone)]
struct Stall {
    stiff: Vec<[f64; 3]>,
    answer: ThreeTendonSolution,
}

/// Tension below which a tendon counts as slack (N).
pub const SLACK_TENSION: f64 = 1e-9;

/// Plate clearance below which plates count as touching (m): the SQP meets a contact to
/// its interior-point tolerance, a few nanometres.
pub const CONTACT_DISTANCE: f64 = 1e-6;

/// A warm solve whose diagonals move by more than `JUMP_FACTOR` times the change of the
/// command plus `JUMP_FLOOR` (m) is checked by continuation (see
/// [`ThreeTendonSolution::snap`]).
pub const JUMP_FACTOR: f64 = 5.0;
/// See [`JUMP_FACTOR`].
pub const JUMP_FLOOR: f64 = 1.0 * M_PER_MM;

/// Whether the shapes `a` (at displacements `da`) and `b` (at `db`) differ by more than the
/// displacements' change explains: largest diagonal change above `JUMP_FACTOR` times the
/// largest displacement change plus `JUMP_FLOOR`.
fn is_jump(a: &[ModuleShape], b: &[ModuleShape], da: &[f64; 3], db: &[f64; 3]) -> bool {
    let command = (0..3).map(|i| (da[i] - db[i]).abs()).fold(0.0, f64::max);
    let moved = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |i| (x.diagonals[i] - y.diagonals[i]).abs()))
        .fold(0.0, f64::max);
    moved > JUMP_FACTOR * command + JUMP_FLOOR
}

/// Smallest continuation step, as a fraction of the way to the command.
const MIN_STEP: f64 = 1e-7;
/// The continuation locates a stop or a snap to this much of the command, m.
const STOP_RESOLUTION: f64 = 1e-7;

impl ThreeTendonSolver {
    /// A solver for the chain `modules` (bottom to top, at least one).
    pub fn try_new(modules: Vec<ModuleGeometry>) -> Result<Self> {
        if modules.is_empty() {
            return Err(OrigamiError::WrongLength { name: "modules", got: 0, expected: 1 });
        }
        let free = vec![[true; 3]; modules.len()];
        let mut sqp = ChainSqp::new(&modules, &free, false, true);
        let mut sqp_free = ChainSqp::new(&modules, &free, false, false);
        // Every diagonal folds no further than its module's fold limit, so that every point
        // of the box of diagonal lengths has a pose (identical modules share the search).
        let mut lower: Vec<[f64; 3]> = Vec::with_capacity(modules.len());
        for (m, g) in modules.iter().enumerate() {
            let x = match modules[..m].iter().position(|h| h == g) {
                Some(k) => lower[k][0],
                None => g.fold_limit(),
            };
            lower.push([x; 3]);
        }
        sqp.set_lower_bounds(&lower);
        sqp_free.set_lower_bounds(&lower);
        let lower_slope = lower.iter().map(|l| l.map(|x| -acos_squared(x).1)).collect();
        let n = modules.len();
        // The tendon rows are linear and the bounds keep the kinematics closed, so no trust
        // region beyond the bounds is needed (a large cold-start pull stays feasible).
        let settings = SolverSettings { trust_radius: 1.0, ..SolverSettings::default() };
        let rest_shapes: Vec<ModuleShape> = modules.iter().map(|g| g.rest_shape()).collect();
        let tubes: Vec<TubeRest> = modules.iter().map(TubeRest::new).collect();
        Ok(Self {
            newton: NewtonWork::new(n, &tubes),
            tubes,
            guesses: rest_shapes.clone(),
            prev_stiff: vec![[0.0; 3]; n],
            from_shapes: Vec::with_capacity(n),
            from_d: [0.0; 3],
            from_taut: [false; 3],
            miss: None,
            separable_near: true,
            stepping: false,
            stall: Stall { stiff: Vec::new(), answer: ThreeTendonSolution::empty() },
            rest_shapes,
            modules,
            sqp_free,
            sqp,
            settings,
            lower,
            lower_slope,
            scratch: vec![0.0; n],
            stiff: vec![[0.0; 3]; n],
            diag: vec![[0.0; 3]; n],
        })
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

    /// Why the last [`Self::solve_into`] (or [`Self::solve`]) left the fast path: the first
    /// miss of its direct solve or continuation (of the fast path's last start), `None` when
    /// every fast attempt was certified or the method asked for none (for the diagnostics of
    /// the RL step's cost).
    pub fn fast_path_miss(&self) -> Option<FastPathMiss> {
        self.miss
    }

    /// Smallest scaled length of each diagonal (the fold limits).
    pub(crate) fn lower_bounds(&self) -> &[[f64; 3]] {
        &self.lower
    }

    /// Module `m`'s constant tube data.
    pub(crate) fn tube_rest(&self, m: usize) -> &TubeRest {
        &self.tubes[m]
    }

    /// Number of modules.
    pub fn n_modules(&self) -> usize {
        self.modules.len()
    }

    /// The rest shapes.
    pub fn rest_shapes(&self) -> Vec<ModuleShape> {
        self.modules.iter().map(|g| g.rest_shape()).collect()
    }

    /// Largest displacement of each tendon the link bounds allow, m.
    pub fn reach(&self) -> [f64; 3] {
        [0, 1, 2].map(|side| {
            self.modules
                .iter()
                .enumerate()
                .map(|(m, g)| g.diagonal_rest_lengths()[side] * (1.0 - self.lower[m][side]))
                .sum()
        })
    }

    fn check(&mut self, stiffness: &[f64], displacements: &[f64; 3]) -> Result<()> {
        let n = self.modules.len();
        if stiffness.len() != 3 * n {
            return Err(OrigamiError::WrongLength { name: "stiffness", got: stiffness.len(), expected: 3 * n });
        }
        for s in stiffness {
            crate::error::stiffness("stiffness", *s)?;
        }
        let reach = self.reach();
        for (i, d) in displacements.iter().enumerate() {
            finite("tendon displacement", *d)?;
            if *d > reach[i] {
                return Err(OrigamiError::BeyondReach {
                    tendon: i,
                    requested_mm: d / M_PER_MM,
                    max_mm: reach[i] / M_PER_MM,
                });
            }
        }
        for (m, c) in stiffness.chunks(3).enumerate() {
            self.stiff[m] = [c[0], c[1], c[2]];
        }
        Ok(())
    }

    /// Like [`Self::solve`] but writes into `out`, warm-starting from `out`'s shapes when
    /// `warm` is set and they fit (the tendons start where those shapes put them). The
    /// separable path ([`Method::Separable`], or [`Method::Auto`] without tube stiffness) and
    /// the fast path allocate nothing once `out` has been filled for this chain: the RL
    /// environment's step.
    ///
    /// Every displacement within [`Self::reach`] gets a shape. When the direct solve fails,
    /// the tendons are moved from where they are towards the command in adaptive steps, each
    /// warm-started from the last; a tendon that cannot move further stops there and is
    /// reported in [`ThreeTendonSolution::blocked`]. Blocked is a property of the state: a
    /// warm solve from a blocked answer that only pulls its blocked tendons further (the
    /// others commanded where they are) returns that answer at once, as the search would
    /// after failing again (a policy pressing against a stop costs nothing).
    pub fn solve_into(
        &mut self,
        stiffness: &[f64],
        displacements: [f64; 3],
        warm: bool,
        method: Method,
        out: &mut ThreeTendonSolution,
    ) -> Result<()> {
        // The previous solve's design: a jump is only suspicious under the same stiffness.
        self.prev_stiff.clone_from(&self.stiff);
        self.check(stiffness, &displacements)?;
        self.miss = None;
        if warm && self.still_blocked(&displacements, out) {
            // One fast attempt from the stop itself (a stop found along one path can let a
            // solve from it through; measured: both stops of 80,000 deep-pull steps did),
            // then the kept answer without a search.
            let fast = matches!(method, Method::Auto | Method::Newton);
            if fast
                && self.solve_newton(&displacements, true, out).is_ok()
                && !is_jump(&out.shapes, &self.stall.answer.shapes, &displacements, &self.stall.answer.achieved)
            {
                out.achieved = displacements;
                out.blocked = [None; 3];
                out.snap = false;
                return Ok(());
            }
            // (Where the fast path fails it leaves `out` alone; through to another branch
            // is not the way on from the stop.)
            out.clone_from(&self.stall.answer);
            return Ok(());
        }
        let same_design = self.prev_stiff == self.stiff;
        let n = self.modules.len();
        let no_tubes = self.modules.iter().all(|g| g.tube_stiffness() == 0.0);
        if method == Method::Separable && !no_tubes {
            return Err(OrigamiError::InvalidInput {
                name: "method",
                value: 0.0,
                reason: "the separable solution needs zero tube stiffness",
            });
        }
        let warm_ok = warm && out.shapes.len() == n;
        // Where the tendons start: the warm solution's achieved displacements, or rest.
        // (A shape's own tendon displacements: how much each side is shortened.)
        self.from_shapes.clear();
        if warm_ok {
            self.from_shapes.extend_from_slice(&out.shapes);
        } else {
            self.from_shapes.extend_from_slice(&self.rest_shapes);
        }
        self.from_d = [0, 1, 2].map(|i| {
            self.modules
                .iter()
                .zip(&self.from_shapes)
                .map(|(g, s)| g.diagonal_rest_lengths()[i] - s.diagonals[i])
                .sum::<f64>()
                .max(0.0)
        });
        self.from_taut = [0, 1, 2].map(|i| warm_ok && out.tensions[i] > SLACK_TENSION);
        let direct = self.solve_direct(&displacements, warm_ok, method, out);
        match direct {
            Ok(()) => {
                out.achieved = displacements;
                out.blocked = [None; 3];
                out.snap = false;
                if warm_ok && same_design && self.jumped(out, &displacements) {
                    // Follow the branch from the warm start instead: either the continuous
                    // solution, or a jump that persists at any step size (a snap).
                    return self.continue_to(&displacements, method, out);
                }
                Ok(())
            }
            Err(OrigamiError::NotConverged { .. } | OrigamiError::NoPose { .. }) => {
                self.continue_to(&displacements, method, out)
            }
            Err(e) => Err(e),
        }
    }

    /// Whether `out` is the kept blocked answer for this design (the continuation's last
    /// stop: the state it stopped in, whatever came between) and `target` only pulls its
    /// blocked tendons further.
    fn still_blocked(&self, target: &[f64; 3], out: &ThreeTendonSolution) -> bool {
        let st = &self.stall.answer;
        if self.stall.stiff != self.stiff || out.achieved != st.achieved || out.shapes != st.shapes {
            return false;
        }
        let further = |i: usize| st.blocked[i].is_some() && target[i] > st.achieved[i];
        (0..3).any(further) && (0..3).all(|i| further(i) || target[i] == st.achieved[i])
    }

    /// Whether `out` moved from the start shapes by more than the command's change explains.
    fn jumped(&self, out: &ThreeTendonSolution, target: &[f64; 3]) -> bool {
        let goal = target.map(|d| d.max(0.0));
        is_jump(&out.shapes, &self.from_shapes, &goal, &self.from_d)
    }

    /// The continuation behind [`Self::solve_into`]: from `self.from_shapes` at
    /// `self.from_d` towards `target`, in adaptive steps; tendons that cannot move further
    /// stop (blocked), the others go on; a jump that persists at the smallest step is a snap.
    fn continue_to(&mut self, target: &[f64; 3], method: Method, out: &mut ThreeTendonSolution) -> Result<()> {
        let goal_command = target.map(|d| d.max(0.0));
        let reach = self.reach();
        let mut good = ThreeTendonSolution::empty();
        good.shapes = self.from_shapes.clone();
        let mut trial = ThreeTendonSolution::empty();
        // A side whose start shape is already shorter than the command asks (a slack tendon,
        // or a release) needs no path: the start meets that row already.
        let mut current = [0, 1, 2].map(|i| self.from_d[i].min(goal_command[i]));
        let mut goal = goal_command;
        let mut blocked: [Option<Blocked>; 3] = [None; 3];
        let mut snap = false;
        let mut have_good = false;
        if (0..3).any(|i| self.from_taut[i] && current[i] < self.from_d[i]) {
            // A taut tendon released: the shape at the released rows first, then the path
            // from there (every step of the path would otherwise solve the release again;
            // measured: a deep fold's step whose steps all failed down to 1e-4 of the way,
            // 0.2 s). A slack tendon's row is met by the start already.
            let start_shapes = good.shapes.clone();
            self.finish_from_shapes(&start_shapes, &current, &mut good);
            have_good = true;
        }
        for _round in 0..4 {
            let start = current;
            let way = (0..3).map(|i| (goal[i] - start[i]).abs()).fold(0.0, f64::max);
            // Where a stop or a snap is located to: 0.1 µm of command.
            let resolution = (STOP_RESOLUTION / way.max(1e-300)).max(MIN_STEP);
            let mut t = 0.0;
            let mut step: f64 = 0.125;
            // The nearest point beyond `t` whose solve failed (`false`) or jumped (`true`):
            // the steps bisect between `t` and it (near a stop, a step that grew again after
            // each short success failed its way down each time, and crept along).
            let mut bad: Option<(f64, bool)> = None;
            while t < 1.0 {
                let t_try = match bad {
                    Some((tb, _)) if tb - t > resolution => 0.5 * (t + tb),
                    // Located: a jump there is a snap; a failure there is a stop.
                    Some((tb, true)) => tb,
                    Some((_, false)) => break,
                    None => (t + step).min(1.0),
                };
                let d_try = [0, 1, 2].map(|i| start[i] + t_try * (goal[i] - start[i]));
                trial.shapes.clone_from(&good.shapes);
                match self.solve_step(&d_try, method, &mut trial) {
                    Ok(()) => {
                        if is_jump(&trial.shapes, &good.shapes, &d_try, &current) {
                            if t_try - t > resolution {
                                bad = Some((t_try, true));
                                continue;
                            }
                            // A jump that stays over the shortest step.
                            snap = true;
                        }
                        std::mem::swap(&mut good, &mut trial);
                        have_good = true;
                        current = d_try;
                        t = t_try;
                        bad = bad.filter(|(tb, _)| *tb > t);
                        if bad.is_none() {
                            step = (step * 2.0).min(0.25);
                        }
                    }
                    Err(OrigamiError::NotConverged { .. } | OrigamiError::NoPose { .. }) => {
                        bad = Some((t_try, false));
                    }
                    Err(e) => return Err(e),
                }
            }
            if t >= 1.0 {
                break;
            }
            // Stopped at `current`: which of the moving tendons can still move on its own?
            if !have_good {
                // Nothing solved yet: the start itself (the previous solution, or rest).
                let start_shapes = good.shapes.clone();
                self.finish_from_shapes(&start_shapes, &current, &mut good);
                have_good = true;
            } else {
                // The steps towards the goal failed there, but a solve of the whole rest of
                // the way from this point may not (measured: of two stops in 80,000 steps of
                // deep pulls, both went on from the stop in one solve).
                trial.shapes.clone_from(&good.shapes);
                if self.solve_step(&goal, method, &mut trial).is_ok()
                    && !is_jump(&trial.shapes, &good.shapes, &goal, &current)
                {
                    std::mem::swap(&mut good, &mut trial);
                    current = goal;
                    break;
                }
            }
            let mut any_free = false;
            for i in 0..3 {
                if blocked[i].is_some() || goal[i] <= current[i] + 1e-12 {
                    continue;
                }
                let mut probe = current;
                probe[i] += (1e-4 * reach[i]).min(goal[i] - current[i]);
                trial.shapes.clone_from(&good.shapes);
                if self.solve_step(&probe, method, &mut trial).is_ok() {
                    any_free = true;
                } else {
                    blocked[i] = Some(self.block_reason(&good, i));
                    goal[i] = current[i];
                }
            }
            if !any_free {
                // Every moving tendon stalls: report the structure's state at `current`.
                for i in 0..3 {
                    if goal[i] > current[i] + 1e-12 && blocked[i].is_none() {
                        blocked[i] = Some(self.block_reason(&good, i));
                    }
                }
                break;
            }
        }
        if !have_good {
            let start_shapes = good.shapes.clone();
            self.finish_from_shapes(&start_shapes, &current, &mut good);
        }
        for i in 0..3 {
            let reached = (current[i] - goal_command[i]).abs() <= 1e-12;
            if reached {
                blocked[i] = None;
            } else if blocked[i].is_none() {
                // Out of rounds before this tendon got there: it stops too.
                blocked[i] = Some(self.block_reason(&good, i));
            }
        }
        *out = good;
        for i in 0..3 {
            out.achieved[i] = if blocked[i].is_some() { current[i] } else { target[i] };
        }
        out.blocked = blocked;
        out.snap = snap;
        if blocked.iter().any(Option::is_some) {
            self.stall.stiff.clone_from(&self.stiff);
            self.stall.answer.clone_from(out);
        }
        Ok(())
    }

    /// A solution record for shapes that are already an equilibrium at `d` (the previous
    /// solution, or rest): re-solved from themselves, which returns them.
    fn finish_from_shapes(&mut self, shapes: &[ModuleShape], d: &[f64; 3], out: &mut ThreeTendonSolution) {
        out.shapes = shapes.to_vec();
        if self.solve_direct(d, true, Method::Auto, out).is_err() {
            // Keep the shapes; the energy and pose follow from them.
            let energy = (0..shapes.len())
                .map(|m| crate::energy::module_energy(&self.modules[m], &self.stiff[m], &shapes[m]))
                .sum();
            *out = self.package(shapes.to_vec(), energy, [0.0; 3], Convergence::default(), Method::Sqp);
        }
    }

    /// Why tendon `side` cannot move further from the solution `sol`.
    fn block_reason(&self, sol: &ThreeTendonSolution, side: usize) -> Blocked {
        let folded = sol.shapes.iter().enumerate().all(|(m, s)| {
            s.diagonals[side] <= self.lower[m][side] * self.modules[m].diagonal_rest_lengths()[side] * (1.0 + 1e-6)
        });
        if folded {
            return Blocked::FacetClosed;
        }
        let contact = sol
            .shapes
            .iter()
            .zip(&self.modules)
            .any(|(s, g)| g.plate_clearances(s).iter().any(|c| *c < CONTACT_DISTANCE));
        if contact { Blocked::PlateContact } else { Blocked::BranchEnd }
    }

    /// A continuation step: [`Self::solve_direct`] from the last point, a short step away,
    /// where the SQP does not also try the tube-free start (failed steps are what a search
    /// for a stop is made of: each second try cost about 18 ms near one).
    fn solve_step(&mut self, displacements: &[f64; 3], method: Method, out: &mut ThreeTendonSolution) -> Result<()> {
        self.stepping = true;
        let r = self.solve_direct(displacements, true, method, out);
        self.stepping = false;
        r
    }

    /// One solve without continuation: the separable path, the fast path, the SQP.
    fn solve_direct(
        &mut self,
        displacements: &[f64; 3],
        warm: bool,
        method: Method,
        out: &mut ThreeTendonSolution,
    ) -> Result<()> {
        let displacements = *displacements;
        let n = self.modules.len();
        let no_tubes = self.modules.iter().all(|g| g.tube_stiffness() == 0.0);
        let separable = match method {
            Method::Separable => true,
            Method::Sqp | Method::Newton => false,
            Method::Auto => no_tubes,
        };
        if separable {
            let warm_ok = warm && out.shapes.len() == n;
            let (tensions, conv) = self.separable_lengths(&displacements);
            if !warm_ok {
                out.shapes.clear();
                out.shapes.extend(self.modules.iter().map(|g| g.rest_shape()));
            }
            let mut energy = 0.0;
            let mut clear = true;
            for m in 0..n {
                let shape = self.modules[m].track_shape(&self.diag[m], &out.shapes[m])?;
                energy += crate::energy::module_energy(&self.modules[m], &self.stiff[m], &shape);
                clear &= self.modules[m].plate_clearances(&shape).iter().all(|c| *c >= -1e-12);
                out.shapes[m] = shape;
            }
            if clear || method == Method::Separable {
                out.diagonals.clear();
                out.diagonals.extend(out.shapes.iter().flat_map(|s| s.diagonals));
                compose_chain_into(&self.modules, &out.shapes, &mut out.modules);
                let ee = end_effector(&out.modules);
                out.end_effector = [ee.x, ee.y, ee.z];
                out.energy = energy;
                out.tensions = tensions;
                out.slack = tensions.map(|t| t <= SLACK_TENSION);
                out.convergence = Convergence { path: SolvePath::Separable, ..conv };
                out.method = Method::Separable;
                return Ok(());
            }
        }
        // Without tubes the fast path is what answers where the separable shape puts a plate
        // through its partner.
        let fast = matches!(method, Method::Newton | Method::Auto);
        let warm_ok = warm && out.shapes.len() == n;
        let warm_contact = warm_ok && self.in_contact(&out.shapes);
        let mut missed = None;
        if fast {
            match self.solve_newton(&displacements, warm, out) {
                Ok(()) => return Ok(()),
                Err(miss) => {
                    self.miss.get_or_insert(miss);
                    missed = Some(miss);
                }
            }
        }
        let warm_shapes = if warm_ok { Some(out.shapes.clone()) } else { None };
        // Where the fast path's answer put a plate through its partner, or the warm start has
        // plates in contact, the SQP without the plate rows would mostly do the same: go
        // straight to the one with them.
        let plates_first = warm_contact || missed == Some(FastPathMiss::PlateClearance);
        *out = self.solve_sqp(&displacements, warm_shapes.as_deref(), plates_first)?;
        if fast {
            out.convergence.path = SolvePath::SqpAfterNewton;
        }
        Ok(())
    }

    /// The fast path ([`Method::Newton`]): writes a certified solution into `out`, or leaves
    /// `out` alone and says why not. Allocation-free once `out` has been filled for this
    /// chain. A warm solve starts at the warm start itself (the previous equilibrium, its
    /// contacts active): Newton's method from there continues the branch the warm start is
    /// on, and in the deep-fold rollouts it needed half the iterations of the separable
    /// start (median 5.5 against 10). Near the tube-free solution (the last answer came from
    /// the separable start in at most one Newton iteration: a uniform design, or the arm
    /// near rest) the separable start goes first; where the warm start fails and the plates
    /// are clear, and on a cold solve, the separable start is tried.
    fn solve_newton(
        &mut self,
        displacements: &[f64; 3],
        warm: bool,
        out: &mut ThreeTendonSolution,
    ) -> std::result::Result<(), FastPathMiss> {
        let n = self.modules.len();
        let warm_ok = warm && out.shapes.len() == n;
        if !warm_ok {
            return self.newton_from(displacements, false, false, out);
        }
        let clear = !self.in_contact(&out.shapes);
        if clear && self.separable_near {
            match self.newton_from(displacements, true, false, out) {
                Ok(()) => return Ok(()),
                Err(_) => self.separable_near = false,
            }
        }
        let miss = match self.newton_from(displacements, true, true, out) {
            Ok(()) => return Ok(()),
            Err(miss) => miss,
        };
        if !clear {
            return Err(miss);
        }
        self.newton_from(displacements, true, false, out)
    }

    /// Whether any module of `shapes` has its plates in contact.
    fn in_contact(&self, shapes: &[ModuleShape]) -> bool {
        self.modules.iter().zip(shapes).any(|(g, s)| g.plate_clearances(s).iter().any(|c| *c < CONTACT_DISTANCE))
    }

    /// One run of the fast path: from the separable solution (`from_warm` false; its branch
    /// tracked from the warm shapes when `warm`, else from rest), or from the warm shapes
    /// themselves with their contacts active.
    fn newton_from(
        &mut self,
        displacements: &[f64; 3],
        warm: bool,
        from_warm: bool,
        out: &mut ThreeTendonSolution,
    ) -> std::result::Result<(), FastPathMiss> {
        let n = self.modules.len();
        if from_warm {
            for m in 0..n {
                let b_ini = self.modules[m].diagonal_rest_lengths();
                let lo = self.lower[m];
                self.newton.x[m] = [0, 1, 2].map(|i| (out.shapes[m].diagonals[i] / b_ini[i]).clamp(lo[i], 1.0));
                self.guesses[m] = out.shapes[m];
            }
        } else {
            self.separable_lengths(displacements);
            for m in 0..n {
                let b_ini = self.modules[m].diagonal_rest_lengths();
                self.newton.x[m] = [0, 1, 2].map(|i| self.diag[m][i] / b_ini[i]);
                // The branch: the warm shape, or (cold) the separable shape reached from rest.
                let from = if warm { out.shapes[m] } else { self.rest_shapes[m] };
                match self.modules[m].track_shape(&self.diag[m], &from) {
                    Ok(s) => self.guesses[m] = s,
                    Err(_) => return Err(FastPathMiss::Start),
                }
            }
        }
        let problem = Problem {
            modules: &self.modules,
            tubes: &self.tubes,
            stiff: &self.stiff,
            lower: &self.lower,
            guesses: &self.guesses,
            warm: true,
            contacts_at_start: from_warm,
            displacements: *displacements,
            kkt_tolerance: self.settings.kkt_tolerance,
        };
        if let Err(e) = self.newton.solve(&problem) {
            return Err(match e {
                Reject::Kinematics => FastPathMiss::Kinematics,
                Reject::Indefinite => FastPathMiss::Indefinite,
                Reject::NotConverged => FastPathMiss::NotConverged,
                Reject::PlateClearance => FastPathMiss::PlateClearance,
            });
        }
        let work = &self.newton;
        // Plates not passing through each other (the active contacts are met to the rows'
        // tolerance).
        for m in 0..n {
            let floor = -1e-10 * self.modules[m].diagonal_rest_lengths()[0];
            if work.evals[m].clearance.iter().any(|c| *c < floor) {
                return Err(FastPathMiss::PlateClearance);
            }
        }
        let b_ref =
            self.modules.iter().map(|g| g.diagonal_rest_lengths().iter().sum::<f64>()).sum::<f64>() / (3.0 * n as f64);
        let mut violation: f64 = 0.0;
        for side in 0..3 {
            let limit: f64 =
                self.modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum::<f64>() - displacements[side];
            let used: f64 = work.evals.iter().map(|e| e.shape.diagonals[side]).sum();
            // A taut tendon meets its row with equality, a slack one as an inequality.
            let gap = if work.active[side] { (used - limit).abs() } else { (used - limit).max(0.0) };
            violation = violation.max(gap / b_ref);
        }
        if violation >= self.settings.feasibility_tolerance {
            return Err(FastPathMiss::TendonRow);
        }
        out.shapes.clear();
        out.shapes.extend(work.evals.iter().map(|e| e.shape));
        out.diagonals.clear();
        out.diagonals.extend(out.shapes.iter().flat_map(|s| s.diagonals));
        compose_chain_into(&self.modules, &out.shapes, &mut out.modules);
        let ee = end_effector(&out.modules);
        out.end_effector = [ee.x, ee.y, ee.z];
        out.energy = work.evals.iter().map(|e| e.energy).sum();
        out.tensions = [0, 1, 2].map(|i| if work.active[i] { work.tensions[i] } else { 0.0 });
        out.slack = out.tensions.map(|t| t <= SLACK_TENSION);
        out.convergence =
            Convergence { iterations: work.iterations, kkt_residual: work.kkt, violation, path: SolvePath::Newton };
        out.method = Method::Newton;
        self.separable_near = !from_warm && work.iterations <= 1;
        Ok(())
    }

    /// Minimum-energy shape for stiffness `S` (3N entries, N·m/rad) and tendon displacements
    /// `D` (m), warm-started from `warm` (a previous solution's shapes) when given.
    pub fn solve(
        &mut self,
        stiffness: &[f64],
        displacements: [f64; 3],
        warm: Option<&[ModuleShape]>,
        method: Method,
    ) -> Result<ThreeTendonSolution> {
        let mut out = ThreeTendonSolution::empty();
        if let Some(w) = warm {
            out.shapes = w.to_vec();
        }
        self.solve_into(stiffness, displacements, warm.is_some(), method, &mut out)?;
        Ok(out)
    }

    fn solve_sqp(
        &mut self,
        displacements: &[f64; 3],
        warm: Option<&[ModuleShape]>,
        plates_first: bool,
    ) -> Result<ThreeTendonSolution> {
        let displacements = *displacements;
        let tendons = TendonModel::Three { displacements };
        let n = self.modules.len();
        let warm = warm.filter(|w| w.len() == n);
        // A warm start is where the SQP starts. The tube-free shape ignores the plates: from a
        // warm start in contact (or near one) it can lie near another local minimum than the
        // one the warm start continues to (measured: answers 20 mm from the warm start for a
        // 5 mm command, where the continuous one moves 0.3-4.5 mm; near the end of a contact
        // branch a continuation restarted there went back and forth between two branches).
        let mut sol = match warm {
            Some(w) => {
                let plates = plates_first || self.in_contact(w);
                self.sqp_solve(tendons, w, plates)
            }
            None => Err(OrigamiError::NotConverged {
                iterations: 0,
                kkt_residual: f64::NAN,
                violation: f64::NAN,
                reason: "no warm start".into(),
            }),
        };
        if sol.is_err() && !(self.stepping && warm.is_some()) {
            // The exact tube-free solution (cheap, and close when the tubes are soft compared
            // with the SVJs): the start of a cold solve and the second try of a warm one. A
            // warm start supplies its kinematic branch, and is the start itself if the
            // tube-free shape cannot be reached from it.
            self.separable_lengths(&displacements);
            let mut start: Vec<ModuleShape> = Vec::with_capacity(n);
            for m in 0..n {
                let guess = warm.map_or_else(|| self.rest_shapes[m], |w| w[m]);
                start.push(self.modules[m].track_shape(&self.diag[m], &guess).unwrap_or(guess));
            }
            sol = self.sqp_solve(tendons, &start, plates_first);
        }
        let sol = sol?;
        // A tendon with `D_i <= 0` cannot pull: its row is implied by the bounds `b <= b_ini`,
        // and the interior-point split of the multiplier between the two is arbitrary.
        let tensions = [0, 1, 2].map(|i| if displacements[i] <= 0.0 { 0.0 } else { sol.tensions[i] });
        Ok(self.package(sol.shapes, sol.energy, tensions, sol.convergence, Method::Sqp))
    }

    /// One SQP solve from `start`: without the plate rows first (a smaller subproblem)
    /// unless contact is likely; if the result has a plate passing the other, again with the
    /// clearances as constraints.
    fn sqp_solve(
        &mut self,
        tendons: TendonModel,
        start: &[ModuleShape],
        plates_first: bool,
    ) -> Result<crate::sqp::ChainSolution> {
        if !plates_first {
            let sol = self.sqp_free.solve(&self.modules, &self.stiff, tendons, start, &self.settings);
            if matches!(&sol, Ok(s) if self.plates_clear(&s.shapes)) {
                return sol;
            }
        }
        self.sqp.solve(&self.modules, &self.stiff, tendons, start, &self.settings)
    }

    /// Whether no plate of `shapes` passes through the other plate of its module.
    fn plates_clear(&self, shapes: &[ModuleShape]) -> bool {
        self.modules.iter().zip(shapes).all(|(g, s)| g.plate_clearances(s).iter().all(|c| *c >= 0.0))
    }

    fn package(
        &self,
        shapes: Vec<ModuleShape>,
        energy: f64,
        tensions: [f64; 3],
        convergence: Convergence,
        method: Method,
    ) -> ThreeTendonSolution {
        let modules = compose_chain(&self.modules, &shapes);
        let ee = end_effector(&modules);
        ThreeTendonSolution {
            diagonals: shapes.iter().flat_map(|s| s.diagonals).collect(),
            end_effector: [ee.x, ee.y, ee.z],
            energy,
            tensions,
            slack: tensions.map(|t| t <= SLACK_TENSION),
            achieved: [0.0; 3],
            blocked: [None; 3],
            snap: false,
            convergence,
            method,
            modules,
            shapes,
        }
    }

    /// The separable solution's diagonals (into `self.diag`), tensions and report.
    fn separable_lengths(&mut self, displacements: &[f64; 3]) -> ([f64; 3], Convergence) {
        let n = self.modules.len();
        let mut tensions = [0.0; 3];
        let mut iterations = 0;
        let mut kkt: f64 = 0.0;
        for side in 0..3 {
            let (t, it, res) = self.separable_side(side, displacements[side]);
            tensions[side] = t;
            iterations = iterations.max(it);
            kkt = kkt.max(res);
            for m in 0..n {
                self.diag[m][side] = self.scratch[m];
            }
        }
        (tensions, Convergence { iterations, kkt_residual: kkt, violation: 0.0, path: SolvePath::Separable })
    }

    /// One tendon of the separable problem: minimise `sum_j 2 s_j acos(b_j / b_ini_j)^2`
    /// subject to `sum_j b_j <= L`. Writes the lengths to `scratch`; returns the tension
    /// `lambda` (N), the Newton iterations and the relative KKT residual.
    fn separable_side(&mut self, side: usize, displacement: f64) -> (f64, usize, f64) {
        let stiff = &self.stiff;
        let n = self.modules.len();
        let rest: f64 = self.modules.iter().map(|g| g.diagonal_rest_lengths()[side]).sum();
        let limit = rest - displacement;
        if displacement <= 0.0 {
            for m in 0..n {
                self.scratch[m] = self.modules[m].diagonal_rest_lengths()[side];
            }
            return (0.0, 0, 0.0);
        }
        // b_j(lambda): 2 s_j g'(x_j) / b_ini_j = -lambda, with x_j = 1 while
        // lambda <= 4 s_j / b_ini_j (a diagonal stays straight until the tension beats its
        // marginal energy at rest). `scratch` holds each x_j between evaluations, so the
        // inner Newton iterations start from the previous outer iterate.
        let modules = &self.modules;
        let lower = &self.lower;
        let lower_slope = &self.lower_slope;
        let scratch = &mut self.scratch;
        for m in 0..n {
            scratch[m] = 1.0;
        }
        // Returns (b_j, d b_j / d lambda).
        let length_at = |lambda: f64, m: usize, x_prev: &mut f64| -> (f64, f64) {
            let b_ini = modules[m].diagonal_rest_lengths()[side];
            let s = stiff[m][side];
            let target = lambda * b_ini / (2.0 * s); // = -g'(x) >= 2
            let x_min = lower[m][side];
            if target <= 2.0 {
                *x_prev = 1.0;
                return (b_ini, 0.0);
            }
            if lower_slope[m][side] <= target {
                *x_prev = x_min;
                return (x_min * b_ini, 0.0);
            }
            // -g'(x) decreases in x: safeguarded Newton on [x_min, 1].
            let (mut lo, mut hi) = (x_min, 1.0);
            let mut x = if *x_prev > x_min && *x_prev < 1.0 { *x_prev } else { 0.5 * (lo + hi) };
            // (Every exit below passes through the first statement of the loop.)
            let mut d2 = f64::NAN;
            for _ in 0..100 {
                let (_, d1, dd) = acos_squared(x);
                d2 = dd;
                let f = -d1 - target;
                if f.abs() <= 1e-14 * target {
                    break;
                }
                if f > 0.0 {
                    lo = x
                } else {
                    hi = x
                }
                let mut next = x + f / dd;
                if next.is_nan() || next < lo || next > hi {
                    next = 0.5 * (lo + hi);
                }
                let done = (next - x).abs() < 1e-15 || hi - lo < 1e-15;
                x = next;
                if done {
                    break;
                }
            }
            *x_prev = x;
            // dx/dlambda = -(b_ini / 2s) / g''(x)
            (x * b_ini, -(b_ini / (2.0 * s)) / d2 * b_ini)
        };
        // Outer: sum_j b_j(lambda) = limit, decreasing in lambda; start at the smallest
        // threshold, where the first diagonal starts to move.
        let mut lam_lo = 0.0;
        let mut lam_hi = f64::INFINITY;
        let mut lambda = (0..n)
            .map(|m| 4.0 * stiff[m][side] / modules[m].diagonal_rest_lengths()[side])
            .fold(f64::INFINITY, f64::min)
            * (1.0 + 1e-9);
        let mut iterations = 0;
        for _ in 0..200 {
            iterations += 1;
            let mut total = 0.0;
            let mut slope = 0.0;
            for m in 0..n {
                let (b, db) = length_at(lambda, m, &mut scratch[m]);
                total += b;
                slope += db;
            }
            let f = total - limit;
            if f.abs() < 1e-13 * rest {
                break;
            }
            if f > 0.0 {
                lam_lo = lambda
            } else {
                lam_hi = lambda
            }
            let mut next = if slope < 0.0 { lambda - f / slope } else { f64::NAN };
            if next.is_nan() || next <= lam_lo || next >= lam_hi {
                next = if lam_hi.is_finite() { 0.5 * (lam_lo + lam_hi) } else { 2.0 * lambda.max(1e-300) };
            }
            if (next - lambda).abs() <= 1e-15 * lambda {
                lambda = next;
                break;
            }
            lambda = next;
        }
        for m in 0..n {
            let (b, _) = length_at(lambda, m, &mut scratch[m]);
            scratch[m] = b;
        }
        let mut residual: f64 = 0.0;
        for m in 0..n {
            let b = self.scratch[m];
            let b_ini = modules[m].diagonal_rest_lengths()[side];
            let x = b / b_ini;
            if x < 1.0 && x > lower[m][side] {
                // Stationarity: marginal energy equals the tension.
                let marginal = -2.0 * stiff[m][side] * acos_squared(x).1 / b_ini;
                residual = residual.max((marginal - lambda).abs() / lambda.max(1e-300));
            }
        }
        let total: f64 = self.scratch.iter().sum();
        residual = residual.max((total - limit).abs() / rest);
        (lambda, iterations, residual)
    }
}
