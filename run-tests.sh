#!/usr/bin/env bash
# Set up (first time only, including the Debian packages the tests use) and run the test suite.
# Extra arguments go to pytest, e.g. ./run-tests.sh -m slow
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$repo/scripts/setup.sh" --system
cd "$repo"
exec "${TRAJBENCH_VENV:-$repo/.venv}/bin/python" -m pytest "$@"
