#!/usr/bin/env bash
# GPU check: barnlab installed from a clean copy of this checkout, then reconstruction on CUDA against the CPU
# (fr1_rpy and the demo: ATE within noise), frames per second at 640x480 with 1 cm voxels (every masked variant
# > 30 FPS), a long demo alley against the hash-map estimate and grown from a small hash map, and onnxruntime's
# CUDA provider when onnxruntime-gpu is installed. One PASS/FAIL/SKIP/INFO line per check; exit 0 only when none failed.
# Refuses to run (exit 2) without a CUDA device that Open3D can use. About 4 minutes on one H100/H200.
#
# Usage: bash tests/benchmarks/gpu_check.sh [--data TUM_FR1_RPY_DIR] [--frames N] [--long-frames N]
# Needs the development install (bash packaging/install.sh): the clean copy reuses its libraries, offline.
# `--device cpu` (first argument; the test suite's way to run every other step) uses the CPU instead of refusing.
set -uo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
python=${BARNLAB_PYTHON:-$repo/.venv/bin/python}
device=cuda
if [ "${1:-}" = --device ] && [ "${2:-}" = cpu ]; then device=cpu; shift 2; fi
args=("$@")

cuda=$("$python" -c "import open3d.core as o3c; print(int(o3c.cuda.is_available()))" 2>/dev/null || echo 0)
if [ "$device" = cpu ]; then
  echo "INFO cuda: not used (--device cpu: every step on the CPU)"
elif [ "$cuda" != 1 ]; then
  echo "FAIL cuda: no CUDA device that Open3D can use (nvidia-smi: $(nvidia-smi -L 2>&1 | head -1)); this check needs a GPU"
  exit 2
else
  echo "PASS cuda: $(nvidia-smi --query-gpu=name,memory.total --format=csv,noheader 2>/dev/null | head -1)"
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
start=$(date +%s)
# A clean copy: the committed tree only (git archive; outside git, the files less the build outputs), installed
# without its dependencies into a fresh environment that sees the development install's libraries (offline).
copy_clean() {
  if git -C "$repo" rev-parse --git-dir >/dev/null 2>&1; then
    git -C "$repo" archive --format=tar HEAD | tar -x -C "$work/clean"
  else
    tar -C "$repo" --exclude=./.venv --exclude=./build --exclude=./dist --exclude=./test-artifacts -c . |
      tar -x -C "$work/clean"
  fi
}
install_clean() {
  copy_clean &&
    "$python" -m venv --without-pip "$work/venv" &&
    "$python" -c "import site; print(site.getsitepackages()[0])" \
      >"$("$work/venv/bin/python" -c "import site; print(site.getsitepackages()[0])")/barnlab-deps.pth" &&
    "$python" -m pip install -q --no-deps --no-build-isolation --no-index \
      --target "$work/site" "$work/clean" &&
    echo "$work/site" >"$("$work/venv/bin/python" -c "import site; print(site.getsitepackages()[0])")/0-barnlab.pth"
}
mkdir -p "$work/clean"
if install_clean >"$work/install.log" 2>&1 && (cd "$work" && "$work/venv/bin/python" -c \
    "import app, reconstruction; assert reconstruction.__file__.startswith('$work/site')") &&
    version=$(cd "$work" && PATH="$work/site/bin:$PATH" "$work/venv/bin/python" -m app.cli --version); then
  echo "PASS install from a clean copy: $version in $(( $(date +%s) - start )) s"
else
  echo "FAIL install from a clean copy: $(tail -3 "$work/install.log")"
  exit 1
fi

# The checks themselves, run by the clean install (from outside the checkout, so nothing else is imported).
cd "$work" && "$work/venv/bin/python" "$repo/tests/benchmarks/gpu_check.py" --device "$device" --work "$work/runs" \
  --data "$repo/../shared/data/tum_fr1_rpy_0_119" "${args[@]}"
rc=$?
echo "gpu check: $(( $(date +%s) - start )) s"
exit $rc
