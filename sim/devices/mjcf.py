"""Validation of a designer's device upload: an MJCF file, or a zip of MJCF files, meshes and textures.

The checks run in three stages, cheapest first. :func:`read_bundle` unpacks the upload and checks
every file on its own (paths, types, sizes, magic bytes). :func:`check_mjcf` reads the MJCF files
without MuJoCo: no plugins, every file reference inside the upload, size caps that bound what the
compiler would allocate. :func:`compile_device` compiles the model with MuJoCo and summarises it;
:func:`validate_device` runs it in a child process with a memory limit and a timeout, because
MuJoCo can still crash or stall on a hostile model and the caller (the REST API) must survive that.

This module imports MuJoCo only inside :func:`compile_device`, so the API can import it.
``python -m sim.devices FILE [--preview PNG]`` validates a file, prints the summary as JSON and, if asked,
writes a preview image (:func:`render_preview`, drawn in the same child process as the compile).
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import pickle
import posixpath
import re
import resource
import signal
import stat
import struct
import subprocess
import sys
import tempfile
import zipfile
import zlib
from collections import defaultdict
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, ParseError

import defusedxml
import defusedxml.ElementTree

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
#: Element -> attributes that name a file MuJoCo reads.
FILE_ATTRIBUTES = {
    "include": ("file",),
    "model": ("file",),
    "mesh": ("file",),
    "hfield": ("file",),
    "skin": ("file",),
    "texture": ("file", "fileright", "fileleft", "fileup", "filedown", "filefront", "fileback"),
    "flexcomp": ("file",),
}
#: Element -> attributes that name a folder MuJoCo reads files from.
DIRECTORY_ATTRIBUTES = {"compiler": ("meshdir", "texturedir", "assetdir")}
#: Elements that pull in other MJCF files, which must be in the upload too.
_MJCF_REFERENCES = ("include", "model")
#: Elements rejected outright, with the reason.
FORBIDDEN_ELEMENTS = {
    "plugin": "plugins run native code on the server",
    "extension": "it declares plugins, and plugins run native code on the server",
    "instance": "it configures a plugin, and plugins run native code on the server",
}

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
# What MuJoCo accepts in <size memory>: "-1" (its default) or an unsigned integer with a binary suffix.
_SIZE_MEMORY = re.compile(r"^\s*(?:(-1)|(\d+)([KMGTPE]?))\s*$", re.IGNORECASE)
_SIZE_SUFFIX_BYTES = {"": 1, "K": KIB, "M": MIB, "G": GIB, "T": GIB * KIB, "P": GIB * MIB, "E": GIB * GIB}
# "http:", "C:" and the like: MuJoCo may hand such names to a resource provider or the file system.
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
_ABSOLUTE_PATH = re.compile(r"(?<![\w.])/(?:[^\s'\"/]+/)*([^\s'\"/]*)")


def _describe_bytes(size_bytes: int) -> str:
    if size_bytes < KIB:
        return f"{size_bytes} bytes"
    if size_bytes < MIB:
        return f"{size_bytes / KIB:.1f} KiB"
    if size_bytes < GIB:
        return f"{size_bytes / MIB:.1f} MiB"
    return f"{size_bytes / GIB:.1f} GiB"


def _safe_relative_path(raw: str, where: str) -> str:
    """``raw`` as a normalised relative POSIX path; rejects absolute paths, ``..``, URLs and control characters."""
    # Zips written on Windows may use backslashes as separators, so they get no chance to hide a "..".
    path = raw.replace("\\", "/")
    if any(ord(char) < 32 for char in path):
        raise DeviceRejected(f"{where} {raw!r} contains control characters; rename it")
    if path.startswith("/") or _SCHEME.match(path):
        raise DeviceRejected(f"{where} {raw!r} is an absolute path or URL; use a path relative to the model")
    parts = [part for part in path.split("/") if part not in ("", ".")]
    if ".." in parts:
        raise DeviceRejected(f"{where} {raw!r} goes up with '..'; keep every file inside the upload")
    return "/".join(parts)


def _suffix(path: str) -> str:
    return posixpath.splitext(path)[1].lower()


def _local_tag(element: Element) -> str:
    # Checked without namespace, so that a prefixed <x:plugin> cannot slip past as another name.
    return element.tag.rsplit("}", 1)[-1]


def _parse_xml(name: str, data: bytes) -> Element:
    """The root of an MJCF file, parsed without DTDs or entities (they allow entity bombs and file reads)."""
    try:
        data.decode("utf-8")
        root = defusedxml.ElementTree.fromstring(data, forbid_dtd=True)
    except UnicodeDecodeError:
        raise DeviceRejected(f"{name!r} is not UTF-8 text; save it as UTF-8") from None
    except defusedxml.DefusedXmlException:
        raise DeviceRejected(f"{name!r} declares a DOCTYPE or entities, which are not allowed; remove them") from None
    except ParseError as error:
        raise DeviceRejected(f"{name!r} is not well-formed XML ({error}); fix the XML syntax") from None
    if _local_tag(root) != "mujoco":
        raise DeviceRejected(f"{name!r} is not an MJCF file: its root element is <{root.tag}>, not <mujoco>")
    return root


def _check_png(name: str, data: bytes, limits: DeviceLimits) -> None:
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
    if _suffix(path) not in ALLOWED_SUFFIXES:
        allowed = ", ".join(ALLOWED_SUFFIXES)
        raise DeviceRejected(f"{path!r} has a file type that is not accepted; allowed are {allowed}")


def _check_unique_base_names(paths: list[str]) -> None:
    by_base_name: defaultdict[str, list[str]] = defaultdict(list)
    for path in paths:
        by_base_name[posixpath.basename(path)].append(path)
    collisions = [sorted(group) for group in by_base_name.values() if len(group) > 1]
    if collisions:
        listed = "; ".join(" and ".join(repr(path) for path in group) for group in collisions)
        raise DeviceRejected(
            f"files share a name in different folders ({listed}); MuJoCo finds assets by file name alone, rename them"
        )


def _unzip(payload: bytes, limits: DeviceLimits) -> dict[str, bytes]:
    try:
        archive = zipfile.ZipFile(io.BytesIO(payload))
    except zipfile.BadZipFile:
        raise DeviceRejected("the upload is not a valid zip archive; zip the model folder again") from None
    with archive:
        members: list[tuple[str, zipfile.ZipInfo]] = []
        for info in archive.infolist():
            path = _safe_relative_path(info.filename, "zip entry")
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
        _check_unique_base_names([path for path, _ in members])
        declared_bytes = sum(info.file_size for _, info in members)
        if declared_bytes > limits.max_unpacked_bytes:
            raise DeviceRejected(
                f"the zip unpacks to {_describe_bytes(declared_bytes)}; the limit is "
                f"{_describe_bytes(limits.max_unpacked_bytes)}, make meshes and textures smaller"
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
                                f"the zip unpacks to more than {_describe_bytes(limits.max_unpacked_bytes)}; "
                                "make meshes and textures smaller"
                            )
                        chunks.append(chunk)
                files[path] = b"".join(chunks)
        except (zipfile.BadZipFile, zlib.error, NotImplementedError, EOFError, OSError) as error:
            raise DeviceRejected(f"the zip archive could not be read ({error}); zip the model folder again") from None
    return files


def _file_base_name(element: Element) -> str:
    return posixpath.basename(element.get("file", "").replace("\\", "/"))


def _mjcf_references(root: Element) -> list[str]:
    """Base names of the MJCF files that ``root`` includes or loads as model assets."""
    return [_file_base_name(element) for element in root.iter() if _local_tag(element) in _MJCF_REFERENCES]


def _top_level_mjcf(trees: dict[str, Element]) -> str:
    """The one MJCF file that no other MJCF file includes or loads."""
    if not trees:
        raise DeviceRejected("the upload contains no MJCF (.xml) file")
    referenced = {
        reference
        for name, root in trees.items()
        for reference in _mjcf_references(root)
        if reference != posixpath.basename(name)
    }
    top_level = sorted(name for name in trees if posixpath.basename(name) not in referenced)
    if not top_level:
        raise DeviceRejected("every MJCF file is included by another one; remove the include cycle")
    if len(top_level) > 1:
        listed = ", ".join(repr(name) for name in top_level)
        raise DeviceRejected(
            f"the upload has {len(top_level)} top-level MJCF files ({listed}); upload one model, "
            "with other .xml files only as fragments that it includes"
        )
    return top_level[0]


def read_bundle(filename: str, payload: bytes, limits: DeviceLimits = DEFAULT_LIMITS) -> dict[str, bytes]:
    """The files of an upload (a single ``.xml`` or a ``.zip``) as relative POSIX path -> bytes.

    Every file is checked on its own: a safe relative path, a type in :data:`ALLOWED_SUFFIXES`,
    content that matches the type, and sizes within ``limits``. Folders and macOS archiver entries
    in a zip are skipped. The upload must hold exactly one top-level MJCF file.
    """
    if len(payload) > limits.max_upload_bytes:
        raise DeviceRejected(
            f"the upload is {_describe_bytes(len(payload))}; the limit is {_describe_bytes(limits.max_upload_bytes)}"
        )
    name = posixpath.basename(filename.replace("\\", "/"))
    if _suffix(name) == ".zip":
        files = _unzip(payload, limits)
    elif _suffix(name) == ".xml":
        files = {_safe_relative_path(name, "file name"): payload}
    else:
        raise DeviceRejected(f"{name!r} is neither an MJCF .xml file nor a .zip; upload one of those")
    trees = {}
    for path, data in files.items():
        if _suffix(path) == ".xml":
            trees[path] = _parse_xml(path, data)
        else:
            _CONTENT_CHECKS[_suffix(path)](path, data, limits)
    _top_level_mjcf(trees)
    return files


def _int_attribute(element: Element, attribute: str, name: str) -> int | None:
    value = element.get(attribute)
    if value is None:
        return None
    try:
        return int(value)
    except ValueError:
        raise DeviceRejected(
            f"{name!r}: <{_local_tag(element)} {attribute}={value!r}> is not an integer; write a whole number"
        ) from None


def _size_memory_bytes(value: str, name: str) -> int | None:
    """The bytes that ``<size memory=value>`` asks for; None for MuJoCo's default ("-1")."""
    match = _SIZE_MEMORY.match(value)
    if match is None:
        raise DeviceRejected(
            f"{name!r}: <size memory={value!r}> is not a size; write an integer with an optional K, M or G suffix"
        )
    default, digits, suffix = match.groups()
    return None if default else int(digits) * _SIZE_SUFFIX_BYTES[suffix.upper()]


