"""Argument checks shared by the certificate functions (private)."""

from __future__ import annotations

import numpy as np

from .._validation import as_matrix, as_positive
from ..models.plant import PlantModel

CONVENTIONS = ("(2_8)", "(5_3)")


def plant_model(plant, name="plant"):
    """Return the :class:`PlantModel` of `plant` (a model, or an object with ``.model``)."""
    if isinstance(plant, PlantModel):
        return plant
    model = getattr(plant, "model", None)
    if isinstance(model, PlantModel):
        return model
    raise TypeError(
        f"{name} must be a ctrlbounds PlantModel or a plant with a .model PlantModel "
        f"(cb.sector_plant, cb.linear_plant), got {type(plant).__name__}"
    )


def convention_sign(convention):
    """``s`` of ``A11 = A + B K1 L + s T1 L``: -1 for (2_8), +1 for (5_3) (ERRATA.md 9)."""
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {CONVENTIONS}, got {convention!r}")
    return -1.0 if convention == "(2_8)" else 1.0


def gains(model, K1, K2):
    """K1, K2 of the control law (5_2), both ``(m, v)``."""
    shape = (model.m, model.v)
    return as_matrix("K1", K1, shape), as_matrix("K2", K2, shape)


def law_inputs(plant, K1, K2, convention):
    """``(model, sign, K1, K2)``: the checks every Theorem 3 function starts with.

    The plant's :class:`PlantModel`, the sign of the convention (ERRATA.md 9)
    and the gains of the law (5_2).
    """
    model = plant_model(plant)
    return (model, convention_sign(convention)) + gains(model, K1, K2)


def analysis_matrices(model, T1, T2):
    """T1 ``(n, v)`` and T2 ``(v, v)`` of (5_3), with the ERRATA.md 8 hint."""
    n, v = model.n, model.v
    arr = np.asarray(T1, dtype=float) if not callable(T1) else None
    if arr is not None and arr.ndim == 2 and arr.shape == (v, n) and v != n:
        raise ValueError(
            f"T1 must have shape {n}x{v} (n x v), got shape {v}x{n}; the paper prints "
            f"T1 as v x n, use its transpose (ERRATA.md 8)"
        )
    return as_matrix("T1", T1, (n, v)), as_matrix("T2", T2, (v, v))


def theta_points(model, theta, name="theta", theta_min=None):
    """Theta as a ``(p, v)`` array of points, each entry > 0 (and >= theta_min)."""
    v = model.v
    arr = np.array(theta, dtype=float) if not callable(theta) else None
    if arr is None:
        raise TypeError(f"{name} must be an array of numbers, got {theta!r}")
    if arr.ndim == 0 and v == 1:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if arr.shape[0] != v:
            raise ValueError(
                f"{name} must have shape ({v},) (one point: v values of (dPhi_i/deps_i)^-1) "
                f"or (p, {v}) (p points sharing one P), got shape {arr.shape}"
            )
        arr = arr.reshape(1, v)
    elif arr.ndim != 2 or arr.shape[1] != v or arr.shape[0] == 0:
        raise ValueError(
            f"{name} must have shape ({v},) or (p, {v}) with p >= 1, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()!r}")
    if np.any(arr <= 0):
        raise ValueError(
            f"{name} must be > 0 (theta = (dPhi/deps)^-1 and dPhi/deps > 0), "
            f"got {name}={arr.tolist()!r}"
        )
    if theta_min is not None:
        floor = theta_floor(model, theta_min)
        low = arr < floor * (1 - 1e-12)
        if np.any(low):
            j, i = np.argwhere(low)[0]
            raise ValueError(
                f"{name} must lie in [theta_min, inf): {name}[{j}][{i}]={float(arr[j, i])!r} < "
                f"theta_min[{i}]={float(floor[i])!r}"
            )
    return arr


def theta_floor(model, theta_min, name="theta_min"):
    """``theta_min`` as a ``(v,)`` vector of positive numbers (a scalar is broadcast)."""
    v = model.v
    arr = np.array(theta_min, dtype=float) if not callable(theta_min) else None
    if arr is None:
        raise TypeError(f"{name} must be a number or a vector of {v} numbers, got {theta_min!r}")
    if arr.ndim == 0:
        arr = np.full(v, float(as_positive(name, float(arr))))
    if arr.shape != (v,):
        raise ValueError(f"{name} must be a number or have shape ({v},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be finite and > 0, got {name}={arr.tolist()!r}")
    return arr
