"""Benchmark: ``cb.sweep`` against a Python loop of ``cb.simulate`` and against its right-hand side.

Example 6 of the paper over its uncertainty box (a1 in [-5, 0.1],
a2 in [-5, -2], a3 in [-5, -3], b in [0.5, 10] with B = b B_nominal
(ERRATA.md 12), g_phi1..3 in [-3, 3]), 20 s, the same Sobol' points for
all.  For each size n it measures in one run, as medians of interleaved
rounds after a warm-up:

- the sweep: sampling, building every closed loop, and integrating all of
  them together (:func:`ctrlbounds.sweep`, one process); and the building
  alone (``build`` on the same points), so that the sweep's own part shows;
- the loop: building each closed loop and ``cb.simulate`` on it (LSODA,
  the simulator's default), on the first ``--loop-cases`` cases of the
  sweep (all by default without noise; 50 with it, where the loop takes
  about 0.6 s per case), scaled per case;
- the baseline of issue 22: the hand-vectorized numpy right-hand side of
  the same loop (:func:`hand_rhs`, checked against the sweep's own) on
  ``n`` rows, per row.

It prints both times, the ratio loop/sweep, the verdict agreement and the
largest margin difference on the looped cases, and issue 22's goals as
ratios: sweep time per case over the time of 1647 rows of the hand
right-hand side (1647: the rows per case of the sweep when the issue was
filed) and over the rows the sweep uses now (counted in a separate,
untimed run); and loop/sweep with the paper's noise (goal >= 30x).  Both
sides use the simulator's default tolerances (rtol 1e-8, atol 1e-10) and
output grid (2001 points).  ``--f none`` (default): no disturbance;
``--f paper``: the disturbance (2_10); ``--f both``.

Run from the repository root::

    python benchmarks/bench_sweep.py [--f none|paper|both] [--sizes 100 1000] [--repeat 3]
                                     [--loop-cases K]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np
import scipy.linalg
from scipy.special import expit

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import ctrlbounds as cb  # noqa: E402
from ctrlbounds.engine.batch import BatchLoop  # noqa: E402
from ctrlbounds.simulation import FunctionSignal, as_signal  # noqa: E402
from ctrlbounds.sweeps import batch_loop, sweep  # noqa: E402

T_END = 20.0
B_NOMINAL = np.array([[1.0, 2.0], [1.0, 1.0], [1.0, 2.0]])
D = np.ones((3, 1))
L = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0]])
K1 = 0.01 * np.array([[0.0, 0.0], [-1.0, -1.0]])
K2 = np.array([[1.5, -1.75], [-1.0, 1.0]])
X0 = np.array([5 / 3, 2 / 3, -1.0])
PHI = cb.eps_transform(cb.corridor_5_11(np.linalg.norm(L @ X0) + 0.01), "logistic")
CTRL = cb.output_feedback(K1, K2)
SPACE = {"a1": (-5.0, 0.1), "a2": (-5.0, -2.0), "a3": (-5.0, -3.0), "b": (0.5, 10.0),
         "g1": (-3.0, 3.0), "g2": (-3.0, 3.0), "g3": (-3.0, 3.0)}


def build(p):
    """One Example 6 closed loop from the public API."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [p["a1"], p["a2"], p["a3"]]])
    G = np.zeros((3, 3))
    G[2] = [p["g1"], p["g2"], p["g3"]]
    plant = cb.sector_plant(A, p["b"] * B_NOMINAL, L, D, G=G, nonlinearity=lambda x, t: np.sin(x))
    return cb.closed_loop(plant, PHI, CTRL), X0


# -- the baseline: Example 6's loop as a hand-vectorized numpy right-hand side ------------
# w' = (z', eps') for rows of cases: the plant x' = A x + b B0 u + G sin(x) of (5_10) with
# u = K1 y + K2 eps (5_2), z = N x, y = Phi(eps, t) = L x of the logistic transform (2_2) on
# the corridor (5_11), eps' from (2_3); check() compares it with the sweep's BatchLoop.
_N = scipy.linalg.null_space(L).T                    # z = N x, as ctrlbounds' coordinates
_W = np.linalg.inv(np.vstack([_N, L]))               # x = Wz z + Wy y
_G0 = float(np.linalg.norm(L @ X0) + 0.01)        # the corridor's g0 (5_11)
_RATE = 0.5


def _bounds(t):
    """``(lower, upper, dlower, dupper)`` of the corridor (5_11), each a pair of rows."""
    e, c, s = np.exp(-_RATE * t), np.cos(_RATE * t), np.sin(_RATE * t)
    up = ((_G0 - 0.1) * e + 0.1, (_G0 - 2.0) * c + _G0 - 0.1)
    lo = ((_G0 - 2.0) * e - 0.2, c + 0.8)
    dup = (-_RATE * (_G0 - 0.1) * e, -_RATE * (_G0 - 2.0) * s)
    dlo = (-_RATE * (_G0 - 2.0) * e, -_RATE * s)
    return lo, up, dlo, dup


