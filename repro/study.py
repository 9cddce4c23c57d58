"""The paper's five-bar sensitivity study (Sec. V-A, Fig. 4), rerun with
velcontact on the MuJoCo scene of `repro/fivebar.py`.

Methods, all localizing the contact on `distal_b` from the motor encoders
(the knees come from the loop closure):

- Position: the finite motion of the link over 0.02 s, `log(H0^-1 H1) / dt`
  (Sec. III-A), then the velocity constraint on that twist;
- Velocity(q): motor velocities by finite difference over the same 0.02 s;
- Velocity(q, qdot): velocities at 4000 Hz, low-pass filtered (Butterworth,
  order 2, -3 dB at 142 Hz);
- Velocity(q, qdot) sampled: the same with Algorithm 1 as printed (the
  thresholded samples) instead of velcontact's exact zero set;
- Velocity(q, qdot) SG: velocities by a causal Savitzky-Golay fit, a
  quadratic least-squares fit over the same 0.02 s window as Velocity(q),
  its slope taken at the newest sample (no lag for a motion that is
  quadratic over the window, where the window's difference lags 10 ms);
- Torque(q), Torque(q, qdot): the external motor torques
  `G^T (M qdd + h) - tau_m` from the same two velocity estimates (the loop's
  constraint forces drop out under `G^T`, `G = dq/dq_motors`), then the
  frictionless fit of Sec. III-B over the link's surface samples;

Error: the RMS, over the 100 ms window that starts 100 ms after MuJoCo
first reports the contact, of the distance in the plane between the
estimate and MuJoCo's contact point. Noise enters the measurements only, so
one simulation serves every trial of a sweep.

Run: `.venv/bin/python -m repro.study` (add `--trials 10` for a quick run).
Writes `repro/results/trials.csv`, the figure `docs/figures/fig4.png` (also
`repro/results/fig4.png`) and the tables of `docs/REPRODUCTION.md`.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import velcontact as vc
from velcontact.signal import LowPass, finite_difference

from . import fivebar

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "repro" / "results"
FIGURES = ROOT / "docs" / "figures"
LINK = "distal_b"
WINDOW = 80  # 0.02 s at 4000 Hz
GRAVITY = np.array([0.0, -9.81, 0.0])
# "Velocity(q,qdot) sampled" is Algorithm 1 as printed: the thresholded
# surface samples (0.5 mm apart) instead of velcontact's exact zero set.
# velcontact's statistical gate joins once the study supplies a twist
# covariance (without one the gate is not used and the row would repeat
# Velocity(q,qdot)).
METHODS = [
    "Position",
    "Velocity(q)",
    "Velocity(q,qdot)",
    "Velocity(q,qdot) sampled",
    "Velocity(q,qdot) SG",
    "Torque(q)",
    "Torque(q,qdot)",
]
SWEEPS: dict[str, list[float]] = {
    "encoder_bits": [8, 10, 12, 14, 16, 18, 20],
    "torque_noise_nm": [0.0, 0.001, 0.003, 0.01, 0.03],
    "geometric_noise_pct": [0.0, 1.0, 2.0, 5.0, 10.0],
    "inertial_noise_pct": [0.0, 5.0, 10.0, 20.0, 50.0],
}
BASELINE_BITS = 16


def fivebar_urdf(l1a: float, l2a: float, l1b: float, l2b: float) -> str:
    """The five-bar URDF with the given link lengths (the estimator's model):
    the knee offsets of both chains and the collision box of `distal_b`, the
    link localized on (`l2a` enters through the loop closure's anchor)."""
    src = fivebar.URDF.read_text()
    for side, l1 in (("a", l1a), ("b", l1b)):
        knee = f'<child link="distal_{side}"/>\n    <origin xyz="0.08 0 0"'
        assert knee in src, "examples/fivebar/fivebar.urdf changed its layout"
        src = src.replace(knee, f'<child link="distal_{side}"/>\n    <origin xyz="{l1} 0 0"')
    head, tail = src.split('<link name="distal_b">', 1)
    box = '<origin xyz="0.075 0 0"/>\n      <geometry><box size="0.15 0.01 0.01"/>'
    tail = tail.replace(box, f'<origin xyz="{l2b / 2} 0 0"/>\n      <geometry><box size="{l2b} 0.01 0.01"/>', 1)
    return head + '<link name="distal_b">' + tail


def model_for(lengths: tuple[float, float, float, float]) -> vc.RobotModel:
    """The estimator's model with link lengths `(l1a, l2a, l1b, l2b)`."""
    m = vc.RobotModel.from_urdf_string(fivebar_urdf(*lengths))
    m.add_loop_closure("distal_a", [lengths[1], 0, 0], "distal_b", [lengths[3], 0, 0], ["knee_a", "knee_b"])
    return m


@dataclass
class Scene:
    run: fivebar.Run
    seg: slice  # samples used (from before contact to the end of the window)
    k0: int  # first contact sample (absolute)
    eval_idx: np.ndarray  # absolute sample indices of the evaluation window


def scene() -> Scene:
    run = fivebar.simulate()
    assert run.link == LINK, f"the contact is on {run.link}"
    k0 = int(np.argmax(run.in_contact))
    start = max(0, k0 - int(0.1 * fivebar.RATE))
    e0, e1 = k0 + int(0.1 * fivebar.RATE), k0 + int(0.2 * fivebar.RATE)
    if e1 > len(run.t) or not run.in_contact[e0:e1].all():
        raise RuntimeError("the simulated contact does not last the evaluation window")
    return Scene(run, slice(start, e1), k0, np.arange(e0, e1))


def loop_states(m: vc.RobotModel, qm: np.ndarray, guess: np.ndarray) -> np.ndarray:
    """Full joint angles from motor angles, each solve started at the last."""
    out = np.empty((len(qm), 4))
    q = guess.copy()
    for k, (a, b) in enumerate(qm):
        q[0], q[2] = a, b
        q = m.solve_loop(q)
        out[k] = q
    return out


def loop_jacobians(m: vc.RobotModel, q: np.ndarray) -> np.ndarray:
    """G (T, 4, 2): full joint velocities per unit motor velocity."""
    g = np.empty((len(q), 4, 2))
    for k, qk in enumerate(q):
        g[k, :, 0] = m.solve_loop_velocities(qk, np.array([1.0, 0, 0, 0]))
        g[k, :, 1] = m.solve_loop_velocities(qk, np.array([0, 0, 1.0, 0]))
    return g


def savgol_slope(x: np.ndarray, dt: float, window: int) -> np.ndarray:
    """Causal Savitzky-Golay velocities of `x` `(T, n)`: per sample, the
    slope at that sample of the quadratic least-squares fit to the last
    `window` samples (fewer at the start, down to 3; the first sample's
    slope is 0)."""
    out = np.zeros_like(x)
    cache: dict[int, np.ndarray] = {}
    for k in range(1, len(x)):
        n = min(window, k + 1)
        if n not in cache:
            # Rows of the fit's pseudo-inverse; the slope at tau = 0 is the
            # coefficient of tau (the newest sample at tau = 0, older ones
            # at tau = -dt, -2 dt, ...).
            tau = -dt * np.arange(n - 1, -1, -1)
            deg = 2 if n >= 3 else 1
            cache[n] = np.linalg.pinv(np.vander(tau, deg + 1, increasing=True))[1]
        out[k] = cache[n] @ x[k - n + 1 : k + 1]
    return out


def velocity_estimate(m: vc.RobotModel, q: np.ndarray, g: np.ndarray, qdm: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The link's body twists `(T, 6)` from motor velocities (the knees'
    through the loop)."""
    qd = np.einsum("kij,kj->ki", g, qdm)
    return m.link_twists(LINK, q, qd)


def estimate_world(m: vc.RobotModel, q: np.ndarray, est_link: np.ndarray) -> np.ndarray:
    poses = m.link_poses(LINK, q)
    return np.einsum("kij,kj->ki", poses[:, :3, :3], est_link) + poses[:, :3, 3]


def torque_estimates(m: vc.RobotModel, surface_rows: np.ndarray, surface_pts: np.ndarray, q, g, qdm, t, tau_m, idx):
    """Frictionless torque-based estimates (link frame) at samples `idx`."""
    qd = np.einsum("kij,kj->ki", g, qdm)
    qdd = np.gradient(qd, t, axis=0)
    out = np.full((len(idx), 3), np.nan)
    for j, k in enumerate(idx):
        tau_full = m.mass_matrix(q[k]) @ qdd[k] + m.bias_forces(q[k], qd[k], gravity=GRAVITY)
        tau_ext = g[k].T @ tau_full - tau_m[k]
        jb = m.body_jacobian(LINK, q[k])  # (6, 4), [v; w] in the link frame
        a = -(surface_rows @ jb @ g[k])  # (n, 2): torque per unit pushing force
        den = np.einsum("ij,ij->i", a, a)
        lam = (a @ tau_ext) / np.maximum(den, 1e-30)
        res = np.linalg.norm(tau_ext[None, :] - a * lam[:, None], axis=1)
        res[lam <= 0] = np.inf  # the obstacle pushes, it does not pull
        best = int(np.argmin(res))
        if np.isfinite(res[best]):
            out[j] = surface_pts[best]
    return out


def trial(sc: Scene, cond: dict, rng: np.random.Generator, methods=METHODS,
          enc_rng: np.random.Generator | None = None) -> dict[str, float]:
    """One noisy trial: RMS error (m) of each method over the window.
    `enc_rng` draws the encoder noise (default `rng`); the study passes one
    per trial index, the same in every condition (common random numbers), so
    a method that ignores a perturbation gives the same errors under it."""
    enc_rng = rng if enc_rng is None else enc_rng
    run, seg = sc.run, sc.seg
    t = run.t[seg]
    truth = run.contact[sc.eval_idx, :2]
    lengths = [fivebar.L1, fivebar.L2, fivebar.L1, fivebar.L2]
    if cond["geometric_noise_pct"] > 0:
        lengths = [x * (1 + rng.normal() * cond["geometric_noise_pct"] / 100) for x in lengths]
    m = model_for((lengths[0], lengths[1], lengths[2], lengths[3]))
    if cond["inertial_noise_pct"] > 0:
        scales = np.clip(1 + rng.normal(size=m.num_bodies) * cond["inertial_noise_pct"] / 100, 0.05, None)
        m = m.with_scaled_inertia(scales)
    sigma = 2 * np.pi / 2 ** cond["encoder_bits"]
    qm = run.q[seg][:, [0, 2]] + enc_rng.normal(size=(len(t), 2)) * sigma
    q = loop_states(m, qm, run.q[seg.start])
    g = loop_jacobians(m, q)
    surface = vc.Surface.planar_from_link(m, LINK, spacing=5e-4)
    in_contact = run.in_contact[seg]
    rel = sc.eval_idx - seg.start
    out = {}

    qdm_fd = finite_difference(qm, t, window=WINDOW)
    qdm_lp = LowPass(2, 142.0, fivebar.RATE, channels=2).filter(finite_difference(qm, t, window=1))
    qdm_sg = savgol_slope(qm, float(t[1] - t[0]), WINDOW) if "Velocity(q,qdot) SG" in methods else qdm_lp

    def err(est_link: np.ndarray) -> float:
        w = estimate_world(m, q[rel], est_link)[:, :2]
        e = np.linalg.norm(w - truth, axis=1)
        e = np.where(np.isnan(e), 0.1, e)  # no estimate counts as 10 cm
        return float(np.sqrt(np.mean(e**2)))

    loc = vc.VelocityLocalizer(surface)
    if "Position" in methods:
        poses = m.link_poses(LINK, q)
        est, _ = vc.PositionLocalizer(surface).localize_series(poses, in_contact, t, window=WINDOW)
        out["Position"] = err(est[rel])
    for name, qdm, lz in [("Velocity(q)", qdm_fd, loc), ("Velocity(q,qdot)", qdm_lp, loc),
                          ("Velocity(q,qdot) sampled", qdm_lp, vc.VelocityLocalizer(surface, exact=False)),
                          ("Velocity(q,qdot) SG", qdm_sg, loc)]:
        if name in methods:
            est, _ = lz.localize_series(velocity_estimate(m, q, g, qdm, t), in_contact, t=t)
            out[name] = err(est[rel])
    tau_m = run.tau[seg] + rng.normal(size=(len(t), 2)) * cond["torque_noise_nm"]
    rows = np.column_stack([surface.normals, np.cross(surface.points, surface.normals)])
    for name, qdm in [("Torque(q)", qdm_fd), ("Torque(q,qdot)", qdm_lp)]:
        if name in methods:
            est = torque_estimates(m, rows, surface.points, q, g, qdm, t, tau_m, rel)
            out[name] = err(est)
    return out


def conditions(sweeps: Mapping[str, Sequence[float]]) -> list[tuple[str, float, dict]]:
    base = {
        "encoder_bits": BASELINE_BITS,
        "torque_noise_nm": 0.0,
        "geometric_noise_pct": 0.0,
        "inertial_noise_pct": 0.0,
    }
    out = []
    for sweep, levels in sweeps.items():
        for lv in levels:
            c = dict(base)
            c[sweep] = lv
            out.append((sweep, lv, c))
    return out


def z_test(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Two-sample z statistic of mean(a) - mean(b) and its two-sided p."""
    z = (a.mean() - b.mean()) / math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b) + 1e-300)
    return z, math.erfc(abs(z) / math.sqrt(2))


