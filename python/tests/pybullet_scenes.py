"""PyBullet scenes: a second simulator, beside MuJoCo, for the default localizer.

A planar two-link leg (hinges about world z, no gravity in the plane, 1 kHz)
whose shin, a 0.30 x 0.04 x 0.04 m box, is driven by torque-controlled joints
into a fixed obstacle and kept pressed while the hip sweeps, so the contact
slides along the shin towards its tip. Obstacles:

* ``cylinder``: a fixed vertical cylinder (r = 2 cm);
* ``wall_edge``: the vertical edge of a thin fixed wall; the hip sweeps on
  until the shin's tip passes the edge, and then the shin's corner touches
  the wall's face.

The same leg is written as a URDF for velcontact, which sees only joint
positions and velocities (its own kinematics); PyBullet's contact points,
moved into the shin's frame and projected onto its box, are the ground
truth. PyBullet keeps a collision margin, so its points lie about 1 mm off
the surface: the projection removes that offset, not any error of the method.

Two more scenes:

* ``minitaur`` (:func:`simulate_minitaur`): pybullet_data's
  ``quadruped/minitaur.urdf`` as it ships, its front left shank pressed onto
  a stair's nose and slid along it, in the soft contact its URDF gives;
* the spatial case (:func:`simulate_fall`): the paper's Fig. 10, a free
  cylinder dropped onto a box's edge, pivoting on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pybullet as pb

if TYPE_CHECKING:
    import velcontact as vc

L1 = 0.25
SHIN = (0.30, 0.04, 0.04)


def urdf() -> str:
    """The leg, for PyBullet and velcontact alike."""
    return f"""<?xml version="1.0"?>
<robot name="planar_leg">
  <link name="base">
    <inertial><mass value="1"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="hip" type="continuous">
    <parent link="base"/><child link="thigh"/><axis xyz="0 0 1"/>
  </joint>
  <link name="thigh">
    <inertial><origin xyz="{L1 / 2} 0 0"/><mass value="0.3"/>
      <inertia ixx="2e-5" iyy="1.6e-3" izz="1.6e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="knee" type="continuous">
    <parent link="thigh"/><child link="shin"/><origin xyz="{L1} 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="shin">
    <inertial><origin xyz="{SHIN[0] / 2} 0 0"/><mass value="0.2"/>
      <inertia ixx="5e-5" iyy="1.5e-3" izz="1.5e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="{SHIN[0] / 2} 0 0"/>
      <geometry><box size="{SHIN[0]} {SHIN[1]} {SHIN[2]}"/></geometry></collision>
  </link>
</robot>
"""


@dataclass
class Run:
    """A simulated run sampled at 1 kHz."""

    t: np.ndarray  # (T,)
    q: np.ndarray  # (T, 2) [hip, knee]
    qd: np.ndarray  # (T, 2)
    in_contact: np.ndarray  # (T,) bool: PyBullet reports a contact point
    contact_link: np.ndarray  # (T, 3) truth in the shin frame, on the box (NaN outside contact)


def _project_on_box(p: np.ndarray) -> np.ndarray:
    """The point of the shin's box (link frame) nearest to ``p``, on its surface."""
    lo = np.array([0.0, -SHIN[1] / 2, -SHIN[2] / 2])
    hi = np.array([SHIN[0], SHIN[1] / 2, SHIN[2] / 2])
    q = np.clip(p, lo, hi)
    if np.all((p > lo) & (p < hi)):  # inside: out through the nearest face
        d = np.concatenate([p - lo, hi - p])
        k = int(np.argmin(d))
        q = p.copy()
        q[k % 3] = lo[k % 3] if k < 3 else hi[k % 3]
    return q


# Where the obstacle touches the shin's -y face at first contact.
Q_CONTACT = (0.0, 0.35)
S_CONTACT = 0.11
# Half the hip's sweep (rad) over the run.
HIP_SWEEP = 0.6
# The direction (world, rad) of the wall's face from its edge.
WALL_ANGLE = -2.68


