"""``reconf-train``'s training and ``reconf-eval``'s replay on the reach environments
(``reconf/OrigamiReachKinematic-v0``, ``reconf/OrigamiReachPhysics-v0``), as section 4.2.2
trains them, with the design distribution co-optimised, held or goal-conditioned."""

from __future__ import annotations

import json
import os
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from reconf.training.design import DesignDistribution, parse_design
from reconf.training.ppo import PpoSettings, Request, Session, held_design
from reconf.training.run import DESIGN, EVAL_CURVE, RESULT, Refusal, ResumePoint

__all__ = ["evaluate", "evaluate_policy", "train"]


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
    ppo = PpoSettings(lr=lr, ent_start=ent_start, ent_end=ent_end, n_steps=n_steps, batch_size=batch_size,
                      n_epochs=n_epochs, gamma=gamma)
    request = Request(env_id, steps, seed, design, Path(out), num_envs, env_kwargs or {}, ppo, checkpoint_every,
                      progress, torch_threads)
    session = Session.resolve(request, resume, init_from)
    req = session.request
    venv = _vec_env(req.env_id, req.num_envs, req.env_kwargs)
    n = venv.design_len
    kind, fixed = parse_design(req.design, n)
    session.open_out()
    held_design(venv, fixed, n)
    venv.seed(req.seed)
    venv = session.normalise(venv)
    model = session.model(venv)
    dist = _learnt_design(session, kind, n)
    evaluator = _periodic_evaluation(session, dist, fixed, eval_every, periodic_eval_episodes)
    interrupted = session.learn(model, [*session.callbacks(dist, 16, report), evaluator])
    session.save_end(model, venv, dist if dist is not None else DesignDistribution.held(fixed))
    return _final_result(session, model, evaluator, eval_episodes, interrupted)


def _vec_env(env_id: str, num_envs: int, env_kwargs: dict[str, Any]) -> Any:
    """The batched SB3 environment; an unknown id or keyword is refused as bad input."""
    from reconf.envs.sb3 import make_sb3_vec_env

    if env_id == "reconf/QuadrupedLocomotion-v0":
        raise Refusal(f"{env_id}: reconf-train trains the reach tasks; the quadruped trains with reconf-train-quadruped")
    try:
        return make_sb3_vec_env(env_id, num_envs, **env_kwargs)
    except ValueError as e:  # reconf.InvalidParameterError is one
        raise Refusal(f"{env_id}: {e}") from e


def _learnt_design(session: Session, kind: str, n: int) -> DesignDistribution | None:
    """The distribution a co-optimised run learns (the source run's, or the thesis's start);
    None for a fixed design."""
    if not kind.startswith("coopt"):
        return None
    inherited = session.inherited_design(kind)
    if inherited is not None:
        return inherited
    return DesignDistribution.initial(n, seed=session.request.seed, goal_conditioned=(kind == "coopt-goal"))


def _periodic_evaluation(session: Session, dist: DesignDistribution | None, fixed: np.ndarray | None, every: int,
                         episodes: int) -> Any:
    from reconf.training.callbacks import PeriodicEvaluation

    req = session.request
    evaluate_now = partial(_evaluate_now, req.env_id, req.env_kwargs, dist, fixed, episodes, req.seed + 20_000)
    callback = PeriodicEvaluation(req.out / EVAL_CURVE, every, evaluate_now, session.clock, session.earlier(EVAL_CURVE),
                                  session.done)
    return session.keep_closing(callback)


def _evaluate_now(env_id: str, env_kwargs: dict[str, Any], design: Any, fixed: Any, episodes: int, seed: int,
                  model: Any, stats: Any) -> dict[str, Any]:
    """The periodic evaluation: the policy being trained and its live observation statistics."""
    return evaluate_policy(env_id, env_kwargs, model, stats, design, fixed, episodes, seed)


