import io
import json
import stat
import struct
import subprocess
import sys
import zipfile
import zlib

import pytest

from sim.devices import (
    ALLOWED_SUFFIXES,
    DeviceLimits,
    DeviceRejected,
    DeviceSummary,
    check_mjcf,
    compile_device,
    compile_in_child,
    encode_png,
    png_size,
    read_bundle,
    render_preview,
    validate_device,
    validate_with_preview,
)

# A panel turned 90° about z: its 0.1 x 0.2 x 0.05 half-size box spans 0.2 x 0.1 x 0.05 in world axes.
PANEL_XML = b"""<mujoco model="panel">
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="panel" pos="0.5 0 1" euler="0 0 90">
      <joint name="tilt" type="hinge" axis="1 0 0"/>
      <geom type="box" size="0.1 0.2 0.05"/>
      <site name="button_a" pos="0 0.1 0.05"/>
      <site name="button_b" pos="0 -0.1 0.05"/>
    </body>
  </worldbody>
</mujoco>"""

# A 1 x 2 x 3 m cuboid from the origin: distinct principal axes along x, y, z, so MuJoCo keeps its frame axis-aligned.
CUBOID_VERTICES = [(x, y, z) for x in (0, 1) for y in (0, 2) for z in (0, 3)]
CUBOID_TRIANGLES = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
                    (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]  # fmt: skip


def mjcf(body: str) -> bytes:
    return f"<mujoco>{body}</mujoco>".encode()


def cuboid_obj(offset_m: float = 0.0) -> bytes:
    vertices = "".join(f"v {x + offset_m} {y} {z}\n" for x, y, z in CUBOID_VERTICES)
    return (vertices + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in CUBOID_TRIANGLES)).encode()


def cuboid_stl() -> bytes:
    facets = b"".join(
        struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *CUBOID_VERTICES[i]) for i in triangle) + b"\0\0"
        for triangle in CUBOID_TRIANGLES
    )
    return b"\0" * 80 + struct.pack("<I", len(CUBOID_TRIANGLES)) + facets


