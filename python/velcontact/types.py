"""Names for the strings and dicts that velcontact's calls take and return,
for annotations: ``Literal`` types for frame, sampling mode, motion status,
motion model and tracker flags, and ``TypedDict`` classes for the dict results.

    from velcontact.types import Frame

    def jacobian_of(model: velcontact.RobotModel, q, frame: Frame = "local"): ...
"""

from __future__ import annotations

from typing import Literal, TypedDict

import numpy as np
import numpy.typing as npt

__all__ = [
    "Collision",
    "Frame",
    "MotionModel",
    "MotionStatus",
    "SamplingMode",
    "SurfaceStats",
    "TorqueEstimate",
    "TrackAlternatives",
    "TrackFlag",
]

_F64 = npt.NDArray[np.float64]

Frame = Literal["local", "world", "local_world_aligned"]
"""Where a Jacobian's twist is expressed: ``"local"`` the link frame (the body
Jacobian of eq. 1, Pinocchio's LOCAL), ``"world"`` the spatial Jacobian (the
body point at the world origin, world axes), ``"local_world_aligned"`` the
link origin's velocity in world axes."""

SamplingMode = Literal["even", "random"]
"""How a surface is sampled: ``"even"`` (systematic by area) or ``"random"``
(seeded, area-weighted)."""

MotionStatus = Literal["ok", "zero_motion", "translation_only"]
"""What kind of motion a twist is, for Algorithm 1."""

MotionModel = Literal["stationary", "moving", "mixture"]
"""How the particle filter's contact moves between steps."""

TrackFlag = Literal["no_contact", "acquired", "tracked", "paused", "held", "ambiguous"]
"""What the contact tracker did at a step."""


class Collision(TypedDict, total=False):
    """One collision element of a link: ``name``, ``origin`` ``(4, 4)`` in the
    link frame, ``type``, and per type ``size`` (box), ``radius`` and
    ``length`` (cylinder, capsule), ``radius`` (sphere), or ``filename`` and
    ``scale`` (mesh)."""

    name: str | None
    origin: _F64
    type: Literal["box", "cylinder", "capsule", "sphere", "mesh"]
    size: _F64
    radius: float
    length: float
    filename: str
    scale: _F64


class SurfaceStats(TypedDict):
    """Build counts of a surface."""

    degenerate_triangles: int
    unobservable: int


class TrackAlternatives(TypedDict):
    """Per step: the estimate's posterior ``(T,)``, the next hypotheses
    ``(T, 3, 3)`` (link frame, NaN past the last) and their posteriors
    ``(T, 3)``."""

    probability: _F64
    alternatives: _F64
    alternative_probability: _F64


class TorqueEstimate(TypedDict, total=False):
    """The torque method's contact: ``status`` (``"underdetermined"`` adds
    ``dofs`` and ``required``), ``point``, ``normal``, ``force``,
    ``residual``, ``planar`` and the face ``ranking`` ``[(index, residual)]``."""

    status: Literal["determined", "underdetermined"]
    dofs: int
    required: int
    point: _F64
    normal: _F64
    force: _F64
    residual: float
    planar: bool
    ranking: list[tuple[int, float]]
