"""Exit thresholds and saturation relative to the corridor's width (issues 10 and 11).

``lower + 1e-14 * width`` rounds back to ``lower`` once ``|lower|/width``
exceeds about 128, so thresholds computed from absolute positions were
infinite there: the scalar drift ``x' = f`` never left ``(1e3, 1e3 + 1)``.
Here:

- :meth:`Transform.eps_at_margin` and :func:`saturation_limit` at every
  offset and width (closed forms, properties, the generic bisection);
- the drift exits at the time the geometry gives, for every sigmoid,
  offset, width, method, in :func:`cb.simulate` and :func:`cb.sweep`;
- :meth:`Sigmoid.log_slope` against finite differences;
- the interface the batch loop uses (``curvature``, ``output_and_margin``,
  ``time_data``/``evaluate_on``) against the generic defaults;
- the Examples of the touched modules run.
"""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ctrlbounds as cb
from ctrlbounds.blocks.transform_block import saturation_limit
from ctrlbounds.transforms import as_sigmoid
from _transforms import Delegating
from ctrlbounds.transforms.base import Transform

SIGMOIDS = ["logistic", "rational", "exponential"]
ULP = np.finfo(float).eps

#: The exit margin of cb.simulate and cb.sweep (a fraction of the width).
EXIT_MARGIN = 1e-14

#: |eps| at margin m, closed forms: (2_2) with the sigmoids of Examples 1-4 (ERRATA.md 1-3).
CLOSED_FORMS = {
    "logistic": lambda m: np.log((1 - m) / m),
    "rational": lambda m: (1 - 2 * m) / (2 * m),
    "exponential": lambda m: -np.log(2 * m),
}

OFFSETS = [0.0, 128.0, 1e3, 1e6, 1e9]
WIDTHS = [1e-6, 1e-3, 1.0, 1e3, 1e6]


def resolvable(lower, width):
    """The width spans at least 16 floats at the corridor's position."""
    return width >= 16 * np.spacing(abs(lower) + width)


CORRIDORS = [(c, w) for c in OFFSETS + [-1e3] for w in WIDTHS if resolvable(c, w)]


class ExactMargin(Delegating):
    """:class:`Delegating` with the inner transform's exact margin (the bisection's input)."""

    def margin(self, eps, t):
        return self.inner.margin(eps, t)


# -- eps_at_margin and saturation_limit ------------------------------------------------------


@pytest.mark.parametrize("sigmoid", SIGMOIDS)
@pytest.mark.parametrize("lower, width", CORRIDORS)
@pytest.mark.parametrize("margin", [EXIT_MARGIN, 1e-15, 1e-3])
def test_eps_at_margin_is_the_closed_form_at_every_offset(sigmoid, lower, width, margin):
    phi = cb.eps_transform(cb.Corridor(lower, lower + width), sigmoid)
    eps_low, eps_up = phi.eps_at_margin(margin, 0.0)
    want = CLOSED_FORMS[sigmoid](margin)
    np.testing.assert_allclose([eps_low[0], eps_up[0]], [-want, want], rtol=4 * ULP)
    assert float(saturation_limit(phi, 0.0, margin)[0]) == max(-eps_low[0], eps_up[0])
    below, above = phi.distances(np.array([eps_low[0], eps_up[0]]), np.zeros(2))
    true_width = phi.corridor.width(0.0)[0]
    np.testing.assert_allclose([below[0, 0], above[0, 1]], margin * true_width, rtol=64 * ULP)


def test_saturation_limit_before_and_after():
    """Issue 10's numbers: the threshold was infinite from |lower|/width ~ 128 on."""
    for lower in [128.0, 1e3, 1e6]:
        phi = cb.eps_transform(cb.Corridor(lower, lower + 1.0), "logistic")
        with np.errstate(all="ignore"):  # the old formula: an inverse at an absolute position
            old = np.abs(phi.inverse(phi.corridor.upper(0.0) - EXIT_MARGIN, 0.0))
        assert np.isinf(old)
        np.testing.assert_allclose(saturation_limit(phi, 0.0, EXIT_MARGIN), 32.236191301916634,
                                   rtol=4 * ULP)


