"""velcontact: proprioceptive contact localization for robots.

A point ``c`` of a rigid link in sustained contact with a stationary object
has zero velocity along the surface normal ``n``, so the candidate contact
set on the link surface is ``{c : |n(c) . (v + w x c)| < eps}`` for the
link's body twist ``[v; w]``.

Twists are ordered ``[v; w]`` (linear first), poses are ``(4, 4)``
world-from-frame matrices, and all arrays are ``float64``.
"""

from __future__ import annotations

from . import errors, logs, signal, types
from ._velcontact import (
    Alternative,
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
    LogError,
    MeshNotFoundError,
    NonFiniteError,
    ShapeError,
    SkippedInputWarning,
    TooLargeError,
    UnknownJointError,
    UnknownLinkError,
    UnknownNameError,
    UrdfError,
    VelcontactError,
)
from .logs import localize_log, read_joint_states

__all__ = [
    "RobotModel",
    "Surface",
    "VelocityLocalizer",
    "Candidates",
    "Cluster",
    "Contact",
    "Alternative",
    "ContactEstimator",
    "MomentumObserver",
    "TorqueLocalizer",
    "ParticleFilter",
    "PositionLocalizer",
    "SpatialLocalizer",
    "read_joint_states",
    "localize_log",
    "__version__",
    "errors",
    "logs",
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
    "LogError",
    "SkippedInputWarning",
]
