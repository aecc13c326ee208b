# pre-commit hooks: `pre-commit install` once, then they run on every commit; `.ci/run` runs them
# on every file. Local hooks only (the project's own .venv tools), so nothing is downloaded.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check (lint, imports, docstrings)
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (scripts/typecheck.sh)
        entry: scripts/typecheck.sh
        language: system
        pass_filenames: false
        types_or: [python, pyi]
      - id: no-large-files
        name: no files over 2 MB (data is read in place, never committed)
        entry: .venv/bin/python -c "import os, sys; big = [f for f in sys.argv[1:] if os.path.getsize(f) > 2_000_000]; print(*big, sep='\n'); sys.exit(bool(big))"
        language: system
