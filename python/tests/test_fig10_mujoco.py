"""The paper's Fig. 10 in MuJoCo: a free cylinder falls onto the edge of a
fixed box and the spatial localizer, with its default settings, must come
within 5 mm of MuJoCo's contact point within 50 ms of the impact.

The variants are the ones where joint states carry the information: the
cylinder's axis crosses the edge at right angles, so the body pivots about
the edge, and it pivots alone, while rolling about its own axis, or while
tipping about a second axis. Where the cylinder meets the edge obliquely
(see `mujoco_fig10.simulate(yaw_deg=40)`) the rotation axis through the
contact leaves the body again at a rim point, which is then as still as the
contact itself: no kinematic method can tell the two apart, and the filter
keeps both as modes (docs/bench-log/2026-12.md, "Fig. 10 in MuJoCo")."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import velcontact as vc
from mujoco_fig10 import URDF, simulate

VARIANTS: dict[str, dict[str, Any]] = {
    "pivot": dict(yaw_deg=0.0),
    "pivot_and_roll": dict(yaw_deg=0.0, spin=3.0),
    "pivot_and_tip": dict(yaw_deg=0.0, tip=2.0),
}


@pytest.fixture(scope="module")
def cylinder() -> tuple[vc.RobotModel, vc.Surface]:
    m = vc.RobotModel.from_urdf_string(URDF, floating_base=True)
    return m, vc.Surface.from_link(m, "cylinder", spacing=0.002)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_fig10_within_5mm_within_50ms(variant: str, cylinder) -> None:
    m, surface = cylinder
    fall = simulate(**VARIANTS[variant])
    T = len(fall.t)
    k0 = int(np.argmax(fall.in_contact))
    k50 = int(np.searchsorted(fall.t, fall.t[k0] + 0.05 - 1e-9))
    # The contact lasts 50 ms, though MuJoCo loses it for a sample now and
    # then while the body rests on the edge: the flag flickers, and the
    # localizer must bridge that (FLAG_DROPOUT, 20 ms between set samples).
    on = np.flatnonzero(fall.in_contact[k0:k50 + 1]) + k0
    assert fall.in_contact[k50] and np.diff(fall.t[on]).max() <= 0.02, "the contact lasts 50 ms"
    # Twenty seeds, since one run is one draw of the filter. Measured
    # (2026-12-13, particles kept grouped by cell, seeds 0-19): 16, 20 and
    # 20 of 20 within 5 mm, medians 1.3, 1.5 and 1.2 mm, worst 12.5, 1.9
    # and 2.9 mm; over 50 seeds 45, 50 and 50 within 5 mm. The pure pivot is
    # the hard case: its rotation axis is tangent to the body at the
    # contact, so neighbouring points drift from the curve only
    # quadratically, and a few runs are still on a neighbouring mode at
    # 50 ms. Over 120 seeds: 103 within 5 mm, median 2.4 mm, 6 beyond 1 cm
    # (worst 13.7 mm); before that change 102, 2.4 mm and 2 (worst 12.4),
    # when seeds 0-19 happened to hold none beyond 1 cm (one block of
    # twenty seeds in six held one).
    errs = []
    for seed in range(20):
        loc = vc.SpatialLocalizer(m, "cylinder", surface, seed=seed)
        est = loc.localize_series(
            np.zeros((T, 0)), np.zeros((T, 0)), fall.in_contact,
            base_poses=fall.base_pose, base_twists=fall.base_twist, t=fall.t,
        )
        assert np.isnan(est[:k0]).all()
        errs.append(np.linalg.norm(est[k50] - fall.contact_world[k50]))
    errs = np.array(errs)
    # The set at impact is a curve some 10 cm long; at 50 ms the estimate is
    # a point within 5 mm.
    assert np.sum(errs < 5e-3) >= 16, f"{variant}: {np.round(errs * 1e3, 1)} mm at 50 ms"
    assert np.median(errs) < 3.5e-3, f"{variant}: {np.round(errs * 1e3, 1)} mm"
    assert np.sum(errs > 1e-2) <= 2 and errs.max() < 2e-2, f"{variant}: {np.round(errs * 1e3, 1)} mm"


def test_projection_onto_the_surface(cylinder) -> None:
    """``project_to_surface`` moves the particles onto the cylinder each step.
    It sharpens the estimate where the contact is on a face (pivot and tip),
    and is off by default because near a rim it keeps the rim mode alive
    (measured, seeds 0-19: pivot and roll 0 of 20 within 5 mm with it, 20
    without; pivot and tip median 0.6 mm with it, 1.0 mm without)."""
    m, surface = cylinder
    fall = simulate(**VARIANTS["pivot_and_tip"])
    T = len(fall.t)
    k0 = int(np.argmax(fall.in_contact))
    k50 = int(np.searchsorted(fall.t, fall.t[k0] + 0.05 - 1e-9))
    errs = []
    for seed in range(5):
        loc = vc.SpatialLocalizer(m, "cylinder", surface, seed=seed, project_to_surface=True)
        est = loc.localize_series(
            np.zeros((T, 0)), np.zeros((T, 0)), fall.in_contact,
            base_poses=fall.base_pose, base_twists=fall.base_twist, t=fall.t,
        )
        errs.append(np.linalg.norm(est[k50] - fall.contact_world[k50]))
    assert max(errs) < 5e-3, np.round(np.array(errs) * 1e3, 1)
    with pytest.raises(TypeError):
        vc.SpatialLocalizer(m, "cylinder", surface, project_to_surface="yes")


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_flag_timing_does_not_change_the_spatial_answer(variant: str, cylinder) -> None:
    """A contact flag 1 to 20 ms late or 5 ms early (the scenes start 10 ms
    before the impact) gives the same estimate at 50 ms after the impact as
    the flag on time: the impact is found in the twists, so eq. 9 tests the
    twist from before it (a late flag's twist before the flag is already in
    contact)."""
    m, surface = cylinder
    fall = simulate(**VARIANTS[variant])
    T = len(fall.t)
    k0 = int(np.argmax(fall.in_contact))
    k50 = int(np.searchsorted(fall.t, fall.t[k0] + 0.05 - 1e-9))
    dt = fall.t[1] - fall.t[0]

    def at50(flags: np.ndarray, seed: int) -> np.ndarray:
        loc = vc.SpatialLocalizer(m, "cylinder", surface, seed=seed)
        est = loc.localize_series(
            np.zeros((T, 0)), np.zeros((T, 0)), flags,
            base_poses=fall.base_pose, base_twists=fall.base_twist, t=fall.t,
        )
        return est[k50]

    for seed in range(3):
        ref = at50(fall.in_contact, seed)
        assert np.linalg.norm(ref - fall.contact_world[k50]) < 2e-2
        for shift_ms in [-5, 1, 5, 20]:
            k = int(round(shift_ms * 1e-3 / dt))
            flags = np.roll(fall.in_contact, k)
            if k > 0:
                flags[:k] = False
            else:
                flags[k:] = fall.in_contact[k:]
            got = at50(flags, seed)
            assert np.linalg.norm(got - ref) < 1e-3, (variant, seed, shift_ms, got, ref)