def _check_element(element: Element, name: str, base_names: set[str], limits: DeviceLimits) -> None:
    """One element's file references, forbidden tags and size caps."""
    tag = _local_tag(element)
    if tag in FORBIDDEN_ELEMENTS:
        raise DeviceRejected(
            f"{name!r} has a <{tag}> element, which is not allowed ({FORBIDDEN_ELEMENTS[tag]}); remove it"
        )
    for attribute in FILE_ATTRIBUTES.get(tag, ()):
        reference = element.get(attribute)
        if reference is None:
            continue
        where = f"{name!r}: <{tag} {attribute}>"
        path = _safe_relative_path(reference, where)
        if posixpath.basename(path) not in base_names:
            raise DeviceRejected(f"{where} refers to {reference!r}, which is not in the upload; add it or fix the name")
    for attribute in DIRECTORY_ATTRIBUTES.get(tag, ()):
        if (directory := element.get(attribute)) is not None:
            _safe_relative_path(directory, f"{name!r}: <{tag} {attribute}>")
    if tag == "size":
        memory_bytes = _size_memory_bytes(element.get("memory", "-1"), name)
        if memory_bytes is not None and memory_bytes > limits.max_size_memory_bytes:
            raise DeviceRejected(
                f"{name!r}: <size memory> asks for {_describe_bytes(memory_bytes)}; the limit is "
                f"{_describe_bytes(limits.max_size_memory_bytes)}, lower it"
            )
        nuserdata = _int_attribute(element, "nuserdata", name)
        if nuserdata is not None and nuserdata > limits.max_nuserdata:
            raise DeviceRejected(
                f"{name!r}: <size nuserdata={nuserdata}> is over the limit of {limits.max_nuserdata:,}; lower it"
            )
    if tag == "texture":
        pixels = (_int_attribute(element, "width", name) or 0) * (_int_attribute(element, "height", name) or 0)
        if pixels > limits.max_texture_pixels:
            raise DeviceRejected(
                f"{name!r}: a <texture> of width*height {pixels:,} is over the limit of "
                f"{limits.max_texture_pixels:,} pixels; make it smaller"
            )
    if tag == "hfield":
        samples = (_int_attribute(element, "nrow", name) or 0) * (_int_attribute(element, "ncol", name) or 0)
        if samples > limits.max_hfield_samples:
            raise DeviceRejected(
                f"{name!r}: an <hfield> of nrow*ncol {samples:,} is over the limit of "
                f"{limits.max_hfield_samples:,} samples; make it smaller"
            )


