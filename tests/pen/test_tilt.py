"""The pen's tilt: recorded with the take, and driving a layer's weight or a key set's axis."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from penpuppet.fileio import FormatError
from penpuppet.perform.keys import KeySet, compile_key_set
from penpuppet.perform.layers import Composer, Layer, LiveInput
from penpuppet.perform.takes import PenTake, Samples, tilt_amount
from penpuppet.rig import Pose, load_rig
from penpuppet.show.codec import dumps_show, show_from_dict
from penpuppet.show.files import load_show
from penpuppet.show.model import Show

RIG = load_rig("child")
ELBOW = 2 + RIG.index["elbow_l"]


def pose(deg: float) -> Pose:
    v = RIG.rest.values.copy()
    v[ELBOW] = math.radians(deg)
    return Pose(v)


def leaning(seconds: float = 1.0) -> Samples:
    """A stroke held at one point while the pen leans from upright to 60 degrees."""
    n = int(seconds * 100) + 1
    t = np.arange(n) / 100
    lean = np.linspace(0.0, 60.0, n)
    return Samples.of(
        t, np.full(n, 0.75), np.full(n, 0.5), np.full(n, 0.5), np.ones(n), lean * 0.6, lean * 0.8
    )


def test_tilt_amount() -> None:
    assert tilt_amount(0, 0) == 0.0 and tilt_amount(36, 48) == 1.0 and tilt_amount(18, 24) == 0.5
    assert tilt_amount(90, 90) == 1.0


def test_tilt_drives_a_layers_weight() -> None:
    keys = KeySet("k", 2, 1).bind((1, 0), pose(90.0))
    layer = Layer(
        "lean", (PenTake("k", 0.0, leaning()),), frozenset({"elbow_l"}), weight_from="tilt"
    )
    c = Composer(RIG, [keys], [layer])
    rest = math.degrees(RIG.rest.values[ELBOW])
    assert math.degrees(c.values_at(0.0)[ELBOW]) == pytest.approx(rest)
    assert math.degrees(c.values_at(0.5)[ELBOW]) == pytest.approx(
        rest + 0.5 * (90 - rest), abs=1e-3
    )
    assert math.degrees(c.values_at(1.0)[ELBOW]) == pytest.approx(90.0)


def test_tilt_as_a_key_sets_third_axis() -> None:
    keys = KeySet("k", 2, 1, interpolator="rbf", axes="xyt")
    keys = keys.bind((1, 0), pose(0.0)).bind((1, 0), pose(80.0), 1.0).bind((0, 0), pose(0.0))
    m = compile_key_set(keys)
    x, y = keys.centre((1, 0))
    assert math.degrees(m(x, y, 1.0)[ELBOW]) == pytest.approx(80.0)
    c = Composer(RIG, [keys], [Layer("a", (PenTake("k", 0.0, leaning()),), frozenset({"elbow_l"}))])
    assert math.degrees(c.values_at(1.0)[ELBOW]) == pytest.approx(80.0, abs=1e-6)  # leaning fully
    upright = LiveInput("a", x, y, 1.0, key_set="k")  # pressed hard, but upright: tilt decides
    assert math.degrees(c.values_at(0.0, upright)[ELBOW]) == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match="third axis"):
        compile_key_set(KeySet("k", 2, 1, axes="xyt").bind((0, 0), pose(0)))


def test_tilt_is_saved_and_checked_in_show_files() -> None:
    show = Show(
        "lean",
        RIG,
        (KeySet("k", 2, 1).bind((1, 0), pose(90.0)),),
        (Layer("lean", (PenTake("k", 0.0, leaning()),), None, weight_from="tilt"),),
    )
    data = json.loads(dumps_show(show))
    again = show_from_dict(data)
    assert again.layers[0].takes[0].samples.equals(show.layers[0].takes[0].samples)
    samples = data["layers"][0]["takes"][0]["samples"]
    del samples["tilt_x"], samples["tilt_y"]  # written without: upright
    assert show_from_dict(data).layers[0].takes[0].samples.tilt_x.max() == 0.0
    samples["tilt_x"] = base64.b64encode(np.full(101, 95.0, "<f4").tobytes()).decode()
    with pytest.raises(FormatError, match=r"samples\.tilt_x: sample 0 is not a tilt of -90\.\.90"):
        show_from_dict(data)


def test_a_traces_tilt_is_recorded_by_live(tmp_path: Path) -> None:
    trace = tmp_path / "lean.jsonl"
    trace.write_text(
        "".join(
            json.dumps({"t": k / 100, "x": 0.5, "y": 0.5, "tilt_x": 0.5 * k, "tilt_y": -0.25 * k})
            + "\n"
            for k in range(50)
        )
    )
    out = tmp_path / "rec.json"
    assert (
        run_cli(
            "live", "--pen", f"trace:{trace}", "--show", "walk", "--record", str(out), "--fast"
        ).returncode
        == 0
    )
    take = load_show(out).layer("limbs").takes[-1]
    assert take.samples.tilt_x[-1] == pytest.approx(24.5) and take.samples.tilt_y[
        -1
    ] == pytest.approx(-12.25)
    trace.write_text('{"t": 0, "x": 0.5, "y": 0.5, "tilt_x": 120}\n')
    bad = run_cli("live", "--pen", f"trace:{trace}", "--show", "walk")
    assert bad.returncode == 1 and "tilt_x: expected -90..90" in bad.stderr


def test_a_tablets_tilt_reaches_the_panel_samples() -> None:
    from penpuppet.pen.hid.builder import pen_report, standard_pen
    from penpuppet.pen.hid.decoder import Decoder
    from penpuppet.pen.mapping import PanelMapping
    from penpuppet.pen.source import to_panel

    decoder = Decoder(standard_pen())
    hid = [decoder.decode(pen_report(2, 16000, 10000, 100, tip=True, tilt=(30, -40)), 0.0)]
    (panel,) = to_panel(hid, PanelMapping(), None)
    assert (panel.tilt_x, panel.tilt_y) == (30.0, -40.0)
