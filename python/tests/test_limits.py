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