def _mjcf_dependency_order(trees: dict[str, Element]) -> list[str]:
    """The MJCF files, each after every file it includes or loads; rejects self-references and cycles."""
    by_base_name = {posixpath.basename(name): name for name in trees}
    edges: dict[str, list[str]] = {}
    for name, root in trees.items():
        for element in root.iter():
            if _local_tag(element) == "model" and _file_base_name(element) == posixpath.basename(name):
                raise DeviceRejected(
                    f"{name!r} loads itself as a model asset (<model file>), which crashes MuJoCo; remove that asset"
                )
        edges[name] = [by_base_name[reference] for reference in _mjcf_references(root) if reference in by_base_name]
    # Iterative depth-first search, so that deep include chains cannot exhaust Python's recursion limit.
    order: list[str] = []
    done: set[str] = set()
    for start in trees:
        if start in done:
            continue
        path = [start]
        pending = [iter(edges[start])]
        while pending:
            successor = next(pending[-1], None)
            if successor is None:
                done.add(path[-1])
                order.append(path.pop())
                pending.pop()
            elif successor in path:
                cycle = " -> ".join(repr(name) for name in [*path[path.index(successor) :], successor])
                raise DeviceRejected(f"MJCF files include each other in a cycle ({cycle}); break the cycle")
            elif successor not in done:
                path.append(successor)
                pending.append(iter(edges[successor]))
    return order


