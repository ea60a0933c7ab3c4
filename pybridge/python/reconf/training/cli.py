"""The command-line front ends: ``reconf-train`` (and ``reconf-train sweep``), ``reconf-eval``
and ``reconf-train-quadruped``. Both trainers share their run flags (``--out``, ``--steps``,
``--seed``, ``--num-envs``, ``--n-steps``, ``--checkpoint-every``, ``--resume``,
``--init-from``, ``--no-progress``) and refuse bad input alike: argparse's refusals and
:class:`~reconf.training.run.Refusal` both print ``PROG: error: MESSAGE`` and exit with 2."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from reconf.training.run import MODEL, Refusal

__all__ = ["eval_main", "main", "parse_env_kwargs", "quadruped_main"]

REACH_HELP = """\
subcommands:
  sweep ENV_ID [...]    seeds x designs as a Ray Tune experiment, one table (reconf-train sweep --help)

The quadruped's gaits and designs train with reconf-train-quadruped; reconf-eval replays a run."""

QUADRUPED_ENV_FLAGS = {"base_gait": "none", "max_steps": 100, "heading_per_rad": 0.0}


def _refusing(prog: str, run: Callable[[list[str]], int], argv: list[str]) -> int:
    """Runs a front end; a refusal of bad input is printed as argparse prints its own."""
    try:
        return run(argv)
    except Refusal as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        raise


def _count(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


POSITIVE, NON_NEGATIVE = _count(1), _count(0)


def _parse_value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_env_kwargs(pairs: list[str]) -> dict[str, Any]:
    """``--env KEY=VALUE`` pairs as environment keywords (JSON values, or plain strings)."""
    out: dict[str, Any] = {}
    for p in pairs:
        if "=" not in p:
            raise Refusal(f"--env takes key=value, got {p!r}")
        k, v = p.split("=", 1)
        out[k] = _parse_value(v)
    return out


def _run_flags(p: argparse.ArgumentParser, steps: int, num_envs: tuple[int, str], checkpoint_every: int,
               out_default: str | None, seed: int) -> None:
    """The flags every trainer has, with the same checks."""
    p.add_argument("--steps", type=NON_NEGATIVE, default=steps, help=f"environment steps (default {steps})")
    p.add_argument("--seed", type=int, default=seed)
    p.add_argument("--out", default=out_default, required=out_default is None,
                   help="output folder" + (f" (default {out_default})" if out_default else ""))
    p.add_argument("--num-envs", type=POSITIVE, default=num_envs[0], help=f"{num_envs[1]} (default {num_envs[0]})")
    p.add_argument("--n-steps", type=POSITIVE, default=256, help="PPO rollout length per environment")
    p.add_argument("--checkpoint-every", type=POSITIVE, default=checkpoint_every,
                   help=f"environment steps between checkpoints (default {checkpoint_every})")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--resume", default=None, metavar="RUN",
                   help="go on from this output folder for --steps more steps (its env keywords, design and PPO settings): "
                        "from its end, or from its newest checkpoint if it was killed, or from the checkpoints/ppo_N_steps.zip named")
    p.add_argument("--init-from", default=None, metavar="RUN",
                   help="start this new run (its own environment settings, design and fresh schedules) from that run's "
                        "policy, observation statistics and design distribution: a curriculum, e.g. one obstacle, then two")


def _refuse_beside_resume(p: argparse.ArgumentParser, a: argparse.Namespace, given: list[str]) -> None:
    if a.resume is not None and given:
        p.error(f"--resume takes the environment keywords and the design from the run it resumes: drop {'/'.join(given)}")


