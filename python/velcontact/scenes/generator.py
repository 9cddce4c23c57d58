"""``generate``: scenes with truth for any fixed-base URDF that PyBullet
loads, one ``.npz`` and one ``.mcap`` per scene (:mod:`.files`)."""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._velcontact import RobotModel
from . import kinds as _kinds
from .files import T0_NS, save
from .plan import DT, joints_of
from .sensors import sense
from .simulate import Raw, Script, World, same_body_map
from .spec import KINDS, SHAPES, SIMULATORS, Condition, Scene, condition

#: Kinds that touch through an obstacle (they take a shape).
OBSTACLE_KINDS = ("press", "slide", "gentle", "tap", "start_in_contact", "two", "tilt")


def _key(*parts: object) -> int:
    return zlib.crc32("/".join(map(str, parts)).encode())


def touchable_links(model: RobotModel) -> list[str]:
    """Links with collision geometry that a joint moves, in model order."""
    out = []
    q = np.zeros(model.nq) + 0.1
    for lk in model.link_names:
        if not model.collisions(lk):
            continue
        if np.abs(model.link_jacobian(lk, q)).max() > 0:
            out.append(lk)
    return out


def _other_link(model: RobotModel, link: str, links: Sequence[str], body: dict[str, int]) -> str | None:
    """The second link of a two-contact scene: the nearest touchable link
    in the chain at least two bodies from ``link`` (a press each, on links
    that do not share a joint)."""
    order = [lk for lk in links if body[lk] != body[link]]
    if not order:
        return None
    i = list(model.link_names).index(link)
    far = [lk for lk in order if abs(list(model.link_names).index(lk) - i) >= 2] or order
    return min(far, key=lambda lk: abs(list(model.link_names).index(lk) - i))


#: Attempts (a new pose and point each) at a scene whose simulated
#: contact does not hold where the plan put it.
ATTEMPTS = 4
#: Share of the planned contact span that the truth must show on the
#: target's body for a scene to be kept.
COVERAGE = 0.8
#: Contact outside the planned span (widened by ``STRAY_MARGIN`` s at each
#: end) that a kept scene may hold, s.
STRAY_TIME = 0.05
STRAY_MARGIN = 0.1
#: How far a press's force may be off its level, and at what share of
#: its span at most.
FORCE_FACTOR = 2.0
FORCE_OFF = 0.1
#: From first touch, how long an impact's transient is left out of that.
IMPACT_TIME = 0.05


class Written(list):
    """The ``.npz`` paths written, and ``skipped``: (scene, reason) for each
    scene that could not be made (no attempt's contact held)."""

    def __init__(self) -> None:
        super().__init__()
        self.skipped: list[tuple[str, str]] = []


def coverage(raw: Raw, script: Script, same: Callable[[str, str], bool]) -> float:
    """The least share, over the script's targets, of the planned contact
    span (less 20 ms at each end, the press's ramps) in which the truth has
    the target's body in contact in one patch."""
    t = np.arange(len(raw.q)) * DT
    worst = 1.0
    for i, (a, b) in enumerate(script.windows):
        sel = (t >= a + 0.02) & (t <= b - 0.02)
        if not sel.any():
            continue
        link = script.targets[i].link
        whole = ~raw.split[sel, i] if raw.split is not None else np.ones(int(sel.sum()), dtype=bool)
        on = [bool(x) and same(str(x), link) and ok for x, ok in zip(raw.truth_link[sel, i], whole)]
        worst = min(worst, float(np.mean(on)))
    return worst


