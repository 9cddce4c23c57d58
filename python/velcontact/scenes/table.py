"""The benchmark table: scenes generated for each robot, every method run
on each with its defaults, each scored, and the goals each row misses.

    python -m velcontact.scenes.table                    # the shipped robots
    python -m velcontact.scenes.table --urdf my.urdf     # any fixed-base URDF
    python -m velcontact.scenes.table --robots panda --kinds press,free --conditions exact --shapes sphere

Each (robot, link) is one job: it generates that link's scenes (every
obstacle shape for ``--shape-kinds``, press and slide by default; the
first shape for the other kinds), runs the methods and scores them. Jobs run in ``--workers`` processes, or on Ray
with ``--ray`` (``--address`` for a cluster; ``--workdir`` then on
storage every node reaches, as for the fleet runner). Methods:

* ``fused``: ``ContactEstimator(model, detect="effort")`` (velocity,
  torque and support evidence), Python ``run`` on the scene's arrays;
* ``velocity`` / ``torque``: the same with ``evidence=("velocity",)`` or
  ``("torque", "support")``;
* ``command``: ``velcontact localize LOG --link auto`` on the scene's
  MCAP, in process (``velcontact.localize_log``), or with ``--ray``
  through the fleet runner (``velcontact.fleet.localize_logs``, one Ray
  task per scene's log, each scored from its Parquet partition): the
  command's defaults on the log as a robot's driver wrote it, every joint
  by name;
* ``tracker`` / ``particle`` / ``position``: the command's per-link
  localizers (``--link LINK``: the contact tracker, the particle filter,
  the position-based twists) on the scene's link, given its true contact
  flags (``--contact-topic /truth/in_contact``), as the paper evaluates
  them; not run on free motion.

Writes a Markdown table (``--out``, default ``docs/BENCHMARK.md``) and
every row as JSON (``--json``)."""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

METHODS = ("fused", "velocity", "torque", "command", "tracker", "particle", "position")
EVIDENCE = {"fused": None, "velocity": ("velocity",), "torque": ("torque", "support")}
#: The per-link localizers of the command (``--link LINK``), given the
#: scene's true contact flags as the paper's evaluation gives them: the
#: contact tracker (Algorithm 1), the particle filter, and the
#: position-based twists (the paper's baseline), each with its defaults.
PER_LINK: dict[str, dict[str, Any]] = {
    "tracker": {"filter": "none"},
    "particle": {"filter": "particle"},
    "position": {"method": "position"},
}


def example_robot_data() -> Path:
    """The ``robots`` folder of the ``example-robot-data`` wheel."""
    for entry in sys.path:
        d = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    raise FileNotFoundError("example-robot-data is not installed (pip install example-robot-data)")


def robot_urdf(name: str) -> Path:
    """A shipped robot's URDF: ``panda``, ``ur5`` (example-robot-data),
    ``iiwa`` (pybullet_data's KUKA iiwa)."""
    if name == "panda":
        return example_robot_data() / "panda_description" / "urdf" / "panda.urdf"
    if name == "ur5":
        return example_robot_data() / "ur_description" / "urdf" / "ur5_robot.urdf"
    if name == "iiwa":
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    raise ValueError(f"unknown robot {name!r}: expected panda, ur5 or iiwa, or give --urdf")


ROBOTS = ("panda", "iiwa", "ur5")


