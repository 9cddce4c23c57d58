"""A condition's sensors applied to a 1 kHz simulation: the log a robot's
driver would have given (see ``Condition``)."""

from __future__ import annotations

import numpy as np

from .plan import DT
from .simulate import Raw
from .spec import Condition


def sense(raw: Raw, cond: Condition, prismatic: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The logged joint arrays (simulated joints' order) and the truth, at
    the condition's rate: ``t``, ``q``, ``qd``, ``tau``, ``q_true``,
    ``truth_*``. Positions are quantized to ``2 pi / 2^bits`` rad
    (prismatic joints to 1 um); the torque is the one ``delay`` s before."""
    every = int(round(1.0 / (cond.rate * DT)))
    if every < 1 or abs(every * DT * cond.rate - 1.0) > 1e-9:
        raise ValueError(f"rate {cond.rate} Hz: expected 1000 Hz divided by a whole number")
    d = int(round(cond.delay / DT))
    tau = raw.tau.copy()
    if d > 0:
        tau[d:] = raw.tau[:-d]
        tau[:d] = raw.tau[0]
    q, qd = raw.q.copy(), raw.qd.copy()
    if cond.encoder_bits is not None:
        step = np.where(prismatic, 1e-6, 2 * np.pi / 2**cond.encoder_bits)
        q = np.round(q / step) * step
    if cond.velocity_noise > 0:
        qd = qd + rng.normal(size=qd.shape) * cond.velocity_noise
    scale = np.abs(raw.tau).max(axis=0)
    if cond.torque_noise > 0:
        tau = tau + rng.normal(size=tau.shape) * cond.torque_noise * scale
    if cond.torque_bias > 0:
        tau = tau + rng.choice([-1.0, 1.0], size=scale.shape) * cond.torque_bias * scale
    sel = slice(None, None, every)
    return {
        "t": (np.arange(len(raw.q)) * DT)[sel],
        "q": q[sel],
        "qd": qd[sel],
        "tau": tau[sel],
        "q_true": raw.q[sel],
        "truth_link": raw.truth_link[sel],
        "truth_point": raw.truth_point[sel],
        "truth_normal": raw.truth_normal[sel],
        "truth_force": raw.truth_force[sel],
    }
