"""What the engine needs of a plant or a controller, read from python-control systems.

:func:`closed_loop <ctrlbounds.closed_loop>` accepts ctrlbounds' own blocks
and any python-control system the user made (``ct.nlsys``, ``ct.ss``,
``ct.tf``, ``ct.interconnect``).  This module reads such a system once, at
construction, into what the eps-coordinate engine (:mod:`.loop`) calls:

- :class:`PlantDynamics`: ``x' = F(t, x, u, f)``, ``y = h(t, x)`` and the
  plant's other outputs, with the output classified as *linear*
  (``y = C x``: found from the matrices, by probing the output function, or
  declared by the user) or *nonlinear*; a plant whose output ``y`` depends
  on ``u`` directly (relative degree 0) is refused here;
- :class:`ControllerDynamics`: ``xi' = Fc(t, xi, v)``, ``u = Hc(t, xi, v)``
  with ``v`` the controller's inputs (plant outputs by label, ``eps[k]``).

Linear systems (``ct.ss``, ``ct.tf``, and user systems whose matrices are
recovered exactly) become a :class:`~ctrlbounds.models.plant.PlantModel` or
a :class:`~ctrlbounds.models.law.LinearLaw`, the data of the matrix fast
path (the matrix form of :class:`~ctrlbounds.engine.loop.EpsLoop`) and of the batched sweeps.
Everything else is called directly (its ``updfcn``/``outfcn`` with its
``params``), never through ``ct.input_output_response``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Callable, Optional

import control as ct
import numpy as np

from ..models.law import LinearLaw
from ..models.plant import PlantModel

__all__ = [
    "BlockError",
    "PlantDynamics",
    "ControllerDynamics",
    "plant_dynamics",
    "controller_dynamics",
    "labels_of",
]

#: Times, states and inputs at which user functions are probed (fixed seed: reproducible).
_PROBE_SEED = 20261215

#: Relative agreement at which a probed output counts as linear in the state.
_LINEAR_RTOL = 1e-12


class BlockError(ValueError):
    """A user block's function raised or returned a bad value.

    It raised, or returned a value of the wrong shape or a non-finite one.

    The message names the block, the function, the time and the state.

    Examples
    --------
    A user controller that returns NaN is named in the error:

    >>> plant = ct.nlsys(lambda t, x, u, p: [u[0]], lambda t, x, u, p: [x[0]], states=1,
    ...                  inputs=["u[0]"], outputs=["y[0]"], name="plant")
    >>> bad = ct.nlsys(None, lambda t, x, u, p: [-u[0] if t < 0.5 else np.nan],
    ...                inputs=["eps[0]"], outputs=["u[0]"], name="bad")
    >>> clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), bad)
    >>> cb.simulate(clsys, 1.0, x0=[0.0])
    Traceback (most recent call last):
        ...
    ctrlbounds.engine.systems.BlockError: the output u of the controller 'bad' returned a non-finite value [nan] at t=..., state []
    """


def labels_of(prefix, labels):
    """Positions of the labels ``prefix[0]``, ``prefix[1]``, ... in `labels`, in index order."""
    found = {}
    for position, label in enumerate(labels):
        if label.startswith(prefix + "[") and label.endswith("]"):
            index = label[len(prefix) + 1:-1]
            if index.isdigit():
                found[int(index)] = position
    if sorted(found) != list(range(len(found))):
        missing = sorted(set(range(max(found) + 1)) - set(found))
        raise ValueError(
            f"the signals {prefix}[k] must be numbered from 0 without gaps; "
            f"{[f'{prefix}[{k}]' for k in missing]} are missing from {list(labels)}"
        )
    return np.array([found[k] for k in range(len(found))], dtype=int)


def _vector(values):
    return ", ".join(f"{float(v):.6g}" for v in np.ravel(values)[:8]) + (
        ", ..." if np.size(values) > 8 else "")


def _as_iosystem(system, role, discrete=False):
    """A ``NonlinearIOSystem`` (``ct.tf`` becomes ``ct.ss``); clear errors otherwise.

    With `discrete`, a discrete-time system (numeric ``dt``) is accepted:
    a sampled controller (:mod:`.sampled`).
    """
    if isinstance(system, ct.TransferFunction):
        system = ct.ss(system)
    if not isinstance(system, ct.NonlinearIOSystem):
        raise TypeError(
            f"the {role} must be a python-control IO system (ct.nlsys, ct.ss, ct.tf or "
            f"ct.interconnect), got {type(system).__name__}"
        )
    if not discrete and not ct.isctime(system, strict=False):
        raise ValueError(
            f"the {role} {system.name!r} is a discrete-time system (dt={system.dt}); "
            "ctrlbounds simulates continuous-time closed loops only"
        )
    return system


def _state_output(t, x, u, params):
    """python-control's output of a ``ct.nlsys`` without ``outfcn``: the state."""
    return np.array(x, dtype=float)