def run_job(job: dict[str, Any]) -> list[dict[str, Any]]:
    """One robot link's scenes: generated, estimated by each method, scored."""
    import numpy as np

    import velcontact as vc

    from .files import load
    from .generator import generate
    from .goals import joints_moving, misses
    from .score import identity, score

    urdf = Path(job["urdf"])
    model = vc.RobotModel.from_urdf(urdf)
    out_dir = Path(job["workdir"]) / job["robot"]
    rows: list[dict[str, Any]] = []
    paths: list[Path] = []
    simulators = job.get("simulators", ["pybullet"])
    for seed, simulator, kind in ((s, sim, k) for s in job["seeds"] for sim in simulators for k in job["kinds"]):
        # Every shape for the kinds that exercise the contact modes,
        # the first for the others.
        shapes = job["shapes"] if kind in job.get("shape_kinds", job["kinds"]) else job["shapes"][:1]
        try:
            made = generate(
                urdf,
                out_dir,
                links=[job["link"]],
                kinds=[kind],
                conditions=job["conditions"],
                shapes=shapes,
                seed=seed,
                robot=job["robot"],
                simulator=simulator,
            )
        except (ValueError, RuntimeError) as e:  # one kind's failure is a row; the others go on
            rows.append(
                {
                    "robot": job["robot"],
                    "link": job["link"],
                    "seed": seed,
                    "simulator": simulator,
                    "scene": kind,
                    "error": str(e),
                }
            )
            continue
        paths += made
        for what, why in made.skipped:
            rows.append(
                {
                    "robot": job["robot"],
                    "link": job["link"],
                    "seed": seed,
                    "simulator": simulator,
                    "scene": what + ("" if simulator == "pybullet" else f" ({simulator})"),
                    "error": f"not generated: {why}",
                }
            )
    joints = joints_moving(model, job["link"])
    # On Ray the command's rows come from the fleet runner over every
    # job's logs at once (`_command_on_fleet`): the scenes stay for it.
    on_fleet = bool(job.get("command_on_fleet"))
    for p in paths:
        sc = load(p)
        if on_fleet and "command" in job["methods"]:
            rows.append({"pending": str(p), "robot": job["robot"], "urdf": str(urdf), "joints": joints})
        for method in job["methods"]:
            if method == "command" and on_fleet:
                continue
            if method in PER_LINK and not sc.link:
                continue  # free motion: given the true flags, nothing to localize
            t0 = time.perf_counter()
            try:
                if method == "command":
                    est: Any = vc.localize_log(p.with_suffix(".mcap"), urdf, "auto")
                elif method in PER_LINK:
                    est = vc.localize_log(
                        p.with_suffix(".mcap"), urdf, sc.link, contact_topic="/truth/in_contact", **PER_LINK[method]
                    )
                else:
                    evidence = EVIDENCE[method]
                    if evidence is None:
                        e = vc.ContactEstimator(model, detect="effort")
                    else:
                        e = vc.ContactEstimator(model, detect="effort", evidence=evidence)
                    est = e.run(sc.t, sc.q, sc.qd, tau=sc.tau)
                seconds = (time.perf_counter() - t0) / len(sc.t)
                r = score(est, sc, model=model, seconds_per_step=seconds)
            except Exception as e:  # a method's failure is a row of the table
                r = {**identity(sc), "error": f"{type(e).__name__}: {e}"}
            r["method"] = method
            r["joints"] = joints
            if "error" not in r:
                r["misses"] = misses(r, joints if sc.kind != "free" else None)
            r.pop("sure_wrong_steps", None)
            rows.append(r)
        if not job.get("keep") and not (on_fleet and "command" in job["methods"]):
            p.unlink(missing_ok=True)
            p.with_suffix(".mcap").unlink(missing_ok=True)
    del np
    return rows


def _command_on_fleet(pending: list[dict[str, Any]], workdir: Path, keep: bool) -> list[dict[str, Any]]:
    """The ``command`` rows of scenes generated on Ray: every scene's MCAP
    through ``velcontact.fleet.localize_logs`` (the fleet runner: one Ray
    task per log, the command's pipeline, a Parquet partition each), each
    partition scored against its scene. ``us/step`` is the task's whole
    time (reading the log, writing the Parquet) over the scene's steps."""
    import pyarrow.parquet as pq

    import velcontact as vc

    from ..fleet import localize_logs
    from .files import load
    from .goals import misses
    from .score import identity, score

    rows: list[dict[str, Any]] = []
    for urdf in sorted({p["urdf"] for p in pending}):
        items = [p for p in pending if p["urdf"] == urdf]
        model = vc.RobotModel.from_urdf(urdf)
        out = workdir / "fleet" / items[0]["robot"]
        mcaps = [str(Path(p["pending"]).with_suffix(".mcap")) for p in items]
        summaries = localize_logs(mcaps, urdf, "auto", output_dir=out)
        for item, summ in zip(items, summaries):
            sc = load(item["pending"])
            base = identity(sc)
            if summ["status"] == "failed":
                r: dict[str, Any] = {**base, "error": f"fleet: {summ['error']}"}
            else:
                try:
                    r = score(
                        pq.read_table(summ["output"]),
                        sc,
                        model=model,
                        seconds_per_step=summ["seconds"] / max(len(sc.t), 1),
                    )
                except Exception as e:  # a scoring failure is a row of the table
                    r = {**base, "error": f"{type(e).__name__}: {e}"}
            r["method"] = "command"
            r["joints"] = item["joints"]
            if "error" not in r:
                r["misses"] = misses(r, item["joints"] if sc.kind != "free" else None)
            r.pop("sure_wrong_steps", None)
            rows.append(r)
            if not keep:
                Path(item["pending"]).unlink(missing_ok=True)
                Path(item["pending"]).with_suffix(".mcap").unlink(missing_ok=True)
                if summ.get("output"):
                    Path(summ["output"]).unlink(missing_ok=True)
    return rows