def fault(raw: Raw, script: Script, force: bool = True) -> str | None:
    """Why a simulation is not the scene its script plans, or None: a
    slot in contact for more than :data:`STRAY_TIME` outside its planned
    span (widened by :data:`STRAY_MARGIN` for the approach and retreat),
    or a press whose force is off the planned level by more than a factor
    :data:`FORCE_FACTOR` at over :data:`FORCE_OFF` of its span, from
    :data:`IMPACT_TIME` after its first touch (the servo
    pushing the link into an obstacle its path runs through). ``force``
    False leaves the force alone: under model error the joints' friction
    is between the press and the contact (0.4 N m on a wrist joint is
    several N at the link), as on a real arm."""
    t = np.arange(len(raw.q)) * DT
    for i in range(raw.truth_link.shape[1]):
        touch = raw.truth_link[:, i] != ""
        a, b = script.windows[i] if i < len(script.windows) else (np.inf, -np.inf)  # none planned: all stray
        stray = float((touch & ((t < a - STRAY_MARGIN) | (t > b + STRAY_MARGIN))).sum()) * DT
        if stray > STRAY_TIME:
            return f"contact {stray:.2f} s outside the planned span"
        if force and i < len(script.windows) and script.press.shape[1] > i and script.press[:, i].max() > 0.0:
            # After the impact's transient (a fast tap into a soft obstacle
            # overshoots to 2.5 times its level for 40 ms).
            first = float(t[np.argmax(touch)]) if touch.any() else a
            sel = touch & (t >= max(a + 0.02, first + IMPACT_TIME)) & (t <= b - 0.02)
            if sel.any():
                level = float(script.press[:, i].max())
                f = np.linalg.norm(raw.truth_force[sel, i], axis=1)
                off = float(np.mean((f < level / FORCE_FACTOR) | (f > level * FORCE_FACTOR)))
                if off > FORCE_OFF:
                    return (
                        f"the force off the planned {level:.1f} N by over a factor {FORCE_FACTOR:g} at "
                        f"{100 * off:.0f}% of the span (median {float(np.median(f)):.1f} N)"
                    )
    return None


def _play_checked(kd, model, nominal, worlds, j, lk, sh, force, rng, same, other) -> dict | str:
    """Each world's simulation of one scene whose contact holds in all of
    them (:func:`coverage` at least :data:`COVERAGE`) and nowhere else,
    at the planned force (:func:`fault`), trying up to :data:`ATTEMPTS`
    poses and points; else the reason it failed."""
    why = ""
    for attempt in range(ATTEMPTS):
        try:
            sc = _kinds.script(kd, model, nominal, j, lk, sh if sh != "none" else "sphere", force, rng, same, other)
        except ValueError as e:
            return str(e)
        played = {me: w.play(sc) for me, w in worlds.items()}
        cov = min(coverage(r, sc, same) for r in played.values())
        # The force is checked where the press is exact: no model error.
        bad = next((f for f in (fault(r, sc, force=me[0] is None) for me, r in played.items()) if f), None)
        if cov >= COVERAGE and bad is None:
            for r in played.values():
                r.notes["attempt"] = attempt  # which pose and point (the same in any simulator)
            return played
        why = (
            f"the simulated contact held for {100 * cov:.0f}% of the planned span"
            + (f", with {bad}" if bad else "")
            + f", in the last of {ATTEMPTS} attempts"
        )
    return why


