"""Tests of ctrlbounds.transforms: the coordinate changes y = Phi(eps, t), (2_2).

- properties over random corridors, times and sigmoids (hypothesis): both
  round trips, condition (a), dPhi/deps and dPhi/dt against finite differences;
- accuracy right up to the bounds and for |eps| up to 700, against references
  computed independently in 60-digit decimal arithmetic;
- the shape convention ((v,) for a scalar t, (v, M) for t of shape (M,));
- behaviour outside the corridor (inverse never raises);
- the paper's Examples 1-4, with their inverses as corrected by ERRATA.md 1-4;
- every bad argument.
"""

import math
import warnings
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import ctrlbounds as cb

SIGMOID_NAMES = ["rational", "logistic", "exponential"]
PROPERTY = settings(max_examples=100, deadline=None)


class CauchySigmoid(cb.Sigmoid):
    """A user sigmoid ``1/2 + arctan(eps)/pi`` with only ``s`` and ``ds``.

    It uses the generic complement and the bisection inverse of cb.Sigmoid.
    """

    def s(self, eps):
        return 0.5 + np.arctan(np.asarray(eps, dtype=float)) / np.pi

    def ds(self, eps):
        return 1.0 / (np.pi * (1.0 + np.asarray(eps, dtype=float) ** 2))


class AlgebraicSigmoid(cb.Sigmoid):
    """A user sigmoid ``(1 + eps/sqrt(1 + eps^2)) / 2`` with its own exact complement."""

    def s(self, eps):
        eps = np.asarray(eps, dtype=float)
        return 0.5 + 0.5 * eps / np.hypot(1.0, eps)

    def sc(self, eps):
        return self.s(-np.asarray(eps, dtype=float))

    def ds(self, eps):
        return 0.5 / np.hypot(1.0, np.asarray(eps, dtype=float)) ** 3


SIGMOIDS = SIGMOID_NAMES + [CauchySigmoid(), AlgebraicSigmoid()]


