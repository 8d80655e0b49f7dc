"""Plant, eps-transform and controller composed with ``ct.interconnect``.

:func:`closed_loop` wires the three blocks by signal name
(``y[k]``, ``x[i]``, ``eps[k]``, ``u[i]``) and records what it composed in
``clsys.spec`` (:class:`ClosedLoopSpec`), so that
:func:`ctrlbounds.simulate` can integrate the known blocks as one fused
right-hand side in eps-coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import control as ct

from .._validation import reject_unknown_kwargs
from ..transforms.base import Transform
from .laws import LinearLaw
from .models import PlantModel
from .transform_block import transform_system

__all__ = ["ClosedLoopSpec", "closed_loop"]


@dataclass(frozen=True, eq=False)
class ClosedLoopSpec:
    """What :func:`closed_loop` composed.

    Attributes
    ----------
    model : PlantModel or None
        The plant's matrices (None for a user plant without ``.model``).
    transform : Transform
    law : LinearLaw or None
        The controller's law (None for a user controller).
    plant, controller : IO systems
        The blocks themselves.
    """

    model: Optional[PlantModel]
    transform: Transform
    law: Optional[LinearLaw]
    plant: Any
    controller: Any

    @property
    def fusable(self):
        """True when every block is known, so the fused simulator applies."""
        return self.model is not None and self.law is not None


def _labels(prefix, size):
    return [f"{prefix}[{i}]" for i in range(size)]


def _count(labels, prefix):
    return sum(1 for label in labels if label.startswith(prefix + "["))


def _check_wiring(plant, ctrl, v):
    """Raise ``ValueError`` unless every controller input and plant input ``u[i]`` has a source.

    ``ct.interconnect`` only warns about an unconnected input and then feeds
    it zero; a state feedback on a :func:`~ctrlbounds.sector_plant` (whose
    state is unmeasured) would silently run open loop in x.
    """
    provided = set(plant.output_labels) | set(_labels("eps", v))
    missing = [lab for lab in ctrl.input_labels if lab not in provided]
    if missing:
        hint = (" (the plant does not output its state: a sector_plant's x is unmeasured, "
                "use cb.output_feedback)" if any(lab.startswith("x[") for lab in missing) else "")
        raise ValueError(
            f"the controller {ctrl.name!r} reads {missing}, which neither the plant nor the "
            f"transform provides{hint}; the plant outputs {list(plant.output_labels)}"
        )
    unfed = [lab for lab in plant.input_labels
             if lab.startswith("u[") and lab not in ctrl.output_labels]
    if unfed:
        raise ValueError(
            f"the plant's inputs {unfed} are not outputs of the controller {ctrl.name!r} "
            f"(it outputs {list(ctrl.output_labels)})"
        )


def closed_loop(plant, phi, ctrl, name=None, **kwargs):
    """Closed loop of a plant, the eps-transform and a controller.

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        From :func:`~ctrlbounds.linear_plant` or
        :func:`~ctrlbounds.sector_plant`, or any IO system with inputs
        ``u[i]`` (and ``f[j]``) and outputs ``y[k]`` (and ``x[i]`` if the
        controller reads the state).
    phi : Transform
        The coordinate change (2_2) of the corridor.
    ctrl : IO system
        From :func:`~ctrlbounds.state_feedback`,
        :func:`~ctrlbounds.output_feedback`,
        :func:`~ctrlbounds.relative_degree_feedback`, or any IO system with
        inputs among ``x[i]``, ``y[k]``, ``eps[k]`` and outputs ``u[i]``.
    name : str, optional

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``f[j]``; outputs ``y[k]``, ``u[i]``, ``eps[k]``; attribute
        ``spec`` (:class:`ClosedLoopSpec`).

    Raises
    ------
    ValueError
        If the sizes of the blocks disagree, or a controller input (or a
        plant input ``u[i]``) would be left unconnected.

    Notes
    -----
    The ctrlbounds blocks take no ``params``: their matrices are fixed when
    they are built, so the flat parameter namespace of ``ct.interconnect``
    cannot make two blocks share a value by accident.
    """
    reject_unknown_kwargs("closed_loop", kwargs)
    if not isinstance(phi, Transform):
        raise TypeError(f"phi must be a ctrlbounds Transform, got {type(phi).__name__}")
    v = _count(plant.output_labels, "y")
    if v != phi.v:
        raise ValueError(f"the plant has {v} outputs y but the corridor has {phi.v} channels")
    m = _count(plant.input_labels, "u")
    l_in = _count(plant.input_labels, "f")
    model = getattr(plant, "model", None)
    law = getattr(ctrl, "law", None)
    if model is not None and law is not None:
        law.check_sizes(model.n, model.m, model.v)
    names = [plant.name, ctrl.name, "transform"]
    if len(set(names)) < 3:
        raise ValueError(f"plant, controller and transform need distinct names, got {names}")
    _check_wiring(plant, ctrl, v)
    clsys = ct.interconnect(
        [plant, transform_system(phi, name="transform"), ctrl],
        inplist=_labels("f", l_in), inputs=_labels("f", l_in),
        outlist=_labels("y", v) + _labels("u", m) + _labels("eps", v),
        outputs=_labels("y", v) + _labels("u", m) + _labels("eps", v),
        ignore_outputs=[lab for lab in plant.output_labels
                        if lab.startswith("x[") and lab not in ctrl.input_labels],
        name=name,
    )
    clsys.spec = ClosedLoopSpec(model=model, transform=phi, law=law, plant=plant, controller=ctrl)
    return clsys
