"""PPO as chapter 4 trains it (MLP 64x64 ReLU, learning rate linear to 0, entropy coefficient
linear from start to end, observations and rewards normalised), and the steps of a training
run that both trainers share: where it starts from (fresh, ``--resume``, ``--init-from``), its
model and observation statistics, its callbacks, the learning and the saved end."""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reconf.training.callbacks import Clock, CoOptimisation, DesignCheckpoint, EpisodeCurve, LinearEntropy
from reconf.training.design import DesignDistribution
from reconf.training.run import (
    CHECKPOINTS,
    CURVE,
    DESIGN,
    MODEL,
    SETTINGS,
    STATS,
    Refusal,
    ResumePoint,
    check_steps,
    open_sources,
)

__all__ = ["PpoSettings", "Request", "Session", "linear_schedule"]

NET_ARCH = [64, 64]


def linear_schedule(initial: float) -> Callable[[float], float]:
    """``initial`` times SB3's remaining progress (1 -> 0): linear to 0 over the whole run."""

    def value(progress_remaining: float) -> float:
        return initial * progress_remaining

    return value


@dataclass
class PpoSettings:
    """The PPO settings a run saves in ``settings.json`` (``ppo``) and a resume reads back."""

    lr: float = 2.5e-4
    ent_start: float = 0.02
    ent_end: float = 0.001
    n_steps: int = 256
    batch_size: int = 256
    n_epochs: int = 10
    gamma: float = 0.99

    def to_json(self) -> dict[str, Any]:
        return {"lr": [self.lr, 0.0], "ent_coef": [self.ent_start, self.ent_end], "n_steps": self.n_steps,
                "batch_size": self.batch_size, "n_epochs": self.n_epochs, "gamma": self.gamma,
                "net_arch": list(NET_ARCH), "activation": "ReLU"}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PpoSettings:
        """Older quadruped runs saved no ``n_epochs``: they trained with SB3's default, 10."""
        return cls(lr=d["lr"][0], ent_start=d["ent_coef"][0], ent_end=d["ent_coef"][1], n_steps=d["n_steps"],
                   batch_size=d["batch_size"], n_epochs=d.get("n_epochs", 10), gamma=d["gamma"])


@dataclass
class Request:
    """What a trainer was asked for; after ``--resume``, with the resumed run's environment
    keywords, design setting, number of environments and PPO settings."""

    env_id: str
    steps: int
    seed: int
    design: str
    out: Path
    num_envs: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    ppo: PpoSettings = field(default_factory=PpoSettings)
    checkpoint_every: int = 200_000
    progress: bool = True
    torch_threads: int = 1

    def resumed(self, saved: dict[str, Any]) -> Request:
        return dataclasses.replace(self, env_kwargs=dict(saved["env_kwargs"]), design=saved["design"],
                                   num_envs=saved["num_envs"], ppo=PpoSettings.from_json(saved["ppo"]))

    def settings(self) -> dict[str, Any]:
        return {"env_id": self.env_id, "env_kwargs": self.env_kwargs, "design": self.design, "steps": self.steps,
                "seed": self.seed, "num_envs": self.num_envs, "ppo": self.ppo.to_json()}


