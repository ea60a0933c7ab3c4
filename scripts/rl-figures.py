#!/usr/bin/env python3
"""Figures and a summary table for docs/results-rl.md from reconf-train output folders.

    .venv/bin/python scripts/rl-figures.py RUNS_DIR [--out docs/figures] [--cli target/release/reconf-cli]

For every run folder (settings.json, curve.csv, eval_curve.csv, result.json, model.zip) it
draws the training curve (success of the training episodes and of the periodic deterministic
evaluations, episode return), replays 10 evaluation episodes and draws their end-effector
tracks with the goal and the walls, and for kinematic runs draws the final shape of the first
evaluation episode with `reconf-cli solve-shape --plot` (walls included). Prints one markdown
row per run.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reconf.training.reach import evaluate  # noqa: E402


def read_csv(path: Path) -> list[dict[str, float]]:
    if not path.exists():
        return []
    with open(path) as f:
        return [{k: float(v) if v not in ("", None) else float("nan") for k, v in r.items()} for r in csv.DictReader(f)]


def walls(settings: dict) -> list[tuple[float, tuple[float, float]]]:
    kw = settings["env_kwargs"]
    if "Kinematic" not in settings["env_id"]:
        return []
    out = []
    if kw.get("obstacle_1", True):
        out.append((kw.get("obstacle_1_x_mm", -25.0), tuple(kw.get("obstacle_1_z_mm", [80.0, 300.0]))))
    if kw.get("obstacle_2", False):
        out.append((kw.get("obstacle_2_x_mm", -60.0), tuple(kw.get("obstacle_2_z_mm", [135.0, 200.0]))))
    return out


def curve_figure(run: Path, name: str, out: Path) -> None:
    train = read_csv(run / "curve.csv")
    ev = read_csv(run / "eval_curve.csv")
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    if train:
        s = [r["steps"] / 1e6 for r in train]
        ax.plot(s, [r["success_rate"] for r in train], color="tab:red", lw=1, label="success, training episodes (last 100)")
    if ev:
        ax.plot([r["steps"] / 1e6 for r in ev], [r["success_rate"] for r in ev], "o-", color="tab:green", ms=3, lw=1,
                label="success, evaluation (mean design, deterministic)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("success rate")
    if train:
        ax2 = ax.twinx()
        ax2.plot(s, [r["episode_return"] for r in train], color="tab:blue", lw=1, alpha=0.7)
        ax2.set_ylabel("episode return (training)", color="tab:blue")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(name, fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def track_figure(run: Path, name: str, result: dict, settings: dict, out: Path) -> None:
    fig, ax = plt.subplots(1, 2, figsize=(8.0, 3.8))
    for t in result["trajectories"]:
        p = np.array([[s["end_effector_x_mm"], s["end_effector_y_mm"], s["end_effector_z_mm"]] for s in t["steps"]])
        ax[0].plot(p[:, 0], p[:, 2], lw=1, color="tab:red", alpha=0.6)
        ax[1].plot(p[:, 0], p[:, 1], lw=1, color="tab:red", alpha=0.6)
        ax[0].plot(p[-1, 0], p[-1, 2], "r.", ms=4)
        g = t["goal_mm"]
        ax[0].plot(g[0], g[2], "k.", ms=7)
        ax[1].plot(g[0], g[1], "k.", ms=7)
    for x, (z0, z1) in walls(settings):
        ax[0].plot([x, x], [z0, z1], color="0.3", lw=3)
        ax[1].axvline(x, color="0.3", lw=1)
    ax[0].set_xlabel("x (mm)")
    ax[0].set_ylabel("z (mm)")
    ax[1].set_xlabel("x (mm)")
    ax[1].set_ylabel("y (mm)")
    for a in ax:
        a.set_aspect("equal", adjustable="datalim")
    fig.suptitle(f"{name}: end-effector tracks (goal black, last step red), success {result['success_rate']:.0%}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def final_shape(cli: str, settings: dict, result: dict, out: Path) -> None:
    kw = settings["env_kwargs"]
    n = kw.get("modules", 5)
    t = result["trajectories"][0]
    last = t["steps"][-1]
    # Rounded down: a tendon the environment clipped to its reach must not print beyond it.
    d = [last[f"tendon_{i}_displacement_mm"] for i in (1, 2, 3)]
    lines = []
    for m in range(n):
        lines += ["[[modules]]", f'chirality = "{"CW" if m % 2 == 0 else "CCW"}"', ""]
    for x, (z0, z1) in walls(settings):
        lines += ["[[obstacles]]", 'kind = "box"', f"centre_mm = [{x - 0.5}, 0.0, {0.5 * (z0 + z1)}]",
                  f"half_extents_mm = [0.5, 100.0, {0.5 * (z1 - z0)}]", ""]
    with tempfile.TemporaryDirectory() as tmp:
        stack = os.path.join(tmp, "stack.toml")
        Path(stack).write_text("\n".join(lines))
        subprocess.run([cli, "solve-shape", "--stack", stack, "--tendons", "three", "--stiffness",
                        ",".join(f"{v:.4f}" for v in t["stiffness"]), "--tendon-mm", ",".join(f"{math.floor(v * 1e4) / 1e4:.4f}" for v in d),
                        "--plot", str(out)], check=True, capture_output=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs")
    ap.add_argument("--out", default="docs/figures")
    ap.add_argument("--cli", default="target/release/reconf-cli")
    ap.add_argument("--episodes", type=int, default=10)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    print("| run | env steps | train wall (s) | first eval >= 95 % (steps, wall s) | eval: mean design, mean action | eval: sampled design and actions (50) | training episodes (last 100) | design mean (std), N·m/rad |")
    print("|---|---|---|---|---|---|---|---|")
    for run in sorted(p for p in Path(a.runs).iterdir() if (p / "model.zip").exists()):
        name = run.name
        settings = json.loads((run / "settings.json").read_text())
        res = json.loads((run / "result.json").read_text())
        curve_figure(run, name, out / f"rl-{name}-curve.svg")
        ev = evaluate(run, episodes=a.episodes, seed=777)
        track_figure(run, name, ev, settings, out / f"rl-{name}-tracks.svg")
        if "Kinematic" in settings["env_id"]:
            final_shape(a.cli, settings, ev, out / f"rl-{name}-final.svg")
        first = res.get("first_step_eval_success_95")
        wall95 = res.get("wall_s_at_eval_success_95")
        st = evaluate(run, episodes=50, seed=4242, deterministic=False, sample_design=True)
        design = ", ".join(f"{m:.2f} ({s:.2f})" for m, s in zip(res["design_mean"], res["design_std"]))
        train_succ = res.get("train_episode_success_last_100")
        print(f"| {name} | {res['train_steps']:,} | {res.get('total_train_wall_s', res['train_wall_s']):.0f} | "
              f"{f'{first:,} ({wall95:.0f} s)' if first is not None else 'not reached'} | "
              f"{res['success_rate']:.0%}, {res['final_error_mm_mean']:.2f} mm | "
              f"{st['success_rate']:.0%}, median {st['final_error_mm_median']:.2f} mm | "
              f"{'-' if train_succ is None else f'{train_succ:.0%}'} | {design} |", flush=True)


if __name__ == "__main__":
    main()
