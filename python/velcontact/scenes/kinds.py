"""Each scene kind as a script for the simulator (see ``KINDS`` in
:mod:`.spec` for what each one is). Times are from the log's first
sample; the first 0.4 s are free of contact in every kind but
``start_in_contact`` (effort detection calibrates on the start of a log)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._velcontact import RobotModel
from .plan import (
    DT,
    Joints,
    Obstacle,
    Phase,
    Target,
    candidate_targets,
    free_references,
    obstacle_for,
    pose,
    references,
    tilt_angle,
)
from .simulate import Script, World

GAP = 0.005  # m between the obstacle and the point at the start
INTO = 5e-4  # m the reference goes past the obstacle's surface
RETRACT = 0.3  # m/s
# A tilt: turned from TILT_START to TILT_END s, TILT_OVER rad past where
# the face lands (the press holds it there), on edges whose face lands
# within TILT_MIN to TILT_MAX rad.
TILT_START, TILT_END = 1.0, 1.8
TILT_OVER = 0.02
TILT_MIN, TILT_MAX = 0.05, 0.8


def _ramp(t: np.ndarray, on: float, off: float, level: float, rise: float = 0.02) -> np.ndarray:
    """``level`` from ``on`` to ``off`` s, reached and left linearly over ``rise`` s."""
    up = np.clip((t - on) / rise, 0.0, 1.0)
    down = np.clip((off - t) / rise, 0.0, 1.0)
    return level * np.minimum(up, down)


def pick(
    model: RobotModel,
    world: World,
    j: Joints,
    link: str,
    shape: str,
    gap: float,
    rng: np.random.Generator,
    same_body: Callable[[str, str], bool],
    q0: np.ndarray | None = None,
    obstacle: bool = True,
    target_shape: str | None = None,
    accept: Callable[[Target], bool] | None = None,
) -> tuple[np.ndarray, Target, Obstacle | None]:
    """A pose and a point of ``link`` whose obstacle no other link comes
    within 1 cm of: up to 6 poses, 30 points each (points as for
    ``target_shape``, default ``shape``, that ``accept`` takes)."""
    for _ in range(6):
        q = pose(j, rng) if q0 is None else q0
        cands = candidate_targets(model, link, q, j, rng, target_shape or shape)
        if accept is not None:
            cands = [tg for tg in cands if accept(tg)]
        for tg in cands[:30]:
            if not obstacle:
                return q, tg, None
            ob = obstacle_for(model, tg, q, shape, gap, rng)
            body = world.add_obstacle(ob)
            ok = world.clear_of_others(body, link, q, same_body)
            world.remove_obstacles()
            if ok:
                return q, tg, ob
        if q0 is not None:
            break
    raise ValueError(f"link {link!r}: no point found that an obstacle can touch clear of the other links")


def script(
    kind: str,
    model: RobotModel,
    world: World,
    j: Joints,
    link: str,
    shape: str,
    force: float,
    rng: np.random.Generator,
    same_body: Callable[[str, str], bool],
    other: str | None = None,
) -> Script:
    """The script of one scene (see the module doc)."""
    if kind == "free":
        Q, QD = free_references(j, 3.0, rng)
        return Script(Q, QD, [], [], np.zeros((len(Q), 1)))
    if kind in ("push_held", "push_moving"):
        q0, tg, _ = pick(model, world, j, link, shape, GAP, rng, same_body, obstacle=False)
        duration = 2.0
        steps = int(round(duration / DT))
        if kind == "push_held":
            Q, QD = np.tile(q0, (steps, 1)), np.zeros((steps, model.nv))
        else:
            Q, QD = references(model, [], q0, j, [Phase(0.0, "free")], duration, rng, free_speed=0.4)
        t = np.arange(steps) * DT
        pusher = _ramp(t, 0.4, 1.65, force, 0.05)
        return Script(Q, QD, [tg], [], np.zeros((steps, 1)), pusher=pusher, windows=[(0.4, 1.65)])
    if kind in ("press", "slide", "gentle", "two"):
        q0, tg, ob = pick(model, world, j, link, shape, GAP, rng, same_body)
        targets, obstacles = [tg], [ob]
        if kind == "two":
            if other is None:
                raise ValueError("a scene of two contacts needs a second link")
            _, tg2, ob2 = pick(model, world, j, other, shape, GAP, rng, same_body, q0=q0)
            targets.append(tg2)
            obstacles.append(ob2)
        hold = "normal" if kind == "slide" else "point"
        v = (GAP + INTO) / 0.2
        phases = [
            Phase(0.0, "point"),
            Phase(0.4, "point", v),
            Phase(0.6, hold),
            Phase(2.4, "point", -RETRACT),
            Phase(2.5, "free"),
        ]
        duration = 2.9
        Q, QD = references(model, targets, q0, j, phases, duration, rng)
        t = np.arange(len(Q)) * DT
        level = 3.0 if kind == "gentle" else force
        press = np.stack([_ramp(t, 0.6, 2.4, level)] * len(targets), axis=1)
        windows = [(0.6, 2.4)] * len(targets)
        return Script(
            Q, QD, targets, obstacles, press, remove_at=2.55, windows=windows, touch_rise=0.02  # type: ignore[arg-type]
        )
    if kind == "tilt":
        # A link edge pressed on a face, then the link turned about that
        # edge until the face beside it lands: edge on face, then face on
        # face, within one contact.
        def reachable(tg: Target) -> bool:
            return TILT_MIN <= tilt_angle(model, tg)[0] <= TILT_MAX

        q0, tg, ob = pick(model, world, j, link, "face", GAP, rng, same_body, target_shape="crossed", accept=reachable)
        angle, sign = tilt_angle(model, tg)
        v = (GAP + INTO) / 0.2
        turn = sign * (angle + TILT_OVER) / (TILT_END - TILT_START)
        phases = [
            Phase(0.0, "point"),
            Phase(0.4, "point", v),
            Phase(0.6, "point"),
            Phase(TILT_START, "tilt", turn),
            Phase(TILT_END, "point"),
            Phase(2.4, "point", -RETRACT),
            Phase(2.5, "free"),
        ]
        Q, QD = references(model, [tg], q0, j, phases, 2.9, rng)
        t = np.arange(len(Q)) * DT
        press = _ramp(t, 0.6, 2.4, force)[:, None]
        return Script(
            Q,
            QD,
            [tg],
            [ob],  # type: ignore[list-item]
            press,
            remove_at=2.55,
            windows=[(0.6, 2.4)],
            touch_rise=0.02,
            notes={"tilt_rad": angle, "tilt_start": TILT_START, "tilt_end": TILT_END},
        )
    if kind == "tap":
        q0, tg, ob = pick(model, world, j, link, shape, GAP, rng, same_body)
        v = (GAP + INTO) / 0.05
        phases = [
            Phase(0.0, "point"),
            Phase(0.4, "point", v),
            Phase(0.45, "point"),
            Phase(0.55, "point", -RETRACT),
            Phase(0.6, "free"),
        ]
        Q, QD = references(model, [tg], q0, j, phases, 1.6, rng)
        t = np.arange(len(Q)) * DT
        press = _ramp(t, 0.45, 0.55, force, 0.01)[:, None]
        return Script(
            Q, QD, [tg], [ob], press, remove_at=0.65, windows=[(0.45, 0.55)], touch_rise=0.01  # type: ignore[list-item]
        )
    if kind == "start_in_contact":
        q0, tg, ob = pick(model, world, j, link, shape, -INTO, rng, same_body)
        phases = [Phase(0.0, "still"), Phase(0.1, "point"), Phase(0.6, "point", -RETRACT), Phase(0.7, "free")]
        Q, QD = references(model, [tg], q0, j, phases, 1.7, rng)
        t = np.arange(len(Q)) * DT
        press = np.where(t < 0.6, force, 0.0)[:, None]
        return Script(Q, QD, [tg], [ob], press, remove_at=0.75, preroll=0.3, windows=[(0.0, 0.6)])  # type: ignore[list-item]
    raise ValueError(f"unknown scene kind {kind!r}")
