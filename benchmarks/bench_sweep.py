"""Benchmark: ``cb.sweep`` against a Python loop of ``cb.simulate``.

Example 6 of the paper over its uncertainty box (a1 in [-5, 0.1],
a2 in [-5, -2], a3 in [-5, -3], b in [0.5, 10] with B = b B_nominal
(ERRATA.md 12), g_phi1..3 in [-3, 3]), 20 s, the same Sobol' points for
both.  For n = 100 and n = 1000 it measures in one run:

- the sweep: sampling, building every closed loop, and integrating all of
  them together (:func:`ctrlbounds.sweep`, one process);
- the loop: building every closed loop and ``cb.simulate`` on each (LSODA,
  the simulator's default), on the same points;

and prints both times and their ratio (medians over interleaved rounds,
after a warm-up), the verdict agreement and the largest margin difference.
Both use the simulator's default tolerances (rtol 1e-8, atol 1e-10) and
output grid (2001 points).  ``--f none`` (default): no disturbance;
``--f paper``: the disturbance (2_10) (the loop then takes about 0.6 s per
case, so use ``--sizes 100 --repeat 1`` or expect hours).

Run from the repository root::

    python benchmarks/bench_sweep.py [--f none|paper] [--sizes 100 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import ctrlbounds as cb  # noqa: E402
from ctrlbounds.simulation import FunctionSignal  # noqa: E402
from ctrlbounds.sweeps import sweep  # noqa: E402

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


def disturbance(kind):
    if kind == "none":
        return None
    noise = cb.band_limited_white_noise(0.1, 0.1, T_END, seed=0)
    return FunctionSignal(lambda t: 0.1 + np.sin(3 * t), size=1) + noise.map(
        lambda d: cb.saturate(d / 0.3))


def run_loop(result, f):
    """Build and simulate every case of `result` one after another."""
    inside, margins = [], []
    for i in range(len(result)):
        clsys, x0 = build(result.case(i).params)
        resp = cb.simulate(clsys, T_END, f, x0, on_exit="return")
        inside.append(resp.inside)
        margins.append(resp.min_margin)
    return np.array(inside), np.array(margins)


def _timed(func, *args):
    start = time.perf_counter()
    value = func(*args)
    return time.perf_counter() - start, value


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--f", choices=("none", "paper"), default="none")
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--repeat", type=int, default=3,
                        help="interleaved rounds per size (medians are reported)")
    args = parser.parse_args(argv)
    f = disturbance(args.f)
    print(f"Example 6, {T_END:g} s, f = {'0' if f is None else '(2_10), seed 0'}, "
          f"rtol 1e-8, atol 1e-10, 2001 output times, median of {args.repeat} interleaved rounds")
    # Warm-up: imports, caches and first-call costs are paid before timing.
    run_loop(sweep(build, SPACE, T_END, n=2, f=f, progress=False), f)
    print(f"{'n':>6} {'sweep [s]':>10} {'loop [s]':>10} {'ratio':>7} {'verdicts':>11} "
          f"{'max |dmargin|':>14} {'inside':>8}")
    for n in args.sizes:
        sweeps, loops, ratios = [], [], []
        for _ in range(args.repeat):
            t_sweep, result = _timed(lambda: sweep(build, SPACE, T_END, n=n, f=f, progress=False))
            t_loop, (inside, margins) = _timed(run_loop, result, f)
            sweeps.append(t_sweep)
            loops.append(t_loop)
            ratios.append(t_loop / t_sweep)
        agree = int(np.sum(inside == result.inside))
        dmargin = float(np.max(np.abs(margins - result.min_margin)))
        print(f"{n:>6} {np.median(sweeps):>10.2f} {np.median(loops):>10.2f} "
              f"{np.median(ratios):>6.1f}x {agree:>5}/{n:<5} {dmargin:>14.2e} "
              f"{int(result.inside.sum()):>8}")


if __name__ == "__main__":
    main()
