"""The run-time estimator's goals, checked on a scored scene: which goal a
row misses and by how much. The goals (a contact estimator that is never
sure and wrong, quiet in free motion, quick to detect and release, and
precise where the joints determine the point):

* sure and wrong at most 0.5% of the reported steps, in every scene;
* at most 1 false contact per minute of free motion;
* detection: 10 N within 10 ms, 3 N within 50 ms (from when the force
  reaches 90% of the scene's level); release within 50 ms;
  a contact present at the first sample reported within 100 ms of the
  first motion (0.1 s into a ``start_in_contact`` scene);
* where at least six joints move the link: the right link at 99% of the
  sustained steps, median 5 mm, 95th percentile 15 mm, sure at 80% of
  them; five joints: median 10 mm; fewer: the right link at 95%.

Localization goals apply to the kinds whose object is stationary and
touched by one contact (``press``, ``slide``, ``gentle``); detection
goals to every kind with a contact; a pusher's and two contacts' scenes
are held to never sure and wrong and to detection only."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._velcontact import RobotModel

LOCALIZED = ("press", "slide", "gentle")


def joints_moving(model: RobotModel, link: str) -> int:
    """How many joints move ``link`` (non-zero columns of its Jacobian at
    a generic pose)."""
    q = np.random.default_rng(3).uniform(-0.7, 0.7, size=model.nq)
    J = np.asarray(model.link_jacobian(link, q))
    return int((np.abs(J).max(axis=0) > 1e-12).sum())


def misses(row: dict[str, Any], joints: int | None) -> list[str]:
    """The goals ``row`` (a :func:`~velcontact.scenes.score` result) misses,
    each as ``"goal: value (limit)"``; ``joints`` is
    :func:`joints_moving` of the scene's link."""
    out: list[str] = []

    def check(name: str, value: float, limit: float, worse_above: bool, fmt: str = "{:.3g}") -> None:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return
        bad = value > limit if worse_above else value < limit
        if bad:
            out.append(f"{name} {fmt.format(value)} ({'<=' if worse_above else '>='} {fmt.format(limit)})")

    check("sure&wrong", row["sure_wrong"] * 100, 0.5, True, "{:.2f}%")
    check("false/min", row["false_per_minute"], 1.0, True, "{:.1f}")
    kind = row["kind"]
    if kind != "free":
        release = row["release_delay"]
        check("release ms", release * 1e3, 50.0, True, "{:.0f}")
        delay = row.get("detection_delay_at_level", row["detection_delay"])
        if kind == "start_in_contact":
            check("detect ms", row["detection_delay"] * 1e3, 200.0, True, "{:.0f}")
        elif row["force_level"] >= 10.0:
            check("detect ms", delay * 1e3, 10.0, True, "{:.0f}")
        elif row["force_level"] >= 3.0:
            check("detect ms", delay * 1e3, 50.0, True, "{:.0f}")
    if kind in LOCALIZED and joints is not None:
        if joints >= 6:
            check("right", row["right_link"] * 100, 99.0, False, "{:.0f}%")
            check("median mm", row["median_mm"], 5.0, True, "{:.1f}")
            check("p95 mm", row["p95_mm"], 15.0, True, "{:.1f}")
            check("sure", (1 - row["ambiguous"]) * 100, 80.0, False, "{:.0f}%")
        elif joints == 5:
            check("median mm", row["median_mm"], 10.0, True, "{:.1f}")
        else:
            check("right", row["right_link"] * 100, 95.0, False, "{:.0f}%")
    return out
