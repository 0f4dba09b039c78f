"""Pen tablets: the descriptor-driven decoder on real recordings, quirks, hid-recorder files,
the filter, the panel mapping, and live reading from a simulated hidapi device."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import tablets
from hypothesis import given
from hypothesis import strategies as st

from conftest import run_cli
from penpuppet.pen.filter import OneEuro, PenFilter
from penpuppet.pen.hid.builder import pen_report, standard_pen
from penpuppet.pen.hid.decoder import Decoder, NoPen
from penpuppet.pen.hid.descriptor import DescriptorError, parse
from penpuppet.pen.hid.device import Tablet
from penpuppet.pen.hid.pen import pen_layouts
from penpuppet.pen.hid.recording import RecordedDevice, read_recording, write_recording
from penpuppet.pen.hid.sim import SimHid, SimTablet
from penpuppet.pen.mapping import PanelMapping
from penpuppet.pen.source import to_panel

STANDARD_MODE = [
    "Huion HS610",
    "XP-Pen Deco 01",
    "XP-Pen Star G640S",
    "XP-Pen Star 06",
    "VEIKK A30",
]


@pytest.mark.parametrize("name", STANDARD_MODE)
def test_every_recorded_report_decodes_as_its_table_says(name: str) -> None:
    dev = tablets.device(name)
    decoder = Decoder(dev.descriptors[0], dev.vid, dev.pid)
    checked = 0
    for report, decoded in dev.reports:
        layout = decoder.layouts.get(report[0])
        if layout is None:
            continue  # the HS610's vendor-mode rows belong to its other interface
        raw = layout.raw(report)
        for key, value in tablets.expected(decoded).items():
            assert raw[key] == value, (name, report.hex(" "), key)
        checked += 1
        sample = decoder.decode(report, 1.5)
        assert sample is not None and 0 <= sample.x <= 1 and 0 <= sample.y <= 1
    assert checked >= 1


def test_normalised_samples_and_the_second_button() -> None:
    hs610 = tablets.device("Huion HS610")
    decoder = Decoder(hs610.descriptors[0], hs610.vid, hs610.pid)
    s = decoder.decode(bytes.fromhex("0a c1 3b 36 8f 3c 0d 03 f5 fe"), 2.0)
    assert (s.x, s.y) == pytest.approx((13883 / 32767, 15503 / 32767))
    assert s.pressure == pytest.approx(781 / 8191) and s.tip and s.in_range
    assert (s.tilt_x, s.tilt_y) == (-11.0, -2.0) and s.t == 2.0
    button = decoder.decode(bytes.fromhex("0a c4 0c 37 fa 3f 00 00 eb 09"))
    assert button.barrel2 and not button.eraser  # Huion's "Eraser" is the pen's second button
    away = decoder.decode(bytes.fromhex("0a 00 b1 36 fd 3d 00 00 eb fe"))
    assert not away.in_range
    star = tablets.device("XP-Pen Star 06")
    mouse = Decoder(star.descriptors[0], star.vid, star.pid)
    tip = mouse.decode(bytes.fromhex("09 01 ae 3a 42 56 eb 00"))
    assert tip.tip and tip.in_range and tip.pressure == pytest.approx(235 / 8191)


def test_wacom_vendor_page_and_tilt_units_from_descriptors_alone() -> None:
    intuos = tablets.device("Wacom Intuos S")
    layouts = pen_layouts(parse(intuos.descriptors[0]))
    pen = layouts[0x10]
    assert pen.length == 27
    assert pen.fields["x"].size == 24 and pen.fields["x"].logical_max == 15200
    assert pen.fields["y"].logical_max == 9500 and pen.fields["pressure"].logical_max == 4095
    assert Decoder(intuos.descriptors[0], intuos.vid, intuos.pid).quirks.feature_init == (
        b"\x02\x02",
    )
    one = tablets.device("Wacom One")
    layout = pen_layouts(parse(one.descriptors[0]))[0x06]
    tilt = layout.fields["tilt_x"]
    assert (tilt.logical_min, tilt.logical_max, tilt.unit_exp) == (-9000, 9000, -2)
    report = bytearray(layout.length)
    report[0] = 0x06
    value = (-4500) & 0xFFFF
    report[1 + tilt.bit // 8 : 1 + tilt.bit // 8 + 2] = value.to_bytes(2, "little")
    assert layout.decode(bytes(report)).tilt_x == pytest.approx(-45.0)


def test_selftest_descriptors_parse_with_their_pens() -> None:
    for d in tablets.load():
        if "selftests" in d.title:
            for block in d.descriptors:
                layouts = pen_layouts(parse(block))
                assert layouts, d.title
                assert all(
                    {"x", "y", "pressure", "tip"} <= set(lay.fields) for lay in layouts.values()
                )


def test_vendor_mode_through_a_quirk_or_refused_clearly() -> None:
    hs610 = tablets.device("Huion HS610")
    vendor = Decoder(hs610.descriptors[1], hs610.vid, hs610.pid)
    s = vendor.decode(bytes.fromhex("08 80 88 47 eb 56 00 00 00 00 00 dc"))
    assert (round(s.x * 50800), round(s.y * 31750), s.tilt_y) == (18312, 22251, -36.0)
    pressed = vendor.decode(bytes.fromhex("08 81 0d 52 64 3a aa 00 00 00 f9 00"))
    assert pressed.tip and round(pressed.pressure * 8191) == 170
    plus = tablets.device("Huion New 1060 Plus")
    with pytest.raises(NoPen, match=r"256c:006e declares no pen .* vendor mode"):
        Decoder(plus.descriptors[0], plus.vid, plus.pid)
    assert Decoder(plus.descriptors[1], plus.vid, plus.pid).layouts  # its standard interface


def test_truncated_unknown_and_garbage_never_crash() -> None:
    dev = tablets.device("XP-Pen Star G640S")
    decoder = Decoder(dev.descriptors[0], dev.vid, dev.pid)
    good = bytes.fromhex("07 a1 b1 3a f9 26 07 10 00 00")
    assert decoder.decode(good[:5]) is None
    assert decoder.decode(bytes([0x0B]) + bytes(63)) is None  # the vendor report
    assert decoder.decode(b"") is None
    assert decoder.decode(bytes([0x99, 1, 2])) is None
    assert sum(decoder.problems.values()) == 4
    with pytest.raises(DescriptorError, match="runs past the end"):
        parse(dev.descriptors[0][:-3] + b"\x26")
    with pytest.raises(DescriptorError, match="Pop without a Push"):
        parse(b"\xb4")
    with pytest.raises(NoPen):
        Decoder(b"\x05\x01\x09\x06\xa1\x01\xc0")  # a keyboard


@given(st.binary(max_size=300))
def test_any_bytes_as_a_descriptor_parse_or_fail_cleanly(data: bytes) -> None:
    try:
        desc = parse(data)
    except DescriptorError:
        return
    pen_layouts(desc)


@given(st.binary(max_size=40))
def test_any_report_decodes_or_is_skipped(report: bytes) -> None:
    decoder = Decoder(standard_pen())
    sample = decoder.decode(report)
    if sample is not None:
        assert 0 <= sample.x <= 1 and 0 <= sample.pressure <= 1 and math.isfinite(sample.tilt_x)


def recording_of(dev: tablets.Device, path: Path) -> Path:
    """A hid-recorder file made from the shared data (its reports, a made-up clock)."""
    events = [(1000.0 + 0.005 * i, r) for i, (r, _) in enumerate(dev.reports)]
    write_recording(
        RecordedDevice(0, dev.title, "usb-1", 3, dev.vid, dev.pid, dev.descriptors[0], events), path
    )
    return path


def test_pen_decode_prints_one_json_object_a_sample(tmp_path: Path) -> None:
    dev = tablets.device("XP-Pen Deco 01")
    path = recording_of(dev, tmp_path / "deco.hid")
    again = read_recording(path)[0]
    assert (again.vendor_id, again.descriptor, len(again.events)) == (
        dev.vid,
        dev.descriptors[0],
        5,
    )
    result = run_cli("pen", "decode", str(path))
    assert result.returncode == 0, result.stderr
    samples = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(samples) == 5 and samples[0]["t"] == 1000.0
    assert samples[1]["tip"] and samples[1]["pressure"] == pytest.approx(391 / 8191)
    assert samples[3]["barrel2"] and not samples[3]["eraser"]
    assert set(samples[0]) == {
        "t",
        "x",
        "y",
        "pressure",
        "tilt_x",
        "tilt_y",
        "tip",
        "in_range",
        "barrel",
        "barrel2",
        "eraser",
        "invert",
    }


def test_pen_decode_refuses_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.hid"
    bad.write_text("R: 4 05 0d 09\n")
    assert "says 4 bytes but holds 3" in run_cli("pen", "decode", str(bad)).stderr
    bad.write_text("X: what\n")
    assert "line 1: unknown line type 'X'" in run_cli("pen", "decode", str(bad)).stderr
    plus = tablets.device("Huion New 1060 Plus")
    vendor = tmp_path / "plus.hid"
    write_recording(
        RecordedDevice(
            0,
            "1060",
            "",
            3,
            plus.vid,
            plus.pid,
            plus.descriptors[0],
            [(0.0, r) for r, _ in plus.reports],
        ),
        vendor,
    )
    refused = run_cli("pen", "decode", str(vendor))
    assert refused.returncode == 1 and "vendor mode" in refused.stderr
    assert "Traceback" not in refused.stderr


def test_live_performs_from_a_recording(tmp_path: Path) -> None:
    path = recording_of(tablets.device("XP-Pen Star G640S"), tmp_path / "g640s.hid")
    out = tmp_path / "take.json"
    result = run_cli(
        "live", "--pen", f"hidrec:{path}", "--show", "walk", "--record", str(out), "--fast"
    )
    assert result.returncode == 0, result.stderr
    from penpuppet.show.files import load_show

    take = load_show(out).layer("limbs").takes[-1]
    assert len(take.samples) == 4  # in range: all but the one that left it
    assert (take.samples.x >= 0).all() and (take.samples.x <= 1).all()


def test_the_one_euro_filter_smooths_slow_strokes_and_follows_fast_ones() -> None:
    import numpy as np

    rng = np.random.default_rng(1)
    f = OneEuro(mincutoff=1.0, beta=20.0)
    t = np.arange(400) / 200
    noisy = 0.5 + rng.normal(0, 0.002, t.size)  # a pen held still, jittering
    out = np.array([f(x, tt) for x, tt in zip(noisy, t, strict=True)])
    assert out[100:].std() < 0.3 * noisy[100:].std()
    f = OneEuro(mincutoff=1.0, beta=20.0)
    ramp = 2.0 * t  # a fast stroke: 2 panel widths a second
    fast = np.array([f(x, tt) for x, tt in zip(ramp, t, strict=True)])
    lag = (ramp[200:] - fast[200:]).mean() / 2.0
    assert lag < 0.01  # under 10 ms behind
    with pytest.raises(ValueError):
        OneEuro(mincutoff=0)
    assert PenFilter()(0.3, 0.4, 0.5, 1.0) == (0.3, 0.4, 0.5)


def test_the_tablet_maps_to_the_panel_keeping_its_shape() -> None:
    m = PanelMapping(tablet_aspect=16 / 10, panel_aspect=1.0)
    assert m(0.5, 0.5) == (0.5, 0.5)
    # the panel is square: it takes the middle 10/16 of the width
    assert m(0.5 - 5 / 16, 0.0) == pytest.approx((0.0, 0.0))
    assert m(0.5 + 5 / 16, 1.0) == pytest.approx((1.0, 1.0))
    assert m(0.0, 0.0) == (0.0, 0.0)  # clamped
    corner = PanelMapping(area=(0.5, 0.5, 1.0, 1.0), keep_aspect=False)
    assert corner(0.75, 0.75) == (0.5, 0.5)
    assert PanelMapping(hover="tip").drives(True, False) is False
    assert PanelMapping().drives(True, False) is True
    with pytest.raises(ValueError):
        PanelMapping(area=(0.5, 0, 0.2, 1))


def sim_tablet(reports, unplug_after=None, path=b"/dev/hidraw-sim0") -> SimTablet:
    return SimTablet(path, 0x1234, 0x5678, standard_pen(), list(reports), unplug_after=unplug_after)


def test_a_simulated_tablet_is_read_through_the_real_reader() -> None:
    reports = [pen_report(2, 1000 * k, 500 * k, 100 * k, tip=k > 2) for k in range(20)]
    hid = SimHid([sim_tablet(reports)], paced=False)
    tablet = Tablet(backend=hid).open()
    got = []
    for s in tablet.samples(running=lambda: len(got) < 20):
        got.append(s)
    assert [round(s.x * 32767) for s in got] == [1000 * k for k in range(20)]
    assert got[5].tip and not got[1].tip and got[-1].t >= got[0].t
    wacom = SimTablet(b"/dev/hidraw-w", 0x056A, 0x0374, standard_pen(), [])
    hid = SimHid([wacom], paced=False)
    Tablet(backend=hid).open()
    assert wacom.features == [b"\x02\x02"]  # the tablet-mode switch was sent


def test_unplugging_mid_take_keeps_the_samples_and_reconnects(monkeypatch) -> None:
    import penpuppet.pen.hid.device as device_module

    monkeypatch.setattr(device_module, "RECONNECT_S", 0.01)
    reports = [pen_report(2, 100 * k, 100 * k, 10, tip=True) for k in range(30)]
    sim = sim_tablet(reports, unplug_after=10)
    hid = SimHid([sim], paced=False)
    messages = []

    def status(text: str) -> None:  # the puppeteer reads the status and plugs it back in
        messages.append(text)
        if text.startswith("tablet unplugged"):
            hid.replug(sim.path)

    tablet = Tablet(backend=hid, status=status).open()
    got = []
    for s in tablet.samples(running=lambda: len(got) < 30):
        got.append(s)
    assert [round(s.x * 32767) for s in got] == [100 * k for k in range(30)]  # nothing lost
    assert messages[0].startswith("tablet unplugged") and messages[1].startswith("tablet back")
    assert tablet.reconnects == 1 and sim.opened == 2


def test_panel_samples_follow_the_hover_rule_and_reset_the_filter() -> None:
    from penpuppet.pen.hid.pen import TabletSample

    stream = [
        TabletSample(k / 100, 0.5, 0.5, 0.2, tip=k % 4 == 0, in_range=k % 5 != 4) for k in range(20)
    ]
    follow = list(to_panel(stream, PanelMapping(), None))
    assert len(follow) == sum(1 for s in stream if s.in_range or s.tip)
    tip_only = list(to_panel(stream, PanelMapping(hover="tip"), None))
    assert len(tip_only) == 5 and all(s.buttons & 1 for s in tip_only)


def test_devices_lists_tablets_and_ports() -> None:
    result = run_cli("devices")
    assert (
        result.returncode == 0
        and "pen tablets" in result.stdout
        and "serial ports" in result.stdout
    )


def test_live_and_pen_record_from_a_simulated_tablet(tmp_path: Path, monkeypatch, capsys) -> None:
    import penpuppet.pen.hid.device as device_module
    from penpuppet.cli import main
    from penpuppet.show.files import load_show

    stroke = [
        pen_report(2, 16000 + int(12000 * math.sin(k / 20)), 10000, 4000, tip=True)
        for k in range(120)
    ]
    hid = SimHid([sim_tablet(stroke + [pen_report(2, 0, 0, in_range=False)] * 3)], paced=True)
    monkeypatch.setattr(device_module, "hid_module", lambda: hid)
    # the reader stops at the end of the stroke: the puppeteer presses Ctrl-C
    real_read = hid.device().__class__.read

    def read(self, n, timeout_ms=0):
        if self.tablet is not None and self.tablet.sent >= len(self.tablet.reports):
            raise KeyboardInterrupt
        return real_read(self, n, timeout_ms)

    monkeypatch.setattr(hid.device().__class__, "read", read)
    out = tmp_path / "live.json"
    assert main(["live", "--pen", "hid", "--show", "walk", "--record", str(out)]) == 130
    take = load_show(out).layer("limbs").takes[-1]
    assert len(take.samples) == 120  # every sample in range; Ctrl-C saved the take
    err = capsys.readouterr().err
    assert "recorded 120 samples" in err and "Hz" in err
    hid.tablets[b"/dev/hidraw-sim0"].sent = 0
    rec = tmp_path / "rec.hid"
    assert main(["pen", "record", "-o", str(rec)]) == 0
    recorded = read_recording(rec)[0]
    assert recorded.descriptor == standard_pen() and len(recorded.events) == 123
    assert [e[1] for e in recorded.events][:120] == stroke


KEYBOARD = bytes.fromhex(  # a boot keyboard's report descriptor: no pen in it
    "05010906a101050719e029e71500250175019508810295017508810395057501050819012905910295"
    "0175039103950675081500256505071900296581 00c0".replace(" ", "")
)


@pytest.mark.parametrize("layout", ["keyboard and tablet", "one device, D: repeated"])
def test_a_recording_of_several_devices_decodes_the_tablets_reports(tmp_path, layout) -> None:
    # issue 15: hid-recorder lists every device's header, then "D: N" before N's events; each
    # D: line was taken for a new device, and the tablet's reports were lost
    pen = standard_pen()
    reports = [pen_report(2, 1000 * k, 500 * k, 300 * k, tip=True) for k in range(1, 21)]
    hexed = lambda b: f"{len(b)} " + " ".join(f"{x:02x}" for x in b)  # noqa: E731
    lines = []
    if layout == "keyboard and tablet":
        lines += ["D: 0", f"R: {hexed(KEYBOARD)}", "N: a keyboard", "I: 3 046d c31c"]
        tablet = 1
    else:
        tablet = 0
    lines += [f"D: {tablet}", f"R: {hexed(pen)}", "N: a tablet", "I: 3 256c 006d", f"D: {tablet}"]
    lines += [f"E: {k / 100:.6f} {hexed(r)}" for k, r in enumerate(reports)]
    path = tmp_path / "both.hid"
    path.write_text("\n".join(lines) + "\n")
    devices = read_recording(path)
    assert len(devices) == (2 if tablet else 1)
    assert len(devices[tablet].events) == 20
    result = run_cli("pen", "decode", str(path))
    assert result.returncode == 0, result.stderr
    samples = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(samples) == 20
    assert samples[-1]["x"] == pytest.approx(20000 / 32767, abs=1e-4)


def test_live_from_a_recording_with_no_pen_sample_says_so(tmp_path) -> None:
    # issue 15: live --pen hidrec:FILE recorded 0 samples and said it had succeeded
    pen = standard_pen()
    hexed = f"{len(pen)} " + " ".join(f"{x:02x}" for x in pen)
    path = tmp_path / "quiet.hid"
    path.write_text(f"D: 0\nR: {hexed}\nN: a tablet\nI: 3 256c 006d\n")
    result = run_cli("live", "--pen", f"hidrec:{path}", "--show", "walk", "--fast")
    assert result.returncode == 1 and "gave no pen sample" in result.stderr


def test_the_pen_device_of_a_recording_and_a_recorded_tablet(tmp_path) -> None:
    from penpuppet.pen.hid.recording import pen_device, record_tablet

    keyboard = RecordedDevice(0, "a keyboard", descriptor=KEYBOARD)
    pen = RecordedDevice(1, "a tablet", descriptor=standard_pen())
    assert pen_device([keyboard, pen, pen], "two.hid") is pen
    with pytest.raises(NoPen, match=r"two\.hid: no recorded device has a pen: "):
        pen_device([keyboard], "two.hid")
    reports = [pen_report(2, 1000 * k, 500 * k, 100 * k, tip=True) for k in range(30)]
    hid = SimHid([sim_tablet(reports)], paced=False)
    now = iter(range(100))  # each clock reading a second later: 3 s pass after 2 readings
    recorded = record_tablet(Tablet(backend=hid).open(), 3.0, lambda: float(next(now)))
    assert (recorded.vendor_id, recorded.product_id) == (0x1234, 0x5678)
    assert recorded.descriptor == standard_pen() and 1 <= len(recorded.events) < 30
    assert all(data in reports for _, data in recorded.events)


def test_a_pen_source_names_its_kind(tmp_path) -> None:
    from penpuppet.pen.source import UnknownSource, pen_source

    for spec in ("hid2", "hidrec:", "trace:", ""):
        with pytest.raises(UnknownSource, match="expected trace:FILE, hidrec:FILE, hid or"):
            pen_source(spec, None, 1.0)
    trace = tmp_path / "t.jsonl"
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5, "pressure": 1}\n')
    samples, paced = pen_source(f"trace:{trace}", None, 1.0)
    assert paced and len(list(samples)) == 1
    assert pen_source(f"trace:{trace}", None, 1.0, fast=True)[1] is False
