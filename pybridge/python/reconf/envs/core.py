"""What every reconf environment shares over its Rust core (``EnvCore`` for one environment,
``BatchCore`` for a batch): the design distribution, the reset options, the seeding of the
first reset and the single environment's Gymnasium face.

The design (``design_names``, bounds ``design_bounds``) is set per episode with
``reset(options={"design": [...]})`` (``"stiffness"`` is the same option, the reach tasks'
name for it); without it the episode draws from the environment's design distribution
(:meth:`DesignMixin.set_design`). ``options={"goal_mm": [x, y, z]}`` fixes a reach task's
goal for that episode.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from reconf import _native

__all__ = ["OBS_BOUND", "CoreEnv", "DesignMixin"]

#: Bound of every observation entry (mm, mm/s, rad, N·m/rad: all far inside it).
OBS_BOUND = 1.0e4


class DesignMixin:
    """The design distribution and reset options over ``self._core`` (an ``EnvCore`` or a
    ``BatchCore``), with the constructor keywords in ``self._settings``."""

    _core: Any
    _settings: dict[str, Any]
    _seeded: bool = False

    @property
    def design_len(self) -> int:
        """Number of design entries (the reach tasks: SVJ stiffnesses, 3 per module)."""
        return int(self._core.design_len)

    @property
    def design_names(self) -> list[str]:
        """Each design entry's name."""
        return list(self._core.design_names)

    @property
    def design_bounds(self) -> np.ndarray:
        """Each design entry's ``[lo, hi]`` (``design_len x 2``)."""
        return np.asarray(self._core.design_bounds, float)

    @property
    def max_steps(self) -> int:
        """Step limit of an episode."""
        return int(self._core.max_steps)

    @property
    def nominal_goal_mm(self) -> np.ndarray:
        """The nominal goal, mm (the origin for a task without a goal)."""
        return np.asarray(self._core.nominal_goal_mm)

    @property
    def goal_radius_mm(self) -> float:
        """Radius of the ball goals are drawn from (0: fixed goal), mm."""
        return float(self._settings.get("goal_radius_mm", 0.0))

    def design(self) -> dict[str, np.ndarray]:
        """The design distribution: ``mean``, ``std`` and ``goal_gain`` (``design_len x 3``)."""
        return dict(self._core.design())

    def set_design(self, mean: Any, std: Any, goal_gain: Any = None) -> None:
        """Draw each later episode's design from N(mean + goal_gain @ x, std^2), clipped to
        ``design_bounds``, where x is the goal's offset from the nominal goal over the goal
        radius (zero for a fixed goal; a task without a goal takes no gain)."""
        g = None if goal_gain is None else np.asarray(goal_gain, dtype=float).ravel().tolist()
        self._core.set_design(np.asarray(mean, float).tolist(), np.asarray(std, float).tolist(), g)

    def _parse_reset_options(self, options: dict[str, Any] | None) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The design and goal a reset's ``options`` fix (None where they draw)."""
        options = dict(options or {})
        design = options.pop("design", None)
        stiffness = options.pop("stiffness", None)
        goal = options.pop("goal_mm", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}: use 'design' (or 'stiffness') and 'goal_mm'")
        if design is not None and stiffness is not None:
            raise ValueError("give the design once: 'design' or 'stiffness'")
        design = design if design is not None else stiffness
        return (None if design is None else np.asarray(design, float),
                None if goal is None else np.asarray(goal, float))

    def _core_seed(self, seed: int | None) -> int | None:
        """The seed for the core: the given one, or a fresh one at the first reset; None later
        (the core's stream continues)."""
        if seed is None and not self._seeded:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> np.uint64(1))
        self._seeded = True
        return None if seed is None else int(seed)


class CoreEnv(DesignMixin, gym.Env):
    """One environment of task ``_task`` over an ``EnvCore``. Every setting is a constructor
    keyword (those of the task's Rust config); an unknown one is refused by name."""

    metadata: dict[str, Any] = {"render_modes": []}
    _task = ""

    def __init__(self, **settings: Any) -> None:
        self._settings = dict(settings)
        self._core = _native.EnvCore(json.dumps({"task": self._task, **settings}))
        self.observation_names: list[str] = list(self._core.observation_names)
        self.term_names: list[str] = list(self._core.term_names)
        n = len(self.observation_names)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (n,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (int(self._core.action_len),), np.float32)
        self._seeded = False

    @property
    def settings(self) -> dict[str, Any]:
        """The constructor keywords."""
        return dict(self._settings)

    @property
    def stiffness(self) -> np.ndarray:
        """The present episode's design (the reach tasks: SVJ stiffnesses, N·m/rad)."""
        return np.asarray(self._core.stiffness)

    def _reset_info(self) -> dict[str, Any]:
        return {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        design, goal = self._parse_reset_options(options)
        obs = self._core.reset(
            seed=self._core_seed(seed),
            stiffness=None if design is None else design.tolist(),
            goal_mm=None if goal is None else goal.tolist(),
        )
        return obs.astype(np.float32), self._reset_info()

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self._core.step(np.asarray(action, dtype=np.float64).reshape(-1))
        return obs.astype(np.float32), float(reward), bool(terminated), bool(truncated), info

    # -- pickling: the settings and the design distribution ------------------------------
    def __getstate__(self) -> dict[str, Any]:
        return {"settings": self._settings, "design": self.design()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["settings"])
        d = state["design"]
        self.set_design(d["mean"], d["std"], d["goal_gain"])
