"""The sweep's checkpoint knows its disturbance (issue 20, item 4)."""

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
