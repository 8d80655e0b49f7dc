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
(:mod:`ctrlbounds.integrators.batch_radau`), each case with its own step
size and exit event.  Closed loops with user blocks, and every case the
batch solver could not finish, fall back to :func:`ctrlbounds.simulate`,
one by one (``result.path`` says which).

Beyond one machine.  ``executor`` takes any
:class:`concurrent.futures.Executor`; chunks of cases are submitted as
tasks, so each task still vectorizes.  A ``dask.distributed`` client (or
its ``client.get_executor()``) spreads a sweep over a cluster
(``pip install ctrlbounds[distributed]``); dask runs the chunk of a worker
that dies again elsewhere.  With process-based executors ``build`` and
``f`` must be picklable (dask uses cloudpickle, so lambdas work there;
``ProcessPoolExecutor`` needs module-level functions).

No lost work.  An interrupt (Ctrl-C) keeps the finished chunks: it raises
:class:`~ctrlbounds.sweeps.result.SweepInterrupted`, a
``KeyboardInterrupt`` whose ``.result`` is the partial
:class:`~ctrlbounds.sweeps.result.SweepResult` (or, with
``on_interrupt="return"``, returns it with a warning); an executor's
pending chunks are cancelled at once.  ``checkpoint=directory`` writes
every finished chunk to disk, and the same sweep started again runs only
the cases that are not there (``docs/sweeps.md``).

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

Keep the work of a long sweep, stop it with Ctrl-C and start it again:

>>> import tempfile
>>> store = tempfile.mkdtemp()
>>> try:
...     result = cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=8, progress=False, checkpoint=store)
... except KeyboardInterrupt as stop:  # a SweepInterrupted
...     result = stop.result  # the finished cases; run the same line again to finish
>>> again = cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=8, progress=False, checkpoint=store)
>>> bool(np.all(again.min_margin == result.min_margin)), again.partial
(True, False)
"""

from __future__ import annotations

import dataclasses
import numbers
import os
import signal
import threading
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait

import numpy as np

from .._validation import as_positive, as_time_grid, as_vector
from ..simulation.signals import Signal, as_signal
from ..simulation.options import SimulationOptions
from ..simulation.simulate import DEFAULTS, initial_output, initial_states, simulate
from ..simulation.verdict import check_initial
from .batch_loop import SOLVERS, batchable, group_key, outcome_of, run_group
from .checkpoint import Checkpoint, fingerprint
from .hypotheses import HypothesisChecks, check_cases
from .result import SweepInterrupted, SweepResult
from ..families.space import as_space, sample_space

__all__ = ["sweep"]

#: The :func:`scipy.integrate.solve_ivp` methods; ``SOLVERS`` of them have batch solvers.
SOLVE_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

#: Cases per task when an executor is given (each task vectorizes its chunk).
DEFAULT_CHUNK = 128

#: Cases per chunk in this process with a checkpoint (without one: all in one chunk;
#: each chunk costs the slow tail of its cases again, see docs/sweeps.md).
CHECKPOINT_CHUNK = 1024

#: The choices of ``sweep(on_interrupt=...)``.
ON_INTERRUPT = ("raise", "return")

#: Seconds between two looks at the interrupt flag while waiting for an executor.
_POLL = 0.2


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

    Returns one ``(outcome, error, path)`` per case, or with
    ``options.hypotheses`` (True or ``"lmi"``) ``(outcome, error, path, checks)`` with the
    case's hypothesis checks (:mod:`.hypotheses`).  A case whose build or
    simulation raises keeps its error text; the others are unaffected.
    A :class:`_MissingParameterError` aborts (it concerns every case).
    """
    out = [None] * len(rows)
    blocks = [None] * len(rows)
    groups = {}
    for i, params in enumerate(rows):
        try:
            clsys, x0, y0 = _build_case(build, params, options.xi0)
            check_initial(clsys.spec.transform, y0, T[0])
        except _MissingParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - reported per case
            out[i] = (None, _describe(exc), "none")
            continue
        spec = clsys.spec
        if spec.fusable:
            blocks[i] = (spec.model, spec.law, spec.transform)
        if batchable(spec) and options.solver.method in SOLVERS and options.noise is None:
            groups.setdefault(group_key(spec), []).append((i, clsys, x0))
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


