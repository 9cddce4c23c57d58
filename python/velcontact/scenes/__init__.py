"""Contact scenes with truth for any robot, and a scorer.

:func:`generate` writes scenes for a URDF (presses, slides, taps, a
pusher that moves with the link, starts in contact, two contacts, free
motion) under sensor and model-error conditions, simulated in PyBullet,
as ROS 2 MCAP logs with the truth on topics of their own and as ``.npz``.
:func:`score` rates any estimate (``ContactEstimator.run``'s dict, the
command's CSV or Parquet, a table) against a scene's truth; ``python -m
velcontact.scenes.table`` runs the benchmark table. Needs ``pybullet``,
``scipy`` and ``mcap-ros2-support`` to generate (``pip install
'.[scenes]'`` from a checkout); scoring needs numpy alone."""

from __future__ import annotations

from typing import Any

from .files import load
from .score import score
from .spec import CONDITIONS, KINDS, SHAPES, Condition, ModelError, Scene

__all__ = ["generate", "load", "score", "Scene", "Condition", "ModelError", "CONDITIONS", "KINDS", "SHAPES"]


def generate(*args: Any, **kwargs: Any) -> Any:
    """See :func:`velcontact.scenes.generator.generate` (imported on first use:
    it needs PyBullet)."""
    from .generator import generate as _generate

    return _generate(*args, **kwargs)
