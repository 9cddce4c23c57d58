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