def _build_case(build, params, xi0=None):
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
        return [(None, _describe(exc), "none")] * len(members)
    # A case the batch integrator could not finish is simulated on its own.
    return [_simulate_one(clsys, x0, T, f, options) if isinstance(outcome, str)
            else (outcome, None, "batch")
            for (_, clsys, x0), outcome in zip(members, outcomes)]


def _simulate_one(clsys, x0, T, f, options):
    """One case by :func:`~ctrlbounds.simulate`: with the sweep's method unless it is a
    batch one (a case the batch solver could not finish goes to simulate's default)."""
    solver = options.solver
    method = None if solver.method in SOLVERS else solver.method
    try:
        response = simulate(clsys, T, f, x0, method=method, rtol=solver.rtol, atol=solver.atol,
                            on_exit="return", exit_margin=solver.exit_margin,
                            measurement_noise=options.noise)
    except Exception as exc:  # noqa: BLE001 - reported per case
        return (None, _describe(exc), "simulate")
    model = clsys.spec.model
    return (outcome_of(response, None if model is None else model.n), None, "simulate")


def _describe(exc):
    return f"{type(exc).__name__}: {exc}"


# -- the sweep -----------------------------------------------------------------------------
def _time_grid(T):
    if np.ndim(T) == 0:
        return np.linspace(0.0, as_positive("T", T), 2001)
    return as_time_grid("T", T)


def _check_options(build, executor, progress, chunk_size, method, checkpoint, on_interrupt):
    if not callable(build):
        raise TypeError(f"build must be a callable build(params) -> (closed_loop, x0), "
                        f"got {build!r}")
    if executor is not None and not isinstance(executor, Executor) and not hasattr(executor, "submit"):
        raise TypeError(f"executor must be a concurrent.futures.Executor or a "
                        f"dask.distributed Client, got {executor!r}")
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be True or False, got {progress!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool)
                                   or not isinstance(chunk_size, numbers.Integral)
                                   or chunk_size < 1):
        raise ValueError(f"chunk_size must be a positive integer or None, got {chunk_size!r}")
    if method not in SOLVE_IVP_METHODS:
        raise ValueError(f"unknown method {method!r}; use one of {SOLVE_IVP_METHODS} "
                         f"(batch solvers: {tuple(SOLVERS)})")
    if checkpoint is not None and not isinstance(checkpoint, (str, os.PathLike)):
        raise TypeError(f"checkpoint must be a path (str or os.PathLike) or None, "
                        f"got {checkpoint!r}")
    if on_interrupt not in ON_INTERRUPT:
        raise ValueError(f"on_interrupt must be one of {ON_INTERRUPT}, got {on_interrupt!r}")


@dataclasses.dataclass(frozen=True)
class _SweepOptions:
    """What every chunk needs besides its cases: the solver's options and the checks."""

    solver: SimulationOptions
    hypotheses: object = False  # False, True or "lmi"
    noise: object = None  # the measurement noise, a Signal, or None
    xi0: object = None  # the controllers' initial state, or None (zero)


def _sweep_options(method, rtol, atol, exit_margin, hypotheses, noise=None, xi0=None):
    """Validated options: the solver's by :class:`~ctrlbounds.SimulationOptions`."""
    if hypotheses not in (False, True, "lmi"):
        raise ValueError(f"hypotheses must be False, True or 'lmi', got {hypotheses!r}")
    if noise is not None and not isinstance(noise, Signal):
        raise TypeError("measurement_noise must be None or a cb.Signal of the size of y, "
                        f"got {type(noise).__name__}")
    solver = DEFAULTS.replace(method=method, rtol=rtol, atol=atol, exit_margin=exit_margin)
    return _SweepOptions(solver=solver, hypotheses=hypotheses, noise=noise,
                         xi0=None if xi0 is None else as_vector("xi0", xi0))


