"""Where and how a scene touches the robot, planned on the velcontact
model before any simulation: the pose, the link point and its normal, the
obstacle that sits against it, and the joint references.

References are in the model's ``q`` order at the simulation's 1 kHz. In
contact the point is held where it touches (``J_c qd = 0``: the arm moves
in the null space of the point's Jacobian) or, when sliding, only its
normal velocity is held (``n^T J_c qd = 0``). Prismatic joints (grippers)
are held still; revolute joints are kept off their limits."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from .._velcontact import RobotModel, Surface

DT = 1e-3


@dataclass
class Target:
    """A point of ``link`` (link frame, m) with its outward normal and, on
    a link edge, the edge's direction (link frame, unit; None elsewhere)."""

    link: str
    point: np.ndarray
    normal: np.ndarray
    edge: np.ndarray | None = None


def _edge_direction(pts: np.ndarray, kinds: np.ndarray, i: int, radius: float = 0.01) -> np.ndarray | None:
    """The direction of the link edge through edge sample ``i``: the
    principal axis of the edge samples within ``radius`` m (None with fewer
    than 3, or no clear axis: a corner, or scattered samples)."""
    near = np.where((kinds == 1) & (np.linalg.norm(pts - pts[i], axis=1) <= radius))[0]
    if len(near) < 3:
        return None
    d = pts[near] - pts[near].mean(axis=0)
    _, sv, vt = np.linalg.svd(d, full_matrices=False)
    if sv[0] < 3.0 * (sv[1] if len(sv) > 1 else 0.0):
        return None
    return vt[0] / np.linalg.norm(vt[0])


@dataclass
class Obstacle:
    """A fixed body against a target at the scene's pose: ``shape`` one of
    ``SHAPES``, its pose (world, m; ``axes`` columns are its x, y, z, a
    right-handed frame) and
    its half extents (sphere/cylinder: radius, and half length)."""

    shape: str
    center: np.ndarray
    axes: np.ndarray
    half: np.ndarray


@dataclass
class Joints:
    """What the plan needs of the joints: which move, their limits and
    speed limits (model ``q`` order)."""

    movable: np.ndarray  # (nq,) bool: revolute or continuous
    lower: np.ndarray
    upper: np.ndarray
    speed: np.ndarray  # rad/s


def joints_of(model: RobotModel, urdf_text: str) -> Joints:
    types, vel = {}, {}
    for j in ET.fromstring(urdf_text).findall("joint"):
        types[j.get("name", "")] = j.get("type", "")
        lim = j.find("limit")
        v = float(lim.get("velocity", "0")) if lim is not None else 0.0
        vel[j.get("name", "")] = v if v > 0 else 2.0
    names = model.joint_names
    lim = np.asarray(model.position_limits, dtype=float)
    lower, upper = lim[:, 0].copy(), lim[:, 1].copy()
    cont = ~np.isfinite(lower) | ~np.isfinite(upper)
    lower[cont], upper[cont] = -np.pi, np.pi
    movable = np.array([types.get(n) in ("revolute", "continuous") for n in names])
    speed = np.array([vel.get(n, 2.0) for n in names])
    return Joints(movable, lower, upper, speed)


def pose(j: Joints, rng: np.random.Generator) -> np.ndarray:
    """A pose within the middle half of every joint's range."""
    mid, h = 0.5 * (j.lower + j.upper), 0.5 * (j.upper - j.lower)
    return mid + rng.uniform(-0.5, 0.5, size=mid.shape) * h


