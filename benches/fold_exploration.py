"""Env steps per second of the kinematic reach environment while a policy explores a deep
two-tendon fold, beside a shallow random walk in the same run (single env, Gymnasium API).

The fold: two tendons pulled at the full action for 40 steps (the third stays slack), then
small random moves (uniform in +-0.3 of the action) of those two tendons, or of all three,
until the episode's step limit (150). Every pair of tendons and both variants take turns,
one episode each, on the environment's default design or (``--random-designs``) on a
stiffness vector drawn uniformly in 0.4-2.5 N·m/rad per episode, as a co-optimisation's design
distribution explores. The walk: uniform random
actions in [-1, 1]. No obstacle and no collision ends an episode, so that the folds run to the
step limit. Prints the rates, their ratio and the slowest single steps.

Usage (from the repository root, after `cd pybridge && ../.venv/bin/maturin develop --release`):
    .venv/bin/python benches/fold_exploration.py [--episodes 24] [--seed 0] [--random-designs]
"""

from __future__ import annotations

import argparse
import itertools
import time

import gymnasium as gym
import numpy as np

import reconf  # noqa: F401  (registers the ids)

FULL_PULL_STEPS = 40
SMALL = 0.3


def reset(env: gym.Env, rng: np.random.Generator, random_designs: bool) -> None:
    options = {"stiffness": rng.uniform(0.4, 2.5, env.unwrapped.design_len)} if random_designs else None
    env.reset(seed=int(rng.integers(1 << 31)), options=options)


def walk(env: gym.Env, rng: np.random.Generator, episodes: int, random_designs: bool) -> tuple[int, float, float]:
    steps, seconds, slowest = 0, 0.0, 0.0
    for _ in range(episodes):
        reset(env, rng, random_designs)
        done = False
        while not done:
            action = rng.uniform(-1.0, 1.0, 3).astype(np.float32)
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            dt = time.perf_counter() - t0
            steps, seconds, slowest = steps + 1, seconds + dt, max(slowest, dt)
            done = terminated or truncated
    return steps, seconds, slowest


def fold(
    env: gym.Env, rng: np.random.Generator, episodes: int, random_designs: bool
) -> tuple[int, float, float, list[float]]:
    cases = list(itertools.product([(0, 1), (1, 2), (0, 2)], [False, True]))
    steps, seconds, slowest, times = 0, 0.0, 0.0, []
    for e in range(episodes):
        pair, all_three = cases[e % len(cases)]
        reset(env, rng, random_designs)
        pulled = np.full(3, -1.0, dtype=np.float32)
        pulled[list(pair)] = 1.0
        moving = np.ones(3, dtype=bool) if all_three else np.isin(np.arange(3), pair)
        k, done = 0, False
        while not done:
            if k < FULL_PULL_STEPS:
                action = pulled
            else:
                action = np.where(moving, rng.uniform(-SMALL, SMALL, 3), pulled.clip(max=0.0)).astype(np.float32)
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            dt = time.perf_counter() - t0
            steps, seconds, slowest = steps + 1, seconds + dt, max(slowest, dt)
            times.append(dt)
            done = terminated or truncated
            k += 1
    return steps, seconds, slowest, times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=24, help="episodes of each kind (default 24)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--random-designs", action="store_true", help="a uniform design in 0.4-2.5 N·m/rad per episode")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    env = gym.make("reconf/OrigamiReachKinematic-v0", obstacle_1=False, terminate_on_collision=False)
    w_steps, w_seconds, w_slowest = walk(env, rng, args.episodes, args.random_designs)
    f_steps, f_seconds, f_slowest, times = fold(env, rng, args.episodes, args.random_designs)
    w_rate, f_rate = w_steps / w_seconds, f_steps / f_seconds
    print(f"shallow random walk: {w_steps} steps, {w_rate:,.0f} env steps/s, slowest step {1e3 * w_slowest:.2f} ms")
    print(
        f"two-tendon fold explored: {f_steps} steps, {f_rate:,.0f} env steps/s, slowest step {1e3 * f_slowest:.2f} ms, "
        f"99th percentile {1e3 * np.percentile(times, 99):.2f} ms"
    )
    print(f"ratio fold / walk: {f_rate / w_rate:.3f}")


if __name__ == "__main__":
    main()