def _case_rows(points, names):
    count = len(points[names[0]])
    return [{name: _scalar(points[name][i]) for name in names} for i in range(count)]


def _scalar(value):
    return value.item() if isinstance(value, np.generic) else value


def _progress_bar(total, done, enabled):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc="sweep", unit="case")


def _chunk_size(chunk_size, executor, checkpoint, count):
    """Cases per chunk: the user's, else by where the sweep runs (see ``sweep``)."""
    if chunk_size is not None:
        return int(chunk_size)
    if executor is not None:
        return DEFAULT_CHUNK
    if checkpoint is not None:
        return CHECKPOINT_CHUNK
    return max(count, 1)


def sweep(build, space, T, f=None, *, n=1000, sampler="sobol", seed=0, executor=None,
          progress=True, corners=False, chunk_size=None, rtol=None, atol=None,
          exit_margin=None, method="Radau", checkpoint=None, on_interrupt="raise",
          hypotheses=False, measurement_noise=None, xi0=None):
    """Simulate a family of closed loops over a parameter space.

    Parameters
    ----------
    build : callable
        ``build(params) -> (closed_loop, x0)``: one case from a dict of
        parameters (a closed loop from :func:`~ctrlbounds.closed_loop` and
        its initial state, as for :func:`~ctrlbounds.simulate`).
    space : mapping
        ``name -> (low, high)`` for an interval, or a list of values; see
        :func:`~ctrlbounds.families.space.as_space`.
    T : float or array_like
        Horizon (output times ``linspace(0, T, 2001)``) or the output times.
    f : None, callable, array_like or Signal, optional
        The disturbance, shared by all cases (as in ``cb.simulate``).
    n : int, optional
        Number of sampled cases (default 1000), ``>= 1``.
    sampler : {"sobol", "lhs", "random", "grid"}, optional
        How the space is sampled (:func:`~ctrlbounds.families.space.sample_space`).
    seed : int or None, optional
        Seed of the sampler (default 0: reproducible).
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Runs chunks of cases as tasks (a ``ThreadPoolExecutor``, a
        ``ProcessPoolExecutor``, a dask ``Client`` or its
        ``client.get_executor()``).  Default: in this process.
    progress : bool, optional
        Show a tqdm progress bar (default True).
    corners : bool, optional
        Add the corners of the box (default False).
    chunk_size : int, optional
        Cases per chunk (the unit of vectorization, of an interrupt's loss
        and of the checkpoint).  Default: 128 with an executor; in this
        process all cases in one chunk (the fastest), or 1024 with a
        checkpoint.
    rtol, atol, exit_margin : float, optional
        As in :func:`~ctrlbounds.simulate` (defaults ``1e-8``, ``1e-10``,
        ``1e-14``).
    method : str, optional
        A :func:`scipy.integrate.solve_ivp` method name, as in
        :func:`~ctrlbounds.simulate`.  ``"Radau"`` (default; the 7-stage
        Radau IIA method, stiff) and ``"RK45"`` (Dormand-Prince, explicit:
        only for non-stiff loops) run stackable cases together in the batch
        solvers; any other method runs every case through
        :func:`~ctrlbounds.simulate` with that method.
    checkpoint : str or os.PathLike, optional
        A directory that keeps every finished chunk (created if needed).
        The same sweep started again with the same directory runs only
        the cases not in it; a directory of another sweep is refused.
    on_interrupt : {"raise", "return"}, optional
        On an interrupt (Ctrl-C, a ``KeyboardInterrupt`` in a chunk):
        ``"raise"`` (default) raises :class:`SweepInterrupted`, whose
        ``.result`` has the finished cases; ``"return"`` returns that
        partial result with a warning.
    measurement_noise : Signal, optional
        Sensor noise of the size of ``y``, shared by all cases, as in
        :func:`~ctrlbounds.simulate`; such cases run one by one through
        :func:`~ctrlbounds.simulate` (``path == "simulate"``).
    xi0 : array_like, optional
        The controllers' initial state (every case; default zero), as in
        :func:`~ctrlbounds.simulate`.
    hypotheses : {False, True, "lmi"}, optional
        Check for every case the hypotheses of the theorem its controller
        comes from (:mod:`ctrlbounds.sweeps.hypotheses`: zero dynamics,
        ``L B``, the law's Hurwitz conditions, the sector bound on the
        visited region, ...); ``"lmi"`` adds the pointwise LMI (one SDP per
        case).  ``to_pandas()`` then has a column per hypothesis and
        ``explain()`` tabulates them against the verdicts.  Default False.

    Returns
    -------
    SweepResult
        Per case: the parameters, ``status``, ``inside``, ``min_margin``,
        ``max_abs_u``, ``max_abs_eps``, ``t_exit``, ``exit_channel``,
        ``error`` and ``path``; ``fraction_inside``, ``worst()``,
        ``failures()``, ``to_pandas()``, ``plot_margins(x, y)``;
        ``partial`` is True after an interrupt with ``"return"``.

    Raises
    ------
    TypeError, ValueError
        For bad arguments (an empty or inverted interval, ``n < 1``, an
        unknown sampler, a checkpoint of another sweep, ...), or when
        ``build`` needs a parameter that the space does not define (the
        message names it).  A ``build`` that raises for some cases does
        not stop the sweep: those cases get ``status == "error"`` and
        their error text.
    SweepInterrupted
        On an interrupt with ``on_interrupt="raise"`` (a
        ``KeyboardInterrupt``, so scripts still stop).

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

    An interrupt loses at most the chunks that were running: the
    executor's pending chunks are cancelled at once and running ones are
    not waited for.  A partial result leaves the unrun cases out
    (``result.missing``); its summaries are over the finished cases.  The
    checkpoint checks that it belongs to the same space, ``n``,
    ``sampler``, ``seed``, ``corners``, output times and solver options;
    it cannot check ``build`` and ``f``: pass the same ones.  See
    ``docs/sweeps.md``.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    >>> def build(p):
    ...     plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]])
    ...     return cb.closed_loop(plant, phi, cb.state_feedback([[p["a"]]], [[1.0]], [[1.0]], 2.0)), [0.5]
    >>> result = cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=8, progress=False)
    >>> result.fraction_inside, len(result), result.partial
    (1.0, 8, False)
    """
    started = time.perf_counter()
    _check_options(build, executor, progress, chunk_size, method, checkpoint, on_interrupt)
    space = as_space(space)
    T = _time_grid(T)
    options = _sweep_options(method, rtol, atol, exit_margin, hypotheses, measurement_noise, xi0)
    points = sample_space(space, n, sampler=sampler, seed=seed, corners=corners)
    names = tuple(space)
    rows = _case_rows(points, names)
    out = [None] * len(rows)
    store = None
    if checkpoint is not None:
        store = Checkpoint(checkpoint, fingerprint(space, n, sampler, seed, corners, T,
                                                   options, rows, f))
        store.load(out)
    todo = [i for i, outcome in enumerate(out) if outcome is None]
    size = _chunk_size(chunk_size, executor, checkpoint, len(todo))
    chunks = [todo[k:k + size] for k in range(0, len(todo), size)]
    bar = _progress_bar(len(rows), len(rows) - len(todo), progress)
    try:
        with _InterruptFlag() as flag:
            interrupted = _dispatch(build, rows, chunks, T, f, options, _as_executor(executor),
                                    bar, _recorder(out, store), flag)
    except _MissingParameterError as exc:
        raise ValueError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    result = _collect(names, points, out, T, time.perf_counter() - started)
    if interrupted:
        return _interrupted(result, on_interrupt, checkpoint)
    return result