def _hull_distance(points: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """Each point's depth below its element's convex hull (m, >= 0):
    PyBullet collides a mesh through its hull, so only points on the hull
    can be touched."""
    from scipy.spatial import ConvexHull, QhullError

    depth = np.zeros(len(points))
    for e in np.unique(elements):
        sel = elements == e
        pts = points[sel]
        try:
            hull = ConvexHull(pts)
        except (QhullError, ValueError):
            continue  # flat or tiny: every point is on it
        # Facets a.x + b <= 0 inside.
        d = pts @ hull.equations[:, :3].T + hull.equations[:, 3]
        depth[sel] = np.maximum(-d.max(axis=1), 0.0)
    return depth


def candidate_targets(
    model: RobotModel, link: str, q0: np.ndarray, j: Joints, rng: np.random.Generator, shape: str
) -> list[Target]:
    """Points of ``link`` a scene can press, best first in a random order:
    on the collision shape's hull, with a normal the arm's joints can push
    along (``|J_c^T n|`` at least half the link's best)."""
    s = Surface.from_link(model, link)
    pts, nrm = np.asarray(s.points), np.asarray(s.normals)
    if len(pts) == 0:
        raise ValueError(f"link {link!r} has no collision geometry to touch")
    ok = _hull_distance(pts, np.asarray(s.elements)) < 5e-4
    kinds = np.asarray(s.kinds)
    if shape == "face" and (kinds[ok] != 0).any():
        ok &= kinds != 0  # a link edge or corner on the object's face
    if shape == "crossed":
        ok &= kinds == 1  # a link edge, crossed by the object's
        if not ok.any():
            raise ValueError(f"link {link!r} has no edge on its collision hull for an edge to cross")
    h = model.link_pose(link, q0)
    R = h[:3, :3]
    push = np.zeros(len(pts))
    idx = np.where(ok)[0]
    if len(idx) > 400:
        idx = rng.choice(idx, 400, replace=False)
    for i in idx:
        J = model.point_jacobian(link, pts[i], q0, frame="world")[:, j.movable]
        push[i] = np.linalg.norm(J.T @ (R @ nrm[i]))
    good = np.where(push >= 0.5 * push.max())[0] if push.max() > 0 else np.array([], dtype=int)
    rng.shuffle(good)
    out = []
    for i in good:
        n = nrm[i] / np.linalg.norm(nrm[i])
        edge = _edge_direction(pts, kinds, i) if shape == "crossed" else None
        if shape == "crossed":
            if edge is None:
                continue
            edge = edge - n * (edge @ n)
            edge /= max(float(np.linalg.norm(edge)), 1e-12)
        out.append(Target(link, pts[i].copy(), n, edge))
    return out


def tilt_angle(model: RobotModel, target: Target, reach: float = 0.03) -> tuple[float, float]:
    """How far (rad) the link turns about the target's edge, pivoting on
    the target point against a plane through it (the obstacle's face),
    before the face beside the edge lands on that plane, and which way
    (+1 or -1 about ``target.edge``): the smaller of the two sides. Face
    samples within ``reach`` m: a sample at height ``h`` below the plane and
    ``u`` across the edge lands at ``atan2(-h, u)``."""
    if target.edge is None:
        raise ValueError(f"link {target.link!r}: a tilt needs a target on an edge")
    s = Surface.from_link(model, target.link)
    x = np.asarray(s.points) - target.point
    face = (np.asarray(s.kinds) == 0) & (np.linalg.norm(x, axis=1) <= reach)
    t = np.cross(target.normal, target.edge)
    u, h = x[face] @ t, x[face] @ target.normal
    best = (np.inf, 1.0)
    for sign in (1.0, -1.0):
        side = sign * u > 2e-3
        if side.any():
            best = min(best, (float(np.min(np.arctan2(-h[side], sign * u[side]))), sign))
    return best


def obstacle_for(model: RobotModel, target: Target, q0: np.ndarray, shape: str, gap: float, rng) -> Obstacle:
    """The obstacle ``gap`` m off the target along its normal at ``q0``."""
    h = model.link_pose(target.link, q0)
    p, n = h[:3, :3] @ target.point + h[:3, 3], h[:3, :3] @ target.normal
    # A tangent direction: the edge or the bar's axis; across the link's
    # own edge for ``crossed``.
    if shape == "crossed" and target.edge is not None:
        e = np.cross(n, h[:3, :3] @ target.edge)
    else:
        e = np.cross(n, rng.normal(size=3))
    e /= np.linalg.norm(e)
    f = np.cross(n, e)
    if shape == "sphere":
        r = 0.03
        return Obstacle(shape, p + n * (r + gap), np.eye(3), np.array([r, r, r]))
    if shape == "cylinder":
        r = 0.025
        # z along the bar's axis, x towards the link.
        return Obstacle(shape, p + n * (r + gap), np.c_[-n, np.cross(e, -n), e], np.array([r, r, 0.15]))
    if shape == "face":
        t = 0.02
        return Obstacle(shape, p + n * (t + gap), np.c_[f, e, -n], np.array([0.12, 0.12, t]))
    if shape in ("edge", "crossed"):
        t = 0.02
        # A box turned 45 degrees about e so that one edge faces the link.
        a, b = (f - n) / np.sqrt(2), (-f - n) / np.sqrt(2)
        return Obstacle(shape, p + n * (gap + t * np.sqrt(2)), np.c_[b, a, e], np.array([t, t, 0.15]))
    raise ValueError(f"unknown obstacle shape {shape!r}")


def _limit_push(q: np.ndarray, j: Joints) -> np.ndarray:
    """A velocity away from the limits once within 15% of them (rad/s)."""
    mid, h = 0.5 * (j.lower + j.upper), 0.5 * (j.upper - j.lower)
    x = (q - mid) / h
    return -4.0 * np.sign(x) * np.maximum(np.abs(x) - 0.7, 0.0) * h


@dataclass
class Phase:
    """From ``start`` s: ``hold`` the targets still (``"point"``), their
    normal velocity only (``"normal"``), nothing (``"free"``), or the
    whole arm (``"still"``), moving
    each along its normal at ``speed`` m/s (positive: into the obstacle);
    or (``"tilt"``) each target's point still while its link turns about
    the target's edge at ``speed`` rad/s."""

    start: float
    hold: str
    speed: float = 0.0


def references(
    model: RobotModel,
    targets: list[Target],
    q0: np.ndarray,
    j: Joints,
    phases: list[Phase],
    duration: float,
    rng: np.random.Generator,
    null_speed: float = 0.35,
    free_speed: float = 0.8,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint references (T, nq) positions and velocities, integrated from
    ``q0``: each phase's constraint on the targets, plus a random smooth
    motion (``null_speed`` rad/s in the constraints' null space; in a
    ``"free"`` phase the whole motion at ``free_speed``)."""
    steps = int(round(duration / DT))
    n = model.nq
    mv = j.movable
    freqs = rng.uniform(0.3, 0.9, size=(3, n))
    ph = rng.uniform(0, 2 * np.pi, size=(3, n))
    amps = rng.normal(size=(3, n))
    Q, QD = np.zeros((steps, n)), np.zeros((steps, n))
    q = q0.copy()
    for k in range(steps):
        t = k * DT
        cur = [p for p in phases if p.start <= t + 1e-12][-1]
        z = (amps * np.sin(2 * np.pi * freqs * t + ph)).sum(axis=0)
        z[~mv] = 0.0
        z *= (free_speed if cur.hold == "free" else null_speed) / max(float(np.linalg.norm(z)), 1e-9)
        z += _limit_push(q, j) * mv
        qd = np.zeros(n)
        if cur.hold == "still":
            pass
        elif cur.hold == "free":
            qd = z
        else:
            rows, rhs = [], []
            for tg in targets:
                h = model.link_pose(tg.link, q)
                J = model.point_jacobian(tg.link, tg.point, q, frame="world")[:, mv]
                nw = h[:3, :3] @ tg.normal
                if cur.hold == "normal":
                    rows.append(nw[None, :] @ J)
                    rhs.append(np.array([cur.speed]))
                elif cur.hold == "tilt":
                    if tg.edge is None:
                        raise ValueError(f"link {tg.link!r}: a tilt needs a target on an edge")
                    rows += [J, model.link_jacobian(tg.link, q)[3:, mv]]
                    rhs += [np.zeros(3), cur.speed * tg.edge]
                else:
                    rows.append(J)
                    rhs.append(cur.speed * nw)
            A, b = np.vstack(rows), np.concatenate(rhs)
            pinv = np.linalg.pinv(A, rcond=1e-6)
            qd[mv] = pinv @ b + (np.eye(int(mv.sum())) - pinv @ A) @ z[mv]
        Q[k], QD[k] = q, qd
        q = q + qd * DT
    return Q, QD


def free_references(j: Joints, duration: float, rng: np.random.Generator, reach: float = 0.9, speed: float = 1.5):
    """Free motion that reaches within ``1 - reach`` of the joint limits at
    up to ``speed`` rad/s (or 80% of the joint's limit):
    ``q = mid + reach h sin(a sin(w1 t + p1) + b sin(w2 t + p2))``."""
    steps = int(round(duration / DT))
    t = np.arange(steps) * DT
    mid, h = 0.5 * (j.lower + j.upper), 0.5 * (j.upper - j.lower)
    n = len(mid)
    a, b = rng.uniform(0.8, 1.6, size=n), rng.uniform(0.3, 0.8, size=n)
    p1, p2 = rng.uniform(0, 2 * np.pi, size=(2, n))
    vmax = np.minimum(speed, 0.8 * j.speed)
    # The inner phase turns at a w1 + b w2 at most, so the joint's speed
    # peaks at or below reach h (a w1 + b w2) = vmax.
    ratio = rng.uniform(1.3, 2.1, size=n)
    w1 = vmax / (reach * h * (a + b * ratio))
    w2 = w1 * ratio
    inner = a * np.sin(w1 * t[:, None] + p1) + b * np.sin(w2 * t[:, None] + p2)
    inner_d = a * w1 * np.cos(w1 * t[:, None] + p1) + b * w2 * np.cos(w2 * t[:, None] + p2)
    Q = mid + reach * h * np.sin(inner)
    QD = reach * h * np.cos(inner) * inner_d
    Q[:, ~j.movable] = mid[~j.movable]
    QD[:, ~j.movable] = 0.0
    return Q, QD