def _caller(system, params, role):
    """``(rhs, out, args, bind)``: `system`'s functions, called as ``rhs(t, x, inputs, *args)``.

    A plain ``ct.nlsys`` gives its own ``updfcn``/``outfcn`` with ``args =
    (params,)``, the merged parameters (no copy and no wrapper per call), and
    ``bind = None``; an interconnected system its ``_rhs`` and ``_out`` after
    one ``_update_params`` (python-control's own fast path, the one
    ``input_output_response`` uses), with ``args = ()``.  Those parameters
    are state of the subsystems, which any other run (``input_output_response``,
    ``cb.simulate(..., params=...)``) overwrites: ``bind()`` sets them again
    and is called before every run (:meth:`ClosedLoopSpec.loop`).
    """
    if params is not None and not isinstance(params, Mapping):
        raise TypeError(f"params must be a dict of parameter names to values (python-control's "
                        f"params), got {type(params).__name__} {params!r}")
    merged = dict(system.params)
    merged.update(params or {})
    if type(system) is ct.NonlinearIOSystem:
        return system.updfcn, system.outfcn or _state_output, (merged,), None

    def bind():
        system._update_params(merged)

    bind()
    return system._rhs, system._out, (), bind


def _guarded(func, args, role, name, what, size):
    """``call(t, x, inputs)``: ``func(t, x, inputs, *args)`` as a float ``(size,)`` array.

    Anything else (an exception, a wrong size, complex values) is a
    :class:`BlockError` naming the block, the time and the state.
    """

    ndarray, float64, shape, array = np.ndarray, np.dtype(float), (size,), np.array

    def call(t, x, inputs):
        try:
            value = func(t, x, inputs, *args)
        except BlockError:
            raise
        except Exception as exc:  # noqa: BLE001 - re-raised with the block, time and state
            raise BlockError(
                f"the {what} of the {role} {name!r} raised {type(exc).__name__}: {exc} "
                f"(at t={t:.9g}, state [{_vector(x)}], inputs [{_vector(inputs)}])"
            ) from exc
        cls = value.__class__
        if cls is ndarray:
            if value.shape == shape and value.dtype == float64:
                return value
        elif cls is list and len(value) == size:  # the common [a, b] of user functions
            try:
                converted = array(value, dtype=float64)
            except (TypeError, ValueError):  # complex or ragged: the checks below say so
                converted = None
            if converted is not None and converted.shape == shape:
                return converted
        value = np.asarray(value)
        if value.dtype.kind not in "fiub" or value.size != size:
            raise BlockError(
                f"the {what} of the {role} {name!r} must return {size} real value(s), got "
                f"{value.size} of dtype {value.dtype} (shape {value.shape}) at t={t:.9g}, "
                f"state [{_vector(x)}]"
            )
        return value.reshape(size).astype(float, copy=False)

    return call


def _nonfinite(role, name, what, t, x, value):
    return BlockError(
        f"the {what} of the {role} {name!r} returned a non-finite value [{_vector(value)}] "
        f"at t={t:.9g}, state [{_vector(x)}]"
    )


