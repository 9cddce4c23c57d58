"""Robot logs from Python, through the command's own Rust pipeline.

:func:`read_joint_states` gives a log's joint states as numpy arrays;
:func:`localize_log` runs ``velcontact localize`` on one log in process (no
subprocess, the GIL released) and returns its rows as a ``pyarrow.Table``
with the CSV's columns, or record batch by record batch for big logs.

Logs are what ``velcontact localize`` reads: MCAP files, rosbag2 folders,
``.db3`` files. Skipped messages are never dropped silently: they come back
in the summary and as a :class:`~velcontact.errors.SkippedInputWarning`.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from . import _velcontact
from .errors import SkippedInputWarning

__all__ = ["read_joint_states", "localize_log", "LogBatches", "localize_options"]

#: ``localize_log``'s options: the command's flags, in snake case, with the
#: kind of value each takes.
_OPTIONS: dict[str, str] = {
    "joint_topic": "str",
    "contact_topic": "str",
    "base_odom_topic": "str",
    "base_pose_topic": "str",
    "base_twist_topic": "str",
    "floating_base": "flag",
    "windows": "windows",
    "method": "str",
    "filter": "str",
    "detect": "str",
    "spacing": "float",
    "eps": "float",
    "sampled": "flag",
    "config": "path",
    "package_dirs": "paths",
}


def _warn_skipped(path: Any, skipped: Sequence[str]) -> None:
    if skipped:
        shown = "; ".join(skipped[:3]) + (f"; and {len(skipped) - 3} more" if len(skipped) > 3 else "")
        warnings.warn(f"{os.fspath(path)}: {len(skipped)} skipped: {shown}", SkippedInputWarning, stacklevel=3)


def read_joint_states(
    path: str | os.PathLike[str],
    *,
    topic: str = "/joint_states",
    joint_names: Sequence[str] | None = None,
    model: _velcontact.RobotModel | None = None,
) -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray, np.ndarray]:
    """The ``sensor_msgs/msg/JointState`` messages on ``topic`` of a log.

    Returns ``(t, names, Q, QD, TAU)``: header stamps in seconds ``(T,)``,
    the joints of the columns, and positions, velocities and efforts
    ``(T, len(names))``, with NaN rows where a message carries no velocity
    or effort. The columns are ``joint_names``, or with ``model`` the
    model's movable joints in ``q`` order (``model.joint_names``: mimic
    joints left out, their efforts folded into their leaders', as the
    command does), ready for ``ContactEstimator.run``; by default the first
    message's, in its order. Steps are in stamp order; a repeated stamp, a
    message whose arrays do not match its names, with non-finite values or
    without one of the columns' joints is skipped, with a
    :class:`~velcontact.errors.SkippedInputWarning`; a log whose every
    message is skipped raises :class:`~velcontact.errors.LogError` with
    the reasons.
    """
    names = None if joint_names is None else [str(n) for n in joint_names]
    t, cols, q, qd, tau, skipped = _velcontact.read_joint_states(os.fspath(path), topic, names, model)
    _warn_skipped(path, skipped)
    return t, cols, q, qd, tau


def localize_options(options: dict[str, Any]) -> list[str]:
    """The command's flags for ``localize_log``'s keyword ``options``.

    Raises ``TypeError`` for a name the command has no flag for."""
    argv: list[str] = []
    for key, value in options.items():
        kind = _OPTIONS.get(key)
        if kind is None:
            raise TypeError(f"localize_log: unknown option {key!r}; expected one of {sorted(_OPTIONS)}")
        if value is None:
            continue
        flag = "--" + key.replace("_", "-")
        if kind == "flag":
            if value:
                argv.append(flag)
        elif kind == "windows":
            for w in value:
                start, end = w
                argv += ["--window", f"{float(start)!r}:{float(end)!r}"]
        elif kind == "paths":
            for p in [value] if isinstance(value, (str, os.PathLike)) else value:
                argv += ["--package-dir", os.fspath(p)]
        elif kind == "path":
            argv += [flag, os.fspath(value)]
        elif kind == "float":
            argv += [flag, repr(float(value))]
        else:
            argv += [flag, str(value)]
    return argv


def _pyarrow() -> Any:
    try:
        import pyarrow as pa
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError(
            "localize_log returns pyarrow tables: pip install pyarrow (or, from the velcontact checkout, "
            "pip install '.[arrow]')"
        ) from e
    return pa


def _schema(pa: Any, columns: Sequence[tuple[str, str]], summary: dict[str, Any] | None = None) -> Any:
    types = {
        "int64": pa.int64(),
        "float64": pa.float64(),
        "seconds": pa.float64(),
        "bool": pa.bool_(),
        "string": pa.string(),
    }
    fields = [pa.field(name, types[kind], nullable=kind == "float64") for name, kind in columns]
    meta = None if summary is None else {b"velcontact.summary": json.dumps(summary).encode()}
    return pa.schema(fields, metadata=meta)


def _batch(pa: Any, schema: Any, columns: Sequence[tuple[str, str]], data: dict[str, Any]) -> Any:
    arrays = []
    for name, kind in columns:
        v = data[name]
        if kind == "string":
            idx, dictionary = v
            d = pa.DictionaryArray.from_arrays(pa.array(idx.astype(np.int32)), pa.array(dictionary, pa.string()))
            arrays.append(d.dictionary_decode())
        elif kind == "float64":
            # NaN (no value) becomes null, as in the Parquet output.
            arrays.append(pa.array(v, type=pa.float64(), from_pandas=True))
        else:
            arrays.append(pa.array(v))
    return pa.RecordBatch.from_arrays(arrays, schema=schema)


def _progress(progress: Any, run: Any) -> Callable[[], None] | None:
    """A function that reports the run's progress, or None."""
    if progress is False:
        return None
    if callable(progress):
        return lambda: progress(*run.progress())
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    # `disable=None`: tqdm's own rule, no bar when standard error is not a
    # terminal.
    bar = tqdm(total=0, unit="step", disable=None)

    def update() -> None:
        done, total = run.progress()
        if total and bar.total != total:
            bar.total = total
            bar.refresh()
        bar.update(done - bar.n)

    update.close = bar.close  # type: ignore[attr-defined]
    return update


