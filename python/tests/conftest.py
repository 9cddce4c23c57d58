"""Shared fixtures: paths to real URDFs installed by PyPI packages."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "tests" / "fixtures"
EXAMPLES = REPO / "examples"


def example_robot_data_dir() -> Path:
    """The ``robots`` folder that the ``example-robot-data`` wheel installs."""
    for entry in sys.path:
        d = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    raise RuntimeError("example-robot-data is not installed: pip install -e '.[test]'")


@pytest.fixture(scope="session")
def erd() -> Path:
    return example_robot_data_dir()


@pytest.fixture(scope="session")
def panda(erd: Path):  # -> tuple[Path, velcontact.RobotModel]
    """example-robot-data's Panda: its URDF and the model loaded from it."""
    import velcontact as vc

    urdf = erd / "panda_description" / "urdf" / "panda.urdf"
    return urdf, vc.RobotModel.from_urdf(urdf)
