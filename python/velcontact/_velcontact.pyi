"""Type stubs of the compiled core; checked against it by mypy.stubtest."""

from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any, Literal, final, overload

import numpy as np
import numpy.typing as npt

from .types import (
    Collision,
    Frame,
    MotionModel,
    MotionStatus,
    SamplingMode,
    SurfaceStats,
    TorqueEstimate,
    TrackAlternatives,
    TrackFlag,
)

__all__ = [
    "Alternative",
    "Candidates",
    "Cluster",
    "Contact",
    "ContactEstimator",
    "FiniteDifference",
    "LowPass",
    "MomentumObserver",
    "ParticleFilter",
    "PositionLocalizer",
    "RobotModel",
    "SpatialLocalizer",
    "Surface",
    "TorqueLocalizer",
    "VelocityLocalizer",
    "__version__",
    "finite_difference",
    "quantize",
    "run_cli",
    "read_joint_states",
    "localize_file",
    "LogRun",
]
__version__: str

_ArrayLike = npt.ArrayLike
_F64 = npt.NDArray[np.float64]


@final
class RobotModel:
    """A robot from a URDF: joints in ``q`` order (movable, non-mimic, document
    order), links, collision geometry and inertials, fixed or floating base,
    with loop closures. Twists are ``[v; w]``, linear first; poses are
    ``(4, 4)`` world-from-link. Read-only once built and safe to share between
    threads; the batch calls release the GIL."""

    @staticmethod
    def from_urdf(
        path: str | PathLike[str],
        *,
        floating_base: bool = False,
        package_dirs: Sequence[str | PathLike[str]] = ...,
    ) -> RobotModel: ...
    @staticmethod
    def from_urdf_string(
        xml: str,
        *,
        floating_base: bool = False,
        base_dir: str | PathLike[str] | None = None,
        package_dirs: Sequence[str | PathLike[str]] = ...,
    ) -> RobotModel: ...
    @property
    def name(self) -> str: ...
    @property
    def floating_base(self) -> bool: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def link_names(self) -> list[str]: ...
    @property
    def nq(self) -> int: ...
    @property
    def nv(self) -> int: ...
    @property
    def root_link(self) -> str: ...
    @property
    def position_limits(self) -> _F64: ...
    @property
    def passive_joints(self) -> list[str]: ...
    def link_pose(self, link: str, q: _ArrayLike, *, base_pose: _ArrayLike | None = None) -> _F64: ...
    def link_jacobian(self, link: str, q: _ArrayLike, *, frame: Frame = "local") -> _F64:
        """``(6, nv)`` Jacobian of ``link`` relative to the base, rows
        ``[linear; angular]``, in ``frame``."""
        ...
    def body_jacobian(self, link: str, q: _ArrayLike, *, frame: Frame = "local") -> _F64:
        """``link_jacobian`` under its earlier name."""
        ...
    def point_jacobian(
        self,
        link: str,
        point: _ArrayLike,
        q: _ArrayLike,
        *,
        world_aligned: bool = False,
        frame: Frame | None = None,
    ) -> _F64:
        """``(3, nv)`` Jacobian of the velocity of ``point`` (link frame) fixed to
        ``link``, in link axes (``"local"``) or world axes; without ``frame``,
        ``world_aligned`` chooses."""
        ...
    def link_twist(
        self,
        link: str,
        q: _ArrayLike,
        qd: _ArrayLike,
        *,
        base_pose: _ArrayLike | None = None,
        base_twist: _ArrayLike | None = None,
    ) -> _F64: ...
    def link_poses(self, link: str, q: _ArrayLike, *, base_poses: _ArrayLike | None = None) -> _F64: ...
    def link_jacobians(self, link: str, q: _ArrayLike, *, frame: Frame = "local") -> _F64:
        """``(T, 6, nv)`` Jacobians for ``q`` ``(T, nq)``; releases the GIL."""
        ...
    def body_jacobians(self, link: str, q: _ArrayLike, *, frame: Frame = "local") -> _F64:
        """``link_jacobians`` under its earlier name."""
        ...
    def link_twists(
        self,
        link: str,
        q: _ArrayLike,
        qd: _ArrayLike,
        *,
        base_poses: _ArrayLike | None = None,
        base_twists: _ArrayLike | None = None,
    ) -> _F64: ...
    def add_loop_closure(
        self,
        link_a: str,
        point_a: _ArrayLike,
        link_b: str,
        point_b: _ArrayLike,
        passive_joints: Sequence[str],
    ) -> None: ...
    def solve_loop(self, q: _ArrayLike, *, tol: float = 1e-10, max_iter: int = 50) -> _F64: ...
    def solve_loop_velocities(self, q: _ArrayLike, qd: _ArrayLike) -> _F64: ...
    def collisions(self, link: str) -> list[Collision]: ...
    def with_scaled_inertia(self, scales: _ArrayLike) -> RobotModel: ...
    @property
    def num_bodies(self) -> int: ...
    def mass_matrix(self, q: _ArrayLike) -> _F64: ...
    def bias_forces(
        self, q: _ArrayLike, qd: _ArrayLike, *, base_pose: _ArrayLike | None = None, gravity: _ArrayLike | None = None
    ) -> _F64: ...
    def rnea(
        self,
        q: _ArrayLike,
        qd: _ArrayLike,
        qdd: _ArrayLike,
        *,
        base_pose: _ArrayLike | None = None,
        gravity: _ArrayLike | None = None,
    ) -> _F64: ...
    def resolve_mesh(self, link: str, filename: str) -> Path: ...

