"""Kinematics against Pinocchio (``pin`` from PyPI) on URDFs the project did
not write: the Solo-12 quadruped and the Panda arm of ``example-robot-data``,
fixed base and free-flyer, at random configurations, to 1e-9."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import velcontact as vc
from velcontact.types import Frame

ROBOTS = [
    ("solo_description/robots/solo12.urdf", ["FL_FOOT", "HR_FOOT", "FR_LOWER_LEG", "base_link"]),
    ("panda_description/urdf/panda.urdf", ["panda_hand_tcp", "panda_link5", "panda_leftfinger", "panda_rightfinger"]),
]
TOL = 1e-9


class Pair:
    """A velcontact model and the Pinocchio model of the same URDF, with the
    map between their configuration vectors."""

    def __init__(self, path: Path, floating: bool) -> None:
        self.vc = vc.RobotModel.from_urdf(path, floating_base=floating)
        if floating:
            self.pin = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        else:
            self.pin = pin.buildModelFromUrdf(str(path))
        self.data = self.pin.createData()
        self.floating = floating
        self.off_q, self.off_v = (7, 6) if floating else (0, 0)
        self.text = path.read_text()

    def pin_state(self, q: np.ndarray, qd: np.ndarray, base: np.ndarray | None = None, vb: np.ndarray | None = None):
        """Pinocchio's q, v for velcontact's q, qd (mimic joints follow their leader)."""
        pq = pin.neutral(self.pin)
        pv = np.zeros(self.pin.nv)
        if self.floating:
            pq[:7] = base
            pv[:6] = vb
        names = self.vc.joint_names
        for jid in range(1, self.pin.njoints):
            name = self.pin.names[jid]
            j = self.pin.joints[jid]
            if j.shortname() == "JointModelFreeFlyer":
                continue
            if name in names:
                i = names.index(name)
                val, vel = q[i], qd[i]
            else:  # a mimic joint: Pinocchio keeps it as an ordinary joint
                leader, mult, off = mimic_of(self.text, name)
                i = names.index(leader)
                val, vel = mult * q[i] + off, mult * qd[i]
            pq[j.idx_q] = val
            pv[j.idx_v] = vel
        return pq, pv

    def pin_columns(self, jac: np.ndarray) -> np.ndarray:
        """Pinocchio's (6, nv) joint columns folded into velcontact's order."""
        out = np.zeros((6, self.vc.nv))
        names = self.vc.joint_names
        for jid in range(1, self.pin.njoints):
            name = self.pin.names[jid]
            j = self.pin.joints[jid]
            if j.shortname() == "JointModelFreeFlyer":
                continue
            if name in names:
                out[:, names.index(name)] += jac[:, j.idx_v]
            else:
                leader, mult, _ = mimic_of(self.text, name)
                out[:, names.index(leader)] += mult * jac[:, j.idx_v]
        return out


def mimic_of(urdf: str, joint: str) -> tuple[str, float, float]:
    import xml.etree.ElementTree as ET

    for j in ET.fromstring(urdf).iter("joint"):
        if j.get("name") == joint:
            m = j.find("mimic")
            assert m is not None, joint
            return m.get("joint", ""), float(m.get("multiplier", 1)), float(m.get("offset", 0))
    raise KeyError(joint)


def random_state(rng: np.random.Generator, model: vc.RobotModel):
    lim = model.position_limits
    lo = np.where(np.isfinite(lim[:, 0]), lim[:, 0], -np.pi)
    hi = np.where(np.isfinite(lim[:, 1]), lim[:, 1], np.pi)
    q = rng.uniform(lo, hi)
    qd = rng.normal(size=model.nq) * 2.0
    return q, qd


def random_base(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    return np.concatenate([rng.uniform(-1, 1, 3), quat]), rng.normal(size=6)


@pytest.mark.parametrize("rel,links", ROBOTS)
def test_fixed_base_matches_pinocchio(erd: Path, rel: str, links: list[str]) -> None:
    pair = Pair(erd / rel, floating=False)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, qd = random_state(rng, pair.vc)
        pq, pv = pair.pin_state(q, qd)
        pin.forwardKinematics(pair.pin, pair.data, pq, pv)
        pin.updateFramePlacements(pair.pin, pair.data)
        pin.computeJointJacobians(pair.pin, pair.data, pq)
        for link in links:
            fid = pair.pin.getFrameId(link)
            np.testing.assert_allclose(pair.vc.link_pose(link, q), pair.data.oMf[fid].homogeneous, atol=TOL, rtol=0)
            frames: list[tuple[Frame, Any]] = [
                ("local", pin.LOCAL),
                ("world", pin.WORLD),
                ("local_world_aligned", pin.LOCAL_WORLD_ALIGNED),
            ]
            for frame, ref in frames:
                pj = pin.getFrameJacobian(pair.pin, pair.data, fid, ref)
                np.testing.assert_allclose(
                    pair.vc.body_jacobian(link, q, frame=frame), pair.pin_columns(pj), atol=TOL, rtol=0
                )
            v = pin.getFrameVelocity(pair.pin, pair.data, fid, pin.LOCAL)
            np.testing.assert_allclose(pair.vc.link_twist(link, q, qd), v.vector, atol=TOL, rtol=0)


@pytest.mark.parametrize("rel,links", ROBOTS)
def test_free_flyer_matches_pinocchio(erd: Path, rel: str, links: list[str]) -> None:
    pair = Pair(erd / rel, floating=True)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd = random_state(rng, pair.vc)
        base, vb = random_base(rng)
        pq, pv = pair.pin_state(q, qd, base, vb)
        pin.forwardKinematics(pair.pin, pair.data, pq, pv)
        pin.updateFramePlacements(pair.pin, pair.data)
        pin.computeJointJacobians(pair.pin, pair.data, pq)
        base_h = pin.XYZQUATToSE3(base).homogeneous
        for link in links:
            fid = pair.pin.getFrameId(link)
            ref = pair.data.oMf[fid].homogeneous
            np.testing.assert_allclose(pair.vc.link_pose(link, q, base_pose=base), ref, atol=TOL, rtol=0)
            np.testing.assert_allclose(pair.vc.link_pose(link, q, base_pose=base_h), ref, atol=TOL, rtol=0)
            # LOCAL Jacobian relative to the base: Pinocchio's joint columns.
            pj = pin.getFrameJacobian(pair.pin, pair.data, fid, pin.LOCAL)
            np.testing.assert_allclose(pair.vc.body_jacobian(link, q), pair.pin_columns(pj), atol=TOL, rtol=0)
            v = pin.getFrameVelocity(pair.pin, pair.data, fid, pin.LOCAL).vector
            np.testing.assert_allclose(
                pair.vc.link_twist(link, q, qd, base_pose=base, base_twist=vb), v, atol=TOL, rtol=0
            )
            np.testing.assert_allclose(
                pair.vc.link_twist(link, q, qd, base_pose=base_h, base_twist=vb), v, atol=TOL, rtol=0
            )


@pytest.mark.parametrize("rel,links", ROBOTS)
def test_batch_forms_match_pinocchio(erd: Path, rel: str, links: list[str]) -> None:
    pair = Pair(erd / rel, floating=True)
    rng = np.random.default_rng(2)
    T = 50
    states = [random_state(rng, pair.vc) for _ in range(T)]
    bases = [random_base(rng) for _ in range(T)]
    Q = np.array([s[0] for s in states])
    QD = np.array([s[1] for s in states])
    B = np.array([b[0] for b in bases])
    VB = np.array([b[1] for b in bases])
    link = links[0]
    poses = pair.vc.link_poses(link, Q, base_poses=B)
    twists = pair.vc.link_twists(link, Q, QD, base_poses=B, base_twists=VB)
    jacs = pair.vc.body_jacobians(link, Q)
    assert poses.shape == (T, 4, 4) and twists.shape == (T, 6) and jacs.shape == (T, 6, pair.vc.nv)
    fid = pair.pin.getFrameId(link)
    for t in range(T):
        pq, pv = pair.pin_state(Q[t], QD[t], B[t], VB[t])
        pin.forwardKinematics(pair.pin, pair.data, pq, pv)
        pin.updateFramePlacements(pair.pin, pair.data)
        np.testing.assert_allclose(poses[t], pair.data.oMf[fid].homogeneous, atol=TOL, rtol=0)
        np.testing.assert_allclose(
            twists[t], pin.getFrameVelocity(pair.pin, pair.data, fid, pin.LOCAL).vector, atol=TOL, rtol=0
        )
        pj = pin.computeFrameJacobian(pair.pin, pair.data, pq, fid, pin.LOCAL)
        np.testing.assert_allclose(jacs[t], pair.pin_columns(pj), atol=TOL, rtol=0)


def test_joint_order_is_urdf_document_order(erd: Path) -> None:
    import xml.etree.ElementTree as ET

    path = erd / "panda_description/urdf/panda.urdf"
    m = vc.RobotModel.from_urdf(path)
    expected = [
        j.get("name")
        for j in ET.parse(path).getroot().iter("joint")
        if j.get("type") in ("revolute", "continuous", "prismatic") and j.find("mimic") is None
    ]
    assert m.joint_names == expected
    assert m.nq == m.nv == 8
