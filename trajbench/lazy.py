"""Names of a package imported on first use (PEP 562), so that importing the package, or one
of its light modules, does not import its heavy ones (pandas, SciPy) with it."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping


def lazy_names(package: str, where: Mapping[str, str]) -> Callable[[str], object]:
    """A module ``__getattr__`` that imports each name from its module when first asked for.

    Args:
        package: the package's module name (``trajbench.data``).
        where: per public name, the module that defines it (``trajbench.data.datasets``).

    Returns:
        The package's ``__getattr__``: it imports the name's module, keeps the value in the
        package (so that the next look-up is a plain attribute) and returns it; any other name
        raises ``AttributeError`` (so that ``from package import submodule`` still imports it).
    """

    def __getattr__(name: str) -> object:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    return __getattr__
