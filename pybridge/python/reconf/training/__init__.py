"""Training: PPO with the design distribution co-optimised (chapter 4), for the reach tasks
(``reconf-train``, ``reconf-eval``, ``reconf-train sweep``) and the quadruped
(``reconf-train-quadruped``), both writing one run-folder format.

=========================== ===================================================================
``training.run``            the run folder: file names, curves, resume points, refusals
``training.design``         the design distribution and its score-function update
``training.callbacks``      the SB3 callbacks: design update, entropy, checkpoints, curves
``training.ppo``            PPO settings and the steps of a run both trainers share
``training.reach``          the reach tasks' training and evaluation
``training.quadruped``      the quadruped's training and the comparison with the hand gait
``training.sweep``          seeds x designs as a Ray Tune experiment
``training.plots``          figures and the per-step CSV
``training.cli``            the command-line front ends
=========================== ===================================================================

Names are imported when first used, so that the design distribution needs neither torch nor
Stable-Baselines3 (the ``train`` extra).
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "CoOptimisation": "callbacks",
    "DesignCheckpoint": "callbacks",
    "EpisodeCurve": "callbacks",
    "LinearEntropy": "callbacks",
    "PeriodicEvaluation": "callbacks",
    "DesignDistribution": "design",
    "parse_design": "design",
    "CurveFile": "run",
    "Refusal": "run",
    "ResumePoint": "run",
    "read_curve": "run",
    "read_result": "run",
    "PpoSettings": "ppo",
    "evaluate": "reach",
    "evaluate_policy": "reach",
    "train": "reach",
    "design_distribution": "quadruped",
    "evaluate_gait": "quadruped",
    "train_quadruped": "quadruped",
    "plot_training": "plots",
    "sweep": "sweep",
    "eval_main": "cli",
    "main": "cli",
    "quadruped_main": "cli",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'reconf.training' has no attribute {name!r}")
    module = importlib.import_module(f"reconf.training.{home}")
    return getattr(module, "train" if name == "train_quadruped" else name)


def __dir__() -> list[str]:
    return __all__