# -- plants --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PlantDynamics:
    """A plant as the engine calls it: ``x' = F(t, x, u, f)``, ``y = h(t, x)``.

    Attributes
    ----------
    system : NonlinearIOSystem
        The plant as given.
    n, m, l, v : int
        States, inputs ``u``, disturbances ``f``, outputs ``y``.
    model : PlantModel or None
        The plant's matrices when it is linear or one of ctrlbounds' plants
        (then the matrix fast path applies).
    C : (v, n) ndarray or None
        ``y = C x`` when the output is linear in the state; None for a
        nonlinear output ``y = h(t, x)``.
    update : callable
        ``update(t, x, inputs) -> (n,)`` on the system's own input vector
        (checked: a bad value is a :class:`BlockError`).
    pack : callable
        ``pack(u, f)``: the system's input vector.
    outputs : callable
        ``outputs(t, x, f) -> (noutputs,)``: every output of the plant (``u``
        does not enter any output the engine reads).
    y_index : ndarray
        Positions of ``y[k]`` among the plant's outputs.
    output_labels : tuple of str
    output_matrix : (noutputs, n) ndarray
        Row ``j`` is ``c`` where output ``j`` equals ``c x`` (found by
        probing), NaN where output ``j`` is not linear in the state.
    feedthrough : (noutputs,) ndarray
        The first input each output depends on directly, -1 for none.
    u_positions, f_positions : ndarray
        Positions of ``u[i]`` and ``f[j]`` in the system's input vector
        (what :attr:`pack` does).
    bind : callable or None
        Sets the parameters of an interconnected system's subsystems again
        (python-control keeps them as state); None for a plain ``ct.nlsys``.
    """

    system: Any
    n: int
    m: int
    l: int  # noqa: E741 - the paper's name for the disturbance size
    v: int
    model: Optional[PlantModel]
    C: Optional[np.ndarray]
    update: Callable
    pack: Callable
    outputs: Callable
    y_index: np.ndarray
    output_labels: tuple
    output_matrix: np.ndarray = None
    feedthrough: np.ndarray = None
    u_positions: np.ndarray = None
    f_positions: np.ndarray = None
    bind: Callable = None

    def rhs(self, t, x, u, f):
        """``x' = F(t, x, u, f)``, shape ``(n,)``: :attr:`update` on ``pack(u, f)``."""
        return self.update(t, x, self.pack(u, f))

    @property
    def linear_output(self):
        """True when ``y = C x`` (the exact eps-coordinates apply)."""
        return self.C is not None

    def output(self, t, x):
        """``y = h(t, x)``, shape ``(v,)``."""
        return self.outputs(t, x, np.zeros(self.l))[self.y_index]


def _input_positions(system, role):
    u_pos = labels_of("u", system.input_labels)
    f_pos = labels_of("f", system.input_labels)
    known = set(u_pos.tolist()) | set(f_pos.tolist())
    others = [lab for i, lab in enumerate(system.input_labels) if i not in known]
    if others:
        raise ValueError(
            f"the {role} {system.name!r} has inputs {others} that are neither controls "
            "u[i] nor disturbances f[j]; name its inputs u[0], u[1], ... and f[0], ..."
        )
    return u_pos, f_pos


def _packer(u_pos, f_pos):
    """``pack(u, f)``: the system's input vector from ``u`` and ``f``."""
    m, size = u_pos.size, u_pos.size + f_pos.size
    if np.array_equal(np.concatenate([u_pos, f_pos]), np.arange(size)):
        concatenate = np.concatenate
        return lambda u, f: concatenate((u, f)) if f.size else u
    def pack(u, f):
        vec = np.empty(size)
        vec[u_pos] = u[:m]
        vec[f_pos] = f
        return vec
    return pack


def _statespace_model(system, u_pos, f_pos, y_pos):
    """``PlantModel`` of a ``ct.ss`` plant; refuses direct feedthrough into ``y``."""
    A, B, C, D = (np.asarray(M, dtype=float) for M in (system.A, system.B, system.C, system.D))
    Dy = D[y_pos]
    for kind, pos in (("u", u_pos), ("f", f_pos)):
        if pos.size and np.any(Dy[:, pos] != 0):
            raise ValueError(
                f"the plant {system.name!r} has direct feedthrough from {kind} to y "
                f"(D[y, {kind}] = {Dy[:, pos].tolist()}): its relative degree is 0, which "
                "Theorems 2-4 exclude; the output y must depend on the state only"
            )
    return PlantModel(A, B[:, u_pos], C[y_pos], B[:, f_pos] if f_pos.size else None)


def _probe_points(n, count, rng):
    scales = np.array([1.0, 10.0, 0.1, 100.0, 3.0])[:count]
    return [rng.normal(size=n) * s for s in scales]


def _probe_value(out, t, x, inputs):
    """``out(t, x, inputs)``, or the BlockError where the user function raised (outside its domain).

    A wrong size or dtype (a :class:`BlockError` without a cause) is not a
    matter of the probe point and propagates.
    """
    try:
        with np.errstate(all="ignore"):  # sqrt/log of a probe state: NaN, not a warning
            return out(t, x, inputs)
    except BlockError as exc:
        if exc.__cause__ is None:
            raise
        return exc


