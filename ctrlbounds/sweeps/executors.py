"""Where a sweep's chunks run: in this process, or as the tasks of an executor.

What every chunk needs besides its positions (``build``, the sampled
points, the output times, ``f`` and the options) is one :class:`Payload`.
An executor gets it once per worker, not with every task:

- a ``ThreadPoolExecutor`` shares it (same process, nothing is copied);
- a dask ``Client`` (or its ``get_executor()``) gets it scattered to every
  worker once (``client.scatter(..., broadcast=True)``); each task names it;
- any other executor (a ``ProcessPoolExecutor``) gets it, pickled once,
  with its first tasks; a worker process keeps it (:func:`run_task`'s
  cache), and a later task that reaches a worker without it (a new or
  replaced process) comes back unrun and is sent again with it.

Tasks are submitted as workers free up: at most :data:`WINDOW` per worker
are pending at a time, so an interrupt has little to cancel and the chunks
are recorded (and checkpointed) as they finish.
"""

from __future__ import annotations

import collections
import os
import pickle
import signal
import threading
import uuid
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass

from .chunk import rows_of, run_chunk

__all__ = ["Payload", "InterruptFlag", "run_here", "run_on", "run_task", "as_executor",
           "NEEDS_PAYLOAD", "WINDOW"]

#: Tasks pending per worker (one running, one queued).
WINDOW = 2

#: What :func:`run_task` returns when its worker does not have the sweep's payload.
NEEDS_PAYLOAD = "needs-payload"

#: Seconds between two looks at the interrupt flag while waiting for an executor.
POLL = 0.2

#: Payloads a process keeps (the last sweeps'), by their key.
_KEPT = 2
_payloads = collections.OrderedDict()
_payloads_lock = threading.Lock()


@dataclass(frozen=True)
class Payload:
    """What every chunk of one sweep needs besides its positions."""

    build: object
    names: tuple
    points: dict
    T: object
    f: object
    options: object

    def run(self, indices, callback=None):
        """The chunk of the cases at positions `indices` (:func:`~.chunk.run_chunk`)."""
        return run_chunk(self.build, rows_of(self.points, self.names, indices), self.T, self.f,
                         self.options, callback)


def run_task(key, payload, indices):
    """One chunk of the sweep `key`, in a worker.

    `payload` is the :class:`Payload`, its pickle, or None when the worker
    should have it already; without it, returns :data:`NEEDS_PAYLOAD`.
    """
    with _payloads_lock:
        found = _payloads.get(key)
    if found is None:
        if payload is None:
            return NEEDS_PAYLOAD
        found = pickle.loads(payload) if isinstance(payload, bytes) else payload
        with _payloads_lock:
            _payloads[key] = found
            while len(_payloads) > _KEPT:
                _payloads.popitem(last=False)
    return found.run(indices)


def _forget(key):
    with _payloads_lock:
        _payloads.pop(key, None)


class InterruptFlag:
    """Remembers a Ctrl-C, also one whose KeyboardInterrupt was lost.

    Python drops an exception raised in a gc callback (dask's scheduler
    installs one), so an interrupt handled there would be forgotten.  In
    the main thread, while Python's default SIGINT handler is in place,
    this one takes its place: it sets :attr:`raised`, then raises
    KeyboardInterrupt as before; :meth:`check` raises it again.
    """

    def __init__(self):
        self.raised, self._previous = False, None

    def __enter__(self):
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc_info):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)

    def _handle(self, signum, frame):
        self.raised = True
        raise KeyboardInterrupt

    def check(self):
        """Raise KeyboardInterrupt if an interrupt came (even one that was lost)."""
        if self.raised:
            raise KeyboardInterrupt


def as_executor(executor):
    """A concurrent.futures executor: a dask Client gives its ``get_executor()``."""
    if executor is None or isinstance(executor, Executor):
        return executor
    get_executor = getattr(executor, "get_executor", None)
    return get_executor() if callable(get_executor) else executor


# -- in this process -----------------------------------------------------------------------
def run_here(payload, chunks, record, bar, flag):
    """The chunks one after the other in this process; an interrupt loses the running one.

    Returns True if interrupted.
    """
    try:
        for indices in chunks:
            advance = _advancer(bar)
            record(indices, payload.run(indices, advance))
            advance(len(indices))
            flag.check()
    except KeyboardInterrupt:
        return True
    return False


