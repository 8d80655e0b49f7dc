"""Faults in a sweep lose no finished work: interrupts, checkpoints, Dask workers that die.

Issue 11.  Small fast cases: a scalar linear plant with Theorem 2's feedback
on the corridor (-1, 1), horizon 2, some cases failing to build (status
"error").  Every build function is at module level, so that process pools
and Dask workers can unpickle it.
"""

import functools
import json
import os
import pathlib
import signal
import threading
import uuid
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.sweeps import SweepResult, sweep
from ctrlbounds.sweeps.result import SweepInterrupted

PHI = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
SPACE = {"a": (-1.0, 1.0), "K": (0.5, 2.0), "y0": (-0.9, 0.9)}
N, CHUNK, HORIZON = 24, 4, 2.0
ARGS = dict(n=N, seed=3, chunk_size=CHUNK, progress=False)
FIELDS = ("min_margin", "max_abs_u", "max_abs_eps", "t_exit")


def build(p):
    """One case; a > 0.8 has no design (a case error, not a fault of the sweep)."""
    if p["a"] > 0.8:
        raise ValueError(f"no design for a={p['a']:.3f}")
    plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]])
    ctrl = cb.state_feedback([[p["a"]]], [[1.0]], [[1.0]], p["K"])
    return cb.closed_loop(plant, PHI, ctrl), [p["y0"]]


class CountingBuild:
    """`build`, counting its calls; on call `interrupt_at` (1-based) it is interrupted.

    ``how="raise"`` raises KeyboardInterrupt there; ``how="signal"`` sends
    SIGINT to this process (a real Ctrl-C, arriving wherever the main thread
    is); ``how="swallowed"`` sends it and drops the KeyboardInterrupt;
    ``how="interrupt_main"`` uses ``_thread.interrupt_main()`` (a worker
    thread's way to interrupt the main thread).
    """

    def __init__(self, interrupt_at=None, how="raise"):
        self.calls, self.interrupt_at, self.how = 0, interrupt_at, how
        self._lock = threading.Lock()

    def __call__(self, p):
        with self._lock:
            self.calls += 1
            now = self.calls
        if now == self.interrupt_at:
            if self.how == "raise":
                raise KeyboardInterrupt
            if self.how == "signal":
                os.kill(os.getpid(), signal.SIGINT)
            elif self.how == "swallowed":
                try:  # as Python does in a gc callback, or a careless `except BaseException`
                    os.kill(os.getpid(), signal.SIGINT)
                    threading.Event().wait(1.0)  # the handler runs here, at the latest
                except KeyboardInterrupt:
                    pass
            else:
                import _thread

                _thread.interrupt_main()
        return build(p)


def logged_build(p, *, log_dir, trigger=None, main_pid=None, raise_at_trigger=False):
    """`build` leaving one file per call in `log_dir` (counts calls across processes).

    At the case whose ``a`` equals `trigger`: send SIGINT to `main_pid` (the
    user's Ctrl-C reaching the sweep's process) or raise KeyboardInterrupt
    in the worker (Ctrl-C reaching a worker process).
    """
    pathlib.Path(log_dir, f"{os.getpid()}-{uuid.uuid4().hex}").touch()
    if trigger is not None and p["a"] == trigger:
        if raise_at_trigger:
            raise KeyboardInterrupt
        os.kill(main_pid, signal.SIGINT)
    return build(p)


def dying_build(p, *, marker, trigger):
    """`build` whose worker process dies (os._exit) at case `trigger`, once (`marker`)."""
    if p["a"] == trigger:
        try:
            with open(marker, "x") as stream:
                stream.write(str(os.getpid()))
        except FileExistsError:
            pass
        else:
            os._exit(1)
    return build(p)


def calls_in(log_dir):
    return len(list(pathlib.Path(log_dir).iterdir()))



