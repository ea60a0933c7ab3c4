"""The two reach tasks of chapter 4 as ``gymnasium.Env`` classes over the Rust cores.

Both take every setting as a constructor keyword (the same keywords as the Rust
``KinematicReachConfig`` / ``PhysicsReachConfig``; an unknown one is refused by name), seed
reproducibly (``reset(seed=s)`` restarts the goal and design stream; later resets continue it),
report every reward term in ``info`` (``reward_<term>``, summing to the reward) and keep
``terminated`` (the task ended: success, or a collision in the kinematic task) apart from
``truncated`` (the step limit, or a model failure reported as ``info["error"]``).

The design (SVJ stiffness vector, N·m/rad, 3 per module, within
``reconf.constants.DESIGN_STIFFNESS_RANGE``) is set per episode with
``reset(options={"stiffness": [...]})``; without it the episode draws from the environment's
design distribution (``set_design``; default: every SVJ 1.0 N·m/rad). ``options={"goal_mm": [x,
y, z]}`` fixes the goal of that episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reconf.envs.core import OBS_BOUND, CoreEnv

__all__ = ["OBS_BOUND", "OrigamiReachKinematicEnv", "OrigamiReachPhysicsEnv"]


class _ReachEnv(CoreEnv):
    @property
    def goal_mm(self) -> np.ndarray:
        """The present episode's goal, mm."""
        return np.asarray(self._core.goal_mm)

    def _reset_info(self) -> dict[str, Any]:
        return {"stiffness": self.stiffness, "goal_mm": self.goal_mm}


class OrigamiReachKinematicEnv(_ReachEnv):
    """Section 4.2.2: an N-module arm (5 by default, alternating CW/CCW) on the quasi-static
    three-tendon model reaches the goal (-50, 0, 50) mm around the wall at x = -25 mm (y in
    [-100, 100] mm, z in [80, 300] mm: the thesis prints no extent; ``obstacle_1_z_mm`` and
    ``obstacle_1_y_mm`` change it). ``obstacle_2=True`` adds the wall at x = -60 mm for z in
    [135, 200] mm.

    Observation (float32, ``9 + 6N`` entries, names in ``observation_names``):

    ==================  ======  =====================================================
    entries             unit    meaning
    ==================  ======  =====================================================
    0-2                 mm      tendon displacements D (pull from rest)
    3 .. 3+3N           N·m/rad SVJ stiffnesses S (module by module)
    3+3N .. 3+6N        mm      diagonal lengths B (the shape, Eq. 4.8)
    3+6N .. 6+6N        mm      end effector (centre of the top plate's top surface)
    6+6N .. 9+6N        mm      goal
    ==================  ======  =====================================================

    Action: three numbers in [-1, 1], the change of each tendon displacement in units of
    ``max_step_mm`` (5 mm), clipped to [0, reach].

    Reward (Eq. 4.13): ``-r_c 1(collision) + r_s 1(d < 3 mm) + r_d / (0.2 + d)`` with d in mm,
    ``r_c = collision_penalty = 10``, ``r_s = success_bonus = 20``, ``r_d = distance_scale = 20``
    (the thesis prints none of them). Terms in ``info``: ``reward_collision``,
    ``reward_success``, ``reward_distance``. A collision (any plate or link against an
    obstacle, below the base plane, or against a module two or more places away) ends the
    episode; with ``block_on_collision=True`` the colliding step is undone instead (the arm
    stays where it was, the penalty is paid, the episode goes on). The step limit is 150.
    ``info["is_success"]``: within 3 mm and collision-free.
    """

    _task = "kinematic"


class OrigamiReachPhysicsEnv(_ReachEnv):
    """Section 4.3: a two-module arm (``modules=4`` as section 4.3.2) in the rapier simulation
    reaches the nominal goal (-50, 0, 70) mm (four modules: (-60, 0, 180) mm); ``payload=True``
    mounts the 0.2 kg payload; ``goal_radius_mm=8`` draws the goal uniformly in a ball.

    Observation (float32, ``9 + 6N`` entries, names in ``observation_names``):

    ==================  ======  =====================================================
    entries             unit    meaning
    ==================  ======  =====================================================
    0-2                 mm      desired tendon lengths
    3-5                 mm      end effector
    6-8                 mm      goal
    9 .. 9+3N           rad     X-Y-Z Euler angles of each module's top plate
    9+3N .. 9+6N        N·m/rad SVJ stiffnesses
    ==================  ======  =====================================================

    Action: three numbers in [-1, 1], the change of each desired tendon length in mm per 0.1 s
    control step (10 physics steps of 0.01 s). Tendons pull only.

    Reward (Eqs. 4.14-4.17): ``15 (d_prev - d) + 2 / (1 + 1000 d) - 3 |v| [d < 0.01 m] + 400
    [success] - 0.1`` with d in m and v in m/s; terms ``reward_distance``,
    ``reward_proximity``, ``reward_velocity``, ``reward_success``, ``reward_time``. Success
    (d < 2 mm, 3 mm for four modules, and |v| < 1 mm/s) ends the episode; the step limit is 250.
    """

    _task = "physics"