def probe_outputs(out, n, ninputs, rng, size):
    """Classify every output of ``out(t, x, inputs)`` by probing it at random points.

    Returns ``(C, feedthrough)``: ``C`` is ``(size, n)`` with row ``j``
    the exact ``c`` where output ``j`` equals ``c x`` at every probe (times
    0, 0.731, 12.5 and states of scales 0.1 to 100, to 1e-12 relative) and
    NaN where it is not linear in the state; ``feedthrough[j]`` is the first
    input that output ``j`` depends on directly, or -1.  An output function
    defined on part of the state space only (``math.sqrt`` of a level) is
    probed where it is defined: a probe state where it raises is replaced
    by its absolute value, and outputs that raise or are not finite at a
    probe are not linear (``C x`` is finite everywhere).
    """
    def value(t, x, inputs):
        got = _probe_value(out, t, x, inputs)
        return np.full(size, np.nan) if isinstance(got, BlockError) else got

    t_probe = [0.0, 0.731, 12.5]
    zero_in = np.zeros(ninputs)
    x_probe = _probe_points(n, 3, rng)
    base0 = value(0.0, np.zeros(n), zero_in)
    feedthrough = np.full(size, -1)
    failure, probed = None, 0
    for t, x in zip(t_probe, x_probe):
        base = _probe_value(out, t, x, zero_in)
        if isinstance(base, BlockError):  # outside the function's domain: the positive orthant
            x = np.abs(x)
            base = _probe_value(out, t, x, zero_in)
        if isinstance(base, BlockError):
            failure = base
            continue
        probed += 1
        for j in range(ninputs):
            bumped = zero_in.copy()
            bumped[j] = 1.0 + abs(float(rng.normal()))
            moved = np.abs(value(t, x, bumped) - base) > 1e-12 * (1.0 + np.abs(base))
            feedthrough[moved & (feedthrough < 0)] = j
    if not probed:  # feedthrough unknown: the function is defined nowhere it was probed
        raise BlockError(
            f"{failure}; closed_loop evaluates the output function at random states (and their "
            "absolute values) to find whether y is linear in x and whether it depends directly "
            "on u: make it defined for every state (e.g. clip the state to its domain)"
        ) from failure.__cause__
    C = np.column_stack([value(0.0, e, zero_in) for e in np.eye(n)]) if n else np.zeros((size, 0))
    linear = base0 == 0
    for t, x in zip(t_probe, _probe_points(n, 5, rng)[1:] + x_probe[:1]):
        y = value(t, x, zero_in)
        scale = np.abs(C) @ np.abs(x) + np.abs(y)
        with np.errstate(all="ignore"):
            linear &= np.abs(y - C @ x) <= _LINEAR_RTOL * np.maximum(scale, 1e-300)
    C[~linear] = np.nan
    return C, feedthrough


def _output_structure(system, outf):
    """``(C, feedthrough)`` of :func:`probe_outputs`, or as the block declares it.

    A ctrlbounds plant declares what its output function computes
    (:class:`~ctrlbounds.blocks.plants.OutputStructure`); the declaration
    is used while the system still has that function (a ``copy()`` or a
    relabelled system keeps it, since the outputs keep their positions).
    Any other system is probed.
    """
    declared = getattr(system, "output_structure", None)
    if declared is not None and getattr(system, "outfcn", None) is declared.function \
            and declared.matrix.shape == (system.noutputs, system.nstates):
        return declared.matrix.copy(), declared.feedthrough.copy()
    return probe_outputs(outf, system.nstates, system.ninputs,
                         np.random.default_rng(_PROBE_SEED), system.noutputs)


def _declared_output(output, v, n, name):
    if output is None or (isinstance(output, str) and output == "nonlinear"):
        return output
    if isinstance(output, str):
        raise ValueError(f"output must be None, 'nonlinear' or a ({v}, {n}) matrix C, got {output!r}")
    C = np.asarray(output, dtype=float)
    if C.ndim == 1 and v == 1:
        C = C.reshape(1, -1)
    if C.shape != (v, n) or not np.all(np.isfinite(C)):
        raise ValueError(
            f"output of the plant {name!r} must be a finite ({v}, {n}) matrix C with y = C x, "
            f"got shape {C.shape}"
        )
    return C


