"""``penpuppet bench``: speed figures, one flat JSON object, peers measured in the same run.

Each figure group is a function returning a dict of figures; ``--only PREFIX`` runs the groups
that make figures with that prefix. Figures are reported, never asserted: machines are noisy.
One module per kind of figure (``ik``, ``keys``, ``pipeline``, ``show``, ``output``, ``firmware``,
``app``, ``export``, ``latency``, ``timecode``, ``hosts``, ``sound``, ``audio``, ``cues``,
``dmx``), the timing helpers in ``timing``; this table joins them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from penpuppet.bench.app import bench_cli, bench_gui, bench_waveform
from penpuppet.bench.audio import bench_audio
from penpuppet.bench.cues import bench_cues
from penpuppet.bench.dmx import bench_sacn
from penpuppet.bench.export import bench_export
from penpuppet.bench.firmware import bench_firmware, bench_firmware_safety, bench_link
from penpuppet.bench.hosts import bench_hosts
from penpuppet.bench.ik import bench_ik
from penpuppet.bench.keys import bench_keys
from penpuppet.bench.latency import bench_e2e
from penpuppet.bench.output import bench_host_safety, bench_output
from penpuppet.bench.pipeline import bench_pen, bench_pipeline
from penpuppet.bench.show import bench_journal, bench_show
from penpuppet.bench.sound import bench_sound
from penpuppet.bench.timecode import bench_timecode
from penpuppet.bench.timing import Figures

GROUPS: dict[str, tuple[tuple[str, ...], Callable[[bool], Figures]]] = {
    "ik": (("ik", "ikpy"), bench_ik),
    "keys": (("rbf", "scipy"), bench_keys),
    "pipeline": (("pipeline",), bench_pipeline),
    "show": (("show",), bench_show),
    "output": (("output", "feetech"), bench_output),
    "pen": (("hid", "filter", "live"), bench_pen),
    "link": (("link_pty", "failsafe"), bench_link),
    "firmware": (("firmware", "link_rate", "link_frames"), bench_firmware),
    "firmware_safety": (
        ("firmware_frame_period", "status_flood", "firmware_pulse_error_us"),
        bench_firmware_safety,
    ),
    "cli": (("cli",), bench_cli),
    "journal": (("kill9", "journal"), bench_journal),
    "gui": (("gui",), bench_gui),
    "waveform": (("waveform",), bench_waveform),
    "export": (("export",), bench_export),
    "e2e": (("e2e",), bench_e2e),
    "host_safety": (("unsafe_commands", "fault_detect"), bench_host_safety),
    "timecode": (("mtc", "chase"), bench_timecode),
    "hosts": (("hosts",), bench_hosts),
    "sound": (("lipsync", "jaw"), bench_sound),
    "audio": (("audio",), bench_audio),
    "cues": (("cue_blend", "osc_cue"), bench_cues),
    "sacn": (("sacn",), bench_sacn),
}


def run_bench(only: Iterable[str] | None = None, quick: bool = False) -> Figures:
    prefixes = tuple(only or ())
    figures: Figures = {}
    for prefixes_of_group, fn in GROUPS.values():
        if prefixes and not any(
            p.startswith(q) or q.startswith(p) for p in prefixes_of_group for q in prefixes
        ):
            continue
        for key, value in fn(quick).items():
            if not prefixes or key.startswith(prefixes):
                figures[key] = value
    return figures