@final
class Surface:
    """A link's surface sampled for Algorithm 1: face samples, then edge and
    corner samples with their cones of normals, each with its row
    ``a = [n; c x n]`` (``c_n = a . V``), in the link frame."""

    @staticmethod
    def from_link(
        model: RobotModel,
        link: str,
        *,
        spacing: float | None = None,
        count: int | None = None,
        seed: int = 0,
        mode: SamplingMode = "even",
        smooth_normals: bool = False,
    ) -> Surface: ...
    @staticmethod
    def planar_from_link(model: RobotModel, link: str, *, spacing: float | None = None) -> Surface: ...
    @staticmethod
    def from_mesh(
        vertices: _ArrayLike,
        triangles: _ArrayLike,
        *,
        spacing: float | None = None,
        count: int | None = None,
        seed: int = 0,
        mode: SamplingMode = "even",
        smooth_normals: bool = False,
    ) -> Surface: ...
    @staticmethod
    def from_samples(points: _ArrayLike, normals: _ArrayLike) -> Surface: ...
    @staticmethod
    def planar_outline(vertices: _ArrayLike, *, closed: bool = True, spacing: float | None = None) -> Surface: ...
    @staticmethod
    def rectangle(length: float, width: float, *, spacing: float | None = None) -> Surface: ...
    @property
    def points(self) -> _F64: ...
    @property
    def normals(self) -> _F64: ...
    @property
    def rows(self) -> _F64: ...
    @property
    def weights(self) -> _F64: ...
    @property
    def kinds(self) -> npt.NDArray[np.uint8]: ...
    @property
    def elements(self) -> npt.NDArray[np.uint32]: ...
    @property
    def observable(self) -> npt.NDArray[np.bool_]: ...
    @property
    def motion_plane(self) -> _F64 | None:
        """Unit normal of the plane a planar link moves in, else ``None``."""
        ...
    @property
    def spacing(self) -> float: ...
    @property
    def stats(self) -> SurfaceStats: ...
    @property
    def exact_available(self) -> bool: ...
    def __len__(self) -> int: ...
    def restrict(
        self,
        *,
        box: _ArrayLike | None = None,
        normal_cone: tuple[_ArrayLike, float] | None = None,
        elements: Sequence[int] | None = None,
        mask: Sequence[bool] | None = None,
    ) -> Surface: ...
    def with_motion_span(self, twists: _ArrayLike, *, tol: float = 1e-9) -> tuple[Surface, int]: ...