def plant_dynamics(plant, *, params=None, output=None):
    """Read a plant into a :class:`PlantDynamics`.

    Parameters
    ----------
    plant : IO system
        A ctrlbounds plant (with ``.model``), ``ct.ss``/``ct.tf``, or any
        ``ct.NonlinearIOSystem`` (interconnected ones too) with inputs
        ``u[i]`` (and ``f[j]``) and outputs ``y[k]`` (and others).
    params : dict, optional
        Parameters passed to the plant's functions (python-control's
        ``params``), over the system's own.
    output : None, "nonlinear" or (v, n) array_like, optional
        How ``y`` depends on the state: detected when None (from the
        matrices, or by probing the output function at random states,
        inputs and times: linear if ``h(t, x) = C x`` to 1e-12), forced
        nonlinear, or declared ``y = C x`` (checked on the same probes).

    Raises
    ------
    ValueError
        For a plant without outputs ``y[k]``, with inputs other than
        ``u[i]``/``f[j]``, or whose ``y`` depends directly on ``u`` (relative
        degree 0), or a declared ``C`` the output function contradicts.
    """
    model = getattr(plant, "model", None)
    system = _as_iosystem(plant, "plant")
    name = system.name
    u_pos, f_pos = _input_positions(system, "plant")
    y_pos = labels_of("y", system.output_labels)
    if y_pos.size == 0:
        raise ValueError(
            f"the plant {name!r} has no outputs y[k] (its outputs are "
            f"{list(system.output_labels)}); name the constrained outputs y[0], y[1], ..."
        )
    n, m, l, v = system.nstates, u_pos.size, f_pos.size, y_pos.size
    if m == 0:
        raise ValueError(f"the plant {name!r} has no control inputs u[i] "
                         f"(its inputs are {list(system.input_labels)})")
    declared = _declared_output(output, v, n, name)
    if model is None and isinstance(system, ct.StateSpace):
        model = _statespace_model(system, u_pos, f_pos, y_pos)
    pack = _packer(u_pos, f_pos)
    raw_rhs, raw_out, args, bind = _caller(system, params, "plant")
    upd = _guarded(raw_rhs, args, "plant", name, "update function", n)
    outf = _guarded(raw_out, args, "plant", name, "output function", system.noutputs)
    output_matrix, feedthrough = _output_structure(system, outf)
    fed = feedthrough[y_pos]
    if np.any(fed >= 0):
        raise ValueError(
            f"the output y of the plant {name!r} depends directly on its input "
            f"{system.input_labels[int(fed[fed >= 0][0])]!r} (direct feedthrough: relative "
            "degree 0, which Theorems 2-4 exclude); the output y must depend on the state only"
        )
    C = _output_matrix(declared, output_matrix[y_pos], name)
    if C is not None and np.linalg.matrix_rank(C) < v:
        raise ValueError(f"the output matrix C of the plant {name!r} must have full row rank {v}, "
                         f"got rank {np.linalg.matrix_rank(C)}")
    if model is not None and (C is None or not np.allclose(C, model.L, rtol=1e-12, atol=0)):
        model = None  # the matrices do not describe what the functions compute

    zeros_u = np.zeros(m)

    def outputs(t, x, f):
        return outf(t, x, pack(zeros_u, f))

    return PlantDynamics(system=system, n=n, m=m, l=l, v=v, model=model, C=C,
                         update=upd, pack=pack,
                         outputs=outputs, y_index=y_pos,
                         output_labels=tuple(system.output_labels),
                         output_matrix=output_matrix, feedthrough=feedthrough,
                         u_positions=u_pos, f_positions=f_pos, bind=bind)


def _output_matrix(declared, probed, name):
    """``C`` of ``y = C x`` from the declaration and the probes, or None (nonlinear output)."""
    linear = not np.any(np.isnan(probed))
    if isinstance(declared, str):  # "nonlinear"
        return None
    if declared is None:
        return probed.copy() if linear else None
    if not linear or not np.allclose(probed, declared, rtol=1e-10, atol=1e-12):
        raise ValueError(
            f"output=C was declared for the plant {name!r}, but its output function is not "
            "y = C x (probed at random states and times)"
        )
    return np.array(declared, dtype=float)


