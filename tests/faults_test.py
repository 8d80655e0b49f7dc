"""The fault suite: every probe of the adversarial review (issue 11) as a test.

Each probe once missed an exit, hung, crashed deep inside numpy or returned
a silent wrong answer; each test bounds its time and asserts the exact
outcome now (exit times to 1e-8 where they are known in closed form).
The sweep's interrupt and Dask probes live in ``sweep_faults_test.py``.
"""

import warnings

import control as ct
import numpy as np
import pytest

import ctrlbounds as cb

SIGMOIDS = ["logistic", "rational", "exponential"]
TIGHT = dict(rtol=1e-10, atol=1e-12)


def drift_loop(lower, width, sigmoid="logistic", gain=0.0):
    """``x' = f - gain * eps`` (f = 1: a unit drift) on ``(lower, lower + width)``."""
    plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]])
    phi = cb.eps_transform(cb.Corridor(lower, lower + width), sigmoid)
    return cb.closed_loop(plant, phi, cb.state_feedback([[0.0]], [[1.0]], [[1.0]], K=gain))


def user_drift_loop(lower, width, sigmoid="logistic"):
    """The same drift as a user ct.nlsys plant and controller (the functions path)."""
    plant = ct.nlsys(lambda t, x, u, p: [u[0] + u[1]], lambda t, x, u, p: [x[0]], states=1,
                     inputs=["u[0]", "f[0]"], outputs=["y[0]"], name="plant")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [0.0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(lower, lower + width), sigmoid), ctrl)


# -- exits away from zero ---------------------------------------------------------------------
@pytest.mark.timeout(60)
@pytest.mark.parametrize("sigmoid", SIGMOIDS)
@pytest.mark.parametrize("offset", [0.0, 128.0, 1e3, 1e6])
@pytest.mark.parametrize("build", [drift_loop, user_drift_loop], ids=["matrix", "functions"])
def test_drift_exits_at_half_a_width(build, offset, sigmoid):
    clsys = build(offset, 1.0, sigmoid)
    with pytest.raises(cb.CorridorExit) as info:
        cb.simulate(clsys, 2.0, x0=[offset + 0.5], f=1.0, **TIGHT)
    np.testing.assert_allclose(info.value.t, 0.5, rtol=0, atol=1e-8)
    resp = info.value.response
    assert resp.min_margin >= 0 and np.all(np.isfinite(resp.outputs))


@pytest.mark.timeout(120)
@pytest.mark.parametrize("method", ["Radau", "RK45"])
@pytest.mark.parametrize("offset", [1e3, 1e6])
def test_sweep_finds_the_drift_exit_away_from_zero(offset, method):
    def build(p):
        return drift_loop(offset, 1.0, p["sigmoid"]), [offset + 0.5]

    result = cb.sweep(build, {"sigmoid": SIGMOIDS}, 2.0, sampler="grid", progress=False,
                      f=1.0, method=method, **TIGHT)
    assert list(result.status) == ["exited"] * 3
    np.testing.assert_allclose(result.t_exit, 0.5, rtol=0, atol=1e-8)


@pytest.mark.timeout(60)
def test_tiny_gain_far_from_zero_ends():
    """A gain of 5e-10 cannot hold the drift: the run ends with the exit, it does not hang."""
    clsys = drift_loop(1e3, 1.0, gain=5e-10)
    resp = cb.simulate(clsys, 2.0, x0=[1e3 + 0.5], f=1.0, on_exit="return", **TIGHT)
    np.testing.assert_allclose(resp.t_exit, 0.5, rtol=0, atol=1e-8)


# -- hangs -----------------------------------------------------------------------------------
@pytest.mark.timeout(30)
def test_a_horizon_the_solvers_cannot_step_is_refused():
    clsys = drift_loop(-1.0, 2.0, gain=1.0)
    with pytest.raises(ValueError, match=r"^the time span 1e-300 .* is too short"):
        cb.simulate(clsys, 1e-300, x0=[0.0])


@pytest.mark.timeout(30)
def test_max_steps_bounds_the_work():
    clsys = drift_loop(-1.0, 2.0, gain=1.0)
    with pytest.raises(RuntimeError, match=r"reached max_steps=20 steps at t="):
        cb.simulate(clsys, 100.0, x0=[0.0], f=lambda t: np.sin(50 * t), max_steps=20)


@pytest.mark.timeout(30)
def test_a_disturbance_that_becomes_infinite_is_named():
    clsys = drift_loop(-1.0, 2.0, gain=1.0)
    with pytest.raises(ValueError, match=r"^f returned the non-finite value f\[0\]=inf at t=[234]"):
        cb.simulate(clsys, 4.0, x0=[0.0], f=lambda t: np.where(np.asarray(t) > 2, np.inf, 0.0))


# -- the corridor along the whole run -----------------------------------------------------------
@pytest.mark.timeout(30)
def test_a_corridor_that_closes_after_its_check_times_is_refused():
    corridor = cb.Corridor(lambda t: 0.05 * t - 1.0, 2.0)  # lower crosses upper at t = 60
    clsys = cb.closed_loop(cb.linear_plant([[-1.0]], [[1.0]], [[1.0]]), cb.eps_transform(corridor),
                           cb.state_feedback([[-1.0]], [[1.0]], [[1.0]], K=1.0))
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at "
                                         r"t=60\.0 \(lower=2\.0, upper=2\.0\)"):
        cb.simulate(clsys, np.linspace(0.0, 80.0, 801), x0=[0.5])


