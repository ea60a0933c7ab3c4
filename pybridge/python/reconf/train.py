"""``reconf-train`` and ``reconf-eval``: PPO (Stable-Baselines3) with design co-optimisation on the
reach environments, as section 4.2.2 trains them (MLP 64x64 ReLU, entropy coefficient
0.02 -> 0.001 and learning rate 2.5e-4 -> 0 linearly, observations and rewards normalised).

    reconf-train reconf/OrigamiReachPhysics-v0 --steps 1000000 --design coopt --out runs/phys2
    reconf-train reconf/OrigamiReachKinematic-v0 --design fixed:1.0 --env obstacle_2=true ...
    reconf-train sweep reconf/OrigamiReachPhysics-v0 --seeds 1,2 --designs "coopt;fixed:1.0" ...
    reconf-eval runs/phys2 --episodes 50 --plot runs/phys2/eval.svg --csv runs/phys2/eval.csv

The output folder holds ``model.zip`` (the policy), ``vecnormalize.pkl`` (the observation
statistics), ``design.json`` (the learned design distribution: mean and std in N·m/rad),
``settings.json`` (environment id and keywords, training settings), ``progress.csv`` and
TensorBoard logs, ``curve.csv`` (training-episode success per rollout), ``eval_curve.csv``
(the periodic evaluation), ``result.json`` (the final one) and ``checkpoints/`` (policy,
observation statistics and design distribution every ``--checkpoint-every`` steps:
``--resume`` goes on from them when a run was killed). ``--init-from RUN`` starts a new run
from another's policy, statistics and design (a curriculum).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["eval_main", "evaluate", "main", "train"]


def _parse_value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_env_kwargs(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for p in pairs:
        if "=" not in p:
            raise SystemExit(f"--env takes key=value, got {p!r}")
        k, v = p.split("=", 1)
        out[k] = _parse_value(v)
    return out


def parse_design(text: str, n: int) -> tuple[str, np.ndarray | None]:
    """``coopt``, ``coopt-goal`` or ``fixed:S1,...`` (one value for all, or 3 per module)."""
    if text in ("coopt", "coopt-goal"):
        return text, None
    if text.startswith("fixed:"):
        vals = [float(v) for v in text[6:].split(",") if v]
        if len(vals) == 1:
            vals = vals * n
        if len(vals) != n:
            raise SystemExit(f"--design fixed: {len(vals)} values for {n} SVJs (give 1 or {n}, N·m/rad)")
        lo, hi = 0.4, 2.5
        if any(not lo <= v <= hi for v in vals):
            raise SystemExit(f"--design fixed: stiffness must lie within [{lo}, {hi}] N·m/rad")
        return "fixed", np.array(vals)
    raise SystemExit(f"--design must be coopt, coopt-goal or fixed:S1,..., got {text!r}")


def read_curve(path: str | os.PathLike[str], fields: list[str], until_steps: int | None = None) -> list[dict[str, float]]:
    """The rows of a curve file (none if it is missing), up to ``until_steps`` when given."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as f:
        rows = [{k: float(r[k]) for k in fields if r.get(k) not in (None, "")} for r in csv.DictReader(f)]
    return [r for r in rows if until_steps is None or r.get("steps", 0.0) <= until_steps]


