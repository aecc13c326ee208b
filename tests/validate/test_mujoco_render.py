"""Offscreen render of the model (MUJOCO_GL=osmesa): a non-blank PNG and a GIF."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from trajbench.types import Trajectory
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.render import RenderError, render_gif, render_keypoints, render_poses

MIN_PIXEL_STD = 10.0
"""A picture whose pixel values spread less than this (0-255 scale) counts as blank."""

POSES = np.deg2rad([[-28, -37, 79, -18], [-8, 0, 116, 0], [-20, -27, 58, 3]])  # ADL001DR1


def _render_or_skip(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except RenderError as exc:  # no OpenGL backend: libosmesa6 missing
        pytest.skip(f"offscreen rendering unavailable: {exc}")


def test_keypoint_png_is_not_blank(tmp_path) -> None:
    path = _render_or_skip(
        render_keypoints, ExoModel(), POSES, tmp_path / "run" / "keypoints.png",
        times=[0.0, 1.0, 2.0], size=160, title="test",
    )  # fmt: skip
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    assert image.std() > MIN_PIXEL_STD


def test_poses_differ_between_postures() -> None:
    images = _render_or_skip(render_poses, ExoModel(), POSES, width=96, height=96)
    assert len(images) == 3 and images[0].shape == (96, 96, 3)
    assert np.abs(images[0].astype(int) - images[1].astype(int)).mean() > 1.0


def test_gif_has_one_frame_per_period(tmp_path) -> None:
    traj = Trajectory(0.01, np.linspace(POSES[0], POSES[1], 101))
    path = _render_or_skip(render_gif, ExoModel(), traj, tmp_path / "motion.gif", fps=5,
                           width=64, height=64)  # fmt: skip
    with Image.open(path) as gif:
        assert gif.n_frames == 6  # t = 0, 0.2, ..., 1.0 s
