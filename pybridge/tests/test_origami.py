"""The origami solvers from Python: Table 2.1, the three-tendon model, errors."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reconf
from reconf import origami


def test_geometry_of_the_default_preset():
    g = origami.origami_geometry("CCW")
    assert np.allclose(g["vertical_mm"], 38.687, atol=1e-3)
    assert np.allclose(g["diagonal_mm"], 52.752, atol=1e-3)
    assert g["bottom_joints_mm"].shape == (3, 3)
    lit = origami.origami_geometry("CW", preset="literal")
    assert np.allclose(lit["diagonal_mm"], 48.5)


def test_final_shapes_reproduce_t_m1_and_t_m2():
    finals = origami.origami_final_shapes("CCW")
    assert len(finals) == 8
    by_soft = {tuple(f["soft"]): f for f in finals}
    t1 = by_soft[(False, False, True)]
    assert np.allclose(t1["euler_xyz_rad"], [-1.01, 0.12, 0.83], atol=0.01)
    assert np.allclose(t1["d_mm"], [-26.26, 12.16, 15.01], atol=0.1)
    t2 = by_soft[(True, False, True)]
    assert np.allclose(t2["euler_xyz_rad"], [-3.05, -1.37, -0.98], atol=0.07)
    assert np.allclose(t2["d_mm"], [-14.34, -0.82, 11.97], atol=0.2)
    assert by_soft[(False, False, False)]["end"] == "Rigid"


def test_sweep_arrays():
    s = origami.origami_sweep([True, True, True], ["CCW"], step_mm=1.0, max_mm=5.0)
    assert s["end"] == "MaxDisplacement"
    assert s["tendon_mm"].shape == (6,) and s["end_effector_mm"].shape == (6, 3)
    assert np.all(np.diff(s["energy_j"]) >= 0)
    # Collapse keeps the top plate on the axis.
    assert np.allclose(s["end_effector_mm"][:, :2], 0.0, atol=1e-6)


def test_enumerate_counts_64_for_a_pair():
    e = origami.origami_enumerate(["CW", "CCW"])
    assert e["states"].shape == (64, 2) and e["position_mm"].shape == (64, 3)
    assert np.allclose(np.linalg.norm(e["normal"], axis=1), 1.0)


def test_three_tendon_chain_slack_and_warm_start():
    chain = origami.ThreeTendonChain(["CW", "CCW", "CW"], k_tube_nm_per_rad=0.0)
    s = np.full(9, 1.0)
    r = chain.solve(s, np.array([6.0, 0.0, -1.0]))
    assert r["method"] == "separable"
    assert r["slack"] == [False, True, True]
    b = r["diagonals_mm"]
    assert b.shape == (9,) and abs(b[0::3].sum() - (3 * 52.751982 - 6.0)) < 1e-4
    sqp = chain.solve(s, np.array([6.0, 0.0, -1.0]), method="sqp")
    assert np.allclose(sqp["diagonals_mm"], b, atol=1e-6)
    assert sqp["kkt_residual"] < 1e-7
    rest = chain.solve(s, np.zeros(3))
    assert rest["energy_j"] == 0.0 and rest["slack"] == [True, True, True]


@settings(max_examples=15, deadline=None)
@given(
    st.lists(st.floats(0.4, 2.5), min_size=6, max_size=6),
    st.lists(st.floats(-3.0, 10.0), min_size=3, max_size=3),
)
def test_three_tendon_constraints_hold(stiffness, d):
    chain = origami.ThreeTendonChain(["CW", "CCW"])
    r = chain.solve(np.array(stiffness), np.array(d), warm=False)
    b = r["diagonals_mm"]
    for side in range(3):
        assert b[side::3].sum() <= 2 * 52.751982 - d[side] + 1e-6
    assert r["energy_j"] >= 0.0
    assert r["kkt_residual"] < 1e-7


def test_errors_are_value_errors():
    chain = origami.ThreeTendonChain(["CW", "CCW"])
    with pytest.raises(reconf.InvalidParameterError):
        chain.solve(np.array([1.0, 1, 1, 1, -1, 1]), np.zeros(3))
    with pytest.raises(reconf.InvalidParameterError):
        chain.solve(np.ones(5), np.zeros(3))
    with pytest.raises(reconf.InfeasibleError):
        chain.solve(np.ones(6), np.array([500.0, 0, 0]))
    with pytest.raises(reconf.InvalidParameterError):
        origami.ThreeTendonChain(["up"])
    with pytest.raises(ValueError):
        origami.origami_sweep([True, True], ["CCW"])


def test_obstacles_report_collisions():
    wall = {"kind": "plane", "point_mm": [-25.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}
    chain = origami.ThreeTendonChain(["CW", "CCW"], obstacles=[wall])
    rest = chain.solve(np.ones(6), np.zeros(3))
    assert rest["collision"] is False and rest["min_obstacle_distance_mm"] > 5.0
    bent = chain.solve(np.ones(6), np.array([30.0, 0.0, 0.0]))
    assert bent["collision"] is True
    with pytest.raises(reconf.InvalidParameterError):
        origami.ThreeTendonChain(["CW"], obstacles=[{"kind": "sphere"}])
    post = {"kind": "cylinder", "centre_mm": [-30.0, 0.0, 100.0], "radius_mm": 10.0, "half_height_mm": 30.0}
    chain = origami.ThreeTendonChain(["CW", "CCW"], obstacles=[post])
    assert chain.solve(np.ones(6), np.zeros(3))["collision"] is False
    assert chain.solve(np.ones(6), np.array([30.0, 0.0, 0.0]))["collision"] is True
    with pytest.raises(reconf.InvalidParameterError):
        origami.ThreeTendonChain(["CW"], obstacles=[{"kind": "cylinder", "centre_mm": [0.0, 0.0, 0.0]}])


def test_every_command_gets_an_answer_on_a_walk():
    # The RL environment's use: warm starts, each displacement changed by up to 3 mm per
    # step, clipped to the reach; stiffness in the thesis's 0.4-2.5 N·m/rad.
    rng = np.random.default_rng(3)
    for chirality in (["CW", "CCW"], ["CW", "CCW", "CW", "CCW", "CW"]):
        chain = origami.ThreeTendonChain(chirality)
        reach = np.array(chain.reach_mm)
        for _ in range(3):
            s = rng.uniform(0.4, 2.5, 3 * len(chirality))
            d = np.zeros(3)
            chain.reset()
            for _ in range(150):
                d = np.clip(d + rng.uniform(-3.0, 3.0, 3), 0.0, reach)
                r = chain.solve(s, d)
                assert r["kkt_residual"] < 1e-5
                achieved = r["tendon_mm_achieved"]
                for i in range(3):
                    if r["blocked"][i] is None:
                        assert achieved[i] == pytest.approx(d[i], abs=1e-9)
                    else:
                        assert r["blocked"][i] in ("facet_closed", "plate_contact", "branch_end")
                        assert achieved[i] < d[i]
                assert isinstance(r["snap"], bool)
    # The static reach itself: every facet on that side folded, no error.
    full = chain.solve(np.ones(15), reach * np.array([1.0, 0.0, 0.0]), warm=False)
    assert full["blocked"] == [None, None, None]


def test_central_tendon_stops_where_the_structure_does():
    # A slant (one soft SVJ) ends at about 5.9 mm of pull (Table 2.1's T_m1); pulling 20 mm
    # returns that shape, blocked, with a positive tension.
    r = origami.origami_solve_central([True, False, False], 20.0)
    assert r["blocked"] in ("branch_end", "facet_closed", "plate_contact")
    assert 5.0 < r["tendon_mm_achieved"] < 7.0
    assert r["tension_n"] > 0.0
    free = origami.origami_solve_central([True, False, False], 3.0)
    assert free["blocked"] is None and free["tendon_mm_achieved"] == 3.0
    with pytest.raises(reconf.InfeasibleError):
        origami.origami_solve_central([True, True, True], 500.0)


def test_sensitivities_match_finite_differences():
    chain = origami.ThreeTendonChain(["CW", "CCW"])
    s = np.array([0.7, 1.3, 2.0, 1.1, 0.5, 1.8])
    d = np.array([12.0, 6.0, 0.0])
    base = chain.solve(s, d, warm=False)
    sens = chain.sensitivity()
    j = sens["d_end_effector_mm"]
    assert j.shape == (3, 9) and sens["d_diagonals_mm"].shape == (6, 9)
    assert sens["d_plate_rotations_rad"].shape == (2, 3, 9)
    assert sens["taut"] == [True, True, False]
    h = 1e-4
    for p in range(9):
        sp, dp, sm, dm = s.copy(), d.copy(), s.copy(), d.copy()
        if p < 6:
            sp[p] += h
            sm[p] -= h
        else:
            if d[p - 6] == 0.0:
                continue
            dp[p - 6] += h
            dm[p - 6] -= h
        chain.solve(s, d, warm=False)
        plus = chain.solve(sp, dp)["end_effector_mm"]
        chain.solve(s, d, warm=False)
        minus = chain.solve(sm, dm)["end_effector_mm"]
        fd = (plus - minus) / (2 * h)
        assert np.allclose(fd, j[:, p], atol=1e-3 * max(1.0, np.abs(j[:, p]).max())), (p, fd, j[:, p])
    assert np.allclose(base["end_effector_mm"], chain.solve(s, d, warm=False)["end_effector_mm"])


def test_closest_reach_finds_the_thesis_goal():
    chain = origami.ThreeTendonChain(["CW", "CCW", "CW", "CCW", "CW"])
    design = chain.closest_reach([-50.0, 0.0, 50.0])
    assert design["error_mm"] < 0.1
    assert np.all((design["stiffness"] >= 0.4) & (design["stiffness"] <= 2.5))
    again = chain.solve(design["stiffness"], design["tendon_mm"], warm=False)
    assert np.allclose(again["end_effector_mm"], [-50.0, 0.0, 50.0], atol=0.1)
    assert chain.sensitivity()["d_end_effector_mm"].shape == (3, 18)


def test_design_reach_returns_a_checked_design_and_path():
    import reconf.origami as o

    chain = o.ThreeTendonChain(["CW", "CCW"])
    r = chain.design_reach([-50.0, 0.0, 70.0], path=4)
    assert r["converged"] and r["error_mm"] < 0.05
    assert r["path_mm"].shape == (4, 3) and np.allclose(r["path_mm"][0], 0.0)
    assert np.allclose(r["path_mm"][-1], r["tendon_mm"])
    assert np.all((r["stiffness"] >= 0.4) & (r["stiffness"] <= 2.5))
    again = chain.solve(r["stiffness"], r["tendon_mm"], warm=False)
    assert np.linalg.norm(again["end_effector_mm"] - [-50.0, 0.0, 70.0]) < 0.05
    with pytest.raises(reconf.InfeasibleError) as e:
        chain.design_reach([0.0, 0.0, 200.0], starts=2)
    assert abs(e.value.args[1]["end_effector_mm"][2] - 101.0) < 1.0
    with pytest.raises(reconf.InvalidParameterError, match="objective"):
        chain.design_reach([0.0, 0.0, 90.0], objective="speed")
