"""Coordinate changes ``y = Phi(eps, t)`` (2_2): the second half of section 3."""

from .base import Transform
from .conditions import ConditionsReport, check_conditions
from .eps_transform import EpsTransform, eps_transform
from .sigmoids import (
    SIGMOIDS,
    ExponentialSigmoid,
    LogisticSigmoid,
    RationalSigmoid,
    Sigmoid,
    as_sigmoid,
)

__all__ = [
    "Transform",
    "ConditionsReport",
    "check_conditions",
    "EpsTransform",
    "eps_transform",
    "SIGMOIDS",
    "ExponentialSigmoid",
    "LogisticSigmoid",
    "RationalSigmoid",
    "Sigmoid",
    "as_sigmoid",
]