def sigmoid_id(sig):
    return sig if isinstance(sig, str) else type(sig).__name__


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    """No RuntimeWarning (overflow, invalid, ...) may escape ctrlbounds here."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# -- random corridors -------------------------------------------------------------------------

finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def centres(draw):
    kind = draw(st.sampled_from(["constant", "funnel", "sinusoid"]))
    if kind == "constant":
        return draw(st.floats(-5, 5, **finite))
    if kind == "funnel":
        return cb.funnel(draw(st.floats(-5, 5)), draw(st.floats(-5, 5)), draw(st.floats(0, 2)))
    return cb.sinusoid(draw(st.floats(-3, 3)), draw(st.floats(0, 3)), draw(st.floats(-3, 3)),
                       cos=draw(st.booleans()))


@st.composite
def half_widths(draw):
    kind = draw(st.sampled_from(["constant", "funnel", "sinusoid"]))
    if kind == "constant":
        return draw(st.floats(0.05, 5))
    if kind == "funnel":
        return cb.funnel(draw(st.floats(0.05, 5)), draw(st.floats(0.05, 5)), draw(st.floats(0, 2)))
    offset = draw(st.floats(0.1, 5))
    return cb.sinusoid(draw(st.floats(0, 0.9)) * offset, draw(st.floats(0, 3)), offset,
                       cos=draw(st.booleans()))


@st.composite
def channels(draw):
    """``(lower, upper)`` of one channel: a Bound, a number or a user callable each."""
    kind = draw(st.sampled_from(["centre +/- half-width", "scaled", "user callables"]))
    if kind == "scaled":  # Examples 1 and 2: r_low g < y < r_up g, turned around for g < 0
        sign = draw(st.sampled_from([1.0, -1.0]))
        g = sign * cb.funnel(draw(st.floats(0.1, 5)), draw(st.floats(0.1, 5)), draw(st.floats(0, 2)))
        r_low = draw(st.floats(-2, 2))
        corridor = cb.scaled_corridor(g, r_low, r_low + draw(st.floats(0.1, 2)))
        return corridor.bounds
    if kind == "user callables":  # derivatives by finite differences
        a, b, w = draw(st.floats(0, 2)), draw(st.floats(0.5, 2)), draw(st.floats(0, 3))
        return (lambda t: -b - a * np.exp(-t), lambda t: b + a * np.sin(w * t) ** 2)
    centre, half = draw(centres()), draw(half_widths())
    return centre - half, centre + half


@st.composite
def corridors(draw, max_v=3):
    v = draw(st.integers(1, max_v))
    pairs = [draw(channels()) for _ in range(v)]
    lower, upper = [p[0] for p in pairs], [p[1] for p in pairs]
    if v == 1 and draw(st.booleans()):
        lower, upper = lower[0], upper[0]  # a single bound, not a list of one
    return cb.Corridor(lower, upper, check_times=np.linspace(0.0, 20.0, 201))


def transforms(max_v=3):
    return st.builds(cb.eps_transform, corridors(max_v), st.sampled_from(SIGMOIDS))


times = st.floats(0.0, 20.0)


def eps_vectors(v, bound):
    return st.lists(st.floats(-bound, bound), min_size=v, max_size=v).map(np.array)


def resolution(phi, y, t):
    """Change of eps that one rounding of y causes: ulp(|y| + |bounds|) / (dPhi/deps)."""
    lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
    eps = phi.inverse(y, t)
    return 8 * np.spacing(np.abs(y) + np.abs(lo) + np.abs(up)) / phi.deps(eps, t)


# -- properties -------------------------------------------------------------------------------


@PROPERTY
@given(phi=transforms(), t=times, data=st.data())
def test_inverse_of_phi_is_identity(phi, t, data):
    eps = data.draw(eps_vectors(phi.v, 25.0))
    y = phi.phi(eps, t)
    back = phi.inverse(y, t)
    tol = 1e-10 * (1 + np.abs(eps)) + resolution(phi, y, t)
    assert np.all(np.abs(back - eps) <= tol), (back, eps, tol)


@PROPERTY
@given(phi=transforms(), t=times, data=st.data())
def test_phi_of_inverse_is_identity(phi, t, data):
    lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
    # from 1e-300: closer to a bound eps may lie beyond the float range (the rational
    # sigmoid's eps ~ -width / (2 (y - lower)) overflows to -inf, correctly rounded)
    u = np.array(data.draw(st.lists(st.floats(1e-300, 1, exclude_max=True),
                                    min_size=phi.v, max_size=phi.v)))
    y = lo + u * (up - lo)
    assume(np.all((lo < y) & (y < up)))
    eps = phi.inverse(y, t)
    assert np.all(np.isfinite(eps))
    tol = 8 * np.spacing(np.abs(y) + np.abs(lo) + np.abs(up))
    assert np.all(np.abs(phi.phi(eps, t) - y) <= tol)


@PROPERTY
@given(phi=transforms(), t=times, data=st.data())
def test_phi_is_strictly_inside(phi, t, data):
    lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
    eps = data.draw(eps_vectors(phi.v, 20.0))
    y = phi.phi(eps, t)
    assert np.all((lo < y) & (y < up))  # condition (a)
    assert np.all(phi.margin(eps, t) > 0)
    # far out y may round onto a bound, but never beyond it; the exact distances stay > 0
    eps = data.draw(eps_vectors(phi.v, 700.0))
    y = phi.phi(eps, t)
    assert np.all((lo <= y) & (y <= up))
    below, above = phi.distances(eps, t)
    assert np.all(below > 0) and np.all(above > 0)
    np.testing.assert_allclose(phi.margin(eps, t), np.minimum(below, above))


@PROPERTY
@given(phi=transforms(), t=times, data=st.data())
def test_deps_matches_central_difference(phi, t, data):
    eps = data.draw(eps_vectors(phi.v, 20.0))
    h = 1e-6 * np.maximum(1.0, np.abs(eps))
    fd = (phi.phi(eps + h, t) - phi.phi(eps - h, t)) / (2 * h)
    lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
    d = phi.deps(eps, t)
    assert np.all(d > 0)
    # 1e-6 (up - lo): the truncation error at the kink of s'' at eps = 0 (Examples 1, 4)
    assert np.all(np.abs(d - fd) <= 1e-6 * np.abs(d) + 1e-6 * (up - lo) + 1e-8 * (np.abs(lo) + np.abs(up)))


@PROPERTY
@given(phi=transforms(), t=times, data=st.data())
def test_dt_matches_central_difference(phi, t, data):
    eps = data.draw(eps_vectors(phi.v, 20.0))
    h = 1e-6 * max(1.0, t)
    fd = (phi.phi(eps, t + h) - phi.phi(eps, t - h)) / (2 * h)
    scale = np.abs(phi.corridor.dlower(t)) + np.abs(phi.corridor.dupper(t)) + np.abs(phi.corridor.width(t))
    assert np.all(np.abs(phi.dt(eps, t) - fd) <= 1e-6 * np.abs(fd) + 1e-6 * scale)


@PROPERTY
@given(phi=transforms(), t=st.lists(times, min_size=1, max_size=6).map(np.array), data=st.data())
def test_vectorized_over_time_matches_pointwise(phi, t, data):
    eps = np.stack([data.draw(eps_vectors(phi.v, 30.0)) for _ in t], axis=-1)  # (v, M)
    y = phi.phi(eps, t)
    assert y.shape == eps.shape == (phi.v, t.size)
    # numpy's vectorized exp and sin may differ from the scalar ones in the last place, so
    # the bounds may differ by an ulp: allow for its effect (and for the bisection of user
    # sigmoids, which stops when all entries have converged)
    lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
    ulp = 4 * np.spacing(np.abs(lo) + np.abs(up) + np.abs(phi.corridor.dlower(t)) + np.abs(phi.corridor.dupper(t)))
    atol = {"phi": ulp, "deps": ulp, "dt": ulp, "inverse": resolution(phi, y, t) + 1e-14}
    for method, arg in (("phi", eps), ("deps", eps), ("dt", eps), ("inverse", y)):
        got = getattr(phi, method)(arg, t)
        want = np.stack([getattr(phi, method)(arg[:, j], t[j]) for j in range(t.size)], axis=-1)
        assert got.shape == (phi.v, t.size)
        assert np.all(np.abs(got - want) <= 1e-13 * np.abs(want) + atol[method]), method
    yy, dd, tt = phi.evaluate(eps, t)
    np.testing.assert_allclose(yy, y, rtol=1e-15)
    np.testing.assert_allclose(dd, phi.deps(eps, t), rtol=1e-15)
    np.testing.assert_allclose(tt, phi.dt(eps, t), rtol=1e-15)


# -- near the bounds ---------------------------------------------------------------------------

NEAR_BANDS = {
    "constant (-1, 0)": cb.Corridor(-1.0, 0.0),
    "funnel/sinusoid": cb.Corridor(cb.funnel(-3.0, -0.5, 0.4), cb.sinusoid(0.5, 2.0, 2.0)),
    "Example 5 scaled (2_9)": cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0),
    "far from 0": cb.Corridor(100.0, 100.5),
}


def decimal_eps(sigmoid, y, lo, up):
    """eps = Phi^-1(y) in 60-digit arithmetic from the exact values of the floats."""
    with localcontext() as ctx:
        ctx.prec = 60
        y, lo, up = Decimal(float(y)), Decimal(float(lo)), Decimal(float(up))
        if sigmoid == "logistic":  # Examples 2, 3, ERRATA.md 1
            return float(((y - lo) / (up - y)).ln())
        if sigmoid == "rational":  # Example 1, ERRATA.md 3: s in (-1, 1), eps = s / (1 - |s|)
            s = (2 * y - lo - up) / (up - lo)
            one_minus_abs_s = 2 * min(y - lo, up - y) / (up - lo)  # exact, even when |s| rounds to 1
            return float(s / one_minus_abs_s)
        mid = (lo + up) / 2  # Example 4, ERRATA.md 2: branch at the midpoint
        if y >= mid:
            return float(((up - lo) / (2 * (up - y))).ln())
        return float((2 * (y - lo) / (up - lo)).ln())


@pytest.mark.parametrize("band_name", list(NEAR_BANDS))
@pytest.mark.parametrize("sigmoid", SIGMOID_NAMES)
@pytest.mark.parametrize("side", ["lower", "upper"])
@pytest.mark.parametrize("rel", [1e-12, 1e-13, "next float"])
def test_inverse_near_the_bounds(band_name, sigmoid, side, rel):
    phi = cb.eps_transform(NEAR_BANDS[band_name], sigmoid)
    t = np.array([0.0, 0.7, 3.0, 11.0])
    lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
    if rel == "next float":
        y = np.nextafter(lo, up) if side == "lower" else np.nextafter(up, lo)
    else:
        y = lo + rel * (up - lo) if side == "lower" else up - rel * (up - lo)
    distance = y - lo if side == "lower" else up - y  # exact (Sterbenz)
    assert np.all(distance > 0)
    eps = phi.inverse(y, t)
    reference = [decimal_eps(sigmoid, y[0, j], lo[0, j], up[0, j]) for j in range(t.size)]
    np.testing.assert_allclose(eps[0], reference, rtol=1e-8)  # 8 significant digits (in fact ~15)
    # back to y (where the distance is a normal float, not one of the last subnormals at 0):
    # the exact distance to the bound is kept to 1e-8 of itself ...
    normal = distance >= np.finfo(float).tiny
    below, above = phi.distances(eps, t)
    np.testing.assert_allclose((below if side == "lower" else above)[normal], distance[normal], rtol=1e-8)
    # ... and Phi(eps) rounds to y itself (up to one unit in the last place)
    back = phi.phi(eps, t)
    assert np.all(np.abs(back - y)[normal] <= (1e-8 * distance + np.spacing(np.abs(y)))[normal])


@pytest.mark.parametrize("sigmoid", SIGMOIDS, ids=sigmoid_id)
def test_last_floats_inside_the_corridor(sigmoid):
    phi = cb.eps_transform(cb.Corridor(-1.0, 0.0), sigmoid)
    y = np.array([np.nextafter(-1.0, 0.0), -5e-324, -1e-300, -0.5])
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        eps = phi.inverse(y, np.zeros(4))[0]
    assert eps[0] < -30 and eps[1] > 30 and eps[2] > 30 and eps[3] == pytest.approx(0.0, abs=1e-15)
    assert not np.any(np.isnan(eps))


# -- large |eps| --------------------------------------------------------------------------------


def decimal_sigmoid(sigmoid, eps):
    """``(s, 1 - s, ds)`` of the paper's sigmoids in 60-digit arithmetic (exact for |eps| = 700)."""
    with localcontext() as ctx:
        ctx.prec = 60
        e = Decimal(float(eps))
        if sigmoid == "rational":  # Example 1: S(eps) - r = eps / (|eps| + 1) = 2 s - 1
            w = e / (abs(e) + 1)
            return (1 + w) / 2, (1 - w) / 2, 1 / (2 * (abs(e) + 1) ** 2)
        if sigmoid == "logistic":  # Examples 2, 3
            return 1 / (1 + (-e).exp()), 1 / (1 + e.exp()), (-abs(e)).exp() / (1 + (-abs(e)).exp()) ** 2
        half = (-abs(e)).exp() / 2  # Example 4
        return (1 - half, half, half) if e >= 0 else (half, 1 - half, half)


