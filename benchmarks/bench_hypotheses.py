"""Benchmark: the cost of ``cb.sweep(..., hypotheses=True)`` against the sweep itself.

Example 6 over its uncertainty box (the Sobol' points of
:data:`ctrlbounds.paper.robustness.EX6_SPACE`), 20 s, ``f = 0`` (the
fastest sweep, so the hardest ratio).  Per round it runs the sweep without
and with the hypothesis checks (no LMI) and records

- the time of the checks themselves (``result.hypotheses.elapsed``, measured
  inside the sweep around the vectorized checks of each chunk);
- the sweep's own time without checks;

and prints the medians and their ratio (goal: under 5 %), plus the
difference of the two sweeps' wall times (noisier: two separate runs).

Run from the repository root::

    python benchmarks/bench_hypotheses.py [--n 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import ctrlbounds as cb  # noqa: E402
from ctrlbounds.paper.robustness import example6_case  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    build, space, _ = example6_case()
    cb.sweep(build, space, 20.0, n=16, progress=False, hypotheses=True)  # warm-up
    plain, checked, checks = [], [], []
    for _ in range(args.repeat):
        start = time.perf_counter()
        cb.sweep(build, space, 20.0, n=args.n, progress=False)
        plain.append(time.perf_counter() - start)
        start = time.perf_counter()
        result = cb.sweep(build, space, 20.0, n=args.n, progress=False, hypotheses=True)
        checked.append(time.perf_counter() - start)
        checks.append(result.hypotheses.elapsed)
    sweep_time, check_time = statistics.median(plain), statistics.median(checks)
    print(f"Example 6, n={args.n}, f=0, medians of {args.repeat} rounds")
    print(f"sweep without checks    {sweep_time:8.3f} s   (rounds {[round(t, 2) for t in plain]})")
    print(f"hypothesis checks       {check_time:8.3f} s   (rounds {[round(t, 3) for t in checks]})")
    print(f"ratio checks / sweep    {100 * check_time / sweep_time:8.2f} %   (goal < 5 %)")
    print(f"sweep with checks       {statistics.median(checked):8.3f} s   (difference "
          f"{100 * (statistics.median(checked) - sweep_time) / sweep_time:+.1f} %, two runs)")
    print(result.explain())


if __name__ == "__main__":
    main()
