"""Design-control co-optimisation (section 4.1, Eqs. 4.4-4.7): a Gaussian distribution over the
SVJ stiffness vector (N·m/rad), sampled per episode by the environments and moved towards the
designs whose episodes return more, trained jointly with any Stable-Baselines3 on-policy
algorithm through a callback.

The update is the score-function gradient of Eq. 4.4 with a baseline (the batch's mean return;
returns standardised), in the parameter-exploring form of the method it cites (PGPE): the
gradients of Eqs. 4.6-4.7 times ``sigma^2``, so that the step sizes are in N·m/rad whatever
the spread. With ``goal_conditioned=True`` the mean is ``mu + W x`` with ``x`` the goal's offset
from the nominal goal over the goal radius, and ``W`` learned by the same gradient (beyond the
thesis: one design cannot serve every goal).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["CoOptimisation", "DesignDistribution", "LinearEntropy"]

BOUNDS = (0.4, 2.5)


@dataclass
class DesignDistribution:
    """``N(mean + goal_gain @ x, diag(std^2))`` over ``n`` design parameters: stiffnesses
    (N·m/rad) by default, or any entries with their own ``bounds`` (a ``(lo, hi)`` pair for
    all, or two arrays of ``n``; the quadruped's design mixes stiffness, mm, s and mm/s)."""

    mean: np.ndarray
    std: np.ndarray
    goal_gain: np.ndarray
    goal_conditioned: bool = False
    lr_mean: float = 0.1
    lr_std: float = 0.05
    lr_gain: float = 0.1
    min_std: float = 0.02
    bounds: tuple[float, float] = BOUNDS
    history: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def initial(cls, n: int, seed: int | None = None, goal_conditioned: bool = False, **kw: Any) -> DesignDistribution:
        """The thesis's start: a random mean within the bounds and a spread that covers them
        (a quarter of the range)."""
        rng = np.random.default_rng(seed)
        lo, hi = (np.broadcast_to(np.asarray(b, float), (n,)) for b in kw.get("bounds", BOUNDS))
        return cls(
            mean=rng.uniform(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo), n),
            std=np.full(n, 0.25 * (hi - lo)),
            goal_gain=np.zeros((n, 3)),
            goal_conditioned=goal_conditioned,
            **kw,
        )

    def update(self, designs: np.ndarray, returns: np.ndarray, goal_x: np.ndarray | None = None) -> None:
        """One ascent step from episodes drawn with raw designs ``designs`` (m x n), returns
        ``returns`` (m) and normalised goal offsets ``goal_x`` (m x 3)."""
        w = np.asarray(designs, float)
        r = np.asarray(returns, float)
        if len(r) < 2:
            return
        x = np.zeros((len(r), 3)) if goal_x is None else np.asarray(goal_x, float)
        a = (r - r.mean()) / (r.std() + 1e-8)
        mu = self.mean[None, :] + x @ self.goal_gain.T
        dev = w - mu
        g_mean = (a[:, None] * dev).mean(axis=0)
        g_std = (a[:, None] * (dev**2 - self.std[None, :] ** 2) / self.std[None, :]).mean(axis=0)
        lo, hi = self._lo_hi()
        span = hi - lo
        # Step sizes scale with each entry's range (for stiffness, 0.4-2.5 N·m/rad, the
        # thesis's settings are unchanged: its range is the reference).
        scale = span / (BOUNDS[1] - BOUNDS[0])
        self.mean = np.clip(self.mean + self.lr_mean * scale * g_mean, lo, hi)
        self.std = np.clip(self.std + self.lr_std * scale * g_std, self.min_std * scale, 0.5 * span)
        if self.goal_conditioned:
            g_gain = (a[:, None, None] * dev[:, :, None] * x[:, None, :]).mean(axis=0)
            self.goal_gain = np.clip(self.goal_gain + self.lr_gain * g_gain, -span[:, None], span[:, None])
        self.history.append(
            {"episodes": int(len(r)), "mean_return": float(r.mean()), "mean": self.mean.tolist(), "std": self.std.tolist()}
        )

    def _lo_hi(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.bounds
        n = len(self.mean)
        return np.broadcast_to(np.asarray(lo, float), (n,)).copy(), np.broadcast_to(np.asarray(hi, float), (n,)).copy()

    def to_json(self) -> dict[str, Any]:
        lo, hi = self.bounds
        scalar = np.ndim(lo) == 0
        return {
            "unit": "N·m/rad" if scalar else "per entry",
            "mean": self.mean.tolist(),
            "std": self.std.tolist(),
            "goal_gain": self.goal_gain.tolist(),
            "goal_conditioned": self.goal_conditioned,
            "bounds": [float(lo), float(hi)] if scalar else [np.asarray(lo, float).tolist(), np.asarray(hi, float).tolist()],
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> DesignDistribution:
        return cls(
            mean=np.asarray(d["mean"], float),
            std=np.asarray(d["std"], float),
            goal_gain=np.asarray(d["goal_gain"], float),
            goal_conditioned=bool(d.get("goal_conditioned", False)),
            bounds=tuple(np.asarray(b, float) if np.ndim(b) else float(b) for b in d.get("bounds", BOUNDS)),
        )

    def save(self, path: str) -> None:
        with open(path, "w") as f:
            json.dump(self.to_json(), f, indent=1)


def _sb3_base():
    try:
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError:  # the callbacks need the `train` extra; the distribution does not

        class BaseCallback:  # type: ignore[no-redef]
            def __init__(self, *args: Any, **kwargs: Any) -> None:
                raise ImportError("the co-optimisation callbacks need the train extra: pip install './pybridge[train]'")

    return BaseCallback


class CoOptimisation(_sb3_base()):  # type: ignore[misc]
    """SB3 callback: pushes the distribution to the environments (``env_method("set_design")``)
    at the start, collects each finished episode's raw design and return from ``infos``, and
    after every rollout with at least ``min_episodes`` episodes updates and pushes it again."""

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
