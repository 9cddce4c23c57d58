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
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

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
