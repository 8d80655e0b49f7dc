"""Tests of ctrlbounds.simulation.signals."""

import warnings

import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.simulation import signals
from ctrlbounds.simulation.signals import (
    ConstantSignal,
    FunctionSignal,
    MapSignal,
    PiecewiseConstant,
    Signal,
    SumSignal,
    as_signal,
    band_limited_white_noise,
    saturate,
)


@pytest.fixture
def hold():
    return PiecewiseConstant([0.0, 1.0, 2.0], [[1.0, 2.0, 3.0], [-1.0, -2.0, -3.0]])


# --- PiecewiseConstant --------------------------------------------------------


@pytest.mark.parametrize(
    "t, expected",
    [
        (0.0, [1.0, -1.0]),
        (0.5, [1.0, -1.0]),
        (np.nextafter(1.0, 0.0), [1.0, -1.0]),
        (1.0, [2.0, -2.0]),  # right-continuous at a hold instant
        (1.5, [2.0, -2.0]),
        (2.0, [3.0, -3.0]),
        (100.0, [3.0, -3.0]),  # last value held
    ],
)
def test_hold_scalar_time(hold, t, expected):
    out = hold(t)
    assert out.shape == (2,)
    np.testing.assert_array_equal(out, expected)


def test_hold_array_time(hold):
    t = np.array([0.0, 0.999, 1.0, 1.5, 2.0, 7.0])
    np.testing.assert_array_equal(hold(t), [[1, 1, 2, 2, 3, 3], [-1, -1, -2, -2, -3, -3]])
    assert hold(np.array([])).shape == (2, 0)


def test_hold_one_dimensional_values_and_single_sample():
    u = PiecewiseConstant([0.0, 1.0], [4.0, 5.0])
    assert u.size == 1
    np.testing.assert_array_equal(u(0.5), [4.0])
    single = PiecewiseConstant([2.0], [[7.0]])
    np.testing.assert_array_equal(single(np.array([2.0, 9.0])), [[7.0, 7.0]])


def test_hold_before_first_time_raises(hold):
    match = r"^f is not defined at t=-0\.5, before its first hold time times\[0\]=0\.0; start"
    with pytest.raises(ValueError, match=match):
        hold(-0.5)


@pytest.mark.parametrize(
    "t0, t1, expected",
    [
        (0.0, 3.0, [1.0, 2.0]),
        (-1.0, 3.0, [0.0, 1.0, 2.0]),
        (0.5, 1.5, [1.0]),
        (1.0, 2.0, []),  # open interval: ends excluded
        (1.2, 1.8, []),
        (2.0, 2.0, []),
    ],
)
def test_hold_breakpoints(hold, t0, t1, expected):
    bps = hold.breakpoints(t0, t1)
    np.testing.assert_array_equal(bps, expected)


def test_hold_breakpoints_skip_unchanged_values():
    u = PiecewiseConstant([0.0, 1.0, 2.0, 3.0], [1.0, 1.0, 2.0, 2.0])
    np.testing.assert_array_equal(u.breakpoints(0.0, 5.0), [2.0])


def test_hold_is_immutable(hold):
    with pytest.raises(ValueError, match="read-only"):
        hold.values[0, 0] = 5.0
    with pytest.raises(AttributeError):
        hold.times = np.zeros(3)


@pytest.mark.parametrize(
    "times, values, match",
    [
        ([0.0, 1.0, 1.0], [1.0, 2.0, 3.0],
         r"^times must be strictly increasing: times\[1\]=.*1\.0.* is followed by times\[2\]="),
        ([0.0, np.nan], [1.0, 2.0], r"^times must be finite, got times\[1\]=nan"),
        ([0.0, 1.0, 2.0], [[1.0, 2.0, np.inf]], r"^values must be finite, got values\[0, 2\]=inf"),
        ([0.0, 1.0], [1.0, 2.0, 3.0], r"^values must have shape \(l, 2\) .* got shape \(1, 3\)"),
        ([], [], r"^times must be a non-empty 1-D array, got shape \(0,\)"),
        ([[0.0, 1.0]], [1.0, 2.0], r"^times must be a non-empty 1-D array, got shape \(1, 2\)"),
    ],
)
def test_hold_bad_input(times, values, match):
    with pytest.raises(ValueError, match=match):
        PiecewiseConstant(times, values)


