"""Rigid-body dynamics against Pinocchio on example-robot-data URDFs, fixed
base and free-flyer: mass matrix (CRBA), bias forces and inverse dynamics
(RNEA) to 1e-9."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from test_pinocchio import ROBOTS, Pair, mimic_of, random_base, random_state

TOL = 1e-9


def velocity_map(pair: Pair) -> np.ndarray:
    """P with Pinocchio's v = P [V_base; qd] (mimic joints follow their leader)."""
    names = pair.vc.joint_names
    off_ours, off_pin = (6, 6) if pair.floating else (0, 0)
    P = np.zeros((pair.pin.nv, off_ours + pair.vc.nv))
    P[:off_pin, :off_ours] = np.eye(off_pin)
    for jid in range(1, pair.pin.njoints):
        j = pair.pin.joints[jid]
        if j.shortname() == "JointModelFreeFlyer":
            continue
        name = pair.pin.names[jid]
        if name in names:
            P[j.idx_v, off_ours + names.index(name)] = 1.0
        else:
            leader, mult, _ = mimic_of(pair.text, name)
            P[j.idx_v, off_ours + names.index(leader)] = mult
    return P


@pytest.mark.parametrize("floating", [False, True])
@pytest.mark.parametrize("rel,links", ROBOTS)
def test_dynamics_match_pinocchio(erd: Path, rel: str, links: list[str], floating: bool) -> None:
    pair = Pair(erd / rel, floating=floating)
    P = velocity_map(pair)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, qd = random_state(rng, pair.vc)
        base, vb = random_base(rng)
        pq, pv = pair.pin_state(q, qd, base, vb)
        full_qd = np.concatenate([vb, qd]) if floating else qd
        qdd = rng.normal(size=full_qd.shape)
        bp = base if floating else None
        M = pin.crba(pair.pin, pair.data, pq)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(pair.vc.mass_matrix(q), P.T @ M @ P, atol=TOL, rtol=0)
        nle = pin.nonLinearEffects(pair.pin, pair.data, pq, pv)
        np.testing.assert_allclose(pair.vc.bias_forces(q, full_qd, base_pose=bp), P.T @ nle, atol=TOL, rtol=0)
        tau = pin.rnea(pair.pin, pair.data, pq, pv, P @ qdd)
        np.testing.assert_allclose(pair.vc.rnea(q, full_qd, qdd, base_pose=bp), P.T @ tau, atol=TOL, rtol=0)
        # The identity RNEA = M qdd + bias, independently of Pinocchio.
        np.testing.assert_allclose(
            pair.vc.rnea(q, full_qd, qdd, base_pose=bp),
            pair.vc.mass_matrix(q) @ qdd + pair.vc.bias_forces(q, full_qd, base_pose=bp),
            atol=1e-9,
        )


def test_scaled_inertia_scales_the_mass_matrix(erd: Path) -> None:
    import velcontact as vc

    m = vc.RobotModel.from_urdf(erd / "solo_description/robots/solo12.urdf")
    q = np.linspace(-0.5, 0.5, m.nq)
    doubled = m.with_scaled_inertia(np.full(m.num_bodies, 2.0))
    np.testing.assert_allclose(doubled.mass_matrix(q), 2 * m.mass_matrix(q), rtol=1e-12)
    with pytest.raises(vc.ShapeError):
        m.with_scaled_inertia([1.0])
