"""Tests of ctrlbounds.baselines: each law against a hand-written solve_ivp of its formula.

The two plants are not the paper's: scalar nonlinear plants ``y' = a(t, y) +
b u + f(t)`` far from zero (around 100 and around -50), tracking references
with kinks inside shrinking funnels.  The reference solutions below are
written from the published formulas with the corridor's r, psi and their
derivatives in closed form (never through ctrlbounds' corridor objects),
integrated between the kinks.
"""

from dataclasses import dataclass

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ctrlbounds as cb
from ctrlbounds.baselines import Baseline, blf, cbf_filter, funnel, funnel_gain, input_gain, ppc
from ctrlbounds.baselines.cbf import _QP, _constraints, _project
from ctrlbounds.baselines.base import FLOOR, tube

T_END = 6.0
TIMES = np.linspace(0.0, T_END, 301)
TOL = {"rtol": 1e-11, "atol": 1e-12}


@dataclass(frozen=True)
class Case:
    """A plant ``y' = a(t, y) + b u + f(t)`` with a kinked reference inside a funnel."""

    name: str
    a: object
    b: float
    f: object
    knots: tuple          # (times, values) of the piecewise linear reference
    g0: float             # psi(t) = (g0 - g_inf) e^{-rate t} + g_inf
    g_inf: float
    rate: float
    y0: float

    def r(self, t):
        return np.interp(t, *self.knots)

    def dr(self, t):
        tk, rk = (np.asarray(v, float) for v in self.knots)
        j = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tk.size - 2)
        return 0.0 if t >= tk[-1] else (rk[j + 1] - rk[j]) / (tk[j + 1] - tk[j])

    def psi(self, t):
        return (self.g0 - self.g_inf) * np.exp(-self.rate * t) + self.g_inf

    def dpsi(self, t):
        return -self.rate * (self.g0 - self.g_inf) * np.exp(-self.rate * t)

    def corridor(self):
        return cb.reference_corridor(self.knots, cb.funnel(self.g0, self.g_inf, self.rate),
                                     check_times=TIMES)

    def plant(self):
        return ct.nlsys(lambda t, x, u, p: [self.a(t, x[0]) + self.b * u[0] + u[1]],
                        lambda t, x, u, p: [x[0]], states=1, inputs=["u[0]", "f[0]"],
                        outputs=["y[0]"], name=f"plant_{self.name}")

    def by_hand(self, u_of, extra=(), rhs_extra=None):
        """``y(TIMES)`` of ``y' = a + b u + f`` with ``u = u_of(t, y, z)``, between the kinks."""
        def rhs(t, s):
            y, z = s[0], s[1:]
            u = u_of(t, y, z)
            dz = [] if rhs_extra is None else rhs_extra(t, y, z)
            return [self.a(t, y) + self.b * u + self.f(t), *dz]

        edges = [0.0] + [k for k in self.knots[0] if 0 < k < T_END] + [T_END]
        state, out = np.array([self.y0, *extra], float), np.empty(TIMES.size)
        for lo, hi in zip(edges[:-1], edges[1:]):
            sol = solve_ivp(rhs, (lo, hi), state, method="LSODA", dense_output=True, **TOL)
            pick = (TIMES >= lo) & (TIMES <= hi)
            out[pick] = sol.sol(TIMES[pick])[0]
            state = sol.y[:, -1]
        return out


CASES = [
    Case("around_100", a=lambda t, y: 0.3 * (y - 100.0) + 0.5 * np.sin(y), b=2.0,
         f=lambda t: 0.2 * np.sin(3 * t),
         knots=((0.0, 2.0, 4.0, 10.0), (100.0, 100.0, 101.0, 101.0)),
         g0=1.0, g_inf=0.2, rate=1.0, y0=100.5),
    Case("around_minus_50",
         a=lambda t, y: 0.2 * (y + 50) - 0.05 * (y + 50) ** 3 + 0.3 * np.cos(2 * t),
         b=1.5, f=lambda t: 0.1 * np.cos(t),
         knots=((0.0, 1.0, 3.0, 5.0, 10.0), (-50.0, -49.5, -49.5, -50.2, -50.2)),
         g0=1.5, g_inf=0.3, rate=0.7, y0=-50.8),
]


def _simulate(case, ctrl):
    clsys = cb.closed_loop(case.plant(), cb.eps_transform(case.corridor()), ctrl)
    return cb.simulate(clsys, TIMES, f=case.f, x0=[case.y0], **TOL)


def _eps(case, t, y):
    """The logistic transform's eps, ``ln((y - lower)/(upper - y))``."""
    e, psi = y - case.r(t), case.psi(t)
    return np.log((psi + e) / (psi - e))


