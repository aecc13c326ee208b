"""Where and with what an experiment ran: UTC time, package versions, git commit, host.

Stored with every experiment (``docs/results.md``) so that a result can be traced to the code
and the solvers that produced it.
"""

from __future__ import annotations

import datetime as dt_
import os
import platform
import socket
import subprocess
from importlib import metadata
from pathlib import Path

VERSIONED_PACKAGES = ("numpy", "scipy", "casadi", "toppra", "ruckig", "pymoo", "mujoco", "torch",
                      "stable-baselines3", "gymnasium")  # fmt: skip
"""The packages whose versions an experiment records, besides Python and trajbench."""


def utc_now() -> str:
    """The current UTC time, ISO 8601 with seconds."""
    return dt_.datetime.now(dt_.UTC).isoformat(timespec="seconds")


def versions() -> dict[str, str]:
    """Versions of Python, trajbench and the solvers, as installed."""
    out = {"python": platform.python_version()}
    for pkg in ("trajbench", *VERSIONED_PACKAGES):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def git_commit() -> str | None:
    """The git commit of the trajbench checkout (with ``-dirty`` if modified), or None."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here, capture_output=True, text=True, timeout=5,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return (sha + ("-dirty" if dirty else "")) or None


def host() -> str:
    """The host name, machine type and CPU count, e.g. ``vm (x86_64, 2 CPUs)``."""
    return f"{socket.gethostname()} ({platform.machine()}, {os.cpu_count()} CPUs)"
