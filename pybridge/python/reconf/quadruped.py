"""Co-optimised gaits of the quadruped (``reconf/QuadrupedLocomotion-v0``): PPO with the
chapter 4 settings and the design distribution of :mod:`reconf.coopt` over the leg stiffness,
displacement, cycle period and motor speed, and the comparison with the hand-tuned walking
gait in the same simulation.

``reconf-train-quadruped --steps N --out DIR [--design coopt|coopt-hand|hand|fixed:d1,...,d7]`` trains
and writes ``DIR/policy.zip``, ``vecnormalize.pkl``, ``design.json`` (mean and std),
``progress.csv`` and TensorBoard logs, ``training.svg``, then ``DIR/results.json`` and ``DIR/gaits.svg``: speed
(mm/s), energy per metre (J/m), falls and return of the learned gait and of the hand gait,
and one episode of each as ``learned.mcap`` and ``hand.mcap`` (Foxglove).
Needs the ``train`` extra.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from reconf.envs.locomotion import QuadrupedLocomotionEnv, hand_walk_action

__all__ = ["design_distribution", "evaluate_gait", "main", "plot_training", "train"]


def _make(settings: dict[str, Any]):
    def build() -> QuadrupedLocomotionEnv:
        return QuadrupedLocomotionEnv(**settings)

    return build


def evaluate_gait(env: QuadrupedLocomotionEnv, design: np.ndarray, policy: Any = None, episodes: int = 1,
                  seed: int = 0, record: str | None = None) -> dict[str, Any]:
    """Plays ``policy`` (a callable ``obs -> action``; the hand walking pattern when None) with
    ``design`` for ``episodes`` full episodes: speed (mm/s), energy per metre (J/m), falls, the
    mean return, the heading change (deg) and lateral drift (mm, across the start heading) per
    episode, and the first episode's forward travel over time (s, mm). ``record`` writes
    the first episode to that MCAP file."""
    speeds, per_m, returns, falls, turns, lateral = [], [], [], 0, [], []
    trace: list[tuple[float, float]] = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k, options={"design": list(design)})
        if record and k == 0:
            env.start_recording(record, {"design": json.dumps([float(v) for v in design]),
                                         "policy": "hand walking pattern" if policy is None else "learned"})
        ret, energy, forward, t = 0.0, 0.0, 0.0, 0.0
        com0, heading0, _ = env.pose()
        while True:
            a = hand_walk_action(env.time_s, design[5]) if policy is None else policy(obs)
            obs, r, term, trunc, info = env.step(a)
            ret += r
            energy -= info["reward_energy"]
            forward = info["forward_mm"]
            t = env.time_s
            if k == 0:
                trace.append((t, forward))
            if term or trunc:
                falls += int(term)
                break
        if record and k == 0:
            env.stop_recording()
        com1, heading1, _ = env.pose()
        turns.append(float(np.degrees((heading1 - heading0 + np.pi) % (2 * np.pi) - np.pi)))
        dx, dy = com1[0] - com0[0], com1[1] - com0[1]
        lateral.append(float(-dx * np.sin(heading0) + dy * np.cos(heading0)))
        speeds.append(forward / max(t, 1e-9))
        per_m.append(energy / max(forward * 1e-3, 1e-6) if forward > 0 else float("inf"))
        returns.append(ret)
    return {"design": [float(v) for v in design], "speed_mm_s": float(np.mean(speeds)),
            "energy_j_per_m": float(np.mean(per_m)), "falls": falls, "episodes": episodes,
            "return": float(np.mean(returns)), "heading_change_deg": float(np.mean(turns)),
            "lateral_drift_mm": float(np.mean(lateral)), "trace": trace}


def design_distribution(design: str, env: QuadrupedLocomotionEnv, seed: int = 0) -> Any:
    """The design distribution that ``--design`` names: ``coopt`` starts at a random mean
    with a quarter of each range as spread (the thesis's start); ``coopt-hand`` starts at the
    hand walking gait's design with a tenth of each range, so that a residual policy under a
    heading penalty starts from a straight gait (from a random mean the residual gait turns,
    and standing still is then the nearest optimum). None for a held design (``hand``,
    ``fixed:...``)."""
    from reconf.coopt import DesignDistribution

    lo, hi = env.design_bounds[:, 0], env.design_bounds[:, 1]
    if design == "coopt":
        return DesignDistribution.initial(env.design_len, seed=seed, bounds=(lo, hi))
    if design == "coopt-hand":
        return DesignDistribution(mean=np.asarray(env.hand_walk_design, float).copy(), std=0.1 * (hi - lo),
                                  goal_gain=np.zeros((env.design_len, 3)), bounds=(lo, hi))
    if design == "hand" or design.startswith("fixed:"):
        return None
    raise ValueError(f"unknown design {design!r}: coopt, coopt-hand, hand or fixed:d1,...,d{env.design_len}")


def train(steps: int, out: str, design: str = "coopt", seed: int = 0, num_envs: int = 2, n_steps: int = 256,
          batch_size: int = 128, lr: float = 2.5e-4, ent_start: float = 0.02, ent_end: float = 0.001,
          gamma: float = 0.99, progress: bool = True, env_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """Trains, saves into ``out`` and compares the learned gait with the hand gait."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor, VecNormalize

    from reconf.coopt import CoOptimisation, LinearEntropy

    torch.set_num_threads(1)
    out_path = Path(out)
    out_path.mkdir(parents=True, exist_ok=True)
    settings = dict(env_kwargs or {})
    probe = QuadrupedLocomotionEnv(**settings)
    n = probe.design_len
    dist = design_distribution(design, probe, seed)
    fixed = probe.hand_walk_design
    if dist is None and design != "hand":
        fixed = np.asarray([float(v) for v in design.removeprefix("fixed:").split(",")])
        if fixed.shape != (n,):
            raise ValueError(f"--design fixed: needs {n} numbers ({', '.join(probe.design_names)})")
    vec_cls = SubprocVecEnv if num_envs > 1 else DummyVecEnv
    venv = VecMonitor(vec_cls([_make(settings) for _ in range(num_envs)]))
    if dist is None:
        venv.env_method("set_design", fixed, np.zeros(n))
    venv.seed(seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=gamma)
    run_settings = {"env_id": "reconf/QuadrupedLocomotion-v0", "env_kwargs": settings, "design": design, "steps": steps,
                    "seed": seed, "num_envs": num_envs,
                    "ppo": {"lr": [lr, 0.0], "ent_coef": [ent_start, ent_end], "n_steps": n_steps,
                            "batch_size": batch_size, "gamma": gamma, "net_arch": [64, 64], "activation": "ReLU"}}
    (out_path / "settings.json").write_text(json.dumps(run_settings, indent=1))
    model = PPO("MlpPolicy", venv, learning_rate=lambda p: lr * p, n_steps=n_steps, batch_size=batch_size,
                gamma=gamma, ent_coef=ent_start, seed=seed, verbose=0, device="cpu",
                policy_kwargs={"net_arch": [64, 64], "activation_fn": torch.nn.ReLU})
    model.set_logger(configure(str(out_path), ["csv", "tensorboard"]))
    callbacks: list[Any] = [LinearEntropy(ent_start, ent_end)]
    if dist is not None:
        callbacks.append(CoOptimisation(dist, min_episodes=8, save_path=str(out_path / "design.json")))
    started = time.time()
    try:
        model.learn(total_timesteps=steps, callback=CallbackList(callbacks), progress_bar=progress)
    finally:
        model.logger.close()
    wall = time.time() - started
    model.save(str(out_path / "policy.zip"))
    venv.save(str(out_path / "vecnormalize.pkl"))
    learned = dist.mean if dist is not None else fixed
    if dist is not None:
        dist.save(str(out_path / "design.json"))
    venv.training = False
    venv.norm_reward = False

    def policy(obs: np.ndarray) -> np.ndarray:
        a, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
        return a[0]

    learned_gait = evaluate_gait(probe, learned, policy, episodes=3, seed=seed + 1000,
                                 record=str(out_path / "learned.mcap"))
    hand = evaluate_gait(probe, probe.hand_walk_design, record=str(out_path / "hand.mcap"))
    hand_learned_design = evaluate_gait(probe, learned)
    result = {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall, "learned": learned_gait,
              "hand_walk": hand, "hand_pattern_with_learned_design": hand_learned_design,
              "design_names": probe.design_names}
    (out_path / "results.json").write_text(json.dumps(result, indent=1))
    _plot(result, str(out_path / "gaits.svg"))
    plot_training(str(out_path), str(out_path / "training.svg"))
    venv.close()
    return result


def _plot(result: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for key, label in [("learned", "learned (policy + design)"), ("hand_walk", "hand walking gait"),
                       ("hand_pattern_with_learned_design", "hand pattern, learned design")]:
        tr = np.asarray(result[key]["trace"])
        if len(tr):
            ax.plot(tr[:, 0], tr[:, 1], label=f"{label}: {result[key]['speed_mm_s']:.1f} mm/s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("forward travel (mm)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_training(run: str, path: str) -> None:
    """Training curve of a run folder: the mean episode return and the design mean's
    displacement, cycle period and motor speed over the environment steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    df = pd.read_csv(Path(run) / "progress.csv")
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    steps = df["time/total_timesteps"]
    ax.plot(steps, df["rollout/ep_rew_mean"], color="tab:blue")
    ax.set_ylabel("episode return (10 s)")
    d = df.dropna(subset=["design/mean_5"]) if "design/mean_5" in df else df.iloc[0:0]
    for col, label in [("design/mean_5", "displacement (mm)"), ("design/mean_6", "cycle (s)"),
                       ("design/mean_7", "motor speed / 5 (mm/s)")]:
        if col in d:
            y = d[col] / (5.0 if col.endswith("7") else 1.0)
            bx.plot(d["time/total_timesteps"], y, label=label)
    if len(d):
        stiff = d[[f"design/mean_{j}" for j in range(1, 5)]].mean(axis=1) * 10
        bx.plot(d["time/total_timesteps"], stiff, label="mean leg stiffness x 10 (N·m/rad)")
        bx.legend(fontsize=7)
    bx.set_xlabel("environment steps (0.1 s)")
    bx.set_ylabel("design mean")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="reconf-train-quadruped", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=200_000, help="environment steps (0.1 s each)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--design", default="coopt", help="coopt (random start), coopt-hand (from the hand gait's design), hand, or fixed:d1,...,d7 (design_names order)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-envs", type=int, default=2, help="environments in subprocesses (one per core)")
    p.add_argument("--n-steps", type=int, default=256, help="PPO rollout steps per environment")
    p.add_argument("--base-gait", default="none", choices=["none", "hand_walk"],
                   help="what the actions are added to: none, or the hand walking pattern (a residual policy)")
    p.add_argument("--max-steps", type=int, default=100, help="episode length in 0.1 s steps")
    p.add_argument("--heading-per-rad", type=float, default=0.0,
                   help="penalty per radian turned from the start heading, every step (0: a gait may curve)")
    p.add_argument("--robot", metavar="FILE.toml", help="robot file (default: the built-in calibrated robot)")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    env_kwargs = {"base_gait": a.base_gait, "max_steps": a.max_steps, "heading_per_rad": a.heading_per_rad}
    if a.robot:
        with open(a.robot, encoding="utf-8") as f:
            env_kwargs["robot_toml"] = f.read()
    r = train(a.steps, a.out, a.design, a.seed, a.num_envs, a.n_steps, progress=not a.no_progress,
              env_kwargs=env_kwargs)
    print(json.dumps({k: r[k] for k in ("steps", "wall_s", "steps_per_s")} | {
        k: {m: r[k][m] for m in ("speed_mm_s", "energy_j_per_m", "falls", "heading_change_deg", "design")}
        for k in ("learned", "hand_walk", "hand_pattern_with_learned_design")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
