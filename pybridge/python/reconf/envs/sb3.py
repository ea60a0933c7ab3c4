"""Stable-Baselines3's ``VecEnv`` over the batched Rust environments (needs the ``train``
extra: ``pip install ./pybridge[train]``). Episodes reset in the step that ends them;
``infos[i]`` then carries ``terminal_observation``, ``TimeLimit.truncated``, ``episode``
(``r``, ``l``, ``t``), ``is_success`` and the episode's ``design_raw``, ``stiffness`` and
``goal_mm`` for the co-optimisation."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from reconf.envs.vector import EPISODE_INFO, STEP_INFO, BatchMixin

__all__ = ["ReconfSB3VecEnv", "make_sb3_vec_env"]

_IDS = {"reconf/OrigamiReachKinematic-v0": "kinematic", "reconf/OrigamiReachPhysics-v0": "physics",
        "reconf/QuadrupedLocomotion-v0": "locomotion"}


def _item(v: Any) -> Any:
    """One environment's entry of a batch array, as SB3's infos hold it."""
    return v.copy() if isinstance(v, np.ndarray) else v.item()


class ReconfSB3VecEnv(BatchMixin, VecEnv):
    """``num_envs`` environments of ``task`` (``"kinematic"``, ``"physics"`` or
    ``"locomotion"``)."""

    def __init__(self, task: str, num_envs: int = 1, **settings: Any) -> None:
        self._init_batch(task, num_envs, settings)
        self.render_mode = None
        super().__init__(int(num_envs), self.single_observation_space, self.single_action_space)
        self._seed: int | None = None
        self._actions: np.ndarray | None = None
        self._start = time.time()

    # -- VecEnv ---------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        obs = self._reset_batch(self._seed, self._options[0] if self._options and self._options[0] else None)
        self._seed = None
        self._reset_options()
        return obs.astype(np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        assert self._actions is not None, "step_async() first"
        d = self._step_batch(self._actions)
        self._actions = None
        done = d["done"]
        # Per step the task's measures (success is reported when an episode ends).
        per_step = {k: src for k, src in STEP_INFO[self._family].items() if k != "is_success"}
        per_episode = {k: src for k, src in EPISODE_INFO[self._family].items() if k not in ("r", "l")}
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info: dict[str, Any] = {f"reward_{n}": float(d["terms"][i, j]) for j, n in enumerate(self.term_names)}
            info.update({k: _item(d[src][i]) for k, src in per_step.items()})
            if d["errors"][i] is not None:
                info["error"] = d["errors"][i]
            if done[i]:
                info["terminal_observation"] = d["final_obs"][i].astype(np.float32)
                info["TimeLimit.truncated"] = bool(d["truncated"][i] and not d["terminated"][i])
                info["episode"] = {
                    "r": float(d["ep_return"][i]),
                    "l": int(d["ep_length"][i]),
                    "t": round(time.time() - self._start, 6),
                }
                info.update({k: _item(d[src][i]) for k, src in per_episode.items()})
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
