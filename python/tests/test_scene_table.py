"""The benchmark table's fixed CI subset: the Panda's link 6 pressed, pushed
and in free motion with exact sensors, through ``velcontact benchmark`` on a
real local Ray instance (``ray.init(num_cpus=2)``; the command's rows
through the fleet runner) and in process, scored
with the estimator's defaults. The figures asserted are the goals these
rows meet today (``docs/BENCHMARK.md``): a regression in the estimator or
the scorer shows here; the full table is a script (``docs/SCENES.md``)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from velcontact.scenes import table

pytest.importorskip("pybullet")
ray = pytest.importorskip("ray")

ARGS = [
    "--robots", "panda", "--links", "panda_link6", "--kinds", "press,push_held,free",
    "--conditions", "exact", "--shapes", "sphere", "--methods", "fused,command",
]


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _rows(tmp: Path, extra: list[str]) -> tuple[list[dict], str]:
    out, js = tmp / "table.md", tmp / "rows.json"
    given = [*ARGS, "--workdir", str(tmp / "scenes"), "--out", str(out), "--json", str(js), *extra]
    assert table.main(given) == 0
    data = json.loads(js.read_text())
    assert [r["command"] for r in data["runs"]] == ["python -m velcontact.scenes.table " + " ".join(given)]
    return data["rows"], out.read_text()


# The goals these rows miss today, by goal name (``goals.misses``): the
# press is never sure, and its error has two modes, about 1 mm for half
# the press and 6 mm while the point slides over the link (1.0-1.8 s), so
# its median sits on a cliff between them (3.5 mm, or 5.7 mm once the
# observer's timing error was corrected, a change of 0.004 N m in the
# residual). A row missing any other goal is a regression; a known miss
# that goes away is not a failure.
KNOWN_MISSES = {("press", m): {"median mm", "sure"} for m in ("fused", "command")}


def _check(rows: list[dict], text: str) -> None:
    by = {(r["kind"], r["method"]): r for r in rows}
    assert not [r for r in rows if "error" in r], rows
    assert set(by) == {(k, m) for k in ("press", "push_held", "free") for m in ("fused", "command")}
    for key, r in by.items():
        missed = {m.split(" (")[0].rsplit(" ", 1)[0] for m in r["misses"]}
        assert missed <= KNOWN_MISSES.get(key, set()), (key, r["misses"])
    for m in ("fused", "command"):
        press = by["press", m]
        assert press["right_link"] >= 0.99 and press["median_mm"] <= 7.0 and press["p95_mm"] <= 15.0, press
        assert press["sure_wrong"] <= 0.005 and press["detection_delay_at_level"] <= 0.01, press
        assert press["release_delay"] <= 0.05, press
        assert press["free_seconds"] > 0.9 and press["false_per_minute"] == 0.0, press
        push = by["push_held", m]
        assert push["right_link"] >= 0.99 and push["sure_wrong"] <= 0.005 and push["release_delay"] <= 0.05, push
        free = by["free", m]
        assert free["false_per_minute"] == 0.0 and free["sure_wrong"] == 0.0, free
        assert free["free_seconds"] > 2.5
    # The command and the Python call run the same estimator on the same
    # log: the command's reading of it (every joint by name, the mimic
    # finger's effort folded into its leader's) changes nothing.
    for k in ("press", "push_held"):
        a, b = by[k, "fused"], by[k, "command"]
        for f in ("right_link", "sure_wrong", "ambiguous", "detection_delay", "release_delay"):
            assert a[f] == pytest.approx(b[f], abs=1e-3), (k, f)
        assert a["median_mm"] == pytest.approx(b["median_mm"], abs=0.01), k
    assert "| panda | panda_link6 (6) | press-sphere | exact | fused |" in text
    assert "6 rows scored" in text
    # The defaults' summary: one line per robot, kind and condition.
    assert "| panda | press-sphere | exact | 1 | 100 |" in text


def test_subset_on_ray(local_ray, tmp_path) -> None:
    rows, text = _rows(tmp_path, ["--ray"])
    _check(rows, text)
    assert "on Ray workers" in text
    # The command's rows came through the fleet runner, a task per log.
    summary = json.loads((tmp_path / "scenes" / "fleet" / "panda" / "_summary.json").read_text())
    assert sorted(s["status"] for s in summary) == ["ok"] * 3, summary
    assert {Path(s["log"]).stem.split("__")[2] for s in summary} == {"press-sphere", "push_held-none", "free-none"}


def test_subset_in_process(tmp_path) -> None:
    rows, text = _rows(tmp_path, ["--workers", "1"])
    _check(rows, text)
    # Two runs' rows in one table, with each run's command.
    merged = tmp_path / "merged.md"
    js = str(tmp_path / "rows.json")
    assert table.main(["--from-json", js, js, "--out", str(merged)]) == 0
    text2 = merged.read_text()
    assert "12 rows scored" in text2 and text2.count("--kinds press,push_held,free") == 2
    assert "| panda | press-sphere | exact | 2 | 100 |" in text2
    (tmp_path / "bad.json").write_text("[]")
    with pytest.raises(SystemExit):
        table.main(["--from-json", str(tmp_path / "bad.json"), "--out", str(merged)])
