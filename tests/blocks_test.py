"""Tests of ctrlbounds.blocks: plants, the eps-transform block, controllers, closed_loop."""

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ctrlbounds as cb
from ctrlbounds.blocks.transform_block import saturation_limit

import _examples as ex

RNG = np.random.default_rng(0)


def _sfb(A, B, L, K):
    """The law (2_6) by hand: ``u = -(LB)^-1 (L A x + K eps)``."""
    A, B, L = (np.asarray(M, float) for M in (A, B, L))
    K = K * np.eye(L.shape[0]) if np.ndim(K) == 0 else np.asarray(K, float)
    return lambda x, eps: -np.linalg.solve(L @ B, L @ A @ x + K @ eps)


# -- plants ---------------------------------------------------------------------------


def sector_plant(A, G, nonlinearity, B, L):
    """cb.sector_plant with the matrices in one tuple (its G and nonlinearity are keywords)."""
    return cb.sector_plant(A, B, L, G=G, nonlinearity=nonlinearity)


@pytest.mark.parametrize(
    "A, B, L, D",
    [(ex.A5, ex.B5, ex.L5, ex.D5), (ex.A7, ex.B7, ex.L7, ex.D7), (ex.AM, ex.BM, ex.LM, ex.DM)],
    ids=["example5", "example7", "mimo"],
)
def test_linear_plant_is_2_4(A, B, L, D):
    plant = cb.linear_plant(A, B, L, D=D)
    n, m, v, l = A.shape[0], B.shape[1], L.shape[0], D.shape[1]
    assert plant.input_labels == [f"u[{i}]" for i in range(m)] + [f"f[{j}]" for j in range(l)]
    assert plant.output_labels == [f"y[{k}]" for k in range(v)] + [f"x[{i}]" for i in range(n)]
    x, u, f = RNG.normal(size=n), RNG.normal(size=m), RNG.normal(size=l)
    np.testing.assert_allclose(plant.dynamics(0.3, x, np.concatenate([u, f])),
                               A @ x + B @ u + D @ f, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(plant.output(0.3, x, np.concatenate([u, f])),
                               np.concatenate([L @ x, x]), rtol=1e-14)
    np.testing.assert_array_equal(plant.model.A, A)


def test_linear_plant_without_disturbance_has_no_f_input():
    plant = cb.linear_plant(ex.A5, ex.B5, ex.L5)
    assert plant.input_labels == ["u[0]"] and plant.model.l == 0
    clsys = cb.closed_loop(plant, ex.loop("example5").phi, cb.state_feedback(ex.A5, ex.B5, ex.L5, 1))
    assert clsys.ninputs == 0


def test_sector_plant_is_5_1():
    plant = cb.sector_plant(ex.A6, ex.B6, ex.L6, G=ex.G6, nonlinearity=lambda x, t: np.sin(x), D=ex.D6)
    assert plant.output_labels == ["y[0]", "y[1]"]  # the state is unmeasured in (5_1)
    x, u, f = RNG.normal(size=3), RNG.normal(size=2), RNG.normal(size=1)
    np.testing.assert_allclose(
        plant.dynamics(1.0, x, np.concatenate([u, f])),
        ex.A6 @ x + ex.G6 @ np.sin(x) + ex.B6 @ u + ex.D6 @ f, rtol=1e-14, atol=1e-15,
    )
    np.testing.assert_allclose(plant.output(1.0, x, np.concatenate([u, f])), ex.L6 @ x, rtol=1e-14)


# -- the eps-transform block ---------------------------------------------------------------


def _corridor_values(phi, t):
    lo, up = float(phi.corridor.lower(t)[0]), float(phi.corridor.upper(t)[0])
    return lo, up, [
        -np.inf, -1e300, -10.0, 0.0, lo - 1e-9, lo, np.nextafter(lo, up), 0.5 * (lo + up),
        lo + 0.999 * (up - lo), np.nextafter(up, lo), up, up + 1e-12, 10.0, 1e300, np.inf,
    ]


@pytest.mark.parametrize("sigmoid", ["logistic", "rational", "exponential"])
@pytest.mark.parametrize("t", [0.0, 3.0])
def test_transform_system_is_finite_for_every_input(sigmoid, t):
    # Example 5's corridor (3.208, 4.01) at t = 0 excludes y = 0, the value
    # python-control feeds static blocks before a simulation starts.
    phi = cb.eps_transform(ex.corridor5(), sigmoid=sigmoid)
    block = cb.transform_system(phi)
    limit = float(saturation_limit(phi, t)[0])
    lo, up, values = _corridor_values(phi, t)
    assert lo > 0
    for y in values:
        eps = block.output(t, [], [y])
        assert eps.shape == (1,) and np.isfinite(eps[0]), (y, eps)
        assert abs(eps[0]) <= limit
        if y <= lo:
            assert eps[0] == -limit
        elif y >= up:
            assert eps[0] == limit
        elif abs(phi.inverse(y, t)[0]) < limit:
            np.testing.assert_allclose(eps, phi.inverse(y, t), rtol=1e-14)


@settings(max_examples=300, deadline=None)
@given(y=st.floats(allow_nan=False), t=st.floats(0.0, 50.0))
def test_transform_system_finite_hypothesis(y, t):
    block = cb.transform_system(ex.loop("example7").phi)
    assert np.isfinite(block.output(t, [], [y])).all()


def test_transform_system_channels_saturate_independently():
    phi = ex.loop("example6").phi
    lo, up = phi.corridor.lower(0.0), phi.corridor.upper(0.0)
    eps = cb.transform_system(phi).output(0.0, [], [0.5 * (lo[0] + up[0]), up[1] + 5.0])
    np.testing.assert_allclose(eps[0], 0.0, atol=1e-12)  # the midpoint is Phi(0, t)
    assert eps[1] == saturation_limit(phi, 0.0)[1]


def test_transform_system_passes_nan_through():
    assert np.isnan(cb.transform_system(ex.loop("example5").phi).output(0.0, [], [np.nan])).all()


#: The cap at the default margin 1e-15: ln((1 - m)/m), (1 - 2m)/(2m), -ln(2m) (eq. (2_2)).
CAPS = {"logistic": 34.538776394910684, "rational": 4.9999999999999894e14,
        "exponential": 33.84562921435074}


@pytest.mark.parametrize("sigmoid", list(CAPS))
@pytest.mark.parametrize("lower", [0.0, 1e3, 1e6, -1e6])
def test_transform_system_saturates_relative_to_the_corridor(sigmoid, lower):
    """The cap is the same at every offset; outside, the side crossed decides the sign."""
    phi = cb.eps_transform(cb.Corridor(lower, lower + 1.5), sigmoid=sigmoid)
    block = cb.transform_system(phi)
    limit = CAPS[sigmoid]
    np.testing.assert_allclose(saturation_limit(phi, 0.0), limit, rtol=1e-15)
    lo, up = float(phi.corridor.lower(0.0)[0]), float(phi.corridor.upper(0.0)[0])

    def out(y):
        eps = block.output(0.0, [], [y])
        assert eps.shape == (1,) and np.isfinite(eps[0])
        return float(eps[0])

    def clipped_inverse(y):
        return float(np.clip(phi.inverse(y, 0.0)[0], -limit, limit))

    for y in [lo + 0.25 * (up - lo), 0.5 * (lo + up), up - 0.1 * (up - lo)]:  # inside
        assert out(y) == float(phi.inverse(y, 0.0)[0]) and abs(out(y)) < limit
    for y in [np.nextafter(lo, up), np.nextafter(up, lo)]:  # the last floats inside
        assert out(y) == clipped_inverse(y) and np.sign(out(y)) == np.sign(y - 0.5 * (lo + up))
    for y in [lo, np.nextafter(lo, -np.inf), lo - 1e-9 * max(1.0, abs(lo)), lo - 100.0, -1e300,
              -np.inf]:  # on the lower bound and below
        assert out(y) == -limit, y
    for y in [up, np.nextafter(up, np.inf), up + 1e-9 * max(1.0, abs(up)), up + 100.0, 1e300,
              np.inf]:  # on the upper bound and above
        assert out(y) == limit, y
    # y = 0, the value python-control feeds static blocks before a simulation starts.
    assert out(0.0) == (-limit if lo >= 0 else limit if up <= 0 else clipped_inverse(0.0))


def test_transform_system_far_from_zero_starts_a_python_control_simulation():
    """Issue 11: corridor 19 < y < 20.5, y = 0 gave eps = -1.8e308 and "algebraic loop detected"."""
    phi = cb.eps_transform(cb.Corridor(19.0, 20.5), "logistic")
    np.testing.assert_allclose(cb.transform_system(phi).output(0.0, [], [0.0]), -CAPS["logistic"],
                               rtol=1e-15)
    clsys = cb.closed_loop(cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]]), phi,
                           cb.state_feedback([[0.0]], [[1.0]], [[1.0]], K=2.0))
    at_zero = clsys.output(0.0, np.zeros(clsys.nstates), np.zeros(clsys.ninputs))
    np.testing.assert_allclose(at_zero, [0.0, 2 * CAPS["logistic"], -CAPS["logistic"]], rtol=1e-15)
    T = np.linspace(0.0, 2.0, 21)
    resp = ct.input_output_response(clsys, T, np.ones((1, T.size)), [19.2])
    y = np.asarray(resp.outputs)[0]
    assert np.all((19.0 < y) & (y < 20.5)) and y[-1] > y[0]


