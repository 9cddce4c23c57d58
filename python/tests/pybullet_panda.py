"""The MuJoCo Panda scenes of ``mujoco_panda`` in PyBullet: a second
simulator, with its own contact model (rigid, with a collision margin, on
the STL meshes' convex hulls), for the run-time estimator.

The same example-robot-data URDF and the same joint references (a point of
a link driven into a fixed sphere, then held still while the arm moves
through the joints that leave it so). The arm is torque-controlled here:
each step's motor torque is a joint PD on the reference plus PyBullet's
own inverse dynamics for gravity, and that torque is what the log holds
(no joint damping or link damping is left on, so the motor torque and the
contact are all that act besides gravity). PyBullet's contact points are
the truth, in the frame of the link they are on (``Run.point`` is NaN at a
step where one obstacle touches two links)."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb
from mujoco_panda import ARM, DT, GAINS, Obstacle, PandaScene, Run


def _urdf_for_pybullet(erd: Path) -> str:
    text = (erd / "panda_description" / "urdf" / "panda.urdf").read_text()
    # Collision meshes only (STL), by absolute path.
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    return text.replace("package://example-robot-data/robots/", str(erd) + "/")


class BulletPandaScene(PandaScene):
    """The Panda in PyBullet and its velcontact twin, from the same URDF."""

    def _simulate(
        self,
        targets: list[tuple[str, np.ndarray, np.ndarray]],
        obstacles: list[Obstacle],
        q0: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray,
    ) -> Run:
        client = pb.connect(pb.DIRECT)
        try:
            return self._run(client, targets, obstacles, q0, q_ref, qd_ref)
        finally:
            pb.disconnect(client)

    def _run(self, client, targets, obstacles, q0, q_ref, qd_ref) -> Run:
        m = self.model
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "panda.urdf"
            path.write_text(_urdf_for_pybullet(self.erd))
            robot = pb.loadURDF(
                str(path),
                useFixedBase=True,
                flags=pb.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=client,
            )
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setTimeStep(DT, physicsClientId=client)
        bodies = [
            pb.createMultiBody(
                0,
                pb.createCollisionShape(pb.GEOM_SPHERE, radius=ob.radius, physicsClientId=client),
                basePosition=list(ob.center),
                physicsClientId=client,
            )
            for ob in obstacles
        ]
        # Movable joints in URDF order (the arm's seven, then both fingers),
        # and every link's name by PyBullet index.
        movable, names = [], {-1: pb.getBodyInfo(robot, physicsClientId=client)[0].decode()}
        for j in range(pb.getNumJoints(robot, physicsClientId=client)):
            info = pb.getJointInfo(robot, j, physicsClientId=client)
            names[j] = info[12].decode()
            pb.changeDynamics(robot, j, linearDamping=0, angularDamping=0, jointDamping=0, physicsClientId=client)
            if info[2] != pb.JOINT_FIXED:
                movable.append(j)
        assert len(movable) == ARM + 2, movable
        # The second finger follows the first (the URDF's mimic).
        qs = np.r_[q0, q0[-1]]
        for j, x in zip(movable, qs):
            pb.resetJointState(robot, j, x, physicsClientId=client)
        # Torque control: the default velocity motors off.
        pb.setJointMotorControlArray(
            robot, movable, pb.VELOCITY_CONTROL, forces=[0.0] * len(movable), physicsClientId=client
        )
        kp = np.array([g[0] for g in GAINS])
        kv = np.array([g[1] for g in GAINS])
        steps = len(q_ref)
        t = np.arange(steps) * DT
        Q, QD, TAU = np.zeros((steps, m.nq)), np.zeros((steps, m.nv)), np.zeros((steps, m.nv))
        links, P, F = [], np.full((steps, 2, 3), np.nan), np.full((steps, 2, 3), np.nan)
        for k in range(steps):
            st = pb.getJointStates(robot, movable, physicsClientId=client)
            q = np.array([s[0] for s in st])
            qd = np.array([s[1] for s in st])
            ref = np.r_[q_ref[k], q_ref[k, -1]]
            vref = np.r_[qd_ref[k], qd_ref[k, -1]]
            grav = pb.calculateInverseDynamics(robot, list(q), [0.0] * len(q), [0.0] * len(q), physicsClientId=client)
            tau = kp * (ref - q) + kv * (vref - qd) + np.array(grav)
            pb.setJointMotorControlArray(robot, movable, pb.TORQUE_CONTROL, forces=list(tau), physicsClientId=client)
            # The log: the state the torque was computed from, the torque.
            Q[k], QD[k] = q[:-1], qd[:-1]
            TAU[k] = tau[:-1]
            TAU[k, -1] += tau[-1]
            pb.stepSimulation(physicsClientId=client)
            touched = []
            for slot, ob in enumerate(bodies):
                found: list[tuple[str, np.ndarray, np.ndarray]] = []
                for cp in pb.getContactPoints(robot, ob, physicsClientId=client):
                    if cp[9] <= 0.0:
                        # Within the collision margin but not pushing.
                        continue
                    li = cp[3]
                    link = names[li]
                    # The force on the link: along the normal from B (the
                    # obstacle) to A (the link), plus friction.
                    f = np.array(cp[7]) * cp[9] + np.array(cp[11]) * cp[10] + np.array(cp[13]) * cp[12]
                    pos = np.array(cp[5])
                    if li >= 0:
                        ls = pb.getLinkState(robot, li, computeForwardKinematics=True, physicsClientId=client)
                        x, quat = np.array(ls[4]), ls[5]
                    else:
                        x, quat = np.zeros(3), (0, 0, 0, 1)
                    R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
                    found.append((link, R.T @ (pos - x), f))
                    touched.append(link)
                # The obstacle's point in its link's frame (the contact may
                # slide onto another link), the mean of the pair's points,
                # their summed force; none when it touches two links at once.
                if found and len({lk for lk, _, _ in found}) == 1:
                    P[k, slot] = np.mean([pt for _, pt, _ in found], axis=0)
                    F[k, slot] = np.sum([f for _, _, f in found], axis=0)
            links.append("+".join(sorted(set(touched))))
        return Run(t, Q, QD, TAU, links, P, F, [tl[0] for tl in targets], np.zeros((steps, m.nv)))

