"""A scene played in PyBullet: the robot of the simulator's URDF
(:mod:`.urdf`), torque-controlled on the plan's references (:mod:`.plan`),
touched by fixed obstacles or a pusher, at 1 kHz.

Control: computed torque on the simulated robot's own dynamics
(PyBullet's inverse dynamics of ``kp e + kd e'``, 6 Hz and critically
damped, so any robot tracks without tuning), plus ``J_c^T n f`` to press
each target into its obstacle with ``f`` N; while a target presses, the
servo's acceleration is projected off its normal (``J_n a = 0``), so the
contact force is the press and not the servo fighting the surface. The
press acts where the link touches (the last step's contact on it: in a
slide the contact moves over the link) and, for the kinds that approach
their obstacle, from the first touch (a force controller's switch on
contact), so the servo never drives the link into it. The log's effort is that
motor torque; joint friction of the condition's model error acts besides
it and is not logged. A pusher is a force applied at a point fixed to the
link (a hand that moves with it), along the link's inward normal.

Truth comes from PyBullet's contact points that push (within its
collision margin but not pushing is no contact), grouped per obstacle: the
link carrying the most normal force, the normal-force-weighted mean point
in that link's frame (the centre of pressure of a line or face contact),
taken in along the normal by the margin PyBullet inflates the link's
collision shape by (measured per link), the mean normal, and the summed
force on the link (normal and friction)."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._velcontact import RobotModel
from . import plan
from .plan import DT, Obstacle, Phase, Target
from .spec import ModelError
from .urdf import SimUrdf, simulator_urdf

KP = (2 * np.pi * 6.0) ** 2
KD = 2 * (2 * np.pi * 6.0)


@dataclass
class Script:
    """What the simulator plays: references (model ``q`` order), the
    targets, their obstacles, a per-target press force along the normal
    (T, K) N, a pusher force on target 0 (T,) N, when the obstacles are
    taken away, how long the robot is held at the first reference
    before the log starts, and per target the time span (s) in which the
    plan has it in contact (what the generator checks the truth against)."""

    q_ref: np.ndarray
    qd_ref: np.ndarray
    targets: list[Target]
    obstacles: list[Obstacle]
    press: np.ndarray
    pusher: np.ndarray | None = None
    remove_at: float | None = None
    preroll: float = 0.0
    windows: list[tuple[float, float]] = field(default_factory=list)
    #: Rise time (s) of a press that starts at first touch: a target that
    #: touches while its approach still drives it in is pressed from that
    #: step at its level (reached over ``touch_rise``), not pushed by the
    #: servo until its planned press begins (26 N for a 10 N press).
    touch_rise: float | None = None
    #: What the plan wants the scene's notes to say (``Scene.notes``).
    notes: dict = field(default_factory=dict)


@dataclass
class Raw:
    """A simulation at 1 kHz: every simulated movable joint (``sim_names``,
    as a driver publishes them) and the truth (see ``Scene``)."""

    sim_names: list[str]
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    truth_link: np.ndarray
    truth_point: np.ndarray
    truth_normal: np.ndarray
    truth_force: np.ndarray
    notes: dict = field(default_factory=dict)
    #: (T, K) steps where an obstacle touched the link in separate patches
    #: (the point is the strongest patch's; the force is the whole's).
    split: np.ndarray | None = None


def quat_xyzw(axes: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return list(Rotation.from_matrix(axes).as_quat())


class Simulator:
    """What every simulator's world shares: the joint maps between the
    simulated joints (``names``, as a driver publishes them) and the
    velcontact model's coordinates, and the control law of a script (see
    the module doc). A subclass loads the robot in :meth:`_open`, setting
    ``names`` and ``prismatic`` before :meth:`_map_joints`."""

    model: RobotModel
    names: list[str]
    prismatic: list[bool]
    _hulls: dict[str, list[np.ndarray]]
    #: Per target of the play: its last contact on its link (point and
    #: normal, link frame), the step of its first touch, and its press's
    #: level with the step the plan reaches it.
    touch: list[tuple[np.ndarray, np.ndarray] | None]
    first_touch: list[int | None]
    _full: list[tuple[float, int]]

    def __init__(
        self,
        model: RobotModel,
        urdf_path: Path,
        model_error: ModelError | None,
        rng,
        soft: tuple[float, float] | None = None,
    ) -> None:
        self.model = model
        self.model_error = model_error
        self.soft = soft  # the obstacles' contact (stiffness N/m, damping N s/m); None: rigid
        self.depth = 0.0  # the deepest contact point of the last play, m
        sim = simulator_urdf(model, urdf_path, model_error, rng)
        self.flange = sim.flange
        self._open(sim, urdf_path)

    def _open(self, sim: SimUrdf, urdf_path: Path) -> None:
        """Loads the simulator's URDF (:func:`.urdf.simulator_urdf`)."""
        raise NotImplementedError

    def _begin(self, script: Script, n: int) -> tuple[np.ndarray, ...]:
        """Resets the world for a play of ``script`` and returns its empty
        arrays (:meth:`_arrays`, ``n`` simulated joints): the robot at the
        first reference, no contact yet, and per target the step at which
        its planned press reaches its level (for a press from first touch)."""
        self.reset(script.q_ref[0], script.qd_ref[0])
        self.depth = 0.0
        self.touch = [None] * len(script.targets)
        self.first_touch = [None] * len(script.targets)
        self._full = []
        for i in range(len(script.targets)):
            level = float(script.press[:, i].max()) if i < script.press.shape[1] else 0.0
            self._full.append((level, int(np.argmax(script.press[:, i] >= level)) if level > 0 else 0))
        return self._arrays(len(script.q_ref), n, max(len(script.targets), 1))

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Puts the robot at the model's ``q``, ``qd``."""
        raise NotImplementedError

    @staticmethod
    def _arrays(steps: int, n: int, k: int) -> tuple[np.ndarray, ...]:
        """A play's empty log (q, qd, tau: ``(steps, n)``) and truth (link
        ``(steps, k)``, point, normal, force ``(steps, k, 3)`` NaN, split)."""
        return (
            np.zeros((steps, n)),
            np.zeros((steps, n)),
            np.zeros((steps, n)),
            np.full((steps, k), "", dtype=object),
            np.full((steps, k, 3), np.nan),
            np.full((steps, k, 3), np.nan),
            np.full((steps, k, 3), np.nan),
            np.zeros((steps, k), dtype=bool),
        )

    def _record(
        self,
        link: str,
        w: np.ndarray,
        pos: np.ndarray,
        out: np.ndarray,
        f: np.ndarray,
        qm: np.ndarray,
        at: tuple[int, int],
        truth: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        inset: float = 0.0,
    ) -> bool:
        """Writes one obstacle's truth at step and slot ``at`` from its
        contact points on ``link``: their normal forces ``w`` (N), world
        points ``pos`` and outward normals ``out`` (``(m, 3)``), the summed
        force ``f`` on the link; the normal-force-weighted mean point taken
        ``inset`` m in along the mean normal (a collision margin). Where the
        mean falls off the link's hull the points form two patches: the
        strongest point's is kept (the force stays the whole contact's) and
        True is returned (see ``Raw.split``)."""
        h = self.model.link_pose(link, qm)
        R, x = h[:3, :3], h[:3, 3]
        split = False
        for attempt in range(2):
            nrm = (w[:, None] * out).sum(axis=0)
            nrm /= max(float(np.linalg.norm(nrm)), 1e-12)
            p = (w[:, None] * pos).sum(axis=0) / w.sum() - inset * nrm
            if attempt or len(w) < 2 or self._off_hull(link, R.T @ (p - x)) <= 1e-3:
                break
            near = np.linalg.norm(pos - pos[int(np.argmax(w))], axis=1) <= 0.01
            w, pos, out = w[near], pos[near], out[near]
            split = True
        k, slot = at
        tl, tp, tn, tf = truth
        tl[k, slot] = link
        tp[k, slot] = R.T @ (p - x)
        tn[k, slot] = R.T @ nrm
        tf[k, slot] = f
        return split

    def _map_joints(self, mimic: dict[str, tuple[str, float, float]]) -> None:
        """Each simulated joint from the model's q: a model joint, or a
        mimic follower (multiplier and offset on its leader)."""
        model = self.model
        mnames = model.joint_names
        self.src = np.zeros(len(self.names), dtype=int)
        self.mult = np.ones(len(self.names))
        self.off = np.zeros(len(self.names))
        for i, n in enumerate(self.names):
            if n in mnames:
                self.src[i] = mnames.index(n)
            elif n in mimic and mimic[n][0] in mnames:
                lead, m, o = mimic[n]
                self.src[i], self.mult[i], self.off[i] = mnames.index(lead), m, o
            else:
                raise ValueError(f"joint {n!r} moves in the simulator but is not in the model")
        # 1 for a simulated joint that is a model coordinate, 0 for a mimic
        # follower (a press's torque acts on the leader's motor).
        self.is_model = np.array([1.0 if nm in mnames else 0.0 for nm in self.names])
        # Prismatic joints (a gripper's fingers, held still) servo at 60 Hz:
        # a mimic follower is its own joint here, and the model's coupling
        # (the follower moves as its leader) holds only as well as both
        # track the reference.
        pr = np.array(self.prismatic, dtype=bool)
        self.kp = np.where(pr, 100 * KP, KP)
        self.kd = np.where(pr, 10 * KD, KD)
        self._hulls = {}
        self._model_index = [self.names.index(n) for n in mnames]
        self.touch, self.first_touch, self._full = [], [], []

    def _touched(self, script: Script, k: int, tl: np.ndarray, tp: np.ndarray, tn: np.ndarray) -> None:
        """Keeps each target's last contact on its own link (point and
        normal, link frame) from step ``k``'s truth, for :meth:`_servo`."""
        for i, tg in enumerate(script.targets):
            if i < tl.shape[1] and tl[k, i] == tg.link and script.pusher is None:
                self.touch[i] = (tp[k, i].copy(), tn[k, i].copy())
                if self.first_touch[i] is None:
                    self.first_touch[i] = k

    def to_sim(self, q: np.ndarray) -> np.ndarray:
        return self.mult * q[self.src] + self.off

    def to_sim_velocity(self, qd: np.ndarray) -> np.ndarray:
        return self.mult * qd[self.src]

    def fold_torque(self, tau_sim: np.ndarray) -> np.ndarray:
        """Simulated joints' torques as generalized forces on the model's
        coordinates (a follower's enters its leader's times the multiplier)."""
        out = np.zeros(tau_sim.shape[:-1] + (self.model.nv,))
        for i in range(len(self.names)):
            out[..., self.src[i]] += self.mult[i] * tau_sim[..., i]
        return out

    def from_sim(self, q_sim: np.ndarray) -> np.ndarray:
        """The model's coordinates from the simulated joints (a model
        joint's own value; followers are dropped)."""
        return q_sim[..., self._model_index]

    def _servo(
        self, script: Script, kk: int, k: int, q: np.ndarray, qd: np.ndarray, qm: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The servo's acceleration (simulated joints, rad/s^2) and the
        presses' feedforward torque (N m) at log step ``k`` (``kk`` the
        reference's step: the first during the preroll), from the
        simulated state ``q``, ``qd`` (``qm``: the model's ``q``)."""
        m = self.model
        ref = self.to_sim(script.q_ref[kk])
        vref = self.to_sim_velocity(script.qd_ref[kk] if k >= 0 else np.zeros(m.nv))
        acc = self.kp * (ref - q) + self.kd * (vref - qd)
        ff = np.zeros(len(q))
        for i, tg in enumerate(script.targets):
            f = script.press[kk, i]
            first = self.first_touch[i]
            if script.touch_rise is not None and first is not None:
                level, full = self._full[i]
                if kk < full:  # before the planned press is at its level
                    f = max(f, level * min(1.0, (k - first + 1) * DT / script.touch_rise))
            if f != 0.0:
                # Pressed where the link touches (the last step's contact
                # on it, else the planned point): in a slide the contact
                # moves over the link, and a press at the planned point
                # would leave the servo pushing into the obstacle (a slide
                # ending at 140 N for a planned 10 N).
                last = self.touch[i]
                point, normal = last if last is not None else (tg.point, tg.normal)
                h = m.link_pose(tg.link, qm)
                J = m.point_jacobian(tg.link, point, qm, frame="world")
                jn = (J.T @ (h[:3, :3] @ normal))[self.src] * self.is_model
                ff += jn * f
                # While pressing, the servo leaves the normal alone
                # (J_n acc = 0: it adds no normal force), so the press
                # is the feedforward's f N however far the surface is.
                acc -= jn * (jn @ acc) / max(float(jn @ jn), 1e-12)
        return acc, ff

    def _pusher(self, script: Script, kk: int, qm: np.ndarray) -> tuple[Target, np.ndarray, np.ndarray] | None:
        """The pusher at step ``kk``: its target, the world point it acts
        at (fixed to the link) and its force on the link (world, N,
        along the link's inward normal); None when it does not push."""
        if script.pusher is None or script.pusher[kk] <= 0.0:
            return None
        tg = script.targets[0]
        h = self.model.link_pose(tg.link, qm)
        pw, nw = h[:3, :3] @ tg.point + h[:3, 3], h[:3, :3] @ tg.normal
        return tg, pw, -nw * script.pusher[kk]

    def _off_hull(self, link: str, p: np.ndarray) -> float:
        """How far the link-frame point ``p`` is from the link's collision
        hull (m; the nearest element's), from the model's surface samples."""
        if link not in self._hulls:
            from scipy.spatial import ConvexHull, QhullError

            from .._velcontact import Surface

            s = Surface.from_link(self.model, link)
            pts, el = np.asarray(s.points), np.asarray(s.elements)
            eqs = []
            for e in np.unique(el):
                try:
                    eqs.append(ConvexHull(pts[el == e]).equations)
                except (QhullError, ValueError):
                    continue  # flat: its points are on it
            self._hulls[link] = eqs
        eqs = self._hulls[link]
        if not eqs:
            return 0.0
        return float(min(abs(float((eq[:, :3] @ p + eq[:, 3]).max())) for eq in eqs))


class World(Simulator):
    """The robot loaded in a PyBullet client, with the joint maps between
    the simulator and the velcontact model."""

    def _open(self, sim: SimUrdf, urdf_path: Path) -> None:
        import pybullet as pb

        self.pb = pb
        self.c = pb.connect(pb.DIRECT)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "robot.urdf"
            path.write_text(sim.text)
            self.robot = pb.loadURDF(
                str(path), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=self.c
            )
        pb.setGravity(0, 0, -9.81, physicsClientId=self.c)
        pb.setTimeStep(DT, physicsClientId=self.c)
        self.link_index: dict[str, int] = {pb.getBodyInfo(self.robot, physicsClientId=self.c)[0].decode(): -1}
        self.link_name: dict[int, str] = {-1: next(iter(self.link_index))}
        self.joints: list[int] = []
        self.names: list[str] = []
        self.prismatic: list[bool] = []
        for j in range(pb.getNumJoints(self.robot, physicsClientId=self.c)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=self.c)
            self.link_index[info[12].decode()] = j
            self.link_name[j] = info[12].decode()
            pb.changeDynamics(
                self.robot, j, linearDamping=0, angularDamping=0, jointDamping=0, physicsClientId=self.c
            )
            if info[2] != pb.JOINT_FIXED:
                self.joints.append(j)
                self.names.append(info[1].decode())
                self.prismatic.append(info[2] == pb.JOINT_PRISMATIC)
        pb.setJointMotorControlArray(
            self.robot, self.joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(self.joints), physicsClientId=self.c
        )
        self._map_joints(sim.mimic)
        self.obstacles: list[int] = []
        self._check_frames()
        self.margin = self._margins()

    def close(self) -> None:
        self.pb.disconnect(self.c)

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        for j, x, v in zip(self.joints, self.to_sim(q), self.to_sim_velocity(qd)):
            self.pb.resetJointState(self.robot, j, float(x), float(v), physicsClientId=self.c)

    def _check_frames(self) -> None:
        """PyBullet's link frames equal the model's (the truth's points are
        taken to the link frame through the model)."""
        rng = np.random.default_rng(0)
        q = rng.uniform(-0.5, 0.5, size=self.model.nq)
        self.reset(q, np.zeros(self.model.nv))
        for name, j in self.link_index.items():
            if j < 0 or name not in self.model.link_names:
                continue
            ls = self.pb.getLinkState(self.robot, j, computeForwardKinematics=True, physicsClientId=self.c)
            h = self.model.link_pose(name, q)
            if np.linalg.norm(np.array(ls[4]) - h[:3, 3]) > 1e-6:
                raise RuntimeError(f"link {name!r}: PyBullet's frame is not the URDF's ({ls[4]} vs {h[:3, 3]})")

    def _margins(self) -> dict[str, float]:
        """How far out of the model's surface PyBullet collides each link
        (m): it inflates a mesh by a collision margin (1 mm on the Panda's
        meshes), so its contact points lie that far outside the URDF's
        surface and the truth takes them back in along the normal. Measured
        with a probe sphere 1 cm off 12 of the model's surface samples."""
        from .._velcontact import Surface

        pb, c = self.pb, self.c
        q = np.zeros(self.model.nq)
        self.reset(q, np.zeros(self.model.nv))
        probe = pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.002, physicsClientId=c)
        out: dict[str, float] = {}
        rng = np.random.default_rng(2)
        for name, j in self.link_index.items():
            if name not in self.model.link_names or not self.model.collisions(name):
                continue
            s = Surface.from_link(self.model, name)
            pts, nrm = np.asarray(s.points), np.asarray(s.normals)
            on = plan._hull_distance(pts, np.asarray(s.elements)) < 1e-4
            idx = np.where(on)[0]
            if len(idx) == 0:
                continue
            h = self.model.link_pose(name, q)
            d = []
            for i in rng.choice(idx, min(12, len(idx)), replace=False):
                pw, nw = h[:3, :3] @ pts[i] + h[:3, 3], h[:3, :3] @ nrm[i]
                b = pb.createMultiBody(0, probe, basePosition=list(pw + nw * 0.012), physicsClientId=c)
                cps = pb.getClosestPoints(self.robot, b, 0.05, linkIndexA=j, physicsClientId=c)
                if cps:
                    d.append(0.01 - min(cp[8] for cp in cps))
                pb.removeBody(b, physicsClientId=c)
            out[name] = float(np.median(d)) if d else 0.0
        return out

    def add_obstacle(self, ob: Obstacle) -> int:
        pb = self.pb
        if ob.shape == "sphere":
            shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=float(ob.half[0]), physicsClientId=self.c)
        elif ob.shape == "cylinder":
            shape = pb.createCollisionShape(
                pb.GEOM_CYLINDER, radius=float(ob.half[0]), height=float(2 * ob.half[2]), physicsClientId=self.c
            )
        else:
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(ob.half), physicsClientId=self.c)
        body = pb.createMultiBody(
            0, shape, basePosition=list(ob.center), baseOrientation=quat_xyzw(ob.axes), physicsClientId=self.c
        )
        pb.changeDynamics(body, -1, lateralFriction=0.5, physicsClientId=self.c)
        if self.soft is not None:
            k, d = self.soft
            pb.changeDynamics(body, -1, contactStiffness=k, contactDamping=d, physicsClientId=self.c)
        self.obstacles.append(body)
        return body

    def remove_obstacles(self) -> None:
        for b in self.obstacles:
            self.pb.removeBody(b, physicsClientId=self.c)
        self.obstacles = []

    def clear_of_others(self, body: int, link: str, q: np.ndarray, same_body, margin: float = 0.01) -> bool:
        """Whether no link but ``link`` (and those rigidly attached to it)
        comes within ``margin`` m of ``body`` at ``q``."""
        self.reset(q, np.zeros(self.model.nv))
        self.pb.performCollisionDetection(physicsClientId=self.c)
        for cp in self.pb.getClosestPoints(self.robot, body, margin, physicsClientId=self.c):
            other = self.link_name[cp[3]]
            if not same_body(other, link):
                return False
        return True

    def play(self, script: Script) -> Raw:
        """Runs the script (see :class:`Script`); the log starts after its
        preroll."""
        pb, c = self.pb, self.c
        me = self.model_error
        steps = len(script.q_ref)
        Q, QD, TAU, tl, tp, tn, tf, split = self._begin(script, len(self.joints))
        bodies = [self.add_obstacle(ob) for ob in script.obstacles]
        pre = int(round(script.preroll / DT))
        removed = False
        for k in range(-pre, steps):
            kk = max(k, 0)
            if script.remove_at is not None and not removed and k * DT >= script.remove_at:
                self.remove_obstacles()
                bodies, removed = [], True
            st = pb.getJointStates(self.robot, self.joints, physicsClientId=c)
            q = np.array([s[0] for s in st])
            qd = np.array([s[1] for s in st])
            qm = self.from_sim(q)
            acc, ff = self._servo(script, kk, k, q, qd, qm)
            tau = np.array(
                pb.calculateInverseDynamics(self.robot, list(q), list(qd), list(acc), physicsClientId=c)
            )
            tau += ff
            push = self._pusher(script, kk, qm)
            if push is not None:
                tg, pw, fw = push
                pb.applyExternalForce(
                    self.robot, self.link_index[tg.link], list(fw), list(pw), pb.WORLD_FRAME, physicsClientId=c
                )
                if k >= 0:
                    tl[k, 0] = tg.link
                    tp[k, 0], tn[k, 0], tf[k, 0] = tg.point, tg.normal, fw
            applied = tau.copy()
            if me is not None:
                applied -= me.coulomb * np.tanh(qd / 5e-3) + me.viscous * qd
            pb.setJointMotorControlArray(
                self.robot, self.joints, pb.TORQUE_CONTROL, forces=list(applied), physicsClientId=c
            )
            if k >= 0:
                Q[k], QD[k], TAU[k] = q, qd, tau
            pb.stepSimulation(physicsClientId=c)
            if k < 0:
                continue
            for slot, body in enumerate(bodies):
                if self._contact_truth(body, qm, k, slot, tl, tp, tn, tf):
                    split[k, slot] = True
            self._touched(script, k, tl, tp, tn)
        self.remove_obstacles()
        notes = {**script.notes, "flange": self.flange, "split_steps": int(split.sum()), "depth_m": self.depth}
        return Raw(list(self.names), Q, QD, TAU, tl, tp, tn, tf, notes, split)

    def _contact_truth(self, body, qm, k, slot, tl, tp, tn, tf) -> bool:
        """Writes step ``k``'s truth of one obstacle; returns whether its
        contact was split into patches (see ``Raw.split``)."""
        pb = self.pb
        per: dict[str, list] = {}
        for cp in pb.getContactPoints(self.robot, body, physicsClientId=self.c):
            if cp[9] <= 0.0:
                continue  # within the collision margin but not pushing
            per.setdefault(self.link_name[cp[3]], []).append(cp)
        if not per:
            return False
        link = max(per, key=lambda lk: sum(cp[9] for cp in per[lk]))
        cps = per[link]
        # How far the obstacle sinks into the link's true surface (the
        # contact distance less the link's collision margin).
        self.depth = max(self.depth, -min(cp[8] for cp in cps) - self.margin.get(link, 0.0))
        f = np.asarray(
            sum(np.array(cp[7]) * cp[9] + np.array(cp[11]) * cp[10] + np.array(cp[13]) * cp[12] for cp in cps),
            dtype=float,
        )
        return self._record(
            link,
            np.array([cp[9] for cp in cps]),
            np.array([cp[5] for cp in cps]),
            -np.array([cp[7] for cp in cps]),  # PyBullet's normal on the obstacle points to the link
            f,
            qm,
            (k, slot),
            (tl, tp, tn, tf),
            inset=self.margin.get(link, 0.0),
        )


def same_body_map(model: RobotModel) -> dict[str, int]:
    """Each link's rigid body: links joined by fixed joints share one
    (the relative pose of two such links is the same at any ``q``)."""
    rng = np.random.default_rng(1)
    qs = [rng.uniform(-1, 1, size=model.nq) for _ in range(2)]
    poses = {lk: [model.link_pose(lk, q) for q in qs] for lk in model.link_names}
    body: dict[str, int] = {}
    reps: list[str] = []
    for lk in model.link_names:
        for i, r in enumerate(reps):
            rel = [np.linalg.inv(poses[r][s]) @ poses[lk][s] for s in range(2)]
            if np.allclose(rel[0], rel[1], atol=1e-9):
                body[lk] = i
                break
        else:
            body[lk] = len(reps)
            reps.append(lk)
    return body


__all__ = ["World", "Script", "Raw", "same_body_map", "plan", "Phase"]
