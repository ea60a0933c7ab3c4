"""Co-optimised gaits of the quadruped (``reconf/QuadrupedLocomotion-v0``): PPO with the
chapter 4 settings and the design distribution over the leg stiffness, displacement, cycle
period and motor speed, and the comparison with the hand-tuned walking gait in the same
simulation. The run folder is ``reconf-train``'s (:mod:`reconf.training.run`), with the
comparison in ``result.json``, ``gaits.svg``, ``training.svg`` and one episode of each gait as
``learned.mcap`` and ``hand.mcap`` (Foxglove)."""

from __future__ import annotations

import json
import os
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from reconf.constants import M_PER_MM
from reconf.envs.locomotion import QuadrupedLocomotionEnv, hand_walk_action
from reconf.training.design import DesignDistribution
from reconf.training.ppo import PpoSettings, Request, Session, held_design
from reconf.training.run import RESULT, Refusal

__all__ = ["QUADRUPED_ID", "NormalisedPolicy", "design_distribution", "evaluate_gait", "train"]

QUADRUPED_ID = "reconf/QuadrupedLocomotion-v0"


def evaluate_gait(env: QuadrupedLocomotionEnv, design: np.ndarray, policy: Any = None, episodes: int = 1,
                  seed: int = 0, record: str | None = None) -> dict[str, Any]:
    """Plays ``policy`` (a callable ``obs -> action``; the hand walking pattern when None) with
    ``design`` for ``episodes`` full episodes: speed (mm/s), energy per metre (J/m), falls, the
    mean return, the heading change (deg) and lateral drift (mm, across the start heading) per
    episode, and the first episode's forward travel over time (s, mm). ``record`` writes
    the first episode to that MCAP file."""
    episodes_played = [_episode(env, design, policy, seed + k, record if k == 0 else None) for k in range(episodes)]
    mean = {key: float(np.mean([e[key] for e in episodes_played]))
            for key in ("speed_mm_s", "energy_j_per_m", "return", "heading_change_deg", "lateral_drift_mm")}
    return {"design": [float(v) for v in design], "speed_mm_s": mean["speed_mm_s"],
            "energy_j_per_m": mean["energy_j_per_m"], "falls": sum(e["fell"] for e in episodes_played),
            "episodes": episodes, "return": mean["return"], "heading_change_deg": mean["heading_change_deg"],
            "lateral_drift_mm": mean["lateral_drift_mm"], "trace": episodes_played[0]["trace"] if episodes else []}


def _episode(env: QuadrupedLocomotionEnv, design: np.ndarray, policy: Any, seed: int, record: str | None) -> dict[str, Any]:
    """One full episode: its speed, energy per metre, fall, return, turn, drift and trace."""
    obs, _ = env.reset(seed=seed, options={"design": list(design)})
    if record:
        env.start_recording(record, {"design": json.dumps([float(v) for v in design]),
                                     "policy": "hand walking pattern" if policy is None else "learned"})
    ret, energy, forward, t, trace = 0.0, 0.0, 0.0, 0.0, []
    com0, heading0, _ = env.pose()
    while True:
        a = hand_walk_action(env.time_s, design[5]) if policy is None else policy(obs)
        obs, r, term, trunc, info = env.step(a)
        ret += r
        energy -= info["reward_energy"]
        forward, t = info["forward_mm"], env.time_s
        trace.append((t, forward))
        if term or trunc:
            break
    if record:
        env.stop_recording()
    com1, heading1, _ = env.pose()
    dx, dy = com1[0] - com0[0], com1[1] - com0[1]
    return {"speed_mm_s": forward / max(t, 1e-9),
            "energy_j_per_m": energy / max(forward * M_PER_MM, 1e-6) if forward > 0 else float("inf"),
            "fell": int(term), "return": ret,
            "heading_change_deg": float(np.degrees((heading1 - heading0 + np.pi) % (2 * np.pi) - np.pi)),
            "lateral_drift_mm": float(-dx * np.sin(heading0) + dy * np.cos(heading0)), "trace": trace}


def design_distribution(design: str, env: QuadrupedLocomotionEnv, seed: int = 0) -> Any:
    """The design distribution that ``--design`` names: ``coopt`` starts at a random mean
    with a quarter of each range as spread (the thesis's start); ``coopt-hand`` starts at the
    hand walking gait's design with a tenth of each range, so that a residual policy under a
    heading penalty starts from a straight gait (from a random mean the residual gait turns,
    and standing still is then the nearest optimum). None for a held design (``hand``,
    ``fixed:...``)."""
    lo, hi = env.design_bounds[:, 0], env.design_bounds[:, 1]
    if design == "coopt":
        return DesignDistribution.initial(env.design_len, seed=seed, bounds=(lo, hi))
    if design == "coopt-hand":
        return DesignDistribution(mean=np.asarray(env.hand_walk_design, float).copy(), std=0.1 * (hi - lo),
                                  goal_gain=np.zeros((env.design_len, 3)), bounds=(lo, hi))
    if design == "hand" or design.startswith("fixed:"):
        return None
    raise ValueError(f"unknown design {design!r}: coopt, coopt-hand, hand or fixed:d1,...,d{env.design_len}")


