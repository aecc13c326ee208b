"""MuJoCo's offscreen backend is chosen by trying EGL, then OSMesa, unless the user chose one."""

from __future__ import annotations

import os
import subprocess
import sys

from trajbench.validate.glbackend import choose_backend


def test_egl_first_then_osmesa_then_none() -> None:
    tried: list[str] = []

    def works(*ok: str):
        def trial(backend: str) -> bool:
            tried.append(backend)
            return backend in ok

        return trial

    env: dict[str, str] = {}
    assert choose_backend(env, trial=works("egl", "osmesa"), platform="linux") == "egl"
    assert env == {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"} and tried == ["egl"]
    env, tried[:] = {}, []
    assert choose_backend(env, trial=works("osmesa"), platform="linux") == "osmesa"
    assert tried == ["egl", "osmesa"] and env["MUJOCO_GL"] == "osmesa"
    env = {}
    assert choose_backend(env, trial=works(), platform="linux") is None
    assert env == {}, "nothing set when no backend works"


def test_the_users_choice_and_a_display_are_kept() -> None:
    def never(backend: str) -> bool:
        raise AssertionError("no trial when nothing is to be chosen")

    env = {"MUJOCO_GL": "osmesa"}
    assert choose_backend(env, trial=never, platform="linux") == "osmesa"
    assert choose_backend({"DISPLAY": ":0"}, trial=never, platform="linux") is None
    assert choose_backend({}, trial=never, platform="darwin") is None


def test_a_render_works_without_any_setting() -> None:
    """A fresh process without MUJOCO_GL or a display renders: trajbench picked a backend."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}  # fmt: skip
    code = (
        "import os\n"
        "import trajbench.validate.render as r\n"
        "import mujoco\n"
        "from trajbench.validate.mujoco_model import ExoModel\n"
        "from trajbench.robot import load_profile\n"
        "p = load_profile()\n"
        "img = r.render_poses(ExoModel(profile=p, limits=p.limits), [[0.0] * 4], width=32,"
        " height=32)\n"
        "print(os.environ['MUJOCO_GL'], img[0].shape)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    backend, shape = done.stdout.split(maxsplit=1)
    assert backend in ("egl", "osmesa") and shape.strip() == "(32, 32, 3)"
