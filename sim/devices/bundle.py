"""Unpacking an upload (a single MJCF file or a zip) and checking each of its files on its own."""

from __future__ import annotations

import io
import posixpath
import re
import stat
import struct
import zipfile
import zlib
from collections.abc import Callable

from sim.devices.limits import DEFAULT_LIMITS, MIB, DeviceLimits, DeviceRejected, describe_bytes
from sim.devices.mjcf import parse_mjcf, top_level_mjcf
from sim.devices.paths import check_unique_base_names, file_suffix, safe_relative_path

#: File types an upload may contain (suffix -> what MuJoCo reads it as). No JPEG: MuJoCo 4.0.1 has no JPEG decoder.
ALLOWED_SUFFIXES = {
    ".xml": "MJCF model or include fragment",
    ".stl": "binary STL mesh",
    ".obj": "Wavefront OBJ mesh",
    ".msh": "MuJoCo binary mesh, or Gmsh mesh for <flexcomp>",
    ".png": "PNG texture or height field",
}
#: Entries that archivers add on their own (macOS Finder); skipped rather than rejected.
_ARCHIVER_JUNK = re.compile(r"(^|/)(__MACOSX/|\.DS_Store$)")

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IHDR = struct.Struct(">8x4x4sII")
_STL_HEADER_BYTES = 80
_STL_COUNT = struct.Struct("<I")
_STL_TRIANGLE_BYTES = 50
_MSH_HEADER = struct.Struct("<4i")
_GMSH_SIGNATURE = b"$MeshFormat"
# A .msh holds float32 xyz vertices and normals, float32 uv texture coordinates and int32 triangles.
_MSH_VERTEX_BYTES, _MSH_NORMAL_BYTES, _MSH_TEXCOORD_BYTES, _MSH_FACE_BYTES = 12, 12, 8, 12
_READ_CHUNK_BYTES = MIB


def _check_png(name: str, data: bytes, limits: DeviceLimits) -> None:
    # The header is read here rather than by Pillow, which refuses very large images with an error of its own
    # before this check could name the size and the limit.
    if not data.startswith(_PNG_SIGNATURE) or len(data) < _PNG_IHDR.size:
        raise DeviceRejected(f"{name!r} is not a PNG image (wrong signature); export it as PNG")
    chunk_type, width, height = _PNG_IHDR.unpack_from(data)
    if chunk_type != b"IHDR":
        raise DeviceRejected(f"{name!r} is not a valid PNG image (no IHDR header); export it again")
    if width * height > limits.max_texture_pixels:
        raise DeviceRejected(
            f"{name!r} is {width}x{height} pixels; the limit is {limits.max_texture_pixels:,} pixels, scale it down"
        )


def _check_stl(name: str, data: bytes, limits: DeviceLimits) -> None:
    header_bytes = _STL_HEADER_BYTES + _STL_COUNT.size
    if len(data) >= header_bytes:
        (triangles,) = _STL_COUNT.unpack_from(data, _STL_HEADER_BYTES)
        if triangles > 0 and len(data) == header_bytes + triangles * _STL_TRIANGLE_BYTES:
            return
    # Binary STL headers may also start with "solid", so the size test above comes first.
    if data.lstrip().startswith(b"solid"):
        raise DeviceRejected(f"{name!r} is an ASCII STL; MuJoCo reads only binary STL, export it as binary")
    raise DeviceRejected(f"{name!r} is not a binary STL (its size does not match its triangle count)")


def _check_obj(name: str, data: bytes, limits: DeviceLimits) -> None:
    if b"\0" in data or not re.search(rb"^\s*v\s", data, re.MULTILINE):
        raise DeviceRejected(f"{name!r} is not a Wavefront OBJ text file with vertices ('v' lines)")


def _check_msh(name: str, data: bytes, limits: DeviceLimits) -> None:
    if data.lstrip().startswith(_GMSH_SIGNATURE):
        return
    if len(data) >= _MSH_HEADER.size:
        vertices, normals, texcoords, faces = _MSH_HEADER.unpack_from(data)
        expected_bytes = (
            _MSH_HEADER.size
            + vertices * _MSH_VERTEX_BYTES
            + normals * _MSH_NORMAL_BYTES
            + texcoords * _MSH_TEXCOORD_BYTES
            + faces * _MSH_FACE_BYTES
        )
        if min(vertices, normals, texcoords, faces) >= 0 and len(data) == expected_bytes:
            return
    raise DeviceRejected(f"{name!r} is neither a MuJoCo .msh mesh (its size does not match its header) nor a Gmsh file")


