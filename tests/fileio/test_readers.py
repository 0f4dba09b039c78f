"""Readers bound what they accept: every bad input gets one clear line naming the file and the
place, a non-zero exit and no traceback; whatever ``check`` accepts also plays and exports."""

from __future__ import annotations

import contextlib
import io
import json
import os
import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from PIL import Image

from conftest import ROOT
from penpuppet.cli import main

WALK = ROOT / "host" / "penpuppet" / "show" / "library" / "walk.json"
CHILD = ROOT / "host" / "penpuppet" / "rig" / "library" / "child.json"
HUGE = 10**400  # json.loads gives a Python int; float(HUGE) overflows


def run(*argv: str) -> tuple[int, str, str]:
    """``penpuppet ARGV`` in this process: (exit code, stdout, stderr). An exception escaping
    ``main`` is a traceback, and fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def refused(*argv: str, names: str, where: str | None = None) -> str:
    """Runs a command that must fail cleanly: exit 1, one message naming ``names`` (and
    ``where``, when given). Returns stderr."""
    code, _, err = run(*argv)
    assert code == 1, err
    assert "Traceback" not in err
    assert names in err, err
    if where is not None:
        assert where in err, err
    return err


def walk() -> dict[str, Any]:
    return json.loads(WALK.read_text())


def child() -> dict[str, Any]:
    return json.loads(CHILD.read_text())


def write(path: Path, data: Any) -> str:
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def edited(edit: Callable[[dict[str, Any]], None], base: Callable[[], dict] = walk) -> dict:
    data = base()
    edit(data)
    return data


# -- numbers with hundreds of digits -------------------------------------------------------------


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    """An edit that puts ``value`` at a dotted path (numbers index lists)."""

    def edit(data: dict[str, Any]) -> None:
        keys: list[Any] = [int(k) if k.isdigit() else k for k in path.split(".")]
        target: Any = data
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value

    return edit


SHOW_NUMBERS = [
    ("rig.joints.0.x", "$.rig.joints[0].x"),
    ("layers.0.takes.0.start", "$.layers[0].takes[0].start"),
    ("layers.0.weight", "$.layers[0].weight"),
    ("key_sets.0.keys.0.pressure", "$.key_sets[0].keys[0].pressure"),
    ("key_sets.0.keys.0.pose.root.0", "$.key_sets[0].keys[0].pose.root"),
    ("key_sets.0.keys.0.pose.angles_deg.neck", "$.key_sets[0].keys[0].pose.angles_deg.neck"),
    ("puppet.pca9685.channels.0.neutral", "$.puppet.pca9685.channels[0].neutral"),
    ("puppet.pca9685.channels.0.address", "$.puppet.pca9685.channels[0].address"),
    ("puppet.pca9685.rate_hz", "$.puppet.pca9685.rate_hz"),
]


@pytest.mark.parametrize(("key", "where"), SHOW_NUMBERS)
@pytest.mark.parametrize("value", [HUGE, -HUGE, 1e300], ids=["huge", "-huge", "1e300"])
def test_a_show_with_a_huge_number_is_refused_with_its_place(
    tmp_path: Path, key: str, where: str, value: float
) -> None:
    path = write(tmp_path / "s.json", edited(_set(key, value)))
    err = refused("check", path, names=path, where=where)
    assert len(err) < 400  # no 400-digit number printed back


def test_a_skin_with_huge_numbers_is_refused(tmp_path: Path) -> None:
    data = walk()
    data["skins"] = [
        {"link": ["elbow_l", "hand_l"], "image": "a.png", "offset": [HUGE, 1e300]},
        {"link": ["elbow_l", "hand_l"], "image": "a.png", "rotation": HUGE, "order": HUGE},
        {"link": ["elbow_l", "hand_l"], "image": "a.png", "scale": HUGE},
    ]
    path = write(tmp_path / "s.json", data)
    err = refused("check", path, names=path, where="$.skins[0].offset")
    for where in ("$.skins[1].rotation", "$.skins[1].order", "$.skins[2].scale"):
        assert where in err


@pytest.mark.parametrize("value", [HUGE, 1e300, -1e300], ids=["huge", "1e300", "-1e300"])
def test_a_rig_with_a_huge_coordinate_or_limit_is_refused(tmp_path: Path, value: float) -> None:
    data = child()
    data["joints"][0]["x"] = value
    data["joints"][3]["limits"] = [-value, 10]
    path = write(tmp_path / "r.json", data)
    err = refused("check", path, names=path, where="$.joints[0].x")
    assert "$.joints[3].limits" in err


@pytest.mark.parametrize("value", [HUGE, 1e300], ids=["huge", "1e300"])
def test_a_pose_with_a_huge_number_is_refused(tmp_path: Path, value: float) -> None:
    pose = {"format": "penpuppet-pose", "version": 1, "rig": "child", "root": [value, 0]}
    path = write(tmp_path / "p.json", pose)
    refused("ik", "child", "--pose", path, names=path, where="$.root")
    pose = {"format": "penpuppet-pose", "version": 1, "angles_deg": {"neck": value}}
    write(tmp_path / "p.json", pose)
    refused("ik", "child", "--pose", path, names=path, where="$.angles_deg.neck")


def puppet_file(**channel: Any) -> dict[str, Any]:
    return {
        "format": "penpuppet-puppet",
        "version": 1,
        "rig": "child",
        "backend": "pca9685",
        "channels": [
            {
                "address": 0,
                "drive": "head",
                "neutral": 1500,
                "units_per_drive": 10,
                "minimum": 600,
                "maximum": 2400,
                "max_speed": 1000,
                "max_accel": 5000,
                "rest": 1500,
                **channel,
            }
        ],
    }


@pytest.mark.parametrize(
    "channel",
    [
        {"neutral": HUGE},
        {"maximum": 1e300},
        {"address": HUGE},
        {"direction": HUGE},
        {"drive": ["head"]},
        {"drive": {"a": 1}},
    ],
)
def test_a_puppet_file_with_a_huge_number_or_a_list_for_a_name_is_refused(
    tmp_path: Path, channel: dict[str, Any]
) -> None:
    path = write(tmp_path / "p.puppet.json", puppet_file(**channel))
    err = refused("ik", "child", "--puppet", path, names=path, where="$.channels[0]")
    assert len(err) < 400


def test_a_puppet_whose_range_cannot_be_joint_limits_is_refused_naming_its_channel(
    tmp_path: Path,
) -> None:
    path = write(tmp_path / "p.puppet.json", puppet_file(zero=1000001.0))  # far off the drawing
    refused("ik", "child", "--puppet", path, "--target", "hand_r=40,0", names=path)
    refused("ik", "child", "--puppet", path, names=path, where="$.channels[0]")


def test_a_puppet_file_of_a_newer_version_is_refused(tmp_path: Path) -> None:
    data = puppet_file()
    data["version"] = 2
    path = write(tmp_path / "p.puppet.json", data)
    refused("ik", "child", "--puppet", path, names=path, where="$.version")
    data["version"] = "1"
    write(tmp_path / "p.puppet.json", data)
    refused("ik", "child", "--puppet", path, names=path, where="$.version")
    data["version"] = 1
    data["model"] = ["sts3215"]
    data["backend"] = "feetech"
    write(tmp_path / "p.puppet.json", data)
    refused("ik", "child", "--puppet", path, names=path, where="$.model")


def test_a_number_of_thousands_of_digits_is_located(tmp_path: Path) -> None:
    text = WALK.read_text().replace('"version": 3', '"version": ' + "9" * 5000, 1)
    path = write(tmp_path / "s.json", text)
    refused("check", path, names=path, where="line 3")


# -- a list or an object where a name is expected ------------------------------------------------


@pytest.mark.parametrize(
    ("key", "where"),
    [
        ("puppet.pca9685.channels.0.drive", "$.puppet.pca9685.channels[0].drive"),
        ("layers.0.mask.0", "$.layers[0].mask[0]"),
        ("layers.0.takes.0.key_set", "$.layers[0].takes[0].key_set"),
        ("layers.0.mode", "$.layers[0].mode"),
        ("layers.0.weight_from", "$.layers[0].weight_from"),
        ("key_sets.0.interpolator", "$.key_sets[0].interpolator"),
        ("key_sets.0.axes", "$.key_sets[0].axes"),
        ("rig.root", "$.rig.root"),
        ("rig.links.0.0", "$.rig.links[0]"),
        ("rig.effectors.0", "$.rig.effectors"),
        ("puppet.pca9685", "$.puppet.pca9685"),
        ("pen", "$.pen"),
    ],
)
@pytest.mark.parametrize("value", [["x"], {"a": 1}])
def test_a_list_or_object_for_a_name_is_refused(
    tmp_path: Path, key: str, where: str, value: Any
) -> None:
    path = write(tmp_path / "s.json", edited(_set(key, value)))
    refused("check", path, names=path, where=where)


def test_a_direct_take_naming_a_list_for_its_joint_is_refused(tmp_path: Path) -> None:
    data = walk()
    take = dict(data["layers"][0]["takes"][0])
    take.pop("key_set")
    data["layers"][0]["takes"].append({**take, "kind": "direct", "joint": ["neck"]})
    path = write(tmp_path / "s.json", data)
    refused("check", path, names=path, where="$.layers[0].takes[1].joint")


@pytest.mark.parametrize("name", ["a\nb", "a\x00b", "x" * 1000])
def test_names_with_control_characters_or_of_a_thousand_letters_are_refused(
    tmp_path: Path, name: str
) -> None:
    data = walk()
    data["layers"][0]["name"] = name
    path = write(tmp_path / "s.json", data)
    refused("check", path, names=path, where="$.layers[0].name")


def test_pen_filter_settings_must_be_finite_and_bounded(tmp_path: Path) -> None:
    data = walk()
    data["pen"] = {"filter": {"mincutoff": HUGE, "beta": 1e300}}
    path = write(tmp_path / "s.json", data)
    err = refused("check", path, names=path, where="$.pen.filter.mincutoff")
    assert "$.pen.filter.beta" in err


# -- take samples --------------------------------------------------------------------------------


def _column(values: list[float], fmt: str) -> str:
    import base64

    return base64.b64encode(struct.pack("<" + fmt * len(values), *values)).decode()


def test_samples_beyond_the_timeline_or_far_off_are_refused(tmp_path: Path) -> None:
    data = walk()
    samples = data["layers"][0]["takes"][0]["samples"]
    samples.update(count=2, t=_column([0, 1e12], "d"), x=_column([0, 1e30], "f"))
    samples.update(y=_column([0, 0], "f"), pressure=_column([0, 0], "f"))
    samples.update(buttons=_column([0, 0], "B"))
    samples.pop("tilt_x", None)
    samples.pop("tilt_y", None)
    path = write(tmp_path / "s.json", data)
    err = refused("check", path, names=path, where="$.layers[0].takes[0].samples.t")
    assert "$.layers[0].takes[0].samples.x" in err


def test_a_sample_count_far_beyond_the_data_is_refused_without_allocating_it(
    tmp_path: Path,
) -> None:
    data = walk()
    samples = data["layers"][0]["takes"][0]["samples"]
    samples["count"] = 10**12  # tilt columns left out: zeros of that count would be 4 TB
    samples.pop("tilt_x", None)
    samples.pop("tilt_y", None)
    path = write(tmp_path / "s.json", data)
    refused("check", path, names=path, where="$.layers[0].takes[0].samples")


# -- pen traces ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("line", "where"),
    [
        ('{"t": ' + str(HUGE) + ', "x": 0.5, "y": 0.5}', "line 2: t"),
        ('{"t": 5, "x": 1e300, "y": 0.5}', "line 2: x"),
        ('{"t": 5, "x": 0.5, "y": 0.5, "buttons": ' + str(HUGE) + "}", "line 2: buttons"),
        ('{"t": 5, "x": 0.5, "y": 0.5, "pressure": NaN}', "line 2: pressure"),
        ('{"t": 1e15, "x": 0.5, "y": 0.5}', "line 2: t"),
        ("[" * 100_000, "line 2"),
        ('{"t": ' + "9" * 5000 + "}", "line 2"),
    ],
)
def test_a_bad_trace_line_is_reported_by_its_number(tmp_path: Path, line: str, where: str) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n' + line + "\n")
    err = refused("live", "--fast", "--pen", f"trace:{trace}", "--show", "walk", names=str(trace))
    assert f"{trace}: {where}" in err, err


def test_a_trace_longer_than_a_take_can_be_is_refused(tmp_path: Path) -> None:
    trace = tmp_path / "pen.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5}\n{"t": 2e7, "x": 0.5, "y": 0.5}\n')
    refused("live", "--fast", "--pen", f"trace:{trace}", "--show", "walk", names=str(trace))


# -- hid-recorder files --------------------------------------------------------------------------

# A minimal digitizer pen: report 2 = tip bit, 7 pad bits, X and Y 16 bits (0..1000).
PEN_DESCRIPTOR = bytes.fromhex(
    "05 0d 09 02 a1 01 85 02 09 20 a1 00 09 42 15 00 25 01 75 01 95 01 81 02"
    " 75 07 81 03 05 01 09 30 09 31 15 00 26 e8 03 75 10 95 02 81 02 c0 c0"
)


def recording(*events: str, head: str = "D: 0") -> str:
    d = PEN_DESCRIPTOR
    lines = [head, f"R: {len(d)} " + " ".join(f"{b:02x}" for b in d), "N: test pen"]
    return "\n".join([*lines, "I: 3 0001 0002", *events]) + "\n"


def test_a_good_recording_decodes(tmp_path: Path) -> None:
    path = write(tmp_path / "pen.hid", recording("E: 0.010000 6 02 01 f4 01 f4 01"))
    code, out, err = run("pen", "decode", path)
    assert code == 0, err
    sample = json.loads(out)
    assert sample["t"] == 0.01 and sample["x"] == 0.5 and sample["tip"] is True


@pytest.mark.parametrize("time", ["nan", "inf", "-inf", "1e400", "NaN"])
def test_a_recording_with_a_time_that_is_not_finite_is_refused(tmp_path: Path, time: str) -> None:
    path = write(tmp_path / "pen.hid", recording(f"E: {time} 6 02 01 f4 01 f4 01"))
    refused("pen", "decode", path, names=path, where="line 5")


@pytest.mark.parametrize("head", ["D: x", "D: -1", "D: 1 2 3", "D: " + "9" * 5000])
def test_a_bad_device_line_is_reported_by_its_number(tmp_path: Path, head: str) -> None:
    path = write(tmp_path / "pen.hid", recording("E: 0.01 6 02 01 f4 01 f4 01", head=head))
    refused("pen", "decode", path, names=path, where="line 1")


@pytest.mark.parametrize("ids", ["I: 3 10000 2", "I: 3 0001", "I: 3 " + "f" * 500 + " 2"])
def test_a_bad_id_line_is_reported(tmp_path: Path, ids: str) -> None:
    text = recording("E: 0.01 6 02 01 f4 01 f4 01").replace("I: 3 0001 0002", ids)
    path = write(tmp_path / "pen.hid", text)
    refused("pen", "decode", path, names=path, where="line 4")


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("75 10 95 02", "75 10 97 ff ff ff 7f"),  # Report Count 2**31 - 1: gigabytes of fields
        ("75 10 95 02", "77 ff ff ff 7f 95 02"),  # Report Size 2**31 - 1
        ("09 30 09 31", "19 00 2a ff ff " * 3 + "09 30 09 31"),  # usage ranges piling up
    ],
)
def test_a_descriptor_declaring_enormous_reports_is_refused_without_building_them(
    tmp_path: Path, old: str, new: str
) -> None:
    d = bytes.fromhex(PEN_DESCRIPTOR.hex(" ").replace(old, new))
    text = recording("E: 0.01 6 02 01 f4 01 f4 01").replace(
        f"R: {len(PEN_DESCRIPTOR)} " + PEN_DESCRIPTOR.hex(" "),
        f"R: {len(d)} " + d.hex(" "),
    )
    path = write(tmp_path / "pen.hid", text)
    refused("pen", "decode", path, names=path)


def test_a_tilt_beyond_90_degrees_is_decoded_as_90() -> None:
    from penpuppet.pen.hid.decoder import Decoder

    tilt = bytes.fromhex(  # PEN_DESCRIPTOR with a 32-bit X tilt in degrees, exponent -1
        "05 0d 09 02 a1 01 85 02 09 20 a1 00 09 42 15 00 25 01 75 01 95 01 81 02 75 07 81 03"
        " 05 01 09 30 09 31 15 00 26 e8 03 75 10 95 02 81 02 05 0d 09 3d 17 00 00 00 80"
        " 27 ff ff ff 7f 55 0f 65 14 75 20 95 01 81 02 c0 c0"
    )
    sample = Decoder(tilt).decode(bytes.fromhex("02 01 f4 01 f4 01 ff ff ff 7f"), 0.0)
    assert sample is not None and sample.tilt_x == 90.0


def test_pen_decode_never_prints_nan(tmp_path: Path) -> None:
    path = write(tmp_path / "pen.hid", recording("E: 0.01 6 02 01 f4 01 f4 01"))
    code, out, _ = run("pen", "decode", path)
    assert code == 0
    for line in out.splitlines():
        assert "NaN" not in line and "Infinity" not in line
        json.loads(line)


# -- files that are not regular, or too large ----------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ("check", "{}"),
        ("play", "{}", "--to", "0.1", "--speed", "1000"),
        ("ik", "child", "--pose", "{}"),
        ("ik", "child", "--puppet", "{}"),
        ("pen", "decode", "{}"),
        ("live", "--fast", "--pen", "trace:{}", "--show", "walk"),
    ],
)
@pytest.mark.parametrize("kind", ["dev-zero", "fifo", "folder"])
def test_a_device_a_fifo_or_a_folder_is_refused_without_reading_it(
    tmp_path: Path, argv: tuple[str, ...], kind: str
) -> None:
    if kind == "dev-zero":
        target = "/dev/zero"
    elif kind == "fifo":
        target = str(tmp_path / "pipe.json")
        os.mkfifo(target)  # nobody writes: opening it for reading would wait forever
    else:
        target = str(tmp_path / "folder.json")
        os.mkdir(target)
    refused(*(a.replace("{}", target) for a in argv), names=target)


def test_a_file_beyond_the_size_limit_is_refused(tmp_path: Path, monkeypatch) -> None:
    from penpuppet.fileio import read

    monkeypatch.setattr(read, "MAX_FILE_BYTES", 1000)
    path = write(tmp_path / "s.json", WALK.read_text())
    err = refused("check", path, names=path)
    assert "1000" in err


def test_the_size_limit_lets_an_hour_at_200_hz_load() -> None:
    from penpuppet import fileio

    one_take = 200 * 3600 * (8 + 4 + 4 + 4 + 1 + 4 + 4) * 4 // 3  # base64 columns
    assert 4 * one_take < fileio.MAX_FILE_BYTES


# -- messages --------------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [("check", "{}"), ("ik", "{}"), ("play", "{}")])
def test_a_missing_file_is_reported_without_a_stray_place(
    tmp_path: Path, argv: tuple[str, ...]
) -> None:
    target = str(tmp_path / "missing.json")
    err = refused(*(a.replace("{}", target) for a in argv), names=target)
    assert f"{target}: no such file" in err
    assert "$:" not in err


@pytest.mark.parametrize("command", ["check", "play", "export"])
def test_a_missing_name_is_reported_without_a_stray_place(command: str, tmp_path: Path) -> None:
    extra = ["--format", "csv", "-o", str(tmp_path / "a.csv")] if command == "export" else []
    err = refused(command, "no-such-thing", *extra, names="no-such-thing")
    assert "$:" not in err
    if command == "play":
        assert "$:" not in refused(command, "", names="''")


# -- skins ---------------------------------------------------------------------------------------


def _png_claiming(width: int, height: int) -> bytes:
    """A PNG whose header claims width x height (the pixel data is one tiny row: a bomb that
    a careless reader would allocate gigabytes for)."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body))
            + kind
            + body
            + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def skinned(tmp_path: Path, image: str, **skin: Any) -> str:
    data = walk()
    data["skins"] = [{"link": ["elbow_l", "hand_l"], "image": image, "scale": 0.5, **skin}]
    return write(tmp_path / "s.json", data)