@pytest.mark.parametrize("margin", [1e-15, 1e-6, 0.25])
def test_transform_system_margin_sets_the_cap(margin):
    phi = cb.eps_transform(cb.Corridor(1e6, 1e6 + 1.0), "logistic")
    block = cb.transform_system(phi, margin=margin)
    cap = np.log((1 - margin) / margin)
    np.testing.assert_allclose(block.output(0.0, [], [0.0]), -cap, rtol=1e-14)
    np.testing.assert_allclose(block.output(0.0, [], [2e6]), cap, rtol=1e-14)


@pytest.mark.parametrize("name", list(ex.BUILDERS))
def test_closed_loop_is_finite_at_all_zero_signals(name):
    # python-control's first evaluation of the interconnection (the trap of STYLE.md).
    clsys = ex.loop(name).clsys
    out = clsys.output(0.0, np.zeros(clsys.nstates), np.zeros(clsys.ninputs))
    assert np.all(np.isfinite(out))


# -- the laws -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "A, B, L, K",
    [(ex.A5, ex.B5, ex.L5, 1.0), (ex.A5, ex.B5, ex.L5, 0.0), (ex.AM, ex.BM, ex.LM, ex.KM),
     (ex.AM, ex.BM, ex.LM, 2.5)],
    ids=["example5", "zero-gain", "mimo-matrix-K", "mimo-scalar-K"],
)
def test_state_feedback_is_2_6(A, B, L, K):
    ctrl = cb.state_feedback(A, B, L, K)
    n, v = A.shape[0], L.shape[0]
    assert ctrl.input_labels == [f"x[{i}]" for i in range(n)] + [f"eps[{k}]" for k in range(v)]
    law = _sfb(A, B, L, K)
    Kmat = K * np.eye(v) if np.ndim(K) == 0 else K
    for _ in range(5):
        x, eps = RNG.normal(size=n), 5 * RNG.normal(size=v)
        u = ctrl.output(0.0, [], np.concatenate([x, eps]))
        np.testing.assert_allclose(u, law(x, eps), rtol=1e-12, atol=1e-12)
        # What (2_8a) rests on: L x' = L A x + L B u + L D f = -K eps + L D f.
        np.testing.assert_allclose(L @ A @ x + L @ B @ u, -Kmat @ eps, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("gamma", [1.0, 10.0, 100.0])
def test_output_feedback_is_5_2(gamma):
    ctrl = cb.output_feedback(ex.K1_6, ex.K2_6, gamma=gamma)
    assert ctrl.input_labels == ["y[0]", "y[1]", "eps[0]", "eps[1]"]
    y, eps = RNG.normal(size=2), RNG.normal(size=2)
    np.testing.assert_allclose(ctrl.output(0.0, [], np.concatenate([y, eps])),
                               ex.K1_6 @ y + gamma * ex.K2_6 @ eps, rtol=1e-14, atol=1e-16)


# -- Theorem 4's filter (6_5) ------------------------------------------------------------

# (nominal, Q, R, rho, K, mu, a) with Q, R worked out by hand from the nominal model.
FILTER_CASES = {
    "example7": (ct.ss(ex.A7, ex.B7, ex.L7, 0), [1, 3, 3, 1], [1], 3, 3.0, 0.01, 0.1),
    "zero": (ct.tf([1, 2], [1, 3, 3, 1]), [1, 3, 3, 1], [1, 2], 2, 2.0, 0.05, 0.5),
    "rho1": (ct.tf([1, 3], [1, 3, 2]), [1, 3, 2], [1, 3], 1, 1.5, 0.1, 2.0),
    "not-monic": (ct.tf([4], [2, 6, 6, 2]), [2, 6, 6, 2], [4], 3, 1.0, 0.02, 0.3),
    "cancelling": (ct.tf([1, 1], [1, 6, 11, 6]), [1, 6, 11, 6], [1, 1], 2, 1.0, 0.05, 1.0),
    "rho4": (ct.tf([1], [1, 4, 6, 4, 1]), [1, 4, 6, 4, 1], [1], 4, 2.0, 0.05, 0.1),
}


def _formula(s, Q, R, rho, K, mu, a):
    """``-K Q(s) / (R(s) [s (mu s + 1)^(rho - 1) + a mu])`` evaluated directly."""
    return -K * np.polyval(Q, s) / (np.polyval(R, s) * (s * (mu * s + 1) ** (rho - 1) + a * mu))


@pytest.mark.parametrize("case", list(FILTER_CASES))
def test_relative_degree_filter_is_6_5(case):
    nominal, Q, R, rho, K, mu, a = FILTER_CASES[case]
    ctrl = cb.relative_degree_feedback(nominal, K, mu, a)
    s = 1j * np.logspace(-4, 4, 49)
    want = _formula(s, Q, R, rho, K, mu, a)
    got_tf = np.array([ctrl.filter_tf(si) for si in s]).reshape(-1)
    np.testing.assert_allclose(got_tf, want, rtol=1e-9)
    # the state-space realization the simulator runs, by plain numpy
    A, B, C, D = ctrl.A, ctrl.B, ctrl.C, ctrl.D
    got_ss = np.array([(C @ np.linalg.solve(si * np.eye(A.shape[0]) - A, B) + D)[0, 0] for si in s])
    np.testing.assert_allclose(got_ss, want, rtol=1e-8)
    assert ctrl.input_labels == ["eps[0]"] and ctrl.output_labels == ["u[0]"]
    law = ctrl.law
    for mine, theirs in ((law.Ac, A), (law.Bc, B), (law.Cc, C), (law.De, D)):
        np.testing.assert_array_equal(mine, theirs)
    assert np.all(np.linalg.eigvals(A).real < 0)  # the filter itself is stable


def test_example7_filter_coefficients_are_6_50():
    # u = -3 (p + 1)^3 / (p (0.01 p + 1)^2 + 1e-3) eps
    #   = -3e4 (p + 1)^3 / (p^3 + 200 p^2 + 1e4 p + 10) eps
    filt = cb.relative_degree_feedback(ex.loop("example7").extra["nominal"], 3, 0.01, 0.1).filter_tf
    num, den = np.ravel(filt.num[0][0]), np.ravel(filt.den[0][0])
    np.testing.assert_allclose(num / den[0], -3e4 * np.array([1, 3, 3, 1]), rtol=1e-12)
    np.testing.assert_allclose(den / den[0], [1, 200, 1e4, 10], rtol=1e-12)


# Routh-Hurwitz by hand: lambda (mu lambda + 1)^(rho - 1) + a mu is Hurwitz iff
# a mu^2 < 2 (rho = 3) and a mu^2 < 8/9 (rho = 4).
@pytest.mark.parametrize("rho, bound", [(3, 2.0), (4, 8 / 9)])
@pytest.mark.parametrize("mu", [0.5, 0.01])
def test_mu_a_pair_hurwitz_boundary(rho, bound, mu):
    nominal = ct.tf([1], np.poly(-np.ones(rho)))
    a_edge = bound / mu**2
    cb.relative_degree_feedback(nominal, 1.0, mu, 0.98 * a_edge)
    match = (rf"^lambda \(mu lambda \+ 1\)\^\(rho-1\) \+ a mu is not Hurwitz for mu={mu!r}, "
             rf"a=.*, rho={rho}: roots .*; decrease mu or a$")
    with pytest.raises(ValueError, match=match):
        cb.relative_degree_feedback(nominal, 1.0, mu, 1.02 * a_edge)


@pytest.mark.parametrize(
    "nominal, exc, match",
    [
        (ct.tf([1, 0, 0], [1, 1]), ValueError, r"^nominal is improper \(deg R = 2 > deg Q = 1\)"),
        (ct.tf([1, 1], [1, 2]), ValueError, r"^nominal has relative degree 0; use cb.output_feedback"),
        (ct.tf([1, -1], [1, 3, 3, 1]), ValueError,
         r"^nominal is not minimum phase: R\(p\) has zeros \[1\.0\] with Re >= 0.*ERRATA.md 15"),
        (ct.tf([1, 0], [1, 3, 3, 1]), ValueError, r"^nominal is not minimum phase: R\(p\) has zeros"),
        (ct.ss(ex.A6, ex.B6, ex.L6, 0), ValueError, r"^nominal must be SISO, got 2 outputs x 2 inputs"),
        (ct.tf([1], [1, 3, 3, 1], 0.1), ValueError, r"^nominal must be a continuous-time model"),
        (ct.tf([1], [1, np.nan, 3, 1]), ValueError, r"^nominal must have finite coefficients"),
        (ct.ss(np.full((1, 1), np.inf), [[1]], [[1]], 0), ValueError,
         r"^nominal must have finite coefficients"),
        (ct.tf([0], [1, 1]), ValueError, r"^nominal has a zero transfer function"),
        ([[1.0]], TypeError, r"^nominal must be a control.StateSpace or control.TransferFunction, got list"),
    ],
    ids=["improper", "rho0", "rhp-zero", "zero-at-0", "mimo", "discrete", "nan-tf", "inf-ss",
         "zero", "not-a-model"],
)
def test_relative_degree_feedback_rejects_nominal(nominal, exc, match):
    with pytest.raises(exc, match=match):
        cb.relative_degree_feedback(nominal, 3.0, 0.01, 0.1)


@pytest.mark.parametrize("name", ["K", "mu", "a"])
@pytest.mark.parametrize("value, match", [(0.0, "must be > 0"), (-1.0, "must be > 0"),
                                          (np.nan, "must be finite"), (np.inf, "must be finite")])
def test_relative_degree_feedback_rejects_parameters(name, value, match):
    kwargs = {"K": 3.0, "mu": 0.01, "a": 0.1, name: value}
    with pytest.raises(ValueError, match=rf"^{name} {match}"):
        cb.relative_degree_feedback(ex.loop("example7").extra["nominal"], **kwargs)


# -- bad input to the factories ------------------------------------------------------------

A5, B5, L5, D5 = ex.A5, ex.B5, ex.L5, ex.D5
SIN = lambda x, t: np.sin(x)  # noqa: E731


@pytest.mark.parametrize(
    "factory, args, match",
    [
        (cb.linear_plant, ([[0, 1]], B5, L5), r"^A must be square, got shape 1x2"),
        (cb.linear_plant, (A5, [[0], [1], [2]], L5), r"^B must have shape 2x\?, got shape 3x1"),
        (cb.linear_plant, (A5, B5, [[1, 2, 3]]), r"^L must have shape \?x2, got shape 1x3"),
        (cb.linear_plant, (A5, B5, L5, [[1], [1], [1]]), r"^D must have shape 2x\?, got shape 3x1"),
        (cb.linear_plant, (A5, B5, [[1, 2], [2, 4]]), r"^L must have full row rank 2"),
        (sector_plant, (ex.A6, [[0.1, 0.1, 0.1]], SIN, ex.B6, ex.L6),
         r"^G must have shape 3x\?, got shape 1x3"),
        (sector_plant, (ex.A6, ex.G6, lambda x, t: np.sin(x[:2]), ex.B6, ex.L6),
         r"^nonlinearity\(x, t\) must return 3 values \(the columns of G\), got shape \(2,\)"),
        (sector_plant, (ex.A6, ex.G6, lambda x, t: np.full(3, np.nan), ex.B6, ex.L6),
         r"^nonlinearity\(x, t\) must be finite, got \[nan, nan, nan\] at x = 0, t = 0"),
        (cb.state_feedback, ([[0, 1]], B5, L5, 1.0), r"^A must be square"),
        (cb.state_feedback, (A5, [[0], [1], [1]], L5, 1.0), r"^B must have shape 2x\?, got shape 3x1"),
        (cb.state_feedback, (A5, B5, [[1, 2, 0]], 1.0), r"^L must have shape \?x2, got shape 1x3"),
        (cb.state_feedback, (A5, B5, L5, [[1.0, 2.0]]), r"^K must have shape 1x1, got shape 1x2"),
        (cb.state_feedback, (ex.AM, ex.BM, ex.LM, [[1.0, 0.0]]), r"^K must have shape 2x2, got shape 1x2"),
        (cb.state_feedback, (ex.A6, ex.B6, [[1, 0, 0]], 1.0),
         r"^L B must be square for \(2_6\), got shape 1x2 \(m = 2 inputs, v = 1 outputs\)"),
        (cb.output_feedback, (ex.K1_6, [[1.5, -1.75]]), r"^K2 must have shape 2x2, got shape 1x2"),
        (cb.output_feedback, (ex.K1_6, ex.K2_6.T[:, :1]), r"^K2 must have shape 2x2, got shape 2x1"),
    ],
)
def test_factories_reject_shapes(factory, args, match):
    with pytest.raises(ValueError, match=match):
        factory(*args)


@pytest.mark.parametrize(
    "A, B, L",
    [(ex.A7, ex.B7, ex.L7), (ex.A6, ex.B6, [[1, 0, -1], [0, 1, 0]])],
    ids=["example7", "mimo-rank-1"],
)
def test_state_feedback_singular_LB_points_to_theorem_4(A, B, L):
    match = (r"^L B = .* is singular: the plant has relative degree above one, so \(2_6\) cannot "
             r"be used; use cb.relative_degree_feedback \(Theorem 4\) instead$")
    with pytest.raises(ValueError, match=match):
        cb.state_feedback(A, B, L, 3.0)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: cb.linear_plant([[0, np.nan], [1, 2]], B5, L5), r"^A must be finite"),
        (lambda: cb.linear_plant(A5, B5, L5, [[np.inf], [1]]), r"^D must be finite"),
        (lambda: cb.sector_plant(ex.A6, ex.B6, ex.L6, G=ex.G6 * np.nan, nonlinearity=SIN), r"^G must be finite"),
        (lambda: cb.state_feedback(A5, B5, L5, np.nan), r"^K must be finite, got K=nan"),
        (lambda: cb.state_feedback(A5, [[0], [np.inf]], L5, 1.0), r"^B must be finite"),
        (lambda: cb.state_feedback(ex.AM, ex.BM, ex.LM, [[1, 0], [0, np.inf]]), r"^K must be finite"),
        (lambda: cb.output_feedback([[np.nan]], [[1.0]]), r"^K1 must be finite"),
        (lambda: cb.output_feedback([[0.0]], [[1.0]], gamma=np.inf), r"^gamma must be finite, got gamma=inf"),
    ],
)
def test_factories_reject_non_finite(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: cb.state_feedback(A5, B5, L5, "1"), r"^K must be a real number, got '1'"),
        (lambda: cb.sector_plant(ex.A6, ex.B6, ex.L6, G=ex.G6, nonlinearity=3.0), r"^nonlinearity must be a callable"),
        (lambda: cb.transform_system(ex.corridor5()), r"^phi must be a ctrlbounds Transform, got Corridor"),
    ],
)
def test_factories_reject_types(call, match):
    with pytest.raises(TypeError, match=match):
        call()


