"""ParticleFilter and SpatialLocalizer from Python."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import velcontact as vc

URDF = """<robot name="c"><link name="cyl"><collision><geometry>
  <cylinder radius="0.02" length="0.15"/></geometry></collision></link></robot>"""
C_STAR = np.array([0.012, 0.016, 0.031])  # on the side


def pivot(steps: int, seed: int = 1):
    """A floating cylinder pivoting about a fixed world point with random
    angular velocities, approaching along the contact normal before."""
    rng = np.random.default_rng(seed)
    h = pin.SE3(pin.exp3(np.array([0.3, 0.2, -0.1])), np.array([0.1, -0.2, 0.3]))
    x_world = h.act(C_STAR)
    poses, twists, contact = [], [], []
    n_star = np.array([0.6, 0.8, 0.0])
    for k in range(steps):
        if k < 3:
            tw = np.concatenate([n_star * 0.3, np.zeros(3)])
            contact.append(False)
        else:
            w = rng.uniform(-1, 1, 3) * 2.0
            tw = np.concatenate([-np.cross(w, C_STAR), w])
            contact.append(True)
        poses.append(np.concatenate([h.translation, pin.Quaternion(h.rotation).coeffs()]))
        twists.append(tw)
        if contact[-1]:
            h = h * pin.exp6(pin.Motion(tw * 1e-3))
        else:
            h = h * pin.exp6(pin.Motion(tw * 0.0))
    return x_world, np.array(poses), np.array(twists), np.array(contact)


def test_spatial_localizer_finds_a_stationary_pivot() -> None:
    m = vc.RobotModel.from_urdf_string(URDF, floating_base=True)
    s = vc.Surface.from_link(m, "cyl", spacing=0.002)
    loc = vc.SpatialLocalizer(m, "cyl", s, num_particles=2000, seed=3)
    x, poses, twists, contact = pivot(33)
    T = len(contact)
    est = loc.localize_series(
        np.zeros((T, 0)), np.zeros((T, 0)), contact, base_poses=poses, base_twists=twists, t=np.arange(T) * 1e-3
    )
    assert est.shape == (T, 3)
    assert np.isnan(est[~contact]).all()
    assert np.linalg.norm(est[-1] - x) < 1e-3
    # Flags as ints (a log's 0/1 column) give the same answer; a table does not.
    est_int = loc.localize_series(
        np.zeros((T, 0)), np.zeros((T, 0)), contact.astype(np.int64), base_poses=poses,
        base_twists=twists, t=np.arange(T) * 1e-3,
    )
    np.testing.assert_array_equal(est_int, est)
    with pytest.raises(vc.ShapeError, match="in_contact"):
        loc.localize_series(np.zeros((T, 0)), np.zeros((T, 0)), contact[:, None], base_poses=poses)
    with pytest.raises(vc.InvalidInputError, match="filter_options"):
        vc.SpatialLocalizer(m, "cyl", s, particles=10)
    with pytest.raises(vc.InvalidInputError, match="increasing"):
        loc.localize_series(
            np.zeros((T, 0)), np.zeros((T, 0)), contact, base_poses=poses, base_twists=twists, t=np.zeros(T)
        )


def test_particle_filter_api_and_determinism() -> None:
    m = vc.RobotModel.from_urdf_string(URDF, floating_base=True)
    loc = vc.VelocityLocalizer(vc.Surface.from_link(m, "cyl", spacing=0.002))
    x, poses, twists, contact = pivot(23, seed=2)
    sets = []
    for k in np.nonzero(contact)[0]:
        before = twists[k - 1] if not contact[k - 1] else None
        c = loc.candidates(twists[k], twist_before=before)
        hm = m.link_pose("cyl", np.zeros(0), base_pose=poses[k])
        pts = c.zero_set_points @ hm[:3, :3].T + hm[:3, 3]
        sets.append((pts, c.zero_set_segments))

    def run(seed: int) -> vc.ParticleFilter:
        f = vc.ParticleFilter(1500, motion_std=3e-4, measurement_std=2e-3, motion_model="mixture", seed=seed)
        f.reset(sets[0][0], segments=sets[0][1])
        for pts, segs in sets[1:]:
            est = f.step(pts, segments=segs, link_motion=np.eye(4))
            assert est.shape == (3,)
        return f

    a, b = run(5), run(5)
    np.testing.assert_array_equal(a.particles, b.particles)
    np.testing.assert_array_equal(a.weights, b.weights)
    assert a.particles.shape == (1500, 3) and a.weights.shape == (1500,) and a.moving.dtype == bool
    np.testing.assert_allclose(a.weights.sum(), 1.0)
    assert a.covariance().shape == (3, 3) and a.estimate().shape == (3,)
    modes = a.modes()
    assert np.linalg.norm(modes[0][0] - x) < 1e-3
    for bad in (0.0, -1e-3, float("nan")):
        with pytest.raises(vc.InvalidInputError, match="radius"):
            a.modes(radius=bad)
    with pytest.raises(vc.InvalidInputError, match="motion_model"):
        vc.ParticleFilter(10, motion_std=1e-3, measurement_std=1e-3, motion_model="teleport")  # type: ignore[arg-type]
    with pytest.raises(vc.InvalidInputError, match="reset"):
        vc.ParticleFilter(10, motion_std=1e-3, measurement_std=1e-3).step(np.zeros((1, 3)))
    with pytest.raises(vc.ShapeError):
        vc.ParticleFilter(10, motion_std=1e-3, measurement_std=1e-3).reset(np.zeros(3))
