"""The run-time estimator in a control loop, on example-robot-data's Panda.

The arm moves through the joints that keep a point of link 6 in place (the
velocities lie in the null space of the point's Jacobian), and from t =
0.4 s that point is pushed with 8 N. Each tick the
estimator gets the joint positions, velocities and the motor torques (here
made from the model's own inverse dynamics less the contact's share) and
says whether the arm is touched, which link, where and how hard; no contact
flag is given.

Run after ``scripts/setup.sh``: ``.venv/bin/python examples/python/estimator_loop.py``.
"""

from __future__ import annotations

import numpy as np
import velcontact as vc
from robot_data import example_robot_data

model = vc.RobotModel.from_urdf(example_robot_data() / "panda_description" / "urdf" / "panda.urdf")
link = "panda_link6"
surface = vc.Surface.from_link(model, link)
c, n = surface.points[len(surface.points) // 3], surface.normals[len(surface.points) // 3]
force_link = -8.0 * n  # pushing into the link (link frame, N)

dt, steps, onset = 1e-3, 1400, 400
rng = np.random.default_rng(3)
q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.9, 0.8, 0.02])
Q, QD = np.zeros((steps, model.nq)), np.zeros((steps, model.nv))
freqs, phases = rng.uniform(0.3, 0.9, size=model.nv), rng.uniform(0, 6.3, size=model.nv)
for k in range(steps):
    J = model.point_jacobian(link, c, q, frame="world")
    null = np.eye(model.nv) - np.linalg.pinv(J) @ J  # motions that keep c still
    z = np.sin(2 * np.pi * freqs * k * dt + phases)
    z[-1] = 0.0  # the fingers stay
    QD[k] = 0.4 * null @ z
    Q[k] = q
    q = q + QD[k] * dt
TAU = np.zeros_like(QD)
for k in range(steps):
    qdd = (QD[k] - QD[k - 1]) / dt if k else np.zeros(model.nv)
    TAU[k] = model.rnea(Q[k], QD[k], qdd)
    if k >= onset:
        R = model.link_pose(link, Q[k])[:3, :3]
        TAU[k] -= model.point_jacobian(link, c, Q[k], frame="world").T @ (R @ force_link)
t = np.arange(steps) * dt

# --- README: estimator ---
estimator = vc.ContactEstimator(model, detect="effort")  # every link with collision geometry
for k in range(steps):  # the control loop: one step per tick
    for contact in estimator.step(Q[k], QD[k], t=t[k], tau=TAU[k]):
        contact.link, contact.point_world, contact.force, contact.flag  # and .normal, .std, .alternatives
out = vc.ContactEstimator(model, detect="effort").run(t, Q, QD, tau=TAU)  # a whole log in Rust: dict of arrays
# --- end ---

e = estimator.step(Q[-1], QD[-1], t=t[-1] + dt, tau=TAU[-1])[0]
err = np.linalg.norm(e.point - c)
force = e.force if e.force is not None else np.full(3, np.nan)
print(f"contact on {e.link} ({e.flag}), {err * 1e3:.1f} mm from the truth, force {np.round(force, 1)} N")
detected = out["step"][np.argmax(out["link"] != "")]
print(f"detected {(detected - onset) * dt * 1e3:.0f} ms after the push")
if e.link != link or err > 0.01:
    raise SystemExit("expected link 6 within 1 cm")
