"""What docs/from_python_control.md says about its loop, checked.

The page includes its code from ``docs/examples/from_python_control.py``;
here the same functions run on 6 s (the leak starts at 4 s, the limited pump
leaves at about 4.83 s).
"""

import importlib.util
import pathlib

import numpy as np
import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "docs" / "examples" / "from_python_control.py"


@pytest.fixture(scope="module")
def page():
    spec = importlib.util.spec_from_file_location("from_python_control", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def rows(page):
    return page.compare(np.linspace(0.0, 6.0, 601))


def test_hand_written_bounds_are_the_corridor(page):
    t = np.linspace(0.0, 6.0, 61)
    np.testing.assert_allclose(page.lower(t), page.corridor.lower(t)[0], rtol=1e-14)
    np.testing.assert_allclose(page.upper(t), page.corridor.upper(t)[0], rtol=1e-14)


def test_both_ways_agree_while_inside(rows):
    row = rows["inside"]
    assert row["ct_inside"] and row["cb_inside"] and row["cb_t_exit"] is None
    np.testing.assert_allclose(row["cb_margin"], row["ct_margin"], rtol=1e-5)
    assert row["max_abs_dy_before_4s"] < 1e-5
    # python-control interpolates the sampled leak over one sample (0.01 s): 0.25 * 0.005 / area
    np.testing.assert_allclose(row["max_abs_dy_after_4s"], 0.25 * 0.005 / 1.5, rtol=0.05)


def test_exit_located_between_the_samples_python_control_sees(page, rows):
    row = rows["leaves"]
    assert not row["cb_inside"] and not row["ct_inside"] and row["ct_margin"] < 0
    t_exit, first_outside = row["cb_t_exit"], row["ct_first_sample_outside"]
    assert first_outside - 0.01 < t_exit <= first_outside
    assert 0 <= row["cb_margin"] < 1e-12          # the stored response ends on the bound


def test_hand_inverse_is_the_transforms_inverse(page):
    phi = page.cb.eps_transform(page.corridor)
    for t, y in [(0.0, 1.7), (2.0, 2.1), (5.0, 1.97)]:
        np.testing.assert_allclose(page.eps_of_y(t, None, [y], None)[0], phi.inverse(y, t)[0], rtol=1e-12)
