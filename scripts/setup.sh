#!/usr/bin/env bash
# Idempotent setup: Debian packages, then a pinned Python virtual environment in .venv.
# Safe to run again: apt and pip skip what is already there; a stamp file skips pip when
# requirements.txt and pyproject.toml have not changed.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBS=(
  build-essential make git python3 python3-venv python3-dev libclang-rt-14-dev
  libcmocka-dev cppcheck gcovr valgrind clang
  gcc-arm-none-eabi libnewlib-arm-none-eabi binutils-arm-none-eabi
  qemu-system-arm qemu-system-x86
  can-utils iproute2 kmod busybox-static
)

missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: Debian packages present"
fi

PY=/usr/bin/python3
[ -x "$PY" ] || PY=python3
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PY" -m venv .venv
fi
stamp=.venv/.requirements.sha
want=$(cat requirements.txt pyproject.toml | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing pinned Python packages"
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q -r requirements.txt
  # The project itself, editable: the `plant-sim` console command (pyproject.toml).
  .venv/bin/pip install -q --no-deps -e .
  echo "$want" > "$stamp"
else
  echo "setup: Python packages up to date"
fi
