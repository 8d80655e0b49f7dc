"""Tests of issue 19, "One loop, one verdict": the "Done when" list.

- the two reproductions of the issue (a missed exit on the sampled path,
  breakpoints that differ by rounding);
- a family of undamped oscillators leaving between the closed form's check
  points, against the exit time solved from the closed form;
- restarts that differ by 1-4 ulps under every method;
- every path (matrix, functions, limited, noisy, sampled, batch) agreeing case
  by case;
- ``min_margin`` and the peaks against a dense reference;
- ``xi0``, the picklable verdict objects, bounded work for a tiny sampling
  period, and ``largest_sample_period`` with the default solver and Radau.
"""

import pickle
import time
import warnings

import control as ct
import numpy as np
import pytest
from scipy.optimize import brentq

import ctrlbounds as cb
from ctrlbounds.simulation.verdict import Outcome, SolverFailure

#: Tight tolerances, where two integrations are compared to 1e-7 or better.
TIGHT = dict(rtol=1e-10, atol=1e-12)


def zero_gain(name="zero"):
    """A controller ``u = -k eps`` on eps, ``k`` a parameter (default 0)."""
    return ct.nlsys(None, lambda t, x, u, p: [-p["k"] * u[0]], inputs=["eps[0]"],
                    outputs=["u[0]"], params={"k": 0.0}, name=name)


def nudge(x, ulps):
    """`x` moved by `ulps` units in the last place (negative: down)."""
    for _ in range(abs(ulps)):
        x = np.nextafter(x, np.sign(ulps) * np.inf)
    return float(x)


# -- 1. the reproductions of the issue ----------------------------------------------------
H = 0.08  # the issue's sampling period


def issue_oscillator(peak=1.5, offset=0.0):
    """The issue's loop: ``x'' = -w^2 x``, ``y = x' + offset``, period h/8, y(0) = offset + 0.5."""
    w = 2 * np.pi / (H / 8)
    plant = cb.linear_plant([[0, 1, 0], [-w * w, 0, 0], [0, 0, 0]], [[0], [1], [0]],
                            [[0, 1, 1]], D=[[0], [1], [0]])
    phi = cb.eps_transform(cb.Corridor(offset - 1.0, offset + 1.0))
    x0 = [-np.sqrt(peak ** 2 - 0.25) / w, 0.5, offset]
    return plant, phi, x0


