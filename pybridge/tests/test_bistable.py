"""The bistable solver from Python: numbers, round trips, errors."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reconf


def test_forward_reproduces_the_crawler_barriers():
    r = reconf.forward_el(-30.0, 25.0)
    assert r["class"] == "AB"
    assert abs(r["barrier_left_mj"] - 22.5) < 0.06
    assert abs(r["barrier_right_mj"] - 0.7) < 0.06
    assert r["resting_angles_deg"] == sorted(r["resting_angles_deg"])


def test_monostable_has_no_peak_or_barriers():
    r = reconf.forward_el(150.0, 30.0)
    assert r["class"] == "MS"
    assert r["peak_deg"] is None and r["barrier_left_mj"] is None


def test_energy_landscape_is_numpy_and_even_when_symmetric():
    theta = np.linspace(-150.0, 150.0, 301)
    land = reconf.energy_landscape(theta, 0.0, 17.0)
    u = land["energy_mj"]
    assert isinstance(u, np.ndarray) and u.shape == theta.shape
    np.testing.assert_allclose(u, u[::-1], rtol=1e-12, atol=1e-12)
    # U' is the derivative of U
    h = 1e-4
    up = reconf.energy_landscape(theta + h, 0.0, 17.0)["energy_mj"]
    down = reconf.energy_landscape(theta - h, 0.0, 17.0)["energy_mj"]
    du = (up - down) / (2 * np.radians(h))
    np.testing.assert_allclose(du, land["slope_mj_per_rad"], rtol=0, atol=1e-5)


def test_module_overrides_use_unit_named_keys():
    a = reconf.forward_el(0.0, 20.0)
    b = reconf.forward_el(0.0, 20.0, module={"l_in_mm": 33.0})
    assert b["barrier_left_mj"] < a["barrier_left_mj"]
    with pytest.raises(reconf.InvalidParameterError):
        reconf.forward_el(0.0, 20.0, module={"no_such_key": 1})


@settings(max_examples=40, deadline=None)
@given(st.floats(-175.0, 175.0), st.floats(8.0, 40.0))
def test_inverse_of_forward_returns_the_tuning(theta_in, lc):
    r = reconf.forward_el(theta_in, lc)
    if r["class"] not in ("SB", "AB"):
        return
    left, right = r["resting_angles_deg"]
    sols = reconf.inverse_el_angles(left, right)
    assert any(abs(s["theta_in_deg"] - theta_in) < 1e-6 and abs(s["lc_mm"] - lc) < 1e-6 for s in sols)


def test_barrier_inverse_round_trip():
    sols = reconf.inverse_el_barriers(50.0, 30.0)
    assert sols
    for s in sols:
        assert abs(s["barrier_left_mj"] - 50.0) < 1e-6 and abs(s["barrier_right_mj"] - 30.0) < 1e-6


def test_single_angle_with_released_cable():
    s = reconf.inverse_el_single(-40.0)
    assert s["class"] == "MS" and s["lc_mm"] is None
    assert math.isclose(s["theta_in_deg"], -40.0 * (1.620 + 8.296) / 8.296, rel_tol=1e-12)


def test_infeasible_target_carries_the_nearest_feasible_one():
    with pytest.raises(reconf.InfeasibleError) as info:
        reconf.inverse_el_angles(10.0, 20.0)
    assert isinstance(info.value, ValueError)
    message, nearest = info.value.args
    assert "feasible region" in message
    assert nearest["theta_l_deg"] < 0 < nearest["theta_r_deg"]
    assert 8.0 <= nearest["lc_mm"] <= 40.0


@pytest.mark.parametrize(
    "call",
    [
        lambda: reconf.forward_el(float("nan"), 20.0),
        lambda: reconf.forward_el(0.0, 45.0),
        lambda: reconf.inverse_el_angles(30.0, -30.0),
        lambda: reconf.inverse_el_barriers(-1.0, 5.0),
        lambda: reconf.phase_diagram(1, 10),
        lambda: reconf.energy_landscape(np.array([0.0, np.nan]), 0.0, 20.0),
    ],
)
def test_bad_input_raises_value_errors(call):
    with pytest.raises(reconf.InvalidParameterError):
        call()


def test_phase_diagram_grid():
    d = reconf.phase_diagram(201, 161)
    codes = d["class_codes"]
    assert codes.shape == (161, 201)
    names = d["class_names"]
    sb = names.index("SB")
    cols = set(np.argwhere(codes == sb)[:, 1])
    assert cols == {100}
    np.testing.assert_array_equal(codes, codes[:, ::-1])
    assert abs(d["symmetric_threshold_lc_mm"] - 36.1) < 0.05


def test_errors_share_one_base_class():
    assert issubclass(reconf.InvalidParameterError, reconf.ReconfError)
    assert issubclass(reconf.InvalidParameterError, ValueError)
    assert issubclass(reconf.InfeasibleError, reconf.ReconfError)
    assert issubclass(reconf.InfeasibleError, ValueError)
    assert issubclass(reconf.ConvergenceError, reconf.ReconfError)
    assert issubclass(reconf.ConvergenceError, RuntimeError)
    with pytest.raises(reconf.ReconfError):
        reconf.forward_el(0.0, 99.0)
    with pytest.raises(reconf.ReconfError):
        reconf.inverse_el_angles(10.0, 20.0)


def test_feasible_region_curves():
    curves = reconf.feasible_region(30)
    assert [c["id"] for c in curves] == list(range(1, 9))
    c4 = curves[3]
    assert np.all(c4["barrier_right_mj"] < 1e-6) and np.all(c4["barrier_left_mj"] > 0)
    c6 = curves[5]
    np.testing.assert_allclose(c6["theta_l_deg"], -c6["theta_r_deg"], atol=1e-9)
    assert np.all(np.isnan(curves[6]["theta_r_deg"]))


def test_arm_sequence_c_d_e():
    seq = reconf.arm_sequence((-88.4, 13.4), (0.0, 21.2))
    assert seq["shapes"] == "C -> D -> E" and seq["first_by_barrier"] == 2
    with pytest.raises(reconf.InvalidParameterError):
        reconf.arm_sequence((-88.4, 13.4), (0.0, 21.2), start="up")


def test_calibration_from_python():
    fit = reconf.calibrate()
    le, le_sd = fit["parameters"]["l_e_mm"]
    assert abs(le - 19.98) < 0.01 and 0 < le_sd < 0.5
    assert fit["dof"] == 4 and len(fit["residuals"]) == 6


def test_stubs_match_the_native_module():
    import ast
    import pathlib

    stub = pathlib.Path(reconf.__file__).with_name("_native.pyi").read_text()
    body = ast.parse(stub).body
    # Private stub-only bases (``_Task``) type what several classes share; they do not exist at run time.
    declared = {n.name for n in body if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_")}
    constants = [n.target.id for n in body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)]
    declared |= {name for name in constants if not name.startswith("_")}
    exported = {name for name in dir(reconf._native) if not name.startswith("_")}
    assert declared == exported