@pytest.fixture(autouse=True)
def python_sigint():
    """SIGINT is Python's KeyboardInterrupt in these tests (a Ctrl-C at a terminal).

    A test runner's worker process, or a library an earlier test loaded, may have
    left another handler (``SIG_IGN``); the sweep honours whatever is installed,
    so the simulated Ctrl-C needs Python's own.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)

@pytest.fixture(scope="module")
def full():
    """The uninterrupted sweep, in this process, chunk by chunk as the faulty runs."""
    result = sweep(build, SPACE, HORIZON, **ARGS)
    assert set(result.status) == {"inside", "error"} and not result.partial
    return result


def assert_same_cases(part, whole):
    """Every case of `part` is, value for value, the case at the same position of `whole`."""
    assert part.n_requested == len(whole)
    positions = np.asarray(part.index)
    np.testing.assert_array_equal(part.status, whole.status[positions])
    np.testing.assert_array_equal(part.path, whole.path[positions])
    assert list(part.error) == [whole.error[i] for i in positions]
    for name in whole.names:
        np.testing.assert_array_equal(part.params[name], whole.params[name][positions])
    for name in FIELDS:
        np.testing.assert_allclose(getattr(part, name), getattr(whole, name)[positions],
                                   rtol=1e-12, atol=0.0)


def trigger_value(full, chunk):
    """The parameter ``a`` of the first case of chunk number `chunk`."""
    return float(full.params["a"][chunk * CHUNK])


# --- in this process ---------------------------------------------------------------------
@pytest.mark.timeout(60)
@pytest.mark.parametrize("how", ["raise", "signal"])
def test_interrupt_in_process_keeps_finished_chunks(full, how):
    counting = CountingBuild(interrupt_at=2 * CHUNK + 2, how=how)  # in the third chunk
    with pytest.raises(SweepInterrupted, match="^sweep interrupted: 8 of 24 cases") as info:
        sweep(counting, SPACE, HORIZON, **ARGS)
    assert isinstance(info.value, KeyboardInterrupt)
    part = info.value.result
    assert part.partial and len(part) == 2 * CHUNK
    np.testing.assert_array_equal(part.index, np.arange(2 * CHUNK))
    np.testing.assert_array_equal(part.missing, np.arange(2 * CHUNK, N))
    assert counting.calls == 2 * CHUNK + 2  # stopped at once: no later chunk was built
    assert_same_cases(part, full)


@pytest.mark.timeout(60)
def test_interrupt_lost_inside_a_chunk_stops_the_sweep_after_it(full):
    counting = CountingBuild(interrupt_at=2 * CHUNK + 2, how="swallowed")
    with pytest.raises(SweepInterrupted, match="^sweep interrupted: 12 of 24 cases") as info:
        sweep(counting, SPACE, HORIZON, **ARGS)
    assert counting.calls == 3 * CHUNK  # the chunk went on, then the sweep stopped
    assert_same_cases(info.value.result, full)


@pytest.mark.timeout(60)
def test_on_interrupt_return_warns_and_returns_the_partial_result(full):
    with pytest.warns(UserWarning, match=r"^sweep interrupted: returning the 12 of 24 cases"):
        part = sweep(CountingBuild(interrupt_at=3 * CHUNK + 1), SPACE, HORIZON,
                     on_interrupt="return", **ARGS)
    assert isinstance(part, SweepResult) and part.partial and len(part) == 3 * CHUNK
    assert_same_cases(part, full)


@pytest.mark.timeout(60)
def test_partial_result_summaries_speak_of_finished_cases(full):
    with pytest.raises(SweepInterrupted) as info:
        sweep(CountingBuild(interrupt_at=3 * CHUNK + 1), SPACE, HORIZON, **ARGS)
    part = info.value.result
    head = slice(0, 3 * CHUNK)
    simulated = full.status[head] != "error"
    assert np.any(~simulated)  # some errors among the finished cases
    assert part.fraction_inside == np.mean(full.inside[head][simulated])
    assert part.n_errors == int(np.sum(~simulated))
    worst = part.worst()
    assert worst.min_margin == np.nanmin(full.min_margin[head])
    assert worst.params == full.case(worst.index).params
    assert [c.index for c in part.failures()] == list(np.flatnonzero(full.status[head] != "inside"))
    assert part.summary().startswith("12 of 24 (partial) cases")
    pytest.importorskip("pandas")
    df = part.to_pandas()
    assert list(df.index) == list(range(3 * CHUNK)) and df.index.name == "case"
    np.testing.assert_array_equal(df["status"], full.status[head])


@pytest.mark.timeout(60)
def test_interrupt_in_the_first_chunk_gives_an_empty_partial_result():
    with pytest.raises(SweepInterrupted, match="^sweep interrupted: 0 of 24") as info:
        sweep(CountingBuild(interrupt_at=1), SPACE, HORIZON, **ARGS)
    part = info.value.result
    assert len(part) == 0 and part.partial and part.missing.size == N
    with pytest.raises(ValueError, match=r"^fraction_inside: no case finished \(0 of 24 ran\)"):
        part.fraction_inside
    assert part.summary().startswith("0 of 24 (partial) cases")


def test_result_index_is_checked():
    fields = dict(names=("a",), params={"a": np.zeros(2)}, status=np.array(["inside"] * 2),
                  inside=np.ones(2, bool), min_margin=np.ones(2), max_abs_u=np.ones(2),
                  max_abs_eps=np.ones(2), t_exit=np.full(2, np.nan),
                  exit_channel=np.full(2, -1), error=(None, None),
                  path=np.array(["batch"] * 2), horizon=1.0, elapsed=0.0)
    assert not SweepResult(**fields).partial
    assert SweepResult(**fields, index=[1, 4], n_requested=5).missing.tolist() == [0, 2, 3]
    with pytest.raises(ValueError, match=r"^index must be 2 increasing positions in range\(3\)"):
        SweepResult(**fields, index=[2, 1], n_requested=3)
    with pytest.raises(ValueError, match=r"^index must be 2 increasing positions in range\(3\)"):
        SweepResult(**fields, index=[1, 3], n_requested=3)


# --- executors ---------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_interrupt_with_thread_pool_cancels_pending_chunks(full):
    # call 2 * CHUNK + 1 starts chunk 2: chunk 0 or 1 is done
    counting = CountingBuild(interrupt_at=2 * CHUNK + 1, how="interrupt_main")
    with ThreadPoolExecutor(2) as pool:
        with pytest.raises(SweepInterrupted) as info:
            sweep(counting, SPACE, HORIZON, executor=pool, **ARGS)
    part = info.value.result
    assert part.partial and len(part) >= CHUNK and len(part) % CHUNK == 0
    assert counting.calls < N  # the chunks still pending at the interrupt never ran
    assert_same_cases(part, full)


@pytest.mark.timeout(60)
def test_keyboard_interrupt_in_a_worker_thread_stops_the_sweep(full):
    counting = CountingBuild(interrupt_at=2 * CHUNK + 1, how="raise")
    with ThreadPoolExecutor(1) as pool:
        with pytest.raises(SweepInterrupted) as info:
            sweep(counting, SPACE, HORIZON, executor=pool, **ARGS)
    part = info.value.result
    np.testing.assert_array_equal(part.index[:2 * CHUNK], np.arange(2 * CHUNK))
    assert not np.any(np.isin(np.arange(2 * CHUNK, 3 * CHUNK), part.index))  # the chunk that raised
    assert counting.calls < N
    assert_same_cases(part, full)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("where", ["main", "worker"])
def test_interrupt_with_process_pool(full, tmp_path, where):
    """Ctrl-C reaching the sweep's process (SIGINT) or a worker (KeyboardInterrupt in it)."""
    log = tmp_path / "calls"
    log.mkdir()
    trigger = trigger_value(full, 2)
    faulty = functools.partial(logged_build, log_dir=str(log), trigger=trigger,
                               main_pid=os.getpid(), raise_at_trigger=where == "worker")
    with ProcessPoolExecutor(2) as pool:
        with pytest.raises(SweepInterrupted) as info:
            sweep(faulty, SPACE, HORIZON, executor=pool, **{**ARGS, "n": 4 * N})
    part = info.value.result
    assert part.partial
    if where == "worker":
        assert trigger not in part.params["a"]  # its chunk raised: not a result
    assert calls_in(log) < 4 * N  # pending chunks were cancelled
    reference = sweep(build, SPACE, HORIZON, **{**ARGS, "n": 4 * N})
    assert_same_cases(part, reference)