@pytest.mark.parametrize(
    "name, call",
    [
        ("linear_plant", lambda: cb.linear_plant(A5, B5, L5, D5, sample_time=0.1)),
        ("sector_plant", lambda: cb.sector_plant(ex.A6, ex.B6, ex.L6, G=ex.G6, nonlinearity=SIN, sample_time=0.1)),
        ("state_feedback", lambda: cb.state_feedback(A5, B5, L5, 1.0, sample_time=0.1)),
        ("output_feedback", lambda: cb.output_feedback(ex.K1_6, ex.K2_6, sample_time=0.1)),
        ("relative_degree_feedback",
         lambda: cb.relative_degree_feedback(ct.tf([1], [1, 1]), 1.0, 0.1, 0.1, sample_time=0.1)),
        ("transform_system", lambda: cb.transform_system(ex.loop("example5").phi, sample_time=0.1)),
        ("closed_loop", lambda: cb.closed_loop(cb.linear_plant(A5, B5, L5), ex.loop("example5").phi,
                                               cb.state_feedback(A5, B5, L5, 1.0), sample_time=0.1)),
    ],
)
def test_factories_reject_unknown_keywords(name, call):
    with pytest.raises(TypeError, match=rf"^{name}\(\) got an unexpected keyword argument 'sample_time'$"):
        call()


