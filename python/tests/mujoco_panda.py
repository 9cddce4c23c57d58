"""MuJoCo scenes on example-robot-data's Panda as it ships (its STL
collision meshes): a fixed sphere that a chosen point of a chosen link is
driven into and then pressed against while the arm keeps moving through the
joints that leave that point still, so the contact slides and rolls. The
arm is position-servoed (MuJoCo's implicit joint servos and gravity
compensation, so the motor torques are the servos' plus gravity's); the
log holds what a real arm's would: joint positions, velocities and motor
torques, and no contact flag. MuJoCo's contacts are the truth."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import velcontact as vc

DT = 1e-3
# The table's cases (docs/ESTIMATOR.md): points whose obstacle is clear of
# the arm at the start and whose contact (on the mesh's convex hull) lies
# on the mesh: (link, fraction of the link's samples).
TABLE_CASES = [
    ("panda_link3", 0.5),
    ("panda_link3", 0.2),
    ("panda_link4", 0.7),
    ("panda_link4", 0.4),
    ("panda_link5", 0.3),
    ("panda_link5", 0.5),
    ("panda_link6", 0.3),
    ("panda_link6", 0.6),
    ("panda_link7", 0.3),
    ("panda_link7", 0.9),
]
Q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.9, 0.8, 0.02])
# Joint position servos (kp N m/rad, kv N m s/rad): arm, then both fingers.
GAINS = [(300, 30)] * 4 + [(100, 8), (60, 5), (30, 2)] + [(200, 5)] * 2
ARM = 7  # the arm's joints; the two finger joints are held


def _urdf_for_mujoco(erd: Path) -> str:
    text = (erd / "panda_description" / "urdf" / "panda.urdf").read_text()
    # MuJoCo reads STL, not the visual COLLADA files, and no package:// paths.
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = text.replace("package://example-robot-data/robots/", str(erd) + "/")
    return text.replace(
        '<robot name="panda">',
        '<robot name="panda"><mujoco><compiler strippath="false" discardvisual="true"/></mujoco>',
        1,
    )


@dataclass
class Obstacle:
    """A fixed sphere (world, m)."""

    center: np.ndarray
    radius: float


@dataclass
class Run:
    t: np.ndarray  # (T,)
    q: np.ndarray  # (T, nq)
    qd: np.ndarray  # (T, nv)
    tau: np.ndarray  # (T, nv) motor torques (actuator + known damping)
    link: list[str]  # (T,) the touched link per step, "" without contact ("+"-joined if two)
    point: np.ndarray  # (T, 2, 3) true contact points, link frames (NaN without)
    force: np.ndarray  # (T, 2, 3) contact forces on the links, world (N)
    links: list[str]  # the scene's target links, one per obstacle
    constraint: np.ndarray  # (T, nv) MuJoCo's constraint torques (the external torque)


class PandaScene:
    """The Panda in MuJoCo and its velcontact twin, from the same URDF."""

    def __init__(self, erd: Path) -> None:
        self.erd = erd
        self.urdf_text = _urdf_for_mujoco(erd)
        self.model = vc.RobotModel.from_urdf(erd / "panda_description" / "urdf" / "panda.urdf")

    def compile(self, obstacles: list[Obstacle]) -> mujoco.MjModel:
        spec = mujoco.MjSpec.from_string(self.urdf_text)
        spec.option.timestep = DT
        # Implicit joint damping: the position servos below are stiff.
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        for b in spec.bodies:
            b.gravcomp = 1.0  # gravity compensation, in qfrc_passive
        for g in spec.geoms:
            g.contype, g.conaffinity = 1, 2  # the arm touches obstacles, not itself
        for i, ob in enumerate(obstacles):
            spec.worldbody.add_geom(
                name=f"obstacle{i}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[ob.radius, 0, 0],
                pos=ob.center,
                contype=2,
                conaffinity=1,
                # MuJoCo's default soft contact.
                solref=[0.02, 1.0],
            )
        for j, (kp, kv) in zip(spec.joints, GAINS):
            a = spec.add_actuator()
            a.target = j.name
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            a.gainprm[0] = kp
            a.biasprm[:3] = [0.0, -kp, -kv]
            a.ctrllimited = False
        return spec.compile()

    def reference(
        self,
        targets: list[tuple[str, np.ndarray, np.ndarray]],
        q0: np.ndarray,
        rng,
        duration: float,
        approach: tuple[float, float],
        push: float,
        retract: float | None,
        slide: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint references: the targets' points (link frame) fixed, except
        along their world normals during the approach (``push`` m in) and
        the retraction; the rest of the motion in the points' null space.
        With ``slide``, after the approach only the normal velocity is
        held (zero): the link slides and rolls over the obstacle."""
        steps = int(round(duration / DT))
        m = self.model
        q = q0.copy()
        Q, QD = np.zeros((steps, m.nq)), np.zeros((steps, m.nv))
        freqs = rng.uniform(0.3, 0.9, size=(3, ARM))
        phases = rng.uniform(0, 2 * np.pi, size=(3, ARM))
        amps = rng.normal(size=(3, ARM))
        for k in range(steps):
            t = k * DT
            rows, rhs = [], []
            for link, c, n_link in targets:
                J = m.point_jacobian(link, c, q, frame="world")[:, :ARM]
                n_w = m.link_pose(link, q)[:3, :3] @ n_link
                speed = 0.0
                if approach[0] <= t < approach[1]:
                    speed = push / (approach[1] - approach[0])
                elif retract is not None and retract <= t < retract + 0.1:
                    speed = -2 * push / 0.1
                if slide and t >= approach[1] and speed == 0.0:
                    rows.append(n_w[None, :] @ J)
                    rhs.append(np.zeros(1))
                else:
                    rows.append(J)
                    rhs.append(speed * n_w)
            A = np.vstack(rows)
            b = np.concatenate(rhs)
            pinv = np.linalg.pinv(A)
            null = np.eye(ARM) - pinv @ A
            z = (amps * np.sin(2 * np.pi * freqs * t + phases)).sum(axis=0)
            z *= 0.35 / max(float(np.linalg.norm(z)), 1e-9)
            qd = np.zeros(m.nv)
            qd[:ARM] = pinv @ b + null @ z
            Q[k], QD[k] = q, qd
            q = q + qd * DT
        return Q, QD

    def plan(
        self,
        targets: list[tuple[str, np.ndarray, np.ndarray]],
        q0: np.ndarray,
        seed: int,
        duration: float,
        gap: float,
        push: float,
        radius: float,
        retract: float | None,
        slide: bool = False,
    ) -> tuple[list[Obstacle], np.ndarray, np.ndarray]:
        """The obstacles (``gap`` off each target point along its normal
        at ``q0``) and the joint references of :meth:`reference`."""
        rng = np.random.default_rng(seed)
        obstacles = []
        for link, c, n_link in targets:
            h = self.model.link_pose(link, q0)
            p, n_w = h[:3, :3] @ c + h[:3, 3], h[:3, :3] @ n_link
            obstacles.append(Obstacle(p + n_w * (radius + gap), radius))
        q_ref, qd_ref = self.reference(targets, q0, rng, duration, (0.3, 0.5), gap + push, retract, slide)
        return obstacles, q_ref, qd_ref

    def simulate(
        self,
        targets: list[tuple[str, np.ndarray, np.ndarray]],
        q0: np.ndarray,
        *,
        seed: int = 0,
        duration: float = 2.6,
        gap: float = 0.004,
        push: float = 0.012,
        radius: float = 0.03,
        retract: float | None = 2.4,
        slide: bool = False,
    ) -> Run:
        obstacles, Q_ref, QD_ref = self.plan(targets, q0, seed, duration, gap, push, radius, retract, slide)
        return self._simulate(targets, obstacles, q0, Q_ref, QD_ref)

    def _simulate(
        self,
        targets: list[tuple[str, np.ndarray, np.ndarray]],
        obstacles: list[Obstacle],
        q0: np.ndarray,
        Q_ref: np.ndarray,
        QD_ref: np.ndarray,
    ) -> Run:
        """The references played in MuJoCo (a subclass's simulator here)."""
        m = self.model
        # MuJoCo ignores the URDF's mimic tag: its second finger joint is
        # held like the first, and its torque enters the leader's.
        Q_ref = np.c_[Q_ref, Q_ref[:, -1]]
        QD_ref = np.c_[QD_ref, QD_ref[:, -1]]
        mm = self.compile(obstacles)
        d = mujoco.MjData(mm)
        d.qpos[:] = np.r_[q0, q0[-1]]
        steps = len(Q_ref)
        body_of = {mm.body(i).name: i for i in range(mm.nbody)}
        geom_link = [mm.body(mm.geom_bodyid[g]).name for g in range(mm.ngeom)]
        obstacle_geoms = {mm.geom(f"obstacle{i}").id: i for i in range(len(obstacles))}
        t = np.zeros(steps)
        Q, QD, TAU = np.zeros((steps, m.nq)), np.zeros((steps, m.nv)), np.zeros((steps, m.nv))
        links, P, F = [], np.full((steps, 2, 3), np.nan), np.full((steps, 2, 3), np.nan)
        f6 = np.zeros(6)
        CON = np.zeros((steps, m.nv))
        for k in range(steps):
            d.ctrl[:] = Q_ref[k]
            mujoco.mj_step(mm, d)
            t[k], Q[k], QD[k] = d.time, d.qpos[:-1], d.qvel[:-1]
            tau = d.qfrc_actuator + d.qfrc_passive
            TAU[k] = tau[:-1]
            TAU[k, -1] += tau[-1]
            CON[k] = d.qfrc_constraint[:-1]
            CON[k, -1] += d.qfrc_constraint[-1]
            touched = []
            for i in range(d.ncon):
                con = d.contact[i]
                g1, g2 = con.geom1, con.geom2
                if g1 not in obstacle_geoms and g2 not in obstacle_geoms:
                    continue
                slot = obstacle_geoms[g1] if g1 in obstacle_geoms else obstacle_geoms[g2]
                lg = g2 if g1 in obstacle_geoms else g1
                link = geom_link[lg]
                mujoco.mj_contactForce(mm, d, i, f6)
                frame = con.frame.reshape(3, 3)
                f_world = frame.T @ f6[:3]  # signed below
                b = body_of[link]
                R, x = d.xmat[b].reshape(3, 3), d.xpos[b]
                # On the link, the force pushes it away from the obstacle.
                if f_world @ (con.pos - obstacles[slot].center) < 0:
                    f_world = -f_world
                pt = R.T @ (con.pos - x)
                if np.isnan(P[k, slot, 0]):
                    P[k, slot], F[k, slot] = pt, f_world
                else:  # several contact points on one pair: their mean, summed force
                    P[k, slot] = 0.5 * (P[k, slot] + pt)
                    F[k, slot] += f_world
                touched.append(link)
            links.append("+".join(sorted(set(touched))))
        return Run(t, Q, QD, TAU, links, P, F, [tl[0] for tl in targets], CON)

    def simulate_sample(self, link: str, fraction: float, **kw) -> Run:
        """A press on the sample at ``fraction`` of the link's samples, from Q0."""
        s = vc.Surface.from_link(self.model, link)
        i = int(fraction * len(s.points))
        return self.simulate([(link, s.points[i], s.normals[i])], Q0, push=0.003, **kw)


