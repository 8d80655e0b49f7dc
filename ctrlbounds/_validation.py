"""Argument checks shared by every layer of ctrlbounds.

Each helper raises a ``ValueError`` or ``TypeError`` whose message names the
argument, the offending value or shape, and what was expected, so that bad
input fails where it is given and never deep inside numpy or an integrator.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "built_case",
    "as_matrix",
    "as_vector",
    "as_finite_scalar",
    "as_positive",
    "as_time_grid",
    "frozen_array",
]


def frozen_array(value, dtype=float):
    """A read-only copy of `value` (None stays None), for frozen result dataclasses."""
    if value is None:
        return None
    arr = np.array(value, dtype=dtype)
    arr.setflags(write=False)
    return arr




def _as_float_array(name, value):
    if callable(value) and not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be an array of numbers, got a callable {value!r}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()!r}")
    return arr


def as_matrix(name, value, shape=None):
    """Return `value` as a finite 2-D float array, checking its shape.

    Scalars and 1-D arrays are promoted the way python-control does for
    state-space matrices: a scalar becomes ``(1, 1)``; a 1-D array becomes a
    column when ``shape[1] == 1`` and a row otherwise.  Entries of `shape`
    that are ``None`` are not checked.
    """
    arr = _as_float_array(name, value)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if shape is not None and shape[1] == 1 and (shape[0] is None or shape[0] == arr.size):
            arr = arr.reshape(-1, 1)
        else:
            arr = arr.reshape(1, -1)
    elif arr.ndim > 2:
        raise ValueError(f"{name} must be a 2-D matrix, got an array of shape {arr.shape}")
    if shape is not None:
        for got, want in zip(arr.shape, shape):
            if want is not None and got != want:
                expected = "x".join("?" if w is None else str(w) for w in shape)
                raise ValueError(
                    f"{name} must have shape {expected}, got shape "
                    f"{arr.shape[0]}x{arr.shape[1]}"
                )
    return arr


def as_vector(name, value, size=None):
    """Return `value` as a finite 1-D float array of the given size."""
    arr = _as_float_array(name, value)
    arr = np.atleast_1d(arr)
    if arr.ndim != 1:
        arr = arr.reshape(-1) if 1 in arr.shape or arr.ndim == 0 else arr
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a vector, got an array of shape {arr.shape}")
    if size is not None and arr.size != size:
        raise ValueError(f"{name} must have {size} entries, got {arr.size}")
    return arr


def as_finite_scalar(name, value):
    """Return `value` as a finite Python float."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.number)):
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value.item()
        else:
            raise TypeError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {name}={value!r}")
    return value


def as_positive(name, value, *, strict=True):
    """Return `value` as a finite float that is > 0 (or >= 0 if not strict)."""
    value = as_finite_scalar(name, value)
    if strict and value <= 0:
        raise ValueError(f"{name} must be > 0, got {name}={value!r}")
    if not strict and value < 0:
        raise ValueError(f"{name} must be >= 0, got {name}={value!r}")
    return value


def as_time_grid(name, value):
    """Return a finite, strictly increasing 1-D time grid with >= 2 points."""
    arr = _as_float_array(name, value)
    arr = np.atleast_1d(arr)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(
            f"{name} must be a 1-D array of at least 2 times, got shape {arr.shape}"
        )
    steps = np.diff(arr)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise ValueError(
            f"{name} must be strictly increasing: {name}[{k}]={float(arr[k])!r} "
            f"is followed by {name}[{k + 1}]={float(arr[k + 1])!r}"
        )
    return arr


def built_case(built, name="build(params)"):
    """``(clsys, spec, x0)`` of a builder's answer ``(closed_loop, x0)``, or a TypeError.

    The closed loop must come from ``cb.closed_loop`` (it carries ``spec``);
    `name` is how the message names the call that returned `built`.
    """
    try:
        clsys, x0 = built
    except (TypeError, ValueError):
        raise TypeError(f"{name} must return (closed_loop, x0), got {built!r}") from None
    spec = getattr(clsys, "spec", None)
    if spec is None:
        raise TypeError(f"{name} must return a closed loop from cb.closed_loop, "
                        f"got {type(clsys).__name__}")
    return clsys, spec, x0
