"""Headless OpenGL for the eye camera: backend choice and a lean offscreen renderer.

EGL (Mesa on CPU, or a GPU driver) is tried first and OSMesa second (``MUJOCO_GL`` set to one of
them skips the other). The choice is probed in a
child process because PyOpenGL fixes its platform at first import, so a failed EGL attempt
cannot be undone in this process. The result is written to ``MUJOCO_GL`` and
``PYOPENGL_PLATFORM`` so that workers started from here skip the probe.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from dataclasses import dataclass

import mujoco
import numpy as np

GL_BACKENDS = ("egl", "osmesa")
_PROBE = """
import os, sys
backend = sys.argv[1]
os.environ["MUJOCO_GL"] = backend
os.environ["PYOPENGL_PLATFORM"] = backend
if backend == "egl":
    from mujoco.egl import GLContext
else:
    from mujoco.osmesa import GLContext
context = GLContext(8, 8)
context.make_current()
context.free()
"""


class RenderingUnavailable(RuntimeError):
    """No headless OpenGL backend works on this machine."""


def _probe(backend: str) -> str | None:
    """None when ``backend`` makes a context in a child process, else the reason it failed."""
    try:
        result = subprocess.run([sys.executable, "-c", _PROBE, backend], capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "timed out creating a context"
    if result.returncode == 0:
        return None
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit code {result.returncode}"


@functools.cache
def gl_backend() -> str:
    """The headless backend this process renders with, probing once if ``MUJOCO_GL`` is unset."""
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    candidates = (requested,) if requested in GL_BACKENDS else GL_BACKENDS
    if requested in GL_BACKENDS and os.environ.get("PYOPENGL_PLATFORM", requested) == requested:
        # Trust an explicit, consistent choice; failures surface when the context is made.
        chosen = requested
    else:
        failures = {}
        for backend in candidates:
            failure = _probe(backend)
            if failure is None:
                break
            failures[backend] = failure
        else:
            reasons = "; ".join(f"{name}: {why}" for name, why in failures.items())
            raise RenderingUnavailable(
                f"no headless OpenGL backend works ({reasons}); install Debian's libegl1 "
                "libegl-mesa0 libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa)"
            )
        chosen = backend
    os.environ["MUJOCO_GL"] = chosen
    os.environ["PYOPENGL_PLATFORM"] = chosen
    # Mesa's software rasteriser would start a thread per core for each 120x80 frame; one is
    # faster at this size and leaves the other cores to the other environments.
    os.environ.setdefault("LP_NUM_THREADS", "1")
    return chosen


def _gl_context(width: int, height: int):
    backend = gl_backend()
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.osmesa import GLContext
        return GLContext(width, height)
    except Exception as error:  # the backends raise several unrelated types
        raise RenderingUnavailable(f"cannot create a {backend} OpenGL context: {error}") from error


@dataclass(frozen=True)
class CameraView:
    """What one offscreen camera draws."""

    camera: str | None
    """Name of the model camera to render from; None for a free camera, aimed with `OffscreenRenderer.aim`."""
    width_px: int
    height_px: int
    geom_groups: tuple[int, ...]
    """Geom groups drawn; everything else (detailed meshes, wrap geoms) stays invisible."""
    rgb: bool
    depth: bool


class OffscreenRenderer:
    """Renders one fixed camera without shadows, reflections, skybox, tendons or sites.

    ``render`` returns ``(rgb, depth)``: rgb as uint8 (H, W, 3) or None, depth as metres
    (H, W) or None, both with row 0 at the top of the image.
    """

    def __init__(self, model: mujoco.MjModel, view: CameraView):
        self.view = view
        self._context = _gl_context(view.width_px, view.height_px)
        self._context.make_current()
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._scene = mujoco.MjvScene(model, maxgeom=max(model.ngeom, 16))
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
        ):
            self._scene.flags[flag] = 0
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = [group in view.geom_groups for group in range(len(self._option.geomgroup))]
        self._option.sitegroup[:] = 0
        self._option.tendongroup[:] = 0
        self._option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = 0
        self._option.flags[mujoco.mjtVisFlag.mjVIS_LIGHT] = 0
        self._camera = mujoco.MjvCamera()
        if view.camera is None:
            mujoco.mjv_defaultFreeCamera(model, self._camera)
        else:
            self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._camera.fixedcamid = model.camera(view.camera).id
        self._perturb = mujoco.MjvPerturb()
        self._viewport = mujoco.MjrRect(0, 0, view.width_px, view.height_px)
        shape = (view.height_px, view.width_px)
        self._rgb = np.empty((*shape, 3), dtype=np.uint8) if view.rgb else None
        self._depth = np.empty(shape, dtype=np.float32) if view.depth else None
        extent = model.stat.extent
        self._near, self._far = model.vis.map.znear * extent, model.vis.map.zfar * extent

    def aim(self, lookat: np.ndarray, distance_m: float, azimuth_deg: float, elevation_deg: float) -> None:
        """Point the free camera at ``lookat`` from ``distance_m`` away (only for a view without a named camera)."""
        self._camera.lookat[:] = lookat
        self._camera.distance = distance_m
        self._camera.azimuth = azimuth_deg
        self._camera.elevation = elevation_deg

    def render(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray | None, np.ndarray | None]:
        self._context.make_current()
        mujoco.mjv_updateScene(
            model, data, self._option, self._perturb, self._camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        mujoco.mjr_render(self._viewport, self._scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._viewport, self._mjr)
        rgb = None if self._rgb is None else self._rgb[::-1]
        depth = None
        if self._depth is not None:
            # OpenGL stores non-linear depth in [0, 1]; convert to distance along the view axis.
            depth = self._near / (1.0 - self._depth[::-1] * (1.0 - self._near / self._far))
        return rgb, depth

    def close(self) -> None:
        if self._context is not None:
            self._context.make_current()
            self._mjr.free()
            self._context.free()
            self._context = None

    def __del__(self) -> None:
        # At interpreter shutdown the GL library, and this module's globals (contextlib among them), may already
        # be gone: a bare try needs neither.
        try:  # noqa: SIM105 - contextlib may be gone at shutdown
            self.close()
        except Exception:
            pass
