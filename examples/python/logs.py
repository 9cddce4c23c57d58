"""Robot logs from Python through the command's own pipeline: a log's joint
states as numpy arrays, its contacts as a pyarrow table (pandas through
``.to_pandas()``), and a big log in record batches. Run from the repository
root: ``.venv/bin/python examples/python/logs.py``."""

from __future__ import annotations

import os
from pathlib import Path

os.chdir(Path(__file__).resolve().parents[1] / "arm")  # the bundled log and its URDF

import velcontact as vc

# --- README: logs ---
t, names, Q, QD, TAU = vc.read_joint_states("arm.mcap", topic="/joint_states")  # numpy, NaN where absent
table = vc.localize_log("arm.mcap", "arm.urdf", ["fore"], contact_topic="/contact")  # a pyarrow.Table
df = table.to_pandas()  # the CSV's columns
batches = vc.localize_log("arm.mcap", "arm.urdf", "auto", contact_topic="/contact", batch_size=100_000)  # big logs
rows = sum(b.num_rows for b in batches)  # pyarrow.RecordBatch, one at a time
# --- end ---

print(f"{len(t)} joint states of {names}, {len(df)} rows, {int(df.in_contact.sum())} in contact")
inside = df[df.in_contact]
print(f"median estimate on fore (link frame, m): {inside[['x', 'y', 'z']].median().round(4).to_dict()}")
