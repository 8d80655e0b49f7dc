"""One chunk of a sweep's cases: built, grouped, simulated, in the process that runs it.

:func:`run_chunk` is what an executor's task (or this process) runs on a list
of parameter dicts (:func:`rows_of` makes them from the sampled points): the
cases of one structure go through the batch solver together
(:mod:`.batch_loop`), the others through :func:`ctrlbounds.simulate` one by
one.  Each case gives ``(outcome, error, path)`` (and its hypothesis checks
with ``hypotheses=True``); a case that fails keeps its error text and does not
stop the others.

Python's cyclic garbage collector is paused while a chunk runs
(:func:`collector_paused`): a chunk keeps all its closed loops alive (about
1 000 python-control systems and their closures), and the collections that
the build and the solver's small objects trigger traverse them again and
again, 15 % of an Example 6 sweep at T = 5 s (1.92 against 1.62 ms per case,
``docs/robustness.md``).  The objects are collected at the first collection after
the chunk.
"""

from __future__ import annotations

import contextlib
import gc
import threading
import time

import numpy as np

from .._validation import built_case
from ..simulation.signals import as_signal
from ..simulation.simulate import initial_output, initial_states, simulate
from ..simulation.verdict import check_initial
from .batch_loop import SOLVERS, batchable, group_key, outcome_of, run_group
from .hypotheses import check_cases

__all__ = ["run_chunk", "collector_paused", "build_case", "simulate_one",
           "simulate_response", "rows_of", "describe"]


class _MissingParameterError(KeyError):
    """``build`` asked for a parameter that the space does not define."""

    def __init__(self, name, names):
        super().__init__(name)
        self.name, self.names = name, tuple(names)

    def __reduce__(self):
        return type(self), (self.name, self.names)

    def __str__(self):
        return (f"build needs parameter {self.name!r}, which is not in space "
                f"(space defines: {', '.join(self.names)})")


class _Params(dict):
    """The parameters of one case; a missing name is reported, not a bare KeyError."""

    def __missing__(self, key):
        raise _MissingParameterError(key, self.keys())


_paused = {"depth": 0, "was_enabled": False}
_paused_lock = threading.Lock()


@contextlib.contextmanager
def collector_paused():
    """Python's cyclic garbage collector off inside, as it was after the last one leaves.

    Chunks that run at once in threads of one process share the pause: the
    first one in turns the collector off, the last one out restores it (on
    only where it was on).
    """
    with _paused_lock:
        if _paused["depth"] == 0:
            _paused["was_enabled"] = gc.isenabled()
            gc.disable()
        _paused["depth"] += 1
    try:
        yield
    finally:
        with _paused_lock:
            _paused["depth"] -= 1
            if _paused["depth"] == 0 and _paused["was_enabled"]:
                gc.enable()


def run_chunk(build, rows, T, f, options, callback=None):
    """Build and simulate the cases `rows` (list of parameter dicts).

    Returns one ``(outcome, error, path)`` per case, or with
    ``options.hypotheses`` (True or ``"lmi"``) ``(outcome, error, path, checks)`` with the
    case's hypothesis checks (:mod:`.hypotheses`).  A case whose build or
    simulation raises keeps its error text; the others are unaffected.
    A :class:`_MissingParameterError` aborts (it concerns every case).
    The garbage collector is paused meanwhile (:func:`collector_paused`).
    """
    with collector_paused():
        return _run_chunk(build, rows, T, f, options, callback)


def _run_chunk(build, rows, T, f, options, callback):
    out = [None] * len(rows)
    blocks = [None] * len(rows)
    groups = {}
    for i, params in enumerate(rows):
        try:
            clsys, x0, y0 = build_case(build, params, options.xi0)
            check_initial(clsys.spec.transform, y0, T[0])
        except _MissingParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - reported per case
            out[i] = (None, describe(exc), "none")
            continue
        spec = clsys.spec
        if spec.fusable:
            blocks[i] = (spec.model, spec.law, spec.transform)
        if batchable(spec) and options.solver.method in SOLVERS and options.noise is None:
            groups.setdefault(group_key(spec), []).append((i, clsys, x0))
        else:
            out[i] = simulate_one(clsys, x0, T, f, options)
    done = [0]
    for members in groups.values():
        offset = done[0]

        def progress(count, offset=offset):
            if callback is not None:
                callback(offset + count)

        for i, result in zip((m[0] for m in members), _run_members(members, T, f, options, progress)):
            out[i] = result
        done[0] += len(members)
    hypotheses = options.hypotheses
    if not hypotheses:
        return out
    started = time.perf_counter()
    checks = check_cases(blocks, [triple[0] for triple in out], T, lmi=hypotheses == "lmi")
    share = (time.perf_counter() - started) / max(len(checks), 1)
    for record in checks:
        if record is not None:
            record["seconds"] = share
    return [triple + (record,) for triple, record in zip(out, checks)]


def build_case(build, params, xi0=None):
    """``(clsys, x0, y0)`` of one case, with the checks ``cb.simulate`` makes."""
    clsys, _, x0 = built_case(build(_Params(params)))
    X0 = initial_states(clsys, x0, xi0)
    return clsys, X0, initial_output(clsys, X0)


def _run_members(members, T, f, options, progress):
    """One group through the batch solver; a failure of the group is reported per case."""
    try:
        specs = [clsys.spec for _, clsys, _ in members]
        signal = as_signal(f, specs[0].model.l, t0=float(T[0]))
        outcomes = run_group(specs, [x0 for _, _, x0 in members], T, signal,
                             method=options.solver.method, rtol=options.solver.rtol,
                             atol=options.solver.atol, exit_margin=options.solver.exit_margin,
                             callback=progress)
    except Exception as exc:  # noqa: BLE001 - reported per case
        return [(None, describe(exc), "none")] * len(members)
    # A case the batch integrator could not finish is simulated on its own.
    return [simulate_one(clsys, x0, T, f, options) if isinstance(outcome, str)
            else (outcome, None, "batch")
            for (_, clsys, x0), outcome in zip(members, outcomes)]


def simulate_one(clsys, x0, T, f, options):
    """One case by :func:`~ctrlbounds.simulate` (:func:`simulate_response`), as its outcome."""
    try:
        response = simulate_response(clsys, x0, T, f, options)
    except Exception as exc:  # noqa: BLE001 - reported per case
        return (None, describe(exc), "simulate")
    model = clsys.spec.model
    return (outcome_of(response, None if model is None else model.n), None, "simulate")


def simulate_response(clsys, x0, T, f, options):
    """:func:`~ctrlbounds.simulate` of one case: with the sweep's method unless it is a
    batch one (a case the batch solver could not finish goes to simulate's default)."""
    solver = options.solver
    method = None if solver.method in SOLVERS else solver.method
    return simulate(clsys, T, f, x0, method=method, rtol=solver.rtol, atol=solver.atol,
                    on_exit="return", exit_margin=solver.exit_margin,
                    measurement_noise=options.noise)


def describe(exc):
    return f"{type(exc).__name__}: {exc}"


def rows_of(points, names, indices):
    """The parameter dicts of the cases `indices` (``build``'s argument), from the points."""
    return [{name: _scalar(points[name][i]) for name in names} for i in indices]


def _scalar(value):
    return value.item() if isinstance(value, np.generic) else value