def _reach_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reconf-train", description="PPO with design co-optimisation on a reconf environment.",
                                epilog=REACH_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("env_id", help="reconf/OrigamiReachKinematic-v0 or reconf/OrigamiReachPhysics-v0")
    _run_flags(p, 1_000_000, (8, "environments in the Rust batch"), 200_000, "runs/latest", 1)
    p.add_argument("--design", default=None,
                   help="coopt (default), coopt-goal (goal-conditioned mean) or fixed:S1,... (N·m/rad)")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="environment keyword, e.g. payload=true")
    p.add_argument("--ent-start", type=float, default=0.02)
    p.add_argument("--ent-end", type=float, default=0.001)
    p.add_argument("--lr", type=float, default=2.5e-4, help="initial learning rate (decays linearly to 0)")
    p.add_argument("--batch-size", type=POSITIVE, default=256)
    p.add_argument("--eval-episodes", type=POSITIVE, default=20, help="episodes of the final evaluation")
    p.add_argument("--eval-every", type=NON_NEGATIVE, default=50_000, help="environment steps between evaluations (0: none)")
    return p


def _train(argv: list[str]) -> int:
    from reconf.training.reach import train

    p = _reach_parser()
    a = p.parse_args(argv)
    _refuse_beside_resume(p, a, [f for f, v in (("--env", a.env), ("--design", a.design)) if v])
    r = train(a.env_id, a.steps, a.seed, a.design or "coopt", a.out, num_envs=a.num_envs,
              env_kwargs=parse_env_kwargs(a.env), ent_start=a.ent_start, ent_end=a.ent_end, lr=a.lr, n_steps=a.n_steps,
              batch_size=a.batch_size, eval_episodes=a.eval_episodes, eval_every=a.eval_every,
              checkpoint_every=a.checkpoint_every, progress=not a.no_progress, resume=a.resume, init_from=a.init_from)
    print(f"trained {r['train_steps']} steps in {r['train_wall_s']:.0f} s; evaluation: success {r['success_rate']:.0%}, "
          f"final error {r['final_error_mm_mean']:.2f} mm (mean); design mean {np.round(r['design_mean'], 2).tolist()} N·m/rad")
    print(f"saved: {a.out}/{MODEL}, vecnormalize.pkl, design.json, progress.csv, result.json")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``reconf-train``: PPO with design co-optimisation on a reach task (and ``sweep``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "sweep":
        return _refusing("reconf-train sweep", _sweep, argv[1:])
    return _refusing("reconf-train", _train, argv)


def _sweep(argv: list[str]) -> int:
    from reconf.training.sweep import sweep

    p = argparse.ArgumentParser(prog="reconf-train sweep", description="Seeds x designs as a Ray Tune experiment.")
    p.add_argument("env_id")
    p.add_argument("--seeds", default="1,2", help="comma-separated seeds")
    p.add_argument("--designs", default="coopt", help="semicolon-separated designs (coopt, coopt-goal, fixed:S1,...)")
    p.add_argument("--steps", type=POSITIVE, default=100_000, help="environment steps per trial")
    p.add_argument("--out", default="runs/sweep")
    p.add_argument("--address", default=None, help="Ray cluster address (default: Ray on this machine)")
    p.add_argument("--cpus-per-trial", type=float, default=1.0)
    p.add_argument("--num-envs", type=POSITIVE, default=4)
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="environment keyword")
    a = p.parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",")]
    except ValueError:
        p.error(f"--seeds takes comma-separated integers, got {a.seeds!r}")
    rows = sweep(a.env_id, seeds, a.designs.split(";"), a.steps, a.out, a.address, a.cpus_per_trial,
                 parse_env_kwargs(a.env), a.num_envs)
    for r in rows:
        print(f"seed {r['seed']:>4}  {r['design']:<24}  success {r.get('success_rate', float('nan')):.2f}  "
              f"error {r.get('final_error_mm_mean', float('nan')):.2f} mm  {r.get('error', '')}")
    print(f"table: {Path(a.out) / 'sweep.csv'}")
    return 0


