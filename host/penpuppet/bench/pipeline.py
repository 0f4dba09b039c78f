"""Pose pipeline figures: pen sample -> key set -> layers -> pose, and the live path from a
tablet's report to a pose ready (decoding, the filter's lag, the whole latency)."""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from penpuppet.bench.timing import Figures, median_us, p99_us, time_each
from penpuppet.pen.filter import PenFilter
from penpuppet.pen.hid.builder import pen_report, standard_pen
from penpuppet.pen.hid.decoder import Decoder
from penpuppet.pen.hid.device import Tablet
from penpuppet.pen.hid.sim import SimHid, SimTablet
from penpuppet.pen.mapping import PanelMapping
from penpuppet.pen.source import to_panel
from penpuppet.perform.layers import Composer, Layer, LiveInput
from penpuppet.perform.takes import DirectTake, PenTake, Samples
from penpuppet.show.files import load_show


def bench_pipeline(quick: bool = False) -> Figures:
    """One pen sample -> key-set interpolation -> 3-layer composition -> pose, on ``child``."""
    show = load_show("long-jump")
    walk = load_show("walk")
    stride = walk.key_set("stride")
    swing = walk.layer("limbs").takes[0]
    assert isinstance(swing, PenTake)  # the walk's stride, drawn with the pen
    n = 800
    t = np.arange(n) / 200
    travel = Samples.of(t, 40 * t, 3 * np.sin(t), np.ones(n), np.ones(n))
    layers = [
        Layer("body", show.layer("body").takes, show.layer("body").mask),
        Layer(
            "arms",
            (PenTake("stride", 0.0, swing.samples),),
            frozenset({"hand_l", "elbow_l"}),
            "additive",
            0.5,
        ),
        Layer("travel", (DirectTake("neck", 0.0, travel),), frozenset({"root_x", "root_y"})),
    ]
    composer = Composer(show.rig, (*show.key_sets, stride), layers)
    times = []
    count = 500 if quick else 5000
    for k in range(count):
        x = 0.5 + 0.45 * math.sin(k / 37)
        y = 0.25 + 0.2 * math.sin(k / 23)
        tt = (k % 600) / 200
        t0 = time.perf_counter_ns()
        composer.pose_at(tt, LiveInput("body", x, y, 0.8, key_set="jump"))
        times.append(time.perf_counter_ns() - t0)
    return {"pipeline_us": round(median_us(times), 2), "pipeline_p99_us": round(p99_us(times), 2)}


def bench_pen(quick: bool = False) -> Figures:
    """Decoding one report; the One Euro filter's lag on a fast 200 Hz stroke; and a simulated
    200 Hz tablet's report arrival -> pose ready (decode, map, filter, key set, layers)."""
    decoder = Decoder(standard_pen())
    reports = [
        pen_report(2, (k * 37) % 32767, (k * 91) % 20000, k % 8191, tip=k % 3 == 0)
        for k in range(1000)
    ]
    calls = [(reports[k % len(reports)], 0.0) for k in range(2000 if quick else 20000)]
    times = time_each(decoder.decode, calls)
    figures: Figures = {"hid_decode_us": round(median_us(times), 2)}
    # lag: a stroke at 2 panel widths a second, sampled at 200 Hz with the default filter
    f = PenFilter()
    lags = []
    for k in range(400):
        t = k / 200
        x, _, _ = f(2.0 * t, 0.5, 0.5, t)
        if k >= 200:
            lags.append((2.0 * t - x) / 2.0)
    figures["filter_lag_ms"] = round(1000 * statistics.mean(lags), 2)
    # report arrival -> pose ready
    n = 100 if quick else 1000
    stroke = [
        pen_report(2, 16000 + int(12000 * math.sin(k / 30)), 10000, 3000, tip=True)
        for k in range(n)
    ]
    hid = SimHid([SimTablet(b"/dev/hidraw-bench", 0x1234, 0x5678, standard_pen(), stroke)])
    tablet = Tablet(backend=hid).open()
    show = load_show("walk")
    composer = show.composer
    got: list[int] = []
    arrived: list[int] = []
    samples = to_panel(
        tablet.samples(
            running=lambda: len(got) < n, raw=lambda t, d: arrived.append(time.perf_counter_ns())
        ),
        PanelMapping(),
        PenFilter(),
    )
    for s in samples:
        composer.pose_at(1.0, LiveInput("limbs", s.x, s.y, s.pressure, key_set="stride"))
        got.append(time.perf_counter_ns() - arrived[-1])
    figures["live_latency_p99_us"] = round(p99_us(got), 1)
    figures["live_latency_us"] = round(median_us(got), 1)
    return figures