def _jobs(args: argparse.Namespace) -> list[dict[str, Any]]:
    import velcontact as vc

    from .generator import touchable_links

    robots: list[tuple[str, Path]] = [(r, robot_urdf(r)) for r in args.robots]
    for i, u in enumerate(args.urdf or []):
        robots.append((args.name[i] if args.name and i < len(args.name) else Path(u).stem, Path(u)))
    jobs = []
    for name, urdf in robots:
        model = vc.RobotModel.from_urdf(urdf)
        links = args.links or touchable_links(model)
        for lk in links:
            kinds = list(args.kinds)
            if lk != links[0] and "free" in kinds:
                kinds.remove("free")  # free motion once per robot
            jobs.append(
                {
                    "robot": name,
                    "urdf": str(urdf),
                    "link": lk,
                    "kinds": kinds,
                    "conditions": list(args.conditions),
                    "shapes": list(args.shapes),
                    "shape_kinds": list(args.shape_kinds),
                    "seeds": list(args.seeds),
                    "methods": list(args.methods),
                    "simulators": list(args.simulators),
                    "workdir": str(args.workdir),
                    "keep": args.keep,
                    "command_on_fleet": bool(args.ray),
                }
            )
    return jobs


def _fmt(v: Any, scale: float = 1.0, digits: int = 1, pct: bool = False) -> str:
    if v is None or (isinstance(v, float) and (math.isnan(v))):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    x = v * (100 if pct else scale)
    return f"{x:.{digits}f}"


