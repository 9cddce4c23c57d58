"""The paper's five-bar study scene (Sec. V-A, Table I, Fig. 5) in MuJoCo.

Links of 0.08, 0.15, 0.15 and 0.08 m on coaxial motors (l5 = 0), 0.1 kg
each, in the vertical x-y plane under gravity 9.81 m/s^2 along -y. The loop
is closed by an equality constraint between the two distal tips. A PD
position controller at 500 Hz (Kp = 0.5, Kd = 0.04) commands the leg's
major axis from its start to the x axis, into a frictionless point contact
at (0.05, 0.09) m (a fixed rod along z, 1 mm in radius). MuJoCo steps at
4000 Hz, the rate at which the study samples the encoders.

`simulate()` returns the true motor and knee angles and velocities at
4000 Hz, the commanded torques, MuJoCo's contact flag and contact point.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

L1, L2 = 0.08, 0.15
MASS = 0.1
CONTACT = (0.05, 0.09)
KP, KD = 0.5, 0.04
RATE, CONTROL_RATE = 4000, 500
URDF = Path(__file__).resolve().parents[1] / "examples" / "fivebar" / "fivebar.urdf"


def mjcf(spread: float, contact: tuple[float, float] = CONTACT, radius: float = 0.001) -> str:
    """The scene. The distal links collide with the rod only (contype 0,
    conaffinity 1), not with each other where they meet at the foot."""
    box = "0.005 0.005"
    chains = "".join(
        f"""    <body name="proximal_{side}">
      <joint name="motor_{side}" type="hinge" axis="0 0 1"/>
      <geom type="box" size="{L1 / 2} {box}" pos="{L1 / 2} 0 0" mass="{MASS}"/>
      <body name="distal_{side}" pos="{L1} 0 0">
        <joint name="knee_{side}" type="hinge" axis="0 0 1"/>
        <geom name="distal_{side}" type="box" size="{L2 / 2} {box}" pos="{L2 / 2} 0 0" mass="{MASS}" contype="0" conaffinity="1"/>
      </body>
    </body>
"""
        for side in "ab"
    )
    return f"""
<mujoco model="fivebar">
  <option timestep="{1.0 / RATE}" gravity="0 -9.81 0" integrator="implicitfast"/>
  <default>
    <joint damping="0" armature="0"/>
    <geom contype="0" conaffinity="0" condim="1" solref="0.002 1" solimp="0.95 0.99 0.0001"/>
  </default>
  <worldbody>
    <geom name="rod" type="cylinder" size="{radius} 0.02" pos="{contact[0]} {contact[1]} 0" contype="1" conaffinity="1"/>
{chains}  </worldbody>
  <equality>
    <connect body1="distal_a" body2="distal_b" anchor="{L2} 0 0" solref="0.0005 1" solimp="0.9999 0.9999 0.0001"/>
  </equality>
  <actuator>
    <motor joint="motor_a" gear="1" ctrllimited="false"/>
    <motor joint="motor_b" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>
"""


def closed_loop(theta: float, spread: float) -> np.ndarray:
    """Joint angles [motor_a, knee_a, motor_b, knee_b] of the leg with major
    axis at `theta` and motors at theta +- spread (foot farther out)."""
    qa, qb = theta + spread, theta - spread
    a = L1 * np.array([np.cos(qa), np.sin(qa)])
    b = L1 * np.array([np.cos(qb), np.sin(qb)])
    d = np.linalg.norm(b - a)
    u = (b - a) / d
    h = np.sqrt(L2**2 - d**2 / 4)
    m = a + u * d / 2
    perp = np.array([-u[1], u[0]])
    foot = max(m + perp * h, m - perp * h, key=np.linalg.norm)
    ka = np.arctan2(*(foot - a)[::-1]) - qa
    kb = np.arctan2(*(foot - b)[::-1]) - qb
    return np.array([qa, ka, qb, kb])


@dataclass
class Run:
    """A simulated run sampled at 4000 Hz."""

    t: np.ndarray  # (T,) s
    q: np.ndarray  # (T, 4) [motor_a, knee_a, motor_b, knee_b]
    qd: np.ndarray  # (T, 4)
    tau: np.ndarray  # (T, 2) commanded motor torques [a, b]
    in_contact: np.ndarray  # (T,) bool
    contact: np.ndarray  # (T, 3) MuJoCo's contact point (world; NaN outside contact)
    link: str  # the link in contact


def simulate(duration: float = 0.4, theta0: float = np.radians(110), spread: float = np.radians(60),
             contact: tuple[float, float] = CONTACT, radius: float = 0.001,
             sweep: tuple[float, float] | None = None) -> Run:
    """Starts with the major axis at `theta0`, commands it to the x axis,
    into the rod of `radius` at `contact` (m). `sweep = (amplitude rad,
    frequency Hz)` swings the commanded major axis below the x axis and back
    (always past the obstacle, so the link stays pressed on it), and the
    link slides and rolls along a round obstacle (the DD Hand experiment)."""
    model = mujoco.MjModel.from_xml_string(mjcf(spread, contact, radius))
    data = mujoco.MjData(model)
    q0 = closed_loop(theta0, spread)
    for name, v in zip(["motor_a", "knee_a", "motor_b", "knee_b"], q0):
        data.qpos[model.joint(name).qposadr[0]] = v
    adr = [model.joint(n).qposadr[0] for n in ["motor_a", "knee_a", "motor_b", "knee_b"]]
    vadr = [model.joint(n).dofadr[0] for n in ["motor_a", "knee_a", "motor_b", "knee_b"]]
    target = np.array([spread, -spread])  # major axis on x
    rod = model.geom("rod").id
    geoms = {model.geom("distal_a").id: "distal_a", model.geom("distal_b").id: "distal_b"}
    n = int(round(duration * RATE))
    every = RATE // CONTROL_RATE
    ts, qs, qds, taus, flags, pts, links = [], [], [], [], [], [], set()
    tau = np.zeros(2)
    for k in range(n):
        if k % every == 0:
            if sweep is not None:
                th = -sweep[0] * 0.5 * (1 - np.cos(2 * np.pi * sweep[1] * data.time))
                target = np.array([spread + th, -spread + th])
            qm = data.qpos[[adr[0], adr[2]]]
            qdm = data.qvel[[vadr[0], vadr[2]]]
            tau = KP * (target - qm) - KD * qdm
        data.ctrl[:] = tau
        mujoco.mj_step(model, data)
        pos = []
        for i in range(data.ncon):
            c = data.contact[i]
            pair = {c.geom1, c.geom2}
            if rod in pair:
                other = (pair - {rod}).pop()
                links.add(geoms.get(other, "?"))
                pos.append(c.pos.copy())
        ts.append(data.time)
        qs.append(data.qpos[adr].copy())
        qds.append(data.qvel[vadr].copy())
        taus.append(tau.copy())
        flags.append(bool(pos))
        pts.append(np.mean(pos, axis=0) if pos else np.full(3, np.nan))
    link = links.pop() if len(links) == 1 else ("distal_b" if not links else "mixed")
    return Run(np.array(ts), np.array(qs), np.array(qds), np.array(taus), np.array(flags), np.array(pts), link)


if __name__ == "__main__":
    r = simulate()
    k0 = int(np.argmax(r.in_contact))
    print(
        f"contact on {r.link} at t = {r.t[k0]:.4f} s, point {r.contact[k0]},"
        f" in contact {r.in_contact.mean():.2f} of the run"
    )
    print("contact after 0.1 s:", r.contact[min(k0 + 400, len(r.t) - 1)])
