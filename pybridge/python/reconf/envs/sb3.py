"""Stable-Baselines3's ``VecEnv`` over the batched Rust reach environments (needs the
``train`` extra: ``pip install ./pybridge[train]``). Episodes reset in the step that ends
them; ``infos[i]`` then carries ``terminal_observation``, ``TimeLimit.truncated``,
``episode`` (``r``, ``l``, ``t``) and the episode's ``design_raw``, ``stiffness`` and
``goal_mm`` for the co-optimisation."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from reconf.envs.vector import BatchedReach

__all__ = ["ReconfSB3VecEnv", "make_sb3_vec_env"]

_IDS = {"reconf/OrigamiReachKinematic-v0": "kinematic", "reconf/OrigamiReachPhysics-v0": "physics"}


class ReconfSB3VecEnv(VecEnv):
    """``num_envs`` reach environments of ``task`` (``"kinematic"`` or ``"physics"``)."""

    def __init__(self, task: str, num_envs: int = 1, **settings: Any) -> None:
        self._b = BatchedReach(task, num_envs, settings)
        self.render_mode = None
        super().__init__(self._b.num_envs, self._b.single_observation_space, self._b.single_action_space)
        self._seed: int | None = None
        self._actions: np.ndarray | None = None
        self._start = time.time()
        self.observation_names = self._b.observation_names
        self.nominal_goal_mm = self._b.nominal_goal_mm
        self.goal_radius_mm = self._b.goal_radius_mm

    # -- design ---------------------------------------------------------------------------
    def set_design(self, mean: Any, std: Any, goal_gain: Any = None) -> None:
        self._b.set_design(mean, std, goal_gain)

    def design(self) -> dict[str, np.ndarray]:
        return self._b.design()

    # -- VecEnv ---------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        obs = self._b.reset(self._seed, self._options[0] if self._options and self._options[0] else None)
        self._seed = None
        self._reset_options()
        return obs.astype(np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        assert self._actions is not None, "step_async() first"
        d = self._b.step(self._actions)
        self._actions = None
        done = d["done"]
        infos: list[dict[str, Any]] = []
        names = self._b.term_names
        for i in range(self.num_envs):
            info: dict[str, Any] = {f"reward_{n}": float(d["terms"][i, j]) for j, n in enumerate(names)}
            info["distance_mm"] = float(d["distance_mm"][i])
            if d["errors"][i] is not None:
                info["error"] = d["errors"][i]
            if done[i]:
                info["is_success"] = bool(d["ep_success"][i])
                info["terminal_observation"] = d["final_obs"][i].astype(np.float32)
                info["TimeLimit.truncated"] = bool(d["truncated"][i] and not d["terminated"][i])
                info["episode"] = {
                    "r": float(d["ep_return"][i]),
                    "l": int(d["ep_length"][i]),
                    "t": round(time.time() - self._start, 6),
                }
                info["design_raw"] = d["ep_design_raw"][i].copy()
                info["stiffness"] = d["ep_stiffness"][i].copy()
                info["goal_mm"] = d["ep_goal_mm"][i].copy()
                info["final_distance_mm"] = float(d["ep_final_distance_mm"][i])
            infos.append(info)
        return d["obs"].astype(np.float32), d["reward"].astype(np.float32), done.copy(), infos

    def close(self) -> None:
        pass

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        # The design is shared by the batch: set once, reported per index.
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]


def make_sb3_vec_env(env_id: str, num_envs: int = 1, **settings: Any) -> ReconfSB3VecEnv:
    """The SB3 vector environment of a registered reconf id."""
    try:
        task = _IDS[env_id]
    except KeyError:
        raise ValueError(f"unknown environment {env_id!r}: one of {sorted(_IDS)}") from None
    return ReconfSB3VecEnv(task, num_envs, **settings)
