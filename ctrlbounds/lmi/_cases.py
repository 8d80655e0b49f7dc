"""What a closed loop of ``build(params)`` gives the certificates (private).

The certificates over a box of plants and the per-case hypothesis checks of
a sweep both start from the closed loops that the user's ``build`` returns:
the plant's matrices (a :class:`~ctrlbounds.models.PlantModel`), the
controller's :class:`~ctrlbounds.models.LinearLaw`, and from the law
the theorem it comes from.
"""

from __future__ import annotations

import numpy as np

from .._validation import built_case

__all__ = ["THEOREMS", "theorem_of", "case_blocks", "law_transfer"]

#: The theorems a law of ctrlbounds can come from.
THEOREMS = ("Theorem 2", "Theorem 3", "Theorem 4")


def theorem_of(law):
    """The theorem a :class:`LinearLaw` comes from, or None.

    ``Dx`` set: the state feedback (2_6) of Theorem 2; a controller state:
    the filter (6_5) of Theorem 4; otherwise the output feedback (5_2) of
    Theorem 3 (``u = K1 y + K2 eps``).

    Examples
    --------
    >>> import numpy as np
    >>> from ctrlbounds.models import LinearLaw
    >>> theorem_of(LinearLaw(De=np.eye(1), Dy=np.eye(1)))
    'Theorem 3'
    """
    if law is None:
        return None
    if law.Dx is not None:
        return "Theorem 2"
    if law.order:
        return "Theorem 4"
    return "Theorem 3"


def case_blocks(built, name="build(params)"):
    """``(model, law, transform, x0)`` of one ``build`` answer ``(closed_loop, x0)``."""
    clsys, spec, x0 = built_case(built, name)
    if spec.model is None or spec.law is None:
        raise TypeError(
            f"{name}: a certificate needs the plant and the controller as matrices "
            "(ctrlbounds' plants and controllers, ct.ss); this closed loop has "
            f"{'no plant matrices' if spec.model is None else 'no controller law'} "
            "(a user block known only by its functions)")
    return spec.model, spec.law, spec.transform, x0


def law_transfer(law, s):
    """``C(s) = Cc (sI - Ac)^-1 Bc + De`` of a law from eps to u, at the points `s`."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    out = np.empty(s.shape + law.De.shape, dtype=complex)
    for i, point in enumerate(s):
        value = law.De.astype(complex)
        if law.order:
            value = value + law.Cc @ np.linalg.solve(point * np.eye(law.order) - law.Ac, law.Bc)
        out[i] = value
    return out
