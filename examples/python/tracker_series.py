"""The contact tracker over a series: the bundled planar arm's forearm
slides over a fixed post while both joints move, and ``localize_series``
follows the contact from the link twists and a contact flag.

Run after ``scripts/setup.sh``: ``.venv/bin/python examples/python/tracker_series.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import velcontact as vc

ARM = Path(__file__).resolve().parents[1] / "arm" / "arm.urdf"
L1, POST = 0.3, np.array([0.4731, 0.1003, 0.0])  # upper arm length, the post (world, m)


def slide(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint states that keep the forearm's end face (x = 0.2) on the post
    while the elbow turns at 0.2 rad/s (see the README's Rust example)."""
    qe, qe_dot = 0.5 + 0.2 * t, 0.2
    r = np.hypot(POST[0], POST[1])
    u = (L1 * np.cos(qe) + 0.2) / r
    u_dot = -L1 * np.sin(qe) * qe_dot / r
    qs = np.arctan2(POST[1], POST[0]) - qe + np.arccos(u)
    qs_dot = -qe_dot - u_dot / np.sqrt(1.0 - u * u)
    return np.stack([qs, qe], axis=1), np.stack([qs_dot, np.full_like(t, qe_dot)], axis=1)


model = vc.RobotModel.from_urdf(ARM)
t = np.arange(300) * 1e-3
Q, QD = slide(t)
# 50 ms of approach first: the forearm moving into the post (eq. 9).
QD[:50] = [0.2, 0.0]
in_contact = t >= 0.05
twists = model.link_twists("fore", Q, QD)  # (T, 6) body twists [v; w]

# --- README: tracker ---
surface = vc.Surface.from_link(model, "fore", spacing=0.002)
loc = vc.VelocityLocalizer(surface)
est, counts = loc.localize_series(twists, in_contact, t=t)   # tracked through a contact
est, counts = loc.localize_series(twists, in_contact, t=t, noise_floor=2e-4, lookback=0.1)  # TrackerOptions by keyword
est, counts, flags, alt = loc.localize_series(twists, in_contact, t=t, return_flags=True, return_alternatives=True)
alt["probability"], alt["alternatives"], alt["alternative_probability"]   # (T,), (T, 3, 3), (T, 3)
surface.motion_plane                           # (3,) plane normal of a planar link, or None
# --- end ---

truth = np.array([np.linalg.inv(model.link_pose("fore", q)) @ np.append(POST, 1.0) for q in Q])[:, :3]
err = np.linalg.norm(est - truth, axis=1)
sustained = in_contact & (t > 0.1)
print(f"forearm on a post: {sustained.sum()} steps of sustained contact, flags {sorted(set(flags))}")
print(f"error median {np.median(err[sustained]) * 1e3:.3f} mm, worst {err[sustained].max() * 1e3:.3f} mm")
assert err[sustained].max() < 1e-3
