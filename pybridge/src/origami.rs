//! Thin wrappers over `reconf_origami`: millimetres and radians in and out (as Table 2.1),
//! stiffness in N·m/rad (as the thesis states it), numpy arrays for vectors and trajectories.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList};
use reconf_origami::central::{CentralTendonSolver, FinalShapeTable, SvjStates, final_shapes};
use reconf_origami::collision::{DEFAULT_LINK_RADIUS, Obstacle, part_distances};
use reconf_origami::stack::{self, ObstacleEntry, Preset, preset_specs};
use reconf_origami::three::ThreeTendonSolution;
use reconf_origami::{Method, ModuleGeometry, ModuleResult, OrigamiError, SolvePath, ThreeTendonSolver};
use reconf_units::M_PER_MM;

use crate::errors;

fn geometry(ch: &str, preset: &str, k_tube_nm_per_rad: Option<f64>) -> PyResult<ModuleGeometry> {
    Ok(stack(&[ch.to_string()], preset, k_tube_nm_per_rad)?.remove(0))
}

/// Preset modules of these chiralities (`reconf_origami::stack`'s names), bottom to top.
fn stack(chiralities: &[String], preset: &str, k_tube: Option<f64>) -> PyResult<Vec<ModuleGeometry>> {
    if chiralities.is_empty() {
        return Err(errors::InvalidParameterError::new_err("at least one module"));
    }
    let hands = chiralities.iter().map(|c| stack::parse_chirality(c)).collect::<Result<Vec<_>, _>>();
    let specs =
        preset_specs(&hands.map_err(errors::origami)?, Preset::from_name(preset).map_err(errors::origami)?, k_tube);
    specs.iter().map(ModuleGeometry::try_new).collect::<Result<_, _>>().map_err(errors::origami)
}

fn modules_into(py: Python<'_>, d: &Bound<'_, PyDict>, modules: &[ModuleResult]) -> PyResult<()> {
    let euler: Vec<Vec<f64>> = modules.iter().map(|m| m.euler_xyz.to_vec()).collect();
    let dmm: Vec<Vec<f64>> = modules.iter().map(|m| m.d.iter().map(|v| v / M_PER_MM).collect()).collect();
    let b: Vec<f64> = modules.iter().flat_map(|m| m.diagonals).map(|v| v / M_PER_MM).collect();
    let ee = modules.last().map(|m| m.top_in_base.translation / M_PER_MM).unwrap_or_default();
    d.set_item("euler_xyz_rad", PyArray2::from_vec2(py, &euler)?)?;
    d.set_item("d_mm", PyArray2::from_vec2(py, &dmm)?)?;
    d.set_item("diagonals_mm", PyArray1::from_vec(py, b))?;
    d.set_item("end_effector_mm", PyArray1::from_vec(py, vec![ee.x, ee.y, ee.z]))?;
    Ok(())
}

/// Link lengths and joints of a preset module, mm.
#[pyfunction]
#[pyo3(signature = (chirality="CCW", preset="table21"))]
pub fn origami_geometry<'py>(py: Python<'py>, chirality: &str, preset: &str) -> PyResult<Bound<'py, PyDict>> {
    let g = geometry(chirality, preset, None)?;
    let d = PyDict::new(py);
    d.set_item("vertical_mm", PyArray1::from_vec(py, g.vertical_lengths().map(|v| v / M_PER_MM).to_vec()))?;
    d.set_item("diagonal_mm", PyArray1::from_vec(py, g.diagonal_rest_lengths().map(|v| v / M_PER_MM).to_vec()))?;
    let bottom: Vec<Vec<f64>> = g.bottom_joints().iter().map(|p| (p / M_PER_MM).iter().copied().collect()).collect();
    let top: Vec<Vec<f64>> = g.top_joints().iter().map(|p| (p / M_PER_MM).iter().copied().collect()).collect();
    d.set_item("bottom_joints_mm", PyArray2::from_vec2(py, &bottom)?)?;
    d.set_item("top_joints_mm", PyArray2::from_vec2(py, &top)?)?;
    d.set_item("rest_euler_xyz_rad", g.rest_pose().euler_xyz().to_vec())?;
    d.set_item("rest_height_mm", g.rest_height() / M_PER_MM)?;
    d.set_item("k_tube_nm_per_rad", g.tube_stiffness())?;
    Ok(d)
}

