"""The momentum observer on a contact simulated by MuJoCo: the planar arm of
``mujoco_scenes`` pressed into a fixed edge. The observer sees joint
positions, velocities and the actuator torques (joint damping included as a
known torque); its estimate is compared with MuJoCo's constraint torques
``J^T f``. The URDF twin carries MuJoCo's own inertias."""

from __future__ import annotations

import mujoco
import mujoco_scenes
import numpy as np
import velcontact as vc


def urdf_with_inertia(model: mujoco.MjModel) -> str:
    text = mujoco_scenes.URDF
    for name in ("upper", "fore"):
        i = model.body(name).id
        m, (ixx, iyy, izz), c = model.body_mass[i], model.body_inertia[i], model.body_ipos[i]
        assert np.allclose(model.body_iquat[i], [1, 0, 0, 0])
        inertial = (
            f'<inertial><origin xyz="{c[0]} {c[1]} {c[2]}"/><mass value="{m}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>'
        )
        text = text.replace(f'<link name="{name}">', f'<link name="{name}">{inertial}')
    return text


def test_observer_estimates_the_contact_torques() -> None:
    model = mujoco.MjModel.from_xml_string(mujoco_scenes.mjcf("edge"))
    data = mujoco.MjData(model)
    data.qpos[:] = [0.0, 0.45]
    robot = vc.RobotModel.from_urdf_string(urdf_with_inertia(model))
    obs = vc.MomentumObserver(robot, 100.0)
    est, truth, contact = [], [], []
    for _ in range(3000):
        data.ctrl[:] = [0.12 * np.sin(2 * np.pi * 0.8 * data.time), 0.0]
        mujoco.mj_step(model, data)
        # Motor torques plus the known joint damping; gravity is off in the scene.
        tau_m = data.qfrc_actuator + data.qfrc_passive
        est.append(obs.update(data.time, data.qpos.copy(), data.qvel.copy(), tau_m))
        truth.append(data.qfrc_constraint.copy())
        contact.append(data.ncon > 0)
    est, truth, contact = np.array(est), np.array(truth), np.array(contact)
    # Sustained contact, past the observer's time constant (10 ms) after impact.
    first = np.argmax(contact)
    window = np.arange(len(contact)) > first + 200
    sustained = window & contact
    assert sustained.sum() > 1000
    err = np.abs(est[sustained] - truth[sustained])
    scale = np.abs(truth[sustained]).max()
    assert scale > 0.1
    assert np.median(err) < 0.02 * scale, f"median error {np.median(err):.3g} against {scale:.3g} N m"
