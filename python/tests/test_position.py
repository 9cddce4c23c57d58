"""The position-based method from Python: the paper's planar rectangle
under a known motion, and its limit as the window shrinks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import velcontact as vc


def planar_pose(x: float, y: float, th: float) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = pin.rpy.rpyToMatrix(0.0, 0.0, th)
    h[:2, 3] = [x, y]
    return h


def test_rectangle_pivoting_on_a_stationary_point() -> None:
    l, d = 0.15, 0.01  # noqa: E741 (the paper's symbol)
    c = np.array([0.1, d / 2, 0.0])  # the stationary contact, on the +y face
    s = vc.Surface.rectangle(l, d, spacing=0.0005)
    pos = vc.PositionLocalizer(s)
    T, dt = 60, 0.002
    poses, t, contact = [], np.arange(T) * dt, np.arange(T) >= 10
    h = planar_pose(0.2, 0.1, 0.3)
    for k in range(T):
        poses.append(h.copy())
        if contact[k]:
            w = np.array([0, 0, 0, 0, 0, 1.5 + np.sin(k * 0.2)])
            w[:3] = -np.cross(w[3:], c)  # pivot about c
        else:
            w = np.array([0, 0.2, 0, 0, 0, 0.0])  # approaching with the +y face
        h = h @ pin.exp6(pin.Motion(w * dt)).homogeneous
    poses = np.array(poses)
    est, counts = pos.localize_series(poses, contact, t, window=5)
    est_int, _ = pos.localize_series(poses, np.asarray(contact).astype(int), t, window=5)
    np.testing.assert_array_equal(est_int, est)
    assert est.shape == (T, 3) and counts.shape == (T,)
    # Exact once the impact has settled: the tracker scores no hypothesis in
    # the 25 ms after the impact (its settle_time), where the approach along
    # +y leaves the +y face's zero and the left end's tied, and the filtered
    # position then converges onto the exact zero set within a few steps.
    np.testing.assert_allclose(est[32:, :2], np.tile(c[:2], (T - 32, 1)), atol=1e-9)
    assert not np.isnan(est[20:]).any()
    # The outlines at the window's ends meet at the contact.
    verts = np.array([[0, -d / 2], [l, -d / 2], [l, d / 2], [0, d / 2]])
    pts = vc.PositionLocalizer.outline_intersections(verts, poses[30], poses[40])
    assert np.min(np.linalg.norm(pts - c[:2], axis=1)) < 1e-12
    cands = pos.candidates(poses[30], poses[40], 10 * dt)
    assert any(np.linalg.norm(k.point - c) < 1e-9 for k in cands.clusters)
