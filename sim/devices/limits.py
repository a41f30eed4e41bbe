"""What a device upload may contain and cost, and the error that rejects one."""

from __future__ import annotations

from dataclasses import dataclass

KIB = 1024
MIB = 1024 * KIB
GIB = 1024 * MIB


class DeviceRejected(ValueError):
    """The upload is not a usable device; the message says what is wrong and how to fix it, in one line."""


@dataclass(frozen=True)
class DeviceLimits:
    """What an upload may contain and cost; the caps on MJCF attributes bound what the compiler allocates."""

    max_upload_bytes: int = 50 * MIB
    """Size of the uploaded file itself (the zip, or the single MJCF)."""
    max_unpacked_bytes: int = 200 * MIB
    """Total size of the files in a zip once unpacked."""
    max_files: int = 500
    """Number of files in a zip (folders not counted)."""
    compile_timeout_s: float = 20.0
    """Wall time of the compiling child process, its start-up included."""
    compile_memory_bytes: int = 2 * GIB
    """Address-space limit (RLIMIT_AS) of the compiling child process."""
    max_size_memory_bytes: int = 256 * MIB
    """Largest ``<size memory>`` (the arena of MjData)."""
    max_nuserdata: int = 10_000
    """Largest ``<size nuserdata>``."""
    max_texture_pixels: int = 4096 * 4096
    """Largest ``<texture>`` width*height, and width*height of any PNG in the upload."""
    max_hfield_samples: int = 4096 * 4096
    """Largest ``<hfield>`` nrow*ncol."""
    max_replicate_copies: int = 1000
    """Largest product of the counts of nested ``<replicate>`` elements, through includes and attached models."""


DEFAULT_LIMITS = DeviceLimits()


def describe_bytes(size_bytes: int) -> str:
    if size_bytes < KIB:
        return f"{size_bytes} bytes"
    if size_bytes < MIB:
        return f"{size_bytes / KIB:.1f} KiB"
    if size_bytes < GIB:
        return f"{size_bytes / MIB:.1f} MiB"
    return f"{size_bytes / GIB:.1f} GiB"


#: What a designer can do about a device that makes the simulation unstable (the upload check and evaluations).
UNSTABLE_DEVICE_ADVICE = (
    "check the device's masses, inertias, stiffness and damping: a stiff spring on a light body needs "
    "more damping or armature"
)
