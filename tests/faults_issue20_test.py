"""Issue 20 items on the lead's files: the checkpoint knows its disturbance (4), the corridor
along the run (3), bounded sampled runs (8), NaN from a sampled controller (9)."""

import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.sweeps.checkpoint import disturbance_digest

PHI = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")


def build(p):
    plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]], D=[[1.0]])
    return cb.closed_loop(plant, PHI, cb.state_feedback([[p["a"]]], [[1.0]], [[1.0]], 2.0)), [0.5]


def test_a_checkpoint_resumed_with_another_disturbance_is_refused(tmp_path):
    first = cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=4, progress=False, checkpoint=tmp_path,
                     f=lambda t: 0.1 * np.sin(t))
    again = cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=4, progress=False, checkpoint=tmp_path,
                     f=lambda t: 0.1 * np.sin(t))   # the same values: resumed
    np.testing.assert_array_equal(first.min_margin, again.min_margin)
    with pytest.raises(ValueError, match=r"belongs to another sweep \(the disturbance f \(its "
                                         r"values on the output times\) differ\)"):
        cb.sweep(build, {"a": (-1.0, 1.0)}, 2.0, n=4, progress=False, checkpoint=tmp_path,
                 f=lambda t: 0.5 * np.sin(t))


@pytest.mark.parametrize("f, same", [(None, None), (0.3, 0.3), (cb.PiecewiseConstant([0.0, 1.0], [1.0, 2.0]),
                                                                 lambda t: 1.0 if t < 1.0 else 2.0)])
def test_the_digest_is_the_values_on_the_grid(f, same):
    T = np.linspace(0.0, 2.0, 21)
    assert disturbance_digest(f, T) == disturbance_digest(same, T)
    assert disturbance_digest(f, T) != disturbance_digest(lambda t: 7.0, T)


# -- issue 20, items 3, 8 and 9: the corridor along the run, bounded samples, NaN controllers ----
def _integrator_loop(corridor, ctrl=None):
    plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]])
    ctrl = ctrl if ctrl is not None else cb.state_feedback([[0.0]], [[1.0]], [[1.0]], 1.0)
    return cb.closed_loop(plant, cb.eps_transform(corridor), ctrl)


@pytest.mark.parametrize("sampled", [False, True])
def test_a_corridor_closing_between_output_times_is_refused(sampled):
    lower = cb.FunctionBound(lambda t: np.where((t > 1.05) & (t < 1.1), 2.0, -1.0 + 0 * t))
    corridor = cb.Corridor(lower, 1.0, check_times=np.linspace(0, 0.5, 51))
    ctrl = cb.state_feedback([[0.0]], [[1.0]], [[1.0]], 1.0)
    clsys = _integrator_loop(corridor, cb.sampled(ctrl, 0.02) if sampled else ctrl)
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at "
                                         r"t=1\.0[5-9]\d*"):
        cb.simulate(clsys, np.linspace(0, 2, 21), x0=[0.0])


def test_a_tiny_sampling_period_is_refused_at_once():
    import control as ct
    ctrl = ct.ss([], [], [], [[-1.0]], inputs=["eps[0]"], outputs=["u[0]"])
    clsys = cb.closed_loop(cb.linear_plant([[0.0]], [[1.0]], [[1.0]]),
                           cb.eps_transform(cb.Corridor(-1.0, 1.0)), cb.sampled(ctrl, 1e-12))
    with pytest.raises(ValueError, match=r"^the sampling period h=1e-12 gives 1e\+12 samples .*"
                                         r"more than max_steps=500000"):
        cb.simulate(clsys, 1.0, x0=[0.2])


def test_a_nan_from_a_sampled_controller_names_the_block():
    import control as ct
    bad = ct.nlsys(None, lambda t, x, u, p: [-u[0] if t < 0.5 else np.nan], inputs=["eps[0]"],
                   outputs=["u[0]"], name="bad")
    clsys = cb.closed_loop(cb.linear_plant([[0.0]], [[1.0]], [[1.0]]),
                           cb.eps_transform(cb.Corridor(-1.0, 1.0)), cb.sampled(bad, 0.1))
    with pytest.raises(cb.BlockError, match=r"^the output u of the controller 'bad' returned a "
                                            r"non-finite value \[nan\] at t=0\.5"):
        cb.simulate(clsys, 2.0, x0=[0.2])


@pytest.mark.parametrize("breakpoints, match", [
    ([0.3, 0.3], r"^breakpoints must be distinct: 0\.3 is given twice"),
    ([0.3, 3 * 0.1], r"^breakpoints must be distinct: 0\.3 and 0\.30000000000000004 are the "
                     r"same restart"),
])
def test_breakpoints_given_twice_are_refused(breakpoints, match):
    """Issue 19's bad input: a breakpoint given twice (or twice up to rounding)."""
    with pytest.raises(ValueError, match=match):
        cb.FunctionSignal(lambda t: 0.0 * t, breakpoints=breakpoints)
