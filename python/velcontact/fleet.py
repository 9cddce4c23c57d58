"""Many robot logs on Ray: ``velcontact localize`` over a fleet's logs.

:func:`localize_logs` builds a Ray Data pipeline with one task per log (a
log is the unit of work: velcontact's own reader decodes it, chunks in
parallel, rather than ``ray.data.read_mcap``, which decodes JSON only and
holds a file in one block). Each task runs the command's pipeline in
process and writes its rows with the command's Parquet writer to
``OUTPUT_DIR/log=NAME/part-0.parquet`` (through a temporary file renamed
at the end), so ``OUTPUT_DIR`` is one Parquet dataset partitioned by log:
``pyarrow.dataset.dataset(OUTPUT_DIR, partitioning="hive")`` or
``pandas.read_parquet(OUTPUT_DIR)`` reads it with a ``log`` column.

Every log gets a summary (steps, contacts, skipped messages with their
reasons, status), also written to ``OUTPUT_DIR/_summary.json``. A log that
cannot be used (corrupt, wrong topic, missing joints) is reported as
``failed`` with the command's message and the others complete; a task that
dies for another reason (a lost worker, an I/O error) is retried by Ray
(``max_retries``), then reported ``failed`` if it never succeeds: no log
is dropped silently.

On a cluster: ``address="ray://HEAD:10001"`` (or ``--address``), with
velcontact installed on every node (velcontact is not on the package
index: build a wheel from the checkout with ``maturin build --release``
and install it on each node, or pass it as
``runtime_env={"pip": ["/shared/velcontact-0.1.0-....whl"]}`` through
``ray_init_kwargs``)
and the logs, URDF and output directory on storage every node reaches
(a shared file system, or an object store mounted as one).

From the command line: ``python -m velcontact.fleet GLOB --urdf URDF --link
LINK --output-dir DIR [--address ray://...]``, or ``velcontact fleet ...``
with the console script that installing the package (``pip install
'.[ray]'`` from the checkout) puts on the path.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from .logs import localize_options

__all__ = ["localize_logs", "expand_logs", "main"]

#: Errors that a retry cannot fix: the log or the options are wrong.
_PERMANENT = ("LogError", "InvalidInputError", "FileNotFoundError", "UnknownLinkError", "UrdfError")


def expand_logs(paths_or_glob: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> list[str]:
    """The log paths that ``paths_or_glob`` names: a path, a glob pattern
    (``**`` recursive), or a list of either, sorted, each once. A rosbag2
    folder counts as one log. Raises ``FileNotFoundError`` when a pattern
    or path matches nothing."""
    items = [paths_or_glob] if isinstance(paths_or_glob, (str, os.PathLike)) else list(paths_or_glob)
    out: list[str] = []
    for item in items:
        s = os.fspath(item)
        if glob.has_magic(s):
            found = sorted(glob.glob(s, recursive=True))
            # Files inside a matched rosbag2 folder belong to that log.
            found = [f for f in found if not (Path(f).parent / "metadata.yaml").is_file() or Path(f).is_dir()]
            if not found:
                raise FileNotFoundError(f"{s}: matches no log")
            out += found
        elif os.path.exists(s):
            out.append(s)
        else:
            raise FileNotFoundError(f"{s}: no such log")
    seen: set[str] = set()
    unique = []
    for p in out:
        key = os.path.realpath(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def _partition_names(paths: Sequence[str]) -> list[str]:
    """A partition name per log: its file stem, with a short hash of its
    full path where two logs share a stem (``run.mcap`` of two robots)."""
    stems = [Path(p).stem or Path(p).name for p in paths]
    names = []
    for p, stem in zip(paths, stems):
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in stem)
        if stems.count(stem) > 1:
            safe += "-" + hashlib.sha1(os.path.realpath(p).encode()).hexdigest()[:8]
        names.append(safe)
    return names


def _summary(log: str, partition: str, **fields: Any) -> dict[str, Any]:
    """A log's summary: nothing done yet, then `fields`."""
    s: dict[str, Any] = {
        "log": log,
        "partition": partition,
        "output": "",
        "status": "ok",
        "error": "",
        "steps": 0,
        "in_contact": 0,
        "estimates": 0,
        "skipped": 0,
        "skipped_reasons": [],
        "notes": [],
        "host": "",
        "seconds": None,
    }
    s.update(fields)
    return s