# -- controllers ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ControllerDynamics:
    """A controller as the engine calls it.

    ``xi' = dynamics(t, xi, v)`` and ``u = output(t, xi, v)`` with ``v`` its
    input vector, whose entries come from the sources ``sources`` (pairs
    ``(kind, index)``: ``("eps", k)``, ``("y", k)`` or ``("plant", j)`` for
    the plant's j-th output).

    Attributes
    ----------
    system : IO system
    q : int
        Number of controller states.
    law : LinearLaw or None
        The law's matrices when the controller is linear in x, y, eps with
        states driven by eps only (the matrix fast path).
    u_index : ndarray
        Positions of ``u[i]`` among the controller's outputs.
    bind : callable or None
        As :attr:`PlantDynamics.bind`.
    """

    system: Any
    q: int
    law: Optional[LinearLaw]
    sources: tuple
    dynamics: Callable
    output: Callable
    u_index: np.ndarray
    output_on_grid: Callable = None
    bind: Callable = None

    def outputs_on_grid(self, t, xi, inputs):
        """``u`` at the times `t` (M,), from ``xi`` (q, M) and the inputs (k, M): ``(m, M)``."""
        if self.output_on_grid is not None:
            return self.output_on_grid(t, xi, inputs)
        return _pointwise(self.output, t, xi, inputs, self.u_index.size)

    @property
    def reads_plant_outputs(self):
        """True when an input is a plant output other than ``y`` (it is then evaluated)."""
        return any(kind == "plant" for kind, _ in self.sources)


def _sources(ctrl, plant):
    """Where each controller input comes from (raises for a signal nobody provides)."""
    y_labels = {plant.output_labels[p]: k for k, p in enumerate(plant.y_index)}
    plant_outputs = {lab: j for j, lab in enumerate(plant.output_labels)}
    sources, missing = [], []
    for label in ctrl.input_labels:
        if label.startswith("eps[") and label[4:-1].isdigit() and int(label[4:-1]) < plant.v:
            sources.append(("eps", int(label[4:-1])))
        elif label in y_labels:
            sources.append(("y", y_labels[label]))
        elif label in plant_outputs:
            j = plant_outputs[label]
            if plant.feedthrough is not None and plant.feedthrough[j] >= 0:
                raise ValueError(
                    f"the controller {ctrl.name!r} reads the plant output {label!r}, which "
                    f"depends directly on the plant input "
                    f"{plant.system.input_labels[int(plant.feedthrough[j])]!r}: an algebraic "
                    "loop; feed back signals that depend on the state only"
                )
            sources.append(("plant", j))
        else:
            missing.append(label)
    if missing:
        hint = (" (the plant does not output its state: a sector_plant's x is unmeasured, "
                "use cb.output_feedback)" if any(lab.startswith("x[") for lab in missing) else "")
        raise ValueError(
            f"the controller {ctrl.name!r} reads {missing}, which neither the plant nor the "
            f"transform provides{hint}; the plant outputs {list(plant.output_labels)} and the "
            f"transform eps[0..{plant.v - 1}]"
        )
    return tuple(sources)


