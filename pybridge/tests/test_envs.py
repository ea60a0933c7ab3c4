"""The Gymnasium environments: the checkers, the spaces and tables, reward terms, termination,
seeding, the vector environments (reach and locomotion) against single environments, options,
pickling and the errors the cores raise."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import reconf
from reconf.constants import DESIGN_STIFFNESS_RANGE
from reconf.envs import (
    KINEMATIC_ID,
    PHYSICS_ID,
    QUADRUPED_ID,
    OrigamiReachKinematicEnv,
    OrigamiReachPhysicsEnv,
    QuadrupedLocomotionEnv,
    RecordMcap,
    ReconfVectorEnv,
)

IDS = [KINEMATIC_ID, PHYSICS_ID]


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_checker_passes(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_checker_passes(env_id):
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(gym.make(env_id).unwrapped, warn=True)


def test_registered_on_import_with_the_documented_tables():
    assert reconf.envs.KINEMATIC_ID in gym.registry and PHYSICS_ID in gym.registry
    k = gym.make(KINEMATIC_ID).unwrapped
    assert isinstance(k, OrigamiReachKinematicEnv)
    assert k.observation_space.shape == (39,)
    assert k.observation_names[:3] == [f"tendon_{i}_displacement_mm" for i in (1, 2, 3)]
    assert k.observation_names[-3:] == ["goal_x_mm", "goal_y_mm", "goal_z_mm"]
    p = gym.make(PHYSICS_ID).unwrapped
    assert isinstance(p, OrigamiReachPhysicsEnv)
    assert p.observation_space.shape == (21,)
    assert p.observation_names[9:12] == ["top_plate_m1_roll_rad", "top_plate_m1_pitch_rad", "top_plate_m1_yaw_rad"]
    assert gym.make(PHYSICS_ID, modules=4).observation_space.shape == (33,)
    assert gym.make(KINEMATIC_ID, modules=3).observation_space.shape == (27,)
    assert np.allclose(p.nominal_goal_mm, [-50, 0, 70])


def test_reward_terms_sum_to_the_reward_and_are_named():
    for env_id, terms in [(KINEMATIC_ID, ["collision", "success", "distance"]),
                          (PHYSICS_ID, ["distance", "proximity", "velocity", "success", "time"])]:
        env = gym.make(env_id).unwrapped
        env.reset(seed=0)
        env.action_space.seed(0)  # seeded actions: the same steps every run
        for _ in range(5):
            _, r, term, trunc, info = env.step(env.action_space.sample())
            got = [info[f"reward_{t}"] for t in terms]
            assert r == pytest.approx(sum(got), abs=1e-12)
            assert not trunc
            if term:  # a collision may end the episode early: nothing to step after it
                break


def test_unknown_settings_and_bad_options_are_refused():
    with pytest.raises(reconf.InvalidParameterError, match="paylod"):
        gym.make(PHYSICS_ID, paylod=True)
    env = gym.make(PHYSICS_ID).unwrapped
    with pytest.raises(reconf.InvalidParameterError, match=r"stiffness\[1\]"):
        env.reset(options={"stiffness": [1.0, 9.0, 1, 1, 1, 1]})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"stifness": [1.0] * 6})
    with pytest.raises(RuntimeError, match="reset"):
        gym.make(KINEMATIC_ID).unwrapped.step(np.zeros(3))


def test_design_per_episode_is_in_the_observation():
    env = gym.make(PHYSICS_ID).unwrapped
    s = np.array([0.5, 0.6, 0.7, 2.5, 2.4, 2.3])
    obs, info = env.reset(seed=1, options={"stiffness": s})
    assert np.allclose(obs[15:], s, atol=1e-6)
    assert np.allclose(info["stiffness"], s)
    env.set_design(np.full(6, 1.5), np.full(6, 0.3))
    obs, info = env.reset(seed=2)
    assert not np.allclose(info["stiffness"], 1.5)
    lo, hi = DESIGN_STIFFNESS_RANGE
    assert np.all((info["stiffness"] >= lo) & (info["stiffness"] <= hi))
    obs2, info2 = env.reset(seed=2)
    assert np.array_equal(obs, obs2) and np.array_equal(info["stiffness"], info2["stiffness"])


def test_goal_ball_and_terminated_apart_from_truncated():
    env = gym.make(PHYSICS_ID, goal_radius_mm=8.0, max_steps=3).unwrapped
    goals = []
    for k in range(20):
        _, info = env.reset(seed=k)
        goals.append(info["goal_mm"])
    off = np.linalg.norm(np.array(goals) - [-50, 0, 70], axis=1)
    assert off.max() <= 8.0 and off.std() > 0.5
    for _ in range(3):
        _, _, term, trunc, _ = env.step(np.zeros(3))
    assert trunc and not term


def test_a_blocked_collision_keeps_the_arm_where_it_was():
    env = gym.make(KINEMATIC_ID, block_on_collision=True).unwrapped
    obs, _ = env.reset(seed=0)
    hits = 0
    for _ in range(150):
        before = obs
        obs, r, term, trunc, info = env.step(np.ones(3))
        assert not term
        if info["collision"]:
            hits += 1
            assert np.array_equal(obs, before) and info["reward_collision"] == -10.0
            assert not info["is_success"]
        if trunc:
            break
    assert trunc and hits > 0


def _vector_and_singles_agree(vec, singles, design, seed, steps, action_seed, on_step=None, on_end=None):
    """Steps a vector env and single envs with the same design, seeds and actions, checking
    every step and every episode end alike; returns the reset observations and the ends."""
    vec.unwrapped.set_design(*design)
    for e in singles:
        e.set_design(*design)
    first, _ = vec.reset(seed=seed)
    assert np.array_equal(first, np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]))
    rng = np.random.default_rng(action_seed)
    ends = 0
    for _ in range(steps):
        a = rng.uniform(-1, 1, (len(singles), vec.single_action_space.shape[0])).astype(np.float32)
        vobs, vr, vterm, vtrunc, vinfo = vec.step(a)
        for i, e in enumerate(singles):
            o, r, term, trunc, info = e.step(a[i])
            assert r == vr[i] and term == vterm[i] and trunc == vtrunc[i]
            if on_step is not None:
                on_step(e, i, info, vinfo)
            if term or trunc:
                ends += 1
                assert vinfo["_final_obs"][i]
                assert np.array_equal(vinfo["final_obs"][i], o)
                assert vinfo["episode"]["r"][i] == pytest.approx(info["episode_record"]["r"])
                if on_end is not None:
                    on_end(i, info, vinfo)
                o, _ = e.reset()
            assert np.array_equal(vobs[i], o)
    return first, ends


def test_vector_env_agrees_with_single_envs_step_for_step():
    n, seed = 3, 11
    kw = {"goal_radius_mm": 6.0, "max_steps": 15}
    vec = gym.make_vec(KINEMATIC_ID, num_envs=n, **kw)
    assert isinstance(vec, ReconfVectorEnv)
    singles = [gym.make(KINEMATIC_ID, **kw).unwrapped for _ in range(n)]
    design = (np.full(15, 1.2), np.full(15, 0.3))
    _, ends = _vector_and_singles_agree(vec, singles, design, seed, steps=40, action_seed=0)
    assert ends >= 2 * n


def test_sb3_vec_env_matches_the_gymnasium_face():
    pytest.importorskip("stable_baselines3")
    from reconf.envs.sb3 import make_sb3_vec_env

    n = 2
    sb = make_sb3_vec_env(PHYSICS_ID, n, max_steps=4)
    gv = gym.make_vec(PHYSICS_ID, num_envs=n, max_steps=4)
    sb.seed(5)
    o1 = sb.reset()
    o2, _ = gv.reset(seed=5)
    assert np.array_equal(o1, o2)
    for k in range(4):
        a = np.full((n, 3), 0.5, dtype=np.float32)
        o1, r1, d1, infos = sb.step(a)
        o2, r2, te, tr, _ = gv.step(a)
        assert np.array_equal(o1, o2) and np.allclose(r1, r2) and np.array_equal(d1, te | tr)
    assert all(i["TimeLimit.truncated"] and "terminal_observation" in i and "design_raw" in i for i in infos)
    assert sb.env_method("design")[0]["mean"].shape == (6,)


def test_pickling_keeps_settings_and_design():
    env = gym.make(PHYSICS_ID, payload=True, goal_radius_mm=8.0).unwrapped
    env.set_design(np.full(6, 1.1), np.full(6, 0.2))
    clone = pickle.loads(pickle.dumps(env))
    assert clone.settings == {"payload": True, "goal_radius_mm": 8.0}
    assert np.allclose(clone.design()["mean"], 1.1) and np.allclose(clone.design()["std"], 0.2)
    a, _ = env.reset(seed=4)
    b, _ = clone.reset(seed=4)
    assert np.array_equal(a, b)


def test_payload_loads_the_slanted_arm():
    # Straight, the payload cannot buckle the locked diagonals (that takes 4k/b_ini, about
    # 67 N, against its 2 N); slanted, its moment bends the arm further out and down.
    tracks = []
    for payload in (False, True):
        env = gym.make(PHYSICS_ID, payload=payload).unwrapped
        obs, _ = env.reset(seed=0)
        assert abs(obs[5] - 101.0) < 0.05
        for _ in range(25):
            obs, *_ = env.step(np.array([-1.0, -0.3, 0.0]))  # shorter desired lengths: pull
        tracks.append(obs[3:6].copy())
    free, loaded = tracks
    assert free[0] < -10.0
    assert np.linalg.norm(loaded - free) > 0.2 and loaded[0] < free[0] and loaded[2] < free[2]


def test_unseeded_resets_continue_the_seeded_stream():
    pytest.importorskip("stable_baselines3")
    from reconf.envs.sb3 import make_sb3_vec_env

    runs = []
    for _ in range(2):
        v = make_sb3_vec_env(PHYSICS_ID, 2, goal_radius_mm=8.0)
        v.set_design(np.full(6, 1.5), np.full(6, 0.4))
        v.seed(9)
        first = v.reset()
        second = v.reset()  # no seed: continues each environment's stream
        runs.append((first, second))
        assert not np.array_equal(first, second)
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_locomotion_vector_env_agrees_with_single_envs_step_for_step():
    n, seed, kw = 2, 21, {"max_steps": 3}
    vec = gym.make_vec(QUADRUPED_ID, num_envs=n, **kw)
    assert isinstance(vec, ReconfVectorEnv) and vec.single_action_space.shape == (4,)
    singles = [QuadrupedLocomotionEnv(**kw) for _ in range(n)]
    lo, hi = singles[0].design_bounds.T
    design = (singles[0].hand_walk_design, 0.2 * (hi - lo))

    def on_step(e, i, info, vinfo):
        assert info["forward_mm"] == vinfo["forward_mm"][i] and info["fallen"] == vinfo["fallen"][i]
        for t in e.term_names:
            assert info[f"reward_{t}"] == vinfo[f"reward_{t}"][i]

    def on_end(i, info, vinfo):
        record = info["episode_record"]
        assert vinfo["episode"]["l"][i] == record["l"]
        assert np.array_equal(vinfo["episode"]["design"][i], record["design"])
        assert np.array_equal(vinfo["episode"]["design_raw"][i], info["design_raw"])
        assert info["is_success"] == vinfo["episode"]["is_success"][i]

    first, ends = _vector_and_singles_agree(vec, singles, design, seed, steps=5, action_seed=1, on_step=on_step,
                                            on_end=on_end)
    assert not np.array_equal(first[0][-7:], first[1][-7:]), "each environment draws its own design"
    assert ends == n
    vec.close()


def test_locomotion_sb3_vec_env_reports_what_the_co_optimisation_reads():
    pytest.importorskip("stable_baselines3")
    from reconf.envs.sb3 import make_sb3_vec_env

    sb = make_sb3_vec_env(QUADRUPED_ID, 1, max_steps=2)
    sb.seed(3)
    sb.reset()
    for _ in range(2):
        _, _, done, infos = sb.step(np.zeros((1, 4), dtype=np.float32))
    info = infos[0]
    assert done[0] and info["TimeLimit.truncated"] and info["is_success"]
    assert info["episode"]["l"] == 2 and info["design_raw"].shape == (7,) and np.all(info["goal_mm"] == 0)
    assert sb.env_method("design")[0]["mean"].shape == (7,)


def test_rust_errors_reach_python_as_reconf_errors():
    assert issubclass(reconf.SimulationError, reconf.ReconfError) and issubclass(reconf.SimulationError, RuntimeError)
    assert issubclass(reconf.StateError, reconf.ReconfError) and issubclass(reconf.StateError, RuntimeError)
    assert issubclass(reconf.RecordingError, reconf.ReconfError) and issubclass(reconf.RecordingError, OSError)
    # The robot refuses its settings (RobotError::Invalid) as a bad parameter.
    with pytest.raises(reconf.InvalidParameterError, match="max_steps"):
        QuadrupedLocomotionEnv(max_steps=0)
    with pytest.raises(reconf.InvalidParameterError, match="fall_tilt_deg"):
        QuadrupedLocomotionEnv(fall_tilt_deg=95.0)
    with pytest.raises(reconf.InvalidParameterError):
        QuadrupedLocomotionEnv(robot_toml="[legs]\nsoft_stiffness_nm_per_rad = 9\n")
    env = QuadrupedLocomotionEnv(max_steps=2)
    with pytest.raises(reconf.StateError, match="reset"):
        env.step(np.zeros(4))
    with pytest.raises(reconf.InvalidParameterError, match="no goal"):
        env.reset(options={"goal_mm": [0, 0, 1]})
    with pytest.raises(reconf.InvalidParameterError, match="no goal"):
        env.set_design(env.hand_walk_design, np.zeros(7), np.ones((7, 3)))
    # The quadruped records itself; RecordMcap records the reach environments.
    with pytest.raises(reconf.InvalidParameterError, match="start_recording"):
        RecordMcap(env, "never.mcap")
    with pytest.raises(reconf.InvalidParameterError, match="robot"):
        gym.make(KINEMATIC_ID).unwrapped._core.pose()

