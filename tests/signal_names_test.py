"""python-control's signal names in cb.closed_loop, and the closed loop as a subclass."""

import control as ct
import numpy as np
import pytest

import ctrlbounds as cb

PHI = cb.eps_transform(cb.Corridor(990.0, 1010.0))


def motor():
    """A DC motor's speed loop written with the engineer's names (rpm, volts, load torque)."""
    return ct.nlsys(lambda t, x, u, p: [-2.0 * (x[0] - 0.0) + 40.0 * u[0] - u[1]],
                    lambda t, x, u, p: [x[0]], states=1, inputs=["V", "load"],
                    outputs=["speed"], name="motor")


def pi_speed():
    """PI on eps and the measured speed; output named as the plant's input."""
    return ct.nlsys(lambda t, x, u, p: [u[0]], lambda t, x, u, p: [0.5 * x[0] - 2.0 * u[0]],
                    states=1, inputs=["eps[0]"], outputs=["V"], name="pi")


def standard_motor():
    return ct.nlsys(motor().updfcn, motor().outfcn, states=1, inputs=["u[0]", "f[0]"],
                    outputs=["y[0]"], name="motor")


def standard_pi():
    return ct.nlsys(pi_speed().updfcn, pi_speed().outfcn, states=1, inputs=["eps[0]"],
                    outputs=["u[0]"], name="pi")


def test_named_signals_run_as_the_standard_names():
    named = cb.closed_loop(motor(), PHI, pi_speed(), inputs=["V"], disturbances=["load"],
                           outputs=["speed"])
    plain = cb.closed_loop(standard_motor(), PHI, standard_pi())
    T = np.linspace(0.0, 2.0, 201)
    a = cb.simulate(named, T, x0=[1000.0], xi0=[100.0], f=5.0)
    b = cb.simulate(plain, T, x0=[1000.0], xi0=[100.0], f=5.0)
    assert a.inside and b.inside
    np.testing.assert_array_equal(a.outputs, b.outputs)
    assert named.output_labels == plain.output_labels


def test_the_closed_loop_is_an_interconnected_system_carrying_its_spec():
    clsys = cb.closed_loop(motor(), PHI, pi_speed(), inputs=["V"], disturbances=["load"],
                           outputs=["speed"])
    assert isinstance(clsys, cb.engine.ClosedLoop) and isinstance(clsys, ct.InterconnectedSystem)
    assert clsys.spec.transform is PHI
    # python-control runs it as it is (its own solver, the transform block in the loop)
    T = np.linspace(0.0, 0.5, 51)
    ours = cb.simulate(clsys, T, x0=[1000.0, 100.0], f=5.0, rtol=1e-10, atol=1e-12)
    theirs = ct.input_output_response(clsys, T, 5.0, [1000.0, 100.0],
                                      solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    np.testing.assert_allclose(theirs.outputs[0], ours.signal("y")[0], rtol=0, atol=1e-6)


@pytest.mark.parametrize("kwargs, match", [
    ({"inputs": ["volts"]}, r"^the plant 'motor' has no signal\(s\) \['volts'\]; its inputs are "
                            r"\['V', 'load'\] and its outputs \['speed'\]$"),
    ({"outputs": ["rpm"], "inputs": ["V"], "disturbances": ["load"]},
     r"^the plant 'motor' has no signal\(s\) \['rpm'\]"),
    ({"inputs": ["V", "V"]}, r"^inputs must be distinct signal names"),
])
def test_unknown_signal_names_list_the_plants_signals(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cb.closed_loop(motor(), PHI, pi_speed(), **kwargs)


def test_xi0_starts_the_controller_at_trim():
    # at 1000 rpm and no load the motor needs V = 50, the PI's output 0.5 xi at eps = 0: xi0 = 100
    clsys = cb.closed_loop(standard_motor(), PHI, standard_pi())
    trim = cb.simulate(clsys, 1.0, x0=[1000.0], xi0=[100.0], f=0.0)
    np.testing.assert_allclose(trim.signal("y")[0], 1000.0, atol=1e-9)
    np.testing.assert_allclose(trim.signal("u")[0], 50.0, atol=1e-9)
    cold = cb.simulate(clsys, 1.0, x0=[1000.0], f=0.0, on_exit="return")  # xi = 0: V = 0
    assert np.max(np.abs(cold.signal("y")[0] - 1000.0)) > 1.0  # the bump of a cold start
    with pytest.raises(ValueError, match=r"^xi0 must have 1 entries \(the controller 'pi' has 1 "
                                         r"states\), got 2$"):
        cb.simulate(clsys, 1.0, x0=[1000.0], xi0=[0.0, 0.0])
