"""The paper's hardware experiments, rerun in simulation.

- Minitaur-like (Fig. 6-8). The Minitaur's leg is a five-bar on coaxial
  motors, so the scene of `repro/fivebar.py` stands in for it. The leg is
  swept into the fixed rod with six commanded leg spreads, which moves the
  contact along the distal link. 100 noisy estimates are taken at each
  position, with 16-bit encoders as on the robot, and the mean error and
  standard deviation of the position and velocity methods are reported
  (the paper measured 0.57 cm and 0.48 cm on hardware). Then the error
  against the window / `dt` from 10 to 100 ms (Fig. 8).
- DD Hand-like finger (Fig. 9): the distal link pressed on a fixed
  cylinder while the commanded axis swings, the contact tracked along it.
- Fig. 10: the particles over time of the cylinder falling on a box edge
  (`python/tests/mujoco_fig10.py`), as a figure.

Run: `.venv/bin/python -m repro.experiments [--trials N]`; writes
`repro/results/minitaur.csv`, `repro/results/fig8.png`, `repro/results/fig9.png`,
`repro/results/fig10.png` (copied to `docs/figures/`), and the tables of
`docs/REPRODUCTION.md`.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import velcontact as vc
from velcontact.signal import finite_difference

from . import fivebar, study

SPREADS_DEG = [55, 58, 62, 66, 70, 74]
WINDOWS_MS = [10, 20, 30, 40, 50, 60, 80, 100]
BITS = 16


def estimates(sc: study.Scene, m: vc.RobotModel, surface: vc.Surface, rng, window: int) -> dict[str, float]:
    """Mean planar error (m) over the evaluation window, for the position
    and velocity methods at finite-difference `window` samples."""
    run, seg = sc.run, sc.seg
    t = run.t[seg]
    sigma = 2 * np.pi / 2**BITS
    qm = run.q[seg][:, [0, 2]] + rng.normal(size=(len(t), 2)) * sigma
    q = study.loop_states(m, qm, run.q[seg.start])
    rel = sc.eval_idx - seg.start
    truth = run.contact[sc.eval_idx, :2]
    in_contact = run.in_contact[seg]
    out = {}

    def err(est_link: np.ndarray) -> float:
        w = study.estimate_world(m, q[rel], est_link)[:, :2]
        e = np.linalg.norm(w - truth, axis=1)
        return float(np.mean(np.where(np.isnan(e), 0.1, e)))

    est, _ = vc.PositionLocalizer(surface).localize_series(m.link_poses(study.LINK, q), in_contact, t, window=window)
    out["Position"] = err(est[rel])
    g = study.loop_jacobians(m, q)
    tw = study.velocity_estimate(m, q, g, finite_difference(qm, t, window=window), t)
    est, _ = vc.VelocityLocalizer(surface).localize_series(tw, in_contact, t=t)
    out["Velocity(q)"] = err(est[rel])
    return out


def scene_for(spread_deg: float) -> study.Scene:
    run = fivebar.simulate(spread=np.radians(spread_deg))
    k0 = int(np.argmax(run.in_contact))
    start = max(0, k0 - int(0.1 * fivebar.RATE))
    e0, e1 = k0 + int(0.1 * fivebar.RATE), k0 + int(0.2 * fivebar.RATE)
    if run.link != study.LINK or e1 > len(run.t) or not run.in_contact[e0:e1].all():
        raise RuntimeError(f"spread {spread_deg}: the contact does not last the window on {study.LINK}")
    return study.Scene(run, slice(start, e1), k0, np.arange(e0, e1))


def minitaur(trials: int, seed: int = 0) -> tuple[list[dict], list[dict]]:
    m = study.model_for((fivebar.L1, fivebar.L2, fivebar.L1, fivebar.L2))
    surface = vc.Surface.planar_from_link(m, study.LINK, spacing=5e-4)
    rows, window_rows = [], []
    for i, sp in enumerate(SPREADS_DEG):
        sc = scene_for(sp)
        h = m.link_pose(study.LINK, sc.run.q[sc.eval_idx[0]])
        x_link = (h[:3, :3].T @ (sc.run.contact[sc.eval_idx[0]] - h[:3, 3]))[0]
        rng = np.random.default_rng([seed, i])
        for k in range(trials):
            for meth, e in estimates(sc, m, surface, rng, study.WINDOW).items():
                rows.append({"spread_deg": sp, "contact_x_m": x_link, "trial": k, "method": meth, "error_m": e})
    sc = scene_for(62)
    rng = np.random.default_rng([seed, 99])
    for w_ms in WINDOWS_MS:
        for k in range(trials):
            for meth, e in estimates(sc, m, surface, rng, int(w_ms * fivebar.RATE / 1000)).items():
                window_rows.append({"window_ms": w_ms, "trial": k, "method": meth, "error_m": e})
    return rows, window_rows


DD_RADIUS = 0.02
DD_SWEEP = (0.3, 1.0)  # rad, Hz


def ddhand(path: Path, trials: int, seed: int = 0) -> dict[str, np.ndarray]:
    """DD Hand-like finger (Fig. 9): the distal link pressed on a fixed
    cylinder of 2 cm radius while the commanded axis swings, so the contact
    travels some 9 cm along the link and rolls around the cylinder. Errors
    (m) of each method over the sustained contact (from 50 ms after first
    contact), per trial (16-bit encoders)."""
    n = np.array([0.959, 0.283])  # the link's -y normal at first contact
    c = tuple(np.array([0.049, 0.0897]) + DD_RADIUS * n)
    run = fivebar.simulate(duration=1.5, radius=DD_RADIUS, contact=c, sweep=DD_SWEEP)
    if run.link != study.LINK:
        raise RuntimeError(f"the DD Hand scene touched {run.link}")
    k0 = int(np.argmax(run.in_contact))
    seg = slice(max(0, k0 - 400), len(run.t))
    idx = np.arange(k0 + 200, len(run.t))
    idx = idx[run.in_contact[idx]]
    m = study.model_for((fivebar.L1, fivebar.L2, fivebar.L1, fivebar.L2))
    surface = vc.Surface.planar_from_link(m, study.LINK, spacing=5e-4)
    out: dict[str, list] = {"Position": [], "Velocity(q)": [], "Velocity(q,qdot)": []}
    rng = np.random.default_rng([seed, 7])
    t = run.t[seg]
    rel = idx - seg.start
    truth = run.contact[idx, :2]
    trace: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
    for _ in range(trials):
        qm = run.q[seg][:, [0, 2]] + rng.normal(size=(len(t), 2)) * 2 * np.pi / 2**BITS
        q = study.loop_states(m, qm, run.q[seg.start])
        g = study.loop_jacobians(m, q)
        ests = {}
        est, _ = vc.PositionLocalizer(surface).localize_series(
            m.link_poses(study.LINK, q), run.in_contact[seg], t, window=study.WINDOW
        )
        ests["Position"] = est
        for name, qdm in [
            ("Velocity(q)", finite_difference(qm, t, window=study.WINDOW)),
            (
                "Velocity(q,qdot)",
                vc.signal.LowPass(2, 142.0, fivebar.RATE, channels=2).filter(finite_difference(qm, t, window=1)),
            ),
        ]:
            est, _ = vc.VelocityLocalizer(surface).localize_series(
                study.velocity_estimate(m, q, g, qdm, t), run.in_contact[seg], t=t
            )
            ests[name] = est
        for name, est in ests.items():
            w = study.estimate_world(m, q[rel], est[rel])[:, :2]
            e = np.linalg.norm(w - truth, axis=1)
            out[name].append(np.where(np.isnan(e), 0.1, e))
        if trace is None:
            h = m.link_poses(study.LINK, run.q[idx])
            x_true = np.einsum("kji,kj->ki", h[:, :3, :3], run.contact[idx] - h[:, :3, 3])[:, 0]
            trace = (run.t[idx] - run.t[k0], x_true, ests["Velocity(q,qdot)"][rel][:, 0], ests["Position"][rel][:, 0])
    assert trace is not None, "no trial"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(trace[0], trace[1] * 1e3, "k", lw=2, label="MuJoCo contact")
    ax.plot(trace[0], trace[2] * 1e3, ".", ms=1, label="Velocity(q,qdot)")
    ax.plot(trace[0], trace[3] * 1e3, ".", ms=1, label="Position")
    ax.set_xlabel("time after first contact (s)")
    ax.set_ylabel("contact along the link (mm)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    out_arr = {k: np.array(v) for k, v in out.items()}
    out_arr["_range_mm"] = np.array([trace[1].min() * 1e3, trace[1].max() * 1e3])
    return out_arr


def fig10(path: Path) -> list[tuple[float, float]]:
    """Particles over time on the cylinder, unrolled; returns (ms, error mm)."""
    sys.path.insert(0, str(study.ROOT / "python" / "tests"))
    import mujoco_fig10 as f10

    fall = f10.simulate(yaw_deg=0.0, spin=3.0)
    m = vc.RobotModel.from_urdf_string(f10.URDF, floating_base=True)
    s = vc.Surface.from_link(m, "cylinder", spacing=0.002)
    loc = vc.VelocityLocalizer(s)
    k0 = int(np.argmax(fall.in_contact))
    # SpatialLocalizer's defaults: measurement_std = 1e-3 R (R the surface's
    # radius), motion_std a fifth of it, 2000 particles.
    me = 1e-3 * np.linalg.norm(s.points, axis=1).max()
    pf = vc.ParticleFilter(2000, motion_std=0.2 * me, measurement_std=me, seed=0)
    snaps, errs = {}, []
    prev: np.ndarray = np.eye(4)
    started = False
    before = fall.base_twist[k0 - 1]
    for k in range(k0, k0 + 60):
        hm = m.link_pose("cylinder", np.zeros(0), base_pose=fall.base_pose[k])
        c = loc.candidates(fall.base_twist[k], twist_before=before)
        pts = c.zero_set_points @ hm[:3, :3].T + hm[:3, 3] if len(c.zero_set_points) else np.zeros((0, 3))
        if not started:
            if len(pts) == 0:
                prev = hm
                continue
            pf.reset(pts, segments=c.zero_set_segments)
            started = True
        else:
            pf.step(pts, segments=c.zero_set_segments if len(pts) else None, link_motion=hm @ np.linalg.inv(prev))
        prev = hm
        ms = (fall.t[k] - fall.t[k0]) * 1e3
        modes = pf.modes()
        est = modes[0][0] if modes else pf.estimate()
        errs.append((ms, float(np.linalg.norm(est - fall.contact_world[k]) * 1e3)))
        for want in (0, 10, 25, 50):
            if want not in snaps and ms >= want - 1e-9:
                # Particles in the link frame, unrolled: angle around the axis and height.
                p = (pf.particles - hm[:3, 3]) @ hm[:3, :3]
                truth = hm[:3, :3].T @ (fall.contact_world[k] - hm[:3, 3])
                snaps[want] = (p, truth)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(snaps), figsize=(4 * len(snaps), 3.5), sharey=True)
    for ax, (ms, (p, truth)) in zip(axes, sorted(snaps.items())):
        ax.scatter(np.degrees(np.arctan2(p[:, 1], p[:, 0])), p[:, 2] * 1e3, s=1, c="k")
        ax.scatter([np.degrees(np.arctan2(truth[1], truth[0]))], [truth[2] * 1e3], s=40, c="tab:blue")
        ax.set_title(f"{ms} ms after impact")
        ax.set_xlabel("angle around the axis (deg)")
        ax.set_xlim(-180, 180)
    axes[0].set_ylabel("height along the axis (mm)")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    return errs


def write(rows, window_rows, fig10_errs, dd, trials: int, seconds: float) -> None:
    res = study.RESULTS
    res.mkdir(parents=True, exist_ok=True)
    with open(res / "minitaur.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    for meth in ["Position", "Velocity(q)"]:
        mean = [
            np.mean([r["error_m"] for r in window_rows if r["method"] == meth and r["window_ms"] == w]) * 1e3
            for w in WINDOWS_MS
        ]
        ax.plot(WINDOWS_MS, mean, marker="o", label=meth)
    ax.set_xlabel("window / dt (ms)")
    ax.set_ylabel("mean error (mm)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(res / "fig8.png", dpi=150)
    lines = [
        f"\n### Minitaur-like leg ({trials} estimates per position, 16-bit encoders;"
        " mean error ± standard deviation, mm)\n",
        "| contact on the link (mm) | Position | Velocity(q) |",
        "|---|---|---|",
    ]
    for sp in SPREADS_DEG:
        sel = [r for r in rows if r["spread_deg"] == sp]
        cell = {}
        for meth in ["Position", "Velocity(q)"]:
            e = np.array([r["error_m"] for r in sel if r["method"] == meth]) * 1e3
            cell[meth] = f"{e.mean():.2f} ± {e.std(ddof=1):.2f}"
        lines.append(f"| {sel[0]['contact_x_m'] * 1e3:.0f} | {cell['Position']} | {cell['Velocity(q)']} |")
    cell = {}
    for meth in ["Position", "Velocity(q)"]:
        e = np.array([r["error_m"] for r in rows if r["method"] == meth]) * 1e3
        cell[meth] = f"{e.mean():.2f} ± {e.std(ddof=1):.2f}"
    lines.append(f"| all positions | {cell['Position']} | {cell['Velocity(q)']} |")
    lines += [f"\n### Error against the window (Fig. 8; {trials} trials each, mean, mm)\n",
              "| window (ms) | " + " | ".join(str(w) for w in WINDOWS_MS) + " |", "|---|" + "---|" * len(WINDOWS_MS)]
    for meth in ["Position", "Velocity(q)"]:
        vals = [
            np.mean([r["error_m"] for r in window_rows if r["method"] == meth and r["window_ms"] == w]) * 1e3
            for w in WINDOWS_MS
        ]
        lines.append(f"| {meth} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")
    lines += [
        f"\n### DD Hand-like finger (Fig. 9; {dd['Position'].shape[0]} trials, 16-bit encoders; the contact travels "
        f"{dd['_range_mm'][0]:.0f}-{dd['_range_mm'][1]:.0f} mm along the link; error over the sustained contact, mm)\n",
        "| method | median | RMS | 95th percentile |",
        "|---|---|---|---|",
    ]
    for meth in ["Position", "Velocity(q)", "Velocity(q,qdot)"]:
        e = dd[meth].ravel() * 1e3
        lines.append(f"| {meth} | {np.median(e):.2f} | {np.sqrt(np.mean(e**2)):.2f} | {np.percentile(e, 95):.2f} |")
    lines += [
        "\n### Fig. 10 (particle filter; error of the heaviest mode, mm)\n",
        "| ms after impact | " + " | ".join(f"{ms:.0f}" for ms, _ in fig10_errs[::10]) + " |",
        "|---|" + "---|" * len(fig10_errs[::10]),
        "| error | " + " | ".join(f"{e:.1f}" for _, e in fig10_errs[::10]) + " |",
    ]
    doc = study.ROOT / "docs" / "REPRODUCTION.md"
    text = doc.read_text()
    begin, end = "<!-- experiments:begin -->", "<!-- experiments:end -->"
    gen = (
        f"{begin}\nGenerated by `python -m repro.experiments` ({trials} trials, {seconds:.0f} s).\n"
        + "\n".join(lines)
        + f"\n{end}"
    )
    text = text.split(begin)[0] + gen + text.split(end)[1] if begin in text else text + "\n" + gen + "\n"
    doc.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    a = ap.parse_args(argv)
    t0 = time.time()
    rows, window_rows = minitaur(a.trials)
    study.RESULTS.mkdir(parents=True, exist_ok=True)
    errs = fig10(study.RESULTS / "fig10.png")
    dd = ddhand(study.RESULTS / "fig9.png", max(1, a.trials // 10))
    write(rows, window_rows, errs, dd, a.trials, time.time() - t0)
    # The figures the docs embed, committed beside them.
    study.FIGURES.mkdir(parents=True, exist_ok=True)
    for name in ("fig8.png", "fig9.png", "fig10.png"):
        shutil.copyfile(study.RESULTS / name, study.FIGURES / name)
    print(f"done in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
