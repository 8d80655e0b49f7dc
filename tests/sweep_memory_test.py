"""Issue 22: sweeps in bounded memory, trajectories on request, executors fed once.

Chunked, budgeted, thread-pool, process-pool and Dask sweeps are compared
case by case with one chunk of all cases in this process (what an
in-process sweep did before the memory budget); memory is measured in
subprocesses; the bad inputs are refused by name.
"""

import dataclasses
import hashlib
import json
import pathlib
import shutil
import subprocess
import sys
import textwrap
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.sweeps import sweep
from ctrlbounds.sweeps import executors
from ctrlbounds.sweeps.budget import CASE_OVERHEAD, DEFAULT_CHUNK, as_memory, case_bytes, chunk_for
from ctrlbounds.sweeps.checkpoint import points_digest
from ctrlbounds.sweeps.chunk import rows_of
from ctrlbounds.families.space import as_space, sample_space
from sweep_faults_test import CountingBuild, assert_same_cases, dask_client  # noqa: F401
from sweep_faults_test import ARGS as FAULT_ARGS, HORIZON as FAULT_HORIZON, SPACE as FAULT_SPACE
from sweep_faults_test import build as fault_build
from sweep_test import SPACE6, build1, build6

FIELDS = ("min_margin", "max_abs_u", "max_abs_eps", "t_exit", "max_abs_x")
SPACE1 = {"a": (-1.0, 1.0), "K": (-2.0, 2.0)}
CASES = {"example6": (build6, SPACE6, 2.0, 40), "exits": (build1, SPACE1, 2.0, 40)}


def assert_equal_cases(result, reference):
    """Same verdicts, paths, errors, margins and extrema, bit for bit.

    A case's numbers do not depend on the cases integrated with it: the
    Newton iterations are per row (a converged row leaves the working set)
    and the right-hand side sums term by term (``engine.batch._matvec``),
    so the rounding of a row is the same in any batch.
    """
    np.testing.assert_array_equal(result.index, reference.index)
    np.testing.assert_array_equal(result.status, reference.status)
    np.testing.assert_array_equal(result.exit_channel, reference.exit_channel)
    np.testing.assert_array_equal(result.path, reference.path)
    assert result.error == reference.error
    for name in reference.names:
        np.testing.assert_array_equal(result.params[name], reference.params[name])
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(result, name), getattr(reference, name),
                                      err_msg=name)


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    """``(build, space, T, n, one chunk of all cases in this process)``."""
    build, space, T, n = CASES[request.param]
    whole = sweep(build, space, T, n=n, seed=2, chunk_size=n, progress=False)
    if request.param == "exits":
        assert 0 < whole.fraction_inside < 1  # both verdicts are compared
    return build, space, T, n, whole


# --- chunks and the memory budget ----------------------------------------------------------
def test_chunked_and_budgeted_sweeps_equal_one_chunk(case, tmp_path):
    build, space, T, n, whole = case
    assert_equal_cases(sweep(build, space, T, n=n, seed=2, chunk_size=7, progress=False), whole)
    per_case = case_bytes(np.size(build(whole.case(0).params)[1]), 2001)
    budgeted = sweep(build, space, T, n=n, seed=2, progress=False, memory=6 * per_case,
                     checkpoint=tmp_path)
    assert_equal_cases(budgeted, whole)
    starts = sorted(int(p.stem.split("-")[1]) for p in tmp_path.glob("chunk-*.json"))
    assert starts == list(range(0, n, 6))  # the budget made chunks of 6 cases


def test_default_chunk_is_the_budget_or_1024():
    assert chunk_for(as_memory("256MB"), 3, 2001) == DEFAULT_CHUNK == 1024
    assert chunk_for(as_memory("64MB"), 3, 2001) == 64_000_000 // (2 * 8 * 3 * 2001 + CASE_OVERHEAD)
    assert chunk_for(10**12, 1, 2) == DEFAULT_CHUNK


@pytest.mark.parametrize("text, size", [("256MB", 256 * 10**6), ("256 mb", 256 * 10**6),
                                        ("1.5GiB", int(1.5 * 2**30)), ("4096", 4096),
                                        ("2e3KB", 2 * 10**6), (10**6, 10**6), (2.5e6, 2_500_000)])
