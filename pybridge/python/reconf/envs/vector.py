"""Batched reach environments stepped in Rust over all cores (rayon, the GIL released), with
auto-reset in the same step and the final observations kept: one core, two faces.

* ``ReconfVectorEnv``: ``gymnasium.vector.VectorEnv`` (``gymnasium.make_vec(id, num_envs=N)``
  returns it); ``metadata["autoreset_mode"]`` is ``SAME_STEP``, so an ended episode's last
  observation is in ``info["final_obs"]`` (masked by ``info["_final_obs"]``) and its record in
  ``info["episode"]`` (``r``, ``l``, masked by ``info["_episode"]``).
* ``reconf.envs.sb3.ReconfSB3VecEnv``: Stable-Baselines3's ``VecEnv`` over the same core (the
  two APIs' ``step`` and ``reset`` differ, so one class cannot be both).

Environment ``i`` is seeded with ``seed + i``: the batch agrees step for step with ``N``
single environments reset with those seeds (and reset without a seed after each episode).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from reconf import _native
from reconf.envs.reach import OBS_BOUND

__all__ = ["BatchedReach", "ReconfVectorEnv"]


class BatchedReach:
    """The shared core: settings, spaces, design and seeding of a batch."""

    def __init__(self, task: str, num_envs: int, settings: dict[str, Any]) -> None:
        settings = dict(settings)
        settings.pop("max_episode_steps", None)  # the environments cut their own episodes
        self.task = task
        self.settings = settings
        self.core = _native.BatchCore(json.dumps({"task": task, **settings}), int(num_envs))
        self.observation_names = list(self.core.observation_names)
        self.term_names = list(self.core.term_names)
        self.design_len = int(self.core.design_len)
        self.nominal_goal_mm = np.asarray(self.core.nominal_goal_mm)
        self.goal_radius_mm = float(settings.get("goal_radius_mm", 0.0))
        self.max_steps = int(self.core.max_steps)
        self.num_envs = int(num_envs)
        self._seeded = False
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (len(self.observation_names),), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

    def set_design(self, mean: Any, std: Any, goal_gain: Any = None) -> None:
        g = None if goal_gain is None else np.asarray(goal_gain, dtype=float).ravel().tolist()
        self.core.set_design(np.asarray(mean, float).tolist(), np.asarray(std, float).tolist(), g)

    def design(self) -> dict[str, np.ndarray]:
        return dict(self.core.design())

    def reset(self, seed: int | None, options: dict[str, Any] | None) -> np.ndarray:
        options = dict(options or {})
        stiffness = options.pop("stiffness", None)
        goal = options.pop("goal_mm", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}: use 'stiffness' and 'goal_mm'")
        # Unseeded resets continue every environment's stream (the first one draws a seed).
        if seed is None and not self._seeded:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> np.uint64(1))
        self._seeded = True
        obs = self.core.reset(seed=None if seed is None else int(seed))
        if stiffness is not None or goal is not None:
            s = None if stiffness is None else np.broadcast_to(np.asarray(stiffness, float), (self.num_envs, self.design_len))
            g = None if goal is None else np.broadcast_to(np.asarray(goal, float), (self.num_envs, 3))
            for i in range(self.num_envs):
                obs[i] = self.core.reset_one(
                    i,
                    seed=None if seed is None else int(seed) + i,
                    stiffness=None if s is None else s[i].tolist(),
                    goal_mm=None if g is None else g[i].tolist(),
                )
        return obs

    def step(self, actions: Any) -> dict[str, Any]:
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 3)
        return self.core.step(np.ascontiguousarray(a))


class ReconfVectorEnv(VectorEnv):
    """``gymnasium.vector.VectorEnv`` of ``num_envs`` reach environments (see the module docs).
    ``task`` is ``"kinematic"`` or ``"physics"``; the keywords are the single environment's."""

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, task: str, num_envs: int = 1, **settings: Any) -> None:
        self._b = BatchedReach(task, num_envs, settings)
        self.num_envs = self._b.num_envs
        self.single_observation_space = self._b.single_observation_space
        self.single_action_space = self._b.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = self._b.observation_names
        self.term_names = self._b.term_names

    @property
    def nominal_goal_mm(self) -> np.ndarray:
        return self._b.nominal_goal_mm

    @property
    def goal_radius_mm(self) -> float:
        return self._b.goal_radius_mm

    def set_design(self, mean: Any, std: Any, goal_gain: Any = None) -> None:
        """Every environment's design distribution (see ``OrigamiReach*Env.set_design``)."""
        self._b.set_design(mean, std, goal_gain)

    def design(self) -> dict[str, np.ndarray]:
        return self._b.design()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if isinstance(seed, (list, tuple)):
            seed = seed[0]
        obs = self._b.reset(seed, options)
        return obs.astype(np.float32), {}

    def step(self, actions: Any):
        d = self._b.step(actions)
        done = d["done"]
        info: dict[str, Any] = {
            "distance_mm": d["distance_mm"],
            "is_success": d["success"],
            "collision": d["collision"],
        }
        for j, name in enumerate(self._b.term_names):
            info[f"reward_{name}"] = d["terms"][:, j]
        errors = d["errors"]
        if any(e is not None for e in errors):
            info["error"] = np.array(errors, dtype=object)
            info["_error"] = np.array([e is not None for e in errors])
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = d["final_obs"][i].astype(np.float32)
            info["final_obs"] = final_obs
            info["_final_obs"] = done.copy()
            info["episode"] = {
                "r": d["ep_return"],
                "l": d["ep_length"],
                "is_success": d["ep_success"],
                "final_distance_mm": d["ep_final_distance_mm"],
                "design_raw": d["ep_design_raw"],
                "stiffness": d["ep_stiffness"],
                "goal_mm": d["ep_goal_mm"],
            }
            info["_episode"] = done.copy()
        return (
            d["obs"].astype(np.float32),
            d["reward"],
            d["terminated"],
            d["truncated"],
            info,
        )


def kinematic_vector_entry_point(num_envs: int = 1, **settings: Any) -> ReconfVectorEnv:
    """``vector_entry_point`` of ``reconf/OrigamiReachKinematic-v0``."""
    return ReconfVectorEnv("kinematic", num_envs, **settings)


def physics_vector_entry_point(num_envs: int = 1, **settings: Any) -> ReconfVectorEnv:
    """``vector_entry_point`` of ``reconf/OrigamiReachPhysics-v0``."""
    return ReconfVectorEnv("physics", num_envs, **settings)
