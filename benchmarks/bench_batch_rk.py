"""Benchmark: :func:`solve_batch` against a Python loop of ``solve_ivp``.

N cases of a 5-state linear system ``x' = A_i x + b sin(t)`` with per-case
stable matrices ``A_i`` over 20 s, both with RK45 at the same tolerances.
Prints the median wall time of several runs of each, their ratio (measured
in the same run) and the largest deviation between the two results.

Run from the repository root::

    python benchmarks/bench_batch_rk.py [--cases 1000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from ctrlbounds.integrators.batch_rk import solve_batch  # noqa: E402

DIM = 5
T_END = 20.0


def make_cases(n_cases, seed=0):
    """Per-case stable matrices (spectral abscissa in [-1.5, -0.1]) and states."""
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(n_cases, DIM, DIM))
    abscissa = np.max(np.linalg.eigvals(raw).real, axis=1)
    shift = abscissa + rng.uniform(0.1, 1.5, n_cases)
    A = raw - shift[:, None, None] * np.eye(DIM)
    b = np.ones(DIM)
    y0 = rng.normal(size=(n_cases, DIM))
    return A, b, y0


def run_batch(A, b, y0, t_eval, rtol, atol):
    def rhs(t, x, cases):
        return np.einsum("nij,nj->ni", A[cases], x) + np.sin(t)[:, None] * b

    return solve_batch(rhs, (0.0, T_END), y0, t_eval=t_eval, rtol=rtol, atol=atol).y


def run_loop(A, b, y0, t_eval, rtol, atol):
    out = np.empty((y0.shape[0], DIM, t_eval.size))
    for i in range(y0.shape[0]):
        Ai = A[i]
        sol = solve_ivp(lambda t, x: Ai @ x + np.sin(t) * b, (0.0, T_END), y0[i],
                        method="RK45", t_eval=t_eval, rtol=rtol, atol=atol)
        out[i] = sol.y
    return out


def timed(func, *args):
    start = time.perf_counter()
    result = func(*args)
    return time.perf_counter() - start, result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rtol", type=float, default=1e-6)
    parser.add_argument("--atol", type=float, default=1e-9)
    args = parser.parse_args(argv)

    A, b, y0 = make_cases(args.cases)
    t_eval = np.linspace(0.0, T_END, 201)
    tol = (args.rtol, args.atol)
    batch_times, loop_times = [], []
    for _ in range(args.repeats):
        dt, y_batch = timed(run_batch, A, b, y0, t_eval, *tol)
        batch_times.append(dt)
        dt, y_loop = timed(run_loop, A, b, y0, t_eval, *tol)
        loop_times.append(dt)
    batch, loop = statistics.median(batch_times), statistics.median(loop_times)
    scale = np.max(np.abs(y_loop), axis=2, keepdims=True)
    deviation = np.max(np.abs(y_batch - y_loop) / scale)
    print(f"{args.cases} cases, {DIM} states, t in [0, {T_END}], rtol={args.rtol:g}, "
          f"atol={args.atol:g}, {args.repeats} runs each")
    print(f"solve_batch        median {batch:8.3f} s  (runs: "
          + ", ".join(f"{t:.3f}" for t in batch_times) + ")")
    print(f"solve_ivp loop     median {loop:8.3f} s  (runs: "
          + ", ".join(f"{t:.3f}" for t in loop_times) + ")")
    print(f"speed-up           {loop / batch:8.1f}x")
    print(f"max deviation      {deviation:.2e} (relative to each component's peak)")


if __name__ == "__main__":
    main()