def _obstacle(client: int, kind: str) -> int:
    q1, q2 = Q_CONTACT
    th = q1 + q2
    knee = np.array([L1 * np.cos(q1), L1 * np.sin(q1)])
    u = np.array([np.cos(th), np.sin(th)])
    v = np.array([-np.sin(th), np.cos(th)])
    e = knee + S_CONTACT * u - 0.5 * SHIN[1] * v  # the contact point on the -y face
    if kind == "cylinder":
        r = 0.02
        c = e - v * r
        shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=0.2, physicsClientId=client)
        return pb.createMultiBody(0, shape, basePosition=[c[0], c[1], 0.0], physicsClientId=client)
    if kind == "wall_edge":
        # A thin wall (1 cm thick, 30 cm deep) with a vertical edge at `e`.
        # Its face from that edge runs at WALL_ANGLE (world), below where
        # the shin ends its slide, so that once the shin's tip has passed
        # the edge the knee swings the tip's corner onto that face.
        half = np.array([0.15, 0.005, 0.1])
        d = np.array([np.cos(WALL_ANGLE), np.sin(WALL_ANGLE)])
        n = np.array([d[1], -d[0]])  # the face's outward normal, towards the shin
        c = e + d * half[0] - n * half[1]
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=client)
        orn = pb.getQuaternionFromEuler([0.0, 0.0, WALL_ANGLE])
        return pb.createMultiBody(
            0, shape, basePosition=[c[0], c[1], 0.0], baseOrientation=orn, physicsClientId=client
        )
    raise ValueError(kind)


def simulate(kind: str, duration: float = 2.0, friction: float = 0.0, tmp: Path | None = None) -> Run:
    """Runs the scene at 1 kHz; returns joint states, contact flags and the truth."""
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, 0, physicsClientId=client)
        pb.setTimeStep(1e-3, physicsClientId=client)
        pb.setPhysicsEngineParameter(numSolverIterations=100, physicsClientId=client)
        path = (tmp or Path("/tmp")) / "velcontact_planar_leg.urdf"
        path.write_text(urdf())
        leg = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
        obstacle = _obstacle(client, kind)
        shin = 1
        for link in (-1, 0, 1):
            pb.changeDynamics(
                leg, link, linearDamping=0.0, angularDamping=0.0, lateralFriction=friction, physicsClientId=client
            )
        pb.changeDynamics(obstacle, -1, lateralFriction=1.0, physicsClientId=client)
        q0 = [Q_CONTACT[0], Q_CONTACT[1] + 0.1]
        for j in (0, 1):
            pb.resetJointState(leg, j, q0[j], 0.0, physicsClientId=client)
        pb.setJointMotorControlArray(leg, [0, 1], pb.VELOCITY_CONTROL, forces=[0.0, 0.0], physicsClientId=client)
        steps = int(round(duration / 1e-3))
        ts, qs, qds, flags, pts = [], [], [], [], []
        for k in range(steps):
            t = k * 1e-3
            st = pb.getJointStates(leg, [0, 1], physicsClientId=client)
            q = np.array([s[0] for s in st])
            qd = np.array([s[1] for s in st])
            # The hip sweeps so that the contact slides towards the tip; the
            # knee is pushed past the obstacle and so pressed against it.
            hip_ref = HIP_SWEEP * (1.0 - np.cos(np.pi * min(t / duration, 1.0)))
            tau = [
                8.0 * (hip_ref - q[0]) - 0.8 * qd[0],
                -0.25 - 0.02 * qd[1],
            ]
            pb.setJointMotorControlArray(leg, [0, 1], pb.TORQUE_CONTROL, forces=tau, physicsClientId=client)
            pb.stepSimulation(physicsClientId=client)
            st = pb.getJointStates(leg, [0, 1], physicsClientId=client)
            ts.append(t + 1e-3)
            qs.append([s[0] for s in st])
            qds.append([s[1] for s in st])
            cps = pb.getContactPoints(leg, obstacle, shin, -1, physicsClientId=client)
            flags.append(bool(cps))
            if cps:
                ls = pb.getLinkState(leg, shin, computeForwardKinematics=True, physicsClientId=client)
                pos, orn = np.array(ls[4]), ls[5]
                r = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
                p = np.mean([c[5] for c in cps], axis=0)
                pts.append(_project_on_box(r.T @ (p - pos)))
            else:
                pts.append(np.full(3, np.nan))
        return Run(np.array(ts), np.array(qs), np.array(qds), np.array(flags), np.array(pts))
    finally:
        pb.disconnect(client)


def sustained(run: Run, margin: float = 0.01) -> np.ndarray:
    """Steps of sustained contact: in contact, at least ``margin`` s after the
    first contact began and ``margin`` s before the last one ended."""
    ic = run.in_contact
    out = np.zeros_like(ic)
    k = 0
    n = len(ic)
    while k < n:
        if not ic[k]:
            k += 1
            continue
        e = k
        while e < n and ic[e]:
            e += 1
        t0, t1 = run.t[k], run.t[e - 1]
        out[k:e] = (run.t[k:e] >= t0 + margin) & (run.t[k:e] <= t1 - margin)
        k = e
    return out


