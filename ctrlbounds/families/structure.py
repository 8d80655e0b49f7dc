"""When two values compute the same thing: :func:`structure_key`.

The members of a family of closed loops (a sweep's cases, a box's vertices)
are usually built anew for every parameter point, with the same lambdas and
the same corridors.  :func:`structure_key` gives such values one key, so
that the batch solver stacks them (:mod:`ctrlbounds.sweeps.batch_loop`) and
a box certificate takes each distinct corridor once (:mod:`ctrlbounds.lmi.box`).
"""

from __future__ import annotations

import types

import numpy as np

from ..corridors.bounds import Bound
from ..corridors.corridor import Corridor
from ..transforms.base import Transform
from ..transforms.sigmoids import Sigmoid

__all__ = ["structure_key"]

#: Classes whose instances keep all their state in ``__dict__`` (keyed by contents).
_BY_CONTENTS = (Bound, Corridor, Transform, Sigmoid)

#: How deep :func:`structure_key` looks into nested objects before keying by identity.
_KEY_DEPTH = 24


def structure_key(value, depth=0):
    """A hashable key equal for values that compute the same thing.

    Numbers, strings and arrays are keyed by value; lists, tuples, dicts and
    ctrlbounds' bounds, corridors, transforms and sigmoids (whose state is
    their ``__dict__``) by their contents; plain Python functions (lambdas included)
    by their code, globals, defaults and closure contents, so a ``build``
    that writes ``lambda x, t: np.sin(x)`` or builds the same corridor anew
    for every case still gives one group.  Anything else (or anything
    nested deeper than 24 levels) is keyed by its identity: two such values
    are never merged by mistake, at worst not merged.
    """
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes)):
        return (type(value).__name__, value)
    if depth >= _KEY_DEPTH:
        return ("id", id(value))
    inner = depth + 1
    if isinstance(value, np.ndarray):
        return ("array", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, (list, tuple)):
        return (type(value).__name__,) + tuple(structure_key(v, inner) for v in value)
    if isinstance(value, dict):
        return ("dict",) + tuple(sorted((repr(k), structure_key(v, inner))
                                        for k, v in value.items()))
    if isinstance(value, types.FunctionType):
        cells = tuple(structure_key(cell.cell_contents, inner) for cell in (value.__closure__ or ()))
        return ("function", value.__code__, id(value.__globals__), cells,
                structure_key(value.__defaults__, inner), structure_key(value.__kwdefaults__, inner))
    if isinstance(value, types.MethodType):
        return ("method", value.__func__, structure_key(value.__self__, inner))
    if isinstance(value, _BY_CONTENTS):
        return ("object", type(value), structure_key(vars(value), inner))
    return ("id", id(value))
