"""velcontact: proprioceptive contact localization for robots.

A point ``c`` of a rigid link in sustained contact with a stationary object
has zero velocity along the surface normal ``n``, so the candidate contact
set on the link surface is ``{c : |n(c) . (v + w x c)| < eps}`` for the
link's body twist ``[v; w]``.

Twists are ordered ``[v; w]`` (linear first), poses are ``(4, 4)``
world-from-frame matrices, and all arrays are ``float64``.
"""

from __future__ import annotations

from . import errors, signal, types
from ._velcontact import (
    Candidates,
    Cluster,
    Contact,
    ContactEstimator,
    MomentumObserver,
    ParticleFilter,
    PositionLocalizer,
    RobotModel,
    SpatialLocalizer,
    Surface,
    TorqueLocalizer,
    VelocityLocalizer,
    __version__,
)
from .errors import (
    ConvergenceError,
    InvalidInputError,
    MeshNotFoundError,
    NonFiniteError,
    ShapeError,
    TooLargeError,
    UnknownJointError,
    UnknownLinkError,
    UnknownNameError,
    UrdfError,
    VelcontactError,
)

__all__ = [
    "RobotModel",
    "Surface",
    "VelocityLocalizer",
    "Candidates",
    "Cluster",
    "Contact",
    "ContactEstimator",
    "MomentumObserver",
    "TorqueLocalizer",
    "ParticleFilter",
    "PositionLocalizer",
    "SpatialLocalizer",
    "__version__",
    "errors",
    "signal",
    "types",
    "VelcontactError",
    "InvalidInputError",
    "UrdfError",
    "UnknownNameError",
    "UnknownLinkError",
    "UnknownJointError",
    "ShapeError",
    "NonFiniteError",
    "MeshNotFoundError",
    "ConvergenceError",
    "TooLargeError",
]