def test_issue_missed_exit_on_the_sampled_path():
    """The issue's code: inside=True on 142ea30; the unsampled loop leaves at 6.2053e-4."""
    h = 0.08
    w = 2 * np.pi / (h / 8)
    x10 = -np.sqrt(1.5 ** 2 - 0.25) / w
    plant = cb.linear_plant([[0, 1], [-w * w, 0]], [[0], [1]], [[0, 1]])
    zero = ct.nlsys(None, lambda t, x, u, p: [0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="z")
    phi = cb.eps_transform(cb.Corridor(-1, 1))
    T = np.linspace(0, .8, 81)
    sampled = cb.simulate(cb.closed_loop(plant, phi, cb.sampled(zero, h)), T, x0=[x10, .5],
                          on_exit="return")
    continuous = cb.simulate(cb.closed_loop(plant, phi, zero), T, x0=[x10, .5], on_exit="return")
    assert continuous.inside is False and sampled.inside is False
    assert sampled.path == "sampled" and sampled.exit_channel == 0
    np.testing.assert_allclose(continuous.t_exit, 6.2053e-4, rtol=1e-4)
    np.testing.assert_allclose(sampled.t_exit, continuous.t_exit, rtol=0, atol=1e-9)
    with pytest.raises(cb.CorridorExit):
        cb.simulate(cb.closed_loop(plant, phi, cb.sampled(zero, h)), T, x0=[x10, .5])


@pytest.mark.parametrize("peak, amplitude, offset", [
    (1.5, 0.0, 0.0), (1.01, 0.0, 0.0),          # y reaches 1.5, or only 1.01
    (1.5, 0.3, 0.0),                             # with c sin(2 pi t / (h/8))
    (1.5, 0.0, 1e6), (1.01, 0.3, 1e6),          # at offset 1e6
])
def test_issue_missed_exit_variants_match_the_unsampled_loop(peak, amplitude, offset):
    """The variants of the issue text with a zero controller: sampled = unsampled to 1e-9."""
    plant, phi, x0 = issue_oscillator(peak, offset)
    f = lambda t: amplitude * np.sin(2 * np.pi * t / (H / 8))  # noqa: E731
    T = np.linspace(0, .8, 81)
    runs = [cb.simulate(cb.closed_loop(plant, phi, ctrl), T, x0=x0, f=f, on_exit="return")
            for ctrl in (zero_gain(), cb.sampled(zero_gain(), H))]
    assert [r.inside for r in runs] == [False, False]
    assert runs[1].path == "sampled"
    assert runs[0].t_exit < H / 8  # before the closed form's first check point
    np.testing.assert_allclose(runs[1].t_exit, runs[0].t_exit, rtol=0, atol=1e-9)
    assert runs[1].exit_channel == runs[0].exit_channel == 0


@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_issue_missed_exit_with_a_nonzero_gain(offset):
    """With ``u = -0.5 eps`` held the sampled loop leaves too, inside the first hold interval."""
    plant, phi, x0 = issue_oscillator(1.5, offset)
    resp = cb.simulate(cb.closed_loop(plant, phi, cb.sampled(zero_gain(), H)),
                       np.linspace(0, .8, 81), x0=x0, params={"k": 0.5}, on_exit="return")
    assert resp.inside is False and 0 < resp.t_exit < H / 8


def rounding_loop(ctrl_wrap=None, kink=0.3):
    """The issue's second reproduction: kink at `kink`, step declared at ``3 * 0.1``."""
    plant = ct.nlsys(lambda t, x, u, p: [-x[0] + u[0] + u[1]], lambda t, x, u, p: [x[0]],
                     states=1, inputs=["u[0]", "f[0]"], outputs=["y[0]"], name="plant")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-5 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")
    tube = cb.reference_corridor(([0, kink, 2.0], [1.0, 1.2, 1.2]), 0.5)
    ctrl = ctrl if ctrl_wrap is None else ctrl_wrap(ctrl)
    return cb.closed_loop(plant, cb.eps_transform(tube), ctrl)


def step_at(t_step):
    return cb.FunctionSignal(lambda t: 0.1 if t >= t_step else 0.0, breakpoints=[t_step])


NOISE = cb.band_limited_white_noise(1e-4, 0.1, 1.0, seed=0)


@pytest.mark.parametrize("case", ["plain", "noise", "sampled kink 0.3", "sampled kink 0.7"])
def test_issue_rounded_breakpoints_do_not_crash_lsoda(case):
    """``3*0.1`` (step, samples) against the kink at 0.3: LSODA's "Unexpected istate" on 142ea30.

    The run where the breakpoint is exactly the kink is the reference.
    """
    kw, wrap, kink = {}, None, 0.3
    if case == "noise":
        kw = dict(measurement_noise=NOISE)
    if case.startswith("sampled"):
        wrap, kink = (lambda c: cb.sampled(c, 0.1)), float(case.split()[-1])
    T = np.linspace(0.0, 1.0, 101)
    resp = cb.simulate(rounding_loop(wrap, kink), T, x0=[1.0], f=step_at(3 * 0.1), **kw)
    exact = cb.simulate(rounding_loop(wrap, kink), T, x0=[1.0], f=step_at(0.3), **kw)
    assert resp.inside
    assert resp.path == ("sampled" if wrap else "functions")
    np.testing.assert_allclose(resp.outputs["y[0]"], exact.outputs["y[0]"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(resp.min_margin, exact.min_margin, rtol=0, atol=1e-6)


# -- 2. a family of oscillators leaving between check points ---------------------------------
def oscillator_exit(w, x0, b, L, offset, t_max):
    """First ``t > 0`` with ``|L x| = 1`` for ``x1' = x2, x2' = -w^2 x1 + b`` (y = L x + offset).

    Closed form ``x1 = b/w^2 + (x1(0) - b/w^2) cos wt + x2(0)/w sin wt``; the
    root bracketed on a fine grid, then brentq to 1e-16.
    """
    c = x0[0] - b / w ** 2

    def y(t):
        x1 = b / w ** 2 + c * np.cos(w * t) + x0[1] / w * np.sin(w * t)
        x2 = -w * c * np.sin(w * t) + x0[1] * np.cos(w * t)
        return L[0] * x1 + L[1] * x2

    t = np.linspace(0.0, t_max, 20001)
    out = np.abs(y(t)) >= 1.0
    i = int(np.argmax(out))
    assert out[i] and i > 0
    bound = np.sign(y(t[i]))
    return brentq(lambda s: y(s) - bound, t[i - 1], t[i], xtol=1e-16, rtol=1e-15)


def oscillator_loop(divisor, output, kind, offset):
    """``x'' = -w^2 x + u``, period ``h / divisor``, ``y = x'`` or ``x``, plus a constant state."""
    w = 2 * np.pi / (H / divisor)
    L = [0.0, 1.0] if output == "velocity" else [1.0, 0.0]
    if kind == "matrix":
        plant = cb.linear_plant([[0, 1, 0], [-w * w, 0, 0], [0, 0, 0]], [[0], [1], [0]],
                                [L + [1.0]])
    else:
        plant = ct.nlsys(
            lambda t, x, u, p: [x[1], -p["w2"] * x[0] + u[0], 0.0],
            lambda t, x, u, p: [p["l0"] * x[0] + p["l1"] * x[1] + x[2]], states=3,
            inputs=["u[0]"], outputs=["y[0]"], params={"w2": w * w, "l0": L[0], "l1": L[1]},
            name="oscillator")
    # y(0) = 0.5 rising, amplitude 1.5 about the offset
    rise = np.sqrt(1.5 ** 2 - 0.25)
    x0 = [-rise / w, 0.5] if output == "velocity" else [0.5, rise * w]
    return plant, w, L, np.array(x0)


@pytest.mark.parametrize("kind", ["matrix", "functions"])
@pytest.mark.parametrize("output", ["velocity", "position"])
@pytest.mark.parametrize("gain", [0.0, 2.0])
@pytest.mark.parametrize("offset", [0.0, 1e3, 1e6])
@pytest.mark.parametrize("divisor", [3, 5, 8, 11, 16])
def test_oscillators_leave_between_check_points(divisor, offset, gain, output, kind):
    """Periods h/3 .. h/16, exit inside the first hold interval: t_exit = closed form to 1e-8.

    On 142ea30 the matrix path reported these inside, or an exit one sample late.
    """
    plant, w, L, x0 = oscillator_loop(divisor, output, kind, offset)
    phi = cb.eps_transform(cb.Corridor(offset - 1.0, offset + 1.0))
    clsys = cb.closed_loop(plant, phi, cb.sampled(zero_gain(), H))
    eps0 = float(phi.inverse(np.array([offset + 0.5]), 0.0)[0])
    t_ref = oscillator_exit(w, x0, -gain * eps0, L, offset, H)
    assert t_ref < H
    resp = cb.simulate(clsys, np.linspace(0, 0.8, 81), x0=np.append(x0, offset),
                       params={"k": gain}, on_exit="return")
    assert resp.path == "sampled"
    assert resp.inside is False and resp.exit_channel == 0
    np.testing.assert_allclose(resp.t_exit, t_ref, rtol=0, atol=1e-8)


# -- 3. restarts that differ by 1-4 ulps under every method ----------------------------------
METHODS = ["LSODA", "RK45", "RK23", "DOP853", "Radau", "BDF"]


def ulp_loop(kink, t_step, sampled):
    """The rounding loop with its kink and step moved; sampled at 0.1 (sample 3 at 3*0.1)."""
    clsys = rounding_loop((lambda c: cb.sampled(c, 0.1)) if sampled else None, kink)
    return clsys, step_at(t_step)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("sampled", [False, True])
def test_restarts_a_few_ulps_apart_under_every_method(method, sampled):
    """Kink, step and sample instant 1-4 ulps apart: no failure, the run of exact coincidence."""
    T = np.linspace(0.0, 1.0, 11)
    clsys, f = ulp_loop(0.3, 0.3, sampled)
    exact = cb.simulate(clsys, T, x0=[1.0], f=f, method=method)
    for dk, ds in [(1, -1), (2, 3), (-4, 4)]:
        clsys, f = ulp_loop(nudge(0.3, dk), nudge(0.3, ds), sampled)
        resp = cb.simulate(clsys, T, x0=[1.0], f=f, method=method)
        assert resp.inside
        np.testing.assert_allclose(resp.outputs["y[0]"], exact.outputs["y[0]"], rtol=0, atol=1e-6)
        np.testing.assert_allclose(resp.min_margin, exact.min_margin, rtol=0, atol=1e-6)


def test_merged_restarts_give_no_solver_warning():
    clsys, f = ulp_loop(nudge(0.3, 2), nudge(0.3, 3), sampled=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resp = cb.simulate(clsys, np.linspace(0.0, 1.0, 11), x0=[1.0], f=f)
    assert resp.inside


# -- 4. every path agrees case by case --------------------------------------------------------
#: (a, k, x0): a stays inside, b leaves on channel 1 (k1 < 0 drives eps1 up).
LOOPS = {"inside": ([-1.0, 0.5], [1.0, 2.0], [0.2, 0.3]),
         "leaving": ([-1.0, 0.5], [1.0, -1.0], [0.2, 0.3])}
PHI2 = cb.eps_transform(cb.Corridor([-1.0, -0.5], [1.0, 1.5]))
T4 = np.linspace(0.0, 3.0, 61)


def forcing(t):
    return np.sin(3 * t)


def matrix_blocks(a, k):
    """Theorem 2's feedback on a decoupled plant, from ctrlbounds' blocks."""
    A, B, L, D = np.diag(a), np.eye(2), np.eye(2), np.array([[1.0], [0.5]])
    return cb.linear_plant(A, B, L, D), cb.state_feedback(A, B, L, np.diag(k))


def function_blocks(a, k):
    """The same plant and law ``u = -(L B)^-1 (L A x + K eps)`` as user ``ct.nlsys``."""
    params = {"a0": a[0], "a1": a[1], "k0": k[0], "k1": k[1]}
    plant = ct.nlsys(
        lambda t, x, u, p: [p["a0"] * x[0] + u[0] + u[2], p["a1"] * x[1] + u[1] + 0.5 * u[2]],
        lambda t, x, u, p: [x[0], x[1]], states=2, inputs=["u[0]", "u[1]", "f[0]"],
        outputs=["y[0]", "y[1]"], params=params, name="plant")
    ctrl = ct.nlsys(
        None, lambda t, x, u, p: [-(p["a0"] * u[2] + p["k0"] * u[0]),
                                  -(p["a1"] * u[3] + p["k1"] * u[1])],
        inputs=["eps[0]", "eps[1]", "y[0]", "y[1]"], outputs=["u[0]", "u[1]"], params=params,
        name="ctrl")
    return plant, ctrl


def run_variant(variant, a, k, x0):
    kw, closed = dict(TIGHT), {}
    blocks = function_blocks(a, k) if variant == "functions" else matrix_blocks(a, k)
    if variant == "limited":
        closed = dict(u_limits=(-1e6, 1e6))
    if variant == "noisy":
        kw["measurement_noise"] = cb.PiecewiseConstant([0.0], np.zeros((2, 1)))
    clsys = cb.closed_loop(blocks[0], PHI2, blocks[1], **closed)
    return cb.simulate(clsys, T4, x0=x0, f=forcing, on_exit="return", **kw)


@pytest.mark.parametrize("loop", sorted(LOOPS))
@pytest.mark.parametrize("variant", ["functions", "limited", "noisy"])
def test_paths_agree_with_the_matrix_path(variant, loop):
    a, k, x0 = LOOPS[loop]
    ref = run_variant("matrix", a, k, x0)
    resp = run_variant(variant, a, k, x0)
    assert ref.path == "matrix" and resp.path == "functions"
    assert resp.inside == ref.inside == (loop == "inside")
    np.testing.assert_array_equal(resp.t[:-1], ref.t[:-1])  # the last is the exit time, if any
    np.testing.assert_allclose(resp.outputs["y[0]"], ref.outputs["y[0]"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(resp.outputs["y[1]"], ref.outputs["y[1]"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(resp.min_margin, ref.min_margin, rtol=0, atol=1e-7)
    assert resp.exit_channel == ref.exit_channel == (None if loop == "inside" else 1)
    if loop == "leaving":
        np.testing.assert_allclose(resp.t_exit, ref.t_exit, rtol=0, atol=1e-7)
    else:
        np.testing.assert_allclose(resp.max_abs_u, ref.max_abs_u, rtol=0, atol=1e-7)
        np.testing.assert_allclose(resp.max_abs_eps, ref.max_abs_eps, rtol=0, atol=1e-7)


@pytest.mark.parametrize("f", [None, cb.PiecewiseConstant([0.0, 1.0, 2.0], [0.2, -0.3, 0.1])])
def test_sampled_closed_form_agrees_with_sampled_functions(f):
    """Sampled at 0.05: the closed form of the matrix path = the stepper of the functions path."""
    a, k, x0 = LOOPS["inside"]
    runs = [cb.simulate(cb.closed_loop(p, PHI2, cb.sampled(c, 0.05)), T4, x0=x0, f=f, **TIGHT)
            for p, c in (matrix_blocks(a, k), function_blocks(a, k))]
    for name in ("y[0]", "y[1]", "u[0]", "u[1]"):
        np.testing.assert_allclose(runs[0].outputs[name], runs[1].outputs[name], rtol=0,
                                   atol=1e-7)
    np.testing.assert_allclose(runs[0].min_margin, runs[1].min_margin, rtol=0, atol=1e-7)


def sweep_one(loop):
    a, k, x0 = LOOPS[loop]
    plant, ctrl = matrix_blocks(a, k)
    return cb.sweep(lambda p: (cb.closed_loop(plant, PHI2, ctrl), x0), {"z": [0.0]},
                    T4, f=forcing, n=1, sampler="grid", progress=False, **TIGHT).to_pandas()


@pytest.mark.parametrize("loop", sorted(LOOPS))
def test_sweep_agrees_with_simulate(loop):
    """``cb.sweep`` over a one-point space: the verdict of ``cb.simulate``."""
    a, k, x0 = LOOPS[loop]
    ref = run_variant("matrix", a, k, x0)
    row = sweep_one(loop).iloc[0]
    assert bool(row["inside"]) == ref.inside
    np.testing.assert_allclose(row["min_margin"], ref.min_margin, rtol=0, atol=1e-7)
    assert row["exit_channel"] == (-1 if ref.exit_channel is None else ref.exit_channel)
    if loop == "leaving":
        np.testing.assert_allclose(row["t_exit"], ref.t_exit, rtol=0, atol=1e-7)
    else:
        assert row["path"] == "batch"


@pytest.mark.xfail(strict=True, reason=(
    "the batch Radau does not reach the exit threshold of a leaving case: it fails with "
    "'Required step size is less than spacing between numbers at t=1.179443157' just past "
    "the exit (1.1794431564), so every leaving case is re-run by cb.simulate (path 'simulate')"))
def test_sweep_decides_a_leaving_case_on_the_batch_path():
    assert sweep_one("leaving").iloc[0]["path"] == "batch"


def test_a_leaving_run_gives_no_solver_warning():
    a, k, x0 = LOOPS["leaving"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resp = run_variant("matrix", a, k, x0)
    assert resp.inside is False


# -- 5. min_margin and the peaks against a dense reference -------------------------------------
def duffing_loop():
    """A forced Duffing oscillator under ``u = -2 tanh(eps)``, corridor (-0.3, 1.7)."""
    plant = ct.nlsys(
        lambda t, x, u, p: [x[1], -0.2 * x[1] - x[0] - x[0] ** 3 + u[0] + u[1]],
        lambda t, x, u, p: [x[0]], states=2, inputs=["u[0]", "f[0]"], outputs=["y[0]"],
        name="duffing")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-2.0 * np.tanh(u[0])], inputs=["eps[0]"],
                    outputs=["u[0]"], name="tanh")
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-0.3, 1.7)), ctrl)


def duffing_force(t):
    return 1.5 * np.cos(1.3 * t)


def assert_extrema_match(coarse, dense_margin, dense_u, dense_eps):
    """Coarse extrema at least as extreme as the dense grid's (to 1e-9) and within 1e-7."""
    assert coarse.min_margin <= dense_margin + 1e-9
    np.testing.assert_allclose(coarse.min_margin, dense_margin, rtol=0, atol=1e-7)
    assert coarse.max_abs_u >= dense_u - 1e-9
    np.testing.assert_allclose(coarse.max_abs_u, dense_u, rtol=0, atol=1e-7)
    assert coarse.max_abs_eps >= dense_eps - 1e-9
    np.testing.assert_allclose(coarse.max_abs_eps, dense_eps, rtol=0, atol=1e-7)


def test_min_margin_of_a_forced_duffing_loop_against_a_dense_grid():
    """21 output times, against 40001 (on 142ea30: 0.0930 against 0.0924, the samples' minimum)."""
    clsys = duffing_loop()
    coarse = cb.simulate(clsys, np.linspace(0, 10, 21), x0=[0.7, 0.0], f=duffing_force, **TIGHT)
    dense = cb.simulate(clsys, np.linspace(0, 10, 40001), x0=[0.7, 0.0], f=duffing_force,
                        **TIGHT)
    assert coarse.inside and dense.inside
    assert np.min(coarse.margin) > coarse.min_margin + 1e-4  # the minimum is between samples
    assert_extrema_match(coarse, np.min(dense.margin), np.max(np.abs(dense.outputs["u[0]"])),
                         np.max(np.abs(dense.outputs["eps[0]"])))


A5, B5, D5, L5 = [[0, 1], [1, 2]], [[0], [1]], [[1], [1]], [[1, 2]]
PHI5 = cb.eps_transform(cb.Corridor(-0.4, 1.6))


def example5(p=None):
    plant = cb.linear_plant(A5, B5, L5, D5)
    return cb.closed_loop(plant, PHI5, cb.state_feedback(A5, B5, L5, K=1.0)), [0.2, 0.1]


def test_simulate_extrema_of_a_matrix_loop_against_a_dense_grid():
    clsys, x0 = example5()
    f = lambda t: np.sin(3 * t)  # noqa: E731
    coarse = cb.simulate(clsys, np.linspace(0, 5, 21), x0=x0, f=f, **TIGHT)
    dense = cb.simulate(clsys, np.linspace(0, 5, 40001), x0=x0, f=f, **TIGHT)
    assert np.min(coarse.margin) > coarse.min_margin + 1e-4
    assert_extrema_match(coarse, np.min(dense.margin), np.max(np.abs(dense.outputs["u[0]"])),
                         np.max(np.abs(dense.outputs["eps[0]"])))


def test_sweep_extrema_of_a_matrix_loop_against_a_dense_grid():
    clsys, x0 = example5()
    f = lambda t: np.sin(3 * t)  # noqa: E731
    row = cb.sweep(example5, {"z": [0.0]}, np.linspace(0, 5, 21), f=f, n=1, sampler="grid",
                   progress=False, **TIGHT).to_pandas().iloc[0]
    assert row["path"] == "batch"
    dense = cb.simulate(clsys, np.linspace(0, 5, 40001), x0=x0, f=f, **TIGHT)
    np.testing.assert_allclose(row["min_margin"], np.min(dense.margin), rtol=0, atol=1e-7)
    np.testing.assert_allclose(row["max_abs_u"], np.max(np.abs(dense.outputs["u[0]"])), rtol=0,
                               atol=1e-7)
    np.testing.assert_allclose(row["max_abs_eps"], np.max(np.abs(dense.outputs["eps[0]"])),
                               rtol=0, atol=1e-7)


@pytest.mark.parametrize("periods", [4, 2])
def test_sampled_closed_form_min_margin_between_knots(periods):
    """``y = 0.5 sin(w t + 0.3)`` under a held zero input: min_margin is 0.5 exactly."""
    h = 0.1
    w = 2 * np.pi / (periods * h)
    plant = cb.linear_plant([[0, 1], [-w * w, 0]], [[0], [1]], [[1, 0]])
    clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1, 1)),
                           cb.sampled(zero_gain(), h))
    resp = cb.simulate(clsys, np.linspace(0, 2, 21), x0=[0.5 * np.sin(0.3), 0.5 * w * np.cos(0.3)],
                       **TIGHT)
    assert resp.path == "sampled" and np.min(resp.margin) > 0.52
    assert resp.min_margin <= 0.5 + 1e-9
    np.testing.assert_allclose(resp.min_margin, 0.5, rtol=0, atol=1e-7)


def test_closed_form_does_not_miss_a_bound_moving_between_knots():
    h = 0.08
    q = h / 8
    corridor = cb.Corridor(lambda t: -1 + 1.5 * np.sin(np.pi * t / q) ** 2, 1.0,
                           dlower=lambda t: 1.5 * np.pi / q * np.sin(2 * np.pi * t / q),
                           check_times=np.linspace(0.0, 0.8, 8001) + q / 7)
    phi = cb.eps_transform(corridor)
    plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]])
    T = np.linspace(0, 0.8, 81)
    continuous = cb.simulate(cb.closed_loop(plant, phi, zero_gain()), T, x0=[0.0],
                             on_exit="return")
    np.testing.assert_allclose(continuous.t_exit, q * np.arcsin(np.sqrt(2 / 3)) / np.pi,
                               rtol=0, atol=1e-8)
    sampled = cb.simulate(cb.closed_loop(plant, phi, cb.sampled(zero_gain(), h)), T, x0=[0.0],
                          on_exit="return")
    assert sampled.inside is False
    np.testing.assert_allclose(sampled.t_exit, continuous.t_exit, rtol=0, atol=1e-9)


