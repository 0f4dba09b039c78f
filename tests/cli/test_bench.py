"""``penpuppet bench`` runs its groups and joins their figures; no figure's value is asserted
(machines are noisy): only that the names come, and as finite numbers."""

from __future__ import annotations

import json
import math

from conftest import run_cli
from penpuppet.bench import GROUPS, run_bench
from penpuppet.bench.timing import median_us, p99_us, time_each


def test_one_group_reports_its_figures_as_finite_numbers() -> None:
    figures = run_bench(["pipeline"], quick=True)
    assert set(figures) == {"pipeline_us", "pipeline_p99_us"}
    for key, value in figures.items():
        assert isinstance(value, float) and math.isfinite(value) and value > 0, key


def test_a_prefix_keeps_only_the_figures_it_names() -> None:
    figures = run_bench(["hid"], quick=True)  # the pen group runs; only its decode is kept
    assert set(figures) == {"hid_decode_us"}
    assert run_bench(["nothing-matches"], quick=True) == {}


def test_the_sacn_figures_come_from_frames_that_all_arrived() -> None:
    figures = run_bench(["sacn"], quick=True)
    assert set(figures) == {
        "sacn_rate_hz",
        "sacn_period_p99_ms",
        "sacn_frames_lost",
        "sacn_frames_decoded",
        "sacn_in_flood_period_p99_ms",
        "sacn_in_flood_packets",
    }
    assert figures["sacn_frames_lost"] == 0 and figures["sacn_frames_decoded"] > 10
    assert figures["sacn_in_flood_packets"] > 0
    for key in ("sacn_rate_hz", "sacn_period_p99_ms", "sacn_in_flood_period_p99_ms"):
        assert math.isfinite(figures[key]) and figures[key] >= 0, key


def test_every_group_names_the_prefixes_of_its_figures() -> None:
    for name, (prefixes, fn) in GROUPS.items():
        assert prefixes and all(isinstance(p, str) and p for p in prefixes), name
        assert callable(fn), name


def test_the_timing_loop_times_every_call() -> None:
    seen: list[int] = []
    times = time_each(lambda a, b=0: seen.append(a + b), [(1,), (2,), (3,)], b=10)
    assert seen == [11, 12, 13]
    assert len(times) == 3 and all(isinstance(t, int) and t >= 0 for t in times)
    assert median_us([1000, 3000, 2000]) == 2.0
    assert p99_us(list(range(1000, 101_000, 1000))) == 99.0


def test_the_command_prints_the_groups_figures_as_json() -> None:
    result = run_cli("bench", "--only", "cli", "--quick")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert list(figures) == ["cli_start_ms"]
    assert isinstance(figures["cli_start_ms"], float) and math.isfinite(figures["cli_start_ms"])
    assert "--only" in run_cli("bench", "--help").stdout


def test_pen_to_wire_is_measured_through_each_device_in_its_own_process() -> None:
    figures = run_bench(["e2e_latency_p99_us_feetech"], quick=True)  # the emulator's process
    value = figures["e2e_latency_p99_us_feetech"]
    assert isinstance(value, float) and math.isfinite(value) and value > 0


def test_the_sound_figures_come_as_finite_numbers() -> None:
    figures = run_bench(["lipsync", "jaw"], quick=True)
    assert set(figures) == {
        "lipsync_model_load_ms",
        "lipsync_rtf",
        "lipsync_recognised_rtf",
        "jaw_rtf",
        "jaw_live_latency_ms",
    }
    for key, value in figures.items():
        assert isinstance(value, float) and math.isfinite(value) and value > 0, key
