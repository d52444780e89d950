"""MuJoCo's GL backend, chosen once for every module of hrljax that imports ``mujoco``.

MuJoCo picks its GL backend when it is first imported, from ``MUJOCO_GL``; left unset it
tries GLFW, which needs a display (and, without one, warns and leaves the renderer broken).
EGL renders off-screen where libEGL exists; where it does not (GPU servers without
libglvnd), asking for EGL makes ``import mujoco`` itself fail, so GL is switched off and
the bag-shaking pictures (``envs/bag_shake/render.py``) fall back to matplotlib. An
explicit ``MUJOCO_GL`` from the user wins. Call :func:`choose_mujoco_gl` before
``import mujoco``: whichever hrljax module imports it first then decides the same way.
"""

from __future__ import annotations

import ctypes.util
import os


def choose_mujoco_gl() -> None:
    if "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "egl" if ctypes.util.find_library("EGL") else "disable"
