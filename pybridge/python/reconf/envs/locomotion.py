"""``reconf/QuadrupedLocomotion-v0``: the four-leg origami robot (section 2.4) walking under a
policy, with its design co-optimised (the thesis's future work, chapter 5).

The robot starts each episode in the walking configuration (central body contracted, module 1
of every leg collapsed and rigid, module 2's walking SVJ held soft), prepared once per
environment by the same set-up sequence ``reconf-cli simulate-robot --gait walk`` runs.

Action (4, in [-1, 1]), every 0.1 s: the target of each leg's tendon (FL, FR, RL, RR), from
released (-1) to the design's displacement (+1). The targets go to the controller as motor
moves at the design's motor speed.

Observation (29): each leg tendon's winding and target (mm); the centre of mass's forward
and lateral speed over the last step (mm/s, along and across the start heading); its height
(mm); the heading change (rad); the front and rear bodies' roll and pitch (rad); the phase
clock ``sin, cos(2 pi t / cycle_s)``; each foot's height (mm); the design. Names with units are
in ``observation_names``.

Design (7, ``design_names``, bounds ``design_bounds``): the soft SVJ stiffness of each leg's
module 2 (N·m/rad), the displacement (mm), the cycle period of the phase clock (s) and the
motor speed (mm/s). Set per episode with ``reset(options={"design": [...]})``; without it the
episode draws from the environment's Gaussian design distribution (``set_design(mean,
std)``; default: the hand-tuned walking gait's design, fixed).

Reward = ``forward`` (mm travelled forward by the centre of mass along the start heading) +
``energy`` (-1 per J of motor work and heater energy) + ``fall`` (-100 when a body tilts past
45 deg, which ends the episode: ``terminated``) + ``heading`` (-``heading_per_rad`` per radian
turned from the start heading, every step; 0 by default, so a gait may curve). ``truncated`` at ``max_steps`` (100 steps, 10 s). Each term is
``info["reward_<term>"]``; ``info["forward_mm"]`` is the distance walked so far.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from reconf import _native

__all__ = ["QuadrupedLocomotionEnv", "hand_walk_action"]

#: Bound of every observation entry (mm, mm/s, rad, N·m/rad: all far inside it).
OBS_BOUND = 1.0e4


def hand_walk_action(t_s: float, cycle_s: float) -> np.ndarray:
    """The walking sequencer's pattern (FR + RL pull a quarter cycle, release a quarter, then
    FL + RR) at time ``t_s`` of the episode, as the four actions."""
    return np.asarray(_native.LocomotionCore.hand_walk_action(float(t_s), float(cycle_s)))


class QuadrupedLocomotionEnv(gym.Env):
    """See the module docs. Every setting is a constructor keyword (those of the Rust
    ``LocomotionConfig``: ``robot_toml``, ``max_steps``, ``forward_per_mm``, ``energy_per_j``,
    ``fall_penalty``, ``fall_tilt_deg``, ``heading_per_rad``, ``settle_s``, ``base_gait``); an unknown one is
    refused by name. ``base_gait="hand_walk"`` adds the actions to the hand walking pattern
    (a residual policy that starts from a walking gait); the default ``"none"`` sends them
    straight to the tendons."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, **settings: Any) -> None:
        self._settings = dict(settings)
        self._core = _native.LocomotionCore(json.dumps(settings))
        self.observation_names: list[str] = list(self._core.observation_names)
        self.term_names: list[str] = list(self._core.term_names)
        self.design_names: list[str] = list(self._core.design_names)
        self.design_bounds = np.asarray(self._core.design_bounds, float)
        self.hand_walk_design = np.asarray(self._core.hand_walk_design, float)
        n = len(self.observation_names)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (n,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self._mean = self.hand_walk_design.copy()
        self._std = np.zeros_like(self._mean)
        self._design = self._mean.copy()
        self._raw = self._mean.copy()
        self._rng = np.random.default_rng()
        self._steps = 0
        self._return = 0.0
        self._running = False
        # The co-optimisation's interface (no goal: the nominal goal is the origin).
        self.nominal_goal_mm = np.zeros(3)
        self.goal_radius_mm = 0.0

    # -- design ---------------------------------------------------------------------------
    @property
    def settings(self) -> dict[str, Any]:
        """The constructor keywords."""
        return dict(self._settings)

    @property
    def design_len(self) -> int:
        return len(self.design_names)

    @property
    def max_steps(self) -> int:
        return int(self._core.max_steps)

    @property
    def design(self) -> np.ndarray:
        """The present episode's design (``design_names`` order)."""
        return self._design.copy()

    def set_design(self, mean: Any, std: Any, goal_gain: Any = None) -> None:
        """The Gaussian each later episode's design is drawn from (clipped to the bounds);
        ``goal_gain`` is accepted for the co-optimisation's interface and must be zero."""
        mean = np.asarray(mean, float)
        std = np.asarray(std, float)
        lo, hi = self.design_bounds[:, 0], self.design_bounds[:, 1]
        if mean.shape != (self.design_len,) or std.shape != (self.design_len,):
            raise _native.InvalidParameterError(f"design mean and std need {self.design_len} entries each")
        if not (np.all(np.isfinite(mean)) and np.all(mean >= lo) and np.all(mean <= hi)):
            raise _native.InvalidParameterError(f"design mean {mean.tolist()} outside the bounds {self.design_bounds.tolist()}")
        if not (np.all(np.isfinite(std)) and np.all(std >= 0)):
            raise _native.InvalidParameterError("design std must be finite and >= 0")
        if goal_gain is not None and np.any(np.asarray(goal_gain, float) != 0):
            raise _native.InvalidParameterError("the locomotion task has no goal: goal_gain must be zero")
        self._mean, self._std = mean, std

    # -- gymnasium ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        options = options or {}
        design = options.get("design", options.get("stiffness"))
        if design is not None:
            self._raw = np.asarray(design, float)
            self._design = self._raw.copy()
        else:
            self._raw = self._mean + self._std * self._rng.standard_normal(self.design_len)
            self._design = np.clip(self._raw, self.design_bounds[:, 0], self.design_bounds[:, 1])
        obs = self._core.reset(self._design.tolist())
        self._steps, self._return, self._running = 0, 0.0, True
        return obs.astype(np.float32), {"design": self._design.copy()}

    def step(self, action: Any):
        if not self._running:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, float).reshape(-1)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise _native.InvalidParameterError(f"action {a.tolist()}: give four finite numbers in [-1, 1]")
        info: dict[str, Any] = {}
        try:
            obs, terms, fallen, forward_mm = self._core.step(np.clip(a, -1.0, 1.0))
        except RuntimeError as e:  # the simulation failed: the episode is cut, not the run
            obs = np.zeros(self.observation_space.shape, np.float32)
            terms, fallen, forward_mm = [0.0] * len(self.term_names), False, float("nan")
            info["error"] = str(e)
        reward = float(sum(terms))
        self._steps += 1
        self._return += reward
        terminated = bool(fallen)
        truncated = (self._steps >= self.max_steps or "error" in info) and not terminated
        for name, v in zip(self.term_names, terms):
            info[f"reward_{name}"] = float(v)
        info["forward_mm"] = float(forward_mm)
        info["fallen"] = terminated
        info["is_success"] = False
        if terminated or truncated:
            self._running = False
            info["is_success"] = not terminated and "error" not in info
            info["design_raw"] = self._raw.copy()
            info["stiffness"] = self._design.copy()
            info["goal_mm"] = self.nominal_goal_mm.copy()
            info["episode_record"] = {"r": self._return, "l": self._steps, "forward_mm": float(forward_mm),
                                      "design": self._design.tolist()}
        return np.asarray(obs, np.float32), reward, terminated, truncated, info

    @property
    def time_s(self) -> float:
        """Time in the episode, s."""
        return float(self._core.time_s)

    def pose(self) -> tuple[list[float], float, list[list[float]]]:
        """Centre of mass (mm), heading (rad) and the four feet (mm) now."""
        return self._core.pose()

    # -- recording --------------------------------------------------------------------------
    def start_recording(self, path: str, metadata: dict[str, str] | None = None) -> None:
        """Records every later step to an MCAP file for Foxglove (``/tf``, ``/scene``, ``/robot``,
        ``/log``, as ``reconf-cli simulate-robot --record``) until :meth:`stop_recording`."""
        self._core.start_recording(str(path), metadata)

    def stop_recording(self) -> int:
        """Finishes the recording; returns the number of messages written."""
        return int(self._core.stop_recording())

    def close(self) -> None:
        self.stop_recording()
        super().close()

    # -- pickling: rebuilt from the settings and the design distribution ---------------
    def __getstate__(self) -> dict[str, Any]:
        return {"settings": self._settings, "mean": self._mean, "std": self._std}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["settings"])
        self.set_design(state["mean"], state["std"])