LARGE_BANDS = {
    "moving": cb.Corridor(cb.funnel(-3.0, -0.5, 0.4), cb.sinusoid(0.5, 2.0, 2.0)),
    "fixed upper at 0": cb.Corridor(cb.sinusoid(0.5, 1.0, -2.0), 0.0),
    "Example 6 (5_11)": cb.corridor_5_11(2.01),
}


@pytest.mark.parametrize("band_name", list(LARGE_BANDS))
@pytest.mark.parametrize("sigmoid", SIGMOID_NAMES)
def test_large_eps_is_finite_warning_free_and_exact(band_name, sigmoid):
    phi = cb.eps_transform(LARGE_BANDS[band_name], sigmoid)
    t = np.array([0.0, 0.3, 2.0, 7.5, 40.0])
    for value in (-700.0, -500.0, -100.0, -37.5, 37.5, 100.0, 500.0, 700.0):
        eps = np.full((phi.v, t.size), value)
        # (gradual underflow, e.g. dlower * (1 - s) ~ 1e-311, is no error and stays accurate)
        with np.errstate(over="raise", divide="raise", invalid="raise"):
            y, d_eps, d_t = phi.phi(eps, t), phi.deps(eps, t), phi.dt(eps, t)
            below, above = phi.distances(eps, t)
        for got in (y, d_eps, d_t, below, above):
            assert np.all(np.isfinite(got))
        s, sc, ds = decimal_sigmoid(sigmoid, value)
        lo, up, dlo, dup = phi.corridor.evaluate(t)
        for i in range(phi.v):
            for j in range(t.size):
                L, U = Decimal(float(lo[i, j])), Decimal(float(up[i, j]))
                dL, dU = Decimal(float(dlo[i, j])), Decimal(float(dup[i, j]))
                with localcontext() as ctx:
                    ctx.prec = 60
                    want_y = U - (U - L) * sc if value >= 0 else L + (U - L) * s
                    want = {
                        "phi": (y, want_y),
                        "below": (below, (U - L) * s),
                        "above": (above, (U - L) * sc),
                        "deps": (d_eps, (U - L) * ds),
                        "dt": (d_t, dL * sc + dU * s),
                    }
                for name, (got, ref) in want.items():
                    assert got[i, j] == pytest.approx(float(ref), rel=1e-13, abs=1e-300), (name, value, i, j)


