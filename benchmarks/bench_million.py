"""Benchmark: a million Example 6 cases on a dask LocalCluster, killed once and resumed.

Example 6 over its box (``bench_sweep.py``'s ``build`` and ``SPACE``), f = 0,
T = 5 s, 2001 output times, default chunks (1024 cases), with a checkpoint:

1. a child process runs ``cb.sweep(..., executor=client, checkpoint=store)``
   on a ``LocalCluster`` of ``--workers`` single-threaded worker processes;
2. once ``--kill-at`` of the chunks are in the checkpoint, the child's whole
   process group (the sweep, the scheduler, the nannies and the workers) is
   killed with SIGKILL, as a crash or a lost machine would;
3. a new child runs the same line again: it runs only the missing cases;
4. ``--sample`` chunks of the checkpoint, drawn at random, are run again
   here, uninterrupted, in one process, and compared case by case with the
   resumed result (verdicts equal, margins within 1e-8 relative or 1e-10).

It prints the wall time of both runs, the cases per second, the
coordinating process's CPU time per chunk and the projection to 64 workers.

Run from the repository root (``--n`` for a smaller run)::

    python benchmarks/bench_million.py [--n 1000000] [--workers 2] [--kill-at 0.25]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE)]

import ctrlbounds as cb  # noqa: E402
from bench_sweep import SPACE, build  # noqa: E402
from ctrlbounds.families.space import as_space, sample_space  # noqa: E402
from ctrlbounds.sweeps.budget import DEFAULT_MEMORY, chunk_for  # noqa: E402
from ctrlbounds.sweeps.executors import Payload  # noqa: E402
from ctrlbounds.sweeps.sweep import _sweep_options  # noqa: E402

T_END, SEED = 5.0, 0
FIELDS = ("min_margin", "max_abs_u", "max_abs_eps", "t_exit")


def child(args):
    """The sweep itself, as a user runs it: prints its wall and CPU time, saves the result."""
    import dask
    import distributed

    started = time.perf_counter()
    # spawned workers get this process's sys.path: this checkout and benchmarks/; without
    # dask's MALLOC_TRIM_THRESHOLD_=65536, which costs the batch solver 30 % CPU (docs/sweeps.md)
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}), \
            distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        ready = time.perf_counter()
        cpu = time.process_time()
        result = cb.sweep(build, SPACE, T_END, n=args.n, seed=SEED, executor=client,
                          checkpoint=args.store, progress=False)
        swept, cpu = time.perf_counter(), time.process_time() - cpu
    np.savez(pathlib.Path(args.store).with_suffix(".npz"), index=result.index,
             status=result.status, **{name: getattr(result, name) for name in FIELDS})
    print(json.dumps({"startup": ready - started, "sweep": swept - ready, "cpu": cpu}))


def stored_cases(store):
    """Cases in the checkpoint's chunk files, and those files' positions."""
    chunks = [json.loads(p.read_text())["indices"] for p in sorted(store.glob("chunk-*.json"))]
    return sum(map(len, chunks)), chunks


def run_child(args, store, kill_at=None):
    """Run the child; with `kill_at` chunks, SIGKILL its process group once they are stored."""
    command = [sys.executable, __file__, "--child", "--n", str(args.n), "--workers",
               str(args.workers), "--store", str(store)]
    started = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, start_new_session=True)
    if kill_at is None:
        out, _ = proc.communicate()
        return time.perf_counter() - started, json.loads(out.splitlines()[-1])
    while len(list(store.glob("chunk-*.json"))) < kill_at:
        if proc.poll() is not None:
            raise RuntimeError("the sweep finished before it could be killed; lower --kill-at")
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    elapsed = time.perf_counter() - started
    _wait_gone(proc.pid)
    return elapsed, None


def _wait_gone(group, timeout=30.0):
    """Wait until no process of the killed group is left."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return
        time.sleep(0.2)
    raise RuntimeError(f"processes of group {group} survived SIGKILL")


def check_sample(args, store, chunks):
    """Run `args.sample` stored chunks again here, uninterrupted; compare case by case."""
    stored = np.load(store.with_suffix(".npz"))
    space = as_space(SPACE)
    points = sample_space(space, args.n, seed=SEED)
    payload = Payload(build, tuple(space), points, np.linspace(0.0, T_END, 2001), None,
                      _sweep_options("Radau", None, None, None, False))
    rng = np.random.default_rng(1)
    picked = rng.choice(len(chunks), size=min(args.sample, len(chunks)), replace=False)
    worst, checked = 0.0, 0
    for k in picked.tolist():
        indices = np.asarray(chunks[k])
        entries = payload.run(indices)
        status = np.array(["error" if o is None else "inside" if o.inside else "exited"
                           for o, *_ in entries])
        margin = np.array([np.nan if o is None else o.min_margin for o, *_ in entries])
        assert np.array_equal(status, stored["status"][indices]), f"chunk {k}: verdicts differ"
        np.testing.assert_allclose(stored["min_margin"][indices], margin, rtol=1e-8, atol=1e-10)
        worst = max(worst, float(np.nanmax(np.abs(stored["min_margin"][indices] - margin))))
        checked += indices.size
    return checked, worst


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--kill-at", type=float, default=0.25,
                        help="fraction of the chunks stored when the run is killed")
    parser.add_argument("--sample", type=int, default=4, help="chunks checked again")
    parser.add_argument("--store", help=argparse.SUPPRESS)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return child(args)
    size = chunk_for(DEFAULT_MEMORY, 3, 2001)
    total = -(-args.n // size)
    with tempfile.TemporaryDirectory() as scratch:
        store = pathlib.Path(scratch) / "million"
        first, _ = run_child(args, store, kill_at=max(1, int(args.kill_at * total)))
        kept, _ = stored_cases(store)
        second, report = run_child(args, store)
        done, chunks = stored_cases(store)
        checked, worst = check_sample(args, store, chunks)
    wall = first + second
    per_worker = (args.n - kept) / report["sweep"] / args.workers
    coordinator = report["cpu"] / (total - kept / size)
    print(f"Example 6, f = 0, T = {T_END:g} s, n = {args.n}, chunks of {size}, "
          f"LocalCluster({args.workers} workers), checkpoint")
    print(f"run 1: {first:.1f} s, killed (SIGKILL, process group) with {kept} cases stored")
    print(f"run 2: {second:.1f} s ({report['startup']:.1f} s cluster start, "
          f"{report['sweep']:.1f} s sweep of the {args.n - kept} missing cases); "
          f"{done} cases stored")
    print(f"total {wall:.1f} s: {args.n / wall:.0f} cases/s, {1e3 * wall / args.n:.3f} ms/case; "
          f"sweep alone {per_worker:.0f} cases/s per worker")
    print(f"coordinating process: {1e3 * coordinator:.1f} ms CPU per chunk")
    print(f"check: {checked} cases of {min(args.sample, len(chunks))} chunks run again "
          f"uninterrupted: verdicts equal, max |dmargin| {worst:.1e}")
    million, chunks = 1e6, -(-10**6 // size)
    print(f"1e6 cases: {million * wall / args.n / 60:.1f} min here at this rate; with 64 workers "
          f"at this rate per worker {million / (64 * per_worker) / 60:.1f} min, the coordinator "
          f"{chunks * coordinator / 60:.1f} min CPU for its {chunks} chunks")
    return None


if __name__ == "__main__":
    main()