def test_eps_at_margin_shapes_and_time_independence():
    corridor = cb.Corridor([0.0, 1e6], [1.0, 1e6 + 2.0])
    phi = cb.eps_transform(corridor, "exponential")
    low, up = phi.eps_at_margin(1e-6, np.linspace(0.0, 3.0, 4))
    assert low.shape == up.shape == (2, 4)
    assert np.all(low == low[0, 0]) and np.all(up == -low)
    assert saturation_limit(phi, np.zeros(3)).shape == (2, 3)


@pytest.mark.parametrize("margin", [0.0, -1e-3, 0.5, 0.7, np.nan, "1e-3", True, None])
def test_eps_at_margin_rejects_bad_margins(margin):
    phi = cb.eps_transform(cb.Corridor(0.0, 1.0))
    with pytest.raises(ValueError, match=r"^margin must be a number in \(0, 0.5\)"):
        phi.eps_at_margin(margin, 0.0)
    with pytest.raises(ValueError, match=r"^margin must be a number in \(0, 0.5\)"):
        Delegating(phi).eps_at_margin(margin, 0.0)
    with pytest.raises(ValueError, match=r"^margin must be a number in \(0, 0.5\)"):
        cb.transform_system(phi, margin=margin)


@settings(max_examples=200, deadline=None)
@given(sigmoid=st.sampled_from(SIGMOIDS), lower=st.floats(-1e9, 1e9),
       log_width=st.floats(-6, 6), log_margin=st.floats(-300, np.log10(0.499)))
def test_output_at_eps_at_margin_is_margin_widths_from_the_bound(sigmoid, lower, log_width,
                                                                  log_margin):
    width = 10.0 ** log_width
    if not resolvable(lower, width):
        return
    margin = 10.0 ** log_margin
    phi = cb.eps_transform(cb.Corridor(lower, lower + width), sigmoid)
    eps_low, eps_up = phi.eps_at_margin(margin, 0.0)
    below, above = phi.distances(np.array([eps_low[0], eps_up[0]]), np.zeros(2))
    true_width = phi.corridor.width(0.0)[0]
    # eps is rounded: for s ~ e^-|eps| that is |eps| ulps of s, for the rational s ~ 1/|eps| one.
    tol = 8 * ULP * (1.0 if sigmoid == "rational" else max(1.0, abs(eps_up[0])))
    np.testing.assert_allclose([below[0, 0], above[0, 1]], margin * true_width, rtol=tol)
    # Wherever the output can show it, Phi is on the right side of the mid-point.
    y = phi.phi(np.array([eps_low[0], eps_up[0]]), np.zeros(2))[0]
    mid = lower + 0.5 * true_width
    assert y[0] <= mid <= y[1]


@settings(max_examples=60, deadline=None)
@given(sigmoid=st.sampled_from(SIGMOIDS), lower=st.floats(-1e3, 1e3),
       log_width=st.floats(-3, 3), log_margin=st.floats(-15, np.log10(0.49)))
def test_generic_eps_at_margin_bisects_an_exact_margin(sigmoid, lower, log_width, log_margin):
    """The default of Transform, on an exact margin, is the closed form to a few ulps."""
    width, margin = 10.0 ** log_width, 10.0 ** log_margin
    phi = cb.eps_transform(cb.Corridor(lower, lower + width), sigmoid)
    got = ExactMargin(phi).eps_at_margin(margin, 0.0)
    want = phi.eps_at_margin(margin, 0.0)
    np.testing.assert_allclose(np.concatenate(got), np.concatenate(want), rtol=16 * ULP, atol=8 * ULP)


@pytest.mark.parametrize("sigmoid", SIGMOIDS)
@pytest.mark.parametrize("lower", [0.0, 1e3, 1e6])
def test_generic_eps_at_margin_is_finite_where_the_output_cannot_show_the_margin(sigmoid, lower):
    """With the rounded generic margin the threshold is where Phi first leaves the bound's float."""
    phi = cb.eps_transform(cb.Corridor(lower, lower + 1.0), sigmoid)
    user = Delegating(phi)
    eps = np.concatenate(user.eps_at_margin(EXIT_MARGIN, 0.0))
    assert np.all(np.isfinite(eps)) and eps[0] < 0 < eps[1]
    below, above = phi.distances(eps, np.zeros(2))
    # Off the margin asked by at most the output's float spacing at the bound (the
    # rounding of the generic margin: 2.2e-16 at the upper bound of (0, 1), 1.2e-10 at
    # 1e6), plus the bisection's precision (|eps| ulps relative).
    for distance, bound in [(below[0, 0], lower), (above[0, 1], lower + 1.0)]:
        assert 0 < distance
        assert abs(distance - EXIT_MARGIN) <= np.spacing(bound) + 64 * ULP * EXIT_MARGIN
    assert float(saturation_limit(user, 0.0, EXIT_MARGIN)[0]) == np.max(np.abs(eps))


