"""The closed loop's wiring parsed once per structure, and plants that declare their outputs.

``cb.closed_loop`` reuses ``ct.interconnect``'s maps for a structure it has
built before (``ctrlbounds/engine/wiring.py``) and reads a ctrlbounds plant's
output map from the plant instead of probing its function
(``OutputStructure``): both must give what the full construction gives.
"""

import control as ct
import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.engine import wiring

L = np.array([[1.0, 0.5]])


def _plant(a, *, name="plant"):
    return cb.sector_plant([[0.0, 1.0], [a, -2.0]], [[0.0], [1.0]], L, [[0.0], [1.0]],
                           G=[[0.0], [1.0]], nonlinearity=lambda x, t: np.sin(x[:1]), name=name)


PHI = cb.eps_transform(cb.Corridor(9.0, 11.0))   # a corridor far from zero
CTRL = cb.output_feedback([[0.0]], [[-4.0]])


def _fresh(plant):
    """The closed loop with every structure forgotten: ``ct.interconnect`` itself."""
    wiring._maps.clear()
    return cb.closed_loop(plant, PHI, CTRL)


def _user_plant(a, *, name="pump"):
    """A plant written with ct.nlsys (not ctrlbounds'): a damped pendulum-like level loop."""
    return ct.nlsys(lambda t, x, u, p: [x[1], a * np.sin(x[0] - 10.0) - 2.0 * x[1] + u[0] + u[1]],
                    lambda t, x, u, p: [x[0] + 0.5 * x[1]], states=2,
                    inputs=["u[0]", "f[0]"], outputs=["y[0]"], name=name)


@pytest.mark.parametrize("make", [_plant, _user_plant], ids=["sector_plant", "ct.nlsys"])
@pytest.mark.parametrize("a", [-1.0, 0.7])
def test_a_known_structure_gives_the_system_interconnect_gives(make, a, monkeypatch):
    cb.closed_loop(make(-3.0), PHI, CTRL)               # the structure is known now
    calls = []
    real = wiring.ct.interconnect
    monkeypatch.setattr(wiring.ct, "interconnect", lambda *a, **k: calls.append(1) or real(*a, **k))
    reused = cb.closed_loop(make(a), PHI, CTRL)
    assert calls == []                                   # built from the kept maps
    monkeypatch.undo()
    fresh = _fresh(make(a))
    for name in ("connect_map", "input_map", "output_map"):
        np.testing.assert_array_equal(getattr(reused, name), getattr(fresh, name))
    for name in ("input_labels", "output_labels", "state_labels"):
        assert list(getattr(reused, name)) == list(getattr(fresh, name))
    assert reused.syslist[0].params == fresh.syslist[0].params
    T = np.linspace(0.0, 2.0, 201)
    x0 = [10.0, 0.0]
    f = np.sin(3 * T)[None]
    got = ct.input_output_response(reused, T, f, x0)
    want = ct.input_output_response(fresh, T, f, x0)
    np.testing.assert_allclose(got.outputs, want.outputs, rtol=1e-12, atol=1e-12)
    # and the corridor's own simulator: the same verdict and margin
    r1, r2 = (cb.simulate(system, 2.0, f=lambda t: np.sin(3 * t), x0=x0) for system in (reused, fresh))
    assert r1.inside == r2.inside
    np.testing.assert_allclose(r1.min_margin, r2.min_margin, rtol=1e-12)
    assert r1.min_margin > 0


def test_another_structure_is_not_confused_with_a_known_one():
    cb.closed_loop(_plant(-1.0), PHI, CTRL)
    other = cb.closed_loop(_plant(-1.0, name="cart"), PHI, CTRL)     # another block name
    assert [sys.name for sys in other.syslist][0] == "cart"
    np.testing.assert_array_equal(other.connect_map, _fresh(_plant(-1.0, name="cart")).connect_map)


def test_the_memory_is_bounded():
    wiring._maps.clear()
    for k in range(wiring._CAPACITY + 5):
        cb.closed_loop(_plant(-1.0, name=f"p{k}"), PHI, CTRL)
    assert len(wiring._maps) == wiring._CAPACITY


def test_a_plant_declares_its_output_map_and_a_changed_function_is_probed():
    plant = _plant(-1.0)
    assert plant.output_structure.function is plant.outfcn
    np.testing.assert_array_equal(plant.output_structure.matrix, L)
    spec = cb.closed_loop(plant, PHI, CTRL).spec
    np.testing.assert_array_equal(spec.plant_dynamics.C, L)
    assert spec.path == "matrix"
    # the same block whose output function was replaced by a nonlinear one: probed, and found so
    changed = _plant(-1.0)
    changed.outfcn = lambda t, x, u, params: np.array([x[0] + 0.1 * x[1] ** 2])
    spec = cb.closed_loop(changed, PHI, CTRL).spec
    assert spec.plant_dynamics.C is None
    assert spec.model is None


def test_a_user_plant_is_still_probed():
    user = ct.nlsys(lambda t, x, u, p: [x[1], -x[0] + u[0]],
                    lambda t, x, u, p: [x[0] + u[0]], states=2, inputs=["u[0]"],
                    outputs=["y[0]"], name="direct")
    with pytest.raises(ValueError, match="direct feedthrough"):
        cb.closed_loop(user, PHI, CTRL)
