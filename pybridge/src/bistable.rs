//! Thin wrappers over `reconf_bistable`: degrees, millimetres and millijoules in and out,
//! numpy arrays for curves and grids.

use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use reconf_bistable::units::{deg_to_rad, j_to_mj, m_to_mm, mj_to_j, mm_to_m, rad_to_deg};
use reconf_bistable::{
    BistableModule, EnergyLandscape, Equilibria, ModuleSpec, Tuning, calibration, feasible, inverse, phase, series,
};

use crate::errors;

/// Builds a module from an optional dict of unit-named keys (`{"l_e_mm": 21, "preset": "thesis-round"}`).
fn module_from(py: Python<'_>, module: Option<&Bound<'_, PyDict>>) -> PyResult<BistableModule> {
    let mut spec = ModuleSpec::default();
    if let Some(d) = module {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            let value: String = v.str()?.extract()?;
            spec.set(&format!("{key}={value}")).map_err(|e| errors::bistable(py, e))?;
        }
    }
    spec.build().map_err(|e| errors::bistable(py, e))
}

fn equilibria_dict<'py>(py: Python<'py>, eq: &Equilibria) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (bl, br) = eq.barriers();
    d.set_item("theta_in_deg", rad_to_deg(eq.tuning.theta_in))?;
    d.set_item("lc_mm", eq.tuning.l_c.is_finite().then(|| m_to_mm(eq.tuning.l_c)))?;
    d.set_item("class", eq.class.code())?;
    d.set_item("resting_angles_deg", eq.resting_angles().map(rad_to_deg).collect::<Vec<_>>())?;
    d.set_item("peak_deg", eq.peak().map(|p| rad_to_deg(p.theta)))?;
    d.set_item("barrier_left_mj", bl.map(j_to_mj))?;
    d.set_item("barrier_right_mj", br.map(j_to_mj))?;
    let points = PyList::empty(py);
    for p in eq.stationary() {
        let pd = PyDict::new(py);
        pd.set_item("theta_deg", rad_to_deg(p.theta))?;
        pd.set_item("energy_mj", j_to_mj(p.energy))?;
        pd.set_item("kind", format!("{:?}", p.kind).to_lowercase())?;
        points.append(pd)?;
    }
    d.set_item("stationary_points", points)?;
    Ok(d)
}

/// Forward model at one tuning: class, resting angles, peak, barriers.
#[pyfunction]
#[pyo3(signature = (theta_in_deg, lc_mm, module=None))]
pub fn forward_el<'py>(
    py: Python<'py>,
    theta_in_deg: f64,
    lc_mm: f64,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = module_from(py, module)?;
    let eq =
        reconf_bistable::solve(&m, Tuning::from_deg_mm(theta_in_deg, lc_mm)).map_err(|e| errors::bistable(py, e))?;
    equilibria_dict(py, &eq)
}

/// U (mJ), U' (mJ/rad) and U'' (mJ/rad²) at the given bending angles (deg).
#[pyfunction]
#[pyo3(signature = (theta_deg, theta_in_deg, lc_mm, module=None))]
pub fn energy_landscape<'py>(
    py: Python<'py>,
    theta_deg: PyReadonlyArray1<'py, f64>,
    theta_in_deg: f64,
    lc_mm: f64,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = module_from(py, module)?;
    let tuning = Tuning::from_deg_mm(theta_in_deg, lc_mm);
    m.tuning_box.check(tuning).map_err(|e| errors::bistable(py, e))?;
    let thetas = theta_deg.as_slice()?;
    if thetas.iter().any(|t| !t.is_finite()) {
        return Err(errors::InvalidParameterError::new_err("theta_deg must be finite"));
    }
    let land = EnergyLandscape::new(m, tuning);
    let (mut u, mut du, mut ddu) =
        (Vec::with_capacity(thetas.len()), Vec::with_capacity(thetas.len()), Vec::with_capacity(thetas.len()));
    for &t in thetas {
        let p = land.at(deg_to_rad(t));
        u.push(j_to_mj(p.energy));
        du.push(j_to_mj(p.slope));
        ddu.push(j_to_mj(p.curvature));
    }
    let d = PyDict::new(py);
    d.set_item("energy_mj", PyArray1::from_vec(py, u))?;
    d.set_item("slope_mj_per_rad", PyArray1::from_vec(py, du))?;
    d.set_item("curvature_mj_per_rad2", PyArray1::from_vec(py, ddu))?;
    Ok(d)
}

fn solutions_list<'py>(py: Python<'py>, sols: &[inverse::InverseSolution]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for s in sols {
        list.append(equilibria_dict(py, &s.equilibria)?)?;
    }
    Ok(list)
}