def test_memory_sizes(text, size):
    assert as_memory(text) == size


@pytest.mark.parametrize("memory, error, message", [
    ("lots", ValueError, "memory='lots' is not a size"),
    ("12 parsecs", ValueError, "memory='12 parsecs' is not a size"),
    (-5, ValueError, "memory must be a positive, finite number of bytes, got -5"),
    (float("nan"), ValueError, "memory must be a positive"),
    (True, TypeError, "memory must be a number of bytes or a string like '256MB', got True"),
    ([256], TypeError, "memory must be a number of bytes"),
])
def test_bad_memory_is_refused(memory, error, message):
    with pytest.raises(error, match="^" + _escape(message)):
        sweep(build1, SPACE1, 1.0, n=4, progress=False, memory=memory)


def test_memory_too_small_for_one_case_says_what_one_case_needs():
    need = 2 * 8 * 3 * 2001 + CASE_OVERHEAD  # Example 6: 3 states, 2001 output times
    calls = []
    with pytest.raises(ValueError, match=f"^memory=100000 bytes is too small for one case, which "
                                         f"needs about {need} bytes .*3 states at 2001 output times"
                                         f".*give memory >= {need}$"):
        sweep(lambda p: calls.append(p) or build6(p), SPACE6, 2.0, n=4, progress=False,
              memory="100kB")
    assert len(calls) == 1  # the first case was built to size the chunks, none simulated


def test_memory_and_chunk_size_are_not_both_given():
    with pytest.raises(TypeError, match="^give chunk_size=4 or memory='1GB', not both"):
        sweep(build1, SPACE1, 1.0, n=4, progress=False, chunk_size=4, memory="1GB")


_RSS_SCRIPT = textwrap.dedent("""
    import json, resource, sys
    import numpy as np
    import ctrlbounds as cb
    from sweep_test import build1
    peaks = []
    for n in map(int, sys.argv[2:]):
        cb.sweep(build1, {"a": (-1.0, 0.0), "K": (1.0, 2.0)}, np.linspace(0.0, 1.0, int(sys.argv[1])),
                 n=n, progress=False, memory="4MB")
        peaks.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
    print(json.dumps(peaks))
""")


@pytest.mark.timeout(120)
def test_peak_memory_does_not_grow_with_the_cases():
    """Peak RSS after 200 cases, then after 600: growth far below one chunk's dense output."""
    M, sizes = 4001, (200, 600)
    tests = str(pathlib.Path(__file__).parent)
    peaks = json.loads(subprocess.run(
        [sys.executable, "-c", _RSS_SCRIPT, str(M), *map(str, sizes)], check=True,
        capture_output=True, text=True, cwd=tests, env=_env_with(tests)).stdout.splitlines()[-1])
    dense = (sizes[1] - sizes[0]) * 8 * 1 * M   # 1 state: one copy of the dense output
    assert peaks[1] - peaks[0] < dense / 2, (peaks, dense)   # one chunk of all: 5.7 dense


def _env_with(path):
    import os

    parts = [path, str(pathlib.Path(cb.__file__).parents[1])]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(parts + [os.environ.get("PYTHONPATH", "")])}


# --- executors -----------------------------------------------------------------------------
def test_thread_and_process_pools_equal_one_chunk(case):
    build, space, T, n, whole = case
    with ThreadPoolExecutor(2) as pool:
        assert_equal_cases(sweep(build, space, T, n=n, seed=2, chunk_size=5, executor=pool,
                                 progress=False), whole)
    with ProcessPoolExecutor(2) as pool:
        assert_equal_cases(sweep(build, space, T, n=n, seed=2, chunk_size=5, executor=pool,
                                 progress=False), whole)


@pytest.mark.timeout(90)
def test_dask_equals_one_chunk_and_gets_the_payload_scattered(case, dask_client):
    distributed = pytest.importorskip("distributed")
    build, space, T, n, whole = case
    assert_equal_cases(sweep(build, space, T, n=n, seed=2, chunk_size=6, executor=dask_client,
                             progress=False), whole)
    for executor in (dask_client, dask_client.get_executor()):
        shipment = executors._Shipment(executor, "payload")
        assert isinstance(shipment._scattered, distributed.Future)  # once, to every worker
        shipment.close()


