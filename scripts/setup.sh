#!/usr/bin/env bash
# Set up trajbench's virtual environment (idempotent; quick when nothing changed).
#
#   scripts/setup.sh            # .venv with torch==2.13.0 (CPU build) first, then trajbench[all]
#   scripts/setup.sh --system   # also the Debian packages the tests use (osmesa, chromium) and
#                               # the C compiler and Python headers movement-primitives builds with
#
# TRAJBENCH_VENV overrides the venv location (default: .venv in the repository).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${TRAJBENCH_VENV:-$repo/.venv}"
python="${PYTHON:-python3}"

if [[ "${1:-}" == "--system" ]]; then
    need=()
    for pkg in libosmesa6 chromium chromium-driver gcc; do
        dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
    done
    # the `lfd` extra compiles a Cython extension against this Python's headers
    headers="$("$python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')/Python.h"
    [[ -f "$headers" ]] || dpkg -s python3-dev >/dev/null 2>&1 || need+=(python3-dev)
    if ((${#need[@]})); then
        echo "setup: installing Debian packages: ${need[*]}" >&2
        sudo_cmd=""
        [[ $(id -u) -eq 0 ]] || sudo_cmd="sudo"
        $sudo_cmd apt-get update -qq >/dev/null
        DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${need[@]}" >/dev/null
    fi
fi

if [[ ! -x "$venv/bin/python" ]]; then
    echo "setup: creating $venv" >&2
    "$python" -m venv "$venv"
    "$venv/bin/pip" install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
fi

stamp="$venv/.trajbench-installed"
want="$(sha256sum "$repo/pyproject.toml" | cut -d' ' -f1)"
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
    # torch first: this exact version is a CPU build on this machine's disk; any looser request
    # with no torch installed would pull a CUDA build of several GB.
    if ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
        echo "setup: installing torch==2.13.0 (CPU)" >&2
        "$venv/bin/pip" install -q torch==2.13.0 2>&1 | grep -v "^WARNING: Location" || true
    fi
    echo "setup: installing trajbench[all]" >&2
    "$venv/bin/pip" install -q -e "$repo[all]" 2>&1 | grep -v "^WARNING: Location" || true
    "$venv/bin/python" -c "import trajbench, torch, casadi, toppra, ruckig, mujoco, movement_primitives" \
        || { echo "setup: install failed" >&2; exit 1; }
    echo "$want" >"$stamp"
fi
