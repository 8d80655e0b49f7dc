"""Plant, eps-transform and controller composed into one closed loop.

:func:`closed_loop` wires the three blocks by signal name (``y[k]``,
``eps[k]``, ``u[i]``, and any other output of the plant that the
controller reads, such as ``x[i]``) with ``ct.interconnect``, and records
what it composed in ``clsys.spec`` (:class:`ClosedLoopSpec`): the blocks as
the engine calls them (:mod:`.systems`), read and checked once here, so that
:func:`ctrlbounds.simulate` and :func:`ctrlbounds.sweep` integrate the loop
in eps-coordinates (:mod:`.loop`) without ``ct.input_output_response``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import control as ct

from ..blocks.laws import LinearLaw
from ..blocks.models import PlantModel
from ..blocks.transform_block import transform_system
from ..transforms.base import Transform
from .loop import EpsLoop, FusedLoop
from .systems import ControllerDynamics, PlantDynamics, controller_dynamics, plant_dynamics

__all__ = ["ClosedLoopSpec", "closed_loop"]


@dataclass(frozen=True, eq=False)
class ClosedLoopSpec:
    """What :func:`closed_loop` composed.

    Attributes
    ----------
    transform : Transform
    plant, controller : IO systems
        The blocks as given.
    plant_dynamics : PlantDynamics
    controller_dynamics : ControllerDynamics
    output : None, "nonlinear" or ndarray
        The plant's output declaration given to :func:`closed_loop`.
    """

    transform: Transform
    plant: Any
    controller: Any
    plant_dynamics: PlantDynamics
    controller_dynamics: ControllerDynamics
    output: Any = None

    @property
    def model(self) -> Optional[PlantModel]:
        """The plant's matrices, or None for a plant known only by its functions."""
        return self.plant_dynamics.model

    @property
    def law(self) -> Optional[LinearLaw]:
        """The controller's matrices, or None for a controller known only by its functions."""
        return self.controller_dynamics.law

    @property
    def fusable(self):
        """True when plant and controller are matrices (the fast and batched paths apply)."""
        return self.model is not None and self.law is not None

    @property
    def path(self):
        """``"matrix"`` (ctrlbounds' or linear blocks) or ``"functions"`` (user functions called)."""
        return "matrix" if self.fusable else "functions"

    def loop(self, params=None):
        """The right-hand side builder: a :class:`~ctrlbounds.engine.loop.FusedLoop` or an :class:`~ctrlbounds.engine.loop.EpsLoop`.

        With `params` (python-control's parameters, over the blocks' own),
        the blocks are read again with them and the functions path is used.
        """
        if params:
            plant = plant_dynamics(self.plant, params=params, output=self.output)
            ctrl = controller_dynamics(self.controller, plant, params=params)
            return EpsLoop(plant, self.transform, ctrl)
        if self.fusable:
            return FusedLoop(self)
        return EpsLoop(self.plant_dynamics, self.transform, self.controller_dynamics)


def _labels(prefix, size):
    return [f"{prefix}[{i}]" for i in range(size)]


def closed_loop(plant, phi, ctrl, *, name=None, output=None):
    """Closed loop of a plant, the eps-transform and a controller.

    Parameters
    ----------
    plant : IO system
        From :func:`~ctrlbounds.linear_plant` or
        :func:`~ctrlbounds.sector_plant`, or the user's own: ``ct.nlsys``,
        ``ct.ss``, ``ct.tf`` or an interconnected system, with inputs
        ``u[i]`` (and ``f[j]``), outputs ``y[k]`` (the constrained outputs)
        and any other outputs the controller reads.  ``y`` must not depend
        on ``u`` directly (relative degree at least one).
    phi : Transform
        The coordinate change (2_2) of the corridor.
    ctrl : IO system
        From :func:`~ctrlbounds.state_feedback`,
        :func:`~ctrlbounds.output_feedback`,
        :func:`~ctrlbounds.relative_degree_feedback`, or the user's own
        (``ct.nlsys``, ``ct.ss``, ``ct.tf``; static or dynamic, nonlinear
        and time-varying allowed) with inputs among ``eps[k]``, ``y[k]``
        and the plant's other outputs, and outputs ``u[i]``.
    name : str, optional
    output : None, "nonlinear" or (v, n) array_like, optional
        The plant's output map: detected when None (linear ``y = C x`` is
        integrated in exact eps-coordinates; otherwise in ``(x, eps)``
        with the drift reported), forced ``"nonlinear"``, or declared
        ``y = C x`` (checked).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``f[j]``; outputs ``y[k]``, ``u[i]``, ``eps[k]``; attribute
        ``spec`` (:class:`~ctrlbounds.engine.ClosedLoopSpec`).

    Raises
    ------
    ValueError
        If the sizes of the blocks disagree, a controller input or a plant
        input ``u[i]`` has no source, or the plant has direct feedthrough
        from ``u`` to ``y``.
    TypeError
        If `phi` is not a Transform or a block is not an IO system.

    Examples
    --------
    A pendulum written by the user, kept inside a corridor around a
    reference by a controller on eps:

    >>> import numpy as np, control as ct, ctrlbounds as cb
    >>> pendulum = ct.nlsys(lambda t, x, u, p: [x[1], -np.sin(x[0]) + u[0]],
    ...                     lambda t, x, u, p: [x[0] + x[1]], states=2,
    ...                     inputs=["u[0]"], outputs=["y[0]"], name="pendulum")
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> ctrl = ct.nlsys(None, lambda t, x, u, p: [-3 * u[0]], inputs=["eps[0]"],
    ...                 outputs=["u[0]"], name="ctrl")
    >>> clsys = cb.closed_loop(pendulum, phi, ctrl)
    >>> clsys.spec.plant_dynamics.C          # y = x0 + x1 was found linear
    array([[1., 1.]])
    """
    if not isinstance(phi, Transform):
        raise TypeError(f"phi must be a ctrlbounds Transform, got {type(phi).__name__}")
    plant_dyn = plant_dynamics(plant, output=output)
    if plant_dyn.v != phi.v:
        raise ValueError(f"the plant has {plant_dyn.v} outputs y but the corridor has {phi.v} channels")
    model, law = plant_dyn.model, getattr(ctrl, "law", None)
    if model is not None and law is not None:
        law.check_sizes(model.n, model.m, model.v)
    ctrl_dyn = controller_dynamics(ctrl, plant_dyn)
    plant_sys, ctrl_sys = plant_dyn.system, ctrl_dyn.system
    names = [plant_sys.name, ctrl_sys.name, "transform"]
    if len(set(names)) < 3:
        raise ValueError(f"plant, controller and transform need distinct names, got {names}")
    v, m, l_in = plant_dyn.v, plant_dyn.m, plant_dyn.l
    read = set(ctrl_sys.input_labels)
    clsys = ct.interconnect(
        [plant_sys, transform_system(phi, name="transform"), ctrl_sys],
        inplist=_labels("f", l_in), inputs=_labels("f", l_in),
        outlist=_labels("y", v) + _labels("u", m) + _labels("eps", v),
        outputs=_labels("y", v) + _labels("u", m) + _labels("eps", v),
        ignore_outputs=[lab for lab in plant_sys.output_labels
                        if not lab.startswith("y[") and lab not in read],
        name=name,
    )
    clsys.spec = ClosedLoopSpec(transform=phi, plant=plant_sys, controller=ctrl_sys,
                                plant_dynamics=plant_dyn, controller_dynamics=ctrl_dyn,
                                output=output)
    return clsys