/// Desired resting angles (deg) -> every tuning that realises them.
#[pyfunction]
#[pyo3(signature = (theta_l_deg, theta_r_deg, module=None))]
pub fn inverse_el_angles<'py>(
    py: Python<'py>,
    theta_l_deg: f64,
    theta_r_deg: f64,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyList>> {
    let m = module_from(py, module)?;
    let sols = py
        .detach(|| inverse::for_resting_angles(&m, deg_to_rad(theta_l_deg), deg_to_rad(theta_r_deg)))
        .map_err(|e| errors::bistable(py, e))?;
    solutions_list(py, &sols)
}

/// One resting angle (deg) at a chosen cable length (mm; None: released cable) -> tuning.
#[pyfunction]
#[pyo3(signature = (theta_deg, lc_mm=None, module=None))]
pub fn inverse_el_single<'py>(
    py: Python<'py>,
    theta_deg: f64,
    lc_mm: Option<f64>,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = module_from(py, module)?;
    let l_c = lc_mm.map_or(f64::INFINITY, mm_to_m);
    let sol = inverse::for_single_angle(&m, deg_to_rad(theta_deg), l_c).map_err(|e| errors::bistable(py, e))?;
    equilibria_dict(py, &sol.equilibria)
}

/// Desired energy barriers (mJ) -> every tuning that realises them.
#[pyfunction]
#[pyo3(signature = (barrier_left_mj, barrier_right_mj, module=None))]
pub fn inverse_el_barriers<'py>(
    py: Python<'py>,
    barrier_left_mj: f64,
    barrier_right_mj: f64,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyList>> {
    let m = module_from(py, module)?;
    let sols = py
        .detach(|| inverse::for_barriers(&m, mj_to_j(barrier_left_mj), mj_to_j(barrier_right_mj)))
        .map_err(|e| errors::bistable(py, e))?;
    solutions_list(py, &sols)
}

/// Phase grid over the tuning box: `theta_in_deg` (n), `lc_mm` (m), `class_codes` (m x n, indices into `class_names`).
#[pyfunction]
#[pyo3(signature = (theta_in_steps=201, lc_steps=161, module=None))]
pub fn phase_diagram<'py>(
    py: Python<'py>,
    theta_in_steps: usize,
    lc_steps: usize,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = module_from(py, module)?;
    let grid =
        py.detach(|| phase::phase_grid(&m, theta_in_steps, lc_steps, |_| {})).map_err(|e| errors::bistable(py, e))?;
    let codes: Vec<Vec<u8>> =
        (0..grid.l_c.len()).map(|j| (0..grid.theta_in.len()).map(|i| grid.class_at(i, j) as u8).collect()).collect();
    let d = PyDict::new(py);
    d.set_item("theta_in_deg", PyArray1::from_vec(py, grid.theta_in.iter().map(|t| rad_to_deg(*t)).collect()))?;
    d.set_item("lc_mm", PyArray1::from_vec(py, grid.l_c.iter().map(|l| m_to_mm(*l)).collect()))?;
    d.set_item("class_codes", PyArray2::from_vec2(py, &codes)?)?;
    d.set_item("class_names", ["SB", "AB", "MS", "DEGENERATE", "MULTI", "NONE"])?;
    d.set_item("symmetric_threshold_lc_mm", m_to_mm(phase::symmetric_threshold_lc(&m)))?;
    Ok(d)
}

/// Feasible-region curves 1-8 (Fig. 3.7): a list of dicts with `id`, `description` and numpy
/// arrays `theta_in_deg`, `lc_mm`, `theta_l_deg`, `theta_r_deg`, `barrier_left_mj`,
/// `barrier_right_mj` (NaN where a value does not exist, e.g. theta_r on curve 7).
#[pyfunction]
#[pyo3(signature = (samples=60, module=None))]
pub fn feasible_region<'py>(
    py: Python<'py>,
    samples: usize,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyList>> {
    let m = module_from(py, module)?;
    let regions = py.detach(|| feasible::feasible_regions(&m, samples)).map_err(|e| errors::bistable(py, e))?;
    let list = PyList::empty(py);
    let col = |f: &dyn Fn(&feasible::RegionPoint) -> Option<f64>, c: &feasible::Curve| -> Vec<f64> {
        c.points.iter().map(|p| f(p).unwrap_or(f64::NAN)).collect()
    };
    for c in &regions.curves {
        let d = PyDict::new(py);
        d.set_item("id", c.id)?;
        d.set_item("description", c.description)?;
        d.set_item("theta_in_deg", PyArray1::from_vec(py, col(&|p| Some(rad_to_deg(p.tuning.theta_in)), c)))?;
        d.set_item("lc_mm", PyArray1::from_vec(py, col(&|p| Some(m_to_mm(p.tuning.l_c)), c)))?;
        d.set_item("theta_l_deg", PyArray1::from_vec(py, col(&|p| p.theta_l.map(rad_to_deg), c)))?;
        d.set_item("theta_r_deg", PyArray1::from_vec(py, col(&|p| p.theta_r.map(rad_to_deg), c)))?;
        d.set_item("barrier_left_mj", PyArray1::from_vec(py, col(&|p| p.barrier_left.map(j_to_mj), c)))?;
        d.set_item("barrier_right_mj", PyArray1::from_vec(py, col(&|p| p.barrier_right.map(j_to_mj), c)))?;
        list.append(d)?;
    }
    Ok(list)
}