def test_hold_non_numeric_input():
    with pytest.raises(TypeError, match="^times must be an array of real numbers"):
        PiecewiseConstant(["a", "b"], [1.0, 2.0])


@pytest.mark.parametrize("t", [np.nan, np.zeros((2, 2))])
def test_bad_time_argument(hold, t):
    with pytest.raises(ValueError, match="^t must be"):
        hold(t)


# --- band-limited white noise -------------------------------------------------


def test_noise_grid_and_shape():
    d = band_limited_white_noise(0.1, 0.1, 20.0, seed=3, size=2, t_start=1.0)
    assert isinstance(d, PiecewiseConstant)
    np.testing.assert_allclose(d.times, 1.0 + 0.1 * np.arange(190))
    assert d.values.shape == (2, 190)
    assert d.breakpoints(1.0, 20.0).size == 189  # no jump at t_end
    np.testing.assert_array_equal(d.breakpoints(1.0, 1.35), d.times[1:4])


def test_noise_is_reproducible():
    a = band_limited_white_noise(0.1, 0.1, 5.0, seed=42)
    b = band_limited_white_noise(0.1, 0.1, 5.0, seed=42)
    c = band_limited_white_noise(0.1, 0.1, 5.0, seed=43)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.times, b.times)
    assert not np.array_equal(a.values, c.values)


def test_noise_is_held_between_samples():
    d = band_limited_white_noise(0.1, 0.1, 1.0, seed=0)
    t = d.times[:-1] + 0.05
    np.testing.assert_array_equal(d(t), d.values[:, :-1])
    np.testing.assert_array_equal(d(d.times), d.values)


@pytest.mark.parametrize("power, sample_time", [(0.1, 0.1), (2.0, 0.01)])
def test_noise_variance_is_power_over_sample_time(power, sample_time):
    # 200000 samples: the relative standard error of the variance is
    # sqrt(2 / n) = 0.32 %, so a 3 % tolerance is a ~9 sigma bound.
    n = 200_000
    d = band_limited_white_noise(power, sample_time, n * sample_time, seed=7)
    assert d.values.shape == (1, n)
    variance = power / sample_time
    np.testing.assert_allclose(np.var(d.values), variance, rtol=0.03)
    assert abs(np.mean(d.values)) < 6 * np.sqrt(variance / n)


def test_noise_per_channel_power():
    d = band_limited_white_noise([1.0, 0.0], 0.5, 10.0, seed=1, size=2)
    assert np.all(d.values[1] == 0.0) and np.any(d.values[0] != 0.0)


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        ((-0.1, 0.1, 1.0), {}, r"^power must be >= 0, got power\[0\]=-0\.1"),
        ((0.1, 0.0, 1.0), {}, r"^sample_time must be > 0, got sample_time=0\.0"),
        ((0.1, 0.1, 1.0), {"t_start": 1.0}, r"^t_end must be > t_start"),
        (([0.1, 0.2, 0.3], 0.1, 1.0), {"size": 2}, r"^power must have 2 entries, got 3"),
    ],
)
def test_noise_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        band_limited_white_noise(*args, **kwargs)


def test_noise_unknown_keyword():
    with pytest.raises(TypeError, match="unexpected keyword argument 'sed'"):
        band_limited_white_noise(0.1, 0.1, 1.0, sed=1)


# --- FunctionSignal, MapSignal, ConstantSignal--------------------------------------


def test_function_signal_shapes_and_size_inference():
    s = FunctionSignal(lambda t: np.vstack([np.sin(t), np.cos(t)]))
    assert s.size == 2
    np.testing.assert_allclose(s(0.3), [np.sin(0.3), np.cos(0.3)])
    assert s(np.linspace(0, 1, 4)).shape == (2, 4)
    assert s.breakpoints(0.0, 10.0).size == 0
    scalar = FunctionSignal(lambda t: np.sin(3 * t))
    assert scalar.size == 1 and scalar(np.zeros(3)).shape == (1, 3)
    constant = FunctionSignal(lambda t: 2.0)  # a scalar on an array: a constant
    np.testing.assert_array_equal(constant(np.zeros(3)), [[2.0, 2.0, 2.0]])
    vector = FunctionSignal(lambda t: [2.0, 3.0, 4.0])  # not vectorized: pointwise
    assert vector.size == 3
    np.testing.assert_array_equal(vector(np.zeros(2)), [[2.0, 2.0], [3.0, 3.0], [4.0, 4.0]])


