"""The spatial pipeline with its defaults on a second simulator: the
paper's Fig. 10 scene (a free cylinder falling onto a box's edge) in
PyBullet, beside the MuJoCo one of ``test_fig10_mujoco.py``.

The cylinder drops 5 mm onto the edge and pivots on it for about 90 ms,
rolling about its own axis or not, before it lands flat on the box's top
(a line contact, which no point estimate describes: those steps are not
scored). The truth is PyBullet's contact point, moved onto the cylinder's
side (PyBullet reports it within its collision margin)."""

from __future__ import annotations

import numpy as np
import pybullet_scenes as ps
import pytest
import velcontact as vc


@pytest.fixture(scope="module")
def cylinder() -> tuple[vc.RobotModel, vc.Surface]:
    m = vc.RobotModel.from_urdf_string(ps.cylinder_urdf(), floating_base=True)
    return m, vc.Surface.from_link(m, "cylinder", spacing=0.002)


def _pivot(fall: ps.Fall) -> tuple[int, int]:
    """The first contact step and the end of the pivot on the edge (the
    truth within 3 mm of the edge's line)."""
    cw = fall.contact_world
    on_edge = fall.in_contact & (np.abs(cw[:, 0]) < 3e-3) & (np.abs(cw[:, 2] - 0.1) < 3e-3)
    k0 = int(np.argmax(fall.in_contact))
    return k0, k0 + int(np.argmin(on_edge[k0:]))


def _run(m, surface, fall: ps.Fall, flags: np.ndarray, seed: int) -> np.ndarray:
    T = len(fall.t)
    loc = vc.SpatialLocalizer(m, "cylinder", surface, seed=seed)
    return loc.localize_series(
        np.zeros((T, 0)), np.zeros((T, 0)), flags, base_poses=fall.base_pose, base_twists=fall.base_twist, t=fall.t
    )


@pytest.mark.parametrize("spin", [0.0, 3.0])
def test_pybullet_fig10_within_5mm_within_50ms(spin: float, cylinder) -> None:
    m, surface = cylinder
    fall = ps.simulate_fall(spin=spin)
    k0, kend = _pivot(fall)
    k50 = int(np.searchsorted(fall.t, fall.t[k0] + 0.05 - 1e-9))
    assert fall.t[k0] > 0.01 and kend - k50 > 30, "it falls, then pivots for more than 80 ms"
    at50, over = [], []
    for seed in range(20):
        est = _run(m, surface, fall, fall.in_contact, seed)
        e = np.linalg.norm(est - fall.contact_world, axis=1)
        at50.append(e[k50])
        over.append(np.median(e[k50:kend]))
    at50, over = np.array(at50), np.array(over)
    # Measured (20 seeds): 20 of 20 within 5 mm at 50 ms either way, medians
    # 1.2 (no spin) and 1.6 mm; the pivot's median error after 50 ms 1.5 mm.
    assert np.sum(at50 < 5e-3) >= 18, np.round(at50 * 1e3, 1)
    assert np.median(at50) < 3e-3 and np.median(over) < 3e-3, (np.round(at50 * 1e3, 1), np.round(over * 1e3, 1))


def test_pybullet_fig10_flag_timing(cylinder) -> None:
    """A flag 20 ms late or 5 ms early gives the on-time estimate from 50 ms
    after the impact on (the impact is found in the twists)."""
    m, surface = cylinder
    fall = ps.simulate_fall(spin=3.0)
    k0, kend = _pivot(fall)
    k50 = int(np.searchsorted(fall.t, fall.t[k0] + 0.05 - 1e-9))
    ref = _run(m, surface, fall, fall.in_contact, 0)
    for shift in (-5, 20):
        flags = np.roll(fall.in_contact, shift)
        if shift > 0:
            flags[:shift] = False
        else:
            flags[shift:] = False
        est = _run(m, surface, fall, flags, 0)
        d = np.linalg.norm(est[k50:kend] - ref[k50:kend], axis=1)
        assert np.median(d) < 1e-3, (shift, np.round(d * 1e3, 1))