/// The 8 final shapes of one module (Table 2.1): list of dicts by SVJ state 0..8.
#[pyfunction]
#[pyo3(signature = (chirality="CCW", preset="table21"))]
pub fn origami_final_shapes<'py>(py: Python<'py>, chirality: &str, preset: &str) -> PyResult<Bound<'py, PyList>> {
    let g = geometry(chirality, preset, None)?;
    let finals =
        py.detach(|| final_shapes(&g, reconf_origami::central::DEFAULT_SOFT_STIFFNESS)).map_err(errors::origami)?;
    let out = PyList::empty(py);
    for (soft, sol, end) in finals {
        let d = PyDict::new(py);
        d.set_item("soft", soft.0.to_vec())?;
        d.set_item("motion", format!("{:?}", soft.motion()).to_lowercase())?;
        d.set_item("end", format!("{end:?}"))?;
        d.set_item("tendon_mm", sol.displacement / M_PER_MM)?;
        let m = &sol.modules[0];
        d.set_item("euler_xyz_rad", m.euler_xyz.to_vec())?;
        d.set_item("d_mm", m.d.map(|v| v / M_PER_MM).to_vec())?;
        out.append(d)?;
    }
    Ok(out)
}

/// Central-tendon sweep of a stack from rest (0.1 mm steps by default) to its end.
#[pyfunction]
#[pyo3(signature = (soft, chirality=vec!["CCW".to_string()], step_mm=0.1, max_mm=None, preset="table21"))]
pub fn origami_sweep<'py>(
    py: Python<'py>,
    soft: Vec<bool>,
    chirality: Vec<String>,
    step_mm: f64,
    max_mm: Option<f64>,
    preset: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let modules = stack(&chirality, preset, None)?;
    if soft.len() != 3 * modules.len() {
        return Err(errors::InvalidParameterError::new_err(format!(
            "soft needs {} entries (3 per module), got {}",
            3 * modules.len(),
            soft.len()
        )));
    }
    let states = soft.chunks(3).map(|c| SvjStates([c[0], c[1], c[2]])).collect();
    let traj = py
        .detach(|| {
            let mut s = CentralTendonSolver::try_new(modules, states, reconf_origami::central::DEFAULT_SOFT_STIFFNESS)?;
            s.sweep(step_mm * M_PER_MM, max_mm.map(|m| m * M_PER_MM))
        })
        .map_err(errors::origami)?;
    let d = PyDict::new(py);
    d.set_item("end", format!("{:?}", traj.end))?;
    d.set_item("tendon_mm", PyArray1::from_vec(py, traj.points.iter().map(|p| p.displacement / M_PER_MM).collect()))?;
    d.set_item("energy_j", PyArray1::from_vec(py, traj.points.iter().map(|p| p.energy).collect()))?;
    let ee: Vec<Vec<f64>> =
        traj.points.iter().map(|p| (p.end_pose().translation / M_PER_MM).iter().copied().collect()).collect();
    d.set_item("end_effector_mm", PyArray2::from_vec2(py, &ee)?)?;
    let top: Vec<Vec<f64>> = traj.points.iter().map(|p| p.modules[p.modules.len() - 1].euler_xyz.to_vec()).collect();
    d.set_item("top_euler_xyz_rad", PyArray2::from_vec2(py, &top)?)?;
    Ok(d)
}

