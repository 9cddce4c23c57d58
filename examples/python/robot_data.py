"""Where ``pip install example-robot-data`` puts its robots, for the examples
beside this file (run it to print the folder)."""

from __future__ import annotations

import sys
from pathlib import Path


def example_robot_data() -> Path:
    """The ``robots`` folder that ``pip install example-robot-data`` writes."""
    for entry in sys.path:
        d = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    raise SystemExit("example-robot-data is not installed: pip install example-robot-data")


if __name__ == "__main__":
    print(example_robot_data())
