"""Offscreen pictures of the exoskeleton model: the arm at the keypoints, and a short GIF.

Rendering uses MuJoCo's offscreen renderer; on a machine without a display ``trajbench.validate``
chooses the backend that works, EGL then OSMesa (:mod:`trajbench.validate.glbackend`), unless
``MUJOCO_GL`` is set.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError, TrajbenchError
from trajbench.types import N_JOINTS, Trajectory
from trajbench.validate.mujoco_model import (
    SHOULDER_HALF_WIDTH,
    SHOULDER_HEIGHT,
    ExoModel,
)

CAMERA_DISTANCE = 1.7
"""Distance of the camera from the look-at point [m]."""

CAMERA_ELEVATION = -18.0
"""Camera elevation [deg] (negative looks down)."""

CAMERA_AZIMUTH_RIGHT = 140.0
"""Camera azimuth [deg] for a right arm: in front of the subject and to their right."""


class RenderError(TrajbenchError):
    """The offscreen renderer could not be created (no OpenGL backend)."""


def _camera(model: ExoModel) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    side = -1.0 if model.arm.side == "R" else 1.0
    cam.lookat[:] = (0.22, side * SHOULDER_HALF_WIDTH * 0.5, SHOULDER_HEIGHT - 0.2)
    cam.distance = CAMERA_DISTANCE
    cam.elevation = CAMERA_ELEVATION
    cam.azimuth = CAMERA_AZIMUTH_RIGHT if side < 0 else 360.0 - CAMERA_AZIMUTH_RIGHT
    return cam


def _check_backend() -> None:
    """Refuse to open a window-system context without a display (GLFW would abort the process).

    MuJoCo chose its backend when it was first imported; its ``GLContext`` class tells which.
    """
    backend = getattr(getattr(mujoco, "GLContext", None), "__module__", "")
    if sys.platform.startswith("linux") and "glfw" in backend and not os.environ.get("DISPLAY"):
        raise RenderError(
            "no display and no offscreen backend works (tried EGL and OSMesa): install "
            "libegl1 or libosmesa6, or set MUJOCO_GL before mujoco is first imported"
        )


def _renderer(m: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    _check_backend()
    try:
        return mujoco.Renderer(m, height=height, width=width)
    except Exception as exc:  # the GL backend's own error types differ per backend
        raise RenderError(
            f"cannot create an offscreen renderer with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} "
            f"({type(exc).__name__}: {exc}); unset MUJOCO_GL to let trajbench try EGL, then "
            "OSMesa"
        ) from exc


def render_poses(
    model: ExoModel, q: NDArray, *, width: int = 320, height: int = 320
) -> list[NDArray]:
    """Images of the model at each posture.

    Args:
        model: the model definition.
        q: joint angles [rad], shape (K, 4).
        width: image width [px].
        height: image height [px].

    Returns:
        K RGB images, each shape (height, width, 3), uint8.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != N_JOINTS:
        raise InputError(
            f"expected joint angles of shape (K, {N_JOINTS}), got {q.shape}", field="q"
        )
    m = model.compile("pneumatic")
    d = mujoco.MjData(m)
    cam = _camera(model)
    images = []
    renderer = _renderer(m, height, width)
    try:
        for pose in q:
            d.qpos[:] = pose
            mujoco.mj_forward(m, d)
            renderer.update_scene(d, camera=cam)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images


def render_keypoints(
    model: ExoModel,
    q: NDArray,
    path: str | Path,
    *,
    times: Sequence[float] | None = None,
    columns: int = 5,
    size: int = 320,
    title: str = "",
) -> Path:
    """A PNG grid of the arm at each keypoint, with the keypoint number and time.

    Args:
        model: the model definition.
        q: keypoint joint angles [rad], shape (K, 4).
        path: the PNG to write (its folder is created).
        times: keypoint times [s], K values, for the labels (optional).
        columns: images per row.
        size: width and height of each image [px].
        title: a title above the grid.

    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    images = render_poses(model, q, width=size, height=size)
    rows = math.ceil(len(images) / columns)
    cols = min(columns, len(images))
    fig, axes = plt.subplots(rows, cols, figsize=(2.2 * cols, 2.3 * rows + 0.4), squeeze=False)
    for i, ax in enumerate(axes.flat):
        ax.axis("off")
        if i < len(images):
            ax.imshow(images[i])
            label = f"k={i}" + (f"  t={times[i]:.2f} s" if times is not None else "")
            ax.set_title(label, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def render_gif(
    model: ExoModel,
    trajectory: Trajectory,
    path: str | Path,
    *,
    fps: float = 15.0,
    width: int = 320,
    height: int = 320,
) -> Path:
    """A short animated GIF of a trajectory (Pillow).

    Args:
        model: the model definition.
        trajectory: the motion to show (angles [rad], shape (N, 4)).
        path: the GIF to write (its folder is created).
        fps: frames per second of the animation (real time).
        width: frame width [px].
        height: frame height [px].

    Returns:
        The path written.
    """
    from PIL import Image

    if not fps > 0:
        raise InputError(f"fps must be positive, got {fps!r}", field="fps", value=fps)
    times = np.arange(0.0, trajectory.duration + 1e-9, 1.0 / fps)
    frames = render_poses(model, trajectory.at(times), width=width, height=height)
    pictures = [Image.fromarray(f) for f in frames]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pictures[0].save(
        path, save_all=True, append_images=pictures[1:], duration=int(1000 / fps), loop=0
    )
    return path