def export_all(path: str, tmp_path: Path) -> str:
    """Every export of a skinned show succeeds; returns their warnings."""
    warnings = ""
    for fmt, out in (("gif", "a.gif"), ("png", "frames"), ("csv", "a.csv")):
        argv = ["export", path, "--format", fmt, "-o", str(tmp_path / out), "--fps", "1"]
        code, _, err = run(*argv, "--size", "64x48")
        assert code == 0, err
        warnings += err
    code, _, err = run("play", path, "--to", "0.05", "--speed", "1000")
    assert code == 0, err
    return warnings


def test_a_png_claiming_60000_by_60000_pixels_is_not_decoded(tmp_path: Path) -> None:
    (tmp_path / "bomb.png").write_bytes(_png_claiming(60000, 60000))
    path = skinned(tmp_path, "bomb.png")
    err = refused("check", path, names=path, where="$.skins[0].image")
    assert "60000" in err
    warnings = export_all(path, tmp_path)
    assert "bomb.png" in warnings and warnings.count("bomb.png") <= 3  # one line an export


@pytest.mark.parametrize("content", [b"", b"not a png", b"\x89PNG\r\n\x1a\n" + b"\0" * 40])
def test_a_broken_image_is_an_error_in_check_and_absent_in_exports(
    tmp_path: Path, content: bytes
) -> None:
    (tmp_path / "arm.png").write_bytes(content)
    path = skinned(tmp_path, "arm.png")
    refused("check", path, names=path, where="$.skins[0].image")
    assert "arm.png" in export_all(path, tmp_path)


