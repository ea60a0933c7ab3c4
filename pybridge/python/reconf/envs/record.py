"""``RecordMcap``: a Gymnasium wrapper that records a reconf environment to an MCAP file.

Every reset and step goes to the file as it happens: the stack's frames and 3D scene (plates,
links, tendons, obstacles, goal, payload), tendon displacements and tensions, diagonals and
SVJ angles, the action, the reward and each of its terms, and a ``foxglove.Log`` line per
episode. Log times are the episode clock (the physics task's simulation time; kinematic
steps are spaced 0.1 s), episodes one after another on one axis; publish times the wall
clock. Open the file in Foxglove, or read it with the ``mcap`` package.

The file is chunked, compressed and flushed at least every half second, so a run killed at
any moment loses at most that; ``close()`` (or leaving a ``with`` block, or the interpreter
exiting) writes the summary and the index, and ``reconf-cli mcap recover`` repairs a file
that was cut short.
"""

from __future__ import annotations

import json
import os
from typing import Any

import gymnasium as gym

from reconf import _native
from reconf._native import InvalidParameterError

__all__ = ["RecordMcap"]


class RecordMcap(gym.Wrapper):
    """Records the wrapped reconf environment to ``path`` (``.mcap``).

    ``compression``: ``"zstd"`` (default), ``"lz4"`` or ``"none"``; ``metadata``: extra
    string entries for the file's ``reconf.run`` metadata record."""

    def __init__(self, env: gym.Env, path: str | os.PathLike[str], compression: str = "zstd",
                 metadata: dict[str, str] | None = None) -> None:
        super().__init__(env)
        core = getattr(env.unwrapped, "_core", None)
        if not isinstance(core, _native.EnvCore):
            raise InvalidParameterError(f"RecordMcap records reconf environments; got {type(env.unwrapped).__name__}")
        self._core = core
        self.path = os.fspath(path)
        meta = {"env_id": str(env.spec.id) if env.spec is not None else type(env.unwrapped).__name__,
                "settings": json.dumps(getattr(env.unwrapped, "settings", {}), sort_keys=True, default=str)}
        meta.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._rec = _native.McapRecorder(self.path, core, compression, "reconf.envs.RecordMcap", meta)
        self._episode = 0
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._episode += 1
        self._steps = 0
        self._rec.reset(self._core)
        return obs, info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        self._rec.step(self._core)
        if "error" in info:
            self._rec.log(self._core, "error", f"model failure: {info['error']}")
        if terminated or truncated:
            outcome = "success" if info.get("is_success") else ("truncated" if truncated else "terminated")
            self._rec.log(self._core, "info", f"episode {self._episode}: {outcome} after {self._steps} steps, "
                                              f"{float(info.get('distance_mm', float('nan'))):.2f} mm from the goal")
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Finishes the file (summary and index), then closes the environment."""
        if not self._rec.closed:
            self.summary = dict(self._rec.close())
        super().close()

    @property
    def closed(self) -> bool:
        """Whether the file is finished."""
        return bool(self._rec.closed)
