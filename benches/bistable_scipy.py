"""What a researcher would write instead: the same bistable computations in numpy/scipy.

Same model and parameters as reconf's `thesis-forward` preset. Prints one line per task with
the median wall time; BENCHMARKS.md records these beside the criterion numbers.
Run: .venv/bin/python benches/bistable_scipy.py
"""

import statistics
import time

import numpy as np
from scipy.optimize import brentq, fsolve, minimize

KB, KT, KS = 8.296, 1.620, 0.1518  # mJ/rad^2 per beam/tube, mJ/mm^2
LT, LE, LIN, N = 38.0, 19.9807, 31.9548, 2  # mm
BEND = np.radians(160.0)


def L(t):
    t = np.asarray(t, dtype=float)
    safe = np.where(t == 0.0, 1.0, t)
    g = np.where(t == 0.0, 0.5, np.sin(safe / 2) / safe)
    dg = np.where(t == 0.0, 0.0, (0.5 * np.cos(safe / 2) * safe - np.sin(safe / 2)) / safe**2)
    return 2 * LT * g + 2 * LE * np.cos(t / 2), 2 * LT * dg - LE * np.sin(t / 2)


def energy(t, th_in, lc):
    l, _ = L(t)
    d = np.maximum(0.0, l - lc - LIN)
    return N * 0.5 * KT * t**2 + N * 0.5 * KB * (t - th_in) ** 2 + 0.5 * KS * d**2


def slope(t, th_in, lc):
    l, dl = L(t)
    d = np.maximum(0.0, l - lc - LIN)
    return N * KT * t + N * KB * (t - th_in) + KS * d * dl


def forward_scipy(th_in, lc, samples=721):
    """Bracket sign changes of U' on a grid, refine each with brentq."""
    grid = np.linspace(-BEND, BEND, samples)
    s = slope(grid, th_in, lc)
    roots = []
    for i in np.nonzero(np.sign(s[:-1]) != np.sign(s[1:]))[0]:
        roots.append(brentq(slope, grid[i], grid[i + 1], args=(th_in, lc), xtol=1e-13))
    return roots


def phase_per_cell(nt=201, nl=161):
    out = np.empty((nl, nt), dtype=np.int8)
    for j, lc in enumerate(np.linspace(8, 40, nl)):
        for i, th in enumerate(np.linspace(-np.pi, np.pi, nt)):
            out[j, i] = len(forward_scipy(th, lc))
    return out


def phase_vectorised(nt=201, nl=161, samples=721):
    """Whole grid at once: U' on (L_c, theta_in, theta), count sign changes."""
    th_in = np.linspace(-np.pi, np.pi, nt)[None, :, None]
    lc = np.linspace(8, 40, nl)[:, None, None]
    t = np.linspace(-BEND, BEND, samples)[None, None, :]
    s = slope(t, th_in, lc)
    return (np.sign(s[..., :-1]) != np.sign(s[..., 1:])).sum(axis=-1)


def inverse_angles(tl=np.radians(-90), tr=np.radians(60)):
    def eqs(x):
        th_in, lc = x
        return [slope(tl, th_in, lc), slope(tr, th_in, lc)]

    return fsolve(eqs, [0.0, 20.0], xtol=1e-12)


def barriers(th_in, lc):
    r = forward_scipy(th_in, lc)
    if len(r) != 3:
        return None
    u = [energy(x, th_in, lc) for x in r]
    return u[1] - u[0], u[1] - u[2]


def inverse_barriers(el=50.0, er=30.0):
    def cost(x):
        b = barriers(x[0], x[1])
        return 1e6 if b is None else (b[0] - el) ** 2 + (b[1] - er) ** 2

    return minimize(cost, [0.0, 15.0], method="Nelder-Mead", options={"xatol": 1e-8, "fatol": 1e-12, "maxiter": 2000}).x


def timeit(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


if __name__ == "__main__":
    a = phase_per_cell(41, 33)
    b = phase_vectorised(41, 33)
    assert (a == b).all(), "the two numpy/scipy phase grids disagree"
    for name, fn, rep in [
        ("forward_solve", lambda: forward_scipy(np.radians(-30), 25.0), 50),
        ("phase_grid_201x161 per-cell scipy", phase_per_cell, 1),
        ("phase_grid_201x161 vectorised numpy", phase_vectorised, 3),
        ("inverse_angles fsolve", inverse_angles, 50),
        ("inverse_barriers nelder-mead", inverse_barriers, 3),
    ]:
        print(f"{name:40s} {timeit(fn, rep) * 1e3:12.3f} ms")
