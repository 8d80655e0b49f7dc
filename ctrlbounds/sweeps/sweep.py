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

Bounded memory.  Cases run in chunks (:mod:`.budget`): 1024 cases, fewer
when the dense output of a chunk would not fit ``memory`` (default 256 MB);
each case keeps only its scalars (:mod:`.table`), and trajectories only
for the cases ``keep`` asks for (:mod:`.trajectories`).

Beyond one machine.  ``executor`` takes any
:class:`concurrent.futures.Executor`; chunks of cases are submitted as
tasks, so each task still vectorizes, as workers free up (two pending per
worker), and ``build``, the points, ``f`` and the options go to each
worker once, not with every task (:mod:`.executors`).  A
``dask.distributed`` client (or its ``client.get_executor()``) spreads a
sweep over a cluster (``pip install ctrlbounds[distributed]``); dask runs
the chunk of a worker that dies again elsewhere.  With process-based
executors ``build`` and ``f`` must be picklable by cloudpickle (installed
with dask; lambdas work) or, without it, by pickle (module-level
functions).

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
import time
import warnings
from concurrent.futures import Executor

import numpy as np

from .._validation import as_positive, as_time_grid, as_vector
from ..simulation.options import SimulationOptions
from ..simulation.signals import Signal
from ..simulation.simulate import DEFAULTS
from .batch_loop import SOLVERS
from .budget import DEFAULT_MEMORY, as_memory, chunk_for
from .checkpoint import Checkpoint, fingerprint
from .chunk import _MissingParameterError, build_case, rows_of
from .executors import InterruptFlag, Payload, run_here, run_on
from .result import SweepInterrupted
from .table import OutcomeTable
from .trajectories import as_keep, kept_positions, simulate_kept
from ..families.space import as_space, sample_space

__all__ = ["sweep"]

#: The :func:`scipy.integrate.solve_ivp` methods; ``SOLVERS`` of them have batch solvers.
SOLVE_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

#: The choices of ``sweep(on_interrupt=...)``.
ON_INTERRUPT = ("raise", "return")

#: Built cases the memory budget's probe tries before it takes one state per case.
_PROBES = 8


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


def _memory(memory, chunk_size):
    """The memory budget in bytes (None: the default), given alone or not at all."""
    if memory is None:
        return DEFAULT_MEMORY
    if chunk_size is not None:
        raise TypeError(f"give chunk_size={chunk_size!r} or memory={memory!r}, not both: "
                        "both set the cases per chunk")
    return as_memory(memory)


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


def _progress_bar(total, done, enabled):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc="sweep", unit="case")


