"""A real robot as it ships: example-robot-data's Solo-12 quadruped, its
kinematics from numpy arrays, and Algorithm 1's candidates on a leg.

Run after ``scripts/setup.sh``: ``.venv/bin/python examples/python/robot_model.py``.
"""

from __future__ import annotations

import numpy as np
import velcontact as vc
from robot_data import example_robot_data

urdf = example_robot_data() / "solo_description" / "robots" / "solo12.urdf"
rng = np.random.default_rng(0)

# --- README: robot ---
model = vc.RobotModel.from_urdf(urdf, floating_base=True)  # package:// meshes: found in the URDF's own package
model.joint_names                      # q order: URDF document order, mimic joints excluded
q, qd = np.zeros(model.nq), np.ones(model.nv)
model.link_pose("FL_FOOT", q, base_pose=[0, 0, 0.3, 0, 0, 0, 1])      # (4, 4) world-from-link
model.link_jacobian("FL_FOOT", q, frame="local")                      # (6, nv), rows [v; w]; "world", "local_world_aligned"
model.link_twist("FL_FOOT", q, qd, base_pose=np.eye(4), base_twist=np.zeros(6))  # (6,) [v; w]
Q, QD = rng.normal(size=(1000, model.nq)), rng.normal(size=(1000, model.nv))
model.link_twists("FL_FOOT", Q, QD)    # (T, 6) from (T, nq) arrays, GIL released, all cores
# --- end ---

# --- README: candidates ---
surface = vc.Surface.from_link(model, "FL_LOWER_LEG", spacing=0.002)  # or planar_from_link, from_mesh, rectangle
loc = vc.VelocityLocalizer(surface)            # untuned: exact zero sets, motion-relative threshold
twist = model.link_twist("FL_LOWER_LEG", q, qd, base_twist=[0.1, 0, 0, 0, 0.5, 0])
c = loc.candidates(twist)                      # Algorithm 1 (twist_before=...: eq. 9 at first contact)
c.clusters[0].point, c.zero_set_points         # link frame (m)
# --- end ---

print(f"Solo-12: nq = {model.nq}, {len(surface)} samples on FL_LOWER_LEG")
print(f"candidates: {len(c.zero_set_points)} zero-set points in {len(c.clusters)} clusters")
cn = np.einsum("ij,ij->i", c.zero_set_normals, twist[:3] + np.cross(twist[3:], c.zero_set_points))
assert np.abs(cn).max() < 1e-9, "every zero-set point has zero normal velocity"
print(f"largest |c_n| on the zero set: {np.abs(cn).max():.1e} m/s")