@final
class Cluster:
    """A connected group of candidate points, with its mean point and normal
    (link frame)."""

    @property
    def point(self) -> _F64: ...
    @property
    def normal(self) -> _F64: ...
    @property
    def spread(self) -> float: ...
    @property
    def size(self) -> int: ...
    @property
    def length(self) -> float: ...

@final
class Candidates:
    """One twist's candidate set: the samples with ``|c_n| < eps`` (or within
    the statistical gate), the exact zero set of ``c_n`` on the surface's
    pieces, and their clusters; link frame."""

    @property
    def points(self) -> _F64: ...
    @property
    def normals(self) -> _F64: ...
    @property
    def indices(self) -> npt.NDArray[np.int64]: ...
    @property
    def normal_velocity(self) -> _F64: ...
    @property
    def unobservable(self) -> npt.NDArray[np.int64]: ...
    @property
    def clusters(self) -> list[Cluster]: ...
    @property
    def zero_set_points(self) -> _F64: ...
    @property
    def zero_set_normals(self) -> _F64: ...
    @property
    def zero_set_segments(self) -> npt.NDArray[np.int64]: ...
    @property
    def status(self) -> MotionStatus: ...
    @property
    def threshold(self) -> float: ...
    def __len__(self) -> int: ...

@final
class VelocityLocalizer:
    """Algorithm 1 on one surface, with the sign test of eq. 9 at first contact,
    exact zero sets, and the contact tracker over a series."""

    def __new__(
        cls, surface: Surface, *, eps: float | None = None, gate_sigma: float | None = None, exact: bool = True
    ) -> VelocityLocalizer: ...
    @property
    def surface(self) -> Surface: ...
    def candidates(
        self, twist: _ArrayLike, *, twist_before: _ArrayLike | None = None, twist_cov: _ArrayLike | None = None
    ) -> Candidates: ...
    def indices_within(self, twist: _ArrayLike, *, eps: float | None = None) -> npt.NDArray[np.int64]: ...
    @overload
    def localize_series(
        self,
        twists: _ArrayLike,
        in_contact: _ArrayLike,
        *,
        t: _ArrayLike | None = None,
        return_flags: Literal[False] = False,
        return_alternatives: Literal[False] = False,
        **tracker_options: float,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
        """Track a contact over ``(T, 6)`` twists; ``in_contact`` is any array that
        casts to bool. Returns ``(estimates (T, 3), counts (T,))`` (link frame,
        NaN without an estimate), then the flags (``TrackFlag`` per step) with
        ``return_flags``, then a ``TrackAlternatives`` dict ``probability``
        ``(T,)``, ``alternatives`` ``(T, 3, 3)``, ``alternative_probability``
        ``(T, 3)`` with ``return_alternatives``. ``tracker_options``:
        ``noise``, ``noise_floor`` (m/s; 0 follows the exact zero set on
        noiseless data), ``ambiguity_ratio``, ``switch_penalty``,
        ``edge_radius``, ``settle_time``, ``lookback``, ``lead``, ``max_jump``,
        ``pause_fraction``, ``outlier``."""
        ...
    @overload
    def localize_series(
        self,
        twists: _ArrayLike,
        in_contact: _ArrayLike,
        *,
        t: _ArrayLike | None = None,
        return_flags: Literal[True],
        return_alternatives: Literal[False] = False,
        **tracker_options: float,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], list[TrackFlag]]:
        ...
    @overload
    def localize_series(
        self,
        twists: _ArrayLike,
        in_contact: _ArrayLike,
        *,
        t: _ArrayLike | None = None,
        return_flags: Literal[False] = False,
        return_alternatives: Literal[True],
        **tracker_options: float,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], TrackAlternatives]:
        ...
    @overload
    def localize_series(
        self,
        twists: _ArrayLike,
        in_contact: _ArrayLike,
        *,
        t: _ArrayLike | None = None,
        return_flags: Literal[True],
        return_alternatives: Literal[True],
        **tracker_options: float,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], list[TrackFlag], TrackAlternatives]:
        ...
    def count_within(self, twists: _ArrayLike, *, eps: float | None = None) -> npt.NDArray[np.int64]: ...

