"""Figures and tables of runs: the reach evaluation's tracks and distances and its per-step
CSV, the quadruped's gaits and training curve (matplotlib and pandas: the ``train`` extra)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_evaluation", "plot_gaits", "plot_training", "write_steps_csv"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_evaluation(result: dict[str, Any], path: str) -> None:
    """A reach evaluation: end-effector tracks with their goals, and distance per step."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    for t in result["trajectories"]:
        xs = [s["end_effector_x_mm"] for s in t["steps"]]
        zs = [s["end_effector_z_mm"] for s in t["steps"]]
        ax[0].plot(xs, zs, lw=1)
        ax[0].plot([t["goal_mm"][0]], [t["goal_mm"][2]], "k.", ms=6)
        ax[1].plot([s["distance_mm"] for s in t["steps"]], lw=1)
    ax[0].set_xlabel("x (mm)")
    ax[0].set_ylabel("z (mm)")
    ax[0].set_title("end-effector tracks (goal: black dots)")
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("step")
    ax[1].set_ylabel("distance to goal (mm)")
    ax[1].set_title(f"success rate {result['success_rate']:.0%}")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_steps_csv(result: dict[str, Any], path: str) -> None:
    """Every step of every evaluated episode, one row each (nothing for no steps)."""
    rows = [{"episode": k, **s} for k, t in enumerate(result["trajectories"]) for s in t["steps"]]
    if not rows:
        return
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def plot_gaits(result: dict[str, Any], path: str) -> None:
    """Forward travel over time of the learned gait, the hand gait and the hand pattern with
    the learned design."""
    plt = _pyplot()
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
    """Training curve of a quadruped run folder: the mean episode return and the design mean's
    displacement, cycle period and motor speed over the environment steps."""
    import pandas as pd

    plt = _pyplot()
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