def test_function_signal_array_only_callable():
    """A callable that needs an array (``t.size``) is called with 1-element arrays."""
    s = FunctionSignal(lambda t: np.ones((2, t.size)) * t, size=2)
    np.testing.assert_array_equal(s(np.array([1.0, 2.0])), [[1.0, 2.0], [1.0, 2.0]])
    np.testing.assert_array_equal(s.on_segment(0.0, 5.0)(3.0), [3.0, 3.0])


def test_function_signal_bad_output():
    match = (r"^f must return shape \(3,\) at a time t, one value per channel \(size=3\), "
             r"got shape \(2, 1\) at t=0\.0$")
    with pytest.raises(ValueError, match=match):
        FunctionSignal(lambda t: np.ones((2, t.size)), size=3)
    nan = FunctionSignal(lambda t: np.where(t > 1, np.nan, t))
    match = r"^f returned the non-finite value f\[0\]=nan at t=2\.0$"
    with pytest.raises(ValueError, match=match):
        nan(np.array([0.0, 2.0]))
    with pytest.raises(TypeError, match="^func must be callable"):
        FunctionSignal(3.0)


def test_map_signal_example_5_disturbance():
    """f(t) = 0.1 + sin(3t) + sat(d(t)/0.3) of eq. (2_10) keeps d's breakpoints."""
    d = band_limited_white_noise(0.1, 0.1, 20.0, seed=5)
    f = MapSignal(lambda t, b: 0.1 + np.sin(3 * t) + saturate(b[0] / 0.3), d)
    t = np.linspace(0.0, 20.0, 1001)
    expected = 0.1 + np.sin(3 * t) + np.clip(d(t)[0] / 0.3, -1.0, 1.0)
    np.testing.assert_allclose(f(t)[0], expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(f.breakpoints(0.0, 20.0), d.breakpoints(0.0, 20.0))
    assert f.size == 1


def test_map_signal_explicit_size_and_bad_base():
    d = PiecewiseConstant([1.0, 2.0], [0.0, 1.0])  # undefined at t = 0
    s = MapSignal(lambda t, b: np.vstack([b[0], -b[0]]), d, size=2, t0=1.0)
    np.testing.assert_array_equal(s(1.5), [0.0, -0.0])
    match = (r"^the base of f is not defined at t0=0\.0 \(f is not defined at t=0\.0, before "
             r"its first hold time times\[0\]=1\.0; .*\); pass t0=, a time where it is \(the "
             r"start time\)$")
    with pytest.raises(ValueError, match=match):
        MapSignal(lambda t, b: b, d, size=1)
    with pytest.raises(TypeError, match="^base must be a Signal"):
        MapSignal(lambda t, b: b, lambda t: t)


def test_constant():
    c = ConstantSignal([1.0, 2.0])
    assert c.size == 2
    np.testing.assert_array_equal(c(np.array([0.0, 5.0])), [[1.0, 1.0], [2.0, 2.0]])
    assert c.breakpoints(-1.0, 1.0).size == 0


def test_breakpoints_bad_interval():
    with pytest.raises(ValueError, match=r"^breakpoints\(\) needs t0 <= t1"):
        ConstantSignal([1.0]).breakpoints(2.0, 1.0)


def test_signal_is_abstract():
    with pytest.raises(TypeError, match="abstract"):
        Signal()


@pytest.mark.parametrize(
    "x, lower, upper, expected",
    [([-3.0, 0.5, 2.0], -1.0, 1.0, [-1.0, 0.5, 1.0]), ([0.0, 5.0], 1.0, 2.0, [1.0, 2.0])],
)
def test_saturate(x, lower, upper, expected):
    np.testing.assert_array_equal(saturate(np.array(x), lower, upper), expected)


def test_saturate_bad_limits():
    with pytest.raises(ValueError, match="^saturate needs lower <= upper"):
        saturate(0.0, 1.0, -1.0)


# --- as_signal -----------------------------------------------------------------


@pytest.mark.parametrize("size", [0, 1, 3])
def test_as_signal_none_is_zero(size):
    s = as_signal(None, size)
    assert s.size == size
    np.testing.assert_array_equal(s(np.array([0.0, 1.0])), np.zeros((size, 2)))


def test_as_signal_kinds(hold):
    assert as_signal(hold, 2) is hold
    np.testing.assert_array_equal(as_signal([1.0, 2.0], 2)(0.0), [1.0, 2.0])
    np.testing.assert_array_equal(as_signal(0.5, 3)(0.0), [0.5, 0.5, 0.5])
    s = as_signal(lambda t: np.sin(t), 1)
    assert isinstance(s, FunctionSignal)
    np.testing.assert_allclose(s(1.0), [np.sin(1.0)])


def test_as_signal_errors(hold):
    with pytest.raises(ValueError, match="^f must have size 3, got a signal of size 2"):
        as_signal(hold, 3)
    with pytest.raises(ValueError, match="^f must have size 3, got a signal of size 2"):
        as_signal([1.0, 2.0], 3)
    with pytest.raises(TypeError, match="^f must be None, a Signal, a callable"):
        as_signal("noise", 1)
    with pytest.raises(TypeError, match="^f must be None, a Signal, a callable"):
        as_signal(object(), 1)
    with pytest.raises(TypeError, match="^size must be a non-negative integer"):
        as_signal(None, 1.5)


def test_as_signal_callable_is_checked_at_t0():
    """A plain callable is evaluated once at the start time; a Signal is passed as is."""
    match = r"^f returned the non-finite value f\[0\]=nan at t=0\.0$"
    with pytest.raises(ValueError, match=match):
        as_signal(lambda t: np.where(t < 1.0, np.nan, 1.0), 1)
    s = as_signal(lambda t: np.where(t < 1.0, np.nan, 1.0), 1, t0=1.0)
    np.testing.assert_array_equal(s(2.0), [1.0])
    step = FunctionSignal(lambda t: np.where(t >= 1.0, 1.0, 0.0), breakpoints=[1.0])
    assert as_signal(step, 1) is step


def test_as_signal_refuses_complex_constants():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: the imaginary part is not dropped
        with pytest.raises(TypeError, match=r"^f must be real, got complex values .*1\+2j"):
            as_signal(np.complex128(1 + 2j), 1)
        with pytest.raises(TypeError, match=r"^value must be real, got complex values"):
            ConstantSignal(np.array([1.0 + 0j]))
        with pytest.raises(TypeError, match=r"^values must be real, got complex values"):
            PiecewiseConstant([0.0, 1.0], np.array([1.0, 1j]))


# --- exports and docstrings ----------------------------------------------------------


@pytest.mark.parametrize(
    "public, cls",
    [("FunctionSignal", FunctionSignal), ("SumSignal", SumSignal), ("MapSignal", MapSignal),
     ("ConstantSignal", ConstantSignal), ("as_signal", as_signal),
     ("PiecewiseConstant", PiecewiseConstant), ("Signal", Signal)],
)
def test_top_level_exports(public, cls):
    assert getattr(cb, public) is cls and public in cb.__all__
    assert getattr(cb.simulation, public) is cls and public in cb.simulation.__all__


def test_constant_signal_is_not_the_constant_bound():
    assert cb.ConstantSignal is not cb.corridors.Constant
    assert "Constant" not in cb.__all__
    assert cb.simulation.Constant is cb.ConstantSignal  # former name, kept importable
    assert repr(cb.ConstantSignal([1.0, 2.0])) == "ConstantSignal([1.0, 2.0])"


@pytest.mark.parametrize(
    "obj",
    [signals, Signal, Signal.on_segment, ConstantSignal, PiecewiseConstant, PiecewiseConstant.map,
     FunctionSignal, MapSignal, SumSignal, as_signal],
)
def test_docstring_summary_lines_are_short(obj):
    summary = obj.__doc__.strip().splitlines()[0]
    assert len(summary) < 64, summary