# -- the published formulas, written out -------------------------------------------------


def funnel_by_hand(case, k0):
    """IRS (2002): ``u = -k0 e / (1 - (e/psi)^2)``."""
    def u(t, y, z):
        e = y - case.r(t)
        return -k0 * e / (1 - (e / case.psi(t)) ** 2)
    return case.by_hand(u)


def ppc_by_hand(case, k):
    """Bechlioulis & Rovithakis (2014): ``u = -k ln((1 + e/psi)/(1 - e/psi))``."""
    def u(t, y, z):
        xi = (y - case.r(t)) / case.psi(t)
        return -k * np.log((1 + xi) / (1 - xi))
    return case.by_hand(u)


def blf_by_hand(case, k, beta):
    """Tee, Ge, Tay (2009) / Tee, Ren, Ge (2011): ``u = (-a + r' - (k + kbar) e)/b``."""
    def u(t, y, z):
        kbar = np.sqrt((case.dpsi(t) / case.psi(t)) ** 2 + beta)
        return (-case.a(t, y) + case.dr(t) - (k + kbar) * (y - case.r(t))) / case.b
    return case.by_hand(u)


def cbf_by_hand(case, gamma):
    """Ames et al. (2017), one input, around ``u_nom = 4 - 0.2 eps - xi``, ``xi' = eps``."""
    def u(t, y, z):
        r, psi, dr, dpsi = case.r(t), case.psi(t), case.dr(t), case.dpsi(t)
        up, lo = r + psi, r - psi
        u_nom = 4.0 - 0.2 * _eps(case, t, y) - z[0]
        h = (up - y) * (y - lo)
        dup, dlo, a = dr + dpsi, dr - dpsi, case.a(t, y)
        dh_free = (dup - a) * (y - lo) + (up - y) * (a - dlo)   # h' at u = 0 (no disturbance)
        dh_du = ((up - y) - (y - lo)) * case.b
        slack = -gamma * h - dh_free - dh_du * u_nom
        return u_nom if slack <= 0 else u_nom + slack / dh_du
    return case.by_hand(u, extra=[0.0], rhs_extra=lambda t, y, z: [_eps(case, t, y)])


def _pi_on_eps():
    return ct.nlsys(lambda t, x, w, p: [w[0]], lambda t, x, w, p: [4.0 - 0.2 * w[0] - x[0]],
                    states=["xi"], inputs=["eps[0]"], outputs=["u[0]"], name="pi")


LAWS = {
    "funnel": (lambda case: funnel(case.corridor(), k0=0.8),
               lambda case: funnel_by_hand(case, 0.8)),
    "ppc": (lambda case: ppc(case.corridor(), k=1.5), lambda case: ppc_by_hand(case, 1.5)),
    "blf": (lambda case: blf(case.corridor(), case.b, a=case.a, k=2.0, beta=0.2),
            lambda case: blf_by_hand(case, 2.0, 0.2)),
    "cbf": (lambda case: cbf_filter(_pi_on_eps(), case.corridor(), case.b, a=case.a, gamma=2.0),
            lambda case: cbf_by_hand(case, 2.0)),
}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
@pytest.mark.parametrize("law", sorted(LAWS))
def test_baseline_equals_its_published_formula(law, case):
    build, by_hand = LAWS[law]
    resp = _simulate(case, build(case))
    assert resp.inside and resp.t_exit is None
    np.testing.assert_allclose(resp.outputs["y[0]"], by_hand(case), rtol=0, atol=1e-7)


def test_the_cbf_filter_acts():
    """The filter changes the nominal input on the runs above (else they test nothing)."""
    for case in CASES:
        ctrl = cbf_filter(_pi_on_eps(), case.corridor(), case.b, a=case.a, gamma=2.0)
        resp = _simulate(case, ctrl)
        xi, eps = resp.states[-1], resp.outputs["eps[0]"]
        change = np.abs(resp.outputs["u[0]"] - (4.0 - 0.2 * eps - xi))
        assert resp.inside and change.max() > 1.0 and np.mean(change > 1e-9) > 0.2


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_funnel_gain_stays_finite_inside(case):
    corridor = case.corridor()
    resp = _simulate(case, funnel(corridor, k0=0.8))
    k = funnel_gain(resp, corridor, 0.8)
    e = resp.outputs["y[0]"] - case.r(TIMES)
    assert resp.inside and np.all(np.isfinite(k)) and np.all(k >= 0.8)
    np.testing.assert_allclose(k[0], 0.8 / (1 - (e / case.psi(TIMES)) ** 2), rtol=1e-8)
    np.testing.assert_allclose(resp.outputs["u[0]"], -k[0] * e, rtol=1e-8, atol=1e-9)


