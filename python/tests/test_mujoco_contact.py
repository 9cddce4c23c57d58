"""Physics no one here wrote: MuJoCo drives a planar arm's box link into a
fixed edge and a fixed cylinder and keeps it sliding; velcontact sees only
joint positions and velocities (its own kinematics on the URDF twin), and its
estimates are compared with MuJoCo's contact points."""

from __future__ import annotations

import mujoco_scenes
import numpy as np
import pytest
import velcontact as vc


@pytest.fixture(scope="module")
def arm() -> tuple[vc.RobotModel, vc.VelocityLocalizer]:
    m = vc.RobotModel.from_urdf_string(mujoco_scenes.URDF)
    return m, vc.VelocityLocalizer(vc.Surface.from_link(m, "fore", spacing=0.002))


def errors(run, model, loc, q, qd) -> np.ndarray:
    twists = model.link_twists("fore", q, qd)
    est, counts, flags = loc.localize_series(twists, run.in_contact, t=run.t, return_flags=True)
    # Sustained contact: from 50 ms after the first contact (the impact transient).
    start = run.t[np.argmax(run.in_contact)]
    sustained = run.in_contact & (run.t > start + 0.05)
    assert sustained.sum() > 500, "the scene keeps the contact"
    assert not np.isnan(est[sustained]).any(), "an estimate at every sustained step"
    assert np.isnan(est[~run.in_contact]).all()
    # The estimate is on the -y face, where MuJoCo's contact is; compare in the plane of motion.
    return np.linalg.norm(est[sustained, :2] - run.contact_link[sustained, :2], axis=1)


@pytest.mark.parametrize("kind", ["edge", "cylinder"])
def test_sliding_contact_matches_mujoco(kind: str, arm) -> None:
    model, loc = arm
    run = mujoco_scenes.simulate(kind)
    # The contact really slides along the link.
    xs = run.contact_link[run.in_contact, 0]
    assert xs.max() - xs.min() > 1e-3
    err = errors(run, model, loc, run.q, run.qd)
    assert np.median(err) < 1e-3, f"median error {np.median(err):.2e} m"

    # 16-bit encoders (sigma = one count) and 1e-3 rad/s velocity noise.
    rng = np.random.default_rng(0)
    q = run.q + rng.normal(size=run.q.shape) * 2 * np.pi / 2**16
    qd = run.qd + rng.normal(size=run.qd.shape) * 1e-3
    err = errors(run, model, loc, q, qd)
    assert np.median(err) < 3e-3, f"median error with noise {np.median(err):.2e} m"
