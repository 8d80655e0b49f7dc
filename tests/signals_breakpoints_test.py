"""Declared breakpoints of user callables and one-sided values on a segment.

A step, a pulse edge or a kink of ``f(t)`` is declared on the signal; the
integrator restarts there, and ``on_segment(a, b)`` evaluates the branch of
the open interval ``(a, b)``, so that a jump at ``b`` does not leak into the
segment ``[a, b]``.
"""

import math

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import ctrlbounds as cb
from ctrlbounds.simulation.signals import (
    ConstantSignal,
    FunctionSignal,
    MapSignal,
    PiecewiseConstant,
    Signal,
)

import _examples as ex

# --- breakpoints() -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "t0, t1, expected",
    [
        (0.0, 3.0, [0.5, 1.0, 2.0]),
        (0.5, 2.0, [1.0]),  # open interval: ends excluded
        (1.0, 1.0, []),
        (2.5, 9.0, []),
        (-1.0, 0.6, [0.5]),
    ],
)
def test_declared_breakpoints_in_an_open_interval(t0, t1, expected):
    s = FunctionSignal(np.cos, breakpoints=[2.0, 0.5, 1.0])  # any order (a duplicate is refused)
    np.testing.assert_array_equal(s.breakpoints(t0, t1), expected)


def test_breakpoints_of_sums_and_maps():
    step = FunctionSignal(lambda t: np.where(t >= 1.0, 1.0, 0.0), breakpoints=[1.0])
    hold = PiecewiseConstant([0.0, 0.5, 1.0, 1.5], [0.0, 1.0, 2.0, 3.0])
    total = step + hold + ConstantSignal([1.0])
    np.testing.assert_array_equal(total.breakpoints(0.0, 2.0), [0.5, 1.0, 1.5])
    np.testing.assert_array_equal(total.breakpoints(-1.0, 2.0), [0.0, 0.5, 1.0, 1.5])
    mapped = MapSignal(lambda t, b: b ** 2, step)
    np.testing.assert_array_equal(mapped.breakpoints(0.0, 2.0), [1.0])
    np.testing.assert_array_equal((mapped + hold).breakpoints(0.7, 1.6), [1.0, 1.5])


_instants = st.lists(st.floats(-10.0, 10.0), max_size=8, unique=True).filter(
    lambda times: np.all(np.diff(np.sort(times)) > 1e-12))  # one signal's are distinct


@settings(max_examples=60, deadline=None)
@given(a=_instants, b=_instants, ends=st.tuples(st.floats(-12.0, 12.0), st.floats(-12.0, 12.0)))
def test_breakpoints_of_a_sum_are_the_union(a, b, ends):
    t0, t1 = sorted(ends)
    s = FunctionSignal(np.sin, breakpoints=a) + FunctionSignal(np.cos, breakpoints=b)
    union = np.unique(np.array(a + b, dtype=float))
    np.testing.assert_array_equal(s.breakpoints(t0, t1), union[(union > t0) & (union < t1)])


# --- one-sided values on a segment -------------------------------------------------------


def _step_where(t):
    return np.where(t >= 1.0, 3.0, -1.0)


def _step_if(t):
    return 3.0 if t >= 1.0 else -1.0


def _step_left_continuous(t):  # written with `>`: the value at 1.0 is the one before
    return 3.0 if t > 1.0 else -1.0


def _step_array_only(t):
    return np.where(t.reshape(1, -1) >= 1.0, 3.0, -1.0)


@pytest.mark.parametrize(
    "func", [_step_where, _step_if, _step_left_continuous, _step_array_only],
    ids=["vectorized", "pointwise", "left-continuous", "array-only"],
)
def test_on_segment_takes_the_branch_of_the_segment(func):
    s = FunctionSignal(func, breakpoints=[1.0])
    before, after = s.on_segment(0.0, 1.0), s.on_segment(1.0, 2.0)
    for t in (0.0, 0.5, np.nextafter(1.0, 0.0), 1.0):
        np.testing.assert_array_equal(before(t), [-1.0])  # left limit at the end
    for t in (1.0, 1.5, 2.0):
        np.testing.assert_array_equal(after(t), [3.0])  # right limit at the start


def test_the_signal_itself_is_right_continuous():
    s = FunctionSignal(_step_if, breakpoints=[1.0])
    np.testing.assert_array_equal(s(np.array([np.nextafter(1.0, 0.0), 1.0])), [[-1.0, 3.0]])


def test_without_declared_breakpoints_the_jump_leaks():
    """Why the breakpoints must be declared: on_segment then evaluates f(t) as it is."""
    s = FunctionSignal(_step_if)
    np.testing.assert_array_equal(s.on_segment(0.0, 1.0)(1.0), [3.0])


def test_map_and_sum_take_the_branch_of_the_segment():
    step = FunctionSignal(_step_if, breakpoints=[1.0])
    hold = PiecewiseConstant([0.0, 1.0], [10.0, 20.0])
    mapped = MapSignal(lambda t, b: 2.0 * b + t, step)
    total = step + hold
    np.testing.assert_array_equal(mapped.on_segment(0.0, 1.0)(1.0), [-2.0 + 1.0])
    np.testing.assert_array_equal(mapped.on_segment(1.0, 2.0)(1.0), [6.0 + 1.0])
    np.testing.assert_array_equal(total.on_segment(0.0, 1.0)(1.0), [-1.0 + 10.0])
    np.testing.assert_array_equal(total.on_segment(1.0, 2.0)(1.0), [3.0 + 20.0])


