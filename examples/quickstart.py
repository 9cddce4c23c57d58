"""Python quick start: the bundled five-bar from motor encoders alone.

Run after ``scripts/setup.sh``: ``.venv/bin/python examples/quickstart.py``.
"""

from pathlib import Path

import numpy as np
import velcontact as vc

urdf = Path(__file__).resolve().parent / "fivebar" / "fivebar.urdf"
model = vc.RobotModel.from_urdf(urdf)
# The URDF is a tree; close the loop at the distal tips, solving the knees.
model.add_loop_closure("distal_a", [0.15, 0, 0], "distal_b", [0.15, 0, 0], ["knee_a", "knee_b"])
names = model.joint_names
ia, ib, ka, kb = (names.index(n) for n in ("motor_a", "motor_b", "knee_a", "knee_b"))

q = np.zeros(model.nq)
q[ka], q[kb] = -1.2, 1.2  # warm start on the knees-out branch
q[ia], q[ib] = 1.0, -0.8  # motor encoders (rad)
q = model.solve_loop(q)
qd = np.zeros(model.nv)
qd[ia], qd[ib] = 0.5, -0.2  # motor velocities (rad/s)
qd = model.solve_loop_velocities(q, qd)

print("velcontact Python quick start: the five-bar of examples/fivebar/, its loop closed from the motor encoders")
print(f"  motors (rad): a = {q[ia]:.3f}, b = {q[ib]:.3f}; knees solved (rad): a = {q[ka]:.4f}, b = {q[kb]:.4f}")
pose = model.link_pose("foot", q)
twist = model.link_twist("foot", q, qd)  # [v; w] in the foot frame
print("  foot position (m, world):", np.round(pose[:3, 3], 6))
print("  foot body twist [v; w] (m/s; rad/s, foot frame):", np.round(twist, 6))
# Algorithm 1's quantity for a point c with normal n on the link: n . (v + w x c)
c, n = np.array([0.0, 0.005, 0.0]), np.array([0.0, 1.0, 0.0])
normal_velocity = float(n @ (twist[:3] + np.cross(twist[3:], c)))
print("  normal velocity n . (v + w x c) of the foot's top face point (m/s):", normal_velocity)
