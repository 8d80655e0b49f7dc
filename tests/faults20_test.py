"""The fault suite of issue 20: nothing silent, every result and error picklable.

Each test is one probe of the issue's adversarial review (its item number in
the test's name or comment); each failed on 142ea30 and asserts the exact
outcome now.  Items 3, 4, 8 and 9 (the simulator's sampled path and the
sweep's checkpoint fingerprint) are tested with their fixes elsewhere.
"""

import copy
import json
import math
import pickle
import re
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import control as ct
import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.sweeps import sweep

import _faults20 as helpers

A, B, L = [[0.0]], [[1.0]], [[1.0]]
PHI = cb.eps_transform(cb.Corridor(-1.0, 1.0))


def drift_plant():
    """``x' = u + f`` with ``y = x``."""
    return cb.linear_plant(A, B, L, D=[[1.0]])


def user_plant():
    """``x' = u + 0.5``: the plant of item 1, written by the user."""
    return ct.nlsys(lambda t, x, u, p: [u[0] + 0.5], lambda t, x, u, p: [x[0]], states=1,
                    inputs=["u[0]"], outputs=["y[0]"], name="plant")


def minus_eps():
    return ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")


def pi_controller():
    """``xi' = eps``, ``u = -xi - eps`` (a controller with a state)."""
    return ct.ss([[0.0]], [[1.0]], [[-1.0]], [[-1.0]], inputs=["eps[0]"], outputs=["u[0]"],
                 states=["xi"], name="pi")


# -- 1. a user's derivative that disagrees with the values ---------------------------------
def test_1_wrong_function_bound_derivative_is_refused():
    wrong = cb.FunctionBound(lambda t: -1 + 0 * t, lambda t: 5 + 0 * t)
    with pytest.raises(ValueError, match=r"^the derivative of lower disagrees with lower in "
                                         r"channel 0 at t=0\.0: the derivative of lower = 5\.0 "
                                         r"but the central difference of lower is 0\.0 "
                                         r"\(tolerance 2\.9e-10\); correct the derivative"):
        cb.Corridor(wrong, 1.0)


def test_1_the_right_derivative_gives_the_true_trajectory():
    right = cb.Corridor(cb.FunctionBound(lambda t: -1 + 0 * t, lambda t: 0 * t), 1.0)
    resp = cb.simulate(cb.closed_loop(user_plant(), cb.eps_transform(right), minus_eps()),
                       np.linspace(0, 2, 201), x0=[0.0])
    # eps' = (u + 0.5) / Phi'(eps) with u = -eps: eps -> 0.5, y -> Phi(0.5) = tanh(0.25)
    assert 0.2 < resp.signal("y")[0, -1] < 0.26


@pytest.mark.parametrize("side", ["dlower", "dupper"])
def test_1_derivative_wrong_by_one_percent_is_refused(side):
    bounds = {"dlower": (lambda t: np.sin(t) - 2, 1.0), "dupper": (-1.0, lambda t: np.sin(t) + 2)}
    lower, upper = bounds[side]
    with pytest.raises(ValueError, match=rf"^{side} disagrees with {side[1:]} in channel 0 at "
                                         rf"t=0\.0: {side} = 1\.01 but the central difference"):
        cb.Corridor(lower, upper, **{side: lambda t: 1.01 * np.cos(t)})


def test_1_function_bound_derivative_in_a_sum_is_named():
    part = cb.FunctionBound(np.sin, lambda t: 1.01 * np.cos(t), name="wave")
    with pytest.raises(ValueError, match=r"^the derivative of wave in upper disagrees with wave "
                                         r"in upper in channel 0 at t=0\.0"):
        cb.Corridor(-3.0, part + 2.0)


def test_1_derivative_is_checked_on_the_runs_grid():
    # right on the check times [0, 1], wrong by 1 % after t = 1.5: found on the run's times
    slope = lambda t: np.cos(t) * np.where(t < 1.5, 1.0, 1.01)  # noqa: E731
    corridor = cb.Corridor(lambda t: np.sin(t) - 2, 2.0, dlower=slope, check_times=[0.0, 1.0])
    clsys = cb.closed_loop(user_plant(), cb.eps_transform(corridor), minus_eps())
    with pytest.raises(ValueError, match=r"^dlower disagrees with lower in channel 0 at t=1\.5"):
        cb.simulate(clsys, np.linspace(0, 2, 201), x0=[0.0])


