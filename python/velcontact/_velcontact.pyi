"""Type stubs of the compiled core; checked against it by mypy.stubtest."""

from os import PathLike
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt
from pathlib import Path
from typing import final

__all__ = ["RobotModel", "__version__"]
__version__: str

_ArrayLike = npt.ArrayLike
_F64 = npt.NDArray[np.float64]

@final
class RobotModel:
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
    def body_jacobian(self, link: str, q: _ArrayLike, *, frame: str = "local") -> _F64: ...
    def point_jacobian(
        self, link: str, point: _ArrayLike, q: _ArrayLike, *, world_aligned: bool = False
    ) -> _F64: ...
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
    def body_jacobians(self, link: str, q: _ArrayLike, *, frame: str = "local") -> _F64: ...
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
    def collisions(self, link: str) -> list[dict[str, Any]]: ...
    def resolve_mesh(self, link: str, filename: str) -> Path: ...
