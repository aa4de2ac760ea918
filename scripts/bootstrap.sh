#!/usr/bin/env bash
# Shared by scripts/run and scripts/test: system packages (Debian), then a Python 3.11
# virtualenv in .venv with the project installed. Idempotent and quick when all is there.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
have_pkg() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
extras="${1:-}"
# EGL and OpenGL (glvnd's libEGL.so.1, libOpenGL.so.0) + Mesa's llvmpipe for headless OpenGL;
# libgomp1 for numba's threading layer.
pkgs=(libegl1 libopengl0 libgl1-mesa-dri libgomp1 ca-certificates)
# test: real redis-server and PostgreSQL processes (the shared cache; the durable spec store),
# debootstrap for the fresh-machine test, podman/buildah to build and mount the image.
# chromium: the browser tests (tests/web) drive it through Playwright's Python package.
# bench: wrk, the load generator of benchmarks/service.py.
case "$extras" in
  test) pkgs+=(redis-server postgresql debootstrap podman buildah chromium) ;;
  bench) pkgs+=(wrk) ;;
esac
for p in "${pkgs[@]}"; do have_pkg "$p" || need+=("$p"); done
PY=""
for c in python3.11 python3; do
  if command -v "$c" >/dev/null && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then PY=$(command -v "$c"); break; fi
done
if [ -z "$PY" ]; then need+=(python3 python3-venv); fi  # every dependency ships wheels: no -dev, no compiler
if [ -n "$PY" ] && ! "$PY" -c 'import venv, ensurepip' 2>/dev/null; then need+=(python3-venv); fi
if [ ${#need[@]} -gt 0 ] && command -v apt-get >/dev/null; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "bootstrap: installing ${need[*]}" >&2
  $SUDO apt-get update -qq
  # DEBCONF_NOWARNINGS: a minimal install (no apt-utils) would say it delays package configuration
  $SUDO env DEBIAN_FRONTEND=noninteractive DEBCONF_NOWARNINGS=yes apt-get install -y -qq "${need[@]}" >/dev/null
fi
if [ -z "$PY" ]; then
  for c in python3.11 python3; do
    if command -v "$c" >/dev/null && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then PY=$(command -v "$c"); break; fi
  done
fi
if [ -z "$PY" ]; then
  echo "bootstrap: Python 3.11 is required (spyne 2.14 imports on 3.11 only); Debian 12 ships it as python3" >&2
  exit 1
fi

stamp=".venv/.installed${extras:+-$extras}"
if [ ! -x .venv/bin/python ]; then "$PY" -m venv .venv; fi
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  # setuptools says an editable install of a flat layout (engine/, app/ at the top) may import
  # folders of the working directory of the same name: that is the point here; quiet otherwise.
  PYTHONWARNINGS="ignore:Editable installation." .venv/bin/python -m pip install -q -e ".${extras:+[$extras]}"
  touch "$stamp"
fi
