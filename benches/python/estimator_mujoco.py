"""The run-time estimator on example-robot-data's Panda in MuJoCo, as
docs/ESTIMATOR.md reports it: for contacts on links 3 to 7 (a fixed sphere
pressed while the arm moves through the joints that keep the point still),
16-bit encoders, 1e-3 rad/s velocity noise, 1% torque noise and no contact
flags, each with velocities only, torques only and both.

Run after ``scripts/setup.sh``: ``.venv/bin/python benches/python/estimator_mujoco.py``
(about five minutes); prints a Markdown table. With ``--pybullet``, the
same scenes in PyBullet (``python/tests/pybullet_panda.py``): a second
simulator's contact model and a torque-controlled arm.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python" / "tests"))

import velcontact as vc  # noqa: E402
from conftest import example_robot_data_dir  # noqa: E402
from mujoco_panda import TABLE_CASES, PandaScene, noisy, sustained_metrics  # noqa: E402

EVIDENCE = {
    "velocities": ("velocity",),
    "torques": ("torque", "support"),
    "both": ("velocity", "torque", "support"),
}


def main() -> None:
    if "--pybullet" in sys.argv[1:]:
        from pybullet_panda import BulletPandaScene

        scene = BulletPandaScene(example_robot_data_dir())
    else:
        scene = PandaScene(example_robot_data_dir())
    print(
        "| link (sample) | evidence | delay (ms) | right link | error median / p95 (mm) "
        "| force error (N) | ambiguous | sure and wrong | two reported | us/step |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for link, frac in TABLE_CASES:
        run = scene.simulate_sample(link, frac)
        q, qd, tau = noisy(run, seed=0)
        for name, ev in EVIDENCE.items():
            est = vc.ContactEstimator(scene.model, detect="effort", evidence=ev)
            t0 = time.perf_counter()
            out = est.run(run.t, q, qd, tau=tau)
            us = (time.perf_counter() - t0) / len(run.t) * 1e6
            r = sustained_metrics(scene.model, run, out, link)
            print(
                f"| {link[6:]} ({frac}) | {name} | {r['delay'] * 1e3:.0f} | {r['right']:.1%} | "
                f"{r['median'] * 1e3:.1f} / {r['p95'] * 1e3:.1f} | {r['force']:.2f} | "
                f"{r['ambiguous']:.0%} | {r['sure_wrong']:.1%} | {r['extra']:.1%} | {us:.0f} |"
            )


if __name__ == "__main__":
    main()