def _not_a_future_executor():
    class Submitter:
        def submit(self, fn, *args):
            return "done"

    return Submitter()


def test_executor_must_return_concurrent_futures():
    with pytest.raises(TypeError, match="^executor.submit must return a "
                                        "concurrent.futures.Future, got builtins.str"):
        sweep(build, SPACE, HORIZON, executor=_not_a_future_executor(), **ARGS)


@pytest.mark.timeout(60)
def test_a_failing_executor_cancels_its_pending_chunks():
    class Failing(ThreadPoolExecutor):
        """Its third task's future raises; the sweep must cancel the others."""

        def __init__(self):
            super().__init__(1)
            self.futures = []

        def submit(self, fn, *args, **kwargs):
            if len(self.futures) == 2:
                future = Future()
                future.set_exception(OSError("lost connection"))
            else:
                future = super().submit(fn, *args, **kwargs)
            self.futures.append(future)
            return future

    with Failing() as pool:
        with pytest.raises(OSError, match="^lost connection"):
            sweep(build, SPACE, HORIZON, executor=pool, **ARGS)
    assert sum(future.cancelled() for future in pool.futures) >= len(pool.futures) - 3


# --- checkpoints -------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_checkpoint_resume_runs_only_the_missing_cases(full, tmp_path):
    store = tmp_path / "run"
    with pytest.raises(SweepInterrupted, match="kept in checkpoint") as info:
        sweep(CountingBuild(interrupt_at=3 * CHUNK + 2), SPACE, HORIZON, checkpoint=store, **ARGS)
    assert len(info.value.result) == 3 * CHUNK
    assert sorted(p.name for p in store.iterdir()) == [
        "chunk-000000000.json", "chunk-000000004.json", "chunk-000000008.json", "sweep.json"]
    counting = CountingBuild()
    resumed = sweep(counting, SPACE, HORIZON, checkpoint=store, **ARGS)
    assert counting.calls == N - 3 * CHUNK
    assert not resumed.partial
    assert_same_cases(resumed, full)
    again = CountingBuild()
    assert_same_cases(sweep(again, SPACE, HORIZON, checkpoint=str(store), **ARGS), full)
    assert again.calls == 0


