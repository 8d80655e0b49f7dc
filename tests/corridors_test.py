"""Tests of ctrlbounds.corridors: the corridor (2_20), its bounds and shapes.

Every shape is compared with the paper's formula written out independently
((2_9), (2_11), (5_11), (5_12), Example 7, Examples 1-2), every derivative
with a central finite difference, and every bad input with the part of its
error message that tells the user what to fix.
"""

import importlib
import inspect
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ctrlbounds as cb

T = np.linspace(0.0, 20.0, 401)


def central_difference(func, t, h=1e-6):
    """``(f(t + h) - f(t - h)) / (2 h)`` for a bound method ``f(t) -> (v, M)``."""
    return (func(t + h) - func(t - h)) / (2.0 * h)


# -- shapes against the paper's formulas ---------------------------------------------------

G0, GINF, K = 4.01, 0.1, 0.5  # Example 5: g0 = y(0) + 0.01 (ERRATA.md 7), g_inf, k

SHAPES = {
    "funnel (2_9)": (
        cb.funnel(G0, GINF, K),
        lambda t: (G0 - GINF) * np.exp(-K * t) + GINF,
        lambda t: -K * (G0 - GINF) * np.exp(-K * t),
    ),
    "sinusoid (2_11)": (
        cb.sinusoid(G0, K, G0 + GINF),
        lambda t: G0 * np.sin(K * t) + G0 + GINF,
        lambda t: G0 * K * np.cos(K * t),
    ),
    "cosine": (
        cb.sinusoid(-1.5, 3.0, 0.25, cos=True),
        lambda t: -1.5 * np.cos(3.0 * t) + 0.25,
        lambda t: 4.5 * np.sin(3.0 * t),
    ),
    "exp_decay": (
        cb.exp_decay(2.0, 1.5, -0.3),
        lambda t: 2.0 * np.exp(-1.5 * t) - 0.3,
        lambda t: -3.0 * np.exp(-1.5 * t),
    ),
    "exp_decay rate 0": (cb.exp_decay(2.0, 0.0, 1.0), lambda t: 3.0 + 0 * t, lambda t: 0 * t),
    "Example 7 upper": (
        cb.piecewise([cb.sinusoid(2.0, 1.0, 0.2, cos=True), 2.2], [2 * np.pi]),
        lambda t: np.where(t <= 2 * np.pi, 2 * np.cos(t) + 0.2, 2.2),
        lambda t: np.where(t <= 2 * np.pi, -2 * np.sin(t), 0.0),
    ),
    "arithmetic": (
        2.0 * cb.funnel(3.0, 1.0, 0.5) - cb.sinusoid(1.0, 2.0) + 0.5,
        lambda t: 2 * (2 * np.exp(-0.5 * t) + 1) - np.sin(2 * t) + 0.5,
        lambda t: -2 * np.exp(-0.5 * t) - 2 * np.cos(2 * t),
    ),
    "negated, reversed subtraction": (
        1.0 - (-cb.exp_decay(1.0, 2.0)),
        lambda t: 1 + np.exp(-2 * t),
        lambda t: -2 * np.exp(-2 * t),
    ),
}