@pytest.mark.parametrize("sigmoid", SIGMOIDS, ids=sigmoid_id)
def test_derivative_of_eps_is_positive_and_decays_far_out(sigmoid):
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), sigmoid)
    eps = np.array([[-700.0, -50.0, -1.0, 0.0, 1.0, 50.0, 700.0]])
    d = phi.deps(eps, np.zeros(7))[0]
    assert np.all(d > 0)
    assert d[3] == d.max()  # steepest at eps = 0 (ERRATA.md 4 for the logistic)
    np.testing.assert_allclose(d, d[::-1], rtol=1e-14)  # the paper's sigmoids are odd about 1/2
    assert np.all(np.diff(d[3:]) < 0)


# -- shapes -----------------------------------------------------------------------------------


def moving_band(v):
    lower = [cb.funnel(-2.0 - i, -0.5, 0.3 + i) for i in range(v)]
    upper = [cb.sinusoid(0.5, 1.0 + i, 2.0 + i) for i in range(v)]
    return cb.Corridor(lower, upper)


@pytest.mark.parametrize("v", [1, 2, 3])
@pytest.mark.parametrize("m", [None, 0, 1, 4])
@pytest.mark.parametrize("sigmoid", SIGMOIDS, ids=sigmoid_id)
def test_shapes(v, m, sigmoid):
    phi = cb.eps_transform(moving_band(v), sigmoid)
    assert phi.v == v
    t = 0.4 if m is None else np.linspace(0.0, 5.0, m)
    want = (v,) if m is None else (v, m)
    eps = np.linspace(-3.0, 3.0, int(np.prod(want))).reshape(want)
    for method in ("phi", "deps", "dt", "margin"):
        assert getattr(phi, method)(eps, t).shape == want
    assert phi.inverse(phi.phi(eps, t), t).shape == want
    assert all(part.shape == want for part in phi.evaluate(eps, t))
    assert all(part.shape == want for part in phi.distances(eps, t))


@pytest.mark.parametrize("sigmoid", SIGMOIDS, ids=sigmoid_id)
@pytest.mark.parametrize("corridor, eps, t", [
    (cb.corridor_5_11(2.01), np.array([-2.0, 3.0]), 0.7),  # the simulator's fast path
    (cb.corridor_5_11(2.01), [-2.0, 3.0], np.float64(0.7)),
    (cb.corridor_5_11(2.01), np.array([[-2.0, 0.0], [3.0, 40.0]]), np.array([0.7, 2.0])),
    (cb.Corridor(0.0, [1.0, 2.0, 3.0]), 0.5, 1.0),  # a scalar eps for all channels
    (cb.scaled_corridor(-cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0), 1.5, 0.7),
    (cb.scaled_corridor(-cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0), [1.5, -700.0], [0.7, 3.0]),
], ids=["float t", "float64 t, list eps", "arrays", "broadcast", "v=1 scalars", "v=1 flat"])
def test_evaluate_is_phi_deps_dt(sigmoid, corridor, eps, t):
    phi = cb.eps_transform(corridor, sigmoid)
    got = phi.evaluate(eps, t)
    want = (phi.phi(eps, t), phi.deps(eps, t), phi.dt(eps, t))
    for g, w in zip(got, want):
        assert g.shape == w.shape == (phi.v,) + np.shape(t)
        np.testing.assert_allclose(g, w, rtol=1e-15, atol=0)


@pytest.mark.parametrize("sigmoid", SIGMOID_NAMES)
def test_channel_vector_broadcasts_over_time(sigmoid):
    phi = cb.eps_transform(moving_band(2), sigmoid)
    t = np.linspace(0.0, 5.0, 7)
    eps = np.array([-1.5, 2.0])
    full = np.repeat(eps[:, np.newaxis], t.size, axis=1)
    np.testing.assert_array_equal(phi.phi(eps, t), phi.phi(full, t))
    np.testing.assert_array_equal(phi.dt(eps, t), phi.dt(full, t))
    y = np.array([0.5, 1.0])
    np.testing.assert_array_equal(phi.inverse(y, t), phi.inverse(np.repeat(y[:, None], 7, axis=1), t))


