"""The paper's baselines on example-robot-data's Panda: the torque-based
method (Sec. III-B) fed by the momentum observer, the position-based
method (Sec. III-A), and the signal tools for encoder velocities.

A force of 5 N pushes on link 6 at a point of its surface while the arm
pivots about that point (sustained contact); the joint torques are made by
inverse dynamics, as a torque-controlled arm would measure them.

Run after ``scripts/setup.sh``: ``.venv/bin/python examples/python/baselines.py``.
"""

from __future__ import annotations

import numpy as np
import velcontact as vc
from robot_data import example_robot_data

model = vc.RobotModel.from_urdf(example_robot_data() / "panda_description" / "urdf" / "panda.urdf")
link = "panda_link6"
surface = vc.Surface.from_link(model, link, spacing=0.004)
k_c = len(surface) // 2
c, n = surface.points[k_c], surface.normals[k_c]  # the contact (link frame)

# A pivot about c (joint velocities in the null space of c's Jacobian),
# with the contact force -5 n (pushing into the link) on the joints.
dt, steps = 1e-3, 400
rng = np.random.default_rng(3)
t = np.arange(steps) * dt
Q, QD = np.zeros((steps, model.nq)), np.zeros((steps, model.nv))
q = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.8, 0.8, 0.0])
direction = rng.normal(size=model.nv)
for k in range(steps):
    _, _, vt = np.linalg.svd(model.point_jacobian(link, c, q, frame="world"))
    null = vt[3:].T
    direction = 0.97 * direction + 0.25 * rng.normal(size=model.nv)
    qd = null @ (null.T @ direction)
    Q[k], QD[k] = q, 0.5 * qd / np.linalg.norm(qd)
    q = q + QD[k] * dt
QDD = np.gradient(QD, dt, axis=0)
TAU_EXT = np.array([model.point_jacobian(link, c, Q[k], frame="local").T @ (-5.0 * n) for k in range(steps)])
TAU_M = np.array([model.rnea(Q[k], QD[k], QDD[k]) for k in range(steps)]) - TAU_EXT
LINK_POSES = model.link_poses(link, Q)  # (T, 4, 4)
in_contact = np.ones(steps, dtype=bool)

# --- README: baselines ---
tau_ext = vc.MomentumObserver(model, gain=50.0).run(t, Q, QD, TAU_M)            # (T, nv) estimates of tau_ext
torque = vc.TorqueLocalizer(model, link, surface, friction=0.5).localize(Q[-1], tau_ext[-1])
torque["point"], torque["force"], torque["status"]                              # link frame; "determined"
pos_est, counts = vc.PositionLocalizer(surface).localize_series(LINK_POSES, in_contact, t, window=10)
model.mass_matrix(Q[0]), model.bias_forces(Q[0], QD[0]), model.rnea(Q[0], QD[0], QDD[0])
QD_enc = vc.signal.finite_difference(vc.signal.quantize(Q, 16), t)              # 16-bit encoders, differenced
QD_filt = vc.signal.LowPass(2, 142.0, 1000.0, channels=model.nv).filter(QD_enc)
# --- end ---

exact = vc.TorqueLocalizer(model, link, surface, friction=0.5).localize(Q[-1], TAU_EXT[-1])
print(f"momentum observer: |tau_ext error| at the end {np.linalg.norm(tau_ext[-1] - TAU_EXT[-1]):.3f} N m")
print(f"torque method on the true tau_ext: point error {np.linalg.norm(exact['point'] - c) * 1e3:.2f} mm")
print(f"torque method on the observer's: point error {np.linalg.norm(torque['point'] - c) * 1e3:.2f} mm, "
      f"force {np.round(torque['force'], 2)} N (true {np.round(-5.0 * n, 2)})")
ok = ~np.isnan(pos_est[:, 0])
print(f"position method: median error {np.median(np.linalg.norm(pos_est[ok] - c, axis=1)) * 1e3:.2f} mm")
print(f"velocities from 16-bit encoders: RMS error {np.sqrt(np.mean((QD_filt[50:] - QD[50:]) ** 2)):.3f} rad/s")
assert np.linalg.norm(exact["point"] - c) < 1e-3
