"""Which hypotheses of its theorem each case of a sweep satisfies.

``cb.sweep(..., hypotheses=True)`` checks, for every case whose plant and
controller are matrices, the structural hypotheses of the theorem the
controller comes from (:func:`~ctrlbounds.lmi._cases.theorem_of`), exactly
where a formula exists and in numpy, vectorized over the cases of a chunk:

======================  =====================================================
``minimum_phase``       zero dynamics stable: ``eig(W'(I - B (LB)^-1 L) A W)``
                        (Theorems 2, 3; ERRATA.md 5), the zeros of ``R(p)``
                        (Theorem 4; ERRATA.md 15); the zeros are kept
``lb_rank_sign``        Theorem 2: ``L B`` invertible, ``K = -L B De > 0``;
                        Theorem 3: ``rank L B = v`` and ``L B K2`` Hurwitz;
                        Theorem 4: the plant's high-frequency gain
                        ``L A^(rho-1) B`` has the sign the law assumes
``law_hurwitz``         Theorem 3: ``A + B K1 L`` Hurwitz (the paper's design
                        rule after (5_2)); Theorem 4: the filter's poles
``law_matches_plant``   Theorem 2: ``L A + L B Dx = 0`` (the law (2_6) was
                        built on this plant); Theorem 4: the law vanishes at
                        the plant's poles (``Q(p) = det(pI - A)``) and has
                        a pole at each zero of the plant (``1/R(p)``)
``plant_hurwitz``       Theorem 4: ``A`` Hurwitz (assumed in section 6)
``controllable``        ``(A, B)`` (Theorems 3, 4)
``observable``          ``(L, A)`` (Theorems 3, 4)
``sector``              ``|phi(x, t)| <= C |x|`` at 64 states of the ball
                        ``|x| <= max_t |x(t)|`` the case visited (its surface
                        included) and times in ``[0, T]``; sampled: it can
                        refute the bound, not prove it (Theorem 3)
``lmi``                 optional (``hypotheses="lmi"``, one SDP per case):
                        (5_Th2), ``alpha = 0.01``, T1, T2 searched, one P on
                        the vertices of the case's theta box
                        ``[min_t, max_t] 1/dPhi/deps(0, t)`` over the output
                        times (eps = 0 covered at every time; Theorem 3);
                        LMI_Th02's closed form ``K > alpha = K/2`` (Theorem 2)
======================  =====================================================

Each value is True, False or None (the theorem does not have that
hypothesis, or the case has no matrices).  :data:`STATED` says which ones
each theorem states; the others are necessary for its conclusion (zero
dynamics: ``x`` bounded with ``y`` kept in the corridor needs them;
``L B K2`` Hurwitz: (5_Th2) on large theta boxes) or the paper's design rule.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..lmi._cases import law_transfer, theorem_of

__all__ = ["HYPOTHESES", "STATED", "HypothesisChecks", "check_cases"]

#: The hypothesis columns, in order.
HYPOTHESES = ("minimum_phase", "lb_rank_sign", "law_hurwitz", "law_matches_plant",
              "plant_hurwitz", "controllable", "observable", "sector", "lmi")

#: The hypotheses each theorem states (ERRATA.md 5: T exists iff minimum phase).
STATED = {
    "Theorem 2": ("minimum_phase", "lb_rank_sign", "law_matches_plant", "lmi"),
    "Theorem 3": ("controllable", "observable", "sector", "lmi"),
    "Theorem 4": ("minimum_phase", "lb_rank_sign", "law_hurwitz", "law_matches_plant",
                  "plant_hurwitz", "controllable", "observable"),
}

_RANK_TOL = 1e-10
#: Decay rate of the per-case (5_Th2) (Example 6's).
LMI_ALPHA = 0.01
_SAMPLES = 64


@dataclass(frozen=True, eq=False)
class HypothesisChecks:
    """The hypotheses of every case of a sweep (frozen).

    Attributes
    ----------
    theorem : tuple of (str or None)
        The theorem of each case's controller.
    values : dict
        ``name -> tuple`` of True, False or None per case, for each name of
        :data:`HYPOTHESES`.
    zeros : tuple of tuple of complex
        The zero dynamics of each case (empty where not computed).
    elapsed : float
        Seconds spent on the checks (summed over chunks).
    lmi : bool
        Whether the ``lmi`` column was computed.
    """

    theorem: tuple
    values: dict
    zeros: tuple
    elapsed: float
    lmi: bool = False

    def violated(self, i):
        """The names of the hypotheses case `i` violates."""
        return tuple(name for name in HYPOTHESES if self.values[name][i] is False)

    @classmethod
    def from_records(cls, records, elapsed, lmi):
        """From per-case dicts (what :func:`check_cases` returns)."""
        empty = {"theorem": None, "zeros": []}
        records = [empty if r is None else r for r in records]
        return cls(theorem=tuple(r.get("theorem") for r in records),
                   values={name: tuple(r.get(name) for r in records) for name in HYPOTHESES},
                   zeros=tuple(tuple(complex(re, im) for re, im in r.get("zeros", []))
                               for r in records),
                   elapsed=float(elapsed), lmi=bool(lmi))


def _hurwitz(M):
    """Batched: every eigenvalue of the ``(N, k, k)`` stack in the open left half plane."""
    if M.shape[-1] == 0:
        return np.ones(M.shape[0], dtype=bool)
    return np.all(np.linalg.eigvals(M).real < 0, axis=-1)


def _full_rank(M, rank):
    s = np.linalg.svd(M, compute_uv=False)
    return s[:, rank - 1] > _RANK_TOL * np.maximum(s[:, 0], 1e-300)


def _kalman(A, B):
    n = A.shape[-1]
    blocks, power = [B], B
    for _ in range(n - 1):
        power = A @ power
        blocks.append(power)
    return np.concatenate(blocks, axis=-1)


def _zero_dynamics(A, B, L):
    """``(ok, zeros)``: LB invertible mask and ``eig(W' A0 W)`` per case (batched)."""
    N, n, _ = A.shape
    v = L.shape[1]
    LB = L @ B
    if LB.shape[1] != LB.shape[2]:
        return np.zeros(N, dtype=bool), np.full((N, 0), np.nan)
    ok = _full_rank(LB, v)
    safe = np.where(ok[:, None, None], LB, np.eye(v))
    A0 = (np.eye(n) - B @ np.linalg.solve(safe, L)) @ A
    cache, W = {}, []
    for Li in L:
        key = Li.tobytes()
        if key not in cache:
            cache[key] = scipy.linalg.null_space(Li)
        W.append(cache[key])
    W = np.stack(W)
    Z = np.swapaxes(W, 1, 2) @ A0 @ W
    zeros = np.linalg.eigvals(Z) if Z.shape[-1] else np.zeros((N, 0), dtype=complex)
    return ok, zeros


def _group(cases):
    groups = {}
    for i, case in enumerate(cases):
        if case is None:
            continue
        model, law, _ = case
        theorem = theorem_of(law)
        key = (theorem, model.n, model.m, model.v, law.order)
        groups.setdefault(key, []).append(i)
    return groups


def _common(records, idx, A, B, L):
    ctrb = _full_rank(_kalman(A, B), A.shape[-1])
    obsv = _full_rank(_kalman(np.swapaxes(A, 1, 2), np.swapaxes(L, 1, 2)), A.shape[-1])
    for j, i in enumerate(idx):
        records[i]["controllable"] = bool(ctrb[j])
        records[i]["observable"] = bool(obsv[j])


def _theorem23(records, idx, cases, theorem):
    models = [cases[i][0] for i in idx]
    laws = [cases[i][1] for i in idx]
    A = np.stack([m.A for m in models])
    B = np.stack([m.B for m in models])
    L = np.stack([m.L for m in models])
    De = np.stack([law.De for law in laws])
    ok, zeros = _zero_dynamics(A, B, L)
    LB = L @ B
    minimum_phase = np.all(zeros.real < 0, axis=-1) if zeros.size else np.ones(len(idx), bool)
    if theorem == "Theorem 2":
        Dx = np.stack([law.Dx for law in laws])
        gain = -(LB @ De)
        sign = ok & _hurwitz(-gain)
        residual = L @ A + LB @ Dx
        scale = np.maximum(1.0, np.abs(L @ A).max(axis=(1, 2)))
        matches = np.abs(residual).max(axis=(1, 2)) <= 1e-9 * scale
        for j, i in enumerate(idx):
            records[i].update(lb_rank_sign=bool(sign[j]), law_matches_plant=bool(matches[j]))
    else:
        v = L.shape[1]
        K1 = np.stack([law.Dy if law.Dy is not None else np.zeros((law.m, v)) for law in laws])
        rank = _full_rank(LB, v)
        sign = rank & _hurwitz(LB @ De)
        law = _hurwitz(A + B @ K1 @ L)
        for j, i in enumerate(idx):
            records[i].update(lb_rank_sign=bool(sign[j]), law_hurwitz=bool(law[j]))
        _common(records, idx, A, B, L)
    for j, i in enumerate(idx):
        records[i]["minimum_phase"] = bool(minimum_phase[j]) if ok[j] else None
        records[i]["zeros"] = [[float(z.real), float(z.imag)] for z in zeros[j]] if ok[j] else []


def _theorem4(records, idx, cases):
    for i in idx:
        model, law, _ = cases[i]
        A, B, L = model.A, model.B, model.L
        n = model.n
        pencil = np.block([[A, B], [L, np.zeros((1, 1))]])
        E = np.block([[np.eye(n), np.zeros((n, 1))], [np.zeros((1, n + 1))]])
        with np.errstate(all="ignore"):
            gen = scipy.linalg.eigvals(pencil, E)
        zeros = gen[np.isfinite(gen) & (np.abs(gen) < 1e12)]
        poles = np.linalg.eigvals(A)
        C = law_transfer(law, poles)
        ref = np.abs(law_transfer(law, [1j])).max()
        markov = [float((L @ np.linalg.matrix_power(A, k) @ B)[0, 0]) for k in range(n)]
        big = max(abs(x) for x in markov) or 1.0
        lead = next((x for x in markov if abs(x) > 1e-9 * big), 0.0)
        law_poles = np.linalg.eigvals(law.Ac)
        divides_R = all(np.min(np.abs(law_poles - z)) <= 1e-6 * max(1.0, abs(z)) for z in zeros)
        records[i].update(
            minimum_phase=bool(np.all(zeros.real < 0)),
            zeros=[[float(z.real), float(z.imag)] for z in zeros],
            lb_rank_sign=bool(lead * -float(law.De[0, 0]) > 0),
            law_hurwitz=bool(np.all(law_poles.real < 0)),
            law_matches_plant=bool(np.abs(C).max() <= 1e-6 * max(1.0, ref) and divides_R),
            plant_hurwitz=bool(np.all(poles.real < 0)))
    _common(records, idx, np.stack([cases[i][0].A for i in idx]),
            np.stack([cases[i][0].B for i in idx]), np.stack([cases[i][0].L for i in idx]))


def _sector(records, cases, radii, horizon, rng):
    """``|phi(x, t)| <= C |x|`` at sampled states of each case's visited ball."""
    from ..families.structure import structure_key
    from ..engine.batch import BatchNonlinearity

    groups = {}
    for i, case in enumerate(cases):
        if case is None or case[0].G is None:
            continue
        if not np.isfinite(radii[i]):
            continue
        model = case[0]
        groups.setdefault((structure_key(model.nonlinearity), model.n, model.k), []).append(i)
    for (_, n, k), idx in groups.items():
        phi = BatchNonlinearity(cases[idx[0]][0].nonlinearity, n, k)
        directions = rng.normal(size=(n, _SAMPLES))
        directions /= np.linalg.norm(directions, axis=0)
        scale = np.concatenate([[1.0], rng.uniform(0.0, 1.0, _SAMPLES - 1) ** (1.0 / n)])
        unit = directions * scale                                    # (n, S), |.| <= 1
        R = np.array([radii[i] for i in idx])
        X = (unit[:, None, :] * R[None, :, None]).reshape(n, -1)     # (n, cases * S)
        t = np.tile(rng.uniform(0.0, horizon, _SAMPLES), len(idx))
        with np.errstate(all="ignore"):
            values = phi(X, t).reshape(k, len(idx), _SAMPLES)
        lhs = np.linalg.norm(values, axis=0)
        C = np.array([cases[i][0].sector for i in idx])
        rhs = C[:, None] * np.linalg.norm(X.reshape(n, len(idx), _SAMPLES), axis=0)
        ok = np.all(lhs <= rhs * (1 + 1e-12) + 1e-300, axis=1)
        for j, i in enumerate(idx):
            records[i]["sector"] = bool(ok[j])


def _lmi(records, cases, T):
    """(5_Th2) with one P on the case's theta box, T1, T2 searched (one SDP per case)."""
    from ..lmi import box_vertices, theorem2_beta_min, theta_bounds
    from ..lmi.box_sdp import solve_box

    for i, case in enumerate(cases):
        if case is None:
            continue
        model, law, phi = case
        theorem = records[i]["theorem"]
        if theorem == "Theorem 3":
            K1 = law.Dy if law.Dy is not None else np.zeros((law.m, model.v))
            try:
                bounds = theta_bounds(phi, T)
                pts = box_vertices(bounds.floor, bounds.need)
                cert = solve_box([model], K1, law.De, None, None, pts, LMI_ALPHA, -1.0,
                                 "(2_8)", margin=1e-6, bound=1e6, solver="CLARABEL",
                                 fallback="SCS", solver_options=None)
                records[i]["lmi"] = bool(cert.feasible)
            except (ValueError, np.linalg.LinAlgError):
                records[i]["lmi"] = None
        elif theorem == "Theorem 2" and model.v == 1:
            K = float(-(model.L @ model.B @ law.De)[0, 0])
            records[i]["lmi"] = bool(K > 0 and np.isfinite(theorem2_beta_min(K, K / 2)))


def check_cases(cases, outcomes, T, *, lmi=False, seed=0):
    """The hypotheses of each case: a list of JSON-ready dicts (or None).

    Parameters
    ----------
    cases : list of (PlantModel, LinearLaw, Transform) or None
        None for a case without matrices (user blocks) or that failed to build.
    outcomes : list of CaseOutcome or None
        For the visited region (``max_abs_x``).
    T : ndarray
        The sweep's output times.
    lmi : bool
        Also solve the pointwise LMI (one SDP per Theorem 3 case).
    seed : int
        Seed of the sampled states of the sector check.

    Returns
    -------
    list of dict
        ``{"theorem": ..., name: True/False/None, ..., "zeros": [[re, im], ...]}``.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> plant = cb.linear_plant([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 1.0]])
    >>> loop = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic"),
    ...                       cb.output_feedback([[0.0]], [[-1.0]]))
    >>> spec = loop.spec
    >>> record = check_cases([(spec.model, spec.law, spec.transform)], [None], [0.0, 1.0])[0]
    >>> record["theorem"], record["minimum_phase"], record["zeros"]
    ('Theorem 3', True, [[-1.0, 0.0]])
    """
    records = [None if c is None else {name: None for name in HYPOTHESES} for c in cases]
    for i, case in enumerate(cases):
        if case is not None:
            records[i]["theorem"] = theorem_of(case[1])
            records[i]["zeros"] = []
    for (theorem, *_), idx in _group(cases).items():
        if theorem in ("Theorem 2", "Theorem 3"):
            _theorem23(records, idx, cases, theorem)
        elif theorem == "Theorem 4":
            _theorem4(records, idx, cases)
    radii = np.array([getattr(o, "max_abs_x", np.nan) if o is not None else np.nan
                      for o in outcomes], dtype=float)
    T = np.asarray(T, dtype=float)
    _sector(records, cases, radii, float(T[-1]), np.random.default_rng(seed))
    if lmi:
        _lmi(records, cases, T)
    return records


def timed_check(cases, outcomes, T, *, lmi=False):
    """:func:`check_cases` and its wall time."""
    started = time.perf_counter()
    records = check_cases(cases, outcomes, T, lmi=lmi)
    return records, time.perf_counter() - started
