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
std)``, read back with ``design()``; default: the hand-tuned walking gait's design, fixed),
in Rust from the environment's seeded stream (``reset(seed=s)`` restarts it). The present
episode's design is ``stiffness`` and ``reset``'s ``info["design"]``.

Reward = ``forward`` (mm travelled forward by the centre of mass along the start heading) +
``energy`` (-1 per J of motor work and heater energy) + ``fall`` (-100 when a body tilts past
45 deg, which ends the episode: ``terminated``) + ``heading`` (-``heading_per_rad`` per radian
turned from the start heading, every step; 0 by default, so a gait may curve). ``truncated`` at ``max_steps`` (100 steps, 10 s). Each term is
``info["reward_<term>"]``; ``info["forward_mm"]`` is the distance walked so far. A model
failure during a step ends the episode (``truncated``, zero observation and reward,
``info["error"]``). ``gymnasium.make_vec(QUADRUPED_ID, num_envs=N)`` steps N of them in Rust
over all cores.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reconf import _native
from reconf.envs.core import CoreEnv

__all__ = ["QuadrupedLocomotionEnv", "hand_walk_action"]


def hand_walk_action(t_s: float, cycle_s: float) -> np.ndarray:
    """The walking sequencer's pattern (FR + RL pull a quarter cycle, release a quarter, then
    FL + RR) at time ``t_s`` of the episode, as the four actions."""
    return np.asarray(_native.hand_walk_action(float(t_s), float(cycle_s)))


class QuadrupedLocomotionEnv(CoreEnv):
    """See the module docs. Every setting is a constructor keyword (those of the Rust
    ``LocomotionConfig``: ``robot_toml``, ``max_steps``, ``forward_per_mm``, ``energy_per_j``,
    ``fall_penalty``, ``fall_tilt_deg``, ``heading_per_rad``, ``settle_s``, ``base_gait``); an unknown one is
    refused by name. ``base_gait="hand_walk"`` adds the actions to the hand walking pattern
    (a residual policy that starts from a walking gait); the default ``"none"`` sends them
    straight to the tendons."""

    _task = "locomotion"

    def __init__(self, **settings: Any) -> None:
        super().__init__(**settings)
        #: The hand-tuned walking gait's design (``design_names`` order).
        self.hand_walk_design = np.asarray(self._core.default_design, float)

    def _reset_info(self) -> dict[str, Any]:
        return {"design": self.stiffness}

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
