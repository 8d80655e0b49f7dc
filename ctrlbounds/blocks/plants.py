"""Plants of sections 4-6 as python-control IO systems.

- :func:`linear_plant`: ``x' = A x + B u + D f, y = L x`` of (2_4) and (6_2);
- :func:`sector_plant`: ``x' = A x + G phi(x, t) + B u + D f, y = L x`` of (5_1).

Both return a ``control.NonlinearIOSystem`` with inputs ``u[i]``, ``f[j]``,
states ``x[i]`` and outputs ``y[k]`` (and, for :func:`linear_plant`, the
measured state as outputs ``x[i]``: Theorem 2 feeds it back).  The validated
matrices are attached as ``plant.model`` (a
:class:`~ctrlbounds.models.plant.PlantModel`); the fused simulator and the
certificates read them there.  What the output function computes is attached
as ``plant.output_structure`` (an :class:`OutputStructure`), so that
:func:`~ctrlbounds.closed_loop` need not find it by probing the function.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import control as ct
import numpy as np

from ..models.plant import PlantModel

__all__ = ["linear_plant", "sector_plant", "plant_model", "OutputStructure"]


@dataclass(frozen=True, eq=False)
class OutputStructure:
    """What a block's output function computes, declared by the block that wrote it.

    Attributes
    ----------
    function : callable
        The output function this describes (python-control's ``outfcn``);
        the declaration holds only while the system still has it.
    matrix : ndarray, shape (outputs, states)
        Output ``j`` is ``matrix[j] @ x``.
    feedthrough : ndarray of int, shape (outputs,)
        ``-1``: no output depends directly on an input.
    """

    function: Callable
    matrix: np.ndarray
    feedthrough: np.ndarray


def _labels(prefix, size):
    return [f"{prefix}[{i}]" for i in range(size)]


def _build(model, name, with_state_outputs):
    n, v = model.n, model.v

    def updfcn(t, x, u, params):
        return model.rhs(x, u[: model.m], u[model.m:], t)

    if with_state_outputs:
        def outfcn(t, x, u, params):
            return np.concatenate([model.L @ x, x])
        outputs = _labels("y", v) + _labels("x", n)
        matrix = np.vstack([model.L, np.eye(n)])
    else:
        def outfcn(t, x, u, params):
            return model.L @ x
        outputs = _labels("y", v)
        matrix = np.array(model.L, dtype=float)

    sys = ct.nlsys(
        updfcn, outfcn, name=name,
        inputs=_labels("u", model.m) + _labels("f", model.l),
        outputs=outputs, states=_labels("x", n),
    )
    sys.model = model
    sys.output_structure = OutputStructure(outfcn, matrix, np.full(matrix.shape[0], -1))
    return sys


def linear_plant(A, B, L, D=None, *, name="plant", measured_state=True):
    """Linear plant ``x' = A x + B u + D f, y = L x``, (2_4), (6_2).

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    L : (v, n) array_like
        Output matrix, full row rank.
    D : (n, l) array_like, optional
        Disturbance input matrix (the paper's unknown D); omit for ``l = 0``.
    name : str
        System name used by ``ct.interconnect``.
    measured_state : bool, optional
        Also output the state as ``x[i]`` (default True: Theorem 2's
        controller (2_6) uses it).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``u[0..m-1], f[0..l-1]``; outputs ``y[0..v-1]`` (and
        ``x[0..n-1]``); attribute ``model``.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> plant = cb.linear_plant([[0, 1], [1, 2]], [[0], [1]], [[1, 2]], D=[[1], [1]])
    >>> plant.input_labels, plant.output_labels
    (['u[0]', 'f[0]'], ['y[0]', 'x[0]', 'x[1]'])
    """
    return _build(PlantModel(A, B, L, D), name, bool(measured_state))


def sector_plant(A, B, L, D=None, *, G, nonlinearity, sector=1.0, name="plant"):
    """Plant with a sector nonlinearity (5_1).

    ``x' = A x + G phi(x, t) + B u + D f``, ``y = L x``, with
    ``|phi(x, t)| <= C |x|``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    L : (v, n) array_like
    D : (n, l) array_like, optional
    G : (n, k) array_like
        How the nonlinearity enters the state equation.
    nonlinearity : callable
        ``nonlinearity(x, t) -> (k,)``; Example 6 uses ``lambda x, t: np.sin(x)``.
    sector : float, optional
        Sector constant ``C`` of (5_1), used by the certificate (5_Th2);
        default 1 (``phi = sin``, ERRATA.md 10).
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``u[i], f[j]``; outputs ``y[k]`` (the state is unmeasured in
        (5_1)); attribute ``model``.

    Examples
    --------
    >>> plant = cb.sector_plant(A=[[0.0, 1.0], [-1.0, -1.0]], B=[[0.0], [1.0]],
    ...                         L=[[1.0, 1.0]], G=[[0.0], [1.0]],
    ...                         nonlinearity=lambda x, t: np.sin(x[:1]))
    >>> plant.input_labels, plant.output_labels
    (['u[0]'], ['y[0]'])
    >>> plant.dynamics(0.0, [np.pi / 2, 0.0], [0.0])   # A x + G sin(x_0): 1 - pi/2
    array([ 0.        , -0.57079633])
    """
    model = PlantModel(A, B, L, D, G=G, nonlinearity=nonlinearity, sector=sector)
    x0 = np.zeros(model.n)
    try:
        out = np.asarray(model.nonlinearity(x0, 0.0), dtype=float)
    except Exception as exc:
        raise ValueError(f"nonlinearity(x, t) failed at x = 0, t = 0: {exc}") from exc
    if out.size != model.k:
        raise ValueError(
            f"nonlinearity(x, t) must return {model.k} values (the columns of G), "
            f"got shape {out.shape}"
        )
    if not np.all(np.isfinite(out)):
        raise ValueError(f"nonlinearity(x, t) must be finite, got {out.tolist()} at x = 0, t = 0")
    return _build(model, name, with_state_outputs=False)


def plant_model(plant):
    """Return the :class:`PlantModel` of a ctrlbounds plant (or a model itself)."""
    if isinstance(plant, PlantModel):
        return plant
    model = getattr(plant, "model", None)
    if not isinstance(model, PlantModel):
        raise TypeError(
            "expected a plant from cb.linear_plant or cb.sector_plant (with a .model), "
            f"got {type(plant).__name__}"
        )
    return model
