#!/usr/bin/env bash
# The scene benchmark's full table (docs/BENCHMARK.md), as published: five
# runs, merged. Not part of CI (about an hour on two cores); each run's
# rows are kept as JSON under target/ so one run can be redone alone
# (`RUNS="modes" ./scripts/benchmark_table.sh`), then merged again.
#
#   main    the Panda and the iiwa: every link, kind and condition but
#           soft, with the sphere; the run-time estimator, each kind of evidence
#           alone, and the command
#   modes   the same robots, press and slide on an edge, a face, a
#           cylinder and across a link edge (the contact modes), and the
#           tilt (a switch of mode in one contact), exact sensors; also
#           the command's per-link localizers given the true flags
#   soft    a soft obstacle on press, slide, tap and a held push
#   others  the UR5 and the xArm 7, robots no test here uses
#   mujoco  the Panda and the iiwa played in MuJoCo (the second contact
#           model), seven kinds, exact and with model error
#
# Options: SEEDS (default 0), WORKERS (default: the cores).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
[ -x .venv/bin/python ] || ./scripts/setup.sh
py=.venv/bin/python
seeds=${SEEDS:-0}
workers=${WORKERS:-$(nproc)}
runs=${RUNS:-main modes soft others mujoco}
table() { "$py" -m velcontact.scenes.table --seeds "$seeds" --workers "$workers" "$@"; }
erd=$("$py" -c 'from velcontact.scenes.table import example_robot_data; print(example_robot_data())')
mkdir -p target
for run in $runs; do
  echo "== $run ($(date -u +%H:%M:%S))" >&2
  case $run in
    main) table --robots panda,iiwa --shapes sphere --conditions exact,noisy,rate250,delay,model,all --methods fused,velocity,torque,command \
      --out target/bench-main.md --json target/bench-main.json ;;
    modes) table --robots panda,iiwa --kinds press,slide,tilt --shapes edge,face,cylinder,crossed --conditions exact \
      --methods fused,command,tracker,particle,position --out target/bench-modes.md --json target/bench-modes.json ;;
    soft) table --robots panda,iiwa --kinds press,slide,tap,push_held --shapes sphere --conditions soft \
      --methods fused,command --out target/bench-soft.md --json target/bench-soft.json ;;
    others) table --robots ur5 --urdf "$erd/xarm_description/urdf/xarm7.urdf" --name xarm7 \
      --kinds press,slide,tap,push_held,start_in_contact,two,free --shapes sphere --conditions exact,model \
      --methods fused,command --out target/bench-others.md --json target/bench-others.json ;;
    mujoco) table --robots panda,iiwa --simulators mujoco \
      --kinds press,slide,tap,push_held,start_in_contact,two,free --shapes sphere --conditions exact,model \
      --methods fused --out target/bench-mujoco.md --json target/bench-mujoco.json ;;
    *) echo "unknown run '$run' (expected main, modes, soft, others, mujoco)" >&2; exit 2 ;;
  esac
done
"$py" -m velcontact.scenes.table --from-json target/bench-{main,modes,soft,others,mujoco}.json --out docs/BENCHMARK.md