#: Suffix -> check of a file's content; MJCF files are checked by parsing them.
_CONTENT_CHECKS: dict[str, Callable[[str, bytes, DeviceLimits], None]] = {
    ".stl": _check_stl,
    ".obj": _check_obj,
    ".msh": _check_msh,
    ".png": _check_png,
}


def _check_type(path: str) -> None:
    if file_suffix(path) not in ALLOWED_SUFFIXES:
        allowed = ", ".join(ALLOWED_SUFFIXES)
        raise DeviceRejected(f"{path!r} has a file type that is not accepted; allowed are {allowed}")


def _unzip(payload: bytes, limits: DeviceLimits) -> dict[str, bytes]:
    try:
        archive = zipfile.ZipFile(io.BytesIO(payload))
    except zipfile.BadZipFile:
        raise DeviceRejected("the upload is not a valid zip archive; zip the model folder again") from None
    with archive:
        members: list[tuple[str, zipfile.ZipInfo]] = []
        for info in archive.infolist():
            path = safe_relative_path(info.filename, "zip entry")
            if info.is_dir() or _ARCHIVER_JUNK.search(path):
                continue
            if stat.S_ISLNK(info.external_attr >> 16):
                raise DeviceRejected(f"zip entry {info.filename!r} is a symbolic link; put the file itself in the zip")
            if info.flag_bits & 0x1:
                raise DeviceRejected(f"zip entry {info.filename!r} is encrypted; zip it without a password")
            _check_type(path)
            members.append((path, info))
        if len(members) > limits.max_files:
            raise DeviceRejected(f"the zip holds {len(members)} files; the limit is {limits.max_files}")
        check_unique_base_names([path for path, _ in members])
        declared_bytes = sum(info.file_size for _, info in members)
        if declared_bytes > limits.max_unpacked_bytes:
            raise DeviceRejected(
                f"the zip unpacks to {describe_bytes(declared_bytes)}; the limit is "
                f"{describe_bytes(limits.max_unpacked_bytes)}, make meshes and textures smaller"
            )
        files: dict[str, bytes] = {}
        # Declared sizes are the archive's own claim (zip bombs lie), so the bytes read are counted too.
        budget_bytes = limits.max_unpacked_bytes
        try:
            for path, info in members:
                chunks = []
                with archive.open(info) as member:
                    while chunk := member.read(min(_READ_CHUNK_BYTES, budget_bytes + 1)):
                        budget_bytes -= len(chunk)
                        if budget_bytes < 0:
                            raise DeviceRejected(
                                f"the zip unpacks to more than {describe_bytes(limits.max_unpacked_bytes)}; "
                                "make meshes and textures smaller"
                            )
                        chunks.append(chunk)
                files[path] = b"".join(chunks)
        except (zipfile.BadZipFile, zlib.error, NotImplementedError, EOFError, OSError) as error:
            raise DeviceRejected(f"the zip archive could not be read ({error}); zip the model folder again") from None
    return files


def read_bundle(filename: str, payload: bytes, limits: DeviceLimits = DEFAULT_LIMITS) -> dict[str, bytes]:
    """The files of an upload (a single ``.xml`` or a ``.zip``) as relative POSIX path -> bytes.

    Every file is checked on its own: a safe relative path, a type in :data:`ALLOWED_SUFFIXES`,
    content that matches the type, and sizes within ``limits``. Folders and macOS archiver entries
    in a zip are skipped. The upload must hold exactly one top-level MJCF file.
    """
    if len(payload) > limits.max_upload_bytes:
        raise DeviceRejected(
            f"the upload is {describe_bytes(len(payload))}; the limit is {describe_bytes(limits.max_upload_bytes)}"
        )
    name = posixpath.basename(filename.replace("\\", "/"))
    if file_suffix(name) == ".zip":
        files = _unzip(payload, limits)
    elif file_suffix(name) == ".xml":
        files = {safe_relative_path(name, "file name"): payload}
    else:
        raise DeviceRejected(f"{name!r} is neither an MJCF .xml file nor a .zip; upload one of those")
    trees = {}
    for path, data in files.items():
        if file_suffix(path) == ".xml":
            trees[path] = parse_mjcf(path, data)
        else:
            _CONTENT_CHECKS[file_suffix(path)](path, data, limits)
    top_level_mjcf(trees)
    return files