# -- closed_loop ----------------------------------------------------------------------------


def test_closed_loop_signals_and_spec():
    clsys = ex.loop("example7").clsys
    assert clsys.input_labels == ["f[0]"]
    assert clsys.output_labels == ["y[0]", "u[0]", "eps[0]"]
    assert clsys.nstates == 6 and clsys.spec.fusable
    user = ct.nlsys(None, lambda t, x, u, p: -u[:1], inputs=["eps[0]"], outputs=["u[0]"], name="user")
    spec = cb.closed_loop(cb.linear_plant(A5, B5, L5), ex.loop("example5").phi, user).spec
    assert spec.law is None and not spec.fusable


@pytest.mark.parametrize(
    "plant, phi, ctrl, match",
    [
        (cb.linear_plant(A5, B5, L5), ex.loop("example6").phi, cb.state_feedback(A5, B5, L5, 1.0),
         r"^the plant has 1 outputs y but the corridor has 2 channels"),
        (cb.linear_plant(A5, B5, L5), ex.loop("example5").phi, cb.state_feedback(ex.AM, ex.BM, ex.LM, 1.0),
         r"^the controller has 2 outputs u but the plant has 1 inputs"),
        (cb.linear_plant(ex.A7, ex.B7, ex.L7), ex.loop("example5").phi, cb.state_feedback(A5, B5, L5, 1.0),
         r"^the controller reads 2 states but the plant has 3"),
        (cb.linear_plant(A5, B5, L5), ex.loop("example5").phi, cb.output_feedback([[0.0, 0.0]], [[1.0, 1.0]]),
         r"^the controller takes 2 eps channels but the corridor has 1"),
        (cb.sector_plant(ex.A6, ex.B6, ex.L6, G=ex.G6, nonlinearity=SIN), ex.loop("example6").phi,
         cb.state_feedback(ex.A6, ex.B6, ex.L6, 1.0),
         r"^the controller 'ctrl' reads \['x\[0\]', 'x\[1\]', 'x\[2\]'\], which neither the plant "
         r"nor the transform provides \(.*use cb.output_feedback\)"),
        (cb.linear_plant(A5, B5, L5), ex.loop("example5").phi,
         ct.nlsys(None, lambda t, x, u, p: u, inputs=["z[0]"], outputs=["u[0]"], name="user"),
         r"^the controller 'user' reads \['z\[0\]'\], which neither the plant nor the transform provides;"),
        (cb.linear_plant(ex.AM, ex.BM, ex.LM), ex.loop("mimo").phi,
         ct.nlsys(None, lambda t, x, u, p: u[:1], inputs=["eps[0]", "eps[1]"], outputs=["u[0]"],
                  name="user"),
         r"^the plant's inputs \['u\[1\]'\] are not outputs of the controller 'user'"),
        (cb.linear_plant(A5, B5, L5), ex.loop("example5").phi, cb.state_feedback(A5, B5, L5, 1.0, name="plant"),
         r"^plant, controller and transform need distinct names"),
    ],
    ids=["channels", "inputs", "states", "K1-K2-channels", "unmeasured-state", "unknown-input",
         "unfed-input", "names"],
)
def test_closed_loop_rejects_mismatched_blocks(plant, phi, ctrl, match):
    with pytest.raises(ValueError, match=match):
        cb.closed_loop(plant, phi, ctrl)


