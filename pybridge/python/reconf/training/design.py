"""Design-control co-optimisation (section 4.1, Eqs. 4.4-4.7): a Gaussian distribution over the
design vector (for the reach tasks the SVJ stiffnesses, N·m/rad), sampled per episode by the
environments and moved towards the designs whose episodes return more.

The update is the score-function gradient of Eq. 4.4 with a baseline (the batch's mean return;
returns standardised), in the parameter-exploring form of the method it cites (PGPE): the
gradients of Eqs. 4.6-4.7 times ``sigma^2``, so that the step sizes are in the design's units
whatever the spread. With ``goal_conditioned=True`` the mean is ``mu + W x`` with ``x`` the
goal's offset from the nominal goal over the goal radius, and ``W`` learned by the same
gradient (beyond the thesis: one design cannot serve every goal).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reconf.constants import DESIGN_STIFFNESS_RANGE
from reconf.training.run import Refusal

__all__ = ["DesignDistribution", "parse_design"]

_BOUNDS = (float(DESIGN_STIFFNESS_RANGE[0]), float(DESIGN_STIFFNESS_RANGE[1]))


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
    bounds: tuple[Any, Any] = _BOUNDS
    history: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def initial(cls, n: int, seed: int | None = None, goal_conditioned: bool = False, **kw: Any) -> DesignDistribution:
        """The thesis's start: a random mean within the bounds and a spread that covers them
        (a quarter of the range)."""
        rng = np.random.default_rng(seed)
        lo, hi = (np.broadcast_to(np.asarray(b, float), (n,)) for b in kw.get("bounds", _BOUNDS))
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
        dev = w - (self.mean[None, :] + x @ self.goal_gain.T)
        g_mean = (a[:, None] * dev).mean(axis=0)
        g_std = (a[:, None] * (dev**2 - self.std[None, :] ** 2) / self.std[None, :]).mean(axis=0)
        lo, hi = self._lo_hi()
        span = hi - lo
        # Step sizes scale with each entry's range; the stiffness range is the reference, so
        # the thesis's settings hold unchanged for the reach tasks.
        scale = span / (_BOUNDS[1] - _BOUNDS[0])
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
            bounds=tuple(np.asarray(b, float) if np.ndim(b) else float(b) for b in d.get("bounds", _BOUNDS)),
        )

    @classmethod
    def held(cls, design: np.ndarray, bounds: tuple[Any, Any] = _BOUNDS) -> DesignDistribution:
        """A design that does not move (std 0): what a run with a fixed design saves, so that
        every run folder has its ``design.json``."""
        n = len(design)
        return cls(mean=np.asarray(design, float).copy(), std=np.zeros(n), goal_gain=np.zeros((n, 3)), bounds=bounds)

    def save(self, path: str) -> None:
        with open(path, "w") as f:
            json.dump(self.to_json(), f, indent=1)


def parse_design(text: str, n: int) -> tuple[str, np.ndarray | None]:
    """A reach task's ``--design``: ``coopt``, ``coopt-goal`` or ``fixed:S1,...`` (one value for
    all SVJs, or 3 per module, N·m/rad, within the thesis's design range)."""
    if text in ("coopt", "coopt-goal"):
        return text, None
    if not text.startswith("fixed:"):
        raise Refusal(f"--design must be coopt, coopt-goal or fixed:S1,..., got {text!r}")
    vals = _numbers(text)
    if len(vals) == 1:
        vals = vals * n
    if len(vals) != n:
        raise Refusal(f"--design fixed: {len(vals)} values for {n} SVJs (give 1 or {n}, N·m/rad)")
    lo, hi = _BOUNDS
    if any(not lo <= v <= hi for v in vals):
        raise Refusal(f"--design fixed: stiffness must lie within [{lo}, {hi}] N·m/rad")
    return "fixed", np.array(vals)


def _numbers(text: str) -> list[float]:
    """The numbers of ``fixed:a,b,...``, refused by name if one is not a number."""
    try:
        return [float(v) for v in text.removeprefix("fixed:").split(",") if v]
    except ValueError:
        raise Refusal(f"--design fixed: needs comma-separated numbers, got {text!r}") from None
