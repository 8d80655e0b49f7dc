"""Gain synthesis: gains of Furtat's laws certified over a box of plants.

:func:`synthesize` chooses the gains that :func:`~ctrlbounds.lmi.certify_box`
otherwise only checks.  The method, its equations and what it achieves on
the paper's examples are in ``docs/design.md``; in short:

This room sits above :mod:`ctrlbounds.lmi` (the mathematics, which imports
neither python-control nor the blocks) and :mod:`ctrlbounds.blocks` (the
controllers it returns).

- ``law="output_feedback"`` (Theorem 3, (5_2) ``u = K1 y + K2 eps``): the
  gains enter (5_Th2) bilinearly with ``P``; the two convex steps of
  :mod:`~ctrlbounds.lmi.alternation` are alternated
  (:mod:`~ctrlbounds.lmi.synthesis3`) and every kept iterate is checked in
  numpy.  Before any SDP, :mod:`~ctrlbounds.lmi.witness` looks for a plant
  of the sector class with a zero ``Re z >= -alpha/2``: no gains can be
  certified there (a proof), which bounds the box scale from above.
- ``law="state_feedback"`` (Theorem 2, (2_6)) and ``law="relative_degree"``
  (Theorem 4, (6_5)): LMI_Th02 holds for every ``K > alpha`` whatever the
  plant, so the gain is chosen by closed forms
  (:mod:`~ctrlbounds.lmi.synthesis2` for the peak ``|u|``).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._validation import as_positive
from ..lmi._cases import case_blocks, theorem_of
from ..lmi._inputs import convention_sign
from ..lmi.box import (DEFAULT_ALPHA3, _as_box, _as_space, _check_nominal, _corners, _Evaluator,
                  _plant_quantities, _scaled, _theta_points, _vertex_models, _vertex_table,
                  certify_box, check_affinity, largest_certified_box)
from ..lmi.sdp.certificate import Certificate
from ..lmi.sdp.solve import DEFAULT_FALLBACK, DEFAULT_MARGIN, DEFAULT_SOLVER
from ..lmi.witness import Witness
from .limits import scale_cap, witness_at

__all__ = ["Synthesis", "synthesize", "LAWS", "OBJECTIVES", "DEFAULT_GAIN_BOUND"]

#: The laws and the theorem each one comes from.
LAWS = {"output_feedback": "Theorem 3", "state_feedback": "Theorem 2",
        "relative_degree": "Theorem 4"}
#: The objectives.
OBJECTIVES = ("box", "margin", "input")
#: Default bound on the gains: ``||[K1 K2]||_F`` (Theorem 3) or ``K`` (Theorems 2, 4).
#: Four times the paper's Example 6 gains (``||[K1 K2]||_F = 2.50``), three Example 7's ``K``.
DEFAULT_GAIN_BOUND = 10.0
#: Statuses of a :class:`Synthesis`.
STATUSES = ("certified", "not_certified", "nonminimum_phase")


@dataclass(frozen=True, eq=False)
class Synthesis:
    """What :func:`synthesize` found (frozen, picklable).

    Attributes
    ----------
    law, objective : str
        As given.
    status : str
        ``"certified"``: :attr:`certificate` holds (checked in numpy);
        ``"not_certified"``: no certificate was found, not even at the
        nominal point (an answer, not an exception; :attr:`message` says
        what was tried); ``"nonminimum_phase"``: the box contains a plant no
        gain can certify (:attr:`witness`), so nothing was searched.
    gains : dict
        ``K1, K2`` (output feedback), ``K`` (state feedback), ``K, mu, a``
        (relative degree).
    certificate : Certificate or None
        (5_Th2) or LMI_Th02 for :attr:`certified_space`, with ``P``,
        ``beta``, ``alpha``, ``T1``, ``T2``, theta points, convention.
    certified_space : dict or None
        The certified box, like ``space``.
    scale : float
        Its scale about the nominal point (1.0: the whole box).
    history : tuple of float
        The objective after each iteration (never worse than the previous
        one): the certified scale (``"box"``), alpha (``"margin"``), the
        bound on ``|u|`` (``"input"``).
    value : float or None
        The objective reached: the scale, alpha, or the certified bound on
        ``sup |u|``.
    limit : float or None
        What no gain of the law can beat, where known: the scale (or the
        alpha, ``-2 Re z``) above which :attr:`witness` is a plant no gain
        certifies.
    witness : Witness or None
        That plant: its parameters, the linear ``phi = Delta x`` of the
        sector and its zero (``ctrlbounds.lmi.witness``).
    hypotheses : tuple of str
        The hypotheses that limit the design, in words.
    message : str
    elapsed : float
        Wall time [s].
    log : tuple of str
        Each SDP of the search and its outcome.
    design : dict
        What :attr:`controller` is built from besides the gains (the
        nominal ``A, B, L`` for Theorems 2 and 4).

    Examples
    --------
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    >>> def build(p, ctrl):
    ...     plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]])
    ...     return cb.closed_loop(plant, phi, ctrl), [0.0]
    >>> syn = cb.synthesize(build, {"a": (-1.0, 1.0)}, phi, law="output_feedback",
    ...                         objective="box", nominal={"a": -1.0}, theta=[[1.0], [2.0]])
    >>> syn.status, syn.scale, syn.certificate.feasible
    ('certified', 1.0, True)
    >>> cb.lmi.certify_box(lambda p: build(p, syn.controller), syn.certified_space,
    ...                    theta=[[1.0], [2.0]]).feasible
    True
    """

    law: str
    objective: str
    status: str
    gains: dict
    certificate: Optional[Certificate]
    certified_space: Optional[dict]
    scale: float
    history: tuple
    value: Optional[float] = None
    limit: Optional[float] = None
    witness: Optional[Witness] = None
    hypotheses: tuple = ()
    message: str = ""
    elapsed: float = 0.0
    log: tuple = field(default=(), repr=False)
    design: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        gains = {k: (np.array(v, dtype=float) if np.ndim(v) else float(v))
                 for k, v in self.gains.items()}
        for value in gains.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "history", tuple(float(h) for h in self.history))
        object.__setattr__(self, "hypotheses", tuple(self.hypotheses))
        object.__setattr__(self, "log", tuple(self.log))

    @property
    def controller(self):
        """The law with the synthesized gains, a ctrlbounds block for ``closed_loop``."""
        return _controller(self.law, self.gains, self.design)

    def summary(self):
        """One paragraph: status, gains, objective, limit."""
        gains = ", ".join(f"{k}={np.round(v, 4).tolist()}" for k, v in self.gains.items())
        limit = "" if self.limit is None else f"; limit {self.limit:.6g}"
        return (f"{self.law}/{self.objective}: {self.status}, value {self.value}, "
                f"scale {self.scale:.6g}{limit}; {gains}; {self.message}")


def _controller(law, gains, design):
    import control as ct

    from ..blocks.controllers import output_feedback, state_feedback
    from ..blocks.relative_degree import relative_degree_feedback

    if law == "output_feedback":
        return output_feedback(gains["K1"], gains["K2"])
    A, B, L = design["A"], design["B"], design["L"]
    if law == "state_feedback":
        return state_feedback(A, B, L, gains["K"])
    return relative_degree_feedback(ct.ss(A, B, L, 0), gains["K"], gains["mu"], gains["a"])


# -- arguments ------------------------------------------------------------------------------
def _options(law, objective, gain_bound, resolution, iterations, phi):
    from ..transforms.base import Transform

    if law not in LAWS:
        raise ValueError(f"law must be one of {tuple(LAWS)}, got law={law!r}")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got objective={objective!r}")
    if not isinstance(phi, Transform):
        raise TypeError(f"phi must be a ctrlbounds Transform (cb.eps_transform(...)), got "
                        f"{type(phi).__name__}")
    gain_bound = as_positive("gain_bound", gain_bound)
    resolution = float(resolution)
    if not 0 < resolution < 1:
        raise ValueError(f"resolution must be in (0, 1), got resolution={resolution!r}")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
            or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got iterations={iterations!r}")
    return gain_bound, resolution, int(iterations)


def _probe(build, point, v):
    """The plant of ``build`` at `point`, from a first call with ``u = -eps`` (m = v)."""
    from ..blocks.controllers import output_feedback

    probe = output_feedback(np.zeros((v, v)), -np.eye(v))
    model, _, _, _ = case_blocks(build(dict(point), probe), f"build({point!r}, ctrl)")
    return model


def _default_gains(law, model, initial):
    names = {"output_feedback": ("K1", "K2"), "state_feedback": ("K",),
             "relative_degree": ("K", "mu", "a")}[law]
    if initial is not None:
        if not isinstance(initial, dict) or set(initial) - set(names):
            raise ValueError(f"initial must be a dict with keys among {names} for law={law!r}, "
                             f"got {initial!r}")
    initial = dict(initial or {})
    if law == "output_feedback":
        LB = model.L @ model.B
        initial.setdefault("K1", np.zeros((model.m, model.v)))
        initial.setdefault("K2", -np.linalg.pinv(LB))
    else:
        initial.setdefault("K", 1.0)
        if law == "relative_degree":
            initial.setdefault("mu", 0.01)
            initial.setdefault("a", 0.1)
    return initial


def _check_law(build, point, law, gains, design):
    """``build`` must put the given controller into the loop (its law matches)."""
    ctrl = _controller(law, gains, design)
    _, got, _, _ = case_blocks(build(dict(point), ctrl), f"build({point!r}, ctrl)")
    made = theorem_of(got)
    if made != LAWS[law]:
        raise ValueError(f"law={law!r} is {LAWS[law]}, but build(params, ctrl) makes a controller "
                         f"of {made}: build must use the ctrl it is given (e.g. "
                         "cb.closed_loop(plant, phi, ctrl))")
    want = ctrl.law
    for name in ("De", "Dy", "Dx"):
        a, b = getattr(got, name), getattr(want, name)
        if (a is None) != (b is None) or (a is not None and not np.allclose(a, b)):
            raise ValueError(f"build(params, ctrl) does not use the ctrl it is given (its law's "
                             f"{name} differs from the controller passed in): pass ctrl to "
                             "cb.closed_loop")
    return ctrl


# -- the public function -----------------------------------------------------------------------
def synthesize(build, space, phi, *, law, objective, nominal=None, initial=None,
               gain_bound=DEFAULT_GAIN_BOUND, f_bound=None, resolution=1 / 256, iterations=4,
               T1=None, T2=None, theta=None, T=None, alpha=None, convention="(2_8)", reduce=True,
               margin=DEFAULT_MARGIN, solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK,
               solver_options=None, seed=0):
    """Synthesize gains certified over a box of plants.

    Parameters
    ----------
    build : callable
        ``build(params, ctrl) -> (closed_loop, x0)``: :func:`~ctrlbounds.lmi.certify_box`'s
        builder with the controller as an argument, so that
        ``cb.sweep(lambda p: build(p, syn.controller), ...)`` runs the design.
    space : mapping
        The box, as for :func:`~ctrlbounds.lmi.certify_box` (intervals or lists).
    phi : Transform
        The coordinate change of the loop: its corridor sets the theta box
        (Theorem 3) and the sub-corridor (Theorem 2).
    law : {"output_feedback", "state_feedback", "relative_degree"}
        (5_2) of Theorem 3 (``K1``, ``K2``), (2_6) of Theorem 2 (``K``),
        (6_5) of Theorem 4 (``K``; ``mu``, ``a`` as given).
    objective : {"box", "margin", "input"}
        ``"box"``: the largest certified box about `nominal` (bisection on
        its scale); ``"margin"``: for the box as given, the largest decay
        rate ``alpha`` (Theorem 3) or the smallest sub-corridor, ``K`` at the
        gain bound (Theorems 2, 4); ``"input"``: the smallest certified bound
        on ``sup |u|`` (Theorem 2 only: Theorem 3 certifies no trajectory,
        Theorem 4 not ``mu < mu_0``; both raise, saying so).
    nominal : dict, optional
        The centre of the scaling (default: the box's centre).
    initial : dict, optional
        Starting gains under the law's names (default ``K1 = 0``,
        ``K2 = -(LB)^+`` at the nominal plant; ``K = 1``; ``mu = 0.01``,
        ``a = 0.1``).
    gain_bound : float, optional
        ``||[K1 K2]||_F <= gain_bound`` (Theorem 3) or ``K <= gain_bound``
        (default 10: unbounded gains cannot be realized).
    f_bound : float, optional
        ``sup |f|`` of the disturbance; needed by ``"input"`` (and for the
        sub-corridor of ``"margin"`` in Theorem 2).
    resolution : float, optional
        Of the bisection on the scale (default 1/256).
    iterations : int, optional
        Alternations per trial (Theorem 3; default 4).
    T1, T2, theta, T, alpha, convention, reduce, margin, solver, fallback, solver_options, seed
        As for :func:`~ctrlbounds.lmi.certify_box`.  The search's own SDPs use `solver`
        alone (an undecided step counts as not certified); the final
        certificate of Theorems 2 and 4 uses `fallback` too.

    Returns
    -------
    Synthesis

    Raises
    ------
    ValueError
        A nominal point outside the box, a law that does not match the
        controller ``build`` makes, a matrix not affine in a parameter, an
        objective the law's theorem cannot certify, bad options.
    TypeError
        Unknown keywords, a `phi` that is not a Transform.

    Examples
    --------
    ``x' = a x + u`` for ``a`` in ``[-1, 1]`` (see :class:`Synthesis` for Theorem 3); Theorem 2,
    the gain of the smallest certified ``|u|`` for ``|f| <= 0.5`` on a box of ``D``:

    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    >>> def build(p, ctrl):
    ...     plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]], D=[[p["d"]]])
    ...     return cb.closed_loop(plant, phi, ctrl), [0.5]
    >>> syn = cb.synthesize(build, {"d": (0.0, 1.0)}, phi, law="state_feedback",
    ...                         objective="input", f_bound=0.5, T=5.0)
    >>> syn.status, round(syn.gains["K"], 3), round(syn.value, 3)
    ('certified', 0.455, 1.0)
    """
    started = time.perf_counter()
    gain_bound, resolution, iterations = _options(law, objective, gain_bound, resolution,
                                                  iterations, phi)
    box = _as_box(space)
    nominal = _check_nominal(box, box.center() if nominal is None else nominal)
    point = dict(box.center(), **nominal)
    model = _probe(build, point, phi.v)
    design = {"A": model.A, "B": model.B, "L": model.L}
    gains = _default_gains(law, model, initial)
    ctrl = _check_law(build, point, law, gains, design)
    check_affinity(lambda p: build(p, ctrl), space, seed=seed)
    common = dict(box=box, nominal=nominal, law=law, objective=objective, design=design,
                  margin=margin, solver=solver, fallback=fallback,
                  solver_options=solver_options, seed=seed)
    if law == "output_feedback":
        if objective == "input":
            raise ValueError(
                "objective='input' needs a certified bound on u = K1 y + K2 eps along the "
                "trajectory; Theorem 3's (5_Th2) bounds V only while theta stays in its box, and "
                "no invariant set closes that argument (docs/certificates.md, 'Boxes are not "
                "the end'), so no peak |u| is certified: use objective='box' or 'margin'")
        out = _output_feedback(build, gains, gain_bound=gain_bound, resolution=resolution,
                               iterations=iterations, phi=phi, T1=T1, T2=T2, theta=theta, T=T,
                               alpha=alpha, convention=convention, reduce=reduce, **common)
    else:
        for name, value in (("T1", T1), ("T2", T2), ("theta", theta)):
            if value is not None:
                raise ValueError(f"{name} belongs to (5_Th2) of Theorem 3; law={law!r} uses "
                                 "LMI_Th02, which holds for every theta")
        out = _lmi_th02(build, gains, gain_bound=gain_bound, resolution=resolution, phi=phi,
                        f_bound=f_bound, T=T, alpha=alpha, **common)
    return dataclasses.replace(out, elapsed=time.perf_counter() - started)


# -- Theorem 3 --------------------------------------------------------------------------------
def _hypotheses3(witness, alpha):
    lines = ["(5_Th2) with P = diag(P1, P2), P2 diagonal (the structure under which T1, T2 "
             "are searched): any zero z of (A + G Delta, B, L), ||Delta|| <= C, needs "
             f"Re z < -alpha/2 = {-alpha / 2:g} (ctrlbounds.lmi.witness)",
             "(5_Th2) on the corridor's bounded theta box: V is bounded while theta stays in it "
             "(no invariance, docs/certificates.md)"]
    if witness is not None:
        lines.append("no gain certifies a box containing: " + witness.describe())
    return tuple(lines)


def _output_feedback(build, gains, *, box, nominal, law, objective, design, gain_bound,
                     resolution, iterations, phi, T1, T2, theta, T, alpha, convention, reduce,
                     margin, solver, fallback, solver_options, seed):
    from ..lmi.synthesis3 import Search, largest_alpha, largest_scale

    alpha = DEFAULT_ALPHA3 if alpha is None else as_positive("alpha", alpha)
    sign = convention_sign(convention)
    ctrl = _controller(law, gains, design)
    built = lambda p: build(p, ctrl)  # noqa: E731 - the models do not depend on the gains
    evaluator = _Evaluator(built, _plant_quantities)
    pts, theta_note = _theta_points(theta, T, [phi], phi.v)
    searched = T1 is None and T2 is None
    if not searched:
        from ..lmi._inputs import analysis_matrices

        T1, T2 = analysis_matrices(evaluator.blocks(dict(box.center(), **nominal))[0], T1, T2)
    rng = np.random.default_rng(seed)
    cache = {}

    def models_at(s):
        if s not in cache:
            scaled = box if s is None else _as_box(_as_space(_scaled(box, nominal, s),
                                                             box.choices))
            points, models, _, _, notes = _vertex_models(built, scaled, rng, reduce)
            cache[s] = (models, pts, points, scaled)
        return cache[s][:2]

    search = Search(models_at, alpha, sign, convention, margin, gain_bound, searched, T1, T2,
                    solver, solver_options)
    K1, K2 = np.asarray(gains["K1"], float), np.asarray(gains["K2"], float)
    if objective == "box":
        cap, witness = scale_cap(lambda p: evaluator.blocks(p)[0], box, nominal, alpha)
        if cap == 0.0:
            return _nmp(law, objective, gains, witness, alpha, design, "the nominal plant")
        scale, state, history = largest_scale(search, K1, K2, s_cap=cap, resolution=resolution,
                                              iterations=iterations)
        key, value, limit = scale, scale, cap
    else:
        witness = witness_at(lambda p: evaluator.blocks(p)[0], box, nominal, None)
        bound = None if witness is None else -2.0 * witness.zero.real
        if bound is not None and bound <= 0:
            return _nmp(law, objective, gains, witness, alpha, design, "the box")
        state, history = largest_alpha(search, None, K1, K2, iterations=iterations)
        key, scale, limit = None, 1.0, bound
        value = None if state is None else float(state["alpha"])
    hypotheses = _hypotheses3(witness, alpha)
    log = tuple(search.log)
    if state is None or (objective == "margin" and state["alpha"] <= 0) or \
            (objective == "box" and state["alpha"] < alpha):
        message = (f"no certificate found at the nominal point with the starting gains and "
                   f"{iterations} alternations (theta: {theta_note})")
        return Synthesis(law, objective, "not_certified", gains, None, None, 0.0, history,
                         value=value, limit=limit, witness=witness, hypotheses=hypotheses,
                         message=message, log=log, design=design)
    models_at(key)
    _, _, points, scaled = cache[key]
    cert = search.certificate(key, state)
    vertices, cols = _vertex_table(points, scaled.names)
    cert = dataclasses.replace(cert, parameters=cols, vertices=vertices,
                               blocks=len(points) * len(pts))
    new_gains = {"K1": state["K1"], "K2": state["K2"]}
    status = "certified" if cert.feasible else "not_certified"
    certified_space = _as_space(scaled.intervals, scaled.choices) if cert.feasible else None
    message = (f"{len(search.log)} SDPs; theta: {theta_note}; "
               + (f"no gains certify a scale above {limit:.6g} (witness)" if limit is not None
                  and objective == "box" else ""))
    return Synthesis(law, objective, status, new_gains, cert, certified_space, scale, history,
                     value=value, limit=limit, witness=witness, hypotheses=hypotheses,
                     message=message, log=log, design=design)


def _nmp(law, objective, gains, witness, alpha, design, where):
    message = (f"{where} contains a plant that no gain of the law certifies (not searched): "
               f"{witness.describe()}")
    return Synthesis(law, objective, "nonminimum_phase", gains, None, None, 0.0, (),
                     value=None, limit=0.0, witness=witness,
                     hypotheses=_hypotheses3(witness, alpha), message=message, design=design)


# -- Theorems 2 and 4 ----------------------------------------------------------------------------
def _lmi_th02(build, gains, *, box, nominal, law, objective, design, gain_bound, resolution,
              phi, f_bound, T, alpha, margin, solver, fallback, solver_options, seed):
    opts = dict(margin=margin, solver=solver, fallback=fallback, solver_options=solver_options,
                seed=seed)
    space = _as_space(box.intervals, box.choices)
    hypotheses = ("LMI_Th02 holds for every theta and every K > alpha (ERRATA.md 6)",)
    if law == "relative_degree":
        hypotheses += ("not certified: mu < mu_0 (Theorem 4's mu_0 is not computable)",
                       "A Hurwitz and R(p) Hurwitz (ERRATA.md 15); only D may vary")
        if objective == "input":
            raise ValueError("objective='input' is not certifiable for law='relative_degree': "
                             "Theorem 4 holds for mu < mu_0, and mu_0 is not computable, so no "
                             "bound on u is certified; use objective='box' or 'margin'")
    else:
        hypotheses += ("zero dynamics of (A, B, L) Hurwitz on the box (ERRATA.md 5)",)
    K = float(gain_bound) if objective == "margin" else float(gains["K"])
    if objective == "input":
        return _input2(build, gains, box=box, law=law, design=design, gain_bound=gain_bound,
                       phi=phi, f_bound=f_bound, T=T, hypotheses=hypotheses, **opts)
    gains = dict(gains, K=K)
    ctrl = _controller(law, gains, design)
    certify = dict(opts, alpha=alpha, K=K if law == "relative_degree" else None)
    if objective == "box":
        scale, certified_space, cert = largest_certified_box(
            lambda p: build(p, ctrl), space, nominal, resolution=resolution, **certify)
        history, value = (scale,), scale
    else:
        cert = certify_box(lambda p: build(p, ctrl), space, **certify)
        scale, certified_space = (1.0, space) if cert.feasible else (0.0, None)
        history, value = (cert.alpha,), cert.alpha
    status = "certified" if cert.feasible else "not_certified"
    message = (f"K = {K:g} ({'the gain bound: sqrt(beta/alpha) = 1/K is smallest' if objective == 'margin' else 'as given: the certificate does not depend on K beyond K > alpha'}); "
               f"{cert.message}")
    return Synthesis(law, objective, status, gains, cert, certified_space, scale, history,
                     value=value, hypotheses=hypotheses, message=message, design=design)


def _input2(build, gains, *, box, law, design, gain_bound, phi, f_bound, T, hypotheses, margin,
            solver, fallback, solver_options, seed):
    from ..lmi.synthesis2 import best_gain, input_terms, peak_input_bound

    if f_bound is None:
        raise ValueError("objective='input' needs f_bound=, a bound on sup |f| of the disturbance")
    f_bound = as_positive("f_bound", f_bound, strict=False)
    if T is None:
        raise ValueError("objective='input' needs T=, the horizon (or time grid) of the corridor")
    t = np.linspace(0.0, float(T), 401) if np.ndim(T) == 0 else np.asarray(T, dtype=float)
    ctrl = _controller(law, gains, design)
    evaluator = _Evaluator(lambda p: build(p, ctrl), _plant_quantities)
    points = [dict(box.center(), **c) for c in _corners(box, list(box.intervals))]
    cases = [evaluator.blocks(p)[0] for p in points]
    for name in ("A", "B", "L"):
        first = getattr(cases[0], name)
        if any(not np.allclose(getattr(m, name), first) for m in cases[1:]):
            raise ValueError(f"objective='input' bounds |u| over a box of D only (the bound is "
                             f"convex in D, so its vertices cover the box); {name} varies here")
    if cases[0].m != 1 or cases[0].v != 1:
        raise ValueError(f"Theorem 2 is stated for m = v = 1, got m={cases[0].m}, v={cases[0].v}")
    x0s = [np.asarray(case_blocks(build(dict(p), ctrl))[3], dtype=float) for p in points]
    terms = [input_terms(m, phi, x0, t, f_bound) for m, x0 in zip(cases, x0s)]
    K0 = float(gains["K"])
    K = best_gain(terms, phi, t, gain_bound, f_bound, margin)
    opts = dict(margin=margin, solver=solver, fallback=fallback, solver_options=solver_options)
    start = max(peak_input_bound(tm, phi, t, K0, f_bound, **opts)[0] for tm in terms)
    results = [peak_input_bound(tm, phi, t, K, f_bound, **opts) for tm in terms]
    value = max(r[0] for r in results)
    if start < value:  # never worse than the starting gain
        K, value = K0, start
        results = [peak_input_bound(tm, phi, t, K, f_bound, **opts) for tm in terms]
    best = dict(gains, K=K)
    cert = certify_box(lambda p: build(p, _controller(law, best, design)),
                       _as_space(box.intervals, box.choices), alpha=0.5 * K, seed=seed,
                       **opts)
    status = "certified" if cert.feasible and np.isfinite(value) else "not_certified"
    history = (start, value)
    message = (f"K = {K:.6g} minimizes the certified bound sup|u| <= {value:.6g} over "
               f"{len(points)} vertices (|f| <= {f_bound:g}; from {start:.6g} at K = {K0:g}); "
               f"|eps| <= {max(r[1] for r in results):.6g}; {cert.message}")
    return Synthesis(law, "input", status, best, cert,
                     _as_space(box.intervals, box.choices) if cert.feasible else None, 1.0,
                     history, value=value, hypotheses=hypotheses + (
                         "|f| <= f_bound; sup over t on the grid of T",), message=message,
                     design=design)
