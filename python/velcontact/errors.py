"""Exceptions raised by velcontact.

Every exception derives from :class:`VelcontactError`. Bad input raises a
:class:`InvalidInputError`, which is also a :class:`ValueError`; a missing
mesh raises :class:`MeshNotFoundError`, which is also a
:class:`FileNotFoundError`. An argument that asks for more samples or
particles than the cap (2^26) or than the memory available raises
:class:`TooLargeError`, also an :class:`InvalidInputError` and a
:class:`MemoryError`. A missing URDF file raises the builtin
:class:`FileNotFoundError`. A log that cannot be read or used as asked
raises :class:`LogError`; messages of a log that were skipped are reported
with a :class:`SkippedInputWarning`.
"""

from __future__ import annotations

__all__ = [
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


class VelcontactError(Exception):
    """Base class of every velcontact exception."""


class InvalidInputError(VelcontactError, ValueError):
    """An argument is outside what the call accepts."""


class UrdfError(InvalidInputError):
    """A URDF document is malformed or unsupported; the message names the file and element."""


class UnknownNameError(InvalidInputError):
    """A link or joint name the model does not have; the message suggests close names."""


class UnknownLinkError(UnknownNameError):
    """A link name the model does not have."""


class UnknownJointError(UnknownNameError):
    """A joint name the model does not have."""


class ShapeError(InvalidInputError):
    """An array has the wrong shape or length ("expected N, got M")."""


class NonFiniteError(InvalidInputError):
    """An array holds NaN or an infinity; the message gives the first index."""


class MeshNotFoundError(VelcontactError, FileNotFoundError):
    """A collision mesh file could not be found; the message lists every place searched."""


class ConvergenceError(VelcontactError, RuntimeError):
    """An iterative solve (a loop closure) did not converge."""


class TooLargeError(InvalidInputError, MemoryError):
    """An argument asks for more items than the cap or more memory than is available.

    The message names the argument and the bytes.
    """


class LogError(VelcontactError, ValueError):
    """A log cannot be read or used as asked: the message names the file, topic and message."""


class SkippedInputWarning(UserWarning):
    """Some of a log's messages were skipped; the message counts them and gives the first reasons."""