def _interrupted(result, on_interrupt, checkpoint):
    """Raise :class:`SweepInterrupted`, or warn and return the partial result."""
    if on_interrupt == "raise":
        raise SweepInterrupted(result, checkpoint)
    warnings.warn(f"sweep interrupted: returning the {len(result)} of {result.n_requested} "
                  "cases that finished (result.partial is True)", UserWarning, stacklevel=3)
    return result


class _InterruptFlag:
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


def _as_executor(executor):
    """A concurrent.futures executor: a dask Client gives its ``get_executor()``."""
    if executor is None or isinstance(executor, Executor):
        return executor
    get_executor = getattr(executor, "get_executor", None)
    return get_executor() if callable(get_executor) else executor


def _recorder(out, store):
    """``record(indices, outcomes)``: keep a finished chunk (and write it to `store`)."""
    def record(indices, outcomes):
        for i, outcome in zip(indices, outcomes):
            out[i] = outcome
        if store is not None:
            store.save(indices, outcomes)

    return record


def _dispatch(build, rows, chunks, T, f, options, executor, bar, record, flag):
    """Run the chunks here or on `executor`, `record` each; True if interrupted."""
    if executor is None:
        return _run_here(build, rows, chunks, T, f, options, bar, record, flag)
    return _run_on(executor, build, rows, chunks, T, f, options, bar, record, flag)