def png(width: int = 2, height: int = 2) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    rows = b"".join(b"\0" + b"\xff\x80\x00" * width for _ in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def zipped(entries: dict[str, bytes], symlinks: tuple[str, ...] = ()) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in entries.items():
            info = zipfile.ZipInfo(name)
            if name in symlinks:
                info.external_attr = (stat.S_IFLNK | 0o777) << 16
            archive.writestr(info, data)
    return buffer.getvalue()


def rejection(call, *args) -> str:
    """The message of the DeviceRejected that ``call(*args)`` raises, checked to be one line without server paths."""
    with pytest.raises(DeviceRejected) as caught:
        call(*args)
    message = str(caught.value)
    assert "\n" not in message
    assert "/work" not in message and "/tmp" not in message
    return message


def test_single_xml_gives_counts_site_names_and_bounding_box():
    summary = validate_device("panel.xml", PANEL_XML)
    assert (summary.bodies, summary.geoms, summary.joints, summary.meshes) == (1, 2, 1, 0)
    assert summary.sites == ("button_a", "button_b")
    assert summary.site_radii_m == pytest.approx((0.005, 0.005))  # MuJoCo's default site size
    # The floor plane is left out of the box.
    assert summary.bbox_min_m == pytest.approx((0.3, -0.1, 0.95))
    assert summary.bbox_max_m == pytest.approx((0.7, 0.1, 1.05))
    assert json.loads(json.dumps(summary.to_dict()))["sites"] == ["button_a", "button_b"]
    assert DeviceSummary.from_dict(summary.to_dict()) == summary
    # A device stored before radii were listed reads with none.
    older = {key: value for key, value in summary.to_dict().items() if key != "site_radii_m"}
    assert DeviceSummary.from_dict(older).site_radii_m == ()


def test_zip_with_meshes_texture_and_include_compiles():
    main = mjcf(
        '<compiler meshdir="meshes" texturedir="textures"/><include file="parts/knob.xml"/>'
        '<asset><mesh file="knob.obj"/><mesh file="case.stl"/><texture name="grain" type="2d" file="grain.png"/>'
        '<material name="wood" texture="grain"/></asset>'
        '<worldbody><body name="case"><geom type="mesh" mesh="case" material="wood"/></body></worldbody>'
    )
    knob = mjcf('<worldbody><body name="knob"><geom type="mesh" mesh="knob"/></body></worldbody>')
    upload = zipped(
        {
            "device/": b"",
            "device/main.xml": main,
            "device/parts/knob.xml": knob,
            "device/meshes/knob.obj": cuboid_obj(offset_m=2.0),
            "device/meshes/case.stl": cuboid_stl(),
            "device/textures/grain.png": png(),
            "__MACOSX/device/._main.xml": b"\0\5\26\7",
        }
    )
    files = read_bundle("device.zip", upload)
    assert sorted(files) == [
        "device/main.xml",
        "device/meshes/case.stl",
        "device/meshes/knob.obj",
        "device/parts/knob.xml",
        "device/textures/grain.png",
    ]
    main_file = check_mjcf(files)
    assert main_file == "device/main.xml"
    summary = compile_device(files, main_file)
    assert (summary.bodies, summary.geoms, summary.meshes) == (2, 2, 2)
    # The case spans x 0..1 m and the knob, shifted in its OBJ file, x 2..3 m.
    assert summary.bbox_min_m == pytest.approx((0, 0, 0), abs=1e-6)
    assert summary.bbox_max_m == pytest.approx((3, 2, 3), abs=1e-6)


def test_allow_list_has_no_format_mujoco_cannot_read():
    assert set(ALLOWED_SUFFIXES) == {".xml", ".stl", ".obj", ".msh", ".png"}


TINY = DeviceLimits(max_upload_bytes=4000, max_unpacked_bytes=1000, max_files=2)
DEVICE = mjcf("<worldbody><geom size='0.1'/></worldbody>")


@pytest.mark.parametrize(
    ("filename", "payload", "limits", "expected"),
    [
        pytest.param("d.zip", zipped({"/abs/device.xml": DEVICE}), None, "'/abs/device.xml' is an absolute path",
                     id="absolute-path"),
        pytest.param("d.zip", zipped({"../device.xml": DEVICE}), None, "goes up with '..'", id="dot-dot"),
        pytest.param("d.zip", zipped({"device.xml": DEVICE, "meshes\\..\\..\\a.stl": cuboid_stl()}), None,
                     "goes up with '..'", id="backslash-escape"),
        pytest.param("d.zip", zipped({"device.xml": DEVICE, "a.stl": b"/etc/passwd"}, symlinks=("a.stl",)), None,
                     "'a.stl' is a symbolic link", id="symlink"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "a.png": png(), "b.png": png()}), TINY,
                     "holds 3 files; the limit is 2", id="too-many-files"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE + b" " * 2000}), TINY, "unpacks to 2.0 KiB", id="unpacked-size"),
        pytest.param("d.xml", DEVICE + b" " * 5000, TINY, "the upload is 4.9 KiB; the limit is 3.9 KiB",
                     id="upload-size"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "notes.txt": b"hi"}), None,
                     "'notes.txt' has a file type that is not accepted; allowed are .xml, .stl", id="unknown-type"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "a/part.stl": cuboid_stl(), "b/part.stl": cuboid_stl()}),
                     None, "('a/part.stl' and 'b/part.stl')", id="duplicate-base-names"),
        pytest.param("d.zip", zipped({"a.stl": cuboid_stl()}), None, "no MJCF (.xml) file", id="no-mjcf"),
        pytest.param("d.zip", zipped({"a.xml": DEVICE, "b.xml": DEVICE}), None,
                     "2 top-level MJCF files ('a.xml', 'b.xml')", id="two-mjcf"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "t.png": b"GIF89a" + bytes(30)}), None,
                     "'t.png' is not a PNG image", id="png-magic"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "t.png": png(5000, 5000)}), None, "5000x5000 pixels",
                     id="png-dimensions"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "a.stl": cuboid_stl()[:-1]}), None,
                     "'a.stl' is not a binary STL", id="stl-size"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "a.stl": b"solid a\nendsolid a\n"}), None,
                     "MuJoCo reads only binary STL", id="stl-ascii"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "a.obj": b"\x00\x01binary"}), None,
                     "'a.obj' is not a Wavefront OBJ", id="obj-binary"),
        pytest.param("d.zip", zipped({"d.xml": DEVICE, "a.msh": struct.pack("<4i", 4, 0, 0, 4)}), None,
                     "'a.msh' is neither a MuJoCo .msh mesh", id="msh-size"),
        pytest.param("d.xml", b"<mujoco><worldbody></mujoco>", None, "is not well-formed XML", id="xml-syntax"),
        pytest.param("d.xml", b"<robot name='arm'/>", None, "its root element is <robot>, not <mujoco>", id="urdf"),
        pytest.param("d.xml", b'<!DOCTYPE mujoco [<!ENTITY lol "lol">]><mujoco model="&lol;"/>', None,
                     "declares a DOCTYPE or entities", id="doctype-entity"),
        pytest.param("d.zip", b"PK\3\4 not really", None, "not a valid zip archive", id="not-a-zip"),
        pytest.param("d.urdf", DEVICE, None, "neither an MJCF .xml file nor a .zip", id="upload-type"),
    ],
)  # fmt: skip
def test_read_bundle_rejects(filename, payload, limits, expected):
    assert expected in rejection(read_bundle, filename, payload, limits or DeviceLimits())


