"""A picture of a compiled device, framed to its bounding box, as PNG."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from PIL import Image

from sim.devices.compile import DeviceSummary, compile_model

PREVIEW_SIZE_PX = (480, 360)
"""Width and height of the preview image stored with an upload."""
PREVIEW_GEOM_GROUPS = (0, 1, 2)
"""Geom groups the preview draws (MJCF's visible default groups)."""
PREVIEW_VIEW_DEG = (135.0, -25.0)
"""Azimuth and elevation of the preview camera, from the front left and a little above."""
PREVIEW_MARGIN = 1.1
"""Camera distance over the distance at which the bounding sphere just fills the view."""
PREVIEW_MIN_RADIUS_M = 0.01
"""Smallest framed radius, so that a point-sized device still gets a sensible camera."""


def encode_png(rgb: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image as PNG bytes (8-bit RGB)."""
    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="PNG")
    return buffer.getvalue()


def png_size(png: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's header, or None when ``png`` is not a PNG."""
    try:
        # Opening reads the header only; the pixels stay undecoded.
        with Image.open(io.BytesIO(png), formats=["PNG"]) as image:
            return image.size
    except (OSError, Image.DecompressionBombError):
        return None


def render_png(model: Any, data: Any, summary: DeviceSummary, width: int, height: int) -> bytes:
    """A PNG of ``model`` at ``data``'s state, seen by a free camera that frames the ``summary``'s bounding box."""
    import mujoco

    from sim.rendering import CameraView, OffscreenRenderer

    global_visual = model.vis.global_
    global_visual.offwidth, global_visual.offheight = (
        max(global_visual.offwidth, width),
        max(global_visual.offheight, height),
    )
    low, high = np.array(summary.bbox_min_m), np.array(summary.bbox_max_m)
    radius_m = max(float(np.linalg.norm(high - low)) / 2, PREVIEW_MIN_RADIUS_M)
    # Far enough that the box's bounding sphere fits the narrower field of view.
    half_fov_rad = np.deg2rad(global_visual.fovy) / 2 * min(1.0, width / height)
    renderer = OffscreenRenderer(model, CameraView(None, width, height, PREVIEW_GEOM_GROUPS, rgb=True, depth=False))
    try:
        renderer.aim((low + high) / 2, PREVIEW_MARGIN * radius_m / np.sin(half_fov_rad), *PREVIEW_VIEW_DEG)
        mujoco.mj_forward(model, data)
        rgb, _ = renderer.render(model, data)
    finally:
        renderer.close()
    assert rgb is not None
    return encode_png(rgb)


def render_preview(
    files: dict[str, bytes], main: str, width: int = PREVIEW_SIZE_PX[0], height: int = PREVIEW_SIZE_PX[1]
) -> bytes:
    """A PNG of the compiled device at qpos0, seen by a free camera that frames its bounding box.

    Compiles with MuJoCo, so the same caveats as :func:`compile_device` hold; raises
    `sim.rendering.RenderingUnavailable` when no headless OpenGL works here.
    """
    model, data, summary = compile_model(files, main)
    return render_png(model, data, summary, width, height)