def _median(values: list[float]) -> float:
    """The median of the values that are not NaN (an ``inf``, an event
    that never came, counts as the largest; NaN when none are left)."""
    v = sorted(x for x in values if x is not None and not math.isnan(x))
    if not v:
        return math.nan
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def _by_kind(
    scored: list[dict[str, Any]], method: str, kind_of: Callable[[dict[str, Any]], str], conds: list[str]
) -> list[str]:
    """One line per robot, kind and condition of one method's rows: the
    median over the links of the right-link share, the error, the
    detection delay at level and the false contacts, and the worst link's
    sure-and-wrong share (the figure a user meets on the link that does
    worst)."""
    rs = [r for r in scored if r["method"] == method]
    if not rs:
        return []
    lines = [
        "",
        f"## `{method}` per robot, kind and condition",
        "",
        "Medians over the links (`links`: rows); `sure&wrong` the worst link's, with that link; delays in ms.",
        "",
        "| robot | kind | condition | links | right | median mm | sure | sure&wrong (worst link) | detect ms "
        "| release ms | false/min |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rs:
        groups.setdefault((r["robot"], kind_of(r), r["condition"]), []).append(r)
    order = {c: i for i, c in enumerate(conds)}
    for (robot, kd, c), g in sorted(groups.items(), key=lambda x: (x[0][0], x[0][1], order.get(x[0][2], 99))):
        worst = max(g, key=lambda r: r["sure_wrong"] if math.isfinite(r["sure_wrong"]) else -1.0)
        sure = _median([1 - r["ambiguous"] for r in g if r["ambiguous"] is not None])
        link = f" ({worst['link']})" if worst["link"] and worst["sure_wrong"] > 0 else ""
        lines.append(
            f"| {robot} | {kd} | {c} | {len(g)} | {_fmt(_median([r['right_link'] for r in g]), pct=True, digits=0)} "
            f"| {_fmt(_median([r['median_mm'] for r in g]))} | {_fmt(sure, pct=True, digits=0)} "
            f"| {_fmt(worst['sure_wrong'], pct=True, digits=1)}{link} "
            f"| {_fmt(_median([r.get('detection_delay_at_level', math.nan) for r in g]), 1e3, 0)} "
            f"| {_fmt(_median([r['release_delay'] for r in g]), 1e3, 0)} "
            f"| {_fmt(_median([r['false_per_minute'] for r in g]))} |"
        )
    return lines


def markdown(rows: list[dict[str, Any]], header: str) -> str:
    """The table as Markdown: a summary of the goals missed, then every row."""
    # A simulator other than PyBullet is named beside the robot: its rows
    # are another robot's as far as the table's groups go.
    rows = [
        {**r, "robot": f"{r['robot']} ({r['simulator']})"} if r.get("simulator", "pybullet") != "pybullet" else r
        for r in rows
    ]
    lines = [header, ""]
    scored = [r for r in rows if "error" not in r]
    failed = [r for r in rows if "error" in r]
    missing = [r for r in scored if r["misses"]]
    lines += [
        f"{len(scored)} rows scored, {len(missing)} miss at least one goal, {len(failed)} failed.",
        "",
        "## Goals missed, per robot and method",
        "",
        "| robot | method | rows | sure & wrong > 0.5% | false contacts > 1/min | detection late | release late "
        "| localization (right, median, p95, sure) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in scored:
        groups.setdefault((r["robot"], r["method"]), []).append(r)
    for (robot, method), rs in sorted(groups.items()):

        def n(prefixes: tuple[str, ...], rs: list[dict[str, Any]] = rs) -> int:
            return sum(any(m.startswith(prefixes) for m in r["misses"]) for r in rs)

        lines.append(
            f"| {robot} | {method} | {len(rs)} | {n(('sure&wrong',))} | {n(('false/min',))} | {n(('detect',))} "
            f"| {n(('release',))} | {n(('right', 'median', 'p95', 'sure '))} |"
        )

    def kind_of(r: dict[str, Any]) -> str:
        return str(r["kind"]) + ("" if r["shape"] == "none" else f"-{r['shape']}")

    kinds = sorted({kind_of(r) for r in scored})
    named = ("exact", "noisy", "rate250", "delay", "model", "all")
    conds = [c for c in named if any(r["condition"] == c for r in scored)]
    conds += sorted({r["condition"] for r in scored} - set(conds))
    lines += [
        "",
        "## Rows that miss a goal, per kind and condition (all robots, links and methods)",
        "",
        "| kind | " + " | ".join(conds) + " |",
        "|---|" + "---|" * len(conds),
    ]
    for kd in kinds:
        cells = []
        for c in conds:
            rs = [r for r in scored if r["condition"] == c and kind_of(r) == kd]
            cells.append(f"{sum(bool(r['misses']) for r in rs)}/{len(rs)}" if rs else "-")
        lines.append(f"| {kd} | " + " | ".join(cells) + " |")
    # The defaults first, then each other method (the paper's comparison).
    for method in sorted({r["method"] for r in scored}, key=lambda m: (m != "fused", m)):
        lines += _by_kind(scored, method, kind_of, conds)
    lines += [
        "",
        "## Every row",
        "",
        "Shares in %; `sure&wrong` of the reported steps; `right`, `median`, `p95`, `missed` over the sustained "
        "steps (contact for 0.1 s); delays in ms (`never`: not within the log), detection from the first touch and, in "
        "brackets, from the force reaching 90% of the scene's level (what the goals use); `free s`: seconds free "
        "of contact; `us/step`: the method's whole run over the scene's steps.",
        "",
        "| robot | link (joints) | kind | condition | method | right | median mm | p95 mm | sure | sure&wrong "
        "| missed | detect ms (at level) | release ms | false/min (free s) | force err N | us/step | misses |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(scored, key=lambda r: (r["robot"], r["link"], r["kind"], r["shape"], r["condition"], r["method"])):
        kind = r["kind"] + ("" if r["shape"] == "none" else f"-{r['shape']}")
        sure = None if r["ambiguous"] is None or math.isnan(r["ambiguous"]) else 1 - r["ambiguous"]
        lines.append(
            f"| {r['robot']} | {r['link'] + ' (' + str(r['joints']) + ')' if r['link'] else '-'} | {kind} "
            f"| {r['condition']} | {r['method']} "
            f"| {_fmt(r['right_link'], pct=True, digits=0)} | {_fmt(r['median_mm'])} | {_fmt(r['p95_mm'])} "
            f"| {_fmt(sure, pct=True, digits=0)} | {_fmt(r['sure_wrong'], pct=True, digits=2)} "
            f"| {_fmt(r['missed'], pct=True, digits=0)} | {_fmt(r['detection_delay'], 1e3, 0)} "
            f"({_fmt(r.get('detection_delay_at_level'), 1e3, 0)}) "
            f"| {_fmt(r['release_delay'], 1e3, 0)} | {_fmt(r['false_per_minute'])} ({_fmt(r['free_seconds'])}) "
            f"| {_fmt(r['force_error'])} | {_fmt(r['seconds_per_step'], 1e6, 0)} | {'; '.join(r['misses'])} |"
        )
    if failed:
        lines += ["", "## Failed", ""]
        for r in failed:
            lines.append(f"* {r.get('scene') or r['robot'] + ' ' + r['link']} {r.get('method', '')}: {r['error']}")
    return "\n".join(lines) + "\n"


def _build() -> str:
    import velcontact as vc

    try:
        rev = subprocess.run(
            ["git", "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            check=False,
        ).stdout.strip()
    except OSError:
        rev = ""
    return f"velcontact {getattr(vc, '__version__', '?')}" + (f", commit {rev}" if rev else "")


def main(argv: Sequence[str] | None = None) -> int:
    from .spec import CONDITIONS, KINDS, SHAPES, SIMULATORS

    def listed(s: str) -> list[str]:
        return [x for x in s.split(",") if x]

    ap = argparse.ArgumentParser(
        prog="python -m velcontact.scenes.table",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--robots", type=listed, default=list(ROBOTS), help=f"shipped robots ({', '.join(ROBOTS)}); '' for none"
    )
    ap.add_argument("--urdf", action="append", help="another robot's URDF (repeatable)")
    ap.add_argument("--name", action="append", help="the name of each --urdf's robot in the table")
    ap.add_argument("--links", type=listed, help="links (default: every link that can be touched)")
    ap.add_argument("--kinds", type=listed, default=list(KINDS), help=f"scene kinds ({', '.join(KINDS)})")
    ap.add_argument("--conditions", type=listed, default=list(CONDITIONS), help=f"({', '.join(CONDITIONS)})")
    ap.add_argument(
        "--shapes",
        type=listed,
        default=list(SHAPES),
        help="obstacle shapes (sphere, edge, face, cylinder): all for --shape-kinds, the first for the other kinds",
    )
    ap.add_argument(
        "--shape-kinds",
        type=listed,
        default=["press", "slide"],
        help="the kinds that get every shape (the contact modes: a face on an edge, an edge or corner on a face, "
        "rolling on a cylinder)",
    )
    ap.add_argument("--seeds", type=lambda s: [int(x) for x in listed(s)], default=[0])
    ap.add_argument(
        "--simulators",
        type=listed,
        default=["pybullet"],
        help=f"what plays the scenes ({', '.join(SIMULATORS)}); each simulator's rows name it beside the robot",
    )
    ap.add_argument("--methods", type=listed, default=list(METHODS), help=f"({', '.join(METHODS)})")
    ap.add_argument("--workdir", type=Path, default=Path("target/scenes"), help="where scenes are written")
    ap.add_argument("--keep", action="store_true", help="keep the scene files")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--ray", action="store_true", help="run the jobs on Ray")
    ap.add_argument("--address", help="a Ray cluster's address (with --ray)")
    ap.add_argument("--out", type=Path, default=Path("docs/BENCHMARK.md"))
    ap.add_argument("--json", type=Path, help="every row as JSON")
    ap.add_argument(
        "--from-json",
        type=Path,
        nargs="+",
        help="run nothing: write the table of these --json files' rows together (runs of other robots or kinds)",
    )
    args = ap.parse_args(argv)
    if args.from_json:
        runs: list[dict[str, Any]] = []
        merged: list[dict[str, Any]] = []
        for f in args.from_json:
            try:
                data = json.loads(f.read_text())
                runs += data["runs"]
                merged += data["rows"]
            except (OSError, ValueError, KeyError, TypeError) as e:
                ap.error(f"--from-json {f}: expected a --json file of this command ({e})")
        from .goals import misses

        for r in merged:  # the goals as they are now
            if "error" not in r:
                r["misses"] = misses(r, r["joints"] if r["kind"] != "free" else None)
        _write(args.out, markdown(merged, _header(runs)))
        if args.json and args.json not in args.from_json:
            _write(args.json, json.dumps({"runs": runs, "rows": merged}, indent=1, default=float))
        print(f"wrote {args.out}: {len(merged)} rows of {len(runs)} runs", file=sys.stderr)
        return 0
    for m in args.methods:
        if m not in METHODS:
            ap.error(f"--methods: unknown method {m!r} (expected {', '.join(METHODS)})")
    for sim in args.simulators:
        if sim not in SIMULATORS:
            ap.error(f"--simulators: unknown simulator {sim!r} (expected {', '.join(SIMULATORS)})")
    jobs = _jobs(args)
    build = _build()  # before the run: files edited while it runs are not its build
    start = time.time()
    rows: list[dict[str, Any]] = []
    if args.ray:
        import ray

        if not ray.is_initialized():
            ray.init(address=args.address)
        remote = ray.remote(num_cpus=1)(run_job)
        for part in ray.get([remote.remote(j) for j in jobs]):
            rows += part
        pending = [r for r in rows if "pending" in r]
        rows = [r for r in rows if "pending" not in r]
        if pending:
            rows += _command_on_fleet(pending, args.workdir, args.keep)
    elif args.workers > 1 and len(jobs) > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # Spawned, not forked: the parent holds rayon's threads.
        with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            for part in ex.map(run_job, jobs):
                rows += part
                print(f"{len(rows)} rows, {time.time() - start:.0f} s", file=sys.stderr, flush=True)
    else:
        for j in jobs:
            rows += run_job(j)
            print(f"{len(rows)} rows, {time.time() - start:.0f} s", file=sys.stderr, flush=True)
    elapsed = time.time() - start
    cmd = "python -m velcontact.scenes.table " + " ".join(sys.argv[1:] if argv is None else argv)
    run = {
        "date": _dt.date.today().isoformat(),
        "build": build,
        "command": cmd.strip(),
        "jobs": len(jobs),
        "minutes": round(elapsed / 60, 1),
        "workers": "Ray" if args.ray else args.workers,
        "seeds": list(args.seeds),
    }
    _write(args.out, markdown(rows, _header([run])))
    if args.json:
        _write(args.json, json.dumps({"runs": [run], "rows": rows}, indent=1, default=float))
    print(f"wrote {args.out}: {len(rows)} rows in {elapsed:.0f} s", file=sys.stderr)
    return 0


def _write(path: Path, text: str) -> None:
    """``text`` to ``path`` through a temporary file: never half-written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _header(runs: list[dict[str, Any]]) -> str:
    """The table's title and, per run, its date, build, command and time."""
    lines = [
        "# The scene benchmark",
        "",
        "Generated by `velcontact benchmark` (`python -m velcontact.scenes.table`); see docs/SCENES.md for what "
        "each kind, condition and column means. Every row is kept, failures included: they are the work list.",
        "",
    ]
    for r in runs:
        lines.append(
            f"* {r['date']}, {r['build']}: `{r['command']}`, {r['jobs']} jobs in {r['minutes']} min on "
            f"{r['workers']} workers, seeds {', '.join(map(str, r['seeds']))}."
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
