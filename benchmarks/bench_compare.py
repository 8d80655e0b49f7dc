"""Benchmark: the compare command in full (issue 23), with its wall time.

Runs ``python -m ctrlbounds compare --out DIR --searches`` at the command's
full horizon (20 s) as a reader runs it: the three plants (Example 5, a
nonlinear plant tracking a kinked reference, a relative-degree-two plant),
every controller's nominal run, its LMI certificate (or the reason it has
none) and the two deployment searches (smallest input limit, largest sample
period).  Prints the command's table and the wall time.  Not run by the
tests (their test runs the command at a 0.5 s horizon without searches).

``python benchmarks/bench_compare.py [--out DIR] [--horizon T]``
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def run(out, horizon):
    """The command's table (its stdout) and its wall time in seconds."""
    command = [sys.executable, "-m", "ctrlbounds", "compare", "--out", str(out), "--horizon",
               str(horizon), "--searches"]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True)
    return done.stdout, time.perf_counter() - start


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=None,
                        help="keep comparison.csv and the figures here (default: a temporary "
                             "folder)")
    parser.add_argument("--horizon", type=float, default=20.0,
                        help="simulated time of every run (default: 20, the command's own)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        out = args.out or pathlib.Path(scratch)
        table, seconds = run(out, args.horizon)
    print(table)
    print(f"python -m ctrlbounds compare --horizon {args.horizon:g} --searches: "
          f"{seconds:.1f} s wall time")


if __name__ == "__main__":
    main()
