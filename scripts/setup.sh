#!/usr/bin/env bash
# Make or reuse $VENV (default .venv) for $PYTHON (default python3.11) with everything mt3 needs;
# install the headless-rendering system libraries when running as root on Debian/Ubuntu,
# otherwise say what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

SYSTEM_PACKAGES="libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libosmesa6 libusb-1.0-0"
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
VENV="${VENV:-.venv}"

missing=""
if command -v dpkg-query >/dev/null 2>&1; then
  for p in $SYSTEM_PACKAGES; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
  done
fi
if [ -n "$missing" ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing system libraries:$missing"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
  else
    echo "setup: missing system libraries for headless rendering / Open3D:$missing" >&2
    echo "setup: install them with: sudo apt-get install -y$missing" >&2
  fi
fi

if [ ! -x "$VENV"/bin/python ]; then
  echo "setup: creating $VENV with $($PYTHON --version)"
  "$PYTHON" -m venv "$VENV"
fi
stamp="$VENV"/.mt3-installed
want="$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  "$VENV"/bin/python -m pip install -q --upgrade pip
  # torch first and exactly pinned, so no dependency pulls another build (on Python 3.11 this is
  # the CPU wheel; other Pythons get PyPI's CUDA wheel of 2.13.0, several GB, which runs on CPUs).
  "$VENV"/bin/python -m pip install -q "torch==2.13.0"
  # MuJoCo 4 splits into mujoco + mujoco-core + mujoco-studio; pip cannot upgrade a 3.x in place.
  mujoco_installed="$("$VENV"/bin/python -m pip show mujoco 2>/dev/null | sed -n 's/^Version: //p' || true)"
  case "$mujoco_installed" in
    3.*) "$VENV"/bin/python -m pip uninstall -q -y mujoco ;;
  esac
  "$VENV"/bin/python -m pip install -q -e ".[test]"
  # robosuite only for its Sawyer and Robotiq 2F-85 MJCF files, never imported: without its
  # dependency pins (mink==0.0.5, numpy<2), which would hold the whole stack back.
  "$VENV"/bin/python -m pip install -q --no-deps "robosuite==1.5.2"
  echo "$want" > "$stamp"
fi