def _evaluate(argv: list[str]) -> int:
    from reconf.training.plots import plot_evaluation, write_steps_csv
    from reconf.training.reach import evaluate

    p = argparse.ArgumentParser(prog="reconf-eval", description="Replay a saved reconf-train run.")
    p.add_argument("run", help="the reconf-train output folder")
    p.add_argument("--episodes", type=POSITIVE, default=20)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mean")
    p.add_argument("--sample-design", action="store_true",
                   help="draw each episode's stiffness from the learned distribution instead of its mean")
    p.add_argument("--plot", default=None, help="FILE.svg or FILE.png: tracks and distances")
    p.add_argument("--csv", default=None, help="FILE.csv: every step of every episode")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--record", default=None, metavar="FILE.mcap",
                   help="record every episode (3D scene, tendons, actions, rewards) to an MCAP file for Foxglove")
    a = p.parse_args(argv)
    r = evaluate(a.run, a.episodes, a.seed, deterministic=not a.stochastic, sample_design=a.sample_design,
                 record=a.record)
    if a.plot:
        plot_evaluation(r, a.plot)
    if a.csv:
        write_steps_csv(r, a.csv)
    if a.json:
        print(json.dumps({k: v for k, v in r.items() if k != "trajectories"}))
    else:
        print(f"episodes {r['episodes']}  success rate {r['success_rate']:.0%}  final error {r['final_error_mm_mean']:.2f} mm "
              f"(median {r['final_error_mm_median']:.2f})  length {r['episode_length_mean']:.0f} steps")
    return 0


def eval_main(argv: list[str] | None = None) -> int:
    """``reconf-eval``: replays a saved reach run."""
    return _refusing("reconf-eval", _evaluate, list(sys.argv[1:] if argv is None else argv))


def _quadruped_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reconf-train-quadruped",
                                description="Co-optimised gaits of the quadruped (reconf/QuadrupedLocomotion-v0): PPO "
                                            "with the design distribution, compared with the hand walking gait.")
    _run_flags(p, 200_000, (2, "environments in subprocesses (one per core)"), 20_000, None, 0)
    p.add_argument("--design", default=None, help="coopt (default, random start), coopt-hand (from the hand gait's design), "
                                                  "hand, or fixed:d1,...,d7 (design_names order)")
    p.add_argument("--base-gait", default=None, choices=["none", "hand_walk"],
                   help="what the actions are added to: none (default), or the hand walking pattern (a residual policy)")
    p.add_argument("--max-steps", type=POSITIVE, default=None, help="episode length in 0.1 s steps (default 100)")
    p.add_argument("--heading-per-rad", type=float, default=None,
                   help="penalty per radian turned from the start heading, every step (default 0: a gait may curve)")
    p.add_argument("--robot", metavar="FILE.toml", help="robot file (default: the built-in calibrated robot)")
    return p


def _quadruped_env_kwargs(a: argparse.Namespace) -> dict[str, Any]:
    env_kwargs = {k: v if (v := getattr(a, k)) is not None else default for k, default in QUADRUPED_ENV_FLAGS.items()}
    if a.robot:
        try:
            env_kwargs["robot_toml"] = Path(a.robot).read_text(encoding="utf-8")
        except OSError as e:
            raise Refusal(f"--robot {a.robot}: {e.strerror}") from e
    return env_kwargs


def _train_quadruped(argv: list[str]) -> int:
    from reconf.training.quadruped import train

    p = _quadruped_parser()
    a = p.parse_args(argv)
    flags = [("--design", a.design), ("--base-gait", a.base_gait), ("--max-steps", a.max_steps),
             ("--heading-per-rad", a.heading_per_rad), ("--robot", a.robot)]
    _refuse_beside_resume(p, a, [f for f, v in flags if v is not None])
    r = train(a.steps, a.out, a.design or "coopt", a.seed, a.num_envs, a.n_steps, progress=not a.no_progress,
              env_kwargs=_quadruped_env_kwargs(a), checkpoint_every=a.checkpoint_every, resume=a.resume,
              init_from=a.init_from)
    print(json.dumps({k: r[k] for k in ("steps", "wall_s", "steps_per_s")} | {
        k: {m: r[k][m] for m in ("speed_mm_s", "energy_j_per_m", "falls", "heading_change_deg", "design")}
        for k in ("learned", "hand_walk", "hand_pattern_with_learned_design")}, indent=1))
    return 0


def quadruped_main(argv: list[str] | None = None) -> int:
    """``reconf-train-quadruped``: co-optimised gaits beside the hand gait."""
    return _refusing("reconf-train-quadruped", _train_quadruped, list(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