def run_study(
    trials: int, sweeps: Mapping[str, Sequence[float]], seed: int = 0, progress: bool = True, methods=METHODS
):
    sc = scene()
    rows = []
    conds = conditions(sweeps)
    total = len(conds) * trials
    t0 = time.time()
    for ci, (sweep, lv, cond) in enumerate(conds):
        rng = np.random.default_rng([seed, ci])
        for k in range(trials):
            errs = trial(sc, cond, rng, methods, enc_rng=np.random.default_rng([seed, 10_000 + k]))
            for meth, e in errs.items():
                rows.append({"sweep": sweep, "level": lv, "trial": k, "method": meth, "rms_error_m": e})
            done = ci * trials + k + 1
            if progress and sys.stderr.isatty():
                bar = "=" * int(30 * done / total)
                sys.stderr.write(f"\r[{bar:<30}] {done}/{total} trials, {time.time() - t0:.0f} s")
    if progress and sys.stderr.isatty():
        sys.stderr.write("\n")
    return rows


def rms_interval(e: np.ndarray) -> tuple[float, float, float]:
    """The RMS of the per-trial errors `e` and its 95% confidence interval:
    the normal interval of the mean of `e**2`, through the square root."""
    sq = e**2
    m = float(sq.mean())
    half = 1.96 * float(sq.std(ddof=1)) / math.sqrt(len(sq)) if len(sq) > 1 else 0.0
    return math.sqrt(m), math.sqrt(max(m - half, 0.0)), math.sqrt(m + half)


