"""The Stable-Baselines3 callbacks of a training run, each with its inputs as arguments: the
design update (co-optimisation), the entropy schedule, checkpoints that keep the design with
the policy, the training-episode curve and the periodic evaluation (needs the ``train`` extra
to run; importing works without it)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from reconf.training.design import DesignDistribution
from reconf.training.run import CURVE_FIELDS, EVAL_CURVE_FIELDS, CurveFile

__all__ = ["Clock", "CoOptimisation", "DesignCheckpoint", "EpisodeCurve", "LinearEntropy", "PeriodicEvaluation"]


def _sb3_base(name: str = "BaseCallback") -> type:
    try:
        from stable_baselines3.common import callbacks
    except ImportError:  # the callbacks need the `train` extra; the distribution does not

        class Missing:
            def __init__(self, *args: Any, **kwargs: Any) -> None:
                raise ImportError("the co-optimisation callbacks need the train extra: pip install './pybridge[train]'")

        return Missing
    return getattr(callbacks, name)


class Clock:
    """A run's training clock: seconds since its start, counting the training before a resume
    (``earlier_s``), so that the curves' ``wall_s`` count the whole training."""

    def __init__(self, earlier_s: float = 0.0) -> None:
        self.earlier_s = earlier_s
        self.start()

    def start(self) -> None:
        self.t0 = time.time() - self.earlier_s

    def now(self) -> float:
        return time.time() - self.t0


class CoOptimisation(_sb3_base()):  # type: ignore[misc]
    """Pushes the distribution to the environments (``env_method("set_design")``) at the start,
    collects each finished episode's raw design and return from ``infos``, and after every
    rollout with at least ``min_episodes`` episodes updates and pushes it again."""

    def __init__(self, design: DesignDistribution, min_episodes: int = 16, save_path: str | None = None, verbose: int = 0):
        super().__init__(verbose)
        self.design = design
        self.min_episodes = min_episodes
        self.save_path = save_path
        self._w: list[np.ndarray] = []
        self._r: list[float] = []
        self._x: list[np.ndarray] = []
        self._nominal = np.zeros(3)
        self._radius = 0.0

    def _push(self) -> None:
        d = self.design
        self.training_env.env_method("set_design", d.mean, d.std, d.goal_gain)

    def _on_training_start(self) -> None:
        self._nominal = np.asarray(self.training_env.get_attr("nominal_goal_mm")[0], float)
        self._radius = float(self.training_env.get_attr("goal_radius_mm")[0])
        self._push()
        # The episodes already under way were drawn from the old design: restart them.
        self.training_env.reset()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            if "episode" in info and "design_raw" in info:
                self._w.append(np.asarray(info["design_raw"], float))
                self._r.append(float(info["episode"]["r"]))
                g = np.asarray(info["goal_mm"], float)
                self._x.append((g - self._nominal) / self._radius if self._radius > 0 else np.zeros(3))
        return True

    def _on_rollout_end(self) -> None:
        if len(self._r) < self.min_episodes:
            return
        self.design.update(np.array(self._w), np.array(self._r), np.array(self._x))
        self._w, self._r, self._x = [], [], []
        self._push()
        d = self.design
        self.logger.record("design/std_mean", float(d.std.mean()))
        for j, m in enumerate(d.mean):
            self.logger.record(f"design/mean_{j + 1}", float(m))
        if self.save_path:
            d.save(self.save_path)


class LinearEntropy(_sb3_base()):  # type: ignore[misc]
    """Entropy coefficient from ``start`` to ``end`` linearly over the training (section 4.2.2:
    0.02 -> 0.001; SB3 takes a constant, so the callback sets it before every rollout)."""

    def __init__(self, start: float, end: float):
        super().__init__(0)
        self.start, self.end = start, end

    def _on_rollout_start(self) -> None:
        p = self.model._current_progress_remaining  # 1 -> 0
        self.model.ent_coef = self.end + (self.start - self.end) * p

    def _on_step(self) -> bool:
        return True


