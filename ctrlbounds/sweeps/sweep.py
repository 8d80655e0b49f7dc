"""``cb.sweep``: simulate a closed loop over a box of uncertain parameters.

The paper's robustness claims ("the closed-loop system remains stable for
a1 in [-5, 0.1], ...", Example 6; the non-Hurwitz plant of Example 7) are
statements about every point of a parameter box.  :func:`sweep` samples the
box, builds one closed loop per point with the user's ``build(params)``,
and simulates all of them.

Speed.  Cases whose closed loops share a structure (same sizes, same
nonlinearity function, same controller order: the usual case in a sweep)
are integrated together by one vectorized right-hand side
(:mod:`.batch_loop`) with a stiff batch solver
(:mod:`ctrlbounds.simulation.batch_radau`), each case with its own step
size and exit event.  Closed loops with user blocks, and every case the
batch solver could not finish, fall back to :func:`ctrlbounds.simulate`,
one by one (``result.path`` says which).

Beyond one machine.  ``executor`` takes any
:class:`concurrent.futures.Executor`; chunks of cases are submitted as
tasks, so each task still vectorizes.  A ``dask.distributed`` client's
``client.get_executor()`` spreads a sweep over a cluster
(``pip install ctrlbounds[distributed]``).  With process-based executors
``build`` and ``f`` must be picklable (dask uses cloudpickle, so lambdas
work there; ``ProcessPoolExecutor`` needs module-level functions).

Examples
--------
>>> import numpy as np
>>> import ctrlbounds as cb
>>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
>>> def build(p):
...     plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]])
...     return cb.closed_loop(plant, phi, cb.state_feedback([[p["a"]]], [[1.0]], [[1.0]], 2.0)), [0.5]
>>> result = cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=8, progress=False)
>>> result.fraction_inside, len(result)
(1.0, 8)
"""

from __future__ import annotations

import numbers
import time
from concurrent.futures import Executor, as_completed

import numpy as np

from .._validation import as_positive, as_time_grid
from ..simulation.signals import as_signal
from ..simulation.simulate import DEFAULTS, check_initial, initial_output, initial_states, simulate
from .batch_loop import SOLVERS, group_key, outcome_of, run_group
from .result import SweepResult
from .space import as_space, sample_space

__all__ = ["sweep"]

#: Cases per task when an executor is given (each task vectorizes its chunk).
DEFAULT_CHUNK = 128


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


# -- one chunk of cases (runs in a worker when an executor is given) ----------------------
def _run_chunk(build, rows, T, f, options, callback=None):
    """Build and simulate the cases `rows` (list of parameter dicts).

    Returns one ``(outcome, error, path)`` per case.  A case whose build or
    simulation raises keeps its error text; the others are unaffected.
    A :class:`_MissingParameterError` aborts (it concerns every case).
    """
    out = [None] * len(rows)
    groups = {}
    for i, params in enumerate(rows):
        try:
            clsys, x0, y0 = _build_case(build, params)
            check_initial(clsys.spec.transform, y0, T[0])
        except _MissingParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - reported per case
            out[i] = (None, _describe(exc), "none")
            continue
        if clsys.spec.fusable:
            groups.setdefault(group_key(clsys.spec), []).append((i, clsys, x0))
        else:
            out[i] = _simulate_one(clsys, x0, T, f, options)
    done = [0]
    for members in groups.values():
        offset = done[0]

        def progress(count, offset=offset):
            if callback is not None:
                callback(offset + count)

        for i, result in zip((m[0] for m in members), _run_members(members, T, f, options, progress)):
            out[i] = result
        done[0] += len(members)
    return out


def _build_case(build, params):
    """``(clsys, x0, y0)`` of one case, with the checks ``cb.simulate`` makes."""
    built = build(_Params(params))
    try:
        clsys, x0 = built
    except (TypeError, ValueError):
        raise TypeError(f"build(params) must return (closed_loop, x0), got {built!r}") from None
    spec = getattr(clsys, "spec", None)
    if spec is None:
        raise TypeError("build(params) must return a closed loop from cb.closed_loop, "
                        f"got {type(clsys).__name__}")
    X0 = initial_states(clsys, x0)
    return clsys, X0, initial_output(clsys, X0)


