#!/usr/bin/env bash
# Installs barnlab from this checkout on a Debian/Ubuntu machine:
# the system libraries Qt, VTK and Open3D need and PostgreSQL (shared projects; the tests start a throwaway
# server from its binaries in /usr/lib/postgresql/<version>/bin) when run as root or with sudo,
# a virtual environment in .venv, and the package with its test, build and cluster (Ray) extras.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES="libgl1 libegl1 libusb-1.0-0 libxkbcommon0 libxkbcommon-x11-0 libglib2.0-0 libfontconfig1
libfreetype6 libdbus-1-3 libxcb-cursor0 libxcb-icccm4 libxcb-keysyms1 libxcb-image0 libxcb-render-util0
libxcb-shape0 libxcb-xkb1 libxcb-randr0 libxcb-xinerama0 libxcb-xfixes0 libx11-xcb1 xvfb xauth python3-venv
postgresql"

if command -v apt-get >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then SUDO=""; elif command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else SUDO=none; fi
  if [ "$SUDO" != none ]; then
    $SUDO apt-get update -qq
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $APT_PACKAGES >/dev/null
  else
    echo "install.sh: not root and no sudo; make sure these are installed: $APT_PACKAGES" >&2
  fi
fi

PYTHON=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test,build,cluster]"
echo "barnlab installed in $(pwd)/.venv ($(.venv/bin/barnlab --version))"