# -- the drift x' = f leaves at the time the geometry gives --------------------------------------


def drift_loop(lower, width, sigmoid, gain=0.0):
    """``x' = f`` (u = 0 with ``gain = 0``) on ``(lower, lower + width)``, from the middle."""
    plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]])
    ctrl = cb.state_feedback([[0.0]], [[1.0]], [[1.0]], K=gain)
    corridor = cb.Corridor(lower, lower + width)
    clsys = cb.closed_loop(plant, cb.eps_transform(corridor, sigmoid), ctrl)
    lo, up = float(corridor.lower(0.0)[0]), float(corridor.upper(0.0)[0])
    return clsys, lo, up, lo + 0.5 * (up - lo)


def exit_time(lo, up, y0, direction, margin=EXIT_MARGIN):
    """With ``f = direction * (up - lo)`` the output moves one width per unit time.

    It leaves ``margin`` widths before the bound it runs to: at
    ``(up - y0)/width - margin`` upwards (0.5 from the exact middle).
    """
    width = up - lo
    return ((up - y0) if direction > 0 else (y0 - lo)) / width - margin


#: Tolerances at which each solve_ivp method places the exit within 1e-8 (measured:
#: 2e-9 or better); at the defaults (1e-8, 1e-10) LSODA and BDF are off by 3e-8 to 7e-8.
METHOD_TOLERANCES = {"LSODA": (1e-10, 1e-12), "RK45": (None, None), "Radau": (None, None),
                     "BDF": (1e-10, 1e-12)}

def _method_cases():
    """(lower, sigmoid, method); the stiff methods on the rational sigmoid once (4-8 s each).

    Radau and BDF stop at |eps| ~ 1e12-1e13 there (1e-13 widths from the bound, the step at
    the float spacing); simulate takes a failure within sqrt(exit_margin) of the width as
    the exit, the same rule for every sigmoid.
    """
    for method in METHOD_TOLERANCES:
        for sigmoid in SIGMOIDS:
            if sigmoid == "rational" and method in ("Radau", "BDF"):
                yield 1e3, sigmoid, method
                continue
            for lower in [0.0, 128.0, 1e3, 1e6]:
                yield lower, sigmoid, method


@pytest.mark.timeout(60)
@pytest.mark.parametrize("lower, sigmoid, method", list(_method_cases()))
def test_drift_exits_at_half_width_time_with_every_method(lower, sigmoid, method):
    clsys, lo, up, y0 = drift_loop(lower, 1.0, sigmoid)
    rtol, atol = METHOD_TOLERANCES[method]
    with pytest.raises(cb.CorridorExit) as info:
        cb.simulate(clsys, np.linspace(0.0, 1.0, 11), x0=[y0], f=1.0, method=method, rtol=rtol, atol=atol)
    # where a stiff method gives up next to the bound (the rational sigmoid), the exit is
    # where it stopped, within sqrt(exit_margin) = 1e-7 widths of the bound: at the drift's
    # unit rate that is 1e-7 s (scipy 1.17's BDF stops at 1.1e-8 widths)
    tol = 1e-7 if sigmoid == "rational" and method in ("Radau", "BDF") else 1e-8
    assert abs(info.value.t - 0.5) < tol
    assert abs(info.value.t - exit_time(lo, up, y0, 1.0)) < tol
    assert info.value.channel == 0 and info.value.upper == up
    assert up - info.value.value <= tol  # y on the upper bound, to the solver's accuracy
    response = info.value.response
    assert not response.inside and response.t_exit == info.value.t
    assert np.all(np.isfinite(response.signal("eps")))


@pytest.mark.timeout(60)
@pytest.mark.parametrize("direction", [1.0, -1.0], ids=["up", "down"])
@pytest.mark.parametrize("sigmoid", SIGMOIDS)
@pytest.mark.parametrize("lower, width", [(c, w) for c, w in CORRIDORS if c in (0.0, 1e3, -1e3)]
                         + [(1e9, 1e-3), (1e9, 1.0), (1e6, 1e-6)])