/// One central-tendon solve (chapter 2): the minimum-energy shape for a pull of
/// `tendon_mm`, or, where the pull would bring the plates into contact, close a facet or end
/// the equilibrium branch first, the shape where the tendon stops (`blocked` says why,
/// `tendon_mm_achieved` how far it got).
#[pyfunction]
#[pyo3(signature = (soft, tendon_mm, chirality=vec!["CCW".to_string()], stiffness=None, preset="table21", k_tube_nm_per_rad=None))]
pub fn origami_solve_central<'py>(
    py: Python<'py>,
    soft: Vec<bool>,
    tendon_mm: f64,
    chirality: Vec<String>,
    stiffness: Option<Vec<f64>>,
    preset: &str,
    k_tube_nm_per_rad: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let modules = stack(&chirality, preset, k_tube_nm_per_rad)?;
    let n = modules.len();
    if soft.len() != 3 * n {
        return Err(errors::InvalidParameterError::new_err(format!(
            "soft needs {} entries (3 per module), got {}",
            3 * n,
            soft.len()
        )));
    }
    let states = soft.chunks(3).map(|c| SvjStates([c[0], c[1], c[2]])).collect();
    let k: Vec<[f64; 3]> = match stiffness.as_deref() {
        None => vec![[reconf_origami::central::DEFAULT_SOFT_STIFFNESS; 3]; n],
        Some([one]) => vec![[*one; 3]; n],
        Some(v) if v.len() == 3 * n => v.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
        Some(v) => {
            return Err(errors::InvalidParameterError::new_err(format!(
                "stiffness needs 1 or {} entries (N·m/rad), got {}",
                3 * n,
                v.len()
            )));
        }
    };
    let sol = py
        .detach(|| {
            let mut s = CentralTendonSolver::try_with_stiffness(modules, states, k)?;
            s.solve(tendon_mm * M_PER_MM, None)
        })
        .map_err(errors::origami)?;
    let out = PyDict::new(py);
    modules_into(py, &out, &sol.modules)?;
    out.set_item("energy_j", sol.energy)?;
    out.set_item("tension_n", sol.tension)?;
    let achieved = if sol.blocked.is_some() { sol.displacement / M_PER_MM } else { tendon_mm };
    out.set_item("tendon_mm_achieved", achieved)?;
    out.set_item("blocked", sol.blocked.map(|b| b.as_str()))?;
    out.set_item("kkt_residual", sol.convergence.kkt_residual)?;
    Ok(out)
}

/// All 8^N final shapes of a stack: states (8^N, N), positions (mm) and normals.
#[pyfunction]
#[pyo3(signature = (chirality, preset="table21"))]
pub fn origami_enumerate<'py>(py: Python<'py>, chirality: Vec<String>, preset: &str) -> PyResult<Bound<'py, PyDict>> {
    let modules = stack(&chirality, preset, None)?;
    if modules.len() > 6 {
        return Err(errors::InvalidParameterError::new_err("at most 6 modules (8^6 shapes)"));
    }
    let n = modules.len();
    let (states, pos, nrm) = py
        .detach(|| -> Result<_, OrigamiError> {
            let table = FinalShapeTable::try_new(&modules, reconf_origami::central::DEFAULT_SOFT_STIFFNESS)?;
            let mut states = Vec::new();
            let mut pos = Vec::new();
            let mut nrm = Vec::new();
            for s in table.iter() {
                states.push(s.states[..n].iter().map(|v| i64::from(*v)).collect::<Vec<_>>());
                let p = s.pose.translation / M_PER_MM;
                pos.push(vec![p.x, p.y, p.z]);
                let q = s.pose.normal();
                nrm.push(vec![q.x, q.y, q.z]);
            }
            Ok((states, pos, nrm))
        })
        .map_err(errors::origami)?;
    let d = PyDict::new(py);
    d.set_item("states", PyArray2::from_vec2(py, &states)?)?;
    d.set_item("position_mm", PyArray2::from_vec2(py, &pos)?)?;
    d.set_item("normal", PyArray2::from_vec2(py, &nrm)?)?;
    Ok(d)
}

