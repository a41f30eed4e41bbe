"""Compiling and drawing an upload in a child process with a memory limit and a timeout.

MuJoCo can still crash or stall on a hostile model, and the caller (the REST API's checker) must survive that.
"""

from __future__ import annotations

import base64
import json
import pickle
import resource
import signal
import subprocess
import sys
import tempfile
from typing import Any

from sim.devices.bundle import read_bundle
from sim.devices.compile import DeviceSummary, compile_model, one_line_without_paths
from sim.devices.limits import DEFAULT_LIMITS, DeviceLimits, DeviceRejected, describe_bytes
from sim.devices.mjcf import check_mjcf
from sim.devices.preview import PREVIEW_SIZE_PX, png_size, render_png


def run_compile_child(memory_bytes: int) -> None:
    """The compiling child: reads (files, main, preview size or None) from stdin, writes one JSON object to stdout.

    The object holds "summary" (a :meth:`DeviceSummary.to_dict`) and, when a preview was asked for and
    could be drawn, "preview_png" (base64); or "rejected" (a message) or "out_of_memory". Stdin is a pickle
    because only the parent writes it; the parent reads JSON back, so that a child subverted by a hostile
    model cannot run code in the parent.
    """
    _, hard_limit = resource.getrlimit(resource.RLIMIT_AS)
    if hard_limit != resource.RLIM_INFINITY:
        memory_bytes = min(memory_bytes, hard_limit)
    resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    files, main_file, preview_size = pickle.load(sys.stdin.buffer)
    try:
        model, data, summary = compile_model(files, main_file)
        result: dict[str, Any] = {"summary": summary.to_dict()}
        if preview_size is not None:
            try:
                preview = render_png(model, data, summary, *preview_size)
                result["preview_png"] = base64.b64encode(preview).decode("ascii")
            except MemoryError:
                raise
            except Exception as error:  # the preview is optional: without OpenGL the device is still usable
                result["preview_error"] = one_line_without_paths(str(error))
    except DeviceRejected as error:
        result = {"rejected": str(error)}
    except MemoryError:
        result = {"out_of_memory": True}
    json.dump(result, sys.stdout)


def validate_in_child(
    files: dict[str, bytes],
    main: str,
    limits: DeviceLimits = DEFAULT_LIMITS,
    preview_size_px: tuple[int, int] | None = PREVIEW_SIZE_PX,
) -> tuple[DeviceSummary, bytes | None]:
    """Compiles (:func:`compile_device`) and renders a preview (:func:`render_preview`) in one child process.

    The child runs under ``limits``' memory cap and timeout; a crash is a rejection. The preview is None when
    ``preview_size_px`` is None or the child could not draw one (no headless OpenGL); a preview that is not a
    PNG of the asked size is dropped.
    """
    failed = "the model could not be compiled:"
    out_of_memory = DeviceRejected(
        f"{failed} MuJoCo ran out of memory (limit {describe_bytes(limits.compile_memory_bytes)}); "
        "make meshes, textures and <size memory> smaller"
    )
    crashed = DeviceRejected(
        f"{failed} MuJoCo crashed while compiling it; check that it loads in MuJoCo's viewer and simplify it"
    )
    # A fresh interpreter rather than multiprocessing: spawn would re-import the caller's main module in the
    # child, fork would copy the caller's threads and memory. The empty working folder leaves nothing for
    # MuJoCo to find should it look for a file on disk.
    command = [sys.executable, "-m", "sim.devices", "--compile-child", str(limits.compile_memory_bytes)]
    with tempfile.TemporaryDirectory(prefix="simuser-device-") as empty_folder:
        try:
            child = subprocess.run(
                command,
                input=pickle.dumps((files, main, preview_size_px)),
                capture_output=True,
                cwd=empty_folder,
                timeout=limits.compile_timeout_s,
                check=False,
            )
        except subprocess.TimeoutExpired:
            raise DeviceRejected(
                f"{failed} MuJoCo took longer than {limits.compile_timeout_s:g} s; simplify the model "
                "(fewer or smaller meshes, lower replicate counts)"
            ) from None
    # The kernel's OOM killer sends SIGKILL; any other death is a crash inside MuJoCo.
    if child.returncode == -signal.SIGKILL:
        raise out_of_memory
    try:
        result = json.loads(child.stdout)
    except ValueError:
        raise crashed from None
    if child.returncode != 0 or not isinstance(result, dict):
        raise crashed
    if "summary" in result:
        try:
            summary = DeviceSummary.from_dict(result["summary"])
        except (KeyError, TypeError, ValueError):
            raise crashed from None
        return summary, _checked_preview(result.get("preview_png"), preview_size_px)
    if "out_of_memory" in result:
        raise out_of_memory
    if "rejected" in result:
        raise DeviceRejected(str(result["rejected"]))
    raise crashed


def _checked_preview(encoded: Any, size_px: tuple[int, int] | None) -> bytes | None:
    """The child's preview as PNG bytes, if it is a PNG of ``size_px``; anything else from the child is dropped."""
    if size_px is None or not isinstance(encoded, str):
        return None
    try:
        png = base64.b64decode(encoded, validate=True)
    except ValueError:
        return None
    return png if png_size(png) == tuple(size_px) else None


def compile_in_child(files: dict[str, bytes], main: str, limits: DeviceLimits = DEFAULT_LIMITS) -> DeviceSummary:
    """:func:`compile_device` in a child process with ``limits``' memory cap and timeout; a crash is a rejection."""
    return validate_in_child(files, main, limits, preview_size_px=None)[0]


def validate_device(filename: str, payload: bytes, limits: DeviceLimits = DEFAULT_LIMITS) -> DeviceSummary:
    """Checks an upload and compiles it in a child process; raises :class:`DeviceRejected` if it is not usable."""
    return validate_with_preview(filename, payload, limits, preview_size_px=None)[0]


def validate_with_preview(
    filename: str,
    payload: bytes,
    limits: DeviceLimits = DEFAULT_LIMITS,
    preview_size_px: tuple[int, int] | None = PREVIEW_SIZE_PX,
) -> tuple[DeviceSummary, bytes | None]:
    """:func:`validate_device` that also returns the preview PNG the same child drew (None if it drew none)."""
    files = read_bundle(filename, payload, limits)
    main = check_mjcf(files, limits)
    return validate_in_child(files, main, limits, preview_size_px)
