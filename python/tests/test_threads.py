"""Every stateful object shared by four Python threads works: no deadlock,
no corrupted state. Each scenario runs in a child interpreter with a
timeout, since a deadlock that holds the GIL would hang this one too."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

TIMEOUT = int(__import__("os").environ.get("VELCONTACT_THREAD_TIMEOUT", "120"))

PRELUDE = """
import threading
import numpy as np
import velcontact as vc

errors = []

def hammer(fn, n=50, threads=4):
    def run():
        try:
            for _ in range(n):
                fn()
        except Exception as e:  # noqa: BLE001 - reported by the parent
            errors.append(repr(e))
    ts = [threading.Thread(target=run) for _ in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert not errors, errors[:3]
"""

SCENARIOS = {
    "particle_filter": """
pf = vc.ParticleFilter(2000, motion_std=1e-3, measurement_std=1e-3, seed=1)
curve = np.column_stack([np.linspace(0, 0.1, 200), np.zeros(200), np.zeros(200)])
pf.reset(curve)
calls = [
    lambda: pf.step(curve),
    lambda: pf.weights,
    lambda: pf.particles,
    lambda: pf.estimate(),
    lambda: pf.covariance(),
    lambda: pf.converged,
    lambda: pf.modes(),
]
k = iter(range(10**9))
hammer(lambda: calls[next(k) % len(calls)]())
w = pf.weights
assert abs(w.sum() - 1) < 1e-9 and len(pf.particles) == 2000
""",
    "signal": """
lp = vc.signal.LowPass(2, 50.0, 1000.0, channels=3)
fd = vc.signal.FiniteDifference(5, channels=3)
k = iter(range(10**9))
order = threading.Lock()  # the differentiator takes increasing times
def one():
    lp.step(np.ones(3))
    lp.filter(np.ones((100, 3)))
    with order:
        i = next(k)
        fd.step(i * 1e-3, np.full(3, i * 1e-3))
    lp.coefficients
hammer(one)
np.testing.assert_allclose(lp.step(np.ones(3)), 1.0, atol=1e-9)
""",
    "robot_and_observer": """
from pathlib import Path
urdf = Path(vc.__file__).resolve().parents[2] / "examples" / "arm" / "arm.urdf"
m = vc.RobotModel.from_urdf(str(urdf))
obs = vc.MomentumObserver(m, 50.0)
q = np.zeros(m.nq)
T = 200
def one():
    m.link_twists(m.link_names[-1], np.zeros((T, m.nq)), np.ones((T, m.nv)))
    m.body_jacobian(m.link_names[-1], q)
    # (update() takes increasing times, which threads sharing one observer
    # cannot promise each other; run() restarts it each call.)
    obs.run(np.arange(T) * 1e-3, np.zeros((T, m.nq)), np.zeros((T, m.nv)), np.zeros((T, m.nv)))
hammer(one, n=20)
""",
    "localizers": """
s = vc.Surface.rectangle(0.15, 0.01, spacing=0.001)
loc = vc.VelocityLocalizer(s)
T = 300
tw = np.zeros((T, 6)); tw[:, 5] = 1.0; tw[:, 1] = -0.1
flags = np.arange(T) >= 20
def one():
    loc.localize_series(tw, flags, t=np.arange(T) * 1e-3)
    loc.candidates(tw[50])
hammer(one, n=10)
""",
}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_shared_by_four_threads(name: str) -> None:
    code = PRELUDE + textwrap.dedent(SCENARIOS[name]) + "\nprint('ok')\n"
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{name}: deadlock (no progress in {TIMEOUT} s)")
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]