def hand_rhs(t, X, p):
    """``w'`` of rows ``X`` ``(rows, 3)`` at times `t` for parameters `p` (dict of ``(rows,)``)."""
    z, eps = X[:, 0], (X[:, 1], X[:, 2])
    y, d_eps, d_t = [], [], []
    for e, lo, up, dlo, dup in zip(eps, *_bounds(t)):              # (2_2) channel by channel
        s, sc = expit(e), expit(-e)
        width = up - lo
        y.append(np.where(e >= 0, up - width * sc, lo + width * s))
        d_eps.append(width * s * sc)
        d_t.append(dlo * sc + dup * s)
    x = [_W[i, 0] * z + _W[i, 1] * y[0] + _W[i, 2] * y[1] for i in range(3)]
    u = [K1[j, 0] * y[0] + K1[j, 1] * y[1] + K2[j, 0] * eps[0] + K2[j, 1] * eps[1] for j in range(2)]
    b = p["b"]
    Bu = [b * (B_NOMINAL[i, 0] * u[0] + B_NOMINAL[i, 1] * u[1]) for i in range(3)]
    dx = (x[1] + Bu[0], x[2] + Bu[1],
          p["a1"] * x[0] + p["a2"] * x[1] + p["a3"] * x[2] + Bu[2]
          + p["g1"] * np.sin(x[0]) + p["g2"] * np.sin(x[1]) + p["g3"] * np.sin(x[2]))
    out = np.empty_like(X)
    out[:, 0] = _N[0, 0] * dx[0] + _N[0, 1] * dx[1] + _N[0, 2] * dx[2]
    for k in range(2):                                            # (2_3)
        out[:, 1 + k] = (L[k, 0] * dx[0] + L[k, 1] * dx[1] + L[k, 2] * dx[2]
                         - d_t[k]) / d_eps[k]
    return out


def random_rows(n, seed=0):
    """``(t, X, params)`` of `n` random rows (times in [0, 20], parameters in the box)."""
    rng = np.random.default_rng(seed)
    params = {name: rng.uniform(lo, hi, n) for name, (lo, hi) in SPACE.items()}
    return rng.uniform(0.0, T_END, n), rng.normal(size=(n, 3)), params


def check(n=64):
    """Largest relative difference between :func:`hand_rhs` and the batched loop's rhs."""
    t, X, params = random_rows(n, seed=1)
    cases = [{name: float(values[i]) for name, values in params.items()} for i in range(n)]
    loop = BatchLoop([build(case)[0].spec for case in cases], as_signal(None, 1, t0=0.0))
    ref = loop.rhs(t, X, np.arange(n))
    return float(np.max(np.abs(hand_rhs(t, X, params) - ref) / (1.0 + np.abs(ref))))


def seconds_per_row(rows, repeat=31):
    """Median time of :func:`hand_rhs` on `rows` rows, per row."""
    t, X, params = random_rows(rows)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        hand_rhs(t, X, params)
        times.append(time.perf_counter() - start)
    return float(np.median(times)) / rows


def disturbance(kind):
    if kind == "none":
        return None
    noise = cb.band_limited_white_noise(0.1, 0.1, T_END, seed=0)
    return FunctionSignal(lambda t: 0.1 + np.sin(3 * t), size=1) + noise.map(
        lambda d: cb.saturate(d / 0.3))


#: The rows per case of the sweep when issue 22 was filed (f = 0, n = 1000).
ISSUE_ROWS = 1647


def run_loop(result, f, cases):
    """Build and simulate the cases `cases` of `result` one after another."""
    inside, margins = [], []
    for i in cases:
        clsys, x0 = build(result.case(i).params)
        resp = cb.simulate(clsys, T_END, f, x0, on_exit="return")
        inside.append(resp.inside)
        margins.append(resp.min_margin)
    return np.array(inside), np.array(margins)


def build_all(result):
    """``build`` on every case of `result` (the part of the sweep that is python-control's)."""
    for i in range(len(result)):
        build(result.case(i).params)


def rows_per_case(n, f):
    """Right-hand-side rows per case of one sweep, counted in an untimed run.

    ``(solver rows, Jacobian rows, all rows)``: the rows of the batch
    solver's right-hand-side calls (issue 22's 1647), those of its Jacobian
    calls, and all right-hand-side rows, the re-integration about the
    extrema (:mod:`ctrlbounds.sweeps.batch_loop`) included.
    """
    counts, solving = [0, 0, 0], [False]
    rhs, both = BatchLoop._rhs, BatchLoop.rhs_and_jacobian
    solver = batch_loop.SOLVERS["Radau"]

    def counted_rhs(self, X, parts):
        counts[0 if solving[0] else 2] += X.shape[0]
        return rhs(self, X, parts)

    def counted_both(self, t, X, cases):
        counts[1] += X.shape[0]
        return both(self, t, X, cases)

    def counted_solver(*args, **kwargs):
        solving[0] = True
        try:
            return solver(*args, **kwargs)
        finally:
            solving[0] = False

    BatchLoop._rhs, BatchLoop.rhs_and_jacobian = counted_rhs, counted_both
    batch_loop.SOLVERS["Radau"] = counted_solver
    try:
        sweep(build, SPACE, T_END, n=n, f=f, progress=False)
    finally:
        BatchLoop._rhs, BatchLoop.rhs_and_jacobian = rhs, both
        batch_loop.SOLVERS["Radau"] = solver
    return counts[0] / n, counts[1] / n, (counts[0] + counts[2]) / n


