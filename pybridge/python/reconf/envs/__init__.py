"""Gymnasium environments of chapter 4, registered when ``reconf`` is imported:

* ``reconf/OrigamiReachKinematic-v0`` (:class:`OrigamiReachKinematicEnv`, section 4.2.2);
* ``reconf/OrigamiReachPhysics-v0`` (:class:`OrigamiReachPhysicsEnv`, section 4.3);
* ``reconf/QuadrupedLocomotion-v0`` (:class:`QuadrupedLocomotionEnv`, section 2.4 and
  chapter 5: the walking robot under a policy, design co-optimised).

:class:`RecordMcap` records an environment to an MCAP file (a 3D scene in Foxglove).
``gymnasium.make_vec(id, num_envs=N)`` returns :class:`ReconfVectorEnv`, stepped in Rust over
all cores; ``reconf.envs.sb3.make_sb3_vec_env(id, N)`` the Stable-Baselines3 face of the same
core (needs the ``train`` extra).
"""

from __future__ import annotations

import gymnasium as gym

from reconf.envs.locomotion import QuadrupedLocomotionEnv
from reconf.envs.reach import OrigamiReachKinematicEnv, OrigamiReachPhysicsEnv
from reconf.envs.record import RecordMcap
from reconf.envs.vector import ReconfVectorEnv

__all__ = ["KINEMATIC_ID", "PHYSICS_ID", "QUADRUPED_ID", "OrigamiReachKinematicEnv", "OrigamiReachPhysicsEnv",
           "QuadrupedLocomotionEnv", "RecordMcap", "ReconfVectorEnv"]

KINEMATIC_ID = "reconf/OrigamiReachKinematic-v0"
PHYSICS_ID = "reconf/OrigamiReachPhysics-v0"
QUADRUPED_ID = "reconf/QuadrupedLocomotion-v0"


def _register() -> None:
    if KINEMATIC_ID not in gym.registry:
        gym.register(
            id=KINEMATIC_ID,
            entry_point="reconf.envs.reach:OrigamiReachKinematicEnv",
            vector_entry_point="reconf.envs.vector:kinematic_vector_entry_point",
        )
    if PHYSICS_ID not in gym.registry:
        gym.register(
            id=PHYSICS_ID,
            entry_point="reconf.envs.reach:OrigamiReachPhysicsEnv",
            vector_entry_point="reconf.envs.vector:physics_vector_entry_point",
        )
    if QUADRUPED_ID not in gym.registry:
        gym.register(
            id=QUADRUPED_ID,
            entry_point="reconf.envs.locomotion:QuadrupedLocomotionEnv",
            vector_entry_point="reconf.envs.vector:locomotion_vector_entry_point",
        )


_register()