def _final_result(session: Session, model: Any, evaluator: Any, eval_episodes: int, interrupted: bool) -> dict[str, Any]:
    """The final evaluation of the saved run with its timings, written to ``result.json``."""
    out = session.request.out
    timings = session.timings(model)
    design = DesignDistribution.from_json(json.loads((out / DESIGN).read_text()))
    result = evaluate(out, episodes=eval_episodes, seed=session.request.seed + 10_000)
    rows = session.curve.curve.rows
    result.update({**timings, "design_mean": design.mean.tolist(), "design_std": design.std.tolist(),
                   "first_step_eval_success_95": evaluator.first_95, "wall_s_at_eval_success_95": evaluator.wall_s_at_95(),
                   "train_episode_success_last_100": rows[-1]["success_rate"] if rows else None,
                   "interrupted": interrupted})
    (out / RESULT).write_text(json.dumps({k: v for k, v in result.items() if k != "trajectories"}, indent=1))
    return result


def evaluate_policy(env_id: str, env_kwargs: dict[str, Any], model: Any, stats: Any, design: Any, fixed: Any,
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


def _stiffness(base: Any, design: Any, fixed: Any, goal: np.ndarray, sample_seed: int | None) -> np.ndarray:
    """The design of an episode: the distribution's mean at its goal (or a draw from it, with
    ``sample_seed``), clipped to the bounds; ``fixed`` for a held design."""
    if design is None:
        return np.asarray(fixed, float)
    lo, hi = design.bounds
    nominal, radius = base.nominal_goal_mm, base.goal_radius_mm
    x = (goal - nominal) / radius if radius > 0 else np.zeros(3)
    mu = design.mean + design.goal_gain @ x
    if sample_seed is not None:
        mu = mu + design.std * np.random.default_rng(sample_seed).standard_normal(len(mu))
    return np.clip(mu, lo, hi)


def _episodes(env: Any, base: Any, model: Any, stats: Any, design: Any, fixed: Any, episodes: int, seed: int,
              deterministic: bool, sample_design: bool) -> dict[str, Any]:
    successes, finals, trajectories = [], [], []
    for k in range(episodes):
        # The goal this seed draws (on the bare environment: not an episode of the recording).
        obs, info = base.reset(seed=seed + k)
        goal = info["goal_mm"]
        stiffness = _stiffness(base, design, fixed, goal, seed + k if sample_design else None)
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


REACH_IDS = ("reconf/OrigamiReachKinematic-v0", "reconf/OrigamiReachPhysics-v0")


def load_policy(point: ResumePoint) -> tuple[Any, Any]:
    """A saved reach run's policy and observation statistics (not updated) at ``point``."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    settings = point.settings
    stats = VecNormalize.load(str(point.vecnormalize), _vec_env(settings["env_id"], 1, settings["env_kwargs"]))
    stats.training = False
    # Acting needs no schedules: leaving them unpickled keeps older runs loadable whatever
    # module their schedule was defined in.
    model = PPO.load(point.model, device="cpu", custom_objects={"learning_rate": 0.0, "lr_schedule": _zero})
    return model, stats


def _zero(_: float) -> float:
    return 0.0


def evaluate(run: str | os.PathLike[str], episodes: int = 20, seed: int = 12345, deterministic: bool = True,
             sample_design: bool = False, record: str | None = None) -> dict[str, Any]:
    """Replays a saved run on single environments with the learned design's mean (or, for a
    goal-conditioned design, its mean at each goal) and returns success rate, final errors and
    the trajectories; ``record``: also write every episode to this MCAP file. A folder without
    a policy is refused as the trainers refuse it; a killed run plays its newest checkpoint."""
    point = ResumePoint(run, "run")
    settings = point.settings
    if settings["env_id"] not in REACH_IDS:
        raise Refusal(f"run {run}: reconf-eval replays reach runs; that run trained {settings['env_id']}")
    if not point.design.exists():
        raise Refusal(f"run {run}: not a reconf-train output folder (missing {DESIGN})")
    model, stats = load_policy(point)
    design = DesignDistribution.from_json(json.loads(point.design.read_text()))
    return evaluate_policy(settings["env_id"], settings["env_kwargs"], model, stats, design, None, episodes, seed,
                           deterministic, sample_design, record)