@final
class ParticleFilter:
    """The particle filter of Sec. VI-B over candidate curves in the world
    frame: the same bits for a seed on any number of threads."""

    def __new__(
        cls,
        num_particles: int,
        *,
        motion_std: float,
        measurement_std: float,
        motion_model: MotionModel = "stationary",
        seed: int = 0,
        moving_std: float | None = None,
        switch_prob: float = 0.05,
        resample_threshold: float = 0.5,
        alpha_slow: float = 0.001,
        alpha_fast: float = 0.1,
    ) -> ParticleFilter: ...
    def reset(self, points_world: _ArrayLike, *, segments: _ArrayLike | None = None) -> _F64: ...
    def step(
        self, candidates_world: _ArrayLike, *, segments: _ArrayLike | None = None, link_motion: _ArrayLike | None = None
    ) -> _F64: ...
    @property
    def particles(self) -> _F64: ...
    @property
    def weights(self) -> _F64: ...
    @property
    def moving(self) -> npt.NDArray[np.bool_]: ...
    def estimate(self) -> _F64: ...
    def covariance(self) -> _F64: ...
    @property
    def converged(self) -> bool: ...
    def modes(self, *, radius: float | None = None, min_weight: float = 0.05) -> list[tuple[_F64, float]]: ...

@final
class Contact:
    """One contact at one step of a ``ContactEstimator``."""

    @property
    def link(self) -> str: ...
    @property
    def point(self) -> _F64:
        """``(3,)`` point, link frame (m)."""
    @property
    def point_world(self) -> _F64:
        """``(3,)`` point, world (m)."""
    @property
    def normal(self) -> _F64:
        """``(3,)`` outward normal, link frame."""
    @property
    def normal_world(self) -> _F64: ...
    @property
    def force(self) -> _F64 | None:
        """``(3,)`` contact force on the link (world, N); ``None`` without torques."""
    @property
    def std(self) -> float:
        """Root of the trace of ``covariance`` (m)."""
    @property
    def covariance(self) -> _F64:
        """``(3, 3)`` covariance of the point (link frame, m^2)."""
    @property
    def flag(self) -> Literal["acquired", "tracked", "ambiguous", "lost"]: ...
    @property
    def probability(self) -> float: ...
    @property
    def alternatives(self) -> list[Alternative]:
        """Other hypotheses, most probable first."""

@final
class Alternative:
    """Another hypothesis of a ``Contact``: where else it may be."""

    @property
    def link(self) -> str: ...
    @property
    def point(self) -> _F64:
        """``(3,)`` point, link frame (m)."""
    @property
    def point_world(self) -> _F64:
        """``(3,)`` point, world (m)."""
    @property
    def probability(self) -> float: ...
    def __getitem__(self, key: Literal["link", "point", "point_world", "probability"], /) -> Any:
        """Deprecated (one release): the dict keys alternatives had; use the
        attributes."""