class Session:
    """One run from its request to its saved end. Made with :meth:`resolve` (which refuses bad
    input before anything is written), then, in order: :meth:`normalise`, :meth:`model`,
    :meth:`callbacks`, :meth:`learn`, :meth:`save_end`."""

    def __init__(self, request: Request, point: ResumePoint | None, start: ResumePoint | None) -> None:
        self.request, self.point, self.start = request, point, start
        self.source = point or start
        self.done = 0  # steps trained before this run (a resume's)
        self.clock = Clock(0.0 if point is None else point.earlier_wall_s())
        self._closing: list[Any] = []

    @classmethod
    def resolve(cls, request: Request, resume: Any, init_from: Any) -> Session:
        """The request with the run it resumes or starts from; nothing is written yet."""
        check_steps(request.steps)
        request = dataclasses.replace(request, out=Path(request.out), env_kwargs=dict(request.env_kwargs or {}))
        point, start = open_sources(request.env_id, resume, init_from)
        if point is not None:
            request = request.resumed(point.settings)
        return cls(request, point, start)

    def open_out(self) -> None:
        """Makes the output folder (call after the design and every other input is checked)."""
        self.request.out.mkdir(parents=True, exist_ok=True)

    def inherited_design(self, kind: str) -> DesignDistribution | None:
        """The design distribution this run goes on with: the resumed run's, or with
        ``--init-from`` that run's if it learnt the same kind of design (else None)."""
        start = self.start if self.start is not None and self.start.settings["design"] == kind else None
        source = self.point or start
        return None if source is None else DesignDistribution.from_json(json.loads(source.design.read_text()))

    def normalise(self, venv: Any) -> Any:
        """Fresh observation and reward normalisation, or the source run's statistics."""
        from stable_baselines3.common.vec_env import VecNormalize

        if self.source is None:
            return VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=self.request.ppo.gamma)
        try:
            venv = VecNormalize.load(str(self.source.vecnormalize), venv)
        except (ValueError, AssertionError) as e:  # SB3's shape check: the observation spaces differ
            raise Refusal(f"{self.source.flag} {self.source.run}: its observations do not fit "
                          f"this environment (same id and number of modules needed): {e}") from e
        venv.training, venv.norm_reward = True, True
        return venv

    def model(self, venv: Any) -> Any:
        """A new PPO, or the source run's (schedules continued for a resume, fresh for
        ``--init-from``), then the run's ``settings.json``."""
        import torch
        from stable_baselines3 import PPO

        torch.set_num_threads(self.request.torch_threads)
        ppo, seed = self.request.ppo, self.request.seed
        schedule = linear_schedule(ppo.lr)
        if self.source is None:
            model = PPO("MlpPolicy", venv, learning_rate=schedule, n_steps=ppo.n_steps, batch_size=ppo.batch_size,
                        n_epochs=ppo.n_epochs, gamma=ppo.gamma, ent_coef=ppo.ent_start, seed=seed, verbose=0,
                        device="cpu", policy_kwargs={"net_arch": list(NET_ARCH), "activation_fn": torch.nn.ReLU})
        else:
            model = PPO.load(self.source.model, env=venv, device="cpu",
                             custom_objects={"learning_rate": schedule, "lr_schedule": schedule})
            model.set_random_seed(seed)
        self._write_settings(model)
        return model

    def _write_settings(self, model: Any) -> None:
        settings = self.request.settings()
        if self.start is not None:
            settings["initialised_from"] = self.start.describe()
        elif self.point is not None:
            self.done = int(model.num_timesteps)
            where = self.point.describe()
            settings.update({"steps": self.done + self.request.steps, "resumed_from": {**where, "steps": self.done}})
            if self.point.checkpoint_steps is not None:
                print(f"resuming {self.point.run} from its checkpoint at {self.done} steps ({where['from']}, design "
                      f"from {where['design']})", file=sys.stderr)
        (self.request.out / SETTINGS).write_text(json.dumps(settings, indent=1))

    def callbacks(self, design: DesignDistribution | None, min_episodes: int,
                  report: Callable[[dict[str, float]], Any] | None = None) -> list[Any]:
        """The entropy schedule, the design update (for a learnt design), the checkpoints and
        the training-episode curve (going on from the resumed run's)."""
        out, req = self.request.out, self.request
        found: list[Any] = [LinearEntropy(req.ppo.ent_start, req.ppo.ent_end)]
        if design is not None:
            found.append(CoOptimisation(design, min_episodes=min_episodes, save_path=str(out / DESIGN)))
        found.append(DesignCheckpoint(out / CHECKPOINTS, req.checkpoint_every, req.num_envs, design))
        self.curve = EpisodeCurve(out / CURVE, self.clock, self.earlier(CURVE), self.done, report)
        return [*found, self.keep_closing(self.curve)]

    def earlier(self, name: str) -> Path | None:
        """A curve file of the resumed run, whose rows come first in this run's."""
        return None if self.point is None else self.point.run / name

    def keep_closing(self, callback: Any) -> Any:
        """A callback whose files :meth:`learn` closes when the learning ends."""
        self._closing.append(callback)
        return callback

    def learn(self, model: Any, callbacks: list[Any]) -> bool:
        """Trains ``steps`` more steps; True when Ctrl-C ended it early (what was learnt is
        kept and saved as at the end)."""
        from stable_baselines3.common.callbacks import CallbackList
        from stable_baselines3.common.logger import configure

        model.set_logger(configure(str(self.request.out), ["csv", "tensorboard"]))
        self.clock.start()
        try:
            model.learn(total_timesteps=self.request.steps, callback=CallbackList(callbacks),
                        progress_bar=self.request.progress, reset_num_timesteps=self.point is None)
        except KeyboardInterrupt:
            print(f"interrupted at {model.num_timesteps} steps: saving the run", file=sys.stderr)
            return True
        finally:
            model.logger.close()
            for c in self._closing:
                c.close()
        return False

    def save_end(self, model: Any, venv: Any, design: DesignDistribution) -> None:
        """The run's end: policy, observation statistics and design distribution."""
        out = self.request.out
        model.save(out / MODEL)
        venv.save(str(out / STATS))
        design.save(str(out / DESIGN))

    def timings(self, model: Any) -> dict[str, Any]:
        """This run's training time, the whole training's (a resume's included) and its steps."""
        total = self.clock.now()
        return {"train_wall_s": total - self.clock.earlier_s, "total_train_wall_s": total,
                "train_steps": int(model.num_timesteps)}


def held_design(venv: Any, design: np.ndarray | None, n: int) -> None:
    """Holds a fixed design in every environment (std 0); a learnt one is pushed by the
    co-optimisation callback instead."""
    if design is not None:
        venv.env_method("set_design", design, np.zeros(n))
