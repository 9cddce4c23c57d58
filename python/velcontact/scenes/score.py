"""``score``: an estimate against a scene's truth.

An estimate is rows of (time, link, point in the link frame, flag, force):
``ContactEstimator.run``'s dict, the command's CSV or Parquet (``velcontact
localize --link auto``, or one link's rows), a ``pyarrow.Table`` or a
``pandas.DataFrame`` with those columns. A row is *live* when it names a
link, its point is finite, and its flag is not ``lost`` or ``no_contact``.
Rows are matched to the scene's steps by time (within half a step; stamps
that are the log's absolute header stamps are taken back to the scene's
clock). Points are compared in the world frame, at the true joint
positions; links joined by fixed joints count as one.

Definitions (each over the steps it names; ``after`` s and ``window`` s
are arguments):

* *sustained*: a true contact that has lasted ``after`` s;
* *right link*: a live row on the true contact's body at a sustained
  step; *point error*: the nearest such row's distance to the truth;
* *missed*: a sustained step with no live row;
* *reported*: a step with a live row; *ambiguous*: its first live row is
  flagged ``ambiguous``;
* *sure and wrong*: a reported step with a row that is not ambiguous and
  matches no true contact (another body, over 2 cm off, or not finite),
  where a contact that ended under ``window`` s ago still counts as true;
* *detection delay*: from each contact's start to the first reported
  step; *at level*: from when the force (all contacts together) first
  reaches 90% of the scene's force level (0 if reported before);
  *release delay*: from each lift-off (no contact left) to the first
  step with no live row; a gap in a touch under ``window`` s (a bounce)
  is neither a lift-off nor a new start;
* *false contacts*: reports that start while nothing touches (outside
  ``window`` s after a lift-off), per minute of such time."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._velcontact import RobotModel
from .spec import Scene

WRONG_DISTANCE = 0.02  # m: a sure estimate farther than this is wrong
_DEAD = ("lost", "no_contact", "")


def _f(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _from_columns(cols: dict[str, Any], source: str) -> dict[str, np.ndarray]:
    def col(*names: str) -> Any:
        for n in names:
            if n in cols:
                return cols[n]
        return None

    t = col("t")
    if t is None:
        raise ValueError(f"{source}: no 't' column (expected the command's or ContactEstimator.run's columns)")
    n = len(t)
    t = np.array([_f(x) for x in t])
    link = col("link")
    link = np.array(["" if x is None else str(x) for x in link], dtype=object) if link is not None else None
    if "point" in cols:
        point = np.asarray(cols["point"], dtype=float).reshape(n, 3)
    elif all(k in cols for k in ("x", "y", "z")):
        point = np.c_[[_f(v) for v in cols["x"]], [_f(v) for v in cols["y"]], [_f(v) for v in cols["z"]]]
    else:
        raise ValueError(f"{source}: no point columns ('point', or 'x', 'y', 'z' in the link frame)")
    if link is None:
        raise ValueError(f"{source}: no 'link' column")
    flag = col("flag")
    flag = np.array(["tracked" if x is None else str(x) for x in flag], dtype=object) if flag is not None else None
    if flag is None:
        flag = np.array(["tracked"] * n, dtype=object)
    if "force" in cols:
        force = np.asarray(cols["force"], dtype=float).reshape(n, 3)
    elif all(k in cols for k in ("fx", "fy", "fz")):
        force = np.c_[[_f(v) for v in cols["fx"]], [_f(v) for v in cols["fy"]], [_f(v) for v in cols["fz"]]]
    else:
        force = np.full((n, 3), np.nan)
    return {"t": t, "link": link, "point": point, "flag": flag, "force": force}


def rows_of(estimate: Any) -> dict[str, np.ndarray]:
    """The estimate's rows as arrays ``t``, ``link``, ``point`` (link
    frame), ``flag`` and ``force`` (NaN when absent); see the module doc."""
    if isinstance(estimate, (str, os.PathLike)):
        p = Path(estimate)
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such estimate file")
        if p.suffix == ".parquet":
            import pyarrow.parquet as pq

            return _from_columns(pq.read_table(p).to_pydict(), str(p))
        with open(p, "rb") as fb:
            magic = fb.read(8)
        if magic.startswith(b"\x89MCAP"):
            raise ValueError(f"{p}: an MCAP file; score the command's --csv or --parquet output")
        if magic.startswith(b"PAR1"):
            raise ValueError(f"{p}: a Parquet file; name it *.parquet")
        try:
            with open(p, newline="", encoding="utf-8") as f:
                reader = csv.DictReader(f)
                data: dict[str, list[str]] = {k: [] for k in reader.fieldnames or []}
                for row in reader:
                    for k in data:
                        data[k].append(row[k])
        except UnicodeDecodeError as e:
            raise ValueError(f"{p}: not a CSV text file ({e.reason} at byte {e.start})") from e
        return _from_columns(data, str(p))
    if isinstance(estimate, dict):
        return _from_columns(estimate, "estimate")
    if hasattr(estimate, "to_pydict"):  # pyarrow.Table
        return _from_columns(estimate.to_pydict(), "table")
    if hasattr(estimate, "to_dict") and hasattr(estimate, "columns"):  # pandas.DataFrame
        return _from_columns({c: estimate[c].tolist() for c in estimate.columns}, "data frame")
    raise TypeError(f"estimate: expected a dict, a CSV or Parquet path, or a table, got {type(estimate).__name__}")


def _bodies(model: RobotModel) -> dict[str, int]:
    from .simulate import same_body_map

    return same_body_map(model)


def _world(model: RobotModel, links: np.ndarray, points: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Link-frame points to the world at ``q`` (one row each)."""
    out = np.full(points.shape, np.nan)
    for lk in set(links.tolist()):
        if not lk or lk not in model.link_names:
            continue
        sel = np.where(links == lk)[0]
        h = np.asarray(model.link_poses(lk, q[sel]))
        out[sel] = np.einsum("nij,nj->ni", h[:, :3, :3], points[sel]) + h[:, :3, 3]
    return out