# pybullet_data's minitaur, loaded as it ships: its front left "R" shank
# (a 0.01 x 0.01 x 0.2 m box along its z, from the knee) on a stair's nose.
MINITAUR_SHANK = "lower_leg_front_leftR_link"
MINITAUR_JOINTS = ("motor_front_leftR_joint", "knee_front_leftR_link")
MINITAUR_BOX = (0.01, 0.01, 0.2)


def minitaur_urdf() -> Path:
    """The path of pybullet_data's unmodified ``quadruped/minitaur.urdf``."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "quadruped" / "minitaur.urdf"


def _project_on_shank(p: np.ndarray) -> np.ndarray:
    """The point of the minitaur shank's box (link frame) nearest to ``p``."""
    hx, hy, length = MINITAUR_BOX[0] / 2, MINITAUR_BOX[1] / 2, MINITAUR_BOX[2]
    lo = np.array([-hx, -hy, 0.0])
    hi = np.array([hx, hy, length])
    q = np.clip(p, lo, hi)
    if np.all((p > lo) & (p < hi)):
        d = np.concatenate([p - lo, hi - p])
        k = int(np.argmin(d))
        q = p.copy()
        q[k % 3] = lo[k % 3] if k < 3 else hi[k % 3]
    return q


def simulate_minitaur(duration: float = 2.0, stair_friction: float = 0.05, sweep: float = -1.2) -> Run:
    """The minitaur's front left shank pressed onto a stair's nose and slid
    along it towards its tip, at 1 kHz with gravity.

    The robot is fixed by its base, rolled by the 5 degrees its left chassis
    is tilted in the URDF so that the leg moves in the world's x-z plane,
    and the stair's nose runs along the world's y. The shank keeps the soft
    contact of its URDF (stiffness 1e4 N/m, damping 10): it sinks about
    0.3 mm into the stair. The stair is slippery (friction 0.05) so that the
    contact slides from 45 mm to about 170 mm along the shank. The motor
    joint follows a sweep, the knee is pushed onto the stair, and every
    other joint holds its position. ``Run.q`` and ``Run.qd`` are in the
    order of the velcontact model's joints."""
    import velcontact as vc

    path = minitaur_urdf()
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setTimeStep(1e-3, physicsClientId=client)
        orn = pb.getQuaternionFromEuler([-0.0872665, 0.0, 0.0])
        rob = pb.loadURDF(str(path), [0, 0, 0.5], orn, useFixedBase=True, physicsClientId=client)
        index = {
            pb.getJointInfo(rob, j, physicsClientId=client)[1].decode(): j
            for j in range(pb.getNumJoints(rob, physicsClientId=client))
        }
        motor, knee = (index[n] for n in MINITAUR_JOINTS)
        shank = knee  # PyBullet's link index is its parent joint's
        model = vc.RobotModel.from_urdf(str(path), package_dirs=[str(path.parent)])
        order = [index[n] for n in model.joint_names]
        qm0, qk0 = np.pi, -np.pi / 4
        pb.resetJointState(rob, motor, qm0, physicsClientId=client)
        pb.resetJointState(rob, knee, qk0, physicsClientId=client)
        ls = pb.getLinkState(rob, shank, computeForwardKinematics=True, physicsClientId=client)
        r = np.array(pb.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
        # The stair's nose touches the shank's +x face 50 mm from the knee.
        e = np.array(ls[4]) + 0.05 * r[:, 2] + 0.5 * MINITAUR_BOX[0] * r[:, 0]
        half = np.array([0.1, 0.02, 0.1])
        centre = e - half * np.array([1.0, 0.0, 1.0])
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=client)
        stair = pb.createMultiBody(0, shape, basePosition=centre.tolist(), physicsClientId=client)
        pb.changeDynamics(stair, -1, lateralFriction=stair_friction, physicsClientId=client)
        hold = [j for j in order if j not in (motor, knee)]
        for j in hold:
            pb.resetJointState(rob, j, 0.0, physicsClientId=client)
        pb.setJointMotorControlArray(
            rob, hold, pb.POSITION_CONTROL, targetPositions=[0.0] * len(hold), forces=[5.0] * len(hold),
            physicsClientId=client,
        )
        pb.resetJointState(rob, knee, qk0 - 0.1, physicsClientId=client)  # 0.1 rad off the stair
        pb.setJointMotorControlArray(rob, [motor, knee], pb.VELOCITY_CONTROL, forces=[0.0, 0.0], physicsClientId=client)
        steps = int(round(duration / 1e-3))
        ts, qs, qds, flags, pts = [], [], [], [], []
        for k in range(steps):
            t = k * 1e-3
            st = pb.getJointStates(rob, [motor, knee], physicsClientId=client)
            q = np.array([s[0] for s in st])
            qd = np.array([s[1] for s in st])
            ref = qm0 + sweep * 0.5 * (1.0 - np.cos(np.pi * min(t / duration, 1.0)))
            tau = [8.0 * (ref - q[0]) - 0.8 * qd[0], 0.3 - 0.02 * qd[1]]
            pb.setJointMotorControlArray(rob, [motor, knee], pb.TORQUE_CONTROL, forces=tau, physicsClientId=client)
            pb.stepSimulation(physicsClientId=client)
            st = pb.getJointStates(rob, order, physicsClientId=client)
            ts.append(t + 1e-3)
            qs.append([s[0] for s in st])
            qds.append([s[1] for s in st])
            cps = pb.getContactPoints(rob, stair, shank, -1, physicsClientId=client)
            flags.append(bool(cps))
            if cps:
                ls = pb.getLinkState(rob, shank, computeForwardKinematics=True, physicsClientId=client)
                r = np.array(pb.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
                p = np.mean([c[5] for c in cps], axis=0)
                pts.append(_project_on_shank(r.T @ (p - np.array(ls[4]))))
            else:
                pts.append(np.full(3, np.nan))
        return Run(np.array(ts), np.array(qs), np.array(qds), np.array(flags), np.array(pts))
    finally:
        pb.disconnect(client)


@dataclass
class Scene:
    """A simulated run with what velcontact needs to localize it."""

    kind: str
    run: Run
    model: vc.RobotModel
    link: str
    plane: tuple[int, int]  # the link-frame axes of its plane of motion

    def twists(self) -> np.ndarray:
        return self.model.link_twists(self.link, self.run.q, self.run.qd)

    def errors(self, est: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """In-plane error on the steps of ``mask`` (the offset along the
        motion plane's normal is unobservable for a planar link); 1 m where
        there is no estimate."""
        ax = list(self.plane)
        e = np.linalg.norm(est[mask][:, ax] - self.run.contact_link[mask][:, ax], axis=1)
        return np.where(np.isnan(e), 1.0, e)


KINDS = ("cylinder", "wall_edge", "minitaur")


def scene(kind: str, tmp: Path | None = None) -> Scene:
    """Simulates one of :data:`KINDS`."""
    import velcontact as vc

    if kind == "minitaur":
        path = minitaur_urdf()
        model = vc.RobotModel.from_urdf(str(path), package_dirs=[str(path.parent)])
        return Scene(kind, simulate_minitaur(), model, MINITAUR_SHANK, (0, 2))
    return Scene(kind, simulate(kind, tmp=tmp), vc.RobotModel.from_urdf_string(urdf()), "shin", (0, 1))


def oracle(sc: Scene, localizer, hold: float = 3e-3) -> np.ndarray:
    """The best any choice among the exact zero set could do: at each contact
    step the zero-set point nearest the truth, its last pick held through
    steps where none is within ``hold`` (m) of it (slips, a corner phase, a
    soft contact compressing while the link barely turns)."""
    tw = sc.twists()
    run = sc.run
    ax = list(sc.plane)
    out = np.full((len(run.t), 3), np.nan)
    last = None
    for k in range(len(run.t)):
        if not run.in_contact[k]:
            last = None
            continue
        z = localizer.candidates(tw[k]).zero_set_points
        if len(z):
            d = np.linalg.norm(z[:, ax] - run.contact_link[k, ax], axis=1)
            if d.min() <= hold or last is None:
                last = z[int(np.argmin(d))]
        if last is not None:
            out[k] = last
    return out


# The spatial case: the paper's Fig. 10 in PyBullet. A free cylinder
# (r = 2 cm, 15 cm long; a floating base with no joints for velcontact)
# falls onto the top edge of a fixed box, the line x = 0, z = 0.1 along y,
# with its axis across the edge and tilted down by 15 degrees, rolling about
# its axis: it pivots on the edge while the contact rolls around its side.
CYLINDER_RADIUS, CYLINDER_LENGTH = 0.02, 0.15


def cylinder_urdf() -> str:
    """The falling cylinder, for PyBullet and velcontact alike."""
    r, length = CYLINDER_RADIUS, CYLINDER_LENGTH
    i_xx = 0.2 * (3 * r * r + length * length) / 12
    i_zz = 0.2 * r * r / 2
    return f"""<?xml version="1.0"?>
<robot name="cylinder">
  <link name="cylinder">
    <inertial><mass value="0.2"/>
      <inertia ixx="{i_xx}" iyy="{i_xx}" izz="{i_zz}" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><cylinder radius="{r}" length="{length}"/></geometry></collision>
  </link>
</robot>
"""


@dataclass
class Fall:
    """A floating body's run sampled at 1 kHz."""

    t: np.ndarray  # (T,)
    base_pose: np.ndarray  # (T, 7) [x, y, z, qx, qy, qz, qw]
    base_twist: np.ndarray  # (T, 6) body twist [v; w] in the body frame
    in_contact: np.ndarray  # (T,)
    contact_world: np.ndarray  # (T, 3) mean contact point on the cylinder (NaN outside contact)


def simulate_fall(
    tilt_deg: float = 15.0, offset: float = 0.02, spin: float = 3.0, gap: float = 0.005,
    duration: float = 0.3, tmp: Path | None = None,
) -> Fall:
    """Drops the cylinder onto the box's edge: its side meets the edge at
    one point, ``offset`` m along its axis from its centre; ``spin`` (rad/s)
    rolls it about its axis. The truth is PyBullet's contact point on the
    cylinder (``positionOnA``), moved onto its surface in its frame."""
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setTimeStep(1e-3, physicsClientId=client)
        pb.setPhysicsEngineParameter(numSolverIterations=100, physicsClientId=client)
        box_shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.1, 0.1, 0.05], physicsClientId=client)
        box = pb.createMultiBody(0, box_shape, basePosition=[-0.1, 0.0, 0.05], physicsClientId=client)
        tau = np.radians(tilt_deg)
        a = np.array([np.cos(tau), 0.0, -np.sin(tau)])  # the axis, across the edge
        up = np.array([0.0, 0.0, 1.0])
        b = up - up.dot(a) * a
        b /= np.linalg.norm(b)
        rot = np.column_stack([np.cross(b, a), b, a])
        pos = np.array([0.0, 0.0, 0.1]) + up * gap + CYLINDER_RADIUS * b - offset * a
        path = (tmp or Path("/tmp")) / "velcontact_cylinder.urdf"
        path.write_text(cylinder_urdf())
        orn = _quat_from_matrix(rot)
        body = pb.loadURDF(str(path), pos.tolist(), orn, physicsClientId=client)
        for obj in (body, box):
            pb.changeDynamics(obj, -1, lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0,
                              linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        pb.resetBaseVelocity(body, [0.0, 0.0, 0.0], (rot @ np.array([0.0, 0.0, spin])).tolist(), physicsClientId=client)
        ts, poses, twists, flags, pts = [], [], [], [], []
        for k in range(int(round(duration / 1e-3))):
            pb.stepSimulation(physicsClientId=client)
            p, q = pb.getBasePositionAndOrientation(body, physicsClientId=client)
            v, w = pb.getBaseVelocity(body, physicsClientId=client)
            r = np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)
            ts.append((k + 1) * 1e-3)
            poses.append([*p, *q])
            twists.append(np.concatenate([r.T @ np.array(v), r.T @ np.array(w)]))
            cps = pb.getContactPoints(body, box, physicsClientId=client)
            flags.append(bool(cps))
            if cps:
                c = r.T @ (np.mean([cp[5] for cp in cps], axis=0) - np.array(p))
                c = _onto_cylinder(c)
                pts.append(np.array(p) + r @ c)
            else:
                pts.append(np.full(3, np.nan))
        return Fall(np.array(ts), np.array(poses), np.array(twists), np.array(flags), np.array(pts))
    finally:
        pb.disconnect(client)


def _quat_from_matrix(r: np.ndarray) -> list[float]:
    """[x, y, z, w] of a rotation matrix (Shepperd's method, w branch:
    the cylinder's start rotation is far from half a turn)."""
    w = 0.5 * np.sqrt(max(1.0 + np.trace(r), 1e-12))
    return [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]


def _onto_cylinder(c: np.ndarray) -> np.ndarray:
    """The point of the cylinder's side (body frame) radially nearest ``c``:
    PyBullet's points sit within its collision margin of the surface."""
    rho = np.hypot(c[0], c[1])
    out = c.copy()
    if rho > 0:
        out[:2] *= CYLINDER_RADIUS / rho
    return out