class _Staircase(Signal):
    """A user signal relying on the default on_segment: ``floor(t)``, right-continuous."""

    size = 1

    def sample(self, times):
        return np.floor(times)[None, :]

    def breakpoints(self, t0, t1):
        k = np.arange(math.floor(t0) + 1, math.ceil(t1))
        return k.astype(float)


def test_default_on_segment_takes_the_branch_of_the_segment():
    s = _Staircase()
    np.testing.assert_array_equal(s.on_segment(1.0, 2.0)(2.0), [1.0])
    np.testing.assert_array_equal(s.on_segment(1.0, 2.0)(1.0), [1.0])
    np.testing.assert_array_equal(s.on_segment(2.0, 3.0)(2.0), [2.0])


@settings(max_examples=40, deadline=None)
@given(edges=st.lists(st.floats(0.01, 9.99), min_size=1, max_size=6, unique=True).filter(
           lambda times: np.all(np.diff(np.sort(times)) > 1e-12)),   # distinct restarts
       levels=st.lists(st.floats(-5.0, 5.0), min_size=7, max_size=7))
def test_declared_staircase_matches_the_hold(edges, levels):
    """A staircase callable with declared jumps integrates exactly as the same hold."""
    edges = sorted(edges)
    times = np.array([0.0] + edges)
    values = np.array(levels[:times.size])
    hold = PiecewiseConstant(times, values)

    def stairs(t):
        return float(values[np.searchsorted(times, t, side="right") - 1])

    s = FunctionSignal(stairs, breakpoints=edges)
    cuts = np.concatenate([[0.0], s.breakpoints(0.0, 10.0), [10.0]])
    assert set(hold.breakpoints(0.0, 10.0)) <= set(cuts)  # the hold skips unchanged levels
    for a, b in zip(cuts[:-1], cuts[1:]):
        for t in np.linspace(a, b, 5):
            np.testing.assert_array_equal(s.on_segment(a, b)(t), hold.on_segment(a, b)(t))


# --- a short pulse is integrated, not stepped over -------------------------------------------


def _pulse(t):
    return 2.0 if 1.0 <= t < 1.003 else 0.0


def _integral(signal, t_end):
    """``int_0^t_end f dt`` segment by segment, as cb.simulate integrates."""
    cuts = np.concatenate([[0.0], signal.breakpoints(0.0, t_end), [t_end]])
    total = 0.0
    for a, b in zip(cuts[:-1], cuts[1:]):
        at = signal.on_segment(a, b)
        total += solve_ivp(lambda t, y: at(t), (a, b), [0.0], rtol=1e-10, atol=1e-13).y[0, -1]
    return total


def test_a_declared_pulse_is_integrated_exactly():
    pulse = FunctionSignal(_pulse, breakpoints=[1.0, 1.003])
    np.testing.assert_allclose(_integral(pulse, 2.0), 2.0 * 0.003, rtol=1e-9)


def _pulse_response(clsys, x0, f, T):
    return cb.simulate(clsys, T, f, x0, rtol=1e-10, atol=1e-12)


@pytest.fixture(scope="module")
def pulse_runs():
    """Example 5 hit by the pulse, given as a callable and as a hold, and without it."""
    loop = ex.example5()
    T = np.linspace(0.0, 2.0, 201)  # output step 0.01, the pulse lasts 0.003
    runs = {
        "callable": FunctionSignal(_pulse, breakpoints=[1.0, 1.003], name="pulse"),
        "hold": PiecewiseConstant([0.0, 1.0, 1.003], [0.0, 2.0, 0.0]),
        "none": None,
    }
    return {key: _pulse_response(loop.clsys, loop.x0, f, T) for key, f in runs.items()}


def test_simulate_sees_a_declared_pulse_between_output_samples(pulse_runs):
    got, want, quiet = pulse_runs["callable"], pulse_runs["hold"], pulse_runs["none"]
    assert got.inside and want.inside
    np.testing.assert_array_equal(got.time, want.time)
    np.testing.assert_allclose(got.states, want.states, rtol=0, atol=1e-8)
    after = got.time > 1.003  # the pulse moved the state
    kick = np.asarray(got.states)[:, after] - np.asarray(quiet.states)[:, after]
    assert np.max(np.abs(kick)) > 1e-3


def _user_state_feedback(A, B, L, K):
    """(2_6) as a plain ct.nlsys: cb.simulate takes its general path."""
    n = A.shape[0]
    LB, LA = L @ B, L @ A
    return ct.nlsys(
        None, lambda t, x, w, params: -np.linalg.solve(LB, LA @ w[:n] + K * w[n:]), name="user",
        inputs=[f"x[{i}]" for i in range(n)] + ["eps[0]"], outputs=["u[0]"],
    )


def test_general_path_sees_a_declared_pulse(pulse_runs):
    user = ex.example5(controller=_user_state_feedback(ex.A5, ex.B5, ex.L5, 1.0))
    assert not user.clsys.spec.fusable
    f = FunctionSignal(_pulse, breakpoints=[1.0, 1.003])
    got = _pulse_response(user.clsys, user.x0, f, np.linspace(0.0, 2.0, 201))
    np.testing.assert_allclose(got.states, pulse_runs["hold"].states, rtol=0, atol=1e-6)