@pytest.mark.timeout(60)
def test_checkpoint_of_an_executor_run_resumes_in_process(full, tmp_path):
    # call 2 * CHUNK + 1 starts chunk 2: chunk 0 or 1 is done
    counting = CountingBuild(interrupt_at=2 * CHUNK + 1, how="interrupt_main")
    with ThreadPoolExecutor(2) as pool:
        with pytest.raises(SweepInterrupted) as info:
            sweep(counting, SPACE, HORIZON, executor=pool, checkpoint=tmp_path, **ARGS)
    done = len(info.value.result)
    resumed_build = CountingBuild()
    resumed = sweep(resumed_build, SPACE, HORIZON, checkpoint=tmp_path, **{**ARGS, "chunk_size": 5})
    assert resumed_build.calls == N - done
    assert_same_cases(resumed, full)


@pytest.mark.timeout(60)
def test_unreadable_checkpoint_chunk_runs_again(full, tmp_path):
    sweep(build, SPACE, HORIZON, checkpoint=tmp_path, **ARGS)
    (tmp_path / "chunk-000000004.json").write_text('{"indices": [4, 5')  # torn by hand
    counting = CountingBuild()
    with pytest.warns(UserWarning, match="chunk-000000004.json' is unreadable"):
        resumed = sweep(counting, SPACE, HORIZON, checkpoint=tmp_path, **ARGS)
    assert counting.calls == CHUNK
    assert_same_cases(resumed, full)
    json.loads((tmp_path / "chunk-000000004.json").read_text())  # written again, whole


