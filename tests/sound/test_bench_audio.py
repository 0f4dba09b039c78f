"""The sound figures run and say what they measure (their values are reported, never asserted
against a target here: the machine is shared)."""

from __future__ import annotations

import math

from penpuppet.bench import run_bench


def test_the_audio_figures_come_out_of_the_bench() -> None:
    figures = run_bench(["audio"], quick=True)
    assert set(figures) == {
        "audio_drift_ms",
        "audio_drift_free_clock_ms",
        "audio_null_pull_late_p99_ms",
        "audio_peaks_build_ms",
        "audio_peaks_span_ms",
    }
    assert all(isinstance(v, float) and math.isfinite(v) and v >= 0 for v in figures.values())
    # the peer's clock is left behind by the simulated crystal (100 ppm of a minute: 6 ms),
    # which the audio clock, reading the device, is not: no timing in this, only arithmetic
    assert figures["audio_drift_free_clock_ms"] > 5.0 > figures["audio_drift_ms"]