def test_drift_exits_at_the_scaled_time_for_every_width(lower, width, sigmoid, direction):
    """``f = +-width``: in eps-coordinates every corridor is the same loop, eq. (2_3)."""
    clsys, lo, up, y0 = drift_loop(lower, width, sigmoid)
    response = cb.simulate(clsys, np.linspace(0.0, 1.0, 11), x0=[y0], f=direction * (up - lo), rtol=1e-10, atol=1e-12, on_exit="return")
    assert response.t_exit is not None and response.exit_channel == 0
    assert abs(response.t_exit - exit_time(lo, up, y0, direction)) < 1e-8
    # It stops at the relative margin, on the side it ran to: the event's time is exact to
    # 4 ulps (4.4e-16), which near the bound is 4% of a 1e-14-width distance.
    assert 0.5 * EXIT_MARGIN < response.margin[0, -1] / (up - lo) < 2.0 * EXIT_MARGIN
    assert np.sign(response.signal("eps")[0, -1]) == direction


@pytest.mark.timeout(60)
@pytest.mark.parametrize("sigmoid", ["logistic", "exponential"])
def test_drift_with_a_tiny_gain_exits(sigmoid):
    """``u = -1e-12 eps`` barely slows the drift; with an infinite threshold the run hung."""
    clsys, lo, up, y0 = drift_loop(1e3, 1.0, sigmoid, gain=1e-12)
    response = cb.simulate(clsys, np.linspace(0.0, 1.0, 11), x0=[y0], f=1.0, rtol=1e-10, atol=1e-12, on_exit="return")
    assert abs(response.t_exit - 0.5) < 1e-8


def drift_build(params):
    clsys, _, _, y0 = drift_loop(params["lower"], 1.0, params["sigmoid"])
    return clsys, [y0]


#: (method, sigmoid, rtol, path).  The batch RK45 cannot step to the rational
#: sigmoid's threshold (eps = 5e13, 1e-14 widths: its step falls below the float
#: spacing at t = 0.5); the sweep then re-simulates with cb.simulate (LSODA), whose
#: exit at the default rtol is 2.7e-8 early, 4e-10 at rtol 1e-10.
SWEEP_CASES = [("Radau", s, None, "batch") for s in SIGMOIDS] + [
    ("RK45", "logistic", None, "batch"), ("RK45", "exponential", None, "batch"),
    ("RK45", "rational", 1e-10, "simulate")]


@pytest.mark.timeout(60)
@pytest.mark.parametrize("method, sigmoid, rtol, path", SWEEP_CASES)
def test_sweep_reports_the_drift_exit(method, sigmoid, rtol, path):
    space = {"lower": [0.0, 128.0, 1e3, 1e6], "sigmoid": [sigmoid]}
    result = cb.sweep(drift_build, space, np.linspace(0.0, 1.0, 11), n=4, sampler="grid", f=1.0,
                      progress=False, method=method, rtol=rtol,
                      atol=None if rtol is None else 1e-12)
    frame = result.to_pandas()
    assert sorted(frame["lower"]) == space["lower"]
    assert list(frame["status"]) == ["exited"] * 4
    assert list(frame["path"]) == [path] * 4
    assert list(frame["exit_channel"]) == [0] * 4
    np.testing.assert_allclose(frame["t_exit"], 0.5, atol=1e-8)
    assert not frame["inside"].any()


# -- log_slope ----------------------------------------------------------------------------------


class CauchySigmoid(cb.Sigmoid):
    """A user sigmoid ``1/2 + arctan(eps)/pi``: the default log_slope and inverse."""

    def s(self, eps):
        return 0.5 + np.arctan(np.asarray(eps, dtype=float)) / np.pi

    def ds(self, eps):
        return 1.0 / (np.pi * (1.0 + np.asarray(eps, dtype=float) ** 2))