class _Samples:
    """A response-like object: ``y`` at ``t = 0``."""

    def __init__(self, y):
        self.time, self._y = np.zeros(len(y)), np.array([y], float)

    def signal(self, prefix):
        return self._y


def test_funnel_gain_grows_to_its_floor_at_a_bound():
    """Near a bound k grows as the formula; on and beyond it the floor keeps it finite."""
    with np.errstate(all="raise"):
        k = funnel_gain(_Samples([100.0, 100.999999, 101.0, 101.5]), cb.Corridor(99.0, 101.0))[0]
    np.testing.assert_allclose(k[:2], [1.0, 1 / (1 - 0.999999 ** 2)], rtol=1e-6)
    np.testing.assert_allclose(k[2], 1 / (4 * FLOOR), rtol=1e-12)  # psi^2 / (2 psi 2 psi FLOOR)
    assert k[3] > 0 and np.isfinite(k[3])


@pytest.mark.parametrize("make", [lambda c: funnel(c), lambda c: ppc(c), lambda c: blf(c, 1.0),
                                  lambda c: cbf_filter(PUSH, c, 1.0)],
                         ids=["funnel", "ppc", "blf", "cbf"])
def test_laws_stay_finite_on_and_beyond_a_bound(make):
    ctrl = make(cb.Corridor(99.0, 101.0))
    with np.errstate(all="raise"):
        for y in (99.0, 101.0, 98.0, 102.0):
            assert np.all(np.isfinite(ctrl.output(0.0, [], [y])))


