"""The default tracker's accuracy on the PyBullet scenes of the Python test
suite, at every sample spacing of the sweep: median, 95th percentile and
largest in-plane error over sustained contact (10 ms after the impact to
10 ms before the release), the fraction of those steps flagged ambiguous,
how often the truth (within 3 mm) was the estimate or one of the
alternatives on those steps, and the oracle's (the zero-set point nearest
the truth, held through steps where none is within 3 mm). Then the spatial
scene (Fig. 10 in PyBullet) over 20 seeds. Prints the rows of
docs/ACCURACY.md.

Run: .venv/bin/python benches/python/accuracy_pybullet.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python" / "tests"))

import pybullet_scenes as ps  # noqa: E402
import velcontact as vc  # noqa: E402


def planar() -> None:
    print(
        "| scene | spacing (mm) | median (mm) | p95 (mm) | max (mm) | ambiguous "
        "| truth among answers when ambiguous | oracle median / p95 (mm) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for kind in ps.KINDS:
        sc = ps.scene(kind)
        run = sc.run
        tw = sc.twists()
        sus = ps.sustained(run)
        ax = list(sc.plane)
        orc = None
        for s in [0.0005, 0.001, 0.002, 0.003, 0.005, 0.01]:
            loc = vc.VelocityLocalizer(vc.Surface.from_link(sc.model, sc.link, spacing=s))
            if orc is None:
                eo = sc.errors(ps.oracle(sc, loc), sus)
                orc = f"{np.median(eo) * 1e3:.2f} / {np.percentile(eo, 95) * 1e3:.1f}"
            est, _, flags, alt = loc.localize_series(
                tw, run.in_contact, t=run.t, return_flags=True, return_alternatives=True
            )
            e = sc.errors(est, sus)
            amb = np.array(flags)[sus] == "ambiguous"
            alts = alt["alternatives"][sus][:, :, ax]
            ea = np.linalg.norm(alts - run.contact_link[sus][:, None, ax], axis=2)
            hit = (np.min(np.where(np.isnan(ea), np.inf, ea), axis=1) <= 3e-3) | (e <= 3e-3)
            among = hit[amb].mean() if amb.any() else float("nan")
            print(
                f"| {kind} | {s * 1e3:g} | {np.median(e) * 1e3:.2f} | {np.percentile(e, 95) * 1e3:.1f} "
                f"| {e.max() * 1e3:.0f} | {amb.mean():.2f} | {among:.2f} | {orc} |"
            )


def spatial() -> None:
    m = vc.RobotModel.from_urdf_string(ps.cylinder_urdf(), floating_base=True)
    surface = vc.Surface.from_link(m, "cylinder", spacing=0.002)
    print()
    print(
        "| Fig. 10 in PyBullet | within 5 mm at 50 ms | median at 50 ms (mm) | median over the pivot after 50 ms (mm) |"
    )
    print("|---|---|---|---|")
    for spin in (0.0, 3.0):
        fall = ps.simulate_fall(spin=spin)
        cw = fall.contact_world
        on_edge = fall.in_contact & (np.abs(cw[:, 0]) < 3e-3) & (np.abs(cw[:, 2] - 0.1) < 3e-3)
        k0 = int(np.argmax(fall.in_contact))
        kend = k0 + int(np.argmin(on_edge[k0:]))
        k50 = int(np.searchsorted(fall.t, fall.t[k0] + 0.05 - 1e-9))
        T = len(fall.t)
        at50, over = [], []
        for seed in range(20):
            loc = vc.SpatialLocalizer(m, "cylinder", surface, seed=seed)
            est = loc.localize_series(
                np.zeros((T, 0)), np.zeros((T, 0)), fall.in_contact,
                base_poses=fall.base_pose, base_twists=fall.base_twist, t=fall.t,
            )
            e = np.linalg.norm(est - cw, axis=1)
            at50.append(e[k50])
            over.append(np.median(e[k50:kend]))
        at50, over = np.array(at50), np.array(over)
        print(
            f"| spin {spin:g} rad/s | {int(np.sum(at50 < 5e-3))} / 20 | {np.median(at50) * 1e3:.1f} "
            f"| {np.median(over) * 1e3:.1f} |"
        )


if __name__ == "__main__":
    planar()
    spatial()