def log_ds_difference(sigmoid, eps, h):
    """Central difference of ``ln s'`` (s' from its own closed form)."""
    return (np.log(sigmoid.ds(eps + h)) - np.log(sigmoid.ds(eps - h))) / (2 * h)


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(SIGMOIDS), eps=st.floats(-600.0, 600.0))
def test_log_slope_matches_finite_differences(name, eps):
    sigmoid = as_sigmoid(name)
    h = 1e-4 * max(1.0, abs(eps))
    if abs(eps) <= 2 * h:  # the rational and exponential s' have a kink at 0
        eps = 3 * h if eps >= 0 else -3 * h
    got = float(sigmoid.log_slope(eps))
    want = float(log_ds_difference(sigmoid, eps, h))
    # Truncation h^2 |(ln s')'''| / 6 and rounding ULP |ln s'| / h, both below 1e-6 here.
    assert abs(got - want) <= 1e-6 * max(1.0, abs(want)) + 4 * ULP * (1 + abs(eps)) / h


@pytest.mark.parametrize("name", SIGMOIDS)
def test_log_slope_is_odd_and_vectorized(name):
    sigmoid = as_sigmoid(name)
    eps = np.array([[-50.0, -1.0, 0.0], [0.5, 3.0, 700.0]])
    slope = sigmoid.log_slope(eps)
    assert slope.shape == eps.shape and slope[0, 2] == 0.0
    np.testing.assert_array_equal(sigmoid.log_slope(-eps), -slope)


@settings(max_examples=100, deadline=None)
@given(eps=st.floats(-1e3, 1e3))
def test_default_log_slope_is_a_central_difference(eps):
    sigmoid = CauchySigmoid()
    want = -2.0 * eps / (1.0 + eps ** 2)  # ln s' = -ln(pi) - ln(1 + eps^2)
    # Rounding of ln s' over the step 1e-5: 3e-11 near 0.
    np.testing.assert_allclose(sigmoid.log_slope(eps), want, rtol=1e-8, atol=1e-10)


# -- the interface the batch loop uses -----------------------------------------------------------


BANDS = {
    "far constant": lambda: cb.Corridor(1e3, 1e3 + 0.5),
    "moving (5_11)": lambda: cb.corridor_5_11(2.5),
    "funnel": lambda: cb.Corridor(cb.funnel(-3.0, -0.5, 0.4), cb.sinusoid(0.5, 2.0, 2.0)),
}


@pytest.mark.parametrize("corridor", list(BANDS))
@pytest.mark.parametrize("sigmoid", SIGMOIDS)
def test_closed_form_curvature_matches_the_generic_differences(corridor, sigmoid):
    phi = cb.eps_transform(BANDS[corridor](), sigmoid)
    rng = np.random.default_rng(3)
    t = rng.uniform(0.0, 5.0, 7)
    eps = rng.normal(scale=2.0, size=(phi.v, 7))
    eps[:, 0] = 0.5  # away from the kink of s'' at 0 of the rational and exponential sigmoids
    eps[np.abs(eps) < 0.1] = 0.3
    exact = phi.curvature(eps, t)
    differences = Transform.curvature(phi, eps, t)
    for got, want in zip(exact, differences):
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8)
    for got, want in zip(phi.curvature(eps, t, phi.time_data(t)), exact):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("corridor", list(BANDS))
@pytest.mark.parametrize("sigmoid", SIGMOIDS)
def test_output_and_margin_matches_phi_and_margin(corridor, sigmoid):
    phi = cb.eps_transform(BANDS[corridor](), sigmoid)
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 4.0, 9)
    eps = rng.normal(scale=20.0, size=(3, phi.v, t.size))
    y, margin = phi.output_and_margin(eps, t)
    generic_y, generic_margin = Transform.output_and_margin(phi, eps, t)
    np.testing.assert_array_equal(y, generic_y)
    np.testing.assert_array_equal(margin, generic_margin)
    for i in range(3):
        np.testing.assert_array_equal(y[i], phi.phi(eps[i], t))


def test_generic_time_data_and_evaluate_on_are_evaluate():
    phi = cb.eps_transform(cb.corridor_5_11(2.5), "logistic")
    user = Delegating(phi)
    t = np.linspace(0.0, 3.0, 5)
    eps = np.random.default_rng(1).normal(size=(phi.v, t.size))
    data = user.time_data(t)
    assert len(data) == 1 and np.array_equal(data[0], t)
    for got, want in zip(user.evaluate_on(eps, data), phi.evaluate(eps, t)):
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=0.0)
    for got, want in zip(phi.evaluate_on(eps, phi.time_data(t)), phi.evaluate(eps, t)):
        np.testing.assert_array_equal(got, want)


# -- the Examples of the touched modules run -----------------------------------------------------