# -- ppc is u = -k eps, Theorem 3's law (5_2) with K1 = 0 ---------------------------------


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_ppc_is_theorem3_with_K1_zero(case):
    corridor, k = case.corridor(), 1.5
    law = ppc(corridor, k=k)
    theorem3 = cb.output_feedback([[0.0]], [[-k]])          # u = K1 y + gamma K2 eps, K1 = 0
    phi = cb.eps_transform(corridor, sigmoid="logistic")
    rng = np.random.default_rng(1)
    for t in rng.uniform(0, T_END, 20):
        y = corridor.lower(t) + corridor.width(t) * rng.uniform(1e-9, 1 - 1e-9)
        np.testing.assert_allclose(law.output(t, [], y),
                                   theorem3.output(t, [], np.concatenate([y, phi.inverse(y, t)])),
                                   rtol=1e-12, atol=1e-12)
    ours = _simulate(case, law)
    clsys = cb.closed_loop(case.plant(), phi, theorem3)
    theirs = cb.simulate(clsys, TIMES, f=case.f, x0=[case.y0], **TOL)
    np.testing.assert_allclose(ours.outputs["y[0]"], theirs.outputs["y[0]"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(ours.outputs["u[0]"], -k * theirs.outputs["eps[0]"], rtol=1e-7,
                               atol=1e-7)


def test_ppc_reads_an_asymmetric_corridor_through_its_bounds():
    corridor = cb.reference_corridor(5.0, 0.1, 0.3)               # 4.9 < y < 5.3
    y = np.array([5.2])
    np.testing.assert_allclose(ppc(corridor, k=2.0).output(0.0, [], y),
                               -2.0 * np.log((y - 4.9) / (5.3 - y)), rtol=1e-12)


def test_funnel_tracks_an_asymmetric_corridor_about_its_midpoint():
    corridor = cb.reference_corridor(5.0, 0.1, 0.3)               # midpoint 5.1, psi = 0.2
    np.testing.assert_allclose(funnel(corridor).output(0.0, [], [5.1]), [0.0], atol=1e-12)
    tb = tube(corridor, 0.0, [5.0])
    np.testing.assert_allclose([tb.e[0], tb.psi[0]], [-0.1, 0.2], rtol=1e-12)


# -- the CBF-QP through cvxpy ----------------------------------------------------------------


def test_cbf_qp_with_two_outputs_equals_the_separable_closed_form():
    """With ``b`` diagonal the QP splits per channel: the one-constraint closed form each."""
    B = np.diag([2.0, 0.5])
    corridor = cb.Corridor([0.0, 10.0], [lambda t: 1.0 + 0 * t, 12.0])
    qp = _QP(2, 2)
    rng = np.random.default_rng(2)
    for _ in range(10):
        y = np.array([rng.uniform(0.05, 0.95), rng.uniform(10.1, 11.9)])
        u_nom, a = rng.normal(0, 5, 2), rng.normal(0, 1, 2)
        _, _, dlo, dup = corridor.evaluate(0.0)
        G, c = _constraints(tube(corridor, 0.0, y), 2.0, a, B, dlo, dup)
        expected = [_project(u_nom[i:i + 1], G[i:i + 1, i:i + 1], c[i:i + 1])[0] for i in range(2)]
        np.testing.assert_allclose(qp(u_nom, G, c), expected, rtol=1e-5, atol=1e-5)


# -- structure checks and bad input -------------------------------------------------------------


def _linear(A, B, C, name="lin"):
    return ct.ss(A, B, C, 0, inputs=["u[0]"], outputs=["y[0]"], name=name)


def test_input_gain_is_CB_for_a_linear_plant():
    plant = _linear([[0, 1], [-2, -3]], [[0], [4]], [[1, 0.5]])
    np.testing.assert_allclose(input_gain(plant, [0.3, -0.2]), [[2.0]], rtol=1e-9)


CORRIDOR = cb.Corridor(-1.0, 1.0)
REFUSALS = [
    (funnel(CORRIDOR), _linear([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], "double"),
     r"^funnel needs relative degree one \(d y'/du square and invertible\) of the plant, but "
     r"plant 'double' has d y'/du = \[\[0\.0\]\] at x0; for relative degree two use "
     r"cb\.relative_degree_feedback \(Theorem 4\)$"),
    (ppc(CORRIDOR), _linear([[-1]], [[-2]], [[1]], "flipped"),
     r"^ppc needs a positive high-frequency gain of the plant, but plant 'flipped' has "
     r"d y'/du = \[\[-2\.0\]\] at x0; feed the plant -u \(the law assumes y' grows with u\)$"),
    (blf(CORRIDOR, 3.0), _linear([[-1]], [[-2]], [[1]], "flipped"),
     r"^blf needs the sign of its model's b = \[\[3\.0\]\] of the plant, but plant 'flipped' "
     r"has d y'/du = \[\[-2\.0\]\] at x0$"),
]


@pytest.mark.parametrize("ctrl, plant, message", REFUSALS, ids=["rel-degree-two", "negative-hfg",
                                                                 "sign-of-b"])
def test_check_refuses_a_plant_outside_the_class(ctrl, plant, message):
    with pytest.raises(ValueError, match=message):
        ctrl.check(plant, np.zeros(plant.nstates))


def test_check_accepts_a_plant_of_the_class():
    plant = _linear([[-1]], [[2]], [[1]])
    for ctrl in (funnel(CORRIDOR), ppc(CORRIDOR), blf(CORRIDOR, 2.0)):
        assert isinstance(ctrl, Baseline) and ctrl.check(plant, [0.0]) is None


PUSH = ct.nlsys(None, lambda t, x, u, p: [1.0], inputs=["y[0]"], outputs=["u[0]"], name="push")

BAD = [
    (lambda: funnel(CORRIDOR, k0=0.0), ValueError, r"^k0 must be a finite number > 0, got 0\.0$"),
    (lambda: ppc(CORRIDOR, k=np.inf), ValueError, r"^k must be a finite number > 0, got inf$"),
    (lambda: funnel((-1, 1)), TypeError, r"^corridor must be a ctrlbounds\.Corridor, got tuple$"),
    (lambda: blf(CORRIDOR, 0.0), ValueError,
     r"^b = \[\[0\.0\]\] has rank below 1: u does not move every output through y' \(relative "
     r"degree above one\), so the law does not apply$"),
    (lambda: blf(CORRIDOR, [[1.0], [2.0]]), ValueError,
     r"^b must be a finite number or a \(1, m\) matrix \(y' = a\(t, y\) \+ b u for 1 "
     r"output\(s\)\), "
     r"got \[\[1\.0\], \[2\.0\]\]$"),
    (lambda: blf(CORRIDOR, 1.0, a=2.0), TypeError,
     r"^a must be a callable a\(t, y\) \(the drift of y' = a\(t, y\) \+ b u\) or None, got float$"),
    (lambda: blf(CORRIDOR, 1.0, beta=-1), ValueError,
     r"^beta must be a finite number > 0, got -1$"),
    (lambda: cbf_filter(lambda t: 0.0, CORRIDOR, 1.0), TypeError,
     r"^nominal must be a python-control IO system, got function$"),
    (lambda: cbf_filter(PUSH, CORRIDOR, [[1.0, 1.0]]), ValueError,
     r"^b has 2 column\(s\) but the nominal controller 'push' has 1 output\(s\) u\[i\]$"),
    (lambda: cbf_filter(PUSH, CORRIDOR, 1.0, gamma=0), ValueError,
     r"^gamma must be a finite number > 0, got 0$"),
    (lambda: funnel(CORRIDOR, 1.0, gain=2.0), TypeError, r"unexpected keyword argument 'gain'"),
]


@pytest.mark.parametrize("make, error, message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_input(make, error, message):
    with pytest.raises(error, match=message):
        make()
