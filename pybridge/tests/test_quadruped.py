"""``reconf/QuadrupedLocomotion-v0``: a real Gymnasium (and Stable-Baselines3) environment, the
hand walking gait walks in it, designs are checked, and a short co-optimised PPO run trains,
saves and compares itself with the hand gait (the latter needs the ``train`` extra)."""

import json
import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import reconf
from reconf.training.design import DesignDistribution
from reconf.envs import QUADRUPED_ID, QuadrupedLocomotionEnv

SHORT = {"max_steps": 12}


@pytest.fixture(scope="module")
def env():
    return QuadrupedLocomotionEnv(**SHORT)


def test_gymnasium_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(QUADRUPED_ID, **SHORT).unwrapped, skip_render_check=True)


def test_sb3_check_env_passes():
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(QuadrupedLocomotionEnv(**SHORT), warn=True)


def test_the_hand_gait_walks_and_every_term_is_reported(env):
    from reconf.training.quadruped import evaluate_gait

    long = QuadrupedLocomotionEnv(max_steps=36)
    r = evaluate_gait(long, long.hand_walk_design)
    # Two cycles of the walking sequencer's pattern (the CLI's walk reaches about 24 mm/s).
    assert r["speed_mm_s"] > 8.0, r
    assert r["falls"] == 0 and np.isfinite(r["energy_j_per_m"])
    obs, info = env.reset(seed=3, options={"design": list(env.hand_walk_design)})
    assert np.allclose(obs[-7:], env.hand_walk_design)
    assert len(obs) == len(env.observation_names) == env.observation_space.shape[0]
    obs, reward, term, trunc, info = env.step(np.ones(4))
    assert reward == pytest.approx(sum(info[f"reward_{t}"] for t in env.term_names))
    assert set(env.term_names) == {"forward", "energy", "fall", "heading"}


def test_designs_are_drawn_checked_and_reproducible(env):
    mean = env.hand_walk_design.copy()
    env.set_design(mean, np.full(7, 0.05))
    _, a = env.reset(seed=11)
    _, b = env.reset(seed=11)
    assert np.array_equal(a["design"], b["design"])
    lo, hi = env.design_bounds[:, 0], env.design_bounds[:, 1]
    assert np.all(a["design"] >= lo) and np.all(a["design"] <= hi)
    bad = mean.copy()
    bad[4] = 50.0  # mm: past the 8 mm bound
    with pytest.raises(reconf.InvalidParameterError, match="displacement_mm"):
        env.reset(options={"design": list(bad)})
    with pytest.raises(reconf.InvalidParameterError):
        env.set_design(bad, np.zeros(7))
    with pytest.raises(reconf.InvalidParameterError, match="max_step"):
        QuadrupedLocomotionEnv(max_stepz=3)
    env.reset(options={"design": list(mean)})
    with pytest.raises(reconf.InvalidParameterError):
        env.step(np.array([np.nan, 0, 0, 0]))
    env.set_design(mean, np.zeros(7))


def test_the_environment_pickles_with_its_design_distribution(env):
    env.set_design(env.hand_walk_design, np.full(7, 0.01))
    copy = pickle.loads(pickle.dumps(env))
    o1, _ = env.reset(seed=5)
    o2, _ = copy.reset(seed=5)
    assert np.array_equal(o1, o2)
    env.set_design(env.hand_walk_design, np.zeros(7))


def test_per_entry_bounds_of_the_design_distribution():
    lo, hi = np.array([0.05, 2.0, 0.6]), np.array([0.5, 8.0, 3.6])
    d = DesignDistribution.initial(3, seed=0, bounds=(lo, hi))
    assert np.all(d.mean >= lo) and np.all(d.mean <= hi)
    rng = np.random.default_rng(0)
    target = np.array([0.4, 7.0, 1.0])
    for _ in range(300):
        w = d.mean + d.std * rng.standard_normal((32, 3))
        d.update(w, -np.abs((np.clip(w, lo, hi) - target) / (hi - lo)).sum(axis=1))
    assert np.all(np.abs(d.mean - target) < 0.15 * (hi - lo)), d.mean
    again = DesignDistribution.from_json(json.loads(json.dumps(d.to_json())))
    assert np.allclose(again.bounds[0], lo) and np.allclose(again.bounds[1], hi)


def test_coopt_ppo_trains_saves_and_compares_with_the_hand_gait(tmp_path):
    pytest.importorskip("stable_baselines3")
    from reconf.training.quadruped import train

    r = train(256, str(tmp_path), design="coopt", num_envs=1, n_steps=64, batch_size=64, progress=False,
              env_kwargs={"max_steps": 16})
    for name in ("model.zip", "vecnormalize.pkl", "design.json", "result.json", "gaits.svg", "progress.csv",
                 "learned.mcap", "hand.mcap", "training.svg", "settings.json", "curve.csv"):
        assert (tmp_path / name).exists(), name
    design = json.loads((tmp_path / "design.json").read_text())
    assert len(design["mean"]) == 7 and len(design["bounds"][0]) == 7
    for key in ("learned", "hand_walk", "hand_pattern_with_learned_design"):
        assert np.isfinite(r[key]["speed_mm_s"]), key