def test_closed_loop_rejects_a_corridor_for_phi():
    with pytest.raises(TypeError, match=r"^phi must be a ctrlbounds Transform, got Corridor"):
        cb.closed_loop(cb.linear_plant(A5, B5, L5), ex.corridor5(), cb.state_feedback(A5, B5, L5, 1.0))


# -- parameters do not collide in ct.interconnect -------------------------------------------


def test_blocks_have_no_shared_parameters():
    blocks = [
        cb.linear_plant(A5, B5, L5, D5), cb.sector_plant(ex.A6, ex.B6, ex.L6, G=ex.G6, nonlinearity=SIN),
        cb.transform_system(ex.loop("example5").phi), cb.state_feedback(A5, B5, L5, 1.0),
        cb.output_feedback(ex.K1_6, ex.K2_6), cb.relative_degree_feedback(ct.tf([1], [1, 1]), 1, 0.1, 0.1),
    ]
    assert all(block.params == {} for block in blocks)


def test_two_controllers_in_one_interconnect_keep_their_gains():
    c1 = cb.state_feedback(A5, B5, L5, 1.0, name="c1")
    c2 = cb.state_feedback(A5, B5, L5, 7.0, name="c2")
    both = ct.interconnect(
        [c1, c2], inplist=["x[0]", "x[1]", "eps[0]"], inputs=["x[0]", "x[1]", "eps[0]"],
        outlist=["c1.u[0]", "c2.u[0]"], outputs=["u1", "u2"],
    )
    assert both.params == {}
    x, eps = np.array([0.3, -1.2]), np.array([0.8])
    np.testing.assert_allclose(both.output(0.0, [], np.concatenate([x, eps])),
                               [_sfb(A5, B5, L5, 1.0)(x, eps)[0], _sfb(A5, B5, L5, 7.0)(x, eps)[0]],
                               rtol=1e-14)