def noisy(run: Run, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """16-bit encoders, 1e-3 rad/s velocity noise, 1% torque noise (of each
    joint's largest torque)."""
    rng = np.random.default_rng(seed)
    q = run.q + rng.normal(size=run.q.shape) * 2 * np.pi / 2**16
    qd = run.qd + rng.normal(size=run.qd.shape) * 1e-3
    tau = run.tau + rng.normal(size=run.tau.shape) * 0.01 * np.abs(run.tau).max(axis=0)
    return q, qd, tau


def step_rows(out: dict, steps) -> tuple[np.ndarray, int]:
    """Each step's estimate, as a row of ``out``: its first live row (not
    the report of a contact lost), else its first row; and how many of the
    steps report more than one live contact."""
    live = (out["link"] != "") & (out["flag"] != "lost")
    rows, extra = [], 0
    for k in steps:
        at = np.where(out["step"] == k)[0]
        alive = at[live[at]]
        rows.append(alive[0] if len(alive) else at[0])
        extra += len(alive) > 1
    return np.array(rows), extra


def stepwise_metrics(model: vc.RobotModel, run: Run, out: dict, after: float = 0.15) -> dict:
    """Over the steps of sustained contact on one link at a time (from
    ``after`` s past the impact; the link may change as the contact slides
    from one to the next), against that step's link and point: the share
    on the right link, the point errors there, the share not detected (and
    the largest force among those), the ambiguous share of the detected,
    the share reported and not flagged ambiguous yet wrong (other link, or
    over 2 cm), and the share that report more than one contact. A step's
    estimate is its first live row (not the report of a contact lost)."""
    truth = np.array([lk != "" for lk in run.link])
    onset = int(np.argmax(truth))
    single = [
        k
        for k in range(len(run.link))
        if truth[k] and "+" not in run.link[k] and k > onset + after / DT and not np.isnan(run.point[k, 0, 0])
    ]
    rows, extra = step_rows(out, single)
    names = out["link"][rows]
    pairs = {(n, run.link[k]) for n, k in zip(names, single) if n}
    bodies = {p: same_body(model, *p) for p in pairs}
    right = np.array([bool(n) and bodies[n, run.link[k]] for n, k in zip(names, single)])
    truth_w = np.array([model.link_pose(run.link[k], run.q[k]) @ np.r_[run.point[k, 0], 1.0] for k in single])[:, :3]
    err = np.linalg.norm(out["point_world"][rows] - truth_w, axis=1)
    # A "lost" row reports the end of a contact, not where it is.
    found = (names != "") & (out["flag"][rows] != "lost")
    sure = found & (out["flag"][rows] != "ambiguous")
    wrong = ~right | (err > 0.02)
    force = np.linalg.norm(run.force[single, 0], axis=1)
    return {
        "steps": len(single),
        "links": sorted({run.link[k] for k in single}),
        "right": right.mean(),
        "median": float(np.median(err[right])) if right.any() else np.nan,
        "p95": float(np.percentile(err[right], 95)) if right.any() else np.nan,
        "ambiguous": 1 - sure[found].mean(),
        # Not detected (no contact reported), and the largest force then.
        "missed": 1 - found.mean(),
        "missed_force": float(force[~found].max()) if (~found).any() else 0.0,
        "sure_wrong": (sure & wrong).mean(),
        "sure_wrong_steps": [k for k, b in zip(single, sure & wrong) if b],
        # Steps that report more than one contact (the first live row is
        # the step's estimate above).
        "extra": extra / len(single),
    }


def same_body(model: vc.RobotModel, a: str, b: str) -> bool:
    """Whether links ``a`` and ``b`` move as one (a fixed joint between)."""
    rng = np.random.default_rng(1)
    rel = []
    for _ in range(2):
        q = rng.uniform(-1, 1, size=model.nq)
        rel.append(np.linalg.inv(model.link_pose(a, q)) @ model.link_pose(b, q))
    return bool(np.allclose(rel[0], rel[1], atol=1e-9))


def sustained_metrics(model: vc.RobotModel, run: Run, out: dict, link: str, after: float = 0.15) -> dict:
    """Detection delay, and over the steps of sustained contact (from
    ``after`` s past the impact): the right link (any link rigidly attached
    to it counts: MuJoCo merges them), the world point error on those
    steps, the force error, the ambiguous share, the share of steps
    that are not flagged ambiguous yet wrong (other link, or over 2 cm),
    and the share of steps that report more than one contact. A step's
    estimate is its first live row (not the report of a contact lost)."""
    truth = np.array([lk != "" for lk in run.link])
    onset = int(np.argmax(truth))
    step = out["step"]
    found = out["link"] != ""
    delay = (step[np.argmax(found)] - onset) * DT if found.any() else np.inf
    sustained = np.where(truth & (np.arange(len(truth)) > onset + after / DT))[0]
    rows, extra = step_rows(out, sustained)
    names = out["link"][rows]
    bodies = {n: same_body(model, n, link) for n in set(names) if n}
    right = np.array([bool(n) and bodies[n] for n in names])
    poses = [model.link_pose(link, run.q[k]) for k in sustained]
    truth_w = np.array([h[:3, :3] @ run.point[k, 0] + h[:3, 3] for h, k in zip(poses, sustained)])
    err = np.linalg.norm(out["point_world"][rows] - truth_w, axis=1)
    ferr = np.linalg.norm(out["force"][rows] - run.force[sustained, 0], axis=1)
    sure = out["flag"][rows] != "ambiguous"
    wrong = ~right | (err > 0.02)
    return {
        "delay": delay,
        "right": right.mean(),
        "median": float(np.median(err[right])) if right.any() else np.nan,
        "p95": float(np.percentile(err[right], 95)) if right.any() else np.nan,
        "force": float(np.nanmedian(ferr)) if np.isfinite(ferr).any() else np.nan,
        "ambiguous": 1 - sure.mean(),
        "sure_wrong": (sure & wrong).mean(),
        "extra": extra / len(sustained),
        "err": err,
        "right_rows": right,
        "sure": sure,
        "force_err": ferr,
    }