def _run_one(row: dict[str, Any], argv_tail: list[str], output_dir: str, threads: int) -> dict[str, Any]:
    """One log: the command's pipeline to its Parquet partition, on
    `threads` threads (the CPUs Ray gave the task: the pipeline's thread
    pool would otherwise take every core of the node, as many times as it
    runs tasks). Errors that a retry cannot fix become a ``failed``
    summary; others propagate for Ray to retry."""
    # Read when the worker's pool starts, at its first log.
    os.environ.setdefault("RAYON_NUM_THREADS", str(threads))
    from . import _velcontact

    path, name = row["log"], row["partition"]
    out_dir = os.path.join(output_dir, f"log={name}")
    os.makedirs(out_dir, exist_ok=True)
    out = os.path.join(out_dir, "part-0.parquet")
    start = time.perf_counter()
    summary = _summary(path, name, output=out, host=os.uname().nodename if hasattr(os, "uname") else "")
    try:
        got = _velcontact.localize_file([path, *argv_tail, "--parquet", out])
    except Exception as e:
        if type(e).__name__ not in _PERMANENT and not isinstance(e, ValueError):
            # For Ray to retry; the message is kept for the summary should
            # every attempt fail.
            errors = os.path.join(output_dir, "_errors")
            os.makedirs(errors, exist_ok=True)
            with open(os.path.join(errors, f"{name}.txt"), "w") as f:
                f.write(f"{type(e).__name__}: {e}")
            raise
        # A failed log leaves no partition behind (the writer's temporary
        # file is gone; an older run's output would be mistaken for this
        # one's).
        if os.path.exists(out):
            os.remove(out)
        if not os.listdir(out_dir):
            os.rmdir(out_dir)
        summary.update(status="failed", error=f"{type(e).__name__}: {e}", output="")
    else:
        summary.update(
            steps=got["steps"],
            in_contact=got["in_contact"],
            estimates=got["estimates"],
            skipped=len(got["skipped"]),
            skipped_reasons=list(got["skipped"]),
            notes=list(got["notes"]),
        )
        if got["skipped"]:
            summary["status"] = "skipped"
    summary["seconds"] = time.perf_counter() - start
    return summary