def test_design_starts_named_on_the_command_line(env):
    from reconf.training.quadruped import design_distribution

    lo, hi = env.design_bounds[:, 0], env.design_bounds[:, 1]
    hand = design_distribution("coopt-hand", env)
    assert np.allclose(hand.mean, env.hand_walk_design) and np.allclose(hand.std, 0.1 * (hi - lo))
    assert np.all(hand.mean >= lo) and np.all(hand.mean <= hi)
    random = design_distribution("coopt", env, seed=1)
    assert not np.allclose(random.mean, env.hand_walk_design)
    assert design_distribution("hand", env) is None and design_distribution("fixed:1,2", env) is None
    with pytest.raises(ValueError, match="unknown design"):
        design_distribution("cooptt", env)


def test_a_killed_quadruped_run_resumes_from_its_checkpoint(tmp_path):
    # Checkpoints every 64 steps; killed after the first (no end files), the run goes on from it
    # with its settings, curves and clock, in the run-folder format reconf-train writes.
    pytest.importorskip("stable_baselines3")
    from reconf.training.cli import quadruped_main
    from reconf.training.quadruped import train

    run, more = tmp_path / "run", tmp_path / "more"
    train(128, str(run), design="coopt", num_envs=1, n_steps=64, batch_size=64, progress=False,
          env_kwargs={"max_steps": 8}, checkpoint_every=64)
    ck = run / "checkpoints"
    assert {p.name for p in ck.iterdir()} >= {"ppo_64_steps.zip", "ppo_vecnormalize_64_steps.pkl",
                                               "ppo_design_64_steps.json"}
    for f in (run / "model.zip", run / "vecnormalize.pkl", run / "result.json", ck / "ppo_128_steps.zip"):
        f.unlink()
    assert quadruped_main(["--steps", "64", "--resume", str(run), "--out", str(more), "--no-progress"]) == 0
    settings = json.loads((more / "settings.json").read_text())
    assert settings["resumed_from"] == {"run": str(run), "from": "checkpoints/ppo_64_steps.zip",
                                        "design": "checkpoints/ppo_design_64_steps.json", "steps": 64}
    assert settings["steps"] == 128 and settings["env_kwargs"] == {"max_steps": 8}
    assert settings["ppo"]["n_steps"] == 64 and settings["ppo"]["batch_size"] == 64
    steps = [float(r.split(",")[0]) for r in (more / "curve.csv").read_text().splitlines()[1:]]
    assert steps == [64.0, 128.0]
    result = json.loads((more / "result.json").read_text())
    assert result["train_steps"] == 128 and result["total_train_wall_s"] > result["train_wall_s"] > 0
    assert (more / "model.zip").exists() and not (more / "policy.zip").exists()


def test_a_quadruped_run_folder_with_the_old_names_still_loads(tmp_path):
    # Older runs wrote policy.zip and results.json (wall_s, no train_wall_s) and no n_epochs.
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from reconf.training.ppo import PpoSettings, Request, Session
    from reconf.training.run import ResumePoint, read_result

    old = tmp_path / "old"
    old.mkdir()
    env = QuadrupedLocomotionEnv(max_steps=8)
    PPO("MlpPolicy", env, n_steps=8, batch_size=8, device="cpu").save(old / "policy.zip")
    (old / "vecnormalize.pkl").write_bytes(b"")
    (old / "design.json").write_text(json.dumps(DesignDistribution.held(env.hand_walk_design).to_json()))
    settings = {"env_id": QUADRUPED_ID, "env_kwargs": {"max_steps": 8}, "design": "coopt", "steps": 8, "seed": 0,
                "num_envs": 1, "ppo": {"lr": [2.5e-4, 0.0], "ent_coef": [0.02, 0.001], "n_steps": 8, "batch_size": 8,
                                       "gamma": 0.99, "net_arch": [64, 64], "activation": "ReLU"}}
    (old / "settings.json").write_text(json.dumps(settings))
    (old / "results.json").write_text(json.dumps({"steps": 8, "wall_s": 12.5}))
    point = ResumePoint(old)
    assert point.describe() == {"run": str(old), "from": "policy.zip", "design": "design.json"}
    assert point.earlier_wall_s() == 12.5 and read_result(old)["steps"] == 8
    session = Session.resolve(Request(QUADRUPED_ID, 8, 0, "coopt", tmp_path / "new", 2), old, None)
    assert session.request.ppo == PpoSettings(n_steps=8, batch_size=8) and session.request.num_envs == 1
    assert PPO.load(point.model, device="cpu").observation_space == env.observation_space
    # The kept quadruped runs of the docs read the same way (they keep no policy).
    for run in sorted((Path(__file__).parents[2] / "docs" / "rl-runs").glob("quad_*")):
        saved = json.loads((run / "settings.json").read_text())
        assert saved["env_id"] == QUADRUPED_ID and read_result(run)["learned"]["speed_mm_s"] > 0
        assert PpoSettings.from_json(saved["ppo"]).n_epochs == 10
