"""The training integrations cannot silently break: the design distribution's update, a short
PPO + co-optimisation run through ``reconf-train`` and its evaluation, and a two-trial Ray Tune
sweep (needs the ``train`` extra, which the test command installs)."""

import json
from pathlib import Path

import numpy as np
import pytest

from reconf.training.design import DesignDistribution


def test_score_function_update_moves_the_design_towards_higher_returns():
    rng = np.random.default_rng(0)
    d = DesignDistribution.initial(4, seed=1)
    target = np.array([0.5, 2.4, 1.0, 2.0])
    start = np.abs(d.mean - target).sum()
    for _ in range(200):
        w = d.mean + d.std * rng.standard_normal((32, 4))
        r = -np.abs(np.clip(w, 0.4, 2.5) - target).sum(axis=1)
        d.update(w, r)
    assert np.abs(d.mean - target).sum() < 0.25 * start
    assert np.all(d.std < 0.3) and np.all(d.std >= d.min_std)


def test_goal_conditioned_update_learns_the_goal_dependence():
    rng = np.random.default_rng(1)
    d = DesignDistribution.initial(2, seed=2, goal_conditioned=True)
    for _ in range(400):
        x = rng.uniform(-1, 1, (32, 3))
        mu = d.mean + x @ d.goal_gain.T
        w = mu + d.std * rng.standard_normal((32, 2))
        best = np.stack([1.4 + 0.5 * x[:, 0], 1.4 - 0.5 * x[:, 2]], axis=1)
        d.update(w, -np.abs(w - best).sum(axis=1), x)
    assert d.goal_gain[0, 0] == pytest.approx(0.5, abs=0.15)
    assert d.goal_gain[1, 2] == pytest.approx(-0.5, abs=0.15)


def test_ppo_with_coopt_trains_saves_and_evaluates(tmp_path):
    pytest.importorskip("stable_baselines3")
    from reconf.training.cli import eval_main, main

    out = tmp_path / "run"
    rc = main(["reconf/OrigamiReachPhysics-v0", "--steps", "3000", "--num-envs", "4", "--n-steps", "128",
               "--batch-size", "128", "--design", "coopt", "--out", str(out), "--no-progress", "--eval-episodes", "2",
               "--env", "max_steps=40"])
    assert rc == 0
    for f in ("model.zip", "vecnormalize.pkl", "design.json", "settings.json", "progress.csv", "result.json", "curve.csv"):
        assert (out / f).exists(), f
    design = json.loads((out / "design.json").read_text())
    assert len(design["mean"]) == 6 and all(0.4 <= m <= 2.5 for m in design["mean"])
    rows = (out / "progress.csv").read_text().splitlines()
    assert "design/std_mean" in rows[0] and len(rows) >= 3
    assert eval_main([str(out), "--episodes", "2", "--csv", str(out / "eval.csv"), "--plot", str(out / "eval.svg"),
                      "--record", str(out / "eval.mcap")]) == 0
    assert (out / "eval.svg").read_text().lstrip().startswith("<?xml")
    csv_rows = (out / "eval.csv").read_text().splitlines()
    assert len(csv_rows) > 2
    from mcap.reader import make_reader

    with open(out / "eval.mcap", "rb") as f:
        reader = make_reader(f)
        steps = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/env/step"])]
        episodes = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/env/episode"])]
    # Both evaluated episodes and every step of them (the CSV has one row per step).
    assert [e["episode"] for e in episodes] == [1, 2] and len(steps) == len(csv_rows) - 1


def test_fixed_design_kinematic_run(tmp_path):
    pytest.importorskip("stable_baselines3")
    from reconf.training.cli import main

    out = tmp_path / "fixed"
    assert main(["reconf/OrigamiReachKinematic-v0", "--steps", "2048", "--num-envs", "4", "--n-steps", "128",
                 "--batch-size", "128", "--design", "fixed:1.0", "--out", str(out), "--no-progress",
                 "--eval-episodes", "1"]) == 0
    assert json.loads((out / "design.json").read_text())["mean"] == [1.0] * 15
    with pytest.raises(SystemExit, match="within"):
        main(["reconf/OrigamiReachKinematic-v0", "--design", "fixed:9", "--out", str(out), "--steps", "10"])


def test_two_trial_ray_sweep(tmp_path):
    pytest.importorskip("ray.tune")
    from reconf.training.sweep import sweep

    rows = sweep("reconf/OrigamiReachPhysics-v0", [1, 2], ["coopt"], steps=1024, out=str(tmp_path / "sweep"),
                 address=None, cpus_per_trial=1, env_kwargs={"max_steps": 30}, num_envs=2)
    assert len(rows) == 2 and all("error" not in r for r in rows), rows
    table = (tmp_path / "sweep" / "sweep.csv").read_text().splitlines()
    assert len(table) == 3 and table[0].startswith("seed,design,success_rate")