def _advancer(bar):
    """A progress callback of one chunk: moves `bar` to the chunk's count of done cases."""
    shown = [0]

    def advance(done):
        if bar is not None and done > shown[0]:
            bar.update(done - shown[0])
            shown[0] = done

    return advance


# -- on an executor ------------------------------------------------------------------------
def run_on(executor, payload, chunks, record, bar, flag):
    """The chunks as tasks of `executor`, submitted as workers free up.

    On an interrupt the pending tasks are cancelled and the finished kept
    (True is returned); any other failure cancels them and is raised.
    """
    shipment = _Shipment(executor, payload)
    queue, pending = collections.deque(chunks), {}
    try:
        while queue or pending:
            while queue and len(pending) < shipment.window:
                indices = queue.popleft()
                pending[shipment.submit(indices)] = indices
                flag.check()
            done, _ = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
            flag.check()
            for future in done:
                indices = pending.pop(future)
                entries = future.result()
                if isinstance(entries, str):  # NEEDS_PAYLOAD: a worker that did not have it
                    pending[shipment.submit(indices, again=True)] = indices
                    continue
                record(indices, entries)
                if bar is not None:
                    bar.update(len(indices))
    except KeyboardInterrupt:
        _cancel(pending)
        _harvest(pending, record)
        return True
    except BaseException:
        _cancel(pending)
        raise
    finally:
        shipment.close()
    return False


class _Shipment:
    """Submits the chunks of one sweep to `executor`, its payload sent once per worker."""

    def __init__(self, executor, payload):
        self.key = uuid.uuid4().hex
        self.executor = as_executor(executor)
        client = _dask_client(executor)
        self.window = WINDOW * _workers(self.executor, client)
        self._first, self._scattered = self.window, None
        if isinstance(self.executor, ThreadPoolExecutor):
            self._payload = payload                  # shared: this process
            self._first = float("inf")
            return
        self._payload = _pickled(payload, self.executor)
        if client is not None:
            self._scattered = client.scatter(self._payload, broadcast=True, hash=False)

    def submit(self, indices, again=False):
        """One task; the payload goes with the first ones (and with a task sent `again`)."""
        if self._scattered is not None:
            payload = self._scattered
        elif self._first > 0 or again:
            payload = self._payload
            self._first -= 1
        else:
            payload = None
        future = self.executor.submit(run_task, self.key, payload, indices)
        return _check_future(future, self.executor)

    def close(self):
        _forget(self.key)
        if self._scattered is not None:
            try:
                self._scattered.release()
            except Exception:  # noqa: BLE001 - a closed client has released it already
                pass


def _pickled(payload, executor):
    """The payload's pickle (by cloudpickle where installed: lambdas travel too)."""
    try:
        import cloudpickle as pickler
    except ImportError:  # pragma: no cover - cloudpickle comes with dask
        pickler = pickle
    try:
        return pickler.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - explained below
        raise TypeError(f"executor {executor!r} runs the chunks in other processes: build, f "
                        f"and the sweep's options must be picklable ({type(exc).__name__}: "
                        f"{exc}); define build at module level, or use a ThreadPoolExecutor"
                        ) from None


def _dask_client(executor):
    """The dask Client behind `executor` (a Client or its ``get_executor()``), or None."""
    if not type(executor).__module__.startswith("distributed"):
        return None
    client = executor if hasattr(executor, "scatter") else getattr(executor, "_client", None)
    return client if hasattr(client, "scatter") else None


def _workers(executor, client):
    """How many tasks `executor` runs at once (its workers' threads)."""
    if client is not None:
        try:
            return max(1, sum(client.nthreads().values()))
        except Exception:  # noqa: BLE001 - fall back to the executor's own count
            pass
    count = getattr(executor, "_max_workers", None)
    return count if isinstance(count, int) and count > 0 else (os.cpu_count() or 1)


def _check_future(future, executor):
    if not isinstance(future, Future):
        getattr(future, "cancel", lambda: None)()
        raise TypeError(f"executor.submit must return a concurrent.futures.Future, got "
                        f"{type(future).__module__}.{type(future).__name__} from {executor!r}")
    return future


def _cancel(pending):
    """Cancel every chunk not started (running ones are left, not waited for)."""
    for future in pending:
        future.cancel()


def _harvest(pending, record):
    """Record the chunks that finished while the interrupt was handled."""
    for future, indices in pending.items():
        if future.done() and not future.cancelled() and future.exception() is None:
            entries = future.result()
            if not isinstance(entries, str):
                record(indices, entries)