/// Two modules in series, both resting `start` ("left" or "right"): which transitions first.
/// Each module is `(theta_in_deg, lc_mm)`.
#[pyfunction]
#[pyo3(signature = (module_1, module_2, start="left", module=None))]
pub fn arm_sequence<'py>(
    py: Python<'py>,
    module_1: (f64, f64),
    module_2: (f64, f64),
    start: &str,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = module_from(py, module)?;
    let well = match start {
        "left" => series::Well::Left,
        "right" => series::Well::Right,
        other => {
            return Err(errors::InvalidParameterError::new_err(format!(
                "start must be 'left' or 'right', got {other:?}"
            )));
        }
    };
    let t1 = Tuning::from_deg_mm(module_1.0, module_1.1);
    let t2 = Tuning::from_deg_mm(module_2.0, module_2.1);
    for t in [t1, t2] {
        m.tuning_box.check(t).map_err(|e| errors::bistable(py, e))?;
    }
    let seq = series::predict([(&m, t1), (&m, t2)], well).map_err(|e| errors::bistable(py, e))?;
    let d = PyDict::new(py);
    d.set_item("first_by_barrier", seq.first_by_barrier)?;
    d.set_item("first_by_moment", seq.first_by_moment)?;
    d.set_item("shapes", &seq.shapes)?;
    d.set_item("barriers_mj", seq.escapes.map(|e| j_to_mj(e.barrier)).to_vec())?;
    d.set_item("critical_moments_nmm", seq.escapes.map(|e| e.critical_moment * 1e3).to_vec())?;
    Ok(d)
}

/// Least-squares fit of `params` (module-file keys) to `observations` ("thesis-forward",
/// "thesis-inverse"): fitted values with standard deviations, residuals, chi².
#[pyfunction]
#[pyo3(signature = (params=vec!["l_e_mm".to_string(), "l_in_mm".to_string()], observations="thesis-forward", module=None))]
pub fn calibrate<'py>(
    py: Python<'py>,
    params: Vec<String>,
    observations: &str,
    module: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = module_from(py, module)?;
    let params: Vec<calibration::Param> = params
        .iter()
        .map(|k| calibration::Param::from_key(k))
        .collect::<Result<_, _>>()
        .map_err(|e| errors::bistable(py, e))?;
    let obs = match observations {
        "thesis-forward" => calibration::published::forward(),
        "thesis-inverse" => calibration::published::inverse(),
        other => {
            return Err(errors::InvalidParameterError::new_err(format!(
                "observations must be 'thesis-forward' or 'thesis-inverse', got {other:?}"
            )));
        }
    };
    let fit = py.detach(|| calibration::calibrate(&m, &params, &obs)).map_err(|e| errors::bistable(py, e))?;
    let d = PyDict::new(py);
    let fitted = PyDict::new(py);
    for p in &fit.parameters {
        fitted.set_item(p.name, (p.value, p.std_dev))?;
    }
    d.set_item("parameters", fitted)?;
    let rows = PyList::empty(py);
    for r in &fit.residuals {
        let row = PyDict::new(py);
        row.set_item("label", &r.label)?;
        row.set_item("unit", r.unit)?;
        row.set_item("observed", r.observed)?;
        row.set_item("model", r.model)?;
        row.set_item("sigma", r.sigma)?;
        row.set_item("normalized", r.normalized)?;
        rows.append(row)?;
    }
    d.set_item("residuals", rows)?;
    d.set_item("chi2", fit.chi2)?;
    d.set_item("dof", fit.dof)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(forward_el, m)?)?;
    m.add_function(wrap_pyfunction!(energy_landscape, m)?)?;
    m.add_function(wrap_pyfunction!(inverse_el_angles, m)?)?;
    m.add_function(wrap_pyfunction!(inverse_el_single, m)?)?;
    m.add_function(wrap_pyfunction!(inverse_el_barriers, m)?)?;
    m.add_function(wrap_pyfunction!(phase_diagram, m)?)?;
    m.add_function(wrap_pyfunction!(feasible_region, m)?)?;
    m.add_function(wrap_pyfunction!(arm_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    Ok(())
}
