"""The interactive elements of an uploaded device, found by the names of its joints and geoms.

The convention (``docs/devices.md`` shows it with MJCF): an element's name starts with its kind.

==============  =====================================  =================================================
name starts     what it is                             it needs
==============  =====================================  =================================================
``button``      a slide joint: a push button           a ``range`` (rest at the lower end, fully pressed at
                                                       the upper) and a return spring (``stiffness`` > 0)
``switch``      a hinge joint: a toggle switch         a ``range``; its two ends are off and on
``knob``        a hinge joint: a rotary knob           a ``range``
``slider``      a slide joint: a slider                a ``range``; its position is the value
``stick``       a ball joint, or two hinge joints      a ``range`` (the ball's largest tilt, each hinge's
                named ``stick<name>_x`` / ``_y``        range); the tilt is the value
``display``     a geom a task colours (a screen)       nothing
==============  =====================================  =================================================

The body a joint moves is the element's part the hand operates: its geoms are the collision geoms of a
button's cap, a knob's grip or a stick's handle. A joint or geom whose name starts with none of these is
scenery. :func:`find_elements` reads them from a compiled model and rejects a malformed one with
:class:`DeviceRejected` naming the element and what it lacks; the upload's summary lists them
(:meth:`Element.to_dict`).

MuJoCo is imported inside the functions only, so that importing the package never loads it.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass
from typing import Any, Literal

from sim.devices.limits import DeviceRejected

ElementKind = Literal["button", "switch", "knob", "slider", "stick", "display"]
#: Kinds in the order the summary lists them.
KINDS: tuple[ElementKind, ...] = ("button", "switch", "knob", "slider", "stick", "display")
_STICK_AXIS = re.compile(r"^(stick.*)_([xy])$")
#: What each joint kind is, for the messages.
_WHAT = {
    "button": "a push button (a slide joint)",
    "switch": "a toggle switch (a hinge joint)",
    "knob": "a rotary knob (a hinge joint)",
    "slider": "a slider (a slide joint)",
    "stick": "a thumb stick (a ball joint, or hinge joints named stick<name>_x and stick<name>_y)",
}


@dataclass(frozen=True)
class Element:
    """One interactive element as the device's own model names it (no scene prefix)."""

    name: str
    kind: ElementKind
    joints: tuple[str, ...] = ()
    """Its joints: one, or a stick's x and y hinges; none for a display."""
    range: tuple[float, float] = (0.0, 0.0)
    """The joint's range (m for slide joints, rad for hinges and a ball's largest tilt); a stick of two hinges
    gives its x hinge's."""
    stiffness: float = 0.0
    """The joint's spring (N/m or N·m/rad)."""

    def to_dict(self) -> dict[str, Any]:
        described = asdict(self)
        described["joints"] = list(self.joints)
        described["range"] = list(self.range)
        return described

    @classmethod
    def from_dict(cls, described: dict[str, Any]) -> Element:
        return cls(
            name=described["name"],
            kind=described["kind"],
            joints=tuple(described.get("joints", ())),
            range=(float(described["range"][0]), float(described["range"][1])),
            stiffness=float(described.get("stiffness", 0.0)),
        )


def kind_of(name: str) -> ElementKind | None:
    """The element kind a joint or geom named ``name`` is, or None for scenery."""
    return next((kind for kind in KINDS if name.startswith(kind)), None)


def _range(model: Any, joint: int, name: str, what: str) -> tuple[float, float]:
    low, high = (float(v) for v in model.jnt_range[joint])
    if not model.jnt_limited[joint] or high <= low:
        example = 'range="0 0.01"' if what.startswith("a push button") else 'range="-45 45"'
        raise DeviceRejected(
            f'element {name!r} is {what} without a range; give its joint a range ({example}, limited="true" '
            "where autolimits is off)"
        )
    return low, high


def find_elements(model: Any, prefix: str = "") -> tuple[Element, ...]:
    """The device's elements in ``model`` (a compiled device, or a scene holding it under ``prefix``).

    Raises :class:`DeviceRejected` for an element of the wrong joint type, without a range, or a button
    without a spring.
    """
    import mujoco

    slide, hinge, ball = (int(t) for t in (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE,
                                           mujoco.mjtJoint.mjJNT_BALL))  # fmt: skip
    wanted = {"button": (slide,), "switch": (hinge,), "knob": (hinge,), "slider": (slide,), "stick": (ball, hinge)}
    type_names = {slide: "a slide joint", hinge: "a hinge joint", ball: "a ball joint",
                  int(mujoco.mjtJoint.mjJNT_FREE): "a free joint"}  # fmt: skip
    elements: list[Element] = []
    stick_axes: dict[str, dict[str, int]] = {}
    for joint in range(model.njnt):
        full = model.joint(joint).name
        if not full.startswith(prefix):
            continue
        name = full[len(prefix) :]
        kind = kind_of(name)
        if kind is None or kind == "display":
            continue
        joint_type = int(model.jnt_type[joint])
        if joint_type not in wanted[kind]:
            raise DeviceRejected(
                f"element {name!r} is {type_names.get(joint_type, 'a joint')}, but a name starting with {kind!r} "
                f"makes it {_WHAT[kind]}; change the joint's type or rename it"
            )
        if kind == "stick" and joint_type == hinge:
            axis = _STICK_AXIS.match(name)
            if axis is None:
                raise DeviceRejected(
                    f"element {name!r} is a hinge joint named stick*, but a stick of hinges names them "
                    f"stick<name>_x and stick<name>_y; rename it"
                )
            stick_axes.setdefault(axis.group(1), {})[axis.group(2)] = joint
            continue
        low, high = _range(model, joint, name, _WHAT[kind])
        stiffness = float(model.jnt_stiffness[joint])
        if kind == "button" and stiffness <= 0:
            raise DeviceRejected(
                f"element {name!r} is a push button without a return spring; give its joint a stiffness "
                '(for example stiffness="150", 1.5 N at 1 cm of travel)'
            )
        elements.append(Element(name, kind, (name,), (low, high), stiffness))
    for stick, axes in stick_axes.items():
        missing = [f"{stick}_{axis}" for axis in ("x", "y") if axis not in axes]
        if missing:
            raise DeviceRejected(
                f"element {stick!r} is a thumb stick of hinges without {missing[0]!r}; a stick of hinges has "
                f"two, {stick}_x and {stick}_y"
            )
        ranges = [_range(model, axes[axis], f"{stick}_{axis}", _WHAT["stick"]) for axis in ("x", "y")]
        stiffness = float(model.jnt_stiffness[axes["x"]])
        elements.append(Element(stick, "stick", (f"{stick}_x", f"{stick}_y"), ranges[0], stiffness))
    for geom in range(model.ngeom):
        full = model.geom(geom).name
        if full.startswith(prefix) and kind_of(full[len(prefix) :]) == "display":
            elements.append(Element(full[len(prefix) :], "display"))
    return tuple(sorted(elements, key=lambda element: (KINDS.index(element.kind), element.name)))