def _run_members(members, T, f, options, progress):
    """One group through the batch solver; a failure of the group is reported per case."""
    try:
        specs = [clsys.spec for _, clsys, _ in members]
        signal = as_signal(f, specs[0].model.l)
        outcomes = run_group(specs, [x0 for _, _, x0 in members], T, signal,
                             method=options["method"], rtol=options["rtol"], atol=options["atol"],
                             exit_margin=options["exit_margin"], callback=progress)
    except Exception as exc:  # noqa: BLE001 - reported per case
        return [(None, _describe(exc), "none")] * len(members)
    # A case the batch integrator could not finish is simulated on its own.
    return [_simulate_one(clsys, x0, T, f, options) if isinstance(outcome, str)
            else (outcome, None, "batch")
            for (_, clsys, x0), outcome in zip(members, outcomes)]


def _simulate_one(clsys, x0, T, f, options):
    try:
        response = simulate(clsys, T, x0, f, rtol=options["rtol"], atol=options["atol"],
                            on_exit="return", exit_margin=options["exit_margin"])
    except Exception as exc:  # noqa: BLE001 - reported per case
        return (None, _describe(exc), "simulate")
    return (outcome_of(response), None, "simulate")


def _describe(exc):
    return f"{type(exc).__name__}: {exc}"


# -- the sweep -----------------------------------------------------------------------------
def _time_grid(T):
    if np.ndim(T) == 0:
        return np.linspace(0.0, as_positive("T", T), 2001)
    return as_time_grid("T", T)


def _check_options(build, executor, progress, chunk_size, method):
    if not callable(build):
        raise TypeError(f"build must be a callable build(params) -> (closed_loop, x0), "
                        f"got {build!r}")
    if executor is not None and not isinstance(executor, Executor) and not hasattr(executor, "submit"):
        raise TypeError(f"executor must be a concurrent.futures.Executor (or have .submit), "
                        f"got {executor!r}")
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be True or False, got {progress!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool)
                                   or not isinstance(chunk_size, numbers.Integral)
                                   or chunk_size < 1):
        raise ValueError(f"chunk_size must be a positive integer or None, got {chunk_size!r}")
    if method not in SOLVERS:
        raise ValueError(f"unknown method {method!r}; use one of {tuple(SOLVERS)}")


def _case_rows(points, names):
    count = len(points[names[0]])
    return [{name: _scalar(points[name][i]) for name in names} for i in range(count)]


def _scalar(value):
    return value.item() if isinstance(value, np.generic) else value


def _progress_bar(total, enabled):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="sweep", unit="case")


