"""Environment steps per second of the reach environments, single and batched, beside a
MuJoCo-based Gymnasium environment of the same two-module model, in one run.

The MuJoCo environment loads the MJCF that `reconf-cli simulate --export-mjcf` writes for the
two-module arm (the thesis's MuJoCo model: ball joints with stiffness, `connect` equalities,
spatial tendons with position actuators) and steps it as section 4.3 does: 10 physics steps of
0.01 s per action, desired tendon lengths changed by the action, tension only by switching an
actuator off (its set-point at the present length) while its desired length is not shorter
than the tendon; same observation and reward as `reconf/OrigamiReachPhysics-v0`.

Usage (from the repository root, with the `train` extra and mujoco in the venv):
    cargo build --release -p reconf-cli
    .venv/bin/pip install mujoco==4.0.1
    .venv/bin/python benches/env_throughput.py [--cli target/release/reconf-cli]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time

import gymnasium as gym
import numpy as np

import reconf  # noqa: F401  (registers the ids)


class MujocoReachEnv(gym.Env):
    """The two-module reach task on MuJoCo (see the module docs)."""

    def __init__(self, xml: str, goal_mm=(-50.0, 0.0, 70.0), max_steps: int = 250):
        import mujoco

        self.mj = mujoco
        self.m = mujoco.MjModel.from_xml_path(xml)
        self.d = mujoco.MjData(self.m)
        self.goal = np.asarray(goal_mm) * 1e-3
        self.max_steps = max_steps
        self.plates = [self.m.body(f"plate{k}").id for k in (0, 1)]
        self.observation_space = gym.spaces.Box(-1e4, 1e4, (21,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)

    def _obs(self):
        ee = self.d.site("end_effector").xpos
        eul = []
        for b in self.plates:
            q = self.d.xquat[b]
            w, x, y, z = q
            eul += [np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)),
                    np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))]
        return np.concatenate([self.desired * 1e3, ee * 1e3, self.goal * 1e3, eul, np.ones(6)]).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.mj.mj_resetData(self.m, self.d)
        self.mj.mj_forward(self.m, self.d)
        self.rest = self.d.ten_length.copy()
        self.desired = self.rest.copy()
        self.t = 0
        self.prev_ee = self.d.site("end_effector").xpos.copy()
        self.prev_d = np.linalg.norm(self.prev_ee - self.goal)
        return self._obs(), {}

    def step(self, action):
        self.desired = np.clip(self.desired + np.asarray(action, float) * 1e-3, self.rest - 0.1, self.rest)
        for _ in range(10):
            length = self.d.ten_length
            self.d.ctrl[:] = np.where(self.desired < length, self.desired, length)
            self.mj.mj_step(self.m, self.d)
        ee = self.d.site("end_effector").xpos.copy()
        v = np.linalg.norm(ee - self.prev_ee) / 0.1
        dist = np.linalg.norm(ee - self.goal)
        success = dist < 0.002 and v < 0.001
        r = 15.0 * (self.prev_d - dist) + 2.0 / (1 + 1000 * dist) - (3.0 * v if dist < 0.01 else 0.0) + (400 if success else 0) - 0.1
        self.prev_d, self.prev_ee = dist, ee
        self.t += 1
        return self._obs(), float(r), bool(success), self.t >= self.max_steps and not success, {}


def rate_single(env, steps, seed=0):
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def rate_vector(venv, steps, seed=0):
    rng = np.random.default_rng(seed)
    n = venv.num_envs
    venv.reset(seed=seed)
    rounds = max(steps // n, 1)
    t0 = time.perf_counter()
    for _ in range(rounds):
        venv.step(rng.uniform(-1, 1, (n, 3)).astype(np.float32))
    return rounds * n / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default="target/release/reconf-cli")
    ap.add_argument("--kinematic-steps", type=int, default=40_000)
    ap.add_argument("--physics-steps", type=int, default=4_000)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = []
    k = gym.make("reconf/OrigamiReachKinematic-v0", obstacle_1=False, max_steps=100_000).unwrapped
    rows.append(("kinematic (5 modules)", "single env, Python loop", 1, rate_single(k, args.kinematic_steps)))
    for n in (16, 64):
        v = gym.make_vec("reconf/OrigamiReachKinematic-v0", num_envs=n, obstacle_1=False)
        rows.append(("kinematic (5 modules)", "batched (Rust, rayon)", n, rate_vector(v, args.kinematic_steps)))
    p = gym.make("reconf/OrigamiReachPhysics-v0").unwrapped
    rows.append(("physics (2 modules)", "single env, Python loop", 1, rate_single(p, args.physics_steps)))
    for n in (8, 16):
        v = gym.make_vec("reconf/OrigamiReachPhysics-v0", num_envs=n)
        rows.append(("physics (2 modules)", "batched (Rust, rayon)", n, rate_vector(v, args.physics_steps)))
    with tempfile.TemporaryDirectory() as tmp:
        xml = os.path.join(tmp, "arm.xml")
        subprocess.run([args.cli, "simulate", "--modules", "2", "--tendon-mm", "0,0,0", "--steps", "1",
                        "--export-mjcf", xml], check=True, capture_output=True)
        mj = MujocoReachEnv(xml)
        rows.append(("MuJoCo (2 modules)", "single env, Python loop", 1, rate_single(mj, args.physics_steps)))
        sync = gym.vector.SyncVectorEnv([lambda: MujocoReachEnv(xml) for _ in range(8)])
        rows.append(("MuJoCo (2 modules)", "gymnasium SyncVectorEnv", 8, rate_vector(sync, args.physics_steps)))
        asyn = gym.vector.AsyncVectorEnv([lambda: MujocoReachEnv(xml) for _ in range(2)])
        rows.append(("MuJoCo (2 modules)", "gymnasium AsyncVectorEnv (2 processes)", 2, rate_vector(asyn, args.physics_steps)))
        asyn.close()
    print(f"{os.cpu_count()} cores\n")
    print("| environment | stepping | envs | env steps/s |")
    print("|---|---|---|---|")
    for env, how, n, r in rows:
        print(f"| {env} | {how} | {n} | {r:,.0f} |")


if __name__ == "__main__":
    main()