@pytest.mark.parametrize("name", list(SHAPES))
def test_shape_matches_paper_formula(name):
    bound, value, derivative = SHAPES[name]
    np.testing.assert_allclose(bound.value(T), value(T)[np.newaxis], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(bound.derivative(T), derivative(T)[np.newaxis], rtol=1e-13, atol=1e-13)
    fd = central_difference(bound.value, T)
    np.testing.assert_allclose(bound.derivative(T), fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("name", list(SHAPES))
def test_shape_of_scalar_and_array_time(name):
    bound = SHAPES[name][0]
    assert bound.value(1.0).shape == (1,)
    assert bound.derivative(1.0).shape == (1,)
    assert bound.value(T).shape == (1, T.size)
    assert bound(T).shape == (1, T.size)


def test_funnel_starts_at_g0_and_tends_to_g_inf():
    g = cb.funnel(G0, GINF, K)
    np.testing.assert_allclose(g.value(0.0), [G0], rtol=1e-15)
    np.testing.assert_allclose(g.value(200.0), [GINF], rtol=1e-12)


def test_corridor_5_11_matches_paper():
    g0, g1, g2, g3, g5, k = 2.01, 0.1, 2.0, -0.2, 0.8, 0.5
    g4 = g0 - 0.1
    corridor = cb.corridor_5_11(g0)
    assert corridor.v == 2
    upper = np.array([(g0 - g1) * np.exp(-k * T) + g1, (g0 - g2) * np.cos(k * T) + g4])
    lower = np.array([(g0 - g2) * np.exp(-k * T) + g3, np.cos(k * T) + g5])
    dupper = np.array([-k * (g0 - g1) * np.exp(-k * T), -k * (g0 - g2) * np.sin(k * T)])
    dlower = np.array([-k * (g0 - g2) * np.exp(-k * T), -k * np.sin(k * T)])
    np.testing.assert_allclose(corridor.upper(T), upper, rtol=1e-14)
    np.testing.assert_allclose(corridor.lower(T), lower, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(corridor.dupper(T), dupper, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(corridor.dlower(T), dlower, rtol=1e-13, atol=1e-15)


def test_initial_margin_is_5_12():
    g0, g6, k0 = 2.01, 0.5, 2.0
    base = cb.corridor_5_11(g0)
    corridor = cb.initial_margin(base, g6, k0)
    extra = g6 * np.exp(-k0 * T)
    np.testing.assert_allclose(corridor.upper(T), base.upper(T) + extra, rtol=1e-14)
    np.testing.assert_allclose(corridor.lower(T), base.lower(T) - extra, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(corridor.dupper(T), base.dupper(T) - k0 * extra, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(corridor.dlower(T), base.dlower(T) + k0 * extra, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("r_low, r_up", [(0.8, 1.0), (0.0, 2.0), (-0.5, 0.25)])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_scaled_corridor_turns_around_for_negative_g(r_low, r_up, sign):
    g = sign * cb.funnel(G0, GINF, K)
    corridor = cb.scaled_corridor(g, r_low, r_up)
    gt = sign * ((G0 - GINF) * np.exp(-K * T) + GINF)
    dg = sign * (-K * (G0 - GINF) * np.exp(-K * T))
    lo, up = (r_low, r_up) if sign > 0 else (r_up, r_low)
    np.testing.assert_allclose(corridor.lower(T)[0], lo * gt, rtol=1e-14)
    np.testing.assert_allclose(corridor.upper(T)[0], up * gt, rtol=1e-14)
    np.testing.assert_allclose(corridor.dlower(T)[0], lo * dg, rtol=1e-13)
    np.testing.assert_allclose(corridor.dupper(T)[0], up * dg, rtol=1e-13)
    assert np.all(corridor.width(T) > 0)


def test_scaled_corridor_of_a_constant_and_of_a_callable():
    corridor = cb.scaled_corridor(-2.0, 0.5, 1.5)  # 1.5 g < y < 0.5 g
    np.testing.assert_allclose(corridor.lower(0.0), [-3.0])
    np.testing.assert_allclose(corridor.upper(0.0), [-1.0])
    corridor = cb.scaled_corridor(lambda t: 2 + np.sin(t), 0.5, 1.5)
    np.testing.assert_allclose(corridor.upper(T)[0], 1.5 * (2 + np.sin(T)), rtol=1e-14)
    np.testing.assert_allclose(corridor.dupper(T)[0], 1.5 * np.cos(T), rtol=1e-8, atol=1e-8)


# -- Corridor evaluation and questions -------------------------------------------------------


def make_band(v):
    lower = [cb.funnel(-2.0 - i, -0.5, 0.3 + i) for i in range(v)]
    upper = [cb.sinusoid(0.5, 1.0 + i, 2.0 + i) for i in range(v)]
    return cb.Corridor(lower, upper)


@pytest.mark.parametrize("v", [1, 2, 3])
@pytest.mark.parametrize("m", [None, 0, 1, 5])
@pytest.mark.parametrize("method", ["lower", "upper", "dlower", "dupper", "width"])
def test_evaluation_shapes(v, m, method):
    corridor = make_band(v)
    t = 0.7 if m is None else np.linspace(0.0, 3.0, m)
    out = getattr(corridor, method)(t)
    assert out.shape == ((v,) if m is None else (v, m))
    if m:  # an array of times gives the same values as one time at a time
        loop = np.stack([getattr(corridor, method)(ti) for ti in t], axis=-1)
        np.testing.assert_allclose(out, loop, rtol=1e-15)


EVALUATE_BANDS = {
    "stacked shapes": lambda: make_band(2),
    "scalar broadcast to 3 channels": lambda: cb.Corridor(cb.funnel(-2.0, -1.0, 0.5), [1.0, 2.0, 3.0]),
    "scaled, g > 0 (2_11)": lambda: cb.scaled_corridor(cb.sinusoid(4.01, 0.5, 4.11), 0.8, 1.0),
    "scaled, g < 0": lambda: cb.scaled_corridor(-cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0),
    "(5_12) sums": lambda: cb.initial_margin(cb.corridor_5_11(2.01), 0.5, 2.0),
    "Example 7 piecewise": lambda: cb.Corridor(
        cb.piecewise([cb.sinusoid(2.0, 1.0, -0.2, cos=True), 1.8], [2 * np.pi]),
        cb.piecewise([cb.sinusoid(2.0, 1.0, 0.2, cos=True), 2.2], [2 * np.pi])),
    "user callables": lambda: cb.Corridor(lambda t: -1 - np.exp(-t), lambda t: 2 + np.sin(t)),
}


@pytest.mark.parametrize("name", list(EVALUATE_BANDS))
@pytest.mark.parametrize("t", [0.7, np.float64(0.7), 1, np.array(0.7), T],
                         ids=["float", "float64", "int", "0-d", "array"])
def test_evaluate_returns_the_four_bounds(name, t):
    corridor = EVALUATE_BANDS[name]()
    want = (corridor.lower(t), corridor.upper(t), corridor.dlower(t), corridor.dupper(t))
    got = corridor.evaluate(t)
    for g, w in zip(got, want):
        assert g.shape == w.shape == (corridor.v,) + np.shape(t)
        np.testing.assert_allclose(g, w, rtol=1e-15, atol=1e-15)
    # a float time (the simulator's fast path) gives the values of the array path
    t_array = np.atleast_1d(np.asarray(t, dtype=float))
    for g, w in zip(got, corridor.evaluate(t_array)):
        np.testing.assert_allclose(np.reshape(g, (corridor.v, -1)), w, rtol=1e-14, atol=1e-15)


def test_bounds_derivatives_against_finite_differences():
    corridor = make_band(3)
    np.testing.assert_allclose(corridor.dlower(T), central_difference(corridor.lower, T), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(corridor.dupper(T), central_difference(corridor.upper, T), rtol=1e-6, atol=1e-7)


def test_scalar_bound_is_broadcast_to_the_channels_of_the_other():
    corridor = cb.Corridor(0.0, [1.0, 2.0, 3.0])
    assert corridor.v == 3
    np.testing.assert_array_equal(corridor.lower(T), np.zeros((3, T.size)))
    np.testing.assert_array_equal(corridor.upper(1.0), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(corridor.dupper(T), np.zeros((3, T.size)))


def test_user_callable_gets_a_finite_difference_derivative():
    corridor = cb.Corridor(lambda t: -1 - np.exp(-t), lambda t: 2 + np.sin(3 * t))
    # the step grows with |t|: the error is h^2 |g'''| / 6, 1e-10 near t = 0, 1e-8 at t = 20
    t = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(corridor.dlower(t)[0], np.exp(-t), rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(corridor.dupper(t)[0], 3 * np.cos(3 * t), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(corridor.dupper(T)[0], 3 * np.cos(3 * T), rtol=1e-7, atol=1e-7)


def test_user_derivatives_are_used():
    corridor = cb.Corridor(lambda t: -1 - t, lambda t: 2 + t, dlower=lambda t: -1 + 0 * t, dupper=lambda t: 1.0)
    np.testing.assert_array_equal(corridor.dlower(T), -np.ones((1, T.size)))
    np.testing.assert_array_equal(corridor.dupper(T), np.ones((1, T.size)))
    with pytest.raises(ValueError, match=r"^dupper disagrees with upper in channel 0 at t=0\.0: dupper = 7\.0"):
        cb.Corridor(lambda t: -1 - t, lambda t: 2 + t, dupper=lambda t: 7.0)  # issue 20, item 1


def test_non_vectorized_and_vector_valued_callables():
    corridor = cb.Corridor(
        lambda t: [math.sin(t) - 2, -3.0],  # plain floats, one time at a time
        lambda t: [math.cos(t) + 2, 1.0],
        dlower=lambda t: [math.cos(t), 0.0],
    )
    assert corridor.v == 2
    np.testing.assert_allclose(corridor.lower(T), [np.sin(T) - 2, -3 * np.ones_like(T)], rtol=1e-15)
    np.testing.assert_allclose(corridor.dlower(T), [np.cos(T), np.zeros_like(T)], rtol=1e-15)
    np.testing.assert_allclose(corridor.dupper(T), [-np.sin(T), np.zeros_like(T)], atol=1e-8)


def test_per_channel_callables_with_derivatives():
    corridor = cb.Corridor([lambda t: -1 + 0 * t, cb.funnel(-3, -1, 1.0)], [lambda t: 1 + t, 5.0],
                       dupper=[lambda t: 1 + 0 * t, None])
    assert corridor.v == 2
    np.testing.assert_allclose(corridor.dupper(T), [np.ones_like(T), np.zeros_like(T)])


def test_contains_and_margin():
    corridor = cb.Corridor([-1.0, 0.0], [1.0, lambda t: 1.0 + t])
    assert corridor.contains([0.0, 0.5], 0.0) is True
    assert corridor.contains([0.0, 1.5], 0.0) is False
    assert corridor.contains([1.0, 0.5], 0.0) is False  # on a bound is outside: (2_20) is strict
    np.testing.assert_allclose(corridor.margin([0.5, 0.25], 0.0), [0.5, 0.25])
    np.testing.assert_allclose(corridor.margin([2.0, -1.0], 0.0), [-1.0, -1.0])
    t = np.array([0.0, 1.0, 2.0])
    y = np.array([[0.0, 0.0, 0.0], [0.5, 1.5, 3.5]])
    np.testing.assert_array_equal(corridor.contains(y, t), [True, True, False])
    np.testing.assert_allclose(corridor.margin(y, t), [[1.0, 1.0, 1.0], [0.5, 0.5, -0.5]])
    margin = corridor.margin([np.nan, 0.5], 0.0)
    assert np.isnan(margin[0]) and margin[1] == 0.5


def test_one_channel_accepts_scalar_and_flat_outputs():
    corridor = cb.Corridor(0.0, 1.0)
    assert corridor.contains(0.5, 0.0)
    np.testing.assert_array_equal(corridor.contains([0.5, 2.0], [0.0, 1.0]), [True, False])


def test_check_times_bound_the_construction_check():
    # g = 1 - t/10 pinches shut at t = 10: fine on [0, 5], rejected on the default grid
    cb.Corridor(0.0, lambda t: 1 - t / 10, check_times=np.linspace(0, 5, 11))
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at t=10\.0 "):
        cb.Corridor(0.0, lambda t: 1 - t / 10)


# -- bad input ------------------------------------------------------------------------------


def test_empty_corridor_names_channel_time_and_values():
    lower = [cb.funnel(-1, -1, 0), lambda t: t - 3]  # channel 1 meets upper 2.0 at t = 5
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 1 at "
                                         r"t=5\.0 \(lower=2\.0, upper=2\.0\)$"):
        cb.Corridor(lower, [1.0, 2.0], check_times=np.arange(0.0, 10.0, 0.5))


@pytest.mark.parametrize("lower, upper", [(1.0, 0.0), (1.0, 1.0), ([0.0, 3.0], [1.0, 2.0])])
def test_constant_empty_corridors(lower, upper):
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel \d at t=0\.0"):
        cb.Corridor(lower, upper)


def test_bound_that_is_not_finite_on_the_grid():
    with np.errstate(divide="ignore"), pytest.raises(
        ValueError, match=r"^upper bound of channel 0 is not finite at t=0\.0: inf"
    ):
        cb.Corridor(0.0, lambda t: 1 / np.abs(np.sin(t)))
    with pytest.raises(ValueError, match=r"^lower bound of channel 0 is not finite at t=0\.0: nan"):
        cb.Corridor(lambda t: np.nan * t, 1.0)


@pytest.mark.parametrize("bad", ["abc", None, {}, object()])
def test_non_callable_bounds(bad):
    with pytest.raises(TypeError, match=r"^lower must be a number, a vector, a callable g\(t\) or a Bound"):
        cb.Corridor(bad, 1.0)
    with pytest.raises(TypeError, match=r"^upper must be a number"):
        cb.Corridor(0.0, bad)


def test_bad_derivatives():
    with pytest.raises(TypeError, match=r"^the derivative of lower must be callable, got 3\.0"):
        cb.Corridor(lambda t: 0 * t, 1.0, dlower=3.0)
    with pytest.raises(ValueError, match=r"^a derivative was given for the constant upper=1\.0"):
        cb.Corridor(0.0, 1.0, dupper=lambda t: 0 * t)
    with pytest.raises(ValueError, match=r"^the derivative of a per-channel lower must be a list of 2"):
        cb.Corridor([lambda t: 0 * t, lambda t: 0 * t], 1.0, dlower=[None])


def test_wrongly_shaped_bounds():
    with pytest.raises(ValueError, match=r"^lower\(t\) must return a number or a 1-D vector, "
                                         r"got an array of shape \(2, 2\)"):
        cb.Corridor(lambda t: np.ones((2, 2)), 5.0)
    with pytest.raises(ValueError, match=r"^a constant upper must be a scalar or a vector, "
                                         r"got shape \(2, 2\)"):
        cb.Corridor(0.0, np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"^dlower\(t\) must return a number or a vector of 1 entries, "
                                         r"got an array of shape \(3,\) at t=0\.0"):
        cb.Corridor(lambda t: 0 * t, 1.0, dlower=lambda t: np.ones(3))  # checked when built


def test_failing_user_bound_is_reported():
    with pytest.raises(ValueError, match=r"^dlower\(t\) raised ZeroDivisionError"):
        cb.Corridor(lambda t: -1.0, 1.0, dlower=lambda t: 1 / 0)  # checked when built


def test_mismatched_channel_counts():
    with pytest.raises(ValueError, match=r"^lower has 2 channels but upper has 3"):
        cb.Corridor([0.0, 0.0], [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"^lower has 3 channels but upper has 2"):
        cb.Corridor(lambda t: np.zeros(3), lambda t: np.ones(2))
    with pytest.raises(ValueError, match=r"^cannot combine bounds with \[2, 3\] channels"):
        cb.Corridor(0.0, [1.0, 2.0]).bounds[1] + cb.Corridor(0.0, [1.0, 2.0, 3.0]).bounds[1]
    corridor = make_band(2)
    with pytest.raises(ValueError, match=r"^y must have shape \(2,\) for a corridor of 2 channel"):
        corridor.margin([0.0, 0.0, 0.0], 0.0)
    with pytest.raises(ValueError, match=r"^y must have shape \(2, 3\)"):
        corridor.contains(np.zeros((3, 3)), np.zeros(3))


@pytest.mark.parametrize("build, name", [
    (lambda: cb.funnel(np.nan, 0.1, 0.5), "g0"),
    (lambda: cb.funnel(4.0, np.inf, 0.5), "g_inf"),
    (lambda: cb.funnel(4.0, 0.1, np.nan), "rate"),
    (lambda: cb.exp_decay(np.inf, 1.0), "amplitude"),
    (lambda: cb.exp_decay(1.0, 1.0, -np.inf), "offset"),
    (lambda: cb.sinusoid(1.0, np.nan), "frequency"),
    (lambda: cb.sinusoid(np.nan, 1.0), "amplitude"),
    (lambda: cb.scaled_corridor(1.0, np.nan, 1.0), "r_low"),
    (lambda: cb.scaled_corridor(1.0, 0.0, np.inf), "r_up"),
    (lambda: cb.initial_margin(cb.Corridor(0, 1), np.nan, 1.0), "g6"),
    (lambda: cb.initial_margin(cb.Corridor(0, 1), 1.0, np.inf), "rate"),
    (lambda: cb.corridor_5_11(np.nan), "g0"),
    (lambda: cb.corridor_5_11(2.01, g5=np.nan), "g5"),
    (lambda: cb.corridor_5_11(2.01, g4=np.inf), "g4"),
    (lambda: cb.corridor_5_11(2.01, rate=np.nan), "rate"),
])
def test_nan_and_inf_parameters(build, name):
    with pytest.raises(ValueError, match=rf"^{name} must be finite, got {name}=(nan|inf|-inf)$"):
        build()


@pytest.mark.parametrize("bad", [np.nan, np.inf, [0.0, np.nan]])
def test_nan_and_inf_constant_bounds(bad):
    with pytest.raises(ValueError, match=r"^upper must be finite, got upper="):
        cb.Corridor(-1.0, bad)


@pytest.mark.parametrize("build, name", [
    (lambda: cb.funnel(4.01, 0.1, rate=-1), "rate"),
    (lambda: cb.exp_decay(1.0, -0.5), "rate"),
    (lambda: cb.sinusoid(1.0, -2.0), "frequency"),
    (lambda: cb.initial_margin(cb.Corridor(0, 1), -1.0, 1.0), "g6"),
    (lambda: cb.initial_margin(cb.Corridor(0, 1), 1.0, -1.0), "rate"),
    (lambda: cb.corridor_5_11(2.01, rate=-0.5), "rate"),
])
def test_negative_rates(build, name):
    with pytest.raises(ValueError, match=rf"^{name} must be >= 0, got {name}=-"):
        build()


@pytest.mark.parametrize("build", [
    lambda: cb.Corridor(0.0, 1.0, check_time=[0.0]),
    lambda: cb.scaled_corridor(1.0, 0.5, 1.0, chek_times=[0.0]),
    lambda: cb.initial_margin(cb.Corridor(0, 1), 0.5, 1.0, g7=1),
    lambda: cb.corridor_5_11(2.01, g6=0.5),
    lambda: cb.funnel(4.01, 0.1, 0.5, k=1),
    lambda: cb.sinusoid(1.0, 1.0, phase=0.5),
    lambda: cb.exp_decay(1.0, 1.0, rtol=1),
    lambda: cb.piecewise([1.0, 1.0], [1.0], atol=1e-3),
])
def test_unknown_keyword_arguments(build):
    with pytest.raises(TypeError, match=r"unexpected keyword argument"):
        build()


def test_non_c1_piecewise_bounds():
    with pytest.raises(ValueError, match=r"^Piecewise bound is not C1 at t=1\.0: the value jumps "
                                         r"from 1\.0 to 2\.0"):
        cb.piecewise([1.0, 2.0], [1.0])
    # continuous but with a kink: 2 cos(t) + 0.2 meets 0.2 + 2 at 2 pi only, not at pi
    with pytest.raises(ValueError, match=r"^Piecewise bound is not C1 at t=3\.14159\d*: the value jumps"):
        cb.piecewise([cb.sinusoid(2.0, 1.0, 0.2, cos=True), 2.2], [np.pi])
    with pytest.raises(ValueError, match=r"^Piecewise bound is not C1 at t=0\.0: the derivative jumps "
                                         r"from 1\.0 to 0\.0"):
        cb.piecewise([cb.sinusoid(1.0, 1.0), 0.0], [0.0])


def test_bad_piecewise_layout():
    with pytest.raises(ValueError, match=r"^Piecewise needs len\(breaks\) \+ 1 = 3 pieces, got 2"):
        cb.piecewise([1.0, 1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match=r"^breaks must be finite and strictly increasing"):
        cb.piecewise([1.0, 1.0, 1.0], [2.0, 1.0])


def test_piecewise_selects_pieces_and_matches_example_7():
    upper = cb.piecewise([cb.sinusoid(2.0, 1.0, 0.2, cos=True), 2.2], [2 * np.pi])
    lower = cb.piecewise([cb.sinusoid(2.0, 1.0, -0.2, cos=True), 1.8], [2 * np.pi])
    corridor = cb.Corridor(lower, upper)
    t = np.array([0.0, np.pi, 2 * np.pi, 7.0, 50.0])
    np.testing.assert_allclose(corridor.upper(t)[0], [2.2, -1.8, 2.2, 2.2, 2.2], rtol=1e-14)
    np.testing.assert_allclose(corridor.lower(t)[0], [1.8, -2.2, 1.8, 1.8, 1.8], rtol=1e-14)
    np.testing.assert_allclose(corridor.width(T), 0.4 * np.ones((1, T.size)), rtol=1e-13)
    fd = central_difference(corridor.upper, T)
    np.testing.assert_allclose(corridor.dupper(T), fd, atol=1e-6)


def test_scaled_corridor_bad_input():
    with pytest.raises(ValueError, match=r"^scaled_corridor needs r_low < r_up, got r_low=1\.0, r_up=0\.5"):
        cb.scaled_corridor(1.0, 1.0, 0.5)
    # g = cos(t) crosses zero at pi/2, between two check times: the corridor pinches shut there
    with pytest.raises(ValueError, match=r"^g changes sign between t=1\.57 and t=1\.58: the corridor "
                                         r"r_low g < y < r_up g pinches shut"):
        cb.scaled_corridor(lambda t: np.cos(t), 0.5, 1.0)
    # g = 1 - cos(t) touches 0 at t = 0 without changing sign
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at t=0\.0 "
                                         r"\(lower=0\.0, upper=0\.0\)"):
        cb.scaled_corridor(cb.sinusoid(-1.0, 1.0, 1.0, cos=True), 0.5, 1.0)


def test_initial_margin_needs_a_corridor():
    with pytest.raises(TypeError, match=r"^corridor must be a ctrlbounds.Corridor, got tuple"):
        cb.initial_margin((0.0, 1.0), 0.5, 1.0)


def test_bound_times_a_non_number():
    with pytest.raises(TypeError):
        cb.funnel(1.0, 0.5, 1.0) * "2"


# -- breakpoints (kinks) of bounds and corridors -------------------------------------------


def ramp_to(level, at, offset=0.0):
    """``offset + min(t, at) * level / at``: a kink at ``at``."""
    return cb.piecewise([cb.FunctionBound(lambda t: offset + level * t / at,
                                          lambda t: level / at + 0 * t), offset + level], [at],
                        kinks=True)


@pytest.mark.parametrize("name", list(SHAPES))
def test_smooth_shapes_have_no_breakpoints(name):
    cuts = SHAPES[name][0].breakpoints(-10.0, 100.0)
    assert cuts.shape == (0,) and not cuts.flags.writeable


@pytest.mark.parametrize("t0, t1, message", [
    (2.0, 1.0, r"^breakpoints\(\) needs t0 <= t1, got t0=2\.0, t1=1\.0$"),
    (np.nan, 1.0, r"^t0 must be finite, got t0=nan$"),
    (0.0, np.inf, r"^t1 must be finite, got t1=inf$"),
])
@pytest.mark.parametrize("bound", [cb.funnel(2.0, 1.0, 0.5), ramp_to(1.0, 2.0),
                                   cb.FunctionBound(np.sin, kinks=[1.0])], ids=["smooth", "piecewise", "user"])
def test_breakpoints_bad_interval(bound, t0, t1, message):
    with pytest.raises(ValueError, match=message):
        bound.breakpoints(t0, t1)


def test_breakpoints_are_in_the_open_interval_and_read_only():
    g = cb.FunctionBound(lambda t: np.abs(np.sin(t)), kinks=[0.0, np.pi, 2 * np.pi])
    np.testing.assert_array_equal(g.breakpoints(0.0, 2 * np.pi), [np.pi])
    np.testing.assert_array_equal(g.breakpoints(-1.0, 7.0), [0.0, np.pi, 2 * np.pi])
    np.testing.assert_array_equal(g.breakpoints(1.0, 1.0), [])
    assert not g.breakpoints(-1.0, 7.0).flags.writeable


def test_composites_report_the_union_of_their_parts_breakpoints():
    a, b = ramp_to(1.0, 2.0), cb.FunctionBound(lambda t: np.abs(t - 3.0) + 5, kinks=[3.0, 2.0])
    for composite in (a + b, a - b, 2.0 * b - a, b + 1.0):
        np.testing.assert_array_equal(composite.breakpoints(0.0, 10.0), [2.0, 3.0])
    np.testing.assert_array_equal((-(a + cb.funnel(1, 0, 1))).breakpoints(0.0, 10.0), [2.0])
    stacked = cb.corridors.Stacked([a, b, cb.funnel(1.0, 0.5, 1.0)])
    np.testing.assert_array_equal(stacked.breakpoints(0.0, 10.0), [2.0, 3.0])
    switched = cb.corridors.SignSwitched(b, 0.5, 2.0)
    np.testing.assert_array_equal(switched.breakpoints(2.5, 10.0), [3.0])


def test_piecewise_reports_its_pieces_breakpoints_only_where_they_hold():
    inner = cb.FunctionBound(lambda t: 2.0 + np.abs(t - 1.0) + np.abs(t - 5.0), kinks=[1.0, 5.0])
    g = cb.piecewise([inner, lambda t: 2.0 + np.abs(t - 1.0) + 5.0 - t], [3.0])  # C1 join at 3
    np.testing.assert_array_equal(g.breakpoints(0.0, 10.0), [1.0])  # 5.0 is past the piece's end
    np.testing.assert_array_equal(g.breakpoints(1.0, 10.0), [])


def test_corridor_breakpoints_are_the_union_over_bounds_and_channels():
    lower = [ramp_to(-1.0, 2.0), cb.FunctionBound(lambda t: -np.abs(t - 4.0) - 1, kinks=[4.0])]
    upper = [cb.funnel(2.0, 1.0, 0.5), ramp_to(3.0, 2.0, offset=1.0) + 1.0]
    corridor = cb.Corridor(lower, upper)
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 10.0), [2.0, 4.0])
    np.testing.assert_array_equal(corridor.breakpoints(2.0, 4.0), [])
    assert not corridor.breakpoints(0.0, 10.0).flags.writeable
    np.testing.assert_array_equal(make_band(2).breakpoints(0.0, 10.0), [])


@settings(max_examples=60, deadline=None)
@given(kinks=st.lists(st.lists(st.floats(-5.0, 25.0), max_size=4), min_size=1, max_size=4),
       t0=st.floats(-10.0, 10.0), span=st.floats(0.0, 20.0))
def test_breakpoints_of_sums_and_stacks_property(kinks, t0, span):
    parts = [cb.FunctionBound(lambda t: 0 * t, kinks=k) for k in kinks]
    t1 = t0 + span
    want = np.unique([k for ks in kinks for k in ks if t0 < k < t1])
    for composite in (sum(parts[1:], parts[0]), cb.corridors.Stacked(parts)):
        got = composite.breakpoints(t0, t1)
        np.testing.assert_array_equal(got, want)
        assert np.all(np.diff(got) > 0)


# -- piecewise bounds with declared kinks ---------------------------------------------------


@pytest.mark.parametrize("kinks", [True, [1.0], (1.0,), np.array([1.0])])
def test_piecewise_accepts_declared_kinks(kinks):
    g = cb.piecewise([cb.FunctionBound(lambda t: 2.0 - t, lambda t: -1.0 + 0 * t), 1.0], [1.0], kinks=kinks)
    np.testing.assert_array_equal(g.breakpoints(0.0, 5.0), [1.0])
    t = np.array([0.5, 1.0 - 1e-12, 1.0, 1.5])
    np.testing.assert_allclose(g.value(t)[0], [1.5, 1.0 + 1e-12, 1.0, 1.0], rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(g.derivative(t)[0], [-1.0, -1.0, 0.0, 0.0])  # right-sided at the kink
    value, slope = g.compile()(1.0)
    assert value == (1.0,) and slope == (0.0,)


def test_piecewise_kinks_only_at_the_declared_breaks():
    pieces = [cb.FunctionBound(lambda t: t, lambda t: 1.0 + 0 * t), 1.0, lambda t: t - 1.0]
    g = cb.piecewise(pieces, [1.0, 2.0], kinks=[1.0, 2.0])
    np.testing.assert_array_equal(g.breakpoints(0.0, 5.0), [1.0, 2.0])
    with pytest.raises(ValueError, match=r"^Piecewise bound is not C1 at t=2\.0: the derivative jumps "
                                         r"from 0\.0 to (1\.0|0\.9999)\d*; declare the join a kink \(kinks=\[2\.0\] "
                                         r"or kinks=True\) if it is one$"):
        cb.piecewise(pieces, [1.0, 2.0], kinks=[1.0])


@pytest.mark.parametrize("kinks, error, message", [
    ([1.5], ValueError, r"^kinks must be among the breaks \[1\.0\], got 1\.5; pass kinks=True"),
    ([np.nan], ValueError, r"^kinks must be finite, got kinks=\[nan\]$"),
    ([[1.0]], ValueError, r"^kinks must be a 1-D sequence of times"),
    ("1.0", TypeError, r"^kinks must be a sequence of times, got '1\.0'$"),
    (lambda t: t, TypeError, r"^kinks must be a sequence of times, got <function"),
])
def test_piecewise_bad_kinks(kinks, error, message):
    with pytest.raises(error, match=message):
        cb.piecewise([cb.FunctionBound(lambda t: 2.0 - t), 1.0], [1.0], kinks=kinks)


def test_a_declared_kink_must_still_be_continuous():
    with pytest.raises(ValueError, match=r"^Piecewise bound jumps at the declared kink t=1\.0: the value "
                                         r"jumps from 1\.0 to 2\.0; a kink must be continuous$"):
        cb.piecewise([1.0, 2.0], [1.0], kinks=True)


# -- FunctionBound: declared kinks and the central difference --------------------------------


@pytest.mark.parametrize("offset", [0.0, 1e3, 1e6])
def test_function_bound_difference_is_one_sided_near_a_kink(offset):
    g = cb.FunctionBound(lambda t: offset + 2.0 * np.abs(t - 3.0) + np.sin(t), kinks=[3.0])
    t = np.array([1.0, 3.0 - 1e-5, 3.0 - 1e-9, 3.0, 3.0 + 1e-9, 3.0 + 1e-5, 5.0])
    exact = np.where(t < 3.0, -2.0, 2.0) + np.cos(t)
    atol = 1e-8 + 8 * np.finfo(float).eps * (offset + 10) / (np.finfo(float).eps ** (1 / 3) * 3)
    np.testing.assert_allclose(g.derivative(t)[0], exact, atol=atol)
    # without the declaration the difference straddles the kink: the average, 0 + cos(3)
    assert abs(cb.FunctionBound(lambda t: 2.0 * np.abs(t - 3.0)).derivative(3.0)[0]) < 1e-6


def test_user_function_bound_is_exported():
    assert cb.FunctionBound is cb.corridors.bounds.FunctionBound
    assert {"FunctionBound", "reference_corridor"} <= set(cb.__all__)
    corridor = cb.Corridor(cb.FunctionBound(lambda t: -1 - np.abs(t - 1), kinks=[1.0]), 1.0)
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 2.0), [1.0])


# -- check_times and resolvable widths (issue 11) ---------------------------------------------


BUILDERS = {
    "Corridor": lambda times: cb.Corridor(0.0, 1.0, check_times=times),
    "scaled_corridor": lambda times: cb.scaled_corridor(1.0, 0.5, 1.0, check_times=times),
    "initial_margin": lambda times: cb.initial_margin(cb.Corridor(0, 1), 0.5, 1.0, check_times=times),
    "corridor_5_11": lambda times: cb.corridor_5_11(2.01, check_times=times),
    "reference_corridor": lambda times: cb.reference_corridor(np.sin, 0.5, check_times=times),
}


@pytest.mark.parametrize("builder", list(BUILDERS))
@pytest.mark.parametrize("times, error, message", [
    ([], ValueError, r"^check_times must be a non-empty 1-D array of times, got shape \(0,\); pass e\.g\."),
    (np.zeros((0, 3)), ValueError, r"^check_times must be a non-empty 1-D array of times, got shape \(0, 3\)"),
    ([[0.0, 1.0]], ValueError, r"^check_times must be a non-empty 1-D array of times, got shape \(1, 2\)"),
    (2.0, ValueError, r"^check_times must be a non-empty 1-D array of times, got shape \(\)"),
    ([0.0, np.nan], ValueError, r"^check_times must be finite, got check_times\[1\]=nan$"),
    ([np.inf], ValueError, r"^check_times must be finite, got check_times\[0\]=inf$"),
    (["a"], TypeError, r"^check_times must be a 1-D array of times, got \['a'\]$"),
])
def test_bad_check_times_are_refused(builder, times, error, message):
    with pytest.raises(error, match=message):
        BUILDERS[builder](times)


@pytest.mark.parametrize("builder", list(BUILDERS))
def test_one_check_time_is_enough(builder):
    BUILDERS[builder]([0.0])


@pytest.mark.parametrize("position", [1.0, 1e3, 1e6, -1e9, 1e15])
def test_unresolvable_corridor_is_refused_at_construction(position):
    ulp = np.spacing(abs(position))
    cb.Corridor(position, position + 20 * ulp)  # 20 ulps: fine
    with pytest.raises(ValueError, match=r"^corridor is too narrow for double precision in channel 0 at "
                                         r"t=0\.0: width \S+ at position \S+ \(lower=\S+, upper=\S+\); "
                                         r"the smallest width resolvable there is \S+ \(16 ulps\)\. Shift the "
                                         r"output \(measure y - offset with an offset near \S+\) or widen"):
        cb.Corridor(position, position + 8 * ulp)


def test_check_names_channel_time_and_values_of_an_unresolvable_width():
    corridor = cb.Corridor([0.0, 1e6], [1.0, lambda t: 1e6 + 1e-3 * np.exp(-t)], check_times=[0.0, 1.0])
    corridor.check(np.linspace(0.0, 10.0, 11))
    with pytest.raises(ValueError, match=r"^corridor is too narrow for double precision in channel 1 at "
                                         r"t=14\.0: width 8\.15e-10 at position 1e\+06 \(lower=1000000\.0, "
                                         r"upper=1000000\.0000000\d*\); the smallest width resolvable there "
                                         r"is 1\.86e-09"):
        corridor.check(np.arange(0.0, 40.0))


def test_check_is_vectorized_over_any_grid_and_names_the_empty_channel():
    corridor = cb.Corridor([0.0, lambda t: t - 3], [1.0, 2.0], check_times=[0.0])
    corridor.check(np.linspace(0.0, 4.0, 9).reshape(3, 3))
    corridor.check([])
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 1 at t=5\.0 "
                                         r"\(lower=2\.0, upper=2\.0\)$"):
        corridor.check(np.arange(0.0, 10.0, 0.5))
    with pytest.raises(ValueError, match=r"^times must be finite, got nan at index 2$"):
        corridor.check([0.0, 1.0, np.nan])


# -- docstrings ---------------------------------------------------------------------------------


CORRIDOR_MODULES = ["bounds", "corridor", "checks", "reference", "shapes"]


def public_docstrings():
    for module in CORRIDOR_MODULES:
        mod = importlib.import_module(f"ctrlbounds.corridors.{module}")
        for name in mod.__all__:
            obj = getattr(mod, name)
            if not callable(obj):
                continue
            yield f"{module}.{name}", obj
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if not attr.startswith("_") and (inspect.isfunction(member) or isinstance(member, property)):
                        if inspect.getdoc(member):
                            yield f"{module}.{name}.{attr}", member


@pytest.mark.parametrize("name, obj", list(public_docstrings()), ids=lambda x: x if isinstance(x, str) else "")
def test_public_docstring_summary_lines(name, obj):
    summary = inspect.getdoc(obj).splitlines()[0]
    assert len(summary) < 64, f"{name}: {summary!r} has {len(summary)} characters"


def test_a_corridor_that_closes_after_the_run_says_how_to_check_a_shorter_one():
    """Built with the default check times (0 to 50 s), a corridor closing at t=4 is refused
    with the remedy; with check_times of a 2 s run it is accepted; a failure at t=0 has no
    such remedy and gets none."""
    upper = lambda t: 1e6 + 1 - 0.25 * t  # noqa: E731 - the user's bound
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at "
                                         r"t=4\.0 .*pass check_times=T of that run$"):
        cb.Corridor(1e6, upper)
    corridor = cb.Corridor(1e6, upper, check_times=np.linspace(0, 2, 21))
    assert corridor.contains([1e6 + 0.25], 2.0)
    with pytest.raises(ValueError, match=r"upper=1\.0\)$"):
        cb.Corridor(1.0, 1.0)
    with pytest.raises(ValueError, match=r"t=4\.0 \(lower=1000000\.0, upper=1000000\.0\)$"):
        cb.Corridor(1e6, upper, check_times=np.linspace(0, 10, 11))