def test_a_missing_image_is_a_warning_in_check(tmp_path: Path) -> None:
    path = skinned(tmp_path, "gone.png")
    code, _, err = run("check", path)
    assert code == 0 and "gone.png" in err and "warning" in err
    export_all(path, tmp_path)


def test_a_png_image_named_svg_or_an_image_in_another_format_is_broken(tmp_path: Path) -> None:
    Image.new("RGB", (4, 4)).save(tmp_path / "arm.png", format="GIF")
    path = skinned(tmp_path, "arm.png")
    refused("check", path, names=path, where="$.skins[0].image")


@pytest.mark.parametrize(
    "skin",
    [{"scale": 1e6}, {"offset": [1e300, 0]}, {"offset": [0, -1e5]}, {"scale": 1e-6}],
)
def test_extreme_skin_geometry_is_refused_or_drawn(tmp_path: Path, skin: dict) -> None:
    Image.new("RGBA", (40, 12), (255, 0, 0, 255)).save(tmp_path / "arm.png")
    path = skinned(tmp_path, "arm.png", **skin)
    code, _, err = run("check", path)
    if code == 0:
        export_all(path, tmp_path)
    else:
        assert code == 1 and path in err and "$.skins[0]" in err


def test_a_large_scale_draws_only_what_the_picture_shows(tmp_path: Path) -> None:
    from penpuppet.render import render_pose
    from penpuppet.show.files import load_show_file

    Image.new("RGBA", (400, 400), (255, 0, 0, 255)).save(tmp_path / "arm.png")
    show = load_show_file(skinned(tmp_path, "arm.png", scale=1e5))
    img = render_pose(show.rig, show.rig.rest, (64, 48), skins=show.skins, folder=show.folder)
    assert img.getpixel((32, 24))[:3] != (255, 255, 255)  # covered by the huge red skin


