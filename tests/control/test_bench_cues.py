"""The cue figures come, as finite numbers (their values are the bench's to report, not
asserted: machines are noisy)."""

from __future__ import annotations

import math

from penpuppet.bench import run_bench


def test_the_cue_figures_are_reported() -> None:
    figures = run_bench(["cue_blend", "osc_cue"], quick=True)
    assert set(figures) == {
        "cue_blend_step_max",
        "osc_cue_to_output_ms",
        "osc_cue_to_output_median_ms",
    }
    assert all(isinstance(v, float) and math.isfinite(v) and v > 0 for v in figures.values())