# -- 6. xi0: a PI controller started at trim ---------------------------------------------------
def pi_loop():
    """``x' = -x + 0.01 u``; trim y = 1 needs u = 100, which ``-2 eps`` alone cannot give."""
    plant = cb.linear_plant([[-1.0]], [[0.01]], [[1.0]])
    pi = ct.ss([[0.0]], [[-1.0]], [[5.0]], [[-2.0]], inputs=["eps[0]"], outputs=["u[0]"],
               name="pi")  # u = 5 xi - 2 eps, xi' = -eps
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(0.98, 1.02)), pi)


def test_xi0_starts_a_pi_controller_at_trim():
    clsys = pi_loop()
    T = np.linspace(0.0, 2.0, 201)
    at_trim = cb.simulate(clsys, T, x0=[1.0], xi0=[20.0], on_exit="return")
    assert at_trim.inside
    np.testing.assert_allclose(at_trim.outputs["y[0]"], 1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(at_trim.states[-1], 20.0, rtol=0, atol=1e-9)
    from_zero = cb.simulate(clsys, T, x0=[1.0], on_exit="return")
    assert from_zero.inside is False and from_zero.t_exit < 0.1
    whole = cb.simulate(clsys, T, x0=[1.0, 20.0], on_exit="return")  # x0 of plant and controller
    np.testing.assert_allclose(whole.outputs["y[0]"], at_trim.outputs["y[0]"], rtol=0, atol=0)


@pytest.mark.parametrize("xi0", [[], [1.0, 2.0]])
def test_xi0_of_the_wrong_size(xi0):
    with pytest.raises(ValueError, match="^xi0 must have 1 entries"):
        cb.simulate(pi_loop(), 1.0, x0=[1.0], xi0=xi0)


# -- 7. the verdict's objects survive pickling (sweeps over processes) -------------------------
def test_solver_failure_and_outcome_pickle_round_trip():
    failure = SolverFailure(0.3, 0.41, "Unexpected istate in LSODA")
    again = pickle.loads(pickle.dumps(failure))
    assert type(again) is SolverFailure and isinstance(again, RuntimeError)
    assert (again.t, again.relative_margin) == (0.3, 0.41)
    assert again.reason == "Unexpected istate in LSODA"
    assert str(again) == str(failure)
    outcome = Outcome(False, 1e-14, 3.0, 32.2, 0.62, 1, 2.5)
    assert pickle.loads(pickle.dumps(outcome)) == outcome
    inside = Outcome(True, 0.1, 1.0, 2.0, float("nan"), -1)
    back = pickle.loads(pickle.dumps(inside))
    assert np.isnan(back.t_exit) and np.isnan(back.max_abs_x) and back.exit_channel == -1


# -- 8. bounded work for a tiny sampling period ------------------------------------------------
@pytest.mark.parametrize("kind", ["matrix", "functions"])
def test_tiny_sampling_period_is_refused_quickly(kind):
    if kind == "matrix":
        plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])
    else:
        plant = ct.nlsys(lambda t, x, u, p: [-x[0] + u[0]], lambda t, x, u, p: [x[0]], states=1,
                         inputs=["u[0]"], outputs=["y[0]"], name="plant")
    clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1, 1)),
                           cb.sampled(zero_gain(), 1e-9))
    started = time.perf_counter()
    with pytest.raises(ValueError, match=r"h=1e-09 .*max_steps=500000"):
        cb.simulate(clsys, 1.0, x0=[0.0])
    assert time.perf_counter() - started < 2.0


