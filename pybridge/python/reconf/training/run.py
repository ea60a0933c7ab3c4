"""The run folder that ``reconf-train`` and ``reconf-train-quadruped`` both write and read:
its file names, its curves (written as they come, so that a killed run keeps them), where a
run goes on from (``--resume``) or starts from (``--init-from``), and the refusals of bad
input that both trainers share.

A run folder holds:

=============================== ============================================================
``settings.json``               environment id and keywords, design setting, seed, PPO settings
``model.zip``                   the policy (older quadruped runs: ``policy.zip``, still read)
``vecnormalize.pkl``            the observation statistics
``design.json``                 the design distribution (mean, std, bounds)
``result.json``                 the final evaluation and timings (older quadruped runs:
                                ``results.json``, still read)
``curve.csv``                   training-episode success and return per rollout
``eval_curve.csv``              the periodic evaluation (reach runs)
``progress.csv``, ``events.*``  SB3's log and TensorBoard events
``checkpoints/``                ``ppo_N_steps.zip``, ``ppo_vecnormalize_N_steps.pkl`` and
                                ``ppo_design_N_steps.json`` every ``--checkpoint-every`` steps
=============================== ============================================================
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

__all__ = [
    "CHECKPOINTS",
    "CURVE",
    "CURVE_FIELDS",
    "DESIGN",
    "EVAL_CURVE",
    "EVAL_CURVE_FIELDS",
    "MODEL",
    "RESULT",
    "SETTINGS",
    "STATS",
    "CurveFile",
    "Refusal",
    "ResumePoint",
    "check_steps",
    "holds_run",
    "model_file",
    "open_sources",
    "read_curve",
    "read_result",
]

SETTINGS = "settings.json"
MODEL = "model.zip"
STATS = "vecnormalize.pkl"
DESIGN = "design.json"
RESULT = "result.json"
CURVE = "curve.csv"
EVAL_CURVE = "eval_curve.csv"
CHECKPOINTS = "checkpoints"
#: The names older ``reconf-train-quadruped`` runs wrote: read, never written.
OLD_MODEL = "policy.zip"
OLD_RESULT = "results.json"

CURVE_FIELDS = ["steps", "success_rate", "episode_return", "wall_s"]
EVAL_CURVE_FIELDS = ["steps", "success_rate", "final_error_mm", "wall_s"]


class Refusal(SystemExit):
    """Bad input, refused before anything is written. Exit status 2 (invalid input, as
    argparse's own refusals); the command-line front ends print ``PROG: error: MESSAGE``."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.code = 2


def model_file(run: Path) -> Path:
    """The policy at a run's end: ``model.zip``, or an older quadruped run's ``policy.zip``."""
    old = run / OLD_MODEL
    return old if not (run / MODEL).exists() and old.exists() else run / MODEL


def read_result(run: str | os.PathLike[str]) -> dict[str, Any] | None:
    """A run's ``result.json`` (or an older quadruped run's ``results.json``); None if neither."""
    for name in (RESULT, OLD_RESULT):
        path = Path(run) / name
        if path.exists():
            return json.loads(path.read_text())
    return None


def check_steps(steps: int) -> None:
    """Refuses a negative step count (0 saves the start point: a curriculum stage's start)."""
    if steps < 0:
        raise Refusal(f"--steps must be >= 0, got {steps}")


def read_curve(path: str | os.PathLike[str], fields: list[str], until_steps: int | None = None) -> list[dict[str, float]]:
    """The rows of a curve file (none if it is missing), up to ``until_steps`` when given."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as f:
        rows = [{k: float(r[k]) for k in fields if r.get(k) not in (None, "")} for r in csv.DictReader(f)]
    return [r for r in rows if until_steps is None or r.get("steps", 0.0) <= until_steps]


class CurveFile:
    """A training curve kept in memory and on disk at once: each row is written and flushed as it
    comes, so that a run killed part-way (not only one stopped with Ctrl-C) keeps its curves."""

    def __init__(self, path: str | os.PathLike[str], fields: list[str], earlier: str | os.PathLike[str] | None = None,
                 until_steps: int | None = None) -> None:
        """``earlier``: a curve file whose rows come first (the run this one resumes), those
        past ``until_steps`` left out (a resume from a checkpoint goes on from there)."""
        first = [] if earlier is None else read_curve(earlier, fields, until_steps)
        self.rows: list[dict[str, float]] = []
        self._f = open(path, "w", newline="")
        self._w = csv.DictWriter(self._f, fieldnames=fields)
        self._w.writeheader()
        self._f.flush()
        for row in first:
            self.add(row)

    def add(self, row: dict[str, float]) -> None:
        self.rows.append(row)
        self._w.writerow(row)
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def _steps_of(path: Path) -> int | None:
    """N of a checkpoint's ``ppo_N_steps.zip``; None for any other name."""
    parts = path.stem.split("_")
    ok = len(parts) == 3 and parts[0] == "ppo" and parts[2] == "steps" and parts[1].isdigit()
    return int(parts[1]) if ok else None


def _stats_at(run: Path, steps: int) -> Path:
    return run / CHECKPOINTS / f"ppo_vecnormalize_{steps}_steps.pkl"


def _not_a_run(flag: str, arg: Any, why: str = "") -> Refusal:
    return Refusal(f"{flag} {arg}: not a reconf-train output folder{why}")


class ResumePoint:
    """Where ``--resume`` goes on from (or ``--init-from`` starts from): the end of a run (its
    ``model.zip``, or an older quadruped run's ``policy.zip``) or, for a run that was killed
    part-way, a checkpoint (the newest one in ``RUN/checkpoints`` that has its observation
    statistics, or the ``ppo_N_steps.zip`` named)."""

    def __init__(self, arg: str | os.PathLike[str], flag: str = "--resume") -> None:
        self.flag = flag
        self.run, self.checkpoint_steps = self._locate(Path(arg))
        if not (self.run / SETTINGS).exists():
            raise _not_a_run(flag, arg, f" (missing {SETTINGS})")
        self.settings: dict[str, Any] = json.loads((self.run / SETTINGS).read_text())
        c = self.checkpoint_steps
        self.model = model_file(self.run) if c is None else self.run / CHECKPOINTS / f"ppo_{c}_steps.zip"
        self.vecnormalize = self.run / STATS if c is None else _stats_at(self.run, c)
        # The design distribution at the checkpoint; runs from before checkpoints held it have
        # only the folder's design.json, a few updates ahead of the checkpoint's policy.
        at = self.run / CHECKPOINTS / f"ppo_design_{c}_steps.json"
        self.design = at if c is not None and at.exists() else self.run / DESIGN
        missing = [str(f.relative_to(self.run)) for f in (self.model, self.vecnormalize) if not f.exists()]
        if self.settings["design"].startswith("coopt") and not self.design.exists():
            missing.append(str(self.design.relative_to(self.run)))
        if missing:
            raise _not_a_run(flag, arg, f" (missing {', '.join(missing)})")

    def _locate(self, p: Path) -> tuple[Path, int | None]:
        """The run folder and the checkpoint's steps (None: the run's end)."""
        if p.is_file() and p.suffix == ".zip" and p.parent.name == CHECKPOINTS:
            steps = _steps_of(p)
            if steps is None:
                raise Refusal(f"{self.flag} {p}: not a checkpoint (expected {CHECKPOINTS}/ppo_N_steps.zip)")
            return p.parent.parent, steps
        if not p.is_dir():
            raise _not_a_run(self.flag, p, " or checkpoint")
        if (p / MODEL).exists() or (p / OLD_MODEL).exists():
            return p, None
        done = [s for s in (_steps_of(c) for c in (p / CHECKPOINTS).glob("ppo_*_steps.zip"))
                if s is not None and _stats_at(p, s).exists()]
        if not done:
            raise _not_a_run(self.flag, p, f" (missing {MODEL} and no checkpoints)")
        return p, max(done)

    def earlier_wall_s(self) -> float:
        """Training time before this point: the run's total at its end, or the clock of the
        last curve row at or before the checkpoint."""
        result = read_result(self.run) if self.checkpoint_steps is None else None
        if result is not None:
            return float(result.get("total_train_wall_s", result.get("train_wall_s", result.get("wall_s", 0.0))))
        rows = read_curve(self.run / CURVE, ["steps", "wall_s"], self.checkpoint_steps)
        return max((r.get("wall_s", 0.0) for r in rows), default=0.0)

    def describe(self) -> dict[str, Any]:
        return {"run": str(self.run), "from": str(self.model.relative_to(self.run)),
                "design": str(self.design.relative_to(self.run))}


def open_sources(env_id: str, resume: Any, init_from: Any) -> tuple[ResumePoint | None, ResumePoint | None]:
    """The run that ``--resume`` goes on with and the one ``--init-from`` starts from (at most
    one of them), refused if it trained another environment."""
    point = None if resume is None else ResumePoint(resume)
    start = None if init_from is None else ResumePoint(init_from, "--init-from")
    if point is not None and start is not None:
        raise Refusal("--resume goes on with a run, --init-from starts a new one from it: give one of them")
    source = point or start
    if source is not None and source.settings["env_id"] != env_id:
        raise Refusal(f"{source.flag} {resume or init_from}: that run trained {source.settings['env_id']}, not {env_id}")
    return point, start
