"""The default tracker's accuracy on the PyBullet scenes of the Python test
suite, at every sample spacing of the sweep: median, 95th percentile and
largest in-plane error over sustained contact (10 ms after the impact to
10 ms before the release), the fraction of those steps flagged ambiguous,
and how often the truth (within 3 mm) was the estimate or one of the
alternatives on those steps. Prints the rows of docs/ACCURACY.md.

Run: .venv/bin/python benches/python/accuracy_pybullet.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python" / "tests"))

import pybullet_scenes as ps  # noqa: E402

import velcontact as vc  # noqa: E402


def main() -> None:
    model = vc.RobotModel.from_urdf_string(ps.urdf())
    print("| scene | spacing (mm) | median (mm) | p95 (mm) | max (mm) | ambiguous | truth among answers when ambiguous |")
    print("|---|---|---|---|---|---|---|")
    for kind in ["cylinder", "wall_edge"]:
        run = ps.simulate(kind)
        tw = model.link_twists("shin", run.q, run.qd)
        sus = ps.sustained(run)
        for s in [0.0005, 0.001, 0.002, 0.003, 0.005, 0.01]:
            loc = vc.VelocityLocalizer(vc.Surface.from_link(model, "shin", spacing=s))
            est, _, flags, alt = loc.localize_series(
                tw, run.in_contact, t=run.t, return_flags=True, return_alternatives=True
            )
            e = np.linalg.norm(est[sus, :2] - run.contact_link[sus, :2], axis=1)
            e = np.where(np.isnan(e), 1.0, e)
            amb = np.array(flags)[sus] == "ambiguous"
            alts = alt["alternatives"][sus][:, :, :2]
            ea = np.linalg.norm(alts - run.contact_link[sus, None, :2], axis=2)
            hit = (np.min(np.where(np.isnan(ea), np.inf, ea), axis=1) <= 3e-3) | (e <= 3e-3)
            among = hit[amb].mean() if amb.any() else float("nan")
            print(
                f"| {kind} | {s * 1e3:g} | {np.median(e) * 1e3:.2f} | {np.percentile(e, 95) * 1e3:.1f} "
                f"| {e.max() * 1e3:.0f} | {amb.mean():.2f} | {among:.2f} |"
            )


if __name__ == "__main__":
    main()