@final
class ContactEstimator:
    """Which links are touched, where and how hard, one control tick at a
    time: the velocity constraint, the momentum observer's external torque
    fitted in the friction cone, and the residual's support, fused over
    the surface samples of every link.

    ``detect``: ``"auto"`` (the default: flags when the first step has
    ``in_contact``, else effort when it has ``tau``, else an error naming
    ``"always"``), ``"flags"`` (give ``in_contact``), ``"effort"`` (the
    momentum observer on ``tau``; fixed base) or ``"always"``. ``options``:
    ``spacing`` (m), ``evidence`` (a subset of ``("velocity", "torque",
    "support")``) and the Rust ``EstimatorOptions`` by name
    (``observer_gain``, ``calibration_time``, ``threshold_sigma``,
    ``effort_thresholds``, ``torque_floor``, ``torque_delay``,
    ``effort_timing`` (1 measured, -1 commanded, ``None`` fitted), ``release_fraction``,
    ``release_time``, ``torque_relative``, ``velocity_noise``,
    ``velocity_floor``, ``lookback``, ``settle_time``, ``correlation_time``,
    ``memory``, ``max_slide_speed``, ``outlier``, ``ambiguity_ratio``,
    ``ambiguity_distance``, ``ambiguity_std``, ``max_unexplained``,
    ``max_contacts``)."""

    def __new__(
        cls,
        model: RobotModel,
        links: Sequence[str] | None = None,
        *,
        detect: Literal["auto", "flags", "effort", "always"] = "auto",
        friction: float = 0.5,
        **options: Any,
    ) -> ContactEstimator: ...
    @property
    def links(self) -> list[str]: ...
    @property
    def detection(self) -> Literal["auto", "flags", "effort", "always"]:
        """The detection in effect (``"auto"`` is chosen at the first step)."""
        ...
    @property
    def started_in_contact(self) -> bool:
        """Whether the calibrated offset was a contact the log began in, dropped at lift-off."""
        ...
    @property
    def effort_timing(self) -> tuple[float, float]:
        """The efforts' fitted timing ``(s, sd)``: 1 measured at the sample, -1 commanded from it."""
        ...
    def reset(self) -> None: ...
    def step(
        self,
        q: _ArrayLike,
        qd: _ArrayLike,
        *,
        t: float | None = None,
        tau: _ArrayLike | None = None,
        base_pose: _ArrayLike | None = None,
        base_twist: _ArrayLike | None = None,
        in_contact: bool | _ArrayLike | None = None,
    ) -> list[Contact]:
        """One tick (``t`` defaults to 1 ms after the last); ``in_contact``
        is a bool for the robot or one flag per link of ``links``."""
    def run(
        self,
        t: _ArrayLike,
        q: _ArrayLike,
        qd: _ArrayLike,
        *,
        tau: _ArrayLike | None = None,
        in_contact: _ArrayLike | None = None,
        base_poses: _ArrayLike | None = None,
        base_twists: _ArrayLike | None = None,
    ) -> dict[str, npt.NDArray[Any]]:
        """A whole series in Rust: one row per step and contact (link ``""``
        and flag ``"no_contact"`` at a step without one), keys ``step``,
        ``t``, ``link``, ``point``, ``point_world``, ``normal``, ``force``,
        ``std``, ``probability``, ``flag``."""
    def log_weights(self) -> dict[str, tuple[_F64, _F64]]:
        """The robot-level contact's log posterior per link: ``(points (n,
        3), log_weights (n,))``."""

@final
class SpatialLocalizer:
    """Joint states to a world-frame contact estimate per step for a link that
    moves in space: candidate curves, then the particle filter."""

    def __new__(cls, model: RobotModel, link: str, surface: Surface, **filter_options: Any) -> SpatialLocalizer: ...
    def localize_series(
        self,
        q: _ArrayLike,
        qd: _ArrayLike,
        in_contact: _ArrayLike,
        *,
        base_poses: _ArrayLike | None = None,
        base_twists: _ArrayLike | None = None,
        t: _ArrayLike | None = None,
    ) -> _F64: ...

def quantize(x: _ArrayLike, bits: int) -> _F64:
    """``x`` (rad) rounded to an encoder of ``bits`` bits per turn."""
    ...
def finite_difference(x: _ArrayLike, t: _ArrayLike, *, window: int = 1) -> _F64:
    """Causal differences of ``x`` ``(T, n)`` at times ``t`` over ``window`` samples."""
    ...
