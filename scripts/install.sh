#!/usr/bin/env bash
# Installs everything this project needs on a fresh Debian/Ubuntu machine (as root, or with
# sudo available): Mesa's headless EGL, the Sweet Home 3D furniture catalog, the CPU build
# of PyTorch, and the package itself in editable mode with its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi
APT_PKGS="libegl1 libegl-mesa0 libgl1 libgles2 libosmesa6 sweethome3d-furniture"
missing=""
for p in $APT_PKGS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  echo "[install] apt packages:$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi
PY=${PYTHON:-python3}
if ! $PY -c "import torch" >/dev/null 2>&1; then
  echo "[install] torch (CPU build)"
  $PY -m pip install -q torch==2.13.0
fi
echo "[install] python package"
$PY -m pip install -q -e ".[test]"
echo "[install] done"