class SpyPool(ProcessPoolExecutor):
    """A process pool that records, per task, whether the payload went with it and how many
    tasks were pending at the time."""

    def __init__(self, workers):
        super().__init__(workers)
        self.sent, self.pending, self._futures = [], [], []

    def submit(self, fn, *args, **kwargs):
        self.pending.append(sum(not f.done() for f in self._futures))
        self.sent.append(args[1] is not None)
        future = super().submit(fn, *args, **kwargs)
        self._futures.append(future)
        return future


def test_a_process_pool_gets_the_payload_once_and_a_bounded_window():
    with SpyPool(2) as pool:
        result = sweep(fault_build, FAULT_SPACE, FAULT_HORIZON, executor=pool,
                       **{**FAULT_ARGS, "n": 64, "chunk_size": 2})
    chunks = 32
    assert not result.partial
    assert max(pool.pending) < executors.WINDOW * 2  # never more than 2 per worker in flight
    retries = len(pool.sent) - chunks                # tasks that met a worker without it
    assert sum(pool.sent) == executors.WINDOW * 2 + retries < chunks / 2
    assert_same_cases(result, sweep(fault_build, FAULT_SPACE, FAULT_HORIZON,
                                    **{**FAULT_ARGS, "n": 64, "chunk_size": 64}))


def test_a_worker_without_the_payload_asks_for_it():
    payload = executors.Payload(build1, ("a", "K"), {"a": np.array([-0.5]), "K": np.array([1.0])},
                                np.linspace(0.0, 1.0, 11), None, _options())
    assert executors.run_task("never-sent", None, [0]) == executors.NEEDS_PAYLOAD
    (outcome, error, path), = executors.run_task("sent", payload, [0])
    assert outcome.inside and error is None and path == "batch"
    again, = executors.run_task("sent", None, [0])  # kept by the worker
    np.testing.assert_array_equal(dataclasses.astuple(again[0]), dataclasses.astuple(outcome))
    executors._forget("sent")


def _options():
    from ctrlbounds.sweeps.sweep import _sweep_options

    return _sweep_options("Radau", None, None, None, False)


def test_an_unpicklable_build_is_named_before_any_task():
    with ProcessPoolExecutor(1) as pool:
        with pytest.raises(TypeError, match="must be picklable"):
            sweep(_Unpicklable(), SPACE1, 1.0, n=4, chunk_size=2, executor=pool, progress=False)


class _Unpicklable:
    def __call__(self, p):
        return build1(p)

    def __reduce__(self):
        raise TypeError("not today")


# --- trajectories --------------------------------------------------------------------------
def test_keep_the_worst_k_and_chosen_cases(case):
    build, space, T, n, whole = case
    worst = sweep(build, space, T, n=n, seed=2, progress=False, keep=3)
    order = np.argsort(whole.min_margin, kind="stable")[:3]
    assert sorted(worst.trajectories) == sorted(order.tolist())
    assert_equal_cases(worst, whole)
    for i, response in worst.trajectories.items():
        reference = cb.simulate(*_built(build, whole, i, T), on_exit="return")
        assert response.inside == reference.inside == bool(whole.inside[i])
        np.testing.assert_allclose(response.min_margin, reference.min_margin, rtol=1e-12)
        assert abs(response.min_margin - whole.min_margin[i]) < 1e-6
        assert worst.case(i).trajectory is response
    chosen = sweep(build, space, T, n=n, seed=2, progress=False, keep=[5, 0, 5, n - 1])
    assert sorted(chosen.trajectories) == [0, 5, n - 1]
    assert chosen.case(1).trajectory is None and not sweep(build, space, T, n=4,
                                                           progress=False).trajectories


def _built(build, result, i, T):
    clsys, x0 = build(result.case(i).params)
    return clsys, T, None, x0


def test_keep_all_warns_with_the_size():
    with pytest.warns(UserWarning, match=r"^keep='all' keeps the trajectories of all 4 cases, "
                                         r"about \d+ KB each, [0-9.]+ MB in all"):
        result = sweep(build1, SPACE1, 1.0, n=4, progress=False, keep="all")
    assert sorted(result.trajectories) == [0, 1, 2, 3]


