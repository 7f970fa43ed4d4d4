#!/usr/bin/env bash
# The MuJoCo engine on the oldest versions pyproject.toml allows: builds a virtual environment
# (default .venv-oldest) with mujoco and numba at their lower bounds (the newest patch release of
# that minor version; pip picks the numpy they support), then runs `mjbridge info`, the MuJoCo
# tests and the MuJoCo benchmark there. CI (.ci/run) covers the newest allowed versions.
#
#     scripts/check_oldest.sh [benchmark options, e.g. --groups 8 --repeats 3]
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${VENV:-.venv-oldest}
pins=$(python3 - <<'PY'
import re, tomllib
deps = tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]
for name in ("mujoco", "numba"):
    (req,) = [d for d in deps if re.match(rf"{name}\s*[<>=]", d)]
    low = re.search(r">=\s*([0-9.]+)", req).group(1)
    print(f"{name}~={low}.0" if low.count(".") == 1 else f"{name}=={low}")
PY
)
python3 -m venv "$venv"
. "$venv/bin/activate"
# shellcheck disable=SC2086
pip install -q -e '.[test]' $pins
mjbridge info
pytest -q tests/test_mujoco_*.py
python benchmarks/bench_mujoco.py "$@"
