"""The checks of an upload's MJCF files that need no MuJoCo: no DTDs or plugins, every file reference inside
the upload, no include cycles, and caps on what the compiler would allocate."""

from __future__ import annotations

import posixpath
import re
from xml.etree.ElementTree import Element, ParseError

import defusedxml
import defusedxml.ElementTree

from sim.devices.limits import DEFAULT_LIMITS, GIB, KIB, MIB, DeviceLimits, DeviceRejected, describe_bytes
from sim.devices.paths import check_unique_base_names, file_suffix, safe_relative_path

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

# What MuJoCo accepts in <size memory>: "-1" (its default) or an unsigned integer with a binary suffix.
_SIZE_MEMORY = re.compile(r"^\s*(?:(-1)|(\d+)([KMGTPE]?))\s*$", re.IGNORECASE)
_SIZE_SUFFIX_BYTES = {"": 1, "K": KIB, "M": MIB, "G": GIB, "T": GIB * KIB, "P": GIB * MIB, "E": GIB * GIB}


def _local_tag(element: Element) -> str:
    # Checked without namespace, so that a prefixed <x:plugin> cannot slip past as another name.
    return element.tag.rsplit("}", 1)[-1]


def parse_mjcf(name: str, data: bytes) -> Element:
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


def _file_base_name(element: Element) -> str:
    return posixpath.basename(element.get("file", "").replace("\\", "/"))


def _mjcf_references(root: Element) -> list[str]:
    """Base names of the MJCF files that ``root`` includes or loads as model assets."""
    return [_file_base_name(element) for element in root.iter() if _local_tag(element) in _MJCF_REFERENCES]


def top_level_mjcf(trees: dict[str, Element]) -> str:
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
        path = safe_relative_path(reference, where)
        if posixpath.basename(path) not in base_names:
            raise DeviceRejected(f"{where} refers to {reference!r}, which is not in the upload; add it or fix the name")
    for attribute in DIRECTORY_ATTRIBUTES.get(tag, ()):
        if (directory := element.get(attribute)) is not None:
            safe_relative_path(directory, f"{name!r}: <{tag} {attribute}>")
    if tag == "size":
        memory_bytes = _size_memory_bytes(element.get("memory", "-1"), name)
        if memory_bytes is not None and memory_bytes > limits.max_size_memory_bytes:
            raise DeviceRejected(
                f"{name!r}: <size memory> asks for {describe_bytes(memory_bytes)}; the limit is "
                f"{describe_bytes(limits.max_size_memory_bytes)}, lower it"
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
    check_unique_base_names(list(files))
    trees = {name: parse_mjcf(name, data) for name, data in files.items() if file_suffix(name) == ".xml"}
    base_names = {posixpath.basename(name) for name in files}
    for name, root in trees.items():
        for element in root.iter():
            _check_element(element, name, base_names, limits)
    order = _mjcf_dependency_order(trees)
    main = top_level_mjcf(trees)
    _check_replicate_copies(trees, order, limits)
    return main
