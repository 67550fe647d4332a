#!/usr/bin/env bash
# Builds the one-folder desktop program into dist/barnlab and smoke-tests it.
# Needs the development install first: bash packaging/install.sh
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
.venv/bin/python -m pip install -q "pyinstaller>=6.5"
.venv/bin/pyinstaller --noconfirm --clean --log-level WARN --distpath dist --workpath build/pyinstaller \
  packaging/barnlab.spec
cp packaging/barnlab.desktop assets/barnlab.png dist/barnlab/
built=$(date +%s)

echo "smoke test of dist/barnlab/barnlab"
smoke=$(mktemp -d)
export QT_QPA_PLATFORM=offscreen XDG_DATA_HOME="$smoke/data" XDG_CONFIG_HOME="$smoke/config"
bin=dist/barnlab/barnlab
"$bin" --version
"$bin" demo "$smoke/demo" --no-open --with-labels
"$bin" info "$smoke/demo"
"$bin" reconstruct "$smoke/demo" --run demo --device cpu --mask-source annotations --out "$smoke/recon"
test -s "$smoke/recon/mesh.ply" && test -s "$smoke/recon/trajectory.tum"
rm -rf "$smoke"

echo "build: $(du -sh dist/barnlab | cut -f1) in dist/barnlab, built in $((built - start)) s, smoke test $(( $(date +%s) - built )) s"