@final
class LowPass:
    """A Butterworth low-pass filter (order 1 or 2, prewarped bilinear), per
    channel."""

    def __new__(cls, order: int, cutoff_hz: float, sample_rate_hz: float, *, channels: int = 1) -> LowPass: ...
    @property
    def coefficients(self) -> tuple[_F64, _F64]: ...
    def step(self, x: _ArrayLike) -> _F64: ...
    def filter(self, x: _ArrayLike) -> _F64: ...
    def reset(self) -> None: ...

@final
class PositionLocalizer:
    """The position-based method (Sec. III-A): the finite motion between poses
    as a twist, then Algorithm 1."""

    def __new__(cls, surface: Surface, *, eps: float | None = None, exact: bool = True) -> PositionLocalizer: ...
    def candidates(
        self, pose_before: _ArrayLike, pose_now: _ArrayLike, dt: float, *, twist_before: _ArrayLike | None = None
    ) -> Candidates: ...
    def localize_series(
        self,
        poses: _ArrayLike,
        in_contact: _ArrayLike,
        t: _ArrayLike,
        *,
        window: int = 1,
    ) -> tuple[_F64, npt.NDArray[np.int64]]: ...
    @staticmethod
    def outline_intersections(vertices: _ArrayLike, pose_before: _ArrayLike, pose_now: _ArrayLike) -> _F64: ...

@final
class TorqueLocalizer:
    """The torque-based method (Sec. III-B): the contact that explains an
    external joint torque, frictionless or in a friction cone."""

    def __new__(
        cls, model: RobotModel, link: str, surface: Surface, *, friction: float | None = None
    ) -> TorqueLocalizer: ...
    def localize(self, q: _ArrayLike, tau_ext: _ArrayLike, *, top_k: int = 5) -> TorqueEstimate: ...

@final
class MomentumObserver:
    """A first-order generalized-momentum observer of the external joint
    torques, with gain ``gain`` (1/s)."""

    def __new__(cls, model: RobotModel, gain: float) -> MomentumObserver: ...
    def update(self, t: float, q: _ArrayLike, qd: _ArrayLike, tau_m: _ArrayLike) -> _F64: ...
    def run(self, t: _ArrayLike, q: _ArrayLike, qd: _ArrayLike, tau_m: _ArrayLike) -> _F64: ...

@final
class FiniteDifference:
    """A streaming finite difference over a window of samples, equal to the
    batch ``finite_difference``."""

    def __new__(cls, window: int, *, channels: int = 1) -> FiniteDifference: ...
    def step(self, t: float, x: _ArrayLike) -> _F64: ...
    def reset(self) -> None: ...

def run_cli(args: list[str]) -> int:
    """Run the ``velcontact`` command with ``args`` (the program's name first)
    and return its exit code; the GIL is released meanwhile. The console
    script ``velcontact`` calls it through ``velcontact.cli.main``."""
    ...

def read_joint_states(
    path: str | PathLike[str],
    topic: str = "/joint_states",
    joint_names: Sequence[str] | None = None,
    model: RobotModel | None = None,
) -> tuple[_F64, list[str], _F64, _F64, _F64, list[str]]:
    """A log's joint states: ``(t, names, Q, QD, TAU, skipped)``; the GIL is
    released while reading. ``velcontact.read_joint_states`` wraps it."""
    ...

def localize_file(argv: list[str]) -> dict[str, Any]:
    """``velcontact localize`` on one log to the files ``argv`` names
    (without the program and subcommand names); returns its summary."""
    ...

@final
class LogRun:
    """The command's pipeline over one log on its own thread; iterate it for
    batches (dicts of column arrays). ``velcontact.localize_log`` wraps it."""

    def __new__(cls, argv: list[str], model: RobotModel | None = None, batch_size: int = 65536) -> LogRun: ...
    @property
    def columns(self) -> list[tuple[str, str]]: ...
    def progress(self) -> tuple[int, int]: ...
    def __iter__(self) -> LogRun: ...
    def __next__(self) -> dict[str, Any]: ...
    def summary(self) -> dict[str, Any] | None: ...