# -- 2. inverted infinite input limits -------------------------------------------------------
@pytest.mark.parametrize("limits, message", [
    ((np.inf, -np.inf), r"u_min=inf and u_max=-inf"),
    ((-np.inf, -np.inf), r"u_max=-inf"),
    ((np.inf, 1.0), r"u_min=inf"),
    ((np.inf, np.inf), r"u_min=inf"),
    ((None, -np.inf), r"u_max=-inf"),
])
def test_2_inverted_infinite_limits_are_refused(limits, message):
    with pytest.raises(ValueError, match=r"^u_limits must have u_min < u_max: " + message
                                         + r" .* \(None, or -inf for u_min and inf for u_max, "
                                           r"means unlimited\)"):
        cb.closed_loop(drift_plant(), PHI, cb.state_feedback(A, B, L, K=2.0), u_limits=limits)


def test_2_open_sides_are_still_unlimited():
    limits = cb.closed_loop(drift_plant(), PHI, cb.state_feedback(A, B, L, K=2.0),
                            u_limits=(-np.inf, np.inf)).spec.limits
    assert limits.lower is None and limits.upper is None


# -- 5. certified_input_bound with a bad eps bound --------------------------------------------
@pytest.mark.parametrize("bound, error, message", [
    (-1.0, ValueError, r"^eps_bound must be >= 0 \(a bound on \|eps\|\), got eps_bound\[0\]=-1\.0"),
    (np.nan, ValueError, r"^eps_bound must be finite, got eps_bound\[0\]=nan"),
    (np.inf, ValueError, r"^eps_bound must be finite, got eps_bound\[0\]=inf"),
    ("a", TypeError, r"^eps_bound must be a number or one per eps channel \(1\), got 'a'"),
    ([1.0, 2.0], ValueError, r"^eps_bound must be a number or one per eps channel \(1\), "
                             r"got 2 values"),
])
def test_5_bad_eps_bound_is_refused(bound, error, message):
    ctrl = cb.output_feedback([[0.5]], [[-2.0]])
    with pytest.raises(error, match=message):
        cb.certified_input_bound(ctrl, PHI, 5.0, eps_bound=bound)


def test_5_bad_x_bound_is_refused():
    ctrl = cb.state_feedback([[1.0]], B, L, K=2.0)
    law = ctrl.law
    assert law.Dx is not None and np.any(law.Dx)
    with pytest.raises(ValueError, match=r"^x_bound must be >= 0 \(a bound on \|x_j\|\), "
                                         r"got x_bound\[0\]=-1\.0"):
        cb.certified_input_bound(ctrl, PHI, 5.0, eps_bound=1.0, x_bound=-1.0)
    assert cb.certified_input_bound(ctrl, PHI, 5.0, eps_bound=0.0, x_bound=0.0).value == (0.0,)


# -- 6, 7. pickling and deep copies ------------------------------------------------------------
def _exit():
    try:
        helpers.exiting_run()
    except cb.CorridorExit as exc:
        return exc
    raise AssertionError("the drift should leave its corridor")


def _sweep_result():
    return sweep(helpers.build_case, {"K": [0.1, 2.0]}, 1.0, n=2, sampler="grid", f=4.0,
                 progress=False)


def _public_exceptions():
    from ctrlbounds.engine.systems import BlockError
    from ctrlbounds.lmi import SolverUnavailableError

    result = _sweep_result()
    return {
        "CorridorExit": _exit(),
        "BlockError": BlockError("the output u of the controller 'bad' returned nan"),
        "SolverUnavailableError": SolverUnavailableError("MOSEK is not installed"),
        "DisturbanceJumpWarning": cb.DisturbanceJumpWarning("f jumped at t=1"),
        "SweepInterrupted": cb.SweepInterrupted(result, "/tmp/checkpoint"),
        "SweepInterrupted-no-checkpoint": cb.SweepInterrupted(result),
        "SolverFailure": cb.SolverFailure(0.3, 0.41, "Unexpected istate in LSODA"),
    }