def sweep(build, space, T, f=None, *, n=1000, sampler="sobol", seed=0, executor=None,
          progress=True, corners=False, chunk_size=None, rtol=None, atol=None,
          exit_margin=None, method="Radau", checkpoint=None, on_interrupt="raise",
          hypotheses=False, measurement_noise=None, xi0=None, memory=None, keep=None):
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
        Cases per chunk (the unit of vectorization, of an interrupt's loss,
        of an executor's task and of the checkpoint).  Default: 1024 (within
        3 % of one chunk of all cases, ``docs/sweeps.md``), fewer when
        `memory` asks for it.
    memory : int or str, optional
        Memory budget of a chunk's integration, in bytes or as ``"256MB"``,
        ``"2GiB"``, ...; default 256 MB.  The chunk size is the largest
        (up to 1024) whose estimated peak, ``2 * 8 * states * output times``
        plus 32 KiB per case (:func:`~ctrlbounds.sweeps.budget.case_bytes`,
        states of the first case that builds), fits.  Not with
        `chunk_size`.  In an executor, per task.
    keep : None, int, sequence of int or "all", optional
        Whose trajectories to keep: none (default, or 0), the worst ``k``
        by ``min_margin``, the cases at these positions, or all of them
        (with a warning giving their size).  After the sweep each is
        simulated again by :func:`~ctrlbounds.simulate` with the sweep's
        options; ``result.trajectories[i]`` (and ``result.case(j).trajectory``)
        is its :class:`~ctrlbounds.CorridorResponse`.  Not after an interrupt.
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
        ``partial`` is True after an interrupt with ``"return"``;
        ``trajectories``: the responses of the cases `keep` asked for.

    Raises
    ------
    TypeError, ValueError
        For bad arguments (an empty or inverted interval, ``n < 1``, an
        unknown sampler, a checkpoint of another sweep, a `memory` too
        small for one case (the message gives what one case needs), `keep`
        positions outside the sweep, ...), or when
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

    The trajectory of the worst case, in a memory budget:

    >>> result = cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=8, progress=False, keep=1,
    ...                   memory="64MB")
    >>> worst = result.worst()
    >>> list(result.trajectories) == [worst.index], float(worst.trajectory.t[-1])
    (True, 2.0)
    """
    started = time.perf_counter()
    _check_options(build, executor, progress, chunk_size, method, checkpoint, on_interrupt)
    memory = _memory(memory, chunk_size)
    space = as_space(space)
    T = _time_grid(T)
    options = _sweep_options(method, rtol, atol, exit_margin, hypotheses, measurement_noise, xi0)
    points = sample_space(space, n, sampler=sampler, seed=seed, corners=corners)
    names = tuple(space)
    payload = Payload(build, names, points, T, f, options)
    table = OutcomeTable(len(points[names[0]]))
    keep = as_keep(keep, table.count)
    store = None
    if checkpoint is not None:
        store = Checkpoint(checkpoint, fingerprint(space, n, sampler, seed, corners, T,
                                                   options, points, f))
        store.load(table)
    todo = table.todo()
    try:
        size = _chunk_size(chunk_size, memory, payload, todo)
        chunks = [todo[k:k + size] for k in range(0, todo.size, size)]
        interrupted = _run(payload, chunks, executor, table, store, progress)
    except _MissingParameterError as exc:
        raise ValueError(str(exc)) from None
    result = table.result(names, points, T[-1], time.perf_counter() - started)
    if interrupted:
        return _interrupted(result, on_interrupt, checkpoint)
    if keep is None:
        return result
    kept = simulate_kept(build, points, names, kept_positions(keep, result), T, f, options,
                         every=isinstance(keep, str))
    return dataclasses.replace(result, trajectories=kept,
                               elapsed=time.perf_counter() - started)


def _run(payload, chunks, executor, table, store, progress):
    """Run the chunks here or on `executor`, recording each; True if interrupted."""
    def record(indices, entries):
        table.record(indices, entries)
        if store is not None:
            store.save(indices, entries)

    bar = _progress_bar(table.count, table.count - sum(map(len, chunks)), progress)
    try:
        with InterruptFlag() as flag:
            if executor is None:
                return run_here(payload, chunks, record, bar, flag)
            return run_on(executor, payload, chunks, record, bar, flag)
    finally:
        if bar is not None:
            bar.close()


def _chunk_size(chunk_size, memory, payload, todo):
    """Cases per chunk: the user's, else :func:`~.budget.chunk_for` the memory budget.

    The states per case are those of the first case that builds (of the
    first :data:`_PROBES` to run; one state if none does).
    """
    if chunk_size is not None:
        return int(chunk_size)
    if todo.size == 0:
        return 1
    states = 1
    for params in rows_of(payload.points, payload.names, todo[:_PROBES]):
        try:
            _, x0, _ = build_case(payload.build, params, payload.options.xi0)
        except _MissingParameterError:
            raise
        except Exception:  # noqa: BLE001 - this case is an error case of the sweep
            continue
        states = int(np.size(x0))
        break
    return chunk_for(memory, states, payload.T.size)


def _interrupted(result, on_interrupt, checkpoint):
    """Raise :class:`SweepInterrupted`, or warn and return the partial result."""
    if on_interrupt == "raise":
        raise SweepInterrupted(result, checkpoint)
    warnings.warn(f"sweep interrupted: returning the {len(result)} of {result.n_requested} "
                  "cases that finished (result.partial is True)", UserWarning, stacklevel=3)
    return result
