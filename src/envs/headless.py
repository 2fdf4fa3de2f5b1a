"""Off-screen drawing for the adapters' ``render()``: pygame without a display, MuJoCo without a window.

Nothing here runs until a frame is asked for, so training never creates a display or GL context.

* pygame (Pistonball, PettingZoo and Gymnasium's pygame envs) draws with ``SDL_VIDEODRIVER=dummy``
  unless the variable is set; it takes effect if pygame's display has not been initialised yet.
* MuJoCo renders through ``MUJOCO_GL``: when it is unset, EGL is tried, then OSMesa, each in a
  short child process (a failed back end leaves PyOpenGL bound to it, so the trial cannot run in
  this process); the first that draws a frame is set for this process. A ``MUJOCO_GL`` given by
  the user is tried the same way. When none works, ``RenderUnavailable`` says what to install.
"""
from __future__ import annotations

import os
import subprocess
import sys
from typing import Any, Callable

import numpy as np

MUJOCO_BACKENDS = ("egl", "osmesa")
INSTALL_HINT = ("install an EGL driver (libegl1 with a GPU driver, or Mesa's libegl-mesa0) or OSMesa (libosmesa6), "
                "or set MUJOCO_GL to a back end that works here")
_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
with mujoco.Renderer(m, 8, 8) as r:
    r.update_scene(d)
    assert r.render().shape == (8, 8, 3)
"""
PROBE_TIMEOUT_S = 120
_mujoco_gl: str | None = None  # the back end chosen for this process


class RenderUnavailable(RuntimeError):
    """No off-screen back end can draw frames here; the message (one line) says what to install or set."""


def use_dummy_video() -> None:
    """Let pygame draw without a display (``SDL_VIDEODRIVER=dummy`` unless already set)."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")


def probe_mujoco_gl(backend: str) -> str | None:
    """``None`` if MuJoCo renders a frame with ``MUJOCO_GL=backend`` (tried in a child process),
    else the last line of the error it gave."""
    env = {**os.environ, "MUJOCO_GL": backend}
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return f"no frame within {PROBE_TIMEOUT_S} s"
    if proc.returncode == 0:
        return None
    lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()]
    return (lines[-1] if lines else f"exit code {proc.returncode}")[:200]


def use_offscreen_gl() -> str:
    """Choose MuJoCo's off-screen back end for this process (once) and return it; see the module doc."""
    global _mujoco_gl
    if _mujoco_gl is not None:
        return _mujoco_gl
    given = os.environ.get("MUJOCO_GL", "").strip()
    if given:
        reason = probe_mujoco_gl(given)
        if reason is not None:
            raise RenderUnavailable(f"MuJoCo cannot render with MUJOCO_GL={given} ({reason}); unset MUJOCO_GL to "
                                    f"try {' then '.join(MUJOCO_BACKENDS)}, or {INSTALL_HINT}")
        _mujoco_gl = given
        return given
    failures = []
    for backend in MUJOCO_BACKENDS:
        reason = probe_mujoco_gl(backend)
        if reason is None:
            os.environ["MUJOCO_GL"] = _mujoco_gl = backend
            return backend
        failures.append(f"{backend}: {reason}")
    raise RenderUnavailable(f"MuJoCo cannot render off-screen: neither EGL nor OSMesa works "
                            f"({'; '.join(failures)}); {INSTALL_HINT}")


def rgb_frame(frame: Any, who: str) -> np.ndarray:
    """``frame`` as an (H, W, 3) uint8 array (an alpha channel is dropped); a one-line error otherwise."""
    if frame is None:
        raise RenderUnavailable(f"{who}: render() gave no frame (the env was not built with render_mode='rgb_array')")
    a = np.asarray(frame)
    if a.ndim == 3 and a.shape[2] == 4:
        a = a[:, :, :3]
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise RenderUnavailable(f"{who}: render() gave a {a.dtype} array of shape {a.shape}, not an RGB image")
    return np.ascontiguousarray(a)


def pygame_frame(draw: Callable[[], Any], who: str) -> np.ndarray:
    """``draw()``'s frame, drawn by pygame without a display; a pygame failure is ``RenderUnavailable``."""
    use_dummy_video()
    try:
        import pygame

        errors: tuple[type[BaseException], ...] = (pygame.error,)
    except ImportError:  # an env that does not draw with pygame
        errors = ()
    try:
        frame = draw()
    except errors as e:
        raise RenderUnavailable(f"{who}: pygame cannot draw ({e}); set SDL_VIDEODRIVER=dummy before the process "
                                f"starts, or install SDL2 (pip install pygame)") from None
    return rgb_frame(frame, who)