def _same_exception(a, b):
    assert type(a) is type(b)
    assert str(a) == str(b) and a.args == b.args or (
        isinstance(a, cb.SweepInterrupted) and str(a) == str(b))
    for name in ("t", "channel", "value", "lower", "upper", "checkpoint"):
        if hasattr(a, name):
            assert getattr(a, name) == getattr(b, name), name
    if hasattr(a, "response"):
        np.testing.assert_array_equal(a.response.outputs, b.response.outputs)
        assert a.response.t_exit == b.response.t_exit
    if hasattr(a, "result"):
        _same_sweep(a.result, b.result)


def _same_sweep(a, b):
    assert a.names == b.names and dict(a.params).keys() == dict(b.params).keys()
    for name in a.names:
        np.testing.assert_array_equal(a.params[name], b.params[name])
    for field in ("status", "inside", "min_margin", "max_abs_u", "t_exit", "index", "max_abs_x"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert a.error == b.error and a.n_requested == b.n_requested and a.horizon == b.horizon
    assert not b.params[a.names[0]].flags.writeable  # still frozen
    with pytest.raises(TypeError):
        b.params["K"] = np.zeros(2)


ROUND_TRIPS = {"pickle": lambda x: pickle.loads(pickle.dumps(x)), "deepcopy": copy.deepcopy}


@pytest.mark.timeout(60)
@pytest.mark.parametrize("trip", ROUND_TRIPS)
def test_6_every_public_exception_survives_a_round_trip(trip):
    # every public exception and warning class of ctrlbounds is in the list
    classes = {type(e).__name__ for e in _public_exceptions().values()}
    assert classes >= {name for name in helpers.public_exception_names()}
    for label, exc in _public_exceptions().items():
        _same_exception(exc, ROUND_TRIPS[trip](exc))


@pytest.mark.parametrize("trip", ROUND_TRIPS)
def test_7_results_survive_a_round_trip(trip):
    result = _sweep_result()
    _same_sweep(result, ROUND_TRIPS[trip](result))
    resp = _exit().response
    back = ROUND_TRIPS[trip](resp)
    assert isinstance(back, cb.CorridorResponse)
    np.testing.assert_array_equal(back.outputs, resp.outputs)
    assert (back.t_exit, back.exit_channel, back.min_margin) == (resp.t_exit, resp.exit_channel,
                                                                 resp.min_margin)


@pytest.mark.timeout(120)
def test_6_process_pool_reports_the_exit_and_stays_usable():
    with ProcessPoolExecutor(1) as pool:
        with pytest.raises(cb.CorridorExit, match=r"^y\[0\] left the corridor through its upper "
                                                  r"bound at t=(1|0\.99999\d*): ") as info:
            pool.submit(helpers.exiting_run).result(timeout=60)
        assert abs(info.value.t - 1.0) < 1e-6
        assert pool.submit(helpers.inside_run).result(timeout=60) is True


# -- 13. options that do nothing ---------------------------------------------------------------
def test_13_anti_windup_without_limits_is_refused():
    with pytest.raises(ValueError, match=r"^anti_windup='conditional' acts only on input limits, "
                                         r"but u_limits is None: pass u_limits=\(u_min, u_max\) "
                                         r"or drop anti_windup"):
        cb.closed_loop(drift_plant(), PHI, pi_controller(), anti_windup="conditional")


def test_13_tracking_time_without_back_calculation_is_refused():
    for scheme in (None, "conditional"):
        with pytest.raises(ValueError, match=rf"^tracking_time=0\.1 is used only by "
                                             rf"anti_windup='back-calculation', got "
                                             rf"anti_windup={scheme!r}"):
            cb.closed_loop(drift_plant(), PHI, pi_controller(), u_limits=(-1, 1),
                           anti_windup=scheme, tracking_time=0.1)


def test_13_anti_windup_on_a_static_controller_is_refused():
    with pytest.raises(ValueError, match=r"^anti_windup='back-calculation' needs a controller "
                                         r"with states \(it corrects their derivative\); this "
                                         r"controller is static: drop anti_windup"):
        cb.closed_loop(drift_plant(), PHI, cb.state_feedback(A, B, L, K=2.0), u_limits=(-1, 1),
                       anti_windup="back-calculation", tracking_time=0.1)


# -- 14. raw errors and stale names -------------------------------------------------------------
def test_14_nan_derivative_is_refused_when_built():
    with pytest.raises(ValueError, match=r"^dlower is not finite in channel 0 at t=0\.0: nan"):
        cb.Corridor(lambda t: -1 + 0 * t, 1.0, dlower=lambda t: np.nan)


def test_14_empty_bound_is_refused():
    with pytest.raises(ValueError, match=r"^lower must have at least one channel, got an empty "
                                         r"array lower=\[\]"):
        cb.Corridor(np.array([]), 1)


@pytest.mark.parametrize("times, message", [
    ([-1.0, 0.0, 1.0], r"^t must be times >= 0 \(conditions \(a\)-\(d\) are for t >= 0\), "
                       r"got t\[0\]=-1\.0"),
    ([[0.0, 1.0]], r"^t must be a 1-D array of times, got an array of shape \(1, 2\)"),
])
def test_14_check_conditions_refuses_bad_time_grids(times, message):
    with pytest.raises(ValueError, match=message):
        cb.check_conditions(PHI, times)


@pytest.mark.parametrize("seed, error, message", [
    ("x", TypeError, r"^seed must be None or an integer >= 0, got seed='x'"),
    (-1, ValueError, r"^seed must be None or an integer >= 0, got seed=-1"),
    (1.5, TypeError, r"^seed must be None or an integer >= 0, got seed=1\.5"),
])
def test_14_bad_sweep_seed(seed, error, message):
    with pytest.raises(error, match=message):
        sweep(helpers.build_case, {"K": (0.1, 2.0)}, 1.0, n=2, seed=seed, progress=False)


def test_14_sector_plant_names_the_sector():
    with pytest.raises(ValueError, match=r"^sector must be > 0 \(the constant C of the sector "
                                         r"bound \(5_1\)\), got sector=0\.0"):
        cb.sector_plant(A, B, L, G=[[1.0]], nonlinearity=lambda x, t: np.sin(x), sector=0)


def test_14_transform_block_with_a_wrong_input_size():
    block = cb.transform_system(PHI)
    with pytest.raises(ValueError, match=r"^the transform block reads y of 1 channel\(s\), got "
                                         r"2 values \[0\.1, 0\.2\] at t=0\.0"):
        block.output(0.0, [], [0.1, 0.2])
    with pytest.raises(ValueError, match=r"^the transform block reads y of 1 channel\(s\), got "
                                         r"0 values \[\] at t=0\.0"):
        block.output(0.0, [], [])


def _held_loop():
    return cb.closed_loop(drift_plant(), PHI, cb.state_feedback(A, B, L, K=2.0))


@pytest.mark.parametrize("role", ["f", "measurement_noise"])
def test_14_held_noise_that_starts_after_the_run_is_named(role):
    noise = cb.band_limited_white_noise(0.1, 0.01, 2.0, t_start=0.0005, seed=1)
    with pytest.raises(ValueError, match=rf"^{role} is not defined at t=0\.0, before its first "
                                         r"hold time times\[0\]=0\.0005; start the held signal "
                                         r"at or before the run"):
        cb.simulate(_held_loop(), 1.0, x0=[0.0], **{role: noise})


# -- 12. a disturbance or a noise that fails mid-run -------------------------------------------
class Boom(RuntimeError):
    pass


def _raises_after(t_fail):
    def signal(t):
        if np.any(np.asarray(t) >= t_fail):
            raise Boom("sensor unplugged")
        return 0.0 * np.asarray(t, dtype=float)
    return signal


@pytest.mark.parametrize("role, described", [
    ("f", "the disturbance f"), ("measurement_noise", r"the measurement noise \(measurement_noise\)")])
def test_12_a_signal_that_raises_mid_run_is_named_with_the_time(role, described):
    signal = cb.FunctionSignal(_raises_after(0.4))
    with pytest.raises(Boom) as info:
        cb.simulate(_held_loop(), 1.0, x0=[0.0], **{role: signal})
    assert str(info.value) == "sensor unplugged"                  # the user's exception, as it was
    notes = getattr(info.value, "__notes__", [])
    assert len(notes) == 1, notes
    found = re.match(rf"^raised by {described} at t=([0-9.e+-]+)$", notes[0])
    assert found, notes
    assert 0.4 <= float(found.group(1)) <= 1.0                   # the first call at t >= 0.4


def test_12_a_noise_that_returns_nan_is_called_the_noise():
    noise = cb.FunctionSignal(lambda t: 0.0 if t < 0.3 else float("nan"))
    with pytest.raises(ValueError, match=r"^measurement_noise returned the non-finite value "
                                         r"measurement_noise\[0\]=nan at t=(0\.[3-9]|1\.0)"):
        cb.simulate(_held_loop(), 1.0, x0=[0.0], measurement_noise=noise)


def test_12_naming_keeps_the_signal():
    d = cb.band_limited_white_noise(0.1, 0.1, 1.0, seed=0)
    f = cb.MapSignal(lambda t, b: np.sin(t) + b[0], d) + cb.ConstantSignal([1.0])
    named = f.named("measurement_noise")
    assert named.name == "measurement_noise" and f.name == "f"
    np.testing.assert_array_equal(named(np.linspace(0, 1, 11)), f(np.linspace(0, 1, 11)))
    np.testing.assert_array_equal(named.breakpoints(0, 1), f.breakpoints(0, 1))
    assert all(part.name == "measurement_noise" for part in named.parts)


# -- 11. a checkpoint chunk with a wrong-typed value -------------------------------------------
@pytest.mark.timeout(60)
@pytest.mark.parametrize("field, value", [("min_margin", "abc"), ("inside", "yes"),
                                          ("exit_channel", 1.5), ("t_exit", None)])
def test_11_a_wrong_typed_chunk_value_runs_again(tmp_path, field, value):
    space = {"K": [0.1, 2.0]}
    args = dict(n=2, sampler="grid", f=4.0, progress=False, checkpoint=tmp_path)
    first = sweep(helpers.build_case, space, 1.0, **args)
    chunk = next(tmp_path.glob("chunk-*.json"))
    data = json.loads(chunk.read_text())
    data["cases"][0]["outcome"][field] = value
    chunk.write_text(json.dumps(data))                             # valid JSON, wrong type
    with pytest.warns(UserWarning, match=rf"checkpoint file '.*{chunk.name}' is unreadable "
                                         rf"\(outcome field {field} must be "):
        again = sweep(helpers.build_case, space, 1.0, **args)
    np.testing.assert_array_equal(again.min_margin, first.min_margin)
    assert list(again.status) == list(first.status)


# -- 10. smallest_input_limit on a loop that needs no input --------------------------------------
@pytest.mark.timeout(30)
def test_10_a_loop_that_needs_no_input_answers_zero():
    started = time.perf_counter()
    res = cb.smallest_input_limit(drift_plant(), PHI, cb.state_feedback(A, B, L, K=2.0), 3.0,
                                  f=0.0, x0=[0.0])
    assert time.perf_counter() - started < 3.0            # was 6.4 s, then an internal error
    assert (res.value, res.bracket, res.simulations) == (0.0, (0.0, 0.0), 1)
    assert res.limits == ((0.0,), (0.0,))
    assert res.note.startswith("the loop without limits never demanded an input (max |u| = 0 "
                               "in every case): no limit is needed")


@pytest.mark.timeout(60)
def test_10_a_loop_that_holds_at_every_limit_stops_at_the_resolution():
    # x' = -x + u: the corridor holds from x0 = 0.5 with no input at all, yet u = -K eps != 0
    stable = cb.linear_plant([[-1.0]], B, L)
    ctrl = cb.state_feedback([[-1.0]], B, L, K=2.0)
    res = cb.smallest_input_limit(stable, PHI, ctrl, 2.0, x0=[0.5], resolution=1e-2)
    top = res.searched[1]
    assert res.bracket[0] == 0.0 and 0 < res.value <= 1e-2 * top
    assert all(held for value, held, _ in res.tried)
    assert res.simulations <= 2 + 8                       # log2(1 / resolution) halvings
    assert "held at every tried limit down to" in res.note


# -- 15. per-input limit shapes ----------------------------------------------------------------------
def _tilt_and_thrust():
    """Two channels: a tilt needing about 0.03, a thrust holding 45 against gravity."""
    eye = np.eye(2)
    plant = cb.linear_plant(np.zeros((2, 2)), eye, eye, D=eye)
    ctrl = cb.state_feedback(np.zeros((2, 2)), eye, eye, K=100.0)
    phi = cb.eps_transform(cb.Corridor([-1.0, -1.0], [1.0, 1.0]))
    return plant, phi, ctrl


@pytest.mark.timeout(120)
def test_15_a_common_scale_of_per_input_shapes():
    plant, phi, ctrl = _tilt_and_thrust()
    args = dict(f=[0.03, -45.0], x0=[0.0, 0.0], resolution=1e-3)
    res = cb.smallest_input_limit(plant, phi, ctrl, 2.0, u_limits=([-1.0, 0.0], [1.0, 60.0]),
                                  **args)
    assert res.quantity == "scale"
    (lo0, lo1), (hi0, hi1) = res.limits
    assert lo1 == 0.0 and lo0 == -hi0 == -res.value               # the shapes, scaled
    assert 44.0 <= hi1 <= 45.5          # the thrust that holds for 2 s (45 holds for ever)
    np.testing.assert_allclose(hi1, 60.0 * res.value, rtol=1e-12)
    # limits a little below the ones found fail: the thrust cannot hold the weight
    tight = cb.closed_loop(plant, phi, ctrl, u_limits=([-0.99 * hi0, 0.0], [0.99 * hi0, 0.99 * hi1]))
    assert not cb.simulate(tight, 2.0, f=args["f"], x0=args["x0"], on_exit="return").inside
    # the default keeps the old symmetric search, |u_i| <= U for every input
    symmetric = cb.smallest_input_limit(plant, phi, ctrl, 2.0, **args)
    assert symmetric.quantity == "U"
    assert symmetric.limits == ((-symmetric.value,) * 2, (symmetric.value,) * 2)
    # the same thrust threshold, but with a tilt limit of 44.6 and a thrust down to -44.6
    np.testing.assert_allclose(symmetric.value, hi1, rtol=2e-3)
    assert hi0 < 1.0 < symmetric.value


@pytest.mark.parametrize("shape, error, message", [
    (([0.5, 0.0], [1.0, 1.0]), ValueError, r"^u_limits must contain 0 in every input's shape "
                                            r"\(lo <= 0 <= hi, lo < hi\): input 0 has \(0\.5, 1\.0\)"),
    (([-1.0, 0.0], [1.0, 0.0]), ValueError, r"input 1 has \(0\.0, 0\.0\)"),
    (([-1.0, 0.0], [1.0, np.inf]), ValueError, r"^u_limits must be finite"),
    (([-1.0, 0.0, 0.0], [1.0, 1.0, 1.0]), ValueError, r"^u_limits must give a number or one value "
                                                      r"per input \(2\) for each side, got 3"),
    ((-1.0,), ValueError, r"^u_limits must be a pair \(lo, hi\)"),
    ((lambda t: -1.0, 1.0), TypeError, r"^u_limits must be numbers or vectors"),
])
def test_15_bad_shapes_are_refused(shape, error, message):
    plant, phi, ctrl = _tilt_and_thrust()
    with pytest.raises(error, match=message):
        cb.smallest_input_limit(plant, phi, ctrl, 2.0, f=[0.03, -45.0], x0=[0.0, 0.0],
                                u_limits=shape)
