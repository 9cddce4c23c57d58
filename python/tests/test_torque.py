"""Torque-based localization and the momentum observer from Python."""

from __future__ import annotations

import numpy as np
import pytest
import velcontact as vc
from conftest import EXAMPLES, FIXTURES


def test_known_force_is_found_and_dof_limits_hold() -> None:
    m = vc.RobotModel.from_urdf(EXAMPLES / "fivebar" / "fivebar.urdf")
    s = vc.Surface.planar_from_link(m, "distal_a", spacing=0.001)
    q = np.array([0.9, -1.0, -0.9, 1.0])
    c, f = np.array([0.08, 0.005, 0.0]), np.array([0.0, -3.0, 0.0])
    jp = m.point_jacobian("distal_a", c, q)
    tau = jp.T @ f
    r = vc.TorqueLocalizer(m, "distal_a", s).localize(q, tau)
    assert r["status"] == "determined" and r["planar"]
    np.testing.assert_allclose(r["point"], c, atol=1e-3)
    np.testing.assert_allclose(r["force"], f, atol=0.1)
    r = vc.TorqueLocalizer(m, "distal_a", s, friction=0.5).localize(q, tau)
    assert r["status"] == "underdetermined" and (r["dofs"], r["required"]) == (2, 3)
    with pytest.raises(vc.ShapeError, match="tau_ext"):
        vc.TorqueLocalizer(m, "distal_a", s).localize(q, np.zeros(3))


def test_momentum_observer_tracks_a_step_of_external_torque() -> None:
    m = vc.RobotModel.from_urdf(FIXTURES / "panda.urdf")
    n, dt, K = m.nv, 2e-4, 40.0
    obs = vc.MomentumObserver(m, K)
    tau_ext = np.linspace(-0.4, 0.4, n)
    q = np.array([0.2, -0.3, 0.1, -1.5, 0.2, 1.2, 0.3, 0.01])
    qd = np.zeros(n)
    ts, qs, qds, taus = [], [], [], []
    for k in range(2500):
        tau_m = (
            m.bias_forces(q, np.zeros(n))
            - 2.0 * qd
            + 10.0 * (np.array([0.2, -0.3, 0.1, -1.5, 0.2, 1.2, 0.3, 0.01]) - q)
        )
        ts.append(k * dt)
        qs.append(q.copy())
        qds.append(qd.copy())
        taus.append(tau_m)
        ext = tau_ext if k * dt >= 0.1 else np.zeros(n)
        qdd = np.linalg.solve(m.mass_matrix(q), tau_m + ext - m.bias_forces(q, qd))
        qd = qd + qdd * dt
        q = q + qd * dt
    est = obs.run(np.array(ts), np.array(qs), np.array(qds), np.array(taus))
    assert est.shape == (2500, n)
    np.testing.assert_allclose(est[400], 0.0, atol=1e-3)  # before the step
    # First order: 1 - exp(-K (t - 0.1)) of the step after it.
    k = int(round((0.1 + 2.0 / K) / dt))
    np.testing.assert_allclose(est[k], tau_ext * (1 - np.exp(-2.0)), atol=0.02)
    np.testing.assert_allclose(est[-1], tau_ext, atol=0.01)