def test_kept_trajectories_survive_pickling():
    import pickle

    result = sweep(build1, SPACE1, 1.0, n=4, progress=False, keep=1)
    again = pickle.loads(pickle.dumps(result))
    assert list(again.trajectories) == list(result.trajectories)
    np.testing.assert_array_equal(again.case(int(result.index[list(result.trajectories)[0]]))
                                  .trajectory.y, list(result.trajectories.values())[0].y)


@pytest.mark.parametrize("keep, error, message", [
    ([3, 9, 12], ValueError, "keep: positions 9, 12 are outside the sweep's 8 cases "
                             "(positions 0 to 7)"),
    ([-1], ValueError, "keep: positions -1 are outside the sweep's 8 cases"),
    (-2, ValueError, "keep=-2: the number of worst cases to keep must be >= 0"),
    ("worst", ValueError, "keep must be None, an int k (the worst k cases), a sequence of case "
                          "positions or 'all', got 'worst'"),
    ([0.5], TypeError, "keep must be a flat sequence of integer case positions"),
    ([[0, 1]], TypeError, "keep must be a flat sequence of integer case positions"),
    (True, TypeError, "keep must be None, an int"),
])
def test_bad_keep_is_refused_before_any_case_runs(keep, error, message):
    calls = []
    with pytest.raises(error, match="^" + _escape(message)):
        sweep(lambda p: calls.append(p) or build1(p), SPACE1, 1.0, n=8, progress=False, keep=keep)
    assert not calls


def test_an_interrupted_sweep_keeps_no_trajectories():
    with pytest.raises(KeyboardInterrupt) as info:
        sweep(CountingBuild(interrupt_at=9), FAULT_SPACE, FAULT_HORIZON, keep="all", **FAULT_ARGS)
    assert info.value.result.partial and not info.value.result.trajectories


# --- checkpoints of format 2 (before this change) ------------------------------------------
def test_a_checkpoint_written_before_the_change_is_resumed(tmp_path):
    """``tests/data/checkpoint_format2``: written by main at ba1390d, interrupted after 2 chunks."""
    store = tmp_path / "old"
    shutil.copytree(pathlib.Path(__file__).parent / "data" / "checkpoint_format2", store)
    counting = CountingBuild()
    resumed = sweep(counting, FAULT_SPACE, FAULT_HORIZON, checkpoint=store, **FAULT_ARGS)
    assert counting.calls == FAULT_ARGS["n"] - 2 * FAULT_ARGS["chunk_size"]
    assert_same_cases(resumed, sweep(fault_build, FAULT_SPACE, FAULT_HORIZON, **FAULT_ARGS))


@pytest.mark.parametrize("space, n", [(SPACE1, 9000), ({"x": [1, "two", None], "y": (0.0, 1.0)}, 7)])
def test_points_digest_is_the_digest_of_the_whole_list(space, n):
    space = as_space(space)
    points = sample_space(space, n, seed=1, corners=True)
    rows = rows_of(points, tuple(space), range(len(points["y" if "y" in space else "a"])))
    assert points_digest(points, tuple(space)) == hashlib.sha256(repr(rows).encode()).hexdigest()


def _escape(text):
    import re

    return re.escape(text)


# -- the garbage collector paused while a chunk runs ---------------------------------------
def test_a_chunk_pauses_the_collector_and_restores_it():
    import gc
    import threading

    from ctrlbounds.sweeps.chunk import collector_paused

    assert gc.isenabled()
    inside = threading.Event()
    leave = threading.Event()

    def other_chunk():
        with collector_paused():
            inside.set()
            leave.wait(5)

    thread = threading.Thread(target=other_chunk)
    with collector_paused():
        assert not gc.isenabled()
        thread.start()
        inside.wait(5)
    assert not gc.isenabled()          # the other chunk still runs: still paused
    leave.set()
    thread.join(5)
    assert gc.isenabled()              # the last one out restores it
    gc.disable()
    try:
        with collector_paused():
            pass
        assert not gc.isenabled()      # a user who turned it off keeps it off
    finally:
        gc.enable()