@pytest.mark.timeout(60)
@pytest.mark.parametrize("change, message", [
    ({"n": N + 1}, "n: checkpoint 24, now 25"),
    ({"seed": 4}, "seed: checkpoint 3, now 4"),
    ({"sampler": "lhs"}, "sampler: checkpoint 'sobol', now 'lhs'"),
    ({"corners": True}, "corners: checkpoint False, now True"),
    ({"T": 3.0}, "T: checkpoint {'size': 2001, 'first': 0.0, 'last': 2.0}, now {'size': 2001, "
                 "'first': 0.0, 'last': 3.0}; the output times differ)"),
    ({"T": np.linspace(0.0, 2.0, 2001) ** 1.5 / 2.0 ** 0.5}, "sweep (the output times differ)"),
    ({"space": {**SPACE, "K": (0.5, 2.5)}}, "space: checkpoint"),
    ({"rtol": 1e-6}, "rtol: checkpoint 1e-08, now 1e-06"),
    ({"method": "RK45"}, "method: checkpoint 'Radau', now 'RK45'"),
])
def test_checkpoint_of_another_sweep_is_refused(tmp_path, change, message):
    sweep(build, SPACE, HORIZON, checkpoint=tmp_path, **{**ARGS, "n": N})
    kwargs = {**ARGS, **change}
    space, horizon = kwargs.pop("space", SPACE), kwargs.pop("T", HORIZON)
    counting = CountingBuild()
    with pytest.raises(ValueError, match=r"^checkpoint='.*' belongs to another .*"
                                         + _escape(message)):
        sweep(counting, space, horizon, checkpoint=tmp_path, **kwargs)
    assert counting.calls == 0


def _escape(text):
    import re

    return re.escape(text)


def test_checkpoint_refuses_what_is_not_one(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"^checkpoint='.*' is neither empty nor a sweep "
                                         r"checkpoint \(no sweep.json\)"):
        sweep(build, SPACE, HORIZON, checkpoint=tmp_path, **ARGS)
    with pytest.raises(ValueError, match=r"^checkpoint='.*notes.txt' is a file"):
        sweep(build, SPACE, HORIZON, checkpoint=tmp_path / "notes.txt", **ARGS)
    with pytest.raises(ValueError, match="^checkpoint needs the same points in every run: "
                                         "seed must be an integer"):
        sweep(build, SPACE, HORIZON, checkpoint=tmp_path / "new", **{**ARGS, "seed": None})
    with pytest.raises(TypeError, match="^checkpoint must be a path"):
        sweep(build, SPACE, HORIZON, checkpoint=3, **ARGS)
    with pytest.raises(ValueError, match=r"^on_interrupt must be one of \('raise', 'return'\), "
                                         "got 'ignore'"):
        sweep(build, SPACE, HORIZON, on_interrupt="ignore", **ARGS)


# --- Dask --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        yield client


@pytest.mark.timeout(90)  # includes starting the cluster and the workers' first import
def test_dask_client_is_accepted_as_executor(full, dask_client):
    assert_same_cases(sweep(build, SPACE, HORIZON, executor=dask_client, **ARGS), full)
    assert_same_cases(sweep(build, SPACE, HORIZON, executor=dask_client.get_executor(), **ARGS),
                      full)


@pytest.mark.timeout(60)
def test_interrupt_with_dask_cancels_pending_chunks(full, dask_client, tmp_path):
    trigger = trigger_value(full, 1)
    faulty = functools.partial(logged_build, log_dir=str(tmp_path), trigger=trigger,
                               main_pid=os.getpid())
    with pytest.raises(SweepInterrupted) as info:
        sweep(faulty, SPACE, HORIZON, executor=dask_client, **{**ARGS, "n": 4 * N})
    assert info.value.result.partial
    assert_same_cases(info.value.result, sweep(build, SPACE, HORIZON, **{**ARGS, "n": 4 * N}))
    dask_client.run(lambda: None)  # the workers have dropped the cancelled tasks
    assert calls_in(tmp_path) < 4 * N


@pytest.mark.timeout(90)
def test_dask_worker_killed_in_a_chunk_does_not_change_the_result(full, dask_client, tmp_path):
    marker = tmp_path / "killed"
    dying = functools.partial(dying_build, marker=str(marker), trigger=trigger_value(full, 3))
    before = set(dask_client.run(os.getpid).values())
    result = sweep(dying, SPACE, HORIZON, executor=dask_client, **ARGS)
    killed = int(marker.read_text())
    assert killed in before  # a worker of the cluster died in the middle of its chunk
    assert killed not in dask_client.run(os.getpid).values()
    assert not result.partial
    assert_same_cases(result, full)