def test_zip_that_lies_about_its_sizes_is_rejected():
    upload = bytearray(zipped({"d.xml": DEVICE + b" " * 5000}))
    # Declare 10 bytes, in the local header and in the central directory, for 5 KB of content.
    for signature, size_offset in ((b"PK\3\4", 22), (b"PK\1\2", 24)):
        at = upload.index(signature) + size_offset
        upload[at : at + 4] = struct.pack("<I", 10)
    assert "could not be read" in rejection(read_bundle, "d.zip", bytes(upload), DeviceLimits(max_unpacked_bytes=1000))


# Five good faces of a cube texture and one that leaves the upload.
CUBE_FACES = " ".join(
    f"{face}='{'../' if face == 'fileup' else ''}sky.png'"
    for face in ("fileright", "fileleft", "fileup", "filedown", "filefront", "fileback")
)


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        pytest.param({"d.xml": mjcf("<extension><plugin plugin='mujoco.elasticity.cable'/></extension>")},
                     "<extension> element", id="extension"),
        pytest.param({"d.xml": mjcf("<worldbody><body><plugin instance='x'/></body></worldbody>")},
                     "<plugin> element", id="plugin"),
        pytest.param({"d.xml": mjcf("<include file='../outside.xml'/>")}, "<include file> '../outside.xml' goes up",
                     id="include-dot-dot"),
        pytest.param({"d.xml": mjcf("<include file='/etc/passwd'/>")}, "'/etc/passwd' is an absolute path",
                     id="include-absolute"),
        pytest.param({"d.xml": mjcf("<asset><mesh file='meshes/missing.stl'/></asset>")},
                     "'meshes/missing.stl', which is not in the upload", id="mesh-missing"),
        pytest.param({"d.xml": mjcf("<compiler meshdir='/srv/meshes'/>")},
                     "<compiler meshdir> '/srv/meshes' is an absolute path", id="meshdir-absolute"),
        pytest.param({"d.xml": mjcf(f"<asset><texture type='cube' {CUBE_FACES}/></asset>"), "sky.png": png()},
                     "<texture fileup> '../sky.png' goes up", id="cube-face-dot-dot"),
        pytest.param({"d.xml": mjcf("<asset><model name='me' file='d.xml'/></asset>")}, "'d.xml' loads itself",
                     id="self-model"),
        pytest.param({"d.xml": mjcf("<include file='a.xml'/>"), "a.xml": mjcf("<include file='b.xml'/>"),
                      "b.xml": mjcf("<include file='a.xml'/>")}, "cycle ('a.xml' -> 'b.xml' -> 'a.xml')",
                     id="include-cycle"),
        pytest.param({"d.xml": mjcf("<size memory='1G'/>")}, "<size memory> asks for 1.0 GiB; the limit is 256.0 MiB",
                     id="size-memory"),
        pytest.param({"d.xml": mjcf("<size memory='1MB'/>")}, "<size memory='1MB'> is not a size", id="memory-format"),
        pytest.param({"d.xml": mjcf("<size nuserdata='100000'/>")}, "nuserdata=100000> is over the limit",
                     id="nuserdata"),
        pytest.param({"d.xml": mjcf("<asset><texture name='t' builtin='flat' width='10000' height='10000'/></asset>")},
                     "width*height 100,000,000 is over the limit", id="texture-size"),
        pytest.param({"d.xml": mjcf("<asset><hfield name='h' nrow='5000' ncol='5000' size='1 1 1 1'/></asset>")},
                     "nrow*ncol 25,000,000 is over the limit", id="hfield-size"),
        pytest.param({"d.xml": mjcf("<worldbody><replicate count='20'><replicate count='20'><replicate count='20'>"
                                    "<geom size='.1'/></replicate></replicate></replicate></worldbody>")},
                     "make 8,000 copies; the limit is 1,000", id="nested-replicate"),
        pytest.param({"d.xml": mjcf("<worldbody><replicate count='50'><include file='row.xml'/></replicate>"
                                    "</worldbody>"),
                      "row.xml": mjcf("<replicate count='50'><geom size='.1'/></replicate>")},
                     "'d.xml': nested <replicate> elements make 2,500 copies", id="replicate-through-include"),
    ],
)  # fmt: skip
def test_check_mjcf_rejects(files, expected):
    assert expected in rejection(check_mjcf, files, DeviceLimits())


def test_mjcf_that_does_not_compile_reports_mujocos_message():
    message = rejection(compile_device, {"d.xml": mjcf("<worldbody><geom type='foo'/></worldbody>")}, "d.xml")
    assert message.startswith("the model does not compile: XML Error: invalid keyword: 'foo'")