def generate(
    urdf: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    links: Iterable[str] | None = None,
    kinds: Iterable[str] = KINDS,
    conditions: Iterable[str | Condition] = ("exact", "noisy"),
    shapes: Iterable[str] = ("sphere",),
    seed: int = 0,
    simulator: str = "pybullet",
    force: float = 10.0,
    robot: str | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    mcap: bool = True,
    progress: bool = False,
) -> Written:
    """Writes one scene per link x kind x shape x condition into
    ``out_dir`` and returns their ``.npz`` paths (the ``.mcap`` beside
    each). ``links`` default: every link with collision geometry that a
    joint moves. ``shapes`` apply to the kinds that touch an obstacle
    (:data:`OBSTACLE_KINDS`); the pusher and free motion have none.
    ``force`` is the press or push in N. Conditions that differ only in
    their sensors share one simulation. A scene is kept only if its
    simulated contact holds on the target link where the plan put it
    (:func:`coverage`, :func:`fault`); one that no attempt makes is left
    out and listed in the result's ``skipped``. ``simulator`` plays the
    scenes (one of :data:`SIMULATORS`: ``pybullet``, or ``mujoco`` for a
    second contact model); they are planned in PyBullet either way, so a
    seed gives both the same poses and points. Deterministic for a seed:
    the same arguments write the same arrays."""
    if simulator not in SIMULATORS:
        raise ValueError(f"unknown simulator {simulator!r}: expected one of {', '.join(SIMULATORS)}")
    path = Path(urdf)
    model = RobotModel.from_urdf(path, package_dirs=list(package_dirs))
    if model.floating_base:
        raise ValueError(f"{path}: floating-base robots are not supported by the scene generator yet")
    text = path.read_text()
    j = joints_of(model, text)
    all_links = touchable_links(model)
    chosen = list(all_links if links is None else links)
    for lk in chosen:
        if lk not in all_links:
            raise ValueError(
                f"{path}: link {lk!r} cannot be touched (no collision geometry, or no joint moves it); "
                f"expected one of {', '.join(all_links)}"
            )
    kinds = list(kinds)
    for kd in kinds:
        if kd not in KINDS:
            raise ValueError(f"unknown scene kind {kd!r}: expected one of {', '.join(KINDS)}")
    shapes = list(shapes)
    for sh in shapes:
        if sh not in SHAPES:
            raise ValueError(f"unknown obstacle shape {sh!r}: expected one of {', '.join(SHAPES)}")
    conds = [condition(c) for c in conditions]
    name = robot or model.name
    body = same_body_map(model)

    def same(a: str, b: str) -> bool:
        return a in body and b in body and body[a] == body[b]

    # One world per distinct physics (model error, contact softness); the
    # nominal PyBullet world (the URDF's own robot, rigid contact) plans
    # the scripts, in whichever simulator they are played.
    physics = {c.physics for c in conds}
    if simulator == "mujoco":
        from .simulate_mujoco import MujocoWorld

        make: Callable[..., Any] = MujocoWorld
    else:
        make = World
    worlds = {
        ph: make(
            model,
            path,
            ph[0],
            np.random.default_rng([seed, _key("model error")]),
            soft=None if ph[1] is None else (ph[1], ph[2] if ph[2] is not None else 0.0),
        )
        for ph in physics
    }
    if simulator == "pybullet":
        planner = worlds.get((None, None, None)) or next(iter(worlds.values()))
    else:
        planner = World(model, path, None, np.random.default_rng(0))
    out = Path(out_dir)
    written = Written()
    try:
        for lk in chosen:
            for kd in kinds:
                for sh in (["face"] if kd == "tilt" else shapes) if kd in OBSTACLE_KINDS else ["none"]:
                    if kd == "free" and lk != chosen[0]:
                        continue  # free motion touches no link: once per robot
                    rng = np.random.default_rng([seed, _key(lk, kd, sh)])
                    other = _other_link(model, lk, all_links, body) if kd == "two" else None
                    if kd == "two" and other is None:
                        written.skipped.append((f"{name}/{lk}/{kd}-{sh}", "no second touchable link on another body"))
                        continue
                    played = _play_checked(kd, model, planner, worlds, j, lk, sh, force, rng, same, other)
                    if isinstance(played, str):
                        written.skipped.append((f"{name}/{lk}/{kd}-{sh}", played))
                        if progress:
                            print(f"skipped {lk} {kd}-{sh}: {played}", flush=True)
                        continue
                    for me, world in worlds.items():
                        raw = played[me]
                        prismatic = np.array(world.prismatic)
                        for c in conds:
                            if c.physics != me:
                                continue
                            noise = np.random.default_rng([seed, _key(lk, kd, sh, c.name)])
                            s = sense(raw, c, prismatic, noise)
                            scene = Scene(
                                urdf=str(path.resolve()),
                                robot=name,
                                kind=kd,
                                link=lk if kd != "free" else "",
                                shape=sh,
                                condition=c,
                                seed=seed,
                                simulator=simulator,
                                force_level=0.0 if kd == "free" else (3.0 if kd == "gentle" else force),
                                t=s["t"],
                                joint_names=list(model.joint_names),
                                q=world.from_sim(s["q"]),
                                qd=world.from_sim(s["qd"]),
                                tau=world.fold_torque(s["tau"]),
                                q_true=world.from_sim(s["q_true"]),
                                truth_link=s["truth_link"],
                                truth_point=s["truth_point"],
                                truth_normal=s["truth_normal"],
                                truth_force=s["truth_force"],
                                moving_object=kd.startswith("push"),
                                t0_ns=T0_NS,
                                notes={**raw.notes, "other_link": other},
                            )
                            log = {"names": raw.sim_names, "q": s["q"], "qd": s["qd"], "tau": s["tau"]}
                            written.append(save(scene, out, log if mcap else None))
                            if progress:
                                print(f"wrote {written[-1].name}", flush=True)
    finally:
        for w in {*worlds.values(), planner}:
            w.close()
    return written
