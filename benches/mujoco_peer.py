"""MuJoCo peer of `reconf-cli simulate`: the same two-module manipulator as an MJCF model
(exported by `simulate --export-mjcf`: every link a body on ball joints, SVJs as ball joints
with stiffness, `connect` equalities closing the loops, spatial tendons with tension-only
position actuators), stepped with the `mujoco` package beside the rapier simulation.

Reports, for the same commands:
  * settled end-effector positions of both (gravity off and on), and their distance;
  * physics steps per second of both on one core under the thesis's random actions.

Both tendon drives close the loop on tendon length (the rapier winch's integral action; here
the same law on the MuJoCo actuators' set-points at 10 Hz), so settled shapes are comparable.

Usage (from the repository root):
    cargo build --release -p reconf-cli
    python3 -m venv .venv-mujoco && .venv-mujoco/bin/pip install mujoco==4.0.1 numpy
    .venv-mujoco/bin/python benches/mujoco_peer.py [--cli target/release/reconf-cli]
"""

import argparse
import json
import os
import subprocess
import tempfile
import time

import mujoco
import numpy as np

CONTROL_DT = 0.1
PHYSICS_PER_CONTROL = 10

CASES = [
    # (stiffness S, 3 per module, N·m/rad; tendon displacements, mm)
    ("1,1,1,1,1,1", "8,3,0"),
    ("2.5,1,1,0.5,1,1", "10,0,0"),
    ("0.5,1,1,2.5,1,1", "10,0,0"),
    ("0.81,0.80,2.39,0.94,1.27,2.12", "6,9,4"),
]


def reconf(cli, *args):
    out = subprocess.run([cli, "simulate", "--modules", "2", "--k-tube-nm-per-rad", "0", *args],
                         check=True, capture_output=True, text=True)
    return out.stdout


def mujoco_settle(xml, d_mm, ki=5.0, max_control=3000):
    """Ramp to `d_mm` at 1 mm per control step, hold until at rest; end effector in mm."""
    m = mujoco.MjModel.from_xml_path(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rest = d.ten_length.copy()
    goal = np.asarray(d_mm) * 1e-3
    cmd = np.zeros(3)
    retraction = np.zeros(3)
    calm = 0
    for _ in range(max_control):
        cmd += np.clip(goal - cmd, -1e-3, 1e-3)
        desired = rest - cmd
        retraction = np.clip(retraction + ki * (d.ten_length - desired) * CONTROL_DT, 0.0, None)
        retraction[cmd <= 0] = 0.0
        d.ctrl[:] = desired - retraction
        mujoco.mj_step(m, d, nstep=PHYSICS_PER_CONTROL)
        if not np.isfinite(d.qpos).all():
            raise RuntimeError("MuJoCo went unstable")
        at_goal = np.all(cmd == goal)
        still = np.abs(d.qvel).max() < 1e-6 and np.abs(d.ten_length - desired)[cmd > 0].max(initial=0) < 1e-7
        calm = calm + 1 if (at_goal and still) else 0
        if calm >= 5:
            break
    violation = np.abs(d.efc_pos[: d.ne]).max() if d.ne else 0.0
    return d.site("end_effector").xpos * 1e3, violation * 1e3


def mujoco_speed(xml, control_steps, seed=1):
    m = mujoco.MjModel.from_xml_path(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rest = d.ten_length.copy()
    rng = np.random.default_rng(seed)
    cmd = np.zeros(3)
    start = time.perf_counter()
    for _ in range(control_steps):
        cmd = np.clip(cmd + rng.uniform(-1e-3, 1e-3, 3), 0.0, 0.03)
        d.ctrl[:] = rest - cmd
        mujoco.mj_step(m, d, nstep=PHYSICS_PER_CONTROL)
    elapsed = time.perf_counter() - start
    if not np.isfinite(d.qpos).all():
        raise RuntimeError("MuJoCo went unstable under random commands")
    return control_steps * PHYSICS_PER_CONTROL / elapsed


def reconf_speed(cli, control_steps):
    def run(steps):
        start = time.perf_counter()
        reconf(cli, "--random-seed", "1", "--steps", str(steps), "--format", "csv")
        return time.perf_counter() - start

    base = min(run(1) for _ in range(3))
    return control_steps * PHYSICS_PER_CONTROL / (run(control_steps) - base)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default="target/release/reconf-cli")
    ap.add_argument("--control-steps", type=int, default=3000)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as tmp:
        print(f"MuJoCo {mujoco.__version__}; two modules, tube stiffness 0\n")
        print("| S (N·m/rad) | D (mm) | gravity | reconf end effector (mm) | MuJoCo end effector (mm) | distance (mm) | MuJoCo loop gap (mm) |")
        print("|---|---|---|---|---|---|---|")
        for s, dmm in CASES:
            for gravity in ("off", "on"):
                xml = os.path.join(tmp, "stack.xml")
                out = reconf(args.cli, "--stiffness", s, "--tendon-mm", dmm, "--settle", "--steps", "600",
                             "--gravity", gravity, "--export-mjcf", xml, "--format", "json")
                final = json.loads(out)["final"]
                ours = np.array(final["end_effector_mm"])
                theirs, gap = mujoco_settle(xml, [float(x) for x in dmm.split(",")])
                dist = np.linalg.norm(ours - theirs)
                fmt = lambda p: "(" + ", ".join(f"{x:.3f}" for x in p) + ")"
                print(f"| {s} | {dmm} | {gravity} | {fmt(ours)}{'' if final['settled'] else ' (not settled)'} | "
                      f"{fmt(theirs)} | {dist:.3f} | {gap:.3f} |")
        xml = os.path.join(tmp, "speed.xml")
        reconf(args.cli, "--tendon-mm", "0,0,0", "--steps", "1", "--export-mjcf", xml)
        mj = mujoco_speed(xml, args.control_steps)
        rs = reconf_speed(args.cli, args.control_steps)
        print(f"\nphysics steps/s under random commands ({args.control_steps} control steps, one core): "
              f"reconf (rapier) {rs:,.0f}, MuJoCo {mj:,.0f}")


if __name__ == "__main__":
    main()
