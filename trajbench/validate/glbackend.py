"""The offscreen OpenGL backend of MuJoCo's renderer, chosen by trying them: EGL, then OSMesa.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and a backend that is not
installed or cannot create a context fails only later, at the first render. So on Linux without
a display and without a ``MUJOCO_GL`` of the user's, :func:`choose_backend` renders a tiny scene
with each backend of :data:`BACKENDS` in a child process and sets ``MUJOCO_GL`` (and
``PYOPENGL_PLATFORM``) to the first that works. The choice is kept in the environment, so that
worker processes inherit it without trying again. ``trajbench.validate`` installs
:class:`ChooseBeforeImport`, which makes the choice just before the first ``import mujoco``.
"""

from __future__ import annotations

import importlib.abc
import os
import subprocess
import sys
from collections.abc import Callable, MutableMapping, Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType

BACKENDS: tuple[str, ...] = ("egl", "osmesa")
"""Offscreen backends tried, in order: EGL (GPU, or Mesa's software device), then OSMesa."""

PROBE_TIMEOUT_S = 60.0
"""How long one backend's trial render may take [s]."""

PROBE = (
    "import mujoco\n"
    'm = mujoco.MjModel.from_xml_string(\'<mujoco><worldbody><geom size=".1"/></worldbody>'
    "</mujoco>')\n"
    "r = mujoco.Renderer(m, 8, 8)\n"
    "r.update_scene(mujoco.MjData(m))\n"
    "assert r.render().shape == (8, 8, 3)\n"
)
"""The trial render, run in a child process with the backend's environment."""


def probe(backend: str) -> bool:
    """True when a trial render with ``backend`` succeeds in a child process."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                              timeout=PROBE_TIMEOUT_S, check=False)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def needs_choice(environ: MutableMapping[str, str], platform: str = sys.platform) -> bool:
    """True on Linux without a display when the user has not set ``MUJOCO_GL``."""
    return (
        platform.startswith("linux") and not environ.get("DISPLAY") and not environ.get("MUJOCO_GL")
    )


def choose_backend(
    environ: MutableMapping[str, str] | None = None,
    *,
    backends: Sequence[str] = BACKENDS,
    trial: Callable[[str], bool] = probe,
    platform: str = sys.platform,
) -> str | None:
    """Set ``MUJOCO_GL`` to the first offscreen backend that renders, when a choice is needed.

    Args:
        environ: the environment to read and set (default ``os.environ``).
        backends: the backends to try, in order.
        trial: ``trial(backend) -> bool``, a trial render.
        platform: ``sys.platform``.

    Returns:
        The backend in force: the user's ``MUJOCO_GL``, the one chosen, or None (a display's
        default, or no backend works: rendering then reports why).
    """
    env = os.environ if environ is None else environ
    if not needs_choice(env, platform):
        return env.get("MUJOCO_GL") or None
    for backend in backends:
        if trial(backend):
            env["MUJOCO_GL"] = backend
            env["PYOPENGL_PLATFORM"] = backend
            return backend
    return None


class ChooseBeforeImport(importlib.abc.MetaPathFinder):
    """An import hook that calls :func:`choose_backend` once, just before ``mujoco`` is first
    imported (importing trajbench alone costs nothing); it then steps aside."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        """Choose the backend on the first import of ``mujoco``; never finds a module itself."""
        if fullname == "mujoco":
            uninstall()
            choose_backend()
        return None


_HOOK = ChooseBeforeImport()


def install() -> None:
    """Install the hook, unless ``mujoco`` is imported already (its backend is then fixed)."""
    if "mujoco" not in sys.modules and _HOOK not in sys.meta_path:
        sys.meta_path.insert(0, _HOOK)


def uninstall() -> None:
    """Remove the hook."""
    if _HOOK in sys.meta_path:
        sys.meta_path.remove(_HOOK)