def _check_replicate_copies(trees: dict[str, Element], order: list[str], limits: DeviceLimits) -> None:
    """Rejects nested ``<replicate>`` whose counts multiply past the cap, following includes and attached models."""
    by_base_name = {posixpath.basename(name): name for name in trees}
    model_files = {
        element.get("name", ""): _file_base_name(element)
        for root in trees.values()
        for element in root.iter()
        if _local_tag(element) == "model"
    }
    # Files come dependencies first, so each file's most-replicated element is known before anyone pulls it in.
    copies_in: dict[str, int] = {}
    for name in order:
        most_copies = 1
        stack = [(trees[name], 1)]
        while stack:
            element, copies = stack.pop()
            tag = _local_tag(element)
            if tag == "replicate":
                count = _int_attribute(element, "count", name)
                copies *= max(count or 1, 1)
            if tag == "include":
                pulled_in = by_base_name.get(_file_base_name(element))
            elif tag == "attach":
                pulled_in = by_base_name.get(model_files.get(element.get("model", ""), ""))
            else:
                pulled_in = None
            if pulled_in is not None:
                # A model declared in a file that this one does not depend on is not counted yet; MuJoCo rejects most.
                copies *= copies_in.get(pulled_in, 1)
            most_copies = max(most_copies, copies)
            stack.extend((child, copies) for child in element)
        copies_in[name] = most_copies
        if most_copies > limits.max_replicate_copies:
            raise DeviceRejected(
                f"{name!r}: nested <replicate> elements make {most_copies:,} copies; the limit is "
                f"{limits.max_replicate_copies:,}, lower the counts"
            )