def parse_design(text: str, env: QuadrupedLocomotionEnv, seed: int) -> tuple[DesignDistribution | None, np.ndarray]:
    """``--design`` as the distribution to learn (None for a held design) and the held design
    (the hand gait's for ``hand``), refused as ``reconf-train`` refuses a reach design."""
    try:
        dist = design_distribution(text, env, seed)
    except ValueError as e:
        raise Refusal(f"--design must be coopt, coopt-hand, hand or fixed:d1,...,d{env.design_len}, got {text!r}") from e
    if dist is not None or text == "hand":
        return dist, env.hand_walk_design
    try:
        fixed = np.asarray([float(v) for v in text.removeprefix("fixed:").split(",") if v])
    except ValueError:
        raise Refusal(f"--design fixed: needs comma-separated numbers, got {text!r}") from None
    if fixed.shape != (env.design_len,):
        raise Refusal(f"--design fixed: {len(fixed)} values for {env.design_len} design entries ({', '.join(env.design_names)})")
    lo, hi = env.design_bounds[:, 0], env.design_bounds[:, 1]
    if np.any(fixed < lo) or np.any(fixed > hi):
        raise Refusal(f"--design fixed: each value must lie within its bounds {env.design_bounds.tolist()} "
                      f"({', '.join(env.design_names)})")
    return None, fixed


class NormalisedPolicy:
    """The trained policy's mean action for a raw observation, through the run's observation
    statistics: what :func:`evaluate_gait` plays."""

    def __init__(self, model: Any, stats: Any) -> None:
        self.model, self.stats = model, stats

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a, _ = self.model.predict(self.stats.normalize_obs(obs[None, :]), deterministic=True)
        return a[0]


def train(steps: int, out: str | os.PathLike[str], design: str = "coopt", seed: int = 0, num_envs: int = 2,
          n_steps: int = 256, batch_size: int = 128, lr: float = 2.5e-4, ent_start: float = 0.02,
          ent_end: float = 0.001, gamma: float = 0.99, progress: bool = True, env_kwargs: dict[str, Any] | None = None,
          checkpoint_every: int = 20_000, resume: str | os.PathLike[str] | None = None,
          init_from: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Trains, saves into ``out`` and compares the learned gait with the hand gait.
    ``resume`` and ``init_from`` go on with, or start from, a run as ``reconf-train``'s do
    (:func:`reconf.training.reach.train`)."""
    ppo = PpoSettings(lr=lr, ent_start=ent_start, ent_end=ent_end, n_steps=n_steps, batch_size=batch_size, gamma=gamma)
    request = Request(QUADRUPED_ID, steps, seed, design, Path(out), num_envs, env_kwargs or {}, ppo, checkpoint_every,
                      progress)
    session = Session.resolve(request, resume, init_from)
    req = session.request
    probe = _env(req.env_kwargs)
    dist, fixed = parse_design(req.design, probe, req.seed)
    if dist is not None and session.source is not None:
        dist = session.inherited_design(req.design) or dist
    session.open_out()
    venv = _vec_env(req.env_kwargs, req.num_envs, probe)
    held_design(venv, None if dist is not None else fixed, probe.design_len)
    venv.seed(req.seed)
    venv = session.normalise(venv)
    model = session.model(venv)
    interrupted = session.learn(model, session.callbacks(dist, 8))
    bounds = (probe.design_bounds[:, 0], probe.design_bounds[:, 1])
    session.save_end(model, venv, dist if dist is not None else DesignDistribution.held(fixed, bounds))
    result = _compare(session, model, venv, probe, dist.mean if dist is not None else fixed, interrupted)
    venv.close()
    return result


def _env(env_kwargs: dict[str, Any]) -> QuadrupedLocomotionEnv:
    """One environment; a bad keyword or robot file is refused as bad input."""
    try:
        return QuadrupedLocomotionEnv(**env_kwargs)
    except ValueError as e:  # reconf.InvalidParameterError is one
        raise Refusal(f"{QUADRUPED_ID}: {e}") from e


def _vec_env(env_kwargs: dict[str, Any], num_envs: int, probe: QuadrupedLocomotionEnv) -> Any:
    """``num_envs`` environments in subprocesses, with episode statistics; a single one is
    ``probe`` itself, in this process (a set-up takes seconds: it is prepared once)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    if num_envs == 1:
        return VecMonitor(DummyVecEnv([lambda: probe]))
    return VecMonitor(SubprocVecEnv([partial(QuadrupedLocomotionEnv, **env_kwargs) for _ in range(num_envs)]))


def _compare(session: Session, model: Any, venv: Any, probe: QuadrupedLocomotionEnv, learned: np.ndarray,
             interrupted: bool) -> dict[str, Any]:
    """The learned gait, the hand gait and the hand pattern with the learned design, in
    ``result.json`` with the timings, and the figures."""
    from reconf.training.plots import plot_gaits, plot_training

    out, steps = session.request.out, session.request.steps
    timings = session.timings(model)
    venv.training = False
    venv.norm_reward = False
    learned_gait = evaluate_gait(probe, learned, NormalisedPolicy(model, venv), episodes=3,
                                 seed=session.request.seed + 1000, record=str(out / "learned.mcap"))
    hand = evaluate_gait(probe, probe.hand_walk_design, record=str(out / "hand.mcap"))
    hand_learned_design = evaluate_gait(probe, learned)
    wall = timings["train_wall_s"]
    result = {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall if wall > 0 else 0.0, **timings,
              "interrupted": interrupted, "learned": learned_gait, "hand_walk": hand,
              "hand_pattern_with_learned_design": hand_learned_design, "design_names": probe.design_names}
    (out / RESULT).write_text(json.dumps(result, indent=1))
    plot_gaits(result, str(out / "gaits.svg"))
    plot_training(str(out), str(out / "training.svg"))
    return result
