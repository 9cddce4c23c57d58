"""Side by side from Python: Algorithm 1's candidate indices with velcontact
against NumPy's ``np.nonzero(np.abs(A @ V) < eps)`` on the same rows, one
thread each, at 1e4, 1e5 and 1e6 samples. Prints ns per sample for the
call users make, ``VelocityLocalizer(surface, eps=eps, exact=False)
.candidates(twist).indices``, and for the bare kernel (``indices_within``)
and counting (``count_within``) beside it. The goal: the user-facing call
5 times NumPy at 1e5 samples.

    OPENBLAS_NUM_THREADS=1 RAYON_NUM_THREADS=1 .venv/bin/python benches/python/compare_localize.py
"""

from __future__ import annotations

import timeit

import numpy as np
import velcontact as vc


def capsule_surface(k: int) -> vc.Surface:
    urdf = """<robot name="shank"><link name="shank"><collision><origin xyz="0 0 0.12"/>
      <geometry><capsule radius="0.02" length="0.2"/></geometry></collision></link></robot>"""
    return vc.Surface.from_link(vc.RobotModel.from_urdf_string(urdf), "shank", count=k)


def best(fn, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=7)) / number


def main() -> None:
    rng = np.random.default_rng(0)
    print(
        f"{'samples':>9} {'numpy ns/sample':>16} {'candidates()':>13} {'vc indices':>11} {'vc count':>9}"
        f" {'speedup (candidates)':>21}"
    )
    for k in (10_000, 100_000, 1_000_000):
        s = capsule_surface(k)
        faces = s.kinds == 0
        A = np.ascontiguousarray(s.rows[faces])
        v = np.concatenate([rng.normal(size=3) * 0.2, rng.normal(size=3) * 2.0])
        scan = vc.VelocityLocalizer(s)
        eps = 0.75 * s.spacing * (np.linalg.norm(v[3:]) * 2)  # a band a few samples wide
        ref = np.nonzero(np.abs(A @ v) < eps)[0]
        got = scan.indices_within(v, eps=eps)
        assert np.array_equal(got[: len(ref)], ref), "same candidates as NumPy"
        number = max(1, 2_000_000 // k)
        user = vc.VelocityLocalizer(s, eps=eps, exact=False)
        assert np.array_equal(np.sort(user.candidates(v).indices), np.sort(got)), "the call users make"
        t_np = best(lambda: np.nonzero(np.abs(A @ v) < eps), number)
        t_user = best(lambda: user.candidates(v).indices, number)
        t_tree = best(lambda: scan.indices_within(v, eps=eps), number)
        # Counting only (no index array), for reference.
        t_scan = best(lambda: scan.count_within(v[None, :], eps=eps), number)
        n = len(A)
        print(
            f"{n:>9} {t_np / n * 1e9:>16.2f} {t_user / n * 1e9:>13.2f} {t_tree / n * 1e9:>11.2f}"
            f" {t_scan / n * 1e9:>9.2f} {t_np / t_user:>20.1f}x"
        )


if __name__ == "__main__":
    main()