def _linear_law_of(ctrl, sources, plant, u_pos):
    """A :class:`LinearLaw` for a ``ct.ss`` controller, when the fast path can express it."""
    if not isinstance(ctrl, ct.StateSpace) or plant.model is None:
        return None
    A, B, C, D = (np.asarray(M, dtype=float) for M in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
    C, D = C[u_pos], D[u_pos]
    m, v, n = u_pos.size, plant.v, plant.n
    De, Dy, Dx = np.zeros((m, v)), np.zeros((m, v)), np.zeros((m, n))
    Bc = np.zeros((A.shape[0], v))
    for col, (kind, index) in enumerate(sources):
        if kind == "eps":
            De[:, index] += D[:, col]
            Bc[:, index] += B[:, col]
            continue
        if np.any(B[:, col] != 0):
            return None  # states driven by y or x: the generic path
        if kind == "y":
            Dy[:, index] += D[:, col]
        else:
            row = _linear_output_row(plant, index)
            if row is None:
                return None
            Dx += np.outer(D[:, col], row)
    q = A.shape[0]
    return LinearLaw(De=De, Dx=Dx if np.any(Dx) else None, Dy=Dy if np.any(Dy) else None,
                     Ac=A if q else None, Bc=Bc if q else None, Cc=C if q else None)


def _linear_output_row(plant, j):
    """Row ``c`` with plant output ``j`` equal to ``c x`` (probed), else None."""
    row = plant.output_matrix[j]
    return None if np.any(np.isnan(row)) else row


def controller_dynamics(ctrl, plant, *, params=None, discrete=False):
    """Read a controller into a :class:`ControllerDynamics` for `plant` (a :class:`PlantDynamics`).

    With `discrete` the controller may be a discrete-time system: its
    ``dynamics`` is then the next state ``xi[k+1]`` (python-control's
    convention) and a law's ``Ac, Bc`` are ``Ad, Bd``.

    Raises
    ------
    ValueError
        If the controller reads a signal that neither the plant nor the
        transform provides, or does not output every ``u[i]`` the plant needs.
    """
    law = getattr(ctrl, "law", None)
    system = _as_iosystem(ctrl, "controller", discrete)
    name = system.name
    sources = _sources(system, plant)
    u_pos = labels_of("u", system.output_labels)
    if u_pos.size != plant.m:
        unfed = [f"u[{i}]" for i in range(u_pos.size, plant.m)]
        if not unfed:
            raise ValueError(f"the controller has {u_pos.size} outputs u but the plant has "
                             f"{plant.m} inputs")
        raise ValueError(
            f"the plant's inputs {unfed} are not outputs of the controller {name!r} "
            f"(it outputs {list(system.output_labels)})"
        )
    if law is None:
        law = _linear_law_of(system, sources, plant, u_pos)
    q = system.nstates
    raw_rhs, raw_out, args, bind = _caller(system, params, "controller")
    upd = _guarded(raw_rhs, args, "controller", name, "update function", q)
    outf = _guarded(raw_out, args, "controller", name, "output function", system.noutputs)
    if np.array_equal(u_pos, np.arange(u_pos.size)) and u_pos.size == system.noutputs:
        output = outf
    else:
        def output(t, xi, inputs):
            return outf(t, xi, inputs)[u_pos]
    return ControllerDynamics(system=system, q=q, law=law, sources=sources,
                              dynamics=upd, output=output, u_index=u_pos,
                              output_on_grid=_on_grid(raw_out, args, outf, u_pos,
                                                      system.noutputs), bind=bind)


def _pointwise(func, t, X, V, size):
    """``func(t_j, X[:, j], V[:, j])`` column by column: ``(size, M)``."""
    out = np.empty((size, t.size))
    for j in range(t.size):  # columns copied: the function may write into its arguments
        out[:, j] = func(float(t[j]), X[:, j].copy(), V[:, j].copy())
    return out


#: Columns (fractions of the grid) at which a vectorized evaluation is checked pointwise.
_GRID_CHECKS = (0.0, 0.31, 0.5, 0.77, 1.0)


def _on_grid(raw, args, checked, u_pos, size):
    """``many(t, X, V) -> (m, M)``: an output function on a whole grid of times.

    The user's function is called once on the arrays (``t`` of shape
    ``(M,)``, ``X`` and ``V`` with one column per time), as numpy code
    written for one point usually allows; the result is used only if it has
    one column per time and equals the pointwise values (`checked`, the
    guarded call) at five columns to ``1e-10 (1 + |u|)``.  A function that
    raises on arrays, returns another shape or disagrees is called once per
    time.  Only the response's signals are computed this way, never the
    right-hand side.
    """
    def many(t, X, V):
        M = t.size
        if M >= 2 * len(_GRID_CHECKS):
            value = _vectorized(raw, args, t, X, V, size)
            if value is not None and all(
                    np.all(np.abs(value[:, j] - ref) <= 1e-10 * (1.0 + np.abs(ref)))
                    for j in {int(round(c * (M - 1))) for c in _GRID_CHECKS}
                    for ref in [checked(float(t[j]), X[:, j].copy(), V[:, j].copy())]):
                return value[u_pos]
        return _pointwise(checked, t, X, V, size)[u_pos]

    return many


def _vectorized(raw, args, t, X, V, size):
    """``raw(t, X, V, *args)`` as a finite ``(size, M)`` float array, or None if it is not one."""
    try:  # on copies: a function that writes into its arguments cannot touch the trajectory
        with np.errstate(all="ignore"):
            value = np.asarray(raw(t.copy(), X.copy(), V.copy(), *args), dtype=float)
    except Exception:  # noqa: BLE001 - not vectorized: called pointwise instead
        return None
    if value.shape == t.shape and size == 1:
        value = value.reshape(1, -1)
    if value.shape != (size, t.size) or not np.all(np.isfinite(value)):
        return None
    return value
