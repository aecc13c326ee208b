"""Validation: MuJoCo replay and the robot link.

MuJoCo's offscreen OpenGL backend is chosen by trying EGL, then OSMesa, just before ``mujoco``
is first imported (:mod:`trajbench.validate.glbackend`); a ``MUJOCO_GL`` of the user's is kept.
"""

from trajbench.validate import glbackend as _glbackend

_glbackend.install()