# -- 9. largest_sample_period: the default solver and Radau agree ------------------------------
@pytest.mark.timeout(60)
def test_largest_sample_period_default_solver_and_radau_agree():
    """Kink at 0.3, step declared at 3*0.1: on 142ea30 LSODA gave nan after 443 s, Radau 0.045."""
    plant = ct.nlsys(lambda t, x, u, p: [-x[0] + u[0] + u[1]], lambda t, x, u, p: [x[0]],
                     states=1, inputs=["u[0]", "f[0]"], outputs=["y[0]"], name="plant")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-5 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")
    phi = cb.eps_transform(cb.reference_corridor(([0, 0.3, 2.0], [1.0, 1.6, 1.6]), 0.25))
    step = cb.FunctionSignal(lambda t: 0.5 if t >= 0.3 else 0.0, breakpoints=[3 * 0.1])
    T = np.linspace(0.0, 0.6, 61)
    found = [cb.largest_sample_period(plant, phi, ctrl, T, f=step, x0=[1.0], resolution=0.05,
                                      h_start=0.04, method=method)
             for method in (None, "Radau")]
    assert np.isfinite(found[0].value) and "solver failure" not in found[0].note
    assert found[0].value == found[1].value and found[0].bracket == found[1].bracket
    assert 0.04 <= found[0].value < 0.08


def test_sweep_extrema_with_a_stepping_disturbance():
    clsys, x0 = example5()
    f = cb.PiecewiseConstant([0.0, 0.6, 1.1, 2.2], [0.0, 2.0, -1.0, 0.5])
    T = np.linspace(0, 3, 6)
    row = cb.sweep(example5, {"z": [0.0]}, T, f=f, n=1, sampler="grid", progress=False,
                   **TIGHT).to_pandas().iloc[0]
    coarse = cb.simulate(clsys, T, x0=x0, f=f, **TIGHT)
    assert row["path"] == "batch"
    np.testing.assert_allclose(row["min_margin"], coarse.min_margin, rtol=0, atol=1e-7)
    np.testing.assert_allclose(row["max_abs_u"], coarse.max_abs_u, rtol=0, atol=1e-7)
