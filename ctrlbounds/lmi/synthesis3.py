"""Theorem 3's gains by alternation: the largest box, the largest decay rate (private).

Both objectives alternate the two convex steps of
:mod:`~ctrlbounds.lmi.alternation`: the *P step* (``K`` fixed:
:func:`~ctrlbounds.lmi.box_sdp.solve_box`, ``certify_box``'s SDP) and the
*K step* (``P`` fixed).  Only iterates whose (5_Th2) passed the numpy
check are kept, and each is kept only if it is better than the best one,
so the objective never gets worse.

- **margin** (a fixed box): the largest ``alpha``.  K step: ``max alpha``
  with ``P`` fixed (linear).  P step: ``K`` fixed, ``alpha`` by bisection
  above the current one (a P that is feasible at a larger ``alpha`` has room
  left for the next K step).  Starts from an ``alpha <= 0`` if need be: any
  ``K`` satisfies (5_Th2) for ``alpha`` negative enough, so the iteration
  has a point to start from even when no certificate exists yet.
- **box**: the largest scale ``s`` of the box about the nominal point,
  by bisection on ``[0, s_cap]`` (``s_cap`` is where a zero of the sector
  class reaches ``-alpha/2``, :mod:`~ctrlbounds.lmi.witness`: above it no
  gains can succeed).  At each trial scale the P step is tried with the best
  gains so far; if it fails, the margin iteration runs there from those
  gains and succeeds when it reaches the target ``alpha``.

The solvers' failures inside the search (an inaccurate or undecided
step) count as "not certified"; the fallback solver is not tried there
(an undecided SCS run costs about 10 s on Example 6).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from . import alternation as alt
from .box_sdp import solve_box

__all__ = ["Search", "largest_alpha", "largest_scale"]

#: Steps of the bisection on alpha in one P step.
ALPHA_STEPS = 4
#: alpha tried first when the target is not feasible for the starting gains.
ALPHA_LADDER = (-0.1, -0.5, -1.0, -2.0, -4.0, -8.0)


@dataclass
class Search:
    """The fixed data of a search and its log (mutable, private).

    ``models_at(s)`` returns ``(models, pts)``, the plants of (5_Th2) at the
    vertices of the box at scale ``s`` (``s = None``: the box as given) and
    the theta points.
    """

    models_at: object
    alpha: float
    sign: float
    convention: str
    margin: float
    gain_bound: float
    searched: bool
    T1: object = None
    T2: object = None
    solver: str = "CLARABEL"
    solver_options: object = None
    bound: float = 1e6
    log: list = field(default_factory=list)

    def problem(self, s, alpha=None):
        models, pts = self.models_at(s)
        return alt.Problem(tuple(models), pts, self.alpha if alpha is None else alpha,
                           self.sign, self.convention, self.margin, self.bound, self.gain_bound)

    def p_step(self, s, K1, K2, alpha):
        """(5_Th2) with the gains fixed: the iterate, or None."""
        models, pts = self.models_at(s)
        cert = solve_box(list(models), K1, K2, self.T1, self.T2, pts, alpha, self.sign,
                         self.convention, margin=self.margin,
                         bound=self.bound if self.searched else None, solver=self.solver,
                         fallback=None, solver_options=self.solver_options,
                         precheck=alpha > 0)
        self.log.append(f"P step at s={_s(s)}, alpha={alpha:.4g}: {cert.status}")
        return alt.state_of(cert, K1, K2, self.searched) if cert.feasible else None

    def k_step(self, s, state, objective):
        """``P`` fixed: the gains (at ``self.alpha``, or the largest alpha), or None."""
        problem = self.problem(s)
        new, message = alt.solve_k_step(problem, state, objective=objective, solver=self.solver,
                                        fallback=None, solver_options=self.solver_options)
        if new is None:
            self.log.append(f"K step at s={_s(s)} ({objective}): {message}")
            return None
        alpha = float(new["alpha"])
        cert = alt.check_state(replace(problem, alpha=alpha), new) if alpha > 0 else None
        ok = alpha <= 0 or cert.feasible
        self.log.append(f"K step at s={_s(s)} ({objective}): alpha={alpha:.4g}, "
                        f"{'checked' if cert is not None and cert.feasible else 'unchecked'}")
        return new if ok else None

    def certificate(self, s, state):
        return alt.check_state(self.problem(s, float(state["alpha"])), state,
                               message="synthesis: the best iterate, checked in numpy")


def _s(s):
    return "given" if s is None else f"{s:.6g}"


def _start(search, s, K1, K2):
    """A first iterate at scale `s`: the target alpha if the P step allows, else lower."""
    for alpha in (search.alpha,) + ALPHA_LADDER:
        state = search.p_step(s, K1, K2, alpha)
        if state is not None:
            return state
    return None


def largest_alpha(search, s, K1, K2, *, iterations, target=None):
    """The margin iteration at scale `s` from the gains ``K1, K2``.

    Returns ``(state, history)``: the best iterate (or None) and the alpha
    after each iteration (non-decreasing).  Stops early once ``alpha >=
    target`` (if given) or when an iteration does not improve it.
    """
    state = _start(search, s, K1, K2)
    if state is None:
        return None, []
    history = [float(state["alpha"])]
    for _ in range(iterations):
        if target is not None and history[-1] >= target:
            break
        gained = search.k_step(s, state, "alpha")
        candidate = state if gained is None else gained
        grown = _grow_alpha(search, s, candidate)
        if grown is not None and grown["alpha"] > candidate["alpha"]:
            candidate = grown
        if candidate["alpha"] <= history[-1] + 1e-9 * max(1.0, abs(history[-1])):
            break
        state = candidate
        history.append(float(state["alpha"]))
    return state, history


def _grow_alpha(search, s, state):
    """P step with the gains of `state`: the largest alpha by bisection above its own."""
    lo = float(state["alpha"])
    hi = lo + max(abs(lo), 2 * search.alpha, 0.1)
    best = None
    for _ in range(ALPHA_STEPS):
        mid = 0.5 * (lo + hi)
        trial = search.p_step(s, state["K1"], state["K2"], mid)
        if trial is not None:
            lo, best = mid, trial
        else:
            hi = mid
    return best


def largest_scale(search, K1, K2, *, s_cap, resolution, iterations):
    """Bisection on the scale with the alternation at each trial scale.

    Returns ``(scale, state, history)``: the largest certified scale (0 and
    the nominal iterate, or None if not even the nominal point is
    certified), and the best certified scale after each bisection step.
    """
    state, _ = largest_alpha(search, 0.0, K1, K2, iterations=iterations, target=search.alpha)
    if state is None or state["alpha"] < search.alpha:
        return 0.0, state, []
    state = dict(state, alpha=search.alpha)
    lo, hi, history = 0.0, float(s_cap), []
    trial = _attempt(search, hi, state, iterations)
    if trial is not None:
        return hi, trial, [hi]
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        trial = _attempt(search, mid, state, iterations)
        if trial is not None:
            lo, state = mid, trial
        else:
            hi = mid
        history.append(lo)
    return lo, state, history


def _attempt(search, s, state, iterations):
    """A certified iterate at scale `s` from the best gains so far, or None."""
    direct = search.p_step(s, state["K1"], state["K2"], search.alpha)
    if direct is not None:
        return direct
    found, _ = largest_alpha(search, s, state["K1"], state["K2"], iterations=iterations,
                             target=search.alpha)
    if found is None or found["alpha"] < search.alpha:
        return None
    return dict(found, alpha=search.alpha)