@pytest.mark.timeout(30)
def test_a_corridor_that_closes_between_output_times_is_refused():
    """Lower crosses upper only inside (1.0, 1.1): the squeezed output is not taken for an exit."""
    corridor = cb.Corridor(lambda t: 1.1 - 400 * (np.asarray(t) - 1.05) ** 2, 1.0,
                       dlower=lambda t: -800 * (np.asarray(t) - 1.05), check_times=[0.0])
    clsys = cb.closed_loop(cb.linear_plant([[-1.0]], [[1.0]], [[1.0]]), cb.eps_transform(corridor),
                           cb.state_feedback([[-1.0]], [[1.0]], [[1.0]], K=50.0))
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at t=1\.0"):
        cb.simulate(clsys, np.linspace(0.0, 2.0, 21), x0=[0.8])


# -- disturbances ----------------------------------------------------------------------------
@pytest.mark.timeout(30)
def test_an_undeclared_jump_warns():
    clsys = drift_loop(-1.0, 2.0, gain=5.0)
    with pytest.warns(cb.DisturbanceJumpWarning,
                      match=r"^the disturbance changed by 2 between two solver steps"):
        cb.simulate(clsys, 3.0, x0=[0.0], f=lambda t: np.where(np.asarray(t) < 1.3, -1.0, 1.0))


@pytest.mark.timeout(30)
def test_a_smooth_disturbance_does_not_warn():
    clsys = drift_loop(-1.0, 2.0, gain=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cb.simulate(clsys, 10.0, x0=[0.0], f=lambda t: np.sin(3 * np.asarray(t)))


@pytest.mark.timeout(30)
@pytest.mark.parametrize(
    "f, error, match",
    [
        (lambda t: np.ones((2, np.size(t))), ValueError, r"shape"),
        (lambda t: 1j * np.ones(np.shape(t)), TypeError, r"complex"),
        (lambda t: np.nan * np.ones(np.shape(t)), ValueError, r"non-finite.*t=0"),
    ],
    ids=["wrong-shape", "complex", "nan"],
)
def test_bad_disturbances_are_refused_with_a_clear_message(f, error, match):
    clsys = drift_loop(-1.0, 2.0, gain=1.0)
    with pytest.raises(error, match=match) as info:
        cb.simulate(clsys, 1.0, x0=[0.0], f=f)
    assert "numpy" not in info.traceback[-1].path.as_posix()  # not deep inside numpy


@pytest.mark.timeout(30)
def test_a_non_vectorized_disturbance_runs_pointwise():
    """``if t > 1`` cannot take an array of times: it is evaluated pointwise, not refused."""
    clsys = drift_loop(-1.0, 2.0, gain=1.0)
    step = cb.FunctionSignal(lambda t: 0.5 if t > 1 else 0.0, breakpoints=[1.0])
    resp = cb.simulate(clsys, np.linspace(0, 3, 31), x0=[0.0], f=step, **TIGHT)
    np.testing.assert_array_equal(resp.inputs[0], np.where(resp.time > 1, 0.5, 0.0))
    assert resp.inside


@pytest.mark.timeout(30)
def test_a_declared_short_pulse_is_integrated_exactly():
    """A 3 ms pulse between 10 ms output samples: x' = f moves x by exactly its area."""
    clsys = drift_loop(-1.0, 2.0, gain=0.0)
    pulse = cb.FunctionSignal(lambda t: np.where((np.asarray(t) >= 1.001) & (np.asarray(t) < 1.004), 100.0, 0.0),
                              breakpoints=[1.001, 1.004])
    resp = cb.simulate(clsys, np.linspace(0, 2, 201), x0=[0.0], f=pulse, **TIGHT)
    np.testing.assert_allclose(resp.signal("y")[0, -1], 0.3, atol=1e-9)


@pytest.mark.parametrize("times", [[], [np.nan], [[0.0, 1.0]]], ids=["empty", "nan", "2-D"])
def test_check_times_that_check_nothing_are_refused(times):
    with pytest.raises(ValueError, match=r"check_times"):
        cb.Corridor(-1.0, 1.0, check_times=times)


def test_an_unresolvable_corridor_is_refused():
    with pytest.raises(ValueError, match=r"resolv"):
        cb.Corridor(1e9, 1e9 + 1e-7)


@pytest.mark.timeout(60)
def test_a_nonlinear_output_that_returns_nan_is_named():
    plant = ct.nlsys(lambda t, x, u, p: [1.0 + u[0]],
                     lambda t, x, u, p: [np.sqrt(0.5 - x[0]) if x[0] <= 0.5 else np.nan], states=1,
                     inputs=["u[0]"], outputs=["y[0]"], name="logplant")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [0.0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")
    clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-10.0, 10.0)), ctrl)
    with np.errstate(all="ignore"):
        with pytest.raises(cb.BlockError, match=r"^the output function of the plant 'logplant' "
                                                r"returned a non-finite value"):
            cb.simulate(clsys, 2.0, x0=[0.0])
