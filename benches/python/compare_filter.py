"""Side by side: one particle-filter step with velcontact against the
reference a user would otherwise write, NumPy with a
``scipy.spatial.cKDTree`` rebuilt per step (points only, one worker), for
1e3, 1e4 and 1e5 particles against a 200-point candidate curve.

The two are timed in interleaved rounds that alternate which goes first,
because this machine's speed drifts by tens of percent within minutes: each
round's ratio compares them at one speed. The reference was first measured on the
project's two-core machine at about 3.3 ms per step for 1e4 particles and 32 ms for 1e5; the
last column scales velcontact's time by the reference's in the same round,
to that speed (the goal: 1e4 particles within 0.3 ms).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benches/python/compare_filter.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import timeit

import numpy as np
import velcontact as vc
from interleave import interleaved
from scipy.spatial import cKDTree

# The reference's time per step (ms) as first measured on the project's machine.
REFERENCE_MS = {10_000: 3.3, 100_000: 32.0}


def curve(phase: float) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0, 1, 200)
    pts = np.column_stack([0.02 * np.cos(6 * s + phase), 0.02 * np.sin(6 * s + phase), 0.15 * s - 0.075])
    segs = np.column_stack([np.arange(199), np.arange(1, 200)])
    return pts, segs


def numpy_step(x: np.ndarray, logw: np.ndarray, pts: np.ndarray, rng: np.random.Generator, sm: float, sd: float):
    x = x + rng.normal(scale=sm, size=x.shape)
    d, _ = cKDTree(pts).query(x, workers=1)
    logw = logw - 0.5 * (d / sd) ** 2
    logw -= logw.max()
    w = np.exp(logw)
    w /= w.sum()
    if 1.0 / np.sum(w**2) < 0.5 * len(w):
        idx = np.searchsorted(np.cumsum(w), (rng.random() + np.arange(len(w))) / len(w))
        x, logw = x[np.minimum(idx, len(w) - 1)], np.zeros(len(w))
    return x, logw


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    args = ap.parse_args()
    if args.rounds < 1:
        raise SystemExit("--rounds must be positive")
    sets = [curve(k * 0.01) for k in range(16)]
    print(f"{'particles':>9} {'numpy+cKDTree ms':>17} {'velcontact ms':>14} {'speedup':>8} {'at reference ms':>16}")
    for n in (1_000, 10_000, 100_000):
        pf = vc.ParticleFilter(n, motion_std=5e-4, measurement_std=2e-3, seed=0)
        pf.reset(sets[0][0], segments=sets[0][1])
        k = [0]

        def ours() -> None:
            k[0] = (k[0] + 1) % 16
            pts, segs = sets[k[0]]
            pf.step(pts, segments=segs)

        rng = np.random.default_rng(0)
        state = [sets[0][0][rng.integers(0, 200, n)], np.zeros(n)]

        def theirs() -> None:
            k[0] = (k[0] + 1) % 16
            state[0], state[1] = numpy_step(state[0], state[1], sets[k[0]][0], rng, 5e-4, 2e-3)

        # Steps in a row, as a loop over a log runs them: at least 100 for
        # velcontact, whose thread pool sleeps when idle and whose particles
        # the reference's turn has pushed out of cache (at 1e4, a run of 20
        # steps timed that more than the steps: 0.37 ms against 0.27).
        n_np, n_vc = max(3, 20_000 // n), max(100, 2_000_000 // n)
        t_np, t_vc = interleaved(
            args.rounds,
            lambda: min(timeit.repeat(theirs, number=n_np, repeat=3)) / n_np,
            lambda: min(timeit.repeat(ours, number=n_vc, repeat=3)) / n_vc,
        )
        ratios = [a / b for a, b in zip(t_np, t_vc)]
        ref = REFERENCE_MS.get(n)
        scaled = f"{ref / statistics.median(ratios):>16.3f}" if ref else f"{'-':>16}"
        print(
            f"{n:>9} {statistics.median(t_np) * 1e3:>17.2f} {statistics.median(t_vc) * 1e3:>14.3f} "
            f"{statistics.median(ratios):>7.1f}x {scaled}"
        )
    print(f"(medians over {args.rounds} interleaved rounds; at reference: the reference's "
          "time in the issue divided by the median ratio)")


if __name__ == "__main__":
    main()
