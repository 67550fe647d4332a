#!/usr/bin/env bash
# Builds the one-folder desktop program into dist/barnlab and smoke-tests it.
# Needs the development install first: bash packaging/install.sh
# Usage: build.sh [--archive]   --archive also packs dist/barnlab-VERSION-linux-x86_64.tar.zst to hand out.
# BARNLAB_BUILD_CLEAN=1 drops PyInstaller's cache (build/pyinstaller) first.
set -euo pipefail
cd "$(dirname "$0")/.."
archive=0
[ "${1:-}" = --archive ] && archive=1
start=$(date +%s)
.venv/bin/python -c "import PyInstaller" 2>/dev/null || .venv/bin/python -m pip install -q "pyinstaller>=6.5"
clean=()
[ "${BARNLAB_BUILD_CLEAN:-0}" = 1 ] && clean=(--clean)
.venv/bin/pyinstaller --noconfirm "${clean[@]}" --log-level WARN --distpath dist --workpath build/pyinstaller \
  packaging/barnlab.spec
cp packaging/barnlab.desktop assets/barnlab.png packaging/install_desktop.sh dist/barnlab/
built=$(date +%s)

echo "smoke test of dist/barnlab/barnlab"
smoke=$(mktemp -d)
trap 'rm -rf "$smoke"' EXIT
# No display, and user data in a throw-away place.
export QT_QPA_PLATFORM=offscreen XDG_DATA_HOME="$smoke/data" XDG_CONFIG_HOME="$smoke/config" XDG_CACHE_HOME="$smoke/cache"
bin=dist/barnlab/barnlab
step() {  # step NAME COMMAND...: runs one smoke-test step and prints its time
  local t0=$(date +%s%N)
  "${@:2}"
  echo "smoke $1: ok in $(( ($(date +%s%N) - t0) / 1000000 )) ms" >&2
}
step version "$bin" --version
step help "$bin" --help >/dev/null
step demo "$bin" demo "$smoke/demo" --no-open --with-labels
step info "$bin" info "$smoke/demo"
shared_driver() {  # the frozen psycopg and its libpq: a refused connection gives the one-line error
  local out
  out=$("$bin" info postgresql://127.0.0.1:9/none 2>&1) && return 1
  grep -q "127.0.0.1:9/none: the server refused the connection" <<<"$out" || { echo "$out" >&2; return 1; }
}
step shared-driver shared_driver
step reconstruct "$bin" reconstruct "$smoke/demo" --run demo --device cpu --mask-source annotations \
  --out "$smoke/recon"
for file in mesh.ply points.ply trajectory.tum status.json; do
  test -s "$smoke/recon/$file" || { echo "smoke test: reconstruct wrote no $file" >&2; exit 1; }
done
onnx_segments() {  # a SAM test double (tests/support/doubles/sam_onnx.py) run by the frozen onnxruntime
  .venv/bin/python -c "import sys; sys.path.insert(0, '.'); from pathlib import Path; \
from tests.support.doubles.sam_onnx import write_pair; write_pair(Path(sys.argv[1]), 'double', 'sam2')" "$smoke/models"
  "$bin" label "$smoke/demo" --run demo --frame 0 --class cow --point 160,120,1 --model double \
    --models "$smoke/models" --write-mask "$smoke/mask.png"
  test -s "$smoke/mask.png"
}
if .venv/bin/python -c "import onnx" 2>/dev/null; then step onnx onnx_segments; else echo "smoke onnx: skipped (no onnx)" >&2; fi
app_runs() {  # the window opens on the project and keeps running (offscreen) until it is stopped
  local rc=0
  timeout 25 "$bin" gui "$1" || rc=$?
  [ "$rc" = 124 ] || { echo "smoke test: the app exited with $rc instead of running" >&2; return 1; }
  test -s "$XDG_CONFIG_HOME/barnlab/barnlab.conf" || { echo "smoke test: no settings in $XDG_CONFIG_HOME" >&2; return 1; }
}
step app app_runs "$smoke/demo"

echo "build: $(du -sh dist/barnlab | cut -f1) in dist/barnlab, built in $((built - start)) s," \
  "smoke test $(( $(date +%s) - built )) s"
if [ "$archive" = 1 ]; then
  packed=dist/barnlab-$("$bin" --version | cut -d' ' -f2)-linux-x86_64.tar.zst
  tar -C dist -I "zstd -q -T0 -6" -cf "$packed" barnlab
  echo "archive: $packed, $(du -h "$packed" | cut -f1)"
fi
