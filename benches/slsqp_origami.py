"""What a researcher would write instead: the three-tendon forward model of section 4.2.1
solved with scipy's SLSQP (analytic gradient), timed in the same run as reconf's solvers
(called through the Python bridge) on the same problems.

Problem: N = 2, 4, 5 modules (CW, CCW alternating, default preset), seeded SVJ stiffness in
0.4..2.5 N·mm/rad, tendon displacements D = (8.2, 2.9, 0.6) mm, no tube stiffness (the case
in which an analytic gradient is easy): minimise sum 2 s acos(b / b_ini)^2 subject to
sum_j b_i^j <= N b_ini - D_i (Eq. 4.11) and b_min <= b <= b_ini. Every solve starts cold.
Prints one line per solver and N with the median wall time per solve and the ratio to SLSQP.
With k_tube > 0 the problem is the general, non-separable one: the SLSQP reference solves
the tube-free problem, so the last column there is the tubes' effect, not an error.
Run: .venv/bin/python benches/slsqp_origami.py  (after `maturin develop --release`)
"""

import statistics
import time

import numpy as np
from scipy.optimize import minimize

from reconf import origami

D = np.array([8.2, 2.9, 0.6])


def stiffness(n):
    """The same xorshift sequence as benches/benches/origami.rs (N·mm/rad)."""
    state = 0x2545F4914F6CDD1D
    mask = (1 << 64) - 1
    out = []
    for _ in range(3 * n):
        state ^= (state << 13) & mask
        state ^= state >> 7
        state ^= (state << 17) & mask
        out.append(0.4 + 2.1 * (state % 10_000) / 10_000.0)
    return np.array(out)


def geometry():
    g = origami.origami_geometry("CW")
    b_ini = float(g["diagonal_mm"][0])
    a = float(g["vertical_mm"][0])
    p = g["bottom_joints_mm"]
    side = float(np.linalg.norm(p[0] - p[1]))
    return b_ini, abs(a - side) * 1.0001


def slsqp(s, b_ini, b_min):
    n = len(s) // 3

    def energy(b):  # mJ, with s in N·mm/rad and b in mm
        x = np.clip(b / b_ini, -1.0, 1.0)
        return float(np.sum(2.0 * s * np.arccos(x) ** 2))

    def grad(b):
        x = np.clip(b / b_ini, -1.0 + 1e-15, 1.0 - 1e-15)
        return -4.0 * s * np.arccos(x) / np.sqrt(1.0 - x * x) / b_ini

    rows = np.zeros((3, 3 * n))
    for side in range(3):
        rows[side, side::3] = 1.0
    cons = {
        "type": "ineq",
        "fun": lambda b: (n * b_ini - D) - rows @ b,
        "jac": lambda b: -rows,
    }
    x0 = np.full(3 * n, b_ini * (1.0 - 1e-9))
    res = minimize(
        energy, x0, jac=grad, constraints=[cons], bounds=[(b_min, b_ini)] * (3 * n), method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 500},
    )
    if not res.success:
        raise RuntimeError(res.message)
    return res.x


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    b_ini, b_min = geometry()
    print(f"{'solver':<34} {'N':>2} {'median per solve':>18} {'SLSQP / this':>13} {'max |db| mm':>12}")
    for n in (2, 4, 5):
        s = stiffness(n)
        chir = ["CW" if m % 2 == 0 else "CCW" for m in range(n)]
        ref = slsqp(s, b_ini, b_min)
        t_slsqp = median_time(lambda: slsqp(s, b_ini, b_min), 30)
        print(f"{'scipy SLSQP (analytic gradient)':<34} {n:>2} {t_slsqp * 1e3:>15.3f} ms {1.0:>13.1f} {0.0:>12.2e}")
        runs = [
            ("reconf separable (k_tube = 0)", 0.0, "separable"),
            ("reconf SQP/clarabel (k_tube = 0)", 0.0, "sqp"),
            ("reconf SQP/clarabel (k_tube > 0)", None, "sqp"),
            ("reconf Newton (k_tube > 0)", None, "newton"),
        ]
        for label, k_tube, method in runs:
            chain = origami.ThreeTendonChain(chir, k_tube_nm_per_rad=k_tube)
            sol = chain.solve(s, D, warm=False, method=method)
            if method == "newton" and sol["path"] != "newton":
                raise RuntimeError(f"fast path fell back to the SQP for N = {n}")
            err = float(np.max(np.abs(sol["diagonals_mm"] - ref)))
            t = median_time(lambda: chain.solve(s, D, warm=False, method=method), 200)
            print(f"{label:<34} {n:>2} {t * 1e3:>15.3f} ms {t_slsqp / t:>13.1f} {err:>12.2e}")


if __name__ == "__main__":
    main()
