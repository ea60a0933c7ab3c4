#!/usr/bin/env python3
"""The static counterpart of the thesis's Fig. 4.1: which goals in the x-z plane (y = 0) the
quasi-static arm reaches, for fixed stiffness sets and for the best stiffness per goal.

    .venv/bin/python scripts/workspace-map.py [--modules 4] [--step-mm 10] [--out docs/figures/workspace-map.svg]

A goal counts as reached when `ThreeTendonChain.closest_reach` (exact Jacobians, projected
Levenberg-Marquardt over D, and over S too for "best S per goal") ends within 0.1 mm of it;
"best S per goal" counts a goal that any of the fixed sets or the free search reaches (the
free search is local, so it alone can miss goals a fixed set reaches).
Prints the share of the grid each design reaches.
"""

from __future__ import annotations

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import reconf.origami as o  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modules", type=int, default=4)
    ap.add_argument("--step-mm", type=float, default=10.0)
    ap.add_argument("--tolerance-mm", type=float, default=0.1)
    ap.add_argument("--out", default="docs/figures/workspace-map.svg")
    a = ap.parse_args()
    n = a.modules
    chain = o.ThreeTendonChain(["CW" if m % 2 == 0 else "CCW" for m in range(n)])
    rest = chain.solve(np.ones(3 * n), np.zeros(3), warm=False)["end_effector_mm"][2]
    xs = np.arange(-rest, rest + 1e-9, a.step_mm)
    zs = np.arange(-0.4 * rest, rest + a.step_mm, a.step_mm)
    designs = {
        "uniform 1.0 N·m/rad": [1.0] * (3 * n),
        "soft bottom (0.5 -> 2.5)": list(np.repeat(np.linspace(0.5, 2.5, n), 3)),
        "soft top (2.5 -> 0.5)": list(np.repeat(np.linspace(2.5, 0.5, n), 3)),
        "best S per goal": None,
    }
    fig, axes = plt.subplots(1, len(designs), figsize=(4.2 * len(designs), 4.4), sharey=True)
    union = np.zeros((len(zs), len(xs)), bool)
    for ax, (name, s) in zip(axes, designs.items()):
        t0 = time.time()
        hit = np.zeros((len(zs), len(xs)), bool)
        for i, z in enumerate(zs):
            for j, x in enumerate(xs):
                if s is None and union[i, j]:
                    hit[i, j] = True  # one of the fixed sets already reaches it
                    continue
                r = chain.closest_reach([x, 0.0, z], fixed_stiffness=s, starts=4 if s is None else 6, seed=1)
                hit[i, j] = r["error_mm"] < a.tolerance_mm
        union |= hit
        ax.imshow(hit, origin="lower", extent=[xs[0], xs[-1], zs[0], zs[-1]], cmap="Greens", vmin=0, vmax=1.4, aspect="equal")
        ax.plot([0], [rest], "k^")
        ax.set_title(f"{name}\n{hit.mean():.0%} of the grid", fontsize=9)
        ax.set_xlabel("x (mm)")
        print(f"{name}: {hit.mean():.1%} of {hit.size} goals reached ({time.time() - t0:.0f} s)")
    axes[0].set_ylabel("z (mm)")
    fig.suptitle(f"{n}-module arm, goals in the x-z plane (y = 0) reached by the quasi-static model (green); rest tip: triangle", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out)


if __name__ == "__main__":
    main()
