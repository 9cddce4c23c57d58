"""The scene benchmark's commands, run by the ``velcontact`` console script
(:mod:`velcontact.cli`):

    velcontact scenes URDF OUT_DIR [--links ...] [--kinds ...] [--conditions ...]
    velcontact score ESTIMATE SCENE [--json]
    velcontact benchmark [...]          # python -m velcontact.scenes.table

Exit codes as the Rust command's: 0 done, 1 error (the message names the
file or argument), 2 bad arguments, 3 done with scenes skipped."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def _listed(s: str) -> list[str]:
    return [x for x in s.split(",") if x]


def scenes_main(argv: Sequence[str]) -> int:
    """``velcontact scenes``: :func:`velcontact.scenes.generate` from the
    command line."""
    from .spec import CONDITIONS, KINDS, SHAPES, SIMULATORS

    ap = argparse.ArgumentParser(
        prog="velcontact scenes",
        description="Generates contact scenes with truth for a fixed-base URDF in PyBullet: "
        "one .npz and one ROS 2 .mcap per scene.",
    )
    ap.add_argument("urdf", type=Path)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--links", type=_listed, help="links (default: every link that can be touched)")
    ap.add_argument("--kinds", type=_listed, default=list(KINDS), help=f"comma-separated: {', '.join(KINDS)}")
    ap.add_argument(
        "--conditions", type=_listed, default=["exact", "noisy"], help=f"comma-separated: {', '.join(CONDITIONS)}"
    )
    ap.add_argument("--shapes", type=_listed, default=["sphere"], help=f"comma-separated: {', '.join(SHAPES)}")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--force", type=float, default=10.0, help="press and push force, N")
    ap.add_argument("--robot", help="the robot's name in the scene names (default: the URDF's)")
    ap.add_argument("--package-dir", action="append", default=[], help="a folder that holds package:// meshes")
    ap.add_argument("--no-mcap", action="store_true", help="write the .npz files only")
    ap.add_argument(
        "--simulator", default="pybullet", help=f"what plays the scenes ({', '.join(SIMULATORS)}); planned in PyBullet"
    )
    args = ap.parse_args(argv)
    if not args.urdf.is_file():
        print(f"velcontact scenes: {args.urdf}: no such URDF file", file=sys.stderr)
        return 1
    from .generator import generate

    try:
        written = generate(
            args.urdf,
            args.out_dir,
            links=args.links,
            kinds=args.kinds,
            conditions=args.conditions,
            shapes=args.shapes,
            seed=args.seed,
            force=args.force,
            robot=args.robot,
            package_dirs=args.package_dir,
            mcap=not args.no_mcap,
            simulator=args.simulator,
            progress=True,
        )
    except (ValueError, OSError, RuntimeError) as e:
        print(f"velcontact scenes: {e}", file=sys.stderr)
        return 1
    print(f"wrote {len(written)} scenes to {args.out_dir}")
    for what, why in written.skipped:
        print(f"skipped {what}: {why}", file=sys.stderr)
    return 3 if written.skipped else 0


def _human(r: dict[str, Any]) -> str:
    def f(v: Any, scale: float = 1.0, unit: str = "", digits: int = 1) -> str:
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return "-"
        if isinstance(v, float) and math.isinf(v):
            return "never"
        return f"{v * scale:.{digits}f}{unit}"

    lines = [
        f"scene            {r['scene']}",
        f"right link       {f(r['right_link'], 100, '%', 1)} of {r['sustained_steps']} sustained steps",
        f"point error      median {f(r['median_mm'], unit=' mm')}, p95 {f(r['p95_mm'], unit=' mm')}",
        f"missed           {f(r['missed'], 100, '%')}",
        f"ambiguous        {f(r['ambiguous'], 100, '%')} of reported contact steps",
        f"sure and wrong   {f(r['sure_wrong'], 100, '%', 2)} of {r['reported_steps']} reported steps",
        f"detection delay  {f(r['detection_delay'], 1e3, ' ms', 0)}",
        f"release delay    {f(r['release_delay'], 1e3, ' ms', 0)}",
        f"false contacts   {r['false_contacts']} in {f(r['free_seconds'], unit=' s')} free "
        f"({f(r['false_per_minute'], digits=1)}/min)",
        f"force error      {f(r['force_error'], unit=' N', digits=2)} (median)",
    ]
    if r.get("misses"):
        lines.append("goals missed     " + "; ".join(r["misses"]))
    if r["unmatched_rows"]:
        lines.append(f"unmatched rows   {r['unmatched_rows']} (stamps outside the scene's steps, not scored)")
    return "\n".join(lines)


def _plain(v: Any) -> Any:
    """Strict JSON: NaN (no such step) as null, an event that never came
    (an infinite delay) as the string "never"."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, float):
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "never"
    return v


def score_main(argv: Sequence[str]) -> int:
    """``velcontact score``: :func:`velcontact.scenes.score` from the
    command line, with the goals the estimate misses."""
    ap = argparse.ArgumentParser(
        prog="velcontact score",
        description="Scores an estimate (the command's CSV or Parquet) against a scene's truth (.npz).",
    )
    ap.add_argument("estimate", type=Path, help="CSV or Parquet: velcontact localize's output")
    ap.add_argument("scene", type=Path, help="the scene's .npz (velcontact scenes)")
    ap.add_argument("--urdf", type=Path, help="the model (default: the URDF the scene was made from)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    import velcontact as vc

    from .files import load
    from .goals import joints_moving, misses
    from .score import score

    for p, what in ((args.estimate, "estimate"), (args.scene, "scene")):
        if not p.is_file():
            print(f"velcontact score: {p}: no such {what} file", file=sys.stderr)
            return 1
    try:
        sc = load(args.scene)
        urdf = args.urdf or Path(sc.urdf)
        if not urdf.is_file():
            raise FileNotFoundError(f"{urdf}: the scene's URDF is not here; give --urdf")
        model = vc.RobotModel.from_urdf(urdf)
        r = score(args.estimate, sc, model=model)
        r["misses"] = misses(r, joints_moving(model, sc.link) if sc.link else None)
    except (ValueError, OSError, KeyError) as e:
        print(f"velcontact score: {e}", file=sys.stderr)
        return 1
    if args.json:
        r.pop("sure_wrong_steps", None)
        print(json.dumps(_plain(r), indent=1))
    else:
        print(_human(r))
    return 0


def benchmark_main(argv: Sequence[str]) -> int:
    """``velcontact benchmark``: the table (:mod:`velcontact.scenes.table`)."""
    from .table import main

    return main(argv)
