"""A reduced run of the five-bar study (`repro/study.py`): the extremes of
each sweep, few trials. It asserts the orderings that the paper reports and
that this study reproduces (docs/REPRODUCTION.md says which do not), so a
regression in any method fails here."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from repro import study  # noqa: E402

TRIALS = 8
SWEEPS: dict[str, list[float]] = {
    "encoder_bits": [8, 20],
    "torque_noise_nm": [0.0, 0.03],
    "geometric_noise_pct": [0.0, 10.0],
    "inertial_noise_pct": [0.0, 50.0],
}
VELOCITY = ["Position", "Velocity(q)", "Velocity(q,qdot)"]
TORQUE = ["Torque(q)", "Torque(q,qdot)"]


@pytest.fixture(scope="module")
def rows() -> list:
    return study.run_study(TRIALS, SWEEPS, seed=1, progress=False)


@pytest.fixture(scope="module")
def tables(rows) -> dict:
    return {s: study.table(rows, s) for s in SWEEPS}


def worse(t: dict, method: str, lo, hi) -> tuple[float, float]:
    """z and p of error(hi) - error(lo) (z > 0: worse at hi)."""
    return study.z_test(t[method][hi], t[method][lo])


def test_every_method_degrades_with_encoder_noise(tables) -> None:
    # Paper, Sec. V-A 1: "all methods showing a large increase in RMS error
    # with decreasing encoder resolution".
    t = tables["encoder_bits"]
    for m in VELOCITY + TORQUE:
        z, p = worse(t, m, 20, 8)
        assert z > 0 and p < 0.05, f"{m}: z = {z:.1f}, p = {p:.2g}"


def test_a_better_velocity_estimate_improves_the_velocity_method(tables) -> None:
    # Paper, Sec. VII: the velocity method improves with a better velocity
    # estimate, and Velocity(q) is indiscernible from Position (same window).
    t = tables["encoder_bits"]
    rms = {m: float(np.sqrt(np.mean(t[m][20] ** 2))) for m in VELOCITY}
    assert rms["Velocity(q,qdot)"] < 0.5 * rms["Velocity(q)"], rms
    assert abs(rms["Velocity(q)"] - rms["Position"]) < 0.2 * rms["Position"], rms
    assert rms["Velocity(q,qdot)"] < 1e-3, rms  # sub-millimetre at 20 bits


def test_torque_and_inertia_noise_hurt_only_the_torque_methods(tables) -> None:
    # Paper, Fig. 4b and 4d: the kinematic methods do not use torques or
    # inertias; the torque methods degrade with both.
    for sweep, hi in [("torque_noise_nm", 0.03), ("inertial_noise_pct", 50.0)]:
        t = tables[sweep]
        lo = 0.0
        for m in TORQUE:
            z, p = worse(t, m, lo, hi)
            assert z > 0 and p < 0.05, f"{sweep} {m}: z = {z:.1f}, p = {p:.2g}"
        for m in VELOCITY:
            # The same encoder noise in every condition: unchanged exactly.
            np.testing.assert_array_equal(t[m][lo], t[m][hi], err_msg=f"{sweep} {m}")


def test_every_method_degrades_with_geometric_noise(tables) -> None:
    t = tables["geometric_noise_pct"]
    for m in VELOCITY + TORQUE:
        rms0 = np.sqrt(np.mean(t[m][0.0] ** 2))
        rms10 = np.sqrt(np.mean(t[m][10.0] ** 2))
        assert rms10 > 2 * rms0, f"{m}: {rms0 * 1e3:.2f} -> {rms10 * 1e3:.2f} mm"


def test_the_study_writes_its_figure_and_tables(rows, tmp_path, monkeypatch) -> None:
    # The study's own writer, pointed at a scratch tree.
    (tmp_path / "docs").mkdir()
    monkeypatch.setattr(study, "ROOT", tmp_path)
    monkeypatch.setattr(study, "RESULTS", tmp_path / "results")
    monkeypatch.setattr(study, "FIGURES", tmp_path / "docs" / "figures")
    study.write_outputs(rows, TRIALS, 1.0)
    png = (tmp_path / "docs" / "figures" / "fig4.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert (tmp_path / "results" / "fig4.png").is_file()
    text = (tmp_path / "docs" / "REPRODUCTION.md").read_text()
    assert "Velocity(q,qdot) SG" in text and "Preliminary" in text


def test_the_docs_embed_the_committed_figures() -> None:
    docs = Path(__file__).resolve().parents[2] / "docs"
    text = (docs / "REPRODUCTION.md").read_text()
    for name in ("fig4.png", "fig8.png", "fig9.png", "fig10.png"):
        f = docs / "figures" / name
        assert f.is_file(), f"{f}: written by python -m repro"
        assert f.read_bytes().startswith(b"\x89PNG")
        assert f.stat().st_size < 600_000, f"{f}: keep the docs' figures small"
        assert f"figures/{name}" in text, f"REPRODUCTION.md does not embed {name}"

