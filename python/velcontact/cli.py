"""The ``velcontact`` command, run in process from Python.

``pip install velcontact`` installs a ``velcontact`` console script that
calls :func:`main`: the same Rust command as the binary that cargo builds
(``velcontact localize``, ``info``, ``demo``, ``inspect``), with the same
arguments, outputs and exit codes, and no cargo needed; and ``velcontact
fleet``, many logs on Ray (:mod:`velcontact.fleet`); and the scene
benchmark's ``velcontact scenes``, ``score`` and ``benchmark``
(:mod:`velcontact.scenes.cli`).
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Sequence

from . import _velcontact

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command with ``argv`` (default: ``sys.argv[1:]``) and returns
    its exit code (0 done, 1 error, 2 bad arguments, 3 done with input
    skipped). Ctrl-C stops it as it stops the binary: the command removes
    its temporary output files on the way out. For use from a script or a
    terminal; in a notebook, call the Python API instead."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["fleet"]:
        # Ray runs in Python: `velcontact fleet` is velcontact.fleet.
        from . import fleet

        return fleet.main(args[1:])
    if args[:1] in (["scenes"], ["score"], ["benchmark"]):
        # The scene benchmark runs in Python (PyBullet, the scorer).
        from .scenes import cli as scenes_cli

        run = {"scenes": scenes_cli.scenes_main, "score": scenes_cli.score_main, "benchmark": scenes_cli.benchmark_main}
        return run[args[0]](args[1:])
    # Python's own SIGINT handler only runs between bytecodes, never while
    # the command holds the thread: give the signal back its default action
    # (the command installs its own handler where it writes files).
    if hasattr(signal, "SIGINT") and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.stdout.flush()
    sys.stderr.flush()
    return int(_velcontact.run_cli(["velcontact", *args]))


if __name__ == "__main__":
    sys.exit(main())
