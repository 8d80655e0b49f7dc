"""Checks of user callables in signals: at construction, in sample() and at run time.

A disturbance enters the simulator through ``as_signal(f, size)``; a bad one
must fail there (or at the first bad value) with a message naming the signal,
the time and the value, never with a numpy traceback from deep inside an
integrator.
"""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ctrlbounds.simulation.signals import (
    ConstantSignal,
    FunctionSignal,
    MapSignal,
    PiecewiseConstant,
    Signal,
    as_signal,
)


@pytest.fixture(autouse=True)
def _no_complex_warning():
    """numpy's ComplexWarning means an imaginary part was dropped: never acceptable."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        yield


# --- at construction -------------------------------------------------------------------


@pytest.mark.parametrize(
    "func, size, match",
    [
        (lambda t: np.sin(t), 2,
         r"^f must return shape \(2,\) at a time t, one value per channel \(size=2\), "
         r"got shape \(\) at t=0\.0$"),
        (lambda t: [1.0, 2.0, 3.0], 2,
         r"^f must return shape \(2,\) at a time t, one value per channel \(size=2\), "
         r"got shape \(3,\) at t=0\.0$"),
        (lambda t: np.zeros((2, 2)), 2,
         r"^f must return shape \(2,\) at a time t, one value per channel \(size=2\), "
         r"got shape \(2, 2\) at t=0\.0$"),
        (lambda t: np.where(t < 1.0, np.nan, 1.0), 1,
         r"^f returned the non-finite value f\[0\]=nan at t=0\.0$"),
        (lambda t: [0.0, -np.inf], 2, r"^f returned the non-finite value f\[1\]=-inf at t=0\.0$"),
    ],
    ids=["scalar-for-2", "3-for-2", "matrix", "nan", "inf-in-channel-1"],
)
def test_bad_values_at_construction(func, size, match):
    with pytest.raises(ValueError, match=match):
        as_signal(func, size)
    with pytest.raises(ValueError, match=match):
        FunctionSignal(func, size)


def test_size_that_cannot_be_inferred():
    match = (r"^cannot infer the size of f from its output of shape \(2, 2\) at t=0\.0: return "
             r"shape \(l,\) at a time t, or pass size=$")
    with pytest.raises(ValueError, match=match):
        FunctionSignal(lambda t: np.zeros((2, 2)))


@pytest.mark.parametrize(
    "func, match",
    [
        (lambda t: np.exp(1j * t),
         r"^f returned the complex value \(1\+0j\) at t=0\.0; a disturbance must be real: "
         r"return the real part \(or the modulus\) explicitly$"),
        (lambda t: (t - 2.0) ** 0.5,  # a Python float to a fractional power: complex
         r"^f returned the complex value \(8.6.*e-17\+1.41421356.*j\) at t=0\.0; a disturbance"),
        (lambda t: "1.0", r"^f must return real numbers, got '1\.0' of dtype <U3 at t=0\.0$"),
        (lambda t: None, r"^f must return real numbers, got None at t=0\.0$"),
        (lambda t: {"a": 1}, r"^f must return real numbers, got \{'a': 1\} at t=0\.0$"),
    ],
    ids=["complex-array", "complex-float", "string", "None", "dict"],
)
def test_complex_and_non_numeric_output_are_type_errors(func, match):
    with pytest.raises(TypeError, match=match):
        as_signal(func, 1)


def test_complex_message_names_the_signal_and_its_channels():
    match = (r"^wind returned the complex value \[\(1\+0j\), 2j\] at t=0\.5; a disturbance "
             r"must be real")
    with pytest.raises(TypeError, match=match):
        FunctionSignal(lambda t: [1.0, 2j], name="wind", t0=0.5)


def test_a_callable_that_cannot_be_evaluated():
    def broken(t):
        return undefined_name * t  # noqa: F821 - the user's bug

    match = (r"^f could not be evaluated at t=0\.0: f\(0\.0\) raised NameError\(.*\) and "
             r"f\(array\(\[0\.0\]\)\) raised NameError\(.*\); f must take a float time \(or a "
             r"1-D array of times\); if it is not defined at t=0\.0, pass t0= \(the start time\)$")
    with pytest.raises(TypeError, match=match) as info:
        as_signal(broken, 1)
    assert isinstance(info.value.__cause__, NameError)  # the user's own traceback is kept


def test_t0_moves_the_probe():
    with pytest.raises(TypeError, match=r"^f could not be evaluated at t=0\.0: f\(0\.0\) raised "
                                        r"ValueError\('math domain error'\)"):
        FunctionSignal(lambda t: math.log(t))
    s = FunctionSignal(lambda t: math.log(t), t0=1.0)
    np.testing.assert_allclose(s(np.array([1.0, np.e])), [[0.0, 1.0]])


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"sizes": 1}, TypeError, "unexpected keyword argument 'sizes'"),
        ({"name": 3}, TypeError, r"^name must be a non-empty string, got name=3$"),
        ({"name": ""}, TypeError, r"^name must be a non-empty string, got name=''$"),
        ({"t0": np.nan}, ValueError, r"^t0 must be finite, got t0=nan$"),
        ({"size": -1}, TypeError, r"^size must be a non-negative integer, got size=-1$"),
        ({"breakpoints": [1.0, np.nan]}, ValueError,
         r"^breakpoints must be finite, got breakpoints\[1\]=nan$"),
        ({"breakpoints": [[1.0, 2.0]]}, ValueError,
         r"^breakpoints must be a 1-D array of times, got shape \(1, 2\)$"),
        ({"breakpoints": ["a"]}, TypeError, r"^breakpoints must be an array of real numbers"),
        ({"breakpoints": [1j]}, TypeError, r"^breakpoints must be real, got complex values"),
    ],
)
def test_function_signal_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        FunctionSignal(np.sin, **kwargs)


def test_map_signal_bad_arguments():
    d = PiecewiseConstant([0.0, 1.0], [1.0, 2.0])
    with pytest.raises(TypeError, match="unexpected keyword argument 'breakpoints'"):
        MapSignal(lambda t, b: b, d, breakpoints=[1.0])
    with pytest.raises(TypeError, match="^func must be callable"):
        MapSignal(1.0, d)
    match = r"^g returned the non-finite value g\[0\]=nan at t=0\.0$"
    with pytest.raises(ValueError, match=match):
        MapSignal(lambda t, b: np.where(b[0] > 0.5, np.nan, b[0]), d, name="g")


# --- vectorized or pointwise ----------------------------------------------------------------


def _step_if(t):
    return 1.0 if t >= 1.0 else 0.0


def _step_where(t):
    return np.where(t >= 1.0, 1.0, 0.0)


@pytest.mark.parametrize(
    "func, scalar_time, vectorized",
    [
        (_step_where, True, True),
        (_step_if, True, False),  # `if` on an array raises: pointwise
        (lambda t: [math.sin(t), math.cos(t)], True, False),
        (lambda t: np.vstack([np.sin(t), np.cos(t)]), True, True),
        (lambda t: np.ones((2, t.size)), False, True),  # needs an array
        (lambda t: np.array([np.sin(t[0]), np.cos(t[0])]), False, False),  # first time only
        (lambda t: np.sum(t) + 1.0, True, False),  # wrong values on an array
    ],
    ids=["where", "if", "list", "vstack", "t.size", "t[0]", "sum"],
)
def test_calling_mode_is_detected_once(func, scalar_time, vectorized):
    s = FunctionSignal(func)
    assert (s._scalar_time, s._vectorized) == (scalar_time, vectorized)


@pytest.mark.parametrize(
    "pointwise, vectorized",
    [
        (_step_if, _step_where),
        (lambda t: [math.sin(3 * t), 0.1 + math.cos(t)],
         lambda t: np.vstack([np.sin(3 * t), 0.1 + np.cos(t)])),
        (lambda t: np.array([np.sin(t[0]), t[0] ** 2]), lambda t: np.vstack([np.sin(t), t ** 2])),
    ],
    ids=["step", "list", "first-time-only"],
)
@settings(max_examples=40, deadline=None)
@given(times=st.lists(st.floats(0.0, 5.0), min_size=0, max_size=12).map(np.array))
def test_pointwise_fallback_equals_vectorized_values(pointwise, vectorized, times):
    slow, fast = FunctionSignal(pointwise), FunctionSignal(vectorized)
    assert not slow._vectorized and fast._vectorized
    got = slow.sample(times.astype(float))
    assert got.shape == (fast.size, times.size)
    np.testing.assert_allclose(got, fast.sample(times.astype(float)), rtol=1e-14, atol=1e-15)


def test_sample_of_a_pointwise_signal_checks_every_time():
    s = FunctionSignal(lambda t: math.nan if t > 1.0 else t)
    assert not s._vectorized
    match = r"^f returned the non-finite value f\[0\]=nan at t=1\.5$"
    with pytest.raises(ValueError, match=match):
        s(np.array([0.0, 0.5, 1.5, 2.0]))


def test_sample_of_a_vectorized_signal_names_the_first_bad_time():
    s = FunctionSignal(lambda t: np.vstack([t, np.where(t > 1.0, np.inf, t)]))
    match = r"^f returned the non-finite value f\[1\]=inf at t=1\.5$"
    with pytest.raises(ValueError, match=match):
        s(np.array([0.0, 1.5, 2.0]))
    wrong = FunctionSignal(lambda t: np.sin(t) if np.size(t) < 3 else np.zeros(2))
    assert wrong._vectorized
    with pytest.raises(ValueError, match=r"^f must return shape \(1, 3\) on an array of 3 times, "
                                         r"one row per channel \(size=1\), got shape \(2,\)$"):
        wrong.sample(np.zeros(3))


def test_sample_refuses_complex_values_later_as_value_errors():
    s = FunctionSignal(lambda t: np.sqrt(t - 2.0 + 0j).real if np.all(t >= 2.0) else
                       np.sqrt(t - 2.0 + 0j), t0=3.0)
    with pytest.raises(ValueError, match=r"^f returned the complex value 1j at t=1\.0; a "
                                         r"disturbance must be real"):
        s(np.array([3.0, 1.0]))


# --- run-time checks of on_segment ---------------------------------------------------------------


@pytest.mark.parametrize(
    "func, t, match",
    [
        (lambda t: math.nan if t > 1.0 else t, 1.5,
         r"^f returned the non-finite value f\[0\]=nan at t=1\.5$"),
        (lambda t: np.array([t, math.inf if t > 1.0 else t]), 2.0,
         r"^f returned the non-finite value f\[1\]=inf at t=2\.0$"),
        (lambda t: (t - 2.0) ** 0.5 if t > 1.0 else 1.0, 1.5,  # complex for 1 < t < 2
         r"^f returned the complex value \(.*\+0\.7071067811865476j\) at t=1\.5; a disturbance "
         r"must be real"),
        (lambda t: [t] * (1 + (t > 1.0)), 1.5,
         r"^f must return shape \(1,\) at a time t, one value per channel \(size=1\), got shape "
         r"\(2,\) at t=1\.5$"),
        (lambda t: "x" if t > 1.0 else t, 1.5,
         r"^f must return real numbers, got 'x' of dtype <U1 at t=1\.5$"),
    ],
    ids=["nan", "inf", "complex", "shape", "string"],
)
def test_on_segment_raises_value_error_at_a_bad_value(func, t, match):
    at = FunctionSignal(func).on_segment(0.0, 3.0)
    assert np.isfinite(at(0.5)).all()
    with pytest.raises(ValueError, match=match):
        at(t)


def test_on_segment_uses_the_signal_name():
    at = FunctionSignal(lambda t: np.where(t > 1.0, np.nan, t), name="wind").on_segment(0.0, 2.0)
    with pytest.raises(ValueError, match=r"^wind returned the non-finite value wind\[0\]=nan at "
                                         r"t=1\.25$"):
        at(1.25)


@pytest.mark.parametrize(
    "raw",
    [np.float64(0.25), 0.25, np.array([0.25]), np.array(0.25), [0.25], 1, True,
     np.array([[0.25]]), np.float32(0.25)],
    ids=["float64", "float", "array", "0-d", "list", "int", "bool", "(1, 1)", "float32"],
)
def test_on_segment_accepts_every_real_form_of_one_value(raw):
    at = FunctionSignal(lambda t: raw).on_segment(0.0, 1.0)
    out = at(0.5)
    assert isinstance(out, np.ndarray) and out.shape == (1,) and out.dtype == float
    np.testing.assert_array_equal(out, [float(np.asarray(raw).item())])


def test_on_segment_of_a_map_signal_is_checked():
    d = PiecewiseConstant([0.0, 1.0], [1.0, -1.0])
    g = MapSignal(lambda t, b: np.where(b[0] > 0, b[0], np.nan), d, name="g")
    np.testing.assert_array_equal(g.on_segment(0.0, 1.0)(0.5), [1.0])
    at = g.on_segment(1.0, 2.0)
    match = r"^g returned the non-finite value g\[0\]=nan at t=1\.5$"
    with pytest.raises(ValueError, match=match):
        at(1.5)
    match = r"^g returned the non-finite value g\[0\]=nan at t=1\.5$"
    with pytest.raises(ValueError, match=match):
        g(1.5)


def test_a_sum_that_overflows_is_caught():
    s = ConstantSignal([1e308]) + ConstantSignal([1e308])
    match = r"^f returned the non-finite value f\[0\]=inf at t=0\.5$"
    with np.errstate(over="ignore"):
        with pytest.raises(ValueError, match=match):
            s.on_segment(0.0, 1.0)(0.5)
        with pytest.raises(ValueError, match=match):
            s(0.5)


class _Unchecked(Signal):
    """A user subclass relying on the default on_segment."""

    size = 2

    def sample(self, times):
        return np.vstack([times, np.where(times > 1.0, np.nan, 0.0)])

    def breakpoints(self, t0, t1):
        return np.empty(0)


def test_default_on_segment_is_checked():
    at = _Unchecked().on_segment(0.0, 2.0)
    np.testing.assert_array_equal(at(0.5), [0.5, 0.0])
    match = r"^f returned the non-finite value f\[1\]=nan at t=1\.5$"
    with pytest.raises(ValueError, match=match):
        at(1.5)
