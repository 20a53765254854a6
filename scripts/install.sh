#!/usr/bin/env bash
# Installs everything this project needs on a fresh Debian/Ubuntu machine (as root, or with
# sudo available): Mesa's headless EGL, the Sweet Home 3D furniture and texture catalogs, and, in a
# virtual environment .venv/ in the repo root (made with the system Python, so PEP 668's
# "externally-managed-environment" never applies), the CPU build of PyTorch and the package
# itself in editable mode with its test extras. Rerunning reuses .venv/ and finishes fast.
# PYTHON=/path/to/python3 picks the interpreter that creates .venv/ (default: python3);
# `rm -rf .venv` before rerunning to rebuild it from scratch or with another interpreter.
# apt is used only for what is missing: python3 itself, python3-venv (ensurepip) and, for the
# first install, a C/C++ compiler and Python's headers (scikit-fmm is built from source).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=.venv
VPY="$VENV/bin/python"
STAMP="$VENV/.indopointnav-installed"
SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi

venv_ok() { [ -x "$VPY" ] && "$VPY" -c "import sys" >/dev/null 2>&1; }
# The editable install only needs redoing when pyproject.toml changes (code changes are live).
WANT=$(sha256sum pyproject.toml | cut -d' ' -f1)
package_ok() {
  [ "$(cat "$STAMP" 2>/dev/null)" = "$WANT" ] && "$VPY" -c "import importlib.util as u, sys
sys.exit(not all(u.find_spec(m) for m in
    ('pointnav_env', 'indolayout', 'agents', 'experiments', 'torch', 'pytest', 'xdist', 'hypothesis', 'ruff',
     'psutil', 'ray')))" \
    >/dev/null 2>&1
}
# Debian/Ubuntu package for interpreter $1 (python3-X for the default python3, else python3.N-X).
py_pkg() {
  local ver default_ver
  ver=$("$1" -c "import sys; print('%d.%d' % sys.version_info[:2])")
  default_ver=$(/usr/bin/python3 -c "import sys; print('%d.%d' % sys.version_info[:2])" \
                2>/dev/null || true)
  if [ "$ver" = "$default_ver" ]; then echo "python3-$2"; else echo "python$ver-$2"; fi
}

APT_PKGS="libegl1 libegl-mesa0 libgl1 libgles2 libosmesa6 sweethome3d-furniture"
missing=""
for p in $APT_PKGS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if ! venv_ok || ! package_ok; then
  if ! command -v "$PY" >/dev/null 2>&1; then
    if [ -n "${PYTHON:-}" ]; then echo "[install] PYTHON=$PYTHON not found" >&2; exit 1; fi
    missing="$missing python3 python3-venv python3-dev"
  else
    base=$PY
    if venv_ok; then base=$VPY; fi
    # Debian and Ubuntu ship ensurepip (which `-m venv` needs) in python3.N-venv.
    if ! venv_ok && ! "$PY" -c "import venv, ensurepip" >/dev/null 2>&1; then
      missing="$missing $(py_pkg "$PY" venv)"
    fi
    if ! "$base" -c "import os, sys, sysconfig
sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()['include'], 'Python.h')))" \
        >/dev/null 2>&1; then
      missing="$missing $(py_pkg "$PY" dev)"
    fi
  fi
  if ! command -v cc >/dev/null 2>&1 || ! command -v c++ >/dev/null 2>&1; then
    missing="$missing gcc g++"
  fi
fi
if [ -n "$missing" ]; then
  echo "[install] apt packages:$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi

if venv_ok; then
  echo "[install] reusing $VENV ($("$VPY" --version 2>&1))"
else
  echo "[install] creating $VENV with $PY ($("$PY" --version 2>&1))"
  "$PY" -m venv --clear "$VENV"
fi
if ! "$VPY" -m pip --version >/dev/null 2>&1; then "$VPY" -m ensurepip -q; fi

# Sweet Home 3D's photographic textures (world v2's floors and walls) live in the jar of the
# Debian package sweethome3d: the .deb is downloaded and only the jar extracted (no Java).
JAR="$VENV/share/sweethome3d/sweethome3d.jar"
if [ ! -f /usr/share/sweethome3d/sweethome3d.jar ] && [ ! -f "$JAR" ]; then
  echo "[install] Sweet Home 3D texture catalog (jar from the sweethome3d .deb)"
  tmp=$(mktemp -d)
  if ! (cd "$tmp" && apt-get download sweethome3d >/dev/null 2>&1); then
    $SUDO apt-get update -qq || true
    (cd "$tmp" && apt-get download sweethome3d >/dev/null 2>&1) || true
  fi
  if ls "$tmp"/sweethome3d_*.deb >/dev/null 2>&1 && dpkg-deb -x "$tmp"/sweethome3d_*.deb "$tmp/x"; then
    mkdir -p "$(dirname "$JAR")"
    cp "$tmp/x/usr/share/sweethome3d/sweethome3d.jar" "$JAR"
  else
    echo "[install] warning: could not get the sweethome3d package; world v2 houses use" \
         "procedural textures instead of the photographs" >&2
  fi
  rm -rf "$tmp"
fi

if ! "$VPY" -c "import torch" >/dev/null 2>&1; then
  echo "[install] torch (CPU build)"
  # TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu picks PyTorch's CPU wheels where
  # no local CPU wheel exists (PyPI's default torch build for Linux bundles CUDA)
  "$VPY" -m pip install -q ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"} torch==2.13.0
fi
if package_ok; then
  echo "[install] python package: up to date"
else
  echo "[install] python package"
  "$VPY" -m pip install -q -e ".[test,ray]"
  echo "$WANT" > "$STAMP"
fi
echo "[install] done. Use the environment with $VPY, e.g."
echo "  $VPY -m experiments.pointnav --mapper indolayout"
echo "  $VPY -m pytest -q"
echo "or activate it first: source $VENV/bin/activate"
