"""The same corridor loop with python-control alone and with ctrlbounds.

Shown on ``docs/from_python_control.md`` (included from here, so the page's
code is the code that runs); ``tests/from_python_control_test.py`` checks
what the page says.  ``python docs/examples/from_python_control.py`` prints
the comparison and the timing quoted on the page.

The user's plant is a tank whose level ``h`` (m) must follow a set-point of
2 m inside a funnel that narrows from +-0.5 m to +-0.05 m; the pump's inflow
``u`` (m^3/s) and a drain disturbance ``f`` enter the Torricelli balance
``A h' = u + f - a sqrt(2 g h)``.
"""

import time

import control as ct
import numpy as np

import ctrlbounds as cb

# --- the user's loop: plant, corridor, controller ---------------------------------------
# [loop]
P = {"area": 1.5, "a": 0.05, "g": 9.81}
Q_EQ = P["a"] * np.sqrt(2 * P["g"] * 2.0)             # inflow that holds h = 2 m


def tank_update(t, x, u, p):
    h = max(x[0], 0.0)
    return [(u[0] + u[1] - p["a"] * np.sqrt(2 * p["g"] * h)) / p["area"]]


tank = ct.nlsys(tank_update, lambda t, x, u, p: [x[0]], states=1, params=P,
                inputs=["u[0]", "f[0]"], outputs=["y[0]"], name="tank")
corridor = cb.reference_corridor(2.0, cb.funnel(0.5, 0.05, 0.8))   # 2 -+ psi(t), psi of (2_9)
lower = lambda t: 2.0 - ((0.5 - 0.05) * np.exp(-0.8 * t) + 0.05)   # the same, by hand
upper = lambda t: 2.0 + ((0.5 - 0.05) * np.exp(-0.8 * t) + 0.05)


def make_controller(k=0.4, u_max=np.inf):
    """The user's controller on eps: ``u = sat(Q_EQ - k eps)``, pump limited to [0, u_max]."""
    return ct.nlsys(None, lambda t, x, u, p: [np.clip(Q_EQ - k * u[0], 0.0, u_max)],
                    inputs=["eps[0]"], outputs=["u[0]"], name="ctrl")


def drain(t):
    """The disturbance: a ripple and, from t = 4 s, a leak of 0.25 m^3/s."""
    return 0.02 * np.sin(2 * t) - 0.25 * (np.asarray(t) >= 4.0)
# [/loop]


# --- python-control alone ----------------------------------------------------------------
# [python-control]
def eps_of_y(t, x, u, p):
    """eps = ln((y - lower) / (upper - y)), the logistic transform's inverse, by hand.

    Saturated outside the corridor: python-control evaluates the static blocks
    first with all inputs zero (y = 0 here), and a NaN there stops the run
    ("algebraic loop detected").
    """
    width = upper(t) - lower(t)
    above, below = (u[0] - lower(t)) / width, (upper(t) - u[0]) / width
    return [np.log(max(above, 1e-300)) - np.log(max(below, 1e-300))]


def with_python_control(ctrl, T, h0):
    inverse = ct.nlsys(None, eps_of_y, inputs=["y[0]"], outputs=["eps[0]"], name="inverse")
    loop = ct.interconnect([tank, inverse, ctrl], inplist=["f[0]"],
                           outlist=["y[0]", "eps[0]", "u[0]"], name="loop")
    resp = ct.input_output_response(loop, T, drain(T), [h0], solve_ivp_method="LSODA",
                                    solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10})
    y = resp.outputs[0]
    margin = np.minimum(y - lower(T), upper(T) - y)     # on the output samples only
    return resp, bool(np.all(margin > 0)), float(np.min(margin))
# [/python-control]


# --- ctrlbounds ----------------------------------------------------------------------------
# [ctrlbounds]
def with_ctrlbounds(ctrl, T, h0):
    clsys = cb.closed_loop(tank, cb.eps_transform(corridor), ctrl)   # the transform is built in
    f = cb.FunctionSignal(drain, breakpoints=[4.0])                  # the leak's jump, declared
    return cb.simulate(clsys, T, x0=[h0], f=f, on_exit="return", rtol=1e-8, atol=1e-10)
# [/ctrlbounds]


def timing(T, h0=1.8, repeats=5):
    """Median wall times (s) of both ways on the loop that stays inside."""
    ctrl = make_controller()
    times = {"python-control": [], "ctrlbounds": []}
    for _ in range(repeats):
        for name, run in (("python-control", with_python_control), ("ctrlbounds", with_ctrlbounds)):
            start = time.perf_counter()
            run(ctrl, T, h0)
            times[name].append(time.perf_counter() - start)
    return {name: float(np.median(t)) for name, t in times.items()}


def compare(T, h0=1.8):
    """Both ways on the loop that stays inside and on one that leaves (a pump limited to 0.45)."""
    rows = {}
    for case, ctrl in (("inside", make_controller()), ("leaves", make_controller(u_max=0.45))):
        ct_resp, ct_inside, ct_margin = with_python_control(ctrl, T, h0)
        resp = with_ctrlbounds(ctrl, T, h0)
        outside = np.flatnonzero(np.minimum(ct_resp.outputs[0] - lower(T), upper(T) - ct_resp.outputs[0]) <= 0)
        common = T <= (resp.t_exit if resp.t_exit is not None else T[-1])
        rows[case] = {
            "ct_inside": ct_inside, "ct_margin": ct_margin,
            "ct_first_sample_outside": float(T[outside[0]]) if outside.size else None,
            "cb_inside": resp.inside, "cb_margin": resp.min_margin, "cb_t_exit": resp.t_exit,
            "max_abs_dy_before_4s": _max_dy(ct_resp, resp, T < 4.0),
            "max_abs_dy_after_4s": _max_dy(ct_resp, resp, T >= 4.0),
        }
    return rows


def _max_dy(ct_resp, resp, where):
    """Largest difference of the two outputs at the common samples in `where` (before an exit)."""
    n = resp.time.size
    where = where[:n]
    return float(np.max(np.abs(ct_resp.outputs[0][:n][where] - resp.signal("y")[0][where])))


def main():
    T = np.linspace(0.0, 10.0, 1001)
    for case, row in compare(T).items():
        print(case, row)
    times = timing(T)
    print(f"timing (median of 5): {times}, ratio {times['python-control'] / times['ctrlbounds']:.1f}")


if __name__ == "__main__":
    main()
