"""Batched environments (the reach tasks and the quadruped's locomotion) stepped in Rust over
all cores (rayon, the GIL released), with auto-reset in the same step and the final
observations kept: one core, two faces.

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
from reconf.envs.core import OBS_BOUND, DesignMixin

__all__ = ["BatchMixin", "ReconfVectorEnv"]

#: Each task family's per-step ``info`` entries: info key -> the batch's array.
STEP_INFO = {
    "reach": {"distance_mm": "distance_mm", "is_success": "success", "collision": "collision"},
    "locomotion": {"forward_mm": "forward_mm", "fallen": "terminated", "is_success": "success"},
}
#: Each task family's record of an ended episode: key -> the batch's array.
EPISODE_INFO = {
    "reach": {"r": "ep_return", "l": "ep_length", "is_success": "ep_success",
              "final_distance_mm": "ep_final_distance_mm", "design_raw": "ep_design_raw",
              "stiffness": "ep_stiffness", "goal_mm": "ep_goal_mm"},
    "locomotion": {"r": "ep_return", "l": "ep_length", "is_success": "ep_success",
                   "forward_mm": "ep_final_forward_mm", "design": "ep_stiffness", "design_raw": "ep_design_raw",
                   "stiffness": "ep_stiffness", "goal_mm": "ep_goal_mm"},
}


class BatchMixin(DesignMixin):
    """The shared core of the vector environments: settings, spaces, design and seeding of
    a batch (``BatchCore``)."""

    def _init_batch(self, task: str, num_envs: int, settings: dict[str, Any]) -> None:
        settings = dict(settings)
        settings.pop("max_episode_steps", None)  # the environments cut their own episodes
        self.task = task
        self._settings = settings
        self._core = _native.BatchCore(json.dumps({"task": task, **settings}), int(num_envs))
        self._family = "locomotion" if task == "locomotion" else "reach"
        self.observation_names: list[str] = list(self._core.observation_names)
        self.term_names: list[str] = list(self._core.term_names)
        self._seeded = False
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (len(self.observation_names),), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (int(self._core.action_len),), np.float32)

    @property
    def settings(self) -> dict[str, Any]:
        """The constructor keywords."""
        return dict(self._settings)

    def _reset_batch(self, seed: int | None, options: dict[str, Any] | None) -> np.ndarray:
        design, goal = self._parse_reset_options(options)
        # Unseeded resets continue every environment's stream (the first one draws a seed).
        seed = self._core_seed(seed)
        obs = self._core.reset(seed=seed)
        if design is not None or goal is not None:
            n = int(self._core.num_envs)
            s = None if design is None else np.broadcast_to(design, (n, self.design_len))
            g = None if goal is None else np.broadcast_to(goal, (n, 3))
            for i in range(n):
                obs[i] = self._core.reset_one(
                    i,
                    seed=None if seed is None else seed + i,
                    stiffness=None if s is None else s[i].tolist(),
                    goal_mm=None if g is None else g[i].tolist(),
                )
        return obs

    def _step_batch(self, actions: Any) -> dict[str, Any]:
        n, k = int(self._core.num_envs), int(self._core.action_len)
        a = np.asarray(actions, dtype=np.float64).reshape(n, k)
        return self._core.step(np.ascontiguousarray(a))


class ReconfVectorEnv(BatchMixin, VectorEnv):
    """``gymnasium.vector.VectorEnv`` of ``num_envs`` environments (see the module docs).
    ``task`` is ``"kinematic"``, ``"physics"`` or ``"locomotion"``; the keywords are the single
    environment's."""

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, task: str, num_envs: int = 1, **settings: Any) -> None:
        self._init_batch(task, num_envs, settings)
        self.num_envs = int(num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if isinstance(seed, (list, tuple)):
            seed = seed[0]
        obs = self._reset_batch(seed, options)
        return obs.astype(np.float32), {}

    def step(self, actions: Any):
        d = self._step_batch(actions)
        done = d["done"]
        info: dict[str, Any] = {key: d[src] for key, src in STEP_INFO[self._family].items()}
        for j, name in enumerate(self.term_names):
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
            info["episode"] = {key: d[src] for key, src in EPISODE_INFO[self._family].items()}
            info["_episode"] = done.copy()
        return d["obs"].astype(np.float32), d["reward"], d["terminated"], d["truncated"], info


def kinematic_vector_entry_point(num_envs: int = 1, **settings: Any) -> ReconfVectorEnv:
    """``vector_entry_point`` of ``reconf/OrigamiReachKinematic-v0``."""
    return ReconfVectorEnv("kinematic", num_envs, **settings)


def physics_vector_entry_point(num_envs: int = 1, **settings: Any) -> ReconfVectorEnv:
    """``vector_entry_point`` of ``reconf/OrigamiReachPhysics-v0``."""
    return ReconfVectorEnv("physics", num_envs, **settings)


def locomotion_vector_entry_point(num_envs: int = 1, **settings: Any) -> ReconfVectorEnv:
    """``vector_entry_point`` of ``reconf/QuadrupedLocomotion-v0``."""
    return ReconfVectorEnv("locomotion", num_envs, **settings)