class ResumePoint:
    """Where ``--resume`` goes on from (or ``--init-from`` starts from): the end of a run (its
    ``model.zip``) or, for a run that was killed part-way, a checkpoint (the newest one in
    ``RUN/checkpoints`` that has its observation statistics, or the ``ppo_N_steps.zip`` named)."""

    def __init__(self, arg: str | os.PathLike[str], flag: str = "--resume") -> None:
        p = Path(arg)
        self.flag = flag
        self.checkpoint_steps: int | None = None
        if p.is_file() and p.suffix == ".zip" and p.parent.name == "checkpoints":
            self.run, self.checkpoint_steps = p.parent.parent, self._steps_of(p)
            if self.checkpoint_steps is None:
                raise SystemExit(f"{flag} {p}: not a checkpoint (expected checkpoints/ppo_N_steps.zip)")
        elif p.is_dir() and (p / "model.zip").exists():
            self.run = p
        elif p.is_dir():
            self.run = p
            done = [s for s in (self._steps_of(c) for c in (p / "checkpoints").glob("ppo_*_steps.zip")) if s is not None
                    and self._vecnormalize(s).exists()]
            if not done:
                raise SystemExit(f"{flag} {p}: not a reconf-train output folder (missing model.zip and no checkpoints)")
            self.checkpoint_steps = max(done)
        else:
            raise SystemExit(f"{flag} {p}: not a reconf-train output folder or checkpoint")
        if not (self.run / "settings.json").exists():
            raise SystemExit(f"{flag} {p}: not a reconf-train output folder (missing settings.json)")
        self.settings = json.loads((self.run / "settings.json").read_text())
        c = self.checkpoint_steps
        self.model = self.run / "model.zip" if c is None else self.run / "checkpoints" / f"ppo_{c}_steps.zip"
        self.vecnormalize = self.run / "vecnormalize.pkl" if c is None else self._vecnormalize(c)
        # The design distribution at the checkpoint; runs from before checkpoints held it have
        # only the folder's design.json, a few updates ahead of the checkpoint's policy.
        at = self.run / "checkpoints" / f"ppo_design_{c}_steps.json"
        self.design = at if c is not None and at.exists() else self.run / "design.json"
        missing = [str(f.relative_to(self.run)) for f in (self.model, self.vecnormalize) if not f.exists()]
        if self.settings["design"].startswith("coopt") and not self.design.exists():
            missing.append(str(self.design.relative_to(self.run)))
        if missing:
            raise SystemExit(f"{flag} {p}: not a reconf-train output folder (missing {', '.join(missing)})")

    def _vecnormalize(self, steps: int) -> Path:
        return self.run / "checkpoints" / f"ppo_vecnormalize_{steps}_steps.pkl"

    @staticmethod
    def _steps_of(path: Path) -> int | None:
        parts = path.stem.split("_")
        return int(parts[1]) if len(parts) == 3 and parts[0] == "ppo" and parts[2] == "steps" and parts[1].isdigit() else None

    def earlier_wall_s(self) -> float:
        """Training time before this point: the run's total at its end, or the clock of the
        last curve row at or before the checkpoint."""
        if self.checkpoint_steps is None and (self.run / "result.json").exists():
            r = json.loads((self.run / "result.json").read_text())
            return float(r.get("total_train_wall_s", r.get("train_wall_s", 0.0)))
        rows = read_curve(self.run / "curve.csv", ["steps", "wall_s"], self.checkpoint_steps)
        return max((r.get("wall_s", 0.0) for r in rows), default=0.0)

    def describe(self) -> dict[str, Any]:
        return {"run": str(self.run), "from": str(self.model.relative_to(self.run)),
                "design": str(self.design.relative_to(self.run))}