/// A chain of modules pulled by three tension-only tendons (section 4.2.1), keeping the last
/// solution as the warm start of the next solve.
#[derive(Debug)]
#[pyclass(unsendable, module = "reconf._native")]
pub struct ThreeTendonChain {
    solver: ThreeTendonSolver,
    /// The last solution (its buffers are reused; its shapes are the warm start).
    last: ThreeTendonSolution,
    /// The stiffness of the last solution, N·m/rad.
    last_stiffness: Vec<f64>,
    has_last: bool,
    obstacles: Vec<Obstacle>,
    link_radius: f64,
}

/// A stack file's `[[obstacles]]` entry given as a dict (`reconf_origami::stack::ObstacleEntry`:
/// `{"kind": "plane", "point_mm": [..], "normal": [..]}`, `{"kind": "box", "centre_mm": [..],
/// "half_extents_mm": [..], "euler_xyz_rad": [..]}` or `{"kind": "cylinder", "centre_mm": [..],
/// "radius_mm": r, "half_height_mm": h, "euler_xyz_rad": [..]}`).
fn obstacle(d: &Bound<'_, PyDict>) -> PyResult<Obstacle> {
    let entry: ObstacleEntry = serde_json::from_value(json_value(d.as_any())?)
        .map_err(|e| errors::InvalidParameterError::new_err(format!("obstacle: {e}")))?;
    entry.to_obstacle().map_err(errors::origami)
}

/// A Python value (dict, str, bool, number, or a sequence such as a list, tuple or numpy
/// array) as JSON, for serde.
fn json_value(v: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    use serde_json::Value;
    if let Ok(d) = v.cast::<PyDict>() {
        let entries = d.iter().map(|(k, x)| Ok((k.extract::<String>()?, json_value(&x)?)));
        return Ok(Value::Object(entries.collect::<PyResult<_>>()?));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(v.extract()?));
    }
    if let Ok(text) = v.extract::<String>() {
        return Ok(Value::String(text));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number));
    }
    let items: Vec<Bound<'_, PyAny>> = v.extract()?;
    Ok(Value::Array(items.iter().map(json_value).collect::<PyResult<_>>()?))
}

#[pymethods]
impl ThreeTendonChain {
    /// `chirality`: one "CW"/"CCW" per module, bottom to top.
    /// `obstacles`: dicts as in the stack file's `[[obstacles]]` (mm); every solve then
    /// reports `collision` and `min_obstacle_distance_mm`.
    #[new]
    #[pyo3(signature = (chirality, k_tube_nm_per_rad=None, preset="table21", obstacles=None, link_radius_mm=DEFAULT_LINK_RADIUS / M_PER_MM))]
    fn new(
        chirality: Vec<String>,
        k_tube_nm_per_rad: Option<f64>,
        preset: &str,
        obstacles: Option<Vec<Bound<'_, PyDict>>>,
        link_radius_mm: f64,
    ) -> PyResult<Self> {
        let modules = stack(&chirality, preset, k_tube_nm_per_rad)?;
        let solver = ThreeTendonSolver::try_new(modules).map_err(errors::origami)?;
        let obstacles = obstacles.unwrap_or_default().iter().map(obstacle).collect::<PyResult<Vec<_>>>()?;
        if !(link_radius_mm.is_finite() && link_radius_mm > 0.0) {
            return Err(errors::InvalidParameterError::new_err("link_radius_mm must be > 0"));
        }
        Ok(Self {
            solver,
            last: ThreeTendonSolution::empty(),
            last_stiffness: Vec::new(),
            has_last: false,
            obstacles,
            link_radius: link_radius_mm * M_PER_MM,
        })
    }

    /// Number of modules.
    #[getter]
    fn n_modules(&self) -> usize {
        self.solver.n_modules()
    }

    /// Largest displacement of each tendon, mm.
    #[getter]
    fn reach_mm(&self) -> Vec<f64> {
        self.solver.reach().map(|r| r / M_PER_MM).to_vec()
    }

    /// Forgets the warm start.
    fn reset(&mut self) {
        self.has_last = false;
    }