def _edges(on: np.ndarray) -> tuple[list[int], list[int]]:
    """Rising (including at step 0) and falling step indices of ``on``."""
    d = np.diff(np.r_[0, on.astype(int), 0])
    return list(np.where(d == 1)[0]), list(np.where(d == -1)[0])


def _bridged(on: np.ndarray, gap: int) -> np.ndarray:
    """``on`` with its gaps of at most ``gap`` steps between two on-runs
    filled."""
    out = on.copy()
    up, down = _edges(on)
    for d, u in zip(down, up[1:]):
        if u - d <= gap:
            out[d:u] = True
    return out


def identity(sc: Scene) -> dict[str, Any]:
    """The fields that name a scene's row of the table (a score's first
    fields, and a failed method's whole row but its error)."""
    return {
        "scene": sc.name,
        "robot": sc.robot,
        "link": sc.link,
        "kind": sc.kind,
        "shape": sc.shape,
        "condition": sc.condition.name,
        "seed": sc.seed,
        "simulator": sc.simulator,
    }


def score(
    estimate: Any,
    scene: Scene | str | os.PathLike[str],
    *,
    model: RobotModel | None = None,
    after: float = 0.1,
    window: float = 0.05,
    seconds_per_step: float | None = None,
) -> dict[str, Any]:
    """The estimate's figures on the scene (see the module doc): a flat
    dict of the scene's description and ``right_link``, ``median_mm``,
    ``p95_mm``, ``missed``, ``ambiguous``, ``sure_wrong``, ``sure_wrong_steps``,
    ``detection_delay`` (s, the largest; ``detection_delays`` each, with
    ``onset_forces`` N; ``detection_delay_at_level`` from the force
    reaching the scene's level), ``release_delay`` (s), ``false_per_minute``,
    ``force_error`` (N, median), ``seconds_per_step`` and the step counts.
    Shares are NaN where no step qualifies; a delay is ``inf`` when the
    event never came."""
    from .files import load

    sc = load(scene) if not isinstance(scene, Scene) else scene
    m = model if model is not None else RobotModel.from_urdf(sc.urdf)
    body = _bodies(m)
    r = rows_of(estimate)
    T = len(sc.t)
    dt = float(np.median(np.diff(sc.t))) if T > 1 else 1e-3
    t = r["t"].copy()
    if len(t) and np.nanmin(t) > sc.t[-1] + 1.0:
        t = t - sc.t0_ns * 1e-9  # the log's absolute stamps
    step = np.round((t - sc.t[0]) / dt).astype(np.int64) if len(t) else np.zeros(0, dtype=np.int64)
    ok = (step >= 0) & (step < T)
    ok &= np.abs(t - sc.t[np.clip(step, 0, T - 1)]) <= 0.5 * dt + 1e-9
    unmatched = int((~ok).sum())
    live = (
        ok
        & np.array([bool(x) for x in r["link"]], dtype=bool)
        & np.isfinite(r["point"]).all(axis=1)
        & np.array([f not in _DEAD for f in r["flag"]], dtype=bool)
    )
    # Rows that name a link yet have no finite point are wrong, not absent.
    broken = (
        ok
        & np.array([bool(x) for x in r["link"]], dtype=bool)
        & ~np.isfinite(r["point"]).all(axis=1)
        & np.array([f not in _DEAD for f in r["flag"]], dtype=bool)
    )
    idx = np.where(live | broken)[0]
    pw = _world(m, r["link"][idx], r["point"][idx], sc.q_true[step[idx]])
    per_step: list[list[int]] = [[] for _ in range(T)]
    for j, i in enumerate(idx):
        per_step[step[i]].append(j)
    K = sc.truth_link.shape[1]
    truth_w = np.full((T, K, 3), np.nan)
    for k in range(K):
        truth_w[:, k] = _world(m, sc.truth_link[:, k], sc.truth_point[:, k], sc.q_true)
    touching = sc.truth_link != ""
    # The last true contact of each slot, kept for `window` s after it ends.
    recent = touching.copy()
    last_link = sc.truth_link.copy()
    last_w = truth_w.copy()
    hold = int(round(window / dt))
    for k in range(K):
        for i in range(1, T):
            if not touching[i, k] and recent[i - 1, k]:
                start = i - 1
                while start >= 0 and not touching[start, k]:
                    start -= 1
                if i - start <= hold:
                    recent[i, k] = True
                    last_link[i, k], last_w[i, k] = last_link[start, k], last_w[start, k]
    # How long each slot has touched.
    age = np.zeros((T, K))
    for k in range(K):
        for i in range(T):
            age[i, k] = (age[i - 1, k] + dt) if (i and touching[i, k] and touching[i - 1, k]) else 0.0

    def same(a: str, b: str) -> bool:
        return bool(a) and bool(b) and body.get(a, -1) == body.get(b, -2)

    reported = np.zeros(T, dtype=bool)
    ambiguous = np.zeros(T, dtype=bool)
    sure_wrong = np.zeros(T, dtype=bool)
    sustained, right, err, ferr = [], [], [], []
    for i in range(T):
        rows = per_step[i]
        live_rows = [j for j in rows if live[idx[j]]]
        reported[i] = bool(rows)
        if live_rows:
            ambiguous[i] = r["flag"][idx[live_rows[0]]] == "ambiguous"
        for j in rows:
            ri = idx[j]
            if r["flag"][ri] == "ambiguous":
                continue
            good = False
            if np.isfinite(pw[j]).all():
                for k in range(K):
                    if recent[i, k] and same(r["link"][ri], last_link[i, k]):
                        good |= float(np.linalg.norm(pw[j] - last_w[i, k])) <= WRONG_DISTANCE
            sure_wrong[i] |= not good
        for k in range(K):
            if not touching[i, k] or age[i, k] < after - 1e-9:
                continue
            sustained.append(i)
            on = [j for j in live_rows if same(r["link"][idx[j]], sc.truth_link[i, k])]
            right.append(bool(on))
            if on:
                d = [float(np.linalg.norm(pw[j] - truth_w[i, k])) for j in on]
                best = on[int(np.argmin(d))]
                err.append(min(d))
                fe = r["force"][idx[best]] - sc.truth_force[i, k]
                if np.isfinite(fe).all():
                    ferr.append(float(np.linalg.norm(fe)))
    any_touch = touching.any(axis=1)
    any_recent = recent.any(axis=1)
    # A contact is a touch with gaps under `window` s bridged: a bounce is
    # neither a lift-off nor a new onset.
    onsets: list[int] = []
    for k in range(K):
        up, _ = _edges(_bridged(touching[:, k], hold))
        onsets += up
    _, down_all = _edges(_bridged(any_touch, hold))
    liftoffs = [i for i in down_all if i < T]
    delays, forces, at_level = [], [], []
    fmag = np.linalg.norm(np.nan_to_num(sc.truth_force), axis=-1).sum(axis=1)  # (T,) N, every slot
    for i0 in sorted(onsets):
        later = np.where(reported[i0:])[0]
        delays.append(float(later[0] * dt) if len(later) else math.inf)
        f = sc.truth_force[i0 : i0 + max(int(round(0.02 / dt)), 1)]
        forces.append(float(np.nanmax(np.linalg.norm(f, axis=-1))) if np.isfinite(f).any() else 0.0)
        # From when the force first reaches 90% of the scene's level (a
        # touch often starts light, on the approach, before the press).
        strong = np.where(fmag[i0:] >= 0.9 * sc.force_level)[0] if sc.force_level > 0 else np.zeros(0, dtype=int)
        if len(strong) == 0:
            continue
        i1 = i0 + int(strong[0])
        if len(later) and i0 + int(later[0]) <= i1:
            at_level.append(0.0)
        else:
            after_level = np.where(reported[i1:])[0]
            at_level.append(float(after_level[0] * dt) if len(after_level) else math.inf)
    releases = []
    for i0 in liftoffs:
        quiet = np.where(~reported[i0:])[0]
        releases.append(float(quiet[0] * dt) if len(quiet) else math.inf)
    free = ~any_recent
    starts = np.where(reported & ~np.r_[False, reported[:-1]] & free)[0]
    free_minutes = free.sum() * dt / 60.0
    sustained_n = len(sustained)
    right_a = np.array(right, dtype=bool)
    err_a = np.array(err)
    reported_touch = reported & any_touch
    out: dict[str, Any] = {
        **identity(sc),
        "force_level": sc.force_level,
        "steps": T,
        "contact_steps": int(any_touch.sum()),
        "sustained_steps": sustained_n,
        "reported_steps": int(reported.sum()),
        "unmatched_rows": unmatched,
        "right_link": float(right_a.mean()) if sustained_n else math.nan,
        "median_mm": float(np.median(err_a) * 1e3) if len(err_a) else math.nan,
        "p95_mm": float(np.percentile(err_a, 95) * 1e3) if len(err_a) else math.nan,
        "missed": float(1 - np.mean([bool(per_step[i]) for i in sustained])) if sustained_n else math.nan,
        "ambiguous": float(ambiguous[reported_touch].mean()) if reported_touch.any() else math.nan,
        "sure_wrong": float(sure_wrong[reported].mean()) if reported.any() else 0.0,
        "sure_wrong_steps": [int(i) for i in np.where(sure_wrong)[0]],
        "detection_delay": max(delays) if delays else math.nan,
        "detection_delays": delays,
        "detection_delay_at_level": max(at_level) if at_level else math.nan,
        "onset_forces": forces,
        "release_delay": max(releases) if releases else math.nan,
        "release_delays": releases,
        "false_contacts": int(len(starts)),
        "free_seconds": float(free.sum() * dt),
        "false_per_minute": float(len(starts) / free_minutes) if free_minutes > 0 else math.nan,
        "force_error": float(np.median(ferr)) if ferr else math.nan,
        "seconds_per_step": seconds_per_step if seconds_per_step is not None else math.nan,
    }
    return out