def table(rows, sweep: str, methods=METHODS) -> dict[str, dict[float, np.ndarray]]:
    out: dict[str, dict[float, list]] = {}
    for r in rows:
        if r["sweep"] == sweep:
            out.setdefault(r["method"], {}).setdefault(r["level"], []).append(r["rms_error_m"])
    return {m: {lv: np.array(v) for lv, v in d.items()} for m, d in out.items()}


def write_outputs(rows, trials: int, seconds: float) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS / "trials.csv.tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["sweep", "level", "trial", "method", "rms_error_m"])
        w.writeheader()
        w.writerows(rows)
    tmp.replace(RESULTS / "trials.csv")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
    labels = {"encoder_bits": "(a) Encoder resolution (bits)", "torque_noise_nm": "(b) Torque noise (N m)",
              "geometric_noise_pct": "(c) Geometric noise (%)", "inertial_noise_pct": "(d) Inertial noise (%)"}
    for ax, sweep in zip(axes, SWEEPS):
        tb = table(rows, sweep)
        for meth, d in tb.items():
            lv = sorted(d)
            mid, lo, hi = zip(*(rms_interval(d[x]) for x in lv))
            line = ax.plot(lv, np.array(mid) * 1e3, marker="o", markersize=3, label=meth)[0]
            ax.fill_between(lv, np.array(lo) * 1e3, np.array(hi) * 1e3, color=line.get_color(), alpha=0.15, lw=0)
        ax.set_xlabel(labels[sweep])
        ax.set_ylabel("RMS error (mm)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Fig. 4 rerun: RMS error over {trials} trials per condition, 95% confidence bands", fontsize=9)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    for path in (RESULTS / "fig4.png", FIGURES / "fig4.png"):
        fig.savefig(path.with_suffix(".tmp.png"), dpi=150 if path.parent == FIGURES else 120)
        path.with_suffix(".tmp.png").replace(path)
    write_markdown(rows, trials, seconds)


