"""``"package.module:attribute"`` targets, imported on first use: the one loader of planners,
their settings and dataset kinds, built in or registered by another package."""

from __future__ import annotations

import importlib
from typing import Any

from trajbench.errors import InputError, MissingDependencyError


def load_entry_point(target: str, *, what: str, extra: str | None = None) -> Any:
    """The attribute ``target`` names, its module imported now.

    Args:
        target: ``"package.module:attribute"``.
        what: what it is, for messages (``planner 'ppo-v1'``).
        extra: the ``trajbench[EXTRA]`` that installs its optional dependencies.

    Raises:
        InputError: a target that is not ``module:attribute``, or a module without it.
        MissingDependencyError: a dependency outside trajbench is not installed (names the
            extra to install).
    """
    module_name, sep, attr = target.partition(":")
    if not (sep and module_name and attr):
        raise InputError(f"{what}: entry point {target!r} must be 'module:attribute'",
                         field="entry_point", value=target)  # fmt: skip
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        if exc.name and not exc.name.startswith("trajbench"):
            hint = f'pip install "trajbench[{extra}]"' if extra else "install it"
            raise MissingDependencyError(
                f"{what} needs the package {exc.name!r}, which is not installed: {hint}"
            ) from exc
        if exc.name and not exc.name.startswith(module_name.split(".")[0]):
            raise
        raise InputError(
            f"{what} needs the module {module_name!r}, which is not available "
            f"({exc.name} not found)",
            field="entry_point",
            value=target,
        ) from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise InputError(f"{what}: module {module_name!r} has no {attr!r}", field="entry_point",
                         value=target) from None  # fmt: skip