class CurveFile:
    """A training curve kept in memory and on disk at once: each row is written and flushed as it
    comes, so that a run killed part-way (not only one stopped with Ctrl-C) keeps its curves."""

    def __init__(self, path: str | os.PathLike[str], fields: list[str], earlier: str | os.PathLike[str] | None = None,
                 until_steps: int | None = None) -> None:
        """``earlier``: a curve file whose rows come first (the run this one resumes), those
        past ``until_steps`` left out (a resume from a checkpoint goes on from there)."""
        first = [] if earlier is None else read_curve(earlier, fields, until_steps)
        self.rows = []
        self._f = open(path, "w", newline="")
        self._w = csv.DictWriter(self._f, fieldnames=fields)
        self._w.writeheader()
        self._f.flush()
        for row in first:
            self.add(row)

    def add(self, row: dict[str, float]) -> None:
        self.rows.append(row)
        self._w.writerow(row)
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def train(
    env_id: str,
    steps: int,
    seed: int,
    design: str,
    out: str | os.PathLike[str],
    num_envs: int = 8,
    env_kwargs: dict[str, Any] | None = None,
    ent_start: float = 0.02,
    ent_end: float = 0.001,
    lr: float = 2.5e-4,
    n_steps: int = 256,
    batch_size: int = 256,
    n_epochs: int = 10,
    gamma: float = 0.99,
    eval_every: int = 50_000,
    eval_episodes: int = 20,
    periodic_eval_episodes: int = 10,
    checkpoint_every: int = 200_000,
    progress: bool = True,
    torch_threads: int = 1,
    report: Any = None,
    resume: str | os.PathLike[str] | None = None,
    init_from: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Trains and saves into ``out``; returns the final evaluation and timings.

    ``resume``: a finished (or interrupted) output folder to go on from for ``steps`` more
    steps, with its policy, observation statistics, design distribution and curves; a folder
    of a killed run (no ``model.zip``) goes on from its newest checkpoint, and a checkpoint's
    ``checkpoints/ppo_N_steps.zip`` from that one, its curves cut at that step. Its
    environment, design setting and PPO settings are used (``env_id`` must match; the
    arguments for those are ignored), and the learning-rate and entropy schedules continue as
    those of one run of the steps done plus ``steps``: linear in the overall progress, so a
    2 M run resumed for 2 M more ends its schedules as a 4 M run does.

    ``init_from``: a run (or checkpoint) whose policy, observation statistics and, for the
    same kind of design (``coopt`` from ``coopt``, ``coopt-goal`` from ``coopt-goal``), design
    distribution this new run starts from, with its own environment keywords, design and
    fresh schedules and curves: the next stage of a curriculum (one obstacle, then two). The
    environment must have the same observations (same id and number of modules)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    import reconf  # noqa: F401  (registers the ids)
    from reconf.coopt import CoOptimisation, DesignDistribution, LinearEntropy
    from reconf.envs.sb3 import make_sb3_vec_env

    torch.set_num_threads(torch_threads)
    out = Path(out)
    point = None if resume is None else ResumePoint(resume)
    start = None if init_from is None else ResumePoint(init_from, "--init-from")
    if point is not None and start is not None:
        raise SystemExit("--resume goes on with a run, --init-from starts a new one from it: give one of them")
    source = point or start
    if source is not None and source.settings["env_id"] != env_id:
        raise SystemExit(f"{source.flag} {resume or init_from}: that run trained {source.settings['env_id']}, not {env_id}")
    if point is not None:
        saved = point.settings
        env_kwargs, design, num_envs = saved["env_kwargs"], saved["design"], saved["num_envs"]
        ppo = saved["ppo"]
        lr, (ent_start, ent_end) = ppo["lr"][0], ppo["ent_coef"]
        n_steps, batch_size, n_epochs, gamma = ppo["n_steps"], ppo["batch_size"], ppo["n_epochs"], ppo["gamma"]
    out.mkdir(parents=True, exist_ok=True)
    env_kwargs = dict(env_kwargs or {})
    venv = make_sb3_vec_env(env_id, num_envs, **env_kwargs)
    n = venv._b.design_len
    kind, fixed = parse_design(design, n)
    if kind == "fixed":
        venv.set_design(fixed, np.zeros(n))
    venv.seed(seed)
    if source is None:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=gamma)
    else:
        try:
            venv = VecNormalize.load(str(source.vecnormalize), venv)
        except (ValueError, AssertionError) as e:  # SB3's shape check: the observation spaces differ
            raise SystemExit(f"{source.flag} {source.run}: its observations do not fit "
                             f"this environment (same id and number of modules needed): {e}") from e
        venv.training, venv.norm_reward = True, True
    settings = {
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "design": design,
        "steps": steps,
        "seed": seed,
        "num_envs": num_envs,
        "ppo": {"lr": [lr, 0.0], "ent_coef": [ent_start, ent_end], "n_steps": n_steps, "batch_size": batch_size,
                "n_epochs": n_epochs, "gamma": gamma, "net_arch": [64, 64], "activation": "ReLU"},
    }
    schedule = lambda p: lr * p  # noqa: E731  (linear to 0 in the overall progress)
    if source is None:
        model = PPO(
            "MlpPolicy",
            venv,
            learning_rate=schedule,
            n_steps=n_steps,
            batch_size=batch_size,
            n_epochs=n_epochs,
            gamma=gamma,
            ent_coef=ent_start,
            policy_kwargs={"net_arch": [64, 64], "activation_fn": torch.nn.ReLU},
            seed=seed,
            verbose=0,
            device="cpu",
        )
    else:
        model = PPO.load(source.model, env=venv, device="cpu",
                         custom_objects={"learning_rate": schedule, "lr_schedule": schedule})
        model.set_random_seed(seed)
    done = 0
    if start is not None:
        settings["initialised_from"] = start.describe()
    elif point is not None:
        done = int(model.num_timesteps)
        where = point.describe()
        settings.update({"steps": done + steps, "resumed_from": {**where, "steps": done}})
        if point.checkpoint_steps is not None:
            print(f"resuming {point.run} from its checkpoint at {done} steps ({where['from']}, design from "
                  f"{where['design']})", file=sys.stderr)
    (out / "settings.json").write_text(json.dumps(settings, indent=1))
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    dist = None
    callbacks: list[Any] = [LinearEntropy(ent_start, ent_end)]
    if kind.startswith("coopt"):
        inherit = point or (start if start is not None and start.settings["design"] == kind else None)
        dist = (DesignDistribution.initial(n, seed=seed, goal_conditioned=(kind == "coopt-goal")) if inherit is None
                else DesignDistribution.from_json(json.loads(inherit.design.read_text())))
        callbacks.append(CoOptimisation(dist, save_path=str(out / "design.json")))
    class _Checkpoint(CheckpointCallback):
        """SB3's checkpoints (policy and observation statistics, so that each can be evaluated)
        with the design distribution of the same step, so that a killed run resumes from one."""

        def _on_step(self) -> bool:
            go_on = super()._on_step()
            if dist is not None and self.n_calls % self.save_freq == 0:
                dist.save(os.path.join(self.save_path, f"{self.name_prefix}_design_{self.num_timesteps}_steps.json"))
            return go_on

    callbacks.append(_Checkpoint(max(checkpoint_every // num_envs, 1), str(out / "checkpoints"), name_prefix="ppo",
                                 save_vecnormalize=True))

    class _Stats(BaseCallback):
        """Success rate of the finished training episodes, logged per rollout (and reported to
        Ray Tune when run as a trial)."""

        def __init__(self) -> None:
            super().__init__(0)
            self.succ: list[bool] = []
            self.rets: list[float] = []
            self.curve = CurveFile(out / "curve.csv", ["steps", "success_rate", "episode_return", "wall_s"],
                                   None if point is None else point.run / "curve.csv", done)

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    self.succ.append(bool(info.get("is_success", False)))
                    self.rets.append(float(info["episode"]["r"]))
            return True

        def _on_rollout_end(self) -> None:
            if not self.succ:
                return
            row = {
                "steps": float(self.num_timesteps),
                "success_rate": float(np.mean(self.succ[-100:])),
                "episode_return": float(np.mean(self.rets[-100:])),
                "wall_s": time.time() - t0,
            }
            self.curve.add(row)
            self.logger.record("rollout/success_rate_100", row["success_rate"])
            if report is not None:
                report(row)

    class _Evaluate(BaseCallback):
        """Every ``eval_every`` steps: ``eval_episodes`` episodes on a fresh environment with the
        design's mean (at each episode's goal) and the deterministic policy; the curve of
        evaluation success against steps (``eval/success_rate``) and the first step at which
        it reaches 95 %."""

        def __init__(self) -> None:
            super().__init__(0)
            self.next = eval_every * (done // eval_every + 1) if eval_every > 0 else 0
            self.rows = CurveFile(out / "eval_curve.csv", ["steps", "success_rate", "final_error_mm", "wall_s"],
                                  None if point is None else point.run / "eval_curve.csv", done)
            self.first_95: int | None = None

        def _on_step(self) -> bool:
            if eval_every <= 0 or self.num_timesteps < self.next:
                return True
            self.next += eval_every
            d = dist if dist is not None else None
            r = _evaluate_policy(env_id, env_kwargs, model, venv, d, fixed, periodic_eval_episodes, seed + 20_000)
            row = {"steps": float(self.num_timesteps), "success_rate": r["success_rate"],
                   "final_error_mm": r["final_error_mm_mean"], "wall_s": time.time() - t0}
            self.rows.add(row)
            self.logger.record("eval/success_rate", r["success_rate"])
            self.logger.record("eval/final_error_mm", r["final_error_mm_mean"])
            if self.first_95 is None and r["success_rate"] >= 0.95:
                self.first_95 = self.num_timesteps
            return True

    stats = _Stats()
    evaluator = _Evaluate()
    callbacks += [stats, evaluator]
    # A resumed run's clock goes on from the earlier run's training time, so that the curves'
    # wall_s and the result's total_train_wall_s count the whole training.
    earlier_wall = 0.0 if point is None else point.earlier_wall_s()
    t0 = time.time() - earlier_wall
    interrupted = False
    try:
        model.learn(total_timesteps=steps, callback=CallbackList(callbacks), progress_bar=progress,
                    reset_num_timesteps=point is None)
    except KeyboardInterrupt:
        # Ctrl-C (SIGINT) ends the training early but keeps everything learnt so far: the
        # policy, the statistics, the design and the curves are saved as at the end.
        interrupted = True
        print(f"interrupted at {model.num_timesteps} steps: saving the run", file=sys.stderr)
    finally:
        model.logger.close()
        stats.curve.close()
        evaluator.rows.close()
    total_wall = time.time() - t0
    wall = total_wall - earlier_wall
    model.save(out / "model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    if dist is None:
        dist = DesignDistribution(mean=venv.venv.design()["mean"], std=np.zeros(n), goal_gain=np.zeros((n, 3)))
    dist.save(str(out / "design.json"))
    result = evaluate(out, episodes=eval_episodes, seed=seed + 10_000)
    result.update({"train_wall_s": wall, "total_train_wall_s": total_wall, "train_steps": int(model.num_timesteps), "design_mean": dist.mean.tolist(),
                   "design_std": dist.std.tolist(), "first_step_eval_success_95": evaluator.first_95,
                   "wall_s_at_eval_success_95": next((r["wall_s"] for r in evaluator.rows.rows if r["success_rate"] >= 0.95), None),
                   "train_episode_success_last_100": stats.curve.rows[-1]["success_rate"] if stats.curve.rows else None,
                   "interrupted": interrupted})
    (out / "result.json").write_text(json.dumps({k: v for k, v in result.items() if k != "trajectories"}, indent=1))
    return result


def _evaluate_policy(env_id: str, env_kwargs: dict[str, Any], model: Any, stats: Any, design: Any, fixed: Any,
                     episodes: int, seed: int, deterministic: bool = True, sample_design: bool = False,
                     record: str | None = None) -> dict[str, Any]:
    """Episodes on a fresh single environment with the design's mean (a goal-conditioned
    design at each goal; ``fixed`` when the design is fixed), or a design drawn from the
    distribution when ``sample_design``, and the policy (its mean action when
    ``deterministic``, else sampled); every episode to the MCAP file ``record`` if given."""
    import gymnasium as gym

    base = gym.make(env_id, **env_kwargs).unwrapped
    env: Any = base
    if record:
        from reconf.envs.record import RecordMcap

        env = RecordMcap(base, record, metadata={"env_id": env_id, "episodes": str(episodes), "seed": str(seed)})
    try:
        return _episodes(env, base, model, stats, design, fixed, episodes, seed, deterministic, sample_design)
    finally:
        if record:
            env.close()


def _episodes(env: Any, base: Any, model: Any, stats: Any, design: Any, fixed: Any, episodes: int, seed: int,
              deterministic: bool, sample_design: bool) -> dict[str, Any]:
    nominal, radius = base.nominal_goal_mm, base.goal_radius_mm
    successes, finals, trajectories = [], [], []
    for k in range(episodes):
        # The goal this seed draws (on the bare environment: not an episode of the recording).
        obs, info = base.reset(seed=seed + k)
        goal = info["goal_mm"]
        if design is not None:
            lo, hi = design.bounds
            x = (goal - nominal) / radius if radius > 0 else np.zeros(3)
            mu = design.mean + design.goal_gain @ x
            if sample_design:
                mu = mu + design.std * np.random.default_rng(seed + k).standard_normal(len(mu))
            stiffness = np.clip(mu, lo, hi)
        else:
            stiffness = np.asarray(fixed, float)
        obs, info = env.reset(seed=seed + k, options={"stiffness": stiffness, "goal_mm": goal})
        traj = []
        while True:
            a, _ = model.predict(stats.normalize_obs(obs[None, :]), deterministic=deterministic)
            obs, r, term, trunc, info = env.step(a[0])
            traj.append({"step": len(traj) + 1, "reward": r, "distance_mm": info["distance_mm"],
                         **{name: float(v) for name, v in zip(base.observation_names, obs)}})
            if term or trunc:
                break
        successes.append(bool(info["is_success"]))
        finals.append(float(info["distance_mm"]))
        trajectories.append({"goal_mm": goal.tolist(), "stiffness": stiffness.tolist(), "steps": traj})
    return {
        "episodes": episodes,
        "success_rate": float(np.mean(successes)),
        "final_error_mm_mean": float(np.mean(finals)),
        "final_error_mm_median": float(np.median(finals)),
        "episode_length_mean": float(np.mean([len(t["steps"]) for t in trajectories])),
        "trajectories": trajectories,
    }


def evaluate(run: str | os.PathLike[str], episodes: int = 20, seed: int = 12345, deterministic: bool = True,
             sample_design: bool = False, record: str | None = None) -> dict[str, Any]:
    """Replays a saved run on single environments with the learned design's mean (or, for a
    goal-conditioned design, its mean at each goal) and returns success rate, final errors and
    the trajectories; ``record``: also write every episode to this MCAP file."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    import reconf  # noqa: F401
    from reconf.coopt import DesignDistribution
    from reconf.envs.sb3 import make_sb3_vec_env

    run = Path(run)
    settings = json.loads((run / "settings.json").read_text())
    design = DesignDistribution.from_json(json.loads((run / "design.json").read_text()))
    stats = VecNormalize.load(str(run / "vecnormalize.pkl"), make_sb3_vec_env(settings["env_id"], 1, **settings["env_kwargs"]))
    stats.training = False
    model = PPO.load(run / "model.zip", device="cpu")
    return _evaluate_policy(settings["env_id"], settings["env_kwargs"], model, stats, design, None, episodes, seed,
                            deterministic, sample_design, record)


def _plot(result: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    for t in result["trajectories"]:
        xs = [s["end_effector_x_mm"] for s in t["steps"]]
        zs = [s["end_effector_z_mm"] for s in t["steps"]]
        ax[0].plot(xs, zs, lw=1)
        ax[0].plot([t["goal_mm"][0]], [t["goal_mm"][2]], "k.", ms=6)
        ax[1].plot([s["distance_mm"] for s in t["steps"]], lw=1)
    ax[0].set_xlabel("x (mm)")
    ax[0].set_ylabel("z (mm)")
    ax[0].set_title("end-effector tracks (goal: black dots)")
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("step")
    ax[1].set_ylabel("distance to goal (mm)")
    ax[1].set_title(f"success rate {result['success_rate']:.0%}")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _write_csv(result: dict[str, Any], path: str) -> None:
    rows = []
    for k, t in enumerate(result["trajectories"]):
        for s in t["steps"]:
            rows.append({"episode": k, **s})
    if not rows:
        return
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def sweep(env_id: str, seeds: list[int], designs: list[str], steps: int, out: str, address: str | None,
          cpus_per_trial: float, env_kwargs: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """A grid of seeds x designs as a Ray Tune experiment, one trial per training run; returns
    (and writes to ``out/sweep.csv``) one row per trial."""
    import ray
    from ray import tune

    out_path = Path(out).resolve()
    out_path.mkdir(parents=True, exist_ok=True)
    ray.init(address=address, ignore_reinit_error=True, include_dashboard=False, log_to_driver=False)

    def trial(config: dict[str, Any]) -> dict[str, Any]:
        name = f"seed{config['seed']}-{config['design'].replace(':', '_').replace(',', '_')}"

        def report(row: dict[str, float]) -> None:
            tune.report(row)

        r = train(env_id, steps, config["seed"], config["design"], out_path / name, num_envs=num_envs,
                  env_kwargs=env_kwargs, progress=False, eval_episodes=10, report=report,
                  checkpoint_every=max(steps, 1))
        final = {k: v for k, v in r.items() if k != "trajectories" and not isinstance(v, list)}
        final.update({"run": name, "design_mean": json.dumps([round(v, 3) for v in r["design_mean"]])})
        return final

    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": cpus_per_trial}),
        param_space={"seed": tune.grid_search(seeds), "design": tune.grid_search(designs)},
        run_config=tune.RunConfig(name="reconf-sweep", storage_path=str(out_path / "ray"), verbose=0),
    )
    results = tuner.fit()
    rows = []
    for res in results:
        if res.error:
            rows.append({"seed": res.config["seed"], "design": res.config["design"], "error": str(res.error)})
        else:
            rows.append({"seed": res.config["seed"], "design": res.config["design"], **res.metrics})
    keys = ["seed", "design", "success_rate", "final_error_mm_mean", "train_steps", "train_wall_s", "design_mean", "error"]
    with open(out_path / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    ray.shutdown()
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "sweep":
        p = argparse.ArgumentParser(prog="reconf-train sweep", description="Seeds x designs as a Ray Tune experiment.")
        p.add_argument("env_id")
        p.add_argument("--seeds", default="1,2", help="comma-separated seeds")
        p.add_argument("--designs", default="coopt", help="semicolon-separated designs (coopt, coopt-goal, fixed:S1,...)")
        p.add_argument("--steps", type=int, default=100_000, help="environment steps per trial")
        p.add_argument("--out", default="runs/sweep")
        p.add_argument("--address", default=None, help="Ray cluster address (default: Ray on this machine)")
        p.add_argument("--cpus-per-trial", type=float, default=1.0)
        p.add_argument("--num-envs", type=int, default=4)
        p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="environment keyword")
        a = p.parse_args(argv[1:])
        rows = sweep(a.env_id, [int(s) for s in a.seeds.split(",")], a.designs.split(";"), a.steps, a.out, a.address,
                     a.cpus_per_trial, parse_env_kwargs(a.env), a.num_envs)
        for r in rows:
            print(f"seed {r['seed']:>4}  {r['design']:<24}  success {r.get('success_rate', float('nan')):.2f}  "
                  f"error {r.get('final_error_mm_mean', float('nan')):.2f} mm  {r.get('error', '')}")
        print(f"table: {Path(a.out) / 'sweep.csv'}")
        return 0
    p = argparse.ArgumentParser(prog="reconf-train", description="PPO with design co-optimisation on a reconf environment.")
    p.add_argument("env_id", help="reconf/OrigamiReachKinematic-v0 or reconf/OrigamiReachPhysics-v0")
    p.add_argument("--steps", type=int, default=1_000_000, help="environment steps")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--design", default=None,
                   help="coopt (default), coopt-goal (goal-conditioned mean) or fixed:S1,... (N·m/rad)")
    p.add_argument("--out", default="runs/latest", help="output folder")
    p.add_argument("--num-envs", type=int, default=8, help="environments in the Rust batch")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="environment keyword, e.g. payload=true")
    p.add_argument("--ent-start", type=float, default=0.02)
    p.add_argument("--ent-end", type=float, default=0.001)
    p.add_argument("--lr", type=float, default=2.5e-4, help="initial learning rate (decays linearly to 0)")
    p.add_argument("--n-steps", type=int, default=256, help="rollout length per environment")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--eval-episodes", type=int, default=20, help="episodes of the final evaluation")
    p.add_argument("--eval-every", type=int, default=50_000, help="environment steps between evaluations (0: none)")
    p.add_argument("--checkpoint-every", type=int, default=200_000, help="environment steps between checkpoints")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--resume", default=None, metavar="RUN",
                   help="go on from this output folder for --steps more steps (its env keywords, design and PPO settings): "
                        "from its end, or from its newest checkpoint if it was killed, or from the checkpoints/ppo_N_steps.zip named")
    p.add_argument("--init-from", default=None, metavar="RUN",
                   help="start this new run (its own --env, --design, schedules) from that run's policy, observation "
                        "statistics and design distribution: a curriculum, e.g. one obstacle, then two")
    a = p.parse_args(argv)
    if a.resume is not None and (a.env or a.design is not None):
        p.error("--resume takes the environment keywords and the design from the run it resumes: drop --env/--design")
    if a.design is None:
        a.design = "coopt"
    r = train(a.env_id, a.steps, a.seed, a.design, a.out, num_envs=a.num_envs, env_kwargs=parse_env_kwargs(a.env),
              ent_start=a.ent_start, ent_end=a.ent_end, lr=a.lr, n_steps=a.n_steps, batch_size=a.batch_size,
              eval_episodes=a.eval_episodes, eval_every=a.eval_every, checkpoint_every=a.checkpoint_every, progress=not a.no_progress,
              resume=a.resume, init_from=a.init_from)
    print(f"trained {r['train_steps']} steps in {r['train_wall_s']:.0f} s; evaluation: success {r['success_rate']:.0%}, "
          f"final error {r['final_error_mm_mean']:.2f} mm (mean); design mean {np.round(r['design_mean'], 2).tolist()} N·m/rad")
    print(f"saved: {a.out}/model.zip, vecnormalize.pkl, design.json, progress.csv, result.json")
    return 0


def eval_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="reconf-eval", description="Replay a saved reconf-train run.")
    p.add_argument("run", help="the reconf-train output folder")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mean")
    p.add_argument("--sample-design", action="store_true",
                   help="draw each episode's stiffness from the learned distribution instead of its mean")
    p.add_argument("--plot", default=None, help="FILE.svg or FILE.png: tracks and distances")
    p.add_argument("--csv", default=None, help="FILE.csv: every step of every episode")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--record", default=None, metavar="FILE.mcap",
                   help="record every episode (3D scene, tendons, actions, rewards) to an MCAP file for Foxglove")
    a = p.parse_args(argv)
    r = evaluate(a.run, a.episodes, a.seed, deterministic=not a.stochastic, sample_design=a.sample_design,
                 record=a.record)
    summary = {k: v for k, v in r.items() if k != "trajectories"}
    if a.plot:
        _plot(r, a.plot)
    if a.csv:
        _write_csv(r, a.csv)
    if a.json:
        print(json.dumps(summary))
    else:
        print(f"episodes {r['episodes']}  success rate {r['success_rate']:.0%}  final error {r['final_error_mm_mean']:.2f} mm "
              f"(median {r['final_error_mm_median']:.2f})  length {r['episode_length_mean']:.0f} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