def write_markdown(rows, trials: int, seconds: float) -> None:
    lines = []
    for sweep in SWEEPS:
        tb = table(rows, sweep)
        levels = sorted(next(iter(tb.values())))
        lines.append(f"\n### {sweep} ({trials} trials per condition; RMS over trials of the per-trial RMS error, mm)\n")
        lines.append("| method | " + " | ".join(f"{lv:g}" for lv in levels) + " | z (extremes) | p |")
        lines.append("|---|" + "---|" * (len(levels) + 2))
        for meth, d in tb.items():
            z, p = z_test(d[levels[0]], d[levels[-1]])
            vals = " | ".join(f"{np.sqrt(np.mean(d[lv] ** 2)) * 1e3:.3g}" for lv in levels)
            lines.append(f"| {meth} | {vals} | {z:.1f} | {p:.2g} |")
    doc = ROOT / "docs" / "REPRODUCTION.md"
    text = doc.read_text() if doc.exists() else ""
    begin, end = "<!-- tables:begin -->", "<!-- tables:end -->"
    note = " Preliminary: too few trials for the study's claims." if trials < 100 else ""
    generated = (
        f"{begin}\nGenerated by `python -m repro.study` ({trials} trials, {seconds:.0f} s on this machine).{note}\n"
        + "\n".join(lines)
        + f"\n{end}"
    )
    if begin in text:
        text = text.split(begin)[0] + generated + text.split(end)[1]
    else:
        text += "\n" + generated + "\n"
    doc.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    t0 = time.time()
    rows = run_study(a.trials, SWEEPS, a.seed)
    secs = time.time() - t0
    write_outputs(rows, a.trials, secs)
    print(
        f"{len(rows)} results in {secs:.0f} s: {RESULTS / 'trials.csv'}, {RESULTS / 'fig4.png'}, docs/REPRODUCTION.md"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
