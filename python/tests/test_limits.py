"""Arguments that ask for absurd sizes raise TooLargeError (also a
MemoryError and an InvalidInputError) naming the argument and the bytes,
instead of aborting the interpreter when the allocation fails."""

from __future__ import annotations

import pytest
import velcontact as vc
from conftest import EXAMPLES


@pytest.fixture(scope="module")
def arm() -> vc.RobotModel:
    return vc.RobotModel.from_urdf(str(EXAMPLES / "arm" / "arm.urdf"))


@pytest.mark.parametrize(
    "kwargs, named",
    [(dict(spacing=1e-5), "spacing 0.00001"), (dict(count=10**12), "count 1000000000000")],
)
def test_surface_sizes(arm, kwargs, named) -> None:
    with pytest.raises(vc.TooLargeError, match=rf"{named}: \d+ samples would need [\d.]+ [KMGTP]iB") as e:
        vc.Surface.from_link(arm, "fore", **kwargs)
    assert isinstance(e.value, MemoryError) and isinstance(e.value, vc.InvalidInputError)


def test_particle_counts_and_probabilities(arm) -> None:
    with pytest.raises(vc.TooLargeError, match="num_particles 100000000: 100000000 particles"):
        vc.ParticleFilter(10**8, motion_std=1e-3, measurement_std=1e-3)
    with pytest.raises(vc.InvalidInputError, match="switch_prob"):
        vc.SpatialLocalizer(arm, "fore", vc.Surface.from_link(arm, "fore"), switch_prob=5.0)


TWO_LINKS = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/></joint>
  <link name="upper">
    <inertial><origin xyz="0.1 0 0"/><mass value="1"/>
      <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="fore">{fore}</link>
</robot>
"""

FORE_INERTIAL = """<inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
      <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.02 0.02"/></geometry></collision>"""


def test_massless_joints_are_warned_about_where_dynamics_are_used() -> None:
    import warnings

    full = vc.RobotModel.from_urdf_string(TWO_LINKS.format(fore=FORE_INERTIAL))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vc.MomentumObserver(full, 50.0)
    bare = vc.RobotModel.from_urdf_string(
        TWO_LINKS.format(fore='<collision><geometry><box size="0.2 0.02 0.02"/></geometry></collision>')
    )
    with pytest.warns(UserWarning, match=r"MomentumObserver: joints \[\"elbow\"\] move no mass"):
        vc.MomentumObserver(bare, 50.0)
    with pytest.warns(UserWarning, match="TorqueLocalizer"):
        vc.TorqueLocalizer(bare, "fore", vc.Surface.from_link(bare, "fore"))
