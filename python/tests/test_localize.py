"""Surfaces and velocity-based localization from Python, against NumPy and
closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import velcontact as vc
from conftest import EXAMPLES, FIXTURES


def planar(vx: float, vy: float, wz: float) -> np.ndarray:
    return np.array([vx, vy, 0.0, 0.0, 0.0, wz])


def test_rectangle_eq_10_to_12() -> None:
    s = vc.Surface.rectangle(0.15, 0.01, spacing=0.002)
    loc = vc.VelocityLocalizer(s)
    l, wz = 0.1, 1.7  # noqa: E741 (the paper's symbol)
    c = loc.candidates(planar(0.3, -l * wz, wz), twist_before=planar(0.0, 0.2, 0.0))
    assert c.status == "ok"
    assert len(c.clusters) == 1
    np.testing.assert_allclose(c.clusters[0].point, [l, 0.005, 0.0], atol=1e-12)
    assert c.zero_set_points.shape[1] == 3 and c.zero_set_segments.shape[1] == 2
    assert len(c) == c.indices.shape[0] == c.points.shape[0] == c.normal_velocity.shape[0]


def test_algorithm_1_matches_numpy_reference() -> None:
    s = vc.Surface.from_mesh(*icosphere(), spacing=0.003)
    loc = vc.VelocityLocalizer(s, eps=0.01)
    rows, kinds = s.rows, s.kinds
    assert rows.shape == (len(s), 6)
    np.testing.assert_allclose(rows[:, :3], s.normals, atol=1e-15)
    np.testing.assert_allclose(rows[:, 3:], np.cross(s.points, s.normals), atol=1e-15)
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.normal(size=6) * 0.2
        got = loc.indices_within(v, eps=0.01)
        faces = np.nonzero((np.abs(rows @ v) < 0.01) & (kinds == 0))[0]
        np.testing.assert_array_equal(got[: len(faces)], faces)
        assert loc.count_within(v[None, :], eps=0.01)[0] == len(faces)


def icosphere() -> tuple[np.ndarray, np.ndarray]:
    t = (1 + 5**0.5) / 2
    v = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        float,
    )
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )
    return v / np.linalg.norm(v[0]) * 0.05, f


def test_mesh_degenerate_triangles_are_counted_and_normals_point_out() -> None:
    v, f = icosphere()
    f = np.vstack([f, [[0, 0, 1]]])
    s = vc.Surface.from_mesh(v, f, spacing=0.004)
    assert s.stats["degenerate_triangles"] == 1
    faces = s.kinds == 0
    assert np.all(np.einsum("ij,ij->i", s.points[faces], s.normals[faces]) > 0)
    smooth = vc.Surface.from_mesh(v, f, spacing=0.004, smooth_normals=True)
    assert np.allclose(np.linalg.norm(smooth.normals, axis=1), 1.0)


def test_planar_link_from_urdf_needs_no_region() -> None:
    m = vc.RobotModel.from_urdf(EXAMPLES / "fivebar" / "fivebar.urdf")
    s = vc.Surface.from_link(m, "distal_a", spacing=0.001)
    assert s.stats["unobservable"] > 0 and not s.observable.all()
    loc = vc.VelocityLocalizer(s)
    c = loc.candidates(planar(0.05, -0.11 * 1.3, 1.3), twist_before=planar(0.0, 0.3, 0.1))
    assert len(c.unobservable) > 0
    assert len(c.clusters) == 1
    np.testing.assert_allclose(c.clusters[0].point[:2], [0.11, 0.005], atol=1e-9)


def test_localize_series_tracks_a_sliding_contact() -> None:
    loc = vc.VelocityLocalizer(vc.Surface.rectangle(0.15, 0.01, spacing=0.001))
    T = 120
    ls = np.concatenate([np.full(20, np.nan), np.linspace(0.05, 0.1, T - 20)])
    tw = np.zeros((T, 6))
    tw[:20] = planar(0.0, 0.2, 0.05)
    wz = 1.0 + 0.3 * np.sin(np.arange(T - 20) * 0.1)
    tw[20:, 5] = wz
    tw[20:, 1] = -ls[20:] * wz
    contact = np.arange(T) >= 20
    # Noiseless twists and a zero noise floor: the exact zero set.
    est, counts, flags = loc.localize_series(
        tw, contact, t=np.arange(T) * 1e-3, return_flags=True, noise_floor=0.0
    )
    assert est.shape == (T, 3) and counts.shape == (T,)
    assert np.isnan(est[:20]).all()
    np.testing.assert_allclose(est[20:, 0], ls[20:], atol=1e-9)
    np.testing.assert_allclose(est[20:, 1], 0.005, atol=1e-12)
    assert flags[20] in ("acquired", "ambiguous") and flags[-1] == "tracked"
    # The default floor (1e-4 m/s) filters the track: within 0.5 mm.
    est, _ = loc.localize_series(tw, contact, t=np.arange(T) * 1e-3)
    np.testing.assert_allclose(est[20:, 0], ls[20:], atol=5e-4)
    with pytest.raises(vc.InvalidInputError, match="tracker_options"):
        loc.localize_series(tw, contact, noise_flor=0.0)
    with pytest.raises(vc.InvalidInputError, match="outlier"):
        loc.localize_series(tw, contact, outlier=2.0)


def test_restrict_and_bad_input() -> None:
    s = vc.Surface.rectangle(0.15, 0.01, spacing=0.001)
    top = s.restrict(normal_cone=([0, 1, 0], 0.1))
    assert (top.normals[top.kinds == 0][:, 1] > 0.99).all()
    boxed = s.restrict(box=[[0.05, -1, -1], [0.1, 1, 1]])
    assert boxed.points[:, 0].min() >= 0.05
    masked = s.restrict(mask=(s.points[:, 0] > 0.1).tolist())
    assert not masked.exact_available
    with pytest.raises(vc.ShapeError, match="mask"):
        s.restrict(mask=[True])
    with pytest.raises(vc.InvalidInputError, match="restriction"):
        s.restrict(box=[[1, 1, 1], [2, 2, 2]])
    loc = vc.VelocityLocalizer(s)
    with pytest.raises(vc.NonFiniteError):
        loc.candidates([np.nan, 0, 0, 0, 0, 1])
    with pytest.raises(vc.ShapeError, match=r"twist: expected shape \(6,\)"):
        loc.candidates([0, 0, 1])
    with pytest.raises(vc.ShapeError, match="twist_cov"):
        loc.candidates(planar(0, 0, 1), twist_cov=np.eye(3))
    with pytest.raises(vc.InvalidInputError, match="eps"):
        vc.VelocityLocalizer(s, eps=-1.0)
    with pytest.raises(vc.InvalidInputError, match="normals\\[0\\]"):
        vc.Surface.from_samples([[0, 0, 0]], [[0, 0, 0]])
    with pytest.raises(vc.InvalidInputError, match="triangles\\[0\\]"):
        vc.Surface.from_mesh(np.zeros((3, 3)), [[0, 1, 5]])
    m = vc.RobotModel.from_urdf(FIXTURES / "mimic_gripper.urdf", package_dirs=["/opt/none"])
    with pytest.raises(vc.MeshNotFoundError):
        vc.Surface.from_link(m, "palm")
    with pytest.raises(vc.InvalidInputError, match="no collision geometry"):
        vc.Surface.from_link(m, "finger_2_link")
    assert loc.candidates(np.zeros(6)).status == "zero_motion"
    assert loc.candidates([1.0, 0, 0, 0, 0, 0]).status == "translation_only"


def test_gate_uses_the_twist_covariance() -> None:
    loc = vc.VelocityLocalizer(vc.Surface.rectangle(0.15, 0.01, spacing=0.0005), exact=False)
    v = planar(0.0, -0.1, 1.0)
    a = loc.candidates(v, twist_cov=np.eye(6) * 1e-8)
    b = loc.candidates(v, twist_cov=np.eye(6) * 1e-4)
    assert np.isnan(a.threshold) and len(b) > 5 * len(a) > 0


def test_planar_outline_of_a_urdf_link() -> None:
    m = vc.RobotModel.from_urdf(EXAMPLES / "fivebar" / "fivebar.urdf")
    s = vc.Surface.planar_from_link(m, "distal_b", spacing=0.001)
    assert np.all(s.points[:, 2] == 0.0)
    np.testing.assert_allclose(s.weights.sum(), 2 * (0.15 + 0.01), atol=1e-12)
    c = vc.VelocityLocalizer(s).candidates(planar(0.05, -0.11 * 1.3, 1.3), twist_before=planar(0.0, 0.3, 0.1))
    np.testing.assert_allclose(c.clusters[0].point, [0.11, 0.005, 0.0], atol=1e-12)