class LogBatches:
    """The record batches of one log's rows, from :func:`localize_log`
    with ``batch_size``; iterate it once. After the last batch,
    :attr:`summary` holds what the log gave."""

    def __init__(self, run: Any, path: Any, progress: Any) -> None:
        self._pa = _pyarrow()
        self._run = run
        self._path = path
        self._columns = run.columns
        #: The batches' schema.
        self.schema = _schema(self._pa, self._columns)
        #: ``steps``, ``in_contact``, ``estimates``, ``skipped``,
        #: ``extra_names`` and ``notes``, once the last batch is taken.
        self.summary: dict[str, Any] | None = None
        self._report = _progress(progress, run)

    def __iter__(self) -> Iterator[Any]:
        try:
            for data in self._run:
                if self._report:
                    self._report()
                yield _batch(self._pa, self.schema, self._columns, data)
            self.summary = self._run.summary()
            if self._report:
                self._report()
            if self.summary:
                _warn_skipped(self._path, self.summary["skipped"])
        finally:
            close = getattr(self._report, "close", None)
            if close:
                close()


def localize_log(
    path: str | os.PathLike[str],
    model: Any,
    links: str | Iterable[str],
    *,
    batch_size: int | None = None,
    progress: Any = None,
    **options: Any,
) -> Any:
    """Runs ``velcontact localize`` on the log at ``path``, in process.

    ``model`` is the URDF's path, or a loaded :class:`~velcontact.RobotModel`
    (its floating base then comes from the model); ``links`` a link name, a
    list of them, or ``"auto"`` (the run-time estimator over every link
    with collision geometry). ``options`` are the command's flags in snake
    case: ``joint_topic``, ``contact_topic``, ``windows`` (a list of
    ``(start, end)`` seconds), ``method``, ``filter``, ``detect``,
    ``spacing``, ``eps``, ``sampled``, ``floating_base``, the
    ``base_*_topic`` flags, ``config`` and ``package_dirs``.

    Returns a ``pyarrow.Table`` with the CSV's columns and types, the stamp
    also as int64 ns in ``t_ns``, and null where the CSV writes nan (the
    same table as ``--parquet`` writes; ``.to_pandas()`` for a DataFrame).
    Its schema's metadata ``b"velcontact.summary"`` holds the summary as
    JSON. With ``batch_size``, returns a :class:`LogBatches` to iterate
    instead, ``batch_size`` rows at a time, holding one batch at a time.
    The log is streamed (read twice: a survey, then its steps in stamp
    order), so with ``batch_size`` the memory stays flat however long the
    log is; ``path`` must be a file or a rosbag2 folder, not a pipe.

    ``progress``: a function called with ``(steps done, steps)``, or a tqdm
    bar when tqdm is installed and standard error is a terminal (None), or
    no report (False). Ctrl-C stops the run.
    """
    from ._velcontact import RobotModel

    argv = [os.fspath(path)]
    given: Any = None
    if isinstance(model, RobotModel):
        given = model
        argv += ["--urdf", "<the RobotModel given>"]
        if model.floating_base and not options.get("floating_base"):
            options = {**options, "floating_base": True}
    else:
        argv += ["--urdf", os.fspath(model)]
    for link in [links] if isinstance(links, str) else list(links):
        argv += ["--link", str(link)]
    argv += localize_options(options)
    run = _velcontact.LogRun(argv, given, batch_size if batch_size is not None else 65536)
    batches = LogBatches(run, path, progress)
    if batch_size is not None:
        return batches
    pa = batches._pa
    got = list(batches)
    return pa.Table.from_batches(got, schema=_schema(pa, batches._columns, batches.summary))
