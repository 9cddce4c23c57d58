"""A contact on a real robot, as it ships: example-robot-data's Panda arm.

Its link 5 (a convex STL mesh) rests on a fixed point of the world while the
arm keeps moving through the joints that leave that point still: the
velocities lie in the null space of the point's Jacobian, so the point
sticks (sustained contact). The spatial pipeline (Algorithm 1's candidate
curves, collapsed over time by the particle filter) finds it from the joint
states alone, and the script prints its error.

Run after ``scripts/setup.sh``: ``.venv/bin/python examples/python/panda_contact.py``.
"""

from __future__ import annotations

import numpy as np
import velcontact as vc
from robot_data import example_robot_data

urdf = example_robot_data() / "panda_description" / "urdf" / "panda.urdf"
# Its meshes are package://example-robot-data/... paths: found in the
# package the URDF lies in, with no package_dirs.
model = vc.RobotModel.from_urdf(urdf)
surface = vc.Surface.from_link(model, "panda_link5", spacing=0.004)

# The contact: a sample of link 5's surface, in the link frame (m).
rng = np.random.default_rng(7)
c = surface.points[len(surface.points) // 3]
n = surface.normals[len(surface.points) // 3]

dt, steps, approach = 1e-3, 600, 20
q = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.8, 0.8] + [0.0] * (model.nq - 7))
Q, QD = np.zeros((steps, model.nq)), np.zeros((steps, model.nv))
direction = rng.normal(size=model.nv)
for k in range(steps):
    J = model.point_jacobian("panda_link5", c, q, frame="world")  # (3, nv): velocity of c
    if k < approach:
        # Before the contact the link moves into the obstacle: a translation
        # along the contact's outward normal n (eq. 9: c_n(t0-) > 0).
        jb = model.link_jacobian("panda_link5", q, frame="local")  # (6, nv), rows [v; w]
        qd = np.linalg.pinv(jb) @ np.concatenate([0.05 * n, np.zeros(3)])
    else:
        # In contact: the arm moves on through the joints that keep c still.
        _, _, vt = np.linalg.svd(J)
        null = vt[3:].T  # (nv, nv - 3)
        direction = 0.97 * direction + 0.25 * rng.normal(size=model.nv)
        qd = null @ (null.T @ direction)
        qd *= 0.6 / max(float(np.linalg.norm(qd)), 1e-12)
    Q[k], QD[k] = q, qd
    q = q + qd * dt

in_contact = np.arange(steps) >= approach
t = np.arange(steps) * dt
# --- README: spatial ---
sl = vc.SpatialLocalizer(model, "panda_link5", surface, seed=1)  # motion_model="mixture" if it may slide
est_world = sl.localize_series(Q, QD, in_contact, t=t)  # (T, 3) world; base_poses=, base_twists= for a floating base
# --- end ---

hm = model.link_pose("panda_link5", Q[-1])  # (4, 4) world-from-link
truth_world = hm[:3, :3] @ c + hm[:3, 3]
err = np.linalg.norm(est_world[-1] - truth_world)
print(f"Panda link 5, {len(surface)} surface samples, {steps} steps at 1 kHz")
print("contact (world, mm):  ", np.round(truth_world * 1e3, 2))
print("estimate (world, mm): ", np.round(est_world[-1] * 1e3, 2))
print(f"error at the last step: {err * 1e3:.2f} mm")
if err > 1e-3:
    raise SystemExit(f"error {err * 1e3:.1f} mm, expected under 1 mm")