def test_curve_rows_are_on_disk_as_they_come(tmp_path):
    # A training killed part-way (SIGKILL, a machine shut down) keeps its curves up to the last
    # row: each row is flushed when it is added, not when the run ends.
    from reconf.training.run import CurveFile

    path = tmp_path / "eval_curve.csv"
    curve = CurveFile(path, ["steps", "final_error_mm"])
    assert path.read_text().splitlines() == ["steps,final_error_mm"]
    curve.add({"steps": 100.0, "final_error_mm": 204.8})
    curve.add({"steps": 200.0, "final_error_mm": 164.6})
    assert path.read_text().splitlines()[1:] == ["100.0,204.8", "200.0,164.6"]
    assert [r["steps"] for r in curve.rows] == [100.0, 200.0] and curve.rows[-1]["final_error_mm"] == 164.6
    curve.close()


# A training of a few rollouts (the tests check the bookkeeping, not the learning).
SMALL_RUN = ["--num-envs", "4", "--n-steps", "64", "--batch-size", "128", "--no-progress", "--eval-episodes", "1"]


def small_coopt_run(out, steps: int, common: list[str]) -> int:
    from reconf.training.cli import main

    return main(["reconf/OrigamiReachKinematic-v0", "--steps", str(steps), "--design", "coopt", "--env", "max_steps=30",
                 "--out", str(out), *common])


def test_a_run_resumes_where_it_stopped(tmp_path):
    pytest.importorskip("stable_baselines3")
    from reconf.training.cli import main

    first, second = tmp_path / "first", tmp_path / "second"
    common = [*SMALL_RUN, "--eval-every", "1000"]
    assert small_coopt_run(first, 2048, common) == 0
    done = json.loads((first / "result.json").read_text())["train_steps"]
    assert main(["reconf/OrigamiReachKinematic-v0", "--steps", "2048", "--resume", str(first), "--out", str(second),
                 *common]) == 0
    settings = json.loads((second / "settings.json").read_text())
    assert settings["resumed_from"] == {"run": str(first), "from": "model.zip", "design": "design.json", "steps": done}
    assert settings["env_kwargs"] == {"max_steps": 30} and settings["design"] == "coopt"
    result = json.loads((second / "result.json").read_text())
    assert result["train_steps"] >= done + 2048
    earlier_wall = json.loads((first / "result.json").read_text())["train_wall_s"]
    assert result["total_train_wall_s"] == pytest.approx(earlier_wall + result["train_wall_s"])
    # The curves hold the first run's rows, then the resumed run's, steps increasing.
    evals = [float(r.split(",")[0]) for r in (second / "eval_curve.csv").read_text().splitlines()[1:]]
    first_evals = (first / "eval_curve.csv").read_text().splitlines()[1:]
    assert len(evals) > len(first_evals) and evals == sorted(evals)
    walls = [float(r.split(",")[3]) for r in (second / "eval_curve.csv").read_text().splitlines()[1:]]
    assert walls == sorted(walls)  # the resumed rows' clock goes on from the first run's
    # The learning-rate schedule goes on from the first run's progress.
    rows = (second / "progress.csv").read_text().splitlines()
    header = rows[0].split(",")
    # At the first update the overall progress is past half (a fresh schedule would be near 2.5e-4).
    lrs = [dict(zip(header, r.split(",")))["train/learning_rate"] for r in rows[1:]]
    first_lr = float(next(v for v in lrs if v))
    assert 0.0 < first_lr <= 2.5e-4 * 0.5
    # Environment keywords or a design beside --resume are refused: the run's own are used.
    with pytest.raises(SystemExit):
        main(["reconf/OrigamiReachKinematic-v0", "--resume", str(first), "--design", "fixed:1.0", "--out",
              str(tmp_path / "x")])
    with pytest.raises(SystemExit, match="not a reconf-train output folder"):
        main(["reconf/OrigamiReachKinematic-v0", "--resume", str(tmp_path / "nothing"), "--out", str(tmp_path / "y")])