def test_one_channel_accepts_scalars_and_flat_arrays():
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    assert phi.phi(0.0, 0.0).shape == (1,)
    np.testing.assert_allclose(phi.phi([0.0, math.log(3.0)], [0.0, 1.0]), [[0.0, 0.5]],
                               rtol=1e-15, atol=1e-16)
    np.testing.assert_allclose(phi.inverse(0.5, 0.0), [math.log(3.0)], rtol=1e-15)


@pytest.mark.parametrize("eps, t", [
    (np.zeros(3), 0.0), (np.zeros((2, 3)), 0.0),
    (np.zeros((2, 3)), np.zeros(4)), (np.zeros((3, 3)), np.zeros(3)),
])
def test_wrongly_shaped_eps_and_y(eps, t):
    phi = cb.eps_transform(moving_band(2))
    with pytest.raises(ValueError, match=r"^eps must have shape \(2,"):
        phi.phi(eps, t)
    with pytest.raises(ValueError, match=r"^eps must have shape"):
        phi.deps(eps, t)
    with pytest.raises(ValueError, match=r"^y must have shape \(2,"):
        phi.inverse(eps, t)


# -- outside the corridor ----------------------------------------------------------------------


@pytest.mark.parametrize("sigmoid", SIGMOIDS, ids=sigmoid_id)
def test_inverse_outside_is_infinite_on_the_side_it_left(sigmoid):
    phi = cb.eps_transform(moving_band(1), sigmoid)
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    lo, up = phi.corridor.lower(t)[0], phi.corridor.upper(t)[0]
    y = np.array([[lo[0] - 1.0, lo[1], up[2], up[3] + 1e-9, np.nan, np.inf, -np.inf]])
    with np.errstate(all="raise"):
        eps = phi.inverse(y, t)[0]
    np.testing.assert_array_equal(eps[[0, 1, 6]], -np.inf)
    np.testing.assert_array_equal(eps[[2, 3, 5]], np.inf)
    assert np.isnan(eps[4])


@pytest.mark.parametrize("sigmoid", SIGMOIDS, ids=sigmoid_id)
@pytest.mark.parametrize("corridor, want", [
    (cb.Corridor(1.0, 2.0), -np.inf), (cb.Corridor(-2.0, -1.0), np.inf),
    (cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0), -np.inf),
])
def test_inverse_at_zero_for_a_corridor_excluding_zero(sigmoid, corridor, want):
    # python-control evaluates static blocks with zero inputs first (STYLE.md)
    phi = cb.eps_transform(corridor, sigmoid)
    with np.errstate(all="raise"):
        assert phi.inverse(0.0, 0.0)[0] == want
        assert np.all(phi.inverse(np.zeros((1, 3)), np.array([0.0, 1.0, 2.0])) == want)


def test_inverse_mixes_inside_and_outside_channels():
    phi = cb.eps_transform(cb.Corridor([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]), "exponential")
    with np.errstate(all="raise"):
        eps = phi.inverse([0.5, 2.0, -2.0], 0.0)
    np.testing.assert_array_equal(eps, [0.0, np.inf, -np.inf])


# -- the paper's examples, written out independently -------------------------------------------

T = np.linspace(0.0, 15.0, 31)
# |eps| <= 20: y = Phi(eps) resolves eps to ~1e-7 there, enough to compare inverses
EPS = np.concatenate([-np.geomspace(20.0, 1e-3, 25), [0.0], np.geomspace(1e-3, 20.0, 25)])
TT, EE = np.meshgrid(T, EPS, indexing="ij")
TT, EE = TT.reshape(-1), EE.reshape(1, -1)


def g_funnel(t):  # (2_9) with Example 5's numbers
    return (4.01 - 0.1) * np.exp(-0.5 * t) + 0.1


