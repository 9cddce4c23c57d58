"""`python -m repro [--trials N]`: the whole reproduction, the five-bar study
(`repro.study`) then the experiments (`repro.experiments`)."""

from __future__ import annotations

import sys

from . import experiments, study


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    return study.main(argv) or experiments.main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