@pytest.mark.parametrize(
    "image",
    ["a\x00b.png", "x" * 300 + ".png", "/".join(["d" * 200] * 30) + ".png", "a\nb.png"],
)
def test_image_paths_the_file_system_cannot_take_are_refused(tmp_path: Path, image: str) -> None:
    path = skinned(tmp_path, image)
    refused("check", path, names=path, where="$.skins[0].image")


def test_skin_file_never_raises(tmp_path: Path) -> None:
    from penpuppet.show.files import skin_file

    (tmp_path / "loop.png").symlink_to(tmp_path / "loop.png")
    for name in ("loop.png", "x" * 300 + ".png", "a\x00.png", "/".join(["d" * 250] * 40)):
        assert skin_file(str(tmp_path), name) is None


def _svg(body: str, head: str = "") -> str:
    return (
        head + '<svg xmlns="http://www.w3.org/2000/svg" '
        'xmlns:xlink="http://www.w3.org/1999/xlink" width="40" height="12">' + body + "</svg>"
    )


@pytest.mark.parametrize(
    "svg",
    [
        _svg("<text x='1' y='10'>hello</text>"),
        _svg("<g><text><tspan>hi</tspan></text></g>"),
        _svg('<image xlink:href="file:///etc/passwd" width="10" height="10"/>'),
        _svg('<image href="other.png" width="10" height="10"/>'),
        _svg('<rect width="4" height="4" fill="url(file:///x.svg#p)"/>'),
        _svg('<use xlink:href="other.svg#a"/>'),
        _svg("", head='<!DOCTYPE svg [<!ENTITY e SYSTEM "file:///etc/passwd">]>'),
        _svg("<rect").replace("</svg>", ""),
        '<svg xmlns="http://www.w3.org/2000/svg" width="60000" height="60000"/>',
        "not xml at all",
    ],
)
def test_svg_skins_with_text_external_references_or_no_sense_are_refused(
    tmp_path: Path, svg: str
) -> None:
    (tmp_path / "arm.svg").write_text(svg)
    path = skinned(tmp_path, "arm.svg")
    refused("check", path, names=path, where="$.skins[0].image")
    assert "arm.svg" in export_all(path, tmp_path)  # drawn without it, with a warning


def test_a_plain_svg_skin_renders_in_exports(tmp_path: Path) -> None:
    from penpuppet.render import load_skin_image

    (tmp_path / "arm.svg").write_text(
        _svg('<defs><rect id="r" width="40" height="12" fill="#f00"/></defs><use href="#r"/>')
    )
    image, problem = load_skin_image(str(tmp_path / "arm.svg"))
    assert problem is None and image is not None and image.size == (40, 12)
    assert image.getpixel((20, 6)) == (255, 0, 0, 255)
    path = skinned(tmp_path, "arm.svg")
    code, _, err = run("check", path)
    assert code == 0, err
    assert export_all(path, tmp_path) == ""
