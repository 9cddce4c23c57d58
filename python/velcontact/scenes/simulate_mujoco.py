"""A scene played in MuJoCo: the second simulator, so that no figure of
the table rests on one contact model. The robot, the control law and the
scripts are PyBullet's (:mod:`.simulate`): the same URDF as the
simulator gets it (:mod:`.urdf`), loaded by MuJoCo's URDF importer
(every link its own body, no visuals, joint damping, friction loss and
armature zeroed as in PyBullet, the URDF's inertials as given), computed
torque on MuJoCo's own mass matrix and bias forces, and the scripts
planned on the PyBullet world (the obstacles' clearance there).

MuJoCo's contact is soft by design: rigid here is a 2 ms time constant
(``solref`` 0.002, critically damped, the smallest MuJoCo advises at a
1 ms step) with an impedance rising from 0 at first touch (0.2 mm in at
10 N); a soft obstacle's stiffness and damping (N/m, N s/m) become
MuJoCo's direct ``solref`` (-k/m, -d/m) with ``m`` the effective mass
of the target point along its normal at the script's first pose, the
same spring for the mass the contact moves (1.3 mm in at 10 N for
5 kN/m, as in PyBullet). Friction 0.5 (sliding only, ``condim`` 3). The
obstacle's parameters rule its contacts (``priority``: MuJoCo would
otherwise mix them with the link's defaults). The robot's links touch
obstacles, not each other.

Truth from MuJoCo's contacts with each obstacle (``mj_contactForce``):
the link carrying the most normal force, the normal-force-weighted mean
of its contact points taken to the link's surface (MuJoCo puts a point
midway through the penetration), the mean outward normal, and the summed
force on the link. MuJoCo ignores the URDF's ``mimic``: a follower is its
own joint, servoed on its leader's reference as in PyBullet."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .plan import DT, Obstacle
from .simulate import Raw, Script, Simulator, quat_xyzw
from .urdf import SimUrdf

#: Rigid contact: MuJoCo's reference time constant (s) and damping ratio,
#: and an impedance that grows from 0 at first touch to 0.95 at 1 mm in
#: (``solimp``): MuJoCo's default of 0.9 at first touch makes a sliding
#: contact with friction bounce (two steps at 30 N, six apart, at a
#: 10 N press); from 0 it holds at 0.4 mm in.
RIGID_SOLREF = (0.002, 1.0)
RIGID_SOLIMP = (0.0, 0.95, 0.001, 0.5, 2.0)
#: A soft obstacle's impedance: constant, so its spring is the one asked.
SOFT_SOLIMP = (0.0, 0.95, 0.002, 0.5, 2.0)
FRICTION = 0.5
OBSTACLE_GROUP = 2  # contype/conaffinity bit of the obstacles (the robot's is 1)


def mujoco_urdf(text: str) -> str:
    """The simulator's URDF with MuJoCo's compiler options: paths kept
    (the meshes are resolved to absolute files), visuals dropped, every
    link its own body (``fusestatic`` off: the truth is per link), the
    inertials as given (none computed from geometry)."""
    root = ET.fromstring(text)
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.Element("mujoco")
    ET.SubElement(
        mj,
        "compiler",
        strippath="false",
        discardvisual="true",
        fusestatic="false",
        inertiafromgeom="false",
        balanceinertia="false",
    )
    root.insert(0, mj)
    return ET.tostring(root, encoding="unicode")


class MujocoWorld(Simulator):
    """The robot in MuJoCo, with the joint maps between the simulator and
    the velcontact model; obstacles are compiled into the model for each
    play."""

    def _open(self, sim: SimUrdf, urdf_path: Path) -> None:
        import mujoco

        self.mj = mujoco
        try:
            self.spec_text = mujoco_urdf(sim.text)
            self.mm = self._compile([], None)
        except ValueError as e:  # MuJoCo's compiler errors
            raise ValueError(f"{urdf_path}: MuJoCo cannot load this URDF: {e}") from e
        mm = self.mm
        self.names, self.prismatic, self.qadr, self.dadr = [], [], [], []
        for j in range(mm.njnt):
            jt = int(mm.jnt_type[j])
            if jt not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ValueError(f"{urdf_path}: joint {mm.joint(j).name!r}: MuJoCo made it a free or ball joint")
            self.names.append(mm.joint(j).name)
            self.prismatic.append(jt == int(mujoco.mjtJoint.mjJNT_SLIDE))
            self.qadr.append(int(mm.jnt_qposadr[j]))
            self.dadr.append(int(mm.jnt_dofadr[j]))
        if mm.nv != len(self.names):
            raise ValueError(f"{urdf_path}: MuJoCo's model has {mm.nv} dofs for {len(self.names)} joints")
        self._map_joints(sim.mimic)
        self.d = mujoco.MjData(mm)
        self._check_frames()

    def _compile(self, obstacles: list[Obstacle], solref: list[tuple[float, float]] | None):
        mujoco = self.mj
        spec = mujoco.MjSpec.from_string(self.spec_text)
        spec.option.timestep = DT
        spec.option.gravity = [0.0, 0.0, -9.81]
        for j in spec.joints:
            j.damping = np.zeros(3)
            j.frictionloss = 0.0
            j.armature = 0.0
        for g in spec.geoms:
            g.contype, g.conaffinity = 1, OBSTACLE_GROUP  # obstacles, not each other
            g.friction = [FRICTION, 0.0, 0.0]
            g.condim = 3
        for i, ob in enumerate(obstacles):
            x, y, z, w = quat_xyzw(ob.axes)
            kind = {
                "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
                "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
            }.get(ob.shape, mujoco.mjtGeom.mjGEOM_BOX)
            size = {
                "sphere": [ob.half[0], 0.0, 0.0],
                "cylinder": [ob.half[0], ob.half[2], 0.0],
            }.get(ob.shape, list(ob.half))
            spec.worldbody.add_geom(
                name=f"velcontact_obstacle{i}",
                type=kind,
                size=[float(v) for v in size],
                pos=[float(v) for v in ob.center],
                quat=[w, x, y, z],
                contype=OBSTACLE_GROUP,
                conaffinity=1,
                friction=[FRICTION, 0.0, 0.0],
                condim=3,
                priority=1,  # its contact parameters, not a mix with the link's
                solref=list(solref[i]) if solref else list(RIGID_SOLREF),
                solimp=list(SOFT_SOLIMP if self.soft is not None else RIGID_SOLIMP),
            )
        return spec.compile()

    def close(self) -> None:
        pass

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        d = self.d
        d.qpos[self.qadr] = self.to_sim(q)
        d.qvel[self.dadr] = self.to_sim_velocity(qd)
        self.mj.mj_forward(self.mm, d)

    def _check_frames(self) -> None:
        """MuJoCo's body frames equal the model's links' (the truth's points
        are taken to the link frame through the model)."""
        rng = np.random.default_rng(0)
        q = rng.uniform(-0.5, 0.5, size=self.model.nq)
        self.reset(q, np.zeros(self.model.nv))
        for b in range(1, self.mm.nbody):
            name = self.mm.body(b).name
            if name not in self.model.link_names:
                continue
            h = self.model.link_pose(name, q)
            if np.linalg.norm(self.d.xpos[b] - h[:3, 3]) > 1e-6:
                raise RuntimeError(f"link {name!r}: MuJoCo's frame is not the URDF's ({self.d.xpos[b]} vs {h[:3, 3]})")

    def _solref(self, script: Script) -> list[tuple[float, float]]:
        """Each obstacle's ``solref``: rigid, or the soft spring over the
        target point's effective mass (see the module doc)."""
        if self.soft is None:
            return [RIGID_SOLREF] * len(script.obstacles)
        k, c = self.soft
        m = self.model
        q0 = script.q_ref[0]
        minv = np.linalg.inv(m.mass_matrix(q0))
        out = []
        for tg in script.targets[: len(script.obstacles)]:
            J = m.point_jacobian(tg.link, tg.point, q0, frame="world")
            n = m.link_pose(tg.link, q0)[:3, :3] @ tg.normal
            jn = J.T @ n
            mass = 1.0 / max(float(jn @ minv @ jn), 1e-9)
            out.append((-k / mass, -c / mass))
        return out

    def play(self, script: Script) -> Raw:
        """Runs the script (see :class:`Script`); the log starts after its
        preroll."""
        mujoco = self.mj
        mm = self._compile(script.obstacles, self._solref(script))
        d = mujoco.MjData(mm)
        self.mm, self.d = mm, d
        me = self.model_error
        steps = len(script.q_ref)
        Q, QD, TAU, tl, tp, tn, tf, split = self._begin(script, len(self.names))
        slot_of = {mm.geom(f"velcontact_obstacle{i}").id: i for i in range(len(script.obstacles))}
        link_of = [mm.body(mm.geom_bodyid[g]).name for g in range(mm.ngeom)]
        body_id = {mm.body(b).name: b for b in range(mm.nbody)}
        Ma = np.zeros(mm.nv)
        pre = int(round(script.preroll / DT))
        removed = False
        for k in range(-pre, steps):
            kk = max(k, 0)
            if script.remove_at is not None and not removed and k * DT >= script.remove_at:
                for g in slot_of:
                    mm.geom_contype[g] = mm.geom_conaffinity[g] = 0
                removed = True
            # The control callback's place: positions and velocities
            # processed (mass matrix, bias, contacts), forces not yet.
            mujoco.mj_step1(mm, d)
            q, qd = d.qpos[self.qadr].copy(), d.qvel[self.dadr].copy()
            qm = self.from_sim(q)
            acc, ff = self._servo(script, kk, k, q, qd, qm)
            # Computed torque on MuJoCo's own dynamics: M a + c(q, qd).
            full = np.zeros(mm.nv)
            full[self.dadr] = acc
            mujoco.mj_mulM(mm, d, Ma, full)
            tau = (Ma + d.qfrc_bias)[self.dadr] + ff
            applied = tau.copy()
            if me is not None:
                applied -= me.coulomb * np.tanh(qd / 5e-3) + me.viscous * qd
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[self.dadr] = applied
            d.xfrc_applied[:] = 0.0
            push = self._pusher(script, kk, qm)
            if push is not None:
                tg, pw, fw = push
                b = body_id[tg.link]
                # MuJoCo applies a body's force at its centre of mass.
                d.xfrc_applied[b, :3] = fw
                d.xfrc_applied[b, 3:] = np.cross(pw - d.xipos[b], fw)
                if k >= 0:
                    tl[k, 0] = tg.link
                    tp[k, 0], tn[k, 0], tf[k, 0] = tg.point, tg.normal, fw
            mujoco.mj_step2(mm, d)  # the constraint forces of state k, then the step
            if k >= 0:
                Q[k], QD[k], TAU[k] = q, qd, tau
                for slot in range(len(script.obstacles)):
                    if self._contact_truth(d, slot_of, link_of, qm, k, slot, tl, tp, tn, tf):
                        split[k, slot] = True
                self._touched(script, k, tl, tp, tn)
        notes = {
            **script.notes,
            "flange": self.flange,
            "split_steps": int(split.sum()),
            "depth_m": self.depth,
            "simulator": "mujoco",
        }
        return Raw(list(self.names), Q, QD, TAU, tl, tp, tn, tf, notes, split)

    def _contact_truth(self, d, slot_of, link_of, qm, k, slot, tl, tp, tn, tf) -> bool:
        """Writes step ``k``'s truth of one obstacle from MuJoCo's contacts
        at that state (what ``mj_step2`` solved and integrated);
        returns whether its contact was split into patches."""
        mujoco = self.mj
        f6 = np.zeros(6)
        per: dict[str, list[tuple[float, np.ndarray, np.ndarray, np.ndarray, float]]] = {}
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            if slot_of.get(g1) == slot:
                lg, sign = g2, -1.0  # the normal points from the obstacle to the link
            elif slot_of.get(g2) == slot:
                lg, sign = g1, 1.0
            else:
                continue
            mujoco.mj_contactForce(self.mm, d, i, f6)
            if f6[0] <= 0.0:
                continue
            frame = con.frame.reshape(3, 3)
            out = sign * frame[0]  # the link's outward normal
            # The force on geom2 is along +normal: on the link, -out.
            f = -(frame.T @ f6[:3]) if sign > 0 else frame.T @ f6[:3]
            p = con.pos - 0.5 * con.dist * out  # the link's surface point
            per.setdefault(link_of[lg], []).append((float(f6[0]), p, out, f, float(con.dist)))
        if not per:
            return False
        link = max(per, key=lambda lk: sum(c[0] for c in per[lk]))
        cps = per[link]
        self.depth = max(self.depth, -min(c[4] for c in cps))
        return self._record(
            link,
            np.array([c[0] for c in cps]),
            np.array([c[1] for c in cps]),
            np.array([c[2] for c in cps]),
            np.asarray(sum(c[3] for c in cps), dtype=float),
            qm,
            (k, slot),
            (tl, tp, tn, tf),
        )


__all__ = ["MujocoWorld", "mujoco_urdf"]
