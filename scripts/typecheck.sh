#!/usr/bin/env bash
# Type-check trajbench with mypy (configuration in pyproject.toml, [tool.mypy]).
#
# The installed package maps planners/ and metrics/ into trajbench (pyproject's package-dir);
# mypy cannot follow an editable install's import hook, so this builds the package's layout as
# directory links under build/typecheck and checks that tree. New modules are picked up at once.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${TRAJBENCH_VENV:-$repo/.venv}"
tree="$repo/build/typecheck"
rm -rf "$tree"
mkdir -p "$tree/trajbench"
for entry in "$repo"/trajbench/*; do
    ln -s "$entry" "$tree/trajbench/$(basename "$entry")"
done
ln -s "$repo/planners" "$tree/trajbench/planners"
ln -s "$repo/metrics" "$tree/trajbench/metrics"
ln -s "$repo/data" "$tree/trajbench/resources"
cd "$tree"
exec "$venv/bin/mypy" --config-file "$repo/pyproject.toml" -p trajbench "$@"
