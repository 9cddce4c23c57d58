"""The scene benchmark on one link: a press and a pusher on the Panda's
link 6 generated in PyBullet, the run-time estimator run on each with its
defaults, and each scored against the truth. Run from the repository root:
``.venv/bin/python examples/python/scenes.py``."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import velcontact as vc
from velcontact import scenes

robots = next(Path(p) / "cmeel.prefix/share/example-robot-data/robots" for p in sys.path
              if (Path(p) / "cmeel.prefix/share/example-robot-data/robots").is_dir())
urdf = robots / "panda_description" / "urdf" / "panda.urdf"
model = vc.RobotModel.from_urdf(urdf)
tmp = tempfile.TemporaryDirectory()
out = tmp.name

# --- README: scenes ---
paths = scenes.generate(urdf, out, links=["panda_link6"], kinds=["press", "push_held"])
sc = scenes.load(paths[0])  # q, qd, tau (as logged), truth_link, truth_point (link frame), truth_force
est = vc.ContactEstimator(model, detect="effort").run(sc.t, sc.q, sc.qd, tau=sc.tau)
scenes.score(est, sc)["sure_wrong"]  # also the command's CSV or Parquet, a pyarrow table, a DataFrame
# --- end ---

for p in paths:
    sc = scenes.load(p)
    est = vc.ContactEstimator(model, detect="effort").run(sc.t, sc.q, sc.qd, tau=sc.tau)
    r = scenes.score(est, sc, model=model)
    print(f"{sc.name}: right link {100 * r['right_link']:.0f}%, median {r['median_mm']:.1f} mm, "
          f"sure & wrong {100 * r['sure_wrong']:.2f}%, detected after {1e3 * r['detection_delay']:.0f} ms")
