"""Benchmark: sampled-data loops and the period search (issue 12's speed goals).

Measured in one run, medians of ``--repeats``:

1. Example 5 with its controller sampled at ``h = 0.01`` over 20 s (2000
   samples, the exact closed form between samples) against the continuous
   ``cb.simulate`` of the same loop.  The goal is a ratio <= 2.  It is
   measured on the loop that holds its corridor sampled at 0.01 s: the
   funnel (2_9) with ``f = 0`` (Fig. 2a).  With the noise of (2_10) the
   sampled loop leaves its corridor at t = 0.217 s (the law lives within
   1e-3 widths of the bound, docs/deployment.md), which is also timed, but
   that ratio compares 22 samples with 20 s of continuous time.
2. ``cb.largest_sample_period`` on Example 5 (Fig. 2a, resolution 1e-3);
   the goal is under 30 s.  Also on the noisy loop with ``h_min = 1e-3``.

``python benchmarks/bench_deployment.py [--repeats 3]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import ctrlbounds as cb
from ctrlbounds.paper import examples as ex


def _median(func, repeats):
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def sampled_against_continuous(disturbance, h, repeats):
    run = ex.example5("2_9", disturbance=disturbance)
    spec = run.clsys.spec
    sampled = cb.closed_loop(spec.plant, run.transform, cb.sampled(spec.controller, h))
    t_c, c = _median(lambda: cb.simulate(run.clsys, run.T, x0=run.x0, f=run.f,
                                         on_exit="return"), repeats)
    t_s, s = _median(lambda: cb.simulate(sampled, run.T, x0=run.x0, f=run.f,
                                         on_exit="return"), repeats)
    print(f"Example 5 (2_9), f {disturbance}: continuous {t_c:.3f} s (inside {c.inside}), "
          f"sampled h={h} {t_s:.3f} s ({s.path}, inside {s.inside}, t_end {s.time[-1]:.4g}); "
          f"ratio {t_s / t_c:.3f}")
    return t_s / t_c


def period_search(disturbance, repeats, **options):
    run = ex.example5("2_9", disturbance=disturbance)
    spec = run.clsys.spec
    t, res = _median(lambda: cb.largest_sample_period(
        spec.plant, run.transform, spec.controller, run.T, f=run.f, x0=run.x0, **options),
        repeats)
    print(f"period search, Example 5 (2_9), f {disturbance} {options}: {t:.2f} s, "
          f"h = {res.value:.6g} (bracket {res.bracket}), {res.simulations} simulations")
    return t


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    ratio = sampled_against_continuous("zero", 0.01, args.repeats)
    sampled_against_continuous("2_10", 0.01, args.repeats)
    search = period_search("zero", 1, resolution=1e-3)
    period_search("2_10", 1, resolution=1e-3, h_min=1e-3, h_start=0.02)
    print(f"\ngoals: sampled/continuous {ratio:.3f} (goal <= 2): "
          f"{'met' if ratio <= 2 else 'NOT met'}; period search {search:.1f} s (goal < 30 s): "
          f"{'met' if search < 30 else 'NOT met'}")


if __name__ == "__main__":
    main()