class DesignCheckpoint(_sb3_base("CheckpointCallback")):  # type: ignore[misc]
    """SB3's checkpoints (policy and observation statistics, so that each can be evaluated)
    every ``every_steps`` environment steps, with the design distribution of the same step, so
    that a killed run resumes from one."""

    def __init__(self, folder: str | os.PathLike[str], every_steps: int, num_envs: int,
                 design: DesignDistribution | None) -> None:
        super().__init__(max(every_steps // num_envs, 1), str(folder), name_prefix="ppo", save_vecnormalize=True)
        self.design = design

    def _on_step(self) -> bool:
        go_on = super()._on_step()
        if self.design is not None and self.n_calls % self.save_freq == 0:
            self.design.save(os.path.join(self.save_path, f"{self.name_prefix}_design_{self.num_timesteps}_steps.json"))
        return go_on


class EpisodeCurve(_sb3_base()):  # type: ignore[misc]
    """Success rate and return of the last 100 finished training episodes, a row per rollout
    in ``path`` (after the ``earlier`` run's rows up to ``done`` steps, for a resume) and in the
    log, and to ``report`` (Ray Tune's, when run as a trial)."""

    def __init__(self, path: Path, clock: Clock, earlier: Path | None = None, done: int = 0,
                 report: Callable[[dict[str, float]], Any] | None = None) -> None:
        super().__init__(0)
        self.succ: list[bool] = []
        self.rets: list[float] = []
        self.clock, self.report = clock, report
        self.curve = CurveFile(path, CURVE_FIELDS, earlier, done)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            if "episode" in info:
                self.succ.append(bool(info.get("is_success", False)))
                self.rets.append(float(info["episode"]["r"]))
        return True

    def _on_rollout_end(self) -> None:
        if not self.succ:
            return
        row = {"steps": float(self.num_timesteps), "success_rate": float(np.mean(self.succ[-100:])),
               "episode_return": float(np.mean(self.rets[-100:])), "wall_s": self.clock.now()}
        self.curve.add(row)
        self.logger.record("rollout/success_rate_100", row["success_rate"])
        if self.report is not None:
            self.report(row)

    def close(self) -> None:
        self.curve.close()


class PeriodicEvaluation(_sb3_base()):  # type: ignore[misc]
    """Every ``every`` steps (0: never): ``evaluate(model, stats)`` (a reach task's episodes
    with the design's mean and the deterministic policy), a row of its success and final error
    in ``path`` and the log (``eval/success_rate``), and the first step at which it reaches
    95 %."""

    def __init__(self, path: Path, every: int, evaluate: Callable[[Any, Any], dict[str, Any]], clock: Clock,
                 earlier: Path | None = None, done: int = 0) -> None:
        super().__init__(0)
        self.every, self.evaluate, self.clock = every, evaluate, clock
        self.next = every * (done // every + 1) if every > 0 else 0
        self.rows = CurveFile(path, EVAL_CURVE_FIELDS, earlier, done)
        self.first_95: int | None = None

    def _on_step(self) -> bool:
        if self.every <= 0 or self.num_timesteps < self.next:
            return True
        self.next += self.every
        r = self.evaluate(self.model, self.training_env)
        row = {"steps": float(self.num_timesteps), "success_rate": r["success_rate"],
               "final_error_mm": r["final_error_mm_mean"], "wall_s": self.clock.now()}
        self.rows.add(row)
        self.logger.record("eval/success_rate", r["success_rate"])
        self.logger.record("eval/final_error_mm", r["final_error_mm_mean"])
        if self.first_95 is None and r["success_rate"] >= 0.95:
            self.first_95 = self.num_timesteps
        return True

    def close(self) -> None:
        self.rows.close()

    def wall_s_at_95(self) -> float | None:
        return next((r["wall_s"] for r in self.rows.rows if r["success_rate"] >= 0.95), None)