@pytest.mark.parametrize("r", [1.0, 0.0, -2.5])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_example_1(r, sign):
    g = sign * cb.funnel(4.01, 0.1, 0.5)
    gt = sign * g_funnel(TT)
    phi = cb.eps_transform(cb.scaled_corridor(g, r - 1, r + 1), "rational")

    def paper_phi(eps):  # Phi = g S(eps), S = eps / (|eps| + 1) + r
        return gt * (eps / (np.abs(eps) + 1) + r)

    if sign > 0:
        np.testing.assert_allclose(phi.phi(EE, TT), paper_phi(EE), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(phi.deps(EE, TT), gt / (np.abs(EE) + 1) ** 2, rtol=1e-13)
    else:  # for g < 0 ours increases in eps: it is the paper's Phi(-eps) (eps_transform.py)
        np.testing.assert_allclose(phi.phi(EE, TT), paper_phi(-EE), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(phi.deps(EE, TT), -gt / (np.abs(EE) + 1) ** 2, rtol=1e-13)
    y = paper_phi(EE)
    s = y / gt - r  # ERRATA.md 3: sign(s) = sign(eps), eps = s / (1 - |s|), both signs of g
    errata = s / (1 - np.abs(s))
    printed = (y - r * gt) / (gt - (y - r * gt) * np.sign(EE))  # with the unknowable sign(eps)
    np.testing.assert_allclose(errata, EE, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(printed, EE, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(phi.inverse(y, TT), sign * errata, rtol=1e-12, atol=1e-13)
    # the corridor (r - 1) g < y < (r + 1) g for g > 0, turned around for g < 0
    lo, up = sorted([(r - 1) * gt, (r + 1) * gt], key=lambda b: b[0])
    np.testing.assert_allclose(phi.corridor.lower(TT)[0], lo, rtol=1e-14)
    np.testing.assert_allclose(phi.corridor.upper(TT)[0], up, rtol=1e-14)


@pytest.mark.parametrize("r_low, r_up", [(0.5, 1.5), (0.8, 1.0)])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_example_2(r_low, r_up, sign):
    g = sign * cb.funnel(4.01, 0.1, 0.5)
    gt = sign * g_funnel(TT)
    phi = cb.eps_transform(cb.scaled_corridor(g, r_low, r_up), "logistic")
    e = EE if sign > 0 else -EE  # for g < 0 ours is the paper's Phi(-eps)
    paper = gt * (r_up * np.exp(e) + r_low) / (np.exp(e) + 1)
    np.testing.assert_allclose(phi.phi(EE, TT), paper, rtol=1e-14)
    y = phi.phi(EE, TT)
    corrected = np.log((y - r_low * gt) / (r_up * gt - y))  # ERRATA.md 1
    np.testing.assert_allclose(phi.inverse(y, TT), sign * corrected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(corrected, e, rtol=1e-6, atol=1e-12)
    with np.errstate(invalid="ignore"):
        printed = np.log(r_low * gt * y / (y - r_up * gt))
    if sign > 0:  # the printed inverse takes the log of a negative number ...
        assert np.all(np.isnan(printed))
    else:  # ... or gives the wrong eps
        assert np.max(np.abs(printed - e)) > 1.0


def example_3_and_4_band():
    # independent bounds: g_low from (2_9) with a negative sign, g_up a sinusoid (2_11)
    return cb.Corridor(-cb.funnel(3.0, 0.5, 0.4), cb.sinusoid(0.3, 1.0, 0.3 + 0.5))


def bounds_of_example_3_and_4(t):
    g_low = -((3.0 - 0.5) * np.exp(-0.4 * t) + 0.5)
    g_up = 0.3 * np.sin(t) + 0.8
    dg_low = 0.4 * (3.0 - 0.5) * np.exp(-0.4 * t)
    dg_up = 0.3 * np.cos(t)
    return g_low, g_up, dg_low, dg_up


def test_example_3():
    phi = cb.eps_transform(example_3_and_4_band(), "logistic")
    g_low, g_up, dg_low, dg_up = bounds_of_example_3_and_4(TT)
    ex = np.exp(EE)
    paper = (g_up * ex + g_low) / (ex + 1)
    np.testing.assert_allclose(phi.phi(EE, TT), paper, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(phi.dt(EE, TT), (dg_up * ex + dg_low) / (ex + 1), rtol=1e-13, atol=1e-15)
    # ERRATA.md 4: (dPhi/deps)^-1 = 4 cosh^2(eps/2) / (g_up - g_low), smallest at eps = 0
    inv_deps = 4 * np.cosh(EE / 2) ** 2 / (g_up - g_low)
    np.testing.assert_allclose(1 / phi.deps(EE, TT), inv_deps, rtol=1e-12)
    curve = (1 / phi.deps(EE, TT)).reshape(T.size, EPS.size)
    zero = EPS.size // 2
    assert np.all(curve.argmin(axis=1) == zero)
    assert np.all(np.diff(curve[:, zero:], axis=1) > 0) and np.all(np.diff(curve[:, :zero + 1], axis=1) < 0)
    y = phi.phi(EE, TT)
    printed = np.log((g_low - y) / (y - g_up))  # printed inverse of Example 3: right as printed
    np.testing.assert_allclose(printed, EE, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(phi.inverse(y, TT), np.log((y - g_low) / (g_up - y)), rtol=1e-9, atol=1e-12)


def test_example_4():
    phi = cb.eps_transform(example_3_and_4_band(), "exponential")
    g_low, g_up, dg_low, dg_up = bounds_of_example_3_and_4(TT)
    paper = np.where(EE >= 0, g_up + 0.5 * (g_low - g_up) * np.exp(-EE),
                     g_low + 0.5 * (g_up - g_low) * np.exp(EE))
    np.testing.assert_allclose(phi.phi(EE, TT), paper, rtol=1e-14, atol=1e-15)
    paper_deps = 0.5 * (g_up - g_low) * np.exp(-np.abs(EE))  # C1 at eps = 0 (ERRATA.md 2)
    np.testing.assert_allclose(phi.deps(EE, TT), paper_deps, rtol=1e-13)
    paper_dt = np.where(EE >= 0, dg_up + 0.5 * (dg_low - dg_up) * np.exp(-EE),
                        dg_low + 0.5 * (dg_up - dg_low) * np.exp(EE))
    np.testing.assert_allclose(phi.dt(EE, TT), paper_dt, rtol=1e-12, atol=1e-14)
    y = phi.phi(EE, TT)
    mid = (g_up + g_low) / 2  # ERRATA.md 2: the branch point is Phi(0, t), not y = 0
    np.testing.assert_allclose(phi.phi(np.zeros((1, TT.size)), TT)[0], mid, rtol=1e-15, atol=1e-16)
    with np.errstate(invalid="ignore", divide="ignore"):
        corrected = np.where(y >= mid, np.log((g_up - g_low) / (2 * (g_up - y))),
                             np.log(2 * (y - g_low) / (g_up - g_low)))
        printed = np.where(y >= 0, np.log((g_up - g_low) / (2 * (g_up - y))),
                           np.log(2 * (y - g_low) / (g_up - g_low)))
    np.testing.assert_allclose(corrected, EE, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(phi.inverse(y, TT), corrected, rtol=1e-9, atol=1e-12)
    # this corridor is not symmetric about 0, so the printed branch conditions fail between 0 and mid
    wrong = (np.minimum(0, mid) < y) & (y < np.maximum(0, mid))
    assert wrong.any()
    # the two branches agree to first order at mid (Phi is C1): the printed one is off by ~eps^2
    assert np.all(np.abs(printed[wrong] - EE[wrong]) >= 0.5 * EE[wrong] ** 2)
    assert np.max(np.abs(printed[wrong] - EE[wrong])) > 0.1
    # with g_up = -g_low (mid = 0) the printed form is right
    sym = cb.eps_transform(cb.Corridor(-2.0, 2.0), "exponential")
    y = sym.phi(EPS, np.zeros(EPS.size))[0]
    printed = np.where(y >= 0, np.log(4 / (2 * (2 - y))), np.log(2 * (y + 2) / 4))
    np.testing.assert_allclose(printed, EPS, rtol=1e-6, atol=1e-12)


def test_figure_1_curves():
    eps = np.linspace(-10, 10, 201)
    rational = cb.eps_transform(cb.Corridor(0.0, 2.0), "rational")  # r = 1, g = 1
    logistic = cb.eps_transform(cb.Corridor(0.5, 1.5), "logistic")  # r_up = 1.5, r_low = 0.5
    np.testing.assert_allclose(rational.phi(eps, np.zeros(eps.size))[0], eps / (1 + np.abs(eps)) + 1,
                               rtol=1e-14)
    np.testing.assert_allclose(logistic.phi(eps, np.zeros(eps.size))[0],
                               (1.5 * np.exp(eps) + 0.5) / (np.exp(eps) + 1), rtol=1e-14)


# -- sigmoids ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name, cls", [("rational", cb.transforms.RationalSigmoid),
                                       ("logistic", cb.transforms.LogisticSigmoid),
                                       ("exponential", cb.transforms.ExponentialSigmoid)])
def test_sigmoid_names(name, cls):
    phi = cb.eps_transform(cb.Corridor(0.0, 1.0), sigmoid=name)
    assert type(phi.sigmoid) is cls and phi.sigmoid.name == name
    assert f"sigmoid={name!r}" in repr(phi)


def test_default_sigmoid_is_logistic_and_classes_are_accepted():
    corridor = cb.Corridor(0.0, 1.0)
    assert cb.eps_transform(corridor).sigmoid.name == "logistic"
    assert isinstance(cb.eps_transform(corridor, CauchySigmoid).sigmoid, CauchySigmoid)


@pytest.mark.parametrize("sig", SIGMOIDS, ids=sigmoid_id)
def test_sigmoid_complement_and_inverse(sig):
    sig = cb.transforms.as_sigmoid(sig)
    eps = np.linspace(-30, 30, 121)
    s, sc = sig.s(eps), sig.sc(eps)
    np.testing.assert_allclose(s + sc, 1.0, rtol=1e-15)
    np.testing.assert_allclose(sig.inverse(s, sc), eps, rtol=1e-9, atol=1e-9 if sig.name != "user" else 1e-6)


def test_unknown_sigmoid_name():
    with pytest.raises(ValueError, match=r"^unknown sigmoid 'tanh'; use one of \['exponential', 'logistic', "
                                         r"'rational'\] or a Sigmoid object"):
        cb.eps_transform(cb.Corridor(0.0, 1.0), sigmoid="tanh")


@pytest.mark.parametrize("bad", [3, None, math.tanh, np.tanh])
def test_sigmoid_that_is_not_a_sigmoid(bad):
    with pytest.raises(TypeError, match=r"^sigmoid must be a name in .* or a ctrlbounds.Sigmoid instance"):
        cb.eps_transform(cb.Corridor(0.0, 1.0), sigmoid=bad)


class Decreasing(cb.Sigmoid):
    def s(self, eps):
        return 1 / (1 + np.exp(np.asarray(eps, dtype=float)))

    def ds(self, eps):
        return -self.s(eps) * (1 - self.s(eps))


class Wiggly(cb.Sigmoid):  # s(eps) = logistic(eps - 2 sin eps): falls where cos eps > 1/2
    def s(self, eps):
        return 1 / (1 + np.exp(-(np.asarray(eps, dtype=float) - 2 * np.sin(eps))))

    def ds(self, eps):
        s = self.s(eps)
        return s * (1 - s) * (1 - 2 * np.cos(eps))


class Flat(cb.Sigmoid):  # increasing, but with ds = 0 on [-1, 1]
    def s(self, eps):
        eps = np.asarray(eps, dtype=float)
        return 1 / (1 + np.exp(-np.sign(eps) * np.maximum(np.abs(eps) - 1, 0)))

    def ds(self, eps):
        s = self.s(eps)
        return np.where(np.abs(eps) <= 1, 0.0, s * (1 - s))


class HalfRange(cb.Sigmoid):  # onto (0, 1/2) only
    def s(self, eps):
        return 0.5 / (1 + np.exp(-np.asarray(eps, dtype=float)))

    def ds(self, eps):
        return 2 * self.s(eps) * (1 - 2 * self.s(eps))


class Outside(cb.Sigmoid):  # onto (-1, 2)
    def s(self, eps):
        return -1 + 3 / (1 + np.exp(-np.asarray(eps, dtype=float)))

    def ds(self, eps):
        e = np.asarray(eps, dtype=float)
        return 3 * np.exp(-e) / (1 + np.exp(-e)) ** 2


class Scalar(cb.Sigmoid):  # not vectorized
    def s(self, eps):
        return 0.5

    def ds(self, eps):
        return 1.0


@pytest.mark.parametrize("sig, message", [
    (Decreasing(), r"^sigmoid Decreasing\(\) is not increasing: s\(-36\.969\d*\) = 1\.0, "),
    (Wiggly(), r"^sigmoid Wiggly\(\) is not increasing: s\(-?\d"),
    (Flat(), r"^sigmoid Flat\(\) is not increasing: .* ds\(-0\.9658\d*\) = 0\.0$"),
    (HalfRange(), r"^sigmoid HalfRange\(\) must tend to 0 and 1: s\(-1e6\) = 0\.0, s\(1e6\) = 0\.5$"),
    (Outside(), r"^sigmoid Outside\(\) must map into \(0, 1\): s\(-1000000\.0\) = -1\.0$"),
    (Scalar(), r"^sigmoid Scalar\(\) must be vectorized"),
])
def test_bad_user_sigmoids(sig, message):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # exp overflow inside the user's code
        with pytest.raises(ValueError, match=message):
            cb.eps_transform(cb.Corridor(0.0, 1.0), sigmoid=sig)


def test_eps_transform_bad_arguments():
    with pytest.raises(TypeError, match=r"^corridor must be a ctrlbounds.Corridor, got tuple"):
        cb.eps_transform((0.0, 1.0))
    with pytest.raises(TypeError, match=r"^eps_transform\(\) got an unexpected keyword argument 'sigma'"):
        cb.eps_transform(cb.Corridor(0.0, 1.0), sigma="logistic")


def test_evaluate_on_matches_evaluate_and_checks_shapes():
    phi = cb.eps_transform(cb.corridor_5_11(3.0), "logistic")
    t = np.linspace(0.0, 4.0, 5)
    eps = np.random.default_rng(3).normal(scale=5.0, size=(2, 5))
    for got, want in zip(phi.evaluate_on(eps, phi.corridor.evaluate(t)), phi.evaluate(eps, t)):
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match=r"^eps has shape \(2, 4\) but the bounds have shape \(2, 5\)"):
        phi.evaluate_on(eps[:, :4], phi.corridor.evaluate(t))
    with pytest.raises(ValueError, match="^bounds must be"):
        phi.evaluate_on(eps, phi.corridor.evaluate(t)[:2])


# -- far from zero: offsets up to 1e9, widths 1e-6 to 1e6 ----------------------------------------

FAR = [(c, w) for c in [0.0, 128.0, 1e3, 1e6, 1e9, -1e6] for w in [1e-6, 1e-3, 1.0, 1e3, 1e6]
       if w >= 16 * np.spacing(abs(c) + w)]  # the width spans at least 16 floats there


@pytest.mark.parametrize("sigmoid", SIGMOID_NAMES)
@pytest.mark.parametrize("lower, width", FAR)
def test_accurate_in_relative_terms_far_from_zero(sigmoid, lower, width):
    """phi, distances, margin and both round trips at any position and width (eq. (2_2)).

    Errors are measured against the width and the output's float spacing, never
    against 1 (the position's digits carry no information about eps).  The paper's
    sigmoids only: the user sigmoids above cancel in their tails (0.5 - 0.5 + ...).
    """
    phi = cb.eps_transform(cb.Corridor(lower, lower + width), sigmoid)
    lo, up = float(phi.corridor.lower(0.0)[0]), float(phi.corridor.upper(0.0)[0])
    w = up - lo
    sig = phi.sigmoid
    eps = np.concatenate([-np.logspace(3, -3, 40), [0.0], np.logspace(-3, 3, 40)])
    t = np.zeros(eps.size)
    s, sc = sig.s(eps), sig.sc(eps)
    y = phi.phi(eps[None], t)[0]
    spacing = np.spacing(np.maximum(abs(lo), abs(up)))
    # phi: the distance to the nearer bound is width s (or width (1 - s)), to the output's float.
    near = np.where(eps >= 0, (up - y) - w * sc, (y - lo) - w * s)
    assert np.all(np.abs(near) <= spacing)
    assert np.all((lo <= y) & (y <= up))
    below, above = phi.distances(eps[None], t)
    np.testing.assert_allclose(below[0], w * s, rtol=2 * np.finfo(float).eps)
    np.testing.assert_allclose(above[0], w * sc, rtol=2 * np.finfo(float).eps)
    np.testing.assert_array_equal(phi.margin(eps[None], t)[0], np.minimum(below[0], above[0]))
    # y -> eps -> y: to two floats of y plus |eps| ulps of the distance to the bound.
    r = np.concatenate([np.logspace(-12, np.log10(0.5), 30), 1 - np.logspace(-12, np.log10(0.5), 30)])
    ys = np.where(r < 0.5, lo + w * r, up - w * (1 - r))
    ys = ys[(ys > lo) & (ys < up)]
    e = phi.inverse(ys[None], np.zeros(ys.size))[0]
    back = phi.phi(e[None], np.zeros(ys.size))[0]
    distance = np.minimum(ys - lo, up - ys)
    ulp = np.finfo(float).eps
    assert np.all(np.abs(back - ys) <= 2 * np.spacing(np.abs(ys)) + 8 * ulp * (1 + np.abs(e)) * distance)
    # eps -> y -> eps where the output resolves the distance: to one float of y in eps.
    resolved = phi.margin(eps[None], t)[0] > 4 * spacing
    e_back = phi.inverse(y[None], t)[0]
    with np.errstate(divide="ignore"):  # dPhi/deps underflows to 0 for |eps| ~ 1000
        allowed = 2 * spacing / phi.deps(eps[None], t)[0] + 8 * ulp * np.maximum(1.0, np.abs(eps))
    assert np.all(np.abs(e_back - eps)[resolved] <= allowed[resolved])