def _run_here(build, rows, chunks, T, f, options, bar, record, flag):
    """The chunks one after the other in this process; an interrupt loses the running one."""
    try:
        for indices in chunks:
            advance = _advancer(bar)
            record(indices, _run_chunk(build, [rows[i] for i in indices], T, f, options, advance))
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


def _run_on(executor, build, rows, chunks, T, f, options, bar, record, flag):
    """The chunks as tasks of `executor`; on an interrupt, cancel the rest and keep the done."""
    pending = {}
    try:
        for indices in chunks:
            future = executor.submit(_run_chunk, build, [rows[i] for i in indices], T, f, options)
            pending[_check_future(future, executor)] = indices
            flag.check()
        while pending:
            done, _ = wait(pending, timeout=_POLL, return_when=FIRST_COMPLETED)
            flag.check()
            for future in done:
                indices = pending.pop(future)
                record(indices, future.result())
                if bar is not None:
                    bar.update(len(indices))
    except KeyboardInterrupt:
        _cancel(pending)
        _harvest(pending, record)
        return True
    except BaseException:
        _cancel(pending)
        raise
    return False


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
            record(indices, future.result())


def _collect(names, points, out, T, elapsed):
    """The :class:`SweepResult` of the finished cases (``None`` in `out`: not run)."""
    done = np.array([i for i, triple in enumerate(out) if triple is not None], dtype=int)
    outcomes = [out[i] for i in done]
    count = len(outcomes)
    arrays = {name: np.full(count, np.nan) for name in ("min_margin", "max_abs_u",
                                                          "max_abs_eps", "t_exit",
                                                          "max_abs_x")}
    inside = np.zeros(count, dtype=bool)
    channel = np.full(count, -1)
    status = np.empty(count, dtype="<U6")
    errors, paths = [], []
    checks = None
    if outcomes and all(len(entry) == 4 for entry in outcomes):
        records = [entry[3] for entry in outcomes]
        seconds = sum(r.get("seconds", 0.0) for r in records if r is not None)
        checks = HypothesisChecks.from_records(
            records, seconds, any(r is not None and r.get("lmi") is not None for r in records))
    for i, (outcome, error, path, *_) in enumerate(outcomes):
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
        names=names, params={name: points[name][done] for name in names}, status=status,
        inside=inside, exit_channel=channel, error=tuple(errors),
        path=np.array(paths, dtype="<U8"), horizon=float(T[-1]), elapsed=elapsed,
        index=done, n_requested=len(out), hypotheses=checks, **arrays,
    )