def check_mjcf(files: dict[str, bytes], limits: DeviceLimits = DEFAULT_LIMITS) -> str:
    """Checks the MJCF files of a bundle without MuJoCo and returns the path of the top-level one.

    Rejects DOCTYPEs and entities, plugin elements, file and folder references that are absolute,
    go up with ``..`` or name a file not in the bundle (MuJoCo would read it from the server's disk),
    models that load themselves, include cycles, and sizes over ``limits``. References are matched
    by base name, as MuJoCo's asset dict does.
    """
    _check_unique_base_names(list(files))
    trees = {name: _parse_xml(name, data) for name, data in files.items() if _suffix(name) == ".xml"}
    base_names = {posixpath.basename(name) for name in files}
    for name, root in trees.items():
        for element in root.iter():
            _check_element(element, name, base_names, limits)
    order = _mjcf_dependency_order(trees)
    main = _top_level_mjcf(trees)
    _check_replicate_copies(trees, order, limits)
    return main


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


@dataclass(frozen=True)
class DeviceSummary:
    """What a compiled device contains, for the designer to check against their intent."""

    bodies: int
    """Bodies, the world body not counted."""
    geoms: int
    """Geoms, planes included."""
    sites: tuple[str, ...]
    """Names of the named sites, in model order."""
    joints: int
    """Joints of any type."""
    meshes: int
    """Mesh assets."""
    bbox_min_m: tuple[float, float, float]
    """Lower corner of the world-axis box around the AABBs of all non-plane geoms at qpos0.

    MuJoCo keeps a mesh geom's AABB in the mesh's inertial frame, so for meshes the box can be
    somewhat larger than the mesh itself.
    """
    bbox_max_m: tuple[float, float, float]
    """Upper corner of that box."""

    def to_dict(self) -> dict[str, Any]:
        summary = asdict(self)
        return {key: list(value) if isinstance(value, tuple) else value for key, value in summary.items()}

    @classmethod
    def from_dict(cls, summary: dict[str, Any]) -> DeviceSummary:
        return cls(
            bodies=summary["bodies"],
            geoms=summary["geoms"],
            sites=tuple(summary["sites"]),
            joints=summary["joints"],
            meshes=summary["meshes"],
            bbox_min_m=tuple(summary["bbox_min_m"]),
            bbox_max_m=tuple(summary["bbox_max_m"]),
        )


def _one_line_without_paths(message: str) -> str:
    """MuJoCo's message on one line, with absolute paths cut to their base name (they would show server folders)."""
    lines = [line.strip() for line in message.splitlines() if line.strip()]
    return _ABSOLUTE_PATH.sub(r"\1", "; ".join(lines))


def _compiled(files: dict[str, bytes], main: str) -> tuple[Any, Any, DeviceSummary]:
    """The bundle's model and data at qpos0, and its summary."""
    # Imported here so that importing this module (as the REST API does) never loads MuJoCo.
    import mujoco
    import numpy as np

    assets = {posixpath.basename(name): data for name, data in files.items()}
    try:
        model = mujoco.MjModel.from_xml_string(files[main].decode("utf-8"), assets=assets)
    except ValueError as error:
        raise DeviceRejected(f"the model does not compile: {_one_line_without_paths(str(error))}") from None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # Planes are infinite for MuJoCo (their AABB is 1e10 wide), so they would swamp the box.
    finite = model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE
    if not finite.any():
        raise DeviceRejected("the model has no geoms other than planes; give the device at least one body with a geom")
    rotations = data.geom_xmat[finite].reshape(-1, 3, 3)
    centers = data.geom_xpos[finite] + np.einsum("gij,gj->gi", rotations, model.geom_aabb[finite, :3])
    half_extents = np.einsum("gij,gj->gi", np.abs(rotations), model.geom_aabb[finite, 3:])
    low, high = (centers - half_extents).min(axis=0), (centers + half_extents).max(axis=0)
    summary = DeviceSummary(
        bodies=model.nbody - 1,
        geoms=model.ngeom,
        sites=tuple(name for name in (model.site(i).name for i in range(model.nsite)) if name),
        joints=model.njnt,
        meshes=model.nmesh,
        bbox_min_m=(float(low[0]), float(low[1]), float(low[2])),
        bbox_max_m=(float(high[0]), float(high[1]), float(high[2])),
    )
    return model, data, summary


