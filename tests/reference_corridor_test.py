"""Tests of cb.reference_corridor: ``r(t) - below(t) < y < r(t) + above(t)``.

Every form of the reference (callable, vectorized or not, with or without
its derivative; Bound; samples (times, values); number) is compared with the
formula written out, the derivatives with finite differences between the
breakpoints, references far from zero (1e3, 1e6), with kinks and with several
channels; every refused input with the part of its message that says what to
fix.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ctrlbounds as cb
from ctrlbounds.corridors.bounds import Bound, Interpolated

T = np.linspace(0.0, 20.0, 401)
OFFSETS = [0.0, 1e3, 1e6]


def central_difference(func, t, h=1e-6):
    return (func(t + h) - func(t - h)) / (2.0 * h)


def assert_bounds(corridor, t, lower, upper, dlower, dupper, rtol=1e-13, atol=0.0):
    np.testing.assert_allclose(corridor.lower(t), lower, rtol=rtol, atol=atol)
    np.testing.assert_allclose(corridor.upper(t), upper, rtol=rtol, atol=atol)
    np.testing.assert_allclose(corridor.dlower(t), dlower, rtol=rtol, atol=atol)
    np.testing.assert_allclose(corridor.dupper(t), dupper, rtol=rtol, atol=atol)


# -- the forms of the reference -------------------------------------------------------------


@pytest.mark.parametrize("offset", OFFSETS)
@pytest.mark.parametrize("vectorized", [True, False])
def test_callable_reference_with_exact_derivative(offset, vectorized):
    r = (lambda t: offset + np.sin(t)) if vectorized else (lambda t: offset + math.sin(t))
    dr = (lambda t: np.cos(t)) if vectorized else (lambda t: math.cos(t))
    corridor = cb.reference_corridor(r, 0.5, cb.funnel(2.0, 1.0, 0.5), dreference=dr)
    up = 1.0 * np.exp(-0.5 * T) + 1.0
    assert_bounds(corridor, T, [offset + np.sin(T) - 0.5], [offset + np.sin(T) + up],
                  [np.cos(T)], [np.cos(T) - 0.5 * (up - 1.0)], rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("offset", OFFSETS)
def test_callable_reference_gets_the_central_difference(offset):
    corridor = cb.reference_corridor(lambda t: offset + np.sin(3 * t), 0.25)
    # FunctionBound's step: error h^2 |r'''| / 6 plus rounding eps |r| / h (3.7e-5 at 1e6)
    atol = 1e-7 + 8 * np.finfo(float).eps * offset / (np.finfo(float).eps ** (1 / 3) * 20)
    np.testing.assert_allclose(corridor.dlower(T)[0], 3 * np.cos(3 * T), atol=atol)
    np.testing.assert_allclose(corridor.dupper(T), corridor.dlower(T), rtol=0, atol=0)
    np.testing.assert_allclose(corridor.width(T), 0.5, rtol=1e-15 if offset < 1e6 else 1e-9)


@pytest.mark.parametrize("offset", OFFSETS)
def test_bound_reference_keeps_its_exact_derivative(offset):
    corridor = cb.reference_corridor(cb.sinusoid(2.0, 0.5) + offset, 0.1, 0.3)
    r, dr = offset + 2 * np.sin(0.5 * T), np.cos(0.5 * T)
    assert_bounds(corridor, T, [r - 0.1], [r + 0.3], [dr], [dr], atol=1e-12)
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 20.0), [])


def test_constant_reference_and_default_above():
    corridor = cb.reference_corridor(5.0, 1.0)
    assert_bounds(corridor, T, np.full((1, T.size), 4.0), np.full((1, T.size), 6.0), 0 * T[None], 0 * T[None])


@pytest.mark.parametrize("offset", OFFSETS)
def test_sampled_reference_is_interpolated_piecewise_linearly(offset):
    times = np.array([0.0, 2.0, 5.0, 6.0, 12.0])
    values = offset + np.array([0.0, 1.0, 1.0, -2.0, 0.5])
    corridor = cb.reference_corridor((times, values), 0.2, 0.4)
    t = np.linspace(-3.0, 15.0, 1001)
    r = np.interp(t, times, values)  # holds the end values outside
    slope = np.select([t < 0, t < 2, t < 5, t < 6, t < 12], [0.0, 0.5, 0.0, -3.0, 2.5 / 6], 0.0)
    assert_bounds(corridor, t, [r - 0.2], [r + 0.4], [slope], [slope], rtol=1e-15, atol=1e-12)
    # kinks where the slope changes: 0 (0 -> 0.5), 2, 5, 6, 12; none at a straight sample
    np.testing.assert_array_equal(corridor.breakpoints(-1.0, 20.0), times)
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 12.0), [2.0, 5.0, 6.0])


def test_sampled_reference_without_slope_change_has_no_kink_there():
    corridor = cb.reference_corridor(([0.0, 1.0, 2.0, 3.0], [1.0, 1.0, 2.0, 3.0]), 0.5)
    np.testing.assert_array_equal(corridor.breakpoints(-1.0, 5.0), [1.0, 3.0])


def test_multichannel_sampled_reference_with_vector_margins():
    times = [0.0, 1.0, 3.0]
    values = [[0.0, 1.0, 1.0], [1e3, 1e3 - 2.0, 1e3]]
    corridor = cb.reference_corridor((times, values), [0.1, 0.2], lambda t: [0.3 + 0 * t, 0.4 + 0 * t])
    assert corridor.v == 2
    t = np.array([0.5, 1.0, 2.0, 4.0])
    r = np.array([np.interp(t, times, v) for v in values])
    np.testing.assert_allclose(corridor.lower(t), r - [[0.1], [0.2]], rtol=1e-15)
    np.testing.assert_allclose(corridor.upper(t), r + [[0.3], [0.4]], rtol=1e-15)
    np.testing.assert_allclose(corridor.dlower(t), [[1.0, 0.0, 0.0, 0.0], [-2.0, 1.0, 1.0, 0.0]])
    np.testing.assert_array_equal(corridor.breakpoints(-1.0, 5.0), [0.0, 1.0, 3.0])


def test_multichannel_callable_reference_broadcasts_a_scalar_margin():
    corridor = cb.reference_corridor(lambda t: [math.sin(t), 1e3 + math.cos(t)], 0.5,
                                 dreference=lambda t: [math.cos(t), -math.sin(t)])
    np.testing.assert_allclose(corridor.lower(T), [np.sin(T) - 0.5, 1e3 + np.cos(T) - 0.5], rtol=1e-14)
    np.testing.assert_allclose(corridor.dupper(T), [np.cos(T), -np.sin(T)], rtol=1e-14, atol=1e-15)


def test_time_varying_margins():
    corridor = cb.reference_corridor(lambda t: 1e3 + t, lambda t: 1 + np.exp(-t), cb.funnel(3.0, 1.0, 2.0),
                                 dreference=lambda t: 1.0 + 0 * t)
    np.testing.assert_allclose(corridor.lower(T)[0], 1e3 + T - 1 - np.exp(-T), rtol=1e-15)
    np.testing.assert_allclose(corridor.dupper(T)[0], 1 - 4 * np.exp(-2 * T), rtol=1e-13)
    np.testing.assert_allclose(corridor.dlower(T)[0], 1 + np.exp(-T), rtol=1e-8)


def test_negative_below_puts_the_corridor_above_the_reference():
    corridor = cb.reference_corridor(lambda t: np.sin(t), -0.1, 1.0)
    assert np.all(corridor.lower(T) > np.sin(T))
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at t=0\.0 "
                                         r"\(lower=0\.1, upper=-0\.1\)$"):
        cb.reference_corridor(lambda t: np.sin(t), -0.1)


# -- kinks and breakpoints -----------------------------------------------------------------


def saturated_ramp(offset):
    """``offset + min(t, 5)``: slope 1, then 0 from the kink at t = 5."""
    return (lambda t: offset + np.minimum(t, 5.0)), (lambda t: np.where(t < 5.0, 1.0, 0.0))


@pytest.mark.parametrize("offset", OFFSETS)
@pytest.mark.parametrize("exact", [True, False])
def test_declared_kink_of_a_callable_reference(offset, exact):
    r, dr = saturated_ramp(offset)
    corridor = cb.reference_corridor(r, 0.5, kinks=[5.0], dreference=dr if exact else None)
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 10.0), [5.0])
    np.testing.assert_array_equal(corridor.breakpoints(5.0, 10.0), [])
    # one-sided on both sides of the kink, even within a difference step of it
    t = np.array([4.0, 5.0 - 1e-7, 5.0, 5.0 + 1e-7, 6.0])
    atol = 1e-9 + 64 * np.finfo(float).eps * offset / 1e-5
    np.testing.assert_allclose(corridor.dlower(t)[0], [1.0, 1.0, 0.0, 0.0, 0.0], atol=atol)


def test_piecewise_kink_joins_are_breakpoints_of_the_corridor():
    ramp = cb.piecewise([cb.FunctionBound(lambda t: 1e3 + t, lambda t: 1.0 + 0 * t), 1e3 + 2.0], [2.0],
                        kinks=True)
    below = cb.piecewise([1.0, cb.FunctionBound(lambda t: 1.0 + (t - 4.0) ** 2), 1.25],
                         [4.0, 4.5], kinks=[4.5])
    corridor = cb.reference_corridor(ramp, below, 0.5)
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 10.0), [2.0, 4.5])
    np.testing.assert_array_equal(corridor.breakpoints(2.0, 4.5), [])


KINK_TIMES = st.lists(st.floats(0.5, 19.5), min_size=1, max_size=6, unique=True).map(sorted).filter(
    lambda ks: np.all(np.diff(ks) > 0.05))


@settings(max_examples=40, deadline=None)
@given(kinks=KINK_TIMES, offset=st.sampled_from(OFFSETS), seed=st.integers(0, 2**32 - 1))
def test_sampled_reference_is_c1_between_its_breakpoints(kinks, offset, seed):
    rng = np.random.default_rng(seed)
    times = np.concatenate(([0.0], kinks, [20.0]))
    values = offset + rng.uniform(-2.0, 2.0, size=times.size)
    corridor = cb.reference_corridor((times, values), 0.5, 0.5, check_times=np.linspace(0.0, 20.0, 201))
    cuts = corridor.breakpoints(0.0, 20.0)
    assert np.all(np.diff(cuts) > 0) and np.all(np.isin(cuts, times))
    # between consecutive breakpoints the derivative is the difference quotient of the values
    edges = np.concatenate(([0.0], cuts, [20.0]))
    for a, b in zip(edges[:-1], edges[1:]):
        t = np.linspace(a, b, 7)[1:-1]
        h = 1e-3 * (b - a)
        fd = (corridor.lower(t + h) - corridor.lower(t - h)) / (2 * h)
        np.testing.assert_allclose(corridor.dlower(t), fd, rtol=1e-6, atol=1e-9 * max(1.0, offset) / h)
    # the bounds are continuous at the breakpoints; the derivative there is one of the sides
    for k in cuts:
        np.testing.assert_allclose(corridor.upper(k - 1e-9), corridor.upper(k + 1e-9), atol=1e-8 + 1e-15 * offset)
        sides = np.concatenate((corridor.dupper(k - 1e-6), corridor.dupper(k + 1e-6)))
        assert np.any(np.isclose(corridor.dupper(k)[0], sides, rtol=1e-9, atol=1e-9))


@settings(max_examples=40, deadline=None)
@given(kinks=KINK_TIMES, slopes=st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7),
       offset=st.sampled_from(OFFSETS))
def test_callable_reference_with_kinks_has_one_sided_central_differences(kinks, slopes, offset):
    """A sum of ramps ``c_j max(t - k_j, 0)``: its central difference is one-sided at the kinks."""
    ks, cs = np.asarray(kinks), np.asarray(slopes[:len(kinks)])

    def r(t):
        t = np.asarray(t, dtype=float)
        ramps = np.maximum(t[np.newaxis] - ks.reshape((-1,) + (1,) * t.ndim), 0.0)
        return offset + np.tensordot(cs, ramps, axes=1)

    corridor = cb.reference_corridor(r, 1.0, kinks=kinks, check_times=np.linspace(0.0, 20.0, 201))
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 20.0), ks)
    t = np.concatenate((ks, ks - 1e-7, ks + 1e-7, np.linspace(0.0, 20.0, 41)))
    exact = np.sum(cs[:, None] * (t[None] >= ks[:, None]), axis=0)  # right-sided at a kink
    # rounding of the one-sided difference: (4 + 1 + 3) / 2 ulps of |r| over the step at t = 1
    atol = 1e-8 + 8 * np.finfo(float).eps * (offset + 60) / np.finfo(float).eps ** (1 / 3)
    np.testing.assert_allclose(corridor.dlower(t)[0], exact, atol=atol)


# -- refused references and margins ---------------------------------------------------------


def test_wrong_dreference_is_refused():
    with pytest.raises(ValueError, match=r"^dreference disagrees with reference in channel 0 at t=0\.0: "
                                         r"dreference = 2\.0 but the central difference of reference is "
                                         r"0\.99999\d+ \(tolerance 0\.0001\); correct dreference, declare a kink"):
        cb.reference_corridor(lambda t: np.sin(t), 0.5, dreference=lambda t: 2 * np.cos(t))


@pytest.mark.parametrize("offset", OFFSETS)
def test_slightly_wrong_dreference_far_from_zero_is_refused(offset):
    r = lambda t: offset + np.sin(t)  # noqa: E731
    with pytest.raises(ValueError, match=r"^dreference disagrees with reference in channel 0"):
        cb.reference_corridor(r, 0.5, dreference=lambda t: 1.01 * np.cos(t))
    cb.reference_corridor(r, 0.5, dreference=lambda t: np.cos(t))  # the right one passes


def test_undeclared_kink_at_a_check_time_is_refused():
    r, dr = saturated_ramp(1e3)
    with pytest.raises(ValueError, match=r"^dreference disagrees with reference in channel 0 at t=5\.0: "
                                         r"dreference = 0\.0 but the central difference of reference is "
                                         r"0\.(5|4999)\d* .*declare a kink there in kinks="):
        cb.reference_corridor(r, 0.5, dreference=dr)


def test_wrong_derivative_of_a_bound_reference_or_margin_is_refused():
    class Wrong(Bound):
        def value(self, t):
            return np.sin(np.asarray(t, dtype=float))[np.newaxis]

        def derivative(self, t):
            return -np.cos(np.asarray(t, dtype=float))[np.newaxis]

    with pytest.raises(ValueError, match=r"^reference\.derivative disagrees with reference in channel 0 "
                                         r"at t=0\.0: reference\.derivative = -1\.0 .*correct the Bound's"):
        cb.reference_corridor(Wrong(), 0.5)
    with pytest.raises(ValueError, match=r"^the derivative of above disagrees with above in channel 0"):
        cb.reference_corridor(0.0, 2.0, Wrong() + 2.0)


@pytest.mark.parametrize("jump_at, where", [(5.0, r"5\.0"), (5.005, r"5\.005"), (np.pi, r"3\.14159265359")])
def test_jumping_reference_is_refused(jump_at, where):
    r = lambda t: 1e3 + 0.1 * t + np.where(t < jump_at, 0.0, 0.3)  # noqa: E731
    with pytest.raises(ValueError, match=rf"^reference jumps in channel 0 at t={where}: by 0\.3\d* "
                                         rf"\(from .*\); reference must be continuous"):
        cb.reference_corridor(r, 1.0)


def test_jump_at_a_declared_kink_is_refused():
    with pytest.raises(ValueError, match=r"^reference jumps in channel 0 at t=5\.0 \(a declared kink\): "
                                         r"by 1 \(from 0 to 1\)"):
        cb.reference_corridor(lambda t: np.where(t < 5.0, 0.0, 1.0), 0.5, kinks=[5.0])


def test_jump_in_a_margin_or_a_second_channel_is_refused():
    with pytest.raises(ValueError, match=r"^below jumps in channel 0 at t=2\.5: by -0\.5"):
        cb.reference_corridor(0.0, lambda t: np.where(t < 2.5, 1.0, 0.5))
    with pytest.raises(ValueError, match=r"^reference jumps in channel 1 at t=7\.25: by 2"):
        cb.reference_corridor(lambda t: np.array([np.sin(t), np.where(t < 7.25, 0.0, 2.0)]), 0.5)


def test_steep_but_continuous_reference_is_accepted_on_coarse_check_times():
    # the bisection between check times resolves the transition (1e-4 wide) and sees no jump
    r = lambda t: np.tanh(1e4 * (t - 5.0))  # noqa: E731
    corridor = cb.reference_corridor(r, 0.5, check_times=np.linspace(0.0, 10.0, 11))
    np.testing.assert_allclose(corridor.lower([0.0, 10.0])[0], [-1.5, 0.5])


@pytest.mark.parametrize("reference, message", [
    (lambda t: np.sqrt(t), r"^the derivative of reference is not finite in channel 0 at t=0\.0: nan$"),
    (lambda t: 1 / (t - 3), r"^reference is not finite in channel 0 at t=3\.0: (-)?inf$"),
])
def test_non_finite_reference_is_refused(reference, message):
    with np.errstate(all="ignore"), pytest.raises(ValueError, match=message):
        cb.reference_corridor(reference, 0.5, check_times=np.linspace(0, 5, 51))


@pytest.mark.parametrize("offset, width", [(1e6, 1e-9), (1e12, 5e-4), (-1e8, 6e-8)])  # 4-9 ulps
def test_corridor_too_narrow_for_double_precision(offset, width):
    with pytest.raises(ValueError, match=r"^corridor is too narrow for double precision in channel 0 at "
                                         r"t=0\.0: width .* at position .*the smallest width resolvable there "
                                         r"is .* \(16 ulps\)\. Shift the output \(measure y - offset"):
        cb.reference_corridor(lambda t: offset + np.sin(t), width / 2)
    # measuring y - offset makes it resolvable
    cb.reference_corridor(lambda t: np.sin(t), width / 2)


@pytest.mark.parametrize("kwargs, error, message", [
    ({"dreference": lambda t: 1.0, "reference": cb.funnel(2, 1, 1)}, ValueError,
     r"^dreference is only for a callable reference, got a _ExpDecay: a Bound carries"),
    ({"kinks": [1.0], "reference": ([0.0, 1.0], [0.0, 1.0])}, ValueError,
     r"^kinks is only for a callable reference, got a tuple"),
    ({"kinks": [1.0], "reference": 3.0}, ValueError, r"^kinks is only for a callable reference, got a float"),
    ({"kinks": True}, TypeError, r"^kinks must be a sequence of times, got True$"),
    ({"kinks": [[1.0, 2.0]]}, ValueError, r"^kinks must be a 1-D sequence of times, got an array of shape \(1, 2\)$"),
    ({"kinks": [np.nan]}, ValueError, r"^kinks must be finite, got kinks=\[nan\]$"),
    ({"dreference": 3.0}, TypeError, r"^the derivative of reference must be callable, got 3\.0$"),
    ({"reference": "abc"}, TypeError,
     r"^reference must be a callable r\(t\), a Bound, a number or a pair \(times, values\), got 'abc'$"),
    ({"reference": np.ones(3)}, TypeError, r"^reference must be a callable r\(t\), a Bound"),
    ({"reference": True}, TypeError, r"^reference must be a callable r\(t\), a Bound"),
    ({"reference": [np.sin, np.cos]}, TypeError,
     r"^a sequence reference must be a pair \(times, values\) of arrays, got list of 2 entries"),
    ({"reference": ([0.0, 1.0, 2.0],)}, TypeError, r"^a sequence reference must be a pair"),
    ({"reference": ([0.0, 1.0], [0.0, 1.0, 2.0])}, ValueError,
     r"^the values of reference must have shape \(2,\) or \(v, 2\) for 2 sample times, got shape \(3,\)$"),
    ({"reference": ([0.0, 1.0], np.zeros((2, 2, 2)))}, ValueError,
     r"^the values of reference must have shape \(2,\) or \(v, 2\) for 2 sample times, got shape \(2, 2, 2\)$"),
    ({"reference": ([0.0, 1.0], [0.0, np.inf])}, ValueError,
     r"^the values of reference must be finite, got inf in channel 0 at t=1\.0$"),
    ({"reference": ([0.0, 1.0], ["a", "b"])}, TypeError, r"^the values of reference must be an array of numbers"),
    ({"reference": ([1.0, 0.0], [0.0, 1.0])}, ValueError,
     r"^the times of reference must be strictly increasing"),
    ({"reference": ([0.0], [1.0])}, ValueError,
     r"^the times of reference must be a 1-D array of at least 2 times, got shape \(1,\)$"),
    ({"reference": ([0.0, np.nan], [1.0, 2.0])}, ValueError, r"^the times of reference must be finite"),
    ({"below": "abc"}, TypeError, r"^below must be a number, a vector, a callable g\(t\) or a Bound"),
    ({"above": None, "below": None}, TypeError, r"^below must be a number, a vector, a callable"),
    ({"above": {}}, TypeError, r"^above must be a number, a vector, a callable g\(t\) or a Bound"),
    ({"below": [0.1, 0.2], "above": [0.1, 0.2, 0.3]}, ValueError,
     r"^channel counts differ: reference has 1, below has 2, above has 3; give them the same number"),
    ({"check_times": []}, ValueError, r"^check_times must be a non-empty 1-D array of times, got shape \(0,\)"),
    ({"check_times": [np.nan, 1.0]}, ValueError, r"^check_times must be finite, got check_times\[0\]=nan$"),
    ({"check_times": 1.0}, ValueError, r"^check_times must be a non-empty 1-D array of times, got shape \(\)"),
    ({"check_time": [0.0]}, TypeError, r"unexpected keyword argument 'check_time'"),
])
def test_bad_arguments(kwargs, error, message):
    args = {"reference": lambda t: np.sin(t), "below": 0.5, **kwargs}
    with pytest.raises(error, match=message):
        cb.reference_corridor(**args)


def test_interpolated_compiles_to_its_jet():
    r = Interpolated([0.0, 1.0, 3.0], [[0.0, 2.0, 2.0], [1.0, 0.0, 4.0]])
    jet = r.compile()
    for t in [-1.0, 0.0, 0.5, 1.0, 2.0, 3.0, 7.0]:
        value, slope = jet(t)
        np.testing.assert_allclose(value, r.value(t), rtol=1e-15)
        np.testing.assert_allclose(slope, r.derivative(t), rtol=1e-15)


def test_reference_corridor_in_a_closed_loop_stays_inside():
    """A plant written with ct.nlsys-level pieces tracks a sampled reference near 1e3."""
    A, B, D, L = [[0, 1], [1, 2]], [[0], [1]], [[1], [1]], [[1, 2]]
    corridor = cb.reference_corridor(([0.0, 5.0, 10.0, 20.0], [1e3 + 3, 1e3 + 5, 1e3 + 5, 1e3 + 4]),
                                 cb.funnel(3.0, 0.5, 0.5))
    clsys = cb.closed_loop(cb.linear_plant(A, B, L, D), cb.eps_transform(corridor, sigmoid="logistic"),
                           cb.state_feedback(A, B, L, K=1.0))
    resp = cb.simulate(clsys, np.linspace(0.0, 20.0, 2001), x0=[1e3 + 2, 0.5], f=lambda t: np.sin(3 * t))
    assert resp.inside and resp.min_margin > 0
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 20.0), [5.0, 10.0])
