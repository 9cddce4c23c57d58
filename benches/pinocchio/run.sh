#!/usr/bin/env bash
# Builds and runs the Pinocchio C++ baseline of the kinematics benchmark.
# Needs the project venv (scripts/setup.sh) and installs `cmeel-eigen` for
# Eigen's headers; `pin` ships Pinocchio's headers and libraries.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
py="$root/.venv/bin/python"
"$py" -m pip install -q "pin>=3" cmeel-eigen
prefix=$("$py" -c "import sys, pathlib; print(next(p for p in sys.path if (pathlib.Path(p) / 'cmeel.prefix').is_dir()))")/cmeel.prefix
out="$root/target/bench_pinocchio"
mkdir -p "$root/target"
g++ -O3 -DNDEBUG -std=c++17 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DPINOCCHIO_WITH_URDFDOM -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom" "$here/bench_pinocchio.cpp" \
  -L"$prefix/lib" -lpinocchio_default -lboost_serialization -Wno-deprecated-declarations -Wl,-rpath,"$prefix/lib" -o "$out"
"$py" - "$root" <<'PY'
import sys
import pinocchio as pin
root = sys.argv[1]
for name in ("solo12", "panda"):
    pin.buildModelFromUrdf(f"{root}/tests/fixtures/{name}.urdf").saveToBinary(f"{root}/target/{name}.pinmodel")
PY
"$out" "$root/target/solo12.pinmodel" "$root/target/panda.pinmodel"