def compile_device(files: dict[str, bytes], main: str) -> DeviceSummary:
    """Compiles the bundle's top-level MJCF ``main`` with MuJoCo and summarises the model.

    Run only on bundles that passed :func:`check_mjcf`, and in a child process (:func:`compile_in_child`):
    MuJoCo reads files missing from the asset dict from disk, and can crash on hostile models.
    """
    return _compiled(files, main)[2]


def load_device_spec(path: Path) -> Any:
    """A stored upload (an MJCF ``.xml`` or a ``.zip`` bundle, told apart by the file's suffix) as an
    ``mujoco.MjSpec`` whose meshes and textures come from the bundle alone.

    The bundle is checked again as at upload (:func:`read_bundle`, :func:`check_mjcf`), so a file that
    was changed on disk cannot make MuJoCo read outside it.
    """
    import mujoco

    files = read_bundle(path.name, path.read_bytes())
    main = check_mjcf(files)
    assets = {posixpath.basename(name): data for name, data in files.items()}
    try:
        spec = mujoco.MjSpec.from_string(files[main].decode("utf-8"), assets=assets)
        # Compiling once checks the bundle and loads its assets into the spec before it is attached elsewhere.
        spec.compile()
    except ValueError as error:
        raise DeviceRejected(f"the model does not compile: {_one_line_without_paths(str(error))}") from None
    return spec


def encode_png(rgb: Any) -> bytes:
    """An (H, W, 3) uint8 image as PNG bytes (8-bit RGB, no filtering), without an imaging library."""
    height, width, _ = rgb.shape
    raw = b"".join(b"\0" + rgb[row].tobytes() for row in range(height))

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return _PNG_SIGNATURE + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def png_size(png: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's header, or None when ``png`` is not a PNG."""
    if not png.startswith(_PNG_SIGNATURE) or len(png) < _PNG_IHDR.size:
        return None
    chunk_type, width, height = _PNG_IHDR.unpack_from(png)
    return (width, height) if chunk_type == b"IHDR" else None


def _render(model: Any, data: Any, summary: DeviceSummary, width: int, height: int) -> bytes:
    import mujoco
    import numpy as np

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


def render_preview(files: dict[str, bytes], main: str, width: int = 480, height: int = 360) -> bytes:
    """A PNG of the compiled device at qpos0, seen by a free camera that frames its bounding box.

    Compiles with MuJoCo, so the same caveats as :func:`compile_device` hold; raises
    `sim.rendering.RenderingUnavailable` when no headless OpenGL works here.
    """
    model, data, summary = _compiled(files, main)
    return _render(model, data, summary, width, height)


def _compile_child(memory_bytes: int) -> None:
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
        model, data, summary = _compiled(files, main_file)
        result: dict[str, Any] = {"summary": summary.to_dict()}
        if preview_size is not None:
            try:
                preview = _render(model, data, summary, *preview_size)
                result["preview_png"] = base64.b64encode(preview).decode("ascii")
            except MemoryError:
                raise
            except Exception as error:  # the preview is optional: without OpenGL the device is still usable
                result["preview_error"] = _one_line_without_paths(str(error))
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
        f"{failed} MuJoCo ran out of memory (limit {_describe_bytes(limits.compile_memory_bytes)}); "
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.devices", description="validate a device upload")
    parser.add_argument("file", nargs="?", help="an MJCF .xml file or a .zip of the model folder")
    parser.add_argument("--preview", type=Path, metavar="PNG", help="also write a preview image of the device here")
    # Internal: the child process of compile_in_child.
    parser.add_argument("--compile-child", type=int, metavar="MEMORY_BYTES", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.compile_child is not None:
        _compile_child(args.compile_child)
        return 0
    if args.file is None:
        parser.error("the following arguments are required: file")
    path = Path(args.file)
    try:
        summary, preview = validate_with_preview(
            path.name, path.read_bytes(), preview_size_px=PREVIEW_SIZE_PX if args.preview else None
        )
        if args.preview is not None and preview is not None:
            args.preview.write_bytes(preview)
    except OSError as error:
        print(f"simuser: error: cannot read {args.file!r}: {error.strerror}", file=sys.stderr)
        return 1
    except DeviceRejected as error:
        print(f"simuser: error: {error}", file=sys.stderr)
        return 1
    print(json.dumps(summary.to_dict(), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