def test_mujocos_messages_lose_server_paths():
    device = mjcf(
        "<asset><mesh file='/work/secret/gone.stl'/></asset><worldbody><geom type='mesh' mesh='gone'/></worldbody>"
    )
    assert "'gone.stl'" in rejection(compile_device, {"d.xml": device}, "d.xml")


def test_a_segfault_in_the_child_becomes_a_rejection():
    # A model that loads itself as a model asset crashes MuJoCo (check_mjcf refuses it, compile_in_child does not).
    device = mjcf(
        "<asset><model name='me' file='d.xml'/></asset><worldbody><attach model='me' prefix='a'/></worldbody>"
    )
    assert "MuJoCo crashed" in rejection(compile_in_child, {"d.xml": device}, "d.xml")


def test_the_child_runs_under_the_memory_limit():
    device = mjcf("<size memory='4G'/><worldbody><geom size='1'/></worldbody>")
    limits = DeviceLimits(compile_memory_bytes=1024**3)
    assert "Could not allocate memory" in rejection(compile_in_child, {"d.xml": device}, "d.xml", limits)


def test_a_slow_compile_becomes_a_rejection():
    limits = DeviceLimits(compile_timeout_s=0.001)
    assert "took longer than 0.001 s" in rejection(validate_device, "panel.xml", PANEL_XML, limits)


def test_command_line_prints_summary_or_one_error_line(tmp_path):
    (tmp_path / "panel.xml").write_bytes(PANEL_XML)
    (tmp_path / "bad.xml").write_bytes(mjcf("<plugin/>"))
    good = subprocess.run([sys.executable, "-m", "sim.devices", str(tmp_path / "panel.xml")], capture_output=True)
    assert good.returncode == 0
    assert json.loads(good.stdout)["sites"] == ["button_a", "button_b"]
    bad = subprocess.run([sys.executable, "-m", "sim.devices", str(tmp_path / "bad.xml")], capture_output=True)
    assert bad.returncode == 1
    assert bad.stderr.decode().startswith("simuser: error: 'bad.xml' has a <plugin> element")
    assert bad.stderr.decode().count("\n") == 1


def test_preview_of_a_tiny_device_is_a_picture_of_the_asked_size() -> None:
    import numpy as np
    from PIL import Image

    png = render_preview({"panel.xml": PANEL_XML}, "panel.xml", width=64, height=48)
    with Image.open(io.BytesIO(png)) as image:
        image.verify()  # every chunk's checksum, and the chunks in a valid order
    with Image.open(io.BytesIO(png)) as image:
        assert (image.format, image.mode, image.size) == ("PNG", "RGB", (64, 48))
        pixels = np.asarray(image)
    assert pixels.shape == (48, 64, 3)
    assert np.ptp(pixels) > 25  # the device stands out from the background


def test_png_encoding_round_trips_and_png_size_reads_the_header() -> None:
    import numpy as np
    from PIL import Image

    rgb = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    png = encode_png(rgb[::-1])  # a flipped view, as renderers return
    with Image.open(io.BytesIO(png)) as image:
        np.testing.assert_array_equal(np.asarray(image), rgb[::-1])
    assert png_size(png) == (6, 4)
    assert png_size(png[:20]) is None  # cut inside the header
    assert png_size(b"GIF89a" + bytes(30)) is None


def test_validation_returns_the_summary_and_a_preview_from_one_child() -> None:
    summary, png = validate_with_preview("panel.xml", PANEL_XML, preview_size_px=(40, 30))
    assert summary.sites == ("button_a", "button_b")
    assert png is not None and struct.unpack(">II", png[16:24]) == (40, 30)


def _dial(stiffness: str) -> bytes:
    """A 33 g dial on a hinge spring pulled towards 0.5 rad."""
    return f"""<mujoco model="dial">
  <worldbody>
    <body name="panel">
      <geom type="box" size="0.01 0.2 0.15"/>
      <body name="knob" pos="-0.02 0 -0.1">
        <joint name="dial" type="hinge" axis="1 0 0" stiffness="{stiffness}" springref="0.5" damping="0.01"/>
        <geom type="sphere" size="0.02"/>
      </body>
    </body>
  </worldbody>
</mujoco>
""".encode()


def test_a_device_that_is_unstable_on_its_own_is_refused_at_upload():
    with pytest.raises(DeviceRejected) as refused:
        validate_device("dial.xml", _dial("1e12"))
    assert str(refused.value) == (
        "the device makes the simulation unstable on its own within 0.002 s (NaN, infinite or huge acceleration at "
        "joint 'dial'); check the device's masses, inertias, stiffness and damping: a stiff spring on a light body "
        "needs more damping or armature"
    )
    # A spring a designer would use passes: the same dial at 1 N·m/rad.
    assert validate_device("dial.xml", _dial("1")).joints == 1
