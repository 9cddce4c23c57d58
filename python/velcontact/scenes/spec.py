"""What a scene is: its kind, its conditions (sensors and model error) and
the truth it carries. Plain data, no simulator: the scorer and the loaders
read these without PyBullet installed."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

#: Scene kinds. Each is generated on every link asked for.
#:
#: * ``press``: a fixed obstacle, approached along the link's surface
#:   normal, pressed with ``force`` N, then held while the arm moves
#:   through the motions that keep the contact point still (null space);
#: * ``slide``: the same press, then only the normal velocity of the
#:   point held: the link slides and rolls over the obstacle;
#: * ``gentle``: ``press`` at 3 N (detection of a light contact);
#: * ``tap``: the point driven into the obstacle and back within 150 ms,
#:   then free motion;
#: * ``push_held``: a pusher (a hand: a force applied at a point fixed to
#:   the link, so the contact moves with it; the object is not
#:   stationary) on an arm servoed to a fixed pose;
#: * ``push_moving``: the same pusher while the arm moves;
#: * ``start_in_contact``: the log starts with the arm pressed on the
#:   obstacle; it moves in the null space, lifts off, then moves freely;
#: * ``two``: two presses at once, on the link and on another one;
#: * ``tilt``: a link edge pressed on a large face, then the link turned
#:   about that edge until the face beside it lands (edge on face, then
#:   face on face, in one contact);
#: * ``free``: free motion only, fast, with excursions to within 5% of
#:   the joint limits.
KINDS = ("press", "slide", "gentle", "tap", "push_held", "push_moving", "start_in_contact", "two", "tilt", "free")

#: Obstacle shapes: ``sphere`` (3 cm; a link face or edge on a round
#: object), ``edge`` (a box's edge across the link's face), ``face`` (a
#: large box's face: a link edge or corner on an object face),
#: ``cylinder`` (a bar whose axis lies in the contact plane: rolling),
#: ``crossed`` (a box's edge across one of the link's edges, at right
#: angles: edge on edge).
SHAPES = ("sphere", "edge", "face", "cylinder", "crossed")

#: The simulators a scene is played in (the scripts are planned in
#: PyBullet either way).
SIMULATORS = ("pybullet", "mujoco")


@dataclass(frozen=True)
class ModelError:
    """How the simulated robot differs from the URDF the estimator is
    given: each link's mass scaled within ``1 +- mass``, its centre of mass
    moved by up to ``com`` m, an unmodelled ``payload`` kg at the flange
    (the child of the last revolute joint of the longest chain) ``payload_offset`` m out along its z axis,
    and joint friction (Coulomb ``coulomb`` N m, smoothed over 5 mrad/s,
    plus viscous ``viscous`` N m s) acting in the simulation and absent from
    the URDF."""

    mass: float = 0.1
    com: float = 0.01
    payload: float = 0.75
    payload_offset: float = 0.08
    coulomb: float = 0.4
    viscous: float = 0.2


@dataclass(frozen=True)
class Condition:
    """Sensors and model error of a scene. The simulation runs at 1 kHz;
    the log is what the sensors give: positions quantized to
    ``encoder_bits`` per revolution, Gaussian velocity noise
    (``velocity_noise`` rad/s or m/s), torque noise (``torque_noise`` of
    each joint's largest torque in the log, plus a constant bias of
    ``torque_bias`` of it per joint, random sign), the torque ``delay`` s
    late, sampled at ``rate`` Hz. ``None`` leaves a signal exact.
    ``contact_stiffness`` (N/m) and ``contact_damping`` (N s/m) make the
    obstacles soft (PyBullet's compliant contact: a 10 N press sinks
    ``10 / stiffness`` m in); ``None``, rigid."""

    name: str
    encoder_bits: int | None = None
    velocity_noise: float = 0.0
    torque_noise: float = 0.0
    torque_bias: float = 0.0
    delay: float = 0.0
    rate: float = 1000.0
    model_error: ModelError | None = None
    contact_stiffness: float | None = None
    contact_damping: float | None = None

    @property
    def physics(self) -> tuple[ModelError | None, float | None, float | None]:
        """What the simulation depends on (the rest is sensors): conditions
        with the same physics share one simulation."""
        return (self.model_error, self.contact_stiffness, self.contact_damping)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Condition:
        d = dict(d)
        me = d.pop("model_error", None)
        return Condition(**d, model_error=None if me is None else ModelError(**me))


_NOISY = dict(encoder_bits=16, velocity_noise=1e-3, torque_noise=0.01, torque_bias=0.005)

#: The named conditions, each alone and all together (``all``).
CONDITIONS: dict[str, Condition] = {
    "exact": Condition("exact"),
    "noisy": Condition("noisy", **_NOISY),  # type: ignore[arg-type]
    "rate250": Condition("rate250", rate=250.0),
    "delay": Condition("delay", delay=0.003),
    "model": Condition("model", model_error=ModelError()),
    # A soft object (foam, a padded fixture, a hand): 5 kN/m sinks 2 mm at
    # 10 N; damped near critically for the arm's ~1 kg at the contact.
    "soft": Condition("soft", contact_stiffness=5e3, contact_damping=100.0),
    "all": Condition("all", **_NOISY, rate=500.0, delay=0.002, model_error=ModelError()),  # type: ignore[arg-type]
}


def condition(c: str | Condition) -> Condition:
    """A condition by name (a key of :data:`CONDITIONS`) or as given."""
    if isinstance(c, Condition):
        return c
    if c not in CONDITIONS:
        raise ValueError(f"unknown condition {c!r}: expected one of {', '.join(CONDITIONS)} or a Condition")
    return CONDITIONS[c]


@dataclass
class Scene:
    """One generated scene: the log (what the robot's sensors gave, at the
    condition's rate) and the truth (from the simulator), step by step.

    Joint arrays are in the model's ``q`` order (``joint_names``,
    ``RobotModel.joint_names``; a mimic joint's torque is folded into its
    leader's, as the model sees it); the MCAP holds every simulated joint
    by name, as a robot's driver publishes them. Truth has ``K`` slots
    (one per obstacle or pusher): ``link`` (``""`` when that slot touches
    nothing), ``point`` and ``normal`` (outward, of the link) in the
    link's frame, ``force`` on the link in the world frame (N), NaN
    without contact. A step where one obstacle touches two links keeps
    the link that carries the larger force."""

    urdf: str
    robot: str
    kind: str
    link: str
    shape: str
    condition: Condition
    seed: int
    force_level: float
    t: np.ndarray  # (T,) s, from the first logged sample
    joint_names: list[str]
    q: np.ndarray  # (T, nq) as logged
    qd: np.ndarray  # (T, nv) as logged
    tau: np.ndarray  # (T, nv) motor torque as logged
    q_true: np.ndarray  # (T, nq) exact
    truth_link: np.ndarray  # (T, K) str
    truth_point: np.ndarray  # (T, K, 3) link frame, m
    truth_normal: np.ndarray  # (T, K, 3) link frame
    truth_force: np.ndarray  # (T, K, 3) world, N
    moving_object: bool = False  # the object moves with the link (a pusher)
    simulator: str = "pybullet"  # which of SIMULATORS played it
    t0_ns: int = 0  # the log's first stamp (ns)
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def in_contact(self) -> np.ndarray:
        """``(T,)`` whether any slot touches the robot."""
        return (self.truth_link != "").any(axis=1)

    @property
    def name(self) -> str:
        return scene_name(self.robot, self.link, self.kind, self.shape, self.condition.name, self.seed, self.simulator)


def scene_name(robot: str, link: str, kind: str, shape: str, cond: str, seed: int, simulator: str = "pybullet") -> str:
    """The scene's file stem: ``ROBOT__LINK__KIND-SHAPE__CONDITION__sSEED``,
    and ``__SIMULATOR`` after it for any simulator but PyBullet."""
    tail = "" if simulator == "pybullet" else f"__{simulator}"
    return f"{robot}__{link}__{kind}-{shape}__{cond}__s{seed}{tail}"