def test_a_run_starts_from_another_for_a_curriculum(tmp_path):
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import PPO

    from reconf.training.cli import main
    from reconf.training.reach import train

    first, second = tmp_path / "one_wall", tmp_path / "two_walls"
    common = [*SMALL_RUN, "--eval-every", "0"]
    assert small_coopt_run(first, 1024, common) == 0
    # Zero steps of the second stage: what it saves is what it started from.
    train("reconf/OrigamiReachKinematic-v0", 0, 1, "coopt", second, num_envs=4, n_steps=64, batch_size=128,
          env_kwargs={"max_steps": 30, "obstacle_2": True}, eval_every=0, eval_episodes=1, progress=False,
          init_from=first)
    settings = json.loads((second / "settings.json").read_text())
    assert settings["initialised_from"] == {"run": str(first), "from": "model.zip", "design": "design.json"}
    assert settings["env_kwargs"] == {"max_steps": 30, "obstacle_2": True} and "resumed_from" not in settings
    a, b = (PPO.load(str(r / "model.zip"), device="cpu").policy.state_dict() for r in (first, second))
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert json.loads((second / "design.json").read_text()) == json.loads((first / "design.json").read_text())
    # A new run of it: fresh schedules (the first update near the initial learning rate) and curves.
    third = tmp_path / "three"
    assert main(["reconf/OrigamiReachKinematic-v0", "--steps", "1024", "--init-from", str(first), "--design", "coopt",
                 "--env", "max_steps=30", "--env", "obstacle_2=true", "--out", str(third), *common]) == 0
    rows = (third / "progress.csv").read_text().splitlines()
    header = rows[0].split(",")
    lrs = [float(v) for v in (dict(zip(header, r.split(",")))["train/learning_rate"] for r in rows[1:]) if v]
    assert lrs[0] > 2.5e-4 * 0.5
    assert json.loads((third / "result.json").read_text())["train_steps"] >= 1024
    # Another kind of design starts its own distribution; another arm or env id is refused.
    fixed = tmp_path / "fixed"
    assert main(["reconf/OrigamiReachKinematic-v0", "--steps", "256", "--design", "fixed:1.0", "--env", "max_steps=30",
                 "--out", str(fixed), *common]) == 0
    train("reconf/OrigamiReachKinematic-v0", 0, 3, "coopt", tmp_path / "from_fixed", num_envs=4, n_steps=64,
          batch_size=128, env_kwargs={"max_steps": 30}, eval_every=0, eval_episodes=1, progress=False, init_from=fixed)
    d = json.loads((tmp_path / "from_fixed" / "design.json").read_text())
    assert not all(m == 1.0 for m in d["mean"])
    with pytest.raises(SystemExit, match="observations do not fit"):
        main(["reconf/OrigamiReachKinematic-v0", "--init-from", str(first), "--env", "modules=3", "--out",
              str(tmp_path / "x"), *common])
    with pytest.raises(SystemExit, match="trained reconf/OrigamiReachKinematic-v0, not reconf/OrigamiReachPhysics-v0"):
        main(["reconf/OrigamiReachPhysics-v0", "--init-from", str(first), "--out", str(tmp_path / "y"), *common])
    with pytest.raises(SystemExit, match="give one of them"):
        main(["reconf/OrigamiReachKinematic-v0", "--init-from", str(first), "--resume", str(first), "--out",
              str(tmp_path / "z"), *common])


