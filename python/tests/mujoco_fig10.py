"""The paper's Fig. 10 scene in MuJoCo: a free cylinder falling onto the
edge of a fixed box. The cylinder is a floating body for velcontact (a URDF
with one link and no joints); MuJoCo's free-joint state gives its pose and
body twist, and MuJoCo's contact points are the ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

RADIUS, LENGTH = 0.02, 0.15

URDF = f"""<?xml version="1.0"?>
<robot name="cylinder">
  <link name="cylinder">
    <collision><geometry><cylinder radius="{RADIUS}" length="{LENGTH}"/></geometry></collision>
  </link>
</robot>
"""


def mjcf(friction: float) -> str:
    return f"""
<mujoco model="fig10">
  <option timestep="0.0002" gravity="0 0 -9.81" integrator="implicitfast"/>
  <default><geom solref="0.001 1" solimp="0.99 0.999 0.0001" friction="{friction} 0.005 0.0001"/></default>
  <worldbody>
    <geom name="box" type="box" size="0.1 0.1 0.05" pos="-0.1 0 0.05"/>
    <body name="cylinder" pos="0 0 0.2">
      <freejoint/>
      <geom name="cylinder" type="cylinder" size="{RADIUS} {LENGTH / 2}" mass="0.2"/>
    </body>
  </worldbody>
</mujoco>
"""


@dataclass
class Fall:
    t: np.ndarray  # (T,)
    base_pose: np.ndarray  # (T, 7) [x, y, z, qx, qy, qz, qw]
    base_twist: np.ndarray  # (T, 6) body twist [v; w] in the cylinder frame
    in_contact: np.ndarray  # (T,)
    contact_world: np.ndarray  # (T, 3) mean MuJoCo contact position (NaN outside contact)


def simulate(friction: float = 1.0, tilt_deg: float = 15.0, yaw_deg: float = 40.0, offset: float = 0.02,
             spin: float = 0.0, drop_speed: float = 0.0, gap: float = 0.0005, tip: float = 0.0, slide: float = 0.0,
             duration: float = 0.3, sample_every: int = 5) -> Fall:
    """Drops the cylinder onto the box's top edge (the line x = 0, z = 0.1).
    Its axis points `yaw_deg` from +x in the horizontal plane and descends
    `tilt_deg` towards +x, so the part over the box is higher and the side
    meets the edge at one point, `offset` m along the axis from the centre.
    `spin` (rad/s) rolls it about its axis."""
    model = mujoco.MjModel.from_xml_string(mjcf(friction))
    data = mujoco.MjData(model)
    body = model.body("cylinder").id
    cyl = model.geom("cylinder").id
    box = model.geom("box").id
    phi, tau = np.radians(yaw_deg), np.radians(tilt_deg)
    a = np.array([np.cos(phi) * np.cos(tau), np.sin(phi) * np.cos(tau), -np.sin(tau)])
    up = np.array([0.0, 0.0, 1.0])
    b = up - up.dot(a) * a
    b /= np.linalg.norm(b)
    rot = np.column_stack([np.cross(b, a), b, a])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    edge = np.array([0.0, 0.0, 0.1])
    data.qpos[:3] = edge + up * gap + RADIUS * b - offset * a
    data.qpos[3:7] = quat
    # Linear velocity (world): the drop, and `slide` along the edge (+y).
    data.qvel[:3] = [0.0, slide, -drop_speed]
    # Angular velocity (body frame): `spin` about the axis, `tip` about the
    # body x axis (perpendicular to the axis, horizontal).
    data.qvel[3:6] = [tip, 0.0, spin]
    ts, poses, twists, flags, pts = [], [], [], [], []
    for k in range(int(round(duration / model.opt.timestep))):
        mujoco.mj_step(model, data)
        if k % sample_every:
            continue
        pos = [c.pos.copy() for c in data.contact[: data.ncon] if {c.geom1, c.geom2} == {cyl, box}]
        q = data.qpos
        r = data.xmat[body].reshape(3, 3)
        ts.append(data.time)
        poses.append([q[0], q[1], q[2], q[4], q[5], q[6], q[3]])
        # Free joint: linear velocity in the world, angular in the body frame.
        twists.append(np.concatenate([r.T @ data.qvel[:3], data.qvel[3:6]]))
        flags.append(bool(pos))
        pts.append(np.mean(pos, axis=0) if pos else np.full(3, np.nan))
    return Fall(np.array(ts), np.array(poses), np.array(twists), np.array(flags), np.array(pts))
