"""``reconf-train sweep``: a grid of seeds x designs as a Ray Tune experiment, one reach
training run per trial, locally or on a cluster, collected in one table."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any


__all__ = ["sweep"]

TABLE_KEYS = ["seed", "design", "success_rate", "final_error_mm_mean", "train_steps", "train_wall_s", "design_mean",
              "error"]


def trial_name(seed: int, design: str) -> str:
    """A trial's run folder inside the sweep's: ``seed1-coopt``, ``seed2-fixed_1.0``."""
    return f"seed{seed}-{design.replace(':', '_').replace(',', '_')}"


def run_trial(config: dict[str, Any]) -> dict[str, Any]:
    """One trial (Ray calls it in a worker): a training run into ``out/seedN-DESIGN`` that
    reports each training-curve row to Ray Tune, and its final evaluation's numbers."""
    from ray import tune

    from reconf.training.reach import train

    name = trial_name(config["seed"], config["design"])
    steps = config["steps"]
    r = train(config["env_id"], steps, config["seed"], config["design"], Path(config["out"]) / name,
              num_envs=config["num_envs"], env_kwargs=config["env_kwargs"], progress=False, eval_episodes=10,
              report=tune.report, checkpoint_every=max(steps, 1))
    final = {k: v for k, v in r.items() if k != "trajectories" and not isinstance(v, list)}
    final.update({"run": name, "design_mean": json.dumps([round(v, 3) for v in r["design_mean"]])})
    return final


def sweep(env_id: str, seeds: list[int], designs: list[str], steps: int, out: str, address: str | None,
          cpus_per_trial: float, env_kwargs: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """A grid of seeds x designs as a Ray Tune experiment, one trial per training run; returns
    (and writes to ``out/sweep.csv``) one row per trial."""
    import ray
    from ray import tune

    out_path = Path(out).resolve()
    out_path.mkdir(parents=True, exist_ok=True)
    ray.init(address=address, ignore_reinit_error=True, include_dashboard=False, log_to_driver=False)
    fixed = {"env_id": env_id, "steps": steps, "out": str(out_path), "env_kwargs": env_kwargs, "num_envs": num_envs}
    tuner = tune.Tuner(
        tune.with_resources(run_trial, {"cpu": cpus_per_trial}),
        param_space={**fixed, "seed": tune.grid_search(seeds), "design": tune.grid_search(designs)},
        run_config=tune.RunConfig(name="reconf-sweep", storage_path=str(out_path / "ray"), verbose=0),
    )
    rows = [_row(res) for res in tuner.fit()]
    with open(out_path / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TABLE_KEYS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    ray.shutdown()
    return rows


def _row(res: Any) -> dict[str, Any]:
    """A trial's row of the table: its final numbers, or its error."""
    if res.error:
        return {"seed": res.config["seed"], "design": res.config["design"], "error": str(res.error)}
    return {"seed": res.config["seed"], "design": res.config["design"], **res.metrics}