def localize_logs(
    paths_or_glob: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    model_path: str | os.PathLike[str],
    links: str | Iterable[str],
    *,
    output_dir: str | os.PathLike[str],
    address: str | None = None,
    num_cpus_per_log: float = 1.0,
    max_retries: int = 2,
    ray_init_kwargs: dict[str, Any] | None = None,
    **options: Any,
) -> list[dict[str, Any]]:
    """Localizes contacts in every log of ``paths_or_glob`` on Ray.

    ``model_path`` is the URDF, ``links`` a link name, a list, or
    ``"auto"``; ``options`` are :func:`velcontact.localize_log`'s (the
    command's flags in snake case). Connects to Ray at ``address`` (or
    starts a local instance, or uses the one already initialized, as
    ``ray.init(num_cpus=2)`` in a test), and runs one task per log with
    ``num_cpus_per_log`` CPUs each, as many threads in the task: a node
    with N cores runs N logs at once by default.

    Returns one summary per log, in the order of the logs: ``log``,
    ``partition``, ``output`` (its Parquet file), ``status`` (``ok``,
    ``skipped``: done with some messages skipped, or ``failed``),
    ``error``, ``steps``, ``in_contact``, ``estimates``, ``skipped`` (a
    count) with ``skipped_reasons``, ``notes``, ``host`` and ``seconds``.
    """
    import ray
    import ray.data

    logs = expand_logs(paths_or_glob)
    names = _partition_names(logs)
    output_dir = os.path.abspath(os.fspath(output_dir))
    os.makedirs(output_dir, exist_ok=True)
    # Paths the workers read are absolute: a cluster's workers do not
    # share the driver's working directory.
    if options.get("config") is not None:
        options["config"] = os.path.abspath(os.fspath(options["config"]))
    dirs = options.get("package_dirs")
    if dirs is not None:
        dirs = [dirs] if isinstance(dirs, (str, os.PathLike)) else dirs
        options["package_dirs"] = [os.path.abspath(os.fspath(d)) for d in dirs]
    argv_tail = ["--urdf", os.path.abspath(os.fspath(model_path))]
    for link in [links] if isinstance(links, str) else list(links):
        argv_tail += ["--link", str(link)]
    argv_tail += localize_options(options)
    started = False
    if not ray.is_initialized():
        ray.init(address=address, **(ray_init_kwargs or {}))
        started = True
    try:
        ctx = ray.data.DataContext.get_current()
        # A log whose task still fails after Ray's retries is reported
        # below, not allowed to stop the other logs.
        ctx.max_errored_blocks = len(logs)
        # What `_run_one` lets through (an I/O error, not a bad log) is
        # retried; a lost worker is retried by Ray in any case.
        ctx.retried_map_errors = True
        ctx.max_map_retries = max_retries
        ctx.enable_progress_bars = sys.stderr.isatty()
        rows = [{"log": os.path.abspath(p), "partition": n} for p, n in zip(logs, names)]
        task: Any = _run_one  # takes its settings through fn_kwargs
        ds = ray.data.from_items(rows, override_num_blocks=len(rows)).map(
            task,
            fn_kwargs={
                "argv_tail": argv_tail,
                "output_dir": output_dir,
                "threads": max(1, math.ceil(num_cpus_per_log)),
            },
            num_cpus=num_cpus_per_log,
        )
        done = {r["log"]: r for r in ds.take_all()}
    finally:
        if started:
            ray.shutdown()
    summaries = []
    errors = os.path.join(output_dir, "_errors")
    for row in rows:
        s = done.get(row["log"])
        if s is None:
            last = os.path.join(errors, f"{row['partition']}.txt")
            why = open(last).read() if os.path.exists(last) else "see Ray's logs"
            # No attempt wrote its file (it is renamed into place only at
            # the end); one there is an older run's, not this one's.
            part = os.path.join(output_dir, f"log={row['partition']}")
            stale = os.path.join(part, "part-0.parquet")
            if os.path.exists(stale):
                os.remove(stale)
            if os.path.isdir(part) and not os.listdir(part):
                os.rmdir(part)
            s = _summary(
                row["log"],
                row["partition"],
                status="failed",
                error=f"its task failed {max_retries + 1} times (Ray's retries exhausted); last: {why}",
            )
        else:
            # Ray Data hands lists back as numpy arrays, numbers as numpy
            # scalars: plain Python values for the caller and the JSON.
            s = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in s.items()}
        summaries.append(s)
    if os.path.isdir(errors):
        for f in os.listdir(errors):
            os.remove(os.path.join(errors, f))
        os.rmdir(errors)
    tmp = os.path.join(output_dir, f"._summary.json.{os.getpid()}.tmp")
    with open(tmp, "w") as f:
        json.dump(summaries, f, indent=1)
    os.replace(tmp, os.path.join(output_dir, "_summary.json"))
    return summaries


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m velcontact.fleet``: returns 0 when every log is done, 3
    when some had skipped messages, 1 when some failed."""
    ap = argparse.ArgumentParser(
        prog="velcontact fleet",
        description="Localize contacts in many ROS 2 logs on Ray: one task per log, "
        "one Parquet dataset partitioned by log.",
    )
    ap.add_argument("logs", nargs="+", help="log paths or glob patterns (quote them: ** is recursive)")
    ap.add_argument("--urdf", required=True, help="the robot's URDF")
    ap.add_argument("--link", action="append", required=True, help="link to localize (repeatable), or auto")
    ap.add_argument("--output-dir", required=True, help="the Parquet dataset's directory")
    ap.add_argument("--address", help="the Ray cluster (ray://HEAD:10001); default: a local instance")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local instance (default: all)")
    ap.add_argument("--max-retries", type=int, default=2, help="Ray's retries of a task that dies (default 2)")
    ap.add_argument("--joint-topic")
    ap.add_argument("--contact-topic")
    ap.add_argument("--detect", choices=["flags", "effort", "always"])
    ap.add_argument("--method", choices=["velocity", "position"])
    ap.add_argument("--filter", choices=["none", "particle"])
    ap.add_argument("--spacing", type=float)
    ap.add_argument("--eps", type=float)
    ap.add_argument("--sampled", action="store_true")
    ap.add_argument("--window", action="append", default=[], help="START:END seconds (repeatable)")
    ap.add_argument("--package-dir", action="append", default=[])
    ap.add_argument("--config")
    a = ap.parse_args(argv)
    windows = []
    for w in a.window:
        try:
            start, end = (float(x) for x in w.split(":"))
        except ValueError:
            ap.error(f"--window {w}: expected START:END in seconds")
        windows.append((start, end))
    options = {
        k: v
        for k, v in {
            "joint_topic": a.joint_topic,
            "contact_topic": a.contact_topic,
            "detect": a.detect,
            "method": a.method,
            "filter": a.filter,
            "spacing": a.spacing,
            "eps": a.eps,
            "sampled": a.sampled,
            "windows": windows,
            "package_dirs": a.package_dir,
            "config": a.config,
        }.items()
        if v not in (None, [], False)
    }
    init = {"num_cpus": a.num_cpus} if a.num_cpus else {}
    try:
        summaries = localize_logs(
            a.logs,
            a.urdf,
            a.link,
            output_dir=a.output_dir,
            address=a.address,
            max_retries=a.max_retries,
            ray_init_kwargs=init,
            **options,
        )
    except (FileNotFoundError, ValueError, TypeError) as e:
        print(f"velcontact fleet: error: {e}", file=sys.stderr)
        return 2 if isinstance(e, TypeError) else 1
    for s in summaries:
        line = f"velcontact fleet: {s['log']}: {s['status']}"
        if s["status"] == "failed":
            line += f": {s['error']}"
        else:
            line += f": {s['steps']} steps, {s['in_contact']} in contact, {s['skipped']} skipped"
        print(line, file=sys.stderr)
    failed = sum(s["status"] == "failed" for s in summaries)
    skipped = sum(s["status"] == "skipped" for s in summaries)
    print(
        f"velcontact fleet: {len(summaries)} logs: {len(summaries) - failed - skipped} ok, {skipped} with "
        f"skipped messages, {failed} failed; dataset in {os.path.abspath(a.output_dir)}",
        file=sys.stderr,
    )
    return 1 if failed else 3 if skipped else 0


if __name__ == "__main__":
    sys.exit(main())