def test_a_killed_run_resumes_from_its_checkpoint(tmp_path):
    pytest.importorskip("stable_baselines3")
    from reconf.training.cli import main

    run, more = tmp_path / "run", tmp_path / "more"
    common = [*SMALL_RUN, "--eval-every", "512", "--checkpoint-every", "1024"]
    assert small_coopt_run(run, 2048, common) == 0
    ck = run / "checkpoints"
    assert {p.name for p in ck.iterdir()} >= {"ppo_1024_steps.zip", "ppo_vecnormalize_1024_steps.pkl",
                                               "ppo_design_1024_steps.json"}
    # As a run killed after its checkpoint at 1024 steps leaves it: no end files, later rows in the curves.
    for f in ("model.zip", "vecnormalize.pkl", "result.json", "ppo_2048_steps.zip"):
        (run / f if f != "ppo_2048_steps.zip" else ck / f).unlink()
    assert main(["reconf/OrigamiReachKinematic-v0", "--steps", "1024", "--resume", str(run), "--out", str(more),
                 *common]) == 0
    settings = json.loads((more / "settings.json").read_text())
    assert settings["resumed_from"] == {"run": str(run), "from": "checkpoints/ppo_1024_steps.zip",
                                        "design": "checkpoints/ppo_design_1024_steps.json", "steps": 1024}
    assert settings["steps"] == 2048
    # The curves go on from the checkpoint: the killed run's rows after it are left out.
    evals = [float(r.split(",")[0]) for r in (more / "eval_curve.csv").read_text().splitlines()[1:]]
    assert evals == sorted(evals) and evals.count(1024.0) <= 1 and 1536.0 in evals
    assert [s for s in evals if s <= 1024] == [512.0, 1024.0]
    steps = [float(r.split(",")[0]) for r in (more / "curve.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps) and len(steps) == len(set(steps))
    result = json.loads((more / "result.json").read_text())
    assert result["train_steps"] >= 2048 and result["total_train_wall_s"] > result["train_wall_s"]
    # A checkpoint named goes on from that one; a name that is not one is refused.
    assert main(["reconf/OrigamiReachKinematic-v0", "--steps", "256", "--resume", str(ck / "ppo_1024_steps.zip"),
                 "--out", str(tmp_path / "again"), *common]) == 0
    (ck / "ppo_best.zip").write_bytes(b"")
    with pytest.raises(SystemExit, match="not a checkpoint"):
        main(["reconf/OrigamiReachKinematic-v0", "--resume", str(ck / "ppo_best.zip"), "--out", str(tmp_path / "z")])


KINEMATIC, QUADRUPED = "reconf/OrigamiReachKinematic-v0", "reconf/QuadrupedLocomotion-v0"
DOCS_RUNS = Path(__file__).parents[2] / "docs" / "rl-runs"


def fake_run(folder, env_id):
    """A run folder's files (empty: the refusals come before anything is loaded)."""
    folder.mkdir()
    (folder / "settings.json").write_text(json.dumps({"env_id": env_id, "design": "coopt"}))
    for name in ("model.zip", "vecnormalize.pkl", "design.json"):
        (folder / name).write_bytes(b"")
    return folder


@pytest.mark.parametrize("prog", ["reconf-train", "reconf-train-quadruped"])
def test_both_trainers_refuse_bad_input_alike(prog, tmp_path, capsys):
    # Same checks, same message, same exit status (2: invalid input), nothing written.
    pytest.importorskip("stable_baselines3")
    from reconf.training import cli

    if prog == "reconf-train":
        env_id, other = KINEMATIC, QUADRUPED

        def run(args):
            return cli.main([KINEMATIC, *args])
    else:
        env_id, other, run = QUADRUPED, KINEMATIC, cli.quadruped_main
    new = str(tmp_path / "new")
    foreign = str(fake_run(tmp_path / "foreign", other))
    cases = [
        (["--steps", "-3", "--out", new], "argument --steps: must be >= 0, got -3"),
        (["--num-envs", "0", "--out", new], "argument --num-envs: must be >= 1, got 0"),
        (["--resume", str(tmp_path / "nothing"), "--out", new], "not a reconf-train output folder"),
        (["--resume", foreign, "--out", new], f"that run trained {other}, not {env_id}"),
        (["--resume", foreign, "--design", "coopt", "--out", new], "--resume takes the environment keywords"),
        (["--resume", foreign, "--init-from", foreign, "--out", new], "give one of them"),
        (["--design", "cooptt", "--out", new], "--design must be coopt"),
    ]
    for args, message in cases:
        with pytest.raises(SystemExit) as refused:
            run(args)
        err = capsys.readouterr().err
        assert refused.value.code == 2 and f"{prog}: error: " in err and message in err, (args, err)
    assert not (tmp_path / "new").exists()


def test_reconf_train_help_names_the_sweep_and_the_quadruped_trainer(capsys):
    from reconf.training.cli import main

    with pytest.raises(SystemExit) as done:
        main(["--help"])
    out = capsys.readouterr().out
    assert done.value.code == 0 and "sweep ENV_ID" in out and "reconf-train-quadruped" in out


def test_the_kept_runs_still_load(tmp_path, capsys):
    # docs/rl-runs: every folder's settings and design read back; the one with its policy
    # replays with reconf-eval and starts a resumed run and a curriculum stage.
    pytest.importorskip("stable_baselines3")
    from reconf.training.cli import eval_main
    from reconf.training.ppo import PpoSettings
    from reconf.training.reach import train

    for run in sorted(DOCS_RUNS.iterdir()):
        PpoSettings.from_json(json.loads((run / "settings.json").read_text())["ppo"])
        if (run / "design.json").exists():
            DesignDistribution.from_json(json.loads((run / "design.json").read_text()))
    kept = DOCS_RUNS / "kin1_coopt_2m_fast"
    assert eval_main([str(kept), "--episodes", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 1
    for flag, key in (("resume", "resumed_from"), ("init_from", "initialised_from")):
        train(KINEMATIC, 0, 1, "coopt", tmp_path / flag, num_envs=2, eval_every=0, eval_episodes=1, progress=False,
              **{flag: kept})
        assert json.loads((tmp_path / flag / "settings.json").read_text())[key]["from"] == "model.zip"
    # Without their policy the others are refused by name, not with a traceback.
    for run in (DOCS_RUNS / "kin1_coopt", DOCS_RUNS / "quad_straight_coopt_hand"):
        with pytest.raises(SystemExit, match="not a reconf-train output folder"):
            eval_main([str(run)])
