"""Benchmark: a sweep's memory, its cost per case against the chunk size, and Dask.

Example 6 over its box (``bench_sweep.py``'s ``build`` and ``SPACE``), f = 0,
T = 5 s, 2001 output times.  Three measurements, each as ratios within one
run (this machine is shared):

- ``rss``: the peak resident memory of ``cb.sweep`` with default arguments
  at each ``--sizes`` (a fresh subprocess each, ``ru_maxrss``);
- ``chunks``: CPU time per case of one in-process sweep of ``--n`` cases
  against ``chunk_size`` (medians of ``--repeat`` interleaved rounds; the
  ratio is to one chunk of all cases);
- ``dask``: wall time of a ``LocalCluster`` of 1 and of 2 single-threaded
  worker processes against this process, at ``--n`` cases, default arguments
  (medians of interleaved rounds after a warm-up), and the CPU time of this
  process and the workers together: on a loaded machine the wall time
  shows the load, the CPU time what distributing costs.  The workers run
  without dask's ``MALLOC_TRIM_THRESHOLD_=65536`` (``--dask-trim`` keeps it),
  which fixes glibc's mmap threshold at 128 KiB: every large temporary of
  the batch solver is then mapped and faulted in anew (30 % more CPU).

Run from the repository root::

    python benchmarks/bench_sweep_memory.py rss --sizes 5000 20000
    python benchmarks/bench_sweep_memory.py chunks --n 4096
    python benchmarks/bench_sweep_memory.py dask --n 10000
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE)]

import ctrlbounds as cb  # noqa: E402
from bench_sweep import SPACE, build  # noqa: E402

T_END = 5.0


def peak_rss(n):
    """Peak RSS [MB] and wall time of ``cb.sweep`` with default arguments, in a subprocess."""
    code = ("import json, resource, sys, time; sys.path[:0] = [sys.argv[1], sys.argv[2]]\n"
            "import ctrlbounds as cb; from bench_sweep import SPACE, build\n"
            "start = time.perf_counter()\n"
            "cb.sweep(build, SPACE, float(sys.argv[4]), n=int(sys.argv[3]), progress=False)\n"
            "print(json.dumps([resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,"
            " time.perf_counter() - start]))\n")
    out = subprocess.run([sys.executable, "-c", code, str(HERE.parent), str(HERE), str(n),
                          str(T_END)], check=True, capture_output=True, text=True).stdout
    return json.loads(out.splitlines()[-1])


def main_rss(args):
    print(f"Example 6, f = 0, T = {T_END:g} s, cb.sweep with default arguments, one process")
    print(f"{'n':>8} {'peak RSS [MB]':>14} {'wall [s]':>9}")
    for n in args.sizes:
        rss, wall = peak_rss(n)
        print(f"{n:>8} {rss:>14.0f} {wall:>9.1f}", flush=True)


def main_chunks(args):
    sizes = sorted(set(args.chunks) | {args.n})
    cb.sweep(build, SPACE, T_END, n=8, progress=False)  # warm-up
    seconds = {size: [] for size in sizes}
    for round_ in range(args.repeat):
        for size in sizes if round_ % 2 == 0 else sizes[::-1]:
            start = time.process_time()
            cb.sweep(build, SPACE, T_END, n=args.n, chunk_size=size, progress=False)
            seconds[size].append(time.process_time() - start)
    whole = np.median(seconds[args.n])
    print(f"Example 6, f = 0, T = {T_END:g} s, n = {args.n}, CPU time, median of "
          f"{args.repeat} interleaved rounds")
    print(f"{'chunk':>6} {'ms/case':>8} {'ratio':>6}")
    for size in sizes:
        median = np.median(seconds[size])
        print(f"{size:>6} {1e3 * median / args.n:>8.3f} {median / whole:>6.2f}")


#: dask's setting for its worker processes (65536 by default), which the sweep pays for.
TRIM = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"


def main_dask(args):
    import contextlib

    import dask
    import distributed

    with contextlib.ExitStack() as stack:
        if not args.dask_trim:  # docs/sweeps.md: dask's MALLOC_TRIM_THRESHOLD_ costs 30 % CPU
            stack.enter_context(dask.config.set({TRIM: None}))
        clients = {}
        for workers in (1, 2):
            # spawned workers get this process's sys.path: this checkout and benchmarks/
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None))
            clients[f"dask {workers}w"] = stack.enter_context(distributed.Client(cluster))
        runs = {"here": None, **clients}
        for client in runs.values():  # warm-up: imports in the workers, first calls
            cb.sweep(build, SPACE, T_END, n=64, progress=False, executor=client)
        walls, cpus, results = {name: [] for name in runs}, {name: [] for name in runs}, {}
        for round_ in range(args.repeat):
            for name in runs if round_ % 2 == 0 else list(runs)[::-1]:
                start, cpu = time.perf_counter(), _cpu(clients)
                results[name] = cb.sweep(build, SPACE, T_END, n=args.n, progress=False,
                                         executor=runs[name])
                walls[name].append(time.perf_counter() - start)
                cpus[name].append(_cpu(clients) - cpu)
    print(f"Example 6, f = 0, T = {T_END:g} s, n = {args.n}, default arguments, "
          f"median of {args.repeat} interleaved rounds; CPU: this process and all workers")
    print(f"{'where':>10} {'wall [s]':>9} {'ratio':>6} {'CPU [s]':>8} {'ratio':>6} {'verdicts':>9} "
          f"{'max |dmargin|':>14}")
    here = results["here"]
    for name in runs:
        wall, cpu = np.median(walls[name]), np.median(cpus[name])
        same = bool(np.array_equal(results[name].status, here.status))
        dmargin = float(np.max(np.abs(results[name].min_margin - here.min_margin)))
        print(f"{name:>10} {wall:>9.1f} {wall / np.median(walls['here']):>6.2f} {cpu:>8.1f} "
              f"{cpu / np.median(cpus['here']):>6.2f} {str(same):>9} {dmargin:>14.1e}")


def _cpu(clients):
    """CPU seconds so far of this process and of every worker process of `clients`."""
    return time.process_time() + sum(sum(client.run(time.process_time).values())
                                     for client in clients.values())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("rss", "chunks", "dask"))
    parser.add_argument("--sizes", type=int, nargs="+", default=[5000, 20000])
    parser.add_argument("--n", type=int, default=4096)
    parser.add_argument("--chunks", type=int, nargs="+", default=[128, 256, 512, 1024, 2048])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--dask-trim", action="store_true",
                        help="keep dask's MALLOC_TRIM_THRESHOLD_=65536 in the workers")
    args = parser.parse_args(argv)
    {"rss": main_rss, "chunks": main_chunks, "dask": main_dask}[args.what](args)


if __name__ == "__main__":
    main()
