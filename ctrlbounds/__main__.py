"""Command line: ``python -m ctrlbounds reproduce [--out DIR] [--seed N] [--horizon T]``.

``compare [--out DIR] [--horizon T] [--searches]`` runs Furtat's laws and the
baselines on three benchmark plants and writes ``comparison.csv`` and one
figure per plant (:func:`ctrlbounds.comparison.benchmarks.run_benchmarks`).

``reproduce`` simulates every example of the paper, writes one PNG per
figure, ``summary.csv``, ``gamma.csv``, ``deployment.csv`` (smallest input
limit, largest sampling period) and ``design.csv`` (Example 6's gains against
synthesized ones; ``--no-design`` skips it, ``--design-cases N`` sizes its
sweeps) into ``--out`` and prints the tables
(:func:`ctrlbounds.paper.reproduce.reproduce`).

Exit status: 0 when every run stayed inside its corridor, 1 when one left
it (the message names the run), 2 for bad arguments (argparse convention:
a negative horizon, a folder that cannot be written, ...).
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import sys
import tempfile

__all__ = ["build_parser", "main"]


def _horizon(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return value


def _integer(minimum, why=""):
    """An argparse type: an integer ``>= minimum`` (`why` explains the bound in the message)."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}{why}, got {value}")
        return value

    return parse


_seed = _integer(0, " (numpy seeds are non-negative)")
_jobs = _integer(1)
_cases = _integer(1, " (a sweep needs a case)")


def _out_and_horizon(command, folder):
    """The ``--out`` (default ``./folder``) and ``--horizon`` options every command has."""
    command.add_argument("--out", type=pathlib.Path, default=pathlib.Path(folder),
                         help=f"output folder, created if missing (default: ./{folder})")
    command.add_argument("--horizon", type=_horizon, default=20.0,
                         help="simulated time of every run in seconds (default: 20)")


def build_parser():
    """The ``argparse`` parser of ``python -m ctrlbounds``."""
    parser = argparse.ArgumentParser(
        prog="python -m ctrlbounds",
        description="ctrlbounds: Furtat's output-corridor control for python-control.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    rep = commands.add_parser(
        "reproduce", help="simulate the paper's examples and write its figures",
        description=("Simulate Examples 5-7 of the paper, write one PNG per figure, "
                     "summary.csv, gamma.csv, deployment.csv and design.csv into --out, and print the tables. "
                     "Exit status 1 if a run leaves its corridor."),
    )
    _out_and_horizon(rep, "reproduction")
    rep.add_argument("--seed", type=_seed, default=0,
                     help="seed of the band-limited white noise of (2_10) (default: 0)")
    rep.add_argument("--jobs", type=_jobs, default=None,
                     help="worker processes (default: min(2, number of cores))")
    rep.add_argument("--no-progress", dest="progress", action="store_false",
                     help="do not show progress bars")
    rep.add_argument("--no-deployment", dest="deployment", action="store_false",
                     help="skip the table of smallest input limits and largest sampling periods")
    rep.add_argument("--no-design", dest="design", action="store_false",
                     help="skip design.csv, Example 6's paper gains against synthesized ones "
                          "(a synthesis, a certificate search and two noisy sweeps: about 2 min)")
    rep.add_argument("--design-cases", type=_cases, default=64,
                     help="Sobol' points of each design sweep (default: 64)")
    cmp = commands.add_parser(
        "compare", help="compare Furtat's laws with funnel, PPC, BLF and CBF on three plants",
        description=("Run Furtat's laws and the baselines (ctrlbounds.baselines) on Example 5, "
                     "a nonlinear plant tracking a kinked reference and a relative-degree-two "
                     "plant; write comparison.csv and one PNG per plant into --out."),
    )
    _out_and_horizon(cmp, "comparison")
    cmp.add_argument("--searches", action="store_true",
                     help="also the smallest input limit and the largest sample period")
    return parser


def _compare(args):
    from ctrlbounds.comparison.benchmarks import run_benchmarks

    table = run_benchmarks(args.out, horizon=args.horizon, searches=args.searches,
                           log=lambda text: print(text, file=sys.stderr, flush=True))
    print(table.to_string(index=False))
    return 0


def _check_writable(parser, out):
    """``parser.error`` (exit status 2) unless `out` can be created and written."""
    if out.exists() and not out.is_dir():
        parser.error(f"argument --out: {str(out)!r} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        parser.error(f"argument --out: cannot write to {str(out)!r}: {exc.strerror or exc}")
    if not os.access(out, os.W_OK):
        parser.error(f"argument --out: {str(out)!r} is not writable")


def main(argv=None):
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _check_writable(parser, args.out)
    import matplotlib

    matplotlib.use("Agg")
    if args.command == "compare":
        return _compare(args)
    from ctrlbounds.paper.reproduce import reproduce

    result = reproduce(args.out, seed=args.seed, horizon=args.horizon, jobs=args.jobs,
                       progress=args.progress, deployment=args.deployment, design=args.design,
                       design_cases=args.design_cases)
    if not result.ok:
        names = ", ".join(f"{row.run} (at t={row.t_end:.6g})" for row in result.failures)
        print(f"error: {len(result.failures)} run(s) left their corridor: {names}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