def _timed(func, *args):
    start = time.perf_counter()
    value = func(*args)
    return time.perf_counter() - start, value


def measure(n, f, repeat, loop_cases):
    """Interleaved rounds at size `n`: the medians and the agreement on the looped cases."""
    sweeps, builds, loops, rows = [], [], [], []
    for _ in range(repeat):
        t_sweep, result = _timed(lambda: sweep(build, SPACE, T_END, n=n, f=f, progress=False))
        cases = range(min(loop_cases, len(result)))
        t_build, _ = _timed(build_all, result)
        t_loop, (inside, margins) = _timed(run_loop, result, f, cases)
        rows.append(seconds_per_row(n))
        sweeps.append(t_sweep)
        builds.append(t_build)
        loops.append(t_loop / len(cases))
    picked = np.arange(len(cases))
    return dict(
        sweep=np.median(sweeps) / n, build=np.median(builds) / n, loop=np.median(loops),
        ratio=np.median(np.array(loops) * n / np.array(sweeps)), row=np.median(rows),
        agree=int(np.sum(inside == result.inside[picked])), looped=len(cases),
        dmargin=float(np.max(np.abs(margins - result.min_margin[picked]))),
        inside=int(result.inside.sum()), simulated=int(np.sum(np.asarray(result.path) == "simulate")))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--f", choices=("none", "paper", "both"), default="none")
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--repeat", type=int, default=3,
                        help="interleaved rounds per size (medians are reported)")
    parser.add_argument("--loop-cases", type=int, default=None,
                        help="cases of the cb.simulate loop per round (default: all for "
                             "--f none, 50 for --f paper), scaled per case")
    args = parser.parse_args(argv)
    print(f"hand-vectorized rhs against the sweep's: largest relative difference "
          f"{check():.1e}")
    kinds = ("none", "paper") if args.f == "both" else (args.f,)
    for kind in kinds:
        f = disturbance(kind)
        loop_cases = args.loop_cases or (10 ** 9 if kind == "none" else 50)
        print(f"\nExample 6, {T_END:g} s, f = {'0' if f is None else '(2_10), seed 0'}, "
              f"rtol 1e-8, atol 1e-10, 2001 output times, median of {args.repeat} interleaved "
              "rounds; times per case")
        # Warm-up: imports, caches and first-call costs are paid before timing.
        run_loop(sweep(build, SPACE, T_END, n=2, f=f, progress=False), f, range(2))
        print(f"{'n':>6} {'sweep':>9} {'build':>9} {'loop':>9} {'loop/sweep':>10} {'verdicts':>9} "
              f"{'max|dmargin|':>12} {'inside':>6} {'rows':>6} {'row [ns]':>8} "
              f"{'/1647 rows':>10} {'/rows':>7}")
        for n in args.sizes:
            m = measure(n, f, args.repeat, loop_cases)
            rhs_rows, jac_rows, all_rows = rows_per_case(n, f)
            print(f"{n:>6} {m['sweep'] * 1e3:>7.2f}ms {m['build'] * 1e3:>7.2f}ms "
                  f"{m['loop'] * 1e3:>7.1f}ms {m['ratio']:>9.1f}x {m['agree']:>4}/{m['looped']:<4} "
                  f"{m['dmargin']:>12.2e} {m['inside']:>6} {rhs_rows:>6.0f} {m['row'] * 1e9:>8.1f} "
                  f"{m['sweep'] / (ISSUE_ROWS * m['row']):>9.1f}x "
                  f"{m['sweep'] / (rhs_rows * m['row']):>6.1f}x")
            print(f"       (sweep without build: {(m['sweep'] - m['build']) * 1e3:.2f} ms per case, "
                  f"{(m['sweep'] - m['build']) / (ISSUE_ROWS * m['row']):.1f}x 1647 rows; "
                  f"rows per case: {rhs_rows:.0f} in the solver, {jac_rows:.0f} Jacobian rows, "
                  f"{all_rows:.0f} with the extrema's; {m['simulated']} cases re-run by "
                  "cb.simulate)")
        if kind == "none":
            print("goal (issue 22): sweep per case <= 4x the time of 1647 hand-rhs rows")
        else:
            print("goal (issue 22): loop/sweep >= 30x at n = 1000")


if __name__ == "__main__":
    main()