def sweep(build, space, T, *, n=1000, sampler="sobol", seed=0, f=None, executor=None,
          progress=True, corners=False, chunk_size=None, rtol=None, atol=None,
          exit_margin=None, method="Radau"):
    """Simulate a family of closed loops over a parameter space.

    Parameters
    ----------
    build : callable
        ``build(params) -> (closed_loop, x0)``: one case from a dict of
        parameters (a closed loop from :func:`~ctrlbounds.closed_loop` and
        its initial state, as for :func:`~ctrlbounds.simulate`).
    space : mapping
        ``name -> (low, high)`` for an interval, or a list of values; see
        :func:`~ctrlbounds.sweeps.space.as_space`.
    T : float or array_like
        Horizon (output times ``linspace(0, T, 2001)``) or the output times.
    n : int, optional
        Number of sampled cases (default 1000), ``>= 1``.
    sampler : {"sobol", "lhs", "random", "grid"}, optional
        How the space is sampled (:func:`~ctrlbounds.sweeps.space.sample_space`).
    seed : int or None, optional
        Seed of the sampler (default 0: reproducible).
    f : None, callable, array_like or Signal, optional
        The disturbance, shared by all cases (as in ``cb.simulate``).
    executor : concurrent.futures.Executor, optional
        Runs chunks of cases as tasks (e.g. ``client.get_executor()`` of a
        ``dask.distributed`` client).  Default: in this process.
    progress : bool, optional
        Show a tqdm progress bar (default True).
    corners : bool, optional
        Add the corners of the box (default False).
    chunk_size : int, optional
        Cases per task: default all cases in this process (the best
        vectorization), 128 with an executor.
    rtol, atol, exit_margin : float, optional
        As in :func:`~ctrlbounds.simulate` (defaults ``1e-8``, ``1e-10``,
        ``1e-14``).
    method : {"Radau", "RK45"}, optional
        Batch solver: the 7-stage Radau IIA method (default; stiff) or the
        Dormand-Prince method of ``solve_batch`` (explicit: only for
        non-stiff loops).

    Returns
    -------
    SweepResult
        Per case: the parameters, ``status``, ``inside``, ``min_margin``,
        ``max_abs_u``, ``max_abs_eps``, ``t_exit``, ``exit_channel``,
        ``error`` and ``path``; ``fraction_inside``, ``worst()``,
        ``failures()``, ``to_pandas()``, ``plot_margins(x, y)``.

    Raises
    ------
    TypeError, ValueError
        For bad arguments (an empty or inverted interval, ``n < 1``, an
        unknown sampler, ...), or when ``build`` needs a parameter that the
        space does not define (the message names it).  A ``build`` that
        raises for some cases does not stop the sweep: those cases get
        ``status == "error"`` and their error text.

    Notes
    -----
    ``path`` says how each case was simulated: ``"batch"`` (with the other
    cases of its structure, by the vectorized solver), ``"simulate"`` (by
    :func:`~ctrlbounds.simulate`: closed loops with user blocks, and cases
    the batch solver could not finish; a batch failure is never taken as
    a verdict) or ``"none"`` (``build`` or the initial check failed).
    The verdicts and margins are those of :func:`~ctrlbounds.simulate`
    on the same output times: margins from eps, exits at the same
    threshold.  Measured agreement and speed: ``docs/robustness.md``.
    """
    started = time.perf_counter()
    _check_options(build, executor, progress, chunk_size, method)
    space = as_space(space)
    T = _time_grid(T)
    options = {
        "method": method,
        "rtol": as_positive("rtol", DEFAULTS.rtol if rtol is None else rtol),
        "atol": as_positive("atol", DEFAULTS.atol if atol is None else atol),
        "exit_margin": as_positive("exit_margin",
                                   DEFAULTS.exit_margin if exit_margin is None else exit_margin),
    }
    points = sample_space(space, n, sampler=sampler, seed=seed, corners=corners)
    names = tuple(space)
    rows = _case_rows(points, names)
    bar = _progress_bar(len(rows), progress)
    try:
        outcomes = _dispatch(build, rows, T, f, options, executor, chunk_size, bar)
    except _MissingParameterError as exc:
        raise ValueError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    return _collect(names, points, outcomes, T, time.perf_counter() - started)


def _dispatch(build, rows, T, f, options, executor, chunk_size, bar):
    """Run the cases in chunks, here or on `executor`; returns per-case triples."""
    size = chunk_size or (len(rows) if executor is None else DEFAULT_CHUNK)
    chunks = [(start, rows[start:start + size]) for start in range(0, len(rows), size)]
    out = [None] * len(rows)
    if executor is None:
        for start, chunk in chunks:
            shown = [0]

            def advance(done, shown=shown):
                if bar is not None and done > shown[0]:
                    bar.update(done - shown[0])
                    shown[0] = done

            out[start:start + len(chunk)] = _run_chunk(build, chunk, T, f, options, advance)
            advance(len(chunk))
        return out
    futures = {executor.submit(_run_chunk, build, chunk, T, f, options): (start, len(chunk))
               for start, chunk in chunks}
    for future in as_completed(futures):
        start, count = futures[future]
        out[start:start + count] = future.result()
        if bar is not None:
            bar.update(count)
    return out


def _collect(names, points, outcomes, T, elapsed):
    count = len(outcomes)
    arrays = {name: np.full(count, np.nan) for name in ("min_margin", "max_abs_u",
                                                          "max_abs_eps", "t_exit")}
    inside = np.zeros(count, dtype=bool)
    channel = np.full(count, -1)
    status = np.empty(count, dtype="<U6")
    errors, paths = [], []
    for i, (outcome, error, path) in enumerate(outcomes):
        errors.append(error)
        paths.append(path)
        if outcome is None:
            status[i] = "error"
            continue
        status[i] = "inside" if outcome.inside else "exited"
        inside[i] = outcome.inside
        channel[i] = outcome.exit_channel
        for name in arrays:
            arrays[name][i] = getattr(outcome, name)
    return SweepResult(
        names=names, params=points, status=status, inside=inside, exit_channel=channel,
        error=tuple(errors), path=np.array(paths, dtype="<U8"), horizon=float(T[-1]),
        elapsed=elapsed, **arrays,
    )

