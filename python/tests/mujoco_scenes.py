"""MuJoCo scenes for validating velocity-based localization.

A planar two-link arm (hinges about z, no gravity in the plane) whose second
link, a 0.2 x 0.02 x 0.02 m box, is driven by position servos into a fixed
obstacle and kept pressed while the first joint sweeps, so the contact slides
along the link. Obstacles: a fixed vertical edge (the corner of a box turned
45 degrees) or a fixed vertical cylinder. The same arm is written as a URDF
for velcontact, which sees only joint positions and velocities; MuJoCo's
contact points are the ground truth.

Contacts are frictionless (``condim="1"``), as in the paper's five-bar study:
MuJoCo's convex soft-contact model lets a *sliding frictional* contact move
apart along the normal at about ``mu * |v_t|`` (tens of mm/s of slip give
mm/s of normal velocity), which violates the rigid contact constraint that
velocity-based localization rests on, and would measure MuJoCo rather than
the method.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

L1 = 0.3
LINK2 = (0.2, 0.02, 0.02)

URDF = f"""<?xml version="1.0"?>
<robot name="planar_arm">
  <link name="base"/>
  <joint name="shoulder" type="continuous">
    <parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
  </joint>
  <link name="upper">
    <collision><origin xyz="{L1 / 2} 0 0"/><geometry><box size="{L1} 0.02 0.02"/></geometry></collision>
  </link>
  <joint name="elbow" type="continuous">
    <parent link="upper"/><child link="fore"/><origin xyz="{L1} 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="fore">
    <collision><origin xyz="{LINK2[0] / 2} 0 0"/><geometry><box size="{LINK2[0]} {LINK2[1]} {LINK2[2]}"/></geometry></collision>
  </link>
</robot>
"""


def _obstacle(kind: str, q_contact: tuple[float, float], s: float) -> str:
    """An obstacle touching the fore link's -y face at distance s along it, at q_contact."""
    q1, q2 = q_contact
    th = q1 + q2
    j2 = np.array([L1 * np.cos(q1), L1 * np.sin(q1)])
    u = np.array([np.cos(th), np.sin(th)])
    v = np.array([-np.sin(th), np.cos(th)])
    e = j2 + s * u - 0.5 * LINK2[1] * v  # the contact point on the -y face
    if kind == "edge":
        a = 0.03
        c = e - v * a * np.sqrt(2)
        ang = np.degrees(np.arctan2(v[1], v[0])) - 45.0
        return f'<geom name="obstacle" type="box" size="{a} {a} 0.1" pos="{c[0]} {c[1]} 0" euler="0 0 {ang}"/>'
    if kind == "cylinder":
        r = 0.03
        c = e - v * r
        return f'<geom name="obstacle" type="cylinder" size="{r} 0.1" pos="{c[0]} {c[1]} 0"/>'
    raise ValueError(kind)


def mjcf(kind: str) -> str:
    obstacle = _obstacle(kind, (0.0, 0.35), 0.11)
    return f"""
<mujoco model="planar_arm_{kind}">
  <option timestep="0.0005" gravity="0 0 0" integrator="implicitfast"/>
  <default><geom condim="1" solref="0.002 1" solimp="0.99 0.999 0.0001"/></default>
  <worldbody>
    {obstacle}
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 0 1" damping="0.02"/>
      <geom type="box" size="{L1 / 2} 0.01 0.01" pos="{L1 / 2} 0 0" mass="0.3" contype="0" conaffinity="0"/>
      <body name="fore" pos="{L1} 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" damping="0.02"/>
        <geom name="fore" type="box" size="{LINK2[0] / 2} {LINK2[1] / 2} {LINK2[2] / 2}" pos="{LINK2[0] / 2} 0 0" mass="0.2"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="shoulder" joint="shoulder" kp="20" kv="1"/>
    <position name="elbow" joint="elbow" kp="3" kv="0.3"/>
  </actuator>
</mujoco>
"""


@dataclass
class Run:
    """A simulated run sampled at 1 kHz."""

    t: np.ndarray  # (T,)
    q: np.ndarray  # (T, 2) [shoulder, elbow]
    qd: np.ndarray  # (T, 2)
    in_contact: np.ndarray  # (T,) bool
    contact_link: np.ndarray  # (T, 3) mean MuJoCo contact position in the fore link frame (NaN outside contact)


def simulate(kind: str, duration: float = 1.5, sample_every: int = 2) -> Run:
    model = mujoco.MjModel.from_xml_string(mjcf(kind))
    data = mujoco.MjData(model)
    data.qpos[:] = [0.0, 0.45]
    fore = model.body("fore").id
    fore_geom = model.geom("fore").id
    obstacle = model.geom("obstacle").id
    steps = int(round(duration / model.opt.timestep))
    ts, qs, qds, flags, pts = [], [], [], [], []
    for k in range(steps):
        t = data.time
        # Elbow pushed past the obstacle, shoulder sweeping: the contact slides.
        data.ctrl[:] = [0.12 * np.sin(2.0 * np.pi * 0.8 * t), 0.0]
        mujoco.mj_step(model, data)
        if k % sample_every:
            continue
        pos = []
        for i in range(data.ncon):
            c = data.contact[i]
            if {c.geom1, c.geom2} == {fore_geom, obstacle}:
                pos.append(c.pos.copy())
        ts.append(data.time)
        qs.append(data.qpos.copy())
        qds.append(data.qvel.copy())
        flags.append(bool(pos))
        if pos:
            r = data.xmat[fore].reshape(3, 3)
            p = np.mean(pos, axis=0)
            pts.append(r.T @ (p - data.xpos[fore]))
        else:
            pts.append(np.full(3, np.nan))
    return Run(np.array(ts), np.array(qs), np.array(qds), np.array(flags), np.array(pts))
