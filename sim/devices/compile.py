"""Compiling a checked bundle with MuJoCo: its summary, and its ``MjSpec`` for scenes.

MuJoCo is imported inside the functions only, so that importing the package never loads it.
"""

from __future__ import annotations

import copy
import posixpath
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from sim.devices.bundle import read_bundle
from sim.devices.elements import Element, find_elements
from sim.devices.limits import UNSTABLE_DEVICE_ADVICE, DeviceRejected
from sim.devices.mjcf import check_mjcf

# An absolute path in MuJoCo's messages; the group is its base name.
_ABSOLUTE_PATH = re.compile(r"(?<![\w.])/(?:[^\s'\"/]+/)*([^\s'\"/]*)")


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
    elements: tuple[Element, ...] = ()
    """Its interactive elements (buttons, switches, knobs, sliders, sticks, displays; :mod:`.elements`)."""
    site_radii_m: tuple[float, ...] = ()
    """Each named site's radius (its first size), in the order of :attr:`sites`: a target site's radius."""

    def to_dict(self) -> dict[str, Any]:
        summary = asdict(self)
        summary["elements"] = [element.to_dict() for element in self.elements]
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
            # Devices uploaded before elements were found have none listed.
            elements=tuple(Element.from_dict(element) for element in summary.get("elements", ())),
            # Nor radii before they were listed.
            site_radii_m=tuple(summary.get("site_radii_m", ())),
        )


def one_line_without_paths(message: str) -> str:
    """MuJoCo's message on one line, with absolute paths cut to their base name (they would show server folders)."""
    lines = [line.strip() for line in message.splitlines() if line.strip()]
    return _ABSOLUTE_PATH.sub(r"\1", "; ".join(lines))


def compile_model(files: dict[str, bytes], main: str) -> tuple[Any, Any, DeviceSummary]:
    """The bundle's model and data at qpos0, and its summary."""
    # Imported here so that importing this module (as the REST API does) never loads MuJoCo.
    import mujoco
    import numpy as np

    assets = {posixpath.basename(name): data for name, data in files.items()}
    try:
        model = mujoco.MjModel.from_xml_string(files[main].decode("utf-8"), assets=assets)
    except ValueError as error:
        raise DeviceRejected(f"the model does not compile: {one_line_without_paths(str(error))}") from None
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
    named_sites = [i for i in range(model.nsite) if model.site(i).name]
    summary = DeviceSummary(
        bodies=model.nbody - 1,
        geoms=model.ngeom,
        sites=tuple(model.site(i).name for i in named_sites),
        joints=model.njnt,
        meshes=model.nmesh,
        bbox_min_m=(float(low[0]), float(low[1]), float(low[2])),
        bbox_max_m=(float(high[0]), float(high[1]), float(high[2])),
        elements=find_elements(model),
        site_radii_m=tuple(float(model.site_size[i, 0]) for i in named_sites),
    )
    from sim.body import BodyConfig

    check_stability(model, BodyConfig().timestep_s)
    return model, data, summary


#: How long a device is simulated on its own at upload, at the arm's physics step, to find one that is unstable.
STABILITY_CHECK_S = 0.5


def check_stability(model: Any, timestep_s: float, duration_s: float = STABILITY_CHECK_S) -> None:
    """`DeviceRejected` when the device alone, released at qpos0 under gravity and stepped at ``timestep_s`` (the
    scene's), makes MuJoCo reset the simulation (a NaN, infinite or huge acceleration): the arm could do
    nothing on it, and an evaluation would only report the failure hours later."""
    import mujoco

    if model.nv == 0:
        return
    model = copy.copy(model)
    model.opt.timestep = timestep_s
    data = mujoco.MjData(model)
    badqacc = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
    for _ in range(max(1, round(duration_s / timestep_s))):
        mujoco.mj_step(model, data)
        if badqacc.number:
            dof = int(badqacc.lastinfo)
            joint = model.joint(int(model.dof_jntid[dof])).name if 0 <= dof < model.nv else ""
            where = f" at joint {joint!r}" if joint else ""
            raise DeviceRejected(
                f"the device makes the simulation unstable on its own within {data.time:.3g} s (NaN, infinite or "
                f"huge acceleration{where}); {UNSTABLE_DEVICE_ADVICE}"
            )


def compile_device(files: dict[str, bytes], main: str) -> DeviceSummary:
    """Compiles the bundle's top-level MJCF ``main`` with MuJoCo and summarises the model.

    Run only on bundles that passed :func:`check_mjcf`, and in a child process (:func:`compile_in_child`):
    MuJoCo reads files missing from the asset dict from disk, and can crash on hostile models.
    """
    return compile_model(files, main)[2]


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
        raise DeviceRejected(f"the model does not compile: {one_line_without_paths(str(error))}") from None
    return spec
