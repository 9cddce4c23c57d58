"""Side by side from Python: one ``link_twist`` call against Pinocchio's
``forwardKinematics`` + ``computeFrameJacobian`` (and + ``getFrameVelocity``),
and the batch form against a Python loop. Prints a table in ns per call.

    .venv/bin/python benches/python/compare_kinematics.py
"""

from __future__ import annotations

import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin
import velcontact as vc

ROOT = Path(__file__).resolve().parents[2]


def best(stmt, number: int = 20000, repeat: int = 7) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number * 1e9


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'robot':8} {'call':52} {'ns/call':>9}")
    for name, link in [("solo12", "FL_FOOT"), ("panda", "panda_hand_tcp")]:
        path = ROOT / "tests" / "fixtures" / f"{name}.urdf"
        m = vc.RobotModel.from_urdf(path)
        pm = pin.buildModelFromUrdf(str(path))
        pd = pm.createData()
        fid = pm.getFrameId(link)
        q = rng.uniform(-1, 1, m.nq)
        qd = rng.normal(size=m.nq)
        pq = pin.neutral(pm)
        pq[: m.nq] = q if pm.nq == m.nq else pq[: m.nq]
        pv = np.zeros(pm.nv)
        rows = [
            ("velcontact link_twist", lambda: m.link_twist(link, q, qd)),
            ("velcontact body_jacobian", lambda: m.body_jacobian(link, q)),
            (
                "pinocchio forwardKinematics + computeFrameJacobian",
                lambda: (pin.forwardKinematics(pm, pd, pq), pin.computeFrameJacobian(pm, pd, pq, fid, pin.LOCAL)),
            ),
            (
                "pinocchio forwardKinematics(q, v) + getFrameVelocity",
                lambda: (pin.forwardKinematics(pm, pd, pq, pv), pin.getFrameVelocity(pm, pd, fid, pin.LOCAL)),
            ),
        ]
        for label, fn in rows:
            print(f"{name:8} {label:52} {best(fn):9.0f}")
        T = 10000
        Q = rng.uniform(-1, 1, (T, m.nq))
        QD = rng.normal(size=(T, m.nq))
        per = best(lambda: m.link_twists(link, Q, QD), number=5) / T
        print(f"{name:8} {'velcontact link_twists, per step (T = 10000)':52} {per:9.0f}")


if __name__ == "__main__":
    main()