def test_two_closed_loops_in_one_interconnect_match_their_own_responses():
    loops = [ex.example5(K=1.0), ex.example5(K=5.0)]
    systems = [ct.interconnect(
        [l.clsys.spec.plant.copy(f"plant{i}"), cb.transform_system(l.phi, name=f"transform{i}"),
         l.clsys.spec.controller.copy(f"ctrl{i}")],
        connections=[[f"plant{i}.u[0]", f"ctrl{i}.u[0]"], [f"transform{i}.y[0]", f"plant{i}.y[0]"],
                     [f"ctrl{i}.x[0]", f"plant{i}.x[0]"], [f"ctrl{i}.x[1]", f"plant{i}.x[1]"],
                     [f"ctrl{i}.eps[0]", f"transform{i}.eps[0]"]],
        inplist=[f"plant{i}.f[0]"], outlist=[f"plant{i}.y[0]"], name=f"loop{i}",
    ) for i, l in enumerate(loops)]
    both = ct.interconnect(systems, inplist=["loop0.u[0]", "loop1.u[0]"],
                           outlist=["loop0.y[0]", "loop1.y[0]"], outputs=["ya", "yb"])
    T = np.linspace(0.0, 1.0, 51)
    ref = ct.input_output_response(both, T, np.zeros((2, T.size)), np.tile(ex.X05, 2),
                                   solve_ivp_method="LSODA",
                                   solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    for row, l in zip(ref.outputs, loops):
        own = cb.simulate(l.clsys, T, x0=l.x0, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(row, own.signal("y")[0], rtol=0, atol=1e-6)
    assert np.max(np.abs(ref.outputs[0] - ref.outputs[1])) > 0.05  # the gains matter
