"""Validation of a designer's device upload: an MJCF file, or a zip of MJCF files, meshes and textures.

The checks run in three stages, cheapest first. :func:`read_bundle` (:mod:`.bundle`) unpacks the upload and
checks every file on its own (paths, types, sizes, magic bytes). :func:`check_mjcf` (:mod:`.mjcf`) reads the
MJCF files without MuJoCo: no plugins, every file reference inside the upload, size caps that bound what the
compiler would allocate. :func:`compile_device` (:mod:`.compile`) compiles the model with MuJoCo and
summarises it, :func:`render_preview` (:mod:`.preview`) draws it; :func:`validate_device` (:mod:`.sandbox`)
does both in a child process with a memory limit and a timeout, because MuJoCo can still crash or stall on a
hostile model and the caller (the REST API) must survive that. :mod:`.limits` holds the caps and the error.

The package imports MuJoCo only inside the functions that compile, so importing it never loads MuJoCo.
``python -m sim.devices FILE [--preview PNG]`` (:mod:`.__main__`) validates a file, prints the summary as
JSON and, if asked, writes a preview image drawn in the same child process as the compile.
"""

from sim.devices.bundle import ALLOWED_SUFFIXES, read_bundle
from sim.devices.compile import DeviceSummary, compile_device, load_device_spec
from sim.devices.limits import DEFAULT_LIMITS, DeviceLimits, DeviceRejected
from sim.devices.mjcf import check_mjcf
from sim.devices.preview import PREVIEW_SIZE_PX, encode_png, png_size, render_preview
from sim.devices.sandbox import compile_in_child, validate_device, validate_in_child, validate_with_preview

__all__ = [
    "ALLOWED_SUFFIXES",
    "DEFAULT_LIMITS",
    "PREVIEW_SIZE_PX",
    "DeviceLimits",
    "DeviceRejected",
    "DeviceSummary",
    "check_mjcf",
    "compile_device",
    "compile_in_child",
    "encode_png",
    "load_device_spec",
    "png_size",
    "read_bundle",
    "render_preview",
    "validate_device",
    "validate_in_child",
    "validate_with_preview",
]
