"""Devices written as MJCF for the tests (not from ``sim/assets``): a panel of spring buttons under a colour display,
a keypad, a slider, a thumb stick and a plate of pointing targets. Each faces the user (-x); a button is pushed
along +x."""

from __future__ import annotations

from collections.abc import Sequence

BUTTON_COLOURS = ("0.9 0.1 0.1 1", "0.1 0.8 0.1 1", "0.1 0.2 0.9 1", "0.9 0.85 0.1 1")


def _button(name: str, y: float, z: float, radius_m: float, rgba: str, joint_extra: str = "") -> str:
    return f"""
    <body name="{name}_body" pos="0 {y} {z}">
      <joint name="{name}" type="slide" axis="1 0 0" range="0 0.01" stiffness="150" damping="1" {joint_extra}/>
      <geom name="{name}_cap" type="cylinder" size="{radius_m} 0.008" pos="-0.02 0 0" euler="0 90 0" rgba="{rgba}"
            mass="0.01"/>
    </body>"""


def _board(half_width_m: float, half_height_m: float, centre_z_m: float) -> str:
    return (
        f'<geom name="board" type="box" size="0.01 {half_width_m} {half_height_m}" pos="0.01 0 {centre_z_m}" '
        'rgba="0.5 0.5 0.55 1"/>'
    )


def button_panel(
    positions: Sequence[tuple[float, float]] = ((0.09, 0.05), (-0.09, 0.05), (0.09, -0.07), (-0.09, -0.07)),
    radius_m: float = 0.025,
    display_up_m: float = 0.18,
) -> str:
    """Four spring buttons at (left, up) ``positions`` (a 2×2 grid by default), in red, green, blue and yellow,
    and a display above them."""
    buttons = "".join(
        _button(f"button_{index}", y, z, radius_m, BUTTON_COLOURS[index]) for index, (y, z) in enumerate(positions)
    )
    return f"""<mujoco model="test panel">
  <worldbody>
    {_board(0.2, 0.2, 0.05)}
    <geom name="display_stimulus" type="box" size="0.002 0.07 0.04" pos="-0.002 0 {display_up_m}"
          rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"/>{buttons}
  </worldbody>
</mujoco>
"""


def keypad(key_radius_m: float = 0.015, spacing_m: float = 0.05) -> str:
    """A 12-key phone keypad (1 2 3 / 4 5 6 / 7 8 9 / * 0 #), keys ``button_<label>``, rows from the top."""
    labels = ("1", "2", "3", "4", "5", "6", "7", "8", "9", "star", "0", "hash")
    keys = "".join(
        _button(f"button_{label}", (1 - index % 3) * spacing_m, (1.5 - index // 3) * spacing_m, key_radius_m,
                "0.85 0.85 0.85 1")
        for index, label in enumerate(labels)
    )  # fmt: skip
    return f"""<mujoco model="test keypad">
  <worldbody>
    {_board(2 * spacing_m, 2.5 * spacing_m, 0)}{keys}
  </worldbody>
</mujoco>
"""


def slider_panel(travel_m: float = 0.1) -> str:
    """A slider moving left to right (along -y) over ``travel_m``, with its knob."""
    return f"""<mujoco model="test slider">
  <worldbody>
    {_board(0.1, 0.04, 0)}
    <body name="slider_knob" pos="-0.015 {travel_m / 2} 0">
      <joint name="slider_volume" type="slide" axis="0 -1 0" range="0 {travel_m}" damping="5"/>
      <geom name="slider_grip" type="box" size="0.01 0.01 0.015" rgba="0.2 0.2 0.2 1" mass="0.02"/>
    </body>
  </worldbody>
</mujoco>
"""


def stick_panel() -> str:
    """A thumb stick of two hinges, 25° each way, with a centring spring."""
    return """<mujoco model="test stick">
  <worldbody>
    <geom name="base" type="box" size="0.04 0.04 0.01" pos="0 0 -0.01" rgba="0.3 0.3 0.3 1"/>
    <body name="stick_x_body">
      <inertial pos="0 0 0.01" mass="0.005" diaginertia="1e-6 1e-6 1e-6"/>
      <joint name="stick_left_x" type="hinge" axis="1 0 0" range="-25 25" stiffness="0.05" damping="0.01"/>
      <body name="stick_body">
        <joint name="stick_left_y" type="hinge" axis="0 1 0" range="-25 25" stiffness="0.05" damping="0.01"/>
        <geom name="stick_handle" type="capsule" fromto="0 0 0 0 0 0.04" size="0.008" mass="0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def target_panel(columns: int, rows: int, radius_m: float, spacing_m: float) -> str:
    """A plate of ``columns`` × ``rows`` pointing targets (sites ``target_<n>``, row by row from the top left as the
    user sees it), ``spacing_m`` apart, just in front of the plate."""
    sites = "".join(
        f'\n    <site name="target_{index + 1}" pos="-0.012 {((columns - 1) / 2 - index % columns) * spacing_m:.4f} '
        f'{((rows - 1) / 2 - index // columns) * spacing_m:.4f}" size="{radius_m}" rgba="0.2 0.4 0.8 1"/>'
        for index in range(columns * rows)
    )
    half_width, half_height = columns * spacing_m / 2 + 0.025, rows * spacing_m / 2 + 0.025
    return f"""<mujoco model="test target panel">
  <worldbody>
    <geom name="plate" type="box" size="0.01 {half_width:.4f} {half_height:.4f}" rgba="0.85 0.85 0.88 1"/>{sites}
  </worldbody>
</mujoco>
"""
