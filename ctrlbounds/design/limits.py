"""What no gains can do: the box scale above which a witness rules Theorem 3 out.

The proposition of :mod:`ctrlbounds.lmi.witness` (``docs/design.md``): if
(5_Th2) holds with the structured ``P = diag(P1, P2)``, for any gains
``K1, K2`` and any ``T1, T2``, then every invariant zero ``z`` of
``(A + G Delta, B, L)``, ``||Delta|| <= C``, has ``Re z < -alpha/2``.  A
plant of the box with such a zero (a *witness*) is a proof that no gains
certify that box.  The boxes ``nominal + s (box - nominal)`` are nested,
so the scales with a witness form an interval ``[s_cap, 1]``, found by
bisection in numpy (no SDP).
"""

from __future__ import annotations

from ..lmi.box import DEFAULT_ALPHA3, _as_box, _as_space, _check_nominal, _corners, _scaled
from ..lmi.witness import worst_over

__all__ = ["WITNESS_RESOLUTION", "scale_limit"]

#: Precision of the scale above which a witness exists (a numpy bisection).
WITNESS_RESOLUTION = 1e-4


def witness_at(blocks, box, nominal, s):
    """The witness with the rightmost zero at the corners of the box scaled by `s` (None: the box)."""
    scaled = _as_box(_as_space(_scaled(box, nominal, s), box.choices)) if s is not None else box
    points = [dict(scaled.center(), **c) for c in _corners(scaled, list(scaled.intervals))]
    return worst_over([blocks(p) for p in points], points)


def scale_cap(blocks, box, nominal, alpha):
    """The largest scale without a witness (``Re z < -alpha/2``), and the witness above it."""
    def bad(s):
        w = witness_at(blocks, box, nominal, s)
        return w, w is not None and w.zero.real >= -alpha / 2

    w1, bad1 = bad(1.0)
    if not bad1:
        return 1.0, None
    w0, bad0 = bad(0.0)
    if bad0:
        return 0.0, w0
    lo, hi, witness = 0.0, 1.0, w1
    while hi - lo > WITNESS_RESOLUTION:
        mid = 0.5 * (lo + hi)
        w, is_bad = bad(mid)
        if is_bad:
            hi, witness = mid, w
        else:
            lo = mid
    return lo, witness


def scale_limit(build, space, nominal, *, alpha=DEFAULT_ALPHA3):
    """The box scale above which no gains of (5_2) can be certified.

    Parameters
    ----------
    build : callable
        ``build(params) -> (closed_loop, x0)`` with any controller of (5_2)
        (the witness does not depend on the gains), as for
        :func:`~ctrlbounds.lmi.certify_box`.
    space : mapping
        The box (intervals or lists).
    nominal : dict
        The centre of the scaling, inside the box.
    alpha : float, optional
        The decay rate of (5_Th2) (default 0.01, ``certify_box``'s).

    Returns
    -------
    scale : float
        The largest ``s`` (to ``WITNESS_RESOLUTION``) such that no corner of
        ``nominal + s (box - nominal)`` has a zero of the sector class with
        ``Re z >= -alpha/2``; 1.0 if the whole box has none.  Not a
        certificate: below it the SDP may still fail.
    witness : Witness or None
        A plant just above `scale` whose zero blocks every gain (None if
        ``scale == 1``).

    Examples
    --------
    ``x1' = -p x1 + x2, x2' = 0.5 x2 + u, y = x2``: the zero ``-p`` crosses
    ``-alpha/2 = -0.005`` at ``p = 0.005``, scale ``(1 - 0.005) / 2`` about ``p = 1``:

    >>> import ctrlbounds as cb
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    >>> def build(p):
    ...     plant = cb.linear_plant([[-p["p"], 1.0], [0.0, 0.5]], [[0.0], [1.0]], [[0.0, 1.0]])
    ...     return cb.closed_loop(plant, phi, cb.output_feedback([[0.0]], [[-1.0]])), [0.0, 0.0]
    >>> s, witness = cb.design.scale_limit(build, {"p": (-1.0, 1.0)}, {"p": 1.0})
    >>> abs(s - 0.4975) <= 1e-4, round(witness.zero.real, 3)
    (True, -0.005)
    """
    from ..lmi._cases import case_blocks

    box = _as_box(space)
    nominal = _check_nominal(box, nominal)

    def blocks(p):
        return case_blocks(build(dict(p)), f"build({p!r})")[0]

    return scale_cap(blocks, box, nominal, float(alpha))
