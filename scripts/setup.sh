#!/usr/bin/env bash
# Installs what planrun's build and tests need and is missing, on Debian 12
# (or any apt-based system) with Rust already installed. Safe to run again:
# it only installs what is absent.
#
#   scripts/setup.sh          build dependencies (a C compiler for zstd, ring;
#                             OpenCV's development files and clang for the
#                             stereo measurement's opencv crate)
#   scripts/setup.sh --test   also Chromium (Debian's), and Python with Polars,
#                             pyarrow, DuckDB, jsonschema, PyYAML, Playwright,
#                             python-can (its socketcand client), cantools (the DBC test)
#                             and CadQuery (OpenCascade, for the STEP tests)
#                             (driving that Chromium; it downloads no browser)
#                             in a virtual environment, for the tests
#
# The virtual environment is $PLANRUN_VENV (default ~/.cache/planrun/venv);
# the test script points the tests at its python.
set -euo pipefail

want_test=0
[ "${1:-}" = "--test" ] && want_test=1

need_apt=()
command -v cc >/dev/null 2>&1 || need_apt+=(build-essential)
command -v pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
# The Debian package (scripts/package.sh) declares its libraries with dpkg-shlibdeps.
command -v dpkg-shlibdeps >/dev/null 2>&1 || need_apt+=(dpkg-dev)
# The opencv crate binds Debian's OpenCV through libclang.
pkg-config --exists opencv4 2>/dev/null || need_apt+=(libopencv-dev)
command -v clang >/dev/null 2>&1 || need_apt+=(clang)
dpkg-query -W -f='${Status}' libclang-dev 2>/dev/null | grep -q "install ok installed" || need_apt+=(libclang-dev)
if [ "$want_test" = 1 ]; then
  command -v python3 >/dev/null 2>&1 || need_apt+=(python3)
  # Debian ships venv without ensurepip; python3-venv brings it.
  python3 -c "import ensurepip, venv" >/dev/null 2>&1 || need_apt+=(python3-venv)
  # The report tests render pages in Debian's Chromium.
  [ -x /usr/bin/chromium ] || need_apt+=(chromium)
  # CadQuery's OpenCascade (the STEP tests) links libGL and libX11.
  dpkg-query -W -f='${Status}' libgl1 2>/dev/null | grep -q "install ok installed" || need_apt+=(libgl1)
  dpkg-query -W -f='${Status}' libx11-6 2>/dev/null | grep -q "install ok installed" || need_apt+=(libx11-6)
fi

if [ ${#need_apt[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  echo "setup: installing ${need_apt[*]}" >&2
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo not found; install Rust (https://rustup.rs) first" >&2
  exit 1
fi

if [ "$want_test" = 1 ]; then
  venv="${PLANRUN_VENV:-$HOME/.cache/planrun/venv}"
  if [ ! -x "$venv/bin/python" ]; then
    echo "setup: creating the Python environment $venv" >&2
    python3 -m venv "$venv"
  fi
  if ! "$venv/bin/python" -c "import polars, pyarrow, duckdb, jsonschema, yaml, playwright, can, cantools, cadquery" >/dev/null 2>&1; then
    echo "setup: installing polars, pyarrow, duckdb, jsonschema, pyyaml, playwright, python-can, cantools, cadquery into $venv" >&2
    "$venv/bin/python" -m pip install -q --disable-pip-version-check polars pyarrow duckdb jsonschema pyyaml playwright python-can cantools cadquery
  fi
fi