    /// The design (S, N·m/rad in the thesis's 0.4-2.5; D, mm) whose equilibrium end effector
    /// is closest to `goal_mm` (projected Levenberg-Marquardt on the exact Jacobian, `starts`
    /// seeded starts; obstacles not considered). `fixed_stiffness` searches D only. Returns
    /// `stiffness`, `tendon_mm`, `end_effector_mm`, `error_mm`, `iterations`; the design's
    /// equilibrium becomes the warm start.
    #[pyo3(signature = (goal_mm, fixed_stiffness=None, starts=16, seed=1))]
    fn closest_reach<'py>(
        &mut self,
        py: Python<'py>,
        goal_mm: [f64; 3],
        fixed_stiffness: Option<Vec<f64>>,
        starts: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let options = reconf_origami::ReachOptions { fixed_stiffness, starts, seed, ..Default::default() };
        let goal = goal_mm.map(|g| g * M_PER_MM);
        let solver = &mut self.solver;
        let design = py.detach(|| solver.closest_reach(goal, &options)).map_err(errors::origami)?;
        let d = PyDict::new(py);
        d.set_item("stiffness", PyArray1::from_vec(py, design.stiffness.clone()))?;
        d.set_item("tendon_mm", PyArray1::from_vec(py, design.displacements.map(|v| v / M_PER_MM).to_vec()))?;
        d.set_item(
            "end_effector_mm",
            PyArray1::from_vec(py, design.solution.end_effector.map(|v| v / M_PER_MM).to_vec()),
        )?;
        d.set_item("error_mm", design.error / M_PER_MM)?;
        d.set_item("iterations", design.iterations)?;
        self.last_stiffness.clone_from(&design.stiffness);
        self.last = design.solution;
        self.has_last = true;
        Ok(d)
    }

    /// Design by optimisation: stiffnesses S (N·m/rad, 0.4-2.5) and displacements D (mm)
    /// whose quasi-static shape reaches `goal_mm` with every plate and link at least
    /// `clearance_mm` from the chain's obstacles, the base plane and the other modules, the
    /// tensions within `max_tension_n`, and `objective` ("tension", "energy", "clearance") or
    /// the distance to `closest_to` (S) made smallest; `path=K` adds a collision-free tendon
    /// path from rest as K waypoints. Returns `stiffness`, `tendon_mm`, `path_mm` (K x 3),
    /// `path_track_mm` (the end effector along it), `end_effector_mm`, `error_mm`,
    /// `min_clearance_mm`, `max_tension_n`, `tensions_n`, `energy_j`, `converged`, `solves`.
    /// A goal no design reaches raises `InfeasibleError` (`args[1]`: the closest end effector).
    #[pyo3(signature = (goal_mm, objective="tension", path=0, fixed_stiffness=None, closest_to=None, max_tension_n=1000.0, clearance_mm=0.5, tolerance_mm=0.05, starts=8, seed=1))]
    #[allow(clippy::too_many_arguments)]
    fn design_reach<'py>(
        &mut self,
        py: Python<'py>,
        goal_mm: [f64; 3],
        objective: &str,
        path: usize,
        fixed_stiffness: Option<Vec<f64>>,
        closest_to: Option<Vec<f64>>,
        max_tension_n: f64,
        clearance_mm: f64,
        tolerance_mm: f64,
        starts: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyDict>> {
        use reconf_origami::{DesignOptions, Objective};
        let objective = match (closest_to, objective) {
            (Some(s), _) => Objective::ClosestTo(s),
            (None, "tension") => Objective::Tension,
            (None, "energy") => Objective::Energy,
            (None, "clearance") => Objective::Clearance,
            (None, other) => {
                return Err(errors::InvalidParameterError::new_err(format!(
                    "objective must be 'tension', 'energy' or 'clearance', got {other:?}"
                )));
            }
        };
        let options = DesignOptions {
            obstacles: self.obstacles.clone(),
            link_radius: self.link_radius,
            clearance_margin: clearance_mm * M_PER_MM,
            max_tension: max_tension_n,
            objective,
            fixed_stiffness,
            starts,
            seed,
            tolerance: tolerance_mm * M_PER_MM,
            path_waypoints: path,
            ..DesignOptions::default()
        };
        let goal = goal_mm.map(|g| g * M_PER_MM);
        let solver = &mut self.solver;
        let r = py.detach(|| solver.design_reach(goal, &options)).map_err(errors::origami)?;
        let d = PyDict::new(py);
        let mm3 = |v: &[f64; 3]| v.map(|x| x / M_PER_MM).to_vec();
        d.set_item("stiffness", PyArray1::from_vec(py, r.stiffness.clone()))?;
        d.set_item("tendon_mm", PyArray1::from_vec(py, mm3(&r.displacements)))?;
        let path: Vec<Vec<f64>> = r.path.iter().map(mm3).collect();
        d.set_item("path_mm", PyArray1::from_vec(py, path.concat()).reshape([path.len(), 3])?)?;
        let track: Vec<Vec<f64>> = r.path_track.iter().map(mm3).collect();
        d.set_item("path_track_mm", PyArray1::from_vec(py, track.concat()).reshape([track.len(), 3])?)?;
        d.set_item("end_effector_mm", PyArray1::from_vec(py, mm3(&r.solution.end_effector)))?;
        d.set_item("error_mm", r.error / M_PER_MM)?;
        d.set_item("min_clearance_mm", r.min_clearance.min(r.path_min_clearance) / M_PER_MM)?;
        d.set_item("max_tension_n", r.max_tension)?;
        d.set_item("tensions_n", r.solution.tensions.to_vec())?;
        d.set_item("energy_j", r.solution.energy)?;
        d.set_item("converged", r.converged)?;
        d.set_item("solves", r.solves)?;
        self.last_stiffness.clone_from(&r.stiffness);
        self.last = r.solution;
        self.has_last = true;
        Ok(d)
    }

    /// Sensitivities of the last solution to the design and the command (implicit function
    /// theorem through its active set): numpy Jacobians whose 3N + 3 columns are the
    /// stiffnesses S (per N·m/rad) then the tendon displacements D (per mm).
    /// Keys: `d_diagonals_mm` (3N, 3N+3), `d_end_effector_mm` (3, 3N+3),
    /// `d_plate_positions_mm` (N, 3, 3N+3), `d_plate_rotations_rad` (N, 3, 3N+3, rotation
    /// vectors in the base frame), `d_tensions_n` (3, 3N+3), `moving` (3N bools: diagonals
    /// between their bounds), `taut` (3 bools). At a plate contact: `InvalidParameterError`.
    fn sensitivity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if !self.has_last {
            return Err(errors::InvalidParameterError::new_err("solve first: sensitivity() is of the last solution"));
        }
        let sens = self.solver.sensitivity(&self.last_stiffness, &self.last).map_err(errors::origami)?;
        let n = self.solver.n_modules();
        let np = sens.n_params;
        // Interface units: S columns per N·m/rad, D columns per mm; lengths in mm.
        let convert = |data: &[f64], length: bool| -> Vec<f64> {
            data.iter()
                .enumerate()
                .map(|(k, v)| {
                    let per_mm = k % np >= 3 * n;
                    let out = if length { v / M_PER_MM } else { *v };
                    if per_mm { out * M_PER_MM } else { out }
                })
                .collect()
        };
        let d = PyDict::new(py);
        let arr2 = |rows: usize, v: Vec<f64>| -> PyResult<Bound<'py, PyAny>> {
            Ok(PyArray1::from_vec(py, v).reshape([rows, np])?.into_any())
        };
        let arr3 = |v: Vec<f64>| -> PyResult<Bound<'py, PyAny>> {
            Ok(PyArray1::from_vec(py, v).reshape([n, 3, np])?.into_any())
        };
        d.set_item("d_diagonals_mm", arr2(3 * n, convert(&sens.diagonals, true))?)?;
        d.set_item("d_end_effector_mm", arr2(3, convert(&sens.end_effector, true))?)?;
        d.set_item("d_plate_positions_mm", arr3(convert(&sens.plate_positions, true))?)?;
        d.set_item("d_plate_rotations_rad", arr3(convert(&sens.plate_rotations, false))?)?;
        d.set_item("d_tensions_n", arr2(3, convert(&sens.tensions, false))?)?;
        d.set_item("moving", sens.moving.clone())?;
        d.set_item("taut", sens.taut.to_vec())?;
        Ok(d)
    }

    /// Minimum-energy shape for stiffness S (3N, N·m/rad) and tendon displacements D (3, mm).
    #[pyo3(signature = (stiffness, tendon_mm, warm=true, method="auto"))]
    fn solve<'py>(
        &mut self,
        py: Python<'py>,
        stiffness: PyReadonlyArray1<'py, f64>,
        tendon_mm: PyReadonlyArray1<'py, f64>,
        warm: bool,
        method: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let method = match method {
            "auto" => Method::Auto,
            "sqp" => Method::Sqp,
            "separable" => Method::Separable,
            "newton" => Method::Newton,
            other => {
                return Err(errors::InvalidParameterError::new_err(format!(
                    "method must be 'auto', 'sqp', 'newton' or 'separable', got {other:?}"
                )));
            }
        };
        let s: Vec<f64> = stiffness.as_slice()?.to_vec();
        let d = tendon_mm.as_slice()?;
        if d.len() != 3 {
            return Err(errors::InvalidParameterError::new_err(format!("tendon_mm needs 3 entries, got {}", d.len())));
        }
        let d = [d[0] * M_PER_MM, d[1] * M_PER_MM, d[2] * M_PER_MM];
        let warm = warm && self.has_last;
        self.has_last = false;
        self.solver.solve_into(&s, d, warm, method, &mut self.last).map_err(errors::origami)?;
        self.has_last = true;
        self.last_stiffness.clone_from(&s);
        let sol = &self.last;
        let out = PyDict::new(py);
        modules_into(py, &out, &sol.modules)?;
        out.set_item("energy_j", sol.energy)?;
        out.set_item("slack", sol.slack.to_vec())?;
        out.set_item("tensions_n", PyArray1::from_vec(py, sol.tensions.to_vec()))?;
        out.set_item("tendon_mm_achieved", PyArray1::from_vec(py, sol.achieved.map(|d| d / M_PER_MM).to_vec()))?;
        out.set_item("blocked", sol.blocked.map(|b| b.map(|b| b.as_str())).to_vec())?;
        out.set_item("snap", sol.snap)?;
        out.set_item("iterations", sol.convergence.iterations)?;
        out.set_item("kkt_residual", sol.convergence.kkt_residual)?;
        out.set_item("method", format!("{:?}", sol.method).to_lowercase())?;
        let path = match sol.convergence.path {
            SolvePath::Sqp => "sqp",
            SolvePath::Separable => "separable",
            SolvePath::Newton => "newton",
            SolvePath::SqpAfterNewton => "sqp_after_newton",
        };
        out.set_item("path", path)?;
        if !self.obstacles.is_empty() {
            let d = part_distances(self.solver.modules(), sol.shapes(), &self.obstacles, self.link_radius)
                .map_err(errors::origami)?;
            let min = d.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
            out.set_item("collision", min <= 0.0)?;
            out.set_item("min_obstacle_distance_mm", min / M_PER_MM)?;
        }
        Ok(out)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(origami_geometry, m)?)?;
    m.add_function(wrap_pyfunction!(origami_final_shapes, m)?)?;
    m.add_function(wrap_pyfunction!(origami_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(origami_solve_central, m)?)?;
    m.add_function(wrap_pyfunction!(origami_enumerate, m)?)?;
    m.add_class::<ThreeTendonChain>()?;
    Ok(())
}
